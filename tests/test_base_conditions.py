"""Base conditions as objects (``physics.base``): a new wall is one class and its registration.

The wall below exists only here. It has the shape of the Johnson-Jackson wall - a dissipation
proportional to phi chi T^(3/2) and a slip velocity from the base shear stress,
sigma_w = C phi chi T^(1/2) u_slip - so its flux depends on T, chi, phi and, through the slip
work sigma_w u_slip, on the hold-up M: every derivative path of the weak-form term is exercised.
"""

from dataclasses import dataclass

import numpy as np
import pytest

from fem_chute.errors import InvalidInputError, check_range
from fem_chute.fem.condensed import CondensedLayerEquations
from fem_chute.fem.equations import LayerEquations, LayerParameters
from fem_chute.fem.mesh import layer_mesh
from fem_chute.fem.space import LayerSpace
from fem_chute.physics import base as base_module
from fem_chute.physics.base import BaseCondition, BaseState, Robin, as_base, register
from fem_chute.physics.constitutive import rheology
from fem_chute.scene import Scene

from test_manufactured import MASS, MATERIAL, TAN, T_exact, chi_exact, dT_exact, errors

#: the slip coefficient C of the test wall (the Johnson-Jackson wall has pi sqrt(3) phi'/(6 phi_max) rho_s)
SLIP = 3.0


@dataclass(frozen=True)
class SlippingWall(BaseCondition):
    """q = beta phi chi T^(3/2) - sigma_w u_slip, u_slip = sigma_w/(SLIP phi chi T^(1/2))."""

    beta: float

    def __post_init__(self):
        check_range("beta", self.beta, 0.0, np.inf, unit="1/d")

    def wall_dissipation(self, b: BaseState):
        return self.beta * b.phi * b.chi * b.T**1.5

    def slip_velocity(self, b: BaseState):
        return b.shear_stress / (SLIP * b.phi * b.chi * b.T**0.5)


@pytest.fixture
def slipping():
    """SlippingWall registered as 'slipping' for the duration of a test."""
    yield register("slipping")(SlippingWall)
    del base_module.BASE_CONDITIONS["slipping"]


def wall_beta_for_the_exact_fields() -> float:
    """beta of the test wall at which the manufactured fields satisfy its condition,
    -a dT/dm = q at the base (a = K_phi phi T^(1/2), dm = M dxi)."""
    r = rheology(MATERIAL, TAN, chi=np.array([chi_exact(1.0)]))
    phi, K, chi, T = float(r.phi.val[0]), float(r.K.val[0]), chi_exact(1.0), T_exact(1.0)
    conducted = -K * phi * np.sqrt(T) * dT_exact(1.0) / MASS
    sigma = TAN * 6.0 * np.cos(np.arctan(TAN)) / np.pi * MASS
    return (conducted + sigma**2 / (SLIP * phi * chi * np.sqrt(T))) / (phi * chi * T**1.5)


def manufactured_errors(order, n):
    return errors(order, n, SlippingWall(wall_beta_for_the_exact_fields()))[:2]


def test_a_new_walls_weak_form_term_converges_on_a_manufactured_solution():
    """With the slipping wall's flux the discrete solution converges to the manufactured fields at
    order p + 1 in L2: its base term (dissipation less slip work, over M) is the right one."""
    e = np.array([manufactured_errors(2, n) for n in (8, 16, 32)])
    slopes = -np.diff(np.log2(e), axis=0)[-1]
    assert slopes == pytest.approx([3.0, 3.0], abs=0.1)


def equations(formulation):
    space = LayerSpace(layer_mesh(np.linspace(0, 1, 9) ** 2), 3)
    p = LayerParameters(MATERIAL, TAN, 30.0, SlippingWall(0.02))
    chi = space.interpolate_function(lambda x: 2.0 + 20.0 * x**0.5 + 5 * x**2)
    T = space.interpolate_function(lambda x: 0.05 + 0.6 * x * (1.2 - x))
    if formulation == "condensed":
        return CondensedLayerEquations(space, p), T
    return LayerEquations(space, p), np.concatenate([chi, T])


