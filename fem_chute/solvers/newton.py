"""Damped Newton's method with an exact Jacobian, affine-covariant step control.

The problem object supplies ``residual(x)``, ``linearize(x) -> (r, J)``,
``admissible(x) -> bool`` and optionally ``scale(x)`` (the magnitude of each
unknown; |x| by default). Each step solves J dx = -r with an LU factorisation in
the scaled unknowns x / s (s = scale(x), floored) - banded (LAPACK, ``solvers.banded``) for the
compiled path's banded Jacobians, else dense for small systems and sparse above
``DENSE_LU_MAX`` unknowns - then damps:
a trial x + lam dx is accepted when it is admissible (e.g. T > 0) and the
simplified Newton correction from the same factorisation shrinks,
||J^-1 r(x + lam dx)|| <= (1 - lam/4) ||dx|| (the natural monotonicity test of
Deuflhard's NLEQ), or, once the scaled step is below 1e-6 and the test only
compares rounding errors, when the full step lowers the residual norm. Convergence is declared when the scaled full step is below
``xtol``, or when the simplified correction after an undamped step is (it is then the next
Newton step to within a relative O(step), and is applied instead of linearising and
factorising once more, or not at all when it is rounding noise); the step is applied, so with quadratic convergence the error left
is about xtol^2.

Failure (iteration cap, damping below ``lambda_min``, singular or non-finite
linear solves) raises :class:`ConvergenceError` with the residual and step
histories, the parameters and the last iterate.

Wall time: :func:`time_limit` bounds every Newton iteration started inside a
``with`` block (nested blocks keep the earliest deadline; :func:`check_budget` stops before
work predicted to end past it), so callers bound code
that calls Newton indirectly (continuation, h_stop, fallbacks) without threading
a deadline through it. Past the bound Newton raises a private signal that is not
an ``Exception``: no handler of numerical failures inside the block (a
continuation halving its step, a route trying the next) can take it for one. The
block that set the bound turns it into :class:`SolveTimeout` as it ends.
"""

from __future__ import annotations

import contextlib
import contextvars
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import lapack
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import ConvergenceError, SolveTimeout
from . import banded


#: below this scaled step the monotonicity test compares rounding errors
ROUNDING_REGIME = 1e-6
#: a scaled correction below this is rounding noise (a few hundred units of rounding in the
#: unknowns): applying it would not make the solution more accurate
ROUNDING_LEVEL = 1e-13

_DEADLINE: contextvars.ContextVar[float | None] = contextvars.ContextVar("fem_chute_newton_deadline", default=None)


class _OutOfTime(BaseException):
    """Newton passed the deadline of the enclosing :func:`time_limit` block; carries the
    :class:`SolveTimeout` that the block raises."""

    def __init__(self, timeout: SolveTimeout):
        super().__init__(str(timeout))
        self.timeout = timeout


@contextlib.contextmanager
def time_limit(seconds: float | None):
    """Bound the wall time of every Newton iteration started inside the block.

    ``seconds=None`` leaves any enclosing bound in place. Past the bound, the block
    raises :class:`SolveTimeout` (the enclosing block does, where the bound is
    its deadline). Yields the absolute deadline (a ``time.perf_counter()`` value) or None.
    """
    if seconds is None:
        yield _DEADLINE.get()
        return
    from ..errors import check_range

    seconds = check_range("max_seconds", seconds, 0.0, float("inf"), unit="s")
    outer = _DEADLINE.get()
    own = time.perf_counter() + seconds
    deadline = own if outer is None else min(own, outer)
    token = _DEADLINE.set(deadline)
    try:
        yield deadline
    except _OutOfTime as signal:
        if outer is not None and outer <= own:
            raise
        raise signal.timeout from None
    finally:
        _DEADLINE.reset(token)


def check_budget(seconds: float, what: str) -> None:
    """Before work predicted to take ``seconds``: if it would end past the deadline of the enclosing
    :func:`time_limit` block, stop now (the block raises SolveTimeout) instead of overrunning it -
    one Newton step on a very fine mesh cannot be interrupted once it has begun."""
    deadline = _DEADLINE.get()
    now = time.perf_counter()
    if deadline is not None and now + seconds > deadline:
        raise _OutOfTime(SolveTimeout(f"{what} would take about {seconds:.2g} s, {max(deadline - now, 0.0):.2g} s "
                                      "are left", parameters={"predicted_seconds": seconds}))


@dataclass
class NewtonResult:
    x: np.ndarray
    iterations: int
    residual_norms: list[float] = field(default_factory=list)
    step_norms: list[float] = field(default_factory=list)
    damping: list[float] = field(default_factory=list)


#: up to this many unknowns the Newton system is factorised densely: below about 80 a dense LU
#: (LAPACK getrf on the scaled matrix) is faster than SuperLU's ordering and factorisation,
#: above it the band structure of the 1D operator makes the sparse factorisation cheaper
DENSE_LU_MAX = 80


