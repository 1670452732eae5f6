"""Sections 5-7: the uniform approximations (5.13) and (6.4) against the complete model.

Mathematics. In the scaled temperature T* = T F_o/(c_g M) of (7.1) and the depth fraction
Y* = m/M (m the overburden, M = phi_o h the hold-up):

* the corrected composite (5.13): T* = psi_b^2 - 1 + w(k Y*)^2/k, k = alpha h/delta, psi_b the
  corrected (4.24) at sqrt(2) k (1 - Y*), w the regular solution of (5.5) (12-digit C);
* the simplified equation (6.4): T* = v^2, v'' + v'/Y* + k^2 (v - v^3/Y*) = 0 with the regular
  top v'(0) = k^2 v(0)^3 and the base v'(1) = -beta h v(1)/2 (``solvers.simplified``);
* the complete model (``solvers.layer``).

(6.4) is exactly (5.5) in the top layer and (4.23) in the bottom layer, so the composite is
its leading-order matched expansion for large k: their difference is O(1/k) (first order in
delta/h). (6.4) keeps the overburden variation exactly but the dense rheology (4.14), (4.17)
everywhere, so it differs from the complete model by O(1/chi_o) in the boundary layers,
independently of h. The composite inherits both errors. The printed (5.13) (alpha for
sqrt(2) alpha, division by Psi^2, the fit (5.10), the prefactor F_c chi_o instead of F_o) is
shown for comparison. Differences are max norms over 0 < m <= M.

The paper's scenes of Figs 12-16 (partially rough, e_n = 0.8, e_t = 1, phi_o = 0.6, h = 40 d,
beta d = 1, and the variations of beta, (e_n, e_t), phi_o and h of each figure) are solved
with every tier; where the complete model has no flowing state (h below its h_stop, 42.4 d at
the base case) the table says so with the h_stop, instead of forcing a solution. The heights
of Fig. 16 are not printed; those of ``scenes/fig16.toml`` are used.
"""

from __future__ import annotations

import numpy as np

from fem_chute.errors import ConvergenceError, NoSteadyFlow
from fem_chute.io.plots import new_figure, save_figure
from fem_chute.physics.asymptotics import (bottom_layer_constant, composite_scaled_temperature,
                                           paper_bottom_layer_psi, paper_top_polynomial, top_layer_length)
from fem_chute.physics.hstop import simplified_hstop
from fem_chute.scene import Scene, bulk_for
from fem_chute.solvers import simplified
from fem_chute.solvers.top_layer import top_layer_w

from .common import check, exponent_converges, local_exponents, main, solve_or_reason

SEPARATED = dict(model="partially-rough", e_n=0.7, e_t=1.0, pair="torquato", phi_o=0.6, beta=1.0)
PAPER = dict(model="partially-rough", e_n=0.8, e_t=1.0, pair="torquato", phi_o=0.6, h=40.0, beta=1.0)
PAPER_CASES = {
    "Fig. 12": [{}],
    "Fig. 13": [{"beta": b} for b in (3.0, 1.0, 0.3, 0.1, 0.0, -0.1, -0.3, -1.0)],
    "Fig. 14": [{"e_n": 0.85}, {"e_n": 0.8}, {"e_n": 0.7}, {"e_n": 0.8, "e_t": 0.8}],
    "Fig. 15": [{"phi_o": p} for p in (0.52, 0.55, 0.58, 0.6, 0.62, 0.63)],
    "Fig. 16": [{"h": h} for h in (40.0, 50.0, 60.0, 100.0, 200.0, 400.0)],
}
QUICK_CASES = {"Fig. 12": [{}], "Fig. 14": [{"e_n": 0.7}], "Fig. 16": [{"h": 100.0}]}


