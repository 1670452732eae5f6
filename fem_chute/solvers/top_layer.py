"""High-accuracy solution of the top boundary-layer equation (5.5).

In s = alpha Y_dagger (Y_dagger = depth below the free surface / delta) and the
regular variable w = s^(1/2) psi, psi = (chi/chi_o)^(-1/2), eq. (5.5) is

    (s w')' + s w - w^3 = 0,   i.e.   w'' + w'/s + w - w^3/s = 0,          (5.5 in w)

with the regular (zero-flux) solution at the top, w(0) = C, w'(0) = C^3 (the
equation itself at s = 0), and psi -> 1, w ~ s^(1/2), as s -> infinity.

Far field. The algebraic part of the solution is the divergent series
psi ~ sum a_k s^(-2k), a_0 = 1, a_1 = 1/8, a_2 = 15/128, ...
(``physics.asymptotics.top_layer_far_field``), truncated at its smallest term.
Linearising about it gives w'' + w'/s - 2 w = 0, whose decaying mode is
K_0(sqrt(2) s). At s = L the solution is therefore required to be
w_far + B K_0(sqrt(2) s) for some B, i.e. the Robin condition

    w'(L) - w_far'(L) = -sqrt(2) K_1(sqrt(2) L)/K_0(sqrt(2) L) (w(L) - w_far(L)),

whose error (the truncated series, the neglected B^2 e^(-2 sqrt2 L)) reaches
w(0) only through the inward-decaying I_0 mode, i.e. damped by ~e^(-sqrt2 L).

Discretisation: Chebyshev collocation on [0, L] (N + 1 Gauss-Lobatto points),
the equation (s w')' + s w - w^3 = 0 collocated at every point but s = L (at
s = 0 it is the regularity condition w'(0) = w(0)^3, so nothing else is
imposed there), the Robin condition at s = L, and Newton's method on the dense
system with the exact Jacobian. w is analytic on [0, L], so the error in C
decays geometrically in N; ``convergence_study`` measures it in N and L:

    C = 0.742149472920 (12 digits; N = 32 ... 128 and L = 10 ... 18 agree to 4e-14).

The text of section 5 gives C = 0.744 and the fit (5.10) starts with 0.742498;
the latter is what the shooting described there produces when it starts at
s = 1e-4 from Psi = C s^(-1/2) without the C^3 s^(1/2) term of (5.6)
(see ``validation/top_layer.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.special import k0e, k1e

from ..errors import ConvergenceError, InvalidInputError
from ..physics.asymptotics import top_layer_far_field, top_layer_far_field_terms

#: default truncation of the collocation problem: domain length and polynomial degree
DEFAULT_LENGTH = 14.0
DEFAULT_DEGREE = 64


def chebyshev(N: int):
    """Gauss-Lobatto points x_j = cos(pi j/N) and the differentiation matrix (Trefethen)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(N + 1)
    dX = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


@dataclass(frozen=True)
class TopLayerSolution:
    """The regular solution w(s) of (5.5) on [0, L] (Chebyshev values) plus its far field.

    ``C`` = w(0); ``newton_steps`` the sizes of the Newton corrections (max norm).
    Beyond L the optimally truncated far-field series is used: its smallest
    term, the error there, is 1.6e-11 relative at the default L = 14 (the
    decaying mode K_0(sqrt2 s) is of the same size and is not added).
    """

    length: float
    degree: int
    s_nodes: np.ndarray
    w_nodes: np.ndarray
    C: float
    newton_steps: tuple

    def w(self, s):
        """w(s) = s^(1/2) psi(s) for s >= 0 (barycentric interpolation, far field beyond L)."""
        s = np.asarray(s, dtype=float)
        if np.any(s < 0) or not np.all(np.isfinite(s)):
            raise InvalidInputError("w(s) is defined for finite s >= 0")
        out = np.empty(s.shape)
        inside = s <= self.length
        out[inside] = self._interpolate(s[inside])
        if np.any(~inside):
            far = s[~inside]
            out[~inside] = top_layer_far_field(far, top_layer_far_field_terms(self.length))[0]
        return out

    def psi(self, s):
        """psi(s) = w/s^(1/2) = (chi/chi_o)^(-1/2) for s > 0 (the Psi of (5.10), Fig. 9)."""
        s = np.asarray(s, dtype=float)
        if np.any(s <= 0):
            raise InvalidInputError("psi(s) = w(s)/s^(1/2) is defined for s > 0")
        return self.w(s) / np.sqrt(s)

    def _interpolate(self, s):
        x_nodes = 1.0 - 2.0 * self.s_nodes / self.length
        x = 1.0 - 2.0 * s / self.length
        weights = (-1.0) ** np.arange(self.degree + 1)
        weights[0] *= 0.5
        weights[-1] *= 0.5
        diff = x[:, None] - x_nodes[None, :]
        exact = np.isclose(diff, 0.0, atol=1e-15, rtol=0.0)
        diff[exact] = 1.0
        terms = weights / diff
        values = (terms @ self.w_nodes) / terms.sum(axis=1)
        hit_rows, hit_cols = np.nonzero(exact)
        values[hit_rows] = self.w_nodes[hit_cols]
        return values


