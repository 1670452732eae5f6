"""Cost of the compiled hot path against the Dual-number reference, in one run.

``python -m validation.benchmark_kernels [--repeats N] [--quick]`` measures, each as the median
of N runs with the two backends (``fem.backend``) timed in alternation in one process:

1. residual + exact Jacobian per call (``equations.linearize`` at a state not evaluated before,
   next to the last one, as in a Newton iteration) for both formulations, degrees 1..4 and
   meshes of ~20 to ~1000 elements, and the default scene's final mesh (84 elements of degree 3);
2. a Newton solve on the same fixed mesh from the asymptotic guess (a fresh space per run, so
   nothing is remembered), with its iteration count (the same on both paths);
3. ``solve(Scene())`` end to end, as a user calls it (adaptive, error estimate, verification);
4. the first call in a new process: ``import`` plus the first ``solve(Scene())``, with the
   compiled path's on-disk cache empty (cold: every kernel compiled) and full (warm), against
   the reference path; one-shot ``fem-chute solve --json`` on both paths, and ``fem-chute bulk
   --json`` (which must not import numba) against ``python -c "import numpy, scipy.sparse,
   scipy.linalg"``.

The table goes to ``validation/results/kernel_cost.md``, every number to
``validation/output/benchmark/kernel_cost.json``. No test asserts on these times. BLAS is held
to one thread. The machine's load average is recorded: timings on a shared machine are noisy,
ratios in one run less so.
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from fem_chute.fem.backend import use_backend  # noqa: E402
from fem_chute.fem.mesh import graded_nodes, layer_mesh  # noqa: E402
from fem_chute.fem.space import LayerSpace  # noqa: E402
from fem_chute.io.jsonio import write_json  # noqa: E402
from fem_chute.scene import Scene  # noqa: E402
from fem_chute.solvers import bordered, continuation, layer, layer_setup, routes  # noqa: E402
from fem_chute.solvers.newton import newton  # noqa: E402

BACKENDS = ("reference", "compiled")
#: graded-mesh resolutions of the default scene: 21, 124 and 986 elements
RESOLUTIONS = (0.2, 2.0, 20.0)


def _median_ms(samples) -> float:
    return 1e3 * float(np.median(samples))


def _meshes(setup, quick: bool):
    """(label, mesh) pairs: the default scene's final mesh, then graded meshes of the scene."""
    final = layer.solve(setup.scene)
    meshes = [("default final mesh", layer_mesh(np.sort(final.mesh_nodes) / final.M), (final.order,))]
    for resolution in RESOLUTIONS[:1] if quick else RESOLUTIONS:
        meshes.append((f"graded, resolution {resolution:g}",
                       layer_mesh(graded_nodes(setup.scales, resolution=resolution) / setup.mass), (1, 2, 3, 4)))
    return meshes


def _equations(setup, mesh, order: int, backend: str):
    with use_backend(backend):
        return layer_setup.equations_for(LayerSpace(mesh, order), setup)


def linearize_cost(setup, mesh, order: int, repeats: int) -> dict:
    """Median time of residual + Jacobian at a new state next to the last (a Newton iteration's)."""
    times = {backend: [] for backend in BACKENDS}
    equations = {backend: _equations(setup, mesh, order, backend) for backend in BACKENDS}
    x = layer_setup.asymptotic_guess(equations["reference"], setup, setup.mass)
    for k in range(repeats + 1):
        state = x * (1.0 + 1e-9 * (k + 1))       # never evaluated before; the last state is 1e-9 away
        for backend in BACKENDS:
            start = time.perf_counter()
            equations[backend].linearize(state)
            if k:                                # the first call of each builds the space's tables
                times[backend].append(time.perf_counter() - start)
    return {"unknowns": int(x.size), **{f"{b}_ms": _median_ms(times[b]) for b in BACKENDS}}


