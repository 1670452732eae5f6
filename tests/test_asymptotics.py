"""Asymptotic formulas of sections 3-6 checked by substitution, and the errata they expose.

Scene with separated scales: partially rough, e_n = 0.7, e_t = 1, Torquato, phi_o = 0.6
(chi_o = 21.3, delta = 1.83 d, bottom layer delta/(sqrt2 alpha) = 4.6 d).
"""

import numpy as np
import pytest

from conftest import central_difference
from fem_chute.errors import BeyondFold, InvalidInputError
from fem_chute.physics import asymptotics as asy
from fem_chute.physics.bulk import bulk_density_correction, bulk_state
from fem_chute.physics.constitutive import rheology
from fem_chute.scene import Scene
from fem_chute.solvers.layer import solve
from fem_chute.solvers.top_layer import top_layer


@pytest.fixture(scope="module")
def state(request):
    from fem_chute.physics.material import Material
    material = Material("partially-rough", 0.7, 1.0, "torquato")
    return material, bulk_state(material, phi_o=0.6)


# -- bottom layer, dense limit (4.23)-(4.29) ----------------------------------------------------------
def _residual_423(psi_of_y, state, y):
    """psi'' - alpha^2 (psi^3 - psi) in y_dagger, relative to alpha^2 |psi^3 - psi|."""
    h = 1e-3
    psi = psi_of_y(y)
    second = state.delta**2 * (psi_of_y(y + h) - 2 * psi + psi_of_y(y - h)) / h**2
    rhs = state.alpha**2 * (psi**3 - psi)
    return np.max(np.abs(second - rhs)) / np.max(np.abs(rhs))


def test_corrected_424_solves_423_and_the_printed_does_not(state):
    """Erratum: the tanh of (4.24) grows like sqrt(2) alpha y_dagger, not alpha y_dagger."""
    _, st = state
    y = np.linspace(0.5, 30.0, 200)
    assert _residual_423(lambda x: asy.bottom_layer_psi(st, 1.0, x), st, y) < 1e-5
    assert _residual_423(lambda x: asy.paper_bottom_layer_psi(st, 1.0, x), st, y) == pytest.approx(0.5, abs=0.01)


@pytest.mark.parametrize("beta", [3.0, 1.0, -0.5])
def test_corrected_429_satisfies_the_robin_condition(state, beta):
    _, st = state
    T = lambda y: asy.bottom_layer_psi(st, beta, y) ** 2          # (4.25): T proportional to psi^2
    h = 1e-4
    dT = (-3 * T(0.0) + 4 * T(h) - T(2 * h)) / (2 * h)
    assert dT == pytest.approx(beta * T(0.0), rel=1e-6)
    assert -1 < asy.bottom_layer_constant(st, beta) < 1


def test_429_root_in_minus_one_one_is_the_plus_sign_for_both_signs_of_beta(state):
    """Erratum: (4.29) prescribes the - sign for beta < 0, but that root of (4.28) has |c| > 1
    (psi would vanish inside the layer); the + root lies in (-1, 1) for either sign."""
    _, st = state
    a = np.sqrt(2.0) * st.alpha                     # corrected (4.28): beta delta c^2 + 4 a c - beta delta = 0
    for beta in (1.0, -0.3):
        bd = beta * st.delta
        plus, minus = ((-2 * a + sgn * np.sqrt(4 * a * a + bd * bd)) / bd for sgn in (1, -1))
        assert abs(plus) < 1 < abs(minus)
        assert plus == pytest.approx(asy.bottom_layer_constant(st, beta), rel=1e-12)


def test_dense_inner_quadrature_reproduces_corrected_424_429(state):
    """The first-integral solution of (4.22) (no closed form used) is the corrected tanh."""
    _, st = state
    y = np.linspace(0.0, 40.0, 41)
    for beta in (1.0, -0.3):
        chi = asy.dense_inner_equation(st).profile(beta, y)
        assert np.max(np.abs((chi / st.chi_o) ** -0.5 - asy.bottom_layer_psi(st, beta, y))) < 1e-10


