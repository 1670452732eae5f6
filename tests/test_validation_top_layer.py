"""validation/top_layer.py: C, the printed fit (5.10), the paper's shooting, Fig. 11."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # the repository root holds validation/
from validation import top_layer  # noqa: E402


@pytest.fixture(scope="module")
def results(quick_validation):
    return quick_validation("top_layer")


def test_all_checks_pass(results):
    assert [c["name"] for c in results["checks"] if not c["passed"]] == []


def test_constant_and_the_papers_numbers(results):
    s = results["summary"]
    assert s["C"] == pytest.approx(0.742149472920, abs=1e-12)
    assert s["shooting"]["paper_start"] == pytest.approx(0.7424976, abs=2e-7)   # = (5.10)'s 0.742498
    assert s["polynomial"]["max_relative_error"] == pytest.approx(5.886e-4, abs=2e-6)


def test_figure_11_lengths(results):
    rows = {r["phi_o"]: r for r in results["summary"]["fig11"]["rows"]}
    assert rows[0.63]["l_chi"] == pytest.approx(88.7, abs=0.2)
    assert rows[0.63]["l_phi"] == pytest.approx(5.78, abs=0.02)


@pytest.mark.slow
def test_full_run_passes():
    full = top_layer.compute(quick=False)
    assert [c["name"] for c in full["checks"] if not c["passed"]] == []
