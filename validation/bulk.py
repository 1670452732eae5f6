"""Section 3 and the existence of a bottom layer (section 4): bulk correction, H, angles.

Mathematics. In the bulk of a layer thicker than the conduction length delta = d/eps the
energy balance (3.8) is algebraic at leading order, S(phi_o) = mu G^2 - eps^2 D = 0 (3.9),
which fixes theta(phi_o) (3.11). The next correction comes from conduction: with the exact
momentum balance of the overburden coordinate, P = F(phi) T = c m (c = 6 cos(theta)/pi), the
energy equation d/dm (K phi T^(1/2) dT/dm) + S T^(3/2)/phi = 0 expanded in 1/m^2 gives

    phi = phi_o + (delta/h)^2 phi^(2)(y*) + O((delta/h)^4),
    (delta/h)^2 phi^(2) = -K_o / (2 S'(phi_o) Y^2),    Y = m/phi_o = h (1 - y*),        (3.17)

the series being in even powers of delta/Y (each conduction term lowers the power of m by 2),
plus boundary-layer tails exponentially small in Y and in the height above the base. So at a
fixed y* = 1 - m/M, the difference phi - phi_o scales as h^-2 and the remainder
phi - phi_o - (3.17) as h^-4. If instead y* is read as y/h with y the height above the base,
the bottom layer's displacement (int (1/phi - 1/phi_o) dm, O(delta)) shifts Y by O(delta) and
the remainder is O(h^-3): the overburden is the variable in which (3.17) is a clean expansion.

Tolerances follow from the next order: the local exponent between h and 2h of
a h^-p (1 + b h^-2) deviates from -p by ~(3/4) b h^-2/ln 2, so the checks ask that the
deviations fall like h^-2 (like h^-1 for the y/h variant) along the sequence
(``common.exponent_converges``). The exponential tails of the boundary layers,
e^(-H^(1/2) h/(2 delta)) times their amplitude, are comparable with the remainder only at
h = 100, which the fits therefore leave out (the summary reports the tails). The finite element
error of phi at y* = 1/2 is measured by re-solving with degree p + 1.

Figures 2-3 (phi^(2)(1 - y*)^2 = -K_o eps^2/(2 S'(phi_o)) against phi_o, four a_t, both pair
functions) are computed in the nearly elastic limit the theory is built on: the curves depend
on e_n only through O(eps^2) terms (p_phi's 2 - eps^2, B G^2), so at e_n = 0.9999 they are within
~0.2 % of the limit (the check: the change 0.999 -> 0.9999 is a tenth of the change 0.99 -> 0.999); Fig. 4 from (3.17) at h = 40 d, Figs 5-6 (H of (4.12)
against e_n) and 7-8 (the contour H = 0 in the (phi_o, e_n) plane, ``critical_restitution``).
States whose production-dissipation balance lies on the secondary root of (3.6) (docs/errata.md,
erratum 6) have no bulk state here and are left out of the curves.
"""

from __future__ import annotations

import numpy as np

from fem_chute.errors import NoSteadyFlow
from fem_chute.io.plots import new_figure, save_figure
from fem_chute.physics.bulk import bulk_density_correction, bulk_state, critical_restitution, inclination
from fem_chute.physics.material import Material
from fem_chute.physics.models import PARTIALLY_ROUGH, LaurentCoefficient, ParticleModel
from fem_chute.scene import Scene

from .common import (check, exponent_converges, fitted_exponent, local_exponents, main, overburden_at_height,
                     phi_at, solve_or_reason)

A_T_VALUES = (0.0, 0.2, 1.0, 5.0)
PAIRS = ("torquato", "carnahan-starling")
NEARLY_ELASTIC = 0.9999
VALIDATION_SCENE = dict(model="partially-rough", e_n=0.7, e_t=1.0, pair="torquato", phi_o=0.6, beta=1.0)


