"""Calibration (solvers.fit): round trips from synthetic data, identifiability, the data files, the CLI.

Coverage: synthetic profiles from known parameters, with Gaussian noise of the stated standard
deviations, are fitted back; for a correct covariance C the true parameters lie inside the 95 %
confidence ellipsoid (p - p_true)^T C^-1 (p - p_true) <= chi^2_2(0.95) = 5.991 with probability
0.95, so in at least 90 % of the trials (47.5 expected of 50, 45 needed: the binomial tail
below 45 is 4 %; the seeds are fixed, so the test is deterministic). The default suite runs 10
seeded trials and needs 8 (a tail of 1 %). The model's own discretisation error (rtol 1e-5) is
2000 times below the noise (2 % of T), so it does not bias the coverage.
"""

import json

import numpy as np
import pytest

from fem_chute.errors import InvalidInputError
from fem_chute.io.fitdata import read_data, write_data
from fem_chute.scene import Scene
from fem_chute.solvers.fit import HStopTable, MeasuredProfile, fit
from fem_chute.solvers.layer import solve

TRUE = Scene(e_n=0.7, e_t=1.0, phi_o=0.6, h=60.0, beta=1.0, rtol=1e-5)
HEIGHTS = np.linspace(0.5, 50.0, 10)
CHI2_2_95 = 5.991


@pytest.fixture(scope="module")
def true_profile():
    values, _ = solve(TRUE, sensitivities=True).sensitivities.profile_at(HEIGHTS, ("T",))
    return values["T"]


def synthetic(T, seed):
    sigma = 0.02 * T
    noise = np.random.default_rng(seed).standard_normal(T.size)
    return MeasuredProfile(HEIGHTS, {"T": T + sigma * noise}, {"T": sigma})


def covered(T, seed) -> bool:
    result = fit(TRUE, synthetic(T, seed), ["e_n", "beta"])
    assert result.rank == 2 and all(result.identifiable.values())
    d = np.array([result.estimates["e_n"] - TRUE.e_n, result.estimates["beta"] - TRUE.beta])
    return float(d @ np.linalg.solve(result.covariance, d)) <= CHI2_2_95


def test_coverage_of_ten_seeded_round_trips(true_profile):
    assert sum(covered(true_profile, seed) for seed in range(10)) >= 8


@pytest.mark.slow
def test_coverage_of_fifty_seeded_round_trips(true_profile):
    assert sum(covered(true_profile, seed) for seed in range(50)) >= 45


def test_a_single_measurement_leaves_a_pair_unidentifiable(true_profile):
    data = MeasuredProfile(HEIGHTS[:1], {"T": true_profile[:1]}, {"T": 0.02 * true_profile[:1]})
    result = fit(TRUE, data, ["e_n", "beta"], max_evaluations=3)
    assert result.rank == 1
    assert result.identifiable == {"e_n": False, "beta": False}
    assert np.isinf(result.standard_deviations["e_n"]) and np.isinf(result.standard_deviations["beta"])
    assert "not identifiable" in result.statement and "rank 1 < 2" in result.statement
    assert result.normalised_singular_values[1] == 0.0


def test_hstop_table_round_trip():
    from fem_chute.physics.hstop import dense_limit_hstop
    from fem_chute.scene import bulk_for

    theta = np.array([19.95, 20.1, 20.4, 20.8, 21.2])
    truth = Scene(e_n=0.8, beta=1.0)
    stops = np.array([dense_limit_hstop(s.material, bulk_for(s), s.base_condition).h_stop
                      for s in (truth.with_changes(theta_deg=float(t)) for t in theta)])
    result = fit(Scene(e_n=0.805, theta_deg=20.4, beta=2.0), HStopTable(theta, stops, 0.03 * stops), ["e_n", "beta"])
    assert result.estimates["e_n"] == pytest.approx(0.8, abs=1e-6)
    assert result.estimates["beta"] == pytest.approx(1.0, abs=1e-4)
    assert result.chi2 < 1e-8 and result.rank == 2


def test_cli_fit_of_an_hstop_table(tmp_path, capsys):
    from fem_chute.cli import main

    table = HStopTable([19.95, 20.4, 21.2], [80.0, 35.0, 18.0], [4.0, 2.0, 1.0])
    path = write_data(tmp_path / "stops.csv", table)
    assert isinstance(read_data(path), HStopTable)
    assert main(["fit", str(path), "--e-n", "0.805", "--beta", "2", "--free", "e_n,beta", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["rank"] == 2 and len(report["residuals"]) == 3
    assert main(["fit", str(path), "--free", "h"]) == 2       # h is not a parameter of h_stop


def test_data_files_round_trip_and_errors(tmp_path, true_profile):
    data = synthetic(true_profile, 0)
    back = read_data(write_data(tmp_path / "p.csv", data))
    assert isinstance(back, MeasuredProfile) and back.fields == ("T",)
    np.testing.assert_array_equal(back.values["T"], data.values["T"])
    (tmp_path / "bad.csv").write_text("y,T\n1,0.2\n")
    with pytest.raises(InvalidInputError, match="T_sd"):
        read_data(tmp_path / "bad.csv")
    with pytest.raises(InvalidInputError, match="free parameters"):
        fit(TRUE, data, ["e_w"])
    with pytest.raises(InvalidInputError, match="positive"):
        MeasuredProfile(HEIGHTS, {"T": true_profile}, {"T": 0.0 * true_profile})


def test_cli_fit(tmp_path, capsys, true_profile):
    from fem_chute.cli import main

    path = write_data(tmp_path / "profile.csv", synthetic(true_profile, 1))
    code = main(["fit", str(path), "--e-n", "0.72", "--h", "60", "--rtol", "1e-6", "--free", "e_n,beta", "--json",
                 "-o", str(tmp_path / "out")])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["rank"] == 2 and set(report["estimates"]) == {"e_n", "beta"}
    assert (tmp_path / "out" / "fit.png").exists() and (tmp_path / "out" / "fit.json").exists()
