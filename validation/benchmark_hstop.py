"""Benchmark: the wall time of one complete-model h_stop to 1e-8 (issue 4's target: well under a second
on one core), and where that time goes.

Case: the Fig. 10 scene (partially rough, e_n = 0.8, e_t = 1, Torquato, phi_o = 0.6, beta d = 1),
whose h_stop is 42.3807 d (so the paper's h = 40 d does not flow). One call is
``solvers.hstop.complete_hstop`` with its defaults (degree 4, four decades of amplitude
continuation, the degree-5 re-solve for the error estimate, the closed form and the FE
eigenproblem beside it): what ``fem-chute hstop`` runs.

Method: BLAS/OpenMP pools are limited to one thread (set before numpy is imported, when run as a
script) so that "one core" holds; one untimed warm-up call (imports, first-call caches), then
``repeats`` calls timed with ``time.perf_counter``; reported are the median, the minimum and
maximum, the quartiles and every time, with the load average before and after (the machine is
shared, so the spread matters), and for every call its h_stop, error estimate and difference
from the closed form (each call must reach 1e-8 relative). One more call under cProfile gives
the profile: exclusive time grouped by source file, inclusive time of the functions that
dominate, and the top entries.

Run ``python3 -m validation.benchmark_hstop [--repeats N]``; it writes
``validation/results/benchmark_hstop.json`` (the committed table) unless ``--output`` says otherwise.
The committed table measures a commit, not a working tree with other developers' edits:

    git archive HEAD fem_chute | tar -x -C /tmp/fem_head
    cd /tmp && FEM_CHUTE_BENCHMARK_SOURCE="git archive of HEAD" \
        PYTHONPATH=/tmp/fem_head:/path/to/repo python3 -m validation.benchmark_hstop --output /path/to/repo/validation/results/benchmark_hstop.json
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import cProfile        # noqa: E402
import platform        # noqa: E402
import pstats          # noqa: E402
import time            # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np     # noqa: E402

from fem_chute.io.jsonio import write_json  # noqa: E402
from fem_chute.physics.material import Material  # noqa: E402
from fem_chute.solvers.hstop import complete_hstop  # noqa: E402

CASE = dict(model="partially-rough", e_n=0.8, e_t=1.0, pair="torquato", phi_o=0.6, beta=1.0)
TARGET_SECONDS = 1.0          # "well under a second": the median should be below this
REQUIRED_ACCURACY = 1e-8      # relative, issue 4
DEFAULT_REPEATS = 9
RESULT = Path(__file__).resolve().parent / "results" / "benchmark_hstop.json"

#: inclusive time of these functions (they nest: not a partition)
HOT_FUNCTIONS = {
    "march_to_stop": "amplitude continuation towards the stop (march_to_stop)",
    "discretisation_change": "degree p+1 re-solve for the error estimate",
    "linear_limit_length": "linear-limit FE eigenproblem",
    "density_for_normal_stress": "inverting F(chi) T = c m for chi at every quadrature point",
    "rheology": "Table 1 rheology with derivatives (dual numbers)",
    "assemble": "scikit-fem assembly",
    "bmat": "building the bordered (amplitude) system, scipy.sparse.bmat",
    "splu": "sparse LU factorisations",
    "spsolve": "sparse direct solves",
}


def _one_call():
    material = Material(CASE["model"], CASE["e_n"], CASE["e_t"], CASE["pair"])
    return complete_hstop(material, phi_o=CASE["phi_o"], beta=CASE["beta"])


def _group(filename: str) -> str:
    """Coarse location of a profiled function: a fem_chute module, or the library it belongs to."""
    path = filename.replace("\\", "/")
    if "/fem_chute/" in path:
        return "fem_chute/" + path.split("/fem_chute/", 1)[1]
    for library in ("skfem", "scipy", "numpy"):
        if f"/{library}/" in path:
            return library
    return "python/builtins"


def profile_call() -> dict:
    profiler = cProfile.Profile()
    profiler.enable()
    _one_call()
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = sum(entry[2] for entry in stats.stats.values())          # tottime: a partition of the run
    by_group: dict[str, float] = {}
    for (filename, _, _), (_, _, tottime, _, _) in stats.stats.items():
        by_group[_group(filename)] = by_group.get(_group(filename), 0.0) + tottime
    inclusive = {}
    for key, description in HOT_FUNCTIONS.items():
        cumulative = [ct for (f, _, name), (_, _, _, ct, _) in stats.stats.items() if name == key]
        if cumulative:
            inclusive[key] = {"what": description, "seconds": max(cumulative), "fraction": max(cumulative) / total}
    top = sorted(stats.stats.items(), key=lambda item: -item[1][2])[:12]
    return {
        "profiled_seconds": total,
        "exclusive_by_file": dict(sorted(((k, {"seconds": v, "fraction": v / total}) for k, v in by_group.items()),
                                         key=lambda kv: -kv[1]["seconds"])),
        "inclusive": inclusive,
        "top_exclusive": [{"function": f"{_group(f)}:{line}({name})", "calls": nc, "seconds": tt}
                          for (f, line, name), (_, nc, tt, _, _) in top],
    }


def measure(repeats: int = DEFAULT_REPEATS, *, warm_up: bool = True, profile: bool = True) -> dict:
    if warm_up:
        _one_call()
    load_before = os.getloadavg()
    times, runs = [], []
    for _ in range(repeats):
        started = time.perf_counter()
        result = _one_call()
        times.append(time.perf_counter() - started)
        runs.append({"h_stop": result.h_stop, "error_estimate": result.error_estimate,
                     "relative_error_estimate": result.error_estimate / result.h_stop,
                     "relative_difference_from_closed_form": result.relative_difference})
    load_after = os.getloadavg()
    q1, median, q3 = (float(v) for v in np.percentile(times, [25, 50, 75]))
    accurate = all(r["relative_error_estimate"] <= REQUIRED_ACCURACY
                   and r["relative_difference_from_closed_form"] <= REQUIRED_ACCURACY for r in runs)
    out = {
        "case": CASE, "h_stop": runs[-1]["h_stop"], "closed_form": result.closed_form, "method": result.method,
        "repeats": repeats, "median_seconds": median, "min_seconds": min(times), "max_seconds": max(times),
        "quartiles_seconds": [q1, q3], "times_seconds": times,
        "target_seconds": TARGET_SECONDS, "meets_target": median < TARGET_SECONDS,
        "required_relative_accuracy": REQUIRED_ACCURACY, "every_run_reaches_accuracy": accurate, "runs": runs,
        "source": _source_state(),
        "environment": {"python": platform.python_version(), "numpy": np.__version__,
                        "scipy": __import__("scipy").__version__, "scikit-fem": _skfem_version(),
                        "machine": platform.machine(), "cpus": os.cpu_count(),
                        "threads": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")},
                        "load_average_before": load_before, "load_average_after": load_after},
    }
    if profile:
        out["profile"] = profile_call()
    return out


def _source_state() -> dict:
    """Which fem_chute was measured: its path and, for the repository's own package, the commit and
    the package files with uncommitted changes (other developers work in the same tree, so a time
    belongs to the code as it was). A package imported from elsewhere (``PYTHONPATH`` pointing at a
    ``git archive`` of a commit) is named by ``FEM_CHUTE_BENCHMARK_SOURCE`` if set."""
    import subprocess

    import fem_chute
    package = Path(fem_chute.__file__).resolve().parent
    root = Path(__file__).resolve().parents[1]
    out = {"package_path": str(package), "description": os.environ.get("FEM_CHUTE_BENCHMARK_SOURCE")}
    try:
        out["repository_commit"] = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                                                  text=True).stdout.strip()
        if package == root / "fem_chute":
            status = subprocess.run(["git", "status", "--porcelain", "fem_chute"], cwd=root, capture_output=True,
                                    text=True).stdout.split("\n")
            out["uncommitted_package_files"] = [line[3:] for line in status if line.strip()]
    except OSError:  # pragma: no cover - git missing
        out["repository_commit"] = "unknown"
    return out


def _skfem_version() -> str:
    try:
        from importlib.metadata import version
        return version("scikit-fem")
    except Exception:  # pragma: no cover - metadata missing in an odd install
        return "unknown"


def report(result: dict) -> str:
    lines = [f"complete-model h_stop (Fig. 10 scene) = {result['h_stop']:.10g} d "
             f"(closed form {result['closed_form']:.10g} d)",
             f"  {result['repeats']} runs: median {result['median_seconds']:.3f} s, min {result['min_seconds']:.3f} s, "
             f"max {result['max_seconds']:.3f} s, quartiles {result['quartiles_seconds'][0]:.3f}-"
             f"{result['quartiles_seconds'][1]:.3f} s (target < {result['target_seconds']:g} s: "
             f"{'met' if result['meets_target'] else 'NOT met'})",
             f"  every run within {result['required_relative_accuracy']:g} relative: {result['every_run_reaches_accuracy']}",
             f"  load average before/after: {result['environment']['load_average_before'][0]:.2f} / "
             f"{result['environment']['load_average_after'][0]:.2f} on {result['environment']['cpus']} CPUs"]
    if "profile" in result:
        p = result["profile"]
        lines.append(f"  profile ({p['profiled_seconds']:.2f} s under cProfile), inclusive:")
        for key, entry in p["inclusive"].items():
            lines.append(f"    {entry['fraction']:6.1%}  {entry['what']}")
        lines.append("  exclusive by file:")
        for key, entry in list(p["exclusive_by_file"].items())[:8]:
            lines.append(f"    {entry['fraction']:6.1%}  {key}")
    return "\n".join(lines)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(prog="python3 -m validation.benchmark_hstop")
    parser.add_argument("--repeats", type=int, default=DEFAULT_REPEATS)
    parser.add_argument("--output", default=str(RESULT), help="JSON file for the table")
    args = parser.parse_args()
    result = measure(args.repeats)
    print(report(result))
    print(f"written: {write_json(result, args.output)}")
