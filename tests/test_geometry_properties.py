"""Property-based tests of the parametric piston (hypothesis): every random design either meshes and
solves or is refused with an InputError naming a field; every bad value of any key is refused naming
that key; no traceback either way."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mrdesign.errors import InputError
from mrdesign.magnetics.geometry import PistonGeometry
from mrdesign.magnetics.piston import PistonModel


@st.composite
def designs(draw):
    coils = draw(st.integers(1, 3))
    return dict(
        radius=draw(st.floats(8, 30)) * 1e-3,
        gap=draw(st.floats(0.3, 2.0)) * 1e-3,
        pole_lengths=tuple(draw(st.floats(2, 12)) * 1e-3 for _ in range(coils + 1)),
        coil_length=draw(st.floats(3, 15)) * 1e-3,
        coil_depth=draw(st.floats(1.5, 8)) * 1e-3,
        flange_length=draw(st.sampled_from([0.0, 1e-3, 2.5e-3])),
        rod_radius=draw(st.floats(2, 7)) * 1e-3,
        rod_sides=draw(st.sampled_from(["upper", "both", "none"])),
        bridge_thickness=draw(st.sampled_from([0.0, 0.3e-3, 0.8e-3])),
        chamfer=draw(st.sampled_from([0.0, 0.4e-3, 1.0e-3])),
        housing_wall=draw(st.floats(2, 8)) * 1e-3,
        housing_extension=draw(st.sampled_from([0.0, 5e-3, 20e-3])),
        turns=draw(st.integers(20, 400)),
        wire_diameter=draw(st.floats(0.2, 0.6)) * 1e-3,
        far_factor=draw(st.sampled_from([3.0, 5.0])),
        gap_elements=draw(st.integers(2, 5)),
    )


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(designs())
def test_every_random_design_solves_or_names_its_problem(params):
    try:
        geometry = PistonGeometry(**params)
    except InputError as exc:
        assert exc.field and exc.field.split(".")[0] in ("piston", "gap", "coil", "housing", "mesh"), exc
        return
    result = PistonModel(geometry, order=1, mesh_scale=2.0).solve(1.0)
    assert result.newton.residuals[-1] <= 1e-8
    signs = np.sign([p.flux_Br_T for p in result.poles])
    assert np.all(signs[:-1] == -signs[1:])  # alternating coils, alternating pole fluxes
    assert all(math.isfinite(p.mean_B_T) and p.mean_B_T > 0 for p in result.poles)


KEYS = {
    "radius": "piston.radius",
    "gap": "gap.height",
    "coil_length": "piston.coil_length",
    "coil_depth": "piston.coil_depth",
    "flange_length": "piston.flange_length",
    "rod_radius": "piston.rod_radius",
    "housing_wall": "housing.wall",
    "housing_extension": "housing.extension",
    "wire_diameter": "coil.wire_diameter",
    "wire_resistivity": "coil.resistivity",
    "turns": "coil.turns",
    "gap_elements": "mesh.gap_elements",
    "far_factor": "mesh.far_factor",
    "chamfer": "piston.chamfer",
    "bridge_thickness": "piston.bridge_thickness",
    "rod_sides": "piston.rod",
    "pole_lengths": "piston.pole_lengths",
    "name": "name",
}
BAD = st.one_of(
    st.just(float("nan")),
    st.just(float("inf")),
    st.just(-1.0),
    st.just(1e6),
    st.just(2**70),
    st.just("0.01"),
    st.just(True),
    st.just(None),
    st.just([]),
)


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(sorted(KEYS)), BAD)
def test_every_bad_value_is_refused_naming_its_key(key, value):
    assume(not (key == "name" and value == "0.01"))  # a valid name
    with pytest.raises(InputError) as err:
        PistonGeometry(**{key: value})
    assert err.value.field.startswith(KEYS[key]), (key, value, err.value)
