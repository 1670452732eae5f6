"""Sensitivities (solvers.sensitivity) against central differences of converged re-solves.

Two levels, each case both:

* ``solve``: every scalar with an error estimate (T_base, T_max, chi_base, flow_rate, which the
  adaptive loop drives below rtol, and phi_base, the mean velocity and the Froude number, which
  follow from chi_base and flow_rate) against the fourth-order difference
  (-q(+2h) + 8 q(+h) - 8 q(-h) + q(-2h))/(12 h) of re-solves on their own adaptive meshes. A
  re-solve's value is within e_k = max(its estimate, rtol |q|) (the solve meets rtol; the
  estimate |q_p - q_(p+1)| may be below the true error by the p+1 solution's own error), so the
  difference is off by at most (e_2 + 8 e_1 + 8 e_-1 + e_-2)/(12 h) plus its truncation O(h^4)
  (h = 1e-4 of each parameter's scale, ``step``), bounded by that of the second-order difference
  (q(+h) - q(-h))/(2 h), i.e. by their difference: negligible for a thick layer, but near the stop
  the solution varies on the scale of the distance to it; the sensitivity carries its own estimate
  |d_p - d_(p+1)|. Asserted: |d - difference| <= 2 (estimate of d + error of the difference).
* fixed space: all of ``QUANTITIES`` on one mesh and degree, against the same difference of
  Newton re-solves on that space (the discrete derivative: no discretisation error between
  them). Newton leaves a relative error below 1e-12 in a value; with h = 1e-4 the difference
  is good to about 2e-8 relative to max(|q|, |d| h), plus its truncation (bounded as above; near
  the stop it dominates: there the difference converges to the sensitivity as h^4, checked down to
  h = 3e-6 in e_n, where they agree to 6e-10).
"""

import numpy as np
import pytest

from fem_chute.errors import InvalidInputError
from fem_chute.fem.mesh import initial_mesh
from fem_chute.fem.outputs import Evaluator
from fem_chute.fem.space import LayerSpace
from fem_chute.physics.material import Material
from fem_chute.scene import Scene
from fem_chute.solvers.layer import _Work, package, solve
from fem_chute.solvers.layer_setup import setup
from fem_chute.solvers.routes import solve_on
from fem_chute.solvers.sensitivity import QUANTITIES, layer_sensitivities, scene_parameters, scene_sensitivities

STEP = 1e-4
WEIGHTS = {2: -1.0, 1: 8.0, -1: -8.0, -2: 1.0}
#: the scalars whose error the solve estimates, and what each estimate follows from
ESTIMATED = ("T_base", "T_max", "chi_base", "flow_rate", "phi_base", "mean_velocity", "froude")


def value_error(solution, q) -> float:
    """The bound on the error of a re-solve's scalar q (see the module docstring)."""
    driven = lambda name: max(solution.error_estimate.values[name], solution.scene.rtol * abs(getattr(solution, name)))
    if q == "phi_base":
        return float(abs(solution.scene.material.pair.dphi_dchi(solution.chi_base))) * driven("chi_base")
    if q == "mean_velocity":
        return driven("flow_rate") / solution.M
    if q == "froude":
        return driven("flow_rate") / solution.M / np.sqrt(solution.h * np.cos(np.radians(solution.theta_deg)))
    return driven(q)


def step(scene, name):
    """1e-4 of the parameter's scale: 1 for e_n, e_t, phi_o and theta_deg (degrees), |h|, max(|beta|, 1).
    (A larger step in theta lets T_max's level cross an element boundary within the stencil, where
    the discrete T_max(theta) has a jump in a higher derivative.)"""
    scale = {"h": scene.h, "beta": max(abs(scene.beta), 1.0)}.get(name, 1.0)
    return STEP * scale


def difference(values, h):
    return sum(w * values[k] for k, w in WEIGHTS.items()) / (12 * h)


