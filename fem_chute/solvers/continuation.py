"""Natural-parameter continuation with a secant predictor and step-size control.

The problem is described by ``family(p)``, which returns the discrete
equations (residual, linearize, admissible, scale) at parameter value p. From
a solution x0 at p0, the driver steps towards p_target: predict by the secant
through the last two solutions, correct by Newton, grow the step after an easy
correction and halve it after a failure. The caller's arrays are never
modified; ``callback(p, x, newton_result)`` is called after every accepted step.

With an ``amplitude`` functional ell (the branch's amplitude, e.g. the base temperature), a
correction that moves ell . x more than ``JUMP`` times as far as the secant predictor moved it
has converged to another branch rather than corrected the prediction: the step is refused and
halved. Near a fold, where a second branch comes close, Newton from an overshooting or
inadmissible prediction otherwise lands on it (observed: an energising layer's continuation in
beta d stepped from T_base 5.86 (predicted 8.9) to the hot state at 44.9 in one 10-iteration
correction, past the cold state at 31.9; the unknowns' scaled norms did not tell, the hot and
cold states differing mostly near the base).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConvergenceError
from .newton import NewtonResult, newton

#: a correction that moves the amplitude more than this many times the predictor's step is a jump
JUMP = 2.0


@dataclass
class ContinuationPath:
    parameters: list[float] = field(default_factory=list)
    solutions: list[np.ndarray] = field(default_factory=list)
    newton_iterations: list[int] = field(default_factory=list)

    @property
    def x(self) -> np.ndarray:
        return self.solutions[-1]

    @property
    def parameter(self) -> float:
        return self.parameters[-1]


def natural_continuation(family, x0, p0: float, p_target: float, *, initial_step: float | None = None,
                         min_step: float | None = None, max_steps: int = 200, growth: float = 1.6,
                         callback=None, terminal=None, newton_options: dict | None = None,
                         amplitude=None) -> ContinuationPath:
    """Follow the solution branch from (p0, x0) to p_target; raise ConvergenceError if it cannot.

    ``amplitude``: a vector ell whose product with the unknowns measures the branch; corrections
    that move it more than JUMP predictor steps are refused (module docstring).

    ``terminal(x)`` returning True for the last accepted solution, once failed
    steps have shrunk below 1e-3 of the span, stops there (the branch is known
    to end nearby). The ConvergenceError
    of a stall carries the last solution and ``parameters['parameter']``.
    """
    span = p_target - p0
    if span == 0:
        path = ContinuationPath([p0], [np.array(x0, copy=True)], [0])
        return path
    direction = np.sign(span)
    step = abs(span) / 8 if initial_step is None else min(abs(initial_step), abs(span))
    min_step = abs(span) * 1e-7 if min_step is None else abs(min_step)
    # a correction that needs many iterations or heavy damping means: take a shorter step
    options = {"max_iterations": 12, "lambda_min": 1e-3, **(newton_options or {})}
    path = ContinuationPath([p0], [np.array(x0, copy=True)], [0])
    for _ in range(max_steps):
        p_prev = path.parameter
        # the last step lands on p_target exactly: p_prev + (p_target - p_prev) can round past it,
        # and a march past the target would go on away from it
        p_next = p_target if abs(p_target - p_prev) <= step else p_prev + direction * step
        equations = family(p_next)
        guess, predicted = path.x, None
        if len(path.solutions) > 1:
            secant = (path.solutions[-1] - path.solutions[-2]) / (path.parameters[-1] - path.parameters[-2])
            predicted = path.x + secant * (p_next - p_prev)
            if equations.admissible(predicted):
                guess = predicted
        try:
            result: NewtonResult = newton(equations, guess, **options)
            if (amplitude is not None and predicted is not None and abs(amplitude @ (result.x - predicted))
                    > JUMP * abs(amplitude @ (predicted - path.x))):
                raise ConvergenceError("the correction left the branch")
        except ConvergenceError:
            step *= 0.5
            near_end = terminal is not None and step < 1e-3 * abs(span) and terminal(path.x)
            if step < min_step or near_end:
                raise ConvergenceError(
                    f"continuation stalled at parameter {p_prev:.10g} (step below {min_step:.3g}) "
                    f"on the way from {p0:.10g} to {p_target:.10g}",
                    parameters={"parameter": p_prev, "target": p_target}, last_iterate=path.x.copy()) from None
            continue
        path.parameters.append(p_next)
        path.solutions.append(result.x)
        path.newton_iterations.append(result.iterations)
        if callback is not None:
            callback(p_next, result.x, result)
        if p_next == p_target:
            return path
        if result.iterations <= 4:
            step *= growth
    raise ConvergenceError(f"continuation did not reach {p_target:.10g} in {max_steps} steps",
                           parameters={"parameter": path.parameter, "target": p_target},
                           last_iterate=path.x.copy())

