"""Newton's linear solves (dense LU for small systems, sparse above, banded for the compiled path's
Jacobians) and its finishing step."""

import numpy as np
import pytest
import scipy.sparse as sp

from fem_chute.errors import ConvergenceError
from fem_chute.fem.backend import use_backend
from fem_chute.fem.mesh import graded_nodes, layer_mesh
from fem_chute.fem.simplified import SimplifiedEquations, SimplifiedParameters
from fem_chute.fem.space import LayerSpace
from fem_chute.scene import Scene
from fem_chute.solvers import layer_setup, newton as newton_module, simplified
from fem_chute.solvers.newton import newton


def _thick_condensed():
    s = layer_setup.setup(Scene(formulation="condensed"))
    space = LayerSpace(layer_mesh(graded_nodes(s.scales, resolution=0.25) / s.mass), 4)
    equations = layer_setup.equations_for(space, s)
    return equations, layer_setup.asymptotic_guess(equations, s, s.mass)


def _simplified():
    p = SimplifiedParameters(0.1, 10.0, 1.0)
    space = LayerSpace(simplified.mesh_for(p, 0.5), 4)
    return SimplifiedEquations(space, p), simplified.composite_guess(space, p)


@pytest.mark.parametrize("problem", [_thick_condensed, _simplified])
def test_dense_sparse_and_banded_lu_give_the_same_newton_iterates(problem, monkeypatch):
    runs = {}
    for name, limit, backend in (("dense", 10**9, "reference"), ("sparse", 0, "reference"),
                                 ("banded", 0, "compiled")):
        monkeypatch.setattr(newton_module, "DENSE_LU_MAX", limit)
        with use_backend(backend):
            equations, guess = problem()
        runs[name] = newton(equations, guess)
    dense = runs["dense"]
    for other in (runs["sparse"], runs["banded"]):
        assert dense.iterations == other.iterations and dense.damping == other.damping
        assert np.allclose(dense.step_norms[:-1], other.step_norms[:-1], rtol=1e-8, atol=1e-13)   # to rounding
        assert np.max(np.abs(dense.x - other.x) / np.abs(dense.x).max()) < 1e-13


def test_the_small_thick_system_is_factorised_densely_and_the_fine_one_sparsely():
    with use_backend("reference"):
        equations, guess = _thick_condensed()
    assert equations.n_unknowns > newton_module.DENSE_LU_MAX    # this discretisation: sparse
    eq_s, _ = _simplified()
    assert eq_s.space.N <= newton_module.DENSE_LU_MAX


@pytest.mark.parametrize("limit", [10**9, 0])
def test_a_singular_jacobian_is_a_convergence_error_on_both_paths(limit, monkeypatch):
    monkeypatch.setattr(newton_module, "DENSE_LU_MAX", limit)

    class Singular:
        def residual(self, x):
            return np.array([x[0] + x[1] - 1.0, 2 * x[0] + 2 * x[1] - 3.0])

        def linearize(self, x):
            return self.residual(x), sp.csc_matrix(np.array([[1.0, 1.0], [2.0, 2.0]]))

        def admissible(self, x):
            return True

    with pytest.raises(ConvergenceError, match="singular"):
        newton(Singular(), np.array([1.0, 2.0]))


def test_the_finishing_simplified_correction_leaves_the_error_of_a_further_newton_step():
    equations, guess = _thick_condensed()
    result = newton(equations, guess)
    assert result.step_norms[-1] <= 1e-10 and result.damping[-1] == 1.0
    # one more exact Newton step from the returned point changes it only at rounding level
    r, J = equations.linearize(result.x)
    dx = sp.linalg.spsolve(J.tocsc(), -r)
    assert np.max(np.abs(dx) / equations.scale(result.x)) < 1e-13    # the unknowns' own scale, as Newton's


class _Slow:
    """x^2 = 2 with a residual that takes 10 ms: Newton's deadline check runs between iterations."""

    def admissible(self, x):
        return bool(np.all(x > 0))

    def residual(self, x):
        import time
        time.sleep(0.01)
        return x**2 - 2.0

    def linearize(self, x):
        return self.residual(x), sp.csc_matrix(np.diag(2.0 * x))


def test_a_passed_deadline_is_no_numerical_failure_inside_its_block():
    """Inside a time_limit block, handlers of ConvergenceError (a continuation halving its step, a
    route trying the next) never see the bound: the block itself raises SolveTimeout as it ends."""
    from fem_chute.errors import SolveTimeout
    from fem_chute.solvers.newton import time_limit

    swallowed = []
    with pytest.raises(SolveTimeout, match="wall-time bound") as info:
        with time_limit(1e-3):
            try:
                newton(_Slow(), np.array([1e3]), xtol=1e-300, max_iterations=100)
            except ConvergenceError as exc:
                swallowed.append(exc)
    assert not swallowed and isinstance(info.value, ConvergenceError) and info.value.residual_history


def test_the_block_whose_bound_passed_reports_it():
    """An inner block's own, earlier bound is a SolveTimeout for its caller (who may handle it); an
    inner block that inherited the outer, earlier bound lets it pass to the outer block."""
    from fem_chute.errors import SolveTimeout
    from fem_chute.solvers.newton import time_limit

    with time_limit(100.0):
        with pytest.raises(SolveTimeout):
            with time_limit(1e-3):
                newton(_Slow(), np.array([1e3]), xtol=1e-300, max_iterations=100)
    reached_outer_code = []
    with pytest.raises(SolveTimeout):
        with time_limit(1e-3):
            try:
                with time_limit(100.0):
                    newton(_Slow(), np.array([1e3]), xtol=1e-300, max_iterations=100)
            except ConvergenceError:
                reached_outer_code.append(True)
    assert not reached_outer_code