def test_bottom_composite_426_matches_the_inner_and_the_bulk(state):
    """Erratum: the printed (4.26) has p_c where (4.25) has p_c - B_c G_c^2; with it the composite
    would miss the bulk (3.14) by a factor F_c/p_c = 1.76 here."""
    _, st = state
    M = 300.0
    c_g = 6 * np.cos(st.theta) / np.pi
    base = asy.bottom_composite_temperature(st, 1.0, M, M)
    assert base == pytest.approx(c_g * M / st.F * asy.bottom_layer_psi(st, 1.0, 0.0) ** 2, rel=1e-12)
    m = 0.5 * M
    assert asy.bottom_composite_temperature(st, 1.0, M, m) == pytest.approx(c_g * m / st.F, rel=1e-12)
    dense = st.dense
    assert dense.F_c / dense.p_c == pytest.approx(1.7585, abs=1e-3)
    assert dense.F_c * st.chi_o / st.F == pytest.approx(1.0, abs=0.05)   # F_o = F_c chi_o (1 + O(1/chi_o))


# -- the inner equation (4.5)-(4.13) --------------------------------------------------------------------
def test_inner_decay_rate_is_H_and_its_dense_limit(state):
    material, st = state
    assert asy.inner_equation(material, st).kappa ** 2 == pytest.approx(st.H, rel=1e-12)
    assert asy.dense_inner_equation(st).kappa ** 2 == pytest.approx(2 * st.alpha**2, rel=1e-12)


def test_inner_forcing_47_vanishes_at_phi_o_with_slope_H(state):
    material, st = state
    assert abs(asy.inner_forcing(material, st.tan_theta, st.phi_o)) < 1e-12
    slope = central_difference(lambda p: asy.inner_forcing(material, st.tan_theta, p), st.phi_o, 1e-4)
    assert slope == pytest.approx(st.H, rel=1e-8)


def test_inner_layer_decays_as_exp_minus_sqrt_H_y(state):
    """Erratum: (4.13) prints exp(-sqrt(H y_dagger)); the solution of (4.5) decays like
    exp(-H^(1/2) y_dagger): log(chi - chi_o) is linear in y_dagger with slope -H^(1/2)."""
    material, st = state
    y_dagger = np.array([20.0, 25.0, 30.0])
    chi = asy.inner_equation(material, st).profile(1.0, y_dagger * st.delta)
    logs = np.log(chi - st.chi_o)
    slopes = np.diff(logs) / np.diff(y_dagger)
    assert slopes == pytest.approx([-np.sqrt(st.H)] * 2, rel=2e-3)
    assert abs(slopes[1] - slopes[0]) < 1e-3 * np.sqrt(st.H)


