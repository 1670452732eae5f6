"""Tiered solving: the answer's true error (against the stored references) is within the tolerance."""

import numpy as np
import pytest

from fem_chute.errors import InvalidInputError
from fem_chute.scene import QUANTITIES
from fem_chute.solvers import tiers
from validation.benchmark_scenes import SCENES


def relative_errors(result, reference):
    return {q: abs(result.values[q] - reference[q]) / abs(reference[q]) for q in result.values}


@pytest.mark.parametrize("name", ["thick", "energising", "near_stop"])
@pytest.mark.parametrize("tolerance, quantities", [(0.5, QUANTITIES), (1e-3, QUANTITIES), (1e-7, ("T_base", "chi_base")),
                                                   (0.3, ("flow_rate",)), (0.1, ("flow_rate",)),
                                                   (0.3, ("T_max", "flow_rate"))])
def test_true_error_never_exceeds_the_tolerance(name, tolerance, quantities):
    bench = SCENES[name]
    result = tiers.solve(bench.scene, tolerance, quantities)
    errors = relative_errors(result, bench.reference()["values"])
    assert set(errors) == set(quantities)
    assert all(e <= tolerance for e in errors.values()), (result.tier, errors)
    assert all(result.error_estimate[q] >= errors[q] for q in quantities)
    assert result.tier in tiers.TIERS and result.reason and result.decisions[-1].accepted


def test_a_loose_tolerance_on_the_flow_rate_is_served_by_a_cheap_tier():
    bench = SCENES["thick"]
    result = tiers.solve(bench.scene, 0.3, ("flow_rate",))
    assert result.tier != "complete"
    assert [d.tier for d in result.decisions][0] == "bulk"           # cheapest first
    assert (result.solution is not None) == (result.tier == "simplified")


def test_estimates_are_nested_cheapest_largest():
    result = tiers.solve(SCENES["thick"].scene, 1e-3)
    by_tier = {d.tier: d.estimate for d in result.decisions}
    assert result.tier == "complete"
    if "bulk" in by_tier:
        for q in QUANTITIES:
            assert by_tier["bulk"][q] >= by_tier["composite"][q] >= by_tier["simplified"][q]


def test_a_tight_tolerance_skips_the_cheap_tiers_without_computing_them():
    result = tiers.solve(SCENES["thick"].scene, 1e-6)
    assert [d.tier for d in result.decisions] == ["simplified", "complete"]
    assert "skipped" in result.decisions[0].reason and result.solution is not None


def test_energising_base_always_uses_the_complete_model():
    result = tiers.solve(SCENES["energising"].scene, 0.9)
    assert result.tier == "complete" and "fold" in result.decisions[0].reason


def test_near_stop_the_simplified_model_has_no_flow_and_is_not_used():
    result = tiers.solve(SCENES["near_stop"].scene, 0.9, ("flow_rate",))
    assert result.tier == "complete"


def test_invalid_requests():
    scene = SCENES["thick"].scene
    with pytest.raises(InvalidInputError):
        tiers.solve(scene, 1e-13)
    with pytest.raises(InvalidInputError):
        tiers.solve(scene, 0.1, ("T_surface",))
    summary = tiers.solve(scene, 0.3, ("flow_rate",)).summary()
    assert summary["tier"] and np.isfinite(summary["values"]["flow_rate"])


def test_the_public_api_exports_the_tiered_solver():
    import fem_chute

    assert fem_chute.solve_tiered is tiers.solve and "solve_tiered" in fem_chute.__all__
    result = fem_chute.solve_tiered(fem_chute.Scene(e_n=0.7, phi_o=0.6, h=400.0, beta=1.0), 0.1, ["flow_rate"])
    assert result.tier == "bulk" and result.error_estimate["flow_rate"] <= 0.1
