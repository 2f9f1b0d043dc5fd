"""The ``mrdesign machine`` command: outputs, summary, modes table, and clear errors with exit code 2."""

import json

import pandas as pd
import pytest

from mrdesign.cli import main
from mrdesign.machine.config import REFERENCE_MACHINE


def test_machine_run_writes_table_summary_and_figures(tmp_path, capsys):
    out = tmp_path / "machine"
    assert main(["machine", "--duration", "4", "--out", str(out), "--bearing", "composite"]) == 0
    text = capsys.readouterr().out
    assert "composite bearing" in text and "walking" in text and "energy: drive" in text
    summary = json.loads((out / "summary.json").read_text())
    table = pd.read_csv(out / "time_history.csv")
    assert len(table) == 4 * 200 + 1 and table["t_s"].iloc[-1] == 4.0
    for column in (
        "tub_lateral_m",
        "tub_vertical_m",
        "tub_horizontal_m",
        "case_rot_y_rad",
        "damper1_force_N",
        "case_accel_damper2_m_s2",
        "spring1_force_N",
        "bearing_force_N",
        "foot4_slip_m_s",
        "tub_drum_contact_N",
        "work_drive_J",
    ):
        assert column in table
    # the summary is computed from the table
    assert summary["max_damper_force_N"][0] == max(abs(table["damper1_force_N"]))
    assert summary["max_constraint_violation_m"] < 1e-8
    assert abs(summary["energy"]["balance_relative"]) < 1e-3
    assert 0 < summary["modes"][0]["frequency_hz"] < 1.5
    for name in ("displacements", "case_acceleration", "dampers", "forces", "energy", "walking"):
        assert (out / f"{name}.png").stat().st_size > 10_000


def test_machine_modes_table(tmp_path, capsys):
    assert main(["machine", "--modes", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "tub y vertical" in text
    modes = pd.read_csv(tmp_path / "modes.csv")
    assert len(modes) == 12 and (modes["crossing_rpm"] == 60 * modes["frequency_hz"]).all()


def test_machine_bad_inputs_exit_2(tmp_path, capsys):
    assert main(["machine", "--voltage", "5", "--out", str(tmp_path)]) == 2
    assert "--voltage" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(
        REFERENCE_MACHINE.read_text().replace(
            "rpm = [0.0, 93.0, 93.0, 1000.0, 1000.0]", "rpm = [0.0, 93.0, -93.0, 1000.0, 1000.0]"
        )
    )
    assert main(["machine", "--machine", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "spin_profile.rpm" in err and "in [0, 10000] rpm" in err
    assert main(["machine", "--duration", "-1", "--out", str(tmp_path)]) == 2
    assert "duration" in capsys.readouterr().err


def test_machine_takes_a_damper_file(tmp_path, capsys):
    # the unscaled Spencer et al. (1997) set is 1/0.12 times the default washer damper: much larger forces
    from mrdesign.damper.boucwen import THESIS_FILE

    forces = []
    for extra in ([], ["--damper", str(THESIS_FILE)]):
        out = tmp_path / str(len(extra))
        assert main(["machine", "--duration", "3", "--no-figures", "--json", "--out", str(out)] + extra) == 0
        forces.append(json.loads(capsys.readouterr().out)["max_damper_force_N"][0])
    assert forces[1] > 3 * forces[0]


@pytest.mark.parametrize(
    "argv, option",
    [
        (["--noise", "stroke_m=1e-3"], "--noise"),  # a passive run has no sensor to add noise to
        (["--delay", "3"], "--delay"),
        (["--gains", "gains.toml"], "--gains"),
        (["--control-rate", "500"], "--control-rate"),
        (["--controller", "pi", "--voltage", "1.0"], "--voltage"),  # the controller sets the command
    ],
)
def test_an_option_the_run_would_ignore_is_refused(tmp_path, capsys, argv, option):
    assert main(["machine", "--duration", "1", "--out", str(tmp_path / "m"), *argv]) == 2
    err = capsys.readouterr().err
    assert option in err and "Traceback" not in err
    assert not (tmp_path / "m").exists()