def test_inner_solution_satisfies_45_46_and_the_robin_condition(state):
    """The first-integral solution solves the conservative form (4.5), the expanded (4.6) with E and
    F of (4.7) (second derivatives by differences here only), and chi' = -beta delta F/F_chi at the base."""
    material, st = state
    eq = asy.inner_equation(material, st)
    beta, h = 1.0, 2e-3
    y = np.linspace(1.0, 15.0, 15)
    pts = np.concatenate([y - 2 * h, y - h, y, y + h, y + 2 * h])
    chi = eq.profile(beta, pts).reshape(5, -1)
    t = st.delta
    d1 = (chi[0] - 8 * chi[1] + 8 * chi[3] - chi[4]) / (12 * h) * t            # d/dy_dagger
    d2 = (-chi[0] + 16 * chi[1] - 30 * chi[2] + 16 * chi[3] - chi[4]) / (12 * h**2) * t**2
    a, b, _ = eq.terms(chi[2])
    a_chi = central_difference(lambda c: eq.terms(c)[0], chi[2], 1e-4 * chi[2])
    conservative = a * d2 + a_chi * d1**2 - b.val                              # (a chi')' - b
    assert np.max(np.abs(conservative)) < 1e-6 * np.max(np.abs(b.val))
    # (4.6): phi'' + E phi'^2 = F(phi),  E = (log(F' K/F^(5/2)))'
    pair = material.pair
    phi, dphi = pair.phi(chi[2]), pair.dphi_dchi(chi[2])
    d2phi_dchi2 = central_difference(pair.dphi_dchi, chi[2], 1e-4 * chi[2])
    phi1, phi2 = dphi * d1, dphi * d2 + d2phi_dchi2 * d1**2

    def log_a_phi(p):
        r = rheology(material, st.tan_theta, phi=p)
        return np.log(r.F.der * r.K.val / r.F.val**2.5)

    E = central_difference(log_a_phi, phi, 1e-6)
    forcing = asy.inner_forcing(material, st.tan_theta, phi)
    assert np.max(np.abs(phi2 + E * phi1**2 - forcing)) < 1e-5 * np.max(np.abs(forcing))
    # base condition
    c0 = eq.profile(beta, np.array([0.0, h, 2 * h]))
    slope = (-3 * c0[0] + 4 * c0[1] - c0[2]) / (2 * h) * t
    assert slope == pytest.approx(-beta * st.delta * eq.terms(c0[:1])[2][0], rel=1e-5)


def test_linearised_413_is_the_weak_base_limit(state):
    """(4.11)-(4.13) with the linearised Robin condition: error O(beta) relative to the layer."""
    material, st = state
    eq = asy.inner_equation(material, st)
    y = np.linspace(0.0, 30.0, 31)
    errors = []
    for beta in (1e-2, 1e-3):
        exact, linear = eq.profile(beta, y), eq.linearised_profile(beta, y)
        errors.append(np.max(np.abs(exact - linear)) / np.max(np.abs(linear - st.chi_o)))
    assert errors[0] < 0.05
    assert errors[0] / errors[1] == pytest.approx(10.0, rel=0.1)


def test_strongly_energising_base_has_no_inner_layer(state):
    material, st = state
    with pytest.raises(BeyondFold):
        asy.inner_equation(material, st).base_value(-1.0)
    assert asy.dense_inner_equation(st).base_value(-1.0) < st.chi_o     # the dense limit always has one


def test_416_sign_Q_is_R_c_times_1_over_chi_o_minus_1_over_chi(state):
    """Erratum 3: near the bulk Q = R_c (1/chi_o - 1/chi) + O(dchi^2), the sign of (4.17)/(4.22)."""
    material, st = state
    for step in (1e-2, 1e-3):
        chi = st.chi_o * (1 + step)
        Q = float(rheology(material, st.tan_theta, chi=np.array([chi])).Q.val[0])
        model = st.R_c * (1 / st.chi_o - 1 / chi)
        assert Q == pytest.approx(model, rel=5 * step)


def test_434_needs_the_derivative_of_the_normal_stress(state):
    """Erratum: (4.34) prints F D/(F K) dQ/dphi; with F' in the denominator it is (4.12)/(4.19)."""
    material, st = state
    r = rheology(material, st.tan_theta, phi=st.phi_o)
    printed = float(r.F.val * r.D.val / (r.F.val * r.K.val) * r.Q.der)
    corrected = float(r.F.val * r.D.val / (r.F.der * r.K.val) * r.Q.der)
    assert corrected == pytest.approx(st.H, rel=1e-12)
    assert printed / corrected == pytest.approx(float(r.F.der / r.F.val))


