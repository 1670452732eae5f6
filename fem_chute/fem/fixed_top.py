"""Weak forms of the complete model (3.1), (3.3) with the paper's fixed top at y = h.

The free-surface model (``equations``, ``condensed``) is posed in the overburden and has no
top position. The paper instead solves on 0 <= y <= h with a condition at y = h. Here the
height is the coordinate: xi = (h - y)/h in [0, 1] is the depth fraction (xi = 0 the top,
xi = 1 the base, as in the overburden forms), and the unknowns are the overburden m(xi),
the mass above a level (normal stress P = c m, c = 6 cos(theta)/pi), and T(xi). Density
follows pointwise from the momentum balance F(chi) T = c m (``physics.normal_stress``), so

    momentum   dm/dxi = h phi,                             m(0) = 0  (P(h) = 0),
    energy     (a T')'/h^2 + b = 0,   a = K_phi T^(1/2),  b = S T^(3/2)   (' = d/dxi),
    base       dT/dy = beta T,  i.e.  -T'(1)/h = beta T(1),
    top        'fixed-zero-temperature': T(0) = 0;  'fixed-zero-flux': a T'(0) = 0 (natural).

The energy residual is that of the overburden forms with the length h in place of M and
these a, b (``forms.energy_residual``, ``energy_jacobian_T``, ``energy_coefficient_change``):

    R_en(v) = int_0^1 (a T' v'/h^2 - b v) dxi + (beta/h) K_phi T^(3/2) v |_(xi=1).

The momentum balance is a first-order equation: it is discretised by the continuous
Galerkin method of ordinary differential equations, m in continuous P_p with m(0) = 0 and
test functions the discontinuous P_(p-1) (Legendre polynomials on each element),

    R_mom(q) = int_0^1 (m' - h phi - s_mom) q dxi,

one equation per element and degree below p (n_elements p = N - 1 of them), the Dirichlet
row m(0) = 0 closing the system. Its nodal values converge at order 2p and its L2 error at
p + 1 (Hulme 1972); it marches the momentum balance down from the top like an implicit
one-step method. The Jacobian is exact: the coefficients' derivatives in chi are the Dual
numbers of ``physics.constitutive``, carried to (P, T) through the inversion's dchi/dF.

Well-posedness (``docs/derivations.md``, "The paper's fixed top"): neither top has a
classical solution carrying mass, so the discrete solutions of this module depend on the
resolution at the top; ``solvers.fixed_top`` measures how.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from functools import cached_property, lru_cache

import numpy as np
import scipy.sparse as sp

from ..errors import StressRatioUnattainable
from ..physics.material import Material
from ..physics.normal_stress import density_for_normal_stress
from .forms import energy_coefficient_change, energy_jacobian_T, energy_mass_derivative, energy_residual
from .space import LayerSpace, reference_tables

#: the top conditions of the fixed-top problem
FIXED_TOPS = ("fixed-zero-temperature", "fixed-zero-flux")
#: each field's Newton scale is floored at this fraction of its largest value
SCALE_FLOOR = 1e-12


@dataclass(frozen=True)
class FixedTopParameters:
    """Material, inclination, layer height h (d), beta (1/d) and the top condition."""

    material: Material
    tan_theta: float
    height: float
    beta: float
    top: str

    def __post_init__(self):
        if self.top not in FIXED_TOPS:
            raise ValueError(f"top must be one of {', '.join(FIXED_TOPS)}, got {self.top!r}")

    @property
    def c(self) -> float:
        """Weight per unit mass normal to the plane, 6 cos(theta)/pi (momentum (3.1))."""
        return 6.0 * np.cos(np.arctan(self.tan_theta)) / np.pi

    @property
    def zero_temperature(self) -> bool:
        return self.top == "fixed-zero-temperature"


@dataclass(frozen=True)
class HeightCoefficients:
    """Coefficients of the fixed-top forms at normal stress P = c m and temperature T, with
    their total derivatives along the momentum balance F(chi) = P/T: ``*_T`` at fixed P,
    ``*_P`` at fixed T."""

    chi: np.ndarray
    phi: np.ndarray
    phi_T: np.ndarray
    phi_P: np.ndarray
    a: np.ndarray          # conductivity K_phi T^(1/2)
    a_T: np.ndarray
    a_P: np.ndarray
    b: np.ndarray          # net production S T^(3/2)
    b_T: np.ndarray
    b_P: np.ndarray
    K: np.ndarray          # K_phi (for the base condition)
    K_T: np.ndarray
    K_P: np.ndarray
    G: np.ndarray          # strain rate / T^(1/2), (3.6)
    production: np.ndarray  # shear production mu_phi G^2 T^(3/2) (the energy turnover's scale)


#: below this P/T the coefficients are continued linearly in the density from here (see
#: ``height_point_coefficients``): the Taylor remainder, O(phi^2) ~ 1e-60, is far below rounding
DILUTE_FLOOR = 1e-30


def height_point_coefficients(material: Material, tan_theta: float, P, T, guess=None) -> HeightCoefficients:
    """a = K_phi T^(1/2), b = S T^(3/2), phi and K_phi with total derivatives at P and T > 0.

    Below P/T = DILUTE_FLOOR every coefficient is the first-order Taylor polynomial in the
    density about that load: exact to rounding for 0 < P/T < DILUTE_FLOOR (Table 1 is
    analytic at phi = 0, where its kinetic terms would overflow in floating point), and at
    P <= 0 (no mass above: a vacuum, where the exact solution has m = 0) it continues the
    coefficients smoothly, so that Newton iterates may cross m = 0 without a kink. Raises
    StressRatioUnattainable where no density carries P/T (``physics.normal_stress``).
    """
    P, T = np.asarray(P, dtype=float), np.asarray(T, dtype=float)
    target = P / T
    d = density_for_normal_stress(material, tan_theta, np.maximum(target, DILUTE_FLOOR), guess)
    r = d.rheology
    dv = np.where(target < DILUTE_FLOOR, (target - DILUTE_FLOOR) * d.dv_dF, 0.0)   # v: the inversion's variable
    at = lambda q: q.val + q.der * dv
    dv_dT, dv_dP = -target / T * d.dv_dF, d.dv_dF / T
    root_T = np.sqrt(T)
    K, S = at(r.K), at(r.S)
    a, b = K * root_T, S * T * root_T
    return HeightCoefficients(
        chi=at(r.chi), phi=at(r.phi), phi_T=r.phi.der * dv_dT, phi_P=r.phi.der * dv_dP,
        a=a, a_T=0.5 * a / T + r.K.der * dv_dT * root_T, a_P=r.K.der * dv_dP * root_T,
        b=b, b_T=1.5 * b / T + r.S.der * dv_dT * T * root_T, b_P=r.S.der * dv_dP * T * root_T,
        K=K, K_T=r.K.der * dv_dT, K_P=r.K.der * dv_dP, G=at(r.G), production=at(r.mu) * at(r.G)**2 * T * root_T)


@lru_cache(maxsize=None)
def legendre_tests(order: int) -> np.ndarray:
    """Legendre polynomials P_k(2X - 1), k < order, at the reference quadrature points of
    ``space.reference_tables(order)``: the discontinuous test functions of the momentum rows."""
    X = reference_tables(order)[0]
    return np.array([np.polynomial.legendre.legval(2.0 * X - 1.0, np.eye(order)[k]) for k in range(order)])


@dataclass(frozen=True)
class FixedTopState:
    """Fields and coefficients at the quadrature points (shape (elements, points)) and the base."""

    m: np.ndarray
    dm: np.ndarray
    T: np.ndarray
    dT: np.ndarray
    coefficients: HeightCoefficients
    base: HeightCoefficients
    T_base: float


@dataclass
class FixedTopEquations:
    """Residual and exact Jacobian of the fixed-top problem; unknowns x = [m_dofs, T_dofs].

    ``sources`` optionally maps 'momentum'/'energy' to callables s(xi) added to the equations
    (manufactured solutions, ``tests/test_fixed_top.py``).
    """

    space: LayerSpace
    parameters: FixedTopParameters
    sources: dict = field(default_factory=dict)

    def __post_init__(self):
        N = self.space.N
        self.n_unknowns = 2 * N
        self.m_slice, self.T_slice = slice(0, N), slice(N, 2 * N)
        quad_x = self.space.tables.x
        self._sources = {name: np.asarray(self.sources[name](quad_x)) if name in self.sources else 0.0 * quad_x
                         for name in ("momentum", "energy")}

    def with_parameters(self, **changes) -> "FixedTopEquations":
        return FixedTopEquations(self.space, replace(self.parameters, **changes), self.sources)

    def with_space(self, space: LayerSpace) -> "FixedTopEquations":
        return FixedTopEquations(space, self.parameters, self.sources)

    def split(self, x):
        return x[self.m_slice], x[self.T_slice]

    def from_fields(self, m, T) -> np.ndarray:
        """Unknowns interpolating the callables m(xi), T(xi)."""
        return np.concatenate([self.space.interpolate_function(m), self.space.interpolate_function(T)])

    def transfer_to(self, x, space: LayerSpace) -> np.ndarray:
        """x carried to ``space`` (exact for nested spaces), with the top values kept exact."""
        m, T = self.split(x)
        out = np.concatenate([space.transfer(self.space, m), space.transfer(self.space, T)])
        out[space.top_dof] = 0.0
        if self.parameters.zero_temperature:
            out[space.N + space.top_dof] = 0.0
        return out

    # -- unknowns and their sizes -----------------------------------------------------------------------
    @cached_property
    def free_temperature_dofs(self):
        """Vertex DOFs of T not fixed by a Dirichlet condition."""
        return self.space.vertices_below_top if self.parameters.zero_temperature else self.space.vertex_dofs

    def scale(self, x) -> np.ndarray:
        """|x| at vertices, the next vertex's at a Dirichlet top (where the value is 0), the
        element's mean vertex size for hierarchical bubbles; each field floored at SCALE_FLOOR
        times its largest value (a vacuum above the layer has m = 0, measured against the
        layer's mass)."""
        s = np.abs(x).copy()
        top, below = self.space.top_dof, self.space.vertex_below_top
        for part in (self.m_slice, self.T_slice):
            piece = s[part]
            piece[top] = max(piece[top], piece[below])
            if self.space.order > 2:
                dofs = self.space.element_dofs
                piece[dofs[2:]] = 0.5 * (piece[dofs[0]] + piece[dofs[1]])[None, :]
            s[part] = np.maximum(piece, SCALE_FLOOR * np.max(piece))
        return s

    def admissible(self, x) -> bool:
        """T > 0 below the top (at vertices and quadrature points) and a density carrying the
        load P/T at every quadrature point and the base (kept for the residual). m is not
        bounded: where m <= 0 the coefficients are the dilute continuation of
        ``height_point_coefficients`` (a converged solution is checked for m >= 0 by
        ``solvers.fixed_top``)."""
        if not np.all(np.isfinite(x)):
            return False
        T = x[self.T_slice]
        if not (np.all(T[self.free_temperature_dofs] > 0) and np.all(self.space.tables.values(T)[0] > 0)):
            return False
        try:
            self._state(x)
        except StressRatioUnattainable:
            return False
        return True

    # -- evaluation ---------------------------------------------------------------------------------------
    def _state(self, x) -> FixedTopState:
        p = self.parameters
        return self.space.memo(("fixed-top", p.material, p.tan_theta, p.top, x.tobytes()), lambda: self._evaluate(x))

    def _evaluate(self, x) -> FixedTopState:
        p, tables, i = self.parameters, self.space.tables, self.space.base_dof
        m, T = self.split(x)
        m_q, dm_q = tables.values(m)
        T_q, dT_q = tables.values(T)
        both = height_point_coefficients(p.material, p.tan_theta, p.c * np.append(m_q.ravel(), m[i]),
                                         np.append(T_q.ravel(), T[i]))
        quadrature = HeightCoefficients(**{f.name: getattr(both, f.name)[:-1].reshape(T_q.shape)
                                           for f in fields(HeightCoefficients)})
        base = HeightCoefficients(**{f.name: float(getattr(both, f.name)[-1]) for f in fields(HeightCoefficients)})
        return FixedTopState(m_q, dm_q, T_q, dT_q, quadrature, base, float(T[i]))

    @cached_property
    def _momentum_row(self) -> np.ndarray:
        """Row of the momentum equation of test k on element e, shape (order, elements): e p + k."""
        p = self.space.order
        return np.arange(self.space.n_elements)[None, :] * p + np.arange(p)[:, None]

    def residual(self, x) -> np.ndarray:
        N, top = self.space.N, self.space.top_dof
        energy = self.energy_rows(x)
        if self.parameters.zero_temperature:
            energy[top] = x[N + top]                               # T(0) = 0
        return np.concatenate([self.momentum_rows(x), energy])

    def momentum_rows(self, x) -> np.ndarray:
        """R_mom(q) for every test function q (rows e p + k), and the row m(0) = 0 last."""
        s, p, tables, N = self._state(x), self.parameters, self.space.tables, self.space.N
        tests = legendre_tests(self.space.order)
        integrand = (s.dm - p.height * s.coefficients.phi - self._sources["momentum"]) * tables.dx
        r_mom = np.einsum("kq,eq->ke", tests, integrand)            # (test, element)
        momentum = np.zeros(N)
        momentum[self._momentum_row.ravel()] = r_mom.ravel()
        momentum[N - 1] = x[self.space.top_dof]                    # m(0) = 0
        return momentum

    def energy_rows(self, x) -> np.ndarray:
        """R_en(v) for every basis function v, the top one included (for the zero-temperature
        top its value is the heat flux through the top, see ``top_heat_flux``)."""
        s, p = self._state(x), self.parameters
        c = s.coefficients
        energy = self.space.tables.vector(*energy_residual(c.a, c.b, s.dT, p.height, self._sources["energy"]))
        energy[self.space.base_dof] += p.beta / p.height * s.base.K * s.T_base**1.5
        return energy

    def linearize(self, x):
        """Residual and exact Jacobian (CSC) at x."""
        s, p, tables = self._state(x), self.parameters, self.space.tables
        N, top, base = self.space.N, self.space.top_dof, self.space.base_dof
        c, h = s.coefficients, p.height
        dofs = self.space.element_dofs                               # (local, elements)
        tests = legendre_tests(self.space.order)
        rows, cols, vals = [], [], []

        def add(row_index, col_index, values):
            r, cl, v = np.broadcast_arrays(row_index, col_index, values)
            rows.append(r.ravel()), cols.append(cl.ravel()), vals.append(v.ravel())

        # momentum: d/dm int (m' - h phi) q = int (dm' - h c phi_P dm) q; d/dT = int -h phi_T dT q
        mom_rows = self._momentum_row[:, None, :]                                      # (k, 1, e)
        for coefficient, trial, offset in ((-h * p.c * c.phi_P, tables.phi, 0), (-h * c.phi_T, tables.phi, N)):
            add(mom_rows, offset + dofs[None, :, :], np.einsum("kq,jeq,eq->kje", tests, trial, coefficient * tables.dx))
        add(mom_rows, dofs[None, :, :], np.einsum("kq,jeq,eq->kje", tests, tables.dphi, tables.dx))
        add(N - 1, top, 1.0)
        # energy: the overburden forms with the length h; the coefficients move with m through P = c m
        test_rows = N + dofs[:, None, :]
        for block, offset in ((energy_coefficient_change(p.c * c.a_P, p.c * c.b_P, s.dT, h), 0),
                              (energy_jacobian_T(c.a, c.a_T, c.b_T, s.dT, h), N)):
            add(test_rows, offset + dofs[None, :, :], tables.element_matrices(**block))
        robin = p.beta / h * s.T_base**1.5
        add(N + base, base, robin * p.c * s.base.K_P)
        add(N + base, N + base, robin * s.base.K_T + 1.5 * p.beta / h * s.base.K * s.T_base**0.5)
        rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
        if p.zero_temperature:                                    # the Dirichlet row T(0) = 0
            keep = rows != N + top
            rows, cols, vals = np.append(rows[keep], N + top), np.append(cols[keep], N + top), np.append(vals[keep], 1.0)
        J = sp.csc_matrix((vals, (rows, cols)), shape=(2 * N, 2 * N))
        return self.residual(x), J

    def parameter_derivative(self, x, name: str) -> np.ndarray:
        """d residual / d parameter at fixed x, for name in {'height', 'beta'}."""
        s, p, tables = self._state(x), self.parameters, self.space.tables
        N, top, base = self.space.N, self.space.top_dof, self.space.base_dof
        base_loss = s.base.K * s.T_base**1.5
        d = np.zeros(2 * N)
        if name == "height":
            d_mom = np.einsum("kq,eq->ke", legendre_tests(self.space.order), -s.coefficients.phi * tables.dx)
            d[self._momentum_row.ravel()] = d_mom.ravel()
            d[N:] = tables.vector(*energy_mass_derivative(s.coefficients.a, s.dT, p.height))
            d[N + base] -= p.beta / p.height**2 * base_loss
        elif name == "beta":
            d[N + base] = base_loss / p.height
        else:
            raise ValueError(f"no parameter derivative for {name!r}; use 'height' or 'beta'")
        if p.zero_temperature:
            d[N + top] = 0.0
        return d

    def amplitude_functional(self, kind: str) -> np.ndarray:
        """ell with ell . x = the base temperature ('base_temperature') or int_0^1 T dxi
        ('mean_temperature')."""
        ell = np.zeros(self.n_unknowns)
        if kind == "base_temperature":
            ell[self.space.N + self.space.base_dof] = 1.0
        elif kind == "mean_temperature":
            ell[self.T_slice] = self.space.integrals
        else:
            raise ValueError(f"unknown amplitude {kind!r}")
        return ell

    # -- the solution as fields ----------------------------------------------------------------------------
    def fields_at(self, points, x):
        """(m, T, phi, chi, G) at depth fractions xi; phi = 0 (chi = chi(0), G = 0) where m <= 0."""
        E = self.space.evaluation_matrix(points)
        m, T = (E @ part for part in self.split(x))
        p = self.parameters
        phi, G = np.zeros(m.shape), np.zeros(m.shape)
        chi = np.full(m.shape, p.material.pair.chi_0)
        loaded = (m > 0) & (T > 0)
        if np.any(loaded):
            c = height_point_coefficients(p.material, p.tan_theta, p.c * m[loaded], T[loaded])
            phi[loaded], chi[loaded], G[loaded] = c.phi, c.chi, c.G
        return m, T, phi, chi, G

    def quadrature_state(self, x) -> FixedTopState:
        """Fields and coefficients at the quadrature points and the base."""
        return self._state(x)

    def top_heat_flux(self, x) -> float:
        """The heat flux leaving through the top, q = -K_phi T^(1/2) dT/dy at y = h: the reaction
        -h R_en(v_top) of the top row (consistent with the discrete energy balance; 0 for the
        zero-flux top, where that row is an equation)."""
        return float(-self.parameters.height * self.energy_rows(x)[self.space.top_dof])

    def energy_budget(self, x) -> dict:
        """Production minus dissipation in the layer, int_0^h S T^(3/2) dy, the heat lost through
        the base, beta K_phi T^(3/2), and through the top; the discrete solution balances them
        exactly (v = 1 is in the test space, the top reaction included). 'turnover' is
        production plus dissipation plus the base loss, the scale of the balance."""
        s, p, dx = self._state(x), self.parameters, self.space.tables.dx
        c = s.coefficients
        net = float(p.height * np.sum(c.b * dx))
        base = float(p.beta * s.base.K * s.T_base**1.5)
        return {"production_minus_dissipation": net, "base_heat_loss": base, "top_heat_loss": self.top_heat_flux(x),
                "turnover": float(p.height * np.sum((2.0 * c.production - c.b) * dx)) + abs(base)}

    def flow_rate(self, x) -> float:
        """Q = int_0^h phi u dy = int_0^h m G T^(1/2) dy (by parts: u(0) = 0, m(h) = 0), in d^2 (g d)^(1/2)."""
        s, p = self._state(x), self.parameters
        return float(p.height * np.sum(s.m * s.coefficients.G * np.sqrt(s.T) * self.space.tables.dx))

    def profiles(self, x, per_element: int | None = None) -> dict:
        """Fields at the sample points of every element (``space.sampler``), from the base
        upwards: y, m, phi, chi, T, strain rate G T^(1/2), velocity u(y) = int_0^y G T^(1/2) dy'
        (no slip), pressure c m, shear stress tan(theta) c m, upward heat flux
        -K_phi T^(1/2) dT/dy."""
        p = self.parameters
        sampler = self.space.sampler(max(self.space.order, 2) if per_element is None else per_element)
        xi = sampler.points
        m, T, phi, chi, G = self.fields_at(xi, x)
        dT = sampler.gradients(x[self.T_slice])
        K = np.zeros(xi.shape)
        loaded = (m > 0) & (T > 0)
        if np.any(loaded):
            K[loaded] = height_point_coefficients(p.material, p.tan_theta, p.c * m[loaded], T[loaded]).K
        # the velocity: Gauss quadrature of G T^(1/2) on each sample interval, summed from the base
        gx, gw = np.polynomial.legendre.leggauss(8)
        lo, hi = xi[:-1], xi[1:]
        pts = 0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * gx[None, :]
        _, T_g, _, _, G_g = self.fields_at(pts.ravel(), x)
        pieces = (G_g * np.sqrt(np.maximum(T_g, 0.0))).reshape(pts.shape) @ gw * 0.5 * (hi - lo) * p.height
        u = np.append(np.cumsum(pieces[::-1])[::-1], 0.0)
        out = {"y": p.height * (1.0 - xi), "m": m, "phi": phi, "chi": chi, "T": T,
               "strain_rate": G * np.sqrt(np.maximum(T, 0.0)), "velocity": u, "pressure": p.c * m,
               "shear_stress": p.tan_theta * p.c * m,
               "heat_flux": K * np.sqrt(np.maximum(T, 0.0)) * dT / p.height}
        return {name: values[::-1] for name, values in out.items()}
