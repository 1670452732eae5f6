"""The ``fem-chute`` command line.

Exit codes: 0 success; 2 invalid input; 3 no steady flow (a result, JSON still
printed); 4 non-convergence; 1 anything unexpected.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .errors import ConvergenceError, InvalidInputError, NoSteadyFlow
from .io.jsonio import dumps
from .physics.bulk import bulk_state
from .physics.material import Material
from .physics.models import PARTICLE_MODELS
from .physics.pair import PAIR_FUNCTIONS

EXIT_OK, EXIT_UNEXPECTED, EXIT_INVALID, EXIT_NO_FLOW, EXIT_NOT_CONVERGED = 0, 1, 2, 3, 4


def add_material_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", choices=sorted(PARTICLE_MODELS), default="partially-rough",
                        help="particle model of Table 1 (default: partially-rough)")
    parser.add_argument("--e-n", type=float, default=0.7, help="normal restitution e_n in (0, 1) (default 0.7)")
    parser.add_argument("--e-t", type=float, default=1.0, help="tangential restitution e_t in [-1, 1] (default 1)")
    parser.add_argument("--pair", choices=sorted(PAIR_FUNCTIONS), default="torquato",
                        help="pair distribution function (default: torquato, eq. 2.7)")


def add_state_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--phi-o", type=float, help="bulk volume fraction phi_o (default 0.6)")
    group.add_argument("--theta-deg", type=float, help="inclination theta in degrees (instead of --phi-o)")


def material_from_args(args) -> Material:
    return Material(args.model, args.e_n, args.e_t, args.pair)


def state_kwargs(args) -> dict:
    if args.theta_deg is not None:
        return {"theta": float(np.radians(args.theta_deg))}
    return {"phi_o": 0.6 if args.phi_o is None else args.phi_o}


def command_bulk(args) -> int:
    state = bulk_state(material_from_args(args), **state_kwargs(args))
    summary = {"material": material_from_args(args).describe(), **state.summary()}
    if args.json:
        print(dumps(summary))
    else:
        print(f"bulk state: theta = {state.theta_deg:.4f} deg, phi_o = {state.phi_o:.6g}, "
              f"chi_o = {state.chi_o:.6g}, G = {state.G:.6g}")
        print(f"series (7.5): tan(theta_c) = {state.series.tan_theta_c:.6g}, "
              f"C1 = {state.series.C1:.6g}, C2 = {state.series.C2:.6g}")
        if state.boundary_layer_exists:
            print(f"bottom boundary layer: R_c = {state.R_c:.6g}, H = {state.H:.6g}, alpha = {state.alpha:.6g}, "
                  f"thickness delta/(sqrt2 alpha) = {state.bottom_layer_thickness:.4g} d (delta = {state.delta:.4g} d)")
        else:
            print(f"no bottom boundary layer: R_c = {state.R_c:.6g} <= 0 (no steady flow of a thick layer)")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fem-chute", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    bulk = sub.add_parser("bulk", help="bulk state and boundary-layer parameters (sections 3-4)")
    add_material_arguments(bulk)
    add_state_arguments(bulk)
    bulk.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    bulk.set_defaults(run=command_bulk)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except InvalidInputError as exc:
        print(f"fem-chute: invalid input: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except NoSteadyFlow as exc:
        if getattr(args, "json", False):
            print(dumps({"status": "no_steady_flow", "reason": exc.reason, "message": str(exc),
                         "details": exc.details}))
        print(f"fem-chute: no steady flow ({exc.reason}): {exc}", file=sys.stderr)
        return EXIT_NO_FLOW
    except ConvergenceError as exc:
        print(f"fem-chute: not converged: {exc}", file=sys.stderr)
        return EXIT_NOT_CONVERGED


if __name__ == "__main__":
    sys.exit(main())