# -- bulk correction (3.17) -------------------------------------------------------------------------
def test_bulk_correction_317_by_substitution(state):
    """phi = phi_o + (delta/h)^2 phi^(2), T = c m/F(phi): the energy residual in m drops from the
    size of the conduction term to O(m^-2) relative to it."""
    material, st = state
    c = 6 * np.cos(st.theta) / np.pi

    def residual(m, corrected):
        def fields(mm):
            Y = mm / st.phi_o
            phi = st.phi_o + (bulk_density_correction(material, st, Y) if corrected else 0.0)
            dphi = -2 * bulk_density_correction(material, st, Y) / mm if corrected else 0.0
            r = rheology(material, st.tan_theta, phi=phi)
            T = c * mm / r.F.val
            dT = c / r.F.val - c * mm * r.F.der * dphi / r.F.val**2
            return r, T, dT

        def flux(mm):
            r, T, dT = fields(mm)
            return r.K.val * r.phi.val * np.sqrt(T) * dT

        conduction = central_difference(flux, m, 0.02 * m)
        r, T, _ = fields(m)
        return abs(conduction + r.S.val * T**1.5 / r.phi.val) / abs(conduction)

    assert residual(100.0, False) == pytest.approx(1.0, rel=1e-6)
    ratios = [residual(m, True) for m in (100.0, 200.0, 400.0)]
    assert ratios[0] < 2e-3
    exponents = np.log(np.array(ratios[:-1]) / ratios[1:]) / np.log(2.0)
    assert exponents == pytest.approx([2.0, 2.0], abs=0.05)


def test_top_far_field_a1_is_the_dense_limit_of_the_bulk_correction():
    """psi ~ 1 + 1/(8 s^2): chi = chi_o (1 - 1/(4 s^2)) is (3.17) with dense coefficients; the full
    (3.17) approaches it at O(1/chi_o)."""
    from fem_chute.physics.material import Material
    material = Material("partially-rough", 0.7, 1.0, "torquato")
    a = asy.top_layer_far_field_coefficients(3)
    assert list(a) == [1.0, 1.0 / 8.0, 15.0 / 128.0]
    gaps = []
    for phi_o in (0.6, 0.63, 0.638):
        st = bulk_state(material, phi_o=phi_o)
        Y = 1000.0
        s = st.alpha * Y / st.delta
        dchi_top = -2.0 * a[1] * st.chi_o / s**2
        dchi_dense = -st.dense.K_c * st.chi_o**2 * st.delta**2 / (2 * st.R_c * st.dense.D_c * Y**2)
        assert dchi_top == pytest.approx(dchi_dense, rel=1e-12)
        dchi_full = material.pair.dchi_dphi(phi_o) * bulk_density_correction(material, st, Y)
        gaps.append((abs(dchi_full / dchi_dense - 1.0), st.chi_o))
    assert gaps[0][0] > gaps[1][0] > gaps[2][0]
    assert gaps[2][0] * gaps[2][1] == pytest.approx(gaps[1][0] * gaps[1][1], rel=0.1)   # O(1/chi_o)


# -- top layer (5.4)-(5.13) ---------------------------------------------------------------------------
def _operator_55(psi, dpsi, d2psi, s):
    """psi'' + 2 psi'/s + psi/(4 s^2) - (psi^3 - psi) in s = alpha Y_dagger."""
    return d2psi + 2 * dpsi / s + psi / (4 * s**2) - (psi**3 - psi)


def test_far_field_series_solves_55_to_its_truncation_order():
    a = asy.top_layer_far_field_coefficients(6)
    for n in (3, 5):
        k = np.arange(n)
        res = []
        for s in (20.0, 40.0):
            psi = np.sum(a[:n] * s ** (-2.0 * k))
            dpsi = np.sum(-2 * k * a[:n] * s ** (-2.0 * k - 1))
            d2psi = np.sum(2 * k * (2 * k + 1) * a[:n] * s ** (-2.0 * k - 2))
            res.append(abs(_operator_55(psi, dpsi, d2psi, s)))
        assert np.log2(res[0] / res[1]) == pytest.approx(2 * n, abs=0.05)   # residual O(s^(-2n))