@pytest.mark.parametrize("formulation", ["mixed", "condensed"])
def test_a_new_walls_jacobian_and_parameter_derivatives_are_exact(formulation):
    """The derivatives of the base term come from the wall's formulas written on Duals: the
    Jacobian's Taylor remainder falls as e^2, and d/dM (through the slip work) and d/dbeta agree
    with central differences."""
    eq, x = equations(formulation)
    r, J = eq.linearize(x)
    d = np.random.default_rng(3).uniform(-1, 1, x.size) * eq.scale(x) * 0.1
    rem = [np.linalg.norm(eq.residual(x + e * d) - r - e * (J @ d)) for e in (1e-2, 1e-3, 1e-4)]
    assert np.all(np.diff(np.log10(rem)) < -1.9), rem
    for name in ("mass", "beta"):
        p0 = getattr(eq.parameters, name)
        e = 1e-6 * p0
        fd = (eq.with_parameters(**{name: p0 + e}).residual(x) - eq.with_parameters(**{name: p0 - e}).residual(x)) / (2 * e)
        analytic = eq.parameter_derivative(x, name)
        assert np.linalg.norm(fd - analytic) <= 1e-7 * np.linalg.norm(analytic), name


def test_the_slip_velocity_satisfies_the_wall_shear_stress_relation():
    eq, x = equations("mixed")
    b = eq.base_state(x).values()
    u = float(eq.parameters.base.slip_velocity(b))
    assert u > 0 and SLIP * b.phi * b.chi * np.sqrt(b.T) * u == pytest.approx(eq.parameters.base_shear_stress, rel=1e-14)
    assert float(eq.parameters.base.flux(b)) == pytest.approx(
        float(eq.parameters.base.wall_dissipation(b)) - eq.parameters.base_shear_stress * u, rel=1e-14)


def test_a_registered_wall_is_a_scene_entry(slipping):
    scene = Scene(base="slipping", beta=0.5)
    assert scene.base_condition == SlippingWall(0.5) and scene.to_dict()["base"] == "slipping"
    assert Scene.from_dict(scene.to_dict()) == scene
    with pytest.raises(InvalidInputError, match="base must be one of robin, johnson-jackson, slipping, got 'jj'"):
        Scene(base="jj")
    with pytest.raises(InvalidInputError, match=r"beta = -1.0 is outside the valid range \(0, inf\)"):
        Scene(base="slipping", beta=-1.0)           # the wall checks its own parameters


def test_the_robin_base_is_the_default_and_a_number_means_robin():
    assert Scene().base_condition == Robin(1.0) and as_base(0.3) == Robin(0.3)
    wall = Robin(2.0)
    b = BaseState(T=0.5, chi=30.0, phi=0.6, K=2.0, shear_stress=1.0, material=MATERIAL)
    assert wall.flux(b) == 2.0 * 2.0 * 0.5**1.5 and wall.slip_velocity(b) == 0.0
    assert wall.robin_coefficient(b) == 2.0 and wall.character(b) == "dissipative"
    assert Robin(0.0).character(b) == "adiabatic" and Robin(-1.0).character(b) == "energising"
    assert wall.flux_parameter_derivative(b, "beta") == 2.0 * 0.5**1.5
    with pytest.raises(InvalidInputError, match="no parameter"):
        wall.with_parameters(e_w=0.9)


def test_a_new_wall_solves_end_to_end_with_its_slip(slipping):
    """solve() on the registered test wall (no other module knows it): the velocity starts from the
    slip velocity, which satisfies the wall shear stress relation, and the energy balance closes
    only with the slip work (here larger than the wall's dissipation: the wall energises)."""
    from fem_chute.solvers.layer import solve

    solution = solve(Scene(base="slipping", beta=1.0), max_seconds=60)
    v, P, M = solution.verification, solution.profiles, solution.M
    assert v["passed"] and v["energy_balance"] <= 1e-10
    assert v["slip_work"] > v["wall_dissipation"] > 0
    production = v["production_minus_dissipation"]
    assert production == pytest.approx(v["wall_dissipation"] - v["slip_work"], rel=1e-9)
    assert abs(production - v["wall_dissipation"]) > 0.5 * v["slip_work"]
    u, tan = solution.slip_velocity, np.tan(np.radians(solution.theta_deg))
    r = rheology(solution.scene.material, tan, chi=np.array([solution.chi_base]))
    sigma = tan * 6.0 * np.cos(np.radians(solution.theta_deg)) / np.pi * M       # the base shear stress
    assert u > 0 and P.velocity[0] == u and solution.summary()["slip_velocity"] == u
    assert SLIP * float(r.phi.val[0]) * solution.chi_base * np.sqrt(solution.T_base) * u == pytest.approx(sigma, rel=1e-12)
    assert solution.flow_rate > M * u and solution.mean_velocity == pytest.approx(solution.flow_rate / M, rel=1e-14)
