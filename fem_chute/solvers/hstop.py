"""h_stop, the minimum flowing thickness: the closed form where it is exact, continuation as the check.

Methods (``METHODS``):

* ``'closed-form'``: the Bessel relation of the linear limit (``physics.hstop``). It is where the
  flowing branch bifurcates from the static state T = 0, and it is h_stop where the branch leaves
  the bifurcation towards thicker layers (supercritical, ``physics.hstop.stop_criticality``); its
  error estimate is rounding. Where the branch leaves towards thinner layers (subcritical) it folds
  below the bifurcation, the fold is h_stop, and this method refuses.
* ``'continuation'``: the flowing branch itself, parameterised by an amplitude tau (the mean
  temperature of the complete model, condensed formulation; int v dY* of (6.4)) with the hold-up M
  (or h) solved for in a bordered system (``bordered``; banded block elimination), which stays
  regular at the bifurcation. It starts next to the stop, at the amplitude where the first-order
  shift of M is 1e-3 M_stop, from the linear limit's eigenfunction T ~ J0(k m/M)^2 (so no thick
  layer, and no scene, is needed: any hold-up works, the tiny ones of beta d -> 0 included). Near
  the stop M(tau) = M_stop + a tau^p + ... (p from the criticality): the march goes down in tau,
  three points a decade, extrapolating to tau = 0 through the values at the last four points
  (``extrapolate_to_zero``) until two successive changes of the extrapolation are below 1e-10;
  up in tau it follows the branch to twice the bifurcation's hold-up, locating every fold on the
  way (``bordered.locate_fold``). h_stop is the thinnest state found: the lowest fold, or the
  bifurcation. Estimates: the last changes of the extrapolation plus its discretisation error (the
  changes with degrees p + 1 and p + 2 at the same amplitudes over 1 - their ratio, ``_degree_error``;
  at a fold, at the fold's amplitude). The closed form is reported beside it;
  the reported h_stop is the value with the smaller estimate, and a continuation whose bifurcation
  differs from the closed form by more than both estimates raises ConvergenceError. (6.4) also
  reports the linear limit solved as a finite element eigenproblem (``linear_limit_length``).
* ``'auto'`` (the default): the closed form where it is h_stop, else the continuation's h_stop.

Where the closed form does not exist (no real dense-limit stress ratio, Q_c <= 0, or a base without
a jammed Robin limit) the branch is followed down from a thick flowing layer to where it ends
(``_end_of_branch``); where no thick layer flows, there is no h_stop and the NoSteadyFlow that says
why is raised. An adiabatic base (beta d = 0) has h_stop = 0 exactly ((7.4), k = 0).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg
from scipy.optimize import brentq
from scipy.special import j0

from ..errors import (BelowHStop, ConvergenceError, InvalidInputError, NoBoundaryLayer, NoSteadyFlow,
                      StressRatioUnattainable, check_range)
from ..fem.condensed import CondensedLayerEquations
from ..fem.equations import LayerParameters
from ..fem.mesh import LayerScales, graded_nodes, initial_mesh, layer_mesh
from ..fem.space import LayerSpace
from ..physics.base import BaseCondition, as_base, bulk_base_state
from ..physics.bulk import bulk_of, dense_limit
from ..physics.existence import energy_bound
from ..physics.hstop import J01, DenseStop, dense_limit_hstop, simplified_hstop, stop_criticality
from ..physics.material import Material
from ..physics.validity import hstop_warnings
from ..results import HStopResult
from ..scene import Scene
from .bordered import BranchPoint, branch_point, follow_amplitude, locate_fold
from .layer_setup import setup
from .routes import FOLD, STRESS_LIMIT, BranchEnd, follow, solve_on

METHODS = ("auto", "closed-form", "continuation")
#: relative accuracy the continuation's extrapolation is marched to
CONTINUATION_RTOL = 1e-10
#: the continuation gives up marching down after this many decades of amplitude
MAX_DECADES = 14.0
#: the march down starts where the first-order shift of M is this fraction of M_stop, the march up
#: where it is ten times more
START_SHIFT = 1e-3
#: the march upwards ends once the branch is this many times the bifurcation's hold-up, rising
TOP_FACTOR = 2.0
#: (6.4): the continuation starts where v(0) is this (h - h_stop ~ v^2: a few 1e-3 of h_stop)
SIMPLIFIED_START = 0.05


def _base_coefficient(base: BaseCondition, material: Material, limit, tan_theta: float) -> float | None:
    """The base's Robin coefficient as the layer jams (``physics.base``), which must not be negative
    (None where it has no closed form)."""
    beta_j = base.jammed_robin_coefficient(material, limit, tan_theta)
    if beta_j is not None and not beta_j >= 0:
        raise InvalidInputError(
            f"h_stop exists only for a dissipative or adiabatic base (as the layer jams); the {base.describe()} "
            f"energises it (jammed Robin coefficient beta_j d = {beta_j:.6g} < 0): the static state is unstable at "
            "every height in the linear limit, so there is no h_stop (an energising base has a fold in beta "
            "instead, which solve() locates; docs/derivations.md, Base conditions)")
    return beta_j


def extrapolate_to_zero(points, power: float, log_term: bool = True) -> float:
    """p at tau = 0 from its values at four branch points, with t = tau^power:

        p = p0 + c1 t + c2 t^2 ln t + c3 t^2      (log_term),
        p = p0 + c1 t + c2 t^2 + c3 t^3           (otherwise).

    The t^2 ln t term is there because the complete model's branch has one where its leading
    term is linear (Torquato's pair function): the error of a linear extrapolation falls with a
    local exponent 1.83, 1.85, 1.87 ... towards 2 as tau decreases (tests/test_hstop.py). With
    Carnahan-Starling the branch is a series in tau^(1/3) without logarithms at these orders.
    The error left is O(t^3 ln t), or O(t^4). Values only, not the tangents: as tau -> 0, dp/dtau
    is the ratio of two vanishing quantities and loses its digits (observed: O(1) errors at
    M - M_stop ~ 1e-9 M), while p itself keeps them; the basis is in t/t_max (the same span,
    the logarithm's included), so the fit stays well conditioned.
    """
    t_max = max(point.tau for point in points) ** power
    rows = []
    for point in points:
        t = point.tau**power / t_max
        rows.append([1.0, t, t * t * np.log(t), t * t] if log_term else [1.0, t, t * t, t**3])
    return float(np.linalg.solve(np.array(rows), np.array([point.p for point in points]))[0])


def march_to_stop(family, name: str, ell, start: BranchPoint, *, power: float, log_term: bool = True,
                  rtol: float = CONTINUATION_RTOL, max_decades: float = MAX_DECADES, steps_per_decade: int = 3,
                  parameter_floor: float, callback=None) -> tuple[float, float, list[BranchPoint]]:
    """Follow the branch down from ``start`` a decade of amplitude at a time until the extrapolation
    to tau = 0 has converged; returns (p_0, estimate of its error, branch points).

    Each extrapolation uses the last four points (a factor 10^(1/steps_per_decade) apart in tau);
    the estimate is the larger of its last two changes. The march ends when both are below
    rtol |p_0|, when the changes have stopped falling for three steps (rounding: the extrapolation
    with the smallest change is kept), or after ``max_decades``.
    """
    points, extrapolations, changes = [start], [], []
    while True:
        more = follow_amplitude(family, name, ell, points[-1], points[-1].tau * 0.1, steps=steps_per_decade,
                                parameter_floor=parameter_floor, tangents=False)[1:]
        for point in more:
            if callback is not None:
                callback(point)
            points.append(point)
            if len(points) >= 4:
                extrapolations.append(extrapolate_to_zero(points[-4:], power, log_term))
            if len(extrapolations) > 1:
                changes.append(abs(extrapolations[-1] - extrapolations[-2]))
            if len(changes) >= 2 and max(changes[-2:]) <= rtol * abs(extrapolations[-1]):
                return extrapolations[-1], max(changes[-2:]), points
        best = int(np.argmin(changes)) if changes else 0
        if (changes and len(changes) - 1 - best >= 3) or start.tau / points[-1].tau >= 10.0**max_decades:
            worst_near = max(changes[max(best - 1, 0): best + 2]) if changes else np.inf
            return extrapolations[best + 1] if changes else points[-1].p, worst_near, points


def discretisation_change(family, richer_family, name: str, ell_richer, point: BranchPoint, x_richer,
                          parameter_floor: float) -> float:
    """How much p at the amplitude of ``point`` changes with the richer (degree p+1) space."""
    richer = branch_point(richer_family, name, ell_richer, point.tau, x_richer, point.p,
                          parameter_floor=parameter_floor, tangent=False)
    return abs(richer.p - point.p)


def linear_limit_length(kappa: float, b: float, *, order: int = 4, elements: int = 8) -> float:
    """The length L at which -(x s')' + b L s(1) delta_1 = kappa L^2 x s has its first eigenvalue.

    This is the linear limit of both stop problems on [0, 1], solved as a finite element
    generalised eigenproblem: the lowest eigenvalue mu(L) of the pencil by inverse iteration
    (shifted by -kappa L^2, the eigenvalue sought: positive definite however small b L is, where
    K alone is singular) and its Rayleigh quotient, whose stiffness part int x s'^2 comes from the
    gradient so that a tiny mu ~ 2 b L keeps its digits (the matrix form would cancel them); then
    mu(L) = kappa L^2 by a bracketed root. Complete model: kappa = lambda, b = beta/(2 phi_c),
    L = M; simplified: kappa = A, b = beta/2, L = h. The eigenfunction (J0) is smooth: a uniform mesh.
    """
    space = LayerSpace(layer_mesh(np.linspace(0.0, 1.0, elements + 1)), order)
    tables = space.tables
    K = space.pattern(1).matrix({(0, 0): tables.element_matrices(du_dv=tables.x)}).toarray()
    B = space.pattern(1).matrix({(0, 0): tables.element_matrices(uv=tables.x)}).toarray()
    i = space.base_dof
    vector = [np.ones(K.shape[0])]           # the last eigenvector: the next L starts from it

    def excess(L):
        A = K + kappa * L * L * B
        A[i, i] += b * L
        factor = scipy.linalg.lu_factor(A)
        s, mu = vector[0], np.inf
        for _ in range(200):
            s = scipy.linalg.lu_solve(factor, B @ s)
            s /= np.sqrt(s @ B @ s)
            ds = tables.values(s)[1]
            new = np.sum(tables.x * ds * ds * tables.dx) + b * L * s[i] ** 2      # s B s = 1
            if abs(new - mu) <= 1e-15 * new:
                break
            mu = new
        vector[0] = s
        return new / (kappa * L * L) - 1.0

    hi = J01 / np.sqrt(kappa)        # mu(L) < j01^2 (the Dirichlet limit), so excess(hi) < 0
    lo = min(b / kappa, 0.5 * hi)     # mu ~ 2 b L for small L, so excess > 0 below 2 b / kappa
    return brentq(excess, lo, hi, xtol=1e-15 * lo, rtol=1e-15)


# -- the complete model --------------------------------------------------------------------------------------

@dataclass
class _Branch:
    """What the continuation found: the bifurcation (hold-up, estimate), the lowest fold (or None),
    the branch points and the meshes' sizes."""

    M_bifurcation: float | None
    bifurcation_estimate: float
    fold: BranchPoint | None
    fold_estimate: float
    points: list
    n_elements: int
    order: int


def _near_stop_mesh(k: float) -> np.ndarray:
    """The nodes of a mesh of xi in [0, 1] for the branch next to the stop, T ~ J0(k xi)^2. The corrections grow
    like xi^(-p) towards the free surface, so the elements grade towards it; towards the base they
    grade to the distance (j_01 - k)/k beyond it where J0 vanishes: for a strongly dissipative base
    T is nearly the square of a function vanishing just below the base, and T^(1/2), which the
    equations take, would amplify its interpolation error there."""
    scales = LayerScales(top_drop=1e-3, top_layer=0.25, bottom_layer=0.25, base=min(0.25, (J01 - k) / k), mass=1.0)
    return graded_nodes(scales, growth=1.5)


def _start_on(space: LayerSpace, parameters: LayerParameters, stop: DenseStop, criticality, callback,
              parameter_floor: float, shift: float) -> tuple[CondensedLayerEquations, BranchPoint]:
    """The branch point at the amplitude where the first-order shift of M is ``shift`` M_stop, from
    the linear limit's eigenfunction, T = eps^2 J0(k xi)^2."""
    equations = CondensedLayerEquations(space, parameters)
    ell = equations.amplitude_functional("mean_temperature")
    shape = equations.from_fields(None, lambda xi: j0(stop.k * np.asarray(xi)) ** 2)
    tau = criticality.amplitude_for(shift, stop.M_stop)
    family = lambda M: equations.with_parameters(mass=M)
    start = branch_point(family, "mass", ell, tau, shape * (tau / float(ell @ shape)),
                         stop.M_stop + criticality.mass_shift(tau), parameter_floor=parameter_floor, tangent=False)
    if callback is not None:
        callback(start)
    return equations, start


def march_up(family, name: str, ell, start: BranchPoint, tau_top: float, p_top: float, parameter_floor: float,
             callback=None, steps_per_decade: int = 1) -> list[BranchPoint]:
    """Follow the branch up from ``start`` (steps halved where Newton needs it) until the parameter
    is above p_top and rising; ConvergenceError if it is not by tau_top."""
    highest = [start.p]

    def above_and_rising(point):
        rising, highest[0] = point.p > highest[0], max(highest[0], point.p)
        return point.p >= p_top and rising

    decades = np.log10(tau_top / start.tau)
    up = follow_amplitude(family, name, ell, start, tau_top, steps=max(int(np.ceil(steps_per_decade * decades)), 1),
                          parameter_floor=parameter_floor, tangents=False, stop=above_and_rising)
    if callback is not None:
        for point in up[1:]:
            callback(point)
    if up[-1].p < p_top:
        raise ConvergenceError(f"the branch from the stop did not reach {name} = {p_top:.6g} by an amplitude of "
                               f"{tau_top:.4g} ({name} = {up[-1].p:.6g} at {up[-1].tau:.4g})",
                               parameters={name: up[-1].p, "tau": up[-1].tau})
    return up


def _lowest_fold(family, name: str, ell, points: list[BranchPoint], parameter_floor: float) -> BranchPoint | None:
    """The fold of lowest parameter (hold-up or h) on the branch through ``points`` (sorted by
    amplitude), or None.

    The points carry no tangents: a fold shows as a local minimum of the parameter among them. Around each,
    the tangents at it and its neighbours bracket a sign change of dM/dtau, and
    ``bordered.locate_fold`` finds the root."""
    folds = []
    for k in range(1, len(points) - 1):
        if not points[k].p < min(points[k - 1].p, points[k + 1].p):
            continue
        near = [branch_point(family, name, ell, q.tau, q.x, q.p, parameter_floor=parameter_floor)
                for q in points[k - 1: k + 2]]
        for a, b in zip(near[:-1], near[1:]):
            if np.sign(a.dp_dtau) != np.sign(b.dp_dtau):
                folds.append(locate_fold(family, name, ell, a, b, parameter_floor=parameter_floor))
    return min(folds, key=lambda fold: fold.p, default=None)


#: the ratio of successive degree changes taken as at most this in ``_degree_error``
DEGREE_RATIO_CAP = 0.9


def _degree_error(equations, points: list[BranchPoint], parameter_floor: float, combine=None) -> float:
    """The discretisation error in degree p of ``combine`` (the hold-ups at ``points`` -> a number; the
    one point's hold-up by default): the same at degrees p + 1 and p + 2 at the same amplitudes (so an
    extrapolation's own error cancels in the differences) gives the changes d1, d2. Near the stop the
    degree converges slowly on the near-stop mesh (observed r = d2/d1 = 0.64: the change d1 = e_p (1 - r)
    alone understated e_p threefold, and the change at one point tenfold that of the extrapolation
    through four), so the error is taken as d1/(1 - r), r capped at DEGREE_RATIO_CAP."""
    combine = combine or (lambda values: values[0])
    values, lower, xs = [combine([point.p for point in points])], equations, [point.x for point in points]
    for _ in range(2):
        richer = lower.with_space(LayerSpace(lower.space.mesh, lower.space.order + 1))
        ell = richer.amplitude_functional("mean_temperature")
        raised = [branch_point(lambda M: richer.with_parameters(mass=M), "mass", ell, point.tau,
                               lower.transfer_to(x, richer.space), point.p, parameter_floor=parameter_floor,
                               tangent=False) for point, x in zip(points, xs)]
        values.append(combine([point.p for point in raised]))
        lower, xs = richer, [point.x for point in raised]
    d1, d2 = abs(values[1] - values[0]), abs(values[2] - values[1])
    ratio = min(d2 / d1, DEGREE_RATIO_CAP) if d1 > 0 else (0.0 if d2 == 0 else DEGREE_RATIO_CAP)
    return max(d1, d2) / (1.0 - ratio)


def _branch(material: Material, state, base: BaseCondition, stop: DenseStop, criticality, *, order: int,
            bifurcation: bool, callback) -> _Branch:
    """The branch from next to the stop: down to the bifurcation (if ``bifurcation``) and up to
    TOP_FACTOR M_stop, on the near-stop mesh: above the folds the branch is only followed (is it
    monotone?), and at a fold the change with degree p + 1 (1e-10 to 1e-13 of M on the cases of
    tests/test_hstop.py) states the accuracy it has there."""
    M0 = stop.M_stop
    parameters = LayerParameters(material, state.tan_theta, M0, base)
    floor = 1e-3 * M0
    space = LayerSpace(layer_mesh(_near_stop_mesh(stop.k)), order)
    equations, start = _start_on(space, parameters, stop, criticality, callback, floor, START_SHIFT)
    family, ell = (lambda M: equations.with_parameters(mass=M)), equations.amplitude_functional("mean_temperature")
    down, M_bif, bif_estimate = [], None, np.nan
    if bifurcation:
        M_bif, extrapolation_change, down = march_to_stop(
            family, "mass", ell, start, power=criticality.exponent, log_term=criticality.exponent == 1.0,
            parameter_floor=floor, callback=callback)
        power, log_term = criticality.exponent, criticality.exponent == 1.0
        bif_estimate = extrapolation_change + _degree_error(
            equations, down[-4:], floor, lambda values: extrapolate_to_zero(
                [replace(point, p=p) for point, p in zip(down[-4:], values)], power, log_term))
    # a thick layer's mean temperature is about c M/(2 F_o) (the bulk's T = c m/F_o): a hundred times
    # that at TOP_FACTOR M_stop bounds the march
    up = march_up(family, "mass", ell, start, 50.0 * parameters.c * TOP_FACTOR * M0 / state.F, TOP_FACTOR * M0, floor,
                  callback)
    fold = _lowest_fold(family, "mass", ell, down[:0:-1] + up, floor)
    fold_estimate = np.nan if fold is None else _degree_error(equations, [fold], floor)
    return _Branch(M_bif, bif_estimate, fold, fold_estimate, down[:0:-1] + up, space.n_elements, order)


def _state_of(material: Material, phi_o, theta):
    """The bulk state, by ``bulk_of`` (cached per material and phi_o or theta: a sweep in beta, or a
    second method on the same scene, finds it there)."""
    if (phi_o is None) == (theta is None):
        raise InvalidInputError("give exactly one of phi_o or theta")
    return bulk_of(material, phi_o, None if theta is None else float(np.degrees(theta)))


def complete_hstop(material: Material, *, phi_o: float | None = None, theta: float | None = None,
                   beta: float | BaseCondition, method: str = "auto", order: int = 4, callback=None) -> HStopResult:
    """h_stop of the complete model (3.1), (3.3), the minimum thickness of a steady flow, for a
    material and bulk state (phi_o, or theta in radians) on a base that is dissipative or adiabatic
    as the layer jams: ``beta`` is beta d >= 0 of a Robin base, or a base condition
    (``physics.base``). ``method``: 'auto', 'closed-form' or 'continuation' (module docstring);
    ``callback(point)`` sees every branch point of a continuation.

    Raises NoBoundaryLayer (R_c <= 0), the NoSteadyFlow of a thick layer where none flows (no
    h_stop exists), StressRatioUnattainable where the branch ends at finite temperature (with
    where), InvalidInputError (an energising base, an unknown method, or 'closed-form' where the
    closed form is not h_stop) and ConvergenceError (a continuation that fails, or disagrees with
    the closed form beyond both estimates). ``warnings``: those of ``physics.validity.hstop_warnings``
    (with the layer at phi_c as it stops where the static state it stops to is jammed, the closed form's).
    """
    result = _complete_hstop(material, phi_o, theta, beta, method, order, callback)
    jammed = np.isfinite(result.closed_form)
    return replace(result, warnings=hstop_warnings(result.h_stop, material, _state_of(material, phi_o, theta),
                                                   material.pair.phi_c if jammed else None))


def _complete_hstop(material: Material, phi_o, theta, beta, method: str, order: int, callback) -> HStopResult:
    started = time.perf_counter()
    if method not in METHODS:
        raise InvalidInputError(f"h_stop method must be one of {', '.join(METHODS)}, got {method!r}")
    base = as_base(beta)
    state = _state_of(material, phi_o, theta)
    limit = dense_limit(material, state.tan_theta, material.pair.phi_c)
    beta_j = _base_coefficient(base, material, limit, state.tan_theta)
    common = {"material": material.describe(), "phi_o": state.phi_o, "theta_deg": state.theta_deg,
              **base.parameters(), "Q_c": limit.Q_c, "dense_discriminant": limit.discriminant}
    if not state.boundary_layer_exists:
        raise NoBoundaryLayer(f"R_c = {state.R_c:.4g} <= 0: no flowing state of any thickness, so no h_stop",
                              R_c=state.R_c, h_stop=None, **common)
    if beta_j is None or limit.G_c is None or not limit.Q_c > 0:
        if method == "closed-form":
            raise InvalidInputError(f"no closed form of h_stop here: {_why_no_closed_form(beta_j, limit)}; use "
                                    "method 'auto' or 'continuation'")
        return _end_of_branch(material, state, base, limit, started, common)
    stop = dense_limit_hstop(material, state, base)
    closed = {"closed_form": stop.h_stop, "closed_form_estimate": stop.relative_error * stop.h_stop,
              "compacted_thickness": stop.compacted_thickness}
    parameters = {**common, "lambda": stop.lam, "k": stop.k, "G_c": stop.G_c}
    if stop.M_stop == 0.0:
        return HStopResult(model="complete", h_stop=0.0, error_estimate=0.0, method="closed_form",
                           description="adiabatic base: the Bessel root k = 0, so h_stop = M_stop = 0 exactly "
                                       "((7.4): h_stop -> beta/A); every layer flows",
                           M_stop=0.0, **closed, parameters=parameters, seconds=time.perf_counter() - started)
    criticality = stop_criticality(material, state, base)
    modelled = criticality is not None or base.flux_is_robin
    if not modelled:     # a wall's own first-order correction is not modelled: the Robin base of its jammed
        criticality = stop_criticality(material, state, beta_j)    # coefficient starts the branch, which decides
    supercritical = criticality is not None and criticality.supercritical
    parameters["criticality"] = None if criticality is None else ("supercritical" if supercritical else "subcritical")
    if criticality is not None:
        parameters.update(criticality_coefficient=criticality.coefficient, criticality_exponent=criticality.exponent)
    if method != "continuation" and supercritical and modelled:
        return HStopResult(model="complete", h_stop=stop.h_stop, error_estimate=closed["closed_form_estimate"],
                           method="closed_form", description=CLOSED_FORM_DESCRIPTION, M_stop=stop.M_stop, **closed,
                           parameters=parameters, seconds=time.perf_counter() - started)
    if method == "closed-form":
        raise InvalidInputError(
            f"the closed form h = {stop.h_stop:.10g} d is where the flowing branch bifurcates from the static "
            f"state, but here the branch leaves it towards thinner layers ({parameters['criticality']}) and folds "
            "below it: h_stop is that fold, found by method 'auto' or 'continuation'" if modelled and criticality else
            f"the closed form h = {stop.h_stop:.10g} d cannot be shown to be h_stop here (the side the branch leaves "
            "the bifurcation on is undecided): use method 'auto' or 'continuation'")
    if criticality is None:
        raise ConvergenceError("the branch next to the stop cannot be started: the first-order shift of the "
                               "hold-up with amplitude is undecided (zero, or of changing sign)", parameters=parameters)
    branch = _branch(material, state, base, stop, criticality, order=order,
                     bifurcation=method == "continuation" or not modelled, callback=callback)
    if not modelled:     # supercritical where every branch point is above the bifurcation
        supercritical = all(point.p > stop.M_stop for point in branch.points)
        parameters["criticality"] = f"{'super' if supercritical else 'sub'}critical (by continuation)"
    return _result(material, stop, state, branch, closed, parameters, supercritical, started)


CLOSED_FORM_DESCRIPTION = ("closed form of the linear limit T -> 0: the Bessel root of J1(k)/J0(k) = b to machine "
                           "precision; the flowing branch leaves this bifurcation towards thicker layers "
                           "(supercritical), so it is the minimum flowing thickness; estimate: rounding")


def _why_no_closed_form(beta_j, limit) -> str:
    return ("the base has no jammed Robin limit" if beta_j is None else
            f"the dense-limit stress ratio (3.6) has no real root (discriminant {limit.discriminant:.4g})"
            if limit.G_c is None else f"Q_c = {limit.Q_c:.4g} <= 0: the branch does not bifurcate from the static state")


def _result(material: Material, stop: DenseStop, state, branch: _Branch, closed: dict, parameters: dict,
            supercritical: bool, started: float) -> HStopResult:
    """The HStopResult of a continuation: h_stop the thinnest state of the branch (the lowest fold or the
    bifurcation), the value with the smaller estimate where both the closed form and the continuation
    give the bifurcation; ConvergenceError where the two disagree beyond both estimates."""
    phi_o, phi_c = state.phi_o, material.pair.phi_c
    out = {**closed, "eigenproblem": np.nan, "continuation": np.nan, "continuation_estimate": np.nan}
    if branch.M_bifurcation is not None:
        h_cont, est_cont = branch.M_bifurcation / phi_o, branch.bifurcation_estimate / phi_o
        out.update(continuation=h_cont, continuation_estimate=est_cont)
        if not abs(h_cont - stop.h_stop) <= est_cont + closed["closed_form_estimate"]:
            raise ConvergenceError(
                f"h_stop: the continuation's bifurcation {h_cont:.10g} d (estimate {est_cont:.2g}) and the closed form "
                f"{stop.h_stop:.10g} d (estimate {closed['closed_form_estimate']:.2g}) disagree beyond both estimates",
                parameters={**parameters, "continuation": h_cont, "closed_form": stop.h_stop})
    how = (f"amplitude continuation of the flowing branch (condensed formulation, degree {branch.order}, "
           f"{branch.n_elements} elements)")
    points = [{"h": p.p / phi_o, "mean_T": p.tau} for p in sorted(branch.points, key=lambda p: p.tau)]
    if branch.fold is not None and branch.fold.p < stop.M_stop:
        M = branch.fold.p
        shape = "subcritical" if not supercritical else "supercritical at first order, the branch S-shaped"
        return HStopResult(
            model="complete", h_stop=M / phi_o, error_estimate=branch.fold_estimate / phi_o, method="fold",
            description=(f"the fold of the flowing branch below its bifurcation from the static state at the closed "
                         f"form ({shape}), by {how}; estimate: the changes with degrees p + 1 and p + 2 at the "
                         "fold"),
            M_stop=M, **{**out, "compacted_thickness": M / phi_c}, parameters=parameters, branch=points,
            seconds=time.perf_counter() - started)
    if not supercritical:
        raise ConvergenceError("the branch leaves the stop towards thinner layers, yet no fold was found on the way up",
                               parameters=parameters)
    use_closed = not out["continuation_estimate"] < closed["closed_form_estimate"]
    h = stop.h_stop if use_closed else out["continuation"]
    return HStopResult(
        model="complete", h_stop=h, method="closed_form" if use_closed else "continuation",
        error_estimate=closed["closed_form_estimate"] if use_closed else out["continuation_estimate"],
        description=(f"{'the closed form' if use_closed else 'the continuation'} (the smaller estimate), the other "
                     f"beside it; {how}, extrapolated to zero amplitude, the branch followed up to {TOP_FACTOR:g} "
                     "M_stop without a fold"),
        M_stop=h * phi_o, **out, parameters=parameters, branch=points, seconds=time.perf_counter() - started)


def _end_of_branch(material: Material, state, base: BaseCondition, limit, started: float, common: dict) -> HStopResult:
    """Where the flowing branch ends when no linear-limit stop gives it.

    From a thick flowing layer (thicker than the energy bound on h_stop, where the base is
    dissipative and of Robin form), continuation in h downwards ends at a fold (returned as h_stop,
    a saddle-node: with Q_c <= 0 the static state never loses stability), where the base density
    reaches the largest chi at which (3.6) has a root (no real G_c: the branch stops at finite
    temperature and :class:`StressRatioUnattainable` reports where), or - on a base without a
    closed-form linear limit - at T = 0 (h_stop extrapolated linearly in the amplitude from the
    last branch point). Where the thick layer itself has no steady flow there is no h_stop: its
    NoSteadyFlow is raised with what the thick layer showed (the layer's base, and with it the
    reason, is independent of h once it is many boundary layers thick).
    """
    thick_h = max(100.0, 40.0 * state.delta / state.alpha)
    beta_e = base.robin_coefficient(bulk_base_state(material, state, thick_h * state.phi_o))
    if base.flux_is_robin and beta_e > 0:
        bound = energy_bound(material, state, beta_e)
        if not np.isfinite(bound.h_min):
            raise BelowHStop(f"no h_stop: the energy balance bounds h_stop below by h_min = inf (no density at which "
                             f"(3.6) has a real root produces heat: Lambda = {bound.Lambda:.4g}), so no layer flows",
                             h_stop=None, h_min=bound.h_min, Lambda=bound.Lambda, kind="energy_bound", **common)
        thick_h = max(thick_h, 4.0 * bound.h_min)
    thick_h = min(thick_h, 1e6)
    scene = Scene(model=material.model.name, e_n=material.e_n, e_t=material.e_t, pair=material.pair.name,
                  phi_o=state.phi_o, h=thick_h, **base.scene_entries(), order=3)
    try:
        s = setup(scene)
        space = LayerSpace(initial_mesh(s.scales, s.scene.mesh), scene.order)
        equations, x, *_ = solve_on(space, s)
    except NoSteadyFlow as exc:
        beta_j = base.jammed_robin_coefficient(material, limit, state.tan_theta)
        details = {k: v for k, v in exc.details.items() if k != "h"}
        raise type(exc)(f"no h_stop: no layer of this material flows steadily on this base - a thick layer "
                        f"(h = {thick_h:.6g} d) has none ({exc.reason}: {exc}), and neither has a thinner one, whose "
                        "base is colder and denser; nor can the flow stop continuously at T = 0: "
                        f"{_why_no_closed_form(beta_j, limit)}",
                        **{**details, **common, "h_thick": thick_h, "h_stop": None}) from None
    family = lambda M: equations.with_parameters(mass=M)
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
                h_end=h_end, chi_base=chi_b, T_base=T_b, kind="h", h_stop=None, **common) from None
        fold = end.kind == FOLD
        method = ("fold of the flowing branch, located by amplitude continuation in h from a thick layer (Q_c <= 0: "
                  "the static state stays stable, so the branch cannot end at T = 0); estimate: the changes with "
                  "degrees p + 1 and p + 2 at the fold" if fold else
                  "the flowing branch meets the static state: amplitude continuation in h to a hundredth of a "
                  "percent of the thick layer's mean temperature, extrapolated linearly to zero amplitude")
        estimate = (_degree_error(equations, [BranchPoint(end.amplitude, end.state, end.parameter, None, np.nan)],
                                  1e-3 * end.parameter) if fold else np.nan)     # dM/dtau = 0: second order in tau
        return HStopResult(
            model="complete", h_stop=end.parameter / state.phi_o, error_estimate=estimate / state.phi_o,
            method="fold" if fold else "continuation", description=method, M_stop=end.parameter,
            compacted_thickness=end.parameter / material.pair.phi_c, parameters=common,
            seconds=time.perf_counter() - started)
    raise ConvergenceError("continuation in h reached h = 0 without a fold or a limit", parameters=common)


# -- the simplified equation (6.4) -----------------------------------------------------------------------------

def simplified_model_hstop(A: float, beta: float, *, method: str = "auto", order: int = 4,
                           callback=None) -> HStopResult:
    """h_stop of the simplified equation (6.4), A d^2 > 0, beta d >= 0: the closed form (Bessel
    relation, exact: the branch leaves it towards thicker layers) or, with method 'continuation',
    the branch followed to the stop in h and extrapolated (h - h_stop ~ tau^2), reported beside it
    (the smaller estimate is h_stop; a disagreement beyond both raises ConvergenceError)."""
    from ..fem.simplified import SimplifiedEquations, SimplifiedParameters
    from .simplified import mesh_for

    started = time.perf_counter()
    if method not in METHODS:
        raise InvalidInputError(f"h_stop method must be one of {', '.join(METHODS)}, got {method!r}")
    A = check_range("A_d2", A, 0.0, np.inf, unit="1/d^2")
    beta = check_range("beta", beta, -np.inf, np.inf, unit="1/d")
    if beta < 0:
        raise InvalidInputError(f"h_stop exists only for a dissipative or adiabatic base beta d >= 0, got {beta:g}")
    closed = simplified_hstop(A, beta)
    closed_estimate = 16.0 * np.finfo(float).eps * closed
    common = {"A_d2": A, "beta": beta}
    if method != "continuation" or closed == 0.0:
        description = ("adiabatic base: the Bessel root k = 0, so h_stop = 0 exactly ((7.4): h_stop -> beta/A)"
                       if closed == 0.0 else "closed form of the linear limit: the Bessel root of J1(k)/J0(k) = "
                       "beta/(2 A^(1/2)) to machine precision; estimate: rounding")
        return HStopResult(model="simplified", h_stop=closed, error_estimate=closed_estimate, method="closed_form",
                           description=description, closed_form=closed, closed_form_estimate=closed_estimate,
                           parameters=common, seconds=time.perf_counter() - started, warnings=hstop_warnings(closed))
    parameters = SimplifiedParameters(A, closed, beta)
    space = LayerSpace(mesh_for(parameters), order)
    equations = SimplifiedEquations(space, parameters)
    ell = space.integrals
    family = lambda h: equations.with_parameters(h=h)
    floor = 1e-3 * closed
    # next to the stop v = eps J0(k Y*) (module physics.hstop), h - h_stop ~ eps^2: start at v(0) = 0.05
    shape = space.interpolate_function(lambda Y: SIMPLIFIED_START * j0(np.sqrt(A) * closed * np.asarray(Y)))
    start = branch_point(family, "h", ell, float(ell @ shape), shape, closed, parameter_floor=floor, tangent=False)
    h0, extrapolation_change, points = march_to_stop(family, "h", ell, start, power=2, parameter_floor=floor,
                                                     callback=callback)
    # the amplitude int v dY* of a flowing layer stays below that of the bulk, 2/3, or of a thin layer, 2^(-1/2)
    up = march_up(family, "h", ell, start, 0.65, TOP_FACTOR * closed, floor, callback, steps_per_decade=4)
    if _lowest_fold(family, "h", ell, points[:0:-1] + up, floor) is not None:
        raise ConvergenceError("the branch of (6.4) folds: its closed form would not be h_stop", parameters=common)
    richer_space = LayerSpace(space.mesh, order + 1)
    richer = SimplifiedEquations(richer_space, parameters)
    change = discretisation_change(family, lambda h: richer.with_parameters(h=h), "h", richer_space.integrals,
                                   points[-1], richer_space.raised_order(space, points[-1].x), floor)
    estimate = extrapolation_change + change
    if not abs(h0 - closed) <= estimate + closed_estimate:
        raise ConvergenceError(f"h_stop of (6.4): the continuation {h0:.10g} d (estimate {estimate:.2g}) and the closed "
                               f"form {closed:.10g} d disagree beyond both estimates",
                               parameters={**common, "continuation": h0, "closed_form": closed})
    use_closed = not estimate < closed_estimate
    return HStopResult(
        model="simplified", h_stop=closed if use_closed else h0, method="closed_form" if use_closed else "continuation",
        error_estimate=closed_estimate if use_closed else estimate,
        description=(f"{'the closed form' if use_closed else 'the continuation'} (the smaller estimate), the other "
                     f"beside it: amplitude continuation in int v dY*, extrapolated to zero amplitude, the branch "
                     f"followed up to {TOP_FACTOR:g} h_stop without a fold (degree {order}, {space.n_elements} elements)"),
        closed_form=closed, closed_form_estimate=closed_estimate, continuation=h0, continuation_estimate=estimate,
        eigenproblem=linear_limit_length(A, beta / 2.0), parameters=common,
        branch=[{"h": p.p, "mean_v": p.tau} for p in sorted(points + up[1:], key=lambda p: p.tau)],
        seconds=time.perf_counter() - started, warnings=hstop_warnings(closed if use_closed else h0))
