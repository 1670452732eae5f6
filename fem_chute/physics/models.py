"""Particle models: the viscometric coefficients of Table 1.

Every coefficient of Table 1 has the form

    C_phi(phi, chi) = phi * sum_k c_k X^(1 - k),     X = phi * chi,        (*)

a Laurent polynomial in X = phi chi times phi: c_0 is the collisional
(dense) part, c_1 the mixed part and c_2, c_3 the kinetic part. Writing the
model this way makes the dense-limit coefficients of (4.14) and the expansions
(3.12) exact and explicit:

* (4.14): as chi -> infinity, C_phi -> C_c chi with C_c = c_0 phi^2.
* (3.12): C_phi = c_0 phi^2 chi + c_1 phi + c_2 / chi + c_3 / (phi chi^2).
  The printed (3.12) reads "C_0 chi + C_1/phi + C_2/(phi^2 chi)", which differs
  from Table 1 by a factor phi^2 in every term; Table 1 and (*) are used here
  (``tests/test_models.py::test_expansion_312_reproduces_table_1``).

Because each coefficient is phi times a function of X, the bulk relation (3.11)
depends on the density only through X_o = phi_o chi_o (section 3).

A :class:`ParticleModel` maps (eps^2, a_t) to the five coefficient series; a
user may define another model the same way. Units: particle mass = diameter =
g = 1; all coefficients are dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

COEFFICIENT_NAMES = ("p", "mu", "D", "K", "B")


@dataclass(frozen=True)
class LaurentCoefficient:
    """A coefficient C(phi, chi) = phi * sum_k c[k] * (phi chi)^(1 - k), form (*)."""

    c: tuple[float, ...]

    def __call__(self, phi, chi):
        """Evaluate at (phi, chi); both may be Dual numbers carrying a derivative."""
        x = phi * chi
        total = 0.0
        for k, ck in enumerate(self.c):
            total = total + (ck if k == 1 else ck * x ** (1 - k))
        return phi * total

    def dense(self, phi):
        """Dense-limit coefficient C_c = c_0 phi^2 of (4.14), so C -> C_c chi."""
        return self.c[0] * phi**2


class LaurentSet:
    """Several coefficients of form (*) evaluated together at the same (phi, chi).

    The powers X^(1 - k) and their derivatives are formed once and each coefficient is a
    weighted sum of them: the cost of an evaluation is a fixed number of array operations
    on (coefficients, points) arrays instead of a dozen Dual operations per coefficient,
    which dominates the rheology at the few hundred quadrature points of a layer mesh.
    """

    def __init__(self, coefficients: dict[str, LaurentCoefficient]):
        self.names = tuple(coefficients)
        terms = max(len(c.c) for c in coefficients.values())
        #: c[k] of every coefficient (rows), zero-padded to the longest series
        self.matrix = np.zeros((len(self.names), terms))
        for i, c in enumerate(coefficients.values()):
            self.matrix[i, :len(c.c)] = c.c

    def __call__(self, phi, chi) -> dict:
        """{name: Dual} at Dual (phi, chi) (plain numbers are lifted with a zero derivative).
        Equal to LaurentCoefficient's evaluation up to rounding (the sums run in another order)."""
        from .dual import Dual

        phi, chi = Dual.lift(phi), Dual.lift(chi)
        x = np.asarray(phi.val * chi.val, dtype=float)
        dx = phi.der * chi.val + phi.val * chi.der
        terms = self.matrix.shape[1]
        inverse = 1.0 / x
        powers = np.empty((terms, x.size))           # X^(1 - k), k = 0, 1, ...
        powers[0] = x.ravel()
        if terms > 1:
            powers[1] = 1.0
        for k in range(2, terms):
            powers[k] = powers[k - 1] * inverse.ravel()
        shape = (len(self.names),) + x.shape
        total = (self.matrix @ powers).reshape(shape)
        # d X^(1 - k)/dX = (1 - k) X^(1 - k)/X
        d_total = ((self.matrix * (1.0 - np.arange(terms))) @ powers).reshape(shape) * (inverse * dx)
        val = phi.val * total
        der = phi.der * total + phi.val * d_total
        return {name: Dual(val[i], der[i]) for i, name in enumerate(self.names)}


@dataclass(frozen=True)
class ParticleModel:
    """A particle model: (eps^2, a_t) -> {'p','mu','D','K','B'} -> LaurentCoefficient.

    ``coefficients`` must return all five of ``COEFFICIENT_NAMES``.
    """

    name: str
    coefficients: Callable[[float, float], dict[str, LaurentCoefficient]]

    def series(self, eps2: float, a_t: float) -> dict[str, LaurentCoefficient]:
        coeffs = self.coefficients(eps2, a_t)
        missing = set(COEFFICIENT_NAMES) - set(coeffs)
        if missing:
            raise ValueError(f"particle model {self.name!r} lacks coefficients {sorted(missing)}")
        return coeffs


#: 144 / pi^(3/2), the prefactor of D_phi in Table 1
_D_PREFACTOR = 144.0 / np.pi**1.5


def _pressure(eps2: float) -> LaurentCoefficient:
    """p_phi = (6 phi / pi)(1 + 2 (2 - eps^2) phi chi), Table 1 (both models)."""
    return LaurentCoefficient((12.0 / np.pi * (2.0 - eps2), 6.0 / np.pi))


def _rough(eps2: float, a_t: float) -> dict[str, LaurentCoefficient]:
    """Table 1, rough nearly elastic spheres."""
    return {
        "p": _pressure(eps2),
        "mu": LaurentCoefficient((3.112, 0.892, 0.195)),
        "D": LaurentCoefficient((_D_PREFACTOR * (1.0 + a_t),)),
        "K": LaurentCoefficient((19.27, 5.015, 1.014)),
        "B": LaurentCoefficient((-1.05, -0.191, 0.04094, 0.00433)),
    }


def _partially_rough(eps2: float, a_t: float) -> dict[str, LaurentCoefficient]:
    """Table 1, partially rough nearly elastic spheres."""
    return {
        "p": _pressure(eps2),
        "mu": LaurentCoefficient((2.464, 0.713, 0.196)),
        "D": LaurentCoefficient((_D_PREFACTOR * (1.0 + a_t / 4.0),)),
        "K": LaurentCoefficient((12.426, 3.781, 0.719)),
        "B": LaurentCoefficient((-1.43367, -0.01752, 0.09601, 0.00292)),
    }


ROUGH = ParticleModel("rough", _rough)
PARTIALLY_ROUGH = ParticleModel("partially-rough", _partially_rough)
PARTICLE_MODELS = {m.name: m for m in (ROUGH, PARTIALLY_ROUGH)}


def particle_model(name_or_object) -> ParticleModel:
    """Return a particle model from its name ('rough', 'partially-rough') or itself."""
    from ..errors import InvalidInputError

    if isinstance(name_or_object, ParticleModel):
        return name_or_object
    if isinstance(name_or_object, str):
        key = name_or_object.lower().replace("_", "-")
        if key in PARTICLE_MODELS:
            return PARTICLE_MODELS[key]
    raise InvalidInputError(
        f"unknown particle model {name_or_object!r}; valid: {', '.join(PARTICLE_MODELS)}")


__all__ = ["LaurentCoefficient", "LaurentSet", "ParticleModel", "ROUGH", "PARTIALLY_ROUGH",
           "PARTICLE_MODELS", "particle_model", "COEFFICIENT_NAMES"]
