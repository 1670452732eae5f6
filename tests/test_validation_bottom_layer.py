"""validation/bottom_layer.py: complete model -> inner equation (4.5) -> dense limit (4.24)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # the repository root holds validation/
from validation import bottom_layer  # noqa: E402


@pytest.fixture(scope="module")
def results(quick_validation):
    return quick_validation("bottom_layer")


def test_all_checks_pass(results):
    assert [c["name"] for c in results["checks"] if not c["passed"]] == []


def test_orders(results):
    s = results["summary"]
    assert s["order_in_delta_over_h"]["orders"] == pytest.approx([1.049, 1.023], abs=0.01)
    assert s["order_in_inverse_chi_o"]["orders"] == pytest.approx([-1.078, -1.036], abs=0.01)
    assert s["limit_error_times_chi_o"] == pytest.approx(0.748, abs=0.01)


def test_grid_approaches_the_dense_profile(results):
    grid = results["summary"]["complete_vs_dense"]["grid"]
    errors = {(g["phi_o"], g["h"]): g["complete_vs_dense"] for g in grid}
    assert errors[(0.63, 800.0)] < 0.2 * errors[(0.6, 800.0)]


@pytest.mark.slow
def test_full_run_passes():
    full = bottom_layer.compute(quick=False)
    assert [c["name"] for c in full["checks"] if not c["passed"]] == []
