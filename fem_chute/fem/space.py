"""Finite element spaces on the layer mesh: Lagrange P1, P2, or hierarchical Pp (p >= 3).

A space holds what every Newton step on it reuses: the basis values and gradients at the
quadrature points (``QuadratureTables``, mapped from reference-element tables computed once
per degree), the sparsity pattern of its Jacobians with the map from element entries to the
compressed storage (``SparsePattern``), and a small memo of pointwise coefficients keyed by
the state, which all equations objects on the space share (continuation creates a new one
per parameter value). A residual or Jacobian is then a few numpy operations on (element,
point) arrays. FE functions are evaluated at any points from their element polynomials
(``fem.polynomials``) and carried between spaces by interpolation (``transfer``: exact where the
spaces are nested). The scikit-fem basis (``basis``), whose construction costs about a
millisecond, is built only when something asks for it (scikit-fem forms); its DOF numbering -
vertices first in point order, then each element's interior functions - is the one the space
uses throughout.
"""

from __future__ import annotations

from collections import OrderedDict
from functools import cached_property, lru_cache

import numpy as np
import scipy.sparse as sp
from skfem import Basis, ElementLineP1, ElementLineP2, ElementLinePp, MeshLine
from skfem.quadrature import get_quadrature
from skfem.refdom import RefLine

from ..errors import InvalidInputError
from ..scene import MAX_ORDER


#: the highest element degree: a scene's highest order and the degree p + 1 its error estimate re-solves at
MAX_DEGREE = MAX_ORDER + 1
from . import polynomials


def line_element(order: int):
    """The scikit-fem element of polynomial degree ``order`` (1 to MAX_DEGREE) on a line."""
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1 or order > MAX_DEGREE:
        raise InvalidInputError(f"element order must be an integer in [1, {MAX_DEGREE}], got {order!r}")
    return {1: ElementLineP1, 2: ElementLineP2}.get(int(order), lambda: ElementLinePp(int(order)))()


