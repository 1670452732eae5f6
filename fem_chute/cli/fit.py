"""``fem-chute fit``: calibration of scene parameters against measured profiles or an h_stop table."""

from __future__ import annotations

from pathlib import Path

from ..io.jsonio import write_json
from .common import EXIT_OK, emit, files_line, scene_from_args


def command_fit(args) -> int:
    from ..io.fit_plots import plot_fit
    from ..io.plots import save_figure
    from ..io.fitdata import read_data
    from ..solvers.fit import fit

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
