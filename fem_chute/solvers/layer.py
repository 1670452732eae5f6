"""Mesh-adaptive solution of the complete model for one scene.

1. Bulk state and existence checks: no bulk state, R_c <= 0 (no bottom layer),
   and, for a dissipative base, h below the h_stop of the linear limit
   (``physics.hstop``) each raise their own :class:`NoSteadyFlow`.
2. A mesh graded from the scene's scales (free-surface density drop, top and
   bottom conduction layers, base length 1/beta), or the scene's mesh file.
   Where the layers are thin compared with the hold-up, the elements grow
   geometrically through the bulk beyond a dozen layer thicknesses
   (``initial_nodes``), so that a thick layer does not need 10^4 elements.
3. Routes to a first solution, in order (``solve_on``): Newton from the
   corrected composite asymptotics (4.24)-(5.13), with the guess's temperature
   raised where it would put the density beyond the last real root of the
   stress ratio (3.6); the same on a mesh refined where that Newton stalled
   (``_refined_where_stalled``); natural continuation in h from a thick layer
   where the asymptotics are accurate (on the union of the thick layer's and the
   target's meshes, so both are resolved all along the way); continuation in
   beta from an adiabatic base. The continuations classify where their branch
   ends: a fold in h (``BelowHStop``, kind 'fold'), a fold in beta
   (``BeyondFold``), or a density at which the stress ratio loses its root
   (``StressRatioUnattainable``). :func:`solve` can also start from a nearby
   solved scene (``start=``): continuation in h and beta from it.
4. Adaptivity: each cycle solves with degree p and, on the same mesh, with
   degree p + 1. Their difference is, per reported scalar q, the estimate
   |q_(p+1) - q_p| of the degree-p error (the p+1 error is smaller by a factor
   of order h); unlike a two-level Richardson estimate in h it also follows the
   pointwise error of T_max, whose sign and size oscillate with the position of
   the maximum inside its element. Per element, the indicator
   max |dT|/T + |dchi|/chi; each element is cut in as many pieces as its
   indicator predicts are needed (observed order p + 1, ``refinement_pieces``),
   until every requested scalar meets the tolerance. The degree-p solution is
   returned with its estimates.
5. ``verification.verify`` on the returned solution (residuals recomputed,
   positivity, density range, energy and mass balance, finiteness of every
   scalar and profile); a failure raises ConvergenceError, never an answer.

Wall time: ``max_seconds`` bounds everything inside :func:`solve` (every Newton
iteration of every route and continuation checks it, through
``newton.time_limit``) and raises :class:`SolveTimeout`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from functools import cached_property, lru_cache

import numpy as np

from ..errors import (BelowHStop, BeyondFold, BranchEndsBeforeTarget, ConvergenceError, FemChuteError,
                      InvalidInputError, NoBoundaryLayer, NoBulkState, NoSteadyFlow, SolveTimeout,
                      StressRatioUnattainable, check_range)
from ..fem.condensed import CondensedLayerEquations
from ..fem.equations import LayerEquations, LayerParameters
from ..fem.mesh import LayerScales, graded_nodes, layer_mesh, read_mesh, subdivide
from ..fem.outputs import Evaluator
from ..fem.space import LayerSpace
from ..physics.asymptotics import composite_temperature
from ..physics.bulk import BulkState, bulk_state
from ..physics.constitutive import chi_for_normal_stress, rheology, stress_ratio_discriminant
from ..physics.hstop import dense_limit_hstop
from ..physics.normal_stress import density_for_normal_stress
from ..results import ErrorEstimate, LayerSolution, Profiles
from ..scene import Scene
from .bordered import FoldReached, ZeroAmplitudeReached, reach
from .newton import newton, time_limit
from .verification import verify, verify_outputs

MAX_CYCLES = 14
#: a stalled branch whose relative stress-ratio discriminant fell below this has reached the
#: end of the principal root of (3.6), not a fold
STRESS_RATIO_MARGIN = 1e-2
#: above this many elements the default grading's bulk size cap gives way to geometric growth
MAX_INITIAL_ELEMENTS = 1000
#: boundary-layer e-folding lengths resolved at the layer's element size before the bulk grows
LAYER_SPAN = 12.0
#: mesh refinements tried where Newton stalls (``_refined_where_stalled``)
STALL_REFINEMENTS = 2


@dataclass(frozen=True)
class LayerSetup:
    """Everything known about a scene before the finite element solve."""

    scene: Scene
    state: BulkState
    mass: float
    scales: LayerScales
    h_stop: float | None

    @property
    def parameters(self) -> LayerParameters:
        return LayerParameters(self.scene.material, self.state.tan_theta, self.mass, self.scene.beta)

    @cached_property
    def stress_margin(self) -> float:
        """The relative discriminant of (3.6) below which a stalled branch counts as ended at
        the end of the principal root: STRESS_RATIO_MARGIN, or a tenth of the bulk's own
        margin where the bulk itself sits that close to the double root (there every state
        is 'near the limit', and only one much closer to it than the bulk counts)."""
        bulk = float(stress_ratio_discriminant(self.scene.material, self.state.tan_theta,
                                               np.array([self.state.chi_o]))[0])
        return min(STRESS_RATIO_MARGIN, 0.1 * bulk)


#: the lowest density searched for a bulk state (``physics.bulk`` searches [1e-3, phi_max))
DILUTE_SEARCH = 1e-12


def bulk_for(scene: Scene) -> BulkState:
    """The bulk state of the scene: from phi_o, or from theta_deg by (3.11) (see ``bulk_of``)."""
    return bulk_of(scene.material, scene.phi_o, scene.theta_deg)


@lru_cache(maxsize=256)
def bulk_of(material, phi_o: float | None, theta_deg: float | None) -> BulkState:
    """The bulk state of a material at phi_o, or else at theta_deg, cached: a sweep over h,
    beta, rtol or the mesh solves (3.11) and its root search once per material and inclination.

    ``physics.bulk.density_for_inclination`` looks for phi_o in [1e-3, phi_max) on a
    grid uniform in ln(phi_max - phi), whose cells are about 0.03 wide at the dilute end.
    Where it finds none, ``bulk_density_search`` looks again on [1e-12, phi_max) with
    cells below 2e-4 wide: the fuzz run found inclinations attained only below
    phi = 1e-3 (rough spheres, Carnahan-Starling, e_n = 0.68, e_t = 0.94, theta =
    39.514 deg: phi_o = 5.5e-4) and only inside one coarse cell, near a maximum of
    theta(phi) (partially rough, Torquato, e_n = 0.69, e_t = 0.35, theta = 42.668 deg).
    The same rule picks the root: the densest where phi_o decreases with theta, else
    the densest.
    """
    if phi_o is not None:
        return bulk_state(material, phi_o=phi_o)
    theta = float(np.radians(theta_deg))
    try:
        return bulk_state(material, theta=theta)
    except NoBulkState as exc:
        phi = bulk_density_search(material, theta)
        if phi is None:
            lo, hi = _attainable_range(material)
            raise NoBulkState(
                f"no bulk density balances production and dissipation (3.11) at theta = {theta_deg:.6g} deg; "
                f"attainable range for phi in [{DILUTE_SEARCH:g}, {material.phi_max:g}) is {lo:.6g} .. {hi:.6g} deg",
                theta_deg=theta_deg, theta_min_deg=lo, theta_max_deg=hi) from exc
        return bulk_state(material, phi_o=phi)


def _density_grid(phi_max: float) -> np.ndarray:
    """phi on [1e-12, phi_max): log-spaced below 1e-3, cells below 2e-4 above, log-spaced towards phi_max."""
    return np.unique(np.concatenate([np.geomspace(DILUTE_SEARCH, 1e-3, 400), np.linspace(1e-3, phi_max, 4000)[:-1],
                                     phi_max - np.geomspace(1e-3 * phi_max, 1e-12 * phi_max, 400)]))


def bulk_density_search(material, theta: float) -> float | None:
    """phi_o with tan(theta(phi_o)) = tan(theta) (3.11) on the fine grid ``_density_grid``, or None."""
    from scipy.optimize import brentq

    from ..physics.bulk import tan_inclination
    from ..physics.dual import value

    t = np.tan(theta)
    grid = _density_grid(material.phi_max)
    with np.errstate(all="ignore"):
        f = np.asarray(value(tan_inclination(material, grid)), dtype=float) - t
    ok = np.isfinite(f)
    crossings = [i for i in np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) <= 0)[0] if ok[i] and ok[i + 1]]
    if not crossings:
        return None
    g = lambda phi: float(value(tan_inclination(material, phi))) - t
    roots = [brentq(g, grid[i], grid[i + 1], xtol=1e-300, rtol=8.9e-16, maxiter=200) for i in crossings]
    decreasing = [r for r in roots if tan_inclination(material, r).der < 0]
    return max(decreasing or roots)


def _attainable_range(material) -> tuple[float, float]:
    """(min, max) of the bulk inclination (3.11) in degrees for phi in [1e-12, phi_max)."""
    from ..physics.bulk import tan_inclination
    from ..physics.dual import value

    grid = _density_grid(material.phi_max)
    with np.errstate(all="ignore"):
        angles = np.degrees(np.arctan(np.asarray(value(tan_inclination(material, grid)), dtype=float)))
    angles = angles[np.isfinite(angles)]
    return float(angles.min()), float(angles.max())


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
    """The :class:`EnergyBound` for a dissipative base beta d > 0.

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