class LayerSpace:
    """A scalar H^1 space on a sorted 1D mesh of [0, 1], shared by both unknown fields.

    Quadrature is exact for polynomials of degree 2 order + 3 (the coefficients
    are rational functions of the unknowns, so the quadrature error has to
    stay below the discretisation error). Vertex DOFs are nodal values for
    every order, so boundary values are read directly from the DOF vector.
    """

    def __init__(self, mesh: MeshLine, order: int = 2):
        nodes = mesh.p[0, mesh.t]
        if not (np.all(nodes[0] < nodes[1]) and np.all(np.diff(mesh.p[0, mesh.t[0]]) > 0)):
            raise InvalidInputError("the layer mesh must have sorted elements; build it with fem.mesh.layer_mesh")
        self.mesh = mesh
        self.order = int(order)
        self.element = line_element(order)
        n_vertices, n_elements = mesh.p.shape[1], mesh.t.shape[1]
        interior = self.order - 1
        #: global DOF of each local function, shape (order + 1, elements): scikit-fem's numbering
        self.element_dofs = np.vstack([mesh.t, n_vertices + interior * np.arange(n_elements)[None, :]
                                       + np.arange(interior)[:, None]]).astype(np.int64)
        self.N = n_vertices + interior * n_elements
        self.vertex_dofs = np.arange(n_vertices)
        self.base_dof = int(mesh.t[1, -1])       # elements are sorted: the last one ends at the base
        self.top_dof = int(mesh.t[0, 0])
        #: the most recent value of named quantities computed on this space (e.g. the last
        #: pointwise density, the starting point of the next inversion)
        self.latest: dict = {}

    @cached_property
    def basis(self) -> Basis:
        """The scikit-fem basis (same DOFs and quadrature as the tables), built on first use."""
        return Basis(self.mesh, self.element, intorder=2 * self.order + 3)

    @cached_property
    def nodes(self) -> np.ndarray:
        return np.append(self.mesh.p[0, self.mesh.t[0]], self.mesh.p[0, self.mesh.t[1, -1]])

    @cached_property
    def vertex_below_top(self) -> int:
        """The DOF of the vertex next to the free surface."""
        return int(self.vertex_dofs[np.argsort(self.mesh.p[0])[1]])

    @cached_property
    def vertices_below_top(self) -> np.ndarray:
        """The vertex DOFs without the free-surface one."""
        return self.vertex_dofs[self.vertex_dofs != self.top_dof]

    @cached_property
    def element_sizes(self) -> np.ndarray:
        return np.diff(self.nodes)

    @cached_property
    def integrals(self) -> np.ndarray:
        """int_0^1 phi_i dxi for every basis function (so integrals @ dofs = int u dxi)."""
        return self.tables.vector(np.ones(self.tables.dx.shape))

    @property
    def n_elements(self) -> int:
        return self.mesh.t.shape[1]

    @cached_property
    def tables(self) -> "QuadratureTables":
        """Basis values and gradients at the quadrature points, built once per space."""
        return QuadratureTables(self)

    def pattern(self, n_fields: int) -> "SparsePattern":
        """The sparsity pattern of an operator coupling ``n_fields`` fields on this space
        (unknowns ordered field by field), built once per space and number of fields."""
        patterns = self.__dict__.setdefault("_patterns", {})
        if n_fields not in patterns:
            patterns[n_fields] = SparsePattern(self.element_dofs, self.N, n_fields)
        return patterns[n_fields]

    def memo(self, key, compute, size: int = 6):
        """compute() cached under ``key`` among the last ``size`` keys of this space.

        Newton evaluates the coefficients at a trial point for its admissibility test,
        then the residual there, then the Jacobian at the accepted point: the same state
        three times, often through different equations objects (one per continuation
        parameter), so the memo lives on the space.
        """
        store = self.__dict__.setdefault("_memo", OrderedDict())
        if key in store:
            store.move_to_end(key)
            return store[key]
        value = compute()
        store[key] = value
        while len(store) > size:
            store.popitem(last=False)
        return value

    def interpolate(self, dofs):
        return self.basis.interpolate(dofs)

    def interpolate_function(self, function) -> np.ndarray:
        """DOFs of the interpolant of a vectorised f(xi): nodal for P1/P2; for the
        hierarchical Pp, vertex values with zero bubbles (piecewise linear). Either
        keeps bounds such as T > 0 that hold at the nodes."""
        if self.order <= 2:
            x = self.mesh.p[0]
            if self.order == 2:      # the interior DOF of P2 is the value at the midpoint
                x = np.concatenate([x, 0.5 * (x[self.mesh.t[0]] + x[self.mesh.t[1]])])
            return np.asarray(function(x), dtype=float)
        dofs = np.zeros(self.N)
        dofs[self.vertex_dofs] = function(self.mesh.p[0])
        return dofs

    def project(self, function) -> np.ndarray:
        """L2 projection of a vectorised callable f(xi) onto the space (the starts of time-dependent runs)."""
        return self.basis.project(lambda x: function(x[0]))

    def transfer(self, other: "LayerSpace", dofs) -> np.ndarray:
        """Represent an FE function of ``other`` in this space by interpolation at p + 1 points of
        each element (its ends and the Chebyshev-Lobatto points between): exact when the spaces
        are nested (a refined mesh, the same or a higher degree), an interpolant otherwise."""
        out = np.empty(self.N)
        if other.mesh is self.mesh:      # the same elements: one precomputed local matrix per pair of degrees
            out[self.element_dofs] = degree_change(other.order, self.order) @ np.asarray(dofs)[other.element_dofs]
            return out
        X, inverse = interpolation_rule(self.order)
        points = self.nodes[:-1, None] + self.element_sizes[:, None] * X[None, :]
        values = other.values_at(dofs, points.ravel())[0].reshape(points.shape)
        out[self.element_dofs] = inverse @ values.T
        return out

    def values_at(self, dofs, points, derivative: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """(u, du/dxi or None unless ``derivative``) at ``points`` (clipped to [0, 1]; an interior
        vertex belongs to the element on its right) of the FE function with these DOFs, from its
        element polynomials."""
        return polynomials.evaluate(polynomials.element_polynomials(self, dofs), self.nodes, points, derivative)

    def evaluation_matrix(self, points, derivative: bool = False) -> sp.csr_matrix:
        """Sparse matrix E with (E @ dofs)[i] = u(points[i]) (or du/dxi), for the same points
        applied to many DOF vectors (``values_at`` for one).

        Written here because scikit-fem's ``probes`` fails for ElementLinePp (a broadcasting
        error in ``gbasis``, scikit-fem 12.0.x); the local basis comes from its Legendre
        coefficients (``polynomials.basis_at``). Points are clipped to [0, 1]; an interior
        vertex belongs to the element on its right.
        """
        element, s = polynomials.locate(self.nodes, points)
        values, d_ds = polynomials.basis_at(self.order, s)
        local = d_ds * (2.0 / self.element_sizes[element])[:, None] if derivative else values
        rows = np.repeat(np.arange(element.size), self.order + 1)
        return sp.csr_matrix((local.ravel(), (rows, self.element_dofs[:, element].T.ravel())),
                             shape=(element.size, self.N))

    def sampler(self, per_element: int | None = None) -> "Sampler":
        """Evaluation of FE functions at ``per_element`` equally spaced points per element (built once
        per space and count)."""
        per_element = self.order if per_element is None else per_element
        samplers = self.__dict__.setdefault("_samplers", {})
        if per_element not in samplers:
            samplers[per_element] = Sampler(self, per_element)
        return samplers[per_element]


class Sampler:
    """Values and derivatives of FE functions at fixed reference points of every element.

    Points are the vertices plus equally spaced interior points, sorted, with
    the final vertex evaluated from the last element.
    """

    def __init__(self, space: LayerSpace, per_element: int):
        fractions = np.linspace(0.0, 1.0, per_element + 1)
        self.space, self.k = space, per_element
        self._values, self._d_ds = polynomials.basis_at(space.order, 2.0 * fractions - 1.0)
        x = space.nodes[:-1, None] + space.element_sizes[:, None] * fractions[None, :]
        self.points = self._flatten(x)

    def _flatten(self, array):
        return np.append(array[:, :-1].ravel(), array[-1, -1])

    def values(self, dofs) -> np.ndarray:
        return self._flatten(np.asarray(dofs)[self.space.element_dofs].T @ self._values.T)

    def gradients(self, dofs) -> np.ndarray:
        """d/dxi; at interior vertices the value from the element on the right."""
        local = np.asarray(dofs)[self.space.element_dofs].T @ self._d_ds.T
        return self._flatten(local * (2.0 / self.space.element_sizes)[:, None])

    def gauss(self, n: int) -> "PointTable":
        """The points and weights of an n-point Gauss rule on each interval between consecutive sample
        points (element by element, from the free surface down), as a table (built once)."""
        tables = self.__dict__.setdefault("_gauss", {})
        if n not in tables:
            g, w = np.polynomial.legendre.leggauss(n)
            X = ((np.arange(self.k)[:, None] + 0.5 * (g[None, :] + 1.0)) / self.k).ravel()
            sizes = self.space.element_sizes[:, None]
            tables[n] = PointTable(self.space, X, (sizes * (0.5 * np.tile(w, self.k) / self.k)[None, :]).ravel())
        return tables[n]


class PointTable:
    """Fixed reference points X of every element and the local basis there: ``points`` (element by
    element), ``weights`` (given), and ``values(dofs)`` of an FE function at them in one product."""

    def __init__(self, space: LayerSpace, X, weights):
        self.space, self.weights = space, weights
        self.points = (space.nodes[:-1, None] + space.element_sizes[:, None] * X[None, :]).ravel()
        self._values = polynomials.basis_at(space.order, 2.0 * X - 1.0)[0]

    def values(self, dofs) -> np.ndarray:
        return (np.asarray(dofs)[self.space.element_dofs].T @ self._values.T).ravel()


@lru_cache(maxsize=None)
def degree_change(source: int, target: int) -> np.ndarray:
    """(target + 1, source + 1): the local DOFs of degree ``target`` of an element's polynomial from its
    local DOFs of degree ``source`` (exact where target >= source: ``LayerSpace.transfer``)."""
    X, inverse = interpolation_rule(target)
    return inverse @ polynomials.basis_at(source, 2.0 * X - 1.0)[0]


@lru_cache(maxsize=None)
def interpolation_rule(order: int) -> tuple[np.ndarray, np.ndarray]:
    """The p + 1 reference points X in [0, 1] of ``LayerSpace.transfer`` (Chebyshev-Lobatto, ends
    included) and the matrix taking a polynomial's values there to its local DOFs."""
    s = -np.cos(np.pi * np.arange(order + 1) / order)
    values = polynomials.basis_at(order, s)[0]
    return 0.5 * (s + 1.0), np.linalg.inv(values)


@lru_cache(maxsize=None)
def reference_tables(order: int):
    """Gauss points X and weights W on the reference element [0, 1], exact to degree
    2 order + 3, and the values and d/dX of the local basis functions there, shape
    (local, points). Computed once per degree, with an element of its own
    (ElementLinePp caches its Legendre table by point count, see ``evaluation_matrix``)."""
    element = line_element(order)
    X, W = get_quadrature(RefLine, 2 * order + 3)
    values, gradients = zip(*(element.lbasis(X, i) for i in range(order + 1)))
    return X[0], W, np.array([np.ravel(v) for v in values]), np.array([np.ravel(g)[: X.shape[1]] for g in gradients])


class QuadratureTables:
    """The space's basis at its quadrature points, with the quadrature weights, for assembly
    by array operations.

    ``phi[i]``, ``dphi[i]`` (shape (elements, points)) are the value and d/dxi of the i-th
    local basis function, ``dx`` the weights times the element Jacobian, ``dofs`` the
    global DOF of each local function (shape (local, elements)), ``x`` the quadrature points.
    The same numbers as scikit-fem's basis, from the reference tables and the affine map.
    """

    def __init__(self, space: LayerSpace):
        X, W, values, gradients = reference_tables(space.order)
        left, size = space.nodes[:-1, None], space.element_sizes[:, None]
        self.N = space.N
        self.dofs = space.element_dofs
        self.phi = np.ascontiguousarray(np.broadcast_to(values[:, None, :], (values.shape[0],) + (size.size, X.size)))
        self.dphi = gradients[:, None, :] / size[None]
        self.dx = size * W[None, :]
        self.x = left + size * X[None, :]

    def values(self, dofs) -> tuple[np.ndarray, np.ndarray]:
        """(u, du/dxi) of the FE function with these DOFs at the quadrature points."""
        local = np.asarray(dofs)[self.dofs]
        return np.einsum("ie,ieq->eq", local, self.phi), np.einsum("ie,ieq->eq", local, self.dphi)

    def vector(self, value=None, gradient=None, *, absolute: bool = False) -> np.ndarray:
        """b_i = int (value phi_i + gradient phi_i') dxi for coefficient arrays at the points
        (``absolute``: with |phi_i| and |phi_i'|, the size of each term of a residual)."""
        phi, dphi = (np.abs(self.phi), np.abs(self.dphi)) if absolute else (self.phi, self.dphi)
        local = 0.0
        if value is not None:
            local = local + np.einsum("eq,ieq->ie", value * self.dx, phi)
        if gradient is not None:
            local = local + np.einsum("eq,ieq->ie", gradient * self.dx, dphi)
        return np.bincount(self.dofs.ravel(), np.broadcast_to(local, self.dofs.shape).ravel(), minlength=self.N)

    def element_matrices(self, uv=None, du_v=None, u_dv=None, du_dv=None) -> np.ndarray:
        """A[i, j, e] = int_e (uv phi_j phi_i + du_v phi_j' phi_i + u_dv phi_j phi_i'
        + du_dv phi_j' phi_i') dxi: trial function j, test function i."""
        local = np.zeros((self.phi.shape[0],) * 2 + (self.dofs.shape[1],))
        for coefficient, trial, test in ((uv, self.phi, self.phi), (du_v, self.dphi, self.phi),
                                         (u_dv, self.phi, self.dphi), (du_dv, self.dphi, self.dphi)):
            if coefficient is not None:
                local += np.einsum("ieq,jeq,eq->ije", test, trial, coefficient * self.dx)
        return local


class SparsePattern:
    """Compressed sparse column structure of an operator on ``n_fields`` fields of one space.

    Built once: the COO positions of every element entry of every block (row field a,
    column field b) and the slot each occupies in the CSC data array. ``matrix`` then
    sums element matrices into that array with one ``bincount``.
    """

    def __init__(self, element_dofs: np.ndarray, N: int, n_fields: int):
        n_local, n_elements = element_dofs.shape
        rows = np.broadcast_to(element_dofs[:, None, :], (n_local, n_local, n_elements)).ravel()
        cols = np.broadcast_to(element_dofs[None, :, :], (n_local, n_local, n_elements)).ravel()
        size = n_fields * N
        block_rows = np.concatenate([a * N + rows for a in range(n_fields) for _ in range(n_fields)])
        block_cols = np.concatenate([b * N + cols for _ in range(n_fields) for b in range(n_fields)])
        keys, slots = np.unique(block_cols.astype(np.int64) * size + block_rows, return_inverse=True)
        self.shape = (size, size)
        self.N, self.n_fields = N, n_fields
        self.indices = (keys % size).astype(np.int32)
        self.indptr = np.searchsorted(keys // size, np.arange(size + 1)).astype(np.int32)
        self._keys = keys
        self._slots = slots.reshape(n_fields, n_fields, -1)
        self.nnz = keys.size

    def slot(self, row: int, col: int) -> int:
        """Index in the data array of entry (row, col), which must be in the pattern."""
        return int(np.searchsorted(self._keys, col * self.shape[0] + row))

    def matrix(self, blocks: dict, extra=()) -> sp.csc_matrix:
        """The CSC matrix from element matrices ``blocks[(a, b)]`` (shape (local, local,
        elements), as ``QuadratureTables.element_matrices``) plus single entries
        ``extra`` = [(row, col, value), ...] at positions of the pattern."""
        slots = np.concatenate([self._slots[a, b] for a, b in blocks])
        values = np.concatenate([np.asarray(m).ravel() for m in blocks.values()])
        data = np.bincount(slots, values, minlength=self.nnz)
        for row, col, value in extra:
            data[self.slot(row, col)] += value
        return sp.csc_matrix((data, self.indices, self.indptr), shape=self.shape)
