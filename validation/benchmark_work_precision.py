"""Work-precision study: error of each reported scalar against the median wall time, for our finite
elements and for the peers (``validation/peers``), on the benchmark scenes (``benchmark_scenes``).

Every method is a family of runs indexed by one resolution parameter:

* ``FE Pp <form> graded``: ``solvers.layer.solve_on`` on the scene's graded mesh
  (``fem.mesh.graded_nodes`` at a resolution r) with degree p, then ``layer.scalars``;
  for (6.4) ``solvers.simplified.solve_on`` on ``mesh_for(parameters, r)``;
* ``FE P3 <form> adaptive``: ``solvers.layer.solve`` at rtol (mesh refinement with
  p-hierarchical error estimates, verification and every output); for (6.4)
  ``simplified.solve_equation`` at rtol (uniform refinement, Richardson);
* ``tiered``: ``solvers.tiers.solve`` at a requested tolerance;
* ``Chebyshev``: collocation on N + 1 points; ``solve_bvp``: at residual tolerance tol;
* for h_stop (near-stop scene): the closed form, the FE eigenproblem of the linear limit,
  amplitude continuation of the complete model (``solvers.hstop``), and both peers on the
  linear limit.

Timing: every call starts from the Scene (bulk state, mesh, space, initial guess, Newton,
scalars) and is timed by ``time.perf_counter`` in this one process; one untimed warm-up run,
then ``repeats`` timed runs, median reported (with the CPU time, less sensitive to the other
processes on a shared machine). Base quantities (T_base, chi_base) and the full set (with T_max
and the flow rate) are timed separately: T_max needs a search of the profile and the flow rate
a quadrature, which the base values do not. BLAS uses one thread.

Ratios are read at matched error: the cost of a family at error eps is the smallest median
time among its converged runs whose error (the largest over the quantities asked) is below
eps, and a ratio divides a peer's cost by ours. ``python3 -m validation.benchmark_work_precision
[--quick] [--scenes ...]`` writes the tables ``validation/results/work_precision.csv`` (every run),
``work_precision_ratios.{csv,md}``, ``work_precision_limits.json`` (where each method stops) and
one PDF figure per scene (committed), and every value as
``validation/output/benchmark/work_precision.json`` with PNG figures (not committed);
``--redraw`` remakes figures and tables from that JSON without running anything. Finally our
fastest fixed discretisation and each peer's fastest run at every target are timed again in
alternation (``work_precision_headline.{csv,md}``; ``--headline`` alone redoes this), the numbers
to quote on a loaded machine.
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from fem_chute.errors import ConvergenceError, NoSteadyFlow  # noqa: E402
from fem_chute.fem.mesh import graded_nodes, layer_mesh  # noqa: E402
from fem_chute.fem.space import LayerSpace  # noqa: E402
from fem_chute.io.jsonio import write_json  # noqa: E402
from fem_chute.io.plots import new_figure  # noqa: E402
from fem_chute.physics.hstop import dense_limit_hstop  # noqa: E402
from fem_chute.scene import bulk_for  # noqa: E402
from fem_chute.solvers import layer, simplified, tiers  # noqa: E402
from fem_chute.solvers.hstop import complete_hstop  # noqa: E402
from fem_chute.solvers.stop_branch import linear_limit_length  # noqa: E402

from .benchmark_scenes import SCENES, BenchmarkScene  # noqa: E402
from .peers import PeerResult, bvp, chebyshev, polished_maximum  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"          # committed: tables and PDF figures
DETAILS = Path(__file__).resolve().parent / "output" / "benchmark"   # not committed: every value, PNGs
BASE = ("T_base", "chi_base")
TARGETS = (1e-3, 1e-6, 1e-9)
#: solve_bvp's node limit in the benchmark (default 1000); at tol = 1e-9 it grows past 1e6
#: nodes (several minutes) without converging, so the study stops at 2e5
BVP_NODES = 200_000


@dataclass(frozen=True)
class Family:
    """A method and the resolutions it is run at; ``run(parameter, quantities)`` -> PeerResult."""

    name: str
    kind: str            # 'ours' or 'peer'
    parameters: tuple
    run: object


# -- our finite elements ---------------------------------------------------------------------------------
def fe_graded(scene, formulation: str, order: int):
    def run(resolution, quantities) -> PeerResult:
        s = layer.setup(scene.with_changes(formulation=formulation, order=order))
        space = LayerSpace(layer_mesh(graded_nodes(s.scales, resolution=resolution) / s.mass), order)
        equations, x, iterations, _ = layer.solve_on(space, s)
        fallback = "" if equations.space is space else (
            f"Newton from the asymptotics failed: solved on a fallback space of {equations.space.n_elements} elements")
        return PeerResult(layer.scalars(equations, x, quantities), iterations=int(sum(iterations)),
                          size=int(equations.n_unknowns), message=fallback)
    return run


def fe_adaptive(scene, formulation: str, order: int):
    def run(rtol, quantities) -> PeerResult:
        sol = layer.solve(scene.with_changes(rtol=rtol, formulation=formulation, order=order, quantities=quantities))
        return PeerResult({q: getattr(sol, q) for q in quantities}, iterations=int(sum(sol.newton_iterations)),
                          size=int(sol.n_elements))
    return run


def tiered(scene):
    def run(tolerance, quantities) -> PeerResult:
        result = tiers.solve(scene, tolerance, quantities)
        return PeerResult(dict(result.values), message=result.tier, size=0)
    return run


def simplified_values(space, x, quantities) -> dict:
    """T*_base, T*_top, T*_max and int Y v dY of a (6.4) finite element solution on ``space``."""
    out = {"T_star_base": float(x[space.base_dof]) ** 2, "T_star_top": float(x[space.top_dof]) ** 2}
    if "T_star_max" in quantities:
        sampler = space.sampler(max(2 * space.order, 4))
        v_max = polished_maximum(lambda Y: (space.evaluation_matrix(Y) @ x)[0], sampler.points, sampler.values(x))[0]
        out["T_star_max"] = v_max**2
    if "flux_star" in quantities:
        tables = space.tables
        out["flux_star"] = float(np.sum(tables.x * tables.values(x)[0] * tables.dx))
    return {q: out[q] for q in quantities}


def fe_simplified(parameters, order: int):
    def run(resolution, quantities) -> PeerResult:
        space = LayerSpace(simplified.mesh_for(parameters, resolution), order)
        equations, x, iterations = simplified.solve_on(space, parameters)
        return PeerResult(simplified_values(space, x, quantities), iterations=int(sum(iterations)),
                          size=int(space.N))
    return run


def fe_simplified_adaptive(parameters, order: int):
    def run(rtol, quantities) -> PeerResult:
        sol = simplified.solve_equation(parameters.A, parameters.h, parameters.beta, rtol=rtol, order=order)
        out = {"T_star_base": sol.v_base**2, "T_star_top": sol.v_top**2, "T_star_max": sol.v_max**2,
               "flux_star": simplified_values(sol.space, sol.dofs, ("flux_star",))["flux_star"]}
        return PeerResult({q: out[q] for q in quantities}, iterations=int(sum(sol.newton_iterations)),
                          size=int(sol.space.N))
    return run


# -- h_stop ----------------------------------------------------------------------------------------------
def hstop_closed_form(scene):
    def run(_, quantities) -> PeerResult:
        s = bulk_for(scene)
        return PeerResult({"h_stop": dense_limit_hstop(scene.material, s, scene.beta).h_stop})
    return run


def hstop_eigenproblem(scene, order: int):
    def run(elements, quantities) -> PeerResult:
        state = bulk_for(scene)
        lam = dense_limit_hstop(scene.material, state, scene.beta).lam
        M = linear_limit_length(lam, scene.beta / (2.0 * scene.material.pair.phi_c), order=order, elements=elements)
        return PeerResult({"h_stop": M / state.phi_o}, size=int(elements * order + 1))
    return run


def hstop_continuation(scene, order: int):
    def run(decades, quantities) -> PeerResult:
        r = complete_hstop(scene.material, phi_o=scene.phi_o, beta=scene.beta, order=order, decades=decades)
        return PeerResult({"h_stop": r.h_stop}, size=len(r.branch))
    return run


def families(bench: BenchmarkScene, quick: bool) -> list[Family]:
    """The method families run on a scene (``quick``: a few points of each, for the tests)."""
    pick = (lambda values, n=2: tuple(values[:n])) if quick else (lambda values, n=None: tuple(values))
    if bench.simplified is not None:
        p = bench.simplified
        out = [Family(f"FE P{k} graded", "ours", pick((0.25, 0.5, 1.0, 2.0, 4.0, 8.0) if k < 3 else
                                                       (0.1, 0.25, 0.5, 1.0, 2.0)), fe_simplified(p, k))
               for k in ((1, 2, 4, 6, 8) if not quick else (4,))]
        out.append(Family("FE P4 Richardson", "ours", pick((1e-4, 1e-6, 1e-8, 1e-10, 1e-12)),
                          fe_simplified_adaptive(p, 4)))
        out.append(Family("Chebyshev", "peer", pick((4, 6, 8, 10, 12, 14, 16, 20, 24, 32)),
                          lambda N, q: chebyshev.solve_simplified(p, N)))
        out.append(Family("solve_bvp", "peer", pick((1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)),
                          lambda tol, q: bvp.solve_simplified(p, tol, max_nodes=BVP_NODES)))
        return out
    scene = bench.scene
    resolutions = {1: (0.5, 1.0, 2.0, 4.0, 8.0), 2: (0.25, 0.5, 1.0, 2.0, 4.0),
                   3: (0.15, 0.25, 0.35, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0),
                   4: (0.15, 0.25, 0.35, 0.5, 0.7, 1.0, 1.5, 2.0), 5: (0.15, 0.25, 0.35, 0.5, 0.7, 1.0, 1.5)}
    out = []
    for formulation in ("condensed", "mixed"):
        for order in ((1, 2, 3, 4, 5) if not quick else (4,)):
            out.append(Family(f"FE P{order} {formulation} graded", "ours", pick(resolutions[order]),
                              fe_graded(scene, formulation, order)))
        out.append(Family(f"FE P3 {formulation} adaptive", "ours",
                          pick((1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11)),
                          fe_adaptive(scene, formulation, 3)))
    out.append(Family("tiered", "ours", pick((1e-1, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-10)), tiered(scene)))
    out.append(Family("Chebyshev", "peer", pick((16, 24, 32, 48, 64, 96, 128, 192, 256, 320, 400)),
                      lambda N, q: chebyshev.solve_complete(scene, N)))
    out.append(Family("solve_bvp", "peer", pick((1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9)),
                      lambda tol, q: bvp.solve_complete(scene, tol, max_nodes=BVP_NODES)))
    return out


def hstop_families(bench: BenchmarkScene, quick: bool) -> list[Family]:
    pick = (lambda values: tuple(values[:2])) if quick else tuple
    scene = bench.scene
    out = [Family("closed form", "ours", (0,), hstop_closed_form(scene))]
    out += [Family(f"FE eigenproblem P{k}", "ours", pick((1, 2, 4, 8, 16)), hstop_eigenproblem(scene, k))
            for k in ((2, 4, 8) if not quick else (4,))]
    if not quick:
        out += [Family(f"continuation P{k}", "ours", (2.0, 3.0, 4.0), hstop_continuation(scene, k)) for k in (3, 4, 5)]
    out.append(Family("Chebyshev", "peer", pick((4, 6, 8, 10, 12, 16, 24, 32)),
                      lambda N, q: chebyshev.hstop_complete(scene, N)))
    out.append(Family("solve_bvp", "peer", pick((1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)),
                      lambda tol, q: bvp.hstop_complete(scene, tol, max_nodes=BVP_NODES)))
    return out


# -- measurement -------------------------------------------------------------------------------------------
def _call(run, parameter, quantities) -> tuple[PeerResult, float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = run(parameter, quantities)
    except (ConvergenceError, NoSteadyFlow, FloatingPointError, np.linalg.LinAlgError, ValueError) as exc:
        result = PeerResult(converged=False, message=f"{type(exc).__name__}: {str(exc).splitlines()[0]}")
    return result, time.perf_counter() - wall, time.process_time() - cpu


def timed(run, parameter, quantities, *, budget: float, most: int) -> dict:
    """Warm-up run, then repeated runs: values and the median wall and CPU times."""
    result, wall, cpu = _call(run, parameter, quantities)
    walls, cpus = [wall], [cpu]
    if result.converged:
        repeats = int(np.clip(budget / max(wall, 1e-6), 2, most))
        walls, cpus = [], []
        for _ in range(repeats):
            again, wall, cpu = _call(run, parameter, quantities)
            walls.append(wall)
            cpus.append(cpu)
    return {"result": result, "wall": float(np.median(walls)), "cpu": float(np.median(cpus)), "repeats": len(walls)}


def measure(bench: BenchmarkScene, family: Family, reference: dict, quantities, *, budget: float, most: int) -> list:
    """Every run of a family: errors against the reference, times of the base and full quantity sets."""
    values, bounds = reference["values"], reference["error_bound"]
    base = tuple(q for q in BASE if q in quantities) or quantities
    rows = []
    for parameter in family.parameters:
        full = timed(family.run, parameter, quantities, budget=budget, most=most)
        first = timed(family.run, parameter, base, budget=budget, most=most) if base != quantities else full
        result = full["result"]
        errors = {q: max(abs(result.values[q] - values[q]), bounds[q]) / abs(values[q])
                  for q in quantities if q in result.values}
        rows.append({"scene": bench.name, "family": family.name, "kind": family.kind, "parameter": parameter,
                     "converged": result.converged, "message": result.message, "size": result.size,
                     "iterations": result.iterations, "values": dict(result.values), "errors": errors,
                     "wall_base": first["wall"], "wall_all": full["wall"], "cpu_base": first["cpu"],
                     "cpu_all": full["cpu"], "repeats": full["repeats"]})
        print(f"  {bench.name:>10s} {family.name:28s} {parameter!s:>8s} "
              + (f"{1e3 * full['wall']:9.2f} ms  " + " ".join(f"{q}={e:.1e}" for q, e in errors.items())
                 if result.converged else f"failed: {result.message[:70]}"), flush=True)
    return rows


def cost_at(rows, family: str, eps: float, quantities, time_key: str):
    """Smallest median time of a family's converged runs with every listed error below eps."""
    times = [r[time_key] for r in rows if r["family"] == family and r["converged"]
             and all(q in r["errors"] and r["errors"][q] <= eps for q in quantities)]
    return min(times) if times else None


