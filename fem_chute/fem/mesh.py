"""One-dimensional layer meshes in the overburden coordinate m.

The layer is discretised in m, the mass of material above a level (m = 0 at the
free surface, m = M at the base). The mesh is graded geometrically towards both
ends, from element sizes set by the scene's own scales (see
``LayerScales``), and can be refined element by element or read from a file.

Boundary names: ``'top'`` (m = 0, free surface) and ``'base'`` (m = M).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from skfem import MeshLine

from ..errors import InvalidInputError


@dataclass(frozen=True)
class LayerScales:
    """The m-lengths a mesh must resolve (all in units of mass per area, d = 1).

    ``top_drop``: the density drop phi_o delta/chi_o at the free surface;
    ``top_layer``: the top conduction layer phi_o delta/alpha;
    ``bottom_layer``: the bottom boundary layer phi_o delta/(sqrt(2) alpha);
    ``base``: the length over which T changes at the base, phi_o / |beta|
    (dT/dy = beta T), or the bottom layer if shorter;
    ``mass``: the hold-up M.
    """

    top_drop: float
    top_layer: float
    bottom_layer: float
    base: float
    mass: float


def name_boundaries(mesh: MeshLine) -> MeshLine:
    """Name the end points 'top' (smallest m) and 'base' (largest m)."""
    lo, hi = float(mesh.p[0].min()), float(mesh.p[0].max())
    tol = 1e-12 * max(hi - lo, 1.0)
    return mesh.with_boundaries({"top": lambda x: x[0] < lo + tol, "base": lambda x: x[0] > hi - tol})


def graded_nodes(scales: LayerScales, *, resolution: float = 1.0, growth: float = 1.25) -> np.ndarray:
    """Node positions on [0, M] graded geometrically from both ends.

    The element size is h(m) = min(h_bulk, h_top + g m, h_base + g (M - m)) with
    g = growth - 1, h_top = top_drop/8, h_base = min(bottom_layer, base)/8 and
    h_bulk = min(top_layer, bottom_layer)/2, all divided by ``resolution``
    (resolution 2 halves every size). Sizes are capped so that at least four
    elements span the layer.
    """
    M = scales.mass
    if not (np.isfinite(M) and M > 0):
        raise InvalidInputError(f"the layer mass M must be positive and finite, got {M!r}")
    g = (growth - 1.0) / np.sqrt(resolution)
    h_bulk = min(scales.top_layer, scales.bottom_layer, M / 4.0) / (2.0 * resolution)
    h_top = min(scales.top_drop / 8.0 / resolution, h_bulk)
    h_base = min(min(scales.bottom_layer, scales.base) / 8.0 / resolution, h_bulk)

    def size(m):
        return min(h_bulk, h_top + g * m, h_base + g * (M - m))

    nodes = [0.0]
    while nodes[-1] < M:
        nodes.append(nodes[-1] + size(nodes[-1]))
    nodes = np.array(nodes)
    # stretch so that the last node lands on M without a sliver element
    if len(nodes) > 2 and (nodes[-1] - M) > 0.5 * (nodes[-1] - nodes[-2]):
        nodes = nodes[:-1]
    return nodes * (M / nodes[-1])


def layer_mesh(nodes) -> MeshLine:
    """A MeshLine on sorted, strictly increasing nodes with named boundaries."""
    nodes = np.asarray(nodes, dtype=float)
    if nodes.ndim != 1 or nodes.size < 2 or not np.all(np.isfinite(nodes)):
        raise InvalidInputError("mesh nodes must be a finite 1D array with at least two entries")
    nodes = np.sort(nodes)
    if np.any(np.diff(nodes) <= 0):
        raise InvalidInputError("mesh nodes must be distinct")
    return name_boundaries(MeshLine(nodes))


def nodes_of(mesh: MeshLine) -> np.ndarray:
    """The mesh vertices sorted by coordinate (refined meshes append nodes out of order)."""
    return np.sort(mesh.p[0])


def subdivide(mesh: MeshLine, pieces) -> MeshLine:
    """Split element i (sorted order) into pieces[i] >= 1 equal elements; sorted, named mesh."""
    nodes = nodes_of(mesh)
    pieces = np.asarray(pieces, dtype=int)
    if pieces.shape != (nodes.size - 1,) or np.any(pieces < 1):
        raise ValueError("pieces must give a positive count for every element")
    left, width = nodes[:-1], np.diff(nodes)
    inner = [left[pieces == k, None] + width[pieces == k, None] * (np.arange(1, k) / k)[None, :]
             for k in np.unique(pieces) if k > 1]
    return layer_mesh(np.concatenate([nodes, *[a.ravel() for a in inner]]))


def refine_elements(mesh: MeshLine, marked) -> MeshLine:
    """Bisect the marked elements (indices into the sorted element order)."""
    pieces = np.ones(mesh.t.shape[1], dtype=int)
    pieces[np.asarray(marked, dtype=int)] = 2
    return subdivide(mesh, pieces)


def read_mesh(path: str | Path, mass: float | None = None) -> MeshLine:
    """Read a 1D mesh with meshio (any format it knows: .msh, .vtu, .xdmf, ...).

    The x coordinates of the points are the nodes. If ``mass`` is given, the
    nodes are scaled affinely onto [0, mass] (so a file can hold a normalised
    grading); otherwise they are used as they are, and must start at 0.
    """
    import meshio

    path = Path(path)
    if not path.exists():
        raise InvalidInputError(f"mesh file {str(path)!r} does not exist")
    try:
        data = meshio.read(path)
    except Exception as exc:  # meshio raises many kinds of errors for bad files
        raise InvalidInputError(f"cannot read mesh file {str(path)!r}: {exc}") from exc
    x = np.unique(np.asarray(data.points, dtype=float)[:, 0])
    if mass is not None:
        x = (x - x[0]) / (x[-1] - x[0]) * mass
    elif abs(x[0]) > 1e-12:
        raise InvalidInputError(f"mesh in {str(path)!r} must start at m = 0 (free surface), starts at {x[0]!r}")
    return layer_mesh(x)
