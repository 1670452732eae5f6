"""Tiered solving: answer a scene with the cheapest model whose error estimate meets the tolerance.

Tiers, cheapest first (all quantities in the units of ``results``; a layer of hold-up
M = phi_o h, c = 6 cos(theta)/pi, F_o the bulk normal-stress function):

* ``bulk``: the closed-form bulk state (3.11) through the whole layer, T = c m/F_o, chi = chi_o,
  G = G_o: T_base = T_max = c M/F_o, chi_base = chi_o, Q = (2/5) M^(5/2) G_o (c/F_o)^(1/2)/phi_o;
* ``composite``: the corrected composite asymptotics (5.13) for T (the accurate top layer of
  (5.5)), chi from the momentum balance F(chi) T = c m at each level, Q by quadrature;
* ``simplified``: the simplified equation (6.4) (``solvers.simplified``), its discretisation
  error held below a tenth of its model error;
* ``complete``: the complete model (``solvers.layer.solve``) at rtol = tolerance/3 (at most
  0.1; its p-hierarchical estimate tracks the true error within a factor 3).

Error estimates (relative, per quantity). The asymptotic theory orders the model errors:
(6.4) keeps the dense rheology (4.14) in the boundary layers, so it differs from the complete
model by O(1/chi) at any h, chi the smaller of chi_o and the base value (an energising base
is dilute, chi_base < chi_o); the composite differs from (6.4) by O(1/k), k = alpha h/delta
= A^(1/2) h (first order in the conduction length over the height); the bulk state omits the
boundary layers altogether. Near the stop the amplitude of an approximate model is wrong in
proportion to the difference of its h_stop from the complete model's (both closed forms,
``physics.hstop``) over h - h_stop. So, with e_s the true error of (6.4),

    est(simplified) = S_q / min(chi_o, chi_base) + N |h_stop(6.4) - h_stop| / (h - h_stop),
    est(composite)  = d_cs (1 + est(simplified)) + est(simplified),   d_cs = |composite - (6.4)|/|(6.4)|,
    est(bulk)       = d_bc (1 + est(composite)) + est(composite),     d_bc = |bulk - composite|/|composite|,

the last two by the triangle inequality (they bound the true error whenever est(simplified)
bounds e_s). S_q and N are the only measured constants: ``validation/benchmark_tiers.py``
computes every tier against the complete model on the benchmark scenes and a set of
calibration scenes (e_n 0.7-0.85, phi_o 0.58-0.63, h from 1.5 h_stop to 400 d, beta from -0.3
to 10) and checks est >= true error; S_q is twice the largest chi (e_s - N near-stop term)
measured there. The estimates are nested (est(bulk) >= est(composite) >= est(simplified)),
so when the lower bound S_q/chi_o + N (...) of est(simplified) exceeds the tolerance no cheap
tier is computed at all. An energising base (beta < 0) can fold - no steady state beyond
beta_fold - which no cheap tier detects: there the complete model always answers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from ..errors import InvalidInputError, NoSteadyFlow, check_range
from ..fem.mesh import graded_nodes
from ..physics.asymptotics import composite_temperature
from ..physics.base import Robin
from ..physics.hstop import dense_limit_hstop, simplified_hstop
from ..physics.normal_stress import density_for_normal_stress
from ..physics.validity import layer_warnings
from ..results import TierDecision, TieredResult
from ..scene import QUANTITIES, Scene
from . import layer, simplified
from .layer_setup import LayerSetup, setup
from .top_layer import top_layer_w

TIERS = ("bulk", "composite", "simplified", "complete")
#: S_q of est(simplified): chi x the relative model error of (6.4), measured (safety 2 included)
SIMPLIFIED_MODEL_ERROR = {"T_base": 5.0, "T_max": 5.0, "chi_base": 12.0, "flow_rate": 1.0}
#: N of est(simplified): the amplitude error per unit of |h_stop(6.4) - h_stop|/(h - h_stop)
NEAR_STOP_FACTOR = 3.0
#: the complete tier runs ``layer.solve`` at rtol = tolerance / COMPLETE_SAFETY
COMPLETE_SAFETY = 3.0


@dataclass(frozen=True)
class TierContext:
    """What every tier needs: the scene's setup (bulk state, existence checks) and its scales."""

    scene: Scene
    setup: LayerSetup

    @property
    def state(self):
        return self.setup.state

    @property
    def T_scale(self) -> float:
        """c M/F_o: the bulk temperature at the base."""
        return self.setup.parameters.c * self.setup.mass / self.state.F


