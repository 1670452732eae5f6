"""The per-mesh assembly tables and the pointwise inversion behind the fast Newton steps."""

import numpy as np
import pytest
import scipy.sparse as sp

from fem_chute.fem.condensed import CondensedLayerEquations
from fem_chute.fem.equations import LayerEquations, LayerParameters
from fem_chute.fem.forms import bilinear_form, linear_form
from fem_chute.fem.mesh import layer_mesh
from fem_chute.fem.space import LayerSpace
from fem_chute.physics.bulk import bulk_state
from fem_chute.physics.constitutive import chi_for_normal_stress
from fem_chute.physics.material import Material
from fem_chute.physics.normal_stress import density_for_normal_stress


@pytest.mark.parametrize("order", [1, 2, 3, 5])
def test_tables_assemble_what_scikit_fem_assembles(order):
    space = LayerSpace(layer_mesh(np.linspace(0, 1, 8) ** 2), order)
    tables = space.tables
    rng = np.random.default_rng(order)
    c = [rng.uniform(-1, 1, tables.dx.shape) for _ in range(4)]
    dofs = rng.uniform(-1, 1, space.N)
    u, du = tables.values(dofs)
    field = space.interpolate(dofs)
    assert np.allclose(u, np.asarray(field), atol=1e-14) and np.allclose(du, field.grad[0], atol=1e-12)
    vector = linear_form.assemble(space.basis, value=c[0], gradient=c[1])
    assert np.allclose(tables.vector(c[0], c[1]), vector, atol=1e-14)
    A = bilinear_form.assemble(space.basis, uv=c[0], du_v=c[1], u_dv=c[2], du_dv=c[3])
    local = tables.element_matrices(*c)
    i = space.base_dof
    blocks = space.pattern(2).matrix({(0, 0): local, (1, 0): local, (1, 1): 2 * local}, [(space.N + i, i, 3.0)])
    expected = sp.bmat([[A, None], [A, 2 * A]]) + sp.coo_matrix(([3.0], ([space.N + i], [i])), shape=blocks.shape)
    assert abs(blocks - expected).max() < 1e-12 * abs(expected).max()


@pytest.mark.parametrize("backend", ["reference", "compiled"])
def test_memo_is_shared_by_equations_objects_on_one_space(backend):
    material = Material("partially-rough", 0.7, 1.0)
    state = bulk_state(material, phi_o=0.6)
    space = LayerSpace(layer_mesh(np.linspace(0, 1, 9) ** 2), 3)
    eq = LayerEquations(space, LayerParameters(material, state.tan_theta, 30.0, 1.0), backend=backend)
    x = np.concatenate([space.interpolate_function(lambda s: 2.0 + 20.0 * s**0.5),
                        space.interpolate_function(lambda s: 0.05 + 0.6 * s * (1.2 - s))])
    assert eq.with_parameters(beta=2.0)._state(x) is eq._state(x)   # the base condition is not in the state
    if backend == "reference":
        assert eq.with_parameters(mass=31.0)._state(x) is eq._state(x)   # the coefficients do not depend on M
    else:
        assert eq.with_parameters(mass=31.0)._state(x) is not eq._state(x)   # the volume terms do
    condensed = CondensedLayerEquations(space, eq.parameters, backend=backend)
    T = x[eq.T_slice]
    assert condensed.with_parameters(beta=2.0)._state(T) is condensed._state(T)
    assert condensed.with_parameters(mass=31.0)._state(T) is not condensed._state(T)   # chi depends on M


def test_inversion_agrees_with_bisection_with_and_without_a_guess():
    material = Material("partially-rough", 0.7, 1.0)
    tan = bulk_state(material, phi_o=0.6).tan_theta
    F = np.geomspace(1e-10, 1e4, 400)
    exact = density_for_normal_stress(material, tan, F)
    assert np.allclose(exact.chi, chi_for_normal_stress(material, tan, F), rtol=1e-11, atol=0)
    for perturbation in (1e-1, 1e-4, 1e-12):
        guessed = density_for_normal_stress(material, tan, F, exact.chi * (1 + perturbation))
        assert np.max(np.abs(guessed.chi / exact.chi - 1)) < 1e-14
        assert np.max(np.abs(guessed.phi / exact.phi - 1)) < 1e-14