def _material(model, e_n, a_t, pair):
    return Material(model, e_n, 1.0 - a_t * (1.0 - e_n), pair)


def scaled_correction(material: Material, phi_o: float) -> float:
    """phi^(2) (1 - y*)^2 of (3.17) (NaN where there is no bulk state on the principal root)."""
    try:
        state = bulk_state(material, phi_o=phi_o)
    except NoSteadyFlow:
        return np.nan
    return float(bulk_density_correction(material, state, material.delta))   # Y = delta


def divergence_density(phis, values) -> float | None:
    """Where phi^(2) passes through infinity (S' = 0): the zero of 1/phi^(2), by linear interpolation."""
    inverse = 1.0 / np.asarray(values)
    ok = np.isfinite(inverse)
    p, q = np.asarray(phis)[ok], inverse[ok]
    change = np.nonzero(np.sign(q[:-1]) != np.sign(q[1:]))[0]
    if change.size == 0:
        return None
    i = change[0]
    return float(p[i] - q[i] * (p[i + 1] - p[i]) / (q[i + 1] - q[i]))


def figures_2_3(quick: bool) -> dict:
    phis = np.linspace(0.05, 0.635, 40 if quick else 120)
    curves = {}
    for model in ("rough", "partially-rough"):
        for pair in PAIRS:
            for a_t in A_T_VALUES:
                values = [scaled_correction(_material(model, NEARLY_ELASTIC, a_t, pair), p) for p in phis]
                dense = phis >= 0.45
                v2, v3 = ([scaled_correction(_material(model, e, a_t, pair), p) for p in phis[dense]]
                          for e in (0.99, 0.999))
                v4 = np.array(values)[dense]
                curves[f"{model}/{pair}/a_t={a_t:g}"] = {
                    "model": model, "pair": pair, "a_t": a_t, "phi_o": phis, "value": np.array(values),
                    "divergence_phi": divergence_density(phis, values),
                    "value_near_close_packing": float(values[-1]),
                    "eps2_convergence_ratio": float(np.nanmax(np.abs(v4 / np.array(v3) - 1.0))
                                                    / np.nanmax(np.abs(np.array(v3) / np.array(v2) - 1.0))),
                    "change_from_e_n_0.999": float(np.nanmax(np.abs(v4 / np.array(v3) - 1.0))),
                }
    return curves


def figure_4(quick: bool) -> dict:
    """phi(y) from (3.17) at h = 40 d, phi_o = 0.6, a_t = 1 (e_t = e_n), both models, Torquato."""
    h = 40.0
    y = np.linspace(0.0, h - 1.0, 40 if quick else 157)
    out = {}
    for model in ("rough", "partially-rough"):
        for e_n in (0.5, 0.7, 0.9, 0.98):
            m = Material(model, e_n, e_n, "torquato")
            entry = {"model": model, "e_n": e_n, "delta_over_h": m.delta / h,
                     "theta_deg": float(np.degrees(inclination(m, 0.6)))}
            try:
                st = bulk_state(m, phi_o=0.6)
                entry.update(y=y, phi=0.6 + bulk_density_correction(m, st, h - y), boundary_layer=st.R_c > 0)
            except NoSteadyFlow as exc:
                entry["no_bulk_state"] = exc.reason
            out[f"{model}/e_n={e_n:g}"] = entry
    return out


def figures_5_6(quick: bool) -> dict:
    e_n = np.linspace(0.3, 0.995, 15 if quick else 60)
    cases = [(0.0, 0.5), (0.0, 0.6), (0.0, 0.64), (0.3, 0.6)]
    out = {}
    for model in ("rough", "partially-rough"):
        for pair in PAIRS:
            for a_t, phi_o in cases:
                H = []
                for e in e_n:
                    try:
                        H.append(bulk_state(_material(model, e, a_t, pair), phi_o=phi_o).H)
                    except (NoSteadyFlow, ValueError):   # phi_o = 0.64 is the divergence of Torquato's chi
                        H.append(np.nan)
                H = np.array(H)
                sign_change = np.nonzero((H[:-1] > 0) & (H[1:] <= 0))[0]
                out[f"{model}/{pair}/a_t={a_t:g}/phi_o={phi_o:g}"] = {
                    "model": model, "pair": pair, "a_t": a_t, "phi_o": phi_o, "e_n": e_n, "H": H,
                    "H_changes_sign_at_e_n": float(e_n[sign_change[-1]]) if sign_change.size else None}
    return out


