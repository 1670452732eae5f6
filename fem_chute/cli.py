"""The ``fem-chute`` command line.

Subcommands: ``solve`` (one layer), ``hstop`` (minimum flowing height),
``bulk`` (bulk state), ``stability`` (eigenvalues of the steady layer), ``evolve``
(time integration), ``sweep`` (a parameter grid), ``validate`` (the repository's
validation suite, run as a module by ``fem_chute.suite``), ``export`` (VTU, XDMF, CSV,
JSON of a profile), ``fit`` (calibration against measurements).
Each takes ``--json`` (one JSON object on stdout) and prints a human summary
otherwise; diagnostics and progress bars go to stderr.

Exit codes: 0 success; 2 invalid input (bad flag, value or file); 3 no steady
flow (a result: the JSON is still printed); 4 non-convergence; 5 validation
checks failed; 1 anything unexpected.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tqdm import tqdm

from .arguments import Parser
from .errors import ConvergenceError, InvalidInputError, NoSteadyFlow
from .io.export import FORMATS, ProfileData, export, read_profile_json, write_vtu
from .io.jsonio import dumps, write_json
from .io.scenefile import read_scene_file, write_scene_file
from .physics.base import BASE_CONDITIONS
from .physics.models import PARTICLE_MODELS
from .physics.pair import PAIR_FUNCTIONS, pair_label
from .physics.validity import bulk_warnings
from .results import warnings_summary
from .scene import TOPS, Scene, bulk_for
from .suite import NO_RUN_ALL
from .sweep import (HSTOP_METHODS, KINDS, grid, hstop_curve, hstop_record, outcome_of, parse_axis, points_from_table,
                    simplified_hstop_record, sweep)

# Imported where a command uses them, so that `fem-chute bulk`, `hstop` and `--help` load neither:
# the solver (scikit-fem, numba: ``solve_scene``) and the figures (matplotlib: ``fem_chute.io.plots``).

EXIT_OK, EXIT_UNEXPECTED, EXIT_INVALID, EXIT_NO_FLOW, EXIT_NOT_CONVERGED, EXIT_VALIDATION_FAILED = 0, 1, 2, 3, 4, 5

DEFAULT = Scene()
# More profile curves than this in one figure cannot be told apart.
MAX_PROFILE_CURVES = 12
# Scene entries that can be given as flags; a flag that is given overrides the scene file.
SCENE_FLAGS = ("model", "e_n", "e_t", "pair", "phi_o", "theta_deg", "h", "beta", "base", "specularity", "e_w", "rtol",
               "order", "mesh", "top")


# --- arguments ---------------------------------------------------------------------------------------------

def add_material_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("material")
    group.add_argument("--model", choices=sorted(PARTICLE_MODELS),
                       help=f"particle model of Table 1 (default: {DEFAULT.model})")
    group.add_argument("--e-n", type=float, help=f"normal restitution e_n in (0, 1) (default {DEFAULT.e_n:g})")
    group.add_argument("--e-t", type=float, help=f"tangential restitution e_t in [-1, 1] (default {DEFAULT.e_t:g})")
    group.add_argument("--pair", choices=sorted(PAIR_FUNCTIONS),
                       help=f"pair distribution function (default: {DEFAULT.pair}, eq. 2.7)")
    state = group.add_mutually_exclusive_group()
    state.add_argument("--phi-o", type=float, help=f"bulk volume fraction phi_o (default {DEFAULT.phi_o:g})")
    state.add_argument("--theta-deg", type=float, help="inclination theta in degrees (instead of --phi-o)")


def add_beta_argument(parser) -> None:
    """The base condition and its parameters."""
    parser.add_argument("--base", choices=sorted(BASE_CONDITIONS),
                        help=f"base condition: robin (dT/dy = beta T, no slip) or johnson-jackson (a slipping wall "
                             f"of specularity phi' and restitution e_w) (default {DEFAULT.base})")
    parser.add_argument("--beta", type=float,
                        help=f"beta d of the Robin base condition dT/dy = beta T: > 0 dissipative, < 0 energising "
                             f"(default {DEFAULT.beta:g})")
    parser.add_argument("--specularity", type=float,
                        help=f"specularity phi' in (0, 1] of the johnson-jackson wall "
                             f"(default {DEFAULT.specularity:g})")
    parser.add_argument("--e-w", type=float,
                        help=f"particle-wall restitution e_w in (0, 1] of the johnson-jackson wall "
                             f"(default {DEFAULT.e_w:g})")


def add_layer_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("layer and numerics")
    group.add_argument("--h", type=float, help=f"layer height h = M/phi_o in d (default {DEFAULT.h:g})")
    add_beta_argument(group)
    group.add_argument("--rtol", type=float,
                       help=f"relative tolerance on the reported quantities (default {DEFAULT.rtol:g})")
    group.add_argument("--order", type=int, help=f"finite element degree, 1 to 10 (default {DEFAULT.order})")
    group.add_argument("--mesh", help="initial mesh file (any meshio format, e.g. meshes/uniform_32.vtu)")
    group.add_argument("--top", choices=TOPS,
                       help="the top of the layer: a free surface (default) or the paper's fixed top at y = h with "
                            "T = 0 or zero heat flux (no mesh-independent solution: solved on the paper's "
                            "resolution, with its mesh dependence; docs/derivations.md)")
    group.add_argument("--max-seconds", type=float, help="wall-time bound of one solve, in s")


def add_scene_arguments(parser, what: str = "a scene file (TOML); flags override its entries", *,
                        layer: bool = True) -> None:
    """The scene file argument, the material flags and, with ``layer``, the layer and numerics flags."""
    parser.add_argument("scene", nargs="?", metavar="SCENE", help=what)
    add_material_arguments(parser)
    if layer:
        add_layer_arguments(parser)


def add_output_arguments(parser, output_help: str, progress: bool = True) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    if output_help:
        parser.add_argument("--output", "-o", metavar="DIR", help=output_help)
    if progress:
        parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def scene_from_args(args, base: Scene | None = None) -> Scene:
    """The scene file's scene (or ``base``, or the default), with the flags that were given applied.
    A scene file's [sweep] table is run by ``sweep`` only: other commands say so on stderr."""
    if base is None:
        file = read_scene_file(args.scene) if getattr(args, "scene", None) else None
        if file is not None and file.sweep is not None:
            print(f"fem-chute: note: {args.scene} has a [sweep] table, which `fem-chute {args.command}` does not run: "
                  f"this is its base scene (`fem-chute sweep {args.scene}` runs the sweep)", file=sys.stderr)
        base = file.scene if file is not None else DEFAULT
    changes = {name: getattr(args, name) for name in SCENE_FLAGS if getattr(args, name, None) is not None}
    return base.with_changes(**changes)


