"""The Johnson-Jackson wall under an inclined layer: where it dissipates or energises, its h_stop,
and how the solver fares on it (docs/derivations.md, "Base conditions").

    python3 -m validation.johnson_jackson [--quick] [--n 200] [--out DIR]

writes DIR/johnson_jackson.json and DIR/johnson_jackson.md (default ``validation/results/``):

* **character.** The flux into the wall is q = n_w T^(1/2) [(3 sqrt(3)/2)(1 - e_w^2) T -
  sigma_w^2/(sqrt(3) phi' n_w^2 T)], n_w = phi chi/phi_max. On a layer sigma_w = tan(theta) F(chi_b) T_b, so
  the sign of q depends on the base density alone: the wall dissipates iff phi'(1 - e_w^2) > Pi(chi_b),
  Pi = (2/9)(tan(theta) F phi_max/(phi chi))^2. The table gives Pi at the dilute end of the admissible
  densities, at the bulk chi_o (the state that decides the routes and existence checks) and as the layer
  jams (Pi_c = (2/9)(mu_c G_c phi_max/phi_c)^2), and whether Pi increases with chi on the grid.
* **h_stop.** beta_j = (3 sqrt(3)/2)(1 - e_w^2)(1 - Pi_c/(phi'(1 - e_w^2)))/K_c (Torquato: phi_max = phi_c): where
  beta_j > 0 the Bessel relation gives h_stop, checked against the amplitude continuation (and the
  branch checked to lie above it: a supercritical bifurcation, so the closed-form BelowHStop is right);
  where beta_j <= 0 there is none.
* **solves.** Random scenes of the fuzz box (``validation.fuzz.sample_scene``) on random walls
  (phi' log-uniform in [1e-3, 1], e_w uniform in [0.3, 1]): outcome counts; every flow's energy balance
  (with the slip work) and wall shear stress relation; every below_h_stop against the closed form.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections import Counter
from pathlib import Path

import numpy as np

from fem_chute.errors import ConvergenceError, InvalidInputError, NoSteadyFlow, StressRatioUnattainable
from fem_chute.physics.base import RHO_S, JohnsonJackson, bulk_base_state
from fem_chute.physics.bulk import bulk_state, dense_limit
from fem_chute.physics.constitutive import rheology
from fem_chute.physics.existence import admissible_densities
from fem_chute.physics.hstop import dense_limit_hstop
from fem_chute.physics.material import Material
from fem_chute.physics.pair import PHI_RCP
from fem_chute.scene import Scene, bulk_for
from fem_chute.solvers.hstop import complete_hstop
from fem_chute.solvers.layer import solve

from .fuzz import MODELS, PAIRS, RESULTS, justify, sample_scene, source_commit

#: the walls of the h_stop table: (specularity, e_w)
HSTOP_WALLS = ((1.0, 0.1), (1.0, 0.3), (1.0, 0.5), (1.0, 0.7), (0.8, 0.1), (0.8, 0.3), (0.6, 0.1), (0.5, 0.9))


def threshold(material: Material, tan_theta: float, chi: np.ndarray) -> np.ndarray:
    """Pi(chi) = (2/9)(tan(theta) F phi_max/(phi chi))^2: the wall dissipates at base density chi iff
    phi'(1 - e_w^2) > Pi."""
    r = rheology(material, tan_theta, chi=np.asarray(chi, dtype=float))
    return 2.0 / 9.0 * (tan_theta * r.F.val * PHI_RCP / (r.phi.val * r.chi.val)) ** 2


