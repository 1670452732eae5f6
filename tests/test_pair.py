"""Pair distribution functions (2.6), (2.7): values, inverses, derivatives, plug-in protocol, and a
pair function as plain data in scenes, files and sweeps."""

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.optimize import brentq

from fem_chute.physics.bulk import bulk_state
from fem_chute.physics.material import Material
from fem_chute.physics.pair import CarnahanStarling, PairFunction, Torquato

from conftest import central_difference

PHI = np.linspace(0.05, 0.635, 60)


@pytest.mark.parametrize("pair", [Torquato(), CarnahanStarling()], ids=lambda p: p.name)
def test_inverse_round_trip_and_bracketed_inverse(pair):
    chi = pair.chi(PHI)
    assert np.allclose(pair.phi(chi), PHI, rtol=0, atol=1e-14)
    for phi, c in zip(PHI[::7], chi[::7]):
        bracketed = brentq(lambda p: float(pair.chi(p)) - c, 0.0, pair.phi_c * (1 - 1e-12), xtol=1e-15)
        assert abs(bracketed - phi) < 1e-13


@pytest.mark.parametrize("pair", [Torquato(), CarnahanStarling()], ids=lambda p: p.name)
def test_derivatives_match_central_differences(pair):
    h = 1e-4 * np.minimum(PHI, pair.phi_c - PHI)
    fd = central_difference(pair.chi, PHI, h)
    assert np.max(np.abs(fd / pair.dchi_dphi(PHI) - 1)) < 1e-7
    chi = pair.chi(PHI)
    hc = 1e-4 * (chi - pair.chi_0)
    fd_inv = central_difference(pair.phi, chi, hc)
    assert np.max(np.abs(fd_inv / pair.dphi_dchi(chi) - 1)) < 1e-7


def test_torquato_closed_form_and_continuity_with_carnahan_starling_at_freezing():
    t, cs = Torquato(), CarnahanStarling()
    assert t.chi(0.49) == pytest.approx(cs.chi(0.49), rel=1e-14)
    # c_T = chi_f (phi_c - phi_f); the paper's phi_o = 0.6 gives chi_o = 21.34 (Fig. 10)
    assert t.chi(0.6) == pytest.approx(21.34, abs=0.005)
    assert t.phi(t.chi(0.3)) == pytest.approx(0.3, abs=1e-15)
    assert t.chi_0 == pytest.approx(t.chi(0.0))


class MaAhmadi:
    """A user's pair function (Ma & Ahmadi 1986), written only against the protocol."""

    name = "ma-ahmadi"
    phi_c = 0.64356
    chi_0 = 1.0

    def chi(self, phi):
        phi = np.asarray(phi, dtype=float)
        return (1 + 2.5 * phi + 4.5904 * phi**2 + 4.515439 * phi**3) / (1 - (phi / self.phi_c) ** 3) ** 0.67802

    def dchi_dphi(self, phi):
        phi = np.asarray(phi, dtype=float)
        num = 1 + 2.5 * phi + 4.5904 * phi**2 + 4.515439 * phi**3
        dnum = 2.5 + 2 * 4.5904 * phi + 3 * 4.515439 * phi**2
        base = 1 - (phi / self.phi_c) ** 3
        dbase = -3 * phi**2 / self.phi_c**3
        return dnum / base**0.67802 - 0.67802 * num * dbase / base**1.67802

    def phi(self, chi):
        return np.vectorize(lambda c: brentq(lambda p: float(self.chi(p)) - c, 0.0, self.phi_c * (1 - 1e-14),
                                             xtol=1e-16))(chi)

    def dphi_dchi(self, chi):
        return 1.0 / self.dchi_dphi(self.phi(chi))


def test_a_user_pair_function_plugs_in_without_touching_the_solver():
    pair = MaAhmadi()
    assert isinstance(pair, PairFunction)
    state = bulk_state(Material("partially-rough", 0.7, 1.0, pair), phi_o=0.6)
    assert 0 < state.theta_deg < 45 and state.chi_o == pytest.approx(float(pair.chi(0.6)))


# --- a pair function in scenes, files, sweeps and reports ------------------------------------------------------

