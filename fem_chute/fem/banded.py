"""Banded storage of the Jacobians of a layer space.

The space numbers its DOFs as scikit-fem does (vertices first, then each element's interior
functions; fields stacked: x = [field 0, field 1]), in which an operator is not banded. In
the element order instead - each element's left vertex, its interior functions, then the
next element - with the fields interleaved at every DOF, the functions of one element occupy
n_fields (p + 1) consecutive unknowns, so every Jacobian of the space is banded with
half-bandwidths n_fields (p + 1) - 1. :class:`BandLayout` is that numbering (the space's
public numbering is unchanged: it is used only inside the storage and the banded solve);
:class:`BandedJacobian` holds a matrix in LAPACK's band storage in it, column by column
(``data[j, upper + i - j] = A[i, j]``, i, j in the band numbering: the transpose of LAPACK's
``ab``, so that ``data.T`` is ``ab`` in Fortran order), which ``solvers.banded`` factorises
with LAPACK gbtrf/gbtrs without a copy.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse as sp


class BandLayout:
    """The element-ordered, field-interleaved numbering of ``n_fields`` fields on a space."""

    def __init__(self, space, n_fields: int):
        p, elements = space.order, np.arange(space.n_elements)
        position = np.empty(space.N, dtype=np.int64)
        dofs = space.element_dofs
        position[dofs[0]] = p * elements
        position[dofs[1]] = p * elements + p
        for k in range(2, p + 1):
            position[dofs[k]] = p * elements + k - 1
        #: the band position of each local function of each element, shape (p + 1, elements)
        self.positions = np.ascontiguousarray(position[dofs])
        self.n_fields = n_fields
        self.n = n_fields * space.N
        #: band index of every unknown (public numbering f N + dof) and its inverse
        self.band_of = (n_fields * position[None, :] + np.arange(n_fields)[:, None]).ravel()
        self.order = np.argsort(self.band_of)
        self.lower = self.upper = n_fields * (p + 1) - 1

    @property
    def rows(self) -> int:
        """Rows of the compact band storage, lower + upper + 1."""
        return self.lower + self.upper + 1

    @cached_property
    def _coordinates(self):
        """(storage row, column) of every in-range band slot and its public (row, column)."""
        k, j = np.meshgrid(np.arange(self.rows), np.arange(self.n), indexing="ij")
        i = j + k - self.upper
        inside = (i >= 0) & (i < self.n)
        return k[inside], j[inside], self.order[i[inside]], self.order[j[inside]]


def band_layout(space, n_fields: int) -> BandLayout:
    """The band layout of ``n_fields`` fields on ``space`` (built once per space)."""
    layouts = space.__dict__.setdefault("_band_layouts", {})
    if n_fields not in layouts:
        layouts[n_fields] = BandLayout(space, n_fields)
    return layouts[n_fields]


class BandedJacobian:
    """A matrix on a :class:`BandLayout`, in LAPACK band storage by columns (``data``, shape
    (n, lower + upper + 1)); rows and columns addressed in the space's public numbering."""

    def __init__(self, layout: BandLayout, data: np.ndarray):
        if data.shape != (layout.n, layout.rows):
            raise ValueError(f"band storage of shape {data.shape}, expected {(layout.n, layout.rows)}")
        self.layout, self.data = layout, data
        self.shape = (layout.n, layout.n)

    @classmethod
    def from_element_matrices(cls, layout: BandLayout, local: np.ndarray) -> "BandedJacobian":
        """The one-field operator assembled from element matrices ``local[i, j, e]`` (test function
        i, trial function j, as ``fem.space.QuadratureTables.element_matrices``)."""
        if layout.n_fields != 1:
            raise ValueError("element matrices of one field need a one-field layout")
        rows = np.broadcast_to(layout.positions[:, None, :], local.shape).ravel()
        cols = np.broadcast_to(layout.positions[None, :, :], local.shape).ravel()
        data = np.zeros(layout.n * layout.rows)
        np.add.at(data, cols * layout.rows + layout.upper + rows - cols, np.ravel(local))
        return cls(layout, data.reshape(layout.n, layout.rows))

    def with_entries(self, entries) -> "BandedJacobian":
        """A copy with single entries [(row, col, value), ...] added (public numbering), which
        must lie in the band (e.g. the base condition's couplings at the base DOF)."""
        data = self.data.copy()
        for row, col, value in entries:
            i, j = self.layout.band_of[row], self.layout.band_of[col]
            k = self.layout.upper + i - j
            if not 0 <= k < self.layout.rows:
                raise ValueError(f"entry ({row}, {col}) lies outside the band")
            data[j, k] += value
        return BandedJacobian(self.layout, data)

    def scaled_product(self, scale):
        """v -> (A diag(scale)) v in the public numbering, as a function (the band as scipy's
        DIA matrix, whose diagonals are LAPACK's storage rows)."""
        layout = self.layout
        dia = sp.dia_matrix(((self.data * scale[layout.order][:, None]).T, layout.upper - np.arange(layout.rows)),
                            shape=self.shape)

        def product(v):
            y = np.empty(layout.n)
            y[layout.order] = dia @ v[layout.order]
            return y

        return product

    def tocsc(self) -> sp.csc_matrix:
        """The same matrix in the public numbering, compressed sparse column."""
        k, j, rows, cols = self.layout._coordinates
        matrix = sp.csc_matrix((self.data[j, k], (rows, cols)), shape=self.shape)
        matrix.eliminate_zeros()
        return matrix

    def toarray(self) -> np.ndarray:
        return self.tocsc().toarray()

    def __matmul__(self, other):
        return self.tocsc() @ other
