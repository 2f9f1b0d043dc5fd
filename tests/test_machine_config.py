"""Machine file: the shipped reference loads; bad inputs give errors naming the field and the allowed range."""

import pytest

from mrdesign.errors import InputError
from mrdesign.io import read_toml
from mrdesign.machine.config import REFERENCE_MACHINE, MachineConfig


def _write(tmp_path, text):
    path = tmp_path / "machine.toml"
    path.write_text(text)
    return path


def test_reference_machine_loads_with_its_published_numbers():
    cfg = MachineConfig.reference()
    # values of the shipped source-tagged set (IFB / Nguyen et al. 2014 / Spencer et al. 1997)
    assert cfg["springs"]["stiffness"] == 9000.0 and cfg["springs"]["free_length"] == 0.172
    assert cfg["unbalance"]["mass"] == 0.5 and cfg["spin_profile"]["rpm"][-1] == 1000.0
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
