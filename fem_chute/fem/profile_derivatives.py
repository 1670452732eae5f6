"""The profiles T, phi and u at given heights y, with their derivatives in unknowns and parameters.

The discrete solution lives on xi = m/M; a measurement is at a height y above the base, and
y(xi) = M int_xi^1 dxi'/phi. The level of a height is found by Newton on y(xi) = y_i (from the
interpolated sampled profile); at that level, along a change (dx, dp),

    dy|_xi = (dM/M) y + M int_xi^1 (-phi_chi/phi^2) dchi dxi',    dxi = (phi/M) dy|_xi

(the level moves so that the height stays y_i: dy/dxi = -M/phi), and

    dT(y_i)   = dT(xi_i) + T'(xi_i) dxi,
    dphi(y_i) = phi_chi (dchi(xi_i) + chi'(xi_i) dxi),
    du(y_i)   = du_slip + dM int_xi^1 f + M int_xi^1 df - M f(xi_i) dxi,   f = G T^(1/2)/phi,

with dchi, dT at points from ``output_derivatives.PointLinearisation`` (the condensed chi moving
along the momentum balance; there chi' = (c M - F T')/(F_chi T)). The integrals use Gauss points
between the sorted union of the mesh nodes and the levels, as ``outputs.Evaluator`` does.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError
from .condensed import CondensedLayerEquations
from .output_derivatives import PointLinearisation, slip_derivative, velocity_integrand
from .outputs import Evaluator, interval_gauss

#: the profile fields that can be measured, by their ``results.PROFILE_FIELDS`` names
MEASURABLE = ("T", "phi", "velocity")


class HeightProfile:
    """The fields at heights ``y`` (d, from the base) of the solution x of ``equations``:
    ``values[field]`` and, per layer parameter p, ``rows[field]`` (d/dx, dense, heights x
    unknowns) and ``partial[field][p]`` (d/dp at fixed x), for the fields of ``MEASURABLE``."""

    def __init__(self, equations, x, y, parameters):
        p, space = equations.parameters, equations.space
        M = p.mass
        y = np.asarray(y, dtype=float)
        evaluator = Evaluator(equations, x)
        sampled = evaluator.fields()
        top = float(sampled["y"][0])
        if np.any(y < 0) or np.any(y > top) or not np.all(np.isfinite(y)):
            raise InvalidInputError(f"measurement heights must lie in [0, {top:.6g}] d (the base to the top sample "
                                    f"of this layer), got [{np.min(y):.6g}, {np.max(y):.6g}]")
        xi = np.interp(y, sampled["y"][::-1], sampled["xi"][::-1])
        for _ in range(4):                                 # Newton on y(xi) = y_i
            heights = evaluator.heights_above_base(xi)
            phi = PointLinearisation(equations, x, xi, ()).rheology.phi.val
            xi = np.clip(xi + (heights - y) * phi / M, 1e-300, 1.0)
        self.xi = xi
        names = tuple(parameters)
        at = PointLinearisation(equations, x, xi, names)
        r = at.rheology
        phi, phi_chi = r.phi.val, r.phi.der

        # Gauss points of the intervals between the sorted levels and nodes, and which lie above each level
        breaks = np.unique(np.concatenate([xi, space.nodes]))
        points, weights = interval_gauss(breaks[:-1], breaks[1:])
        gauss = PointLinearisation(equations, x, points.ravel(), names)
        w = weights.ravel()
        above = (points.ravel()[None, :] >= xi[:, None]) * w[None, :]          # int_xi^1 as a weight matrix
        inverse_phi = 1.0 / gauss.rheology.phi.val
        y_here = M * above @ inverse_phi
        dinv = -gauss.rheology.phi.der * inverse_phi**2                       # d(1/phi)/dchi
        dy_rows = M * (above * dinv[None, :]) @ gauss.Dchi.toarray()
        dy_partial = {n: M * above @ (dinv * gauss.chi_rate[n]) + (y_here / M if n == "mass" else 0.0) for n in names}
        move = phi / M                                                         # dxi per dy|_xi

        # T and phi at the levels
        E_prime = space.evaluation_matrix(xi, derivative=True)
        T_slope = E_prime @ equations.temperature_dofs(x)
        if isinstance(equations, CondensedLayerEquations):
            F, F_chi = r.F.val, r.F.der
            chi_slope = (p.c * M - F * T_slope) / (F_chi * at.T)
        else:
            chi_slope = E_prime @ x[: space.N]
        DT, Dchi = at.DT.toarray(), at.Dchi.toarray()
        self.values = {"T": at.T, "phi": phi}
        self.rows = {"T": DT + (T_slope * move)[:, None] * dy_rows,
                     "phi": phi_chi[:, None] * (Dchi + (chi_slope * move)[:, None] * dy_rows)}
        self.partial = {"T": {n: T_slope * move * dy_partial[n] for n in names},
                        "phi": {n: phi_chi * (at.chi_rate[n] + chi_slope * move * dy_partial[n]) for n in names}}

        # the velocity
        f, f_rows, f_partial = velocity_integrand(equations, gauss, names)
        f_here = velocity_integrand(equations, at, ())[0]
        slip, u_slip = slip_derivative(equations, PointLinearisation(equations, x, [1.0], names), names)
        integral = above @ f
        self.values["velocity"] = u_slip + M * integral
        self.rows["velocity"] = (slip.gradient[None, :] + M * (above @ f_rows.toarray())
                                 - (M * f_here * move)[:, None] * dy_rows)
        self.partial["velocity"] = {
            n: slip.partial[n] + M * above @ f_partial[n] - M * f_here * move * dy_partial[n]
            + (integral if n == "mass" else 0.0) for n in names}