def setup(scene: Scene) -> LayerSetup:
    """Bulk state, existence checks and mesh scales; raises NoSteadyFlow where no flow exists."""
    state = bulk_for(scene)
    if not state.boundary_layer_exists:
        raise NoBoundaryLayer(
            f"R_c = {state.R_c:.4g} <= 0 at phi_o = {state.phi_o:.6g}: no bottom boundary layer decays into the "
            "bulk (H < 0, section 4), so no steady flow exists (equivalently phi_o increases with theta, Theorem 1)",
            R_c=state.R_c, H=state.H, phi_o=state.phi_o, theta_deg=state.theta_deg)
    mass = scene.h * state.phi_o
    h_stop = None
    if scene.beta > 0:
        try:
            stop = dense_limit_hstop(scene.material, state, scene.beta)
        except (StressRatioUnattainable, InvalidInputError):
            stop = None  # no bifurcation from the static state: decided by the solve
        if stop is not None:
            h_stop = stop.h_stop
            if mass <= stop.M_stop:
                raise BelowHStop(
                    f"h = {scene.h:.6g} d is below h_stop = {stop.h_stop:.6g} d (theta = {state.theta_deg:.4f} deg, "
                    f"beta d = {scene.beta:g}): the base dissipates more than shear can produce and the layer is "
                    "static (T = 0)", h=scene.h, h_stop=stop.h_stop, M=mass, M_stop=stop.M_stop, kind="closed_form",
                    beta=scene.beta)
    if scene.beta > 0 and h_stop is None:
        bound = energy_bound(scene.material, state, scene.beta)
        h_min = ENERGY_BOUND_SAFETY * bound.h_min
        if scene.h < h_min:
            raise BelowHStop(
                f"h = {scene.h:.6g} d is below h_min = {h_min:.6g} d, a lower bound on h_stop from the energy "
                f"balance (theta = {state.theta_deg:.4f} deg, beta d = {scene.beta:g}): at every density where the "
                f"stress ratio (3.6) has a real root, production is at most Lambda = {bound.Lambda:.4g} (at chi = "
                f"{bound.chi_Lambda:.6g}; bulk chi_o = {state.chi_o:.6g}), too little to supply the heat a "
                "dissipative base removes, so the layer is static (T = 0)",
                h=scene.h, h_stop=h_min, h_min=h_min, M=mass, M_min=ENERGY_BOUND_SAFETY * bound.M_min,
                Lambda=bound.Lambda, kappa=bound.kappa, chi_Lambda=bound.chi_Lambda, chi_kappa=bound.chi_kappa,
                kind="energy_bound", beta=scene.beta)
    phi = state.phi_o
    scales = LayerScales(top_drop=phi * state.delta / state.chi_o, top_layer=phi * state.delta / state.alpha,
                         bottom_layer=phi * state.bottom_layer_thickness,
                         base=phi / abs(scene.beta) if scene.beta else np.inf, mass=mass)
    return LayerSetup(scene, state, mass, scales, h_stop)


def initial_nodes(scales: LayerScales) -> np.ndarray:
    """Nodes on [0, M]: ``fem.mesh.graded_nodes`` unless that needs more than
    MAX_INITIAL_ELEMENTS elements (a hold-up many layer thicknesses deep).

    Then the same sizes near the ends, but the bulk cap min(top, bottom layer)/2
    holds only within LAYER_SPAN e-folding lengths of each layer (the layers
    decay exponentially; the bulk correction (3.17) algebraically, which the
    geometric growth g = 0.25 per element follows), beyond which the elements
    grow geometrically to the middle.
    """
    nodes = graded_nodes(scales)
    if nodes.size - 1 <= MAX_INITIAL_ELEMENTS:
        return nodes
    M = scales.mass
    g = 0.25
    top_cap = min(scales.top_layer, M / 4.0) / 2.0
    base_cap = min(scales.bottom_layer, M / 4.0) / 2.0
    h_top = min(scales.top_drop / 8.0, top_cap)
    h_base = min(min(scales.bottom_layer, scales.base) / 8.0, base_cap)
    top_span, base_span = LAYER_SPAN * scales.top_layer, LAYER_SPAN * scales.bottom_layer

    def size(m):
        cap = min(max(top_cap, g * (m - top_span)), max(base_cap, g * (M - m - base_span)))
        return min(cap, h_top + g * m, h_base + g * (M - m))

    out = [0.0]
    while out[-1] < M:
        out.append(out[-1] + size(out[-1]))
    out = np.array(out)
    if len(out) > 2 and (out[-1] - M) > 0.5 * (out[-1] - out[-2]):
        out = out[:-1]
    return out * (M / out[-1])