def tiers(scene: Scene) -> dict:
    """T*(Y*) of every tier at the complete model's samples (or the reason a tier has no flow)."""
    state = bulk_for(scene)
    M = state.phi_o * scene.h
    out = {"theta_deg": state.theta_deg, "chi_o": state.chi_o, "A": state.A}
    complete, reason = solve_or_reason(scene)
    if complete is None:
        out["complete"] = reason
        Y = np.linspace(1e-3, 1.0, 400)
        out["y_over_h"] = 1.0 - Y
    else:
        P = complete.profiles
        Y = P.m / M
        out["complete"] = {"T_star": P.T_star, "phi": P.phi, "strain_rate_star": P.strain_rate_star,
                           "T_star_base": float(P.T_star[0]),
                           "T_star_top": complete.T_top * state.F / (6 * np.cos(state.theta) / np.pi * M),
                           "T_star_max": complete.T_max * state.F / (6 * np.cos(state.theta) / np.pi * M),
                           "h_stop": None}
        out["y_over_h"] = P.y / scene.h
    out["Y_star"] = Y
    try:
        simple = simplified.solve(scene)
        out["simplified"] = {"T_star": simple.v_at(Y) ** 2, "strain_rate_star": simple.v_at(Y),
                             "phi": scene.material.pair.phi(
            np.maximum(state.chi_o * Y / simple.v_at(Y) ** 2, scene.material.pair.chi_0)),
            "T_star_base": simple.v_base**2, "T_star_top": simple.v_top**2, "T_star_max": simple.v_max**2}
    except (NoSteadyFlow, ConvergenceError) as exc:
        out["simplified"] = {"reason": getattr(exc, "reason", "not_converged"), "message": str(exc).split("\n")[0],
                             **getattr(exc, "details", {})}
    if scene.beta > 0:
        out["simplified_h_stop"] = simplified_hstop(state.A, scene.beta)
    k = M / top_layer_length(state)
    c = bottom_layer_constant(state, scene.beta)
    T_comp = composite_scaled_temperature(k, c, Y, top_layer_w)
    out["composite"] = {"T_star": T_comp, "T_star_base": float(composite_scaled_temperature(k, c, 1.0, top_layer_w)),
                        "T_star_top": float(composite_scaled_temperature(k, c, 0.0, top_layer_w))}
    # the printed (5.13): printed bottom layer, Psi^2 in the denominator, the fit (5.10), prefactor F_c chi_o
    y = scene.h * (1.0 - Y)
    s = k * Y
    psi_top = paper_top_polynomial(s) / np.sqrt(np.maximum(s, 1e-300))
    printed = (paper_bottom_layer_psi(state, scene.beta, y) ** 2 - 1.0 + Y / psi_top**2) * state.F / (
        state.dense.F_c * state.chi_o)
    out["printed_composite"] = {"T_star": printed}
    out["k"] = k
    return out


def differences(t: dict) -> dict:
    """Max |T*_a - T*_b| between the tiers present."""
    have = {name: t[name]["T_star"] for name in ("complete", "simplified", "composite", "printed_composite")
            if isinstance(t.get(name), dict) and "T_star" in t[name]}
    pairs = [("simplified", "complete"), ("composite", "complete"), ("composite", "simplified"),
             ("printed_composite", "complete")]
    return {f"{a}_vs_{b}": float(np.max(np.abs(have[a] - have[b]))) for a, b in pairs if a in have and b in have}


def separated_scales(quick: bool) -> dict:
    heights = [100.0, 400.0] if quick else [50.0, 100.0, 200.0, 400.0, 800.0]
    rows, profiles = [], {}
    for h in heights:
        t = tiers(Scene(**SEPARATED, h=h, rtol=1e-8, order=4))
        rows.append({"h": h, "k": t["k"], **differences(t)})
        profiles[f"h={h:g}"] = t
    ks = [r["k"] for r in rows]
    return {"rows": rows, "profiles": profiles,
            "composite_vs_simplified_orders": [-p for p in local_exponents(ks, [r["composite_vs_simplified"]
                                                                           for r in rows])]}


