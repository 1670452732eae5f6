"""What every ``fem-chute`` command shares: exit codes, the scene flags and the scene they make,
output and progress, no-flow reports."""

from __future__ import annotations

import argparse
import contextlib
import sys

from tqdm import tqdm

from ..errors import NoSteadyFlow
from ..io.jsonio import dumps
from ..io.scenefile import read_scene_file
from ..physics.base import BASE_CONDITIONS
from ..physics.models import PARTICLE_MODELS
from ..physics.pair import PAIR_FUNCTIONS
from ..scene import TOPS, Scene

EXIT_OK, EXIT_UNEXPECTED, EXIT_INVALID, EXIT_NO_FLOW, EXIT_NOT_CONVERGED, EXIT_VALIDATION_FAILED = 0, 1, 2, 3, 4, 5

DEFAULT = Scene()
# More profile curves than this in one figure cannot be told apart.
MAX_PROFILE_CURVES = 12

# Scene entries that can be given as flags; a flag that is given overrides the scene file.
SCENE_FLAGS = ("model", "e_n", "e_t", "pair", "phi_o", "theta_deg", "h", "beta", "base", "specularity", "e_w", "rtol",
               "order", "mesh", "top")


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
