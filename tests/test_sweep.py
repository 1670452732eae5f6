"""Sweeps: grids, tidy records that keep failed points, any Executor, a dask LocalCluster."""

import csv
from concurrent.futures import Future, ThreadPoolExecutor

import pytest

from fem_chute.errors import InvalidInputError
from fem_chute.scene import Scene
from fem_chute.sweep import grid, parse_axis, points_from_table, sweep

BASE = Scene(e_n=0.8)
# one flowing point, one below h_stop, one invalid (e_n outside (0, 1))
POINTS = [{"h": 100.0, "e_n": 0.8}, {"h": 40.0, "e_n": 0.8}, {"h": 100.0, "e_n": 1.5}]


def check_mixed_outcomes(result):
    by_status = [(r["index"], r["status"], r["reason"], r["error_type"]) for r in result.records]
    assert by_status == [(0, "flowing", None, None), (1, "no_steady_flow", "below_h_stop", "BelowHStop"),
                         (2, "invalid_input", None, "InvalidInputError")]
    flowing, stopped, invalid = result.records
    assert flowing["T_max"] > 0 and flowing["error_T_max"] >= 0 and flowing["h"] == 100.0
    assert "h_stop = 42.38" in stopped["error_message"]
    assert "e_n = 1.5 is outside the valid range" in invalid["error_message"]
    assert result.counts() == {"flowing": 1, "no_steady_flow": 1, "invalid_input": 1}


def test_grid_is_a_cartesian_product_in_order():
    assert grid(beta=[0.1, 1], h=[40, 80]) == [{"beta": 0.1, "h": 40.0}, {"beta": 0.1, "h": 80.0},
                                              {"beta": 1.0, "h": 40.0}, {"beta": 1.0, "h": 80.0}]


def test_failed_points_are_recorded_not_dropped(tmp_path):
    with ThreadPoolExecutor(2) as pool:
        result = sweep(BASE, POINTS, executor=pool, keep_solutions=True)
    check_mixed_outcomes(result)
    assert result.solutions[0].T_max == result.records[0]["T_max"] and result.solutions[1:] == [None, None]
    rows = list(csv.DictReader(result.write_csv(tmp_path / "sweep.csv").open()))
    assert [r["status"] for r in rows] == ["flowing", "no_steady_flow", "invalid_input"]
    assert rows[0]["reason"] == "" and rows[1]["T_max"] == "" and list(rows[0])[:4] == ["index", "kind", "h", "e_n"]


def test_default_process_pool():
    check_mixed_outcomes(sweep(BASE, POINTS, max_workers=2))


def test_dask_local_cluster_runs_the_same_sweep():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        check_mixed_outcomes(sweep(BASE, POINTS, executor=client.get_executor()))


class BrokenExecutor(ThreadPoolExecutor):
    """An executor whose futures fail as a dead worker's would."""

    def submit(self, fn, *args, **kwargs):
        future = Future()
        future.set_exception(RuntimeError("worker died"))
        return future


def test_a_point_whose_worker_fails_is_recorded():
    with BrokenExecutor() as pool:
        record, = sweep(BASE, [{"h": 50.0}], executor=pool).records
    assert (record["status"], record["error_type"], record["error_message"], record["h"]) == \
        ("error", "RuntimeError", "worker died", 50.0)


def test_hstop_kinds():
    with ThreadPoolExecutor(1) as pool:
        simplified = sweep(BASE, grid(A_d2=[1.0], beta=[1e6, 0.0]) + [{"A_d2": 1.0}], kind="hstop-simplified",
                           executor=pool)
        complete = sweep(BASE, [{"beta": 1.0}, {"theta_deg": 10.0}], kind="hstop", executor=pool)
    big_beta, zero_beta, base_beta = simplified.records
    assert base_beta["beta"] == BASE.beta and base_beta["h_stop"] == pytest.approx(0.8960912687634909)
    assert big_beta["h_stop"] == pytest.approx(2.404825557695773, rel=1e-6)   # (7.3): j_01 A^(-1/2)
    assert zero_beta["status"] == "ok" and zero_beta["h_stop"] == 0.0       # (7.4): an adiabatic base
    ok, no_bulk = complete.records
    assert ok["h_stop"] == pytest.approx(42.3807, abs=1e-4) and 0 < ok["error_estimate"] < 1e-9
    assert ok["closed_form"] == pytest.approx(ok["h_stop"], rel=1e-8)
    assert (no_bulk["status"], no_bulk["reason"]) == ("no_steady_flow", "no_bulk_state")


