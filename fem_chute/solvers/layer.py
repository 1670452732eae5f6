"""Mesh-adaptive solution of the complete model for one scene.

1. Bulk state and existence checks: no bulk state, R_c <= 0 (no bottom layer),
   and, for a dissipative base, h below the h_stop of the linear limit
   (``physics.hstop``) each raise their own :class:`NoSteadyFlow`.
2. A mesh graded from the scene's scales (free-surface density drop, top and
   bottom conduction layers, base length 1/beta), or the scene's mesh file.
3. Newton from the corrected composite asymptotics (4.24)-(5.13); if that
   fails, natural continuation in h from a thick layer where the asymptotics
   are accurate.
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
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ..errors import (BelowHStop, BeyondFold, ConvergenceError, InvalidInputError, NoBoundaryLayer,
                      StressRatioUnattainable)
from ..fem.condensed import CondensedLayerEquations
from ..fem.equations import LayerEquations, LayerParameters
from ..fem.mesh import LayerScales, graded_nodes, layer_mesh, read_mesh, refine_elements, subdivide
from ..fem.outputs import Evaluator
from ..fem.space import LayerSpace
from ..physics.asymptotics import composite_temperature
from ..physics.bulk import BulkState, bulk_state
from ..physics.constitutive import chi_for_normal_stress
from ..physics.hstop import dense_limit_hstop
from ..results import ErrorEstimate, LayerSolution, Profiles
from ..scene import Scene
from .bordered import FoldReached, reach
from .newton import newton
from .verification import verify

MAX_CYCLES = 14
#: a stalled branch whose relative stress-ratio discriminant fell below this has reached the
#: end of the principal root of (3.6), not a fold
STRESS_RATIO_MARGIN = 1e-2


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


def bulk_for(scene: Scene) -> BulkState:
    material = scene.material
    if scene.theta_deg is not None:
        return bulk_state(material, theta=float(np.radians(scene.theta_deg)))
    return bulk_state(material, phi_o=scene.phi_o)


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
                    "static (T = 0)", h=scene.h, h_stop=stop.h_stop, M=mass, M_stop=stop.M_stop)
    phi = state.phi_o
    scales = LayerScales(top_drop=phi * state.delta / state.chi_o, top_layer=phi * state.delta / state.alpha,
                         bottom_layer=phi * state.bottom_layer_thickness,
                         base=phi / abs(scene.beta) if scene.beta else np.inf, mass=mass)
    return LayerSetup(scene, state, mass, scales, h_stop)


def initial_mesh(s: LayerSetup):
    if s.scene.mesh is not None:
        return read_mesh(s.scene.mesh, mass=1.0)
    return layer_mesh(graded_nodes(s.scales) / s.mass)


def equations_for(space: LayerSpace, s: LayerSetup):
    """The discrete equations of the scene's formulation on ``space``."""
    if s.scene.formulation == "condensed":
        return CondensedLayerEquations(space, s.parameters)
    return LayerEquations(space, s.parameters)


def asymptotic_guess(equations, s: LayerSetup, mass: float) -> np.ndarray:
    """Unknowns from the corrected composite (5.13), chi from the momentum balance F(chi) T = c m."""
    p = s.parameters

    def T(xi):
        return np.maximum(composite_temperature(s.state, s.scene.beta, mass, xi * mass), 1e-8 * p.c * mass / s.state.F)

    def chi(xi):
        return chi_for_normal_stress(s.scene.material, s.state.tan_theta, p.c * mass * xi / T(xi))

    return equations.from_fields(chi, T)


def solve_on(space: LayerSpace, s: LayerSetup, guess=None, deadline=None):
    """Solve on one space: Newton from ``guess``, or else from the asymptotics with fallbacks.

    Without a guess: Newton from the composite asymptotics; failing that,
    continuation in h from a thick layer (not for beta < 0); failing that,
    continuation in beta from an adiabatic base (beta = 0). Where the beta-branch folds before the
    target (energising bases), :class:`BeyondFold` is raised with the fold; where
    it ends because the stress ratio loses its root, :class:`StressRatioUnattainable`.
    Returns (equations, x, newton iteration counts, residual histories).
    """
    equations = equations_for(space, s)
    context = {"h": s.scene.h, "beta": s.scene.beta, "phi_o": s.state.phi_o, "theta_deg": s.state.theta_deg,
               "n_elements": space.n_elements, "order": space.order}
    options = {"parameters": context, "deadline": deadline}
    if guess is not None:
        result = newton(equations, guess, **options)
        return equations, result.x, [result.iterations], [result.residual_norms]
    try:
        result = newton(equations, asymptotic_guess(equations, s, s.mass), **options)
        return equations, result.x, [result.iterations], [result.residual_norms]
    except ConvergenceError as exc:
        failures = [f"Newton from the composite asymptotics: {exc.args[0].splitlines()[0]}"]
    # An energising base has two steady branches for beta_fold < beta < 0 (a dense one
    # connected to beta = 0 and one with a dilute, hot base); a thick-layer start can land
    # on the second, so only the continuation from beta = 0 identifies the dense branch.
    routes = (_from_adiabatic_base,) if s.scene.beta < 0 else (_from_thick_layer, _from_adiabatic_base)
    for route in routes:
        try:
            x = route(equations, space, s, options)
            result = newton(equations, x, **options)
            return equations, result.x, [result.iterations], [result.residual_norms]
        except ConvergenceError as exc:
            failures.append(f"{route.__doc__.strip().splitlines()[0]}: {exc.args[0].splitlines()[0]}")
    raise ConvergenceError("no converged flowing state; tried\n    " + "\n    ".join(failures), parameters=context)