def figures_7_8(quick: bool) -> dict:
    phis = np.array([0.5, 0.6]) if quick else np.linspace(0.45, 0.635, 9)
    pairs = ("torquato",) if quick else PAIRS
    out = {}
    for model in ("rough", "partially-rough"):
        for pair in pairs:
            for a_t in A_T_VALUES:
                e_c = [critical_restitution(model, a_t, p, pair) for p in phis]
                out[f"{model}/{pair}/a_t={a_t:g}"] = {"model": model, "pair": pair, "a_t": a_t, "phi_o": phis,
                                                     "critical_e_n": np.array([np.nan if e is None else e for e in e_c])}
    return out


def _rough_dissipation_factor(eps2, a_t):
    """Table 1's partially rough model with D_phi carrying (1 + a_t) (the rough factor; erratum 4)."""
    c = PARTIALLY_ROUGH.coefficients(eps2, a_t)
    return {**c, "D": LaurentCoefficient((144.0 / np.pi**1.5 * (1.0 + a_t),))}


ROUGH_FACTOR_MODEL = ParticleModel("partially-rough, D with (1 + a_t)", _rough_dissipation_factor)

#: (figure, model, e_n, e_t, phi_o, printed angle in degrees)
PRINTED_ANGLES = [
    ("Fig. 4", "partially-rough", 0.5, 0.5, 0.6, 22.00), ("Fig. 4", "partially-rough", 0.7, 0.7, 0.6, 21.05),
    ("Fig. 4", "partially-rough", 0.9, 0.9, 0.6, 19.23), ("Fig. 4", "partially-rough", 0.98, 0.98, 0.6, 11.01),
    ("Fig. 10", "partially-rough", 0.8, 1.0, 0.6, 19.92), ("Fig. 13", "partially-rough", 0.8, 1.0, 0.6, 19.91),
    ("Fig. 14", "partially-rough", 0.85, 1.0, 0.6, 18.36), ("Fig. 14", "partially-rough", 0.8, 1.0, 0.6, 19.91),
    ("Fig. 14", "partially-rough", 0.7, 1.0, 0.6, 21.80), ("Fig. 14", "partially-rough", 0.8, 0.8, 0.6, 21.58),
    *[("Fig. 15", "partially-rough", 0.8, 1.0, p, a) for p, a in
      [(0.52, 20.09), (0.55, 20.01), (0.58, 19.95), (0.6, 19.91), (0.62, 19.88), (0.63, 19.87)]],
    ("Fig. 16", "partially-rough", 0.8, 1.0, 0.6, 19.911),
]


def angle_table() -> list[dict]:
    rows = []
    for figure, model, e_n, e_t, phi_o, printed in PRINTED_ANGLES:
        table_1 = float(np.degrees(inclination(Material(model, e_n, e_t), phi_o)))
        rough_d = float(np.degrees(inclination(Material(ROUGH_FACTOR_MODEL, e_n, e_t), phi_o)))
        rows.append({"figure": figure, "e_n": e_n, "e_t": e_t, "phi_o": phi_o, "paper_deg": printed,
                     "table_1_deg": table_1, "difference_deg": table_1 - printed,
                     "with_D_factor_1_plus_a_t_deg": rough_d})
    return rows