def show_progress(args) -> bool:
    return not getattr(args, "no_progress", True) and sys.stderr.isatty()


@contextlib.contextmanager
def refinement_progress(enabled: bool, rtol: float):
    """A tqdm bar advanced once per adaptive cycle, showing elements and the worst relative estimate."""
    with tqdm(desc=f"adaptive refinement to rtol {rtol:g}", unit="cycle", disable=not enabled, file=sys.stderr) as bar:
        def report(cycle: int, n_elements: int, worst: float) -> None:
            bar.set_postfix(elements=n_elements, estimate=f"{worst:.2e}", refresh=False)
            bar.update(1)

        yield report


def emit(args, report: dict, lines: list[str]) -> None:
    """``report`` as JSON with --json, else the human lines."""
    print(dumps(report) if args.json else "\n".join(lines))


def no_flow_report(exc: NoSteadyFlow, **context) -> dict:
    return {"status": "no_steady_flow", "reason": exc.reason, "message": str(exc), "details": exc.details,
            **context}


def scene_context(scene: Scene) -> dict:
    """What a no-flow report says about the scene it was asked for."""
    return {"h": scene.h, "beta": scene.beta, "scene": scene.to_dict()}


def report_no_flow(args, exc: NoSteadyFlow, **context) -> int:
    if getattr(args, "json", False):
        print(dumps(no_flow_report(exc, **context)))
    print(f"fem-chute: no steady flow ({exc.reason}): {exc}", file=sys.stderr)
    return EXIT_NO_FLOW


def files_line(paths) -> str:
    return "wrote: " + ", ".join(str(p) for p in paths)


# --- solve and export --------------------------------------------------------------------------------------

def solve_scene(args, scene: Scene):
    """One scene, on ``fem.backend.one_shot_backend`` (the reference path unless $FEM_CHUTE_BACKEND says
    otherwise: numba's start-up costs more than a single solve)."""
    from .fem.backend import one_shot_backend, use_backend
    from .solvers.layer import solve

    with refinement_progress(show_progress(args), scene.rtol) as progress, use_backend(one_shot_backend()):
        return solve(scene, max_seconds=args.max_seconds, progress=progress,
                     sensitivities=getattr(args, "sensitivities", False) or bool(getattr(args, "sd", None)))


def standard_deviation(text: str) -> tuple[str, float]:
    """NAME=SD of ``--sd`` (argparse reports a ValueError as invalid input)."""
    name, _, number = text.partition("=")
    return name.strip(), float(number)


def sensitivity_lines(derivatives: dict, estimates: dict) -> list[str]:
    """One line per quantity: d quantity/d parameter (error estimate) for each parameter."""
    return ["  d/d(" + ", ".join(next(iter(derivatives.values()))) + "):"] + [
        f"    {q}: " + ", ".join(f"{v:.6g} (+-{estimates[q][k]:.1g})" for k, v in row.items())
        for q, row in derivatives.items()]


def solution_lines(s: dict) -> list[str]:
    if s.get("top", "free") != "free":
        return fixed_top_lines(s)
    worst = max((v / abs(s[k]) for k, v in s["error_estimate"].items() if s.get(k)), default=0.0)
    slip = f", slip velocity {s['slip_velocity']:.6g} (g d)^(1/2)" if s["slip_velocity"] else ""
    return [
        f"flowing state: theta = {s['theta_deg']:.4f} deg, phi_o = {s['phi_o']:.6g}, chi_o = {s['chi_o']:.6g}",
        f"  layer: h = M/phi_o = {s['h']:.6g} d (hold-up M = {s['M']:.6g}), "
        f"{Scene.from_dict(s['scene']).base_condition.describe()}",
        f"  base: T = {s['T_base']:.6g} g d, phi = {s['phi_base']:.6g}, chi = {s['chi_base']:.6g}{slip}",
        f"  T_max = {s['T_max']:.6g} g d at y = {s['y_T_max']:.4g} d; surface T = {s['T_top']:.6g} g d",
        f"  flow rate Q = {s['flow_rate']:.6g} d^2 (g d)^(1/2), mean velocity {s['mean_velocity']:.6g} (g d)^(1/2), "
        f"Froude {s['froude']:.4g}",
        f"  {s['n_elements']} elements of degree {s['order']}, {s['newton_iterations']} Newton iterations, "
        f"largest relative error estimate {worst:.2g} ({s['error_estimate_method']})",
        *warning_lines(s.get("warnings", ())),
    ]