def ratios(rows, quantity_sets) -> list[dict]:
    """Peer cost / our best cost at matched error, per scene, target and quantity set."""
    out = []
    for scene in sorted({r["scene"] for r in rows}):
        here = [r for r in rows if r["scene"] == scene]
        names = sorted({r["family"] for r in here})
        ours_fixed = [n for n in names if n.startswith("FE") and ("graded" in n or "eigen" in n)] + \
                     [n for n in names if n == "closed form"]
        for label, quantities in quantity_sets(scene):
            time_key = "wall_base" if set(quantities) <= set(BASE) else "wall_all"
            for eps in TARGETS:
                costs = {n: cost_at(here, n, eps, quantities, time_key) for n in names}
                best_ours = min((costs[n], n) for n in ours_fixed if costs[n] is not None) \
                    if any(costs[n] is not None for n in ours_fixed) else (None, None)
                row = {"scene": scene, "quantities": label, "target": eps, "ours": best_ours[1],
                       "ours_ms": None if best_ours[0] is None else 1e3 * best_ours[0]}
                for n in names:
                    row[f"{n} ms"] = None if costs[n] is None else 1e3 * costs[n]
                for peer in ("Chebyshev", "solve_bvp"):
                    row[f"{peer} / ours"] = (costs.get(peer) / best_ours[0]
                                             if costs.get(peer) is not None and best_ours[0] else None)
                out.append(row)
    return out


