"""Sensitivities of h_stop from the closed form of the linear limit (``physics.hstop``).

Where the flow stops continuously, h_stop = M_stop/phi_o exactly, with M_stop = k lambda^(-1/2),
J1(k) = b J0(k), b = beta_j/(2 phi_c lambda^(1/2)) and lambda = eps^2 D_c Q_c/(2 K_c phi_c^2): the
dense-limit coefficients C_c = c_0 phi_c^2, G_c from (3.6) and Q_c = mu_c G_c^2/(eps^2 D_c) - 1.
Along a direction in (e_n, e_t, tan(theta)) every one of them is a Dual (``physics.parameters``:
the series' derivatives, d eps^2, d tan), lambda and b follow, and dk/db = J0/(J0 - J1/k + b J1)
(``physics.hstop.bessel_stop_root_rate``); along a wall parameter only beta_j moves (the wall's
jammed Robin coefficient on a Dual copy of it). The scene's parameters reach (e_n, e_t, tan, phi_o)
through the bulk state as for a layer (``solvers.sensitivity.scene_directions``):

    dh_stop = dM_stop/phi_o - h_stop dphi_o/phi_o.

The derivatives are exact to rounding (their estimate is a few units of rounding of the value).
Continuation (``solvers.hstop``) reaches the same h_stop to ~1e-11 where the closed form exists;
a wall without a closed-form linear limit has no h_stop sensitivity here.
"""

from __future__ import annotations

import copy

import numpy as np

from ..errors import InvalidInputError
from ..physics.constitutive import rheology_of
from ..physics.dual import Dual, derivative, sqrt, value
from ..physics.hstop import bessel_stop_root, bessel_stop_root_rate, dense_limit_hstop, stop_rate
from ..physics.material import Material
from ..physics.models import COEFFICIENT_NAMES
from ..physics.bulk import BulkState, dense_limit
from ..physics.parameters import LOCAL_PARAMETERS, direction
from ..scene import Scene, bulk_for
from .sensitivity import Sensitivities, scene_directions, scene_parameters

#: how many units of rounding of the value the closed-form derivative is taken to carry
ROUNDING_UNITS = 100.0


def stop_mass_rates(material: Material, state: BulkState, base) -> dict[str, float]:
    """dM_stop/d(name) at fixed phi_o for name in e_n, e_t, tan_theta and the base's parameters."""
    phi_c, t, eps2 = material.pair.phi_c, state.tan_theta, material.eps2
    stop = dense_limit_hstop(material, state, base)
    limit = dense_limit(material, t, phi_c)
    beta_j = base.jammed_robin_coefficient(material, limit, t)

    def M_along(lam, beta):
        b = beta / (2.0 * phi_c * sqrt(lam))
        k = bessel_stop_root(float(value(b)))
        k_dual = Dual(k, bessel_stop_root_rate(k, float(value(b))) * derivative(b))
        return k_dual / sqrt(lam)

    rates = {}
    for name in LOCAL_PARAMETERS:
        d = direction(material, name)
        rows = d.coefficients             # the dense coefficient C_c = c_0 phi_c^2 and its rate
        rate = (lambda n: 0.0) if rows is None else (lambda n: rows.matrix[rows.names.index(n), 0] * phi_c**2)
        c = {n: Dual(material.coefficient(n).dense(phi_c), rate(n)) for n in COEFFICIENT_NAMES}
        e2 = Dual(eps2, d.eps2)
        r = rheology_of(c, Dual(t, d.tan_theta), e2, phi_c, np.inf)
        M = M_along(stop_rate(e2, c["D"], c["K"], r.Q, phi_c), beta_j)
        rates[name] = float(derivative(M))
    for name in base.parameter_names:
        wall = copy.copy(base)
        object.__setattr__(wall, name, Dual(getattr(base, name), 1.0))
        beta = wall.jammed_robin_coefficient(material, limit, t)
        rates[name] = float(derivative(M_along(stop.lam, beta)))
    return rates


def hstop_sensitivities(scene: Scene) -> Sensitivities:
    """d h_stop and d M_stop in the scene's parameters but h (e_n, e_t, phi_o or theta_deg, the
    base's), from the closed form; raises as ``physics.hstop.dense_limit_hstop`` where it has none."""
    state = bulk_for(scene)
    base = scene.base_condition
    if base.jammed_robin_coefficient(scene.material, dense_limit(scene.material, state.tan_theta,
                                                                 scene.material.pair.phi_c), state.tan_theta) is None:
        raise InvalidInputError(f"the {base.name} base has no closed-form linear limit: no h_stop sensitivities")
    stop = dense_limit_hstop(scene.material, state, base)
    rates = stop_mass_rates(scene.material, state, base)
    values = {"h_stop": {}, "M_stop": {}}
    for name, d in scene_directions(scene, state).items():
        if name == "h":
            continue
        dM = sum(weight * rates[j] for j, weight in d.layer.items() if j in rates)
        values["M_stop"][name] = dM
        values["h_stop"][name] = dM / state.phi_o - stop.h_stop * d.phi_o / state.phi_o
    rounding = ROUNDING_UNITS * np.finfo(float).eps
    estimate = {q: {k: rounding * abs(v) for k, v in row.items()} for q, row in values.items()}
    return Sensitivities(values, estimate, tuple(n for n in scene_parameters(scene) if n != "h"),
                         "closed form of the linear limit, differentiated exactly (Dual numbers and dk/db); "
                         f"estimate {ROUNDING_UNITS:g} units of rounding")