def warning_lines(warnings) -> list[str]:
    """One line per validity warning of a result ({code, message} each)."""
    return [f"  warning ({w['code']}): {w['message']}" for w in warnings]


def fixed_top_lines(s: dict) -> list[str]:
    """The human summary of a fixed-top solution: its scalars and how they move on a finer top."""
    change = s["mesh_dependence"].get("relative_change") or {}
    moved = ", ".join(f"{k} {100 * v:+.2g} %" for k, v in change.items() if v is not None and k in ("T_max", "flow_rate"))
    refined = s["mesh_dependence"]["top_sizes"][1]
    stop = "" if s["h_stop_of_mesh"] is None else f" (this mesh's h_stop {s['h_stop_of_mesh']:.6g} d)"
    return [
        f"flowing state: theta = {s['theta_deg']:.4f} deg, phi_o = {s['phi_o']:.6g}, chi_o = {s['chi_o']:.6g}",
        f"  layer: fixed top ({s['top']}) at h = {s['h']:.6g} d holding M = {s['M']:.6g} (M/phi_o = "
        f"{s['M'] / s['phi_o']:.6g} d), beta d = {s['beta']:g}",
        f"  base: T = {s['T_base']:.6g} g d, phi = {s['phi_base']:.6g}, chi = {s['chi_base']:.6g}",
        f"  T_max = {s['T_max']:.6g} g d at y = {s['y_T_max']:.4g} d; T at the top {s['T_top']:.6g} g d, heat "
        f"through the top {s['top_heat_flux']:.3g}",
        f"  flow rate Q = {s['flow_rate']:.6g} d^2 (g d)^(1/2), mean velocity {s['mean_velocity']:.6g} (g d)^(1/2), "
        f"Froude {s['froude']:.4g}",
        f"  {s['n_elements']} elements of degree {s['order']}, top element {s['mesh']['top_size']:g} d{stop}; on a "
        f"top element of {refined:g} d: "
        + (moved or str(s["mesh_dependence"].get("refined"))),
        "  (the fixed top has no mesh-independent solution: docs/derivations.md, \"The paper's fixed top\")",
    ]


def command_solve(args) -> int:
    scene = scene_from_args(args)
    outdir = Path(args.output) if args.output else None
    if args.all_branches:
        return command_solve_all_branches(args, scene, outdir)
    try:
        solution = solve_scene(args, scene)
    except NoSteadyFlow as exc:
        context = scene_context(scene)
        if outdir is not None:
            path = write_json(no_flow_report(exc, **context), outdir / "summary.json")
            print(f"fem-chute: {files_line([path])}", file=sys.stderr)
        return report_no_flow(args, exc, **context)
    report = {"top": scene.top, **solution.summary(), "scene": scene.to_dict()}
    lines = solution_lines(report)
    if solution.sensitivities is not None:
        lines += sensitivity_lines(report["sensitivities"], report["sensitivity_error_estimate"])
    if args.sd:
        inputs = dict(args.sd)
        report["standard_deviation_inputs"] = inputs
        report["standard_deviation"] = solution.sensitivities.propagate(inputs)
        lines.append("  first-order standard deviations from " + ", ".join(f"{k} +- {v:g}" for k, v in inputs.items())
                     + ": " + ", ".join(f"{q} {v:.3g}" for q, v in report["standard_deviation"].items()))
    if outdir is not None:
        from .io.plots import plot_profiles, save_figure

        data = ProfileData.from_solution(solution)
        files = {"summary": outdir / "summary.json", "scene": outdir / "scene.toml"}
        figures = save_figure(plot_profiles([data], title=scene_title(report)), outdir / "profiles")
        files.update(png=figures[0], pdf=figures[1], vtu=write_vtu(data, outdir / "profile.vtu"))
        write_scene_file(files["scene"], scene, header="the scene solved by fem-chute solve")
        report["output_files"] = {k: str(v) for k, v in files.items()}
        write_json(report, files["summary"])
        lines.append(f"outputs in {outdir.resolve()}/: " + ", ".join(Path(p).name for p in files.values()))
    emit(args, report, lines)
    return EXIT_OK


def command_solve_all_branches(args, scene: Scene, outdir: Path | None) -> int:
    """``solve --all-branches``: every steady state found through the folds, each with its summary
    (and stability where available); -o writes summary.json, profile_<k>.vtu and the profiles of all."""
    from .solvers.layer import solve_all_branches

    try:
        with refinement_progress(show_progress(args), scene.rtol) as progress:
            result = solve_all_branches(scene, max_seconds=args.max_seconds, progress=progress)
    except NoSteadyFlow as exc:
        return report_no_flow(args, exc, **scene_context(scene))
    report = {"status": "flowing", **result.summary(), "scene": scene.to_dict()}
    lines = [f"{len(result.states)} steady state{'s' * (len(result.states) > 1)} found"
             + "".join(f"; fold at beta d = {beta:.8g} (T_base {T_b:.6g})" for beta, T_b in result.folds)]
    for k, state in enumerate(report["states"], 1):
        stability = state["stability"]
        lines += [f"state {k} (branch {state['branch']}):", *solution_lines({**state, "scene": report["scene"]})]
        if stability is not None:
            lines.append(f"  linearly {'stable' if stability['stable'] else 'unstable'}: leading eigenvalue "
                         f"{stability['leading']['re']:.6g} + {stability['leading']['im']:.6g} i (g/d)^(1/2)")
    if outdir is not None:
        from .io.plots import plot_profiles, save_figure

        data = [ProfileData.from_solution(state) for state in result.states]
        files = {"summary": outdir / "summary.json"}
        figures = save_figure(plot_profiles(data, labels=[f"{st.branch}: T_base = {st.T_base:.4g}"
                                                          for st in result.states],
                                            title=scene_title({**report["states"][0], "scene": report["scene"]})),
                              outdir / "profiles")
        files.update(png=figures[0], pdf=figures[1])
        for k, d in enumerate(data, 1):
            files[f"vtu_{k}"] = write_vtu(d, outdir / f"profile_{k}.vtu")
        report["output_files"] = {k: str(v) for k, v in files.items()}
        write_json(report, files["summary"])
        lines.append(f"outputs in {outdir.resolve()}/: " + ", ".join(Path(p).name for p in files.values()))
    emit(args, report, lines)
    return EXIT_OK