def _best_run(rows, scene: str, names, eps: float, quantities, time_key: str):
    """The fastest converged run of any of the families ``names`` with every error below eps."""
    runs = [r for r in rows if r["scene"] == scene and r["family"] in names and r["converged"]
            and all(q in r["errors"] and r["errors"][q] <= eps for q in quantities)]
    return min(runs, key=lambda r: r[time_key]) if runs else None


def headline(rows, scenes, *, repeats: int = 15, budget: float = 20.0) -> list[dict]:
    """Our fastest fixed discretisation against each peer's fastest run at matched error, timed
    again in alternation (ours, peer, ours, peer, ...) so that a change of the machine's load
    affects both alike; reports both medians, their ratio and the median of the paired ratios."""
    out = []
    for scene in scenes:
        bench = SCENES[scene]
        by_name = {f.name: f for f in families(bench, quick=False)}
        ours = [n for n in by_name if n.startswith("FE") and "graded" in n]
        label, quantities = quantity_sets(scene)[0]
        for eps in TARGETS:
            mine = _best_run(rows, scene, ours, eps, quantities, "wall_base")
            for peer in ("Chebyshev", "solve_bvp"):
                theirs = _best_run(rows, scene, [peer], eps, quantities, "wall_base")
                if mine is None or theirs is None:
                    continue
                n = int(np.clip(budget / (mine["wall_base"] + theirs["wall_base"]), 5, repeats))
                t_mine, t_theirs = [], []
                for k in range(n):
                    order = ((mine, t_mine), (theirs, t_theirs)) if k % 2 == 0 else ((theirs, t_theirs), (mine, t_mine))
                    for run, times in order:
                        times.append(_call(by_name[run["family"]].run, run["parameter"], quantities)[1])
                paired = np.median(np.array(t_theirs) / np.array(t_mine))
                out.append({"scene": scene, "quantities": label, "target": eps,
                            "ours": f"{mine['family']} r={mine['parameter']}", "ours_ms": 1e3 * float(np.median(t_mine)),
                            "peer": f"{peer} {theirs['parameter']}", "peer_ms": 1e3 * float(np.median(t_theirs)),
                            "ratio": float(np.median(t_theirs) / np.median(t_mine)), "paired_ratio": float(paired),
                            "repeats": n, "load": _load()})
                print(f"  headline {scene} {eps:g}: ours {out[-1]['ours_ms']:.2f} ms, {peer} {out[-1]['peer_ms']:.2f} ms,"
                      f" ratio {out[-1]['ratio']:.2f} (paired {paired:.2f})", flush=True)
    return out


