"""Figures: written as PNG and PDF, with labelled axes."""

from fem_chute.io.export import ProfileData
from fem_chute.io.plots import plot_existence_map, plot_hstop_curves, plot_profiles, save_figure
from fem_chute.scene import Scene
from fem_chute.solvers.layer import solve


def written(paths):
    return [p.suffix for p in paths if p.stat().st_size > 1000]


def test_profiles_figure_has_six_labelled_panels(tmp_path):
    data = ProfileData.from_solution(solve(Scene()))
    fig = plot_profiles([data, data], labels=["one", "two"], title="t")
    assert len(fig.axes) == 6 and all(ax.get_ylabel() for ax in fig.axes)
    assert all("y/h" in ax.get_xlabel() for ax in fig.axes[3:])
    assert written(save_figure(fig, tmp_path / "profiles")) == [".png", ".pdf"]


def test_hstop_curves_use_log_axes_over_decades_and_skip_missing_points(tmp_path):
    records = [{"A_d2": a, "beta": b, "h_stop": b / a, "status": "ok"} for a in (0.01, 0.1, 1, 10)
               for b in (0.1, 1.0)] + [{"A_d2": 5.0, "beta": 1.0, "h_stop": None, "status": "invalid_input"}]
    fig = plot_hstop_curves(records, "A_d2", ["beta"])
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log" and len(ax.get_lines()) == 2
    assert "A d^2" in ax.get_xlabel() and "h_" in ax.get_ylabel()
    assert written(save_figure(fig, tmp_path / "hstop")) == [".png", ".pdf"]


def test_existence_map_has_one_legend_entry_per_outcome(tmp_path):
    records = [{"phi_o": 0.5, "h": 20.0, "status": "flowing", "reason": None},
               {"phi_o": 0.6, "h": 20.0, "status": "no_steady_flow", "reason": "below_h_stop"},
               {"phi_o": 0.6, "h": 90.0, "status": "not_converged", "reason": None}]
    fig = plot_existence_map(records, "phi_o", "h")
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["flowing", "below_h_stop", "not_converged"]
    assert written(save_figure(fig, tmp_path / "map")) == [".png", ".pdf"]


def test_a_sweep_where_every_point_failed_still_gives_a_figure():
    records = [{"beta": 0.0, "h_stop": None, "status": "invalid_input"}]
    assert plot_hstop_curves(records, "beta").axes[0].get_lines() == []