def paper_scenes(quick: bool) -> dict:
    out = {}
    for figure, cases in (QUICK_CASES if quick else PAPER_CASES).items():
        for case in cases:
            params = {**PAPER, **case}
            t = tiers(Scene(**params, rtol=1e-6, order=3))
            label = ", ".join(f"{k}={v:g}" for k, v in case.items()) or "base case"
            entry = {"figure": figure, "case": label, "parameters": params, "theta_deg": t["theta_deg"],
                     "differences": differences(t)}
            for name in ("complete", "simplified"):
                r = t[name]
                entry[name] = ({k: r[k] for k in ("T_star_base", "T_star_top", "T_star_max")} if "T_star" in r
                               else {k: v for k, v in r.items() if np.ndim(v) == 0})
            entry["composite"] = {k: t["composite"][k] for k in ("T_star_base", "T_star_top")}
            entry["simplified_h_stop"] = t.get("simplified_h_stop")
            out[f"{figure}: {label}"] = {"entry": entry, "profiles": t}
    return out


def compute(quick: bool = False) -> dict:
    sep, paper = separated_scales(quick), paper_scenes(quick)
    rows = sep["rows"]
    ks = [r["k"] for r in rows]
    checks = [
        check("uniform: composite (5.13) vs (6.4) is first order in delta/h (1/k)",
              **exponent_converges(ks, [-p for p in sep["composite_vs_simplified_orders"]], -1.0, 1.0)),
        check("uniform: (6.4) vs complete stays at the O(1/chi_o) of the dense rheology as h grows",
              max(r["simplified_vs_complete"] for r in rows) < 2.0 * min(r["simplified_vs_complete"] for r in rows),
              values=[r["simplified_vs_complete"] for r in rows]),
        check("uniform: the corrected (5.13) is closer to the complete model than the printed one",
              all(r["composite_vs_complete"] < r["printed_composite_vs_complete"] for r in rows),
              values=[(r["composite_vs_complete"], r["printed_composite_vs_complete"]) for r in rows]),
        check("paper scenes: the base case (h = 40 d, e_n = 0.8, beta d = 1) has no flowing state",
              paper["Fig. 12: base case"]["entry"]["complete"].get("reason") == "below_h_stop",
              complete=paper["Fig. 12: base case"]["entry"]["complete"]),
    ]
    table = [v["entry"] for v in paper.values()]
    summary = {"separated_scales": {"scene": SEPARATED, "rows": rows,
                                    "composite_vs_simplified_orders": sep["composite_vs_simplified_orders"]},
               "paper_scenes": table}
    return {"summary": summary, "checks": checks, "figures": {"separated": sep, "paper": paper}}


def _plot_tiers(ax_phi, ax_T, t, label, color):
    y = t["y_over_h"]
    keep = y <= 1.05
    if "T_star" in t["complete"]:
        ax_phi.plot(y[keep], t["complete"]["phi"][keep], "-", color=color, label=f"complete, {label}")
        ax_T.plot(y[keep], t["complete"]["T_star"][keep], "-", color=color, label=f"complete, {label}")
    if "T_star" in t["simplified"]:
        ax_phi.plot(y[keep], t["simplified"]["phi"][keep], "--", color=color)
        ax_T.plot(y[keep], t["simplified"]["T_star"][keep], "--", color=color)
    ax_T.plot(y[keep], t["composite"]["T_star"][keep], ":", color=color,
              label=None if "T_star" in t["complete"] else f"(5.13), {label} (no complete flow)")


def _style_key(ax, with_composite: bool = True):
    """A legend of the three tiers' line styles (colours tell the cases apart)."""
    from matplotlib.lines import Line2D

    styles = [("-", "complete model (3.1), (3.3)"), ("--", "simplified (6.4)")]
    if with_composite:
        styles.append((":", "composite (5.13), corrected"))
    ax.add_artist(ax.legend([Line2D([], [], color="0.3", ls=ls) for ls, _ in styles], [name for _, name in styles],
                            fontsize=6, loc="lower left"))