def test_singular_solution_58_sign():
    """Erratum: psi_3 = +-(1/(2s) - s/3 + ...); the printed + s/3 leaves an O(1/s) residual."""
    s = 1e-3
    for m, expected_small in ((-1.0 / 3.0, True), (1.0 / 3.0, False)):
        psi, dpsi, d2psi = 1 / (2 * s) + m * s, -1 / (2 * s**2) + m, 1 / s**3
        scaled = abs(_operator_55(psi, dpsi, d2psi, s)) * s          # the O(1/s) part, times s
        assert (scaled < 1e-5) == expected_small


def test_solutions_56_57_by_substitution():
    """(5.6) and (5.7) in w = s^(1/2) psi: residual of (s w')' + s w - w^3 vanishes as s -> 0;
    without the C^3 s term of (5.6) (w'(0) = 0) it tends to -C^3."""
    C, D = 0.74, 0.3

    def residual(w, dw, d2w, s):
        return dw + s * d2w + s * w - w**3

    for s in (1e-3, 1e-5):
        assert abs(residual(C + C**3 * s, C**3, 0.0, s)) < 5 * s
        L = np.log(s)
        p, dp, d2p = L**3 - 6 * L**2 + 18 * L - 24, 3 * L**2 - 12 * L + 18, 6 * L - 12
        w = D * L + D**3 * s * p
        dw = D / s + D**3 * (p + dp)
        d2w = -D / s**2 + D**3 * (dp + d2p) / s
        assert abs(residual(w, dw, d2w, s)) < 50 * s * abs(L) ** 3
    assert residual(C, 0.0, 0.0, 1e-6) == pytest.approx(-C**3, rel=1e-5)


def test_printed_512_violates_the_momentum_balance(state):
    """Erratum: with chi = chi_o/Psi^2, the momentum balance (5.1) chi T = a Y (5.2) needs
    T = a Y Psi^2/chi_o; the printed (5.12)/(5.13) divide by Psi^2, so chi T is not linear in Y."""
    _, st = state
    sol = top_layer()
    Y = np.linspace(0.5, 20.0, 40)
    s = st.alpha * Y / st.delta
    psi = sol.psi(s)
    chi = st.chi_o / psi**2
    a = 1.0
    corrected, printed = a * Y * psi**2 / st.chi_o, a * Y / (st.chi_o * psi**2)
    assert np.allclose(chi * corrected, a * Y, rtol=1e-13)
    assert np.max(np.abs(chi * printed / (a * Y) - 1.0)) > 0.9
    # and the corrected fields of the code: chi/chi_o = s/w^2, T finite at the top
    chi_code, T_code = asy.top_layer_fields(st, st.phi_o * Y, sol.w)
    assert np.allclose(chi_code, chi, rtol=1e-13)
    c_g = 6 * np.cos(st.theta) / np.pi
    assert np.allclose(chi_code * T_code, c_g * st.phi_o * Y * st.chi_o / st.F, rtol=1e-12)


def test_composite_513_limits(state):
    _, st = state
    k, c = 50.0, 0.3
    w = top_layer().w
    T = lambda Y: asy.composite_scaled_temperature(k, c, Y, w)
    assert T(0.0) == pytest.approx(top_layer().C ** 2 / k, rel=1e-12)          # finite at the top
    assert T(0.5) == pytest.approx(0.5, rel=1e-3)                               # bulk T* = 1 - y/h
    assert T(1.0) == pytest.approx(((1 - c) / (1 + c)) ** 2, abs=2e-4)          # bottom layer at the base
    M = 200.0
    T_dim = asy.composite_temperature(st, 1.0, M, np.array([0.3 * M]), w)
    # the top layer's algebraic tail w^2/s = 1 + 1/(4 s^2) + ... is the bulk correction: 1e-3 at s = 15
    assert T_dim[0] == pytest.approx(6 * np.cos(st.theta) / np.pi * 0.3 * M / st.F, rel=2e-3)


