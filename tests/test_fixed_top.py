"""The paper's fixed top (``fem.fixed_top``, ``solvers.fixed_top``).

The weak form is checked where its top condition is regular, by manufactured solutions: the
zero-flux top (m(0) = 0, T'(0) = 0, phi -> 0 smoothly) at degrees 1-3, where the continuous
Galerkin momentum rows and the Galerkin energy rows converge at order p + 1 in L2 and 2p at
the vertices; and the zero-temperature top with T ~ xi^2 (so that T^(1/2) is smooth) at
degree 1. The Jacobian is the exact derivative of the residual (finite differences), through a
vacuum (m <= 0) too. The solver is checked at the Fig. 10 scene against the mathematics of
``docs/derivations.md``: the zero-flux top's stop is the free surface's compacted stop
M_stop/phi_c, and its flow at h = 40 d is the free-surface flow of the same hold-up; the
zero-temperature top does not flow there.
"""

import json

import numpy as np
import pytest

from fem_chute import solve
from fem_chute.cli import EXIT_NO_FLOW, EXIT_OK, main
from fem_chute.errors import InvalidInputError
from fem_chute.fem.fixed_top import DILUTE_FLOOR, FIXED_TOPS, FixedTopEquations, FixedTopParameters, height_point_coefficients
from fem_chute.fem.mesh import layer_mesh
from fem_chute.fem.space import LayerSpace
from fem_chute.physics.hstop import dense_limit_hstop
from fem_chute.physics.material import Material
from fem_chute.scene import TOPS, Scene
from fem_chute.solvers import fixed_top
from fem_chute.physics.bulk import bulk_of
from fem_chute.solvers.layer import solve as solve_free
from fem_chute.solvers.newton import newton

MATERIAL = Material("partially-rough", 0.8, 1.0, "torquato")
STATE = bulk_of(MATERIAL, 0.6, None)
H = 10.0
FIG10 = Scene(model="partially-rough", e_n=0.8, e_t=1.0, pair="torquato", phi_o=0.6, h=40.0, beta=1.0)


def manufactured(top: str):
    """Exact (m, T), beta satisfying the base condition, and the sources that make them solve
    the equations: s_mom = m' - h phi, s_en = -(a T')'/h^2 - b."""
    if top == "fixed-zero-flux":
        m = lambda x: 3.0 * x * np.exp(x) / np.e
        dm = lambda x: 3.0 * (1 + x) * np.exp(x) / np.e
        T, dT, d2T = (lambda x: 0.5 * (1 + np.cos(x))), (lambda x: -0.5 * np.sin(x)), (lambda x: -0.5 * np.cos(x))
        beta = np.sin(1.0) / (H * (1 + np.cos(1.0)))            # T'(1) = -h beta T(1)
    else:
        m = lambda x: 1.5 * x**2 * (1 + np.sin(x))
        dm = lambda x: 1.5 * (2 * x * (1 + np.sin(x)) + x**2 * np.cos(x))
        T = lambda x: 0.1 * x**2 * np.exp(-x)
        dT = lambda x: 0.1 * (2 * x - x**2) * np.exp(-x)
        d2T = lambda x: 0.1 * (2 - 4 * x + x**2) * np.exp(-x)
        beta = -1.0 / H
    p = FixedTopParameters(MATERIAL, STATE.tan_theta, H, beta, top)
    at = lambda x: height_point_coefficients(MATERIAL, STATE.tan_theta, p.c * m(x), T(x))

    def s_energy(x):
        c = at(x)
        return -((c.a_T * dT(x) + c.a_P * p.c * dm(x)) * dT(x) + c.a * d2T(x)) / H**2 - c.b

    return p, m, T, {"momentum": lambda x: dm(x) - H * at(x).phi, "energy": s_energy}


