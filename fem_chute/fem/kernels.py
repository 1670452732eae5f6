"""Compiled (numba) volume terms of the discrete complete model, in banded storage.

One call evaluates at a state, over every element and quadrature point of a space, the
fields, the pointwise physics (``physics.compiled``) and the volume integrals (the integrals
over the elements) of the residual, of its exact Jacobian (``fem.banded`` storage) and of its
derivative in the hold-up M:

* mixed formulation (``equations.LayerEquations``, x = [chi, T]): the coefficients of
  ``forms.coefficients_of`` and the integrands of ``forms.momentum_residual``,
  ``energy_residual``, ``momentum_jacobian_chi``, ``momentum_jacobian_T``,
  ``energy_coefficient_change`` (in chi), ``energy_jacobian_T`` and ``energy_mass_derivative``;
* condensed formulation (``condensed.CondensedLayerEquations``, x = T): chi from the
  density inversion at every point (started from the space's last state carried to the new
  T and load, as the reference), the coefficients of ``forms.condensed_point_coefficients``,
  the energy integrands, and d/dM with the coefficients' change through chi.

They are those forms written out at one point (the reference path evaluates the same
forms as numpy arrays; ``tests/test_kernels.py`` compares both). The base condition is not a
volume term: the equations add it at the base DOF as on the reference path, from the base
point's coefficients that the kernels return.

The space's public numbering is used for x and the residual vectors; the Jacobian is stored
in the element-ordered, field-interleaved numbering of ``fem.banded``. Importing this
module imports numba; the equations import it on their first compiled evaluation.

numba's on-disk cache is invalidated by a change of the function's own file only (numba issue
1833), and these kernels compile ``physics.compiled`` into themselves: after editing that module,
delete ``fem_chute/fem/__pycache__/kernels.*.nbi`` (or run with a fresh ``NUMBA_CACHE_DIR``), or
the kernels keep the old pointwise physics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..physics import compiled as physics_kernels
from ..physics.compiled import CHI, F, K, NO_REAL_ROOT, OK, PHI, S, WIDTH, evaluate_points, invert_points, jit
from .banded import BandedJacobian, band_layout
from .space import reference_tables


@jit
def _fields(x, offset, dofs, values, gradients, nodes, out_u, out_du):
    """u and du/dxi at every quadrature point (row-major over elements) of the FE function
    x[offset + dofs]."""
    n_local, elements = dofs.shape
    points = values.shape[1]
    for e in range(elements):
        h = nodes[e + 1] - nodes[e]
        for q in range(points):
            u = 0.0
            du = 0.0
            for i in range(n_local):
                coefficient = x[offset + dofs[i, e]]
                u += coefficient * values[i, q]
                du += coefficient * (gradients[i, q] / h)
            out_u[e * points + q] = u
            out_du[e * points + q] = du


@jit
def _points(dofs, points, nodes, out_xi):
    """xi at every quadrature point (element-major), as ``space.QuadratureTables.x``."""
    n_points = points.size
    for e in range(dofs.shape[1]):
        for q in range(n_points):
            out_xi[e * n_points + q] = nodes[e] + (nodes[e + 1] - nodes[e]) * points[q]


@jit
def assemble(dofs, positions, N, values, gradients, weights, nodes, linear, bilinear, present, upper, lower):
    """Vectors of linear forms and the band of a bilinear one from their integrand coefficients at the
    quadrature points, as ``space.QuadratureTables.vector`` / ``element_matrices`` and
    ``space.SparsePattern.matrix``:

    * ``linear`` (forms, fields, 2, points, elements): the value and gradient coefficients of each
      form's part on each field, int (value v + gradient v') dxi -> vectors (forms, fields N) in the
      public numbering;
    * ``bilinear`` (fields, fields, 3, points, elements): for each block (test field, trial field)
      the coefficients of int (uv u v + u_dv u v' + du_dv u' v') dxi, the terms flagged in
      ``present`` (fields, fields, 3) -> band storage by columns (``fem.banded``) of the
      fields-interleaved element order.

    The element index runs innermost, so that the sums over quadrature points are long loops
    over all elements at once.
    """
    n_local, elements = dofs.shape
    n_points = values.shape[1]
    n_forms, n_fields = linear.shape[0], linear.shape[1]
    h = np.empty(elements)
    for e in range(elements):
        h[e] = nodes[e + 1] - nodes[e]
    local_vectors = np.zeros((n_forms, n_fields, n_local, elements))
    blocks = np.zeros((n_fields, n_fields, n_local, n_local, elements))
    scaled = np.empty(elements)
    for q in range(n_points):
        for form in range(n_forms):
            for field in range(n_fields):
                for term in range(2):                   # value v, gradient v'
                    for e in range(elements):
                        scaled[e] = linear[form, field, term, q, e] * (h[e] * weights[q])
                        if term == 1:
                            scaled[e] = scaled[e] / h[e]
                    for i in range(n_local):
                        test = values[i, q] if term == 0 else gradients[i, q]
                        local = local_vectors[form, field, i]
                        for e in range(elements):
                            local[e] += scaled[e] * test
        for test_field in range(n_fields):
            for trial_field in range(n_fields):
                for term in range(3):                   # u v, u v', u' v'
                    if not present[test_field, trial_field, term]:
                        continue
                    for e in range(elements):
                        scaled[e] = bilinear[test_field, trial_field, term, q, e] * (h[e] * weights[q])
                        if term > 0:
                            scaled[e] = scaled[e] / h[e]
                        if term > 1:
                            scaled[e] = scaled[e] / h[e]
                    for i in range(n_local):
                        test = values[i, q] if term == 0 else gradients[i, q]
                        for j in range(n_local):
                            product = test * (gradients[j, q] if term == 2 else values[j, q])
                            block = blocks[test_field, trial_field, i, j]
                            for e in range(elements):
                                block[e] += scaled[e] * product
    vectors = np.zeros((n_forms, n_fields * N))
    band = np.zeros((n_fields * N, upper + lower + 1))
    for e in range(elements):
        for i in range(n_local):
            for form in range(n_forms):
                for field in range(n_fields):
                    vectors[form, field * N + dofs[i, e]] += local_vectors[form, field, i, e]
        for test_field in range(n_fields):
            for trial_field in range(n_fields):
                for i in range(n_local):
                    row = n_fields * positions[i, e] + test_field
                    for j in range(n_local):
                        column = n_fields * positions[j, e] + trial_field
                        band[column, upper + row - column] += blocks[test_field, trial_field, i, j, e]
    return vectors, band


#: the terms (uv, u_dv, du_dv) of each Jacobian block: mixed (momentum, energy) x (chi, T), condensed
MIXED_TERMS = np.array([[[True, False, False], [True, False, False]], [[True, True, False], [True, True, True]]])
CONDENSED_TERMS = np.array([[[True, True, True]]])


@jit
def mixed_volume(x, dofs, positions, values, gradients, weights, points, nodes, present, coefficients, constants,
                 functions, pair_parameters, load_scale, c, mass, source_momentum, source_energy, base_dof, upper,
                 lower):
    """The mixed formulation's volume terms at x = [chi, T]: (status, index, discriminant,
    residual, band, d residual/dM, (K_phi, dK_phi/dchi, phi, dphi/dchi) at the base, (min T, min chi) at the
    quadrature points). status NO_REAL_ROOT: no real root of (3.6) at point ``index``
    (quadrature points in element-major order, then the base vertex)."""
    physics = physics_kernels.physics(coefficients, constants, functions, pair_parameters)
    N = x.size // 2
    n = dofs.shape[1] * values.shape[1] + 1
    chi, d_chi, T, dT, xi = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    _fields(x, 0, dofs, values, gradients, nodes, chi, d_chi)
    _fields(x, N, dofs, values, gradients, nodes, T, dT)
    _points(dofs, points, nodes, xi)
    chi[n - 1], T[n - 1], dT[n - 1], xi[n - 1] = x[base_dof], x[N + base_dof], 0.0, 1.0
    minima = np.array([np.min(T[:n - 1]), np.min(chi[:n - 1])])
    state = np.empty((n, WIDTH))
    first, disc = evaluate_points(physics, chi, np.zeros(n, dtype=np.bool_), state)
    if first >= 0:
        return (NO_REAL_ROOT, first, disc, np.zeros(2 * N), np.zeros((2 * N, upper + lower + 1)), np.zeros(2 * N),
                np.zeros(4), minima)
    M2, M3 = mass**2, mass**3
    n_points, elements = values.shape[1], dofs.shape[1]
    linear = np.zeros((2, 2, 2, n_points, elements))    # (residual, d/dM) x (momentum, energy) x (value, gradient)
    bilinear = np.zeros((2, 2, 3, n_points, elements))  # (momentum, energy) x (chi, T) x (uv, u_dv, du_dv)
    for k in range(n - 1):
        e, q = k // n_points, k % n_points
        r = state[k]
        sqrt_T = np.sqrt(T[k])
        K_phi, d_K_phi = r[K] * r[PHI], r[K + 1] * r[PHI] + r[K] * r[PHI + 1]
        S_phi = r[S] / r[PHI]
        d_S_phi = (r[S + 1] - S_phi * r[PHI + 1]) / r[PHI]
        a, a_chi, a_T = K_phi * sqrt_T, d_K_phi * sqrt_T, 0.5 * K_phi / sqrt_T
        b, b_chi, b_T = S_phi * T[k] * sqrt_T, d_S_phi * T[k] * sqrt_T, 1.5 * S_phi * sqrt_T
        linear[0, 0, 0, q, e] = r[F] * T[k] - load_scale * xi[k] - source_momentum[e, q]
        linear[0, 1, 0, q, e], linear[0, 1, 1, q, e] = -(b + source_energy[e, q]), a * dT[k] / M2
        linear[1, 0, 0, q, e], linear[1, 1, 1, q, e] = -c * xi[k], -2.0 * a * dT[k] / M3
        bilinear[0, 0, 0, q, e], bilinear[0, 1, 0, q, e] = r[F + 1] * T[k], r[F]
        bilinear[1, 0, 0, q, e], bilinear[1, 0, 1, q, e] = -b_chi, a_chi * dT[k] / M2
        bilinear[1, 1, 0, q, e], bilinear[1, 1, 1, q, e], bilinear[1, 1, 2, q, e] = -b_T, a_T * dT[k] / M2, a / M2
    vectors, band = assemble(dofs, positions, N, values, gradients, weights, nodes, linear, bilinear, present, upper,
                             lower)
    base = np.array([state[n - 1, K], state[n - 1, K + 1], state[n - 1, PHI], state[n - 1, PHI + 1]])
    return OK, 0, 0.0, vectors[0], band, vectors[1], base, minima


@jit
def condensed_volume(x, dofs, positions, values, gradients, weights, points, nodes, present, coefficients, constants,
                     functions, pair_parameters, ends, dilute_table, dense_table, load_scale, c, mass, base_dof, upper,
                     lower, latest, taylor_step):
    """The condensed formulation's volume terms at x = T: (status, index, value, residual, band,
    d residual/dM, (K_phi, chi, phi and each one's d/dT and d/dP) at the base, chi at the quadrature
    points, the new ``latest`` (rows T, P, chi, dchi/dT, dchi/dP at every point), min T at the
    quadrature points). ``latest``: the last state on the space (rows as returned; no rows:
    none), whose chi carried to the new T and P to first order starts the inversion where T
    changed by at most 1e-5 relative. status: as ``physics.compiled.invert_points``."""
    physics = physics_kernels.physics(coefficients, constants, functions, pair_parameters)
    table = physics_kernels.start_table(ends, dilute_table, dense_table)
    N = x.size
    n = dofs.shape[1] * values.shape[1] + 1
    new = np.empty((5, n))                        # T, P, chi, dchi/dT, dchi/dP
    T, P, dT, xi = new[0], new[1], np.empty(n), np.empty(n)
    _fields(x, 0, dofs, values, gradients, nodes, T, dT)
    _points(dofs, points, nodes, xi)
    T[n - 1], dT[n - 1], xi[n - 1] = x[base_dof], 0.0, 1.0
    for k in range(n):
        P[k] = load_scale * xi[k]
    targets, guesses = P / T, np.full(n, np.nan)
    if latest.shape[1] == n:
        for k in range(n):
            if abs(T[k] - latest[0, k]) <= 1e-5 * T[k]:
                guesses[k] = latest[2, k] + latest[3, k] * (T[k] - latest[0, k]) + latest[4, k] * (P[k] - latest[1, k])
    state = np.empty((n, WIDTH))
    status, index, value = invert_points(physics, table, targets, guesses, taylor_step, state)
    T_min = np.min(T[:n - 1])
    if status != OK:
        return (status, index, value, np.zeros(N), np.zeros((N, upper + lower + 1)), np.zeros(N), np.zeros(9),
                new[2, :n - 1], new, T_min)
    M2, M3 = mass**2, mass**3
    n_points, elements = values.shape[1], dofs.shape[1]
    linear = np.zeros((2, 1, 2, n_points, elements))    # (residual, d/dM) x energy x (value, gradient)
    bilinear = np.zeros((1, 1, 3, n_points, elements))  # (uv, u_dv, du_dv)
    base = np.empty(9)
    for k in range(n):
        e, q = k // n_points, k % n_points
        r = state[k]
        dv_dF = 1.0 / r[F + 1]
        dv_dT, dv_dP = -targets[k] / T[k] * dv_dF, dv_dF / T[k]
        sqrt_T = np.sqrt(T[k])
        K_phi, d_K_phi = r[K] * r[PHI], r[K + 1] * r[PHI] + r[K] * r[PHI + 1]
        S_phi = r[S] / r[PHI]
        d_S_phi = (r[S + 1] - S_phi * r[PHI + 1]) / r[PHI]
        a, b = K_phi * sqrt_T, S_phi * T[k] * sqrt_T
        a_T, a_P = 0.5 * a / T[k] + d_K_phi * dv_dT * sqrt_T, d_K_phi * dv_dP * sqrt_T
        b_T, b_P = 1.5 * b / T[k] + d_S_phi * dv_dT * T[k] * sqrt_T, d_S_phi * dv_dP * T[k] * sqrt_T
        new[2, k], new[3, k], new[4, k] = r[2], r[3] * dv_dT, r[3] * dv_dP
        if k == n - 1:
            for j, field in enumerate((K, CHI, PHI)):
                base[3 * j], base[3 * j + 1], base[3 * j + 2] = r[field], r[field + 1] * dv_dT, r[field + 1] * dv_dP
            break
        load_rate = c * xi[k]
        linear[0, 0, 0, q, e], linear[0, 0, 1, q, e] = -(b + 0.0), a * dT[k] / M2
        linear[1, 0, 0, q, e] = -(b_P * load_rate)
        linear[1, 0, 1, q, e] = -2.0 * a * dT[k] / M3 + a_P * load_rate * dT[k] / M2
        bilinear[0, 0, 0, q, e], bilinear[0, 0, 1, q, e], bilinear[0, 0, 2, q, e] = -b_T, a_T * dT[k] / M2, a / M2
    vectors, band = assemble(dofs, positions, N, values, gradients, weights, nodes, linear, bilinear, present, upper,
                             lower)
    return OK, 0, 0.0, vectors[0], band, vectors[1], base, new[2, :n - 1], new, T_min


# -- the Python side: arguments built once per space, states -------------------------------------------------
@dataclass(frozen=True)
class MixedVolume:
    """The mixed formulation's volume terms at a state, and what the base condition and the
    admissibility test need (the names of ``equations.QuadratureState``)."""

    residual: np.ndarray
    jacobian: BandedJacobian
    mass_derivative: np.ndarray
    base: "MixedBasePoint"
    chi_base: float
    T_base: float
    T_min: float
    chi_min: float


@dataclass(frozen=True)
class MixedBasePoint:
    """The base condition's coefficients at the base (the names of ``forms.PointCoefficients``)."""

    K: float
    K_chi: float
    phi: float
    phi_chi: float


