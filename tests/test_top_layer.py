"""The top boundary layer (5.5) in w = s^(1/2) psi: the constant C, convergence, the fit (5.10)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fem_chute.errors import InvalidInputError
from fem_chute.physics.asymptotics import paper_top_polynomial, top_layer_far_field
from fem_chute.solvers.top_layer import convergence_study, solve_top_layer, top_layer

#: the regular solution's w(0), to the 12 digits claimed (see test_C_converges_geometrically_in_N_and_L)
C_REFERENCE = 0.742149472920


def test_C_converges_geometrically_in_N_and_L():
    study = convergence_study(degrees=(16, 24, 32, 64), lengths=(8.0, 10.0, 14.0))
    d = study["degree_differences"]
    assert d[16] > 1e-10 and d[24] < 1e-2 * d[16] and d[32] < 1e-13   # geometric in N
    assert study["length_differences"][8.0] < 1e-10                     # ~ e^(-2 sqrt2 L)
    assert study["length_differences"][10.0] < 1e-13
    assert abs(study["C"] - C_REFERENCE) < 1e-12


def test_collocated_solution_satisfies_55_and_its_conditions():
    sol = top_layer()
    s = np.linspace(0.0, sol.length, 1201)
    h = 1e-3
    w = sol.w(s)
    inner = s[2:-2]
    wp = (sol.w(inner + h) - sol.w(inner - h)) / (2 * h)
    wpp = (sol.w(inner + h) - 2 * sol.w(inner) + sol.w(inner - h)) / h**2
    residual = inner * wpp + wp + inner * sol.w(inner) - sol.w(inner) ** 3   # (s w')' + s w - w^3
    assert np.max(np.abs(residual)) < 2e-6     # O(h^2) differencing
    dw0 = (-3 * w[0] + 4 * sol.w(np.array([h]))[0] - sol.w(np.array([2 * h]))[0]) / (2 * h)
    assert dw0 == pytest.approx(sol.C**3, rel=1e-5)                        # regular top w'(0) = C^3
    far = np.array([sol.length, 20.0, 40.0])
    assert np.allclose(sol.w(far), top_layer_far_field(far)[0], rtol=1e-10, atol=0)


def test_C_is_the_separatrix_by_independent_shooting():
    """Shooting from the series w = C + C^3 s + (3C^5 - C) s^2/4: C(1 - 1e-9) turns down below
    s^(1/2), C(1 + 1e-9) blows up -- so the collocated C is right to 1e-9 independently."""
    def final(C):
        s0 = 1e-3
        w0, dw0 = C + C**3 * s0 + (3 * C**5 - C) / 4 * s0**2, C**3 + (3 * C**5 - C) / 2 * s0
        blow = lambda s, y: y[0] - 3.0 * np.sqrt(s) - 3.0
        blow.terminal = True
        sol = solve_ivp(lambda s, y: [y[1], -y[1] / s - y[0] + y[0] ** 3 / s], (s0, 12.0), [w0, dw0],
                        method="DOP853", rtol=1e-13, atol=1e-15, events=blow)
        return np.inf if sol.status == 1 else sol.y[0, -1] - np.sqrt(12.0)

    C = top_layer().C
    assert final(C * (1 - 1e-9)) < 0 < final(C * (1 + 1e-9))


def test_printed_polynomial_510_error():
    """(5.10) claims +-0.5 % on 0 <= s <= 5; it is within 0.06 %, its error is dominated by its
    constant 0.742498 (vs C = 0.742150, +4.7e-4 relative); beyond s = 1 it is within 1e-4."""
    sol = top_layer()
    s = np.linspace(0.0, 5.0, 5001)
    error = paper_top_polynomial(s) / sol.w(s) - 1.0
    assert np.max(np.abs(error)) == pytest.approx(5.886e-4, abs=2e-6)
    assert 0.15 < s[np.argmax(np.abs(error))] < 0.18
    assert error[0] == pytest.approx(0.742498 / C_REFERENCE - 1.0, rel=1e-9)
    assert np.max(np.abs(error[s >= 1.0])) < 1e-4


def test_bad_truncation_raises():
    with pytest.raises(InvalidInputError):
        solve_top_layer(length=2.0)
    with pytest.raises(InvalidInputError):
        solve_top_layer(degree=4)
    with pytest.raises(InvalidInputError):
        top_layer().w(np.array([-1.0]))
