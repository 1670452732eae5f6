"""The peer solvers of the work-precision study converge to the references on the same equations."""

import numpy as np
import pytest

from validation.benchmark_scenes import SCENES
from validation.peers import bvp, chebyshev


def errors(result, reference):
    return {q: abs(result.values[q] - reference[q]) / abs(reference[q]) for q in result.values}


def test_chebyshev_nodes_weights_and_interpolant():
    xi, D = chebyshev.grid(12)
    assert xi[0] == 0.0 and xi[-1] == pytest.approx(1.0) and np.all(np.diff(xi) > 0)
    assert np.allclose(D @ xi**3, 3 * xi**2, atol=1e-11)
    w = chebyshev.clenshaw_curtis(12)
    assert w @ np.exp(xi) == pytest.approx(np.e - 1, rel=1e-13)
    f = chebyshev.interpolant(np.cos(3 * xi))
    assert f(0.37) == pytest.approx(np.cos(1.11), abs=1e-9)


def test_chebyshev_converges_spectrally_on_the_simplified_scene():
    bench = SCENES["simplified"]
    result = chebyshev.solve_simplified(bench.simplified, 16)
    assert result.converged and max(errors(result, bench.reference()["values"]).values()) < 1e-8


def test_solve_bvp_converges_on_the_simplified_scene():
    bench = SCENES["simplified"]
    result = bvp.solve_simplified(bench.simplified, 1e-8)
    assert result.converged and max(errors(result, bench.reference()["values"]).values()) < 1e-8


def test_peers_on_the_complete_model_converge_algebraically_to_the_reference():
    bench = SCENES["thick"]
    reference = bench.reference()["values"]
    coarse, fine = chebyshev.solve_complete(bench.scene, 32), chebyshev.solve_complete(bench.scene, 64)
    assert coarse.converged and fine.converged
    e_coarse, e_fine = errors(coarse, reference), errors(fine, reference)
    assert e_fine["T_base"] < 1e-4 and 2.0 < e_coarse["T_base"] / e_fine["T_base"] < 64.0   # algebraic, not geometric
    result = bvp.solve_complete(bench.scene, 1e-3)
    assert result.converged and max(errors(result, reference).values()) < 1e-4


def test_peer_h_stop_of_the_linear_limit_matches_the_closed_form():
    bench = SCENES["near_stop"]
    exact = bench.reference()["h_stop"]["value"]
    assert chebyshev.hstop_complete(bench.scene, 16).values["h_stop"] == pytest.approx(exact, rel=1e-10)
    assert bvp.hstop_complete(bench.scene, 1e-8).values["h_stop"] == pytest.approx(exact, rel=1e-7)


def test_a_peer_failure_is_a_result_not_an_exception():
    result = bvp.solve_complete(SCENES["near_stop"].scene, 1e-3, max_nodes=2000)
    assert not result.converged and result.message
