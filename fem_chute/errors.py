"""Exceptions raised by fem_chute.

Every failure falls in one of three families, so a caller (or a sweep) can tell
them apart without parsing messages:

``InvalidInputError`` (a ``ValueError``)
    A parameter is outside its valid range, non-finite or of the wrong type.
    The message names the parameter, the offending value and the valid range.

``NoSteadyFlow``
    The input is valid, but the model has no steady flowing state there. This
    is a *result*, not a numerical failure. ``reason`` is a short code and
    ``details`` a dict of the numbers that justify it. Sub-classes:

    * ``BelowHStop`` -- the layer is thinner than h_stop; only the static
      state T = 0 exists.
    * ``NoBoundaryLayer`` -- R_c <= 0 (equivalently H(phi_o) <= 0, section 4):
      no bottom boundary layer decays into the bulk.
    * ``BeyondFold`` -- an energising base (beta < 0) beyond the fold of the
      branch of steady states.
    * ``StressRatioUnattainable`` -- the stress ratio (3.6) has no admissible
      root G for the required state.
    * ``NoBulkState`` -- no bulk density phi_o balances production and
      dissipation (3.11) at the requested inclination.

``ConvergenceError`` (a ``RuntimeError``)
    A numerical method did not converge. Carries the residual history, the
    parameter values and the last iterate; ``SolveTimeout`` when the wall-time
    bound was hit. An unconverged iterate is never returned as an answer.
"""

from __future__ import annotations

from typing import Any


class FemChuteError(Exception):
    """Base class of every exception raised on purpose by fem_chute."""


class InvalidInputError(FemChuteError, ValueError):
    """A parameter value, type or file entry is invalid."""


def check_range(name: str, value: Any, low: float, high: float, *,
                low_open: bool = True, high_open: bool = True,
                unit: str = "") -> float:
    """Return ``value`` as a float if it lies in the interval, else raise.

    The interval is ``(low, high)`` with each end open or closed as asked;
    ``-inf``/``inf`` bounds allow any finite value on that side.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
        raise InvalidInputError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    x = float(value)
    lo_bracket, hi_bracket = ("(" if low_open else "["), (")" if high_open else "]")
    interval = f"{lo_bracket}{low:g}, {high:g}{hi_bracket}"
    suffix = f" {unit}" if unit else ""
    if x != x or x in (float("inf"), float("-inf")):
        raise InvalidInputError(f"{name} must be finite, got {x!r}; valid range {interval}{suffix}")
    too_low = x <= low if low_open else x < low
    too_high = x >= high if high_open else x > high
    if too_low or too_high:
        raise InvalidInputError(f"{name} = {x!r} is outside the valid range {interval}{suffix}")
    return x


class NoSteadyFlow(FemChuteError):
    """No steady flowing state exists for these (valid) parameters."""

    reason = "no_steady_flow"

    def __init__(self, message: str, **details: Any) -> None:
        super().__init__(message)
        self.details = details


class BelowHStop(NoSteadyFlow):
    """The layer is thinner than h_stop: the flow has stopped (T = 0)."""

    reason = "below_h_stop"


class NoBoundaryLayer(NoSteadyFlow):
    """R_c <= 0: no bottom boundary layer matches the bulk (section 4)."""

    reason = "no_boundary_layer"


class BeyondFold(NoSteadyFlow):
    """Energising base beyond the fold of the branch of steady states."""

    reason = "beyond_fold"


class StressRatioUnattainable(NoSteadyFlow):
    """The stress ratio tan(theta) cannot be met by a real root G of (3.6)."""

    reason = "stress_ratio_unattainable"


class NoBulkState(NoSteadyFlow):
    """No bulk density satisfies (3.11) at the requested inclination."""

    reason = "no_bulk_state"


class ConvergenceError(FemChuteError, RuntimeError):
    """A numerical method failed to converge; nothing is returned as an answer."""

    def __init__(self, message: str, *, residual_history: list[float] | None = None,
                 parameters: dict[str, Any] | None = None, last_iterate: Any = None) -> None:
        self.residual_history = list(residual_history or [])
        self.parameters = dict(parameters or {})
        self.last_iterate = last_iterate
        history = ", ".join(f"{r:.3e}" for r in self.residual_history[-12:])
        params = ", ".join(f"{k}={v!r}" for k, v in self.parameters.items())
        full = message
        if params:
            full += f"\n  parameters: {params}"
        if history:
            full += f"\n  residual history (last {min(12, len(self.residual_history))}): [{history}]"
        super().__init__(full)


class SolveTimeout(ConvergenceError):
    """The solve exceeded its wall-time bound."""
