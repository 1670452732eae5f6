"""validation/uniform.py: (5.13) and (6.4) against the complete model; the paper's scenes; run.py."""

import json
import sys
import types
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # the repository root holds validation/
from validation import run, uniform  # noqa: E402


@pytest.fixture(scope="module")
def results():
    return uniform.compute(quick=True)


def test_all_checks_pass(results):
    assert [c["name"] for c in results["checks"] if not c["passed"]] == []


def test_paper_base_case_has_no_flow_but_the_simplified_tier_does(results):
    base = results["summary"]["paper_scenes"][0]
    assert base["complete"]["reason"] == "below_h_stop"
    assert base["complete"]["h_stop"] == pytest.approx(42.38, abs=0.01)
    assert base["simplified_h_stop"] == pytest.approx(38.06, abs=0.01) and base["simplified"]["T_star_max"] > 0


def test_tier_differences(results):
    rows = results["summary"]["separated_scales"]["rows"]
    assert [r["h"] for r in rows] == [100.0, 400.0]
    assert results["summary"]["separated_scales"]["composite_vs_simplified_orders"] == pytest.approx([1.035], abs=0.01)
    assert rows[-1]["simplified_vs_complete"] == pytest.approx(0.0208, abs=5e-4)


def test_run_all_aggregates_and_skips_the_absent_hstop_script(tmp_path, monkeypatch):
    fake = types.SimpleNamespace(compute=lambda quick: {"summary": {"quick": quick}, "checks": [
        {"name": "a", "passed": True}, {"name": "b", "passed": False}]}, make_figures=lambda r, d: [])
    monkeypatch.setattr(run, "SECTIONS", ("fake", "hstop"))
    monkeypatch.setattr(run, "_section", lambda name: fake if name == "fake" else None)
    summary = run.run_all(quick=True, outdir=tmp_path)
    assert summary["passed"] is False and summary["failed_checks"] == ["fake: b"]
    assert "skipped" in summary["sections"]["hstop"]
    assert json.loads((tmp_path / "validation_summary.json").read_text())["sections"]["fake"]["summary"] == {"quick": True}


@pytest.mark.slow
def test_full_run_passes():
    full = uniform.compute(quick=False)
    assert [c["name"] for c in full["checks"] if not c["passed"]] == []
