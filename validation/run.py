"""Run every validation script: figures per section, one JSON summary and the report (``fem-chute validate``).

``run_all(quick, outdir)`` imports the section modules (bulk, bottom_layer, top_layer, uniform
and, when present, hstop, fixed_top, dynamics and calibration), calls ``compute(quick)`` and
``make_figures(results, outdir/<name>)`` for each, and writes ``outdir/validation_summary.json``
with every section's summary, checks, report records and wall time, and from it
``outdir/report.md`` (``validation.report``: the paper's figures, values and checks beside ours).
``passed`` is True when every check of every section passed.

``python3 -m validation.run [--quick] --output DIR`` does the same from the command line; the
committed full report is ``python3 -m validation.run --output validation/results/report``.
"""

from __future__ import annotations

import importlib
import importlib.util
import time
from pathlib import Path

from fem_chute.io.jsonio import write_json

from .report import write_report

SECTIONS = ("bulk", "bottom_layer", "top_layer", "uniform", "hstop", "fixed_top", "dynamics", "calibration")
#: run when they exist (fixed_top: the paper's top condition; dynamics: beyond the steady state;
#: calibration: R_c from the bottom layer and the flow-rule fits)
OPTIONAL = ("hstop", "fixed_top", "dynamics", "calibration")


def _section(name: str):
    package = __name__.rpartition(".")[0] or "validation"
    if name in OPTIONAL and importlib.util.find_spec(f"{package}.{name}") is None:
        return None
    return importlib.import_module(f"{package}.{name}")


def run_all(quick: bool = False, outdir="validation/output") -> dict:
    outdir = Path(outdir)
    summary = {"quick": bool(quick), "sections": {}}
    start = time.perf_counter()
    for name in SECTIONS:
        module = _section(name)
        if module is None:
            summary["sections"][name] = {"skipped": f"validation/{name}.py is absent"}
            continue
        t0 = time.perf_counter()
        results = module.compute(quick=quick)
        figures = module.make_figures(results, outdir / name)
        summary["sections"][name] = section_summary(results, figures, time.perf_counter() - t0)
        checks = results["checks"]
        print(f"{name}: {sum(c['passed'] for c in checks)}/{len(checks)} checks passed "
              f"({time.perf_counter() - t0:.1f} s)")
    sections = [s for s in summary["sections"].values() if "passed" in s]
    summary["passed"] = all(s["passed"] for s in sections)
    summary["failed_checks"] = [f"{name}: {c['name']}" for name, s in summary["sections"].items()
                                for c in s.get("checks", []) if not c["passed"]]
    summary["seconds"] = time.perf_counter() - start
    write_json(summary, outdir / "validation_summary.json")
    summary["report"] = str(write_report(summary, outdir))
    return summary


def section_summary(results: dict, figures, seconds: float) -> dict:
    """One section's entry of the summary: pass/fail, checks, summary, report records, figure files."""
    checks = results["checks"]
    return {"passed": all(c["passed"] for c in checks), "seconds": seconds, "checks": checks,
            "summary": results["summary"], "report": results.get("report", {}),
            "figures": [str(p) for p in figures or []]}


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(prog="python3 -m validation.run")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--output", default="validation/output")
    args = parser.parse_args()
    result = run_all(args.quick, args.output)
    print(f"passed: {result['passed']} in {result['seconds']:.1f} s; summary in {args.output}/validation_summary.json, "
          f"report in {result['report']}")