def check_against_differences(scene: Scene):
    solution = solve(scene, sensitivities=True)
    S = solution.sensitivities
    assert tuple(S) == QUANTITIES and S.parameters == scene_parameters(scene)
    failures = []
    for name in S.parameters:
        h = step(scene, name)
        solved = {k: solve(scene.with_changes(**{name: getattr(scene, name) + k * h})) for k in WEIGHTS}
        for q in ESTIMATED:
            d = S[q][name]
            values = {k: getattr(v, q) for k, v in solved.items()}
            fd = difference(values, h)
            truncation = abs(fd - (values[1] - values[-1]) / (2 * h))
            fd_error = sum(abs(w) * value_error(solved[k], q) for k, w in WEIGHTS.items()) / (12 * h) + truncation
            tolerance = 2.0 * (S.error_estimate[q][name] + fd_error)
            if not abs(d - fd) <= tolerance:
                failures.append(f"{q}/{name}: {d:.10g} vs {fd:.10g} (tolerance {tolerance:.3g})")
    assert not failures, "\n".join(failures)
    check_on_fixed_space(scene)
    return solution


def _values_on(space, scene, guess=None):
    s = setup(scene)
    eq, x, *_ = solve_on(space, s, guess=guess)
    return s, eq, x, package(s, Evaluator(eq, x), {}, _Work(), [], {})


def check_on_fixed_space(scene: Scene):
    s0 = setup(scene)
    space = LayerSpace(initial_mesh(s0.scales, None), scene.order)
    s, eq, x, base = _values_on(space, scene)
    space = eq.space                      # a route may have moved to another mesh
    d, _ = scene_sensitivities(scene, s.state, eq, x, {"M": base.M, "h": base.h, "theta": s.state.theta,
                                                       "flow_rate": base.flow_rate})
    failures = []
    for name in scene_parameters(scene):
        h = step(scene, name)
        solved = {k: _values_on(space, scene.with_changes(**{name: getattr(scene, name) + k * h}), x)[3]
                  for k in WEIGHTS}
        for q in QUANTITIES:
            values = {k: getattr(v, q) for k, v in solved.items()}
            fd = difference(values, h)
            truncation = abs(fd - (values[1] - values[-1]) / (2 * h))
            tolerance = 2e-8 * max(abs(getattr(base, q)) / h, abs(d[q][name])) + 2.0 * truncation
            if not abs(d[q][name] - fd) <= tolerance:
                failures.append(f"{q}/{name}: {d[q][name]:.10g} vs {fd:.10g} (tolerance {tolerance:.3g})")
    assert not failures, "fixed space:\n" + "\n".join(failures)


SCENE = dict(rtol=1e-8, quantities=("T_base", "T_max", "chi_base", "flow_rate"))


def test_partially_rough_dissipative_base():
    check_against_differences(Scene(model="partially-rough", e_n=0.7, e_t=0.9, phi_o=0.6, h=60.0, beta=1.0, **SCENE))


def test_rough_dissipative_base_given_by_theta_condensed():
    check_against_differences(Scene(model="rough", e_n=0.6, e_t=0.9, theta_deg=31.5, h=60.0, beta=1.0,
                                    formulation="condensed", **SCENE))


def test_energising_base():
    check_against_differences(Scene(model="partially-rough", e_n=0.7, e_t=0.9, phi_o=0.6, h=100.0, beta=-0.2, **SCENE))


def test_near_stop():
    # e_n = 0.8, e_t = 0.95, phi_o = 0.6, beta d = 1 stops at h_stop = 36.097 d
    solution = check_against_differences(Scene(model="partially-rough", e_n=0.8, e_t=0.95, phi_o=0.6, h=36.5,
                                               beta=1.0, **SCENE))
    assert solution.T_base < 0.1 * solution.T_max


def test_direct_and_adjoint_agree():
    s = setup(Scene(e_n=0.7, e_t=0.9, h=60.0))
    eq, x, *_ = solve_on(LayerSpace(initial_mesh(s.scales, None), 3), s)
    direct, used = layer_sensitivities(eq, x, "direct")
    adjoint, used_adjoint = layer_sensitivities(eq, x, "adjoint")
    assert (used, used_adjoint) == ("direct", "adjoint")
    for q, row in direct.items():
        for name, d in row.items():
            assert adjoint[q][name] == pytest.approx(d, rel=1e-9, abs=1e-12 * max(1.0, abs(d)))


