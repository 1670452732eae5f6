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
from .constitutive import Rheology, rheology, stress_ratio_discriminant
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


def _solve(evaluate, v0, target, lo, hi, log_variable: bool, first=None):
    """Newton for F(v) = target inside a bracket [lo, hi] with F(lo) <= target <= F(hi).

    F is increasing. A Newton step that leaves the (shrinking) bracket is replaced
    by bisection (geometric in the log variable). A point has converged when its
    residual is at rounding level, when the Newton step it would take is below 4e-15
    relative, or when it was reached by a Newton step of relative size below 1e-9
    (Newton converges quadratically, so the error left is below 1e-16 relative; F itself
    is only accurate to a few units of rounding, which a residual test alone would
    chase for many more steps). ``first``: the rheology at v0 if already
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
        new = v * np.exp(-np.clip(step / v, -5.0, 5.0)) if log_variable else v - step
        outside = ~((new > lo) & (new < hi)) | ~np.isfinite(new)
        middle = np.sqrt(lo * hi) if log_variable else 0.5 * (lo + hi)
        new = np.where(converged, v, np.where(outside, middle, new))
        if np.all(new == v):
            break
        small_step = ~outside & (np.abs(new - v) <= 1e-9 * np.abs(v))
        v = new
    return v, r


def _dense_bracket(evaluate, target, start, chi_low):
    """Upper chi values with F >= target, and the rheology at ``start``: one evaluation of
    both sets of points (its cost hardly depends on their number), then growth by 4 where
    short (F ~ F_c chi)."""
    n = target.size
    hi = np.maximum(2.0 * start, 2.0 * chi_low)
    both = evaluate(np.concatenate([start, hi]))
    at_start = Rheology(**{name: Dual(getattr(both, name).val[:n], getattr(both, name).der[:n])
                           for name in _FIELDS})
    short = both.F.val[n:] < target
    for _ in range(200):
        if not np.any(short):
            return hi, at_start
        hi = np.where(short, 4.0 * hi, hi)
        short = evaluate(hi).F.val < target
    raise StressRatioUnattainable("the normal stress cannot be reached at any density")


def density_for_normal_stress(material: Material, tan_theta: float, F_target, guess=None) -> PointDensity:
    """phi (and chi) with F(phi) = F_target > 0, elementwise, with derivatives.

    ``guess`` (chi values, e.g. from the previous Newton iterate) speeds up the
    inversion. Raises :class:`StressRatioUnattainable` if some target exceeds
    the largest F for which the stress ratio has a real root.
    """
    F_target = np.asarray(F_target, dtype=float)
    pair = material.pair
    phi_half = 0.5 * pair.phi_c
    table = _start_table(material, tan_theta)
    dilute = (F_target <= table.F_half).ravel()
    shape = F_target.shape
    flat = F_target.ravel()
    guess = None if guess is None else np.asarray(guess, dtype=float).ravel()
    usable = None if guess is None else np.isfinite(guess) & (guess > pair.chi_0)
    parts = []      # (mask, rheology at the root in the half's own variable)
    if np.any(dilute):
        t = flat[dilute]
        start = table.dilute_start(t)
        if guess is not None:
            start = np.where(usable[dilute], np.clip(pair.phi(np.where(usable, guess, 2.0 * pair.chi_0)[dilute]),
                                                     1e-3 * start, phi_half), start)
        _, r = _solve(lambda p: rheology(material, tan_theta, phi=p), start, t,
                      np.zeros(t.shape), np.full(t.shape, phi_half), log_variable=False)
        parts.append((dilute, r))
    if not np.all(dilute):
        t = flat[~dilute]
        chi_half = float(pair.chi(phi_half))
        start = table.dense_start(t)
        if guess is not None:
            start = np.where(usable[~dilute], np.maximum(guess[~dilute], chi_half), start)
        evaluate = lambda c: rheology(material, tan_theta, chi=c)
        upper, at_start = _dense_bracket(evaluate, t, start, chi_half)
        _, r = _solve(evaluate, start, t, np.full(t.shape, chi_half), upper, log_variable=True, first=at_start)
        parts.append((~dilute, r))
    fields = {}
    for name in _FIELDS:
        val, der = np.empty(flat.shape), np.empty(flat.shape)
        for mask, r in parts:
            val[mask], der[mask] = getattr(r, name).val, getattr(r, name).der
        fields[name] = Dual(val.reshape(shape), der.reshape(shape))
    if not np.allclose(fields["F"].val, F_target, rtol=1e-10, atol=0.0):
        bad = np.argmax(np.abs(fields["F"].val - F_target) / F_target)
        raise StressRatioUnattainable(
            f"no density gives the normal stress F = {F_target.ravel()[bad]:.6g} with a real root of the "
            "stress ratio (3.6)", F_target=float(F_target.ravel()[bad]))
    return PointDensity(Rheology(**fields), 1.0 / fields["F"].der)