def write_headline(table, outdir: Path) -> None:
    columns = ["scene", "quantities", "target", "ours", "ours_ms", "peer", "peer_ms", "ratio", "paired_ratio",
               "repeats", "load"]
    with open(outdir / "work_precision_headline.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for row in table:
            writer.writerow([row[c] for c in columns])
    fmt = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)
    lines = ["Matched-error comparisons timed in alternation (medians; ratio = peer / ours)", "",
             "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(fmt(row[c]) for c in columns) + " |" for row in table]
    (outdir / "work_precision_headline.md").write_text("\n".join(lines) + "\n")


def peer_limits(rows) -> list[dict]:
    """For each family and scene: the smallest error reached per quantity and the runs that failed."""
    out = []
    for scene, family in sorted({(r["scene"], r["family"]) for r in rows}):
        mine = [r for r in rows if r["scene"] == scene and r["family"] == family]
        best = {}
        for r in mine:
            if r["converged"]:
                for q, e in r["errors"].items():
                    best[q] = min(best.get(q, np.inf), e)
        out.append({"scene": scene, "family": family, "best_error": best,
                    "failures": [{"parameter": r["parameter"], "message": r["message"]} for r in mine
                                 if not r["converged"]]})
    return out


# -- output ---------------------------------------------------------------------------------------------------
STYLE = {"Chebyshev": dict(color="k", marker="s", ls="-"), "solve_bvp": dict(color="0.45", marker="D", ls="-"),
         "tiered": dict(color="tab:red", marker="*", ls=":", ms=9)}


def _style(name: str, index: int) -> dict:
    """Peers in grey and black; ours coloured by degree, dashed for the mixed form, squares
    for adaptive runs."""
    if name in STYLE:
        return STYLE[name]
    colors = {1: "tab:blue", 2: "tab:orange", 3: "tab:green", 4: "tab:purple", 5: "tab:brown", 6: "tab:pink",
              8: "tab:olive", 10: "tab:cyan"}
    degree = next((int(w[1:]) for w in name.split() if w[:1] == "P" and w[1:].isdigit()), None)
    color = colors.get(degree, "tab:gray" if degree is None else "tab:cyan")
    marker = "s" if ("adaptive" in name or "Richardson" in name or "continuation" in name) else "o"
    return dict(color=color, marker=marker, ls="--" if "mixed" in name else "-", ms=4, mfc="none" if marker == "s" else color)


def figure(rows, scene: str, quantities, stems):
    here = [r for r in rows if r["scene"] == scene]
    names = list(dict.fromkeys(r["family"] for r in here))
    columns = 2 if len(quantities) > 1 else 1
    fig = new_figure(6.0 * columns, 4.2 * ((len(quantities) + 1) // 2) + 0.8)
    axes = fig.subplots((len(quantities) + 1) // 2, columns, squeeze=False).ravel()
    for ax, q in zip(axes, quantities):
        time_key = "wall_base" if q in BASE else "wall_all"
        for i, name in enumerate(names):
            pts = [(r[time_key], r["errors"][q]) for r in here if r["family"] == name and r["converged"]
                   and q in r["errors"]]
            if pts:
                t, e = np.array(pts).T
                ax.loglog(1e3 * t, e, label=name, **_style(name, i))
        ax.set_xlabel("median wall time (ms)")
        ax.set_ylabel(f"relative error in {q}")
        ax.grid(True, which="major", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=7)
    title = SCENES[scene].description if scene in SCENES else \
        f"h_stop of the {scene.removesuffix('_hstop')} scene's material and beta (closed form exact)"
    fig.suptitle(f"work-precision, {title}", fontsize=10)
    paths = []
    for stem, suffix in stems:
        stem.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(stem.with_suffix(suffix), dpi=150)
        paths.append(str(stem.with_suffix(suffix)))
    return paths


def write_tables(rows, table, limits, outdir: Path, details: Path, meta: dict) -> None:
    write_json({"meta": meta, "ratios": table, "limits": limits, "runs": rows}, details / "work_precision.json")
    write_json({"meta": meta, "limits": limits}, outdir / "work_precision_limits.json")
    keys = ["scene", "family", "kind", "parameter", "converged", "size", "iterations", "wall_base", "wall_all",
            "cpu_base", "cpu_all", "repeats"]
    quantities = sorted({q for r in rows for q in r["errors"]})
    with open(outdir / "work_precision.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(keys + [f"error_{q}" for q in quantities] + ["message"])
        for r in rows:
            writer.writerow([r[k] for k in keys] + [r["errors"].get(q, "") for q in quantities] + [r["message"]])
    columns = ["scene", "quantities", "target", "ours", "ours_ms", "Chebyshev ms", "Chebyshev / ours",
               "solve_bvp ms", "solve_bvp / ours"]
    with open(outdir / "work_precision_ratios.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for row in table:
            writer.writerow([row.get(c) for c in columns])
    fmt = lambda v: "-" if v is None else (f"{v:.3g}" if isinstance(v, float) else str(v))
    lines = [f"Work-precision ratios at matched error (load average {meta['load_before']} -> {meta['load_after']}; "
             "times are medians of repeated runs in one process)", "",
             "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(fmt(row.get(c)) for c in columns) + " |" for row in table]
    (outdir / "work_precision_ratios.md").write_text("\n".join(lines) + "\n")


def _load() -> str | None:
    path = Path("/proc/loadavg")
    return path.read_text().split()[0] if path.exists() else None


def quantity_sets(scene: str):
    bench = SCENES[scene] if scene in SCENES else None
    if scene.endswith("hstop"):
        return [("h_stop", ("h_stop",))]
    if bench is not None and bench.simplified is not None:
        return [("T*_base", ("T_star_base",)), ("all", bench.quantities)]
    return [("T_base+chi_base", BASE), ("all", bench.quantities)]


def publish(rows, table, limits, meta, outdir: Path, details: Path) -> None:
    """Figures (PDF with the tables, PNG with the full JSON) and tables."""
    figures = []
    for scene in sorted({r["scene"] for r in rows}):
        quantities = ("h_stop",) if scene.endswith("hstop") else SCENES[scene].quantities
        stem = f"work_precision_{scene}"
        figures += figure(rows, scene, quantities, [(outdir / stem, ".pdf"), (details / stem, ".png")])
    meta["figures"] = figures
    write_tables(rows, table, limits, outdir, details, meta)


def redraw(details: Path = DETAILS, outdir: Path = RESULTS) -> None:
    """Figures and tables again from the stored runs (``--redraw``), without running anything."""
    import json

    stored = json.loads((details / "work_precision.json").read_text())
    rows = stored["runs"]
    publish(rows, ratios(rows, quantity_sets), peer_limits(rows), stored["meta"], outdir, details)


def run(scenes, *, quick: bool = False, outdir: Path = RESULTS, details: Path | None = None, budget: float = 0.5,
        most: int = 9) -> dict:
    details = outdir if details is None else details
    outdir.mkdir(parents=True, exist_ok=True)
    details.mkdir(parents=True, exist_ok=True)
    load_before, rows = _load(), []
    for name in scenes:
        bench = SCENES[name]
        reference = bench.reference()
        for family in families(bench, quick):
            rows += measure(bench, family, reference, bench.quantities, budget=budget, most=most)
        if bench.scene is not None and "h_stop" in reference and name == "near_stop":
            hstop_reference = {"values": {"h_stop": reference["h_stop"]["value"]},
                               "error_bound": {"h_stop": reference["h_stop"]["error_bound"]}}
            hstop_bench = BenchmarkScene(f"{name}_hstop", "h_stop of the near-stop scene's material", scene=bench.scene)
            for family in hstop_families(bench, quick):
                rows += measure(hstop_bench, family, hstop_reference, ("h_stop",), budget=budget, most=most)
    table = ratios(rows, quantity_sets)
    limits = peer_limits(rows)
    if not quick:
        write_headline(headline(rows, [s for s in scenes if s in SCENES]), outdir)
    meta = {"load_before": load_before, "load_after": _load(), "quick": quick, "blas_threads": os.environ.get(
        "OPENBLAS_NUM_THREADS"), "timing": "median wall time of repeated runs after one warm-up run"}
    publish(rows, table, limits, meta, outdir, details)
    return {"rows": rows, "ratios": table, "limits": limits, "meta": meta}


def main() -> None:
    parser = argparse.ArgumentParser(prog="python3 -m validation.benchmark_work_precision")
    parser.add_argument("--scenes", nargs="*", default=list(SCENES))
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--output", default=str(RESULTS), help="tables and PDF figures")
    parser.add_argument("--details", default=str(DETAILS), help="every run as JSON, PNG figures")
    parser.add_argument("--redraw", action="store_true", help="figures and tables from the stored runs only")
    parser.add_argument("--headline", action="store_true",
                        help="only the alternating matched-error comparisons, from the stored runs")
    args = parser.parse_args()
    if args.redraw or args.headline:
        import json

        rows = json.loads((Path(args.details) / "work_precision.json").read_text())["runs"]
        if args.headline:
            write_headline(headline(rows, args.scenes), Path(args.output))
        else:
            redraw(Path(args.details), Path(args.output))
        return
    out = run(args.scenes, quick=args.quick, outdir=Path(args.output), details=Path(args.details))
    print(f"{len(out['rows'])} runs; tables and figures in {args.output}/ (load {out['meta']['load_before']} -> "
          f"{out['meta']['load_after']})")


if __name__ == "__main__":
    main()