def bulk_correction_exponents(quick: bool) -> dict:
    """phi - phi_o against (3.17) at y* = 1 - m/M = 1/2 in complete-model solutions, h = 100 ... 2000 d."""
    heights = [200.0, 400.0, 800.0] if quick else [100.0, 200.0, 400.0, 800.0, 1600.0, 2000.0]
    material = Material(VALIDATION_SCENE["model"], VALIDATION_SCENE["e_n"], VALIDATION_SCENE["e_t"])
    state = bulk_state(material, phi_o=0.6)
    rows = []
    for h in heights:
        scene = Scene(**VALIDATION_SCENE, h=h, rtol=1e-10, order=4)
        sol, reason = solve_or_reason(scene)
        if sol is None:
            raise RuntimeError(f"the validation scene has no flowing state at h = {h}: {reason}")
        m = 0.5 * sol.M
        difference = float(phi_at(sol, m)[0]) - state.phi_o
        predicted = float(bulk_density_correction(material, state, m / state.phi_o))
        # the same comparison with y* = y/h, y the height above the base (y = h/2)
        m_y = overburden_at_height(sol, 0.5 * h)
        difference_y = float(phi_at(sol, m_y)[0]) - state.phi_o
        predicted_y = float(bulk_density_correction(material, state, 0.5 * h))
        rows.append({"h": h, "difference": difference, "predicted": predicted, "remainder": difference - predicted,
                     "remainder_in_y": difference_y - predicted_y,
                     "solver_relative_estimate": max(sol.error_estimate.values[k] / abs(getattr(sol, k))
                                                     for k in sol.error_estimate.values),
                     "n_elements": sol.n_elements})
    # finite element error of phi(M/2) at the largest h: re-solve with degree p + 1, tighter tolerance
    h = heights[-1]
    richer = solve_or_reason(Scene(**VALIDATION_SCENE, h=h, rtol=1e-11, order=5))[0]
    fe_error = abs(float(phi_at(richer, 0.5 * richer.M)[0]) - state.phi_o - rows[-1]["difference"])
    # exponential tails of the two boundary layers at mid-height, e^(-kappa (h/2)/delta) times the
    # bottom layer's tail amplitude (the top layer decays at the same rate)
    from fem_chute.physics.asymptotics import inner_equation
    inner = inner_equation(material, state)
    y_ref = 30.0
    tail_amplitude = abs(inner.profile(1.0, np.array([y_ref]))[0] - state.chi_o) * np.exp(inner.kappa * y_ref / state.delta)
    dphi_dchi = material.pair.dphi_dchi(state.chi_o)
    for row in rows:
        row["boundary_layer_tail"] = float(dphi_dchi * tail_amplitude * np.exp(-inner.kappa * 0.5 * row["h"] / state.delta))
    fit = [r for r in rows if r["h"] >= 200.0]
    hs = [r["h"] for r in fit]
    return {"rows": rows, "fe_error_at_largest_h": fe_error,
            "difference_exponents": local_exponents(hs, [r["difference"] for r in fit]),
            "remainder_exponents": local_exponents(hs, [r["remainder"] for r in fit]),
            "remainder_in_y_exponents": local_exponents(hs, [r["remainder_in_y"] for r in fit]),
            "difference_fit": fitted_exponent(hs, [r["difference"] for r in fit]),
            "remainder_fit": fitted_exponent(hs, [r["remainder"] for r in fit]),
            "remainder_in_y_fit": fitted_exponent(hs, [r["remainder_in_y"] for r in fit])}


