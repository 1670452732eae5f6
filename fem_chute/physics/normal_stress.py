"""Invert the normal-stress function: the density at which P = F T, pointwise.

In the overburden coordinate the momentum balance is algebraic, F(phi) T = c m,
so at a point with temperature T the density is fixed by F = c m / T. F rises
monotonically from 0 (phi = 0) to infinity (phi -> phi_c). The inversion is
done in the variable that keeps full relative precision at each end: phi on
the dilute half (phi <= phi_c/2, where chi - chi(0) ~ phi would lose digits)
and ln chi on the dense half (where phi_c - phi ~ 1/chi would). The result
carries derivatives with respect to T and to the target F.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import StressRatioUnattainable
from .constitutive import Rheology, rheology, rheology_at, stress_ratio_discriminant
from .dual import Dual
from .material import Material


@dataclass(frozen=True)
class PointDensity:
    """The rheology at the density where F(phi) = F_target, with dv/dF_target.

    ``rheology`` holds Duals with derivatives with respect to an internal
    variable v (phi on the dilute half, chi on the dense half); ``dv_dF`` is
    1 / (dF/dv), so d(anything)/dF_target = anything.der * dv_dF.
    """

    rheology: Rheology
    dv_dF: np.ndarray

    @property
    def chi(self) -> np.ndarray:
        return self.rheology.chi.val

    @property
    def phi(self) -> np.ndarray:
        return self.rheology.phi.val


_FIELDS = ("phi", "chi", "p", "mu", "D", "K", "B", "G", "F", "S", "Q")


@dataclass(frozen=True)
class _LogTable:
    """log v against log F on a grid, with the slopes d log v/d log F = F/(v dF/dv): a cubic
    Hermite interpolant of the inverse (within ~3e-10 of the root on the 1600-point grids used
    here, so that one Newton step of the inversion reaches rounding)."""

    log_F: np.ndarray
    log_v: np.ndarray
    slope: np.ndarray

    @classmethod
    def of(cls, v, r) -> "_LogTable":
        return cls(np.log(r.F.val), np.log(v), r.F.val / (v * r.F.der))

    def __call__(self, log_F):
        k = np.clip(np.searchsorted(self.log_F, log_F) - 1, 0, self.log_F.size - 2)
        h = self.log_F[k + 1] - self.log_F[k]
        t = (log_F - self.log_F[k]) / h
        t2, t3 = t * t, t * t * t
        return np.exp((2 * t3 - 3 * t2 + 1) * self.log_v[k] + (t3 - 2 * t2 + t) * h * self.slope[k]
                      + (3 * t2 - 2 * t3) * self.log_v[k + 1] + (t3 - t2) * h * self.slope[k + 1])


@dataclass(frozen=True)
class _StartTable:
    """The inverse of F on a geometric grid of each half (phi on the dilute one, chi on the
    dense one), to start the inversion close to the root when no guess is given."""

    F_half: float
    dilute: _LogTable
    dense: _LogTable

    def dilute_start(self, F):
        """phi near the root; below the table F ~ 6 phi/pi (the dilute limit of p)."""
        log_F = np.log(np.maximum(F, 1e-300))    # F <= 0 has no root: rejected after the solve
        return np.where(log_F < self.dilute.log_F[0], np.pi * F / 6.0, self.dilute(log_F))

    def dense_start(self, F):
        """chi near the root; beyond the table F ~ F_c chi."""
        log_F = np.log(np.maximum(F, 1e-300))
        beyond = np.exp(self.dense.log_v[-1] + log_F - self.dense.log_F[-1])
        return np.where(log_F > self.dense.log_F[-1], beyond, self.dense(log_F))


@lru_cache(maxsize=64)
def _start_table(material: Material, tan_theta: float, points: int = 1600) -> _StartTable:
    """The start table of a material and inclination (built once: two rheology evaluations).
    The dense grid stops before the first chi at which the stress ratio has no real root."""
    pair = material.pair
    phi_half = 0.5 * pair.phi_c
    phi = phi_half * np.geomspace(1e-12, 1.0, points)
    dilute = rheology(material, tan_theta, phi=phi)
    chi = float(pair.chi(phi_half)) * np.geomspace(1.0, 1e10, points)
    chi = chi[np.cumprod(stress_ratio_discriminant(material, tan_theta, chi) > 1e-12).astype(bool)]
    return _StartTable(float(dilute.F.val[-1]), _LogTable.of(phi, dilute),
                       _LogTable.of(chi, rheology(material, tan_theta, chi=chi)))


def _solve(evaluate, v0, target, lo, hi, log_variable, first=None):
    """Newton for F(v) = target inside a bracket [lo, hi] with F(lo) <= target <= F(hi).

    F is increasing. A Newton step that leaves the (shrinking) bracket is replaced
    by bisection (geometric where ``log_variable``, a mask: the dense half's ln chi). A
    point has converged when its residual is at rounding level, when the Newton step it
    would take is below 4e-15 relative, or when it was reached by a Newton step of
    relative size below 1e-9 (Newton converges quadratically, so the error left is below
    1e-16 relative; F itself is only accurate to a few units of rounding, which a residual
    test alone would chase for many more steps). ``first``: the rheology at v0 if already
    evaluated (v0 inside the bracket). Returns the root and the rheology evaluated there.
    """
    v = np.clip(v0, lo, hi)
    small_step = np.zeros(v.shape, dtype=bool)
    for iteration in range(200):
        r = first if iteration == 0 and first is not None else evaluate(v)
        F, dF = r.F.val, r.F.der
        residual = F - target
        step = residual / dF
        converged = (np.abs(residual) <= 4e-16 * target) | (np.abs(step) <= 4e-15 * np.abs(v)) | small_step
        if np.all(converged):
            break
        lo = np.where(residual < 0, v, lo)
        hi = np.where(residual > 0, v, hi)
        new = np.where(log_variable, v * np.exp(-np.clip(step / v, -5.0, 5.0)), v - step)
        outside = ~((new > lo) & (new < hi)) | ~np.isfinite(new)
        middle = np.where(log_variable, np.sqrt(lo * hi), 0.5 * (lo + hi))
        new = np.where(converged, v, np.where(outside, middle, new))
        if np.all(new == v):
            break
        small_step = ~outside & (np.abs(new - v) <= 1e-9 * np.abs(v))
        v = new
    return v, r


def _state(pair, v, dilute):
    """Duals (phi, chi) at values v of each point's own variable: phi where ``dilute``, else chi."""
    phi, dphi, chi, dchi = (np.empty(v.shape) for _ in range(4))
    dense = ~dilute
    phi[dilute], dphi[dilute] = v[dilute], 1.0
    chi[dilute], dchi[dilute] = pair.chi(v[dilute]), pair.dchi_dphi(v[dilute])
    chi[dense], dchi[dense] = v[dense], 1.0
    phi[dense], dphi[dense] = pair.phi(v[dense]), pair.dphi_dchi(v[dense])
    return Dual(phi, dphi), Dual(chi, dchi)


def _dense_bracket(evaluate, v, target, dilute, chi_low):
    """Upper ends of the bracket on the dense half (inf on the dilute one): chi values with
    F >= target, from 2 v, grown by 4 where short (F ~ F_c chi)."""
    dense = ~dilute
    hi = np.full(v.shape, np.inf)
    hi_dense = np.maximum(2.0 * v[dense], 2.0 * chi_low)
    no_dilute = np.zeros(hi_dense.size, dtype=bool)
    for _ in range(200):
        short = evaluate(hi_dense, no_dilute).F.val < target[dense]
        if not np.any(short):
            hi[dense] = hi_dense
            return hi
        hi_dense = np.where(short, 4.0 * hi_dense, hi_dense)
    raise StressRatioUnattainable("the normal stress cannot be reached at any density")


#: a start within this relative distance of the root is finished by one first-order (Taylor)
#: update of the rheology evaluated there: the error left, O(step^2), is below rounding
TAYLOR_STEP = 1e-8


def _taylor(r: Rheology, dv) -> Rheology:
    """The rheology moved by dv along its variable to first order (values; derivatives kept)."""
    return Rheology(**{name: Dual(getattr(r, name).val + getattr(r, name).der * dv, getattr(r, name).der)
                       for name in _FIELDS})


def density_for_normal_stress(material: Material, tan_theta: float, F_target, guess=None) -> PointDensity:
    """phi (and chi) with F(phi) = F_target > 0, elementwise, with derivatives.

    ``guess`` (chi values, e.g. from the previous Newton iterate) speeds up the
    inversion. Raises :class:`StressRatioUnattainable` if some target exceeds
    the largest F for which the stress ratio has a real root. Both halves are solved
    together, each point in its own variable, so that every Newton step of the
    inversion is one evaluation of the rheology; from the start table (or a good guess)
    the root is within TAYLOR_STEP and that one evaluation is all it takes.
    """
    F_target = np.asarray(F_target, dtype=float)
    pair = material.pair
    phi_half = 0.5 * pair.phi_c
    chi_half = float(pair.chi(phi_half))
    table = _start_table(material, tan_theta)
    shape = F_target.shape
    flat = F_target.ravel()
    dilute = flat <= table.F_half
    dense = ~dilute
    start = np.empty(flat.shape)
    start[dilute] = table.dilute_start(flat[dilute])
    start[dense] = table.dense_start(flat[dense])
    if guess is not None:
        guess = np.asarray(guess, dtype=float).ravel()
        usable = np.isfinite(guess) & (guess > pair.chi_0)
        from_guess = pair.phi(np.where(usable, guess, 2.0 * pair.chi_0)[dilute])
        start[dilute] = np.where(usable[dilute], np.clip(from_guess, 1e-3 * start[dilute], phi_half), start[dilute])
        start[dense] = np.where(usable[dense], np.maximum(guess[dense], chi_half), start[dense])
    evaluate = lambda v, mask: rheology_at(material, tan_theta, *_state(pair, v, mask))
    start = np.where(dilute, np.clip(start, 0.0, phi_half), np.maximum(start, chi_half))
    at_start = evaluate(start, dilute)
    step = (at_start.F.val - flat) / at_start.F.der
    if np.all(np.abs(step) <= TAYLOR_STEP * start):     # the usual case: a table or predictor start
        r = _taylor(at_start, -step)
    else:
        lo = np.where(dilute, 0.0, chi_half)
        hi = np.where(dilute, phi_half, _dense_bracket(evaluate, start, flat, dilute, chi_half))
        _, r = _solve(lambda v: evaluate(v, dilute), start, flat, lo, hi, dense, first=at_start)
    fields = {name: Dual(getattr(r, name).val.reshape(shape), getattr(r, name).der.reshape(shape))
              for name in _FIELDS}
    if not np.allclose(fields["F"].val, F_target, rtol=1e-10, atol=0.0):
        bad = np.argmax(np.abs(fields["F"].val - F_target) / F_target)
        raise StressRatioUnattainable(
            f"no density gives the normal stress F = {F_target.ravel()[bad]:.6g} with a real root of the "
            "stress ratio (3.6)", F_target=float(F_target.ravel()[bad]))
    return PointDensity(Rheology(**fields), 1.0 / fields["F"].der)
