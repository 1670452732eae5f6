"""``validation/johnson_jackson.py --quick`` runs and its tables say what docs/derivations.md states."""

from validation import johnson_jackson


def test_quick_run_tables(tmp_path):
    report = johnson_jackson.run(quick=True, n=0, out=tmp_path)
    assert (tmp_path / "johnson_jackson.md").exists() and (tmp_path / "johnson_jackson.json").exists()
    for row in report["character"]:       # the threshold rises from the dilute end through chi_o to the jammed limit
        assert row["increasing"] and row["Pi_low"] < row["Pi_bulk"] < row["Pi_jammed"], row
    default = next(r for r in report["character"] if (r["model"], r["pair"]) == ("partially-rough", "torquato"))
    for row in report["hstop"]:           # an h_stop exactly where the wall still dissipates as the layer jams
        assert (row["h_stop"] is not None) == (row["beta_j"] > 0), row
        if row["e_n"] == default["e_n"]:
            assert (row["beta_j"] > 0) == (row["product"] > default["Pi_jammed"]), row
