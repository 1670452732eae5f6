"""h_stop: continuation to the stop against the closed forms and the linear-limit eigenproblem."""

import functools
import itertools

import numpy as np
import pytest

from fem_chute.errors import BelowHStop, StressRatioUnattainable
from fem_chute.physics.hstop import J01, simplified_hstop
from fem_chute.physics.material import Material
from fem_chute.scene import Scene
from fem_chute.solvers.hstop import complete_hstop, extrapolate_to_zero, simplified_hstop_continuation
from fem_chute.solvers.layer import solve

A_GRID = [1e-3, 1e-2, 0.1, 1.0, 10.0]
BETA_GRID = [1e-2, 1e-1, 1.0, 10.0, 100.0]


@pytest.mark.parametrize("A, beta", list(itertools.product(A_GRID, BETA_GRID)))
def test_simplified_continuation_matches_the_bessel_closed_form(A, beta):
    r = simplified_hstop_continuation(A, beta)
    assert r.relative_difference < 1e-8
    assert abs(r.eigenproblem - r.closed_form) < 1e-8 * r.closed_form
    assert r.error_estimate < 1e-8 * r.h_stop


def test_limits_73_and_74_with_their_exact_constants():
    """(7.3): h_stop A^(1/2) -> j_01 = 2.404826 (paper: 2.4); (7.4): h_stop A/beta -> 1 (paper: 0.95)."""
    for A in (1e-3, 0.1, 10.0):
        assert simplified_hstop(A, 1e9 * np.sqrt(A)) * np.sqrt(A) == pytest.approx(J01, rel=1e-8)
        assert simplified_hstop(A, 1e-7 * np.sqrt(A)) * A / (1e-7 * np.sqrt(A)) == pytest.approx(1.0, rel=1e-6)
    assert J01 == pytest.approx(2.404825557695773, rel=1e-15)


def test_fig17_stop_height_belongs_to_A_01_not_1():
    """Fig. 17 quotes h_stop = 5.55 d for A d^2 = 1, beta d = 1; (6.4) gives that at A d^2 = 0.1."""
    assert simplified_hstop(0.1, 1.0) == pytest.approx(5.545, abs=5e-4)
    assert simplified_hstop(1.0, 1.0) == pytest.approx(0.896, abs=5e-4)


MATERIALS = [("partially-rough", 0.7, 1.0), ("partially-rough", 0.8, 1.0), ("partially-rough", 0.8, 0.8)]


@functools.lru_cache(maxsize=None)
def complete(model, e_n, e_t):
    """complete_hstop at phi_o = 0.6, beta d = 1, with its branch points (computed once per material)."""
    points = []
    return complete_hstop(Material(model, e_n, e_t), phi_o=0.6, beta=1.0, callback=points.append), points


@pytest.mark.parametrize("model, e_n, e_t", MATERIALS)
def test_complete_model_continuation_matches_its_linear_limit(model, e_n, e_t):
    r, _ = complete(model, e_n, e_t)
    assert r.relative_difference < 1e-8
    assert abs(r.h_stop - r.closed_form) <= r.error_estimate          # the estimate covers the difference
    assert abs(r.eigenproblem - r.closed_form) < 1e-8 * r.closed_form
    assert r.compacted_thickness == pytest.approx(r.M_stop / 0.64)


def test_fig10_scene_h_stop_is_above_the_papers_40_d():
    r, _ = complete("partially-rough", 0.8, 1.0)
    assert r.h_stop == pytest.approx(42.3807, abs=1e-4) and r.h_stop > 40.0


def test_branch_is_linear_in_h_minus_h_stop_with_a_tau2_log_tau_correction():
    r, points = complete("partially-rough", 0.7, 1.0)
    M0 = r.closed_form * 0.6
    tail = [p for p in points if p.tau < points[0].tau * 1e-2]
    slopes = np.array([(p.p - M0) / p.tau for p in tail])          # mean T linear in M - M_stop
    assert np.ptp(slopes) < 0.02 * abs(slopes.mean())
    # the error of the linear extrapolation M - tau dM/dtau falls with a local exponent that
    # climbs towards 2 (t^2 ln t), which is why extrapolate_to_zero carries that term
    errors = np.array([abs(p.p - p.tau * p.dp_dtau - M0) for p in tail])
    taus = np.array([p.tau for p in tail])
    exponents = np.diff(np.log(errors)) / np.diff(np.log(taus))
    distinct = np.diff(np.log(taus)) < -0.5
    assert np.all(exponents[distinct][1:] < 2.0) and np.all(np.diff(exponents[distinct]) > 0)
    assert abs(extrapolate_to_zero(tail[-3], tail[-1], 1) - M0) < 1e-9 * M0


def test_flowing_down_to_1e_4_above_h_stop_and_static_below():
    scene = Scene(formulation="condensed")
    h_stop = complete("partially-rough", 0.7, 1.0)[0].h_stop
    amplitudes = []
    for distance in (1e-3, 1e-4):
        sol = solve(scene.with_changes(h=h_stop * (1 + distance), rtol=1e-6))
        assert sol.verification["passed"]
        amplitudes.append(sol.T_max / distance)
    assert amplitudes[1] == pytest.approx(amplitudes[0], rel=5e-3)    # T_max proportional to h - h_stop
    with pytest.raises(BelowHStop):
        solve(scene.with_changes(h=h_stop * (1 - 1e-4)))


def test_without_a_real_dense_root_the_branch_ends_at_finite_temperature():
    with pytest.raises(StressRatioUnattainable) as info:
        complete_hstop(Material("partially-rough", 0.7, 1.0), phi_o=0.5, beta=0.5)
    d = info.value.details
    assert 10.5 < d["h_end"] < 11.5 and d["T_base"] > 0.05 and d["dense_discriminant"] < 0


def test_with_q_c_negative_the_branch_ends_at_a_fold():
    r = complete_hstop(Material("rough", 0.8, 0.8), phi_o=0.6, beta=1e-4)
    assert "fold" in r.method and np.isnan(r.closed_form) and 250 < r.h_stop < 350
