"""The fixed benchmark scenes of the work-precision study, and their stored reference solutions.

* ``simplified``: the simplified equation (6.4) at A d^2 = 0.1, beta d = 1, h = 10 d (k = A^(1/2) h
  = 3.16: smooth, no thin layers) - the scene where spectral collocation is at its best.
  Quantities: T*_base = v(1)^2, T*_top = v(0)^2, T*_max = max v^2 and the scaled flux
  int_0^1 Y* v dY* (the flow rate of (6.4) divided by M h G_o (c_g M/F_o)^(1/2)).
* ``thick``: the complete model at ``Scene()`` (partially rough, e_n = 0.7, e_t = 1, Torquato,
  phi_o = 0.6, h = 100 d, beta d = 1): well-separated bulk, bottom layer (2.8 d) and free-surface
  density drop (0.05 d in m).
* ``near_stop``: the same material at h = 1.01 h_stop (h_stop = 13.003 d at beta d = 1, the
  closed form of ``physics.hstop``): the whole layer is a boundary layer, chi_base ~ 8e4, and
  the free-surface atmosphere is far thinner than the bulk scales predict. Also the scene of
  the h_stop benchmark (the closed form is exact: it is the T -> 0 limit of the model).
* ``energising``: the thick scene with beta d = -0.3 (hot, dilute base: chi_base = 5.5, the
  temperature maximum at the base).

Quantities of the complete model: T_base (g d), T_max (g d), chi_base, flow_rate
(d^2 (g d)^(1/2)). References live in ``validation/reference/<name>.json``
(``python3 -m validation.benchmark_reference`` rewrites them).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from fem_chute.fem.simplified import SimplifiedParameters
from fem_chute.physics.hstop import dense_limit_hstop
from fem_chute.scene import Scene, bulk_for

REFERENCE_DIR = Path(__file__).resolve().parent / "reference"
COMPLETE_QUANTITIES = ("T_base", "T_max", "chi_base", "flow_rate")
SIMPLIFIED_QUANTITIES = ("T_star_base", "T_star_top", "T_star_max", "flux_star")


@dataclass(frozen=True)
class BenchmarkScene:
    """One benchmark problem: a complete-model ``scene`` or a (6.4) problem ``simplified``."""

    name: str
    description: str
    scene: Scene | None = None
    simplified: SimplifiedParameters | None = None

    @property
    def quantities(self) -> tuple[str, ...]:
        return SIMPLIFIED_QUANTITIES if self.simplified is not None else COMPLETE_QUANTITIES

    @property
    def reference_path(self) -> Path:
        return REFERENCE_DIR / f"{self.name}.json"

    def reference(self) -> dict:
        """The stored reference record (values, their error bound, how they were computed)."""
        return load_reference(self.reference_path)


@lru_cache(maxsize=None)
def load_reference(path: Path) -> dict:
    return json.loads(Path(path).read_text())


def thick_h_stop() -> float:
    """h_stop (d) of the thick scene's material at beta d = 1: the linear-limit closed form."""
    scene = Scene()
    return dense_limit_hstop(scene.material, bulk_for(scene), scene.beta).h_stop


SCENES = {
    "simplified": BenchmarkScene("simplified", "(6.4) at A d^2 = 0.1, beta d = 1, h = 10 d",
                                 simplified=SimplifiedParameters(0.1, 10.0, 1.0)),
    "thick": BenchmarkScene("thick", "complete model, Scene() defaults (h = 100 d, beta d = 1)", scene=Scene()),
    "near_stop": BenchmarkScene("near_stop", "complete model at h = 1.01 h_stop (beta d = 1)",
                                scene=Scene(h=1.01 * thick_h_stop())),
    "energising": BenchmarkScene("energising", "complete model, energising base beta d = -0.3, h = 100 d",
                                 scene=Scene(beta=-0.3)),
}
