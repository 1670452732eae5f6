"""Results of a layer computation, as plain data.

Units: lengths in d, T in g d, strain rate in (g/d)^(1/2), velocity in
(g d)^(1/2), stresses in particle mass g/d^2 (m = d = g = 1), heat flux in
m (g d)^(3/2)/d^3, flow rate (particle volume flux per unit width) in d^2 (g d)^(1/2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .scene import Scene


@dataclass(frozen=True)
class Profiles:
    """Fields through the layer at sorted sample points, from the base upwards.

    ``m`` is the overburden (mass above the level); ``y`` the height above the
    base; the free surface m = 0 (y = infinity) is excluded. ``T_star`` and
    ``strain_rate_star`` are the scaled fields of (7.1) and (7.2).
    """

    m: np.ndarray
    y: np.ndarray
    phi: np.ndarray
    chi: np.ndarray
    T: np.ndarray
    strain_rate: np.ndarray
    velocity: np.ndarray
    pressure: np.ndarray
    shear_stress: np.ndarray
    heat_flux: np.ndarray
    T_star: np.ndarray
    strain_rate_star: np.ndarray

    def as_dict(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


@dataclass(frozen=True)
class ErrorEstimate:
    """Estimated absolute error of each reported scalar, and how it was obtained."""

    values: dict[str, float]
    method: str


@dataclass(frozen=True)
class LayerSolution:
    """A converged, verified flowing state of the complete model.

    Scalars: ``h`` = M/phi_o and ``M`` (hold-up) in d; ``surface_height``
    where phi = phi_o/2; ``T_base``, ``T_top`` (at the free surface), ``T_max``
    and its height ``y_T_max``; ``phi_base``, ``chi_base``; ``flow_rate`` Q and
    ``mean_velocity`` Q/M; ``surface_velocity``; ``froude`` = mean velocity /
    (g h cos theta)^(1/2).
    """

    scene: Scene
    theta_deg: float
    phi_o: float
    chi_o: float
    h: float
    M: float
    beta: float
    T_base: float
    T_top: float
    T_max: float
    y_T_max: float
    phi_base: float
    chi_base: float
    flow_rate: float
    mean_velocity: float
    surface_velocity: float
    surface_height: float | None
    froude: float
    profiles: Profiles
    error_estimate: ErrorEstimate
    n_elements: int
    order: int
    formulation: str
    newton_iterations: list[int]
    residual_history: list[list[float]]
    refinement_history: list[dict]
    verification: dict
    mesh_nodes: np.ndarray = field(repr=False)
    tier: str = "complete"

    @property
    def status(self) -> str:
        return "flowing"

    def summary(self) -> dict:
        """The scalars as plain numbers (for JSON)."""
        keys = ("theta_deg", "phi_o", "chi_o", "h", "M", "beta", "T_base", "T_top", "T_max", "y_T_max",
                "phi_base", "chi_base", "flow_rate", "mean_velocity", "surface_velocity", "surface_height",
                "froude", "n_elements", "order", "formulation", "tier")
        out = {"status": self.status, **{k: getattr(self, k) for k in keys}}
        out["error_estimate"] = dict(self.error_estimate.values)
        out["error_estimate_method"] = self.error_estimate.method
        out["newton_iterations"] = int(sum(self.newton_iterations))
        out["verification"] = self.verification
        return out


@dataclass(frozen=True)
class FixedTopSolution(LayerSolution):
    """A flowing state of the paper's fixed-top problem on a stated mesh (``solvers.fixed_top``).

    Here ``h`` is the height of the top (the paper's h, geometric) and ``M`` the mass the layer
    holds, an outcome; ``T_top`` is T at y = h (0 for 'fixed-zero-temperature'),
    ``top_heat_flux`` the heat leaving through the top; ``vacuum_depth`` the depth below the top
    of the empty elements above the layer (d); ``h_stop_of_mesh`` the h at which this mesh's
    branch of flowing states ends (None where not followed there). The problem has no
    mesh-independent limit: ``error_estimate`` and ``mesh_dependence`` give the change of every
    scalar on a mesh whose top element is ``mesh_dependence['top_sizes'][1]`` d instead of
    ``mesh['top_size']`` (``docs/derivations.md``, "The paper's fixed top").
    """

    top: str = "fixed-zero-flux"
    top_heat_flux: float = 0.0
    vacuum_depth: float = 0.0
    h_stop_of_mesh: float | None = None
    mesh: dict = field(default_factory=dict)
    mesh_dependence: dict = field(default_factory=dict)

    def summary(self) -> dict:
        out = super().summary()
        out.update(top=self.top, top_heat_flux=self.top_heat_flux, vacuum_depth=self.vacuum_depth,
                   h_stop_of_mesh=self.h_stop_of_mesh, mesh=dict(self.mesh), mesh_dependence=dict(self.mesh_dependence))
        return out
