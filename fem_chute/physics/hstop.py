"""Closed forms of the minimum flowing thickness h_stop: the linear limit T -> 0.

Simplified model (6.4). As the flow stops v -> 0 and (6.4) becomes
v'' + v'/Y* + A h^2 v = 0 (regular at Y* = 0, so v = J0(A^(1/2) h Y*)) with
the base condition dv/dY* = -beta h v/2 at Y* = 1 (the printed (6.5) has the
wrong sign and the wrong top condition). With k = A^(1/2) h:

    J1(k) / J0(k) = beta / (2 A^(1/2)),    h_stop = k / A^(1/2),   0 < k < j_01.

Limits: beta -> infinity gives J0(k) = 0, h_stop = j_01 A^(-1/2) = 2.404826 A^(-1/2)
((7.3): 2.4); beta -> 0 gives k ~ beta/A^(1/2), h_stop ~ beta/A ((7.4): 0.95).

Complete model. As T -> 0 with the overburden P = c m fixed, chi -> infinity
and phi -> phi_c everywhere; only the leading (chi-proportional) terms of
Table 1 survive, G -> G_c and Q -> Q_c (``bulk.DenseLimit``). With s = T^(1/2),
the energy equation in m becomes (m s')' + lambda m s = 0 with

    lambda = eps^2 D_c Q_c / (2 K_c phi_c^2)      (D_c, K_c at phi_c; units 1/d^2)

and a base condition whose flux into the wall tends to beta_j K_phi T^(3/2) as the
layer jams (``physics.base``: beta_j = beta for the Robin dT/dy = beta T),
-phi_c dT/dm = beta_j T, gives s' = -beta_j s/(2 phi_c). So

    J1(k) / J0(k) = beta_j / (2 phi_c lambda^(1/2)),   M_stop = k / lambda^(1/2),

the same Bessel relation with A^(1/2) -> phi_c lambda^(1/2). The layer is
compacted to phi_c at the stop: its thickness is M_stop/phi_c, while the
height used elsewhere (h = M/phi_o) gives h_stop = M_stop/phi_o (the default).
It exists only for beta_j > 0, a real G_c and Q_c > 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.special import j0, j1, jn_zeros

from ..errors import InvalidInputError, StressRatioUnattainable
from .base import BaseCondition, as_base
from .bulk import BulkState, dense_limit
from .material import Material

J01 = float(jn_zeros(0, 1)[0])


def bessel_stop_root(b: float) -> float:
    """The root k in (0, j_01) of J1(k) = b J0(k), b > 0."""
    if not (np.isfinite(b) and b > 0):
        raise InvalidInputError(f"the Bessel stop relation needs b > 0, got {b!r}")
    if b > 1e12:
        return J01 - 1.0 / (b * 1.0)  # J0(k) ~ J1(j01)(j01 - k): k = j01 - 1/b to O(1/b^2)
    return brentq(lambda k: j1(k) - b * j0(k), 0.0, J01, xtol=1e-300, rtol=8.9e-16, maxiter=500)


def bessel_stop_root_rate(k: float, b: float) -> float:
    """dk/db of the root of J1(k) = b J0(k): J1' = J0 - J1/k and J0' = -J1 give
    dk/db = J0(k)/(J0(k) - J1(k)/k + b J1(k))."""
    return float(j0(k) / (j0(k) - j1(k) / k + b * j1(k)))


def stop_rate(eps2, D_c, K_c, Q_c, phi_c):
    """lambda = eps^2 D_c Q_c/(2 K_c phi_c^2) (1/d^2) of the linear limit (m s')' + lambda m s = 0
    (numbers or Duals)."""
    return eps2 * D_c * Q_c / (2.0 * K_c * phi_c**2)


def simplified_hstop(A: float, beta: float) -> float:
    """h_stop of the simplified equation (6.4) in d, for A d^2 > 0 and beta d > 0."""
    if not (np.isfinite(A) and A > 0):
        raise InvalidInputError(f"A d^2 must be positive and finite, got {A!r}")
    if not (np.isfinite(beta) and beta > 0):
        raise InvalidInputError(f"h_stop exists only for a dissipative base beta d > 0, got {beta!r}")
    return bessel_stop_root(beta / (2.0 * np.sqrt(A))) / np.sqrt(A)


@dataclass(frozen=True)
class DenseStop:
    """The complete model's stop point in the linear limit (all lengths in d)."""

    lam: float          # lambda of (m s')' + lambda m s = 0, 1/d^2
    k: float            # Bessel root
    M_stop: float       # hold-up at the stop
    h_stop: float       # M_stop / phi_o (the reported h_stop)
    compacted_thickness: float   # M_stop / phi_c
    Q_c: float
    G_c: float


def dense_limit_hstop(material: Material, state: BulkState, base: BaseCondition | float) -> DenseStop:
    """h_stop of the complete model from its T -> 0 limit, on ``base`` (a base condition, or beta d
    of a Robin base).

    Raises :class:`StressRatioUnattainable` when the dense-limit stress ratio has no real
    root G_c, and InvalidInputError where the base is not dissipative as the layer jams
    (beta_j <= 0), has no closed-form linear limit, or Q_c <= 0 (no bifurcation from the
    static state: h_stop is not given by this limit).
    """
    base = as_base(base)
    phi_c = material.pair.phi_c
    limit = dense_limit(material, state.tan_theta, phi_c)
    if limit.G_c is None:
        raise StressRatioUnattainable(
            "as the flow stops (chi -> infinity) the stress ratio (3.6) has no real root: "
            f"discriminant mu_c^2 + 4 B_c p_c tan^2 = {limit.discriminant:.4g} < 0",
            discriminant=limit.discriminant, tan_theta=state.tan_theta)
    beta = base.jammed_robin_coefficient(material, limit, state.tan_theta)
    if beta is None:
        raise InvalidInputError(f"the {base.name} base has no closed-form linear limit: h_stop by continuation only")
    if not beta > 0:
        raise InvalidInputError(f"h_stop exists only for a dissipative base beta d > 0, got {beta!r}")
    if not limit.Q_c > 0:
        raise InvalidInputError(
            f"Q_c = {limit.Q_c:.4g} <= 0: production does not exceed dissipation as chi -> infinity, "
            "so the flowing branch does not bifurcate from the static state")
    lam = stop_rate(material.eps2, limit.D_c, limit.K_c, limit.Q_c, phi_c)
    k = bessel_stop_root(beta / (2.0 * phi_c * np.sqrt(lam)))
    M_stop = k / np.sqrt(lam)
    return DenseStop(lam=float(lam), k=float(k), M_stop=float(M_stop), h_stop=float(M_stop / state.phi_o),
                     compacted_thickness=float(M_stop / phi_c), Q_c=float(limit.Q_c), G_c=float(limit.G_c))