def scene_title(summary: dict) -> str:
    scene = summary["scene"]
    top = "" if scene.get("top", "free") == "free" else f", fixed top: {scene['top']}"
    return (f"{scene['model']}, e_n = {scene['e_n']:g}, e_t = {scene['e_t']:g}, {pair_label(scene['pair'])}: "
            f"phi_o = {summary['phi_o']:.4g}, theta = {summary['theta_deg']:.3f} deg, h = {summary['h']:.4g} d, "
            f"{Scene.from_dict(scene).base_condition.describe()}{top}")


def command_export(args) -> int:
    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    given = [name for name in SCENE_FLAGS if getattr(args, name, None) is not None]
    if args.scene and args.scene.endswith(".json"):
        if given:
            raise InvalidInputError(f"scene flags {given} apply only when solving, not to a loaded profile")
        data = read_profile_json(args.scene)
    else:
        scene = scene_from_args(args)
        try:
            data = ProfileData.from_solution(solve_scene(args, scene))
        except NoSteadyFlow as exc:
            return report_no_flow(args, exc, **scene_context(scene))
    files = export(data, args.output, formats)
    report = {"status": "flowing", "output_files": {k: str(v) for k, v in files.items()},
              "n_points": int(data.profiles.y.size), "summary": data.summary}
    emit(args, report, [f"exported the profile ({data.profiles.y.size} points, h = {data.summary['h']:.6g} d)",
                        files_line(files.values()), *warning_lines(data.summary.get("warnings", ()))])
    return EXIT_OK


# --- calibration -----------------------------------------------------------------------------------------

def command_fit(args) -> int:
    from .io.fit_plots import plot_fit
    from .io.plots import save_figure
    from .io.fitdata import read_data
    from .solvers.fit import fit

    data = read_data(args.data)
    scene = scene_from_args(args)
    free = [name.strip() for name in args.free.split(",") if name.strip()]
    result = fit(scene, data, free, max_evaluations=args.max_evaluations)
    report = {"status": "fitted", **result.summary(), "data": str(args.data)}
    pairs = [(i, j) for i in range(len(free)) for j in range(i + 1, len(free))]
    lines = [f"fit of {', '.join(free)} to {args.data} ({data.size} values, {result.evaluations} evaluations; "
             f"{result.message})", *(f"  {n} = {v:.8g} +- {result.standard_deviations[n]:.3g}"
                                     for n, v in result.estimates.items()),
             f"  chi^2 = {result.chi2:.4g}, reduced chi^2 = {result.reduced_chi2:.4g}; {result.statement}",
             *(["  correlations: " + "; ".join(f"{free[i]}-{free[j]} {result.correlations[i, j]:.3f}" for i, j in pairs)]
               if pairs else [])]
    if args.output:
        outdir = Path(args.output)
        figures = save_figure(plot_fit(result), outdir / "fit")
        path = write_json(report, outdir / "fit.json")
        report["output_files"] = {"json": str(path), "png": str(figures[0]), "pdf": str(figures[1])}
        lines.append(files_line([path, *figures]))
    emit(args, report, lines)
    return EXIT_OK


# --- h_stop and bulk ---------------------------------------------------------------------------------------

