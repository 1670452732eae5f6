"""Reference solutions of the benchmark scenes (``benchmark_scenes``), computed once at high resolution.

Complete model: three computations that share no discretisation error -

* ``condensed``: the adaptive solver (``solvers.layer.solve``) at rtol = 1e-12, degree 5,
  condensed formulation (T the only field; nodal values superconverge at order 2p);
* ``mixed``: the same with the mixed chi-T formulation (L2-projected momentum balance);
* ``refined``: degree 6 on the condensed run's final mesh with every element halved;

the reference is ``refined`` and the recorded error bound of each quantity is the largest
difference between the three. h_stop (the near-stop scene's material and beta) is the
closed form of the linear limit (the Bessel root), checked against the FE eigenproblem.

(6.4): Chebyshev collocation (``peers.chebyshev``) with N = 24 and 32 and the package's
solver (``solvers.simplified.solve_equation``, degree 8, rtol 1e-13); the reference is
N = 32 (rounding grows beyond it), the bound the spread.

``python3 -m validation.benchmark_reference [--only NAME ...]`` rewrites
``validation/reference/<name>.json``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fem_chute.fem.mesh import refine_elements
from fem_chute.fem.space import LayerSpace
from fem_chute.io.jsonio import write_json
from fem_chute.physics.hstop import dense_limit_hstop
from fem_chute.scene import bulk_for
from fem_chute.solvers import layer, simplified
from fem_chute.solvers.stop_branch import linear_limit_length

from .benchmark_scenes import COMPLETE_QUANTITIES, SCENES, BenchmarkScene
from .peers import chebyshev

COMMAND = "python3 -m validation.benchmark_reference"


def _spread(runs: dict, reference: dict, quantities) -> dict:
    return {q: max(abs(run[q] - reference[q]) for run in runs.values()) for q in quantities}


def complete_reference(bench: BenchmarkScene) -> dict:
    scene = bench.scene
    runs, details = {}, {}
    for formulation in ("condensed", "mixed"):
        start = time.perf_counter()
        sol = layer.solve(scene.with_changes(rtol=1e-12, order=5, formulation=formulation))
        runs[formulation] = {q: getattr(sol, q) for q in COMPLETE_QUANTITIES}
        details[formulation] = {"n_elements": sol.n_elements, "order": sol.order, "seconds": time.perf_counter() - start,
                                "estimate": sol.error_estimate.values}
        if formulation == "condensed":
            mesh_nodes = sol.mesh_nodes / sol.M
    s = layer.setup(scene.with_changes(formulation="condensed"))
    from fem_chute.fem.mesh import layer_mesh

    mesh = refine_elements(layer_mesh(mesh_nodes), np.arange(mesh_nodes.size - 1))
    equations, x, *_ = layer.solve_on(LayerSpace(mesh, 6), s)
    refined = layer.scalars(equations, x, COMPLETE_QUANTITIES)
    details["refined"] = {"n_elements": int(mesh.t.shape[1]), "order": 6}
    runs["refined"] = refined
    record = {"scene": scene.to_dict(), "description": bench.description, "values": refined,
              "error_bound": _spread(runs, refined, COMPLETE_QUANTITIES), "runs": runs, "details": details,
              "method": "degree 6 on the halved final mesh of the rtol = 1e-12 condensed run; bound: spread of the "
                        "condensed, mixed and refined runs", "command": COMMAND}
    if scene.beta > 0:
        state = bulk_for(scene)
        stop = dense_limit_hstop(scene.material, state, scene.beta)
        eigen = linear_limit_length(stop.lam, scene.beta / (2.0 * scene.material.pair.phi_c), order=8,
                                    elements=32) / state.phi_o
        record["h_stop"] = {"value": stop.h_stop, "error_bound": abs(eigen - stop.h_stop) + 1e-15 * stop.h_stop,
                            "eigenproblem": eigen, "h_over_h_stop": scene.h / stop.h_stop,
                            "method": "closed form of the linear limit (Bessel root), checked by the FE eigenproblem"}
    return record


def simplified_reference(bench: BenchmarkScene) -> dict:
    params = bench.simplified
    runs = {f"chebyshev_{N}": chebyshev.solve_simplified(params, N).values for N in (24, 32)}
    fe = simplified.solve_equation(params.A, params.h, params.beta, rtol=1e-13, order=8)
    runs["finite_elements"] = {"T_star_base": fe.v_base**2, "T_star_top": fe.v_top**2, "T_star_max": fe.v_max**2}
    reference = runs["chebyshev_32"]
    bound = {q: max(abs(run[q] - reference[q]) for run in runs.values() if q in run) for q in reference}
    return {"simplified": {"A_d2": params.A, "h": params.h, "beta": params.beta}, "description": bench.description,
            "values": reference, "error_bound": bound, "runs": runs,
            "method": "Chebyshev collocation N = 32 (beyond it rounding in the collocation matrices grows); bound: spread "
                      "against N = 24 and degree-8 finite elements",
            "command": COMMAND}


def main() -> None:
    parser = argparse.ArgumentParser(prog=COMMAND)
    parser.add_argument("--only", nargs="*", default=list(SCENES))
    args = parser.parse_args()
    for name in args.only:
        bench = SCENES[name]
        start = time.perf_counter()
        record = simplified_reference(bench) if bench.simplified is not None else complete_reference(bench)
        path = write_json(record, bench.reference_path)
        worst = max(record["error_bound"][q] / abs(record["values"][q]) for q in record["values"])
        print(f"{name}: {path} (largest relative bound {worst:.1e}, {time.perf_counter() - start:.1f} s)")


if __name__ == "__main__":
    main()
