"""Figures: written as PNG and PDF, with labelled axes."""

import math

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


def test_log_spaced_sweep_axes_are_logarithmic_and_even_ones_are_not():
    from fem_chute.io.plots import is_log_spaced
    assert is_log_spaced([20, 30, 45, 70, 100, 150, 220, 330, 500])      # the existence map's h
    assert is_log_spaced([1e-3, 1.0])                                     # two decades
    assert not is_log_spaced([0.45, 0.5, 0.55, 0.58, 0.6, 0.62, 0.63])   # phi_o: narrow
    assert not is_log_spaced([10, 20, 30, 40, 50, 60])                    # even steps
    assert not is_log_spaced([-1.0, 0.1, 10.0])                           # not positive


def test_existence_map_draws_the_hstop_boundary_on_log_heights():
    records = [{"phi_o": p, "h": h, "status": "flowing" if h > 40 * p / 0.6 else "no_steady_flow",
                "reason": None if h > 40 * p / 0.6 else "below_h_stop"}
               for p in (0.5, 0.6) for h in (20.0, 45.0, 100.0, 220.0)]
    fig = plot_existence_map(records, "phi_o", "h", title="t", hstop=[(0.5, 33.0), (0.55, None), (0.6, 42.4)])
    ax = fig.axes[0]
    assert ax.get_yscale() == "log" and ax.get_xscale() == "linear"
    (line,) = ax.get_lines()
    assert list(line.get_xdata()) == [0.5, 0.55, 0.6] and math.isnan(line.get_ydata()[1])   # a gap
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:2] == ["flowing", "below_h_stop"] and "h_" in labels[2]


def test_hstop_curves_against_the_angle_use_tan_theta_as_in_figure_20():
    import numpy as np
    records = [{"theta_deg": t, "beta": 0.1, "h_stop": 1.0 / (t - 19.8), "status": "ok"} for t in (20.0, 20.5, 21.0)]
    fig = plot_hstop_curves(records, "theta_deg", ["beta"])
    ax = fig.axes[0]
    assert np.allclose(ax.get_lines()[0].get_xdata(), np.tan(np.radians([20.0, 20.5, 21.0])))
    assert "tan" in ax.get_xlabel() and any("theta" in a.get_xlabel() for a in ax.child_axes)


def test_titles_name_the_material_and_what_is_fixed():
    from fem_chute.io.plots import describe_scene
    title = describe_scene(Scene(e_n=0.8, h=40.0).to_dict(), ["beta"])
    assert title.startswith("partially rough spheres, Torquato\n")
    assert "$e_n$ = 0.8" in title and "$h$ = 40 d" in title and "beta d$ varied" in title
    assert "phi_o" not in describe_scene(Scene().to_dict(), ["theta_deg"])   # the swept angle sets phi_o
