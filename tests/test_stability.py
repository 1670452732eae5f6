"""Linear stability of steady layers (``solvers.stability``)."""

import numpy as np
import pytest

from fem_chute import Scene, solve
from fem_chute.errors import InvalidInputError
from fem_chute.solvers.dynamic_setup import steady_dynamics
from fem_chute.solvers.stability import linear_stability, nearest_eigenvalues, spectrum


@pytest.fixture(scope="module")
def default_stability():
    return linear_stability(solve(Scene()), n=8)


def test_default_scene_is_stable_with_converged_leading_eigenvalues(default_stability):
    r = default_stability
    assert r.stable and r.leading.real < 0
    assert np.all(np.diff(r.eigenvalues.real) <= 0)                 # largest real part first
    # degree p vs p + 1 on the same mesh: the leading eigenvalues to many digits
    assert np.all(r.error_estimate[:4] < 1e-6 * np.abs(r.eigenvalues[:4]))
    assert r.leading.real == pytest.approx(-4.48193e-5, rel=1e-4)


def test_summary_is_json_ready_and_modes_are_normalised(default_stability):
    s = default_stability.summary()
    assert s["stable"] is True and len(s["eigenvalues"]) == 8
    assert set(s["eigenvalues"][0]) == {"re", "im"}
    mode = default_stability.modes[0]
    assert np.max(np.abs(mode.T)) == pytest.approx(1.0)
    assert mode.m[0] > mode.m[-1]                                      # base upwards


def test_shift_invert_finds_the_dense_spectrum():
    steady = steady_dynamics(solve(Scene(h=40.0)), order=2)
    s, _ = spectrum(steady.dynamics, steady.y)
    near = nearest_eigenvalues(steady.dynamics, steady.y, float(s[0].real) + 1e-3 * abs(s[0]), 4)
    for target in s[:3]:
        assert np.min(np.abs(near - target)) < 1e-8 * abs(target)


def test_linear_stability_refuses_other_objects():
    with pytest.raises(InvalidInputError):
        linear_stability(Scene())


@pytest.mark.slow
def test_leading_eigenvalues_converge_under_mesh_refinement():
    """Bisecting every element of the steady solver's mesh changes the leading eigenvalues by
    less than their p-hierarchical estimate says the coarse ones are in error (x 10)."""
    solution = solve(Scene())
    base = linear_stability(solution, n=4)
    nodes = np.sort(solution.mesh_nodes) / solution.M
    fine = np.sort(np.concatenate([nodes, 0.5 * (nodes[1:] + nodes[:-1])]))
    refined = linear_stability(steady_dynamics(solution, nodes=fine), n=4, estimate=False)
    assert np.all(np.abs(refined.eigenvalues - base.eigenvalues) < 10 * base.error_estimate + 1e-12)