def initial_mesh(s: LayerSetup):
    if s.scene.mesh is not None:
        return read_mesh(s.scene.mesh, mass=1.0)
    return layer_mesh(initial_nodes(s.scales) / s.mass)


def union_mesh(*node_sets, merge: float = 0.2):
    """A mesh of [0, 1] on the union of node sets (in xi), merging nodes closer than
    ``merge`` times the smaller of their neighbouring gaps (no slivers)."""
    nodes = np.unique(np.concatenate([np.asarray(n, dtype=float) for n in node_sets]))
    nodes = nodes[(nodes >= 0.0) & (nodes <= 1.0)]
    keep = [nodes[0]]
    for k in range(1, nodes.size - 1):
        gap_left = nodes[k] - keep[-1]
        gap_right = nodes[k + 1] - nodes[k]
        if gap_left > merge * min(gap_right, gap_left if len(keep) < 2 else keep[-1] - keep[-2]):
            keep.append(nodes[k])
    if nodes[-1] - keep[-1] < merge * (keep[-1] - keep[-2] if len(keep) > 1 else 1.0) and len(keep) > 1:
        keep[-1] = nodes[-1]
    else:
        keep.append(nodes[-1])
    return layer_mesh(np.array(keep))


def equations_for(space: LayerSpace, s: LayerSetup):
    """The discrete equations of the scene's formulation on ``space``."""
    if s.scene.formulation == "condensed":
        return CondensedLayerEquations(space, s.parameters)
    return LayerEquations(space, s.parameters)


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


def asymptotic_guess(equations, s: LayerSetup, mass: float) -> np.ndarray:
    """Unknowns from the corrected composite (5.13), chi from the momentum balance F(chi) T = c m.

    Where the composite temperature is so low that F(chi) T = c m would need a density
    beyond the last real root of the stress ratio (3.6) (a cold, dense base), T is
    raised to the temperature at which chi stays just below that density: an
    admissible start that Newton then corrects (or that shows, by failing, that no
    state exists there).
    """
    p = s.parameters
    material, tan_theta = s.scene.material, s.state.tan_theta
    chi_lim = stress_limit(material, tan_theta, s.state.chi_o, s.stress_margin)
    try:
        F_lim = None if chi_lim is None else float(rheology(material, tan_theta, chi=np.array([chi_lim])).F.val[0])
    except StressRatioUnattainable:     # a margin so small that the discriminant rounds to zero there
        F_lim = None

    def T(xi):
        T_c = np.maximum(composite_temperature(s.state, s.scene.beta, mass, xi * mass), 1e-8 * p.c * mass / s.state.F)
        if F_lim is not None:
            T_c = np.maximum(T_c, 1.01 * p.c * mass * np.asarray(xi) / F_lim)
        return T_c

    def chi(xi):
        target = p.c * mass * np.asarray(xi, dtype=float) / T(xi)
        inside = target > 0                      # the free surface xi = 0 has phi = 0: chi = chi_0
        values = np.full(target.shape, material.pair.chi_0 * (1.0 + 1e-12))
        try:
            values[inside] = density_for_normal_stress(material, tan_theta, target[inside]).chi
        except StressRatioUnattainable:          # F_lim unknown (see above): bisection, clipped at the limit
            values = chi_for_normal_stress(material, tan_theta, target)
        return values

    return equations.from_fields(chi, T)


def _context(s: LayerSetup, space: LayerSpace) -> dict:
    return {"h": s.scene.h, "beta": s.scene.beta, "phi_o": s.state.phi_o, "theta_deg": s.state.theta_deg,
            "n_elements": space.n_elements, "order": space.order}


def solve_on(space: LayerSpace, s: LayerSetup, guess=None, deadline=None, start=None):
    """Solve on one space: Newton from ``guess``, or else from the asymptotics with fallbacks.

    Without a guess, the routes of the module docstring in turn (for beta < 0 the
    continuation in h is skipped: an energising base has two steady branches for
    beta_fold < beta < 0, a dense one connected to beta = 0 and one with a dilute,
    hot base; a thick-layer start can land on the second, so only the continuation
    from beta = 0 identifies the dense branch). A route that finds where its branch
    ends raises the NoSteadyFlow of that end (BelowHStop at a fold in h, BeyondFold at a
    fold in beta, StressRatioUnattainable at the end of the principal root).
    ``start``, a :class:`LayerSolution` of the same material and inclination, is tried
    first: continuation in h and then in beta from it (``_from_solution``); where that
    path ends or fails, the usual routes follow.
    Returns (equations, x, newton iteration counts, residual histories); the
    equations may live on a different (refined or union) space than ``space``.
    """
    equations = equations_for(space, s)
    options = {"parameters": _context(s, space), "deadline": deadline}
    if guess is not None:
        result = newton(equations, guess, **options)
        return equations, result.x, [result.iterations], [result.residual_norms]
    failures = []
    stalled = None
    if start is not None:
        try:
            eq, x = _from_solution(equations, s, options, start)
            result = newton(eq, x, **{**options, "parameters": _context(s, eq.space)})
            return eq, result.x, [result.iterations], [result.residual_norms]
        except SolveTimeout:
            raise
        except (ConvergenceError, FoldReached, ZeroAmplitudeReached) as exc:
            failures.append(f"continuation from the given nearby solution: {str(exc).splitlines()[0]}")
    try:
        result = newton(equations, asymptotic_guess(equations, s, s.mass), **options)
        return equations, result.x, [result.iterations], [result.residual_norms]
    except SolveTimeout:
        raise
    except ConvergenceError as exc:
        failures.append(f"Newton from the composite asymptotics: {exc.args[0].splitlines()[0]}")
        stalled = exc.last_iterate
    routes = [_refined_where_stalled]
    if s.scene.beta >= 0:
        routes.append(_from_thick_layer)
    if s.scene.beta != 0:
        routes.append(_from_adiabatic_base)
    if s.scene.beta != 0:
        routes.append(_from_thick_layer_via_beta)
        routes.append(_from_thick_layer_diagonally)
    path_ends = []
    for route in routes:
        try:
            eq, x = route(equations, s, options, stalled=stalled)
            result = newton(eq, x, **{**options, "parameters": _context(s, eq.space)})
            return eq, result.x, [result.iterations], [result.residual_norms]
        except SolveTimeout:
            raise
        except ConvergenceError as exc:
            line = f"{route.__doc__.strip().splitlines()[0]}: {exc.args[0].splitlines()[0]}"
            failures.append(line)
            if isinstance(exc, _PathEnded):
                path_ends.append(line)
    message = "no converged flowing state; tried\n    " + "\n    ".join(failures)
    if path_ends:
        raise BranchEndsBeforeTarget(
            message + f"\n  every continuation from a flowing state that could be followed ended at a no-flow "
            f"boundary before h = {s.scene.h:g} d, beta d = {s.scene.beta:g} ({len(path_ends)} of them)",
            path_ends=path_ends, parameters=options["parameters"], last_iterate=stalled)
    raise ConvergenceError(message, parameters=options["parameters"], last_iterate=stalled)