def bulk_values(ctx: TierContext) -> dict:
    """The scalars of the bulk state carried through the whole layer (closed form)."""
    s, state = ctx.setup, ctx.state
    c = s.parameters.c
    flow = 0.4 * s.mass**2.5 * state.G * np.sqrt(c / state.F) / state.phi_o
    return {"T_base": ctx.T_scale, "T_max": ctx.T_scale, "chi_base": state.chi_o, "flow_rate": flow}


def composite_values(ctx: TierContext) -> dict:
    """The scalars of the composite (5.13) with chi from the momentum balance."""
    s, state, beta = ctx.setup, ctx.state, ctx.scene.beta
    p, M = s.parameters, s.mass

    def T(m):
        return np.maximum(composite_temperature(state, beta, M, m, top_layer_w), 1e-12 * ctx.T_scale)

    nodes = graded_nodes(s.scales)
    gauss, weights = np.polynomial.legendre.leggauss(8)
    m = (0.5 * (nodes[:-1] + nodes[1:])[:, None] + 0.5 * np.diff(nodes)[:, None] * gauss[None, :]).ravel()
    w = (0.5 * np.diff(nodes)[:, None] * weights[None, :]).ravel()
    T_m = T(m)
    d = density_for_normal_stress(p.material, p.tan_theta, np.append(p.c * m / T_m, p.c * M / T(M)))
    flow = float(np.sum(w * m * d.rheology.G.val[:-1] * np.sqrt(T_m) / d.phi[:-1]))
    samples = T(nodes)
    k = int(np.argmax(samples))
    lo, hi = nodes[max(k - 1, 0)], nodes[min(k + 1, nodes.size - 1)]
    found = minimize_scalar(lambda x: -float(T(np.array([x]))[0]), bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-12 * M})
    T_max = max(float(-found.fun), float(samples[k]))
    return {"T_base": float(T(M)), "T_max": T_max, "chi_base": float(d.chi[-1]), "flow_rate": flow}


def simplified_values(ctx: TierContext, rtol: float) -> tuple[dict, object]:
    """The scalars of (6.4) and its solution."""
    sol = simplified.solve(ctx.scene, rtol=rtol)
    v_b = sol.v_base
    values = {"T_base": ctx.T_scale * v_b**2, "T_max": ctx.T_scale * sol.v_max**2,
              "chi_base": ctx.state.chi_o / v_b**2, "flow_rate": sol.flow_rate}
    return values, sol


def simplified_model_error(ctx: TierContext, quantities, chi_base: float | None = None) -> dict:
    """est(simplified): the O(1/chi) rheology term plus the h_stop mismatch near the stop.

    Without ``chi_base`` (the (6.4) base value, known once it is solved) chi_o is used: a
    lower bound of the estimate."""
    scene, state = ctx.scene, ctx.state
    near_stop = 0.0
    if scene.beta > 0 and state.A:
        h_stop = ctx.setup.h_stop
        if h_stop is None:
            h_stop = dense_limit_hstop(scene.material, state, scene.beta).h_stop
        near_stop = NEAR_STOP_FACTOR * abs(simplified_hstop(state.A, scene.beta) - h_stop) / (scene.h - h_stop)
    chi = state.chi_o if chi_base is None else min(state.chi_o, chi_base)
    return {q: SIMPLIFIED_MODEL_ERROR[q] / chi + near_stop for q in quantities}


def relative_difference(a: dict, b: dict, quantities) -> dict:
    return {q: abs(a[q] - b[q]) / abs(b[q]) for q in quantities}


def cheap_tiers(ctx: TierContext, quantities, simplified_rtol: float) -> list[tuple]:
    """(tier, values, estimate, solution) of the bulk, composite and (6.4) tiers, cheapest
    first; raises the NoSteadyFlow of (6.4) when it has no flowing state."""
    simple, simple_solution = simplified_values(ctx, simplified_rtol)
    est_simple = simplified_model_error(ctx, quantities, simple["chi_base"])
    composite = composite_values(ctx)
    d_cs = relative_difference(composite, simple, quantities)
    est_composite = {q: d_cs[q] * (1.0 + est_simple[q]) + est_simple[q] for q in quantities}
    bulk = bulk_values(ctx)
    d_bc = relative_difference(bulk, composite, quantities)
    est_bulk = {q: d_bc[q] * (1.0 + est_composite[q]) + est_composite[q] for q in quantities}
    return [("bulk", bulk, est_bulk, None), ("composite", composite, est_composite, None),
            ("simplified", simple, est_simple, simple_solution)]


