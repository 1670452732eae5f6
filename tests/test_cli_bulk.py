"""`fem-chute bulk`: one JSON object with the bulk state; exit codes for bad input."""

import json

import pytest

from fem_chute.cli import EXIT_INVALID, EXIT_NO_FLOW, main

REQUIRED = {"theta_deg", "phi_o", "chi_o", "G", "tan_theta_c_series", "R_c", "alpha", "delta", "H",
            "boundary_layer_exists"}


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_bulk_json_from_phi_o(capsys):
    code, out, _ = run(capsys, "bulk", "--model", "partially-rough", "--e-n", "0.8", "--e-t", "1",
                       "--pair", "torquato", "--phi-o", "0.6", "--json")
    assert code == 0
    data = json.loads(out)
    assert REQUIRED <= set(data)
    assert data["theta_deg"] == pytest.approx(19.913, abs=1e-3)
    assert data["chi_o"] == pytest.approx(21.3436, abs=1e-4)
    assert data["boundary_layer_exists"] is True


def test_bulk_json_from_theta_round_trips(capsys):
    code, out, _ = run(capsys, "bulk", "--e-n", "0.8", "--e-t", "1", "--theta-deg", "19.91313963812981", "--json")
    assert code == 0 and json.loads(out)["phi_o"] == pytest.approx(0.6, abs=1e-9)


def test_bulk_without_boundary_layer_reports_it(capsys):
    code, out, _ = run(capsys, "bulk", "--model", "rough", "--e-n", "0.8", "--e-t", "1", "--phi-o", "0.6", "--json")
    data = json.loads(out)
    assert code == 0 and data["boundary_layer_exists"] is False and data["R_c"] < 0 and data["alpha"] is None


def test_bulk_invalid_input_exit_code_and_message(capsys):
    code, _, err = run(capsys, "bulk", "--e-n", "1.2", "--phi-o", "0.6")
    assert code == EXIT_INVALID and "e_n = 1.2 is outside the valid range (0, 1)" in err


def test_bulk_unattainable_inclination_is_no_steady_flow(capsys):
    code, out, err = run(capsys, "bulk", "--e-n", "0.8", "--theta-deg", "40", "--json")
    assert code == EXIT_NO_FLOW and json.loads(out)["reason"] == "no_bulk_state"