def command_hstop(args) -> int:
    if args.simplified and args.sensitivities:
        raise InvalidInputError("--sensitivities applies to the complete model's h_stop, not to --simplified")
    if args.simplified:
        if args.A_d2 is None or args.beta is None:
            raise InvalidInputError("--simplified needs --A-d2 X and --beta B")
        given = [name for name in SCENE_FLAGS if getattr(args, name, None) is not None and name != "beta"]
        if args.scene or given:
            raise InvalidInputError(f"the simplified model (6.4) takes only --A-d2 and --beta, not a scene {given}")
        record = simplified_hstop_record(args.A_d2, args.beta, args.method)
        what = f"simplified equation (6.4), A d^2 = {args.A_d2:g}, beta d = {args.beta:g}"
    else:
        if args.A_d2 is not None:
            raise InvalidInputError("--A-d2 belongs to the simplified model: add --simplified")
        scene = scene_from_args(args)
        record = hstop_record(scene, args.method)
        what = (f"complete model, {scene.model}, e_n = {scene.e_n:g}, e_t = {scene.e_t:g}, {pair_label(scene.pair)}, "
                f"theta = {record['theta_deg']:.4f} deg (phi_o = {record['phi_o']:.6g}), "
                f"{scene.base_condition.describe()}")
    lines = [f"h_stop = {record['h_stop']:.10g} d  ({what})",
             f"  method: {record['method']}: {record['description']}",
             f"  error estimate {record['error_estimate']:.2g} d (relative {record['relative_error_estimate']:.2g})"]
    if record["closed_form"] == record["closed_form"] and record["closed_form"] != record["h_stop"]:   # not nan
        lines.append(f"  closed form of the linear limit (where the branch bifurcates from the static state): "
                     f"{record['closed_form']:.10g} d")
    if record["continuation"] == record["continuation"]:
        lines.append(f"  continuation to the bifurcation {record['continuation']:.10g} d (estimate "
                     f"{record['continuation_estimate']:.2g} d); closed form {record['closed_form']:.10g} d "
                     f"(estimate {record['closed_form_estimate']:.2g} d)")
    if record.get("criticality") == "subcritical":
        lines.append("  the branch leaves the bifurcation towards thinner layers (subcritical): layers between h_stop "
                     "and the closed form have a steady flowing state as well as the static one")
    if record["model"] == "complete":
        lines.append(f"  h_stop = M_stop/phi_o; hold-up M_stop = {record['M_stop']:.6g}, compacted thickness "
                     f"M_stop/phi_c = {record['compacted_thickness']:.6g} d")
    if args.sensitivities:
        from .solvers.hstop_sensitivity import hstop_sensitivities

        S = hstop_sensitivities(scene)
        record.update(sensitivities=dict(S.derivatives), sensitivity_error_estimate=dict(S.error_estimate),
                      sensitivity_method=S.method)
        lines += sensitivity_lines(S.derivatives, S.error_estimate)
    emit(args, record, lines + warning_lines(record.get("warnings", ())))
    return EXIT_OK


def command_bulk(args) -> int:
    scene = scene_from_args(args)
    state = bulk_for(scene)
    warnings = warnings_summary(bulk_warnings(scene.material, state))
    lines = [f"material: {scene.model}, e_n = {scene.e_n:g}, e_t = {scene.e_t:g}, pair function "
             f"{pair_label(scene.pair)}",
             f"bulk state: theta = {state.theta_deg:.4f} deg, phi_o = {state.phi_o:.6g}, "
             f"chi_o = {state.chi_o:.6g}, G = {state.G:.6g}",
             f"series (7.5): tan(theta_c) = {state.series.tan_theta_c:.6g}, "
             f"C1 = {state.series.C1:.6g}, C2 = {state.series.C2:.6g}"]
    if state.boundary_layer_exists:
        lines.append(f"bottom boundary layer: R_c = {state.R_c:.6g}, H = {state.H:.6g}, alpha = {state.alpha:.6g}, "
                     f"thickness delta/(sqrt2 alpha) = {state.bottom_layer_thickness:.4g} d "
                     f"(delta = {state.delta:.4g} d)")
    else:
        lines.append(f"no bottom boundary layer: R_c = {state.R_c:.6g} <= 0 (no steady flow of a thick layer)")
    emit(args, {"material": scene.material.describe(), **state.summary(), "warnings": warnings},
         lines + warning_lines(warnings))
    return EXIT_OK


# --- stability and evolve ----------------------------------------------------------------------------------

def command_stability(args) -> int:
    from .solvers.stability import linear_stability

    scene = scene_from_args(args)
    try:
        result = linear_stability(solve_scene(args, scene), n=args.n)
    except NoSteadyFlow as exc:
        return report_no_flow(args, exc, **scene_context(scene))
    report = {**result.summary(), "units": "(g/d)^(1/2)", "scene": scene.to_dict()}
    lines = [f"{'stable' if result.stable else 'UNSTABLE'}: leading eigenvalue s = {result.leading.real:.6g}"
             f"{result.leading.imag:+.3g}i (g/d)^(1/2) (x-independent perturbations ~ e^(s t))"]
    lines += [f"  s_{k} = {s.real:.6g}{s.imag:+.3g}i  (error estimate {e:.2g})"
              for k, (s, e) in enumerate(zip(result.eigenvalues, result.error_estimate))]
    emit(args, report, lines)
    return EXIT_OK


def command_evolve(args) -> int:
    from .io.timeseries import write_evolution
    from .solvers.evolve import evolve

    scene = scene_from_args(args)
    if args.t_end is None and not args.until_steady:
        raise InvalidInputError("give --t-end T (in (d/g)^(1/2)) or --until-steady (or both: then T bounds the run)")
    try:
        result = evolve(scene, args.initial, perturb=args.perturb, t_end=args.t_end, until_steady=args.until_steady,
                        max_seconds=args.max_seconds, progress=show_progress(args))
    except NoSteadyFlow as exc:                # --initial steady where the scene has no steady flow
        return report_no_flow(args, exc, **scene_context(scene))
    report = {**result.summary(), "scene": scene.to_dict()}
    lines = [f"{result.status} at t = {result.t_end:.6g} (d/g)^(1/2) from {args.initial}"
             + (f": {result.reason}" if result.reason else ""),
             f"  T_base = {result.T_base:.6g} g d, T_max = {result.T_max:.6g} g d, flow rate Q = "
             f"{result.flow_rate:.6g} d^2 (g d)^(1/2)",
             f"  {result.statistics['accepted_steps']} steps ({result.statistics['rejected_steps']} rejected), "
             f"energy budget closed to {result.energy_budget['relative_to_energy']:.2g} of E_kin + E_th"]
    if args.output:
        files = write_evolution(result, args.output, scene, bulk_for(scene).phi_o)
        report["output_files"] = {k: str(v) for k, v in files.items()}
        lines.append(files_line(files.values()))
    emit(args, report, lines)
    return EXIT_NOT_CONVERGED if result.status == "failed" else EXIT_OK


