"""The shipped materials, looked up by name, and user-supplied curves, looked up by path."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from ..errors import InputError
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
def _load(spec: str, base: str):
    if spec in STEELS:
        return BHCurve.from_csv(DATA / STEELS[spec], name=spec)
    if spec in FLUIDS:
        return MRFluid.from_toml(DATA / FLUIDS[spec])
    if spec in LINEAR:
        return LinearMaterial(LINEAR[spec], name=spec)
    path = Path(spec)
    if not path.is_absolute():
        path = Path(base) / path
    if path.suffix.lower() == ".csv":
        return BHCurve.from_csv(path)
    if path.suffix.lower() == ".toml":
        return MRFluid.from_toml(path)
    raise InputError(
        f"unknown material {spec!r}: use one of {names()} or a path to a .csv B-H curve or a .toml MR-fluid file"
    )


def material(spec: str, base=".") -> BHCurve | LinearMaterial | MRFluid:
    """Return the material called ``spec``, or loaded from the file ``spec`` (relative to ``base``).

    Parameters
    ----------
    spec : str
        A shipped name (see :func:`names`) or a path to a ``.csv`` B-H curve or ``.toml`` MR-fluid file.
    base : str or Path
        Folder against which a relative path is resolved (the folder of the geometry file).
    """
    return _load(str(spec), str(Path(base).resolve()))


def magnetic(mat):
    """The magnetic part of a material: the B-H curve of an MR fluid, the material itself otherwise."""
    return mat.magnetic if isinstance(mat, MRFluid) else mat