def test_a_reparametrised_torquato_round_trips_and_is_reported_with_its_parameters(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    from fem_chute.io.scenefile import read_scene_file, write_scene_file
    from fem_chute.physics.pair import pair_label
    from fem_chute.scene import Scene
    from fem_chute.sweep import hstop_record, sweep

    scene = Scene(pair=Torquato(phi_c=0.66), h=200.0)
    assert scene.to_dict()["pair"] == {"name": "torquato", "phi_c": 0.66}
    assert Scene.from_dict(scene.to_dict()) == scene and Scene(pair={"name": "torquato", "phi_c": 0.66}, h=200.0) == scene
    assert Scene(pair=Torquato()).to_dict()["pair"] == "torquato" and Scene(pair=Torquato()) == Scene()
    assert scene.material.describe()["pair"] == {"name": "torquato", "phi_c": 0.66}
    assert pair_label(scene.material.pair) == "torquato(phi_c=0.66)"
    path = write_scene_file(tmp_path / "s.toml", scene)
    assert read_scene_file(path).scene == scene
    with ThreadPoolExecutor(2) as pool:
        result = sweep(scene, [{"h": 150.0}, {"h": 200.0}], executor=pool)
    assert result.counts() == {"flowing": 2}
    assert result.records[1]["chi_o"] == pytest.approx(float(Torquato(phi_c=0.66).chi(0.6)), rel=1e-12)
    record = hstop_record(scene)          # the continuation solves the re-parametrised material too
    assert record["pair"] == "torquato(phi_c=0.66)"
    assert record["h_stop"] == pytest.approx(record["closed_form"], rel=1e-8)
    assert record["h_stop"] != pytest.approx(hstop_record(Scene())["h_stop"], rel=1e-3)


@dataclass(frozen=True)
class Shifted:
    """A user's pair function as a frozen dataclass: Torquato's form with its own constant."""

    name: str = "shifted"
    phi_c: float = 0.64
    c: float = 0.9
    chi_0 = property(lambda self: self.c / self.phi_c)

    def chi(self, phi):
        return self.c / (self.phi_c - np.asarray(phi, dtype=float))

    def dchi_dphi(self, phi):
        return self.c / (self.phi_c - np.asarray(phi, dtype=float)) ** 2

    def phi(self, chi):
        return self.phi_c - self.c / np.asarray(chi, dtype=float)

    def dphi_dchi(self, chi):
        return self.c / np.asarray(chi, dtype=float) ** 2


def test_a_user_pair_function_round_trips_in_process_and_registered_through_files(tmp_path, monkeypatch):
    from concurrent.futures import ThreadPoolExecutor

    from fem_chute.errors import InvalidInputError
    from fem_chute.io.jsonio import dumps
    from fem_chute.io.scenefile import read_scene_file, write_scene_file
    from fem_chute.physics import pair as pairs
    from fem_chute.scene import Scene
    from fem_chute.sweep import sweep

    for user in (Shifted(c=0.95), MaAhmadi()):         # a dataclass and a plain class, unregistered
        scene = Scene(pair=user, h=200.0)
        assert Scene.from_dict(scene.to_dict()) == scene and scene.to_dict()["pair"] is user
        assert scene.material.describe()["pair"] == user.name and user.name in dumps(scene.to_dict())
        with pytest.raises(InvalidInputError, match="register_pair"):
            write_scene_file(tmp_path / "s.toml", scene)
    with ThreadPoolExecutor(1) as pool:
        assert sweep(Scene(pair=Shifted(c=0.95), h=200.0), [{"h": 200.0}], executor=pool).counts() == {"flowing": 1}
    monkeypatch.setattr(pairs, "PAIR_FAMILIES", dict(pairs.PAIR_FAMILIES))
    monkeypatch.setattr(pairs, "PAIR_FUNCTIONS", dict(pairs.PAIR_FUNCTIONS))
    pairs.register_pair(Shifted)
    scene = Scene(pair=Shifted(c=0.95))
    assert scene.to_dict()["pair"] == {"name": "shifted", "c": 0.95}
    assert read_scene_file(write_scene_file(tmp_path / "s.toml", scene)).scene == scene


@pytest.mark.parametrize("spec, message", [
    ({"name": "torquato", "phi_cc": 0.6}, r"unknown parameter\(s\) \['phi_cc'\]"),
    ({"name": "nobody"}, "a pair table needs name"),
    ({"name": "torquato", "phi_f": 0.7}, "needs phi_f < phi_c"),
    ({"name": "torquato", "phi_c": 1.2}, "phi_c = 1.2 is outside"),
])
def test_bad_pair_tables_are_invalid_input(spec, message):
    from fem_chute.errors import InvalidInputError
    from fem_chute.scene import Scene
    with pytest.raises(InvalidInputError, match=message):
        Scene(pair=spec)