@dataclass(frozen=True)
class BasePoint:
    """The condensed coefficients at the base (the names of ``forms.CondensedCoefficients``):
    K_phi, chi and phi with their total derivatives at fixed P (``_T``) and at fixed T (``_P``)."""

    K: float
    K_T: float
    K_P: float
    chi: float
    chi_T: float
    chi_P: float
    phi: float
    phi_T: float
    phi_P: float


@dataclass(frozen=True)
class CondensedVolume:
    """The condensed formulation's volume terms at a state, with chi and T at the quadrature
    points and the base point (the names of ``condensed.CondensedState``)."""

    residual: np.ndarray
    jacobian: BandedJacobian
    mass_derivative: np.ndarray
    chi: np.ndarray
    T: np.ndarray
    base: BasePoint
    T_base: float
    T_min: float


class _Terms:
    """The constant arguments of a kernel on a space, for a material and inclination."""

    def __init__(self, space, material, tan_theta: float, n_fields: int):
        X, W, values, gradients = reference_tables(space.order)
        self.layout = band_layout(space, n_fields)
        self.space, self.material, self.tan_theta = space, material, tan_theta
        self.shape = space.tables.x.shape
        self.geometry = (space.element_dofs, self.layout.positions, np.ascontiguousarray(values),
                         np.ascontiguousarray(gradients), np.ascontiguousarray(W), np.ascontiguousarray(X),
                         np.ascontiguousarray(space.nodes), MIXED_TERMS if n_fields == 2 else CONDENSED_TERMS)
        self.physics = physics_kernels.physics_of(material, tan_theta)