def character_row(model: str, pair: str, e_n: float, phi_o: float) -> dict:
    material = Material(model, e_n, 1.0, pair)
    state = bulk_state(material, phi_o=phi_o)
    chi, _, _ = admissible_densities(material, state.tan_theta, state.chi_o)
    with np.errstate(all="ignore"):
        ok = []
        for c in chi[:: max(1, chi.size // 600)]:
            try:
                ok.append((c, float(threshold(material, state.tan_theta, np.array([c]))[0])))
            except StressRatioUnattainable:
                pass
    values = np.array(ok)
    dense = dense_limit(material, state.tan_theta, material.pair.phi_c)
    pi_c = None if dense.G_c is None else 2.0 / 9.0 * (dense.mu_c * dense.G_c * PHI_RCP / dense.phi_ref) ** 2
    return {"model": model, "pair": pair, "e_n": e_n, "phi_o": phi_o, "theta_deg": state.theta_deg,
            "chi_o": state.chi_o, "chi_low": float(values[0, 0]), "chi_high": float(values[-1, 0]),
            "Pi_low": float(values[0, 1]), "Pi_bulk": float(threshold(material, state.tan_theta, [state.chi_o])[0]),
            "Pi_high": float(values[-1, 1]), "Pi_jammed": pi_c,
            "increasing": bool(np.all(np.diff(values[:, 1]) >= -1e-9 * values[1:, 1]))}


def hstop_row(e_n: float, phi_o: float, specularity: float, e_w: float, continuation: bool) -> dict:
    material = Material("partially-rough", e_n, 1.0)
    state = bulk_state(material, phi_o=phi_o)
    wall = JohnsonJackson(specularity, e_w)
    dense = dense_limit(material, state.tan_theta, material.pair.phi_c)
    row = {"e_n": e_n, "phi_o": phi_o, "specularity": specularity, "e_w": e_w,
           "product": specularity * (1.0 - e_w**2),
           "beta_j": wall.jammed_robin_coefficient(material, dense, state.tan_theta),
           "beta_bulk": wall.robin_coefficient(bulk_base_state(material, state, 10.0)),
           "robin_beta1_h_stop": dense_limit_hstop(material, state, 1.0).h_stop}
    if not row["beta_j"] > 0:
        return {**row, "h_stop": None}
    row["h_stop"] = dense_limit_hstop(material, state, wall).h_stop
    if continuation:
        stop = complete_hstop(material, phi_o=phi_o, beta=wall)
        row.update(h_stop_continuation=stop.h_stop, error_estimate=stop.error_estimate,
                   relative_difference=abs(stop.h_stop - row["h_stop"]) / row["h_stop"],
                   supercritical=all(p["h"] > row["h_stop"] for p in stop.branch))
    return row


def sample_wall_scene(seed: int, index: int) -> dict:
    """A fuzz-box scene (material, bulk state, h) on a random Johnson-Jackson wall."""
    scene = sample_scene(seed, index)
    scene.pop("beta")
    rng = np.random.default_rng([seed, index, 12])
    return {**scene, "base": "johnson-jackson", "specularity": float(10.0 ** rng.uniform(-3.0, 0.0)),
            "e_w": float(rng.uniform(0.3, 1.0))}


def solve_row(seed: int, index: int, max_seconds: float) -> dict:
    """Solve one scene and check what it returns independently of the solver."""
    kwargs = sample_wall_scene(seed, index)
    row = {"index": index, **kwargs}
    started = time.perf_counter()
    try:
        scene = Scene(**kwargs)
        solution = solve(scene, max_seconds=max_seconds)
        v, M = solution.verification, solution.M
        theta = math.radians(solution.theta_deg)
        sigma = math.tan(theta) * 6.0 * math.cos(theta) / math.pi * M
        n_w = solution.phi_base * solution.chi_base / PHI_RCP
        slip = (math.pi * math.sqrt(3.0) / 6.0 * scene.specularity * RHO_S * n_w * math.sqrt(solution.T_base)
                * solution.slip_velocity)
        row.update(outcome="flowing", energy_balance=v["energy_balance"], slip_relation=abs(slip / sigma - 1.0),
                   slip_work_share=v["slip_work"] / (v["slip_work"] + abs(v["wall_dissipation"])),
                   T_base=solution.T_base, chi_base=solution.chi_base, slip_velocity=solution.slip_velocity,
                   character=scene.base_condition.character(bulk_base_state(scene.material, bulk_for(scene), M)))
    except NoSteadyFlow as exc:
        row.update(outcome="no_steady_flow", reason=exc.reason, kind=exc.details.get("kind", ""))
        if exc.reason == "below_h_stop" and exc.details.get("kind") == "closed_form":
            stop = dense_limit_hstop(scene.material, bulk_for(scene), scene.base_condition)
            row["justified"] = bool(scene.h * bulk_for(scene).phi_o <= stop.M_stop)
        else:
            row["justified"], _ = justify(scene, exc)
    except ConvergenceError as exc:
        row.update(outcome="not_converged", detail=str(exc).splitlines()[0][:200])
    except InvalidInputError as exc:
        row.update(outcome="invalid_input", detail=str(exc)[:200])
    row["seconds"] = round(time.perf_counter() - started, 3)
    return row


def run(quick: bool, n: int, out: Path, seed: int = 12, max_seconds: float = 30.0) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    densities = (0.6,) if quick else (0.5, 0.6, 0.62)
    character = [character_row(model, pair, e_n, phi_o) for model in MODELS for pair in PAIRS
                 for e_n in ((0.7,) if quick else (0.6, 0.7, 0.8, 0.9)) for phi_o in densities]
    hstop = [hstop_row(e_n, 0.6, sp, ew, continuation=not quick) for e_n in (0.7, 0.8) for sp, ew in HSTOP_WALLS]
    solves = [solve_row(seed, i, max_seconds) for i in range(0 if quick else n)]
    flows = [r for r in solves if r["outcome"] == "flowing"]
    report = {
        "commit": source_commit(), "character": character, "hstop": hstop, "solves": solves,
        "solve_counts": dict(Counter(r["outcome"] + (f":{r['reason']}" if "reason" in r else "") for r in solves)),
        "worst_energy_balance": max((r["energy_balance"] for r in flows), default=None),
        "worst_slip_relation": max((r["slip_relation"] for r in flows), default=None),
        "unjustified": [r["index"] for r in solves if r["outcome"] == "no_steady_flow" and not r["justified"]],
    }
    (out / "johnson_jackson.json").write_text(json.dumps(report, indent=1, default=float))
    (out / "johnson_jackson.md").write_text(markdown(report))
    return report


def markdown(report: dict) -> str:
    lines = ["# The Johnson-Jackson wall (`python -m validation.johnson_jackson`)", "",
             f"commit {report['commit']}", "", "## Where it dissipates: phi'(1 - e_w^2) > Pi(chi_base)", "",
             "| model | pair | e_n | phi_o | theta (deg) | Pi dilute | Pi(chi_o) | Pi jammed | increasing in chi |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in report["character"]:
        jammed = "no G_c" if r["Pi_jammed"] is None else f"{r['Pi_jammed']:.4f}"
        lines.append(f"| {r['model']} | {r['pair']} | {r['e_n']:g} | {r['phi_o']:g} | {r['theta_deg']:.3f} | "
                     f"{r['Pi_low']:.4f} | {r['Pi_bulk']:.4f} | {jammed} | {r['increasing']} |")
    lines += ["", "## h_stop (partially rough, e_t = 1, phi_o = 0.6)", "",
              "| e_n | phi' | e_w | phi'(1 - e_w^2) | beta_e d (bulk base) | beta_j d | h_stop (d) | continuation, "
              "rel. difference | supercritical | Robin beta d = 1 |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in report["hstop"]:
        stop = "none" if r["h_stop"] is None else f"{r['h_stop']:.6g}"
        cont = (f"{r['h_stop_continuation']:.8g}, {r['relative_difference']:.1e}" if "h_stop_continuation" in r
                else "")
        lines.append(f"| {r['e_n']:g} | {r['specularity']:g} | {r['e_w']:g} | {r['product']:.3f} | "
                     f"{r['beta_bulk']:.4f} | {r['beta_j']:.4f} | {stop} | {cont} | {r.get('supercritical', '')} | "
                     f"{r['robin_beta1_h_stop']:.4g} |")
    lines += ["", f"## Solves of {len(report['solves'])} random scenes on random walls", "",
              f"outcomes: {report['solve_counts']}; worst energy balance of a flow {report['worst_energy_balance']}, "
              f"worst |k u_slip/sigma_w - 1| {report['worst_slip_relation']}; unjustified no-flow results: "
              f"{report['unjustified']}", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one material, closed forms only, no solves")
    parser.add_argument("--n", type=int, default=200, help="random scenes to solve")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    report = run(args.quick, args.n, args.out)
    print(markdown(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
