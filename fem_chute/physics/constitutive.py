"""Local rheology at fixed inclination: the stress ratio (3.6) and what follows from it.

At a point with volume fraction phi (pair function chi) on a plane inclined at
theta, the shear-to-normal stress ratio (3.2) with the Burnett normal stress
(3.4) fixes G = gamma_dot d / T^(1/2) through (3.6),

    tan(theta) = mu_phi G / (p_phi - B_phi G^2).

Then, with m = d = g = 1,

    normal stress   P = -sigma_yy = F T,      F = p_phi - B_phi G^2,
    energy source   mu gamma_dot^2 - D = S T^(3/2),   S = mu_phi G^2 - eps^2 D_phi,
    production / dissipation - 1:   Q = mu_phi G^2 / (eps^2 D_phi) - 1 = S / (eps^2 D_phi)   (4.31).

(The dissipation is D_phi eps^2 T^(3/2)/d^4; the d^6 of eq. 3.5 is a typo.)

All quantities are returned as :class:`Dual` numbers whose derivative is with
respect to the chosen independent variable, chi (the solver's unknown) or phi
(the bulk theory), so one formula serves both.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import StressRatioUnattainable
from .dual import Dual, sqrt, value
from .material import Material
from .models import LaurentSet


def stress_ratio_root(mu, p, B, tan_theta: float):
    """G solving (3.6), mu G = tan(theta) (p - B G^2): the root tending to p tan/mu as B -> 0.

    Written as G = 2 p t / (mu + sqrt(mu^2 + 4 B p t^2)), which has no
    cancellation for either sign of B. Raises :class:`StressRatioUnattainable`
    where the discriminant mu^2 + 4 B p t^2 is not positive (no real root, or
    the double root at which dG/dchi is infinite).
    """
    t = tan_theta
    discriminant = mu * mu + 4.0 * t * t * (B * p)
    disc = np.asarray(value(discriminant))
    if np.any(disc <= 0.0) or not np.all(np.isfinite(disc)):
        worst = int(np.argmin(disc)) if disc.ndim else 0
        raise StressRatioUnattainable(
            "the stress ratio tan(theta) = mu G/(p - B G^2) (eq. 3.6) has no real root G: "
            f"discriminant mu^2 + 4 B p tan^2 = {float(disc.flat[worst]):.4g} <= 0",
            tan_theta=float(value(t)), discriminant=float(disc.flat[worst]), index=worst)
    return 2.0 * p * t / (mu + sqrt(discriminant))


def stress_ratio_discriminant(material: Material, tan_theta: float, chi):
    """(mu^2 + 4 B p tan^2)/mu^2 at chi: the relative discriminant of (3.6), negative
    where no real root G exists."""
    chi = np.asarray(chi, dtype=float)
    phi = material.pair.phi(chi)
    mu, p, B = (material.coefficient(n)(phi, chi) for n in ("mu", "p", "B"))
    return 1.0 + 4.0 * tan_theta**2 * B * p / mu**2


@dataclass(frozen=True)
class Rheology:
    """Local coefficients and stress-ratio quantities, each a Dual (value, d/ds)."""

    phi: Dual
    chi: Dual
    p: Dual
    mu: Dual
    D: Dual
    K: Dual
    B: Dual
    G: Dual
    F: Dual
    S: Dual
    Q: Dual


def rheology(material: Material, tan_theta: float, *, chi=None, phi=None) -> Rheology:
    """Evaluate the local rheology at given chi (derivatives d/dchi) or phi (d/dphi).

    Exactly one of ``chi``, ``phi`` must be given; arrays are evaluated elementwise.
    """
    if (chi is None) == (phi is None):
        raise TypeError("give exactly one of chi= or phi=")
    pair = material.pair
    if chi is not None:
        chi_v = np.asarray(chi, dtype=float)
        chi_d = Dual(chi_v, np.ones_like(chi_v))
        phi_d = Dual(pair.phi(chi_v), pair.dphi_dchi(chi_v))
    else:
        phi_v = np.asarray(phi, dtype=float)
        phi_d = Dual(phi_v, np.ones_like(phi_v))
        chi_d = Dual(pair.chi(phi_v), pair.dchi_dphi(phi_v))
    return rheology_at(material, tan_theta, phi_d, chi_d)


@lru_cache(maxsize=64)
def coefficient_set(material: Material) -> LaurentSet:
    return LaurentSet({name: material.coefficient(name) for name in ("p", "mu", "D", "K", "B")})


def rheology_at(material: Material, tan_theta: float, phi: Dual, chi: Dual) -> Rheology:
    """The rheology at a state given as Duals (phi, chi) carrying the derivatives of both along
    one direction; that direction may differ from point to point (``physics.normal_stress``
    inverts in phi on its dilute half and in chi on its dense half, in one evaluation)."""
    return rheology_of(coefficient_set(material)(phi, chi), tan_theta, material.eps2, phi, chi)


def rheology_of(c: dict, tan_theta, eps2, phi, chi) -> Rheology:
    """The stress ratio (3.6) and what follows from it, from the coefficients ``c`` (p, mu, D, K,
    B) at (phi, chi). Any of the arguments may be Duals along one direction: a direction in the
    state (``rheology_at``) or in the material and inclination at a fixed state
    (``physics.parameters``)."""
    G = stress_ratio_root(c["mu"], c["p"], c["B"], tan_theta)
    G2 = G * G
    F = c["p"] - c["B"] * G2
    S = c["mu"] * G2 - eps2 * c["D"]
    Q = S / (eps2 * c["D"])
    return Rheology(phi=phi, chi=chi, G=G, F=F, S=S, Q=Q, **c)


def chi_for_normal_stress(material: Material, tan_theta: float, F_target, *, iterations: int = 200):
    """chi at which the normal-stress function F(chi) = p - B G^2 equals F_target (> 0).

    Vectorised bisection in log(chi - chi_0), chi_0 = chi(phi = 0) where F = 0,
    up to the largest chi at which the stress ratio (3.6) still has a real root
    (values beyond it are clipped there). Used to build initial guesses that
    satisfy the momentum balance P = F T exactly.
    """
    F_target = np.asarray(F_target, dtype=float)
    chi_0 = material.pair.chi_0

    def F_of(log_excess):
        chi = chi_0 + np.exp(log_excess)
        disc = stress_ratio_discriminant(material, tan_theta, chi)
        r = rheology(material, tan_theta, chi=np.where(disc >= 0.0, chi, chi_0 * (1 + 1e-9)))
        return np.where(disc >= 0.0, r.F.val, np.inf)

    lo = np.full(F_target.shape, np.log(chi_0 * 1e-12))
    hi = np.full(F_target.shape, np.log(1e12))
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        above = F_of(mid) > F_target
        hi = np.where(above, mid, hi)
        lo = np.where(above, lo, mid)
        if np.max(hi - lo) < 1e-13:
            break
    return chi_0 + np.exp(0.5 * (lo + hi))
