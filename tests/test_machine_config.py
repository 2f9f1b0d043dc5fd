"""Machine file: the shipped reference loads; bad inputs give errors naming the field and the allowed range."""

import dataclasses
import pickle

import numpy as np
import pytest

from mrdesign.errors import InputError
from mrdesign.io import read_toml
from mrdesign.machine.config import REFERENCE_MACHINE, SCHEMA, SECTIONS, Feet, MachineConfig


def _write(tmp_path, text):
    path = tmp_path / "machine.toml"
    path.write_text(text)
    return path


def test_reference_machine_loads_with_its_published_numbers():
    cfg = MachineConfig.reference()
    # values of the shipped source-tagged set (IFB / Nguyen et al. 2014 / Spencer et al. 1997)
    assert cfg.springs.stiffness == 9000.0 and cfg.springs.free_length == 0.172
    assert cfg.unbalance.mass == 0.5 and cfg.spin_profile.rpm[-1] == 1000.0
    assert cfg.total_mass == pytest.approx(22.0 + 49.5 + 10.0 + 0.5)
    assert cfg.spin_rpm(40.0) == pytest.approx(93 + (1000 - 93) * 0.5)


def test_missing_section_is_named(tmp_path):
    text = REFERENCE_MACHINE.read_text()
    start = text.index("[springs]")
    end = text.index("[dampers]")
    path = _write(tmp_path, text[:start] + text[end:])
    with pytest.raises(InputError, match=r"missing section \[springs\]") as err:
        MachineConfig.from_toml(path)
    assert err.value.field == "springs" and err.value.source == str(path)


def test_spring_that_would_push_is_rejected(tmp_path):
    text = REFERENCE_MACHINE.read_text().replace("free_length = 0.172", "free_length = 0.25")
    with pytest.raises(InputError, match="would push") as err:
        MachineConfig.from_toml(_write(tmp_path, text))
    assert err.value.field == "springs.free_length"
    assert "0.2035" in str(err.value)  # installed length of spring 0 from the node coordinates


def test_speed_profile_with_decreasing_time_is_rejected(tmp_path):
    text = REFERENCE_MACHINE.read_text().replace(
        "t = [0.0, 10.0, 20.0, 60.0, 90.0]", "t = [0.0, 10.0, 20.0, 15.0, 90.0]"
    )
    with pytest.raises(InputError, match="strictly increasing") as err:
        MachineConfig.from_toml(_write(tmp_path, text))
    assert err.value.field == "spin_profile.t" and "entry 3" in str(err.value)


@pytest.mark.parametrize(
    "section, key, value, message",
    [
        ("springs", "stiffness", -1.0, r"must be a number in \[1, 1e\+08\] N/m"),
        ("tub", "mass", 1e-9, r"must be a number in \[0.1, 1000\] kg"),  # a 1 ug tub (issue 21)
        ("cabinet", "size", [0.6, 0.85, 5.8e-4], r"must be a list of 3 numbers in \[0.01, 5\] m"),  # mm read as m
        ("feet", "mu_kinetic", 0.5, "must be <= feet.mu_static"),
        ("unbalance", "radius", 0.3, "must be <= drum.radius"),
        ("cabinet", "inertia", [1.0, 1.0, 3.0], "triangle inequality"),
        ("dampers", "model", "magic", "must be one of 'boucwen', 'linear'"),
        ("spin_profile", "rpm", [0.0, 93.0, 93.0, 1000.0], "as many entries"),
        ("feet", "positions", [[0.1, 0.2]], "list of \\[x, y, z\\] points"),
    ],
)
def test_bad_values_name_field_and_range(section, key, value, message):
    data = read_toml(REFERENCE_MACHINE)
    data[section][key] = value
    with pytest.raises(InputError, match=message) as err:
        MachineConfig(data, source="test.toml")
    assert err.value.field.startswith(section)


def test_unknown_key_and_section_are_rejected():
    data = read_toml(REFERENCE_MACHINE)
    data["tub"]["colour"] = "white"
    with pytest.raises(InputError, match="unknown key") as err:
        MachineConfig(data)
    assert err.value.field == "tub.colour"
    data = read_toml(REFERENCE_MACHINE)
    data["motor"] = {}
    with pytest.raises(InputError, match="unknown section"):
        MachineConfig(data)


def _documented_fields(doc):
    """{field: its description's first line} from a numpydoc ``Attributes`` section (``a, b : type`` lines)."""
    lines = doc.splitlines()
    out = {}
    for i, line in enumerate(lines):
        head = line.strip()
        if " : " in head and line.startswith("    ") and not line.startswith("        "):
            for name in head.split(" : ")[0].split(","):
                out[name.strip()] = lines[i + 1].strip()
    return out


def test_sections_are_the_schema_tables_with_their_units_documented():
    # one source of truth: each section class has the keys of its SCHEMA table, in order, and documents each
    # field with the unit SCHEMA states for it
    assert list(SECTIONS) == list(SCHEMA)
    for name, kind in SECTIONS.items():
        assert [f.name for f in dataclasses.fields(kind)] == list(SCHEMA[name])
        documented = _documented_fields(kind.__doc__)
        assert sorted(documented) == sorted(SCHEMA[name]), kind.__name__
        for key, spec in SCHEMA[name].items():
            unit = getattr(spec, "unit", "-")
            if unit != "-":
                assert f"[{unit}]" in documented[key], f"{kind.__name__}.{key}: [{unit}] not in {documented[key]!r}"


def test_sections_are_typed_frozen_objects_filled_from_the_file():
    cfg = MachineConfig.reference()
    data = read_toml(REFERENCE_MACHINE)
    assert isinstance(cfg.feet, Feet) and cfg.feet.k_normal == data["feet"]["k_normal"] == 5.0e5
    assert cfg.feet.breakaway_fraction == 0.5 and cfg.unbalance.angle == 0.0  # the SCHEMA defaults
    np.testing.assert_array_equal(cfg.dampers.tub_nodes, data["dampers"]["tub_nodes"])
    assert cfg.dampers.tub_nodes.dtype == np.float64
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.feet.k_normal = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.feet = cfg.tub
    with pytest.raises(TypeError):
        cfg["feet"]  # no string-keyed access left


def test_replace_and_pickle_keep_every_value():
    cfg = MachineConfig.reference()
    other = cfg.replace("feet", mu_static=0.05, mu_kinetic=0.04)
    assert (other.feet.mu_static, other.feet.mu_kinetic, cfg.feet.mu_static) == (0.05, 0.04, 0.4)
    assert other.tub is not cfg.tub and other.tub.mass == cfg.tub.mass and not other.bounded
    with pytest.raises(InputError, match="unknown section") as err:
        cfg.replace("motor", power=1.0)
    assert err.value.field == "motor"
    back = pickle.loads(pickle.dumps(other))
    for name in SECTIONS:
        for key, value in vars(getattr(other, name)).items():
            np.testing.assert_array_equal(getattr(getattr(back, name), key), value)
    assert back.source == other.source and back.bounded is False
