"""Asymptotic theory of the layer (sections 4-6), corrected where substitution shows an erratum.

Units: d = particle mass = g = 1; y height above the base, Y depth, m the
overburden (mass above a level, m = phi_o Y in the dense layer), y_dagger =
y/delta, delta = 1/eps the conduction length. c_g = 6 cos(theta)/pi.

Inner equation of the bottom layer (4.3)-(4.5). To leading order in delta/h
the normal stress is the base value, P = F(chi) T = c_g M, so T = P/F(chi) and
the energy balance (3.3) becomes, in chi (P drops out: the layer does not
depend on h),

    d/dy_dagger ( a(chi) dchi/dy_dagger ) = b(chi),                           (4.5)
    a = K_phi F_chi / F^(5/2),   b = (S/eps^2) / F^(3/2),   S = mu G^2 - eps^2 D_phi,

with chi -> chi_o as y_dagger -> infinity (4.8) and the Robin condition
dT/dy = beta T (4.9), i.e. dchi/dy_dagger = -beta delta F/F_chi at the base.
(4.6)-(4.7) are the same equation in phi, expanded; the conservative form
needs no second derivatives. It is autonomous, so q = a chi' obeys
q dq/dchi = a b and

    a chi' = -sign(chi - chi_o) (2 Phi(chi))^(1/2),   Phi(chi) = int_chi_o^chi a b dchi',

a first-order equation integrated from the base value chi_b, which solves
(2 Phi(chi_b))^(1/2)/a(chi_b) = |beta| delta F/F_chi (chi_b > chi_o for beta > 0).
Linearised about chi_o (4.11)-(4.13): chi - chi_o = A exp(-kappa y_dagger) with
kappa^2 = b'(chi_o)/a(chi_o), which equals H(phi_o) of (4.12) (the printed
(4.13) writes exp(-sqrt(H y_dagger)); the square root is of H only).

Dense limit (4.14)-(4.29), corrected. With only the chi-proportional terms,
a = K_c/(F_c^(3/2) chi^(3/2)), b = D_c R_c (1/chi_o - 1/chi)/(F_c^(3/2) chi^(1/2)),
F/F_chi = chi, and psi = (chi/chi_o)^(-1/2) obeys (4.23),
psi'' = alpha^2 (psi^3 - psi), alpha^2 = R_c D_c/(2 K_c chi_o), first integral
psi' = (alpha/sqrt 2)(1 - psi^2):

    psi = (1 - c exp(-sqrt(2) alpha y_dagger)) / (1 + c exp(-sqrt(2) alpha y_dagger))   (4.24 corrected)

(the printed (4.24)-(4.29) have alpha for sqrt(2) alpha). T is proportional to
psi^2 (4.25), so dT/dy = beta T gives 4 sqrt(2) alpha c/(delta (1 - c^2)) = beta
(4.28 corrected), whose root in (-1, 1) is

    c = beta delta / (2 sqrt(2) alpha + sqrt(8 alpha^2 + beta^2 delta^2))      (4.29 corrected)

(c > 0 for a dissipative base, c < 0 for an energising one: the + root of (4.28) for both
signs of beta; the - root that the text prescribes for beta < 0 has |c| > 1). The composite
with the bulk (4.26) is T = (c_g/F_o)(M (psi^2 - 1) + m) in the overburden:
the printed (4.26) has p_c where (4.25) has p_c - B_c G_c^2.

Top layer (5.1)-(5.10). With s = alpha Y/delta and w = s^(1/2) psi, (5.5) is
(s w')' + s w - w^3 = 0 with w(0) = C, w'(0) = C^3 (the regular, zero-flux
solution (5.6)) and w ~ s^(1/2) as s -> infinity. Its algebraic far field is
psi ~ sum a_k s^(-2k), a_0 = 1, a_1 = 1/8, a_2 = 15/128, from

    a_n = ((2n - 5/2)^2 a_(n-1) - N_n)/2,   N_n = the s^(-2n) coefficient of psi^3 without a_n,

a divergent series; a_1 is the dense limit of the bulk correction (3.17).
From (5.2) and chi = chi_o/psi^2, chi/chi_o = s/w^2 and T = (c_g/F_o) m psi^2 =
(c_g/F_o)(phi_o delta/alpha) w(s)^2, finite at the free surface. The printed
(5.12) and (5.13) divide by Psi^2 where (5.2) multiplies. The second singular
solution (5.8) is psi_3 = +-(1/(2 s) - s/3 + ...), not + s/3 as printed.
The high-accuracy solution of (5.5) is in ``fem_chute.solvers.top_layer``; here
the top profile w(s) is a parameter, the printed fit (5.10) by default.

Uniform approximation (5.13), corrected, in the scaled temperature
T* = T F_o/(c_g M) (7.1) and Y* = m/M, k = alpha h/delta = A^(1/2) h:

    T* = psi_b^2 - 1 + w(k Y*)^2 / k,   psi_b = (4.24) at sqrt(2) k (1 - Y*).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from ..errors import BeyondFold, InvalidInputError, NoSteadyFlow, StressRatioUnattainable
from .bulk import BulkState
from .constitutive import rheology
from .dual import Dual
from .material import Material

#: coefficients of the printed polynomial fit (5.10) of Psi(s) s^(1/2), valid for 0 <= s <= 5
PAPER_TOP_POLYNOMIAL = (0.742498, 0.410196, -0.0213402, -0.00272469, 0.000817992, -0.0000585208)

_SQRT2 = np.sqrt(2.0)


def _require_layer(state: BulkState) -> None:
    if state.alpha is None:
        raise InvalidInputError(f"R_c = {state.R_c:.4g} <= 0 at phi_o = {state.phi_o:g}: the dense-limit "
                                "boundary layers (alpha^2 = R_c D_c/(2 K_c chi_o) > 0) do not exist")


# --------------------------------------------------------------------------------------------
# dense-limit bottom layer (4.23)-(4.29), corrected
# --------------------------------------------------------------------------------------------
def robin_constant(alpha_over_delta: float, beta: float) -> float:
    """c of the corrected (4.29) for given alpha/delta (1/d) and beta (1/d), in (-1, 1)."""
    a = float(alpha_over_delta)
    if not (np.isfinite(a) and a > 0):
        raise InvalidInputError(f"alpha/delta must be positive and finite, got {alpha_over_delta!r}")
    return beta / (2.0 * _SQRT2 * a + np.sqrt(8.0 * a * a + beta * beta))


def bottom_layer_constant(state: BulkState, beta: float) -> float:
    """The matching constant c of the corrected (4.29), in (-1, 1); beta in 1/d."""
    _require_layer(state)
    return robin_constant(state.alpha / state.delta, beta)


def bottom_layer_psi(state: BulkState, beta: float, y):
    """psi(y) = (chi/chi_o)^(-1/2) in the bottom layer, corrected (4.24); y in d above the base."""
    c = bottom_layer_constant(state, beta)
    e = c * np.exp(-_SQRT2 * state.alpha * np.asarray(y, dtype=float) / state.delta)
    return (1.0 - e) / (1.0 + e)


def paper_bottom_layer_psi(state: BulkState, beta: float, y):
    """The printed (4.24) with the root of the printed (4.28) in (-1, 1) (alpha for sqrt(2) alpha).

    That root is the + sign of (4.29) for either sign of beta, c = beta delta/(2 alpha +
    (4 alpha^2 + beta^2 delta^2)^(1/2)); the - sign that the text prescribes for beta < 0 has
    |c| > 1, which puts a zero of psi inside the layer. For comparison only.
    """
    _require_layer(state)
    a, bd = state.alpha, beta * state.delta
    c = bd / (2.0 * a + np.sqrt(4.0 * a * a + bd * bd))
    e = c * np.exp(-a * np.asarray(y, dtype=float) / state.delta)
    return (1.0 - e) / (1.0 + e)


def bottom_composite_temperature(state: BulkState, beta: float, mass: float, m):
    """Composite of the bottom layer with the bulk (4.26), corrected, in the overburden m.

    T = (c_g/F_o)(M (psi_b^2 - 1) + m), psi_b the corrected (4.24) at the
    height y = (M - m)/phi_o of the dense layer. Valid below the top layer.
    """
    m = np.asarray(m, dtype=float)
    c_g = 6.0 * np.cos(state.theta) / np.pi
    psi_b = bottom_layer_psi(state, beta, (mass - m) / state.phi_o)
    return c_g / state.F * (mass * (psi_b**2 - 1.0) + m)


# --------------------------------------------------------------------------------------------
# top layer (5.5): far field, fields, the printed fit (5.10)
# --------------------------------------------------------------------------------------------
def top_layer_far_field_coefficients(n_terms: int = 40) -> np.ndarray:
    """a_0..a_(n_terms-1) of the algebraic far field psi ~ sum a_k s^(-2k) of (5.5) (exact recurrence)."""
    if isinstance(n_terms, bool) or not isinstance(n_terms, (int, np.integer)) or n_terms < 1:
        raise InvalidInputError(f"n_terms must be an integer >= 1, got {n_terms!r}")
    a = np.zeros(int(n_terms))
    a[0] = 1.0
    for n in range(1, a.size):
        part = a[:n + 1]   # a_n is still zero here, so this is N_n
        cube_without_a_n = np.convolve(np.convolve(part, part), part)[n]
        a[n] = ((2 * n - 2.5) ** 2 * a[n - 1] - cube_without_a_n) / 2.0
    return a


def top_layer_far_field_terms(s_min: float) -> int:
    """Number of terms of the far-field series before its smallest term at s = s_min (optimal truncation)."""
    a = top_layer_far_field_coefficients(40)
    terms = np.abs(a) * float(s_min) ** (-2.0 * np.arange(a.size))
    return int(np.argmin(terms[1:]) + 1)


def top_layer_far_field(s, n_terms: int | None = None):
    """(w_far, dw_far/ds) of the algebraic far field of (5.5) at s > 0, optimally truncated at min(s)."""
    s = np.asarray(s, dtype=float)
    if s.size == 0 or np.any(s <= 0) or not np.all(np.isfinite(s)):
        raise InvalidInputError("the far-field series of (5.5) needs finite s > 0")
    n = top_layer_far_field_terms(float(np.min(s))) if n_terms is None else int(n_terms)
    a = top_layer_far_field_coefficients(max(n, 1))[:n]
    k = np.arange(n)
    powers = s[..., None] ** (0.5 - 2.0 * k)
    w = np.sum(a * powers, axis=-1)
    dw = np.sum(a * (0.5 - 2.0 * k) * powers / s[..., None], axis=-1)
    return w, dw


def paper_top_polynomial(s):
    """The printed fit (5.10) in the regular variable w = s^(1/2) Psi(s).

    w(s) = sum_k a_k s^k for 0 <= s <= 5 and s^(1/2) beyond (Psi -> 1).
    """
    s = np.asarray(s, dtype=float)
    return np.where(s <= 5.0, np.polyval(PAPER_TOP_POLYNOMIAL[::-1], np.minimum(s, 5.0)), np.sqrt(s))


def top_layer_length(state: BulkState) -> float:
    """phi_o delta/alpha: the overburden per unit of s = alpha Y/delta (solid volume per area, in d)."""
    _require_layer(state)
    return state.phi_o * state.delta / state.alpha


def top_layer_fields(state: BulkState, m, top_profile=paper_top_polynomial):
    """(chi, T) of the dense top layer at overburden m > 0: chi = chi_o s/w^2, T = (c_g/F_o) m w^2/s."""
    m = np.asarray(m, dtype=float)
    if np.any(m <= 0):
        raise InvalidInputError("the top-layer fields are evaluated below the free surface, m > 0")
    length = top_layer_length(state)
    s = m / length
    w = top_profile(s)
    c_g = 6.0 * np.cos(state.theta) / np.pi
    return state.chi_o * s / w**2, c_g / state.F * length * w**2


# --------------------------------------------------------------------------------------------
# uniform approximation (5.13), corrected
# --------------------------------------------------------------------------------------------
def composite_scaled_temperature(k: float, c: float, depth_fraction, top_profile=paper_top_polynomial):
    """T* of the corrected (5.13) at Y* = depth/h: psi_b^2 - 1 + w(k Y*)^2/k.

    ``k`` = alpha h/delta = A^(1/2) h > 0 (layer height in units of the
    conduction layer), ``c`` the Robin constant (4.29) corrected.
    """
    if not (np.isfinite(k) and k > 0):
        raise InvalidInputError(f"k = A^(1/2) h must be positive and finite, got {k!r}")
    Y = np.asarray(depth_fraction, dtype=float)
    e = c * np.exp(-_SQRT2 * k * (1.0 - Y))
    psi_b = (1.0 - e) / (1.0 + e)
    return psi_b**2 - 1.0 + top_profile(k * Y) ** 2 / k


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
    k = mass / top_layer_length(state)
    T_star = composite_scaled_temperature(k, bottom_layer_constant(state, beta), m / mass, top_profile)
    return c_g * mass / state.F * T_star


# --------------------------------------------------------------------------------------------
# inner equation of the bottom layer (4.5), its linearisation (4.11)-(4.13)
# --------------------------------------------------------------------------------------------
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(48)


@dataclass(frozen=True)
class InnerEquation:
    """The bottom-layer equation (4.5) in chi: (a chi')' = b(chi), ' = d/dy_dagger.

    Subclasses give ``terms(chi)`` = (a, b, g): the conductance a(chi), the
    source b(chi) as a Dual in chi and g = F/F_chi of the base condition
    chi' = -beta delta g. ``chi_floor`` is the smallest admissible chi.
    """

    chi_o: float
    delta: float
    chi_floor: float

    def terms(self, chi) -> tuple[np.ndarray, Dual, np.ndarray]:
        raise NotImplementedError

    def first_integral(self, chi) -> np.ndarray:
        """Phi(chi) = int_chi_o^chi a b dchi' (48-point Gauss-Legendre in log chi)."""
        chi = np.atleast_1d(np.asarray(chi, dtype=float))
        lo, hi = np.log(self.chi_o), np.log(chi)
        half = 0.5 * (hi - lo)
        x = np.exp(0.5 * (hi + lo)[:, None] + half[:, None] * _GAUSS_X[None, :])
        a, b, _ = self.terms(x.ravel())
        return ((a * b.val * x.ravel()).reshape(x.shape) * _GAUSS_W).sum(axis=1) * half

    @cached_property
    def kappa(self) -> float:
        """kappa = (b'(chi_o)/a(chi_o))^(1/2): chi - chi_o ~ exp(-kappa y_dagger) (4.11)-(4.13)."""
        a, b, _ = self.terms(np.array([self.chi_o]))
        k2 = float(b.der[0] / a[0])
        if not k2 > 0:
            raise NoSteadyFlow(f"b'(chi_o)/a(chi_o) = {k2:.4g} <= 0: no decaying bottom layer (H <= 0)", kappa2=k2)
        return float(np.sqrt(k2))

    def slope(self, chi) -> np.ndarray:
        """dchi/dy_dagger on the branch decaying to chi_o (linear within 1e-7 chi_o of it, where
        Phi is a rounding-sized difference)."""
        chi = np.atleast_1d(np.asarray(chi, dtype=float))
        offset = chi - self.chi_o
        out = -self.kappa * offset
        far = np.abs(offset) >= 1e-7 * self.chi_o
        if np.any(far):
            Phi = np.maximum(self.first_integral(chi[far]), 0.0)
            out[far] = -np.sign(offset[far]) * np.sqrt(2.0 * Phi) / self.terms(chi[far])[0]
        return out

    def base_value(self, beta: float) -> float:
        """chi at the base: |chi'| = |beta| delta F/F_chi on the decaying branch, beta in 1/d.

        Raises :class:`BeyondFold` (beta < 0) or :class:`NoSteadyFlow` (beta > 0)
        when no base value satisfies the Robin condition.
        """
        if beta == 0:
            return self.chi_o
        bd = abs(beta) * self.delta
        side = np.sign(beta)

        def mismatch(u):
            chi = np.array([self.chi_o * np.exp(side * u)])
            a, _, g = self.terms(chi)
            return float(np.sqrt(2.0 * max(self.first_integral(chi)[0], 0.0)) / a[0] - bd * g[0])

        u_max = (1.0 - 1e-9) * (np.log(self.chi_o / self.chi_floor) if side < 0 else np.log(1e8))
        grid = np.append(1e-6 * 2.0 ** np.arange(int(np.ceil(np.log2(u_max / 1e-6)))), u_max)
        u_lo = 0.0
        for u in grid[grid <= u_max]:
            try:
                if mismatch(u) > 0:
                    return float(self.chi_o * np.exp(side * brentq(mismatch, u_lo, u, xtol=1e-15, rtol=1e-15)))
            except StressRatioUnattainable:
                break   # beyond the densest chi with a real stress-ratio root
            u_lo = u
        cls = BeyondFold if beta < 0 else NoSteadyFlow
        raise cls(f"the bottom-layer equation (4.5) has no base value for beta d = {beta:g}: the Robin flux "
                  "exceeds what a layer decaying to the bulk can carry", beta=beta)

    def profile(self, beta: float, y, rtol: float = 1e-12) -> np.ndarray:
        """chi(y) of the inner solution at heights y >= 0 (in d), from the base value upwards
        (DOP853 with relative tolerance ``rtol``)."""
        y = np.asarray(y, dtype=float)
        if np.any(y < 0) or not np.all(np.isfinite(y)):
            raise InvalidInputError("heights y must be finite and >= 0")
        chi_b = self.base_value(beta)
        if chi_b == self.chi_o or y.size == 0:
            return np.full(y.shape, self.chi_o)
        t = y.ravel() / self.delta
        order = np.argsort(t)
        sol = solve_ivp(lambda _, c: self.slope(c), (0.0, float(t[order[-1]])), [chi_b], method="DOP853",
                        t_eval=t[order], rtol=rtol, atol=0.1 * rtol * self.chi_o)
        if sol.status != 0:
            raise NoSteadyFlow(f"integration of the bottom-layer equation (4.5) failed: {sol.message}")
        out = np.empty(t.size)
        out[order] = sol.y[0]
        return out.reshape(y.shape)

    def linearised_profile(self, beta: float, y) -> np.ndarray:
        """(4.13) in chi: chi_o + A exp(-kappa y/delta), A from the linearised Robin condition.

        A small-amplitude formula (|chi - chi_o| << chi_o): for a strongly energising base it
        can fall below zero near the base, where it has no meaning.
        """
        g = self.terms(np.array([self.chi_o]))[2][0]
        A = beta * self.delta * g / self.kappa
        return self.chi_o + A * np.exp(-self.kappa * np.asarray(y, dtype=float) / self.delta)


@dataclass(frozen=True, kw_only=True)
class CompleteInnerEquation(InnerEquation):
    """(4.5) with the full Table 1 rheology at the bulk inclination."""

    material: Material
    tan_theta: float

    def terms(self, chi):
        r = rheology(self.material, self.tan_theta, chi=np.asarray(chi, dtype=float))
        return r.K.val * r.F.der / r.F.val**2.5, (r.S / self.material.eps2) / r.F**1.5, r.F.val / r.F.der


@dataclass(frozen=True, kw_only=True)
class DenseInnerEquation(InnerEquation):
    """(4.5) with the dense-limit coefficients (4.14) and Q = R_c (1/chi_o - 1/chi) (4.17): (4.22)."""

    K_c: float
    D_c: float
    F_c: float
    R_c: float

    def terms(self, chi):
        x = Dual(np.asarray(chi, dtype=float), 1.0)
        b = self.D_c * self.R_c * (1.0 / self.chi_o - 1.0 / x) / (self.F_c**1.5 * x**0.5)
        return self.K_c / (self.F_c * x.val) ** 1.5, b, x.val


def inner_equation(material: Material, state: BulkState) -> CompleteInnerEquation:
    """The bottom-layer equation (4.5) of ``material`` at its bulk state."""
    return CompleteInnerEquation(chi_o=state.chi_o, delta=state.delta, chi_floor=material.pair.chi_0,
                                 material=material, tan_theta=state.tan_theta)


def dense_inner_equation(state: BulkState) -> DenseInnerEquation:
    """The dense-limit bottom-layer equation (4.22) at the bulk state (its solution is (4.24))."""
    _require_layer(state)
    dense = state.dense
    if dense.F_c is None:
        raise StressRatioUnattainable("the dense-limit stress ratio has no real root G_c",
                                      discriminant=dense.discriminant)
    return DenseInnerEquation(chi_o=state.chi_o, delta=state.delta, chi_floor=1e-12 * state.chi_o,
                              K_c=dense.K_c, D_c=dense.D_c, F_c=dense.F_c, R_c=state.R_c)


def inner_forcing(material: Material, tan_theta: float, phi) -> np.ndarray:
    """The right-hand side of (4.6), F(phi) of (4.7): F_n/(F_n' K_phi) (mu G^2/eps^2 - D_phi).

    (F_n = p - B G^2; primes d/dphi at fixed theta.) Its slope at phi_o is H (4.12).
    """
    r = rheology(material, tan_theta, phi=np.asarray(phi, dtype=float))
    return r.F.val / (r.F.der * r.K.val) * r.S.val / material.eps2
