"""Calibration and check of the a-priori error model of a solve's first mesh (``fem.mesh.FIRST_ERROR``).

``solve`` starts on ``fem.mesh.initial_mesh`` graded from the scene's scales at resolution r, and
BASE_REFINEMENT r in the base region (the base length and the bottom layer, graded from the wall),
r chosen by ``first_resolutions(rtol, p)`` from the a-priori model: at degree p the largest
relative error of the reported scalars is about E_p r^-(p+1).

1. ``calibrate``: the first solve's p+1 estimate of every reported scalar at r = 1 and r = 2 on the
   calibration scenes (the benchmark's complete-model scenes and flowing scenes of the fuzz box,
   ``validation/results/fuzz_scenes.csv.gz``, every k-th), for p = 1..5: the estimates at r = 1 set
   E_p, their ratio to those at r = 2 checks the exponent p + 1;
2. ``check``: ``solve`` as a user calls it, with the calibrated model, at rtol 1e-3, 1e-6 and 1e-9
   (p = 3) and 1e-6 (p = 2, 4, 5): how many scenes finish in one adaptive cycle, the elements, the
   wall time.

    nice -n 10 python -m validation.initial_mesh --n 80 --workers 2

writes ``validation/results/initial_mesh.{json,md}`` (``--check-only``: the check with the current
constants, keeping the stored calibration).
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import gzip  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
BASE_QUANTITIES, REST_QUANTITIES = ("T_base", "chi_base"), ("T_max", "flow_rate")
ORDERS = (1, 2, 3, 4, 5)
#: (rtol, p) of the check
CASES = ((1e-3, 3), (1e-6, 3), (1e-9, 3), (1e-6, 2), (1e-6, 4), (1e-6, 5))


def calibration_scenes(n: int) -> list[tuple[str, dict]]:
    """(name, Scene keyword arguments): the benchmark's complete-model scenes, then n flowing fuzz scenes
    evenly spread over the committed fuzz table."""
    from .benchmark_scenes import SCENES

    out = [(name, bench.scene.to_dict()) for name, bench in SCENES.items() if bench.scene is not None]
    rows = list(csv.DictReader(gzip.open(RESULTS / "fuzz_scenes.csv.gz", "rt")))
    flowing = [r for r in rows if r["outcome"] == "flowing"]
    for r in flowing[::max(1, len(flowing) // n)][:n]:
        scene = {k: r[k] for k in ("model", "pair")} | {k: float(r[k]) for k in ("e_n", "e_t", "h", "beta")}
        scene |= {"phi_o": float(r["phi_o"])} if r["phi_o"] else {"theta_deg": float(r["theta_deg"])}
        out.append((f"fuzz {r['index']}", scene))
    return out


def first_estimates(job) -> dict:
    """The first solve's relative p+1 estimate of each scalar on the initial mesh at (r, r_b), per degree."""
    from fem_chute.fem.mesh import BASE_REFINEMENT, initial_mesh
    from fem_chute.fem.space import LayerSpace
    from fem_chute.scene import Scene
    from fem_chute.solvers import layer
    from fem_chute.solvers.layer_setup import setup
    from fem_chute.solvers.routes import solve_on

    name, kwargs, orders, resolutions = job
    scene = Scene(**kwargs)
    out = {"name": name, "runs": []}
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        s = setup(scene)
        for order in orders:
            for r in resolutions:
                try:
                    mesh = initial_mesh(s.scales, resolution=r, base_resolution=BASE_REFINEMENT * r)
                    eq, x, *_ = solve_on(LayerSpace(mesh, order), s)
                    richer = LayerSpace(eq.space.mesh, order + 1)
                    eq_r, x_r, *_ = layer._richer_solution(richer, s, eq.transfer_to(x, richer))
                    q, q_r = layer.scalars(eq, x, scene.quantities), layer.scalars(eq_r, x_r, scene.quantities)
                    errors = {k: abs(q_r[k] - q[k]) / abs(q[k]) for k in q}
                    out["runs"].append({"order": order, "resolution": r, "n_elements": int(mesh.t.shape[1]),
                                        "solved_on": int(eq.space.n_elements), "errors": errors})
                except Exception as exc:  # noqa: BLE001 - recorded, the calibration goes on
                    out["runs"].append({"order": order, "resolution": r, "failed": f"{type(exc).__name__}: {exc}"})
    return out


def check_solve(job) -> dict:
    """``solve`` at (rtol, order) with the calibrated initial mesh: cycles, elements, estimate, time."""
    from fem_chute.scene import Scene
    from fem_chute.solvers.layer import solve

    name, kwargs, cases = job
    out = {"name": name, "runs": []}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for rtol, order in cases:
            scene = Scene(**{**kwargs, "rtol": rtol, "order": order})
            try:
                solve(scene)
                start = time.perf_counter()
                solution = solve(scene)
                seconds = time.perf_counter() - start
                history = solution.refinement_history
                out["runs"].append({"rtol": rtol, "order": order, "cycles": len(history),
                                    "first_elements": history[0]["n_elements"], "n_elements": solution.n_elements,
                                    "first_estimate": history[0]["max_relative_estimate"], "seconds": seconds})
            except Exception as exc:  # noqa: BLE001
                out["runs"].append({"rtol": rtol, "order": order, "failed": f"{type(exc).__name__}: {exc}"})
    return out


