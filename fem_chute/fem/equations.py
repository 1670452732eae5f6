"""The discrete complete-model equations: residual, exact Jacobian, parameter derivatives.

The unknown vector is x = [chi_dofs, T_dofs] on a :class:`LayerSpace` of [0, 1]
(xi = m/M). See ``forms`` for the weak formulation.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from ..errors import StressRatioUnattainable
from ..physics.constitutive import rheology
from ..physics.material import Material
from .forms import (energy_jacobian_T, energy_jacobian_chi, energy_mass_derivative, energy_residual,
                    momentum_jacobian_T, momentum_jacobian_chi, momentum_mass_derivative,
                    momentum_residual, point_coefficients)
from .space import LayerSpace


@dataclass(frozen=True)
class LayerParameters:
    """Parameters of one layer: material, inclination, mass M (in d) and beta (in 1/d)."""

    material: Material
    tan_theta: float
    mass: float
    beta: float

    @property
    def c(self) -> float:
        """Weight per unit mass normal to the plane, 6 cos(theta)/pi (momentum (3.1))."""
        return 6.0 * np.cos(np.arctan(self.tan_theta)) / np.pi


@dataclass
class LayerEquations:
    """Residual and Jacobian of the complete model on a space, for given parameters.

    ``sources`` optionally maps 'momentum'/'energy' to callables s(xi) added to
    the equations (manufactured solutions).
    """

    space: LayerSpace
    parameters: LayerParameters
    sources: dict = field(default_factory=dict)

    def __post_init__(self):
        N = self.space.N
        self.n_unknowns = 2 * N
        self.chi_slice, self.T_slice = slice(0, N), slice(N, 2 * N)
        quad_x = self.space.basis.mapping.F(self.space.basis.X)[0]
        self._sources = {name: np.asarray(self.sources[name](quad_x)) if name in self.sources else 0.0 * quad_x
                         for name in ("momentum", "energy")}

    def with_parameters(self, **changes) -> "LayerEquations":
        return LayerEquations(self.space, replace(self.parameters, **changes), self.sources)

    def split(self, x):
        return x[self.chi_slice], x[self.T_slice]

    # -- the solution as fields (shared interface with CondensedLayerEquations) -------------
    def with_space(self, space: LayerSpace) -> "LayerEquations":
        return LayerEquations(space, self.parameters, self.sources)

    def transfer_to(self, x, space: LayerSpace) -> np.ndarray:
        """The solution x carried to an equations object of this kind on ``space``."""
        return transfer_solution(space, self.space, x)

    def temperature_dofs(self, x) -> np.ndarray:
        return x[self.T_slice]

    def from_fields(self, chi, T) -> np.ndarray:
        """Unknowns interpolating the callables chi(xi), T(xi)."""
        return np.concatenate([self.space.interpolate_function(chi), self.space.interpolate_function(T)])

    def fields_at(self, points, x):
        """(chi, T) at arbitrary levels xi."""
        E = self.space.evaluation_matrix(points)
        chi, T = self.split(x)
        return E @ chi, E @ T

    def quadrature_fields(self, x):
        """(chi, T) at the quadrature points, arrays of shape (elements, points)."""
        chi, T = self.split(x)
        return np.asarray(self.space.interpolate(chi)), np.asarray(self.space.interpolate(T))

    def base_values(self, x):
        chi, T = self.split(x)
        return float(chi[self.space.base_dof]), float(T[self.space.base_dof])

    def top_values(self, x):
        chi, T = self.split(x)
        return float(chi[self.space.top_dof]), float(T[self.space.top_dof])

    def scale(self, x) -> np.ndarray:
        """Size of each unknown for Newton's scaled norm and the continuation predictor:
        its distance from the admissibility bound, T - 0 and chi - chi(0).

        chi is measured from chi(0) because near the free surface chi - chi(0) ~ phi is
        what carries the physics (it falls to 1e-9 and below as the flow stops, while
        chi itself stays about 1.3). At the free-surface vertex, where that distance is
        zero, the next vertex's is used; hierarchical bubble DOFs take their element's
        vertex size.
        """
        s = np.abs(x).copy()
        chi_0 = self.parameters.material.pair.chi_0
        chi_part = s[self.chi_slice]
        # floor: chi is stored to about 2e-16 chi_0, so distances below 1e-4 chi_0 are
        # resolved to 1e-12 relative at best and are measured against that floor
        chi_part[:] = np.maximum(np.abs(x[self.chi_slice] - chi_0), 1e-4 * chi_0)
        vertices = self.space.vertex_dofs
        neighbour = vertices[np.argsort(self.space.mesh.p[0])[1]]
        chi_part[self.space.top_dof] = chi_part[neighbour]
        if self.space.order > 2:
            dofs = self.space.basis.element_dofs
            for part in (self.chi_slice, self.T_slice):
                field = s[part]
                vertex_size = 0.5 * (field[dofs[0]] + field[dofs[1]])
                field[dofs[2:]] = vertex_size[None, :]
                s[part] = field
        return s

    # -- admissibility ------------------------------------------------------------
    def admissible(self, x) -> bool:
        """T > 0 at vertices and quadrature points; chi above the dilute limit chi(0) and a
        real root of the stress ratio at quadrature points and at the vertices below the
        free surface. (At the free surface itself phi = 0, chi = chi(0) exactly; the
        discrete chi may sit a rounding error either side, and no coefficient is
        evaluated there.)"""
        chi, T = self.split(x)
        chi_q, T_q = np.asarray(self.space.interpolate(chi)), np.asarray(self.space.interpolate(T))
        vertices = self.space.vertex_dofs
        T_v = T[vertices]
        chi_v = chi[vertices[vertices != self.space.top_dof]]
        chi_0 = self.parameters.material.pair.chi_0
        if not (np.all(np.isfinite(x)) and np.all(T_q > 0) and np.all(chi_q > chi_0) and np.all(T_v > 0)
                and np.all(chi_v > chi_0)):
            return False
        try:
            point_coefficients(self.parameters.material, self.parameters.tan_theta, chi_q, T_q)
            point_coefficients(self.parameters.material, self.parameters.tan_theta,
                               np.array([chi[self.space.base_dof]]), np.array([T[self.space.base_dof]]))
        except StressRatioUnattainable:
            return False
        return True

    def amplitude_functional(self, kind: str) -> np.ndarray:
        """A linear functional ell with ell . x = the base temperature ('base_temperature')
        or the mass-averaged temperature int_0^1 T dxi ('mean_temperature')."""
        ell = np.zeros(self.n_unknowns)
        if kind == "base_temperature":
            ell[self.space.N + self.space.base_dof] = 1.0
        elif kind == "mean_temperature":
            ell[self.T_slice] = self.space.integrals
        else:
            raise ValueError(f"unknown amplitude {kind!r}")
        return ell

    def stress_ratio_margin(self, x) -> float:
        """min over quadrature points of (mu^2 + 4 B p t^2)/mu^2: how far the state is from
        losing the real root of the stress ratio (3.6); 0 at a terminal point of the branch."""
        from ..physics.constitutive import stress_ratio_discriminant

        chi, _ = self.split(x)
        chi_q = np.asarray(self.space.interpolate(chi))
        return float(np.min(stress_ratio_discriminant(self.parameters.material, self.parameters.tan_theta, chi_q)))

    # -- assembly ---------------------------------------------------------------------
    def _fields(self, x):
        chi, T = self.split(x)
        chi_f, T_f = self.space.interpolate(chi), self.space.interpolate(T)
        pc = point_coefficients(self.parameters.material, self.parameters.tan_theta, np.asarray(chi_f), np.asarray(T_f))
        return chi, T, T_f, pc

    def _base(self, chi, T):
        """K_phi and its chi-derivative at the base vertex (for the Robin term)."""
        i = self.space.base_dof
        r = rheology(self.parameters.material, self.parameters.tan_theta, chi=np.array([chi[i]]))
        return float(r.K.val[0]), float(r.K.der[0]), float(T[i])

    def residual(self, x) -> np.ndarray:
        chi, T, T_f, pc = self._fields(x)
        return self._residual(chi, T, T_f, pc)

    def _residual(self, chi, T, T_f, pc):
        p, basis = self.parameters, self.space.basis
        r_mom = momentum_residual.assemble(basis, F=pc.F, T=T_f, c=p.c, M=p.mass, s_mom=self._sources["momentum"])
        r_en = energy_residual.assemble(basis, a=pc.a, b=pc.b, T=T_f, M=p.mass, s_en=self._sources["energy"])
        K_b, _, T_b = self._base(chi, T)
        r_en[self.space.base_dof] += p.beta / p.mass * K_b * T_b**1.5
        return np.concatenate([r_mom, r_en])

    def linearize(self, x):
        """Residual and exact Jacobian (CSC) at x."""
        chi, T, T_f, pc = self._fields(x)
        r = self._residual(chi, T, T_f, pc)
        p, basis, i = self.parameters, self.space.basis, self.space.base_dof
        J_mc = momentum_jacobian_chi.assemble(basis, F_chi=pc.F_chi, T=T_f)
        J_mT = momentum_jacobian_T.assemble(basis, F=pc.F)
        J_ec = energy_jacobian_chi.assemble(basis, a_chi=pc.a_chi, b_chi=pc.b_chi, T=T_f, M=p.mass)
        J_eT = energy_jacobian_T.assemble(basis, a=pc.a, a_T=pc.a_T, b_T=pc.b_T, T=T_f, M=p.mass)
        K_b, dK_b, T_b = self._base(chi, T)
        N = self.space.N
        robin = sp.coo_matrix(([p.beta / p.mass * dK_b * T_b**1.5, p.beta / p.mass * K_b * 1.5 * T_b**0.5],
                               ([i, i], [i, i + N])), shape=(N, 2 * N))
        J = sp.bmat([[J_mc, J_mT], [J_ec, J_eT]], format="csr") + sp.bmat([[sp.csr_matrix((N, 2 * N))], [robin]])
        return r, J.tocsc()

    def parameter_derivative(self, x, name: str) -> np.ndarray:
        """d residual / d parameter at fixed x, for name in {'mass', 'beta'}."""
        chi, T, T_f, pc = self._fields(x)
        p, basis, i = self.parameters, self.space.basis, self.space.base_dof
        K_b, _, T_b = self._base(chi, T)
        if name == "mass":
            d_mom = momentum_mass_derivative.assemble(basis, c=p.c)
            d_en = energy_mass_derivative.assemble(basis, a=pc.a, T=T_f, M=p.mass)
            d_en[i] -= p.beta / p.mass**2 * K_b * T_b**1.5
        elif name == "beta":
            d_mom = np.zeros(self.space.N)
            d_en = np.zeros(self.space.N)
            d_en[i] = K_b * T_b**1.5 / p.mass
        else:
            raise ValueError(f"no parameter derivative for {name!r}; use 'mass' or 'beta'")
        return np.concatenate([d_mom, d_en])


def transfer_solution(target: LayerSpace, source: LayerSpace, x) -> np.ndarray:
    """Carry x = [chi, T] from ``source`` to ``target`` (exact for nested spaces)."""
    N = source.N
    return np.concatenate([target.transfer(source, x[:N]), target.transfer(source, x[N:])])
