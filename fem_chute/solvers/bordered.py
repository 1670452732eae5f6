"""Branches parameterised by an amplitude: the parameter becomes an unknown.

Natural continuation in a parameter p (h or beta) fails where the branch folds
(dp/ds = 0) or bifurcates from the static state (T -> 0): the Jacobian in x
becomes singular there. Fixing instead a linear functional of the solution,
an amplitude tau = ell . x (the base temperature, or the depth-averaged
temperature), and solving for (x, p) gives the bordered system

    [ J     R_p ] [dx]     [ R(x, p)       ]
    [ ell^T  0  ] [dp] = - [ ell . x - tau ]

which stays regular through folds in p and down to tau -> 0. Along the branch,
dp/dtau follows from the same matrix with right-hand side (0, 1): a fold is a
zero of dp/dtau, located here by a bracketed root (``locate_fold``). With a banded J
(the compiled path) the bordered matrix is kept in parts and solved by block
elimination on J's banded factorisation (``solvers.banded``), else assembled sparse.

``family(p)`` returns the discrete equations at parameter p; they must provide
residual, linearize, admissible, scale and parameter_derivative(x, name).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..errors import ConvergenceError, InvalidInputError
from .banded import bordered, solve
from .newton import newton


@dataclass
class AmplitudeProblem:
    """Unknowns z = [x, p]; equations R(x, p) = 0 and ell . x = tau."""

    family: object
    name: str
    ell: np.ndarray
    tau: float

    def split(self, z):
        return z[:-1], float(z[-1])

    def admissible(self, z) -> bool:
        x, p = self.split(z)
        try:
            return bool(np.isfinite(p)) and self.family(p).admissible(x)
        except InvalidInputError:      # the parameter itself left its range (e.g. h < 0)
            return False

    def scale(self, z) -> np.ndarray:
        x, p = self.split(z)
        eq = self.family(p)
        sx = eq.scale(x) if hasattr(eq, "scale") else np.abs(x)
        return np.append(sx, max(abs(p), 1e-3))

    def residual(self, z) -> np.ndarray:
        x, p = self.split(z)
        return np.append(self.family(p).residual(x), self.ell @ x - self.tau)

    def linearize(self, z):
        x, p = self.split(z)
        eq = self.family(p)
        r, J = eq.linearize(x)
        r_p = eq.parameter_derivative(x, self.name)
        return np.append(r, self.ell @ x - self.tau), bordered(J, r_p, self.ell)

    def tangent(self, z) -> tuple[np.ndarray, float]:
        """(dx/dtau, dp/dtau) at a solution z."""
        _, B = self.linearize(z)
        rhs = np.zeros(B.shape[0])
        rhs[-1] = 1.0
        d = solve(B, rhs)
        return d[:-1], float(d[-1])


@dataclass
class BranchPoint:
    """A solution on the branch at amplitude tau, with its tangent (dx/dtau, dp/dtau)."""

    tau: float
    x: np.ndarray
    p: float
    dx_dtau: np.ndarray
    dp_dtau: float


def branch_point(family, name: str, ell, tau: float, x_guess, p_guess: float, **newton_options) -> BranchPoint:
    """Solve the bordered system at amplitude tau and attach the tangent there."""
    problem = AmplitudeProblem(family, name, np.asarray(ell, dtype=float), float(tau))
    result = newton(problem, np.append(x_guess, p_guess), **newton_options)
    x, p = problem.split(result.x)
    dx, dp = problem.tangent(result.x)
    return BranchPoint(float(tau), x, p, dx, dp)


def power_law_predictor(family, point: BranchPoint, tau: float) -> np.ndarray:
    """Predict x at amplitude tau from the tangent at ``point``, in log-log form.

    Near the stop T scales like tau and chi like 1/tau, while chi - chi(0) near the
    free surface also scales: a linear predictor is poor for large relative steps
    (it predicts chi(tau/2) = 1.5 chi instead of 2 chi). With d = scale(x), each
    unknown's distance from its admissibility bound, d is extrapolated as
    d (tau/tau_0)^e with the local exponent e = d ln d / d ln tau from the tangent
    (clipped to [-3, 3]); for components whose d is a proxy (bubbles) this is the
    linear predictor to first order.
    """
    x, dx = point.x, point.dx_dtau
    if not (point.tau > 0 and tau > 0):
        return x + dx * (tau - point.tau)
    d = family(point.p).scale(x)
    exponent = np.clip(np.divide(point.tau * dx, d, out=np.zeros_like(x), where=d > 0), -3.0, 3.0)
    return x + d * ((tau / point.tau) ** exponent - 1.0)


def follow_amplitude(family, name: str, ell, start: BranchPoint, tau_end: float, *, steps: int = 40,
                     stop=None, **newton_options) -> list[BranchPoint]:
    """March the amplitude from start.tau to tau_end (geometric steps if both are positive).

    ``power_law_predictor`` predicts each step; a correction that needs many
    iterations or heavy damping counts as failed and halves the step (up to 20
    times, then ConvergenceError). ``stop(point)`` returning True ends the
    march early (e.g. once p has passed a target).
    """
    newton_options = {"max_iterations": 12, "lambda_min": 1e-3, **newton_options}
    geometric = start.tau > 0 and tau_end > 0
    ratio = (tau_end / start.tau) ** (1.0 / steps) if geometric else None
    points = [start]
    while points[-1].tau != tau_end:
        current = points[-1]
        step = current.tau * (ratio - 1.0) if geometric else (tau_end - start.tau) / steps
        for _ in range(20):
            tau = current.tau + step
            if (tau - tau_end) * (start.tau - tau_end) <= 0:
                tau = tau_end
            guess_x = power_law_predictor(family, current, tau)
            guess_p = current.p + current.dp_dtau * (tau - current.tau)
            try:
                predicted_ok = family(guess_p).admissible(guess_x)
            except InvalidInputError:     # the predicted parameter left its range
                predicted_ok = False
            if not predicted_ok:
                guess_x, guess_p = current.x, current.p
            try:
                point = branch_point(family, name, ell, tau, guess_x, guess_p, **newton_options)
                break
            except ConvergenceError:
                step *= 0.5
        else:
            raise ConvergenceError(f"amplitude continuation stalled at tau = {current.tau:.6g} "
                                   f"({name} = {current.p:.10g})",
                                   parameters={"tau": current.tau, "parameter": current.p},
                                   last_iterate=current.x.copy())
        points.append(point)
        if stop is not None and stop(point):
            break
    return points


def locate_fold(family, name: str, ell, a: BranchPoint, b: BranchPoint, *, rtol: float = 1e-12,
                **newton_options) -> BranchPoint:
    """The fold between branch points whose dp/dtau differ in sign: the root of dp/dtau(tau)."""
    found = {}

    def dp_dtau(tau):
        near = a if abs(tau - a.tau) <= abs(tau - b.tau) else b
        point = branch_point(family, name, ell, tau, near.x + near.dx_dtau * (tau - near.tau),
                             near.p + near.dp_dtau * (tau - near.tau), **newton_options)
        found[tau] = point
        return point.dp_dtau

    tau = brentq(dp_dtau, a.tau, b.tau, rtol=rtol, xtol=1e-300)
    return found[tau] if tau in found else found[min(found, key=lambda t: abs(t - tau))]


def _at_parameter(family, name: str, ell, a: BranchPoint, b: BranchPoint, p_target: float, options) -> np.ndarray:
    """The solution at p_target between branch points a and b on one side of a fold (p monotone in
    tau between them): the amplitude at which p = p_target, by a bracketed root in tau."""
    found = {a.tau: a, b.tau: b}

    def offset(tau):
        near = found[min(found, key=lambda t: abs(t - tau))]
        point = branch_point(family, name, ell, tau, near.x + near.dx_dtau * (tau - near.tau),
                             near.p + near.dp_dtau * (tau - near.tau), **options)
        found[tau] = point
        return point.p - p_target

    tau = brentq(offset, a.tau, b.tau, rtol=1e-12, xtol=1e-300)
    point = found[tau] if tau in found else found[min(found, key=lambda t: abs(t - tau))]
    return newton(family(p_target), point.x, **options).x


class FoldReached(Exception):
    """Internal signal: the branch folds before the target parameter (point = the fold)."""

    def __init__(self, point: BranchPoint, other: BranchPoint):
        super().__init__(f"fold at parameter {point.p:.12g}")
        self.point, self.other = point, other


class ZeroAmplitudeReached(Exception):
    """Internal signal: the amplitude fell by the whole span towards zero before the target
    parameter, with the parameter converging (the branch ends where the amplitude vanishes;
    ``p_zero`` is p extrapolated linearly to tau = 0 from the last point)."""

    def __init__(self, point: BranchPoint, p_zero: float):
        super().__init__(f"amplitude -> 0 at parameter {p_zero:.12g}")
        self.point, self.p_zero = point, p_zero


def reach(family, name: str, ell, x_start, p_start: float, p_target: float, *, span: float = 1e4,
          terminal=None, newton_options: dict | None = None) -> np.ndarray:
    """A solution at p_target on the branch through (x_start, p_start).

    Natural continuation first; where it stalls, the amplitude tau = ell . x
    takes over, marching in the direction that moves p towards p_target (up to
    a factor ``span`` in tau), until p passes the target - then Newton at
    p_target from the nearest branch point - or dp/dtau changes sign first:
    then the fold is located and :class:`FoldReached` raised. If the amplitude
    falls by the whole factor ``span`` with p still short of the target, the
    branch ends at zero amplitude: :class:`ZeroAmplitudeReached`. Other stalls
    raise ConvergenceError (the caller diagnoses them, e.g. a stress-ratio
    terminal point). ``terminal(x)`` returning True at the state where natural
    continuation stalled skips the amplitude march (the branch ends there).
    """
    from .continuation import natural_continuation

    options = dict(newton_options or {})
    ell = np.asarray(ell, dtype=float)
    try:
        return natural_continuation(family, x_start, p_start, p_target, terminal=terminal,
                                    newton_options=options, amplitude=ell).x
    except ConvergenceError as stall:
        x_end = stall.last_iterate
        p_end = stall.parameters["parameter"]
        if terminal is not None and terminal(x_end):
            raise
    start = branch_point(family, name, ell, float(ell @ x_end), x_end, p_end, **options)
    towards = np.sign(p_target - start.p)
    grow = np.sign(start.dp_dtau) * towards > 0
    tau_end = start.tau * (span if grow else 1.0 / span)

    def passed_or_folded(point):
        return (point.p - p_target) * towards >= 0 or np.sign(point.dp_dtau) != np.sign(start.dp_dtau)

    points = follow_amplitude(family, name, ell, start, tau_end, stop=passed_or_folded, **options)
    last, previous = points[-1], points[-2]
    if np.sign(last.dp_dtau) != np.sign(start.dp_dtau):
        fold = locate_fold(family, name, ell, previous, last, **options)
        if (fold.p - p_target) * towards < 0:
            raise FoldReached(fold, last)
        # the last step went round a fold beyond the target: the target lies between the previous
        # point and the fold on this side of it (and again past the fold, on the other branch)
        return _at_parameter(family, name, ell, previous, fold, p_target, options)
    if (last.p - p_target) * towards >= 0:
        weight = (p_target - previous.p) / (last.p - previous.p)
        guess = previous.x + weight * (last.x - previous.x)
        return newton(family(p_target), guess if family(p_target).admissible(guess) else last.x, **options).x
    if not grow and last.tau <= tau_end * (1.0 + 1e-9) and last.tau > 0:
        p_zero = last.p - last.dp_dtau * last.tau
        if (p_target - p_zero) * towards > 0:
            raise ZeroAmplitudeReached(last, float(p_zero))
    raise ConvergenceError(f"the branch neither reached {name} = {p_target:g} nor folded within a factor "
                           f"{span:g} of the amplitude", parameters={name: last.p, "tau": last.tau})
