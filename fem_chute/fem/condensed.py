"""The complete model with the momentum balance condensed pointwise: T is the only field.

In the overburden coordinate the momentum balance F(chi) T = c M xi is
algebraic, so it can be imposed exactly at every quadrature point instead of
being L2-projected: chi_q = F^(-1)(c M xi_q / T_q) (``physics.normal_stress``).
The energy residual and its forms are those of ``forms``; the Jacobian uses the
total derivatives

    da/dT = a_T + a_chi dchi/dT,   db/dT = b_T + b_chi dchi/dT,   dchi/dT = -F/(T F'),

and the same for the base condition's term at the base. Nothing has to resolve the free-
surface density drop, whose thickness vanishes as the flow stops: chi is
exact at each point, and T is smooth there. This is the formulation used to
follow the branch down to the stop (``solvers.hstop``); the two-field mixed
form (``equations``) is the default elsewhere.

The inversion is the costly part of an evaluation. It is done once per state for the
quadrature points and the base together, memoised on the space, and started where T has
hardly changed from the last state's chi carried to the new T and load by its derivatives
(first-order predictor), elsewhere from the inversion's own table, so that each half
(dilute, dense) of an inversion needs one or two evaluations of the rheology.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from ..errors import StressRatioUnattainable
from ..physics.base import BaseState
from ..physics.dual import Dual
from ..physics.parameters import LOCAL_PARAMETERS
from .backend import default_backend, is_compiled
from .equations import LayerForm, LayerParameters
from .forms import (CondensedCoefficients, condensed_point_coefficients, energy_coefficient_change,
                    energy_jacobian_T, energy_mass_derivative, energy_residual)
from .parameter_forms import local_parameter_derivative
from . import polynomials
from .space import LayerSpace

#: derivative directions of the condensed form's base state: d/dT_b (at fixed M), d/dM (at fixed T_b)
_T, _M = np.eye(2)


@dataclass
class CondensedLayerEquations(LayerForm):
    """Residual and exact Jacobian in T alone; chi follows pointwise from the momentum balance.
    ``backend``: 'compiled' or 'reference' (``fem.backend``)."""

    space: LayerSpace
    parameters: LayerParameters
    backend: str = field(default_factory=default_backend)
    _residual_memo: tuple = field(default=(None, None), init=False, repr=False, compare=False)
    #: the derivative direction of M in the base state (``LayerForm._base_term``)
    _MASS = _M

    def __post_init__(self):
        self.n_unknowns = self.space.N
        self.T_slice = slice(0, self.space.N)
        self.xi_q = self.space.tables.x
        self._compiled = is_compiled(self.backend, self.parameters.material)

    def with_parameters(self, **changes) -> "CondensedLayerEquations":
        return CondensedLayerEquations(self.space, self.parameters.with_changes(**changes), self.backend)

    def with_space(self, space: LayerSpace) -> "CondensedLayerEquations":
        return CondensedLayerEquations(space, self.parameters, self.backend)

    def transfer_to(self, x, space: LayerSpace) -> np.ndarray:
        return space.transfer(self.space, x)

    def temperature_dofs(self, x) -> np.ndarray:
        return x

    def from_fields(self, chi, T) -> np.ndarray:
        """Unknowns interpolating T(xi) (chi follows from the momentum balance)."""
        return self.space.interpolate_function(T)

    def quadrature_fields(self, x):
        """(chi, T) at the quadrature points."""
        s = self._state(x)
        return s.chi, s.T

    # -- the density at given temperatures ---------------------------------------------------
    def density(self, xi, T, guess=None):
        """PointDensity at levels xi with temperatures T, and dchi-variable/dT."""
        p = self.parameters
        target = p.c * p.mass * np.asarray(xi) / np.asarray(T)
        d = self.invert_density(target, guess)
        dv_dT = -target / np.asarray(T) * d.dv_dF
        return d, dv_dT

    def fields_at(self, points, x):
        """(chi, T) at arbitrary levels xi."""
        return self.fields_from(lambda dofs: self.space.values_at(dofs, points)[0], x, points)

    def fields_from(self, values, x, points):
        """(chi, T) at levels xi = ``points`` where values(dofs) evaluates an FE function (a table)."""
        points = np.asarray(points, dtype=float)
        T = values(x)
        chi = np.full(points.shape, self.parameters.material.pair.chi_0)
        inside = points > 0
        if np.any(inside):
            chi[inside] = self.density(points[inside], T[inside])[0].chi
        return chi, T

    def density_level_series(self, x, chi_target: float, element: int) -> np.ndarray:
        """Legendre series in the reference coordinate of ``element`` (``fem.polynomials``) whose
        roots are where chi = chi_target there: where F(chi_target) T = c M xi, F(chi_target) T - c M xi
        (F is increasing in chi)."""
        p, space = self.parameters, self.space
        F_target = float(self.rheology(np.array([chi_target])).F.val[0])
        series = F_target * polynomials.element_polynomials(space, x)[element]
        left, size = space.nodes[element], space.element_sizes[element]
        series[0] -= p.c * p.mass * (left + 0.5 * size)        # xi = left + size (s + 1)/2
        series[1] -= p.c * p.mass * 0.5 * size
        return series

    def base_values(self, x):
        """(chi, T) at the base."""
        s = self._state(x)
        return float(s.base.chi), float(s.T_base)

    def top_values(self, x):
        return float(self.parameters.material.pair.chi_0), float(x[self.space.top_dof])

    def base_state(self, x) -> BaseState:
        """The layer's base as the base condition sees it, with total derivatives d/dT_b and d/dM
        along the momentum balance F(chi_b) T_b = c M."""
        return self._base_state(self._state(x))

    def _base_state(self, s: "CondensedState") -> BaseState:
        p, b = self.parameters, s.base
        P_M = p.c * _M          # the base's normal stress is c M
        return BaseState(T=Dual(s.T_base, _T), chi=Dual(b.chi, b.chi_T * _T + b.chi_P * P_M),
                         phi=Dual(b.phi, b.phi_T * _T + b.phi_P * P_M), K=Dual(b.K, b.K_T * _T + b.K_P * P_M),
                         shear_stress=Dual(p.base_shear_stress, p.tan_theta * P_M), material=p.material)

    # -- Newton interface ------------------------------------------------------------------------
    def admissible(self, x) -> bool:
        """T finite and positive at vertices and quadrature points, and a density carrying the
        load at each quadrature point and the base (kept for the residual and Jacobian)."""
        if not (np.all(np.isfinite(x)) and np.all(x[self.space.vertex_dofs] > 0)):
            return False
        if self._compiled:           # the kernel has T at the quadrature points
            try:
                return bool(self._state(x).T_min > 0)
            except StressRatioUnattainable:
                return False
        if not np.all(self.space.tables.values(x)[0] > 0):
            return False
        return self._evaluable(x)

    def scale(self, x) -> np.ndarray:
        """|T| at vertex/Lagrange DOFs; the element's vertex size for hierarchical bubbles."""
        s = np.abs(x).copy()
        if self.space.order > 2:
            dofs = self.space.element_dofs
            s[dofs[2:]] = 0.5 * (s[dofs[0]] + s[dofs[1]])[None, :]
        return s

    def _state(self, x) -> "CondensedState":
        """The coefficients at the quadrature points and the base (memoised on the space);
        compiled: the volume terms at x (``fem.kernels.CondensedVolume``), which depend on M."""
        p = self.parameters
        if self._compiled:
            from .kernels import condensed_state

            return self.space.memo(("condensed, compiled", p.material, p.tan_theta, p.mass, x.tobytes()),
                                   lambda: condensed_state(self.space, p, x))
        return self.space.memo(("condensed", p.material, p.tan_theta, p.c * p.mass, x.tobytes()),
                               lambda: self._evaluate(x))

    def _evaluate(self, x) -> "CondensedState":
        p, tables, i = self.parameters, self.space.tables, self.space.base_dof
        T_q, dT_q = tables.values(x)
        T = np.append(T_q.ravel(), x[i])
        P = p.c * p.mass * np.append(tables.x.ravel(), 1.0)
        latest = self.space.latest.get(("condensed", p.material, p.tan_theta))
        guess = None
        if latest is not None and latest.T.size == T.size:
            # the predictor's error grows like the square of the change; beyond 1e-5 relative
            # the inversion's own start (a table of F^-1, within ~3e-10) is better (NaN: not usable)
            near = np.abs(T - latest.T) <= 1e-5 * T
            guess = np.where(near, latest.chi + latest.chi_T * (T - latest.T) + latest.chi_P * (P - latest.P), np.nan)
        both = condensed_point_coefficients(p.material, p.tan_theta, P, T, guess)
        self.space.latest[("condensed", p.material, p.tan_theta)] = _Latest(T, P, both.chi, both.chi_T, both.chi_P)
        shape = T_q.shape
        quadrature = CondensedCoefficients(**{f.name: getattr(both, f.name)[:-1].reshape(shape)
                                              for f in fields(CondensedCoefficients)})
        base = CondensedCoefficients(**{f.name: float(getattr(both, f.name)[-1]) for f in fields(CondensedCoefficients)})
        return CondensedState(T_q, dT_q, quadrature, base, float(x[i]))

    def residual(self, x) -> np.ndarray:
        key = x.tobytes()
        if self._residual_memo[0] != key:
            s, p = self._state(x), self.parameters
            if self._compiled:
                r = s.residual.copy()
            else:
                r = self.space.tables.vector(*energy_residual(s.coefficients.a, s.coefficients.b, s.dT, p.mass, 0.0))
            r[self.space.base_dof] += self._base_term(s).val
            self._residual_memo = (key, r)
        return self._residual_memo[1].copy()

    def linearize(self, x):
        s, p, i = self._state(x), self.parameters, self.space.base_dof
        base = [(i, i, self._base_term(s).der[0])]
        if self._compiled:
            return self.residual(x), s.jacobian.with_entries(base)
        c = s.coefficients
        local = self.space.tables.element_matrices(**energy_jacobian_T(c.a, c.a_T, c.b_T, s.dT, p.mass))
        return self.residual(x), self.space.pattern(1).matrix({(0, 0): local}, base)

    def parameter_derivative(self, x, name: str) -> np.ndarray:
        """d residual / d parameter at fixed T: 'mass' (chi follows), a parameter of the base condition,
        or of the rheology ('e_n', 'e_t', 'tan_theta': ``fem.parameter_forms``)."""
        if name in LOCAL_PARAMETERS:
            return local_parameter_derivative(self, x, name, condensed=True)
        s, p, i = self._state(x), self.parameters, self.space.base_dof
        tables = self.space.tables
        if name == "mass":
            if self._compiled:
                d = s.mass_derivative.copy()
            else:
                c = s.coefficients
                d = tables.vector(*energy_mass_derivative(c.a, s.dT, p.mass))
                # the coefficients depend on M through chi: F = c M xi / T
                load_rate = p.c * tables.x
                through = energy_coefficient_change(c.a_P * load_rate, c.b_P * load_rate, s.dT, p.mass)
                d += tables.vector(through["uv"], through["u_dv"])
            d[i] += self._base_term(s).der[1]
            return d
        d = np.zeros(self.space.N)
        d[i] = p.base.flux_parameter_derivative(self._base_state(s), name) / p.mass
        return d


@dataclass(frozen=True)
class CondensedState:
    """T, dT/dxi and the coefficients at the quadrature points; the coefficients and T at the base."""

    T: np.ndarray
    dT: np.ndarray
    coefficients: CondensedCoefficients
    base: CondensedCoefficients
    T_base: float

    @property
    def chi(self) -> np.ndarray:
        return self.coefficients.chi


@dataclass(frozen=True)
class _Latest:
    """The last evaluated state on a space: the start of the next density inversion."""

    T: np.ndarray
    P: np.ndarray
    chi: np.ndarray
    chi_T: np.ndarray
    chi_P: np.ndarray