# --- sweep -------------------------------------------------------------------------------------------------

def sweep_points(args, table: dict | None) -> tuple[str, list[dict]]:
    """(kind, points) from --grid axes if given, else from the scene file's [sweep] table."""
    if args.grid:
        axes = dict(parse_axis(text) for text in args.grid)
        kind = args.kind or "solve"
        return kind, grid(**axes)
    if table is None:
        raise InvalidInputError("nothing to sweep: give --grid NAME=VALUES (repeatable) or a scene file with a "
                                "[sweep] table")
    kind, points = points_from_table(table)
    return (args.kind or kind), points


@contextlib.contextmanager
def sweep_executor(args):
    """None (the sweep's own process pool) or a dask.distributed executor for --scheduler."""
    if not args.scheduler:
        yield None
        return
    try:
        from distributed import Client
    except ImportError:
        raise InvalidInputError("--scheduler needs dask.distributed: pip install 'dask[distributed]'") from None
    with Client(args.scheduler) as client:
        yield client.get_executor()


def sweep_figures(result, kind: str, outdir: Path, base: Scene) -> list[Path]:
    """h_stop curves (h_stop kinds); for solve, an existence map (2 or more parameters, with the
    h_stop boundary when one of them is h) and the profiles of the flowing points (when there are
    at most MAX_PROFILE_CURVES). Titles name the material and the scene."""
    from .io.plots import describe_scene, plot_existence_map, plot_hstop_curves, plot_profiles, point_label, save_figure

    names = result.parameters
    scene = base.to_dict()
    if kind != "solve":
        title = ("$h_\\mathrm{stop}$ of the simplified equation (6.4)" if kind == "hstop-simplified" else
                 "$h_\\mathrm{stop}$ of the complete model: " + describe_scene(scene, names, leave_out=("h",)))
        return save_figure(plot_hstop_curves(result.records, names[0], names[1:], title=title), outdir / "hstop")
    paths = []
    title = describe_scene(scene, names)
    if len(names) >= 2:
        x, y = names[0], names[1]
        other = x if y == "h" else y if x == "h" else None
        boundary = (hstop_curve(base, other, [r[other] for r in result.records if r.get(other) is not None])
                    if other in KINDS["hstop"] else None)
        paths += save_figure(plot_existence_map(result.records, x, y, title=title, hstop=boundary),
                             outdir / "existence")
    flowing = [(r, s) for r, s in zip(result.records, result.solutions) if s is not None]
    if 0 < len(flowing) <= MAX_PROFILE_CURVES:
        labels = [point_label(r, names) for r, _ in flowing]
        paths += save_figure(plot_profiles([ProfileData.from_solution(s) for _, s in flowing], labels, title=title),
                             outdir / "profiles")
    return paths


def command_sweep(args) -> int:
    file = read_scene_file(args.scene) if args.scene else None
    scene = scene_from_args(args, base=file.scene if file else DEFAULT)
    kind, points = sweep_points(args, file.sweep if file else None)
    outdir = Path(args.output) if args.output else None
    with sweep_executor(args) as executor:
        result = sweep(scene, points, kind=kind, executor=executor, max_workers=args.workers,
                       progress=show_progress(args), keep_solutions=outdir is not None and kind == "solve",
                       max_seconds=args.max_seconds)
    report = {"kind": kind, "n_points": len(result.records), "counts": result.counts(),
              "parameters": result.parameters, "scene": scene.to_dict(), "records": result.records}
    lines = [f"sweep ({kind}) of {len(points)} points over {', '.join(result.parameters)}: "
             + ", ".join(f"{n} {status}" for status, n in result.counts().items())]
    value = "T_max" if kind == "solve" else "h_stop"
    for r in result.records:
        where = ", ".join(f"{n} = {r[n]:g}" for n in result.parameters if r.get(n) is not None)
        shown = f"{value} = {r[value]:.6g}" if r.get(value) is not None else (r["reason"] or r["error_type"] or "")
        noted = "; ".join(w["code"] for w in r.get("warnings") or ())
        lines.append(f"  [{r['index']}] {where}: {r['status']} {shown}" + (f" (warnings: {noted})" if noted else ""))
    if outdir is not None:
        files = [result.write_csv(outdir / "sweep.csv"), write_json(report, outdir / "sweep.json")]
        files += sweep_figures(result, kind, outdir, scene)
        report["output_files"] = [str(p) for p in files]
        lines.append(files_line(files))
    emit(args, report, lines)
    return EXIT_OK


# --- validate ----------------------------------------------------------------------------------------------

def run_suite(directory: Path, quick: bool, outdir: Path, echo) -> dict:
    """The summary of ``<directory>/run.py``'s ``run_all(quick, outdir)``, run by ``python -m
    fem_chute.suite`` in a subprocess from the directory's parent (see ``fem_chute.suite``: no
    sys.path edits here); everything the suite prints goes to ``echo`` line by line."""
    with tempfile.TemporaryDirectory() as scratch:
        summary_file = Path(scratch) / "summary.json"
        command = [sys.executable, "-m", "fem_chute.suite", directory.name, str(outdir), str(summary_file)]
        with subprocess.Popen(command + (["--quick"] if quick else []), cwd=directory.parent, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              env={**os.environ, "PYTHONUNBUFFERED": "1"}) as child:
            lines = []
            for line in child.stdout:
                echo.write(line)
                echo.flush()
                lines.append(line)
        if child.returncode == NO_RUN_ALL:
            raise InvalidInputError(f"{directory / 'run.py'} has no function run_all(quick, outdir)")
        if child.returncode != 0:
            raise SuiteFailed(f"the validation suite {directory} stopped with exit code {child.returncode}: "
                              f"{lines[-1].strip() if lines else 'no output'}")
        return json.loads(summary_file.read_text(encoding="utf-8"))