def solve_top_layer(length: float = DEFAULT_LENGTH, degree: int = DEFAULT_DEGREE, *,
                    tol: float = 1e-11, max_iterations: int = 30) -> TopLayerSolution:
    """Solve (5.5) for the regular solution on [0, length] with ``degree`` Chebyshev intervals.

    ``length`` (in s) must lie in [4, 40] (shorter domains leave the far-field
    series inaccurate; longer ones only cost points); ``degree`` in [8, 400].
    Raises :class:`ConvergenceError` if Newton does not reach ``tol``.
    """
    if not (np.isfinite(length) and 4.0 <= length <= 40.0):
        raise InvalidInputError(f"length = {length!r} is outside the valid range [4, 40]")
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or not 8 <= degree <= 400:
        raise InvalidInputError(f"degree must be an integer in [8, 400], got {degree!r}")
    x, Dx = chebyshev(int(degree))
    s = length * (1.0 - x) / 2.0          # s[0] = 0 (x = 1), s[-1] = L
    D = -2.0 / length * Dx
    D2 = D @ D
    w_far, dw_far = top_layer_far_field(np.array([length]))
    z = np.sqrt(2.0) * length
    kappa = -np.sqrt(2.0) * k1e(z) / k0e(z)   # (K_0(sqrt2 s))'/K_0 at L
    w = np.sqrt(s + 0.55)                      # ~ C at the top, s^(1/2) far away
    steps = []
    for _ in range(max_iterations):
        residual = s * (D2 @ w) + D @ w + s * w - w**3
        J = s[:, None] * D2 + D + np.diag(s - 3.0 * w**2)
        residual[-1] = (D[-1] @ w - dw_far[0]) - kappa * (w[-1] - w_far[0])
        J[-1] = D[-1] - kappa * np.eye(degree + 1)[-1]
        dw = np.linalg.solve(J, -residual)
        w = w + dw
        steps.append(float(np.max(np.abs(dw))))
        if steps[-1] <= tol * np.max(np.abs(w)):
            return TopLayerSolution(length=float(length), degree=int(degree), s_nodes=s, w_nodes=w,
                                    C=float(w[0]), newton_steps=tuple(steps))
    raise ConvergenceError(f"Newton on the collocated (5.5) did not converge in {max_iterations} iterations",
                           residual_history=steps, parameters={"length": length, "degree": degree})


@lru_cache(maxsize=4)
def top_layer(length: float = DEFAULT_LENGTH, degree: int = DEFAULT_DEGREE) -> TopLayerSolution:
    """The (cached) default solution of (5.5); C is converged to rounding (see ``convergence_study``)."""
    return solve_top_layer(length, degree)


def top_layer_w(s):
    """w(s) of the converged top layer: a drop-in ``top_profile`` for the composite (5.13)."""
    return top_layer().w(s)


def convergence_study(degrees=(16, 24, 32, 48, 64, 96, 128), lengths=(8.0, 10.0, 12.0, 14.0, 18.0)) -> dict:
    """C(N, L) over degrees N at the default L, and over lengths L at the largest N.

    Returns the values and their differences from the finest, the evidence for
    the number of digits claimed for C.
    """
    by_degree = {int(N): solve_top_layer(DEFAULT_LENGTH, int(N)).C for N in degrees}
    finest_N = max(degrees)
    by_length = {float(L): solve_top_layer(float(L), finest_N).C for L in lengths}
    reference = by_degree[finest_N]
    return {
        "C": reference,
        "by_degree": by_degree,
        "by_length": by_length,
        "degree_differences": {N: abs(C - reference) for N, C in by_degree.items()},
        "length_differences": {L: abs(C - reference) for L, C in by_length.items()},
    }