def errors(top: str, order: int, n: int):
    """(L2 error of m, of T, vertex error of m, of T) of the discrete solution on n elements."""
    p, m, T, sources = manufactured(top)
    mesh = layer_mesh(np.linspace(0.0, 1.0, n + 1))
    space = LayerSpace(mesh, order)
    linear = FixedTopEquations(LayerSpace(mesh, 1), p, sources)
    x0 = linear.transfer_to(linear.from_fields(m, T), space)      # the interpolant, made admissible
    eq = FixedTopEquations(space, p, sources)
    x = newton(eq, x0, xtol=1e-12).x
    xs = np.linspace(0.0, 1.0, 4001)
    E = space.evaluation_matrix(xs)
    l2 = [np.sqrt(np.trapezoid((E @ part - exact(xs)) ** 2, xs)) for part, exact in zip(eq.split(x), (m, T))]
    vertices = mesh.p[0]
    nodal = [np.max(np.abs(part[space.vertex_dofs] - exact(vertices))) for part, exact in zip(eq.split(x), (m, T))]
    return np.array(l2 + nodal)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_zero_flux_top_converges_at_order_p_plus_1_and_2p_at_vertices(order):
    e = np.array([errors("fixed-zero-flux", order, n) for n in (8, 16, 32)])
    rates = np.log2(e[1] / e[2])                    # last halving: L2 m, L2 T, vertex m, vertex T
    # theory: L2 order p + 1 for both (the cG momentum rows and the Galerkin energy rows), vertex order 2p
    assert np.all(rates[:2] > order + 1 - 0.3), rates
    assert np.all(rates[2:] > 2 * order - 0.3), rates


def test_zero_temperature_top_converges_at_order_2_with_linear_elements():
    e = np.array([errors("fixed-zero-temperature", 1, n) for n in (16, 32, 64)])
    rates = np.log2(e[1] / e[2])
    assert np.all(np.abs(rates - 2.0) < 0.2), rates


@pytest.mark.parametrize("top", ["fixed-zero-flux", "fixed-zero-temperature"])
@pytest.mark.parametrize("order", [1, 3])
def test_jacobian_and_parameter_derivatives_are_exact(top, order):
    p, m, T, sources = manufactured(top)
    space = LayerSpace(layer_mesh(np.linspace(0.0, 1.0, 7) ** 1.3), order)
    eq = FixedTopEquations(space, p, sources)
    x = eq.from_fields(m, lambda xi: T(xi) * 1.03 + 0.001 * xi)
    x[space.top_dof] = 0.0
    x[space.vertex_below_top] = -1e-3                   # a vacuum (m <= 0) in the top element
    if p.zero_temperature:
        x[space.N + space.top_dof] = 0.0
    rng = np.random.default_rng(1)
    if order > 2:
        bubbles = space.element_dofs[2:].ravel()
        x[bubbles] += 1e-3 * rng.standard_normal(bubbles.size)
        x[space.N + bubbles] += 1e-4 * rng.standard_normal(bubbles.size)
    assert eq.admissible(x) and np.any(space.tables.values(x[:space.N])[0] < 0)   # a vacuum near the top
    J = eq.linearize(x)[1].toarray()
    fd = np.empty_like(J)
    for j in range(x.size):
        step = 1e-5 * max(abs(x[j]), 1e-3)
        up, down = x.copy(), x.copy()
        up[j] += step
        down[j] -= step
        fd[:, j] = (eq.residual(up) - eq.residual(down)) / (2 * step)
    # central differences of step 1e-5 relative: truncation ~1e-10, inversion rounding ~1e-15/1e-5
    assert np.max(np.abs(J - fd)) < 1e-7 * np.max(np.abs(J))
    for name in ("height", "beta"):
        value = getattr(p, name)
        diff = (eq.with_parameters(**{name: value + 1e-6}).residual(x)
                - eq.with_parameters(**{name: value - 1e-6}).residual(x)) / 2e-6
        assert np.max(np.abs(eq.parameter_derivative(x, name) - diff)) < 1e-7 * max(np.max(np.abs(diff)), 1e-12)


