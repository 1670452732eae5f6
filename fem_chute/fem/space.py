"""Finite element spaces on the layer mesh: Lagrange P1, P2, or hierarchical Pp (p >= 3)."""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse as sp
from skfem import Basis, ElementLineP1, ElementLineP2, ElementLinePp, MeshLine

from ..errors import InvalidInputError


def line_element(order: int):
    """The scikit-fem element of polynomial degree ``order`` on a line."""
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1 or order > 10:
        raise InvalidInputError(f"element order must be an integer in [1, 10], got {order!r}")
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
        self.basis = Basis(mesh, self.element, intorder=2 * self.order + 3)
        self.N = self.basis.N
        self.base_dof = int(np.atleast_1d(self.basis.get_dofs("base").nodal["u"])[0])
        self.top_dof = int(np.atleast_1d(self.basis.get_dofs("top").nodal["u"])[0])
        self.vertex_dofs = self.basis.nodal_dofs[0]

    @cached_property
    def nodes(self) -> np.ndarray:
        return np.append(self.mesh.p[0, self.mesh.t[0]], self.mesh.p[0, self.mesh.t[1, -1]])

    @cached_property
    def element_sizes(self) -> np.ndarray:
        return np.diff(self.nodes)

    @cached_property
    def integrals(self) -> np.ndarray:
        """int_0^1 phi_i dxi for every basis function (so integrals @ dofs = int u dxi)."""
        from skfem import LinearForm

        return LinearForm(lambda v, w: v).assemble(self.basis)

    @property
    def n_elements(self) -> int:
        return self.mesh.t.shape[1]

    def interpolate(self, dofs):
        return self.basis.interpolate(dofs)

    def interpolate_function(self, function) -> np.ndarray:
        """DOFs of the interpolant of a vectorised f(xi): nodal for P1/P2; for the
        hierarchical Pp, vertex values with zero bubbles (piecewise linear). Either
        keeps bounds such as T > 0 that hold at the nodes."""
        if self.order <= 2:
            return np.asarray(function(self.basis.doflocs[0]), dtype=float)
        dofs = np.zeros(self.N)
        dofs[self.vertex_dofs] = function(self.mesh.p[0])
        return dofs

    def transfer(self, other: "LayerSpace", dofs) -> np.ndarray:
        """Represent an FE function of ``other`` in this space: exact when the spaces are
        nested (refined mesh, same or higher order), L2 projection otherwise."""
        X = self.basis.mapping.F(self.basis.X)[0]
        values = other.evaluation_matrix(X.ravel()) @ dofs
        return self.basis.project(values.reshape(X.shape))

    def evaluation_matrix(self, points, derivative: bool = False) -> sp.csr_matrix:
        """Sparse matrix E with (E @ dofs)[i] = u(points[i]) (or du/dxi).

        Written here because scikit-fem's ``probes`` fails for ElementLinePp
        (a broadcasting error in ``gbasis``, scikit-fem 12.0.x). A fresh element
        is used because ElementLinePp.lbasis caches its Legendre table keyed on
        the number of points only, so a shared instance returns stale values.
        Points are clipped to [0, 1]; an interior vertex belongs to the element
        on its right.
        """
        x = np.clip(np.atleast_1d(np.asarray(points, dtype=float)), 0.0, 1.0)
        nodes = self.nodes
        element = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, self.n_elements - 1)
        h = nodes[element + 1] - nodes[element]
        X = ((x - nodes[element]) / h)[None, :]
        dofs = self.basis.element_dofs[:, element]
        element_type = line_element(self.order)
        rows, cols, vals = [], [], []
        for i in range(dofs.shape[0]):
            value, grad = element_type.lbasis(X, i)
            local = np.ravel(grad)[: x.size] / h if derivative else np.ravel(value)
            rows.append(np.arange(x.size))
            cols.append(dofs[i])
            vals.append(local)
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(x.size, self.N))

    def project(self, function) -> np.ndarray:
        """L2 projection of a vectorised callable f(xi) onto the space."""
        return self.basis.project(lambda x: function(x[0]))

    def sampler(self, per_element: int | None = None) -> "Sampler":
        """Evaluation of FE functions at ``per_element`` equally spaced points per element."""
        return Sampler(self, self.order if per_element is None else per_element)


class Sampler:
    """Values and derivatives of FE functions at fixed reference points of every element.

    Points are the vertices plus equally spaced interior points, sorted, with
    the final vertex evaluated from the last element.
    """

    def __init__(self, space: LayerSpace, per_element: int):
        fractions = np.linspace(0.0, 1.0, per_element + 1)
        # a fresh element: ElementLinePp caches basis values by point count only
        self.basis = Basis(space.mesh, line_element(space.order),
                           quadrature=(fractions[None, :], np.ones_like(fractions)))
        self.k = per_element
        x = self.basis.mapping.F(self.basis.X)[0]
        self.points = np.append(x[:, :-1].ravel(), x[-1, -1])

    def _flatten(self, array):
        return np.append(array[:, :-1].ravel(), array[-1, -1])

    def values(self, dofs) -> np.ndarray:
        return self._flatten(np.asarray(self.basis.interpolate(dofs)))

    def gradients(self, dofs) -> np.ndarray:
        """d/dxi; at interior vertices the value from the element on the right."""
        return self._flatten(self.basis.interpolate(dofs).grad[0])
