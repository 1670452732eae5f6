"""Asymptotic solutions of the boundary layers (sections 4-5) in the dense limit.

Bottom layer (4.21)-(4.29), corrected. With psi = (chi/chi_o)^(-1/2) the dense
layer equation (4.23), 2 psi'' = 2 alpha^2 (psi^3 - psi) in y_dagger = y/delta,
has the first integral psi' = (alpha/sqrt 2)(1 - psi^2); its solution tending to
1 is

    psi = (1 - c exp(-sqrt(2) alpha y_dagger)) / (1 + c exp(-sqrt(2) alpha y_dagger))   (4.24 corrected)

(the printed (4.24) has alpha in place of sqrt(2) alpha). T is proportional to
psi^2 (4.25), so the Robin condition dT/dy = beta T at the base gives
4 sqrt(2) alpha c / (delta (1 - c^2)) = beta (4.28 corrected), whose root in
(-1, 1) is

    c = beta delta / (2 sqrt(2) alpha + sqrt(8 alpha^2 + beta^2 delta^2))         (4.29 corrected)

(c > 0 for a dissipative base, c < 0 for an energising one).

Top layer (5.5): psi_1 ~ C s^(-1/2) as s = alpha Y_dagger -> 0, so chi = chi_o/psi^2
vanishes like s and T = (6 phi_o cos(theta)/(pi F_o)) Y psi^2 tends to the
constant c_g phi_o C^2 delta/(alpha F_o). The printed (5.12) and (5.13) divide by
Psi^2 where T = a Y / chi = a Y psi^2 / chi_o multiplies by it; the code follows
(5.2) and chi = chi_o / psi^2.
"""

from __future__ import annotations

import numpy as np

from .bulk import BulkState

#: coefficients of the printed polynomial fit (5.10) of Psi(s) s^(1/2), valid for 0 <= s <= 5
PAPER_TOP_POLYNOMIAL = (0.742498, 0.410196, -0.0213402, -0.00272469, 0.000817992, -0.0000585208)


def bottom_layer_constant(state: BulkState, beta: float) -> float:
    """The matching constant c of the corrected (4.29), in (-1, 1); beta in 1/d."""
    a, bd = state.alpha, beta * state.delta
    return bd / (2.0 * np.sqrt(2.0) * a + np.sqrt(8.0 * a * a + bd * bd))


def bottom_layer_psi(state: BulkState, beta: float, y):
    """psi(y) = (chi/chi_o)^(-1/2) in the bottom layer, corrected (4.24); y in d above the base."""
    c = bottom_layer_constant(state, beta)
    e = c * np.exp(-np.sqrt(2.0) * state.alpha * np.asarray(y, dtype=float) / state.delta)
    return (1.0 - e) / (1.0 + e)


def paper_top_polynomial(s):
    """The printed fit (5.10) in the regular variable w = s^(1/2) Psi(s).

    w(s) = sum_k a_k s^k for 0 <= s <= 5 and s^(1/2) beyond (Psi -> 1).
    """
    s = np.asarray(s, dtype=float)
    return np.where(s <= 5.0, np.polyval(PAPER_TOP_POLYNOMIAL[::-1], np.minimum(s, 5.0)), np.sqrt(s))


def composite_temperature(state: BulkState, beta: float, mass: float, m, top_profile=paper_top_polynomial):
    """Uniform approximation (5.13), corrected, as a function of the overburden m.

    T = (c_g/F_o) [M (psi_b^2 - 1) + m Psi(s)^2],  s = alpha Y/delta, with
    c_g = 6 cos(theta)/pi, the bulk normal-stress function F_o, height above the
    base y = (M - m)/phi_o and depth Y = m/phi_o (the dense layer compacted at
    phi_o). Since m Psi^2 = (phi_o delta/alpha) w(s)^2 with the regular
    w = s^(1/2) Psi, ``top_profile`` gives w(s); T tends to the finite
    (c_g/F_o)(phi_o delta/alpha) w(0)^2 at the free surface.
    """
    m = np.asarray(m, dtype=float)
    c_g = 6.0 * np.cos(state.theta) / np.pi
    psi_b = bottom_layer_psi(state, beta, (mass - m) / state.phi_o)
    top_length = state.phi_o * state.delta / state.alpha
    w = top_profile(m / top_length)
    return c_g / state.F * (mass * (psi_b**2 - 1.0) + top_length * w**2)