def _solve(J, r, scale):
    """Factorise the scaled Jacobian J diag(scale); returns correction(residual) -> y with
    J (scale * y) = -residual (y in scaled units). Banded LU for banded (and bordered banded)
    Jacobians; otherwise dense LU up to DENSE_LU_MAX unknowns, sparse LU (SuperLU) above."""
    if banded.handles(J):
        band_solve = banded.solver(J, scale)
        solve = lambda residual: band_solve(-residual)
    elif J.shape[0] <= DENSE_LU_MAX:
        A = J.toarray() if sp.issparse(J) else np.array(J, dtype=float)
        A *= scale[None, :]
        lu, piv, info = lapack.dgetrf(A, overwrite_a=True)
        if info != 0 or not np.all(np.isfinite(lu)):
            raise np.linalg.LinAlgError("Factor is exactly singular" if info > 0 else f"dgetrf failed (info {info})")

        def solve(residual):
            return lapack.dgetrs(lu, piv, -residual)[0]
    else:
        J = sp.csc_matrix(J)
        # column j of J diag(scale) is scale[j] times column j: scale the CSC data in place of a product
        Js = sp.csc_matrix((J.data * np.repeat(scale, np.diff(J.indptr)), J.indices, J.indptr), shape=J.shape)
        try:
            factor = spla.splu(Js)
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise np.linalg.LinAlgError(str(exc)) from exc
        solve = lambda residual: factor.solve(-residual)

    def correction(residual):
        y = solve(residual)
        if not np.all(np.isfinite(y)):
            raise np.linalg.LinAlgError("non-finite Newton correction (singular Jacobian)")
        return y  # in scaled units

    return correction


def newton(problem, x0, *, xtol: float = 1e-10, max_iterations: int = 40, lambda_min: float = 1e-6,
           floor: np.ndarray | float = 1e-300, parameters: dict | None = None) -> NewtonResult:
    """Solve problem.residual(x) = 0 from x0 (which is not modified).

    ``floor`` bounds the scaling s = max(|x|, floor) from below (an array sets
    one floor per unknown). The deadline is that of the enclosing :func:`time_limit`.
    """
    x = np.array(x0, dtype=float, copy=True)
    result = NewtonResult(x=x, iterations=0)
    params = dict(parameters or {})
    deadline = _DEADLINE.get()

    def fail(message):
        raise ConvergenceError(message, residual_history=result.residual_norms, parameters=params,
                               last_iterate=x.copy())

    def check_time(message):
        if deadline is not None and time.perf_counter() > deadline:
            raise _OutOfTime(SolveTimeout(message, residual_history=result.residual_norms, parameters=params,
                                          last_iterate=x.copy()))

    if not problem.admissible(x):
        fail("the initial guess is not admissible (non-positive temperature, density out of range or "
             "unattainable stress ratio)")
    for k in range(1, max_iterations + 1):
        check_time(f"Newton exceeded its wall-time bound after {k - 1} iterations")
        r, J = problem.linearize(x)
        result.residual_norms.append(float(np.linalg.norm(r)))
        scale = np.maximum(problem.scale(x) if hasattr(problem, "scale") else np.abs(x), floor)
        try:
            correction = _solve(J, r, scale)
            y = correction(r)
        except np.linalg.LinAlgError as exc:
            fail(f"singular Jacobian at Newton iteration {k}: {exc}")
        step = float(np.max(np.abs(y)))
        result.step_norms.append(step)
        lam = 1.0
        y_bar = None
        while True:
            trial = x + lam * scale * y
            if problem.admissible(trial):
                if step <= xtol:
                    break
                trial_residual = problem.residual(trial)
                try:
                    y_bar = correction(trial_residual)
                except np.linalg.LinAlgError:
                    y_bar = None
                if y_bar is not None and float(np.max(np.abs(y_bar))) <= (1.0 - lam / 4.0) * step:
                    break
                # in the quadratic regime the simplified correction is rounding noise: a full
                # step that lowers the residual is accepted
                if lam == 1.0 and step < ROUNDING_REGIME and np.linalg.norm(trial_residual) < result.residual_norms[-1]:
                    break
            lam *= 0.5
            check_time(f"Newton exceeded its wall-time bound at iteration {k}")
            if lam < lambda_min:
                fail(f"Newton damping fell below {lambda_min:g} at iteration {k} (step norm {step:.3e}): "
                     "no admissible decrease along the Newton direction")
        x = trial
        result.damping.append(lam)
        if step <= xtol:
            result.x, result.iterations = x, k
            result.residual_norms.append(float(np.linalg.norm(problem.residual(x))))
            return result
        bar = np.inf if y_bar is None or lam != 1.0 else float(np.max(np.abs(y_bar)))
        if bar <= ROUNDING_LEVEL:
            # the correction is rounding noise: x is as accurate as x + correction, and its
            # residual is known
            result.step_norms.append(bar)
            result.x, result.iterations = x, k
            result.residual_norms.append(float(np.linalg.norm(trial_residual)))
            return result
        if bar <= xtol:
            # the simplified correction after a full step is the next Newton step up to a relative
            # O(step): once below xtol it finishes without another linearisation and factorisation
            final = x + scale * y_bar
            if problem.admissible(final):
                result.step_norms.append(bar)
                result.x, result.iterations = final, k
                result.residual_norms.append(float(np.linalg.norm(problem.residual(final))))
                return result
    fail(f"Newton did not converge in {max_iterations} iterations (last scaled step {result.step_norms[-1]:.3e})")
