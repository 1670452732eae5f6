"""Natural-parameter continuation (solvers.continuation) on a problem with a known branch."""

import numpy as np
import pytest
import scipy.sparse as sp

from fem_chute.solvers.continuation import natural_continuation


class Cubic:
    """x^3 + x = p, one unknown: a smooth branch x(p) defined for every p."""

    def __init__(self, p: float):
        self.p = p

    def residual(self, x):
        return x**3 + x - self.p

    def linearize(self, x):
        return self.residual(x), sp.csr_matrix(np.diag(3 * x**2 + 1))

    def admissible(self, x):
        return bool(np.all(np.isfinite(x)))

    def scale(self, x):
        return np.maximum(np.abs(x), 1.0)


def on_branch(p):
    """The one real root of x^3 + x - p."""
    roots = np.roots([1.0, 0.0, 1.0, -p])
    return float(roots[np.argmin(np.abs(roots.imag))].real)


# p0 + (p_target - p0) rounds below p_target for this pair (by one unit in the last place): the march
# used to land just past the target and go on away from it, for 7 % of random pairs
@pytest.mark.parametrize("p0, p_target", [(42.64228241895294, 6.408068418530413), (6.408068418530413, 42.64228241895294),
                                          (0.1, 0.3), (1.0, -2.0)])
def test_continuation_ends_exactly_at_the_target(p0, p_target):
    path = natural_continuation(Cubic, np.array([on_branch(p0)]), p0, p_target)
    assert path.parameter == p_target
    assert all(min(p0, p_target) <= p <= max(p0, p_target) for p in path.parameters)
    assert path.x[0] == pytest.approx(on_branch(p_target), rel=1e-12)


def test_continuation_never_modifies_the_start():
    x0 = np.array([on_branch(0.5)])
    kept = x0.copy()
    natural_continuation(Cubic, x0, 0.5, 3.0)
    assert np.array_equal(x0, kept)
