"""Weak forms of the complete model (3.1), (3.3) in the overburden coordinate.

Let m be the mass above a level (m = 0 at the free surface, m = M at the
base; dm = -phi dy) and xi = m/M in [0, 1] the computational coordinate. The
momentum balance integrates exactly, P = c m with c = 6 cos(theta)/pi, and
with P = F(chi) T (see ``physics.constitutive``) the two equations are

    momentum   F(chi) T - c M xi = 0,
    energy     d/dm (a dT/dm) + b = 0,   a = K_phi phi T^(1/2),  b = S T^(3/2) / phi,

with zero flux at the free surface (natural: a -> 0 as phi -> 0) and the
Jenkins--Richman condition dT/dy = beta T at the base, i.e. -phi dT/dm = beta T
at m = M. Multiplying by test functions q, v and dividing the energy equation
by M, the residuals are

    R_mom(q) = int_0^1 (F T - c M xi - s_mom) q dxi,
    R_en(v)  = int_0^1 (a T' v' / M^2 - (b + s_en) v) dxi + (beta/M) K_phi T^(3/2) v |_(xi=1),

(' = d/dxi) where s_mom, s_en are optional source terms (used only by the
manufactured-solution tests). The Jacobian forms below are the exact Gateaux
derivatives of these residuals in (chi, T); the coefficient derivatives with
respect to chi come from ``physics`` as dual numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from skfem import BilinearForm, LinearForm

from ..physics.constitutive import rheology
from ..physics.material import Material


@dataclass(frozen=True)
class PointCoefficients:
    """Nonlinear coefficients and their partial derivatives at quadrature points."""

    F: np.ndarray        # normal stress function, P = F T
    F_chi: np.ndarray
    a: np.ndarray        # conductivity in m: K_phi phi T^(1/2)
    a_chi: np.ndarray
    a_T: np.ndarray
    b: np.ndarray        # net production per unit mass: S T^(3/2) / phi
    b_chi: np.ndarray
    b_T: np.ndarray


def point_coefficients(material: Material, tan_theta: float, chi, T) -> PointCoefficients:
    """Evaluate the coefficients of the weak forms at given chi and T (arrays)."""
    r = rheology(material, tan_theta, chi=chi)
    sqrt_T = np.sqrt(T)
    K_phi = r.K * r.phi
    S_per_phi = r.S / r.phi
    return PointCoefficients(
        F=r.F.val, F_chi=r.F.der,
        a=K_phi.val * sqrt_T, a_chi=K_phi.der * sqrt_T, a_T=0.5 * K_phi.val / sqrt_T,
        b=S_per_phi.val * T * sqrt_T, b_chi=S_per_phi.der * T * sqrt_T, b_T=1.5 * S_per_phi.val * sqrt_T)


@LinearForm
def momentum_residual(q, w):
    """int (F T - c M xi - s_mom) q."""
    return (w.F * w.T - w.c * w.M * w.x[0] - w.s_mom) * q


@LinearForm
def energy_residual(v, w):
    """int a T' v' / M^2 - (b + s_en) v."""
    return w.a * w.T.grad[0] * v.grad[0] / w.M**2 - (w.b + w.s_en) * v


@BilinearForm
def momentum_jacobian_chi(dchi, q, w):
    """d R_mom / d chi."""
    return w.F_chi * w.T * dchi * q


@BilinearForm
def momentum_jacobian_T(dT, q, w):
    """d R_mom / d T."""
    return w.F * dT * q


@BilinearForm
def energy_jacobian_chi(dchi, v, w):
    """d R_en / d chi."""
    return (w.a_chi * w.T.grad[0] * v.grad[0] / w.M**2 - w.b_chi * v) * dchi


@BilinearForm
def energy_jacobian_T(dT, v, w):
    """d R_en / d T."""
    return ((w.a * dT.grad[0] + w.a_T * dT * w.T.grad[0]) * v.grad[0] / w.M**2 - w.b_T * dT * v)


@LinearForm
def momentum_mass_derivative(q, w):
    """d R_mom / d M."""
    return -w.c * w.x[0] * q


@LinearForm
def energy_mass_derivative(v, w):
    """d R_en / d M of the volume terms (the base term is added pointwise)."""
    return -2.0 * w.a * w.T.grad[0] * v.grad[0] / w.M**3
