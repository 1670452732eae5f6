"""Validity warnings (physics/validity.py): each check, its threshold from the asymptotics' own error,
and every result carrying them (library objects, CLI text and --json) without changing a number."""

import json

import numpy as np
import pytest
from scipy.optimize import brentq

from fem_chute import solve_tiered
from fem_chute.cli import EXIT_OK, main
from fem_chute.physics import validity
from fem_chute.physics.asymptotics import top_layer_far_field_coefficients
from fem_chute.physics.bulk import bulk_state
from fem_chute.physics.material import Material
from fem_chute.scene import Scene, bulk_for
from fem_chute.solvers.hstop import simplified_model_hstop
from fem_chute.solvers.layer import solve
from fem_chute.sweep import hstop_record, simplified_hstop_record

FOUR = {"dilute_bulk", "packing_above_random_close", "thinner_than_a_particle", "boundary_layer_not_separated"}


def codes(warnings):
    return {w["code"] if isinstance(w, dict) else w.code for w in warnings}


def run_json(capsys, *argv):
    code = main([str(a) for a in argv] + ["--json"])
    return code, json.loads(capsys.readouterr().out)


# --- the acceptance scenes of the command line ---------------------------------------------------------------

def test_carnahan_starling_at_e_n_07_warns_packing_above_random_close(capsys):
    code, data = run_json(capsys, "solve", "--pair", "carnahan-starling", "--e-n", "0.7")
    assert code == EXIT_OK and data["phi_base"] > 0.8
    assert codes(data["warnings"]) == {"packing_above_random_close"}
    assert "0.8001" in data["warnings"][0]["message"]


def test_a_steep_incline_at_e_n_08_warns_dilute_bulk(capsys):
    code, data = run_json(capsys, "solve", "--e-n", "0.8", "--theta-deg", "25")
    assert code == EXIT_OK and data["phi_o"] == pytest.approx(0.1345, abs=1e-4)
    assert codes(data["warnings"]) == {"dilute_bulk"}


def test_the_default_scene_has_none_of_the_four(capsys):
    code, data = run_json(capsys, "solve")
    assert code == EXIT_OK and data["warnings"] == []
    code, data = run_json(capsys, "hstop")
    assert code == EXIT_OK and data["warnings"] == []
    code, data = run_json(capsys, "bulk")
    assert code == EXIT_OK and data["warnings"] == []


def test_warnings_are_lines_of_the_human_summary(capsys):
    assert main(["solve", "--e-n", "0.8", "--h", "60"]) == EXIT_OK
    assert "warning (boundary_layer_not_separated): the bottom boundary layer" in capsys.readouterr().out
    assert main(["bulk", "--e-n", "0.8", "--theta-deg", "25"]) == EXIT_OK
    assert "warning (dilute_bulk)" in capsys.readouterr().out
    assert main(["hstop", "--simplified", "--A-d2", "1", "--beta", "1"]) == EXIT_OK
    assert "warning (thinner_than_a_particle): h_stop = 0.8961 d" in capsys.readouterr().out


# --- each check and its threshold ----------------------------------------------------------------------------

@pytest.mark.parametrize("model", ["partially-rough", "rough"])
@pytest.mark.parametrize("pair", ["torquato", "carnahan-starling"])
def test_dilute_threshold_lies_where_the_paper_ends_the_dense_range(model, pair):
    """dense_limit_error = 1/3 at phi_o = 0.30-0.31 (chi_o ~ 2.5) for both models and pair functions,
    the paper's own lower end of the dense range (section 3: 'greater than about 0.3')."""
    material = Material(model, 0.7, 1.0, pair)
    error = lambda phi: validity.dense_limit_error(material, phi, float(material.pair.chi(phi))) - validity.DILUTE_ERROR
    phi_star = brentq(error, 0.2, 0.5, xtol=1e-10)
    assert 0.29 < phi_star < 0.32 and 2.3 < float(material.pair.chi(phi_star)) < 2.7


