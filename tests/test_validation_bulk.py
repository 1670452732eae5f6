"""validation/bulk.py: the bulk correction (3.17) against the complete model, Figs 2-8, angles."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # the repository root holds validation/
from validation import bulk  # noqa: E402


@pytest.fixture(scope="module")
def results(quick_validation):
    return quick_validation("bulk")


def test_all_checks_pass(results):
    assert [c["name"] for c in results["checks"] if not c["passed"]] == []


def test_bulk_correction_exponents(results):
    exps = results["summary"]["bulk_correction"]
    assert exps["difference_exponents"] == pytest.approx([-2.0057, -2.0014], abs=2e-4)
    assert exps["remainder_exponents"] == pytest.approx([-4.0316, -4.0079], abs=2e-3)
    # the finite element error of phi(M/2) is negligible against the remainder it measures (the
    # validation check asks 1 %; rtol 1e-10 bounds it by about 1e-10 phi_o, not by 1e-14)
    assert exps["fe_error_at_largest_h"] < 1e-3 * abs(exps["rows"][-1]["remainder"])
    row = exps["rows"][0]                                      # h = 200 d
    assert row["difference"] == pytest.approx(-4.3429e-5, rel=1e-4)
    assert row["remainder"] == pytest.approx(-2.272e-7, rel=1e-3)


def test_paper_statements_of_section_3(results):
    curves = results["figures"]["fig2_3"]
    assert curves["rough/carnahan-starling/a_t=0"]["value_near_close_packing"] == pytest.approx(1.93, abs=0.02)  # "about 2"
    for key, c in curves.items():                             # "diverges ... 0.1" / "0.2 - 0.3"
        assert c["divergence_phi"] is None or 0.1 < c["divergence_phi"] < 0.35, key
    rows = {(r["figure"], r["e_n"], r["e_t"], r["phi_o"]): r for r in bulk.angle_table()}
    for key in (("Fig. 4", 0.9, 0.9, 0.6), ("Fig. 4", 0.98, 0.98, 0.6), ("Fig. 14", 0.8, 0.8, 0.6)):
        assert abs(rows[key]["with_D_factor_1_plus_a_t_deg"] - rows[key]["paper_deg"]) < 0.01
        assert abs(rows[key]["difference_deg"]) > 0.9          # Table 1 as printed does not give them
    assert rows[("Fig. 4", 0.7, 0.7, 0.6)]["with_D_factor_1_plus_a_t_deg"] == pytest.approx(22.01, abs=0.01)


def test_bulk_correction_diverges_at_0_15_and_0_21_not_0_1(results):
    """Erratum 26: S'(phi_o) = 0 far from the 'close to 0.1' of the text, for every a_t."""
    where = results["summary"]["divergence_phi"]
    expected = {"rough/torquato": 0.1457, "rough/carnahan-starling": 0.1614,
                "partially-rough/torquato": 0.2084, "partially-rough/carnahan-starling": 0.2199}
    for key, value in where.items():
        family = key.rsplit("/", 1)[0]
        assert value == pytest.approx(expected[family], abs=4e-4), key
    assert min(where.values()) > 0.14


def test_figure_4_is_flat_only_with_the_rough_dissipation_factor(results):
    """Erratum 18: Table 1's partially rough e_n = 0.9 is at its existence boundary; D (1 + a_t) is flat."""
    f4 = results["figures"]["fig4"]
    assert f4["partially-rough/e_n=0.9"]["mid_layer_correction"] == pytest.approx(0.978, abs=0.005)
    assert abs(f4[f"{bulk.FIG4_MODELS[2]}/e_n=0.9"]["mid_layer_correction"]) < 0.01
    assert all("no_bulk_state" in c for k, c in f4.items() if c["e_n"] == 0.5)       # erratum 6


@pytest.mark.slow
def test_full_run_passes():
    full = bulk.compute(quick=False)
    assert [c["name"] for c in full["checks"] if not c["passed"]] == []
    assert full["summary"]["bulk_correction"]["remainder_fit"] == pytest.approx(-4.0, abs=0.05)
