"""The work-precision script: its tables and figures from a quick run, and cost at matched error."""

import json

import pytest

from validation import benchmark_work_precision as wp


def test_quick_run_writes_tables_and_figures(tmp_path):
    out = wp.run(["simplified"], quick=True, outdir=tmp_path, details=tmp_path / "details", budget=0.0, most=2)
    assert (tmp_path / "details" / "work_precision.json").exists() and (tmp_path / "work_precision.csv").exists()
    assert (tmp_path / "work_precision_simplified.pdf").exists() and (tmp_path / "details" / "work_precision_simplified.png").exists()
    assert (tmp_path / "work_precision_ratios.md").read_text().count("| simplified |") == 2 * len(wp.TARGETS)
    stored = json.loads((tmp_path / "details" / "work_precision.json").read_text())
    families = {r["family"] for r in stored["runs"]}
    assert {"Chebyshev", "solve_bvp"} <= families and any(f.startswith("FE") for f in families)
    for row in out["rows"]:
        assert row["converged"] and set(row["errors"]) == set(wp.SCENES["simplified"].quantities)
        assert row["wall_base"] > 0 and row["wall_all"] > 0


def test_cost_at_matched_error_takes_the_cheapest_run_below_the_target():
    rows = [{"family": "A", "converged": True, "errors": {"x": 1e-3}, "wall": 1.0},
            {"family": "A", "converged": True, "errors": {"x": 1e-7}, "wall": 3.0},
            {"family": "A", "converged": False, "errors": {}, "wall": 0.1},
            {"family": "A", "converged": True, "errors": {"x": 1e-8}, "wall": 2.0}]
    assert wp.cost_at(rows, "A", 1e-6, ("x",), "wall") == pytest.approx(2.0)
    assert wp.cost_at(rows, "A", 1e-2, ("x",), "wall") == pytest.approx(1.0)
    assert wp.cost_at(rows, "A", 1e-9, ("x",), "wall") is None