@pytest.mark.parametrize("formulation", ["mixed", "condensed"])
@pytest.mark.parametrize("model", ["partially-rough", "rough"])
def test_residual_parameter_derivatives_match_differences(model, formulation):
    """d R/d(e_n, e_t, tan theta, M, beta) at fixed unknowns against a fourth-order difference of the
    residual. The residual's terms are of size c M ~ 100 and each carries a rounding of
    1e-16 of it: the difference with step h is good to about 1e-14/h relative to them (1e-9 at
    h = 1e-5), and its truncation is O(h^4)."""
    s = setup(Scene(model=model, e_n=0.7 if model == "partially-rough" else 0.6, e_t=0.9, h=60.0, formulation=formulation))
    eq, x, *_ = solve_on(LayerSpace(initial_mesh(s.scales, None), 3), s)
    p = eq.parameters

    def residual(name, value):
        if name in ("e_n", "e_t"):
            m = p.material
            entries = {"e_n": m.e_n, "e_t": m.e_t, name: value}
            return eq.with_parameters(material=Material(m.model, pair=m.pair, **entries)).residual(x)
        return eq.with_parameters(**{name: value}).residual(x)

    for name, value in (("e_n", p.material.e_n), ("e_t", p.material.e_t), ("tan_theta", p.tan_theta),
                        ("mass", p.mass), ("beta", p.beta)):
        h = 1e-5 * max(abs(value), 1.0)
        difference = sum(w * residual(name, value + k * h) for k, w in WEIGHTS.items()) / (12 * h)
        exact = eq.parameter_derivative(x, name)
        scale = np.max(np.abs(difference))
        assert np.max(np.abs(exact - difference)) <= 1e-8 * scale, name


def test_sensitivities_in_the_summary():
    solution = solve(Scene(e_n=0.7, h=60.0), sensitivities=True)
    summary = solution.summary()
    assert summary["sensitivities"]["T_base"]["beta"] == solution.sensitivities["T_base"]["beta"]
    assert set(summary["sensitivity_error_estimate"]) == set(QUANTITIES)
    assert "sensitivities" not in solve(Scene(e_n=0.7, h=60.0)).summary()


def test_unknown_local_parameter_is_rejected():
    from fem_chute.physics.parameters import direction

    with pytest.raises(InvalidInputError, match="e_n, e_t, tan_theta"):
        direction(Material("rough", 0.7, 1.0), "e_w")


@pytest.mark.parametrize("entries", [dict(e_n=0.8, e_t=0.9, phi_o=0.6, beta=1.0),
                                     dict(model="rough", e_n=0.6, e_t=0.9, theta_deg=31.5, beta=3.0)],
                         ids=["partially-rough-phi", "rough-theta"])
def test_hstop_sensitivities_match_differences_of_the_closed_form(entries):
    """The closed form is exact to rounding (the Bessel root to 8.9e-16 relative), so the
    fourth-order difference with h = 1e-5 is good to ~1e-16/1e-5 = 1e-11 relative plus O(h^4)."""
    from fem_chute.physics.hstop import dense_limit_hstop
    from fem_chute.scene import bulk_for
    from fem_chute.solvers.hstop_sensitivity import hstop_sensitivities

    scene = Scene(**entries)
    S = hstop_sensitivities(scene)
    assert S.parameters == tuple(n for n in scene_parameters(scene) if n != "h")
    for name in S.parameters:
        h = 1e-5
        stops = {k: dense_limit_hstop(s.material, bulk_for(s), s.base_condition)
                 for k, s in ((k, scene.with_changes(**{name: getattr(scene, name) + k * h})) for k in WEIGHTS)}
        for q in ("h_stop", "M_stop"):
            fd = difference({k: getattr(v, q) for k, v in stops.items()}, h)
            assert S[q][name] == pytest.approx(fd, rel=1e-8), (q, name)


