"""Baselines a user would otherwise reach for, on the same equations as ``fem_chute``.

* ``chebyshev``: Chebyshev collocation on Gauss-Lobatto points with Newton on the dense
  collocation system - the method of the paper (section 7: 100 points).
* ``bvp``: ``scipy.integrate.solve_bvp`` (4th-order Lobatto IIIA collocation with its own
  mesh adaptation) on first-order systems with the regular singular point of the free
  surface written in its ``S y / x`` form.

Both use the package's pointwise coefficient functions (``fem.forms.condensed_point_coefficients``,
the rheology of ``physics``) and its bulk state and asymptotic initial guesses, so only the
discretisation differs. Each solver returns a :class:`PeerResult`; a failure to converge is a
result (``converged`` False, with the message), not an exception.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar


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