def test_62_sign_and_63_64_derivation(state):
    """Erratum: substituting chi = chi_o Y/(h v^2) into (6.2) gives (6.3) only with +R_c on the right
    (as in (5.3)-(5.4)); the printed -R_c gives the wrong sign of the v and v^3 terms. The identity
    LHS - RHS = 2 K_c (h/chi_o)^(1/2) Y (v'' + v'/Y + A (v - h v^3/Y)) holds for any v."""
    _, st = state
    dense, eps2, h = st.dense, 1.0 / st.delta**2, 40.0
    A = st.R_c * dense.D_c * eps2 / (2 * dense.K_c * st.chi_o)
    v = lambda Y: np.sqrt(Y / h) * (1 + 0.3 * np.sin(Y / 7.0))
    chi = lambda Y: st.chi_o * Y / (h * v(Y) ** 2)
    Y, dy = np.linspace(2.0, 38.0, 19), 1e-2

    def lhs(Yv):
        inner = lambda y: dense.K_c * np.sqrt(chi(y) * y) * central_difference(lambda z: z / chi(z), y, dy)
        return central_difference(inner, Yv, dy)

    def rhs(Yv, sign):
        return sign * st.R_c * dense.D_c * eps2 * Yv**1.5 / np.sqrt(chi(Yv)) * (1 / chi(Yv) - 1 / st.chi_o)

    d1 = central_difference(v, Y, dy)
    d2 = central_difference(lambda y: central_difference(v, y, dy), Y, dy)
    operator_63 = d2 + d1 / Y + A * (v(Y) - h * v(Y) ** 3 / Y)
    scale = 2 * dense.K_c * np.sqrt(h / st.chi_o) * Y
    assert np.allclose(lhs(Y) - rhs(Y, +1), scale * operator_63, rtol=0, atol=1e-7 * np.max(np.abs(lhs(Y))))
    assert not np.allclose(lhs(Y) - rhs(Y, -1), scale * operator_63, rtol=0, atol=1e-2 * np.max(np.abs(lhs(Y))))


def test_scaled_strain_rate_72_needs_G_o_in_the_numerator():
    """Erratum (7.2): gamma_dot* = (1 - y/h)^(1/2) in the bulk requires gamma_dot = gamma_dot* G_o
    (c M/F_o)^(1/2); the printed gamma_dot* / G (...)^(1/2) would give G_o^2 (1 - y/h)^(1/2)."""
    sol = solve(Scene(e_n=0.7, phi_o=0.6, h=200.0, beta=1.0, rtol=1e-6, order=3))
    P = sol.profiles
    bulk = (P.m > 0.3 * sol.M) & (P.m < 0.7 * sol.M)
    depth = P.m[bulk] / sol.M
    # up to the bulk correction: T = c m/F(phi_o + dphi), F'/F dphi ~ 3e-3 at m = 0.3 M here
    assert np.allclose(P.strain_rate_star[bulk], np.sqrt(depth), rtol=5e-3)
    assert np.allclose(P.T_star[bulk], depth, rtol=5e-3)
    c_g = 6 * np.cos(np.radians(sol.theta_deg)) / np.pi
    st = bulk_state(sol.scene.material, phi_o=0.6)
    printed = P.strain_rate[bulk] * st.G / np.sqrt(c_g * sol.M / st.F)
    assert np.allclose(printed / np.sqrt(depth), st.G**2, rtol=5e-3)


def test_invalid_inputs_raise(state):
    _, st = state
    with pytest.raises(InvalidInputError):
        asy.robin_constant(0.0, 1.0)
    with pytest.raises(InvalidInputError):
        asy.composite_scaled_temperature(-1.0, 0.1, 0.5)
    with pytest.raises(InvalidInputError):
        asy.top_layer_far_field(np.array([0.0]))
    with pytest.raises(InvalidInputError):
        asy.top_layer_fields(st, np.array([0.0]))
    with pytest.raises(InvalidInputError):
        asy.inner_equation(*state).profile(1.0, np.array([-1.0]))
