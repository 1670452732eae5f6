"""Export of a profile: meshio VTU/XDMF round trip with identical values, CSV, JSON, example meshes."""

from pathlib import Path

import meshio
import numpy as np
import pytest

from fem_chute.errors import InvalidInputError
from fem_chute.fem.mesh import read_mesh
from fem_chute.io.export import ProfileData, export, read_profile_json, to_meshio
from fem_chute.results import PROFILE_FIELDS, Profiles
from fem_chute.scene import Scene
from fem_chute.solvers.layer import solve

MESHES = Path(__file__).resolve().parent.parent / "meshes"


@pytest.fixture(scope="module")
def data():
    return ProfileData.from_solution(solve(Scene()))


@pytest.mark.parametrize("fmt", ["vtu", "xdmf"])
def test_meshio_round_trip_is_exact(tmp_path, data, fmt):
    path = export(data, tmp_path, [fmt])[fmt]
    back = meshio.read(path)
    y = data.profiles.y
    assert back.points.shape == (y.size, 3)       # 3-component points, as VTK readers need
    np.testing.assert_array_equal(back.points[:, 1], y)
    assert not back.points[:, [0, 2]].any()
    assert [c.type for c in back.cells] == ["line"] and back.cells[0].data.shape == (y.size - 1, 2)
    fields = data.profiles.as_dict()
    assert set(back.point_data) == set(fields)
    for name, values in fields.items():
        np.testing.assert_array_equal(back.point_data[name], values, err_msg=name)


def test_csv_and_json_round_trip(tmp_path, data):
    files = export(data, tmp_path, ["csv", "json"])
    names, units = (line.split(",") for line in files["csv"].read_text().splitlines()[:2])
    assert names == [q.name for q in PROFILE_FIELDS] and units == [q.unit for q in PROFILE_FIELDS]
    assert units[:3] == ["d", "d", "1"]                   # m is a solid volume per area, as y a length
    table = np.loadtxt(files["csv"], delimiter=",", skiprows=2)
    for column, values in zip(table.T, data.profiles.as_dict().values()):
        np.testing.assert_array_equal(column, values)
    back = read_profile_json(files["json"])
    assert back.summary["T_max"] == data.summary["T_max"] and back.scene == data.scene
    for name, values in data.profiles.as_dict().items():
        np.testing.assert_array_equal(getattr(back.profiles, name), values)


def test_profile_rows_run_from_the_base_upwards(data):
    p = data.profiles
    assert p.y[0] == 0.0 and np.all(np.diff(p.y) > 0) and np.all(np.diff(p.m) < 0)
    assert isinstance(to_meshio(data), meshio.Mesh)


def test_bad_format_and_bad_json_are_invalid_input(tmp_path, data):
    with pytest.raises(InvalidInputError, match="unknown export format"):
        export(data, tmp_path, ["vtk2"])
    (tmp_path / "other.json").write_text('{"a": 1}')
    with pytest.raises(InvalidInputError, match="not a profile JSON"):
        read_profile_json(tmp_path / "other.json")


def test_missing_values_survive_json_as_nan(tmp_path, data):
    fields = data.profiles.as_dict()
    fields["T_star"] = fields["T_star"].copy()
    fields["T_star"][3] = np.nan
    path = export(ProfileData(Profiles(**fields), data.summary, data.scene), tmp_path, ["json"])["json"]
    assert np.isnan(read_profile_json(path).profiles.T_star[3])


@pytest.mark.parametrize("name", ["uniform_32.vtu", "chebyshev_100.msh", "graded_default.xdmf"])
def test_example_meshes_are_normalised_line_meshes(name):
    raw = meshio.read(MESHES / name)
    assert raw.points.shape[1] == 3 and raw.points[:, 0].min() == 0.0 and raw.points[:, 0].max() == 1.0
    mesh = read_mesh(MESHES / name)          # starts at m = 0: usable as it is, or scaled to M
    assert mesh.p[0].min() == 0.0 and mesh.p[0].max() == 1.0


def test_a_scene_solves_from_an_example_mesh(data):
    solution = solve(Scene(mesh=str(MESHES / "chebyshev_100.msh")))
    assert solution.T_max == pytest.approx(data.summary["T_max"], rel=1e-5)


def test_the_vtu_carries_units_scene_and_scalars_as_field_data(tmp_path, data):
    import json
    back = meshio.read(export(data, tmp_path, ["vtu"])["vtu"])
    units = json.loads(bytes(back.field_data["units"]))
    assert units["T"].startswith("g d") and units["T_base"].startswith("g d")
    assert units["m"].startswith("d (overburden: the solid volume per unit area") and units["M"].startswith("d (")
    assert json.loads(bytes(back.field_data["scene"])) == data.scene
    for name in ("T_base", "T_max", "flow_rate", "h", "e_n", "beta"):
        assert back.field_data[name].tolist() == [data.summary.get(name, data.scene.get(name))]


def test_the_overburden_is_a_solid_volume_per_area():
    """P = c m with c = 6 cos(theta)/pi: P/(m cos theta) = 6/pi, the solid's density (a particle of mass 1
    has volume pi/6), so m = int phi dy is a volume per area (d) and the mass per area is (6/pi) m."""
    from scipy.integrate import trapezoid

    from fem_chute.results import SCALARS
    solution = solve(Scene())
    p = solution.profiles
    inside = p.m > 0
    np.testing.assert_allclose(p.pressure[inside] / (p.m[inside] * np.cos(np.radians(solution.theta_deg))),
                               6 / np.pi, rtol=1e-12)
    units = {q.name: q for q in (*PROFILE_FIELDS, *SCALARS)}
    assert units["m"].unit == units["M"].unit == "d" and "(6/pi)" in units["M"].meaning
    assert solution.M == pytest.approx(trapezoid(p.phi, p.y) + p.m[-1], rel=1e-4)   # int phi dy (+ m above the samples)
