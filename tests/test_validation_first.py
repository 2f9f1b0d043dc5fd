"""Validate before working (issue 21, item 5): every file a pipeline, sweep or study names, every sweep value,
objective and constraint is checked with its own schema before the first stage or point; relative paths resolve
against the file that names them; grids that would run for hours say so first. Each case here was accepted by the
code before (a bad machine file reported after the FEM, maps and fit; sweep values failing every point at exit 0;
unknown objectives accepted; a relative model file resolved against a temporary folder; the shipped chain study
refused by its own validation)."""

import shutil
from pathlib import Path

import pytest

from mrdesign.cli import main
from mrdesign.control.library import DEFAULT_GAINS
from mrdesign.errors import InputError
from mrdesign.io import read_toml
from mrdesign.machine.config import REFERENCE_MACHINE
from mrdesign.pipeline.chain import ChainStudy
from mrdesign.pipeline.optimize import Study
from mrdesign.pipeline.run import Pipeline
from mrdesign.pipeline.sweep import Sweep, point_design

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "pipelines").glob("*.toml"))


def reader(path: Path):
    """The class that reads a shipped file (as the commands dispatch: run, sweep, optimize)."""
    data = read_toml(path)
    if data.get("kind") == "chain":
        return ChainStudy
    if "objective" in data:
        return Study
    return Sweep if "parameters" in data else Pipeline


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_pipeline_sweep_and_study_passes_its_own_validation(path):
    parsed = reader(path).from_toml(path)
    assert parsed.name == path.stem
    assert parsed.warnings == []  # none of them would run for hours


def test_the_shipped_files_are_all_read():
    assert {reader(p) for p in SHIPPED} == {Pipeline, Sweep, Study, ChainStudy}


PIPELINE = """
name = "p"
[design]
geometry = "washer"
[machine]
cases = ["off", "pi"]
machine = "machine.toml"
gains = "gains.toml"
"""


def test_a_pipeline_checks_its_machine_and_gains_files_before_any_stage(tmp_path, capsys):
    (tmp_path / "machine.toml").write_text(REFERENCE_MACHINE.read_text().replace("mass = 49.5", "mass = 1e-9"))
    (tmp_path / "gains.toml").write_text(DEFAULT_GAINS.read_text().replace("kp = 314.0", 'kp = "high"'))
    (tmp_path / "p.toml").write_text(PIPELINE)
    with pytest.raises(InputError) as err:
        Pipeline.from_toml(tmp_path / "p.toml")
    fields = [f for f, _ in err.value.problems]
    assert fields == ["machine.gains", "machine.machine"]  # both at once
    text = str(err.value)
    assert "gains.toml: pi.kp" in text and "'high'" in text
    assert "machine.toml: tub.mass: must be a number in [0.1, 1000] kg, got 1e-09" in text
    assert main(["run", str(tmp_path / "p.toml"), "--out", str(tmp_path / "out")]) == 2
    assert "machine.toml: tub.mass" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # no stage ran


def test_a_pipeline_reads_accept_poor_fit_outside_the_fit_settings(tmp_path):
    (tmp_path / "p.toml").write_text('[design]\ngeometry = "washer"\n[fit]\naccept_poor_fit = true\n')
    pipe = Pipeline.from_toml(tmp_path / "p.toml")
    assert pipe.accept_poor_fit and "accept_poor_fit" not in pipe.settings["fit"]  # not part of the fit's key
    (tmp_path / "p.toml").write_text('[design]\ngeometry = "washer"\n[fit]\naccept_poor_fit = "yes"\n')
    with pytest.raises(InputError, match="must be true or false") as err:
        Pipeline.from_toml(tmp_path / "p.toml")
    assert err.value.field == "fit.accept_poor_fit"


def test_a_pipeline_that_would_run_for_hours_says_so(tmp_path):
    # 10001 FEM currents: 0.4 s each (results/sweep/benchmark.txt) is about 1.1 h before maps and fit
    (tmp_path / "p.toml").write_text('[design]\ngeometry = "washer"\n[fem]\ncurrents_A = "0:1:0.0001"\n')
    (warning,) = Pipeline.from_toml(tmp_path / "p.toml").warnings
    assert "would take about 1.1 h" in warning