class SuiteFailed(Exception):
    """The validation suite itself raised (not a failed check: those are in its summary)."""


def command_validate(args) -> int:
    directory = (Path(args.validation_dir) if args.validation_dir else Path.cwd() / "validation").resolve()
    if not (directory / "run.py").is_file():
        raise InvalidInputError(
            f"no validation suite: {directory / 'run.py'} does not exist (it provides run_all(quick, outdir)). "
            "Run from the repository root or pass --validation-dir DIR.")
    outdir = (Path(args.output) if args.output else directory / "output").resolve()
    outdir.mkdir(parents=True, exist_ok=True)
    start = time.time()
    try:
        # keep stdout for the one JSON object: whatever the suite prints goes to stderr
        summary = run_suite(directory, args.quick, outdir, sys.stderr if args.json else sys.stdout)
    except SuiteFailed as exc:
        if args.json:
            print(dumps({"status": "error", "message": str(exc)}))
        print(f"fem-chute: {exc}", file=sys.stderr)
        return EXIT_UNEXPECTED
    path = write_json(summary, outdir / "validation_summary.json")
    # the figures of this run, not older files left in the folder
    figures = sorted(str(p) for p in outdir.rglob("*")
                     if p.suffix in (".png", ".pdf") and p.stat().st_mtime >= start)
    report = {"summary": summary, "summary_file": str(path), "figures": figures, "quick": args.quick}
    passed = summary.get("passed") if isinstance(summary, dict) else None
    verdict = {True: "all checks passed", False: "SOME CHECKS FAILED"}.get(passed, "finished")
    emit(args, report, [f"validation ({'quick' if args.quick else 'full'}): {verdict}; summary in {path}",
                        f"  {len(figures)} figure files in {outdir}/"])
    return EXIT_VALIDATION_FAILED if passed is False else EXIT_OK


