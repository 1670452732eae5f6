"""JSON output of plain results: numpy numbers and arrays become JSON numbers and lists."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np

from ..physics.pair import PairFunction, pair_label


def plain(obj):
    """Recursively convert numpy scalars/arrays and dataclasses to JSON-ready Python objects.

    Non-finite floats become None (JSON has no NaN): a missing number is never
    written as a number.
    """
    if is_dataclass(obj) and not isinstance(obj, type):
        return plain(asdict(obj))
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, PairFunction):       # of an unregistered class (``Scene.to_dict`` keeps it)
        return pair_label(obj)
    return obj


def dumps(obj, indent: int | None = 2) -> str:
    return json.dumps(plain(obj), indent=indent, allow_nan=False)


def write_json(obj, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dumps(obj) + "\n")
    return path
