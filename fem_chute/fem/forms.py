"""Weak forms of the complete model (3.1), (3.3) in the overburden coordinate.

Let m be the mass above a level (m = 0 at the free surface, m = M at the
base; dm = -phi dy) and xi = m/M in [0, 1] the computational coordinate. The
momentum balance integrates exactly, P = c m with c = 6 cos(theta)/pi, and
with P = F(chi) T (see ``physics.constitutive``) the two equations are

    momentum   F(chi) T - c M xi = 0,
    energy     d/dm (a dT/dm) + b = 0,   a = K_phi phi T^(1/2),  b = S T^(3/2) / phi,

with zero flux at the free surface (natural: a -> 0 as phi -> 0) and, at the base,
the energy flux q out of the layer into the wall given by the base condition
(``physics.base``; the Jenkins--Richman dT/dy = beta T gives q = beta K_phi T^(3/2)):
-a dT/dm = q at m = M. Multiplying by test functions q, v and dividing the energy
equation by M, the residuals are

    R_mom(q) = int_0^1 (F T - c M xi - s_mom) q dxi,
    R_en(v)  = int_0^1 (a T' v' / M^2 - (b + s_en) v) dxi + (q/M) v |_(xi=1),

(' = d/dxi) where s_mom, s_en are optional source terms (used only by the
manufactured-solution tests). The Jacobian forms are the exact Gateaux
derivatives of these residuals in (chi, T); the coefficient derivatives with
respect to chi come from ``physics`` as dual numbers.

Every form is given here by its integrand coefficients at the quadrature points: a
linear form int (value v + gradient v') dxi by (value, gradient), a bilinear form
int (uv du v + du_v du' v + u_dv du v' + du_dv du' v') dxi by those four arrays, which
``space.QuadratureTables`` turns into vectors and element matrices.

The same integrands are also scikit-fem forms: ``linear_form`` and ``bilinear_form`` below
are the two generic scikit-fem LinearForm/BilinearForm that any of these integrands
plugs into, and ``assemble_with_scikit_fem`` assembles with them. The solvers use the
precomputed tables for speed; ``tests/test_assembly.py`` checks that both assemble the
same vectors and matrices to rounding.

Pointwise coefficients: ``point_coefficients`` at given (chi, T) for the mixed form, and
``condensed_point_coefficients`` at given (P, T), chi following from the momentum balance
F(chi) = P/T, with the total derivatives of the condensed form (also used by the peer
solvers of ``validation/peers``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from skfem import BilinearForm, LinearForm

from ..physics.base import BaseCondition, BaseState
from ..physics.constitutive import Rheology, rheology
from ..physics.dual import Dual
from ..physics.material import Material
from ..physics.normal_stress import PointDensity, density_for_normal_stress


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
    K: np.ndarray        # K_phi and phi (for the base condition)
    K_chi: np.ndarray
    phi: np.ndarray
    phi_chi: np.ndarray


def coefficients_of(r: Rheology, T) -> PointCoefficients:
    """The coefficients of the weak forms from the rheology at chi (derivatives d/dchi) and T."""
    sqrt_T = np.sqrt(T)
    K_phi = r.K * r.phi
    S_per_phi = r.S / r.phi
    return PointCoefficients(
        F=r.F.val, F_chi=r.F.der,
        a=K_phi.val * sqrt_T, a_chi=K_phi.der * sqrt_T, a_T=0.5 * K_phi.val / sqrt_T,
        b=S_per_phi.val * T * sqrt_T, b_chi=S_per_phi.der * T * sqrt_T, b_T=1.5 * S_per_phi.val * sqrt_T,
        K=r.K.val, K_chi=r.K.der, phi=r.phi.val, phi_chi=r.phi.der)


def point_coefficients(material: Material, tan_theta: float, chi, T) -> PointCoefficients:
    """Evaluate the coefficients of the weak forms at given chi and T (arrays)."""
    return coefficients_of(rheology(material, tan_theta, chi=chi), np.asarray(T))


@dataclass(frozen=True)
class CondensedCoefficients:
    """Coefficients where chi follows from the momentum balance F(chi) = P/T, with total
    derivatives along it: ``*_T`` at fixed normal stress P, ``*_P`` at fixed T."""

    chi: np.ndarray
    a: np.ndarray
    a_T: np.ndarray
    a_P: np.ndarray
    b: np.ndarray
    b_T: np.ndarray
    b_P: np.ndarray
    K: np.ndarray       # K_phi and phi (for the base condition)
    K_T: np.ndarray
    K_P: np.ndarray
    phi: np.ndarray
    phi_T: np.ndarray
    phi_P: np.ndarray
    chi_T: np.ndarray   # dchi/dT at fixed P and dchi/dP at fixed T (a first-order predictor of chi)
    chi_P: np.ndarray


def condensed_point_coefficients(material: Material, tan_theta: float, P, T, guess=None) -> CondensedCoefficients:
    """a, b, K_phi and their total derivatives at normal stress P = c m > 0 and temperature T > 0.

    ``guess``: chi values near the answer (e.g. from the last Newton iterate). Raises
    StressRatioUnattainable where no density carries P/T (see ``physics.normal_stress``).
    """
    P, T = np.asarray(P, dtype=float), np.asarray(T, dtype=float)
    return condensed_coefficients_of(density_for_normal_stress(material, tan_theta, P / T, guess), P, T)


def condensed_coefficients_of(d: PointDensity, P, T) -> CondensedCoefficients:
    """The condensed coefficients from the density ``d`` that carries P at T (F(chi) = P/T), however it
    was found (``physics.normal_stress`` or its compiled twin)."""
    P, T = np.asarray(P, dtype=float), np.asarray(T, dtype=float)
    target = P / T
    r = d.rheology
    dv_dT, dv_dP = -target / T * d.dv_dF, d.dv_dF / T      # v: the inversion's variable
    sqrt_T = np.sqrt(T)
    K_phi, S_per_phi = r.K * r.phi, r.S / r.phi
    a, b = K_phi.val * sqrt_T, S_per_phi.val * T * sqrt_T
    return CondensedCoefficients(
        chi=d.chi,
        a=a, a_T=0.5 * a / T + K_phi.der * dv_dT * sqrt_T, a_P=K_phi.der * dv_dP * sqrt_T,
        b=b, b_T=1.5 * b / T + S_per_phi.der * dv_dT * T * sqrt_T, b_P=S_per_phi.der * dv_dP * T * sqrt_T,
        K=r.K.val, K_T=r.K.der * dv_dT, K_P=r.K.der * dv_dP, phi=r.phi.val, phi_T=r.phi.der * dv_dT,
        phi_P=r.phi.der * dv_dP, chi_T=r.chi.der * dv_dT, chi_P=r.chi.der * dv_dP)


# -- integrands: linear forms as (value, gradient), bilinear forms as {uv, du_v, u_dv, du_dv} ---------------
def momentum_residual(F, T, load, source) -> np.ndarray:
    """int (F T - c M xi - s_mom) q: the value coefficient (load = c M xi)."""
    return F * T - load - source


def energy_residual(a, b, dT, M, source) -> tuple[np.ndarray, np.ndarray]:
    """int a T' v' / M^2 - (b + s_en) v."""
    return -(b + source), a * dT / M**2


def momentum_jacobian_chi(F_chi, T) -> dict:
    """d R_mom / d chi: int F_chi T dchi q."""
    return {"uv": F_chi * T}


def momentum_jacobian_T(F) -> dict:
    """d R_mom / d T: int F dT q."""
    return {"uv": F}


def energy_coefficient_change(a_s, b_s, dT, M) -> dict:
    """The change of R_en through its coefficients a, b along a direction s of their argument:
    int (a_s T' v' / M^2 - b_s v) ds. With s = chi it is d R_en / d chi; as a linear form
    (ds = 1) with s = M it is the coefficients' part of d R_en / d M (condensed form)."""
    return {"uv": -b_s, "u_dv": a_s * dT / M**2}


