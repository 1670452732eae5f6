"""validation/calibration.py: R_c from the bottom-layer temperature, Pouliquen's h_stop law, the Froude fits."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # the repository root holds validation/
from validation import calibration  # noqa: E402


@pytest.fixture(scope="module")
def results(quick_validation):
    return quick_validation("calibration")


def test_all_checks_pass(results):
    assert [c["name"] for c in results["checks"] if not c["passed"]] == []


def test_R_c_recovery(results):
    cases = {c["phi_o"]: c for c in results["summary"]["alpha"]}
    # the tail decays at the complete model's linear rate; (4.20) then gives R_c to the fit's accuracy
    for c in cases.values():
        assert abs(c["tail_vs_alpha_H"]) < calibration.TAIL_TOLERANCE
        assert c["R_c_420_error"] == pytest.approx(2 * c["tail_vs_alpha_H"], abs=1e-4)   # R_c ~ alpha^2
    # the paper's dense-limit (4.24) errs at O(1/chi_o): about -3.5/chi_o here (H = 2 alpha^2 (1 - 1.75/chi_o))
    for c in cases.values():
        assert c["R_c_424_limit_error"] * c["chi_o"] == pytest.approx(-3.5, rel=0.15)
        assert c["noisy"]["R_c_relative_sd"] < 0.02          # 0.5 % noise: R_c to about 1-1.5 %


def test_tanh_profile_and_R_c_formulas():
    y = np.linspace(0.0, 5.0, 6)
    assert calibration.tanh_psi(y, 0.0, 1.0) == pytest.approx(np.ones(6))
    assert calibration.tanh_psi(0.0, 0.5, 2.0) == pytest.approx(1.0 / 3.0)


def test_pouliquen_and_froude_fits(results):
    s = results["summary"]
    assert {(p["e_n"], p["e_t"]) for p in s["pouliquen"]} == {(0.85, 1.0), (0.8, 1.0), (0.7, 1.0), (0.8, 0.8)}
    assert all(p["theta_1_deg"] < p["theta_c_deg"] for p in s["pouliquen"])
    froude = s["froude"][0]
    assert froude["b_spread"] < 0.05 and all(abs(a["b_vs_bagnold"]) < 0.03 for a in froude["angles"])
