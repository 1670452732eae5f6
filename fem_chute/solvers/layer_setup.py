"""What a layer solve knows before its first Newton step: the setup, the equations, the first guess.

``setup(scene)`` finds the bulk state (3.11), raises the NoSteadyFlow that the bulk state alone
decides (``physics.existence.check_existence``) and sets the m-lengths a mesh must resolve.
``equations_for`` gives the scene's discrete equations on a space, and ``asymptotic_guess`` the
corrected composite asymptotics (5.13) as their unknowns.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from ..errors import StressRatioUnattainable
from ..fem.condensed import CondensedLayerEquations
from ..fem.equations import LayerEquations, LayerParameters
from ..fem.mesh import LayerScales
from ..fem.space import LayerSpace
from ..physics.asymptotics import composite_temperature
from ..physics.base import BaseCondition, BaseState, bulk_base_state
from ..physics.bulk import BulkState
from ..physics.constitutive import chi_for_normal_stress, rheology
from ..physics.existence import check_existence, stress_limit, stress_margin
from ..scene import Scene, bulk_for


@dataclass(frozen=True)
class LayerSetup:
    """Everything known about a scene before the finite element solve: its bulk state, base
    condition, hold-up M = phi_o h, the mesh scales and the h_stop of the linear limit (None
    where it has none)."""

    scene: Scene
    state: BulkState
    base: BaseCondition
    mass: float
    scales: LayerScales
    h_stop: float | None

    @property
    def parameters(self) -> LayerParameters:
        return LayerParameters(self.scene.material, self.state.tan_theta, self.mass, self.base)

    @cached_property
    def bulk_base(self) -> BaseState:
        """The base of the bulk layer (``physics.base.bulk_base_state``): where the base condition's
        character decides the routes."""
        return bulk_base_state(self.scene.material, self.state, self.mass)

    @property
    def homotopy_value(self) -> float:
        """The base condition's value of its homotopy parameter (Robin: beta d)."""
        return getattr(self.base, self.base.homotopy.name)

    def at(self, value: float) -> "LayerSetup":
        """The same setup on the base condition with its homotopy parameter at ``value``."""
        return replace(self, base=self.base.with_parameters(**{self.base.homotopy.name: value}))

    @cached_property
    def stress_margin(self) -> float:
        """The relative discriminant of (3.6) below which a stalled branch has reached the end of
        the principal root (``physics.existence.stress_margin``)."""
        return stress_margin(self.scene.material, self.state)

    @cached_property
    def stress_limit(self) -> float | None:
        """The densest chi above chi_o before the relative discriminant of the stress ratio (3.6) falls
        below the stress margin (``physics.existence.stress_limit``; None where it never does)."""
        return stress_limit(self.scene.material, self.state.tan_theta, self.state.chi_o, self.stress_margin)

    def context(self, space: LayerSpace) -> dict:
        """The parameters a failure on ``space`` reports."""
        return {"h": self.scene.h, **self.base.parameters(), "phi_o": self.state.phi_o,
                "theta_deg": self.state.theta_deg, "n_elements": space.n_elements, "order": space.order}


def setup(scene: Scene) -> LayerSetup:
    """Bulk state, existence checks and mesh scales; raises NoSteadyFlow where no flow exists."""
    state, base = bulk_for(scene), scene.base_condition
    h_stop = check_existence(scene.material, state, base, scene.h)
    mass = scene.h * state.phi_o
    phi = state.phi_o
    scales = LayerScales(top_drop=phi * state.delta / state.chi_o, top_layer=phi * state.delta / state.alpha,
                         bottom_layer=phi * state.bottom_layer_thickness,
                         base=base.mesh_length(bulk_base_state(scene.material, state, mass), phi), mass=mass)
    return LayerSetup(scene=scene, state=state, base=base, mass=mass, scales=scales, h_stop=h_stop)


def equations_for(space: LayerSpace, s: LayerSetup):
    """The discrete equations of the scene's formulation on ``space``."""
    if s.scene.formulation == "condensed":
        return CondensedLayerEquations(space, s.parameters)
    return LayerEquations(space, s.parameters)


def asymptotic_guess(equations, s: LayerSetup, mass: float) -> np.ndarray:
    """Unknowns from the corrected composite (5.13), chi from the momentum balance F(chi) T = c m.

    The composite's base condition is the Robin form of ``s.base`` at the base of the bulk layer
    (its ``robin_coefficient``). Where the composite temperature is so low that F(chi) T = c m
    would need a density beyond the last real root of the stress ratio (3.6) (a cold, dense
    base), T is raised to the temperature at which chi stays just below that density: an
    admissible start that Newton then corrects (or that shows, by failing, that no state
    exists there).
    """
    p = s.parameters
    material, tan_theta = s.scene.material, s.state.tan_theta
    beta = s.base.robin_coefficient(s.bulk_base if mass == s.mass else bulk_base_state(material, s.state, mass))
    chi_lim = s.stress_limit
    try:
        F_lim = None if chi_lim is None else float(rheology(material, tan_theta, chi=np.array([chi_lim])).F.val[0])
    except StressRatioUnattainable:     # a margin so small that the discriminant rounds to zero there
        F_lim = None

    last = {}                                    # chi needs T at the same points: computed once

    def T(xi):
        key = np.asarray(xi, dtype=float).tobytes()
        if last.get("key") != key:
            T_c = np.maximum(composite_temperature(s.state, beta, mass, xi * mass), 1e-8 * p.c * mass / s.state.F)
            if F_lim is not None:
                T_c = np.maximum(T_c, 1.01 * p.c * mass * np.asarray(xi) / F_lim)
            last.update(key=key, T=T_c)
        return last["T"]

    def chi(xi):
        target = p.c * mass * np.asarray(xi, dtype=float) / T(xi)
        inside = target > 0                      # the free surface xi = 0 has phi = 0: chi = chi_0
        values = np.full(target.shape, material.pair.chi_0 * (1.0 + 1e-12))
        try:
            values[inside] = equations.invert_density(target[inside]).chi
        except StressRatioUnattainable:          # F_lim unknown (see above): bisection, clipped at the limit
            values = chi_for_normal_stress(material, tan_theta, target)
        return values

    return equations.from_fields(chi, T)
