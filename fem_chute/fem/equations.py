"""The discrete complete-model equations: residual, exact Jacobian, parameter derivatives.

The unknown vector is x = [chi_dofs, T_dofs] on a :class:`LayerSpace` of [0, 1]
(xi = m/M). See ``forms`` for the weak formulation.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..errors import StressRatioUnattainable
from ..physics.base import BaseCondition, BaseState, as_base
from ..physics.constitutive import rheology, stress_ratio_discriminant
from ..physics.dual import Dual
from ..physics.material import Material
from ..physics.parameters import LOCAL_PARAMETERS
from ..physics.normal_stress import PointDensity, density_for_normal_stress
from .backend import default_backend, is_compiled
from .forms import (PointCoefficients, base_term, energy_coefficient_change, energy_jacobian_T,
                    energy_mass_derivative, energy_residual, momentum_jacobian_T, momentum_jacobian_chi,
                    momentum_residual, point_coefficients)
from .parameter_forms import local_parameter_derivative
from . import polynomials
from .space import LayerSpace

#: derivative directions of the mixed form's base state: d/dchi_b, d/dT_b, d/dM
_CHI, _T, _M = np.eye(3)


@dataclass(frozen=True)
class LayerParameters:
    """Parameters of one layer: material, inclination, hold-up M (solid volume per area, d) and the
    base condition (``physics.base``; a number is beta d of a Robin base).

    The layer's continuation parameters are ``mass`` and the base condition's own (Robin:
    ``beta``), read as attributes and changed by name through :meth:`with_changes`.
    """

    material: Material
    tan_theta: float
    mass: float
    base: BaseCondition

    def __post_init__(self):
        object.__setattr__(self, "base", as_base(self.base))

    def __getattr__(self, name):
        base = self.__dict__.get("base")
        if base is not None and not name.startswith("_") and name in base.parameter_names:
            return getattr(base, name)
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    def with_changes(self, **changes) -> "LayerParameters":
        """A copy with fields and/or base-condition parameters changed by name."""
        own = {f.name for f in fields(self)}
        wall = {k: v for k, v in changes.items() if k not in own}
        base = changes.get("base", self.base)
        if wall:
            base = base.with_parameters(**wall)
        return replace(self, **{k: v for k, v in changes.items() if k in own and k != "base"}, base=base)

    @property
    def c(self) -> float:
        """Weight per unit mass normal to the plane, 6 cos(theta)/pi (momentum (3.1))."""
        return 6.0 * np.cos(np.arctan(self.tan_theta)) / np.pi

    @property
    def base_shear_stress(self) -> float:
        """sigma_w = tan(theta) c M, the shear stress on the base (particle mass g/d^2)."""
        return self.tan_theta * self.c * self.mass


class LayerForm:
    """What the mixed and condensed equations share: the amplitudes that parameterise a branch in
    continuation and the distance of a state from the end of the principal root of (3.6).
    Subclasses have ``space``, ``parameters``, ``n_unknowns``, ``T_slice`` (where the T DOFs are
    in x), ``quadrature_fields(x)``, ``_state(x)``, ``_base_state(state)``, ``_MASS`` and ``_compiled``
    (``fem.backend``)."""

    def _base_term(self, s) -> Dual:
        """q/M of the base condition at the state s (``forms.base_term``), with the derivatives of
        ``_base_state`` and d/dM (``_MASS``: the direction of M), kept for the last state asked: a
        Newton step needs it for the residual at a trial point and again for the Jacobian there."""
        kept = self.__dict__.get("_kept_base_term")
        if kept is not None and kept[0] is s:
            return kept[1]
        term = base_term(self.parameters.base, self._base_state(s), Dual(self.parameters.mass, self._MASS))
        self.__dict__["_kept_base_term"] = (s, term)
        return term

    def rheology(self, chi):
        """The rheology (``constitutive.Rheology``) at densities chi of any shape, evaluated by these
        equations' backend (the compiled one imports numba)."""
        p = self.parameters
        if self._compiled:
            from ..physics import compiled

            return compiled.rheology(p.material, p.tan_theta, chi=chi)
        return rheology(p.material, p.tan_theta, chi=chi)

    def invert_density(self, F_target, guess=None) -> PointDensity:
        """The density at which F(chi) = F_target at each point (``physics.normal_stress``; ``guess``:
        chi near the answer), by these equations' backend."""
        p = self.parameters
        if self._compiled:
            from ..physics import compiled

            return compiled.density_for_normal_stress(p.material, p.tan_theta, F_target, guess)
        return density_for_normal_stress(p.material, p.tan_theta, F_target, guess)

    def amplitude_functional(self, kind: str) -> np.ndarray:
        """A linear functional ell with ell . x = the base temperature ('base_temperature')
        or the mass-averaged temperature int_0^1 T dxi ('mean_temperature')."""
        ell = np.zeros(self.n_unknowns)
        T_part = ell[self.T_slice]
        if kind == "base_temperature":
            T_part[self.space.base_dof] = 1.0
        elif kind == "mean_temperature":
            T_part[:] = self.space.integrals
        else:
            raise ValueError(f"unknown amplitude {kind!r}")
        return ell

    def _evaluable(self, x) -> bool:
        """Do the coefficients exist at x (a real root of (3.6) everywhere)? They are memoised on the
        space for the residual and Jacobian at the same x."""
        try:
            self._state(x)
        except StressRatioUnattainable:
            return False
        return True

    def stress_ratio_margin(self, x) -> float:
        """min over quadrature points of (mu^2 + 4 B p t^2)/mu^2: how far the state is from
        losing the real root of the stress ratio (3.6); 0 at a terminal point of the branch."""
        chi_q = self.quadrature_fields(x)[0]
        return float(np.min(stress_ratio_discriminant(self.parameters.material, self.parameters.tan_theta, chi_q)))