def newton_cost(setup, mesh, order: int, repeats: int) -> dict:
    """Median time of a Newton solve from the asymptotic guess on a fresh space."""
    times = {backend: [] for backend in BACKENDS}
    iterations = {}
    guess = layer_setup.asymptotic_guess(_equations(setup, mesh, order, "reference"), setup, setup.mass)
    for _ in range(repeats):
        for backend in BACKENDS:
            equations = _equations(setup, mesh, order, backend)
            equations.space.tables, equations.space.pattern(equations.n_unknowns // equations.space.N)
            start = time.perf_counter()
            try:
                iterations[backend] = newton(equations, guess).iterations
            except Exception as exc:  # noqa: BLE001 - a coarse mesh may not converge: recorded, not fatal
                iterations[backend] = type(exc).__name__
            times[backend].append(time.perf_counter() - start)
    return {**{f"{b}_newton_ms": _median_ms(times[b]) for b in BACKENDS},
            **{f"{b}_iterations": iterations[b] for b in BACKENDS}}


def solve_cost(scene, repeats: int) -> dict:
    """Median time of ``solve(scene)`` and of the Newton solves inside it (``newton`` timed where the
    solve's modules call it: the routes, continuation and bordered systems)."""
    times = {backend: [] for backend in BACKENDS}
    in_newton = {backend: [] for backend in BACKENDS}
    results = {}
    callers = (routes, continuation, bordered)
    original = newton
    spent = [0.0]

    def timed_newton(*args, **kwargs):
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - start

    for module in callers:
        module.newton = timed_newton
    try:
        for _ in range(repeats):
            for backend in BACKENDS:
                spent[0] = 0.0
                with use_backend(backend):
                    start = time.perf_counter()
                    solution = layer.solve(scene)
                    times[backend].append(time.perf_counter() - start)
                in_newton[backend].append(spent[0])
                results[backend] = solution
    finally:
        for module in callers:
            module.newton = original
    return {**{f"{b}_ms": _median_ms(times[b]) for b in BACKENDS},
            **{f"{b}_newton_ms": _median_ms(in_newton[b]) for b in BACKENDS},
            **{f"{b}_T_base": results[b].T_base for b in BACKENDS},
            **{f"{b}_newton_iterations": results[b].newton_iterations for b in BACKENDS}}


_FIRST_CALL = ("import time; t0 = time.perf_counter()\n"
               "from fem_chute.scene import Scene\n"
               "from fem_chute.solvers.layer import solve\n"
               "t1 = time.perf_counter(); solve(Scene()); t2 = time.perf_counter()\n"
               "print(t1 - t0, t2 - t1)\n")


def _run(command, env) -> float:
    start = time.perf_counter()
    subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def first_call_cost(repeats: int) -> dict:
    """Import and first solve in new processes: reference path, compiled with an empty and a full cache."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        base = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label, env in (("compiled, cold cache", base), ("compiled, warm cache", base),
                           ("reference", {**base, "FEM_CHUTE_BACKEND": "reference"})):
            runs = []
            for _ in range(1 if label.endswith("cold cache") else repeats):
                result = subprocess.run([sys.executable, "-c", _FIRST_CALL], env=env, check=True, capture_output=True,
                                        text=True)
                runs.append([float(v) for v in result.stdout.split()])
            imports, first = np.median(np.array(runs), axis=0)
            out[label] = {"import_s": float(imports), "first_solve_s": float(first)}
        fem_chute = str(Path(sys.executable).with_name("fem-chute"))
        compiled = {**base, "FEM_CHUTE_BACKEND": "compiled"}     # one-shot commands default to the reference
        for label, env in (("fem-chute solve --json (compiled, warm cache)", compiled),
                           ("fem-chute solve --json (FEM_CHUTE_BACKEND=reference)",
                            {**base, "FEM_CHUTE_BACKEND": "reference"})):
            out[label] = {"wall_s": float(np.median([_run([fem_chute, "solve", "--json"], env)
                                                     for _ in range(repeats)]))}
        out["fem-chute bulk --json"] = {"wall_s": float(np.median([_run([fem_chute, "bulk", "--json"], base)
                                                                  for _ in range(repeats)]))}
        out["python -c 'import numpy, scipy.sparse, scipy.linalg'"] = {"wall_s": float(np.median(
            [_run([sys.executable, "-c", "import numpy, scipy.sparse, scipy.linalg"], base) for _ in range(repeats)]))}
        check = ("import sys, io, contextlib\nfrom fem_chute.cli import main\n"
                 "with contextlib.redirect_stdout(io.StringIO()):\n    main(['bulk', '--json'])\n"
                 "print('numba' in sys.modules)\n")
        imported = subprocess.run([sys.executable, "-c", check], env=base, check=True, capture_output=True, text=True)
        out["fem-chute bulk --json"]["imports_numba"] = imported.stdout.strip() == "True"
    return out


def run(repeats: int, quick: bool) -> dict:
    scene = Scene()
    rows = []
    for formulation in ("mixed", "condensed"):
        setup = layer.setup(scene.with_changes(formulation=formulation))
        for label, mesh, orders in _meshes(setup, quick):
            for order in orders:
                row = {"formulation": formulation, "mesh": label, "elements": int(mesh.t.shape[1]), "order": order}
                row.update(linearize_cost(setup, mesh, order, 3 * repeats))
                row.update(newton_cost(setup, mesh, order, repeats))
                rows.append(row)
                print(row, flush=True)
    solves = {formulation: solve_cost(scene.with_changes(formulation=formulation), repeats)
              for formulation in ("mixed", "condensed")}
    return {"rows": rows, "solve": solves, "first_call": first_call_cost(max(3, repeats // 3))}


def report(result: dict, repeats: int, load: str) -> str:
    lines = [f"Cost of the compiled hot path against the Dual-number reference (medians of {repeats} runs, "
             f"{3 * repeats} for residual + Jacobian, in one process, backends alternating; load average {load} "
             "on 2 CPUs, one BLAS thread; `python -m validation.benchmark_kernels`).", "",
             "Residual + exact Jacobian per call, and a Newton solve on the fixed mesh from the asymptotic guess:", "",
             "| formulation | mesh | elements | p | unknowns | R + J reference ms | compiled ms | ratio "
             "| Newton reference ms | compiled ms | ratio | iterations |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        its = r["compiled_iterations"] if r["compiled_iterations"] == r["reference_iterations"] else \
            f"{r['reference_iterations']} / {r['compiled_iterations']}"
        lines.append(f"| {r['formulation']} | {r['mesh']} | {r['elements']} | {r['order']} | {r['unknowns']} | "
                     f"{r['reference_ms']:.3f} | {r['compiled_ms']:.3f} | {r['reference_ms'] / r['compiled_ms']:.1f} | "
                     f"{r['reference_newton_ms']:.2f} | {r['compiled_newton_ms']:.2f} | "
                     f"{r['reference_newton_ms'] / r['compiled_newton_ms']:.1f} | {its} |")
    lines += ["", "`solve(Scene())` end to end (adaptive, with error estimate and verification), and the part of it "
              "spent in Newton solves:", "",
              "| formulation | reference ms | compiled ms | ratio | Newton: reference ms | compiled ms "
              "| T_base reference | T_base compiled | Newton iterations |", "|---|---|---|---|---|---|---|---|---|"]
    for formulation, s in result["solve"].items():
        lines.append(f"| {formulation} | {s['reference_ms']:.1f} | {s['compiled_ms']:.1f} | "
                     f"{s['reference_ms'] / s['compiled_ms']:.2f} | {s['reference_newton_ms']:.1f} | "
                     f"{s['compiled_newton_ms']:.1f} | {s['reference_T_base']!r} | "
                     f"{s['compiled_T_base']!r} | {s['compiled_newton_iterations']} |")
    lines += ["", "First call in a new process (`import fem_chute...` then the first `solve(Scene())`), and one-shot "
              "commands:", "", "| run | import s | first solve s |", "|---|---|---|"]
    for label, f in result["first_call"].items():
        if "import_s" in f:
            lines.append(f"| {label} | {f['import_s']:.2f} | {f['first_solve_s']:.2f} |")
    for label, f in result["first_call"].items():
        if "wall_s" in f:
            extra = f" (imports numba: {f['imports_numba']})" if "imports_numba" in f else ""
            lines.append(f"| `{label}` wall time{extra} | {f['wall_s']:.2f} | |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m validation.benchmark_kernels")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--quick", action="store_true", help="the default mesh and the coarsest graded mesh only")
    parser.add_argument("--table", default="validation/results/kernel_cost.md")
    parser.add_argument("--output", default="validation/output/benchmark/kernel_cost.json")
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    result = run(args.repeats, args.quick)
    load = f"{load_before:.2f}-{os.getloadavg()[0]:.2f}"
    write_json({"load_average_1min": load, "repeats": args.repeats, **result}, args.output)
    table = report(result, args.repeats, load)
    Path(args.table).parent.mkdir(parents=True, exist_ok=True)
    Path(args.table).write_text(table)
    print(table)
    print(json.dumps(result["first_call"], indent=1))


if __name__ == "__main__":
    main()