def compute(quick: bool = False) -> dict:
    f23, f4, f56, f78 = figures_2_3(quick), figure_4(quick), figures_5_6(quick), figures_7_8(quick)
    angles = angle_table()
    exps = bulk_correction_exponents(quick)
    hs = [r["h"] for r in exps["rows"] if r["h"] >= 200.0]
    ratios = [c["eps2_convergence_ratio"] for c in f23.values()]
    checks = [
        check("bulk: phi - phi_o ~ h^-2 at fixed y* = 1 - m/M",
              **exponent_converges(hs, exps["difference_exponents"], -2.0, 2.0)),
        check("bulk: remainder after (3.17) ~ h^-4", **exponent_converges(hs, exps["remainder_exponents"], -4.0, 2.0)),
        check("bulk: with y* = y/h the remainder is only ~ h^-3 (bottom-layer displacement)",
              **exponent_converges(hs, exps["remainder_in_y_exponents"], -3.0, 1.0)),
        check("bulk: finite element error of phi(M/2) far below the remainder",
              exps["fe_error_at_largest_h"] < 0.01 * abs(exps["rows"][-1]["remainder"]),
              fe_error=exps["fe_error_at_largest_h"], remainder=exps["rows"][-1]["remainder"]),
        check("Figs 2-3: O(eps^2) approach to the nearly elastic limit (change 0.999 -> 0.9999 is ~1/10 of "
              "0.99 -> 0.999, phi_o >= 0.45)", all(0.05 < r < 0.2 for r in ratios), ratios=ratios),
        check("Fig. 15 angles reproduced to 0.01 deg",
              all(abs(r["difference_deg"]) < 0.01 for r in angles if r["figure"] == "Fig. 15"),
              differences=[r["difference_deg"] for r in angles if r["figure"] == "Fig. 15"]),
        check("Figs 5-6: H > 0 at low e_n and H < 0 as e_n -> 1 on every curve (Fig. 6: partially rough)",
              all(c["H_changes_sign_at_e_n"] is not None for c in f56.values()
                  if c["model"] == "partially-rough" and c["pair"] == "torquato" and c["phi_o"] < 0.64),
              sign_changes={k: c["H_changes_sign_at_e_n"] for k, c in f56.items()}),
    ]
    rough_cs = f23["rough/carnahan-starling/a_t=0"]
    divergences = {k: c["divergence_phi"] for k, c in f23.items()}
    paper_vs_ours = [
        {"quantity": "max of phi^(2)(1-y*)^2 near close packing, rough (Fig. 2)", "paper": "about 2",
         "ours": {"carnahan-starling": rough_cs["value_near_close_packing"],
                  "torquato": f23["rough/torquato/a_t=0"]["value_near_close_packing"]},
         "note": "a_t = 0, nearly elastic; the Carnahan-Starling curve matches 'about 2'"},
        {"quantity": "phi_o where phi^(2) diverges (S' = 0)", "paper": "close to 0.1 (text), 0.2-0.3 (later)",
         "ours": divergences},
        {"quantity": "delta/h at h = 40 d", "paper": {"e_n=0.9": 0.08, "e_n=0.5": 0.0353},
         "ours": {"e_n=0.9": 1 / np.sqrt(0.1) / 40, "e_n=0.5": 1 / np.sqrt(0.5) / 40}},
        {"quantity": "existence boundary H = 0 (Figs 7-8)", "paper": "e_n about 0.75 rough, close to 0.9 partially rough",
         "ours": {k: list(v["critical_e_n"]) for k, v in f78.items()}},
        {"quantity": "inclination angles", "paper": "see rows", "ours": angles,
         "note": "Fig. 4's e_n = 0.9, 0.98 angles and Fig. 14's e_t = 0.8 angle are reproduced only with "
                 "D_phi (1 + a_t) in the partially rough model (erratum 4); Fig. 4's e_n = 0.5, 0.7 by neither"},
    ]
    summary = {"bulk_correction": {k: v for k, v in exps.items()}, "paper_vs_ours": paper_vs_ours,
               "fig4_delta_over_h": {k: v["delta_over_h"] for k, v in f4.items()},
               "scene": VALIDATION_SCENE}
    return {"summary": summary, "checks": checks,
            "figures": {"fig2_3": f23, "fig4": f4, "fig5_6": f56, "fig7_8": f78, "exponents": exps}}


