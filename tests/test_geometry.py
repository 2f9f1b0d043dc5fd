"""Piston geometry: reading, validation with named fields, and the meshed physical groups."""

import numpy as np
import pytest

from mrdesign.errors import InputError
from mrdesign.magnetics.geometry import PistonGeometry
from mrdesign.magnetics.mesh import mesh_geometry

from conftest import DEFAULT_GEOMETRY


def test_default_fits_the_rd1005_3_envelope(default_geometry):
    g = default_geometry
    # LORD RD-1005-3 bulletin: 41.4 mm body diameter, 10 mm shaft
    assert 2 * g.housing_outer_radius == pytest.approx(0.0414, abs=1e-9)
    assert 2 * g.rod_radius == pytest.approx(0.010)
    # datasheet coil resistance 5 ohm at ambient: the reconstruction is within 15 %
    assert g.coil_resistance == pytest.approx(5.0, rel=0.15)
    assert 0 < g.fill_factor < 0.9069


def test_region_areas_match_the_drawing(default_geometry):
    g = default_geometry
    mesh = mesh_geometry(g).mesh
    p, t = mesh.p, mesh.t
    d1, d2 = p[:, t[1]] - p[:, t[0]], p[:, t[2]] - p[:, t[0]]
    area = 0.5 * np.abs(d1[0] * d2[1] - d1[1] * d2[0])
    expected = {name: sum(_shoelace(poly) for poly in polys) for name, polys in g.polygons().items()}
    for name in ("core", "coil_1", "flange", "fluid_gap", "pole_gap_1", "pole_gap_2", "housing", "rod"):
        assert area[mesh.subdomains[name]].sum() == pytest.approx(expected[name], rel=1e-10), name
    # material groups partition the domain
    counts = np.zeros(t.shape[1], int)
    for name in g.region_materials():
        counts[mesh.subdomains[name]] += 1
    assert np.all(counts == 1)
    assert set(mesh.boundaries) == {"axis", "far"}
    assert np.all(p[0, mesh.facets[:, mesh.boundaries["axis"]]] == 0.0)


def _shoelace(polygon):
    """Area of a polygon [(r, z), ...] [m^2] (an independent check of the meshed region areas)."""
    r, z = np.array(polygon).T
    return 0.5 * abs(np.dot(r, np.roll(z, -1)) - np.dot(z, np.roll(r, -1)))


def test_at_least_four_elements_across_the_gap(default_geometry):
    mesh = mesh_geometry(default_geometry).mesh
    elems = mesh.subdomains["fluid_gap"]
    edges = np.stack([mesh.p[:, mesh.t[i, elems]] - mesh.p[:, mesh.t[(i + 1) % 3, elems]] for i in range(3)])
    longest = np.sqrt((edges**2).sum(axis=1)).max(axis=0)
    assert np.median(longest) <= default_geometry.gap / 4


def _write(tmp_path, replace=None, append=""):
    text = DEFAULT_GEOMETRY.read_text()
    for old, new in (replace or {}).items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "g.toml"
    path.write_text(text + append)
    return path


@pytest.mark.parametrize(
    "replace, field",
    [
        ({"coil_depth = 0.0040": "coil_depth = 0.0170"}, "piston.coil_depth"),  # groove through the axis
        ({"rod_radius = 0.0050": "rod_radius = 0.0165"}, "piston.rod_radius"),  # rod into the gap
        ({"height = 0.0007": "height = 0.0200"}, "gap.height"),
        ({"height = 0.0007": "height = -0.0010"}, "gap.height"),
        ({"turns = 300": "turns = 900"}, "coil.turns"),  # does not fit the groove
        ({"turns = 300": "turns = 30.5"}, "coil.turns"),
        ({"pole_lengths = [0.0060, 0.0060]": "pole_lengths = [0.0060]"}, "piston.pole_lengths"),
        ({"wall = 0.0040": "wall = nan"}, "housing.wall"),
        ({"gap_elements = 5": "gap_elements = 0"}, "mesh.gap_elements"),
    ],
)
def test_invalid_geometry_names_file_and_field(tmp_path, replace, field):
    path = _write(tmp_path, replace)
    with pytest.raises(InputError) as err:
        PistonGeometry.from_toml(path)
    assert err.value.field == field and err.value.source == str(path)
    assert str(path) in str(err.value) and field in str(err.value)


def test_unknown_keys_and_sections(tmp_path):
    with pytest.raises(InputError, match=r"piston\.radiuss: unknown key"):
        PistonGeometry.from_toml(_write(tmp_path, {"radius = 0.0160": "radiuss = 0.0160"}))
    with pytest.raises(InputError, match=r"unknown section \[magnet\]"):
        PistonGeometry.from_toml(_write(tmp_path, append="\n[magnet]\nx = 1\n"))
    with pytest.raises(InputError, match="not valid TOML"):
        PistonGeometry.from_toml(_write(tmp_path, append="\n[[[\n"))
    with pytest.raises(InputError, match="file not found"):
        PistonGeometry.from_toml(tmp_path / "missing.toml")


def test_zero_flange_length_meshes_without_slivers(default_geometry):
    # flange_length = 0 (allowed): the section sums used to leave a 1.7e-18 m flange of the gap that
    # crashed gmsh
    g = default_geometry.replace(flange_length=0.0)
    kinds = [kind for kind, *_ in g.sections()]
    assert kinds == ["pole", "coil", "pole"]
    z0, z1 = g.gap_extent()
    assert z1 - z0 == pytest.approx(sum(g.pole_lengths) + g.coil_length, rel=1e-12)
    mesh = mesh_geometry(g).mesh
    assert "flange" not in mesh.subdomains and mesh.subdomains["pole_gap_1"].size > 0


def test_every_problem_of_a_geometry_file_is_reported_at_once(tmp_path):
    # five independent mistakes: an unknown key, a negative wall, a fractional turn count, a wire unit typo
    # (3.21 m) and an outer boundary inside the housing; each is named with its field and what is allowed, at once
    path = _write(
        tmp_path,
        {
            "radius = 0.0160": "radiuss = 0.0160",
            "wall = 0.0040": "wall = -0.004",
            "turns = 300": "turns = 30.5",
            "wire_diameter = 0.000321": "wire_diameter = 3.21",
            "far_factor = 5.0": "far_factor = 1.0",
        },
    )
    with pytest.raises(InputError) as err:
        PistonGeometry.from_toml(path)
    fields = [f for f, _ in err.value.problems]
    assert fields == ["piston.radiuss", "housing.wall", "coil.turns", "coil.wire_diameter", "mesh.far_factor"]
    message = str(err.value)
    assert "5 problems" in message and str(path) in message
    assert "housing.wall: must be a length in [1e-05, 2] m, got -0.004" in message
    assert "coil.turns: must be a whole number in 1..100000, got 30.5" in message
    assert "coil.wire_diameter: must be a length in [1e-05, 2] m, got 3.21" in message
    assert "mesh.far_factor: must be a number in [2, 50]" in message


def test_a_relation_is_checked_only_between_valid_parts():
    # a bad radius is one problem, not also "the gap must be smaller than the radius"; two valid parts that do
    # not fit together (rod into the gap, groove through the axis) are both reported
    with pytest.raises(InputError) as err:
        PistonGeometry(radius=-0.016, gap=0.02)
    assert [f for f, _ in err.value.problems] == ["piston.radius"]
    with pytest.raises(InputError) as err:
        PistonGeometry(radius=0.016, rod_radius=0.0165, coil_depth=0.017)
    assert [f for f, _ in err.value.problems] == ["piston.rod_radius", "piston.coil_depth"]
