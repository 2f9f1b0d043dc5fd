"""CAD exchange files that work (issue 21, item 2): the shipped CAD piston (geometry/bridge-cad.geo) exported to STEP
in two writers' conventions and two units gives the .geo result; a model whose parts do not tile one connected
domain, drawn in the wrong unit, or with a coil that is also a material region is refused."""

import re

import pytest

from mrdesign.errors import InputError
from mrdesign.magnetics.geometry import DESIGNS, load_piston
from mrdesign.magnetics.piston import PistonModel

from cad_support import inside_points, write_step_one_product, write_step_per_face

GEO = DESIGNS / "bridge-cad.geo"
DESIGN = (DESIGNS / "bridge-cad.toml").read_text()


def _design(folder, model_name, extra=""):
    path = folder / f"{model_name}.toml"
    path.write_text(DESIGN.replace('file = "bridge-cad.geo"', f'file = "{model_name}"\n{extra}'))
    return path


def _points_table(points):
    rows = [f"{name} = {[[float(r), float(z)] for r, z in where]}" for name, where in points.items()]
    return "[model.points]\n" + "\n".join(rows) + "\n"


@pytest.fixture(scope="module")
def reference():
    """The .geo result: mean pole |B| [T] and flux linkage [Wb] at 1 A."""
    result = PistonModel(load_piston(DESIGNS / "bridge-cad.toml")).solve(1.0, error_estimate=False)
    return [p.mean_B_T for p in result.poles], result.flux_linkage_Wb


@pytest.mark.parametrize(
    "convention, unit",
    [("per-face", "mm"), ("per-face", "m"), ("one-product", "mm"), ("one-product", "m")],
)
def test_step_round_trip_gives_the_geo_result(tmp_path, reference, convention, unit):
    name = f"piston-{unit}.step"
    if convention == "per-face":  # gmsh/OpenCASCADE: a product per face, named; edges not shared
        write_step_per_face(GEO, tmp_path / name, unit)
        design = _design(tmp_path, name)
    else:  # one product, one shell with shared edges; faces named in the design by a point inside
        write_step_one_product(GEO, tmp_path / name, unit)
        design = _design(tmp_path, name, _points_table(inside_points(GEO)))
    piston = load_piston(design)
    assert piston.gap == pytest.approx(0.001, rel=1e-9)  # bridge-cad.geo: g = 0.001 m
    result = PistonModel(piston).solve(1.0, error_estimate=False)
    poles, linkage = reference
    for b_geo, pole in zip(poles, result.poles):
        assert pole.mean_B_T == pytest.approx(b_geo, rel=5e-4)  # issue 21: within 0.05 %
    assert result.flux_linkage_Wb == pytest.approx(linkage, rel=5e-4)


def test_a_step_drawn_in_metres_labelled_millimetres_is_refused(tmp_path):
    write_step_per_face(GEO, tmp_path / "wrong.step", "mislabelled")
    with pytest.raises(InputError, match=re.escape("below 1e-05 m (10 um): is the model's length unit right")):
        load_piston(_design(tmp_path, "wrong.step"))


def _two_rectangles(path, second_x):
    """A STEP of two named unit-mm squares 'steel' at x = 0 and 'air' at ``second_x`` [mm]."""
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addRectangle(0, 0, 0, 10, 10)
        gmsh.model.occ.addRectangle(second_x, 0, 0, 10, 10)
        gmsh.model.occ.synchronize()
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    names = iter(["steel", "air"])
    text = re.sub(
        r"PRODUCT\('[^']* \d+\.\d+',\s*'[^']*'", lambda m: "PRODUCT('{0}','{0}'".format(next(names)), path.read_text()
    )
    path.write_text(text)


@pytest.mark.parametrize(
    "second_x, message",
    [(20, "2 separate parts that share no edge (air; steel)"), (5, "the surfaces ['air', 'steel'] overlap")],
)
def test_a_disconnected_or_overlapping_model_is_refused(tmp_path, second_x, message):
    from mrdesign.magnetics.cad_import import read_model

    _two_rectangles(tmp_path / "m.step", second_x)
    with pytest.raises(InputError, match=re.escape(message)) as err:
        read_model(tmp_path / "m.step")
    assert err.value.source == str(tmp_path / "m.step") and err.value.field == "regions"


def test_touching_parts_get_shared_edges(tmp_path):
    """Two squares side by side, exported without shared edges, are fragmented into one domain."""
    from mrdesign.magnetics.cad_import import read_model

    _two_rectangles(tmp_path / "m.step", 10)
    model = read_model(tmp_path / "m.step")
    assert model.surfaces["steel"].area == pytest.approx(1e-4, rel=1e-12)  # 10 mm x 10 mm in m^2
    assert model.surfaces["air"].box == pytest.approx((0.01, 0.02, 0.0, 0.01), abs=1e-15)


@pytest.mark.parametrize(
    "edit, field, message",
    [
        (('air = "air"', 'air = "air"\nwinding = "copper"'), "regions.winding", "is a coil ([coils.winding])"),
        (('regions = ["gap_lower", "gap_upper"]', 'regions = ["winding"]'), "gap.regions", "'winding' is a coil"),
        (('regions = ["gap_lower", "gap_upper"]', 'regions = ["nowhere"]'), "gap.regions", "not in [regions]"),
    ],
)
def test_a_coil_is_not_a_material_region(tmp_path, edit, field, message):
    (tmp_path / "bridge-cad.geo").write_text(GEO.read_text())
    path = tmp_path / "d.toml"
    path.write_text(DESIGN.replace(*edit))
    with pytest.raises(InputError, match=re.escape(message)) as err:
        load_piston(path)
    assert err.value.field == field


def test_a_point_outside_every_face_is_refused(tmp_path):
    write_step_one_product(GEO, tmp_path / "p.step", "mm")
    points = inside_points(GEO)
    points["core"] = [(5.0, 5.0)]  # 5 m: outside the model
    with pytest.raises(InputError, match=re.escape("the point (5, 5) m lies in no face")) as err:
        load_piston(_design(tmp_path, "p.step", _points_table(points)))
    assert err.value.field == "model.points.core"
