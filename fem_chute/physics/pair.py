"""Pair distribution functions at contact, chi(phi).

A pair function is anything satisfying :class:`PairFunction`: chi(phi), its
inverse phi(chi) and both derivatives, vectorised over numpy arrays, plus the
density ``phi_c`` at which chi diverges and the dilute value ``chi_0 = chi(0)``.
A user can plug in another closure (Ma--Ahmadi, Lun--Savage, ...) by writing a
small class with these members; nothing else in the package needs to change.

Volume fraction phi is dimensionless; chi is dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

#: random close packing used by Torquato's closure (eq. 2.7)
PHI_RCP = 0.64
#: freezing density used by Torquato's closure (eq. 2.7)
PHI_FREEZE = 0.49


@runtime_checkable
class PairFunction(Protocol):
    """Interface of a pair distribution function at contact."""

    name: str

    @property
    def phi_c(self) -> float:
        """Volume fraction at which chi diverges."""

    @property
    def chi_0(self) -> float:
        """chi at phi = 0 (the smallest admissible chi)."""

    def chi(self, phi): ...

    def dchi_dphi(self, phi): ...

    def phi(self, chi): ...

    def dphi_dchi(self, chi): ...


@dataclass(frozen=True)
class CarnahanStarling:
    """Carnahan--Starling pair function, eq. (2.6): chi = (2 - phi) / (2 (1 - phi)^3).

    It diverges only at the unphysical phi = 1, so ``phi_c`` is 1: in the dense
    limit chi -> infinity the layer compacts towards phi = 1 with this closure.
    The inverse has no closed form and is computed by Newton's method on the
    cubic (monotone on 0 <= phi < 1).
    """

    name: str = "carnahan-starling"

    @property
    def phi_c(self) -> float:
        return 1.0

    @property
    def chi_0(self) -> float:
        return 1.0

    def chi(self, phi):
        phi = np.asarray(phi, dtype=float)
        return (2.0 - phi) / (2.0 * (1.0 - phi) ** 3)

    def dchi_dphi(self, phi):
        phi = np.asarray(phi, dtype=float)
        return (5.0 - 2.0 * phi) / (2.0 * (1.0 - phi) ** 4)

    def phi(self, chi):
        chi = np.asarray(chi, dtype=float)
        # q = 1 - phi solves 2 chi q^3 - q - 1 = 0; start from the dense root
        # q = (1/chi)^(1/3) scale, which Newton refines monotonically.
        q = np.maximum(np.cbrt(1.0 / chi), 1e-300)
        for _ in range(60):
            f = 2.0 * chi * q**3 - q - 1.0
            dq = f / (6.0 * chi * q**2 - 1.0)
            q = q - dq
            if np.all(np.abs(dq) <= 4e-16 * np.abs(q)):
                break
        return 1.0 - q

    def dphi_dchi(self, chi):
        return 1.0 / self.dchi_dphi(self.phi(chi))


@dataclass(frozen=True)
class Torquato:
    """Torquato's high-density pair function, eq. (2.7).

    chi = chi_f (phi_c - phi_f) / (phi_c - phi), chi_f the Carnahan--Starling
    value at phi_f; it inverts in closed form, phi = phi_c - c_T / chi with
    c_T = chi_f (phi_c - phi_f). As in the paper it is used at all densities,
    so chi(0) = c_T / phi_c = 1.334, not 1.
    """

    name: str = "torquato"
    phi_c_value: float = PHI_RCP
    phi_f: float = PHI_FREEZE

    @property
    def phi_c(self) -> float:
        return self.phi_c_value

    @property
    def c_T(self) -> float:
        chi_f = (2.0 - self.phi_f) / (2.0 * (1.0 - self.phi_f) ** 3)
        return chi_f * (self.phi_c_value - self.phi_f)

    @property
    def chi_0(self) -> float:
        return self.c_T / self.phi_c_value

    def chi(self, phi):
        return self.c_T / (self.phi_c_value - np.asarray(phi, dtype=float))

    def dchi_dphi(self, phi):
        return self.c_T / (self.phi_c_value - np.asarray(phi, dtype=float)) ** 2

    def phi(self, chi):
        return self.phi_c_value - self.c_T / np.asarray(chi, dtype=float)

    def dphi_dchi(self, chi):
        return self.c_T / np.asarray(chi, dtype=float) ** 2


PAIR_FUNCTIONS = {"torquato": Torquato(), "carnahan-starling": CarnahanStarling()}


def pair_function(name_or_object) -> PairFunction:
    """Return a pair function from its name ('torquato', 'carnahan-starling') or itself."""
    from ..errors import InvalidInputError

    if isinstance(name_or_object, str):
        try:
            return PAIR_FUNCTIONS[name_or_object.lower()]
        except KeyError:
            raise InvalidInputError(
                f"unknown pair function {name_or_object!r}; valid: {', '.join(PAIR_FUNCTIONS)}") from None
    if isinstance(name_or_object, PairFunction):
        return name_or_object
    raise InvalidInputError(
        f"pair must be a name ({', '.join(PAIR_FUNCTIONS)}) or a PairFunction, got {name_or_object!r}")

