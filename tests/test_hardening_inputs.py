"""Hostile input to the files beyond the geometry (issue 13): machine, damper, gains, pipeline, sweep and study
TOML, test CSVs, and command-line options. One validation layer (mrdesign.schema): every problem of a file at
once, each naming the file, the key, the value found and what is allowed."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrdesign.cli import main
from mrdesign.control.library import GAINS_SCHEMA, make_controller, read_gains
from mrdesign.damper.boucwen import FILE_SCHEMA, BoucWenParameters
from mrdesign.errors import InputError
from mrdesign.fit.testdata import read_test_table
from mrdesign.io import read_toml, toml_text
from mrdesign.machine.config import REFERENCE_MACHINE, SCHEMA, MachineConfig, check_run_options
from mrdesign.schema import Number, Problems, check_table, check_values

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bad_inputs import DAMPER, GAINS, tests_csv as _tests_csv  # noqa: E402


def test_schema_reports_every_problem_with_value_and_range():
    spec = {
        "mass": Number("kg", low=0, high=1e3, low_open=True),
        "size": Number("m", low=0, high=5, shape="vec3"),
        "turns": Number("-", low=1, high=1e5, integer=True),
    }
    problems = Problems("m.toml")
    check_table({"mass": -1.0, "size": [600, 850, 580], "turns": 2.5, "colour": "red"}, spec, problems, "tub")
    with pytest.raises(InputError) as err:
        problems.raise_if_any()
    text = str(err.value)
    assert [f for f, _ in err.value.problems] == ["tub.colour", "tub.mass", "tub.size", "tub.turns"]
    assert "m.toml: tub.mass: must be a number in (0, 1000] kg, got -1.0" in text
    assert "[600, 850, 580]" in text and "in [0, 5] m" in text and "whole number in [1, 100000]" in text
    assert text.count("m.toml") == 5  # the header and every problem name the file


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 2**70, "1.0", True, None, [1.0], {"a": 1}])
def test_schema_numbers_refuse_non_finite_huge_and_wrong_types(value):
    problems = Problems("f.toml")
    assert check_table({"x": value}, {"x": Number("m", low=0, high=1)}, problems) == {}
    assert problems.items and problems.items[0][0] == "x"


def test_a_machine_file_reports_all_its_problems_at_once(tmp_path):
    text = (
        REFERENCE_MACHINE.read_text()
        .replace("mass = 22.0", "mass = -22.0")
        .replace("size = [0.60, 0.85, 0.58]", "size = [600, 850, 580]")  # millimetres
        .replace("[tub]", "[tub]\ncolour = 'white'")
        .replace("k_normal = 5.0e5", "k_normal = nan")
    )
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        MachineConfig.from_toml(path)
    fields = {f for f, _ in err.value.problems}
    assert fields == {"cabinet.mass", "cabinet.size", "tub.colour", "feet.k_normal"}
    assert err.value.source == str(path) and "got [600, 850, 580]" in str(err.value)


def test_a_machine_file_unit_typo_is_caught(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(REFERENCE_MACHINE.read_text().replace("mass = 49.5", "mass = 49500.0"))  # grams
    with pytest.raises(InputError, match=r"tub.mass: must be a number in \[0.1, 1000\] kg, got 49500.0"):
        MachineConfig.from_toml(path)
    path.write_text(REFERENCE_MACHINE.read_text().replace("mass = 49.5", "mass = 0.0495"))  # tonnes
    with pytest.raises(InputError, match=r"tub.mass: must be a number in \[0.1, 1000\] kg, got 0.0495"):
        MachineConfig.from_toml(path)


def test_programmatic_variants_keep_types_and_signs_without_file_bounds():
    cfg = MachineConfig.reference()
    assert cfg.replace("cabinet", mass=1e6, inertia=[1e6, 1e6, 1e6]).cabinet.mass == 1e6  # a fixed cabinet
    with pytest.raises(InputError, match="cabinet.mass"):
        cfg.replace("cabinet", mass=-1.0)


def test_a_damper_file_reports_all_its_problems(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text(
        DAMPER.replace("c0a = 2100.0", "c0a = 2.1e10")
        .replace("eta = 190.0", "eta = nan")
        .replace("A = 301.0", "A = 301.0\nB = 1")
        + "[extra]\n"
    )
    with pytest.raises(InputError) as err:
        BoucWenParameters.from_toml(path)
    assert {f for f, _ in err.value.problems} == {"parameters.c0a", "parameters.eta", "parameters.B", "extra"}
    assert "in (0, 1e+08] N s/m, got 21000000000.0" in str(err.value)


def test_every_damper_parameter_has_a_physical_upper_bound(tmp_path):
    assert all(f.high is not None for k, f in FILE_SCHEMA.items() if k != "x0")  # x0: the preload k1*x0 is
    thesis = BoucWenParameters.thesis().to_dict()
    assert all(
        FILE_SCHEMA[k].high > abs(thesis[k]) for k in FILE_SCHEMA if k != "x0" and k in thesis
    )  # slew_rate: none
    path = tmp_path / "d.toml"
    path.write_text(DAMPER.replace("x0 = 0.143", "x0 = 6e5").replace("k1 = 500.0", "k1 = 1e-4"))
    assert BoucWenParameters.from_toml(path).x0 == 6e5  # a fit's poorly identified k1: a large x0 is fine
    path.write_text(DAMPER.replace("x0 = 0.143", "x0 = 1e5"))
    with pytest.raises(InputError, match=r"parameters.x0: the preload k1\*x0 = 5e\+07 N must be within"):
        BoucWenParameters.from_toml(path)


def test_a_gains_file_reports_all_its_problems(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text(
        GAINS.replace("kp = 314.0", 'kp = "x"')
        .replace("ki = 18.85", "ki = -1.0")
        .replace("band_rpm = [79.8, 248.3]", "band_rpm = [300.0, 60.0]")
        + "\n[fuzzy]\n"
    )
    with pytest.raises(InputError) as err:
        make_controller("pid", path)  # any controller: the whole file is checked
    assert {f for f, _ in err.value.problems} == {"pi.kp", "pi.ki", "speed-scheduled.band_rpm", "fuzzy"}
    assert read_gains(Path(__file__).resolve().parents[1] / "src/mrdesign/control/data/gains.toml")["pi"]["kp"] == 314


def test_every_gain_has_an_upper_bound():
    for section in GAINS_SCHEMA.values():
        assert all(f.high is not None for f in section.values() if isinstance(f, Number))


def test_a_test_csv_reports_every_bad_column(tmp_path):
    lines = _tests_csv().splitlines()
    lines[3] = lines[3].replace("a,", "a,", 1).split(",")
    lines[3][3] = "abc"  # F_N
    lines[3] = ",".join(lines[3])
    cells = lines[5].split(",")
    cells[1] = "inf"  # t_s
    lines[5] = ",".join(cells)
    path = tmp_path / "t.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as err:
        read_test_table(path)
    assert {f for f, _ in err.value.problems} == {"F_N", "t_s"}
    assert "data row 3" in str(err.value) and "data row 5" in str(err.value)


@pytest.mark.parametrize("content", ["test,t_s\n".encode("utf-16"), b"caf\xe9,1\n", bytes(range(256))])
def test_a_non_text_csv_is_a_clear_error_without_echo(tmp_path, content):
    path = tmp_path / "t.csv"
    path.write_bytes(content)
    with pytest.raises(InputError, match="not UTF-8|not a text file") as err:
        read_test_table(path)
    assert "caf" not in str(err.value)


def test_run_options_have_sample_budgets():
    with pytest.raises(InputError) as err:
        check_run_options(duration_s=1e4, output_rate_Hz=1e4, control_rate_Hz=1e5, seed=-1)
    assert {f for f, _ in err.value.problems} == {"seed"}
    with pytest.raises(InputError) as err:
        check_run_options(duration_s=1e4, output_rate_Hz=1e4, control_rate_Hz=1e4)
    assert {f for f, _ in err.value.problems} == {"output_rate_Hz", "control_rate_Hz"}
    assert err.value.source is None and "--" not in str(err.value)  # the library names no flag


@pytest.mark.parametrize(
    "argv, option",
    [
        (["machine", "--duration", "1e7"], "--duration"),
        (["machine", "--output-rate", "1e9", "--duration", "1"], "--output-rate"),
        (["machine", "--controller", "pi", "--control-rate", "0"], "--control-rate"),
        (["machine", "--controller", "pi", "--seed", "-1"], "--seed"),
        (["fit", "--data", "x.csv", "--seed", "-1"], "--seed"),
        (["fit", "--data", "x.csv", "--settle", "2"], "--settle"),
        (["tune", "--controller", "pi", "--budget", "0"], "--budget"),
    ],
)
def test_absurd_options_name_the_option_and_range(argv, option, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path / ("o.toml" if argv[0] in ("fit", "tune") else "o"))]) == 2
    err = capsys.readouterr().err
    assert f"command line: {option}: must be" in err and "got" in err
    assert not (tmp_path / "o").exists() and not (tmp_path / "o.toml").exists()


def test_an_unwritable_output_folder_is_refused_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["machine", "--out", str(blocker)]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["fit", "--data", "x.csv", "--out", str(blocker / "d.toml")]) == 2
    assert "--out" in capsys.readouterr().err


def test_check_values_skips_what_is_not_given():
    assert check_values({"duration_s": None, "seed": 3}, {"duration_s": Number("s", low=0), "seed": Number()}) == {
        "seed": 3.0
    }


# --- property-based: random values in every key never give a traceback ------------------------------------

VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**80), max_value=2**80),
    st.text(max_size=5),
    st.booleans(),
    st.lists(st.floats(allow_nan=True), max_size=4),
    st.lists(st.lists(st.integers(-5, 5), max_size=4), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)
MACHINE_KEYS = [(s, k) for s, spec in SCHEMA.items() for k in spec]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(MACHINE_KEYS), value=VALUES)
def test_any_value_in_any_machine_key_is_accepted_or_named(key, value):
    data = read_toml(REFERENCE_MACHINE)
    data[key[0]][key[1]] = value
    try:
        MachineConfig(data, source="m.toml")
    except InputError as exc:
        assert exc.source == "m.toml" and exc.problems


DAMPER_KEYS = list(FILE_SCHEMA)


@settings(max_examples=100, deadline=None)
@given(key=st.sampled_from(DAMPER_KEYS), value=VALUES)
def test_any_value_in_any_damper_key_is_accepted_or_named(key, value, tmp_path_factory):
    data = read_toml(Path(__file__).resolve().parents[1] / "src/mrdesign/damper/data/spencer1997.toml")
    data["parameters"][key] = value
    path = tmp_path_factory.mktemp("d") / "d.toml"
    try:
        path.write_text(toml_text(data))
    except (TypeError, ValueError):
        return  # not representable in TOML (e.g. a dict key the TOML writer refuses)
    try:
        p = BoucWenParameters.from_toml(path)
        assert np.isfinite(getattr(p, key))
    except InputError as exc:
        assert exc.source == str(path)
