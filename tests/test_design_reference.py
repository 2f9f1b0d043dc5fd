"""The design-file reference (docs/design-file.md, tables from mrdesign.damper.reference): every key the readers
accept is on the page, and the ranges it states are the ones the readers enforce."""

from __future__ import annotations

import copy

import pytest

from mrdesign.damper import design as damper_design
from mrdesign.damper.reference import design_file_keys, geometry_fields, reference_markdown
from mrdesign.errors import InputError
from mrdesign.io import read_toml
from mrdesign.magnetics import cad, geometry
from mrdesign.magnetics.geometry import PistonGeometry, design_path
from mrdesign.schema import Number, Problems, Table


def accepted_keys() -> set[tuple[str, str]]:
    """(section, key) of every key a design file may hold, read from the readers themselves (not the reference)."""
    keys = {(section, key) for section, key, _ in geometry.FIELDS.values()}
    keys |= {("materials", k) for k in (*geometry.DEFAULT_MATERIALS, *geometry.OPTIONAL_MATERIALS)}
    keys |= {(section, key) for section, spec in damper_design.SECTIONS.items() for key in spec}
    for section, spec in cad.SCHEMA.items():  # the CAD file's fixed tables (free ones are keyed by surface)
        if isinstance(spec, Table):
            keys |= {(section, key) for key in spec.fields}
    return keys


def test_every_key_a_reader_accepts_is_in_the_reference():
    listed = {(k.section, k.key) for k in design_file_keys()}
    missing = accepted_keys() - listed
    assert not missing, f"keys missing from the design-file reference: {sorted(missing)}"
    text = reference_markdown()
    for section, key in sorted(accepted_keys()):
        assert f"`[{section}]`" in text and f"`{key}`" in text, (section, key)
    # the sections CAD designs take as free tables (one key per surface or material) have their rows too
    sections = {k.section for k in design_file_keys()}
    assert {"regions", "coils.<surface>", "conductivity", "model.points"} <= sections


def test_every_row_has_a_meaning_and_a_default():
    for k in design_file_keys():
        assert k.meaning and k.default and k.allowed, k


def _out_of_range(spec: Number):
    """Values just outside a field's bounds (a scalar; the per-coil keys take one value for every coil)."""
    values = []
    if spec.high is not None:
        values.append(spec.high + 1 if spec.integer else spec.high * 1.5)
    if spec.low is not None:
        values.append(spec.low - 1 if spec.integer or spec.low == 0 else spec.low / 2)
    return values


CASES = [
    (section, key, value)
    for (section, key), spec in geometry_fields().items()
    if isinstance(spec, Number)
    for value in _out_of_range(spec)
]


@pytest.mark.parametrize(("section", "key", "value"), CASES, ids=lambda x: str(x))
def test_the_stated_geometry_ranges_are_the_ones_the_reader_enforces(section, key, value):
    data = copy.deepcopy(read_toml(design_path("rd1005-like")))
    data.setdefault(section, {})[key] = [value, value] if key == "pole_lengths" else value
    with pytest.raises(InputError) as error:
        PistonGeometry.from_dict(data, source="probe.toml")
    assert error.value.field.startswith(f"{section}.{key}"), (error.value.field, str(error.value))


def test_the_defaults_lie_in_the_stated_ranges():
    default = PistonGeometry()
    for (section, key), spec in geometry_fields().items():
        attr = {(s, k): a for a, (s, k, _) in geometry.FIELDS.items()}[(section, key)]
        value = getattr(default, attr)
        problems = Problems("defaults")
        spec.check(list(value) if isinstance(value, tuple) else value, f"{section}.{key}", problems)
        assert not problems, problems.items


def test_no_two_keys_read_alike():
    # keys a docstring documents together (coil_length, coil_depth) would otherwise share one text on the page
    meanings: dict = {}
    for k in design_file_keys():
        meanings.setdefault(k.meaning, []).append(k.name)
    assert not [names for names in meanings.values() if len(names) > 1]
    rows = {k.name: k.meaning for k in design_file_keys()}
    assert rows["piston.coil_length"].startswith("Axial length") and "radial" not in rows["piston.coil_length"].lower()
    assert rows["piston.coil_depth"].startswith("Radial depth") and "axial length" not in rows["piston.coil_depth"]
