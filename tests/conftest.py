"""Shared fixtures: the shipped geometry and its meshed models (built once per test session)."""

from pathlib import Path

import pytest

from mrdesign.magnetics.geometry import PistonGeometry

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_GEOMETRY = ROOT / "geometry" / "rd1005-like.toml"


@pytest.fixture(scope="session")
def default_geometry() -> PistonGeometry:
    return PistonGeometry.from_toml(DEFAULT_GEOMETRY)


@pytest.fixture(scope="session")
def default_model(default_geometry):
    from mrdesign.magnetics.piston import PistonModel

    return PistonModel(default_geometry, order=1)
