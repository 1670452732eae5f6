"""Export of a layer profile: VTU and XDMF (through meshio), CSV and JSON.

The exported "mesh" is the polyline of the profile's sample points (the mesh
vertices and the interior sample points of each element, sorted from the base
upwards, free surface m = 0 excluded since its height is infinite), with
3-component points ``(x, y, z) = (0, height above the base, 0)`` in particle
diameters d -- y is the paper's wall-normal coordinate (figure 1) -- and
``line`` cells joining consecutive points. Every profile field is point data,
the overburden ``m`` included. (scikit-fem's own ``save`` writes 1D points
with one component, which VTK readers reject.)

Units of the fields (particle mass = d = g = 1) are in :data:`PROFILE_UNITS`, from
``results.PROFILE_FIELDS``; every format carries them: the JSON as ``units``, the CSV as its
second row, the VTU as field data (below).

Field data of the VTU (``to_meshio(data).field_data``; meshio's own VTU writer drops field data,
so :func:`write_vtu` adds it): every numeric scalar of the summary and of the scene as a
one-value array (``T_base``, ``h``, ``e_n``, ...), and as UTF-8 JSON text in uint8 arrays
``units`` ({name: unit} of the fields and scalars) and ``scene`` (``Scene.to_dict()``):
``json.loads(bytes(mesh.field_data["units"]))``. ParaView shows them under Field Data.
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidInputError
from ..results import PROFILE_FIELDS, SCALARS, LayerSolution, Profiles, units
from .jsonio import dumps, write_json

if TYPE_CHECKING:
    import meshio

#: {field: 'unit (meaning)'} of every profile field
PROFILE_UNITS = units(PROFILE_FIELDS)

FORMATS = ("vtu", "xdmf", "csv", "json")


@dataclass(frozen=True)
class ProfileData:
    """One flowing state as plain data: what is exported and plotted.

    Parameters
    ----------
    profiles : Profiles
        The fields from the base upwards (see :class:`fem_chute.results.Profiles`).
    summary : dict
        The scalars, as :meth:`fem_chute.results.LayerSolution.summary` gives them
        (h, phi_o, chi_o, theta_deg, ... in the units of :mod:`fem_chute.results`).
    scene : dict
        The scene, as :meth:`fem_chute.scene.Scene.to_dict` gives it.
    """

    profiles: Profiles
    summary: dict
    scene: dict

    @classmethod
    def from_solution(cls, solution: LayerSolution) -> "ProfileData":
        return cls(solution.profiles, solution.summary(), solution.scene.to_dict())

    def as_json(self) -> dict:
        return {"scene": self.scene, "summary": self.summary, "units": PROFILE_UNITS,
                "profiles": self.profiles.as_dict()}


def field_data(data: ProfileData) -> dict[str, np.ndarray]:
    """The scalars and the scene's numbers as one-value float arrays, and the units and the scene as
    UTF-8 JSON in the uint8 arrays ``units`` ({name: unit} of every field and scalar) and ``scene``."""
    numbers = {**data.scene, **data.summary}
    out = {name: np.array([float(x)]) for name, x in numbers.items()
           if isinstance(x, (int, float, np.number)) and not isinstance(x, bool) and np.isfinite(x)}
    text = {"units": {**PROFILE_UNITS, **units(SCALARS)}, "scene": data.scene}
    out.update({name: np.frombuffer(dumps(x, indent=None).encode(), dtype=np.uint8) for name, x in text.items()})
    return out


def to_meshio(data: ProfileData) -> meshio.Mesh:
    """The profile as a meshio mesh: points (0, y, 0), line cells, every field as point data and
    :func:`field_data`."""
    import meshio      # here: 40 ms that the commands writing no mesh file do not pay

    y = np.asarray(data.profiles.y, dtype=float)
    points = np.column_stack([np.zeros_like(y), y, np.zeros_like(y)])
    segments = np.column_stack([np.arange(y.size - 1), np.arange(1, y.size)])
    point_data = {name: np.asarray(values, dtype=float) for name, values in data.profiles.as_dict().items()}
    return meshio.Mesh(points, [("line", segments)], point_data=point_data, field_data=field_data(data))


def write_vtu(data: ProfileData, path: str | os.PathLike) -> Path:
    """VTK unstructured grid (binary, compressed) with the field data of :func:`field_data`;
    readable by ParaView and meshio."""
    import meshio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh = to_meshio(data)
    meshio.write(path, mesh, file_format="vtu")
    # meshio writes no field data to a VTU: add the VTK XML FieldData element in front of the Piece
    block = ET.Element("FieldData")
    for name, values in mesh.field_data.items():
        array = ET.SubElement(block, "DataArray", type="UInt8" if values.dtype == np.uint8 else "Float64",
                              Name=name, NumberOfTuples=str(values.size), format="ascii")
        array.text = " ".join(str(v) if values.dtype == np.uint8 else repr(float(v)) for v in values)
    text = path.read_text(encoding="utf-8")
    grid = "<UnstructuredGrid>"
    if text.count(grid) != 1:
        raise RuntimeError(f"unexpected VTU layout from meshio {meshio.__version__}: no single {grid}")
    path.write_text(text.replace(grid, grid + "\n" + ET.tostring(block, encoding="unicode"), 1), encoding="utf-8")
    return path


def write_xdmf(data: ProfileData, path: str | os.PathLike) -> Path:
    """XDMF with the data inline as XML text: one self-contained file, 17 significant
    digits (exact for float64). meshio's XDMF writer needs h5py installed even so."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    to_meshio(data).write(path, file_format="xdmf", data_format="XML")
    return path