@pytest.mark.parametrize("kind, point, message", [
    ("solve", {"A_d2": 1.0}, "cannot vary ['A_d2']"),
    ("hstop", {"h": 10.0}, "cannot vary ['h']"),
    ("fold", {"h": 10.0}, "unknown sweep kind 'fold'"),
    ("hstop-simplified", {"beta": 1.0}, "needs ['A_d2'] at every point"),
])
def test_parameters_a_kind_cannot_vary_are_rejected(kind, point, message):
    with pytest.raises(InvalidInputError, match=message.replace("[", r"\[").replace("]", r"\]")):
        sweep(BASE, [point], kind=kind)


@pytest.mark.parametrize("text, expected", [
    ("beta=0.1,1,10", ("beta", [0.1, 1.0, 10.0])),
    ("h=10:30:3", ("h", [10.0, 20.0, 30.0])),
    ("A_d2=0.01:1:3:log", ("A_d2", pytest.approx([0.01, 0.1, 1.0]))),
])
def test_parse_axis(text, expected):
    assert parse_axis(text) == expected


@pytest.mark.parametrize("text", ["beta", "beta=", "beta=a,b", "h=1:2", "h=1:2:3:lin", "h=1:2:0",
                                  "h=-1:100:3:log", "h=0:100:3:log", "h=1:inf:3"])
def test_parse_axis_rejects_malformed_axes(text):
    with pytest.raises(InvalidInputError, match="sweep axis"):
        parse_axis(text)


def test_sweep_table_combines_points_with_axes():
    kind, points = points_from_table({"kind": "hstop", "beta": [0.1, 10.0],
                                      "points": [{"e_n": 0.8, "e_t": 1.0}, {"e_n": 0.7, "e_t": 1.0}]})
    assert kind == "hstop" and len(points) == 4 and list(points[0]) == ["beta", "e_n", "e_t"]
    with pytest.raises(InvalidInputError, match="neither axes nor points"):
        points_from_table({"kind": "solve"})


def test_hstop_curve_is_the_closed_form_along_a_parameter_with_gaps():
    from fem_chute.physics.hstop import dense_limit_hstop
    from fem_chute.scene import bulk_for
    from fem_chute.sweep import hstop_curve
    base = Scene(e_n=0.8)
    curve = hstop_curve(base, "phi_o", [0.5, 0.63], n=5)
    assert [p for p, _ in curve] == pytest.approx([0.5, 0.5325, 0.565, 0.5975, 0.63])
    scene = base.with_changes(phi_o=0.63)
    assert curve[-1][1] == pytest.approx(dense_limit_hstop(scene.material, bulk_for(scene), 1.0).h_stop, rel=1e-12)
    assert hstop_curve(base, "beta", [-1.0, 1.0], n=3)[0] == (-1.0, None)     # no stop on an energising base
    with pytest.raises(InvalidInputError):
        hstop_curve(base, "h", [10.0, 20.0])


def test_every_record_names_the_parameters_of_its_kind_failed_or_not():
    """A point that leaves beta (or e_n, ...) as the base scene has it records that value, also when it fails."""
    with ThreadPoolExecutor(2) as pool:
        result = sweep(BASE, [{"h": 40.0}, {"h": 100.0, "e_n": 1.5}, {"h": 100.0, "theta_deg": 20.0}], executor=pool)
    stopped, invalid, steep = result.records
    assert (stopped["status"], stopped["beta"], stopped["e_n"], stopped["phi_o"]) == ("no_steady_flow", 1.0, 0.8, 0.6)
    assert stopped["h_stop"] == pytest.approx(42.3807, abs=1e-4)        # where the flow ends, from the reason
    assert (invalid["status"], invalid["beta"], invalid["e_t"], invalid["phi_o"]) == ("invalid_input", 1.0, 1.0, 0.6)
    assert steep["theta_deg"] == 20.0 and steep["phi_o"] != 0.6          # phi_o follows from the given angle
    with ThreadPoolExecutor(1) as pool:
        simplified = sweep(BASE, [{"A_d2": 1.0}, {"A_d2": 0.1, "beta": 3.0}], kind="hstop-simplified", executor=pool)
    assert [r["beta"] for r in simplified.records] == [1.0, 3.0]


