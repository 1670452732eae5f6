"""Derivatives of the local rheology and of the bulk state in the material and the inclination.

The material enters the equations only through Table 1's coefficient series and eps^2
(``physics.models``): e_n through eps^2 = 1 - e_n (the pressure's c_0 and the dissipation term
eps^2 D of S) and through a_t = (1 - e_t)/(1 - e_n) (the dissipation's c_0), e_t through a_t.
A particle model is a function (eps^2, a_t) -> series; evaluated on Dual numbers it gives
the exact derivatives dc_k/d(e_n) and dc_k/d(e_t) of every coefficient, for any model written
as formulas. Since each coefficient is linear in its c_k,

    dC/d(parameter) at fixed (phi, chi) = phi sum_k (dc_k/d parameter) (phi chi)^(1 - k),

the same Laurent form with the derivative coefficients. A :class:`Direction` holds these
together with d eps^2 and d tan(theta); ``rheology_along`` evaluates the rheology (3.6) at a
fixed state with every quantity a Dual along it (the exact partial derivative at fixed chi,
phi), and ``inclination_along`` does the same for the bulk inclination (3.11) at fixed phi_o.

Units: derivatives per unit of e_n, e_t (dimensionless) and per unit of tan(theta).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InvalidInputError
from .bulk import balance_inclination
from .constitutive import Rheology, coefficient_set, rheology_of
from .dual import Dual, derivative
from .material import Material
from .models import COEFFICIENT_NAMES, LaurentCoefficient, LaurentSet

#: the material's parameters a derivative can be taken in
MATERIAL_PARAMETERS = ("e_n", "e_t")
#: the parameters of the local rheology: the material's and the inclination
LOCAL_PARAMETERS = MATERIAL_PARAMETERS + ("tan_theta",)


@dataclass(frozen=True)
class Direction:
    """A direction in (e_n, e_t, tan(theta)): the coefficient series' derivatives along it (None:
    unchanged), d eps^2 and d tan(theta)."""

    coefficients: LaurentSet | None
    eps2: float
    tan_theta: float


@lru_cache(maxsize=64)
def direction(material: Material, name: str) -> Direction:
    """The unit direction d/d(name), name one of ``LOCAL_PARAMETERS``, at ``material``."""
    if name == "tan_theta":
        return Direction(None, 0.0, 1.0)
    if name == "e_n":            # eps^2 = 1 - e_n, a_t = (1 - e_t)/(1 - e_n)
        d_eps2, d_a_t = -1.0, material.a_t / material.eps2
    elif name == "e_t":
        d_eps2, d_a_t = 0.0, -1.0 / material.eps2
    else:
        raise InvalidInputError(f"no local parameter {name!r}; valid: {', '.join(LOCAL_PARAMETERS)}")
    series = material.model.series(Dual(material.eps2, d_eps2), Dual(material.a_t, d_a_t))
    rates = {n: LaurentCoefficient(tuple(float(derivative(ck)) for ck in series[n].c)) for n in COEFFICIENT_NAMES}
    return Direction(LaurentSet(rates), d_eps2, 0.0)


def _coefficients_along(material: Material, d: Direction, phi, chi, names=COEFFICIENT_NAMES) -> dict:
    """The coefficients at the fixed state (phi, chi) as Duals along ``d``."""
    values = coefficient_set(material)(phi, chi)
    rates = d.coefficients(phi, chi) if d.coefficients is not None else None
    return {n: Dual(values[n].val, rates[n].val if rates is not None else 0.0 * values[n].val) for n in names}


def rheology_along(material: Material, tan_theta: float, name: str, chi) -> Rheology:
    """The rheology at fixed chi (arrays), each quantity a Dual whose derivative is d/d(name) at
    fixed chi and phi, name one of ``LOCAL_PARAMETERS``. The pair function has no parameters,
    so phi(chi) is unchanged."""
    chi = np.asarray(chi, dtype=float)
    phi = material.pair.phi(chi)
    d = direction(material, name)
    c = _coefficients_along(material, d, phi, chi)
    return rheology_of(c, Dual(tan_theta, d.tan_theta), Dual(material.eps2, d.eps2), Dual(phi, 0.0 * phi),
                       Dual(chi, 0.0 * chi))


def inclination_along(material: Material, phi_o: float, name: str) -> float:
    """d tan(theta)/d(name) of the bulk state (3.11) at fixed phi_o, name 'e_n' or 'e_t'."""
    if name not in MATERIAL_PARAMETERS:
        raise InvalidInputError(f"the bulk inclination depends on the material's {', '.join(MATERIAL_PARAMETERS)} "
                                f"and phi_o, not on {name!r}")
    chi_o = float(material.pair.chi(phi_o))
    d = direction(material, name)
    c = _coefficients_along(material, d, phi_o, chi_o, ("mu", "D", "p", "B"))
    return float(derivative(balance_inclination(c, Dual(material.eps2, d.eps2))))
