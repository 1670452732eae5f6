"""Validity warnings: where a result, correct as computed, leaves the range in which the paper's
theory (or the continuum model itself) is meant to hold.

Pure functions of the material, the bulk state and a result's scalars; the solvers call
:func:`layer_warnings` or :func:`hstop_warnings` once, where they package a result, and a
warning never changes a number. The thresholds follow from the asymptotics' own errors
(docs/derivations.md, "Validity warnings"):

``dilute_bulk``
    the dense expansions of sections 3-7 are in 1/chi_o: each keeps the O(chi) part C_c chi of
    a Table 1 coefficient (4.14) and drops the rest. Their leading-order relative error is
    ``dense_limit_error`` (about 0.3/X_o, X_o = phi_o chi_o); warned above DILUTE_ERROR = 1/3,
    which is phi_o = 0.30-0.31 (chi_o = 2.5) for both particle models and both pair functions.
``packing_above_random_close``
    the volume fraction exceeds random close packing, 0.64, somewhere (a pair function that
    diverges later, such as Carnahan-Starling's at phi = 1, lets the base compact beyond it).
``thinner_than_a_particle``
    h or h_stop below one particle diameter ("unrealistic", section 7 of the paper).
``boundary_layer_not_separated``
    the bottom-layer thickness delta/(sqrt 2 alpha) exceeds SEPARATION = h/10: at mid-depth the
    top layer's far field then deviates from the bulk by (thickness/h)^2 > 1 % and the
    asymptotic picture of a bulk between two thin layers ((4.24)-(5.13), (6.4)) does not apply.

Lengths in particle diameters d.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pair import PHI_RCP

#: dense_limit_error above which the bulk is too dilute for the dense expansions
DILUTE_ERROR = 1.0 / 3.0
#: the thinnest layer (and h_stop) that is realistic, in d
THINNEST = 1.0
#: the largest bottom-layer thickness / h at which the boundary layers count as separated
SEPARATION = 0.1
#: the coefficients whose dense limit the expansions use (D is exactly its dense limit; B, the
#: Burnett coefficient, changes sign at X ~ 0.26 and enters only the normal stress difference)
DENSE_COEFFICIENTS = ("p", "mu", "K", "D")


@dataclass(frozen=True)
class ResultWarning:
    """A note that a result, correct as computed, lies where the theory or the model is doubtful:
    ``code`` (a short identifier, e.g. 'dilute_bulk') and ``message`` (what and why, with the
    numbers). A warning never changes a number."""

    code: str
    message: str

    def as_dict(self) -> dict:
        return {"code": self.code, "message": self.message}


def dense_limit_error(material, phi_o: float, chi_o: float) -> float:
    """The largest relative part of a Table 1 coefficient that the dense limit (4.14) drops at the
    bulk state: max over p, mu, K, D of |C - C_c chi_o|/|C| (dimensionless)."""
    errors = []
    for name in DENSE_COEFFICIENTS:
        coefficient = material.coefficient(name)
        full = float(coefficient(phi_o, chi_o))
        errors.append(abs(full - float(coefficient.dense(phi_o)) * chi_o) / abs(full))
    return max(errors)


def dilute_bulk(material, state) -> ResultWarning | None:
    """``dilute_bulk`` when the dense expansions' leading-order error exceeds DILUTE_ERROR."""
    error = dense_limit_error(material, state.phi_o, state.chi_o)
    if error <= DILUTE_ERROR:
        return None
    return ResultWarning(
        "dilute_bulk",
        f"the bulk (phi_o = {state.phi_o:.4g}, chi_o = {state.chi_o:.4g}) is too dilute for the paper's dense "
        f"expansions in 1/chi_o: their dense limit (4.14) leaves out {error:.0%} of a Table 1 coefficient there "
        f"(more than {DILUTE_ERROR:.0%}, as below phi_o = 0.3), so the asymptotics (boundary layers, (6.4), the "
        "h_stop relations) do not describe this layer; the complete model is solved as posed")