@dataclass
class LayerEquations(LayerForm):
    """Residual and Jacobian of the complete model on a space, for given parameters.

    ``sources`` optionally maps 'momentum'/'energy' to callables s(xi) added to
    the equations (manufactured solutions). ``backend``: 'compiled' or 'reference'
    (``fem.backend``).
    """

    space: LayerSpace
    parameters: LayerParameters
    sources: dict = field(default_factory=dict)
    backend: str = field(default_factory=default_backend)
    _residual_memo: tuple = field(default=(None, None), init=False, repr=False, compare=False)
    #: the derivative direction of M in the base state (``LayerForm._base_term``)
    _MASS = _M

    def __post_init__(self):
        N = self.space.N
        self.n_unknowns = 2 * N
        self.chi_slice, self.T_slice = slice(0, N), slice(N, 2 * N)
        quad_x = self.space.tables.x
        self._sources = {name: np.asarray(self.sources[name](quad_x)) if name in self.sources else 0.0 * quad_x
                         for name in ("momentum", "energy")}
        self._compiled = is_compiled(self.backend, self.parameters.material)
        self._sources_key = tuple(s.tobytes() for s in self._sources.values()) if self.sources else None

    def with_parameters(self, **changes) -> "LayerEquations":
        return LayerEquations(self.space, self.parameters.with_changes(**changes), self.sources, self.backend)

    def split(self, x):
        return x[self.chi_slice], x[self.T_slice]

    # -- the solution as fields (shared interface with CondensedLayerEquations) -------------
    def with_space(self, space: LayerSpace) -> "LayerEquations":
        return LayerEquations(space, self.parameters, self.sources, self.backend)

    def transfer_to(self, x, space: LayerSpace) -> np.ndarray:
        """The solution x carried to an equations object of this kind on ``space``."""
        return transfer_solution(space, self.space, x)

    def temperature_dofs(self, x) -> np.ndarray:
        return x[self.T_slice]

    def from_fields(self, chi, T) -> np.ndarray:
        """Unknowns interpolating the callables chi(xi), T(xi)."""
        return np.concatenate([self.space.interpolate_function(chi), self.space.interpolate_function(T)])

    def fields_at(self, points, x):
        """(chi, T) at arbitrary levels xi."""
        return self.fields_from(lambda dofs: self.space.values_at(dofs, points)[0], x, points)

    def fields_from(self, values, x, points):
        """(chi, T) at levels xi = ``points`` where values(dofs) evaluates an FE function (a table)."""
        chi, T = self.split(x)
        return values(chi), values(T)

    def density_level_series(self, x, chi_target: float, element: int) -> np.ndarray:
        """Legendre series in the reference coordinate of ``element`` (``fem.polynomials``) whose
        roots are where chi = chi_target there: chi - chi_target."""
        series = polynomials.element_polynomials(self.space, self.split(x)[0])[element]
        series[0] -= chi_target
        return series

    def quadrature_fields(self, x):
        """(chi, T) at the quadrature points, arrays of shape (elements, points)."""
        chi, T = self.split(x)
        return self.space.tables.values(chi)[0], self.space.tables.values(T)[0]

    def base_values(self, x):
        chi, T = self.split(x)
        return float(chi[self.space.base_dof]), float(T[self.space.base_dof])

    def top_values(self, x):
        chi, T = self.split(x)
        return float(chi[self.space.top_dof]), float(T[self.space.top_dof])

    def scale(self, x) -> np.ndarray:
        """Size of each unknown for Newton's scaled norm and the continuation predictor:
        its distance from the admissibility bound, T - 0 and chi - chi(0).

        chi is measured from chi(0) because near the free surface chi - chi(0) ~ phi is
        what carries the physics (it falls to 1e-9 and below as the flow stops, while
        chi itself stays about 1.3). At the free-surface vertex, where that distance is
        zero, the next vertex's is used; hierarchical bubble DOFs take their element's
        vertex size.
        """
        s = np.abs(x).copy()
        chi_0 = self.parameters.material.pair.chi_0
        chi_part = s[self.chi_slice]
        # floor: chi is stored to about 2e-16 chi_0, so distances below 1e-4 chi_0 are
        # resolved to 1e-12 relative at best and are measured against that floor
        chi_part[:] = np.maximum(np.abs(x[self.chi_slice] - chi_0), 1e-4 * chi_0)
        chi_part[self.space.top_dof] = chi_part[self.space.vertex_below_top]
        if self.space.order > 2:
            dofs = self.space.element_dofs
            for part in (self.chi_slice, self.T_slice):
                field = s[part]
                vertex_size = 0.5 * (field[dofs[0]] + field[dofs[1]])
                field[dofs[2:]] = vertex_size[None, :]
                s[part] = field
        return s

    # -- admissibility ------------------------------------------------------------
    def admissible(self, x) -> bool:
        """T > 0 at vertices and quadrature points; chi above the dilute limit chi(0) and a
        real root of the stress ratio at quadrature points and at the vertices below the
        free surface. (At the free surface itself phi = 0, chi = chi(0) exactly; the
        discrete chi may sit a rounding error either side, and no coefficient is
        evaluated there.) The coefficients computed here are kept for the residual and
        Jacobian at the same x."""
        if not np.all(np.isfinite(x)):
            return False
        chi, T = self.split(x)
        vertices = self.space.vertex_dofs
        chi_0 = self.parameters.material.pair.chi_0
        if not (np.all(T[vertices] > 0) and np.all(chi[self.space.vertices_below_top] > chi_0)):
            return False
        tables = self.space.tables
        try:
            if self._compiled:           # the kernel has the fields at the quadrature points
                s = self._state(x)
                return bool(s.T_min > 0 and s.chi_min > chi_0)
        except StressRatioUnattainable:
            return False
        if not (np.all(tables.values(T)[0] > 0) and np.all(tables.values(chi)[0] > chi_0)):
            return False
        return self._evaluable(x)

    # -- assembly ---------------------------------------------------------------------
    def _state(self, x) -> "QuadratureState":
        """Fields and coefficients at the quadrature points and the base vertex (memoised on
        the space: they depend on x, the material and the inclination only); compiled: the
        volume terms at x (``fem.kernels.MixedVolume``), which depend on M and the sources too."""
        p = self.parameters
        if self._compiled:
            from .kernels import mixed_state

            key = ("mixed, compiled", p.material, p.tan_theta, p.mass, self._sources_key, x.tobytes())
            return self.space.memo(key, lambda: mixed_state(self.space, p, x, self._sources["momentum"],
                                                            self._sources["energy"]))
        return self.space.memo(("mixed", p.material, p.tan_theta, x.tobytes()), lambda: self._evaluate(x))

    def _evaluate(self, x) -> "QuadratureState":
        chi, T = self.split(x)
        tables, i = self.space.tables, self.space.base_dof
        chi_q = tables.values(chi)[0]
        T_q, dT_q = tables.values(T)
        # one evaluation of the rheology for the quadrature points and the base vertex
        both = point_coefficients(self.parameters.material, self.parameters.tan_theta,
                                  np.append(chi_q.ravel(), chi[i]), np.append(T_q.ravel(), T[i]))
        quadrature = PointCoefficients(**{f.name: getattr(both, f.name)[:-1].reshape(T_q.shape)
                                          for f in fields(PointCoefficients)})
        base = PointCoefficients(**{f.name: float(getattr(both, f.name)[-1]) for f in fields(PointCoefficients)})
        return QuadratureState(T_q, dT_q, quadrature, base, float(chi[i]), float(T[i]))

    def base_state(self, x) -> BaseState:
        """The layer's base as the base condition sees it, with derivatives d/dchi_b, d/dT_b, d/dM."""
        return self._base_state(self._state(x))

    def _base_state(self, s: "QuadratureState") -> BaseState:
        p, b = self.parameters, s.base
        return BaseState(T=Dual(s.T_base, _T), chi=Dual(s.chi_base, _CHI), phi=Dual(b.phi, b.phi_chi * _CHI),
                         K=Dual(b.K, b.K_chi * _CHI), shear_stress=Dual(p.base_shear_stress, p.tan_theta * p.c * _M),
                         material=p.material)

    def residual(self, x) -> np.ndarray:
        key = x.tobytes()
        if self._residual_memo[0] != key:
            self._residual_memo = (key, self._assemble_residual(self._state(x)))
        return self._residual_memo[1].copy()

    def _assemble_residual(self, s: "QuadratureState") -> np.ndarray:
        p, tables = self.parameters, self.space.tables
        if self._compiled:
            r_mom, r_en = np.split(s.residual.copy(), 2)
        else:
            pc = s.coefficients
            r_mom = tables.vector(momentum_residual(pc.F, s.T, p.c * p.mass * tables.x, self._sources["momentum"]))
            r_en = tables.vector(*energy_residual(pc.a, pc.b, s.dT, p.mass, self._sources["energy"]))
        r_en[self.space.base_dof] += self._base_term(s).val
        return np.concatenate([r_mom, r_en])

    def linearize(self, x):
        """Residual and exact Jacobian at x: CSC (reference) or banded (compiled, ``fem.banded``)."""
        s = self._state(x)
        p, tables = self.parameters, self.space.tables
        if not self._compiled:
            pc = s.coefficients
            blocks = {(0, 0): tables.element_matrices(**momentum_jacobian_chi(pc.F_chi, s.T)),
                      (0, 1): tables.element_matrices(**momentum_jacobian_T(pc.F)),
                      (1, 0): tables.element_matrices(**energy_coefficient_change(pc.a_chi, pc.b_chi, s.dT, p.mass)),
                      (1, 1): tables.element_matrices(**energy_jacobian_T(pc.a, pc.a_T, pc.b_T, s.dT, p.mass))}
        N, i = self.space.N, self.space.base_dof
        term = self._base_term(s).der
        base = [(N + i, i, term[0]), (N + i, N + i, term[1])]
        return self.residual(x), (s.jacobian.with_entries(base) if self._compiled
                                  else self.space.pattern(2).matrix(blocks, base))

    def parameter_derivative(self, x, name: str) -> np.ndarray:
        """d residual / d parameter at fixed x: 'mass', a parameter of the base condition, or of the
        rheology ('e_n', 'e_t', 'tan_theta': ``fem.parameter_forms``)."""
        if name in LOCAL_PARAMETERS:
            return local_parameter_derivative(self, x, name, condensed=False)
        s = self._state(x)
        p, tables, i = self.parameters, self.space.tables, self.space.base_dof
        if name == "mass":
            if self._compiled:
                d_mom, d_en = np.split(s.mass_derivative.copy(), 2)
            else:
                d_mom = tables.vector(-p.c * tables.x)
                d_en = tables.vector(*energy_mass_derivative(s.coefficients.a, s.dT, p.mass))
            d_en[i] += self._base_term(s).der[2]
        else:
            d_mom = np.zeros(self.space.N)
            d_en = np.zeros(self.space.N)
            d_en[i] = p.base.flux_parameter_derivative(self._base_state(s), name) / p.mass
        return np.concatenate([d_mom, d_en])


@dataclass(frozen=True)
class QuadratureState:
    """T, dT/dxi and the coefficients at the quadrature points; the coefficients, chi and T at the base."""

    T: np.ndarray
    dT: np.ndarray
    coefficients: PointCoefficients
    base: PointCoefficients
    chi_base: float
    T_base: float


def transfer_solution(target: LayerSpace, source: LayerSpace, x) -> np.ndarray:
    """Carry x = [chi, T] from ``source`` to ``target`` (exact for nested spaces)."""
    N = source.N
    return np.concatenate([target.transfer(source, x[:N]), target.transfer(source, x[N:])])