def _passes(estimate: dict, tolerance: float) -> bool:
    return all(np.isfinite(e) and e <= tolerance for e in estimate.values())


def solve(scene: Scene, tolerance: float | None = None, quantities=None) -> TieredResult:
    """The requested scalars of ``scene`` to relative ``tolerance`` (default ``scene.rtol``) from
    the cheapest tier whose error estimate meets it.

    ``quantities``: any of T_base, T_max, chi_base, flow_rate (default ``scene.quantities``).
    Raises the scene's NoSteadyFlow (no bulk state, no boundary layer, below h_stop) as
    ``layer.solve`` does, and InvalidInputError for a tolerance outside [3e-12, 1].
    """
    started = time.perf_counter()
    tolerance = check_range("tolerance", scene.rtol if tolerance is None else tolerance,
                            COMPLETE_SAFETY * 1e-12, 1.0, low_open=False, high_open=False)
    quantities = tuple(scene.quantities if quantities is None else quantities)
    unknown = [q for q in quantities if q not in QUANTITIES]
    if unknown or not quantities:
        raise InvalidInputError(f"unknown quantities {unknown}; valid: {', '.join(QUANTITIES)}")
    ctx = TierContext(scene, setup(scene))
    decisions = []

    def finish(tier, values, estimate, reason, solution=None):
        return TieredResult(scene, tolerance, quantities, tier, {q: values[q] for q in quantities},
                            {q: estimate[q] for q in quantities}, reason, decisions, solution,
                            time.perf_counter() - started, warnings=layer_warnings(
                                scene.material, ctx.state, scene.h, values.get("chi_base") or solution.chi_base))

    cheap = None
    if not isinstance(ctx.setup.base, Robin):
        decisions.append(TierDecision("simplified", {}, False,
                                      f"bulk, composite and (6.4) are posed with the Robin base dT/dy = beta T, not "
                                      f"the {ctx.setup.base.name} base"))
    elif scene.beta < 0:
        decisions.append(TierDecision("simplified", simplified_model_error(ctx, quantities), False,
                                      "energising base: the branch can fold (no steady state), which only the "
                                      "complete model detects"))
    elif not _passes(lower_bound := simplified_model_error(ctx, quantities), tolerance):
        decisions.append(TierDecision("simplified", lower_bound, False,
                                      f"model error of (6.4) >= {max(lower_bound.values()):.2g} > tolerance "
                                      f"{tolerance:.2g}: bulk, composite and (6.4) skipped (their estimates are larger)"))
    else:
        try:
            cheap = cheap_tiers(ctx, quantities, simplified_rtol=max(0.1 * min(lower_bound.values()), 1e-12))
        except NoSteadyFlow as exc:
            decisions.append(TierDecision("simplified", lower_bound, False, f"(6.4) has no flowing state: {exc.reason}"))
    for tier, values, estimate, solution in cheap or ():
        worst = max(estimate.values())
        if _passes(estimate, tolerance):
            reason = f"estimated error {worst:.2g} <= tolerance {tolerance:.2g}"
            decisions.append(TierDecision(tier, estimate, True, reason))
            return finish(tier, values, estimate, reason, solution)
        decisions.append(TierDecision(tier, estimate, False, f"estimated error {worst:.2g} > tolerance"))
    rtol = min(tolerance / COMPLETE_SAFETY, 0.1)
    sol = layer.solve(scene.with_changes(rtol=rtol, quantities=quantities))
    values = {q: getattr(sol, q) for q in quantities}
    estimate = {q: COMPLETE_SAFETY * sol.error_estimate.values[q] / abs(values[q]) for q in quantities}
    reason = (f"complete model at rtol = {rtol:.2g} ({sol.n_elements} elements of degree "
              f"{sol.order}); bound {max(estimate.values()):.2g} = {COMPLETE_SAFETY:g} x the p-hierarchical estimate")
    decisions.append(TierDecision("complete", estimate, True, reason))
    return finish("complete", values, estimate, reason, sol)