def energy_jacobian_T(a, a_T, b_T, dT, M) -> dict:
    """d R_en / d T: int ((a dT' + a_T dT T') v' / M^2 - b_T dT v)."""
    return {"uv": -b_T, "u_dv": a_T * dT / M**2, "du_dv": a / M**2}


def energy_mass_derivative(a, dT, M) -> tuple[None, np.ndarray]:
    """d R_en / d M of the volume terms at fixed coefficients (the base term is added pointwise)."""
    return None, -2.0 * a * dT / M**3


def base_term(base: BaseCondition, state: BaseState, mass: Dual) -> Dual:
    """q/M, the base condition's term of R_en at the base DOF (q = ``base.flux``), as a Dual along
    the directions that ``state`` and ``mass`` carry (the unknowns at the base, and M)."""
    return base.flux(state) / mass


# -- the same integrands as scikit-fem forms -------------------------------------------------------------------
@LinearForm
def linear_form(v, w):
    """int (value v + gradient v') dxi, the coefficient arrays given at the quadrature points."""
    return w.value * v + w.gradient * v.grad[0]


@BilinearForm
def bilinear_form(u, v, w):
    """int (uv u v + du_v u' v + u_dv u v' + du_dv u' v') dxi: trial u, test v."""
    return w.uv * u * v + w.du_v * u.grad[0] * v + w.u_dv * u * v.grad[0] + w.du_dv * u.grad[0] * v.grad[0]


def assemble_with_scikit_fem(basis, integrand):
    """Assemble an integrand of this module with scikit-fem: a linear form given as
    (value, gradient) or a bare value array, or a bilinear form given as a dict of
    some of uv, du_v, u_dv, du_dv (missing ones are zero)."""
    shape = (basis.nelems, basis.X.shape[1])
    zero = np.zeros(shape)
    full = lambda c: zero if c is None else np.broadcast_to(np.asarray(c, dtype=float), shape)
    if isinstance(integrand, dict):
        return bilinear_form.assemble(basis, **{k: full(integrand.get(k)) for k in ("uv", "du_v", "u_dv", "du_dv")})
    value, gradient = integrand if isinstance(integrand, tuple) else (integrand, None)
    return linear_form.assemble(basis, value=full(value), gradient=full(gradient))
