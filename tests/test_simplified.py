"""The simplified equation (6.4): weak form, exact Jacobian, conditions (6.5) corrected, tiers."""

import numpy as np
import pytest
from scipy.special import j0

from fem_chute.errors import BelowHStop, InvalidInputError
from fem_chute.fem.mesh import layer_mesh
from fem_chute.fem.simplified import SimplifiedEquations, SimplifiedParameters
from fem_chute.fem.space import LayerSpace
from fem_chute.physics.hstop import simplified_hstop
from fem_chute.scene import Scene
from fem_chute.solvers.simplified import solve, solve_equation
from fem_chute.solvers.top_layer import top_layer


@pytest.fixture(params=[2, 4])
def equations(request):
    space = LayerSpace(layer_mesh(np.linspace(0.0, 1.0, 9) ** 1.3), request.param)
    return SimplifiedEquations(space, SimplifiedParameters(A=0.5, h=12.0, beta=1.3))


def _state(eq):
    rng = np.random.default_rng(4)
    x = eq.space.interpolate_function(lambda Y: np.sqrt(Y + 0.05))
    return x + 0.01 * rng.standard_normal(x.size) * (x != 0)


def test_jacobian_is_exact(equations):
    x = _state(equations)
    _, J = equations.linearize(x)
    dx = np.random.default_rng(1).standard_normal(x.size)
    t = 1e-6
    fd = (equations.residual(x + t * dx) - equations.residual(x - t * dx)) / (2 * t)
    assert np.max(np.abs(J @ dx - fd)) < 1e-7 * np.max(np.abs(fd))


@pytest.mark.parametrize("name", ["h", "beta"])
def test_parameter_derivatives(equations, name):
    x = _state(equations)
    t = 1e-6
    value = getattr(equations.parameters, name)
    up, down = (equations.with_parameters(**{name: value + s * t}).residual(x) for s in (1, -1))
    assert np.allclose(equations.parameter_derivative(x, name), (up - down) / (2 * t), rtol=1e-6, atol=1e-9)
    with pytest.raises(InvalidInputError):
        equations.parameter_derivative(x, "A")


def test_top_condition_is_regular_not_zero_slope():
    """Erratum (6.5), top: the weighted weak form imposes nothing at Y* = 0, and the solution has
    v'(0) = A h^2 v(0)^3 != 0 (the regularity of (5.6)), not the printed v'(0) = 0."""
    sol = solve_equation(0.1, 20.0, 1.0, rtol=1e-10, order=4)
    k2 = 0.1 * 20.0**2
    t = 1e-5
    dv0 = (-3 * sol.v_at(0.0) + 4 * sol.v_at(t) - sol.v_at(2 * t)) / (2 * t)
    assert dv0 == pytest.approx(k2 * sol.v_top**3, rel=1e-5)
    assert k2 * sol.v_top**3 > 1.0


def test_base_condition_sign():
    """Erratum (6.5), base: dT/dy = beta T with T ~ v^2 and Y* = 1 - y/h is v'(1) = -beta h v/2.
    With the printed + sign a dissipative base would feed the layer: it would flow below h_stop."""
    A, beta = 0.1, 1.0
    sol = solve_equation(A, 20.0, beta, rtol=1e-10, order=4)
    t = 1e-5
    dv1 = (3 * sol.v_at(1.0) - 4 * sol.v_at(1 - t) + sol.v_at(1 - 2 * t)) / (2 * t)
    assert dv1 == pytest.approx(-beta * 20.0 * sol.v_base / 2, rel=1e-5)
    h_stop = simplified_hstop(A, beta)
    with pytest.raises(BelowHStop):
        solve_equation(A, 0.9 * h_stop, beta)
    printed_sign = solve_equation(A, 0.9 * h_stop, -beta, rtol=1e-8)
    assert printed_sign.v_max > 0.1


