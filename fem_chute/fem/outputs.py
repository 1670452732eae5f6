"""Quantities derived from a discrete solution (chi, T) on xi = m/M in [0, 1].

Heights and velocity follow from the overburden coordinate, dm = -phi dy:

    y(m) = int_m^M dm'/phi                                (height above the base, d)
    u(m) = u_slip + int_m^M G T^(1/2) / phi dm'            (gamma_dot = G T^(1/2); u_slip of the base condition)
    Q    = int_0^M u dm = M u_slip + int_0^M m G T^(1/2) / phi dm   (particle volume flux per width, d^2 (g d)^(1/2))

y diverges logarithmically at the free surface (phi ~ m there: the isothermal
exponential atmosphere), so profiles start at the first sample point below it
and the surface height is reported as the level where phi = phi_o/2. The
flux uses integration by parts so that it is a single quadrature (finite: G/phi
stays bounded as phi -> 0). Heat flux (upward): q = -K dT/dy = K_phi T^(1/2) phi dT/dm.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..physics.constitutive import rheology
from ..physics.dual import value
from ..results import PROFILE_FIELDS, Profiles

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(12)


class Evaluator:
    """Evaluation of a solution x of ``equations`` (mixed or condensed) at points and by quadrature."""

    def __init__(self, equations, x):
        self.eq = equations
        self.x = x
        self.p = equations.parameters
        self.T_dofs = equations.temperature_dofs(x)
        self.space = equations.space

    @cached_property
    def slip_velocity(self) -> float:
        """The layer's velocity over the base, (g d)^(1/2) (``physics.base``; 0: no slip)."""
        return float(value(self.p.base.slip_velocity(self.eq.base_state(self.x))))

    def at(self, xi):
        """(chi, T) at points xi."""
        return self.eq.fields_at(np.atleast_1d(np.asarray(xi, dtype=float)), self.x)

    def _integrand_points(self, a, b):
        """Gauss points and weights on the intervals [a_i, b_i] (vectorised)."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        half = 0.5 * (b - a)
        pts = 0.5 * (a + b)[:, None] + half[:, None] * _GAUSS_X[None, :]
        return pts, half[:, None] * _GAUSS_W[None, :]

    def _local(self, chi, T):
        r = rheology(self.p.material, self.p.tan_theta, chi=chi)
        return r.phi.val, r.G.val, r.K.val

    def cumulative_from_base(self, xi, integrand):
        """int_xi^1 integrand(chi, T, phi, G) dxi' at sorted points xi (xi[-1] = 1)."""
        pts, w = self._integrand_points(xi[:-1], xi[1:])
        chi, T = self.at(pts.ravel())
        phi, G, _ = self._local(chi, T)
        pieces = (integrand(chi, T, phi, G).reshape(pts.shape) * w).sum(axis=1)
        return np.append(np.cumsum(pieces[::-1])[::-1], 0.0)

    def flow_rate(self) -> float:
        """Q = M u_slip + M^2 int_0^1 xi G T^(1/2)/phi dxi on the equations' own quadrature."""
        basis = self.space.basis
        chi, T = self.eq.quadrature_fields(self.x)
        phi, G, _ = self._local(chi, T)
        xi = basis.mapping.F(basis.X)[0]
        return float(self.p.mass * self.slip_velocity + self.p.mass**2 * np.sum(xi * G * np.sqrt(T) / phi * basis.dx))

    def maximum_temperature(self, sample_xi, sample_T):
        """(T_max, xi at T_max), polished by a bounded search around the best sample."""
        k = int(np.argmax(sample_T))
        lo, hi = sample_xi[max(k - 1, 0)], sample_xi[min(k + 1, sample_xi.size - 1)]
        if hi <= lo:
            return float(sample_T[k]), float(sample_xi[k])
        # T alone: the condensed form would otherwise invert the density at every trial point
        temperature = lambda s: float((self.space.evaluation_matrix([s]) @ self.T_dofs)[0])
        found = minimize_scalar(lambda s: -temperature(s), bounds=(lo, hi), method="bounded",
                                options={"xatol": 1e-13 * max(hi, 1e-300)})
        if -found.fun >= sample_T[k]:
            return float(-found.fun), float(found.x)
        return float(sample_T[k]), float(sample_xi[k])

    def level_of_density(self, phi_target: float, sample_xi, sample_phi):
        """The xi below the free surface where phi first reaches phi_target (None if never)."""
        above = np.nonzero(sample_phi >= phi_target)[0]
        if above.size == 0 or above[0] == 0:
            return None
        i = above[0]

        def f(s):
            chi, T = self.at(s)
            return float(self._local(chi, T)[0][0]) - phi_target

        return brentq(f, sample_xi[i - 1], sample_xi[i], xtol=1e-15)

    def height_above_base(self, xi: float) -> float:
        """y at a single level xi, integrated element by element (the bottom layer needs it)."""
        if xi >= 1.0:
            return 0.0
        nodes = self.space.nodes
        pts = np.concatenate([[xi], nodes[nodes > xi]])
        return float(self.p.mass * self.cumulative_from_base(pts, lambda chi, T, phi, G: 1.0 / phi)[0])

    def fields(self, per_element: int | None = None) -> dict[str, np.ndarray]:
        """The profile fields of ``results.PROFILE_FIELDS`` but the scaled ones, and ``xi``, at the
        vertices and interior sample points from the free surface (excluded) down."""
        sampler = self.space.sampler(per_element)
        xi = sampler.points[1:]       # y is infinite at xi = 0 (the free surface)
        chi, T = self.at(xi)
        dT = sampler.gradients(self.T_dofs)[1:] / self.p.mass
        r = rheology(self.p.material, self.p.tan_theta, chi=chi)
        phi, G, K = r.phi.val, r.G.val, r.K.val
        M = self.p.mass
        y = M * self.cumulative_from_base(xi, lambda c, t, ph, g: 1.0 / ph)
        u = self.slip_velocity + M * self.cumulative_from_base(xi, lambda c, t, ph, g: g * np.sqrt(t) / ph)
        pressure = self.p.c * M * xi
        return dict(xi=xi, m=M * xi, y=y, phi=phi, chi=chi, T=T, strain_rate=G * np.sqrt(T), velocity=u,
                    pressure=pressure, shear_stress=self.p.tan_theta * pressure, heat_flux=K * np.sqrt(T) * phi * dT)

    def surface_velocity(self) -> float:
        return float(self.slip_velocity + self.p.mass * self.cumulative_from_base(
            self.space.nodes, lambda c, t, ph, g: g * np.sqrt(t) / ph)[0])


def base_upwards(fields: dict, T_scale: float, strain_rate_scale: float) -> Profiles:
    """Profiles from ``Evaluator.fields``: the scaled fields T* = T/T_scale (7.1) and
    strain_rate* = strain_rate/strain_rate_scale (7.2) added, every array from the base upwards."""
    scaled = {**fields, "T_star": fields["T"] / T_scale, "strain_rate_star": fields["strain_rate"] / strain_rate_scale}
    return Profiles(**{q.name: scaled[q.name][::-1] for q in PROFILE_FIELDS})
