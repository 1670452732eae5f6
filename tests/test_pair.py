"""Pair distribution functions (2.6), (2.7): values, inverses, derivatives, plug-in protocol."""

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
