"""Table 1 coefficients, the expansion (3.12), the dense limit (4.14) and the local rheology (3.6)."""

import numpy as np
import pytest

from fem_chute.errors import InvalidInputError, StressRatioUnattainable
from fem_chute.physics.bulk import dense_limit, inclination
from fem_chute.physics.constitutive import rheology, stress_ratio_root
from fem_chute.physics.material import Material

from conftest import central_difference

PHI = np.linspace(0.05, 0.635, 40)


def table_1(model, phi, chi, eps2, a_t):
    """Table 1 typed directly from the paper, independently of the Laurent form."""
    p = (6 * phi / np.pi) * (1 + 2 * (2 - eps2) * phi * chi)
    if model == "rough":
        return dict(p=p, mu=0.195 / chi + 0.892 * phi + 3.112 * phi**2 * chi,
                    D=144 / np.pi**1.5 * phi**2 * chi * (1 + a_t),
                    K=1.014 / chi + 5.015 * phi + 19.27 * phi**2 * chi,
                    B=0.04094 / chi + 0.00433 / (phi * chi**2) - 0.191 * phi - 1.05 * phi**2 * chi)
    return dict(p=p, mu=0.196 / chi + 0.713 * phi + 2.464 * phi**2 * chi,
                D=144 / np.pi**1.5 * phi**2 * chi * (1 + a_t / 4),
                K=0.719 / chi + 3.781 * phi + 12.426 * phi**2 * chi,
                B=0.09601 / chi + 0.00292 / (chi**2 * phi) - 0.01752 * phi - 1.43367 * phi**2 * chi)


def test_expansion_312_reproduces_table_1(material):
    chi = material.pair.chi(PHI)
    expected = table_1(material.model.name, PHI, chi, material.eps2, material.a_t)
    for name, value in expected.items():
        assert np.allclose(material.coefficient(name)(PHI, chi), value, rtol=1e-14, atol=0), name


def _relative_error(analytic, fd):
    return np.max(np.abs(analytic - fd) / np.maximum(np.abs(analytic), 1e-12))


@pytest.mark.parametrize("field", ["p", "mu", "D", "K", "B", "G", "F", "S", "Q"])
def test_rheology_derivatives_match_central_differences(material, field):
    t = np.tan(np.radians(20.0))
    pair = material.pair
    h_phi = 1e-4 * np.minimum(PHI, material.pair.phi_c - PHI)

    def by_phi(phi):
        return getattr(rheology(material, t, phi=phi), field).val

    analytic_phi = getattr(rheology(material, t, phi=PHI), field).der
    assert _relative_error(analytic_phi, central_difference(by_phi, PHI, h_phi)) < 1e-7

    chi = pair.chi(PHI)
    h_chi = 1e-4 * (chi - pair.chi_0)

    def by_chi(c):
        return getattr(rheology(material, t, chi=c), field).val

    analytic_chi = getattr(rheology(material, t, chi=chi), field).der
    assert _relative_error(analytic_chi, central_difference(by_chi, chi, h_chi)) < 1e-7


def test_stress_ratio_root_solves_36_and_tends_to_the_newtonian_root():
    mu, p, t = 2.0, 30.0, 0.37
    for B in (-0.2, -0.05, 0.0, 0.5):
        G = stress_ratio_root(mu, p, B, t)
        assert mu * G / (p - B * G**2) == pytest.approx(t, rel=1e-14)
    assert stress_ratio_root(mu, p, -1e-12, t) == pytest.approx(p * t / mu, rel=1e-10)
    with pytest.raises(StressRatioUnattainable, match="no real root"):
        stress_ratio_root(mu, p, -1.0, t)


def test_dense_limit_coefficients_are_the_chi_to_infinity_limit(material):
    chi = 1e9
    phi = float(material.pair.phi(chi))
    limit = dense_limit(material, 0.3, phi)
    for name in ("p", "mu", "D", "K", "B"):
        assert material.coefficient(name)(phi, chi) / chi == pytest.approx(getattr(limit, f"{name}_c"), rel=1e-8)


def test_material_validation_names_the_value_and_the_range():
    with pytest.raises(InvalidInputError, match=r"e_n = 1.0 is outside the valid range \(0, 1\)"):
        Material("rough", 1.0, 0.5)
    with pytest.raises(InvalidInputError, match=r"e_t = 1.5 is outside the valid range \[-1, 1\]"):
        Material("rough", 0.5, 1.5)
    with pytest.raises(InvalidInputError, match="finite"):
        Material("rough", float("nan"), 0.5)
    with pytest.raises(InvalidInputError, match="real number"):
        Material("rough", "0.5", 0.5)
    with pytest.raises(InvalidInputError, match="unknown particle model"):
        Material("smooth", 0.5, 0.5)
    with pytest.raises(InvalidInputError, match="unknown pair function"):
        Material("rough", 0.5, 0.5, "percus-yevick")
    m = Material("rough", 0.5, 1.0)
    for bad in (0.0, 0.64, -0.1, 0.7):
        with pytest.raises(InvalidInputError, match=r"phi_o = .* outside the valid range \(0, 0.64\)"):
            inclination(m, bad)
    with pytest.raises(Exception):
        m.e_n = 0.3  # immutable
