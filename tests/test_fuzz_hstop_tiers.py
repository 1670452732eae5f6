"""The fuzz modes of h_stop and of the tiered solver (validation/fuzz_hstop.py, fuzz_tiers.py) on a
few scenes; the 10^3-scene runs are in validation/results/."""

from validation import fuzz_entry, fuzz_hstop, fuzz_tiers


def test_tiers_mode_checks_every_answer_against_the_solve():
    """Scene 5 of seed 8 flows (partially rough, h 53 d): every tolerance and quantity set is asked.
    Scene 59's dense-box companion is answered by the bulk and composite tiers at the loose
    tolerances. Every case agrees with the complete solve within its estimate."""
    box = [r for r in fuzz_tiers.run_scene(8, 5, 60.0) if r["family"] == "box"]
    assert len(box) == len(fuzz_tiers.TOLERANCES) * len(fuzz_tiers.QUANTITY_SETS)
    dense = [r for r in fuzz_tiers.run_scene(8, 59, 60.0) if r["family"] == "dense"]
    records = box + dense
    assert all(r["outcome"] == "agree" and r["ratio_to_estimates"] <= 1.0 for r in records)
    assert {"bulk", "composite"} <= {r["tier"] for r in dense}
    summary = fuzz_tiers.tally(records)
    assert all(entry["coverage"] == 1.0 for entry in summary["tiers_against_the_solve"].values())


def test_tiers_mode_asks_a_scene_without_flow_at_the_loosest_tolerance_only():
    records = [r for r in fuzz_tiers.run_scene(8, 0, 60.0) if r["family"] == "box"]     # scene 0 does not flow
    assert {r["tolerance"] for r in records} == {fuzz_tiers.TOLERANCES[0]}
    assert all(r["outcome"] == "no_flow" for r in records)


def test_hstop_mode_compares_both_methods_the_closed_form_and_the_solver():
    """Scene 0 of seed 8 has a closed-form h_stop (box family): the two methods, the closed form
    recomputed and the solver 2 % above and below all agree."""
    records = fuzz_hstop.run_scene(8, 0, 60.0)
    cases = {r["case"]: r for r in records}
    for case in ("box: auto against continuation", "box: continuation's bifurcation against the closed form",
                 "box: solve at 1.02 h_stop", "box: solve at 0.98 h_stop"):
        assert cases[case]["outcome"] == "agree", cases[case]
    assert all(r["outcome"] in fuzz_entry.OUTCOMES for r in records)
    assert not {r["outcome"] for r in records} & {"disagree", "wrong_no_flow", "bad_solution"}