def _from_thick_layer(equations: LayerEquations, space: LayerSpace, s: LayerSetup, options) -> np.ndarray:
    """continuation in h from a thick layer"""
    thick = max(4.0 * s.mass, s.mass + 40.0 * (s.scales.top_layer + s.scales.bottom_layer))
    family = lambda M: equations.with_parameters(mass=M)
    start = newton(family(thick), asymptotic_guess(family(thick), s, thick), **options).x
    try:
        return reach(family, "mass", equations.amplitude_functional("mean_temperature"), start, thick, s.mass,
                     newton_options=options)
    except FoldReached as fold:
        h_fold = fold.point.p / s.state.phi_o
        raise BelowHStop(
            f"h = {s.scene.h:.6g} d is below h_stop = {h_fold:.6g} d, where the flowing branch folds "
            f"(continuation in h at beta d = {s.scene.beta:g}, {space.n_elements} elements)",
            h=s.scene.h, h_stop=h_fold, M_stop=fold.point.p, kind="fold") from None


def _from_adiabatic_base(equations: LayerEquations, space: LayerSpace, s: LayerSetup, options) -> np.ndarray:
    """continuation in beta from an adiabatic base"""
    family = lambda b: equations.with_parameters(beta=b)
    adiabatic = replace(s, scene=s.scene.with_changes(beta=0.0))
    start = newton(family(0.0), asymptotic_guess(family(0.0), adiabatic, s.mass), **options).x
    ell = equations.amplitude_functional("base_temperature")
    ends_at_stress_limit = lambda x: equations.stress_ratio_margin(x) < STRESS_RATIO_MARGIN
    try:
        return reach(family, "beta", ell, start, 0.0, s.scene.beta, terminal=ends_at_stress_limit,
                     newton_options=options)
    except FoldReached as fold:
        beta_fold = fold.point.p
        raise BeyondFold(
            f"beta d = {s.scene.beta:g} is beyond the fold of the steady branch at beta d = {beta_fold:.8g} "
            f"(h = {s.scene.h:g} d; base temperature {fold.point.tau:.6g} at the fold): "
            f"no steady state for beta d {'<' if beta_fold < 0 else '>'} {beta_fold:.6g}",
            beta=s.scene.beta, beta_fold=beta_fold, T_base_fold=fold.point.tau, n_elements=space.n_elements) from None
    except ConvergenceError as exc:
        end = exc.last_iterate
        if end is not None and end.size == equations.n_unknowns:
            margin = equations.stress_ratio_margin(end)
            if margin < STRESS_RATIO_MARGIN:
                beta_end = exc.parameters.get("parameter")
                raise StressRatioUnattainable(
                    f"the steady branch from an adiabatic base ends at beta d = {beta_end:.6g} before reaching "
                    f"{s.scene.beta:g}: the base layer needs a density at which the stress ratio (3.6) has no "
                    f"real root (relative discriminant {margin:.2e} at the end)",
                    beta=s.scene.beta, beta_end=beta_end, discriminant=margin) from None
        raise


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


def solve(scene: Scene, *, max_seconds: float | None = None, progress=None) -> LayerSolution:
    """Solve the complete model for ``scene`` to its tolerance ``scene.rtol``.

    Returns a verified :class:`LayerSolution` (the degree-p solution, with error
    estimates from the degree-(p+1) re-solve on the same mesh); raises
    NoSteadyFlow (no flowing state, with the reason) or ConvergenceError (with
    histories). ``max_seconds`` bounds the wall time (SolveTimeout).
    ``progress(cycle, n_elements, worst)`` is called after each adaptive cycle.
    """
    deadline = None if max_seconds is None else time.perf_counter() + max_seconds
    s = setup(scene)
    order, names = scene.order, scene.quantities
    space = LayerSpace(initial_mesh(s), order)
    eq, x, its, history = solve_on(space, s, deadline=deadline)
    refinement_history = []
    for cycle in range(MAX_CYCLES):
        richer = LayerSpace(space.mesh, order + 1)
        eq_r, x_r, its_r, hist_r = solve_on(richer, s, guess=eq.transfer_to(x, richer), deadline=deadline)
        its += its_r
        history += hist_r
        q, q_r = scalars(eq, x, names), scalars(eq_r, x_r, names)
        estimate = {k: abs(q_r[k] - q[k]) for k in names}
        worst = max(estimate[k] / max(abs(q[k]), 1e-300) for k in names)
        refinement_history.append({"cycle": cycle, "n_elements": space.n_elements, "max_relative_estimate": worst,
                                   "estimate": estimate})
        if progress is not None:
            progress(cycle, space.n_elements, worst)
        if worst <= scene.rtol:
            return package(s, eq, x, estimate, its, history, refinement_history)
        eta = element_indicator(eq, x, eq_r, x_r)
        refined = LayerSpace(subdivide(space.mesh, refinement_pieces(eta, worst / scene.rtol, order)), order)
        eq, x, its_c, hist_c = solve_on(refined, s, guess=eq_r.transfer_to(x_r, refined), deadline=deadline)
        its += its_c
        history += hist_c
        space = refined
    raise ConvergenceError(
        f"adaptive refinement did not reach rtol = {scene.rtol:g} in {MAX_CYCLES} cycles "
        f"(last estimate {refinement_history[-1]['max_relative_estimate']:.3g} with "
        f"{refinement_history[-1]['n_elements']} elements)",
        residual_history=history[-1], parameters={"h": scene.h, "beta": scene.beta, "phi_o": s.state.phi_o})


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
    return LayerSolution(
        scene=scene, theta_deg=state.theta_deg, phi_o=state.phi_o, chi_o=state.chi_o, h=h, M=s.mass,
        beta=scene.beta, T_base=T_b, T_top=equations.top_values(x)[1], T_max=T_max,
        y_T_max=evaluator.height_above_base(xi_max) if xi_max > 0 else float("inf"),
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