class _PathEnded(ConvergenceError):
    """Internal: a route's continuation ended at a located no-flow boundary (fold, stress-ratio
    limit, T = 0) that does not decide the scene itself (it lies on another path)."""


def check_start(start, scene: Scene, state: BulkState) -> None:
    """A nearby solution must be a LayerSolution of the same material and inclination."""
    if not isinstance(start, LayerSolution):
        raise InvalidInputError(f"start must be a LayerSolution (a solved nearby scene), got {type(start).__name__}")
    if start.scene.material != scene.material:
        raise InvalidInputError(f"start is a solution for another material ({start.scene.material.describe()}); "
                                f"continuation from it varies only h and beta of {scene.material.describe()}")
    if not abs(start.theta_deg - state.theta_deg) <= 1e-9 * state.theta_deg:
        raise InvalidInputError(f"start is at theta = {start.theta_deg:.10g} deg, this scene at "
                                f"{state.theta_deg:.10g} deg: continuation from it varies only h and beta")


def _from_solution(equations, s: LayerSetup, options, start):
    """continuation from the given nearby solution"""
    xi_start = np.sort(start.mesh_nodes) / start.M
    space = LayerSpace(union_mesh(xi_start, equations.space.nodes), equations.space.order)
    target = equations_for(space, s)
    P = start.profiles
    xi_p, order = P.m / start.M, np.argsort(P.m)
    xi_p, chi_p, T_p = xi_p[order], P.chi[order], P.T[order]
    chi_0 = s.scene.material.pair.chi_0
    at_start = target.with_parameters(mass=start.M, beta=start.beta)
    guess = at_start.from_fields(lambda xi: np.interp(xi, np.append(0.0, xi_p), np.append(chi_0 * (1 + 1e-9), chi_p)),
                                 lambda xi: np.interp(xi, xi_p, T_p))
    x = newton(at_start, guess, **options).x
    x = reach(lambda mass: target.with_parameters(mass=mass, beta=start.beta), "mass",
              target.amplitude_functional("mean_temperature"), x, start.M, s.mass, newton_options=options)
    x = reach(lambda b: target.with_parameters(beta=b), "beta", target.amplitude_functional("base_temperature"),
              x, start.beta, s.scene.beta, newton_options=options)
    return target, x


def _residual_indicator(equations, x) -> np.ndarray | None:
    """Per element (sorted order), the largest |residual| of the DOFs it touches, or None."""
    if x is None or np.size(x) != equations.n_unknowns or not np.all(np.isfinite(x)):
        return None
    try:
        r = np.abs(equations.residual(x))
    except (ArithmeticError, ValueError, NoSteadyFlow):
        return None
    N = equations.space.N
    per_dof = r.reshape(-1, N).max(axis=0) if r.size % N == 0 else r[:N]
    return per_dof[equations.space.basis.element_dofs].max(axis=0)


def _refined_where_stalled(equations, s: LayerSetup, options, stalled=None):
    """Newton from the asymptotics on a mesh refined where Newton stalled"""
    eq, x = equations, stalled
    last = None
    for _ in range(STALL_REFINEMENTS):
        eta = _residual_indicator(eq, x)
        pieces = np.ones(eq.space.n_elements, dtype=int)
        if eta is None or not np.any(eta > 0):
            pieces[:] = 2
        else:
            pieces[eta >= 0.05 * eta.max()] = 4
            # the boundary layers: the elements at either end are always split
            pieces[[0, -1]] = 4
        eq = equations_for(LayerSpace(subdivide(eq.space.mesh, pieces), eq.space.order), s)
        try:
            result = newton(eq, asymptotic_guess(eq, s, s.mass), **{**options, "parameters": _context(s, eq.space)})
            return eq, result.x
        except SolveTimeout:
            raise
        except ConvergenceError as exc:
            x, last = exc.last_iterate, exc
    raise last


def _thick_space(equations, s: LayerSetup, thick: float) -> LayerSpace:
    """The union of the thick layer's graded mesh and the target's, in xi = m/M."""
    thick_nodes = initial_nodes(replace(s.scales, mass=thick)) / thick
    return LayerSpace(union_mesh(thick_nodes, equations.space.nodes), equations.space.order)


def _thick_start(equations, s: LayerSetup, options, beta: float):
    """A solved thick layer at beta d = ``beta`` (the scene's, or 0 for an adiabatic start):
    (thick mass, the scene's equations on the union of the thick and target meshes, solution).
    Tried at M + 40 layer thicknesses (at least 4 M), then 16 times thicker: a thin adiabatic
    layer's branch can end (at the stress-ratio limit) above the first."""
    M = s.mass
    first = max(4.0 * M, M + 40.0 * (s.scales.top_layer + s.scales.bottom_layer))
    at_beta = s if beta == s.scene.beta else replace(s, scene=s.scene.with_changes(beta=beta))
    failures = []
    for thick in (first, 16.0 * first):
        target = equations_for(_thick_space(equations, s, thick), s)
        at_thick = target.with_parameters(mass=thick, beta=beta)
        try:
            return thick, target, newton(at_thick, asymptotic_guess(at_thick, at_beta, thick), **options).x
        except SolveTimeout:
            raise
        except ConvergenceError as exc:
            failures.append(f"h = {thick / s.state.phi_o:.4g} d: {exc.args[0].splitlines()[0]}")
    raise ConvergenceError("no thick-layer start converged (" + "; ".join(failures) + ")",
                           parameters=options.get("parameters"))


def _from_thick_layer(equations, s: LayerSetup, options, stalled=None):
    """continuation in h from a thick layer"""
    thick, target, start = _thick_start(equations, s, options, s.scene.beta)
    return target, _continue_in_mass(target, s, start, thick, options)


