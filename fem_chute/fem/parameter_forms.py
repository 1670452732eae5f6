"""d residual / d(e_n, e_t, tan(theta)) at fixed unknowns, for the mixed and condensed forms.

The residuals of ``forms`` depend on the material and the inclination only through the
pointwise coefficients F, a = K_phi phi T^(1/2), b = S T^(3/2)/phi, through the load
c M xi (c = 6 cos(theta)/pi) and, at the base, through the base condition's state (K_phi and
the shear stress sigma_w = tan(theta) c M). At fixed unknowns, along a parameter s:

    mixed (chi, T fixed)       dR_mom = int (F_s T - c_s M xi) q,
                               dR_en  = int (a_s T' v'/M^2 - b_s v) + (dq/ds)/M v(1);
    condensed (T fixed)        chi moves along the momentum balance F(chi; s) T = c M xi:
                               chi_s = (c_s M xi/T - F_s)/F_chi, and a, b, K_phi, phi take their
                               total derivatives a_s + a_chi chi_s, ... (the base the same with xi = 1).

F_s, K_s, S_s at fixed chi are exact Dual derivatives (``physics.parameters``). A wall sees the
material through its BaseState (K_phi, chi, phi, T, sigma_w), which carries the derivative; a wall
whose flux read e_n or e_t from ``BaseState.material`` directly would need that dependence added here. The derivative
is evaluated by the reference formulas on either backend: it is needed once per solution, not
per Newton step (the compiled residual agrees with the reference to rounding).
"""

from __future__ import annotations

import numpy as np

from ..physics.base import BaseState
from ..physics.constitutive import rheology
from ..physics.dual import Dual, derivative
from ..physics.parameters import rheology_along


def local_parameter_derivative(equations, x, name: str, *, condensed: bool) -> np.ndarray:
    """d residual/d(name) at fixed x, name one of ``physics.parameters.LOCAL_PARAMETERS``, for
    ``equations`` (mixed: ``condensed=False``; condensed: True)."""
    p, space = equations.parameters, equations.space
    tables, i, M = space.tables, space.base_dof, p.mass
    chi_q, T_q = equations.quadrature_fields(x)
    dT_q = tables.values(equations.temperature_dofs(x))[1]
    chi_b, T_b = equations.base_values(x)
    chi = np.append(np.ravel(chi_q), chi_b)
    T = np.append(np.ravel(T_q), T_b)
    xi = np.append(tables.x.ravel(), 1.0)
    r = rheology(p.material, p.tan_theta, chi=chi)                 # d/dchi
    s = rheology_along(p.material, p.tan_theta, name, chi)         # d/d(name) at fixed chi
    t = p.tan_theta
    dc = -p.c * t / (1.0 + t * t) if name == "tan_theta" else 0.0  # c = 6/(pi (1 + t^2)^(1/2))
    chi_s = (dc * M * xi / T - s.F.der) / r.F.der if condensed else 0.0 * chi
    K_phi, S_per_phi = r.K * r.phi, r.S / r.phi
    sqrt_T = np.sqrt(T)
    a_s = (s.K.der * r.phi.val + K_phi.der * chi_s) * sqrt_T
    b_s = (s.S.der / r.phi.val + S_per_phi.der * chi_s) * T * sqrt_T
    shape = tables.x.shape
    r_en = tables.vector(-b_s[:-1].reshape(shape), a_s[:-1].reshape(shape) * dT_q / M**2)
    d_shear = ((p.c + t * dc) if name == "tan_theta" else 0.0) * M
    base = BaseState(T=T_b, chi=Dual(chi_b, chi_s[-1]), phi=Dual(r.phi.val[-1], r.phi.der[-1] * chi_s[-1]),
                     K=Dual(r.K.val[-1], s.K.der[-1] + r.K.der[-1] * chi_s[-1]),
                     shear_stress=Dual(p.base_shear_stress, d_shear), material=p.material)
    r_en[i] += float(derivative(p.base.flux(base))) / M
    if condensed:
        return r_en
    r_mom = tables.vector((s.F.der[:-1] * T[:-1] - dc * M * xi[:-1]).reshape(shape))
    return np.concatenate([r_mom, r_en])
