"""Where a steady flow can exist: decided from the bulk state and the rheology, before any solve.

* The stress-ratio limit. A flowing state needs, at every level, a density at which the stress
  ratio (3.6) has a real principal root: the admissible set A of chi where the relative
  discriminant (mu^2 + 4 B p tan^2)/mu^2 is positive (``admissible_densities``). A continuation
  that stalls with its state within ``stress_margin`` of the end of A has reached that end
  (``stress_limit`` finds the end above a density), not a fold.
* The energy bound on h_stop (``energy_bound``, docs/errors.md): a lower bound on the hold-up
  of any flowing state on a dissipative base, from the energy balance over the layer and the
  extremes of production and conduction over A.
* ``check_existence``: the no-flow results these and the linear limit (``physics.hstop``)
  decide for a scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import BelowHStop, InvalidInputError, NoBoundaryLayer, StressRatioUnattainable
from .base import DISSIPATIVE, BaseCondition, bulk_base_state
from .bulk import BulkState
from .constitutive import rheology, stress_ratio_discriminant
from .hstop import dense_limit_hstop, stop_criticality
from .material import Material

#: a stalled branch whose relative stress-ratio discriminant fell below this has reached the
#: end of the principal root of (3.6), not a fold
STRESS_RATIO_MARGIN = 1e-2


def stress_margin(material: Material, state: BulkState) -> float:
    """The relative discriminant of (3.6) below which a stalled branch counts as ended at the end
    of the principal root: STRESS_RATIO_MARGIN, or a tenth of the bulk's own where the bulk sits
    that close to the double root (there every state is near the limit, and only one much closer
    to it than the bulk counts)."""
    bulk = float(stress_ratio_discriminant(material, state.tan_theta, np.array([state.chi_o]))[0])
    return min(STRESS_RATIO_MARGIN, 0.1 * bulk)


def stress_limit(material, tan_theta: float, chi_from: float, margin: float = STRESS_RATIO_MARGIN) -> float | None:
    """The densest chi above ``chi_from`` before the relative discriminant of the stress
    ratio (3.6) first falls below ``margin`` (None if it never does up to 1e14)."""
    chi = np.geomspace(max(chi_from, material.pair.chi_0 * (1 + 1e-9)), 1e14, 400)
    with np.errstate(all="ignore"):
        disc = stress_ratio_discriminant(material, tan_theta, chi)
    low = np.nonzero(~(disc > margin))[0]
    if low.size == 0:
        return None
    return float(chi[max(low[0] - 1, 0)])


#: the energy bound classifies a layer as static only below this fraction of the computed bound
ENERGY_BOUND_SAFETY = 0.95


@dataclass(frozen=True)
class EnergyBound:
    """A lower bound on the hold-up of any flowing state on a dissipative base.

    Integrating the energy equation over the layer (zero flux at the free surface,
    dT/dy = beta T at the base) gives int_0^M S T^(3/2)/phi dm = beta K_b T_b^(3/2), and
    the momentum balance gives T = c m / F(chi) everywhere. Every density in a flowing
    state must lie in the set A where the stress ratio (3.6) has a real principal root.
    With Lambda = sup over A of max(S, 0)/(F^(3/2) phi) and kappa = inf over A of
    K/F^(3/2):

        beta kappa (c M)^(3/2) <= beta K_b T_b^(3/2) = int S T^(3/2)/phi dm <= Lambda c^(3/2) (2/5) M^(5/2),

    so a flowing state needs M >= M_min = (5/2) beta kappa / Lambda. It is tiny where the
    production S > 0 is available at dense states (h_stop of the linear limit is far
    above it), and large where the principal root ends just above the bulk density (the
    bulk at the double root of (3.6)): then no density with a real root produces enough
    heat. Lambda = 0 (S <= 0 on all of A) gives M_min = inf. Evaluated on a grid of A
    (about 170 points per decade of chi - chi(0), the ends of its intervals found by
    bisection; an independent recomputation on a 30000-point grid agrees to 1e-5); the
    classification uses ENERGY_BOUND_SAFETY times the bound.
    """

    M_min: float
    h_min: float
    Lambda: float
    kappa: float
    chi_Lambda: float
    chi_kappa: float


def admissible_densities(material, tan_theta: float, chi_o: float | None = None):
    """chi values covering the set A where the stress ratio (3.6) has a real root.

    A log grid of chi - chi(0) from 1e-10 chi(0) to 1e14 chi(0) (about 170 points per
    decade), points clustered about chi_o, and the ends of every interval of A inside
    that range (to 1e-13 relative, from inside). Returns (chi sorted, open_low,
    open_high): whether A reaches the artificial ends of the grid, where the extremes
    of the energy bound are limits rather than values.
    """
    chi_0 = material.pair.chi_0
    grid = chi_0 + chi_0 * np.geomspace(1e-10, 1e14, 4000)
    if chi_o is not None:
        grid = np.concatenate([grid, chi_o * (1.0 + np.concatenate([-np.geomspace(1e-1, 1e-12, 120),
                                                                     np.geomspace(1e-12, 1e-1, 120)]))])
    grid = np.unique(grid[(grid > chi_0) & (grid <= chi_0 * (1.0 + 1e14))])
    with np.errstate(all="ignore"):
        disc = stress_ratio_discriminant(material, tan_theta, grid)
    inside = disc > 0
    ends = []
    for k in np.nonzero(inside[:-1] != inside[1:])[0]:
        good = grid[k] if inside[k] else grid[k + 1]
        bad = grid[k + 1] if inside[k] else grid[k]
        for _ in range(80):
            mid = 0.5 * (good + bad)
            with np.errstate(all="ignore"):
                if stress_ratio_discriminant(material, tan_theta, np.array([mid]))[0] > 0:
                    good = mid
                else:
                    bad = mid
            if abs(good - bad) <= 1e-13 * good:
                break
        ends.append(good)
    out = np.unique(np.concatenate([grid[inside], ends]))
    return out, bool(inside[0]), bool(inside[-1])


def energy_bound(material, state: BulkState, beta: float) -> EnergyBound:
    """The :class:`EnergyBound` for a dissipative base whose flux is beta K_phi T^(3/2), beta d > 0
    (``physics.base``: a wall with ``flux_is_robin``).

    Where A is unbounded above, inf K/F^(3/2) = 0 (K/F^(3/2) ~ chi^(-1/2) in the dense
    limit) and there is no bound (M_min = 0); where the largest production ratio sits at
    the dilute end of the grid it is taken as unbounded (M_min = 0) too. A bound is
    reported only from extremes inside A or at the ends of its intervals.
    """
    chi, open_low, open_high = admissible_densities(material, state.tan_theta, state.chi_o)
    if chi.size == 0:
        return EnergyBound(M_min=0.0, h_min=0.0, Lambda=float("nan"), kappa=float("nan"), chi_Lambda=float("nan"),
                           chi_kappa=float("nan"))
    try:
        with np.errstate(all="ignore"):
            r = rheology(material, state.tan_theta, chi=chi)
    except StressRatioUnattainable:
        # an interval end whose relative discriminant (~1e-16) rounds to zero in rheology's form:
        # step inside to 1e-10 (the production ratio changes by ~1e-5 relative there)
        with np.errstate(all="ignore"):
            inside = stress_ratio_discriminant(material, state.tan_theta, chi) > 1e-10
        chi = chi[inside]
        try:
            with np.errstate(all="ignore"):
                r = rheology(material, state.tan_theta, chi=chi)
        except StressRatioUnattainable:
            return EnergyBound(M_min=0.0, h_min=0.0, Lambda=float("nan"), kappa=float("nan"),
                               chi_Lambda=float("nan"), chi_kappa=float("nan"))
        open_low = open_low and bool(inside[0])
    F, S, K, phi = r.F.val, r.S.val, r.K.val, r.phi.val
    with np.errstate(all="ignore"):
        production = np.where(np.isfinite(S), np.maximum(S, 0.0), np.inf) / (F**1.5 * phi)
        conduction = np.where(np.isfinite(K), K / F**1.5, 0.0)
    production = np.where(np.isfinite(production), production, np.inf)
    conduction = np.where(np.isfinite(conduction), conduction, 0.0)
    i, j = int(np.argmax(production)), int(np.argmin(conduction))
    Lam, kap = float(production[i]), float(conduction[j])
    if (open_low and i == 0) or (open_high and i == chi.size - 1):
        Lam = float("inf")
    if open_high or (open_low and j == 0):
        kap = 0.0
    if kap == 0.0 or Lam == float("inf"):
        M_min = 0.0
    else:
        M_min = 2.5 * beta * kap / Lam if Lam > 0 else float("inf")
    return EnergyBound(M_min=M_min, h_min=M_min / state.phi_o, Lambda=Lam, kappa=kap,
                       chi_Lambda=float(chi[i]), chi_kappa=float(chi[j]))


def check_existence(material: Material, state: BulkState, base: BaseCondition, h: float) -> float | None:
    """Raise the NoSteadyFlow that the bulk state alone decides for a layer of height h (d) on
    ``base``; else return the h_stop of the linear limit where it is h_stop (None elsewhere).

    * NoBoundaryLayer: R_c <= 0, no bottom boundary layer decays into the bulk (section 4);
    * BelowHStop, kind 'closed_form': a dissipative base (at the base of the bulk layer), a
      supercritical stop (``physics.hstop.stop_criticality``: the flowing branch leaves the
      bifurcation towards thicker layers) and M = phi_o h <= M_stop of the linear limit
      (``physics.hstop.dense_limit_hstop``). Where the stop is subcritical, layers below M_stop can
      flow (down to a fold of the branch, which the solve locates): nothing is decided here and None
      is returned;
    * BelowHStop, kind 'energy_bound': a dissipative Robin-form base without a linear-limit stop,
      and h below ENERGY_BOUND_SAFETY times the :class:`EnergyBound`.
    """
    if not state.boundary_layer_exists:
        raise NoBoundaryLayer(
            f"R_c = {state.R_c:.4g} <= 0 at phi_o = {state.phi_o:.6g}: no bottom boundary layer decays into the "
            "bulk (H < 0, section 4), so no steady flow exists (equivalently phi_o increases with theta, Theorem 1)",
            R_c=state.R_c, H=state.H, phi_o=state.phi_o, theta_deg=state.theta_deg)
    mass = h * state.phi_o
    wall = bulk_base_state(material, state, mass)
    if base.character(wall) != DISSIPATIVE:
        return None
    where = f"theta = {state.theta_deg:.4f} deg, {base.describe()}"
    try:
        stop = dense_limit_hstop(material, state, base)
    except (StressRatioUnattainable, InvalidInputError):
        stop = None  # no bifurcation from the static state: decided by the solve
    if stop is not None:
        criticality = stop_criticality(material, state, base)
        if criticality is None or not criticality.supercritical:
            # the branch leaves the bifurcation towards thinner layers (or may): layers below it can
            # flow, down to a fold that only the solve finds
            return None
        if mass <= stop.M_stop:
            raise BelowHStop(
                f"h = {h:.6g} d is below h_stop = {stop.h_stop:.6g} d ({where}): the base dissipates more than "
                "shear can produce and the layer is static (T = 0)", h=h, h_stop=stop.h_stop, M=mass,
                M_stop=stop.M_stop, kind="closed_form", **base.parameters())
        return stop.h_stop
    if not base.flux_is_robin:
        return None
    bound = energy_bound(material, state, base.robin_coefficient(wall))
    h_min = ENERGY_BOUND_SAFETY * bound.h_min
    if h < h_min:
        raise BelowHStop(
            f"h = {h:.6g} d is below h_min = {h_min:.6g} d, a lower bound on h_stop from the energy "
            f"balance ({where}): at every density where the "
            f"stress ratio (3.6) has a real root, production is at most Lambda = {bound.Lambda:.4g} (at chi = "
            f"{bound.chi_Lambda:.6g}; bulk chi_o = {state.chi_o:.6g}), too little to supply the heat a "
            "dissipative base removes, so the layer is static (T = 0)",
            h=h, h_stop=h_min, h_min=h_min, M=mass, M_min=ENERGY_BOUND_SAFETY * bound.M_min,
            Lambda=bound.Lambda, kappa=bound.kappa, chi_Lambda=bound.chi_Lambda, chi_kappa=bound.chi_kappa,
            kind="energy_bound", **base.parameters())
    return None