def _continue_in_mass(target, s: LayerSetup, start, thick: float, options) -> np.ndarray:
    """From a solution ``start`` of ``target``'s equations at mass ``thick``, the solution at the
    scene's mass; the branch's end before it raises the NoSteadyFlow it shows (BelowHStop at a
    fold or at T = 0, StressRatioUnattainable at the end of the principal root of (3.6))."""
    family = lambda mass: target.with_parameters(mass=mass)
    at_limit = lambda x: target.stress_ratio_margin(x) < s.stress_margin
    try:
        return reach(family, "mass", target.amplitude_functional("mean_temperature"), start, thick, s.mass,
                     terminal=at_limit, newton_options=options)
    except FoldReached as fold:
        h_fold = fold.point.p / s.state.phi_o
        raise BelowHStop(
            f"h = {s.scene.h:.6g} d is below h_stop = {h_fold:.6g} d, where the flowing branch folds "
            f"(continuation in h at beta d = {s.scene.beta:g} from h = {thick / s.state.phi_o:.4g} d, "
            f"{target.space.n_elements} elements)",
            h=s.scene.h, h_stop=h_fold, M_stop=fold.point.p, kind="fold", beta=s.scene.beta) from None
    except ZeroAmplitudeReached as end:
        raise _zero_amplitude_stop(end, s, target.space) from None
    except SolveTimeout:
        raise
    except ConvergenceError as exc:
        _raise_if_stress_limit(exc, target, s)
        raise


def _ended_at_stress_limit(exc: ConvergenceError, target, s: LayerSetup) -> bool:
    """Did a continuation stall with its last state at the end of the principal root of (3.6)?"""
    end = exc.last_iterate
    return (end is not None and np.size(end) == target.n_unknowns and "parameter" in exc.parameters
            and target.stress_ratio_margin(end) < s.stress_margin)


def _zero_amplitude_stop(end, s: LayerSetup, space) -> BelowHStop:
    """The h-branch reaches T = 0 (the static state) at h_stop = M_0/phi_o: a bifurcation."""
    h_stop = end.p_zero / s.state.phi_o
    return BelowHStop(
        f"h = {s.scene.h:.6g} d is below h_stop = {h_stop:.6g} d, where the flowing branch meets the static state "
        f"(the mean temperature falls to zero in a continuation in h at beta d = {s.scene.beta:g}, "
        f"{space.n_elements} elements)", h=s.scene.h, h_stop=h_stop, M_stop=end.p_zero, kind="bifurcation",
        beta=s.scene.beta)


def _raise_if_stress_limit(exc: ConvergenceError, target, s: LayerSetup) -> None:
    """Raise StressRatioUnattainable if a continuation in h stalled at the end of the principal
    root of (3.6) (the relative discriminant of its last state below ``s.stress_margin``)."""
    end = exc.last_iterate
    if end is None or np.size(end) != target.n_unknowns:
        return
    margin = target.stress_ratio_margin(end)
    if not margin < s.stress_margin:
        return
    M_end = exc.parameters.get("parameter", float("nan"))
    chi_b, T_b = target.base_values(end)
    raise StressRatioUnattainable(
        f"decreasing h from a thick layer at beta d = {s.scene.beta:g}, the flowing branch ends at "
        f"h = {M_end / s.state.phi_o:.6g} d > {s.scene.h:.6g} d, where the layer needs a density "
        f"(chi = {chi_b:.4g} at the base, T_base = {T_b:.4g}) at which the stress ratio (3.6) has no "
        f"real root (relative discriminant {margin:.2e})",
        h=s.scene.h, h_end=M_end / s.state.phi_o, chi_base=chi_b, T_base=T_b, discriminant=margin,
        beta=s.scene.beta, kind="h") from None


def _from_adiabatic_base(equations, s: LayerSetup, options, stalled=None):
    """continuation in beta from an adiabatic base"""
    adiabatic = replace(s, scene=s.scene.with_changes(beta=0.0))
    start_eq = equations.with_parameters(beta=0.0)
    try:
        start = newton(start_eq, asymptotic_guess(start_eq, adiabatic, s.mass), **options).x
    except SolveTimeout:
        raise
    except ConvergenceError:
        try:
            start_eq, start = _from_thick_layer(start_eq, adiabatic, options)
        except NoSteadyFlow as exc:
            raise _PathEnded(f"the adiabatic base at this h has no flowing state to start from "
                                   f"({exc.reason}: {str(exc).splitlines()[0]})",
                                   parameters=options.get("parameters")) from None
    base_eq = start_eq.with_parameters(beta=s.scene.beta)
    return base_eq, _continue_in_beta(base_eq, s, start, 0.0, options, "an adiabatic base")


def _continue_in_beta(target, s: LayerSetup, start, beta_from: float, options, origin: str) -> np.ndarray:
    """From a solution ``start`` of ``target``'s equations (at the scene's mass) at beta d =
    ``beta_from``, the solution at the scene's beta; the branch's end before it raises the
    NoSteadyFlow it shows at this h (BeyondFold at a fold or where T_base falls to zero,
    StressRatioUnattainable at the end of the principal root of (3.6)). ``details`` name
    ``beta_flowing`` = beta_from, where the branch was solved at this h."""
    beta = s.scene.beta
    family = lambda b: target.with_parameters(beta=b)
    ends_at_stress_limit = lambda x: target.stress_ratio_margin(x) < s.stress_margin
    where = dict(beta=beta, beta_flowing=beta_from, h=s.scene.h, n_elements=target.space.n_elements)
    try:
        return reach(family, "beta", target.amplitude_functional("base_temperature"), start, beta_from, beta,
                     terminal=ends_at_stress_limit, newton_options=options)
    except ZeroAmplitudeReached as end:
        if beta > 0:
            raise ConvergenceError(f"continuing in beta from {origin}, the base temperature falls to zero at "
                                   f"beta d = {end.p_zero:.6g} before {beta:g}",
                                   parameters=options.get("parameters")) from None
        raise BeyondFold(
            f"beta d = {beta:g} is beyond the end of the steady branch from {origin} at beta d = "
            f"{end.p_zero:.8g}, where the base temperature falls to zero (h = {s.scene.h:g} d; T_base "
            f"{end.point.tau:.3g} at beta d = {end.point.p:.8g}): no steady state on this branch for beta d < "
            f"{end.p_zero:.6g}", beta_fold=end.p_zero, T_base_fold=0.0, kind="zero_base_temperature",
            **where) from None
    except FoldReached as fold:
        beta_fold = fold.point.p
        raise BeyondFold(
            f"beta d = {beta:g} is beyond the fold of the steady branch from {origin} at beta d = "
            f"{beta_fold:.8g} (h = {s.scene.h:g} d; base temperature {fold.point.tau:.6g} at the fold): "
            f"no steady state for beta d {'<' if beta_fold < beta_from else '>'} {beta_fold:.6g}",
            beta_fold=beta_fold, T_base_fold=fold.point.tau, kind="fold", **where) from None
    except SolveTimeout:
        raise
    except ConvergenceError as exc:
        if not _ended_at_stress_limit(exc, target, s):
            raise
        end, beta_end = exc.last_iterate, float(exc.parameters["parameter"])
        margin = target.stress_ratio_margin(end)
        chi_b, T_b = target.base_values(end)
        raise StressRatioUnattainable(
            f"the steady branch from {origin} ends at beta d = {beta_end:.6g} before reaching "
            f"{beta:g}: the base layer needs a density at which the stress ratio (3.6) has no "
            f"real root (relative discriminant {margin:.2e} at the end)",
            beta_end=beta_end, discriminant=margin, chi_base=chi_b, T_base=T_b, kind="beta",
            **where) from None


