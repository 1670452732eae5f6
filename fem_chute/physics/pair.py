"""Pair distribution functions at contact, chi(phi).

A pair function is anything satisfying :class:`PairFunction`: chi(phi), its
inverse phi(chi) and both derivatives, vectorised over numpy arrays, plus the
density ``phi_c`` at which chi diverges and the dilute value ``chi_0 = chi(0)``.
A user can plug in another closure (Ma--Ahmadi, Lun--Savage, ...) by writing a
small class with these members; nothing else in the package needs to change.

Optionally, ``scalar_forms()`` returns a :class:`ScalarForms`: the same functions at one
point, as plain module-level Python functions of floats that ``physics.compiled`` compiles
(numba) for the compiled residual, Jacobian and density inversion. A pair function without
them is evaluated by the Dual-number reference path instead (``fem.backend``); with them,
no kernel changes either.

Volume fraction phi is dimensionless; chi is dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from ..errors import InvalidInputError, check_range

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
class ScalarForms:
    """A pair function at one point, for compiled code.

    ``chi_of_phi(phi, parameters, out)`` writes chi(phi) and dchi/dphi to out[0], out[1];
    ``phi_of_chi(chi, parameters, out)`` writes phi(chi) and dphi/dchi. They must be
    module-level functions (numba caches their machine code by module and name), use only
    floats, ``math``/numpy scalar functions and loops, and read the pair's constants from
    ``parameters`` (indexable floats), so that one compiled function serves every instance.
    """

    chi_of_phi: Callable
    phi_of_chi: Callable
    parameters: tuple[float, ...]


def _carnahan_starling_chi(phi, parameters, out):
    """chi and dchi/dphi of (2.6) at one point (the forms of ``CarnahanStarling.chi``, ``dchi_dphi``)."""
    out[0] = (2.0 - phi) / (2.0 * (1.0 - phi) ** 3)
    out[1] = (5.0 - 2.0 * phi) / (2.0 * (1.0 - phi) ** 4)


def _carnahan_starling_phi(chi, parameters, out):
    """phi and dphi/dchi of (2.6) at one point: Newton on 2 chi q^3 - q - 1 = 0, q = 1 - phi, as
    ``CarnahanStarling.phi`` (each point stops at its own convergence)."""
    q = max(np.cbrt(1.0 / chi), 1e-300)
    for _ in range(60):
        dq = (2.0 * chi * q**3 - q - 1.0) / (6.0 * chi * q**2 - 1.0)
        q = q - dq
        if abs(dq) <= 4e-16 * abs(q):
            break
    phi = 1.0 - q
    out[0] = phi
    out[1] = 1.0 / ((5.0 - 2.0 * phi) / (2.0 * (1.0 - phi) ** 4))


def _torquato_chi(phi, parameters, out):
    """chi = c_T/(phi_c - phi) of (2.7) and dchi/dphi at one point; parameters (phi_c, c_T)."""
    out[0] = parameters[1] / (parameters[0] - phi)
    out[1] = parameters[1] / (parameters[0] - phi) ** 2


def _torquato_phi(chi, parameters, out):
    """phi = phi_c - c_T/chi of (2.7) and dphi/dchi at one point; parameters (phi_c, c_T)."""
    out[0] = parameters[0] - parameters[1] / chi
    out[1] = parameters[1] / chi**2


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

    def scalar_forms(self) -> ScalarForms:
        return ScalarForms(_carnahan_starling_chi, _carnahan_starling_phi, ())


@dataclass(frozen=True)
class Torquato:
    """Torquato's high-density pair function, eq. (2.7).

    chi = chi_f (phi_c - phi_f) / (phi_c - phi), chi_f the Carnahan--Starling
    value at phi_f; it inverts in closed form, phi = phi_c - c_T / chi with
    c_T = chi_f (phi_c - phi_f). As in the paper it is used at all densities,
    so chi(0) = c_T / phi_c = 1.334, not 1. ``phi_c`` (random close packing, 0.64) and
    ``phi_f`` (freezing, 0.49) are its parameters: 0 < phi_f < phi_c <= 1.
    """

    name: str = "torquato"
    phi_c: float = PHI_RCP
    phi_f: float = PHI_FREEZE

    def __post_init__(self):
        object.__setattr__(self, "phi_c", check_range("phi_c", self.phi_c, 0.0, 1.0, high_open=False))
        object.__setattr__(self, "phi_f", check_range("phi_f", self.phi_f, 0.0, 1.0))
        if not self.phi_f < self.phi_c:
            raise InvalidInputError(f"Torquato's pair function needs phi_f < phi_c, got phi_f = {self.phi_f!r} "
                                    f">= phi_c = {self.phi_c!r}")

    @property
    def c_T(self) -> float:
        chi_f = (2.0 - self.phi_f) / (2.0 * (1.0 - self.phi_f) ** 3)
        return chi_f * (self.phi_c - self.phi_f)

    @property
    def chi_0(self) -> float:
        return self.c_T / self.phi_c

    def chi(self, phi):
        return self.c_T / (self.phi_c - np.asarray(phi, dtype=float))

    def dchi_dphi(self, phi):
        return self.c_T / (self.phi_c - np.asarray(phi, dtype=float)) ** 2

    def phi(self, chi):
        return self.phi_c - self.c_T / np.asarray(chi, dtype=float)

    def dphi_dchi(self, chi):
        return self.c_T / np.asarray(chi, dtype=float) ** 2

    def scalar_forms(self) -> ScalarForms:
        return ScalarForms(_torquato_chi, _torquato_phi, (self.phi_c, self.c_T))


#: pair functions by name, each with its default parameters
PAIR_FUNCTIONS: dict[str, PairFunction] = {}
#: the classes of the named pair functions (frozen dataclasses), by name
PAIR_FAMILIES: dict[str, type] = {}


def register_pair(cls: type) -> type:
    """Class decorator: make a pair function, a frozen dataclass whose fields (``name`` apart)
    are its parameters, known by its default ``name``. A scene then holds it as plain data -
    the name for the default parameters, ``{name = "...", parameter = value}`` otherwise - in
    ``Scene.to_dict``, scene files, sweeps and JSON."""
    default = cls()
    PAIR_FAMILIES[default.name] = cls
    PAIR_FUNCTIONS[default.name] = default
    return cls


register_pair(Torquato)
register_pair(CarnahanStarling)


def _parameters(pair) -> dict | None:
    """The parameters of a registered pair function that differ from its defaults ({} for none),
    or None if ``pair`` is not an instance of a registered class under its default name."""
    family = PAIR_FAMILIES.get(getattr(pair, "name", None))
    if family is None or type(pair) is not family:
        return None
    return {f.name: getattr(pair, f.name) for f in fields(pair)
            if f.name != "name" and getattr(pair, f.name) != f.default}


def pair_spec(pair):
    """What a scene holds for a pair function: its name (default parameters), a table
    {'name': ..., parameter: value} (other parameters) or, for a pair function of an
    unregistered class, the object itself (round-trips within a process, not through files)."""
    parameters = _parameters(pair)
    if parameters is None:
        return pair
    return {"name": pair.name, **parameters} if parameters else pair.name


def pair_label(pair) -> str:
    """A short text naming a pair function, a name or a table of ``pair_spec``:
    'torquato', 'torquato(phi_c=0.66)'."""
    spec = pair_spec(pair) if not isinstance(pair, (str, dict)) else pair
    if isinstance(spec, str):
        return spec
    if isinstance(spec, dict):
        return f"{spec.get('name')}({', '.join(f'{k}={v!r}' for k, v in spec.items() if k != 'name')})"
    return str(getattr(spec, "name", type(spec).__name__))


def pair_function(spec) -> PairFunction:
    """A pair function from its name ('torquato', 'carnahan-starling'), a table {'name': ...,
    parameter: value} (``pair_spec``) or itself."""
    if isinstance(spec, str):
        try:
            return PAIR_FUNCTIONS[spec.lower()]
        except KeyError:
            raise InvalidInputError(f"unknown pair function {spec!r}; valid: {', '.join(PAIR_FUNCTIONS)}") from None
    if isinstance(spec, dict):
        family = PAIR_FAMILIES.get(spec.get("name"))
        if family is None:
            raise InvalidInputError(f"a pair table needs name = one of {', '.join(PAIR_FAMILIES)}, got {spec!r}")
        allowed = [f.name for f in fields(family) if f.name != "name"]
        unknown = sorted(set(spec) - {"name", *allowed})
        if unknown:
            raise InvalidInputError(f"unknown parameter(s) {unknown} of the pair function {spec['name']!r}; "
                                    f"valid: {', '.join(allowed)}")
        return family(**spec)
    if isinstance(spec, PairFunction):
        return spec
    raise InvalidInputError(f"pair must be a name ({', '.join(PAIR_FUNCTIONS)}), a table {{name = ..., parameter = "
                            f"value}} or a PairFunction, got {spec!r}")
