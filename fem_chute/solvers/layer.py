"""Mesh-adaptive solution of the complete model for one scene.

1. Bulk state and existence checks: no bulk state, R_c <= 0 (no bottom layer),
   and, for a dissipative base, h below the h_stop of the linear limit
   (``physics.hstop``) each raise their own :class:`NoSteadyFlow`.
2. A mesh graded from the scene's scales (free-surface density drop, top and
   bottom conduction layers, base length 1/beta), or the scene's mesh file.
3. Newton from the corrected composite asymptotics (4.24)-(5.13); if that
   fails, natural continuation in h from a thick layer where the asymptotics
   are accurate.
4. Adaptivity: each cycle solves on the mesh and on its uniform refinement.
   Their difference gives, per reported scalar q, the Richardson estimate
   |q_fine - q_coarse| / (2^(p+1) - 1) of the fine solution's error (the
   observed convergence order of every scalar is p + 1, see the tests), and
   per element the indicator max |dT|/T + |dchi|/chi. Elements above half the
   largest indicator are bisected until every requested scalar meets the
   tolerance. The fine solution is returned with its estimates.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import BelowHStop, ConvergenceError, InvalidInputError, NoBoundaryLayer, StressRatioUnattainable
from ..fem.equations import LayerEquations, LayerParameters, transfer_solution
from ..fem.mesh import LayerScales, graded_nodes, layer_mesh, read_mesh, refine_elements
from ..fem.outputs import Evaluator
from ..fem.space import LayerSpace
from ..physics.asymptotics import composite_temperature
from ..physics.bulk import BulkState, bulk_state
from ..physics.constitutive import chi_for_normal_stress
from ..physics.hstop import dense_limit_hstop
from ..results import ErrorEstimate, LayerSolution, Profiles
from ..scene import Scene
from .continuation import natural_continuation
from .newton import newton
from .verification import verify

MAX_CYCLES = 14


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


def asymptotic_guess(space: LayerSpace, s: LayerSetup, mass: float) -> np.ndarray:
    """(chi, T) from the corrected composite (5.13), with chi from the momentum balance F(chi) T = c m."""
    p = s.parameters

    def T(xi):
        return np.maximum(composite_temperature(s.state, s.scene.beta, mass, xi * mass), 1e-8 * p.c * mass / s.state.F)

    def chi(xi):
        return chi_for_normal_stress(s.scene.material, s.state.tan_theta, p.c * mass * xi / T(xi))

    return np.concatenate([space.interpolate_function(chi), space.interpolate_function(T)])


def solve_on(space: LayerSpace, s: LayerSetup, guess=None, deadline=None):
    """Solve on one space: Newton from ``guess`` (or the asymptotics), else continuation in h."""
    equations = LayerEquations(space, s.parameters)
    context = {"h": s.scene.h, "beta": s.scene.beta, "phi_o": s.state.phi_o, "theta_deg": s.state.theta_deg,
               "n_elements": space.n_elements, "order": space.order}
    first = asymptotic_guess(space, s, s.mass) if guess is None else guess
    try:
        result = newton(equations, first, parameters=context, deadline=deadline)
        return equations, result.x, [result.iterations], [result.residual_norms]
    except ConvergenceError as direct_failure:
        if guess is not None:
            raise
        thick = max(4.0 * s.mass, s.mass + 40.0 * (s.scales.top_layer + s.scales.bottom_layer))
        try:
            start = newton(equations.with_parameters(mass=thick), asymptotic_guess(space, s, thick),
                           parameters=context, deadline=deadline)
            path = natural_continuation(lambda M: equations.with_parameters(mass=M), start.x, thick, s.mass,
                                        newton_options={"parameters": context, "deadline": deadline})
        except ConvergenceError as exc:
            raise ConvergenceError(
                f"no converged flowing state: Newton from the asymptotic guess failed ({direct_failure.args[0]}), "
                f"and so did continuation in h from h = {thick / s.state.phi_o:.4g} d ({exc.args[0]})",
                residual_history=direct_failure.residual_history, parameters=context,
                last_iterate=exc.last_iterate) from None
        return equations, path.x, [start.iterations, *path.newton_iterations], [start.residual_norms]


def scalars(equations: LayerEquations, x, names) -> dict[str, float]:
    """The requested scalar outputs of a solution."""
    chi, T = equations.split(x)
    space = equations.space
    out = {"T_base": float(T[space.base_dof]), "chi_base": float(chi[space.base_dof])}
    evaluator = Evaluator(equations, x)
    if "T_max" in names:
        sampler = space.sampler(max(space.order, 2))
        out["T_max"] = evaluator.maximum_temperature(sampler.points, sampler.values(T))[0]
    if "flow_rate" in names:
        out["flow_rate"] = evaluator.flow_rate()
    return {k: out[k] for k in names}


def element_indicator(coarse: LayerSpace, x_coarse, fine: LayerSpace, x_fine) -> np.ndarray:
    """max over each coarse element of |T_f - T_c|/T_f + |chi_f - chi_c|/chi_f at Gauss points."""
    gauss = (np.polynomial.legendre.leggauss(coarse.order + 2)[0] + 1.0) / 2.0
    nodes = coarse.nodes
    pts = (nodes[:-1, None] + np.diff(nodes)[:, None] * gauss[None, :]).ravel()
    Ec, Ef = coarse.evaluation_matrix(pts), fine.evaluation_matrix(pts)
    N_c, N_f = coarse.N, fine.N
    chi_c, T_c = Ec @ x_coarse[:N_c], Ec @ x_coarse[N_c:]
    chi_f, T_f = Ef @ x_fine[:N_f], Ef @ x_fine[N_f:]
    local = np.abs(T_f - T_c) / np.abs(T_f) + np.abs(chi_f - chi_c) / np.abs(chi_f)
    return local.reshape(-1, gauss.size).max(axis=1)


def solve(scene: Scene, *, max_seconds: float | None = None, progress=None) -> LayerSolution:
    """Solve the complete model for ``scene`` to its tolerance ``scene.rtol``.

    Returns a verified :class:`LayerSolution`; raises NoSteadyFlow (no flowing
    state, with the reason) or ConvergenceError (with histories). ``max_seconds``
    bounds the wall time (SolveTimeout). ``progress(cycle, n_elements, worst)``
    is called after each adaptive cycle.
    """
    deadline = None if max_seconds is None else time.perf_counter() + max_seconds
    s = setup(scene)
    order, names = scene.order, scene.quantities
    coarse = LayerSpace(initial_mesh(s), order)
    eq_c, x_c, its, history = solve_on(coarse, s, deadline=deadline)
    refinement_history = []
    factor = 2.0 ** (order + 1) - 1.0
    for cycle in range(MAX_CYCLES):
        fine = LayerSpace(refine_elements(coarse.mesh, np.arange(coarse.n_elements)), order)
        eq_f, x_f, its_f, hist_f = solve_on(fine, s, guess=transfer_solution(fine, coarse, x_c), deadline=deadline)
        its += its_f
        history += hist_f
        q_c, q_f = scalars(eq_c, x_c, names), scalars(eq_f, x_f, names)
        estimate = {k: abs(q_f[k] - q_c[k]) / factor for k in names}
        worst = max(estimate[k] / max(abs(q_f[k]), 1e-300) for k in names)
        refinement_history.append({"cycle": cycle, "n_elements": fine.n_elements, "max_relative_estimate": worst,
                                   "estimate": estimate})
        if progress is not None:
            progress(cycle, fine.n_elements, worst)
        if worst <= scene.rtol:
            return package(s, eq_f, x_f, estimate, its, history, refinement_history)
        eta = element_indicator(coarse, x_c, fine, x_f)
        marked = np.nonzero(eta >= 0.5 * eta.max())[0]
        new_coarse = LayerSpace(refine_elements(coarse.mesh, marked), order)
        eq_c, x_c, its_c, hist_c = solve_on(new_coarse, s, guess=transfer_solution(new_coarse, fine, x_f),
                                            deadline=deadline)
        its += its_c
        history += hist_c
        coarse = new_coarse
    raise ConvergenceError(
        f"adaptive refinement did not reach rtol = {scene.rtol:g} in {MAX_CYCLES} cycles "
        f"(last estimate {refinement_history[-1]['max_relative_estimate']:.3g} with "
        f"{refinement_history[-1]['n_elements']} elements)",
        residual_history=history[-1], parameters={"h": scene.h, "beta": scene.beta, "phi_o": s.state.phi_o})


def package(s: LayerSetup, equations: LayerEquations, x, estimate, iterations, history,
            refinement_history) -> LayerSolution:
    """Derived fields and scalars of the final solution, verified."""
    state, scene, p = s.state, s.scene, equations.parameters
    evaluator = Evaluator(equations, x)
    f = evaluator.fields()
    chi, T = equations.split(x)
    space = equations.space
    T_scale = p.c * s.mass / state.F                        # (7.1): T = T* c M / F_o
    strain_scale = state.G * np.sqrt(T_scale)               # (7.2) corrected: gamma = gamma* G_o (c M/F_o)^(1/2)
    profiles = Profiles(m=f.m[::-1], y=f.y[::-1], phi=f.phi[::-1], chi=f.chi[::-1], T=f.T[::-1],
                        strain_rate=f.strain_rate[::-1], velocity=f.velocity[::-1], pressure=f.pressure[::-1],
                        shear_stress=f.shear_stress[::-1], heat_flux=f.heat_flux[::-1],
                        T_star=f.T[::-1] / T_scale, strain_rate_star=f.strain_rate[::-1] / strain_scale)
    sampler = space.sampler(max(space.order, 2))
    T_max, xi_max = evaluator.maximum_temperature(sampler.points, sampler.values(T))
    flow = evaluator.flow_rate()
    surface = evaluator.level_of_density(0.5 * state.phi_o, f.xi, f.phi)
    h = s.mass / state.phi_o
    mean_velocity = flow / s.mass
    verification = verify(equations, x)
    return LayerSolution(
        scene=scene, theta_deg=state.theta_deg, phi_o=state.phi_o, chi_o=state.chi_o, h=h, M=s.mass,
        beta=scene.beta, T_base=float(T[space.base_dof]), T_top=float(T[space.top_dof]), T_max=T_max,
        y_T_max=evaluator.height_above_base(xi_max) if xi_max > 0 else float("inf"),
        phi_base=float(scene.material.pair.phi(chi[space.base_dof])), chi_base=float(chi[space.base_dof]),
        flow_rate=flow, mean_velocity=mean_velocity, surface_velocity=evaluator.surface_velocity(),
        surface_height=None if surface is None else evaluator.height_above_base(surface),
        froude=mean_velocity / np.sqrt(h * np.cos(state.theta)), profiles=profiles,
        error_estimate=ErrorEstimate(estimate, f"richardson: re-solve on the uniformly refined mesh, "
                                               f"order {space.order + 1} (= p + 1)"),
        n_elements=space.n_elements, order=space.order, newton_iterations=list(iterations),
        residual_history=[list(h_) for h_ in history], refinement_history=refinement_history,
        verification=verification, mesh_nodes=space.nodes * s.mass)