def _map(function, jobs, workers: int):
    if workers <= 1:
        return [function(job) for job in jobs]
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(function, jobs))


def summarise_calibration(results) -> dict:
    """Per degree: the first estimates of the base values and of the rest at r = 1 (quantiles, the
    largest and where), and the observed exponent between r = 1 and r = 2 (median over scenes)."""
    table = {}
    for order in ORDERS:
        base, rest, slopes = [], [], []
        for result in results:
            runs = {r["resolution"]: r for r in result["runs"] if r["order"] == order and "errors" in r}
            if 1.0 not in runs or runs[1.0]["n_elements"] < 20:     # thin layers: the M/4 cap rules
                continue
            e = runs[1.0]["errors"]
            base.append((max(e[k] for k in BASE_QUANTITIES), result["name"]))
            rest.append((max(e[k] for k in REST_QUANTITIES), result["name"]))
            if 2.0 in runs:
                e1, e2 = max(e.values()), max(runs[2.0]["errors"].values())
                if e1 > 1e-13 and e2 > 1e-14:
                    slopes.append(np.log2(e1 / e2))
        row = {}
        for label, values in (("base", base), ("rest", rest)):
            v = np.array([x for x, _ in values])
            row[label] = {"scenes": int(v.size), "median": float(np.median(v)),
                          "q95": float(np.quantile(v, 0.95)), "max": float(v.max()),
                          "largest": sorted(values, reverse=True)[:4]}
        row["exponent_median"] = float(np.median(slopes)) if slopes else None
        table[order] = row
    return table


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m validation.initial_mesh")
    parser.add_argument("--n", type=int, default=80, help="flowing fuzz scenes (besides the benchmark's)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--check-only", action="store_true", help="only the check with the current constants")
    parser.add_argument("--report-only", action="store_true", help="the Markdown table from the stored JSON")
    parser.add_argument("--out", default=str(RESULTS))
    args = parser.parse_args()
    if args.report_only:
        stored = json.loads((Path(args.out) / "initial_mesh.json").read_text())
        (Path(args.out) / "initial_mesh.md").write_text(report(stored, CASES))
        return
    scenes = calibration_scenes(args.n)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "initial_mesh.json"
    stored = json.loads(path.read_text()) if path.exists() else {}
    load = [os.getloadavg()[0]]
    if not args.check_only:
        results = _map(first_estimates, [(n, k, ORDERS, (1.0, 2.0)) for n, k in scenes], args.workers)
        stored["calibration"] = {"results": results, "summary": summarise_calibration(results)}
    stored["check"] = _map(check_solve, [(n, k, CASES) for n, k in scenes], args.workers)
    load.append(os.getloadavg()[0])
    from fem_chute.fem.mesh import FIRST_ERROR

    stored["constants"] = {str(k): v for k, v in FIRST_ERROR.items()}
    stored["load"] = load
    path.write_text(json.dumps(stored, indent=1, default=float))
    (out / "initial_mesh.md").write_text(report(stored, CASES))
    print(report(stored, CASES))


def report(stored: dict, cases) -> str:
    lines = ["# The initial mesh's a-priori error model (`python -m validation.initial_mesh`)", ""]
    summary = stored.get("calibration", {}).get("summary", {})
    if summary:
        lines += ["First p+1 estimate (relative) on the first mesh at r = 1 (BASE_REFINEMENT r at the base), over "
                  "the calibration scenes with 20 or more initial elements, of the base values (T_base, chi_base) and "
                  "of the rest (T_max, flow rate); exponent: median log2 of the largest estimate at r = 1 over r = 2 "
                  "(the model's p + 1).", "",
                  "| p | scenes | base values: median | 95 % | max (scene) | T_max, flow: median | 95 % | max (scene) "
                  "| exponent |", "|---|---|---|---|---|---|---|---|---|"]
        for order, row in summary.items():
            b, r = row["base"], row["rest"]
            lines.append(f"| {order} | {b['scenes']} | {b['median']:.2g} | {b['q95']:.2g} | {b['max']:.2g} "
                         f"({b['largest'][0][1]}) | {r['median']:.2g} | {r['q95']:.2g} | {r['max']:.2g} "
                         f"({r['largest'][0][1]}) | {row['exponent_median']:.2f} |")
        lines.append("")
    lines += [f"`solve` with the calibrated model (FIRST_ERROR = {stored.get('constants')}), load average "
              f"{stored.get('load')}:", "",
              "| rtol | p | scenes | one cycle | two | more | failed | median elements | median first estimate / rtol "
              "| median ms |", "|---|---|---|---|---|---|---|---|---|---|"]
    for rtol, order in cases:
        runs = [r for result in stored["check"] for r in result["runs"] if r["rtol"] == rtol and r["order"] == order]
        done = [r for r in runs if "cycles" in r]
        cycles = np.array([r["cycles"] for r in done])
        lines.append(f"| {rtol:g} | {order} | {len(runs)} | {int(np.sum(cycles == 1))} | {int(np.sum(cycles == 2))} | "
                     f"{int(np.sum(cycles > 2))} | {len(runs) - len(done)} | "
                     f"{np.median([r['n_elements'] for r in done]):.0f} | "
                     f"{np.median([r['first_estimate'] / rtol for r in done]):.2g} | "
                     f"{1e3 * np.median([r['seconds'] for r in done]):.1f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
