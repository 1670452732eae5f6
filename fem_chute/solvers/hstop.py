"""h_stop by continuation in h to the stop, checked against the linear limit.

The stop is where the flowing branch meets the static state T = 0: a
bifurcation, not a fold, so natural continuation in h stalls there (the
Jacobian becomes singular). Instead the branch is parameterised by an
amplitude tau and h (or the hold-up M) is solved for (``bordered``):

* complete model: tau = int_0^1 T dxi (condensed formulation, exact momentum
  balance at the quadrature points, so the vanishing free-surface layer needs
  no resolution); near the stop M(tau) = M_stop + a tau + ..., T being linear
  in h - h_stop;
* simplified (6.4): tau = int_0^1 v dY*; v ~ eps J0 with h - h_stop ~ eps^2,
  so h(tau) = h_stop + a tau^2 + ...

The amplitude is marched geometrically down ``decades`` decades and h is
extrapolated to tau = 0 as a quadratic in tau^n (n = 1 or 2) through the values
and exact tangents at the last two points (``extrapolate_to_zero``). The
estimate adds the change of that extrapolation from the pair one step earlier
and the discretisation error (the last point re-solved with degree p+1).

Two further routes give the same number and are reported beside it: the
closed form of ``physics.hstop`` (a Bessel relation), and the linear limit
solved as a finite element eigenproblem (``linear_limit_length``).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg
from scipy.optimize import brentq
from skfem import BilinearForm

from ..errors import ConvergenceError, InvalidInputError, NoBoundaryLayer, StressRatioUnattainable, check_range
from ..fem.condensed import CondensedLayerEquations
from ..fem.mesh import initial_mesh, layer_mesh
from ..fem.space import LayerSpace
from ..physics.base import BaseCondition, as_base
from ..physics.bulk import bulk_state, dense_limit
from ..physics.hstop import J01, dense_limit_hstop, simplified_hstop
from ..physics.material import Material
from ..physics.validity import hstop_warnings
from ..results import HStopResult
from ..scene import Scene
from .bordered import BranchPoint, branch_point, follow_amplitude
from .layer_setup import asymptotic_guess, setup
from .newton import newton
from .routes import FOLD, STRESS_LIMIT, BranchEnd, follow, solve_on


def _dissipative(beta) -> float:
    """beta d, which must be positive: only a dissipative base has an h_stop."""
    value = check_range("beta", beta, -np.inf, np.inf, unit="1/d")
    if not value > 0:
        raise InvalidInputError(
            f"h_stop exists only for a dissipative base beta d > 0, got beta d = {value:g}: with beta <= 0 the "
            "static state is unstable at every height in the linear limit (an energising base instead has a "
            "fold in beta, which solve() locates)")
    return value


def _jammed_coefficient(base: BaseCondition, material: Material, state, limit) -> float | None:
    """The base's Robin coefficient as the layer jams (``physics.base``), which must be positive;
    None where it has no closed form."""
    beta_j = base.jammed_robin_coefficient(material, limit, state.tan_theta)
    if beta_j is None or base.flux_is_robin or beta_j > 0:
        return None if beta_j is None else _dissipative(beta_j)
    raise InvalidInputError(
        f"h_stop exists only on a base that dissipates as the layer jams; the {base.describe()} energises it "
        f"(jammed Robin coefficient beta_j d = {beta_j:.6g} <= 0): the static state is unstable at every height "
        "in the linear limit, so there is no h_stop (docs/derivations.md, Base conditions)")


def extrapolate_to_zero(a: BranchPoint, b: BranchPoint, power: int) -> float:
    """p at tau = 0 from the values and slopes at two branch points, with t = tau^power:

        p = p0 + c1 t + c2 t^2 ln t + c3 t^2      (four conditions, four unknowns).

    The t^2 ln t term is there because the complete model's branch has one: the
    error of a linear extrapolation falls with a local exponent 1.83, 1.85, 1.87 ...
    towards 2 as tau decreases (tests/test_hstop.py). The error left is O(t^3 ln t).
    """
    rows, rhs = [], []
    for point in (a, b):
        t = point.tau**power
        slope = point.dp_dtau / (power * point.tau ** (power - 1))
        rows.append([1.0, t, t * t * np.log(t), t * t])
        rhs.append(point.p)
        rows.append([0.0, 1.0, 2.0 * t * np.log(t) + t, 2.0 * t])
        rhs.append(slope)
    return float(np.linalg.solve(np.array(rows), np.array(rhs))[0])


def march_to_stop(family, name: str, ell, start: BranchPoint, *, vanishing_power: int, decades: float,
                  steps_per_decade: int = 3, callback=None) -> tuple[float, float, list[BranchPoint]]:
    """Follow the branch from ``start`` down ``decades`` decades of amplitude; extrapolate p to tau = 0.

    Returns (p_0, estimate of its error, branch points). p_0 comes from the last
    point and the last one at least one step back (a factor 10^(1/steps_per_decade)
    in tau); the estimate is its change from the pair one step earlier.
    """
    points = follow_amplitude(family, name, ell, start, start.tau * 10.0**-decades,
                              steps=max(int(np.ceil(decades * steps_per_decade)), 3))
    if callback is not None:
        for point in points:
            callback(point)
    last, previous, earlier = separated_points(points, steps_per_decade)
    p0 = extrapolate_to_zero(previous, last, vanishing_power)
    return p0, abs(p0 - extrapolate_to_zero(earlier, previous, vanishing_power)), points


def separated_points(points, steps_per_decade: int = 3) -> list[BranchPoint]:
    """The last branch point and the two before it that are each at least one step (a factor
    10^(1/steps_per_decade) in tau) further back: the pairs the extrapolation to tau = 0 uses."""
    spacing = 10.0 ** (1.0 / steps_per_decade) * 0.999
    separated = [points[-1]]
    for point in reversed(points[:-1]):
        if point.tau >= spacing * separated[-1].tau:
            separated.append(point)
        if len(separated) == 3:
            break
    if len(separated) < 3:
        raise InvalidInputError("the march towards the stop needs at least three well-separated points")
    return separated


def discretisation_change(family, richer_family, name: str, ell, ell_richer, point: BranchPoint, x_richer) -> float:
    """How much p at the amplitude of ``point`` changes with the richer (degree p+1) space."""
    richer = branch_point(richer_family, name, ell_richer, point.tau, x_richer, point.p)
    return abs(richer.p - point.p)


@BilinearForm
def _weighted_stiffness(u, v, w):
    return w.x[0] * u.grad[0] * v.grad[0]


@BilinearForm
def _weighted_mass(u, v, w):
    return w.x[0] * u * v


def linear_limit_length(kappa: float, b: float, *, order: int = 4, elements: int = 16) -> float:
    """The length L at which -(x s')' + b L s(1) delta_1 = kappa L^2 x s has its first eigenvalue.

    This is the linear limit of both stop problems on [0, 1], solved as a finite
    element generalised eigenproblem: the lowest eigenvalue mu(L) of the pencil
    (inverse iteration with the Rayleigh quotient, accurate relative to mu even
    when mu ~ 2 b L is tiny), then mu(L) = kappa L^2 by a bracketed root.
    Complete model: kappa = lambda, b = beta/(2 phi_c), L = M; simplified:
    kappa = A, b = beta/2, L = h. The eigenfunction (J0) is smooth: a uniform mesh.
    """
    space = LayerSpace(layer_mesh(np.linspace(0.0, 1.0, elements + 1)), order)
    K = _weighted_stiffness.assemble(space.basis).toarray()
    B = _weighted_mass.assemble(space.basis).toarray()
    i = space.base_dof

    def lowest_eigenvalue(L):
        A = K.copy()
        A[i, i] += b * L
        factor = scipy.linalg.lu_factor(A)
        s = np.ones(K.shape[0])
        mu = np.inf
        for _ in range(100):
            s = scipy.linalg.lu_solve(factor, B @ s)
            s /= np.sqrt(s @ B @ s)
            new = (s @ A @ s) / (s @ B @ s)
            if abs(new - mu) <= 1e-15 * new:
                break
            mu = new
        return new

    def excess(L):
        return lowest_eigenvalue(L) / (kappa * L * L) - 1.0

    hi = J01 / np.sqrt(kappa)        # mu(L) < j01^2 (the Dirichlet limit), so excess(hi) < 0
    lo = min(b / kappa, 0.5 * hi)     # mu ~ 2 b L for small L, so excess > 0 below 2 b / kappa
    return brentq(excess, lo, hi, xtol=1e-15 * lo, rtol=1e-15)


def complete_hstop(material: Material, *, phi_o: float | None = None, theta: float | None = None,
                   beta: float | BaseCondition, order: int = 4, decades: float = 4.0, callback=None) -> HStopResult:
    """h_stop of the complete model (3.1), (3.3) for a material and bulk state, on a base that is
    dissipative as the layer jams: ``beta`` is beta d > 0 of a Robin base, or a base condition
    (``physics.base``). Where the base has no closed-form linear limit, or the dense limit has
    no bifurcation from the static state, the branch is followed down from a thick layer to
    where it ends (``_end_of_branch``).

    Raises NoBoundaryLayer (R_c <= 0), StressRatioUnattainable (no real G as the
    flow stops, with what the branch does instead), InvalidInputError (beta <= 0).
    """
    started = time.perf_counter()
    base = as_base(beta)
    state = bulk_state(material, phi_o=phi_o, theta=theta)
    limit = dense_limit(material, state.tan_theta, material.pair.phi_c)
    beta_j = _jammed_coefficient(base, material, state, limit)
    if not state.boundary_layer_exists:
        raise NoBoundaryLayer(f"R_c = {state.R_c:.4g} <= 0: no flowing state of any thickness", R_c=state.R_c)
    if beta_j is None or limit.G_c is None or not limit.Q_c > 0:
        return _end_of_branch(material, state, base, limit, started)
    stop = dense_limit_hstop(material, state, base)
    equations, ell, family, start = stop_branch(material, state, base, 2.0 * stop.h_stop, order)
    space = equations.space
    M0, extrapolation_change, points = march_to_stop(family, "mass", ell, start, vanishing_power=1,
                                                     decades=decades, callback=callback)
    richer = equations.with_space(LayerSpace(space.mesh, order + 1))
    last = points[-1]
    change = discretisation_change(family, lambda M: richer.with_parameters(mass=M), "mass", ell,
                                   richer.amplitude_functional("mean_temperature"), last,
                                   equations.transfer_to(last.x, richer.space))
    eigen = linear_limit_length(stop.lam, beta_j / (2.0 * material.pair.phi_c)) / state.phi_o
    estimate = (extrapolation_change + change) / state.phi_o
    return HStopResult(
        model="complete", h_stop=M0 / state.phi_o, error_estimate=estimate,
        method=(f"amplitude continuation in the mean temperature over {decades:g} decades, extrapolated "
                f"to zero amplitude (condensed formulation, degree {order}, {space.n_elements} elements)"),
        closed_form=stop.h_stop, eigenproblem=eigen, M_stop=M0, compacted_thickness=M0 / material.pair.phi_c,
        parameters={"material": material.describe(), "phi_o": state.phi_o, "theta_deg": state.theta_deg,
                    **base.parameters(), "lambda": stop.lam, "Q_c": stop.Q_c},
        branch=[{"h": p.p / state.phi_o, "mean_T": p.tau} for p in points],
        seconds=time.perf_counter() - started,
        warnings=hstop_warnings(M0 / state.phi_o, material, state, material.pair.phi_c))


def stop_branch(material: Material, state, base: BaseCondition, h: float, order: int):
    """The start of the amplitude-parameterised branch towards the stop at a layer of height h:
    (condensed equations, the mean-temperature functional ell, the family M -> equations, the
    first branch point)."""
    scene = Scene(model=material.model.name, e_n=material.e_n, e_t=material.e_t, pair=material.pair,
                  phi_o=state.phi_o, h=h, **base.scene_entries(), formulation="condensed", order=order)
    s = setup(scene)
    equations = CondensedLayerEquations(LayerSpace(initial_mesh(s.scales, s.scene.mesh), order), s.parameters)
    x = newton(equations, asymptotic_guess(equations, s, s.mass)).x
    ell = equations.amplitude_functional("mean_temperature")
    family = lambda M: equations.with_parameters(mass=M)
    return equations, ell, family, branch_point(family, "mass", ell, float(ell @ x), x, s.mass)


def _end_of_branch(material: Material, state, base: BaseCondition, limit, started: float) -> HStopResult:
    """Where the flowing branch ends when no linear-limit stop gives it.

    From a thick flowing layer, continuation in h downwards ends at a fold (returned as
    h_stop, a saddle-node rather than a bifurcation: with Q_c <= 0 the static state never
    loses stability), where the base density reaches the largest chi at which (3.6) has a
    root (no real G_c: the branch stops at finite temperature and
    :class:`StressRatioUnattainable` reports where), or - on a base without a closed-form
    linear limit - at T = 0 (h_stop extrapolated linearly in the amplitude from the last
    branch point).
    """
    thick_h = max(100.0, 40.0 * state.delta / state.alpha)
    scene = Scene(model=material.model.name, e_n=material.e_n, e_t=material.e_t, pair=material.pair,
                  phi_o=state.phi_o, h=thick_h, **base.scene_entries(), order=3)
    s = setup(scene)
    space = LayerSpace(initial_mesh(s.scales, s.scene.mesh), scene.order)
    equations, x, *_ = solve_on(space, s)
    family = lambda M: equations.with_parameters(mass=M)
    common = {"material": material.describe(), "phi_o": state.phi_o, "theta_deg": state.theta_deg,
              **base.parameters(), "Q_c": limit.Q_c, "dense_discriminant": limit.discriminant}
    try:
        follow(family, "mass", "mean_temperature", equations, s, x, s.mass, 1e-3 * s.mass, {})
    except BranchEnd as end:
        if end.kind == STRESS_LIMIT:
            h_end = end.parameter / state.phi_o
            chi_b, T_b = equations.base_values(end.state)
            raise StressRatioUnattainable(
                f"as the flow stops the stress ratio (3.6) loses its real root (dense-limit discriminant "
                f"{limit.discriminant:.3g} < 0): decreasing h, the flowing branch ends at h = {h_end:.6g} d, where "
                f"the base reaches chi = {chi_b:.4g} with T_base = {T_b:.4g} > 0 - the flow stops abruptly "
                "there instead of continuously at T = 0, and no h_stop of the linear limit exists",
                h_end=h_end, chi_base=chi_b, T_base=T_b, **common) from None
        method = ("fold of the flowing branch, located by amplitude continuation in h (Q_c <= 0: the static "
                  "state stays stable, so the branch cannot end at T = 0)" if end.kind == FOLD else
                  "the flowing branch meets the static state: amplitude continuation in h to a hundredth of a "
                  "percent of the thick layer's mean temperature, extrapolated linearly to zero amplitude")
        return HStopResult(
            model="complete", h_stop=end.parameter / state.phi_o, error_estimate=float("nan"), method=method,
            closed_form=float("nan"), eigenproblem=float("nan"), M_stop=end.parameter,
            parameters=common, seconds=time.perf_counter() - started,
            warnings=hstop_warnings(end.parameter / state.phi_o, material, state))
    raise ConvergenceError("continuation in h reached h = 0 without a fold or a limit", parameters=common)


def simplified_hstop_continuation(A: float, beta: float, *, order: int = 4, decades: float = 4.0,
                                  callback=None) -> HStopResult:
    """h_stop of the simplified equation (6.4) by continuation, with A d^2 > 0 and beta d > 0."""
    from ..fem.simplified import SimplifiedEquations, SimplifiedParameters
    from .simplified import composite_guess, mesh_for

    started = time.perf_counter()
    closed = simplified_hstop(A, _dissipative(beta))
    parameters = SimplifiedParameters(A, 2.0 * closed, beta)
    space = LayerSpace(mesh_for(parameters), order)
    equations = SimplifiedEquations(space, parameters)
    x = newton(equations, composite_guess(space, parameters)).x
    ell = space.integrals
    family = lambda h: equations.with_parameters(h=h)
    start = branch_point(family, "h", ell, float(ell @ x), x, parameters.h)
    h0, extrapolation_change, points = march_to_stop(family, "h", ell, start, vanishing_power=2,
                                                     decades=decades, callback=callback)
    richer_space = LayerSpace(space.mesh, order + 1)
    richer = SimplifiedEquations(richer_space, parameters)
    last = points[-1]
    change = discretisation_change(family, lambda h: richer.with_parameters(h=h), "h", ell, richer_space.integrals,
                                   last, richer_space.transfer(space, last.x))
    eigen = linear_limit_length(A, beta / 2.0)
    return HStopResult(
        model="simplified", h_stop=h0, error_estimate=extrapolation_change + change,
        method=(f"amplitude continuation in int v dY* over {decades:g} decades, extrapolated to zero "
                f"amplitude (degree {order}, {space.n_elements} elements)"),
        closed_form=closed, eigenproblem=eigen, parameters={"A_d2": A, "beta": beta},
        branch=[{"h": p.p, "mean_v": p.tau, "x": p.x} for p in points], seconds=time.perf_counter() - started,
        warnings=hstop_warnings(h0))