def test_an_hstop_sweep_records_where_the_branch_ends_abruptly(tmp_path):
    """Beyond tan_max the flowing branch ends at a finite temperature (StressRatioUnattainable): its
    h_end is a column of the record and the CSV, and the h_stop figure draws it."""
    from fem_chute.io.plots import plot_hstop_curves
    with ThreadPoolExecutor(2) as pool:
        result = sweep(BASE, grid(theta_deg=[21.3, 21.9], beta=[0.1]), kind="hstop", executor=pool)
    flowing, ended = result.records
    assert flowing["status"] == "ok" and flowing.get("h_end") is None
    assert ended["reason"] == "stress_ratio_unattainable" and ended["h_end"] == pytest.approx(1.0099, abs=1e-3)
    rows = list(csv.DictReader(result.write_csv(tmp_path / "sweep.csv").open()))
    assert float(rows[1]["h_end"]) == ended["h_end"] and rows[0]["h_end"] == ""
    ax = plot_hstop_curves(result.records, "theta_deg", ["beta"]).axes[0]
    assert [len(line.get_xdata()) for line in ax.get_lines()] == [1, 1]             # the h_stop and the h_end
    assert "h_\\mathrm{end}" in ax.get_legend().get_texts()[-1].get_text()


def test_warnings_are_listed_in_records_and_as_codes_in_the_csv(tmp_path):
    with ThreadPoolExecutor(1) as pool:
        result = sweep(BASE, [{"h": 60.0}], executor=pool)
    assert [w["code"] for w in result.records[0]["warnings"]] == ["boundary_layer_not_separated"]
    rows = list(csv.DictReader(result.write_csv(tmp_path / "sweep.csv").open()))
    assert rows[0]["warnings"] == "boundary_layer_not_separated"


def test_chains_follow_the_fastest_axis_and_balance_the_workers():
    from fem_chute.sweep import MIN_CHAIN, chains

    points = grid(phi_o=[0.6, 0.61], h=[20.0 * 1.05**k for k in range(40)])
    pieces = chains(points, workers=2)
    assert sorted(i for piece in pieces for i in piece) == list(range(80))          # every point once
    assert all(len({points[i]["phi_o"] for i in piece}) == 1 for piece in pieces)  # along h at one phi_o
    # from the thick end down (a thick layer is the easy cold solve)
    assert all(points[a]["h"] > points[b]["h"] for piece in pieces for a, b in zip(piece, piece[1:]))
    assert max(len(p) for p in pieces) == max(MIN_CHAIN, 10) and len(pieces) == 8   # 80 / (4 x 2 workers)
    assert chains([{"h": 1.0}, {"h": 2.0, "e_n": 0.5}], workers=1) == [[0], [1]]
    # beta d outwards from the adiabatic base on each side
    betas = [{"beta": b} for b in (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2)]
    assert chains(betas, workers=1) == [[3, 4, 5], [2, 1, 0]]


def test_a_sweep_reusing_neighbours_gives_the_individual_solves():
    from validation.fuzz_entry import ESTIMATE_FACTOR

    points = grid(h=[60.0 * 1.02**k for k in range(5)])
    with ThreadPoolExecutor(1) as pool:
        reused = sweep(BASE, points, executor=pool)
        alone = sweep(BASE, points, executor=pool, reuse=False)
    assert [r["start"] for r in reused.records] == ["previous point"] * (len(points) - 1) + [None]   # h down
    assert all(r["start"] is None for r in alone.records)
    assert all(r["route"] == "Newton from the given nearby solution" for r in reused.records[:-1])
    for a, b in zip(reused.records, alone.records):
        for q in ("T_base", "T_max", "chi_base", "flow_rate"):
            assert abs(a[q] - b[q]) <= ESTIMATE_FACTOR * (a[f"error_{q}"] + b[f"error_{q}"]), (a["h"], q)

