"""The literate demo docs/demo_layer.py runs and shows what it says: the weak forms assembled by
scikit-fem equal the solver's, Newton converges quadratically, the adaptive loop reaches the
tolerance and agrees with solve(), and the export writes every format."""

import re
import runpy
import sys
from pathlib import Path

DEMO = Path(__file__).resolve().parent.parent / "docs" / "demo_layer.py"


def test_the_demo_runs_and_its_numbers_hold(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", [str(DEMO), str(tmp_path)])
    runpy.run_path(str(DEMO), run_name="__main__")
    out = capsys.readouterr().out
    assert float(re.search(r"scikit-fem assembly vs the solver's: (\S+)", out).group(1)) < 1e-12
    norms = [float(v) for v in re.search(r"Newton residual norms: (.*)", out).group(1).split(", ")]
    assert norms[-1] < 1e-12 * norms[0]
    assert all(b <= 10 * a * a for a, b in zip(norms[1:-2], norms[2:-1]))     # quadratic, above the rounding floor
    last_cycle = re.findall(r"largest relative estimate (\S+)", out)[-1]
    assert float(last_cycle) <= 1e-6
    assert sorted(p.name for p in tmp_path.iterdir()) == ["profile.csv", "profile.json", "profile.vtu", "profile.xdmf"]
    assert 100 <= len(DEMO.read_text().splitlines()) <= 200
