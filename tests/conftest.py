import importlib
import sys
from pathlib import Path

import pytest

from fem_chute.physics.material import Material

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # the repository root holds validation/


def central_difference(f, x, h):
    """Fourth-order central difference of f at x with step h (arrays allowed)."""
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


MODELS = ("partially-rough", "rough")
PAIRS = ("torquato", "carnahan-starling")


@pytest.fixture(params=[(m, p) for m in MODELS for p in PAIRS], ids=lambda mp: f"{mp[0]}-{mp[1]}")
def material(request):
    model, pair = request.param
    return Material(model, 0.8, 0.9, pair)


@pytest.fixture
def thick_material():
    """The separated-scales validation material: partially rough, e_n = 0.7, e_t = 1."""
    return Material("partially-rough", 0.7, 1.0, "torquato")


@pytest.fixture(scope="session")
def quick_validation():
    """``quick_validation(name)``: validation/<name>.py's compute(quick=True), computed once per test session
    (the validation tests and the report test share them)."""
    cache = {}

    def results(name: str) -> dict:
        if name not in cache:
            cache[name] = importlib.import_module(f"validation.{name}").compute(quick=True)
        return cache[name]

    return results