def packing_above_random_close(phi_largest: float | None, pair, where: str = "in the layer"
                               ) -> ResultWarning | None:
    """``packing_above_random_close`` when the densest point of a result (``where``) exceeds PHI_RCP."""
    if phi_largest is None or not phi_largest > PHI_RCP:
        return None
    return ResultWarning(
        "packing_above_random_close",
        f"the volume fraction reaches {phi_largest:.4g} {where}, above random close packing {PHI_RCP:g}: the "
        f"pair function {pair.name} diverges only at phi = {pair.phi_c:g}, so the layer compacts beyond any "
        "random packing of spheres (Torquato's diverges at 0.64)")


def thinner_than_a_particle(thickness: float, name: str = "h") -> ResultWarning | None:
    """``thinner_than_a_particle`` when a height (``name``: 'h' or 'h_stop') is below THINNEST."""
    if not thickness < THINNEST:
        return None
    return ResultWarning(
        "thinner_than_a_particle",
        f"{name} = {thickness:.4g} d is below one particle diameter: a continuum description has no meaning "
        f"there (the paper calls such values of {name} unrealistic)")


def boundary_layer_not_separated(state, h: float) -> ResultWarning | None:
    """``boundary_layer_not_separated`` when delta/(sqrt 2 alpha) exceeds SEPARATION h."""
    thickness = state.bottom_layer_thickness
    if thickness is None or not thickness > SEPARATION * h:
        return None
    return ResultWarning(
        "boundary_layer_not_separated",
        f"the bottom boundary layer, delta/(sqrt 2 alpha) = {thickness:.4g} d thick, is not thin against "
        f"h = {h:.4g} d (ratio {thickness / h:.2g} > {SEPARATION:g}): no bulk separates the boundary layers, "
        f"so the asymptotic solutions (4.24)-(5.13) do not apply; a layer of h > {thickness / SEPARATION:.4g} d "
        "has separated layers")


def bulk_warnings(material, state) -> tuple[ResultWarning, ...]:
    """The warnings of a bulk state on its own (no layer height): a dilute bulk."""
    return tuple(w for w in (dilute_bulk(material, state),) if w is not None)


def layer_warnings(material, state, h: float, chi_largest: float | None = None) -> tuple[ResultWarning, ...]:
    """The warnings of a flowing layer of height h (d) in the bulk state ``state``;
    ``chi_largest``: the largest pair distribution function anywhere in it (default chi_o)."""
    chi = state.chi_o if chi_largest is None else max(float(chi_largest), state.chi_o)
    found = (packing_above_random_close(float(material.pair.phi(chi)), material.pair),
             thinner_than_a_particle(h, "h"), boundary_layer_not_separated(state, h))
    return bulk_warnings(material, state) + tuple(w for w in found if w is not None)


def hstop_warnings(h_stop: float, material=None, state=None, phi_stop: float | None = None
                   ) -> tuple[ResultWarning, ...]:
    """The warnings of a minimum flowing height h_stop (d); with the complete model's ``material``
    and bulk ``state``, also a dilute bulk, and ``phi_stop``, the density of the layer as it stops
    (phi_c of the pair where it stops at T = 0).

    Not ``boundary_layer_not_separated``: at the stop the layer is one boundary layer by
    construction (in the linear limit of (6.4) h_stop <= j_01 delta/alpha, about 3.4 bottom-layer
    thicknesses delta/(sqrt 2 alpha)), so that warning would hold for every h_stop."""
    found = [thinner_than_a_particle(float(h_stop), "h_stop")] if np.isfinite(h_stop) else []
    if material is not None:
        found += [dilute_bulk(material, state),
                  packing_above_random_close(phi_stop, material.pair, "as the flow stops (the layer jams at phi_c)")]
    return tuple(w for w in found if w is not None)
