"""Derivatives of the reported scalars of a discrete solution in its unknowns and parameters.

Every scalar of ``fem.outputs`` is a function q(x, p) of the unknowns x and the layer's
parameters p (e_n, e_t, tan(theta), the hold-up M, the base condition's own). For the
sensitivities (``solvers.sensitivity``) each is linearised exactly as it is computed:

    dq = g . dx + sum_p (dq/dp at fixed x) dp,

``g`` a vector over the unknowns. The fields at a point xi (``PointLinearisation``) are
dT = E dT_dofs and, mixed, dchi = E dchi_dofs; condensed, chi follows the momentum balance
F(chi; p) T = c M xi, so dchi = -F/(T F_chi) dT + ((d(c M) xi)/T - F_p)/F_chi. Then

* T_base, T_top, T_max: T at the base, the free surface and the maximum's level xi* (the
  maximum is stationary, or at an end, so dT_max = dT(xi*) at the fixed xi*);
* chi_base, phi_base: chi at xi = 1 and phi(chi);
* slip_velocity: the base condition's u_slip on a BaseState of Duals (``physics.base``);
* flow_rate Q = M u_slip + M^2 int xi f dxi, surface_velocity u_slip + M int f dxi with
  f = G T^(1/2)/phi, on the quadratures ``Evaluator.flow_rate`` and ``surface_velocity`` use,
  df = (G/phi)_chi T^(1/2) dchi + (G/phi) dT/(2 T^(1/2)) + (G_p/phi) T^(1/2) dp.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..physics.base import BaseState
from ..physics.constitutive import rheology
from ..physics.dual import Dual, derivative, value
from ..physics.parameters import LOCAL_PARAMETERS, rheology_along
from .condensed import CondensedLayerEquations
from .outputs import GAUSS_POINTS

#: the scalars linearised here (mean velocity and Froude number follow from them and M, h, theta)
LAYER_OUTPUTS = ("T_base", "T_top", "T_max", "chi_base", "phi_base", "slip_velocity", "flow_rate",
                 "surface_velocity")


@dataclass(frozen=True)
class OutputDerivative:
    """dq/dx (a vector over the unknowns) and dq/dp at fixed x for each layer parameter p."""

    gradient: np.ndarray
    partial: dict


class PointLinearisation:
    """The fields at points xi and their derivatives: ``DT``, ``Dchi`` (sparse, points x
    unknowns) and ``chi_rate[p]``, dchi/dp at fixed unknowns (0 for the mixed form)."""

    def __init__(self, equations, x, points, parameters):
        p = equations.parameters
        self.points = np.asarray(points, dtype=float)
        self.chi, self.T = equations.fields_at(self.points, x)
        self.DT = temperature_rows(equations, self.points)
        condensed = isinstance(equations, CondensedLayerEquations)
        self.rheology = rheology(p.material, p.tan_theta, chi=self.chi)
        F, F_chi = self.rheology.F.val, self.rheology.F.der
        self.chi_rate = {}
        if not condensed:
            E = equations.space.evaluation_matrix(self.points)
            self.Dchi = sp.hstack([E, sp.csr_matrix(E.shape)], format="csr")
            self.chi_rate = {name: np.zeros_like(self.chi) for name in parameters}
            return
        self.Dchi = sp.diags(-F / (self.T * F_chi)) @ self.DT
        t = p.tan_theta
        for name in parameters:
            if name == "mass":
                self.chi_rate[name] = p.c * self.points / (self.T * F_chi)
            elif name in LOCAL_PARAMETERS:
                dc = -p.c * t / (1.0 + t * t) if name == "tan_theta" else 0.0
                F_p = rheology_along(p.material, t, name, self.chi).F.der
                self.chi_rate[name] = (dc * p.mass * self.points / self.T - F_p) / F_chi
            else:                             # the base condition's parameters do not move chi
                self.chi_rate[name] = np.zeros_like(self.chi)


def temperature_rows(equations, points) -> sp.csr_matrix:
    """d T(xi_k)/dx: the evaluation matrix at the points on the T unknowns (sparse, points x unknowns)."""
    E = equations.space.evaluation_matrix(np.asarray(points, dtype=float))
    if isinstance(equations, CondensedLayerEquations):
        return sp.csr_matrix(E)
    return sp.hstack([sp.csr_matrix(E.shape), E], format="csr")


def velocity_integrand(equations, at: PointLinearisation, parameters):
    """f = G T^(1/2)/phi at the points, its gradient rows (sparse) and df/dp at fixed unknowns."""
    p = equations.parameters
    r, sqrt_T = at.rheology, np.sqrt(at.T)
    G_phi = r.G / r.phi
    f = G_phi.val * sqrt_T
    f_chi, f_T = G_phi.der * sqrt_T, 0.5 * G_phi.val / sqrt_T
    rows = sp.diags(f_chi) @ at.Dchi + sp.diags(f_T) @ at.DT
    partial = {}
    for name in parameters:
        direct = (rheology_along(p.material, p.tan_theta, name, at.chi).G.der / r.phi.val * sqrt_T
                  if name in LOCAL_PARAMETERS else 0.0)
        partial[name] = direct + f_chi * at.chi_rate[name]
    return f, rows, partial


def slip_derivative(equations, base: PointLinearisation, parameters) -> tuple[OutputDerivative, float]:
    """(the derivatives of u_slip, u_slip) of the base condition at the base point ``base`` (a
    BaseState of Duals along T_b, chi_b and each parameter)."""
    p = equations.parameters
    n = 2 + len(parameters)
    unit = np.eye(n)
    chi_b, T_b = float(base.chi[0]), float(base.T[0])
    r = base.rheology
    K_rates, shear_rates = np.zeros(n), np.zeros(n)
    wall = copy.copy(p.base)
    t = p.tan_theta
    for k, name in enumerate(parameters, start=2):
        if name in LOCAL_PARAMETERS:
            K_rates[k] = float(rheology_along(p.material, t, name, base.chi).K.der[0])
            if name == "tan_theta":
                shear_rates[k] = (p.c - p.c * t * t / (1.0 + t * t)) * p.mass
        elif name == "mass":
            shear_rates[k] = t * p.c
        else:
            object.__setattr__(wall, name, Dual(getattr(p.base, name), unit[k]))
    state = BaseState(T=Dual(T_b, unit[0]), chi=Dual(chi_b, unit[1]),
                      phi=Dual(float(r.phi.val[0]), float(r.phi.der[0]) * unit[1]),
                      K=Dual(float(r.K.val[0]), float(r.K.der[0]) * unit[1] + K_rates),
                      shear_stress=Dual(p.base_shear_stress, shear_rates), material=p.material)
    u = wall.slip_velocity(state)
    d = np.broadcast_to(np.asarray(derivative(u), dtype=float), (n,))
    gradient = d[0] * base.DT.toarray()[0] + d[1] * base.Dchi.toarray()[0]
    partial = {name: float(d[k] + d[1] * base.chi_rate[name][0]) for k, name in enumerate(parameters, start=2)}
    return OutputDerivative(gradient, partial), float(value(u))


def output_derivatives(equations, x, parameters, xi_max: float) -> dict[str, OutputDerivative]:
    """The derivatives of ``LAYER_OUTPUTS`` at the solution x, for the layer ``parameters``
    (names of ``equations.parameter_derivative``); ``xi_max`` is the level of T_max."""
    p, space = equations.parameters, equations.space
    M = p.mass
    zeros = {name: 0.0 for name in parameters}
    T_rows = temperature_rows(equations, [1.0, 0.0, xi_max]).toarray()
    out = {name: OutputDerivative(row, dict(zeros)) for name, row in zip(("T_base", "T_top", "T_max"), T_rows)}
    base = PointLinearisation(equations, x, [1.0], parameters)
    chi_row = base.Dchi.toarray()[0]
    out["chi_base"] = OutputDerivative(chi_row, {name: float(base.chi_rate[name][0]) for name in parameters})
    phi_chi = float(base.rheology.phi.der[0])
    out["phi_base"] = OutputDerivative(phi_chi * chi_row, {k: phi_chi * v for k, v in out["chi_base"].partial.items()})
    slip, u_slip = slip_derivative(equations, base, parameters)
    out["slip_velocity"] = slip

    # Q = M u_slip + M^2 sum xi f w on the equations' quadrature
    tables = space.tables
    at = PointLinearisation(equations, x, tables.x.ravel(), parameters)
    f, rows, partial = velocity_integrand(equations, at, parameters)
    w = (tables.x * tables.dx).ravel()
    integral = float(w @ f)
    out["flow_rate"] = OutputDerivative(
        M * slip.gradient + M**2 * (rows.T @ w),
        {name: M * slip.partial[name] + M**2 * float(w @ partial[name])
         + ((u_slip + 2.0 * M * integral) if name == "mass" else 0.0) for name in parameters})

    # u_surface = u_slip + M sum f w on the Gauss table of the profile's sample intervals (``Evaluator.surface_velocity``)
    table = space.sampler().gauss(GAUSS_POINTS)
    at = PointLinearisation(equations, x, table.points, parameters)
    f, rows, partial = velocity_integrand(equations, at, parameters)
    w = table.weights
    out["surface_velocity"] = OutputDerivative(
        slip.gradient + M * (rows.T @ w),
        {name: slip.partial[name] + M * float(w @ partial[name]) + (float(w @ f) if name == "mass" else 0.0)
         for name in parameters})
    return out
