"""Profiles of a state of the time-dependent layer, at sample points from the base upwards.

The density follows (D3) at each point from (P, T, w); heights y(m) = int_m^M V dm' (V = 1/phi)
are integrated with 4-point Gauss rules on every interval between sample points, so they are
accurate to the quadrature wherever V is smooth. The free surface (m = 0, y = infinity) is
left out, as in the steady profiles.
"""

from __future__ import annotations

import numpy as np

from ..physics.local_state import local_state
from .dynamics import LayerDynamics

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)


def _fields(dynamics: LayerDynamics, y, xi):
    """(T, w, local state) at levels xi > 0."""
    p = dynamics.parameters
    u_dofs, T_dofs = dynamics.split(y)
    T = dynamics.space.evaluation_matrix(xi) @ T_dofs
    w = -(dynamics.space.evaluation_matrix(xi, derivative=True) @ u_dofs) / p.mass
    return T, w, local_state(p.material, p.c * p.mass * xi, T, w)


def profiles(dynamics: LayerDynamics, y, per_element: int | None = None) -> dict[str, np.ndarray]:
    """m, y, phi, chi, T, velocity, strain rate, shear stress, stress ratio sigma/P and upward heat
    flux at the vertices and ``per_element`` interior points per element (default the degree),
    ordered from the base upwards (units as in ``results.Profiles``)."""
    p, space = dynamics.parameters, dynamics.space
    xi = space.sampler(per_element).points[1:]          # the free surface excluded
    T, w, s = _fields(dynamics, y, xi)
    a, b = xi[:-1], xi[1:]
    half = 0.5 * (b - a)
    gauss = 0.5 * (a + b)[:, None] + half[:, None] * _GAUSS_X[None, :]
    V = _fields(dynamics, y, gauss.ravel())[2].V.val.reshape(gauss.shape)
    pieces = p.mass * (V * half[:, None] * _GAUSS_W[None, :]).sum(axis=1)
    height = np.append(np.cumsum(pieces[::-1])[::-1], 0.0)
    u = space.evaluation_matrix(xi) @ dynamics.split(y)[0]
    dT = (space.evaluation_matrix(xi, derivative=True) @ dynamics.split(y)[1]) / p.mass
    P = p.c * p.mass * xi
    fields = {"m": p.mass * xi, "y": height, "phi": s.phi.val, "chi": s.chi.val, "T": T, "velocity": u,
              "strain_rate": s.phi.val * w, "shear_stress": s.sigma.val, "stress_ratio": s.sigma.val / P,
              "pressure": P, "heat_flux": s.a.val * dT}
    return {name: values[::-1] for name, values in fields.items()}