def _from_thick_layer_via_beta(equations, s: LayerSetup, options, stalled=None):
    """continuation in beta on a thick layer, then in h"""
    beta = s.scene.beta
    thick, target, start = _thick_start(equations, s, options, 0.0)
    by_beta = lambda b: target.with_parameters(mass=thick, beta=b)
    try:
        x = reach(by_beta, "beta", target.amplitude_functional("base_temperature"), start, 0.0, beta,
                  terminal=lambda x: target.stress_ratio_margin(x) < s.stress_margin, newton_options=options)
    except FoldReached as fold:
        ended = (f"on the thick layer (h = {thick / s.state.phi_o:.4g} d) the branch folds in beta at "
                 f"beta d = {fold.point.p:.6g}, before {beta:g}")
        return target, _around_the_end(target, s, start, thick, 0.5 * fold.point.p, options, ended)
    except ZeroAmplitudeReached as end:
        raise _PathEnded(f"on the thick layer (h = {thick / s.state.phi_o:.4g} d) the base temperature falls to "
                         f"zero at beta d = {end.p_zero:.6g}, before {beta:g}",
                         parameters=options.get("parameters")) from None
    except SolveTimeout:
        raise
    except ConvergenceError as exc:
        if _ended_at_stress_limit(exc, target, s):
            beta_end = exc.parameters.get("parameter")
            ended = (f"on the thick layer (h = {thick / s.state.phi_o:.4g} d) the branch reaches the end of the "
                     f"principal root of (3.6) at beta d = {beta_end:.6g}, before {beta:g}")
            return target, _around_the_end(target, s, start, thick, 0.5 * beta_end, options, ended)
        raise
    return target, _continue_in_mass(target, s, x, thick, options)


def _around_the_end(target, s: LayerSetup, start, thick: float, beta_mid: float, options, ended: str):
    """Where the thick layer's branch ends in beta before the scene's beta (``ended``): on the
    thick layer to beta_mid (half-way to that end), in h at beta_mid down to the scene's h, and
    in beta from there. If the leg in h ends for a dissipative beta_mid, the same on the
    energised side (half-way to the thick layer's fold in beta < 0), whose hotter base keeps
    the density below the stress-ratio limit. The last leg is at the scene's h, so where it
    ends it decides the scene (``_continue_in_beta``); an end of the first legs only ends this path."""
    tried = [ended]
    for attempt in range(2):
        try:
            x = _down_at_beta(target, s, start, thick, beta_mid, options)
            return _continue_in_beta(target, s, x, beta_mid, options,
                                     f"the state at this h with beta d = {beta_mid:.4g}")
        except _PathEnded as exc:
            tried.append(exc.args[0])
            if attempt or beta_mid < 0:
                break
            beta_mid = 0.5 * _energised_end(target, start, thick, options)
    raise _PathEnded("; ".join(tried), parameters=options.get("parameters"))


def _down_at_beta(target, s: LayerSetup, start, thick: float, beta_mid: float, options) -> np.ndarray:
    """From the adiabatic thick layer ``start``: in beta to beta_mid, then in h to the scene's h."""
    at_mid = replace(s, scene=s.scene.with_changes(beta=beta_mid))
    try:
        x = reach(lambda b: target.with_parameters(mass=thick, beta=b), "beta",
                  target.amplitude_functional("base_temperature"), start, 0.0, beta_mid, newton_options=options)
        return _continue_in_mass(target.with_parameters(beta=beta_mid), at_mid, x, thick, options)
    except SolveTimeout:
        raise
    except (NoSteadyFlow, ConvergenceError, FoldReached, ZeroAmplitudeReached) as exc:
        why = f"{exc.reason}: " if isinstance(exc, NoSteadyFlow) else ""
        raise _PathEnded(f"from beta d = {beta_mid:.4g} on the thick layer, the continuation in h ends ({why}"
                         f"{str(exc).splitlines()[0]})", parameters=options.get("parameters")) from None


#: how far an energised thick layer is followed in beta d looking for its fold
ENERGISED_PROBE = -10.0


def _energised_end(target, start, thick: float, options) -> float:
    """beta d < 0 where the adiabatic thick layer's branch ends (its fold, or T_base = 0)."""
    try:
        reach(lambda b: target.with_parameters(mass=thick, beta=b), "beta",
              target.amplitude_functional("base_temperature"), start, 0.0, ENERGISED_PROBE, newton_options=options)
    except FoldReached as fold:
        return fold.point.p
    except ZeroAmplitudeReached as end:
        return end.p_zero
    except SolveTimeout:
        raise
    except ConvergenceError as exc:
        raise _PathEnded(f"the thick layer's energised branch stalls ({str(exc).splitlines()[0]})",
                         parameters=options.get("parameters")) from None
    return ENERGISED_PROBE


class _PathPoint:
    """The equations at one point t of a straight path in (ln M, beta); the path parameter
    't' is what continuation varies (dR/dt = dM/dt R_M + dbeta/dt R_beta)."""

    def __init__(self, equations, dM_dt: float, dbeta_dt: float):
        self._eq, self._dM, self._dbeta = equations, dM_dt, dbeta_dt

    def __getattr__(self, name):
        return getattr(self._eq, name)

    def parameter_derivative(self, x, name: str):
        if name != "t":
            return self._eq.parameter_derivative(x, name)
        return (self._dM * self._eq.parameter_derivative(x, "mass")
                + self._dbeta * self._eq.parameter_derivative(x, "beta"))


