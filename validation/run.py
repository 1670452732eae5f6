"""Run every validation script: figures per section and one JSON summary (``fem-chute validate``).

``run_all(quick, outdir)`` imports the section modules (bulk, bottom_layer, top_layer, uniform
and, when present, hstop and fixed_top), calls ``compute(quick)`` and ``make_figures(results, outdir/<name>)``
for each, and writes ``outdir/validation_summary.json`` with every section's summary, checks and
wall time. ``passed`` is True when every check of every section passed.
"""

from __future__ import annotations

import importlib
import importlib.util
import time
from pathlib import Path

from fem_chute.io.jsonio import write_json

SECTIONS = ("bulk", "bottom_layer", "top_layer", "uniform", "hstop", "fixed_top")
OPTIONAL = ("hstop", "fixed_top")   # the h_stop script (issue 4) and the fixed top (issue 14) are run when they exist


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
        checks = results["checks"]
        summary["sections"][name] = {
            "passed": all(c["passed"] for c in checks), "seconds": time.perf_counter() - t0,
            "checks": checks, "summary": results["summary"], "figures": [str(p) for p in figures or []]}
        print(f"{name}: {sum(c['passed'] for c in checks)}/{len(checks)} checks passed "
              f"({time.perf_counter() - t0:.1f} s)")
    sections = [s for s in summary["sections"].values() if "passed" in s]
    summary["passed"] = all(s["passed"] for s in sections)
    summary["failed_checks"] = [f"{name}: {c['name']}" for name, s in summary["sections"].items()
                                for c in s.get("checks", []) if not c["passed"]]
    summary["seconds"] = time.perf_counter() - start
    write_json(summary, outdir / "validation_summary.json")
    return summary


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(prog="python3 -m validation.run")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--output", default="validation/output")
    args = parser.parse_args()
    result = run_all(args.quick, args.output)
    print(f"passed: {result['passed']} in {result['seconds']:.1f} s; summary in {args.output}/validation_summary.json")
