"""The time-dependent layer of a scene: parameters, mesh, and its steady states.

``dynamics_for(scene)`` builds the discretisation of ``fem.dynamics`` on the scene's graded
initial mesh (the one the steady solver starts from, ``fem.mesh.graded_nodes`` on the scales
of its bulk state) or on given nodes; ``steady_dynamics(solution)`` carries a steady solution
of ``fem_chute.solve`` (any branch) onto the same mesh and degree and solves the steady
residual R(y) = 0 of the time-dependent discretisation by Newton - the state whose
stability and evolution the other solvers study.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from ..errors import ConvergenceError, InvalidInputError
from ..fem.dynamics import DynamicsParameters, LayerDynamics
from ..fem.mesh import LayerScales, graded_nodes, layer_mesh, read_mesh
from ..fem.space import LayerSpace
from ..physics.base import Robin
from ..results import LayerSolution
from ..scene import Scene, bulk_for
from .newton import newton


def dynamics_parameters(scene: Scene, heat_capacity: float = 1.5) -> DynamicsParameters:
    """The time-dependent layer's parameters. It is posed with no slip and the Robin base
    dT/dy = beta T (``fem.dynamics.base_heat_loss``): another wall is refused, not run as Robin."""
    if not isinstance(scene.base_condition, Robin):
        raise InvalidInputError(f"the time-dependent layer is posed with no slip and the Robin base dT/dy = beta T, "
                                f"not the {scene.base} base")
    state = bulk_for(scene)
    if not (np.isfinite(heat_capacity) and heat_capacity > 0):
        raise InvalidInputError(f"heat_capacity must be positive (3/2 for translation only), got {heat_capacity!r}")
    return DynamicsParameters(scene.material, state.tan_theta, scene.h * state.phi_o, scene.beta, heat_capacity)


def scene_nodes(scene: Scene, resolution: float = 1.0) -> np.ndarray:
    """Nodes in xi = m/M: the scene's mesh file, or the graded mesh of its layer scales (top
    density drop, top and bottom conduction layers, base length phi_o/|beta|), ``resolution``
    times finer. Where the bulk has no boundary layer (R_c <= 0) the conduction length sets it."""
    if scene.mesh is not None:
        return np.sort(read_mesh(scene.mesh, mass=1.0).p[0])
    state = bulk_for(scene)
    phi, M = state.phi_o, scene.h * state.phi_o
    layer = state.delta / state.alpha if state.alpha else state.delta
    bottom = state.bottom_layer_thickness or state.delta
    scales = LayerScales(top_drop=phi * state.delta / state.chi_o, top_layer=phi * layer, bottom_layer=phi * bottom,
                         base=phi / abs(scene.beta) if scene.beta else np.inf, mass=M)
    return graded_nodes(scales, resolution=resolution) / M


def dynamics_for(scene: Scene, nodes=None, order: int | None = None, heat_capacity: float = 1.5) -> LayerDynamics:
    """The time-dependent discretisation of ``scene`` on nodes in xi (default ``scene_nodes``)
    with elements of degree ``order`` (default the scene's)."""
    nodes = scene_nodes(scene) if nodes is None else np.asarray(nodes, dtype=float)
    space = LayerSpace(layer_mesh(nodes), scene.order if order is None else order)
    return LayerDynamics(space, dynamics_parameters(scene, heat_capacity))


def state_from_profiles(dynamics: LayerDynamics, m, T, u) -> np.ndarray:
    """Unknowns y = [u, T] projecting monotone interpolants of profiles given at levels m
    (any order; the free surface m = 0 may be included)."""
    M = dynamics.parameters.mass
    order = np.argsort(m)
    xi = np.asarray(m, dtype=float)[order] / M
    fields = []
    for values in (u, T):
        f = PchipInterpolator(xi, np.asarray(values, dtype=float)[order], extrapolate=True)
        fields.append(dynamics.space.project(f))
    y = dynamics.join(*fields)
    y[dynamics.u_base] = 0.0
    return y


@dataclass(frozen=True)
class SteadyDynamics:
    """A steady state y of the time-dependent discretisation ``dynamics`` (R(y) = 0)."""

    dynamics: LayerDynamics
    y: np.ndarray
    newton_iterations: int


def solve_steady(dynamics: LayerDynamics, guess, **newton_options) -> SteadyDynamics:
    """Newton on R(y) = 0 from ``guess`` (ConvergenceError if it fails)."""
    options = {"xtol": 1e-11, "max_iterations": 40, **newton_options}
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        result = newton(dynamics, guess, **options)
    return SteadyDynamics(dynamics, result.x, result.iterations)


def steady_dynamics(solution: LayerSolution, order: int | None = None, nodes=None,
                    heat_capacity: float = 1.5) -> SteadyDynamics:
    """The steady state of the time-dependent discretisation next to a steady solution of
    ``fem_chute.solve`` (any branch): on the solution's mesh and degree unless ``nodes`` (in
    xi) or ``order`` are given, from its profiles, by Newton."""
    if not isinstance(solution, LayerSolution):
        raise InvalidInputError(f"expected a LayerSolution, got {type(solution).__name__}")
    scene = solution.scene
    nodes = np.sort(solution.mesh_nodes) / solution.M if nodes is None else nodes
    dynamics = dynamics_for(scene, nodes, solution.order if order is None else order, heat_capacity)
    p = solution.profiles
    m = np.append(p.m, 0.0)
    guess = state_from_profiles(dynamics, m, np.append(p.T, solution.T_top), np.append(p.velocity,
                                                                                       solution.surface_velocity))
    try:
        return solve_steady(dynamics, guess)
    except ConvergenceError as exc:
        raise ConvergenceError(f"the steady state of the time-dependent discretisation was not found next to the "
                               f"steady solution (T_base = {solution.T_base:.6g}): {exc}",
                               residual_history=exc.residual_history, parameters=exc.parameters,
                               last_iterate=exc.last_iterate) from exc