def _terms(kind, space, material, tan_theta: float, n_fields: int) -> _Terms:
    store = space.__dict__.setdefault("_compiled_terms", {})
    key = (kind, material, tan_theta)
    if key not in store:
        store[key] = _Terms(space, material, tan_theta, n_fields)
    return store[key]


def mixed_state(space, parameters, x, source_momentum, source_energy) -> MixedVolume:
    """The compiled :class:`MixedVolume` of ``equations.LayerEquations`` at x; raises
    StressRatioUnattainable where the reference path does (no real root of (3.6))."""
    p = parameters
    terms = _terms("mixed", space, p.material, p.tan_theta, 2)
    layout = terms.layout
    status, index, value, residual, band, mass_derivative, base, minima = mixed_volume(
        x, *terms.geometry, *terms.physics, p.c * p.mass, p.c, p.mass, source_momentum, source_energy,
        space.base_dof, layout.upper, layout.lower)
    physics_kernels.raise_for(status, index, value, p.tan_theta)
    return MixedVolume(residual, BandedJacobian(layout, band), mass_derivative, MixedBasePoint(*map(float, base)),
                       float(x[space.base_dof]), float(x[space.N + space.base_dof]), float(minima[0]),
                       float(minima[1]))


_NO_LATEST = np.empty((5, 0))