# --- parser ------------------------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="fem-chute",
                                     description="Steady dense granular flow down an incline from kinetic theory "
                                                 "(Kumaran, J. Fluid Mech. 2008), by finite elements. Units: "
                                                 "particle mass, diameter d and gravity g are 1.",
                                     epilog="exit codes: 0 ok, 2 invalid input, 3 no steady flow, "
                                            "4 not converged, 5 validation failed, 1 unexpected")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("solve", help="solve one layer of the complete model",
                       description="Solve the complete model for one scene (a TOML file and/or flags) to its "
                                   "tolerance. A state with no steady flow exits with code 3 and still prints "
                                   "its JSON (status, reason, details).")
    add_scene_arguments(p)
    add_output_arguments(p, "write profiles.png/.pdf, summary.json, profile.vtu and scene.toml to DIR")
    p.add_argument("--sensitivities", action="store_true",
                   help="add the derivatives of every scalar in every scene parameter, with error estimates")
    p.add_argument("--sd", action="append", metavar="NAME=SD", type=standard_deviation,
                   help="a scene parameter's standard deviation (repeatable, e.g. --sd e_n=0.02): adds the "
                        "first-order standard deviation of every scalar (implies --sensitivities)")
    p.add_argument("--all-branches", action="store_true",
                   help="every steady state found by continuation through the folds of the branch in beta d "
                        "(an energising base can have two), each with its linear stability where available")
    p.set_defaults(run=command_solve)

    p = sub.add_parser("hstop", help="minimum flowing height h_stop",
                       description="h_stop of the complete model (material flags or a scene file, and --beta) "
                                   "or, with --simplified, of the simplified equation (6.4) (--A-d2, --beta).")
    add_scene_arguments(p, layer=False)
    add_beta_argument(p)
    p.add_argument("--simplified", action="store_true", help="the simplified equation (6.4) instead")
    p.add_argument("--A-d2", dest="A_d2", type=float, help="A d^2 of (6.4) (with --simplified)")
    p.add_argument("--method", choices=HSTOP_METHODS, default="auto",
                   help="auto (default): the closed form of the linear limit where it is the minimum flowing "
                        "thickness, else the fold of the flowing branch by continuation; continuation: the branch "
                        "followed to its bifurcation and folds, checked against the closed form; closed-form: "
                        "the closed form only, where it is h_stop")
    p.add_argument("--sensitivities", action="store_true",
                   help="add dh_stop/d(e_n, e_t, phi_o or theta, base parameters) from the closed form")
    add_output_arguments(p, "", progress=False)
    p.set_defaults(run=command_hstop)

    p = sub.add_parser("fit", help="calibrate scene parameters against a measured profile or h_stop table",
                       description="Weighted least squares of the complete model against DATA.csv: a profile (y and "
                                   "any of T, phi, u with T_sd, phi_sd, u_sd) or an h_stop table (theta_deg, h_stop, "
                                   "h_stop_sd); the scene is the first guess and fixes the parameters not free.")
    p.add_argument("data", metavar="DATA.csv", help="the measurements")
    add_scene_arguments(p)
    p.add_argument("--free", required=True, help="comma-separated parameters to fit, e.g. e_n,beta")
    p.add_argument("--max-evaluations", type=int, default=60, help="model evaluations at most (default 60)")
    add_output_arguments(p, "write fit.json and fit.png/.pdf (data against the fitted model) to DIR", progress=False)
    p.set_defaults(run=command_fit)

    p = sub.add_parser("bulk", help="bulk state and boundary-layer parameters (sections 3-4)")
    add_scene_arguments(p, layer=False)
    add_output_arguments(p, "", progress=False)
    p.set_defaults(run=command_bulk)

    p = sub.add_parser("stability", help="linear stability of the steady layer",
                       description="Eigenvalues s of x-independent perturbations ~ e^(s t) of the steady state "
                                   "(generalised eigenproblem of the time-dependent discretisation), largest real "
                                   "part first, in (g/d)^(1/2), with error estimates from degree p + 1.")
    add_scene_arguments(p)
    p.add_argument("--n", type=int, default=10, help="how many leading eigenvalues (default 10)")
    add_output_arguments(p, "")
    p.set_defaults(run=command_stability)

    p = sub.add_parser("evolve", help="time integration of the layer",
                       description="Integrate the time-dependent layer (adaptive L-stable ESDIRK3(2)) from the steady "
                                   "state (--perturb: relative change of T), the Bagnold profile or a static layer "
                                   "(--perturb: its largest T, default 1e-4 g d). Ends steady, arrested, running at "
                                   "--t-end, or failed (exit 4) with the reason.")
    add_scene_arguments(p)
    p.add_argument("--initial", choices=("steady", "bagnold", "rest"), default="steady", help="start (default steady)")
    p.add_argument("--perturb", type=float, metavar="EPS", help="perturbation of the start (see above)")
    p.add_argument("--t-end", type=float, metavar="T", help="end time in (d/g)^(1/2)")
    p.add_argument("--until-steady", action="store_true", help="stop at a (stable) steady state")
    add_output_arguments(p, "write evolution.xdmf/.h5 (ParaView), scalars.csv, evolution.png/.pdf, summary.json")
    p.set_defaults(run=command_evolve)

    p = sub.add_parser("sweep", help="a parameter grid, locally or on a dask cluster",
                       description="Evaluate a kind of computation over a grid around a scene. Failed points are "
                                   "kept in the table with their exception type and message.")
    add_scene_arguments(p, "a scene file (TOML), optionally with a [sweep] table; flags override its scene")
    p.add_argument("--kind", choices=sorted(KINDS), help="what to compute at each point (default: solve)")
    p.add_argument("--grid", action="append", metavar="NAME=VALUES",
                   help="an axis: NAME=V1,V2,... or NAME=START:STOP:N or NAME=START:STOP:N:log (repeatable; "
                        "names: phi_o, theta_deg, e_n, e_t, h, beta; A_d2 and beta for hstop-simplified)")
    p.add_argument("--workers", type=int, help="processes of the local pool (default: the CPU count)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on this dask.distributed scheduler instead")
    add_output_arguments(p, "write sweep.csv, sweep.json and figures (profiles, existence map or h_stop curves)")
    p.set_defaults(run=command_sweep)

    p = sub.add_parser("validate", help="run the repository's validation suite",
                       description="Run run_all(quick, outdir) of validation/run.py (in the current directory, or "
                                   "--validation-dir) as a module from the checkout's root, in a subprocess: "
                                   "figures and a JSON summary in DIR.")
    p.add_argument("--quick", action="store_true", help="the quick subset")
    p.add_argument("--validation-dir", metavar="DIR", help="the folder holding run.py (default: ./validation)")
    add_output_arguments(p, "where figures and validation_summary.json go (default: <validation dir>/output)",
                         progress=False)
    p.set_defaults(run=command_validate)

    p = sub.add_parser("export", help="write a profile as VTU, XDMF, CSV and JSON",
                       description="Solve a scene (TOML file and/or flags) or load a profile JSON written by "
                                   "fem-chute, and write it to DIR/profile.<format>.")
    add_scene_arguments(p, "a scene file (TOML) to solve, or a profile JSON (profile.json) to convert")
    p.add_argument("--formats", default=",".join(FORMATS), help=f"comma-separated (default {','.join(FORMATS)})")
    add_output_arguments(p, "output folder (required)")
    p.set_defaults(run=command_export)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = argparse.Namespace(json="--json" in argv)         # until the arguments are parsed
    try:
        args = build_parser().parse_args(argv)
        if args.command == "export" and not args.output:
            raise InvalidInputError("export needs --output DIR")
        return args.run(args)
    except InvalidInputError as exc:
        if args.json:
            print(dumps({"status": "invalid_input", "message": str(exc)}))
        print(f"fem-chute: invalid input: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except NoSteadyFlow as exc:
        return report_no_flow(args, exc)
    except BrokenPipeError:
        # the reader closed stdout early (`fem-chute ... | head`): silence the interpreter's
        # flush of the dead pipe at exit, as the Python docs recommend
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_UNEXPECTED
    except ConvergenceError as exc:
        if getattr(args, "json", False):
            print(dumps({**outcome_of(exc), "message": str(exc),
                         "residual_history": exc.residual_history, "parameters": exc.parameters}))
        print(f"fem-chute: not converged: {exc}", file=sys.stderr)
        return EXIT_NOT_CONVERGED


if __name__ == "__main__":
    sys.exit(main())