def _from_thick_layer_diagonally(equations, s: LayerSetup, options, stalled=None):
    """continuation along a straight path in (ln h, beta) from an adiabatic thick layer"""
    M, beta = s.mass, s.scene.beta
    thick, target, start = _thick_start(equations, s, options, 0.0)
    log_ratio = np.log(M / thick)

    def family(t):
        mass = thick * np.exp(t * log_ratio) if t < 1.0 else M
        return _PathPoint(target.with_parameters(mass=mass, beta=t * beta), mass * log_ratio, beta)

    try:
        x = reach(family, "t", target.amplitude_functional("mean_temperature"), start, 0.0, 1.0,
                  terminal=lambda x: target.stress_ratio_margin(x) < s.stress_margin, newton_options=options)
    except (FoldReached, ZeroAmplitudeReached) as end:
        t = end.point.p if isinstance(end, FoldReached) else end.p_zero
        what = "folds" if isinstance(end, FoldReached) else "reaches T_base = 0"
        raise _PathEnded(f"the straight path from the thick adiabatic layer {what} at t = {t:.4g} (h = "
                         f"{thick * np.exp(t * log_ratio) / s.state.phi_o:.4g} d, beta d = {t * beta:.4g})",
                         parameters=options.get("parameters")) from None
    except SolveTimeout:
        raise
    except ConvergenceError as exc:
        if _ended_at_stress_limit(exc, target, s):
            t = exc.parameters.get("parameter")
            raise _PathEnded(f"the straight path from the thick adiabatic layer reaches the end of the principal "
                             f"root of (3.6) at t = {t:.4g} (h = {thick * np.exp(t * log_ratio) / s.state.phi_o:.4g} "
                             f"d, beta d = {t * beta:.4g})", parameters=options.get("parameters")) from None
        raise
    return target, x


def scalars(equations: LayerEquations, x, names) -> dict[str, float]:
    """The requested scalar outputs of a solution."""
    chi_b, T_b = equations.base_values(x)
    space = equations.space
    out = {"T_base": T_b, "chi_base": chi_b}
    evaluator = Evaluator(equations, x)
    if "T_max" in names:
        sampler = space.sampler(max(space.order, 2))
        out["T_max"] = evaluator.maximum_temperature(sampler.points, sampler.values(equations.temperature_dofs(x)))[0]
    if "flow_rate" in names:
        out["flow_rate"] = evaluator.flow_rate()
    return {k: out[k] for k in names}


def element_indicator(coarse, x_coarse, fine, x_fine) -> np.ndarray:
    """max over each element of the ``coarse`` equations' mesh of |T_f - T_c|/T_f +
    |chi_f - chi_c|/chi_f at Gauss points, where f is the better solution (higher degree)."""
    gauss = (np.polynomial.legendre.leggauss(coarse.space.order + 2)[0] + 1.0) / 2.0
    nodes = coarse.space.nodes
    pts = (nodes[:-1, None] + np.diff(nodes)[:, None] * gauss[None, :]).ravel()
    chi_c, T_c = coarse.fields_at(pts, x_coarse)
    chi_f, T_f = fine.fields_at(pts, x_fine)
    local = np.abs(T_f - T_c) / np.abs(T_f) + np.abs(chi_f - chi_c) / np.abs(chi_f)
    return local.reshape(-1, gauss.size).max(axis=1)


def refinement_pieces(eta, excess: float, order: int, *, safety: float = 0.5, most: int = 16) -> np.ndarray:
    """How many pieces to cut each element into, predicted from the indicator.

    To reduce the worst error by ``excess`` (> 1), every element should end below
    eta* = safety * max(eta) / excess; an element shrinks its indicator by 2^(p+1)
    per halving, so element K is cut into 2^n pieces with n = ceil(log2(eta_K/eta*)/(p+1)).
    """
    target = safety * eta.max() / max(excess, 1.0)
    halvings = np.ceil(np.log2(np.maximum(eta / target, 1.0)) / (order + 1))
    return np.minimum(2 ** halvings.astype(int), most)


def solve(scene: Scene, *, max_seconds: float | None = None, progress=None,
          start: LayerSolution | None = None) -> LayerSolution:
    """Solve the complete model for ``scene`` to its tolerance ``scene.rtol``.

    Returns a verified :class:`LayerSolution` (the degree-p solution, with error
    estimates from the degree-(p+1) re-solve on the same mesh); raises
    NoSteadyFlow (no flowing state, with the reason and the numbers that justify
    it), ConvergenceError (with histories) or, past ``max_seconds`` of wall time
    (every route, continuation and adaptive cycle included), SolveTimeout.
    ``progress(cycle, n_elements, worst)`` is called after each adaptive cycle.
    ``start``: a solution of a nearby scene (same material and inclination, other h
    and/or beta) to continue from first; without it the result does not depend on
    any earlier call.
    """
    if isinstance(scene, Scene) and scene.top != "free":       # the paper's fixed top (issue 14)
        from .fixed_top import solve as solve_fixed_top
        return solve_fixed_top(scene, max_seconds=max_seconds)
    if not isinstance(scene, Scene):
        raise InvalidInputError(f"solve() needs a Scene, got {type(scene).__name__} {scene!r}")
    if max_seconds is not None:
        max_seconds = check_range("max_seconds", max_seconds, 0.0, np.inf, unit="s")
    started = time.perf_counter()
    try:
        # every returned number is checked finite by the verification: rounding-level overflows
        # in trial states (chi -> infinity at phi_c, say) are not worth a warning
        with time_limit(max_seconds), np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            return _solve(scene, progress, start)
    except _CallbackError as wrapped:
        raise wrapped.original from None
    except SolveTimeout as exc:
        raise SolveTimeout(
            f"the solve exceeded its wall-time bound max_seconds = {max_seconds:g} s "
            f"(stopped after {time.perf_counter() - started:.1f} s): {exc.args[0].splitlines()[0]}",
            residual_history=exc.residual_history,
            parameters={"h": scene.h, "beta": scene.beta, "phi_o": scene.phi_o, "theta_deg": scene.theta_deg,
                        "max_seconds": max_seconds, **{k: v for k, v in exc.parameters.items()
                                                       if k in ("n_elements", "order", "parameter")}},
            last_iterate=exc.last_iterate) from None
    except StressRatioUnattainable as exc:
        if "kind" in exc.details or "G_balance" in exc.details:
            raise                    # a classification: the bulk, or a located end of a branch
        # a trial state's rheology evaluated without an admissibility test: not a result
        raise ConvergenceError(
            f"internal error during the solve (an unclassified StressRatioUnattainable: {exc}); the scene is "
            "valid, so this is a bug: please report it with the scene",
            parameters={**scene.to_dict(), "internal_error": "StressRatioUnattainable"}) from exc
    except FemChuteError:
        raise
    except Exception as exc:  # noqa: BLE001 - never a bare traceback from numpy or scikit-fem
        raise ConvergenceError(
            f"internal error during the solve ({type(exc).__name__}: {exc}); the scene is valid, so this is a "
            "bug: please report it with the scene", parameters={**scene.to_dict(), "internal_error": type(exc).__name__}
        ) from exc


