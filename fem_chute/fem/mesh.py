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
    ``base``: the length over which T changes at the base, phi_o / |beta_e| for a base
    condition dT/dy = beta_e T (``physics.base.BaseCondition.mesh_length``), or the bottom
    layer if shorter;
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

    return _march(lambda m: min(h_bulk, h_top + g * m, h_base + g * (M - m)), M)


def _march(size, M: float) -> np.ndarray:
    """Nodes from 0 with spacing size(m), stretched so that the last lands on M without a sliver element."""
    nodes = [0.0]
    while nodes[-1] < M:
        nodes.append(nodes[-1] + size(nodes[-1]))
    nodes = np.array(nodes)
    if len(nodes) > 2 and (nodes[-1] - M) > 0.5 * (nodes[-1] - nodes[-2]):
        nodes = nodes[:-1]
    return nodes * (M / nodes[-1])


#: how far outside [0, 1] a node in xi = m/M may lie by rounding (``union_mesh``)
ROUNDING = 1e-12
#: above this many elements the default grading's bulk size cap gives way to geometric growth
MAX_INITIAL_ELEMENTS = 1000
#: boundary-layer e-folding lengths resolved at the layer's element size before the bulk grows
LAYER_SPAN = 12.0


def initial_nodes(scales: LayerScales) -> np.ndarray:
    """Nodes on [0, M]: ``graded_nodes`` unless that needs more than MAX_INITIAL_ELEMENTS
    elements (a hold-up many layer thicknesses deep).

    Then the same sizes near the ends, but the bulk cap min(top, bottom layer)/2 holds only
    within LAYER_SPAN e-folding lengths of each layer (the layers decay exponentially; the
    bulk correction (3.17) algebraically, which the geometric growth g = 0.25 per element
    follows), beyond which the elements grow geometrically to the middle.
    """
    nodes = graded_nodes(scales)
    if nodes.size - 1 <= MAX_INITIAL_ELEMENTS:
        return nodes
    M = scales.mass
    g = 0.25
    top_cap = min(scales.top_layer, M / 4.0) / 2.0
    base_cap = min(scales.bottom_layer, M / 4.0) / 2.0
    h_top = min(scales.top_drop / 8.0, top_cap)
    h_base = min(min(scales.bottom_layer, scales.base) / 8.0, base_cap)
    top_span, base_span = LAYER_SPAN * scales.top_layer, LAYER_SPAN * scales.bottom_layer

    def size(m):
        cap = min(max(top_cap, g * (m - top_span)), max(base_cap, g * (M - m - base_span)))
        return min(cap, h_top + g * m, h_base + g * (M - m))

    return _march(size, M)


def initial_mesh(scales: LayerScales, mesh_file: str | Path | None = None) -> MeshLine:
    """The first mesh of a layer in xi = m/M: ``initial_nodes`` of its scales, or the nodes of
    ``mesh_file`` scaled onto [0, 1]."""
    if mesh_file is not None:
        return read_mesh(mesh_file, mass=1.0)
    return layer_mesh(initial_nodes(scales) / scales.mass)


def union_mesh(*node_sets, merge: float = 0.2) -> MeshLine:
    """A mesh of [0, 1] on the union of node sets (in xi), merging nodes closer than
    ``merge`` times the smaller of their neighbouring gaps (no slivers).

    The mesh spans exactly [0, 1] whatever the sets' end points: nodes in xi are computed as
    m/M, so a set's last node can lie an ulp either side of 1 (a set that ended at
    1 + 2e-16 used to be cut off at its previous node, dropping the base element, so that the
    equations solved were those of a shorter layer)."""
    nodes = np.concatenate([np.asarray(n, dtype=float) for n in node_sets])
    if not np.all(np.isfinite(nodes)) or nodes.min() < -ROUNDING or nodes.max() > 1.0 + ROUNDING:
        raise ValueError(f"union_mesh: nodes must lie in [0, 1] (xi), got [{nodes.min()!r}, {nodes.max()!r}]")
    nodes = np.unique(np.concatenate([[0.0, 1.0], np.clip(nodes, 0.0, 1.0)]))
    keep = [nodes[0]]
    for k in range(1, nodes.size - 1):
        gap_left = nodes[k] - keep[-1]
        gap_right = nodes[k + 1] - nodes[k]
        if gap_left > merge * min(gap_right, gap_left if len(keep) < 2 else keep[-1] - keep[-2]):
            keep.append(nodes[k])
    if nodes[-1] - keep[-1] < merge * (keep[-1] - keep[-2] if len(keep) > 1 else 1.0) and len(keep) > 1:
        keep[-1] = nodes[-1]
    else:
        keep.append(nodes[-1])
    return layer_mesh(np.array(keep))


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
