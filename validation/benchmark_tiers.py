"""Checks of the tier error estimates of ``solvers.tiers`` against the complete model.

For each scene (the complete-model benchmark scenes, with their stored references, and a set
of calibration scenes solved here at rtol = 1e-9), every cheap tier is computed - bulk state,
composite (5.13), simplified (6.4) - with its estimate, and its true relative error measured:

* the check ``estimate bounds the error``: est >= true error for every tier and quantity;
* the constant S_q of est(simplified) needed by the data, chi (e_s - near-stop term)/(1 + A) with
  chi = min(chi_o, chi_base of (6.4)) and A the base's sensitivity for T_base and chi_base (1 for
  the others), against the one in use (``tiers.SIMPLIFIED_MODEL_ERROR``, twice the largest measured
  here and on the fuzz-box calibration of ``solvers.tiers``);
* the tiered solver itself on the benchmark scenes at tolerances 0.5 ... 1e-8: which tier
  answered and whether its true error is within the tolerance.

``python3 -m validation.benchmark_tiers`` writes ``validation/results/tiers.json`` and ``tiers.md``.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

from fem_chute.errors import NoSteadyFlow
from fem_chute.io.jsonio import write_json
from fem_chute.scene import QUANTITIES, Scene
from fem_chute.solvers import layer, tiers

from .benchmark_scenes import SCENES

RESULTS = Path(__file__).resolve().parent / "results"
CALIBRATION = [dict(h=20.0), dict(h=30.0), dict(h=400.0), dict(beta=0.0), dict(beta=0.1), dict(beta=-0.1),
               dict(beta=3.0), dict(beta=10.0), dict(e_n=0.8, h=60.0), dict(e_n=0.8, h=80.0), dict(e_n=0.8, h=100.0),
               dict(e_n=0.8, h=200.0), dict(e_n=0.8, h=400.0), dict(phi_o=0.58), dict(phi_o=0.62),
               dict(phi_o=0.63, h=200.0), dict(e_n=0.8, e_t=0.8, h=100.0), dict(e_n=0.85, h=200.0)]
TOLERANCES = (0.5, 0.3, 0.1, 1e-2, 1e-4, 1e-6, 1e-8)
#: quantity sets asked of the tiered solver (a loose tolerance on the flow rate alone is what
#: the cheap tiers can serve at chi_o ~ 20)
QUANTITY_SETS = (QUANTITIES, ("flow_rate",), ("T_max", "flow_rate"))


def tier_errors(scene: Scene, reference: dict) -> dict:
    """Values, estimates and true errors of the cheap tiers at one scene (None where (6.4) has no flow)."""
    ctx = tiers.TierContext(scene, layer.setup(scene))
    excluded = tiers.eligibility(ctx)
    if excluded is not None:          # the cheap tiers never answer here, and have no estimate
        return {"scene": scene.to_dict(), "skipped": f"no cheap tier: {excluded}"}
    try:
        computed = tiers.cheap_tiers(ctx, QUANTITIES, simplified_rtol=1e-9)
    except NoSteadyFlow as exc:
        return {"scene": scene.to_dict(), "skipped": f"(6.4) has no flowing state: {exc.reason}"}
    chi_b = computed[-1][1]["chi_base"]
    chi = min(ctx.state.chi_o, chi_b)
    near = tiers.near_stop_term(ctx)
    amplification = {q: (1.0 + tiers.base_sensitivity(ctx)) if q in tiers.BASE_VALUES else 1.0 for q in QUANTITIES}
    out = {"scene": scene.to_dict(), "chi_o": ctx.state.chi_o, "chi_base_simplified": chi_b,
           "near_stop_term": near, "tiers": {}}
    for tier, values, estimate, _ in computed:
        error = {q: abs(values[q] - reference[q]) / abs(reference[q]) for q in QUANTITIES}
        out["tiers"][tier] = {"error": error, "estimate": estimate,
                              "bounded": all(estimate[q] >= error[q] for q in QUANTITIES)}
    e_s = out["tiers"]["simplified"]["error"]
    out["S_needed"] = {q: max(e_s[q] - near, 0.0) * chi / amplification[q] for q in QUANTITIES}
    return out


def tiered_checks(name: str, scene: Scene, reference: dict) -> list[dict]:
    rows = []
    for quantities in QUANTITY_SETS:
        for tolerance in TOLERANCES if quantities == QUANTITIES else TOLERANCES[:3]:
            start = time.perf_counter()
            result = tiers.solve(scene, tolerance, quantities)
            error = {q: abs(result.values[q] - reference[q]) / abs(reference[q]) for q in result.values}
            rows.append({"scene": name, "quantities": list(quantities), "tolerance": tolerance, "tier": result.tier,
                         "reason": result.reason, "error": error, "estimate": result.relative_error_estimate,
                         "seconds": time.perf_counter() - start,
                         "within_tolerance": all(e <= tolerance for e in error.values())})
    return rows


def run() -> dict:
    warnings.simplefilter("ignore")
    scenes = []
    for name in ("thick", "near_stop", "energising"):
        bench = SCENES[name]
        scenes.append((name, bench.scene, bench.reference()["values"]))
    for changes in CALIBRATION:
        scene = Scene().with_changes(**changes)
        sol = layer.solve(scene.with_changes(rtol=1e-9))
        scenes.append((str(changes), scene, {q: getattr(sol, q) for q in QUANTITIES}))
    estimates = [dict(tier_errors(scene, reference), name=name) for name, scene, reference in scenes]
    measured = [e for e in estimates if "tiers" in e]
    needed = {q: max(e["S_needed"][q] for e in measured) for q in QUANTITIES}
    checks = {"every estimate bounds its error": all(t["bounded"] for e in measured for t in e["tiers"].values()),
              "S_q in use >= 2 x needed": all(tiers.SIMPLIFIED_MODEL_ERROR[q] >= 2 * needed[q] for q in QUANTITIES)}
    solver = [row for name, scene, reference in scenes[:3] for row in tiered_checks(name, scene, reference)]
    checks["tiered results within tolerance"] = all(r.get("within_tolerance", True) for r in solver)
    return {"checks": checks, "S_needed": needed, "S_in_use": tiers.SIMPLIFIED_MODEL_ERROR,
            "near_stop_factor": tiers.NEAR_STOP_FACTOR, "estimates": estimates, "tiered": solver}


def report(result: dict) -> str:
    lines = ["Tier error estimates against the complete model (validation/benchmark_tiers.py)", "",
             "checks: " + ", ".join(f"{k}: {v}" for k, v in result["checks"].items()), "",
             "S_q needed (chi (e_s - near-stop term), largest over the scenes) and in use: "
             + ", ".join(f"{q} {result['S_needed'][q]:.2f} / {result['S_in_use'][q]:g}" for q in QUANTITIES), "",
             "| scene | tier | " + " | ".join(f"{q} error / estimate" for q in QUANTITIES) + " |",
             "|" + "---|" * (2 + len(QUANTITIES))]
    for e in result["estimates"]:
        if "tiers" not in e:
            lines.append(f"| {e['name']} | - | {e['skipped']} |" + " |" * (len(QUANTITIES) - 1))
            continue
        for tier, t in e["tiers"].items():
            lines.append(f"| {e['name']} | {tier} | " + " | ".join(
                f"{t['error'][q]:.2g} / {t['estimate'][q]:.2g}" for q in QUANTITIES) + " |")
    lines += ["", "| scene | quantities | tolerance | tier | largest true error | seconds | reason |",
              "|---|---|---|---|---|---|---|"]
    for r in result["tiered"]:
        quantities = "all" if len(r["quantities"]) == len(QUANTITIES) else ", ".join(r["quantities"])
        lines.append(f"| {r['scene']} | {quantities} | {r['tolerance']:g} | {r['tier']} | {max(r['error'].values()):.2g} "
                     f"| {r['seconds']:.3f} | {r['reason']} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(prog="python3 -m validation.benchmark_tiers")
    parser.add_argument("--output", default=str(RESULTS))
    args = parser.parse_args()
    result = run()
    out = Path(args.output)
    write_json(result, out / "tiers.json")
    (out / "tiers.md").write_text(report(result))
    print(report(result))


if __name__ == "__main__":
    main()
