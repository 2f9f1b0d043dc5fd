"""Pistons from CAD: a gmsh model with named surfaces, meshed by mrdesign, against the same shape drawn
parametrically; and the errors a designer's file gets."""

import re

import numpy as np
import pytest

from mrdesign.errors import InputError
from mrdesign.magnetics.geometry import load_piston
from mrdesign.magnetics.piston import PistonModel

from cad_support import write_geo
from conftest import DEFAULT_GEOMETRY

DESIGN = """name = "rd1005-cad"
[model]
file = "piston.geo"
[regions]
core = "AISI 1018"
housing = "AISI 1018"
rod = "AISI 1018"
flange = "stainless 316"
fluid_chamber = "MRF-132DG"
pole_gap_1 = "MRF-132DG"
pole_gap_2 = "MRF-132DG"
gap_rest = "MRF-132DG"
air = "air"
[coils.coil_1]
turns = 300
direction = 1
[coil]
wire_diameter = 0.000321
resistivity = 1.72e-8
[gap]
regions = ["pole_gap_1", "pole_gap_2"]
[piston]
rod_radius = 0.005
"""


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cad")
    parametric = load_piston(DEFAULT_GEOMETRY)
    write_geo(parametric, folder / "piston.geo")
    (folder / "cad.toml").write_text(DESIGN)
    return parametric, folder


def test_cad_model_reads_the_drawing(both):
    parametric, folder = both
    cad = load_piston(folder / "cad.toml")
    assert cad.radius == pytest.approx(parametric.radius, abs=1e-12)
    assert cad.gap == pytest.approx(parametric.gap, abs=1e-12)
    np.testing.assert_allclose(cad.pole_spans(), parametric.pole_spans(), atol=1e-12)
    # the coil's mean radius comes from the surveyed area: the resistance is the parametric one
    assert cad.coil_resistance == pytest.approx(parametric.coil_resistance, rel=1e-9)
    assert cad.gap_extent() == pytest.approx(parametric.gap_extent(), abs=1e-12)


def test_same_shape_both_ways_agrees_within_the_discretisation_error(both):
    parametric, folder = both
    cad = load_piston(folder / "cad.toml")
    a = PistonModel(parametric).solve(1.0, error_estimate=True)
    b = PistonModel(cad).solve(1.0, error_estimate=True)
    for pa, pb in zip(a.poles, b.poles):
        # the two meshes differ (the CAD size rule sees regions, not parameters): they agree to within the
        # sum of their estimated errors (measured: 3e-5 relative, estimates 3-7e-5)
        assert abs(pa.mean_B_T - pb.mean_B_T) <= 2 * (pa.mean_B_error_T + pb.mean_B_error_T)
        assert abs(pa.mean_B_T - pb.mean_B_T) < 2e-4 * pa.mean_B_T
    assert b.flux_linkage_Wb == pytest.approx(a.flux_linkage_Wb, rel=2e-4)


@pytest.mark.parametrize(
    "change, field, message",
    [
        (('core = "AISI 1018"', 'kore = "AISI 1018"'), "regions.kore", "no surface named 'kore'"),
        (('air = "air"\n', ""), "regions", "surfaces without a material: ['air']"),
        (
            ('regions = ["pole_gap_1", "pole_gap_2"]', 'regions = ["pole_gap_1", "housing"]'),
            "gap.regions",
            "annuli of one inner and one outer radius",
        ),
        (
            ('regions = ["pole_gap_1", "pole_gap_2"]', 'regions = ["pole_gap_2", "pole_gap_1"]'),
            "gap.regions",
            "in order along z",
        ),
        (('file = "piston.geo"', 'file = "nothing.geo"'), "model.file", "file not found"),
        (('file = "piston.geo"', 'file = "piston.dxf"'), "model.file", "must be one of"),
        (("direction = 1", "direction = 2"), "coils.coil_1.direction", "must be 1 or -1"),
        (("turns = 300", "turns = 0"), "coils.coil_1.turns", "whole number in 1..100000"),
    ],
)
def test_bad_cad_designs_name_the_field(both, change, field, message):
    _, folder = both
    path = folder / "bad.toml"
    path.write_text(DESIGN.replace(*change))
    with pytest.raises(InputError, match=re.escape(message)) as err:
        load_piston(path)
    assert err.value.field == field and err.value.source == str(path)


def test_every_problem_of_a_cad_design_is_reported_at_once(both):
    _, folder = both
    path = folder / "many.toml"
    text = DESIGN.replace('file = "piston.geo"', 'file = "piston.dxf"').replace("direction = 1", "direction = 2")
    text = text.replace("wire_diameter = 0.000321", "wire_diameter = 0.321")  # mm given as m
    text = text.replace("rod_radius = 0.005", "rod_radius = -0.005\nradius = 0.016") + "[mesh]\ngap_elements = 0\n"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_piston(path)
    assert [f for f, _ in err.value.problems] == [
        "coil.wire_diameter",
        "piston.radius",
        "piston.rod_radius",
        "mesh.gap_elements",
        "model.file",
        "coils.coil_1.direction",
    ]
    message = str(err.value)
    assert "coil.wire_diameter: must be a number in [1e-06, 0.01] m, got 0.321" in message
    assert "piston.radius: unknown key; allowed in [piston]: rod_radius" in message
    assert "piston.rod_radius: must be a number in [0, 2] m, got -0.005" in message
    assert "mesh.gap_elements: must be a whole number in 1..50, got 0" in message
    assert "model.file: must be one of" in message and "coils.coil_1.direction: must be 1 or -1, got 2" in message
