"""The discrete equations: the Jacobian and parameter derivatives are exact derivatives of the residual."""

import numpy as np
import pytest

from fem_chute.fem.equations import LayerEquations, LayerParameters
from fem_chute.fem.mesh import layer_mesh
from fem_chute.fem.space import LayerSpace
from fem_chute.physics.bulk import bulk_state
from fem_chute.physics.material import Material


def state_on(order, beta=1.3):
    m = Material("partially-rough", 0.7, 1.0)
    s = bulk_state(m, phi_o=0.6)
    space = LayerSpace(layer_mesh(np.linspace(0, 1, 9) ** 2), order)
    eq = LayerEquations(space, LayerParameters(m, s.tan_theta, 30.0, beta))
    chi = space.interpolate_function(lambda x: 2.0 + 20.0 * x ** 0.5 + 5 * x**2)
    T = space.interpolate_function(lambda x: 0.05 + 0.6 * x * (1.2 - x))
    return eq, np.concatenate([chi, T])


def taylor_remainders(f, df_d, x, d):
    """|f(x + e d) - f(x) - e df.d| for e = 1e-2, 1e-3, 1e-4: must fall like e^2."""
    f0 = f(x)
    return [np.linalg.norm(f(x + e * d) - f0 - e * df_d) for e in (1e-2, 1e-3, 1e-4)]


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_jacobian_is_the_exact_derivative(order):
    eq, x = state_on(order)
    r, J = eq.linearize(x)
    assert np.allclose(r, eq.residual(x), rtol=0, atol=1e-14 * np.abs(r).max())
    d = np.random.default_rng(1).uniform(-1, 1, x.size) * eq.scale(x) * 0.1
    rem = taylor_remainders(eq.residual, J @ d, x, d)
    slopes = np.diff(np.log10(rem))
    assert np.all(slopes < -1.9), rem  # second order: the first-order term is exact


@pytest.mark.parametrize("name, field", [("mass", "mass"), ("beta", "beta")])
def test_parameter_derivatives_are_exact(name, field):
    eq, x = state_on(3)
    p0 = getattr(eq.parameters, field)
    analytic = eq.parameter_derivative(x, name)
    e = 1e-6 * max(abs(p0), 1.0)
    fd = (eq.with_parameters(**{field: p0 + e}).residual(x) - eq.with_parameters(**{field: p0 - e}).residual(x)) / (2 * e)
    assert np.linalg.norm(fd - analytic) <= 1e-7 * np.linalg.norm(analytic)


def test_amplitude_functionals():
    eq, x = state_on(2)
    T = eq.split(x)[1]
    assert eq.amplitude_functional("base_temperature") @ x == pytest.approx(T[eq.space.base_dof])
    # int_0^1 (0.05 + 0.6 x (1.2 - x)) dx, exact for the P2 interpolant of a quadratic
    assert eq.amplitude_functional("mean_temperature") @ x == pytest.approx(0.05 + 0.6 * (0.6 - 1 / 3), rel=1e-12)


def condensed_state(order):
    from fem_chute.fem.condensed import CondensedLayerEquations

    eq, x = state_on(order)
    condensed = CondensedLayerEquations(eq.space, eq.parameters)
    return condensed, eq.split(x)[1]


@pytest.mark.parametrize("order", [1, 2, 3])
def test_condensed_jacobian_is_the_exact_derivative(order):
    eq, x = condensed_state(order)
    r, J = eq.linearize(x)
    d = np.random.default_rng(2).uniform(-1, 1, x.size) * eq.scale(x) * 0.1
    rem = taylor_remainders(eq.residual, J @ d, x, d)
    assert np.all(np.diff(np.log10(rem)) < -1.9), rem


@pytest.mark.parametrize("name", ["mass", "beta"])
def test_condensed_parameter_derivatives_are_exact(name):
    eq, x = condensed_state(3)
    p0 = getattr(eq.parameters, name)
    e = 1e-6 * max(abs(p0), 1.0)
    fd = (eq.with_parameters(**{name: p0 + e}).residual(x) - eq.with_parameters(**{name: p0 - e}).residual(x)) / (2 * e)
    analytic = eq.parameter_derivative(x, name)
    assert np.linalg.norm(fd - analytic) <= 1e-7 * np.linalg.norm(analytic)


def test_condensed_momentum_balance_holds_at_every_quadrature_point():
    from fem_chute.physics.constitutive import rheology

    eq, x = condensed_state(3)
    chi_q, T_q = eq.quadrature_fields(x)
    p = eq.parameters
    F = rheology(p.material, p.tan_theta, chi=chi_q).F.val
    load = p.c * p.mass * eq.xi_q
    assert np.max(np.abs(F * T_q / load - 1)) < 1e-13
