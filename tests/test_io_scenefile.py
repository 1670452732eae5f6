"""Scene files: TOML round trip, clear errors for bad files, and the example scenes of scenes/."""

from pathlib import Path

import pytest

from fem_chute.errors import BelowHStop, InvalidInputError
from fem_chute.io.scenefile import read_scene_file, write_scene_file
from fem_chute.scene import Scene
from fem_chute.solvers.layer import solve
from fem_chute.sweep import points_from_table

SCENES = Path(__file__).resolve().parent.parent / "scenes"


@pytest.mark.parametrize("scene", [
    Scene(),
    Scene(model="rough", e_n=0.85, e_t=0.9, pair="carnahan-starling", theta_deg=19.5, h=55.5, beta=-0.25,
          rtol=1e-4, order=2, quantities=("T_max", "flow_rate")),
], ids=["default", "every-entry"])
def test_toml_round_trip(tmp_path, scene):
    sweep = {"kind": "solve", "beta": [0.1, 1.0], "points": [{"e_n": 0.7}, {"e_n": 0.8}]}
    path = write_scene_file(tmp_path / "scene.toml", scene, sweep, header="a test scene\nsecond line")
    assert path.read_text().startswith("# a test scene\n# second line\n")
    back = read_scene_file(path)
    assert back.scene == scene and back.sweep == sweep


def test_relative_mesh_path_is_relative_to_the_scene_file(tmp_path, monkeypatch):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "m.vtu").write_text("")
    monkeypatch.chdir(tmp_path)
    path = write_scene_file(tmp_path / "sub" / "scene.toml", Scene(mesh="meshes/m.vtu"))
    assert 'mesh = "../meshes/m.vtu"' in path.read_text()
    assert Path(read_scene_file(path).scene.mesh).resolve() == (tmp_path / "meshes" / "m.vtu").resolve()


def test_invalid_toml_is_a_clear_error(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('e_n = 0.8\nh = = 40\n')
    with pytest.raises(InvalidInputError, match=r"broken.toml' is not valid TOML: .*line 2"):
        read_scene_file(path)


def test_unknown_key_is_named(tmp_path):
    path = tmp_path / "typo.toml"
    path.write_text('e_n = 0.8\nhieght = 40\n')
    with pytest.raises(InvalidInputError, match=r"typo.toml.*unknown scene key\(s\) \['hieght'\]"):
        read_scene_file(path)


def test_invalid_value_and_missing_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('e_n = 1.5\n')
    with pytest.raises(InvalidInputError, match=r"bad.toml.*e_n = 1.5 is outside the valid range"):
        read_scene_file(path)
    with pytest.raises(InvalidInputError, match="does not exist"):
        read_scene_file(tmp_path / "missing.toml")


@pytest.mark.parametrize("path", sorted(SCENES.glob("*.toml")), ids=lambda p: p.stem)
def test_example_scenes_read_and_their_sweeps_are_valid(path):
    content = read_scene_file(path)
    assert path.read_text().startswith("# ")   # every example says what it is
    if content.sweep is not None:
        kind, points = points_from_table(content.sweep)
        assert points and kind in ("solve", "hstop", "hstop-simplified")


def test_every_paper_figure_of_section_7_has_a_scene():
    assert {f"fig{n}" for n in (10, 12, 13, 14, 15, 16, 17, 18, 19, 20)} <= {p.stem for p in SCENES.glob("*.toml")}


def test_fig10_has_no_flowing_state_as_its_comment_says():
    assert "NO FLOWING STATE" in (SCENES / "fig10.toml").read_text()
    with pytest.raises(BelowHStop, match="below h_stop = 42.38"):
        solve(read_scene_file(SCENES / "fig10.toml").scene)
