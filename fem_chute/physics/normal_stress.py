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

import numpy as np

from ..errors import StressRatioUnattainable
from .constitutive import Rheology, rheology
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


def _solve(evaluate, v0, target, lo, hi, log_variable: bool):
    """Newton for F(v) = target inside a bracket [lo, hi] with F(lo) <= target <= F(hi).

    F is increasing. A Newton step that leaves the (shrinking) bracket is replaced
    by bisection (geometric in the log variable). Converged when the residual is at
    rounding level or the bracket has closed.
    """
    v = np.clip(v0, lo, hi)
    for _ in range(200):
        r = evaluate(v)
        F, dF = r.F.val, r.F.der
        residual = F - target
        converged = np.abs(residual) <= 4e-16 * target
        if np.all(converged):
            break
        lo = np.where(residual < 0, v, lo)
        hi = np.where(residual > 0, v, hi)
        step = residual / dF
        new = v * np.exp(-np.clip(step / v, -5.0, 5.0)) if log_variable else v - step
        outside = ~((new > lo) & (new < hi)) | ~np.isfinite(new)
        middle = np.sqrt(lo * hi) if log_variable else 0.5 * (lo + hi)
        new = np.where(converged, v, np.where(outside, middle, new))
        if np.all((new == v) | converged):
            break
        v = new
    return v


def _dense_bracket(evaluate, target, chi_low):
    """An upper chi with F >= target, found by growing from chi_low (F ~ F_c chi)."""
    hi = np.full(target.shape, 2.0 * chi_low)
    for _ in range(200):
        short = evaluate(hi).F.val < target
        if not np.any(short):
            return hi
        hi = np.where(short, 4.0 * hi, hi)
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
    F_half = float(rheology(material, tan_theta, phi=np.array([phi_half])).F.val[0])
    dilute = F_target <= F_half
    shape = F_target.shape
    flat = F_target.ravel()
    dilute_flat = dilute.ravel()
    v = np.empty_like(flat)
    if np.any(dilute_flat):
        t = flat[dilute_flat]
        start = (np.clip(pair.phi(guess.ravel()[dilute_flat]), 1e-300, phi_half) if guess is not None
                 else np.minimum(np.pi * t / 6.0, phi_half))
        v[dilute_flat] = _solve(lambda p: rheology(material, tan_theta, phi=p), start, t,
                                np.zeros(t.shape), np.full(t.shape, phi_half), log_variable=False)
    if np.any(~dilute_flat):
        t = flat[~dilute_flat]
        chi_half = float(pair.chi(phi_half))
        c_dense = material.coefficient("p").dense(pair.phi_c)
        start = guess.ravel()[~dilute_flat] if guess is not None else np.maximum(chi_half, 2.0 * t / c_dense)
        evaluate = lambda c: rheology(material, tan_theta, chi=c)
        upper = _dense_bracket(evaluate, t, chi_half)
        v[~dilute_flat] = _solve(evaluate, start, t, np.full(t.shape, chi_half), upper, log_variable=True)
    # evaluate once more at the converged points, each half in its own variable
    out_phi = np.where(dilute_flat, v, 0.0)
    out_chi = np.where(dilute_flat, 0.0, v)
    r_d = rheology(material, tan_theta, phi=np.where(dilute_flat, out_phi, phi_half))
    r_c = rheology(material, tan_theta, chi=np.where(dilute_flat, pair.chi(phi_half), out_chi))
    fields = {}
    for name in ("phi", "chi", "p", "mu", "D", "K", "B", "G", "F", "S", "Q"):
        a, b = getattr(r_d, name), getattr(r_c, name)
        val = np.where(dilute_flat, a.val, b.val).reshape(shape)
        der = np.where(dilute_flat, a.der, b.der).reshape(shape)
        fields[name] = type(a)(val, der)
    if not np.allclose(fields["F"].val, F_target, rtol=1e-10, atol=0.0):
        bad = np.argmax(np.abs(fields["F"].val - F_target) / F_target)
        raise StressRatioUnattainable(
            f"no density gives the normal stress F = {F_target.ravel()[bad]:.6g} with a real root of the "
            "stress ratio (3.6)", F_target=float(F_target.ravel()[bad]))
    return PointDensity(Rheology(**fields), 1.0 / fields["F"].der)
