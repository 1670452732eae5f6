"""The solvers' assembly - the numpy tables (reference backend) and the compiled kernels - equals
scikit-fem's assembly of the same weak forms."""

import numpy as np
import pytest
import scipy.sparse as sp

from fem_chute.fem.condensed import CondensedLayerEquations
from fem_chute.fem.equations import LayerEquations, LayerParameters
from fem_chute.fem.forms import (assemble_with_scikit_fem, condensed_point_coefficients, energy_coefficient_change,
                                 energy_jacobian_T, energy_residual, momentum_jacobian_T, momentum_jacobian_chi,
                                 momentum_residual, point_coefficients)
from fem_chute.fem.mesh import layer_mesh
from fem_chute.fem.space import LayerSpace
from fem_chute.physics.bulk import bulk_state
from fem_chute.physics.material import Material

MATERIAL = Material("partially-rough", 0.7, 1.0)
TAN = bulk_state(MATERIAL, phi_o=0.6).tan_theta


def fields(order):
    space = LayerSpace(layer_mesh(np.linspace(0, 1, 11) ** 2), order)
    params = LayerParameters(MATERIAL, TAN, 30.0, 1.3)
    chi = space.interpolate_function(lambda x: 2.0 + 20.0 * x ** 0.5 + 5 * x**2)
    T = space.interpolate_function(lambda x: 0.05 + 0.6 * x * (1.2 - x))
    return space, params, chi, T


def at_quadrature(basis, dofs):
    field = basis.interpolate(dofs)
    return np.asarray(field), field.grad[0]


@pytest.mark.parametrize("backend", ["reference", "compiled"])
@pytest.mark.parametrize("order", [1, 2, 4])
def test_mixed_form_assembles_like_scikit_fem(order, backend):
    space, p, chi, T = fields(order)
    eq = LayerEquations(space, p, backend=backend)
    x = np.concatenate([chi, T])
    basis = space.basis
    chi_q, _ = at_quadrature(basis, chi)
    T_q, dT_q = at_quadrature(basis, T)
    pc = point_coefficients(MATERIAL, TAN, chi_q, T_q)
    load = p.c * p.mass * basis.mapping.F(basis.X)[0]
    i, N = space.base_dof, space.N
    base = point_coefficients(MATERIAL, TAN, chi[i:i + 1], T[i:i + 1])
    r_mom = assemble_with_scikit_fem(basis, momentum_residual(pc.F, T_q, load, 0.0))
    r_en = assemble_with_scikit_fem(basis, energy_residual(pc.a, pc.b, dT_q, p.mass, 0.0))
    r_en[i] += p.beta / p.mass * base.K[0] * T[i] ** 1.5
    r, J = eq.linearize(x)
    assert np.allclose(r, np.concatenate([r_mom, r_en]), rtol=0, atol=1e-13 * np.abs(r).max())
    blocks = [[assemble_with_scikit_fem(basis, momentum_jacobian_chi(pc.F_chi, T_q)),
               assemble_with_scikit_fem(basis, momentum_jacobian_T(pc.F))],
              [assemble_with_scikit_fem(basis, energy_coefficient_change(pc.a_chi, pc.b_chi, dT_q, p.mass)),
               assemble_with_scikit_fem(basis, energy_jacobian_T(pc.a, pc.a_T, pc.b_T, dT_q, p.mass))]]
    J_ref = sp.bmat(blocks).tolil()
    J_ref[N + i, i] += p.beta / p.mass * base.K_chi[0] * T[i] ** 1.5
    J_ref[N + i, N + i] += p.beta / p.mass * base.K[0] * 1.5 * T[i] ** 0.5
    difference = abs(J.tocsc() - J_ref.tocsc()).max()
    assert difference <= 1e-12 * abs(J.tocsc()).max()


@pytest.mark.parametrize("backend", ["reference", "compiled"])
@pytest.mark.parametrize("order", [2, 3])
def test_condensed_form_assembles_like_scikit_fem(order, backend):
    space, p, _, T = fields(order)
    eq = CondensedLayerEquations(space, p, backend=backend)
    basis = space.basis
    T_q, dT_q = at_quadrature(basis, T)
    load = p.c * p.mass * basis.mapping.F(basis.X)[0]
    c = condensed_point_coefficients(MATERIAL, TAN, load, T_q)
    i = space.base_dof
    base = condensed_point_coefficients(MATERIAL, TAN, np.array([p.c * p.mass]), T[i:i + 1])
    r_ref = assemble_with_scikit_fem(basis, energy_residual(c.a, c.b, dT_q, p.mass, 0.0))
    r_ref[i] += p.beta / p.mass * base.K[0] * T[i] ** 1.5
    r, J = eq.linearize(T)
    assert np.allclose(r, r_ref, rtol=0, atol=1e-12 * np.abs(r).max())
    J_ref = assemble_with_scikit_fem(basis, energy_jacobian_T(c.a, c.a_T, c.b_T, dT_q, p.mass)).tolil()
    J_ref[i, i] += p.beta / p.mass * (base.K_T[0] * T[i] ** 1.5 + 1.5 * base.K[0] * T[i] ** 0.5)
    assert abs(J.tocsc() - J_ref.tocsc()).max() <= 1e-11 * abs(J.tocsc()).max()


@pytest.mark.parametrize("order", [1, 2, 4])
def test_simplified_form_assembles_like_scikit_fem(order):
    from fem_chute.fem.simplified import (SimplifiedEquations, SimplifiedParameters, simplified_jacobian,
                                          simplified_residual, simplified_source)

    space = LayerSpace(layer_mesh(np.linspace(0, 1, 11) ** 1.5), order)
    p = SimplifiedParameters(A=0.3, h=7.0, beta=0.8)
    eq = SimplifiedEquations(space, p)
    x = space.interpolate_function(lambda Y: np.sqrt(Y + 0.1))
    basis = space.basis
    v_q, dv_q = at_quadrature(basis, x)
    Y = basis.mapping.F(basis.X)[0]
    i = space.base_dof
    r_ref = assemble_with_scikit_fem(basis, simplified_residual(v_q, dv_q, Y, p.k2))
    r_ref[i] += 0.5 * p.beta * p.h * x[i]
    J_ref = assemble_with_scikit_fem(basis, simplified_jacobian(v_q, Y, p.k2)).tolil()
    J_ref[i, i] += 0.5 * p.beta * p.h
    r, J = eq.linearize(x)
    assert np.allclose(r, r_ref, rtol=0, atol=1e-13 * np.abs(r).max())
    J = J.tocsc()            # banded storage (fem.banded), compared entry by entry
    assert abs(J - J_ref.tocsc()).max() <= 1e-12 * abs(J).max()
    d_ref = -2.0 * p.A * p.h * assemble_with_scikit_fem(basis, simplified_source(v_q, Y))
    d_ref[i] += 0.5 * p.beta * x[i]
    assert np.allclose(eq.parameter_derivative(x, "h"), d_ref, rtol=0, atol=1e-13 * np.abs(d_ref).max())