def test_thick_layer_top_is_the_top_layer_55():
    """With s = k Y*, w = k^(1/2) v, (6.4) is exactly (5.5) on [0, k]: k^(1/2) v(0) -> C."""
    A, h = 1.0, 40.0
    sol = solve_equation(A, h, 1.0, rtol=1e-11, order=4)
    k = np.sqrt(A) * h
    assert np.sqrt(k) * sol.v_top == pytest.approx(top_layer().C, abs=1e-9)
    s = np.array([0.5, 2.0, 5.0])
    assert np.allclose(np.sqrt(k) * sol.v_at(s / k), top_layer().w(s), rtol=1e-9)


def test_near_h_stop_the_profile_is_the_bessel_mode():
    """As h -> h_stop, v -> 0 and v/v(0) -> J0(A^(1/2) h Y*) (physics.hstop), with error O(v^2)."""
    A, beta = 0.1, 1.0
    h_stop = simplified_hstop(A, beta)
    errors = []
    for factor in (1.02, 1.005):
        sol = solve_equation(A, factor * h_stop, beta, rtol=1e-10, order=3)
        Y = np.linspace(0.0, 1.0, 21)
        shape = sol.v_at(Y) / sol.v_top
        errors.append((np.max(np.abs(shape - j0(np.sqrt(A) * factor * h_stop * Y))), sol.v_max**2))
    assert errors[1][0] < errors[0][0] < 0.05
    assert errors[0][0] / errors[1][0] == pytest.approx(errors[0][1] / errors[1][1], rel=0.2)


def test_convergence_and_error_estimate():
    coarse = solve_equation(0.0237, 100.0, 1.0, rtol=1e-5, order=2)
    fine = solve_equation(0.0237, 100.0, 1.0, rtol=1e-11, order=4)
    for name in ("v_top", "v_base", "v_max"):
        actual = abs(getattr(coarse, name) - getattr(fine, name))
        assert actual <= 3 * coarse.error_estimate.values[name] + 1e-12


def test_scene_fields():
    scene = Scene(e_n=0.7, phi_o=0.6, h=200.0, beta=1.0, rtol=1e-8, order=3)
    sol = solve(scene)
    P = sol.profiles
    assert np.all(np.diff(P.y) > 0) and P.y[0] == pytest.approx(0.0, abs=1e-12)
    bulk = (P.m > 0.3 * 0.6 * 200) & (P.m < 0.7 * 0.6 * 200)
    # T* = 1 - y/h and chi = chi_o in the bulk, up to the algebraic tail 1 + 1/(4 s^2) of (5.5)
    assert np.allclose(P.T_star[bulk], P.m[bulk] / (0.6 * 200), rtol=5e-3)
    assert np.allclose(P.chi[bulk], 21.3436, rtol=5e-3)
    assert np.allclose(P.strain_rate_star, np.sqrt(P.T_star))
    assert sol.flow_rate > 0 and np.all(np.diff(P.velocity) >= 0)
    assert np.all(np.isfinite(P.phi)) and np.all(P.phi >= 0)


def test_invalid_parameters():
    with pytest.raises(InvalidInputError):
        SimplifiedParameters(A=-1.0, h=10.0, beta=1.0)
    with pytest.raises(InvalidInputError):
        solve_equation(0.1, 20.0, 1.0, rtol=0.5)


def test_profile_evaluation_takes_depths_rounded_just_outside_the_layer():
    """A complete-model depth m/M at the base rounds to 1 + 2.2e-16 (h = 50 d of the uniform
    validation's separated scene): evaluated as the base, while depths truly outside are refused."""
    sol = solve_equation(0.1, 10.0, 1.0, rtol=1e-8)
    assert sol.v_at(np.array([1.0 + 2.2e-16, -1e-17])) == pytest.approx([sol.v_base, sol.v_top], rel=1e-14)
    for outside in (1.0 + 1e-9, -1e-9, np.nan):
        with pytest.raises(InvalidInputError, match="Y. must lie in"):
            sol.v_at(np.array([0.5, outside]))