def write_csv(data: ProfileData, path: str | os.PathLike) -> Path:
    """One column per field: a row of field names, a row of their units (``results.PROFILE_FIELDS``),
    then one row per sample point from the base upwards, 17 significant digits. Read it with
    ``pandas.read_csv(path, header=[0, 1])`` or ``numpy.loadtxt(path, delimiter=",", skiprows=2)``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = data.profiles.as_dict()
    header = ",".join(columns) + "\n" + ",".join(q.unit for q in PROFILE_FIELDS)
    np.savetxt(path, np.column_stack(list(columns.values())), delimiter=",", fmt="%.17g", header=header, comments="")
    return path


def write_profile_json(data: ProfileData, path: str | os.PathLike) -> Path:
    """Scene, scalars, units and profiles in one JSON file (reloadable with :func:`read_profile_json`)."""
    return write_json(data.as_json(), path)


def read_profile_json(path: str | os.PathLike) -> ProfileData:
    """Load a profile written by :func:`write_profile_json` (null entries become NaN)."""
    path = Path(path)
    try:
        content = json.loads(path.read_text(encoding="utf-8"))
        arrays = {q.name: np.asarray(content["profiles"][q.name], dtype=float) for q in PROFILE_FIELDS}
        return ProfileData(Profiles(**arrays), content["summary"], content["scene"])
    except FileNotFoundError:
        raise InvalidInputError(f"profile file {str(path)!r} does not exist") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InvalidInputError(f"{str(path)!r} is not a profile JSON written by fem-chute: "
                                f"{type(exc).__name__}: {exc}") from None


WRITERS = {"vtu": write_vtu, "xdmf": write_xdmf, "csv": write_csv, "json": write_profile_json}


def export(data: ProfileData, outdir: str | os.PathLike, formats=FORMATS, stem: str = "profile") -> dict[str, Path]:
    """Write the profile in each of ``formats`` (any of vtu, xdmf, csv, json) to
    ``outdir/stem.<format>``; returns {format: path}."""
    unknown = [f for f in formats if f not in WRITERS]
    if unknown:
        raise InvalidInputError(f"unknown export format(s) {unknown}; valid: {', '.join(FORMATS)}")
    return {fmt: WRITERS[fmt](data, Path(outdir) / f"{stem}.{fmt}") for fmt in formats}
