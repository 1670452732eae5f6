"""The complete model with the momentum balance condensed pointwise: T is the only field.

In the overburden coordinate the momentum balance F(chi) T = c M xi is
algebraic, so it can be imposed exactly at every quadrature point instead of
being L2-projected: chi_q = F^(-1)(c M xi_q / T_q) (``physics.normal_stress``).
The energy residual and its forms are those of ``forms``; the Jacobian uses the
total derivatives

    da/dT = a_T + a_chi dchi/dT,   db/dT = b_T + b_chi dchi/dT,   dchi/dT = -F/(T F'),

and the same for the Robin term at the base. Nothing has to resolve the free-
surface density drop, whose thickness vanishes as the flow stops: chi is
exact at each point, and T is smooth there. This is the formulation used to
follow the branch down to the stop (``solvers.hstop``); the two-field mixed
form (``equations``) is the default elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from ..errors import StressRatioUnattainable
from ..physics.normal_stress import density_for_normal_stress
from .equations import LayerParameters
from .forms import energy_jacobian_T, energy_mass_derivative, energy_residual
from .space import LayerSpace


@dataclass
class CondensedLayerEquations:
    """Residual and exact Jacobian in T alone; chi follows pointwise from the momentum balance."""

    space: LayerSpace
    parameters: LayerParameters
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self.n_unknowns = self.space.N
        self.xi_q = self.space.basis.mapping.F(self.space.basis.X)[0]

    def with_parameters(self, **changes) -> "CondensedLayerEquations":
        return CondensedLayerEquations(self.space, replace(self.parameters, **changes))

    def with_space(self, space: LayerSpace) -> "CondensedLayerEquations":
        return CondensedLayerEquations(space, self.parameters)

    def transfer_to(self, x, space: LayerSpace) -> np.ndarray:
        return space.transfer(self.space, x)

    def temperature_dofs(self, x) -> np.ndarray:
        return x

    def from_fields(self, chi, T) -> np.ndarray:
        """Unknowns interpolating T(xi) (chi follows from the momentum balance)."""
        return self.space.interpolate_function(T)

    def quadrature_fields(self, x):
        """(chi, T) at the quadrature points."""
        c = self._coefficients(x)
        return self._cache["chi_q"], np.asarray(c["T"])

    # -- the density at given temperatures ---------------------------------------------------
    def density(self, xi, T, guess=None):
        """PointDensity at levels xi with temperatures T, and dchi-variable/dT."""
        p = self.parameters
        target = p.c * p.mass * np.asarray(xi) / np.asarray(T)
        d = density_for_normal_stress(p.material, p.tan_theta, target, guess)
        dv_dT = -target / np.asarray(T) * d.dv_dF
        return d, dv_dT

    def fields_at(self, points, x):
        """(chi, T) at arbitrary levels xi."""
        T = self.space.evaluation_matrix(points) @ x
        points = np.asarray(points, dtype=float)
        chi = np.full(points.shape, self.parameters.material.pair.chi_0)
        inside = points > 0
        if np.any(inside):
            chi[inside] = self.density(points[inside], T[inside])[0].chi
        return chi, T

    def base_values(self, x):
        """(chi, T) at the base."""
        T_b = x[self.space.base_dof]
        return float(self.density(np.array([1.0]), np.array([T_b]))[0].chi[0]), float(T_b)

    def top_values(self, x):
        return float(self.parameters.material.pair.chi_0), float(x[self.space.top_dof])

    # -- Newton interface ------------------------------------------------------------------------
    def admissible(self, x) -> bool:
        T_q = np.asarray(self.space.interpolate(x))
        if not (np.all(np.isfinite(x)) and np.all(T_q > 0) and np.all(x[self.space.vertex_dofs] > 0)):
            return False
        try:
            self._coefficients(x)
        except StressRatioUnattainable:
            return False
        return True

    def scale(self, x) -> np.ndarray:
        """|T| at vertex/Lagrange DOFs; the element's vertex size for hierarchical bubbles."""
        s = np.abs(x).copy()
        if self.space.order > 2:
            dofs = self.space.basis.element_dofs
            s[dofs[2:]] = 0.5 * (s[dofs[0]] + s[dofs[1]])[None, :]
        return s

    def _coefficients(self, x):
        key = x.tobytes()
        if self._cache.get("key") == key:
            return self._cache["value"]
        T_f = self.space.interpolate(x)
        T_q = np.asarray(T_f)
        d, dv_dT = self.density(self.xi_q, T_q, self._cache.get("chi_q"))
        r = d.rheology
        sqrt_T = np.sqrt(T_q)
        K_phi, S_per_phi = r.K * r.phi, r.S / r.phi
        coeffs = {
            "T": T_f,
            "a": K_phi.val * sqrt_T,
            "a_T": 0.5 * K_phi.val / sqrt_T + K_phi.der * dv_dT * sqrt_T,
            "b": S_per_phi.val * T_q * sqrt_T,
            "b_T": 1.5 * S_per_phi.val * sqrt_T + S_per_phi.der * dv_dT * T_q * sqrt_T,
            "a_M": K_phi.der * (-dv_dT * T_q / self.parameters.mass) * sqrt_T,
            "b_M": S_per_phi.der * (-dv_dT * T_q / self.parameters.mass) * T_q * sqrt_T,
        }
        T_b = x[self.space.base_dof]
        d_b, dv_dT_b = self.density(np.array([1.0]), np.array([T_b]))
        K_b, dK_b = float(d_b.rheology.K.val[0]), float(d_b.rheology.K.der[0])
        coeffs["base"] = (K_b, dK_b * float(dv_dT_b[0]), T_b)
        self._cache.update(key=key, value=coeffs, chi_q=d.chi)
        return coeffs

    def residual(self, x) -> np.ndarray:
        c, p = self._coefficients(x), self.parameters
        r = energy_residual.assemble(self.space.basis, a=c["a"], b=c["b"], T=c["T"], M=p.mass, s_en=0.0)
        K_b, _, T_b = c["base"]
        r[self.space.base_dof] += p.beta / p.mass * K_b * T_b**1.5
        return r

    def linearize(self, x):
        c, p, i = self._coefficients(x), self.parameters, self.space.base_dof
        r = self.residual(x)
        J = energy_jacobian_T.assemble(self.space.basis, a=c["a"], a_T=c["a_T"], b_T=c["b_T"], T=c["T"], M=p.mass)
        K_b, dK_b_dT, T_b = c["base"]
        robin = p.beta / p.mass * (dK_b_dT * T_b**1.5 + 1.5 * K_b * T_b**0.5)
        J = J + sp.csr_matrix(([robin], ([i], [i])), shape=J.shape)
        return r, J.tocsc()

    def parameter_derivative(self, x, name: str) -> np.ndarray:
        c, p, i = self._coefficients(x), self.parameters, self.space.base_dof
        K_b, dK_b_dT, T_b = c["base"]
        if name == "mass":
            basis = self.space.basis
            d = energy_mass_derivative.assemble(basis, a=c["a"], T=c["T"], M=p.mass)
            # the coefficients depend on M through chi: F = c M xi / T
            d += energy_jacobian_coefficients(basis, c["a_M"], c["b_M"], c["T"], p.mass)
            dK_b_dM = dK_b_dT * (-T_b / p.mass)
            d[i] += p.beta / p.mass * (dK_b_dM - K_b / p.mass) * T_b**1.5
            return d
        if name == "beta":
            d = np.zeros(self.space.N)
            d[i] = K_b * T_b**1.5 / p.mass
            return d
        raise ValueError(f"no parameter derivative for {name!r}; use 'mass' or 'beta'")

    def amplitude_functional(self, kind: str) -> np.ndarray:
        ell = np.zeros(self.n_unknowns)
        if kind == "base_temperature":
            ell[self.space.base_dof] = 1.0
        elif kind == "mean_temperature":
            ell[:] = self.space.integrals
        else:
            raise ValueError(f"unknown amplitude {kind!r}")
        return ell


def energy_jacobian_coefficients(basis, a_M, b_M, T, M):
    """int a_M T' v'/M^2 - b_M v: the residual's change through its coefficients."""
    from skfem import LinearForm

    @LinearForm
    def through_coefficients(v, w):
        return w.a_M * w.T.grad[0] * v.grad[0] / w.M**2 - w.b_M * v

    return through_coefficients.assemble(basis, a_M=a_M, b_M=b_M, T=T, M=M)