def test_dilute_continuation_is_linear_below_the_floor_and_continuous_at_it():
    T = np.full(5, 0.1)
    P = T * DILUTE_FLOOR * np.array([-2.0, -1.0, 0.0, 0.5, 1.0])
    c = height_point_coefficients(MATERIAL, STATE.tan_theta, P, T)
    slope = c.phi[[0, 1, 3, 4]] / P[[0, 1, 3, 4]]
    assert np.allclose(slope, slope[-1], rtol=1e-12, atol=0)                  # phi linear in P ...
    assert abs(c.phi[2]) < 1e-15 * c.phi[4] and c.phi[0] < 0                   # ... through 0 at P = 0
    above = height_point_coefficients(MATERIAL, STATE.tan_theta, P[-1:] * (1 + 1e-9), T[-1:])
    assert abs(above.phi[0] / c.phi[4] - 1) < 1e-8 and abs(above.a[0] / c.a[4] - 1) < 1e-12


def test_invalid_top_and_mesh_are_refused():
    with pytest.raises(ValueError, match="top must be one of"):
        FixedTopParameters(MATERIAL, STATE.tan_theta, H, 1.0, "free")
    with pytest.raises(InvalidInputError, match="growth"):
        fixed_top.FixedTopMesh(growth=3.0)
    with pytest.raises(InvalidInputError, match="top must be one of"):
        fixed_top.fixed_top_solutions(FIG10, "lid", [fixed_top.DEFAULT_MESH])


def test_scene_top_is_validated_and_round_trips():
    assert TOPS == ("free",) + FIXED_TOPS and Scene().top == "free"
    with pytest.raises(InvalidInputError, match="top must be one of"):
        Scene(top="lid")
    with pytest.raises(InvalidInputError, match="mesh file is for the free-surface model"):
        Scene(top="fixed-zero-flux", mesh="meshes/uniform_32.vtu")
    scene = FIG10.with_changes(top="fixed-zero-temperature")
    assert Scene.from_dict(scene.to_dict()) == scene


def test_zero_flux_top_at_fig10_is_the_free_surface_flow_of_its_own_hold_up():
    solution = solve(FIG10.with_changes(top="fixed-zero-flux"))              # fem_chute.solve dispatches on top
    stop = dense_limit_hstop(MATERIAL, STATE, 1.0)
    # as T -> 0 the layer compacts to phi_c and fills the fixed height: h_stop = M_stop/phi_c (39.7319 d)
    assert abs(solution.h_stop_of_mesh - stop.compacted_thickness) < 2e-3
    assert stop.compacted_thickness < 40.0 < stop.h_stop
    assert solution.verification["passed"] and abs(solution.top_heat_flux) < 1e-12 * solution.verification["turnover"]
    free = solve_free(FIG10.with_changes(h=solution.M / solution.phi_o))      # same mass, free surface
    for name in ("T_max", "T_base", "flow_rate"):
        assert abs(getattr(solution, name) / getattr(free, name) - 1) < 5e-3, name


def test_cli_fixed_top_json_carries_top_and_mesh_dependence(capsys):
    code = main(["solve", "--e-n", "0.8", "--h", "40", "--beta", "1", "--top", "fixed-zero-flux", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == EXIT_OK and data["top"] == "fixed-zero-flux" and data["formulation"] == "fixed-top"
    assert data["mesh_dependence"]["top_sizes"] == [0.01, 0.001] and data["scene"]["top"] == "fixed-zero-flux"
    assert {"T_base", "T_max", "flow_rate", "M"} <= set(data["mesh_dependence"]["relative_change"])


def test_zero_temperature_top_does_not_flow_at_fig10(capsys):
    code = main(["solve", "--e-n", "0.8", "--h", "40", "--beta", "1", "--top", "fixed-zero-temperature", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == EXIT_NO_FLOW and data["reason"] == "below_h_stop" and data["details"]["kind"] == "fixed_top"
    assert data["details"]["h_stop"] > 41.0 and data["details"]["top_size"] == 0.01


def test_zero_temperature_top_balances_energy_with_the_heat_through_the_top():
    solution = fixed_top.solve(FIG10.with_changes(h=100.0), "fixed-zero-temperature")
    assert solution.top == "fixed-zero-temperature"
    checks = solution.verification
    assert solution.T_top == 0.0 and solution.top_heat_flux > 0.0
    assert checks["energy_balance"] < 1e-10
    assert abs(checks["production_minus_dissipation"] - checks["base_heat_loss"] - checks["top_heat_loss"]) < (
        1e-10 * checks["turnover"])