@pytest.mark.parametrize("order", range(1, 11))
def test_space_numbering_and_tables_are_scikit_fems(order):
    from skfem import Basis

    from fem_chute.fem.mesh import refine_elements
    from fem_chute.fem.space import line_element

    nodes = np.sort(np.concatenate([[0.0, 1.0], np.random.default_rng(order).random(6)]))
    mesh = refine_elements(layer_mesh(nodes), [0, 3, 5])
    space = LayerSpace(mesh, order)
    basis = Basis(mesh, line_element(order), intorder=2 * order + 3)       # what the space builds lazily
    assert space.N == basis.N and np.array_equal(space.element_dofs, basis.element_dofs)
    assert np.array_equal(space.vertex_dofs, basis.nodal_dofs[0])
    assert space.base_dof == int(np.atleast_1d(basis.get_dofs("base").nodal["u"])[0])
    assert space.top_dof == int(np.atleast_1d(basis.get_dofs("top").nodal["u"])[0])
    tables = space.tables
    for i in range(basis.Nbfun):
        assert np.array_equal(tables.phi[i], np.asarray(basis.basis[i][0]))
        assert np.allclose(tables.dphi[i], basis.basis[i][0].grad[0], rtol=1e-14, atol=1e-12)
    assert np.array_equal(tables.dx, basis.dx) and np.array_equal(tables.x, basis.mapping.F(basis.X)[0])
    if order <= 2:
        assert np.allclose(space.interpolate_function(np.cos), np.cos(basis.doflocs[0]), rtol=0, atol=1e-15)


@pytest.mark.parametrize("model, pair", [("partially-rough", "torquato"), ("rough", "carnahan-starling")])
def test_coefficients_evaluated_together_equal_one_at_a_time(model, pair):
    from fem_chute.physics.dual import Dual
    from fem_chute.physics.models import COEFFICIENT_NAMES, LaurentSet

    material = Material(model, 0.8, 0.4, pair)
    pair = material.pair
    coefficients = LaurentSet({n: material.coefficient(n) for n in COEFFICIENT_NAMES})
    # each half in the variable the solver uses there; towards phi = 0 the kinetic terms
    # ~ X^-2 cancel in the derivative and either order of summation keeps only ~1/X^2 ulps
    phi = np.geomspace(1e-3, 0.5 * pair.phi_c, 300).reshape(20, 15)
    chi = np.geomspace(pair.chi(0.5 * pair.phi_c), 1e8, 300).reshape(20, 15)
    for (phi_d, chi_d), rtol in (((Dual(phi, np.ones_like(phi)), Dual(pair.chi(phi), pair.dchi_dphi(phi))), 1e-9),
                                 ((Dual(pair.phi(chi), pair.dphi_dchi(chi)), Dual(chi, np.ones_like(chi))), 1e-12)):
        together = coefficients(phi_d, chi_d)
        for name in COEFFICIENT_NAMES:
            alone = material.coefficient(name)(phi_d, chi_d)
            assert together[name].val.shape == chi.shape
            assert np.allclose(together[name].val, alone.val, rtol=1e-13, atol=0)
            assert np.allclose(together[name].der, alone.der, rtol=rtol, atol=0)


def test_the_one_evaluation_finish_of_the_inversion_equals_its_newton_iteration(monkeypatch):
    import fem_chute.physics.normal_stress as normal_stress

    material = Material("partially-rough", 0.7, 1.0)
    tan = bulk_state(material, phi_o=0.6).tan_theta
    F = np.geomspace(1e-10, 1e4, 400)
    finished = density_for_normal_stress(material, tan, F)
    monkeypatch.setattr(normal_stress, "TAYLOR_STEP", 0.0)      # always iterate to the root
    iterated = density_for_normal_stress(material, tan, F)
    for name in ("chi", "phi", "F", "K", "S", "G"):
        a, b = getattr(finished.rheology, name), getattr(iterated.rheology, name)
        # S changes sign: its rounding is relative to its largest value
        scale = np.abs(b.val).max() if name == "S" else np.abs(b.val)
        assert np.all(np.abs(a.val - b.val) <= 1e-13 * scale)
        assert np.allclose(a.der, b.der, rtol=1e-6, atol=0)      # derivatives from the start, within 1e-8 of the root