def make_figures(results: dict, outdir) -> list:
    figs = results["figures"]
    paths = []
    for number, model in ((2, "rough"), (3, "partially-rough")):
        fig = new_figure(6.0, 4.0)
        ax = fig.add_subplot()
        for key, c in figs["fig2_3"].items():
            if c["model"] != model:
                continue
            ax.plot(c["phi_o"], c["value"], "-" if c["pair"] == "torquato" else "--", label=f"a_t={c['a_t']:g}, {c['pair']}")
        ax.set(xlabel="phi_o", ylabel="phi^(2) (1 - y*)^2", ylim=(-3, 3), title=f"Fig. {number}: {model}, e_n = {NEARLY_ELASTIC}")
        ax.axhline(0, color="k", lw=0.5)
        ax.legend(fontsize=6)
        paths += save_figure(fig, f"{outdir}/fig{number}_bulk_correction")
    fig = new_figure(6.0, 4.0)
    ax = fig.add_subplot()
    for key, c in figs["fig4"].items():
        if "phi" in c:
            ax.plot(c["y"], c["phi"], "-" if c["model"] == "rough" else "--", label=f"{c['model']}, e_n={c['e_n']:g}")
    ax.set(xlabel="y/d", ylabel="phi", title="Fig. 4: (3.17) at h = 40 d, phi_o = 0.6, a_t = 1")
    ax.legend(fontsize=6)
    paths += save_figure(fig, f"{outdir}/fig4_density_profiles")
    for number, model in ((5, "rough"), (6, "partially-rough")):
        fig = new_figure(6.0, 4.0)
        ax = fig.add_subplot()
        for key, c in figs["fig5_6"].items():
            if c["model"] == model:
                ax.plot(c["e_n"], c["H"], "-" if c["pair"] == "carnahan-starling" else "--",
                        label=f"a_t={c['a_t']:g}, phi_o={c['phi_o']:g}, {c['pair']}")
        ax.axhline(0, color="k", lw=0.5)
        ax.set(xlabel="e_n", ylabel="H(phi_o)", title=f"Fig. {number}: {model}")
        ax.legend(fontsize=6)
        paths += save_figure(fig, f"{outdir}/fig{number}_H")
    for number, model in ((7, "rough"), (8, "partially-rough")):
        fig = new_figure(6.0, 4.0)
        ax = fig.add_subplot()
        for key, c in figs["fig7_8"].items():
            if c["model"] == model:
                ax.plot(c["phi_o"], c["critical_e_n"], "o-" if c["pair"] == "torquato" else "s--",
                        label=f"a_t={c['a_t']:g}, {c['pair']}")
        ax.set(xlabel="phi_o", ylabel="e_n at H = 0", title=f"Fig. {number}: {model} (layer exists below)")
        ax.legend(fontsize=6)
        paths += save_figure(fig, f"{outdir}/fig{number}_existence")
    exps = figs["exponents"]
    fig = new_figure(6.0, 4.0)
    ax = fig.add_subplot()
    h = np.array([r["h"] for r in exps["rows"]])
    for key, label in (("difference", "phi - phi_o"), ("remainder", "phi - phi_o - (3.17), y* = 1 - m/M"),
                       ("remainder_in_y", "remainder with y* = y/h"), ("boundary_layer_tail", "boundary-layer tails")):
        ax.loglog(h, np.abs([r[key] for r in exps["rows"]]), "o-", label=label)
    ax.loglog(h, abs(exps["rows"][0]["predicted"]) * (h / h[0]) ** -2, "k:", lw=0.8, label="slope -2")
    ax.loglog(h, abs(exps["rows"][1]["remainder"]) * (h / h[1]) ** -4, "k--", lw=0.8, label="slope -4")
    ax.set(xlabel="h/d", ylabel="|.| at mid-layer", title="bulk correction (3.17) vs the complete model")
    ax.legend(fontsize=6)
    paths += save_figure(fig, f"{outdir}/bulk_correction_exponents")
    return paths


if __name__ == "__main__":
    main(compute, make_figures, "bulk")
