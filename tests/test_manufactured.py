"""Manufactured solutions: with sources added to both equations, the FE solution converges to
chosen fields at the element's theoretical orders (L2: p + 1, H1 seminorm: p)."""

import numpy as np
import pytest

from fem_chute.fem.equations import LayerEquations, LayerParameters
from fem_chute.fem.mesh import layer_mesh
from fem_chute.fem.space import LayerSpace
from fem_chute.physics.bulk import bulk_state
from fem_chute.physics.constitutive import rheology
from fem_chute.physics.material import Material
from fem_chute.solvers.newton import newton

MATERIAL = Material("partially-rough", 0.7, 1.0)
TAN = bulk_state(MATERIAL, phi_o=0.6).tan_theta
MASS = 30.0


def chi_exact(x):
    return 3.0 + 15.0 * x + 2.0 * np.sin(3.0 * x)


def dchi_exact(x):
    return 15.0 + 6.0 * np.cos(3.0 * x)


def T_exact(x):  # T'(0) = 0: the natural zero-flux condition at xi = 0; not a polynomial
    return 0.35 - 0.1 * np.cos(2.0 * x) + 0.05 * x**3


def dT_exact(x):
    return 0.2 * np.sin(2.0 * x) + 0.15 * x**2


def d2T_exact(x):
    return 0.4 * np.cos(2.0 * x) + 0.3 * x


def sources(mass=MASS):
    """The source terms that make chi_exact, T_exact solve the equations of a layer of hold-up ``mass``."""
    c = 6.0 * np.cos(np.arctan(TAN)) / np.pi

    def momentum(x):
        return rheology(MATERIAL, TAN, chi=chi_exact(x)).F.val * T_exact(x) - c * mass * x

    def energy(x):
        r = rheology(MATERIAL, TAN, chi=chi_exact(x))
        K_phi = r.K * r.phi
        T, dT = T_exact(x), dT_exact(x)
        a = K_phi.val * np.sqrt(T)
        da = K_phi.der * dchi_exact(x) * np.sqrt(T) + K_phi.val * dT / (2 * np.sqrt(T))
        b = (r.S / r.phi).val * T**1.5
        return -(da * dT + a * d2T_exact(x)) / mass**2 - b

    return {"momentum": momentum, "energy": energy}


def robin_beta():
    """beta making the exact fields satisfy the base condition -phi dT/dm = beta T at xi = 1."""
    phi = float(MATERIAL.pair.phi(chi_exact(1.0)))
    return -phi * dT_exact(1.0) / (MASS * T_exact(1.0))


def errors(order, n, base=None, mass=MASS):
    """L2 errors of chi and T and the H1-seminorm error of T on n elements of degree ``order``, on the
    base condition ``base`` (default: the Robin base the exact fields satisfy) and hold-up ``mass``."""
    space = LayerSpace(layer_mesh(np.linspace(0, 1, n + 1)), order)
    base = robin_beta() if base is None else base
    eq = LayerEquations(space, LayerParameters(MATERIAL, TAN, mass, base), sources(mass))
    x0 = np.concatenate([space.interpolate_function(lambda x: 0.9 * chi_exact(x)),
                         space.interpolate_function(lambda x: 1.1 * T_exact(x))])
    chi, T = eq.split(newton(eq, x0).x)
    basis = space.basis
    xq = basis.mapping.F(basis.X)[0]
    w = basis.dx
    e_chi = np.sqrt(np.sum((np.asarray(basis.interpolate(chi)) - chi_exact(xq)) ** 2 * w))
    e_T = np.sqrt(np.sum((np.asarray(basis.interpolate(T)) - T_exact(xq)) ** 2 * w))
    e_dT = np.sqrt(np.sum((basis.interpolate(T).grad[0] - dT_exact(xq)) ** 2 * w))
    return e_chi, e_T, e_dT


@pytest.mark.parametrize("order", [1, 2, 3])
def test_manufactured_solution_converges_at_the_theoretical_orders(order):
    ns = [8, 16, 32] if order > 1 else [16, 32, 64]
    e = np.array([errors(order, n) for n in ns])
    slopes = -np.diff(np.log2(e), axis=0)[-1]
    # L2 errors of chi and T at p + 1, the H1 seminorm of T at p
    assert slopes[0] == pytest.approx(order + 1, abs=0.1)
    assert slopes[1] == pytest.approx(order + 1, abs=0.1)
    assert slopes[2] == pytest.approx(order, abs=0.1)