def test_dense_limit_error_is_the_part_of_table_1_the_dense_limit_drops():
    material = Material("partially-rough", 0.7, 1.0, "torquato")
    state = bulk_state(material, phi_o=0.6)
    p = material.coefficient("p")
    # p = (6 phi/pi)(1 + 2 (2 - eps^2) phi chi): the dense limit keeps the second term only
    dropped = 6.0 * 0.6 / np.pi / float(p(0.6, state.chi_o))
    assert validity.dense_limit_error(material, 0.6, state.chi_o) >= dropped
    assert validity.dense_limit_error(material, 0.6, state.chi_o) == pytest.approx(0.024, abs=0.001)
    X = 0.6 * state.chi_o                      # about 0.3/X_o in general
    assert validity.dense_limit_error(material, 0.6, state.chi_o) == pytest.approx(0.3 / X, rel=0.25)
    assert validity.dilute_bulk(material, state) is None
    assert validity.dilute_bulk(material, bulk_state(material, phi_o=0.25)).code == "dilute_bulk"
    assert validity.dilute_bulk(material, bulk_state(material, phi_o=0.35)) is None


def test_separation_threshold_is_a_one_percent_top_layer_at_mid_depth():
    """At y = h/2 the top layer's far field psi - 1 = a_1/s^2, s = alpha (h/2)/delta, a_1 = 1/8, is
    exactly (thickness/h)^2: 1 % at the threshold thickness = h/10."""
    state = bulk_for(Scene())
    a1 = top_layer_far_field_coefficients(2)[1]
    for h in (20.0, 45.93, 100.0):
        s = state.alpha * (h / 2) / state.delta
        assert a1 / s**2 == pytest.approx((state.bottom_layer_thickness / h) ** 2, rel=1e-13)
    thickness = state.bottom_layer_thickness                       # 4.593 d
    assert validity.boundary_layer_not_separated(state, 10 * thickness * 1.001) is None
    assert validity.boundary_layer_not_separated(state, 10 * thickness * 0.999).code == "boundary_layer_not_separated"


def test_thin_layers_and_dense_packings():
    state = bulk_for(Scene())
    material = Scene().material
    assert validity.thinner_than_a_particle(1.0) is None and validity.thinner_than_a_particle(0.99).code
    assert validity.packing_above_random_close(0.64, material.pair) is None
    assert validity.packing_above_random_close(0.6401, material.pair).code == "packing_above_random_close"
    assert codes(validity.layer_warnings(material, state, 0.5)) == {"thinner_than_a_particle",
                                                                      "boundary_layer_not_separated"}
    # the layer compacts to phi_c as it stops: beyond 0.64 for Carnahan-Starling (phi_c = 1)
    cs = Material("partially-rough", 0.7, 1.0, "carnahan-starling")
    assert codes(validity.hstop_warnings(13.0, cs, bulk_state(cs, phi_o=0.6), cs.pair.phi_c)) == {
        "packing_above_random_close"}
    assert validity.hstop_warnings(13.0, material, state, material.pair.phi_c) == ()


# --- every result carries them, and they change no number ----------------------------------------------------

def test_library_results_carry_warnings():
    thin = simplified_model_hstop(1.0, 1.0, method="continuation")
    assert codes(thin.warnings) == {"thinner_than_a_particle"} and codes(thin.summary()["warnings"]) == codes(
        thin.warnings)
    assert codes(simplified_hstop_record(1.0, 1.0, "closed-form")["warnings"]) == {"thinner_than_a_particle"}
    cs = Scene(pair="carnahan-starling")
    # (its stop is subcritical: 'closed-form' refuses, the default gives the fold)
    assert codes(hstop_record(cs)["warnings"]) == codes(hstop_record(cs, "continuation")["warnings"]) == {
        "packing_above_random_close"}
    tiers = []
    for scene, tolerance in ((Scene(h=40.0), 0.3), (Scene(e_n=0.8, h=60.0), 0.5)):
        tiered = solve_tiered(scene, tolerance, ["flow_rate"])
        tiers.append(tiered.tier)
        assert codes(tiered.warnings) == codes(tiered.summary()["warnings"]) == {"boundary_layer_not_separated"}
    assert tiers == ["composite", "complete"]


def test_a_warning_never_changes_a_number(monkeypatch):
    from fem_chute.solvers import layer

    scene = Scene(pair="carnahan-starling", h=60.0)
    warned = solve(scene)
    assert codes(warned.warnings) == {"packing_above_random_close"}
    monkeypatch.setattr(layer, "layer_warnings", lambda *args: ())
    plain = solve(scene)
    assert plain.warnings == ()
    assert {k: v for k, v in warned.summary().items() if k != "warnings"} == {
        k: v for k, v in plain.summary().items() if k != "warnings"}
    for name, values in warned.profiles.as_dict().items():
        np.testing.assert_array_equal(values, getattr(plain.profiles, name))