class _CallbackError(Exception):
    """Carries an exception raised by the caller's progress callback through solve() untouched."""

    def __init__(self, original: BaseException):
        super().__init__(str(original))
        self.original = original


def _solve(scene: Scene, progress, start=None) -> LayerSolution:
    s = setup(scene)
    if start is not None:
        check_start(start, scene, s.state)
    order, names = scene.order, scene.quantities
    eq, x, its, history = solve_on(LayerSpace(initial_mesh(s), order), s, start=start)
    space = eq.space
    refinement_history = []
    for cycle in range(MAX_CYCLES):
        richer = LayerSpace(space.mesh, order + 1)
        eq_r, x_r, its_r, hist_r = _resolve(richer, s, eq.transfer_to(x, richer))
        its += its_r
        history += hist_r
        q, q_r = scalars(eq, x, names), scalars(eq_r, x_r, names)
        estimate = {k: abs(q_r[k] - q[k]) for k in names}
        worst = max(estimate[k] / max(abs(q[k]), 1e-300) for k in names)
        refinement_history.append({"cycle": cycle, "n_elements": space.n_elements, "max_relative_estimate": worst,
                                   "estimate": estimate})
        if progress is not None:
            try:
                progress(cycle, space.n_elements, worst)
            except Exception as exc:  # noqa: BLE001 - the caller's own exception, passed on as it is
                raise _CallbackError(exc) from exc
        if worst <= scene.rtol:
            return package(s, eq, x, estimate, its, history, refinement_history)
        eta = element_indicator(eq, x, eq_r, x_r)
        refined = LayerSpace(subdivide(space.mesh, refinement_pieces(eta, worst / scene.rtol, order)), order)
        eq, x, its_c, hist_c = _resolve(refined, s, eq_r.transfer_to(x_r, refined))
        its += its_c
        history += hist_c
        space = eq.space
    raise ConvergenceError(
        f"adaptive refinement did not reach rtol = {scene.rtol:g} in {MAX_CYCLES} cycles "
        f"(last estimate {refinement_history[-1]['max_relative_estimate']:.3g} with "
        f"{refinement_history[-1]['n_elements']} elements)",
        residual_history=history[-1], parameters={"h": scene.h, "beta": scene.beta, "phi_o": s.state.phi_o},
        last_iterate=x)


def _resolve(space: LayerSpace, s: LayerSetup, guess):
    """Newton on ``space`` from a transferred solution; if that fails, the full routes of
    ``solve_on`` on the same space (a refined or richer space is not always within
    Newton's reach of the coarse solution where a layer is barely resolved)."""
    try:
        return solve_on(space, s, guess=guess)
    except SolveTimeout:
        raise
    except ConvergenceError:
        eq, x, its, hist = solve_on(space, s)
        if eq.space is not space:     # a route moved to another mesh: come back to this one
            eq2, x2, its2, hist2 = solve_on(space, s, guess=eq.transfer_to(x, space))
            return eq2, x2, its + its2, hist + hist2
        return eq, x, its, hist


def _height_of_maximum(evaluator, space, xi_max: float) -> float:
    """y of the temperature maximum: inf at the free surface, 0 at the base vertex (whose
    xi may round to just below 1, where ``height_above_base`` has no element to integrate)."""
    if xi_max <= 0:
        return float("inf")
    if xi_max >= space.nodes[-1]:
        return 0.0
    return evaluator.height_above_base(xi_max)


def package(s: LayerSetup, equations, x, estimate, iterations, history, refinement_history) -> LayerSolution:
    """Derived fields and scalars of the final solution, verified."""
    state, scene, p = s.state, s.scene, equations.parameters
    evaluator = Evaluator(equations, x)
    f = evaluator.fields()
    chi_b, T_b = equations.base_values(x)
    space = equations.space
    T_scale = p.c * s.mass / state.F                        # (7.1): T = T* c M / F_o
    strain_scale = state.G * np.sqrt(T_scale)               # (7.2) corrected: gamma = gamma* G_o (c M/F_o)^(1/2)
    profiles = Profiles(m=f.m[::-1], y=f.y[::-1], phi=f.phi[::-1], chi=f.chi[::-1], T=f.T[::-1],
                        strain_rate=f.strain_rate[::-1], velocity=f.velocity[::-1], pressure=f.pressure[::-1],
                        shear_stress=f.shear_stress[::-1], heat_flux=f.heat_flux[::-1],
                        T_star=f.T[::-1] / T_scale, strain_rate_star=f.strain_rate[::-1] / strain_scale)
    sampler = space.sampler(max(space.order, 2))
    T_max, xi_max = evaluator.maximum_temperature(sampler.points, sampler.values(equations.temperature_dofs(x)))
    flow = evaluator.flow_rate()
    surface = evaluator.level_of_density(0.5 * state.phi_o, f.xi, f.phi)
    h = s.mass / state.phi_o
    mean_velocity = flow / s.mass
    verification = verify(equations, x)
    solution = LayerSolution(
        scene=scene, theta_deg=state.theta_deg, phi_o=state.phi_o, chi_o=state.chi_o, h=h, M=s.mass,
        beta=scene.beta, T_base=T_b, T_top=equations.top_values(x)[1], T_max=T_max,
        y_T_max=_height_of_maximum(evaluator, space, xi_max),
        phi_base=float(scene.material.pair.phi(chi_b)), chi_base=chi_b,
        flow_rate=flow, mean_velocity=mean_velocity, surface_velocity=evaluator.surface_velocity(),
        surface_height=None if surface is None else evaluator.height_above_base(surface),
        froude=mean_velocity / np.sqrt(h * np.cos(state.theta)), profiles=profiles,
        error_estimate=ErrorEstimate(estimate, f"p-hierarchical: |q_p - q_(p+1)| from a re-solve with degree "
                                               f"{space.order + 1} on the same mesh (p = {space.order})"),
        n_elements=space.n_elements, order=space.order, formulation=scene.formulation,
        newton_iterations=list(iterations),
        residual_history=[list(h_) for h_ in history], refinement_history=refinement_history,
        verification=verification, mesh_nodes=space.nodes * s.mass)
    outputs = {name: getattr(solution, name) for name in ("theta_deg", "phi_o", "chi_o", "h", "M", "T_base", "T_top",
                                                          "T_max", "y_T_max", "phi_base", "chi_base", "flow_rate",
                                                          "mean_velocity", "surface_velocity", "surface_height",
                                                          "froude")}
    estimates = {f"error_estimate[{k}]": v for k, v in estimate.items()}
    verification.update(verify_outputs({**outputs, **estimates}, profiles.as_dict(), phi_c=scene.material.pair.phi_c,
                                       mass=s.mass, x=x))
    return solution
