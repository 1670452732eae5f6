"""Baselines a user would otherwise reach for, on the same equations as ``fem_chute``.

* ``chebyshev``: Chebyshev collocation on Gauss-Lobatto points with Newton on the dense
  collocation system - the method of the paper (section 7: 100 points).
* ``bvp``: ``scipy.integrate.solve_bvp`` (4th-order Lobatto IIIA collocation with its own
  mesh adaptation) on first-order systems with the regular singular point of the free
  surface written in its ``S y / x`` form.

Both use the package's pointwise physics (:class:`Pointwise`: the density inversion of
``physics.normal_stress``, or its compiled twin ``physics.compiled``, and the condensed coefficients
of ``fem.forms``) and its bulk state and asymptotic initial guesses, so only the discretisation
differs. Each solver returns a :class:`PeerResult`; a failure to converge is a result
(``converged`` False, with the message), not an exception.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from fem_chute.fem.forms import CondensedCoefficients, condensed_coefficients_of
from fem_chute.physics import normal_stress

#: the ways a peer inverts the momentum balance for the density: the reference (numpy) path and the
#: package's compiled one
INVERSIONS = ("reference", "compiled")


@dataclass(frozen=True)
class PeerResult:
    """Scalars of one peer solve, how much work it took, and whether it converged."""

    values: dict = field(default_factory=dict)
    converged: bool = True
    iterations: int = 0
    size: int = 0            # unknowns (collocation points or mesh nodes x components)
    message: str = ""


def polished_maximum(f, nodes, values) -> tuple[float, float]:
    """(max f, argmax) of a function known at sorted nodes, refined by a bounded search
    between the neighbours of the largest node value."""
    k = int(np.argmax(values))
    lo, hi = nodes[max(k - 1, 0)], nodes[min(k + 1, nodes.size - 1)]
    if hi <= lo:
        return float(values[k]), float(nodes[k])
    found = minimize_scalar(lambda s: -float(f(s)), bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-13 * max(abs(hi), 1e-300)})
    if -found.fun >= values[k]:
        return float(-found.fun), float(found.x)
    return float(values[k]), float(nodes[k])


class Pointwise:
    """The condensed pointwise physics at normal stresses P and temperatures T, one density inversion
    per evaluation, started as the package's condensed form starts its own: from the last state
    evaluated at the same P, its chi carried to the new T by dchi/dT where T changed by at most 1e-5
    relative, elsewhere from the inversion's own table (never from a chi of another state as it is).
    An evaluation at a state just evaluated (solve_bvp calls ``fun`` and then ``fun_jac`` at the
    nodes and at the midpoints) returns the same result without inverting again.

    ``inversion``: 'reference' (``physics.normal_stress``) or 'compiled' (``physics.compiled``).
    """

    #: the sets of normal stresses whose last state is kept (solve_bvp's nodes and midpoints)
    KEPT = 4

    def __init__(self, material, tan_theta: float, inversion: str = "reference"):
        if inversion not in INVERSIONS:
            raise ValueError(f"inversion must be one of {INVERSIONS}, got {inversion!r}")
        if inversion == "compiled":
            from fem_chute.physics import compiled

            self._invert = compiled.density_for_normal_stress
        else:
            self._invert = normal_stress.density_for_normal_stress
        self.material, self.tan_theta = material, tan_theta
        self._last = OrderedDict()      # P bytes -> (T, coefficients, G, dG/dT)

    def __call__(self, P, T) -> tuple[CondensedCoefficients, np.ndarray, np.ndarray]:
        """(coefficients, G, dG/dT at fixed P) at (P, T), arrays of one shape."""
        P, T = np.asarray(P, dtype=float), np.asarray(T, dtype=float)
        key = (P.shape, P.tobytes())
        last = self._last.get(key)
        guess = None
        if last is not None:
            if np.array_equal(last[0], T):
                return last[1:]
            near = np.abs(T - last[0]) <= 1e-5 * T
            guess = np.where(near, last[1].chi + last[1].chi_T * (T - last[0]), np.nan)
        d = self._invert(self.material, self.tan_theta, P / T, guess)
        G = d.rheology.G
        self._last[key] = (T.copy(), condensed_coefficients_of(d, P, T), G.val, G.der * (-(P / T) / T * d.dv_dF))
        self._last.move_to_end(key)
        while len(self._last) > self.KEPT:
            self._last.popitem(last=False)
        return self._last[key][1:]