SWEEP = """
name = "s"
[design]
geometry = "washer"
[parameters]
"gap.height" = [0.0008, "wide", 5.0]
"gap.colour" = [1, 2]
"coil.turns" = [200, 250.5]
"""


def test_sweep_values_that_cannot_apply_are_refused_all_at_once(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(SWEEP)
    with pytest.raises(InputError) as err:
        Sweep.from_toml(tmp_path / "s.toml")
    assert [f for f, _ in err.value.problems] == [
        "parameters.gap.height",
        "parameters.gap.height",
        "parameters.gap.colour",
        "parameters.coil.turns",
    ]
    text = str(err.value)
    assert "value ['wide']: gap.height: must be a length in [1e-05, 2] m, got 'wide'" in text
    assert "value [5.0]: gap.height: must be a length" in text
    assert "gap.colour: unknown key" in text and "value [250.5]: coil.turns: must be a whole number" in text
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--scheduler", "in-process"]) == 2
    assert not (tmp_path / "o").exists()  # no point ran


def test_a_sweep_value_that_fails_only_with_others_is_left_to_its_point(tmp_path):
    # 400 turns fit the washer's 0.255 mm wire, 0.3 mm wire fits its 200 turns; together they do not fit the groove
    (tmp_path / "s.toml").write_text(
        'combine = "zip"\n[design]\ngeometry = "washer"\n[parameters]\n'
        '"coil.turns" = [200, 400]\n"coil.wire_diameter" = [0.000255, 0.0003]\n'
    )
    assert len(Sweep.from_toml(tmp_path / "s.toml").points()) == 2


def test_machine_sweep_values_are_checked_against_the_machine_schema(tmp_path):
    (tmp_path / "m.toml").write_text(
        'kind = "machine"\n[machine]\ndamper = "d.toml"\n[parameters]\ncontroller = ["off"]\n'
        '"unbalance.mass" = [0.5, "heavy"]\n"tub.mass" = [1e-9]\n"unbalance.angle" = [0.0, 1.0]\n'
    )
    (tmp_path / "d.toml").write_text("[parameters]\nc0a = -1\n")
    with pytest.raises(InputError) as err:
        Sweep.from_toml(tmp_path / "m.toml")
    text = str(err.value)
    assert [f for f, _ in err.value.problems][0] == "machine.damper" and "d.toml: " in text
    (tmp_path / "d.toml").unlink()
    (tmp_path / "m.toml").write_text((tmp_path / "m.toml").read_text().replace('damper = "d.toml"\n', ""))
    with pytest.raises(InputError) as err:
        Sweep.from_toml(tmp_path / "m.toml")
    text = str(err.value)
    assert [f for f, _ in err.value.problems] == ["parameters.unbalance.mass", "parameters.tub.mass"]
    assert "value ['heavy']: unbalance.mass: must be a number" in text
    assert "tub.mass: must be a number in [0.1, 1000] kg, got 1e-09" in text  # a key the file has as default too


def test_a_relative_model_file_in_a_sweep_is_the_sweep_files(tmp_path):
    cad = ROOT / "geometry"
    design = tmp_path / "designs"
    design.mkdir()
    for name in ("bridge-cad.toml", "bridge-cad.geo"):
        shutil.copyfile(cad / name, design / name)
    shutil.copyfile(cad / "bridge-cad.geo", tmp_path / "other.geo")
    (tmp_path / "s.toml").write_text(
        '[design]\ngeometry = "designs/bridge-cad.toml"\n[parameters]\n"model.file" = ["other.geo"]\n'
    )
    sweep = Sweep.from_toml(tmp_path / "s.toml")
    assert sweep.parameters["model.file"] == [str((tmp_path / "other.geo").resolve())]
    data = point_design(read_toml(design / "bridge-cad.toml"), sweep.points()[0], design, tmp_path)
    assert data["model"]["file"] == str((tmp_path / "other.geo").resolve())


def test_a_sweep_that_would_run_for_hours_says_so(tmp_path, capsys):
    values = ", ".join(str(0.0006 + 1e-6 * i) for i in range(100))
    turns = ", ".join(str(t) for t in range(150, 250))
    (tmp_path / "s.toml").write_text(
        f'[design]\ngeometry = "washer"\n[parameters]\n"gap.height" = [{values}]\n"coil.turns" = [{turns}]\n'
    )
    (warning,) = Sweep.from_toml(tmp_path / "s.toml").warnings  # 10^4 points at 2 currents, 0.4 s each: 2.2 h
    assert "would take about 2.2 h" in warning


STUDY = (ROOT / "pipelines" / "washer-optimize.toml").read_text().replace('"../geometry/washer.toml"', '"washer"')


@pytest.mark.parametrize(
    "old, new, field",
    [
        ('maximise = "dynamic_range"', 'maximise = "dynamic_rang"', "objective.maximise"),
        ("force_on_N = {min = 150.0}", "force_onN = {min = 150.0}", "constraints.force_onN"),
        ('maximise = "dynamic_range"', 'maximise = "map_points"', "objective.maximise"),  # only with a map
    ],
)
def test_unknown_objective_or_constraint_names_are_refused(tmp_path, old, new, field):
    assert old in STUDY
    (tmp_path / "s.toml").write_text(STUDY.replace(old, new))
    with pytest.raises(InputError) as err:
        Study.from_toml(tmp_path / "s.toml")
    assert err.value.field == field and "dynamic_range" in err.value.message


CHAIN = (ROOT / "pipelines" / "washer-chain-optimize.toml").read_text().replace("../geometry/", "")


@pytest.mark.parametrize(
    "old, new, field",
    [
        ("top_speed_walking_mm", "top_speed_wobble_mm", "objective.terms.top_speed_wobble_mm"),
        ('bearing = "revolute"', 'bearing = "revolute"\nfile = "m.toml"', "tub.mass"),
        ('controller = "pi"', 'controller = "pi"\nfile = "g.toml"', "pi.kp"),
    ],
)
def test_a_chain_study_checks_its_metrics_machine_and_gains(tmp_path, old, new, field):
    shutil.copyfile(ROOT / "geometry" / "washer.toml", tmp_path / "washer.toml")
    (tmp_path / "m.toml").write_text(REFERENCE_MACHINE.read_text().replace("mass = 49.5", "mass = 1e-9"))
    (tmp_path / "g.toml").write_text(DEFAULT_GAINS.read_text().replace("kp = 314.0", "kp = -1.0"))
    assert old in CHAIN
    (tmp_path / "c.toml").write_text(CHAIN.replace(old, new))
    with pytest.raises(InputError) as err:
        ChainStudy.from_toml(tmp_path / "c.toml")
    assert err.value.field == field


def test_the_results_a_study_may_name_are_those_a_point_computes():
    from mrdesign.pipeline.sweep import RESULTS, evaluate_point

    base = read_toml(ROOT / "geometry" / "washer.toml")
    base["mesh"]["gap_elements"] = 2
    row = evaluate_point(
        point_design(base, {}, ROOT / "geometry"), {"currents_A": [0.0, 1.0], "reference_velocity_m_s": 0.1}
    )
    assert row["status"] == "ok", row["error"]
    assert set(RESULTS) == {k for k, v in row.items() if isinstance(v, (int, float))}


def test_a_study_variable_that_no_design_can_take_is_refused(tmp_path):
    text = STUDY.replace('"gap.height" = [0.0006, 0.0012]', '"gap.colour" = [0.0006, 0.0012]')
    text = text.replace('"piston.coil_length" = [0.006, 0.010]', '"piston.coil_length" = [2.5, 3.0]')  # m for mm
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(InputError) as err:
        Study.from_toml(tmp_path / "s.toml")
    assert [f for f, _ in err.value.problems] == ["variables.gap.colour", "variables.piston.coil_length"]
    assert "gap.colour: unknown key" in str(err.value)
    (tmp_path / "s.toml").write_text(STUDY.replace("[120, 300]", "[120, 600]"))  # 600 turns alone overfill the coil
    assert Study.from_toml(tmp_path / "s.toml").variables["coil.turns"] == (120, 600)  # the search's to explore
