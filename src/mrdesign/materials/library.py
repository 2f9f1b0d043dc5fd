"""The shipped materials, looked up by name, and user-supplied curves, looked up by path (and read again when
their file changes)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from functools import cache
from pathlib import Path

from ..errors import InputError
from ..integrity import StrPath
from ..io import read_toml
from .bh import BHCurve, LinearMaterial
from .mrfluid import MRFluid

DATA = Path(__file__).parent / "data"

STEELS = {"AISI 1018": "steel_1018.csv", "AISI 1010": "steel_1010.csv"}
FLUIDS = {"MRF-132DG": "mrf132dg.toml"}
LINEAR = {"air": 1.0, "copper": 1.0, "aluminium": 1.0, "stainless 316": 1.02}


@cache
def _conductivities() -> dict[str, float]:
    import pandas as pd

    table = pd.read_csv(DATA / "conductivity.csv", comment="#")
    return dict(zip(table["material"], table["conductivity_S_per_m"].astype(float)))


def conductivity(spec: str) -> float | None:
    """Electrical conductivity [S/m] of a shipped material (``data/conductivity.csv``, with sources);
    None for a material given by a file, whose conductivity the design must state."""
    return _conductivities().get(str(spec))


def names() -> list[str]:
    """All material names known without a file."""
    return [*STEELS, *FLUIDS, *LINEAR]


@cache
def _shipped(spec: str) -> BHCurve | LinearMaterial | MRFluid:
    if spec in STEELS:
        return BHCurve.from_csv(DATA / STEELS[spec], name=spec)
    if spec in FLUIDS:
        return MRFluid.from_toml(DATA / FLUIDS[spec])
    return LinearMaterial(LINEAR[spec], name=spec)


_Stamps = tuple[tuple[int, int], ...]
_FROM_FILES: dict[tuple[str, str], tuple[list[Path], _Stamps | None, BHCurve | MRFluid]] = {}
"""(spec, base folder) -> (the files read, their stamps, the material) of the materials loaded from files."""


def _stamps(files: Sequence[StrPath]) -> _Stamps | None:
    """(modification time [ns], size [bytes]) of each file, None if one cannot be read: what says that a file was
    edited since it was loaded."""
    try:
        return tuple((os.stat(f).st_mtime_ns, os.stat(f).st_size) for f in files)
    except OSError:
        return None


def _from_file(spec: str, base: str) -> BHCurve | MRFluid:
    path = Path(spec)
    if not path.is_absolute():
        path = Path(base) / path
    kind = path.suffix.lower()
    if kind not in (".csv", ".toml"):
        raise InputError(
            f"unknown material {spec!r}: use one of {names()} or a path to a .csv B-H curve or a .toml MR-fluid file"
        )
    loaded = _FROM_FILES.get((spec, base))
    if loaded is not None and _stamps(loaded[0]) == loaded[1]:
        return loaded[2]
    files = [path]
    if kind == ".toml":  # a fluid file names its curves file, relative to itself
        curves = read_toml(path).get("curves")
        files += [path.parent / curves] if isinstance(curves, str) else []
    stamps = _stamps(files)
    result: BHCurve | MRFluid = BHCurve.from_csv(path) if kind == ".csv" else MRFluid.from_toml(path)
    _FROM_FILES[(spec, base)] = (files, stamps, result)
    return result


def material(spec: str, base: StrPath = ".") -> BHCurve | LinearMaterial | MRFluid:
    """Return the material called ``spec``, or loaded from the file ``spec`` (relative to ``base``).

    A shipped material is read once; one from a file is read again when the file (or the curves file a fluid
    file names) was modified since, so an edited B-H curve takes effect in a running session (a notebook).

    Parameters
    ----------
    spec : str
        A shipped name (see `names`) or a path to a ``.csv`` B-H curve or ``.toml`` MR-fluid file.
    base : str or Path
        Folder against which a relative path is resolved (the folder of the geometry file).
    """
    spec = str(spec)
    if spec in STEELS or spec in FLUIDS or spec in LINEAR:
        return _shipped(spec)
    return _from_file(spec, str(Path(base).resolve()))


def magnetic(mat: BHCurve | LinearMaterial | MRFluid) -> BHCurve | LinearMaterial:
    """The magnetic part of a material: the B-H curve of an MR fluid, the material itself otherwise."""
    return mat.magnetic if isinstance(mat, MRFluid) else mat