def make_figures(results: dict, outdir) -> list:
    figs = results["figures"]
    paths = []
    fig = new_figure(7.0, 3.5)
    ax1, ax2 = fig.subplots(1, 2)
    for i, (key, t) in enumerate(figs["separated"]["profiles"].items()):
        _plot_tiers(ax1, ax2, t, key, f"C{i}")
    ax1.set(xlabel="height above the base y/h", ylabel=r"volume fraction $\phi$", ylim=(0.55, 0.65),
            title="separated scales, e_n = 0.7")
    ax2.set(xlabel="height above the base y/h", ylabel=r"scaled temperature $T^*$ (7.1)", title="three tiers")
    ax2.legend(fontsize=6, loc="upper right")
    _style_key(ax2)
    paths += save_figure(fig, f"{outdir}/uniform_separated_scales")
    fig = new_figure(5.0, 3.5)
    ax = fig.add_subplot()
    rows = figs["separated"]["rows"]
    k = [r["k"] for r in rows]
    for key in ("simplified_vs_complete", "composite_vs_complete", "composite_vs_simplified",
                "printed_composite_vs_complete"):
        ax.loglog(k, [r[key] for r in rows], "o-", label=key.replace("_", " "))
    ax.loglog(k, rows[-1]["composite_vs_simplified"] * k[-1] / np.array(k), "k:", label="slope -1")
    ax.set(xlabel="k = alpha h/delta", ylabel="max |T* - T*|", title="tiers against each other")
    ax.legend(fontsize=6)
    paths += save_figure(fig, f"{outdir}/uniform_orders")
    # Fig. 12 (the upper layer) has no flowing state at its scene: the same panels at e_n = 0.7, h = 100 d
    t = figs["separated"]["profiles"].get("h=100")
    if t is not None:
        fig = new_figure(9.0, 3.2)
        axes = fig.subplots(1, 3)
        depth = (1.0 - t["y_over_h"]) * 100.0
        top = depth < 25.0
        axes[0].plot(depth[top], t["complete"]["phi"][top], "-", label="complete")
        axes[0].plot(depth[top], t["simplified"]["phi"][top], "--", label="(6.4)")
        for name, style in (("complete", "-"), ("simplified", "--")):
            axes[1].plot(depth[top], t[name]["T_star"][top], style, label=name)
            axes[2].plot(depth[top], t[name]["strain_rate_star"][top], style, label=name)
        axes[1].plot(depth[top], t["composite"]["T_star"][top], ":", label="(5.13)")
        axes[2].plot(depth[top], np.sqrt(np.maximum(t["composite"]["T_star"][top], 0.0)), ":", label="(5.13)")
        for ax, name in zip(axes, (r"volume fraction $\phi$", r"scaled temperature $T^*$ (7.1)",
                                   r"scaled strain rate $\dot\gamma^*$ (7.2)")):
            ax.set(xlabel="depth below h, (h - y)/d", ylabel=name)
            ax.legend(fontsize=6)
        axes[0].set_title("Fig. 12 panels at e_n = 0.7, h = 100 d")
        paths += save_figure(fig, f"{outdir}/fig12_upper_layer_substitute")
    by_figure = {}
    for key, v in figs["paper"].items():
        by_figure.setdefault(v["entry"]["figure"], []).append(v)
    for figure, items in by_figure.items():
        fig = new_figure(7.0, 3.5)
        ax1, ax2 = fig.subplots(1, 2)
        for i, v in enumerate(items):
            _plot_tiers(ax1, ax2, v["profiles"], v["entry"]["case"], f"C{i}")
        flowing = [v["entry"]["case"] for v in items if "T_star_base" in v["entry"]["complete"]]
        ax1.set(xlabel="height above the base y/h", ylabel=r"volume fraction $\phi$",
                title=f"{figure}: complete model flows in {len(flowing)} of {len(items)} cases")
        ax2.set(xlabel="height above the base y/h", ylabel=r"scaled temperature $T^*$ (7.1)", title="three tiers")
        ax2.legend(fontsize=5, loc="upper right")
        _style_key(ax2)
        paths += save_figure(fig, f"{outdir}/{figure.replace('. ', '').lower()}_tiers")
    return paths


if __name__ == "__main__":
    main(compute, make_figures, "uniform")