def test_cli_solve_and_hstop_sensitivities(capsys):
    import json

    from fem_chute.cli import main

    assert main(["solve", "--e-n", "0.7", "--h", "60", "--sensitivities", "--json", "--no-progress"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report["sensitivities"]) == set(QUANTITIES)
    assert set(report["sensitivities"]["froude"]) == {"e_n", "e_t", "phi_o", "h", "beta"}
    assert set(report["sensitivity_error_estimate"]["froude"]) == {"e_n", "e_t", "phi_o", "h", "beta"}
    assert main(["hstop", "--e-n", "0.8", "--beta", "1", "--method", "closed-form", "--sensitivities", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["sensitivities"]["h_stop"]["beta"] > 0          # a more dissipative base stops thicker layers
    assert main(["hstop", "--simplified", "--A-d2", "0.1", "--beta", "1", "--sensitivities"]) == 2


def test_first_order_standard_deviations_against_a_small_monte_carlo():
    """e_n = 0.7 +- 0.0005 and beta d = 1 +- 0.01, independent: the first-order standard deviation
    sigma_q = (sum_i (dq/dp_i sigma_i)^2)^(1/2) against N = 24 seeded samples of the model.
    On the same samples the linearised model q_0 + g . delta has a spread that differs from the
    model's only by its curvature (T_base's spread differs by 7 % at e_n +- 0.003; it scales with the
    inputs' spread: about 1 % here) and the values'
    errors (rtol 1e-7): asserted within 2 %. Against the population value sigma_q, a sample standard
    deviation of N normal values has the relative standard error 1/(2 (N - 1))^(1/2) = 0.147:
    asserted within 3 of them plus the 2 %."""
    scene = Scene(e_n=0.7, h=60.0, beta=1.0, rtol=1e-7)
    base = solve(scene, sensitivities=True)
    S = base.sensitivities
    sd = np.array([0.0005, 0.01])
    inputs = {"e_n": sd[0], "beta": sd[1]}
    linear = S.propagate(inputs)
    rng = np.random.default_rng(7)
    n = 24
    deltas = rng.standard_normal((n, 2)) * sd
    samples = [solve(scene.with_changes(e_n=0.7 + a, beta=1.0 + b)) for a, b in deltas]
    bound = 3.0 / np.sqrt(2 * (n - 1)) + 0.02
    for q in ("T_base", "T_max", "chi_base", "flow_rate", "froude"):
        g = np.array([S[q]["e_n"], S[q]["beta"]])
        assert linear[q] == pytest.approx(float(np.hypot(*(g * sd))), rel=1e-12)
        observed = np.std([getattr(s, q) for s in samples], ddof=1)
        assert observed == pytest.approx(np.std(deltas @ g, ddof=1), rel=0.02), q
        assert abs(observed / linear[q] - 1.0) <= bound, (q, observed, linear[q])
    with pytest.raises(InvalidInputError, match="no sensitivities"):
        S.propagate({"e_w": 0.1})


def test_hstop_sensitivities_by_continuation_agree_with_the_closed_form():
    """The bordered system along the amplitude branch, extrapolated to zero amplitude, against the
    exact derivative of the closed form: within the continuation's own estimate (the extrapolation's
    change and the degree p+1 space's)."""
    from fem_chute.solvers.hstop_sensitivity import hstop_sensitivities

    scene = Scene(e_n=0.8, e_t=0.9, phi_o=0.6, beta=1.0)
    exact = hstop_sensitivities(scene, "closed-form")
    by_continuation = hstop_sensitivities(scene, "continuation")
    assert "bordered" in by_continuation.method
    for q in ("h_stop", "M_stop"):
        for name in exact.parameters:
            assert abs(by_continuation[q][name] - exact[q][name]) <= by_continuation.error_estimate[q][name], (q, name)
            assert by_continuation.error_estimate[q][name] < 1e-4 * abs(exact[q][name])
    with pytest.raises(InvalidInputError, match="method"):
        hstop_sensitivities(scene, "guess")