def condensed_state(space, parameters, x) -> CondensedVolume:
    """The compiled :class:`CondensedVolume` of ``condensed.CondensedLayerEquations`` at T = x,
    started from and recorded as the space's latest state (``space.latest``, as the reference);
    raises StressRatioUnattainable where no density carries the load at some point."""
    from ..physics import normal_stress

    p = parameters
    terms = _terms("condensed", space, p.material, p.tan_theta, 1)
    layout = terms.layout
    key = ("condensed, compiled", p.material, p.tan_theta)
    latest = space.latest.get(key, _NO_LATEST)
    status, index, value, residual, band, mass_derivative, base, chi, new, T_min = condensed_volume(
        x, *terms.geometry, *terms.physics, *physics_kernels.start_table_of(p.material, p.tan_theta),
        p.c * p.mass, p.c, p.mass, space.base_dof, layout.upper, layout.lower, latest, normal_stress.TAYLOR_STEP)
    physics_kernels.raise_for(status, index, value, p.tan_theta)
    space.latest[key] = new
    return CondensedVolume(residual, BandedJacobian(layout, band), mass_derivative, chi.reshape(terms.shape),
                           new[0, :-1].reshape(terms.shape), BasePoint(*map(float, base)), float(x[space.base_dof]),
                           float(T_min))
