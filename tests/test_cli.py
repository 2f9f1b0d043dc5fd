"""The ``mrdesign fem`` command: outputs, JSON summary, sweep table, and clear errors with exit code 2."""

import json

import pandas as pd
import pytest

from mrdesign.cli import main

from conftest import DEFAULT_GEOMETRY


def test_fem_writes_summary_figure_and_field_file(tmp_path, capsys):
    out = tmp_path / "fem"
    assert main(["fem", "--current", "1.0", "--geometry", str(DEFAULT_GEOMETRY), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "mean |B|" in text and "Newton" in text and "steel |B| max" in text
    summary = json.loads((out / "fem.json").read_text())
    assert summary["current_A"] == 1.0 and len(summary["poles"]) == 2
    # the coil's L/R must be of the order of the RD-1005-3's 25 ms response time (LORD bulletin)
    assert 0.01 < summary["coil_time_constant_s"] < 0.05
    assert (out / "fem_field.png").stat().st_size > 10_000
    assert len(pd.read_csv(out / "gap_profile.csv")) == 401
    import meshio

    field = meshio.read(out / "fem_field.vtu")
    assert field.cells[0].data.shape[0] == summary["mesh"]["elements"]
    assert {"B_abs_T", "region"} <= set(field.cell_data)
    # the table's gap field equals the JSON value, with its error estimate (the P3 solve), which is small
    pole = summary["poles"][0]
    assert f"{pole['mean_B_T']:.4f}" in text and f"{pole['flux_Br_T']:.4f}" in text
    assert 0 < pole["mean_B_error_estimate_T"] < 2e-3 * pole["mean_B_T"]


def test_fem_runs_from_any_folder_on_the_shipped_default(tmp_path, monkeypatch):
    # the shipped designs are package data: no checkout needed (this failed with "file not found")
    monkeypatch.chdir(tmp_path)
    assert main(["fem", "--current", "0.5", "--out", "o", "--no-error-estimate", "--order", "1"]) == 0
    assert json.loads((tmp_path / "o" / "fem.json").read_text())["geometry"]["name"] == "rd1005-like"


def test_fem_off_state_writes_every_output(tmp_path):
    # I = 0 (the off state): a field-free solution; the flux plot used to crash on its empty contours
    assert (
        main(["fem", "--current", "0", "--geometry", str(DEFAULT_GEOMETRY), "--out", str(tmp_path), "--order", "1"])
        == 0
    )
    summary = json.loads((tmp_path / "fem.json").read_text())
    assert all(p["mean_B_T"] == 0.0 for p in summary["poles"])
    assert (tmp_path / "fem_field.png").stat().st_size > 5_000


def test_fem_json_flag_prints_machine_readable_summary(tmp_path, capsys):
    assert main(["fem", "--current", "0.5", "--geometry", str(DEFAULT_GEOMETRY), "--out", str(tmp_path), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["poles"][1]["flux_Br_T"] == pytest.approx(
        json.loads((tmp_path / "fem.json").read_text())["poles"][1]["flux_Br_T"]
    )


def test_sweep_writes_b_versus_current(tmp_path):
    assert main(["fem", "--sweep", "0:1:0.25", "--geometry", str(DEFAULT_GEOMETRY), "--out", str(tmp_path)]) == 0
    table = pd.read_csv(tmp_path / "b_vs_current.csv")
    assert list(table["current_A"]) == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert table["pole1_mean_B_T"].is_monotonic_increasing
    assert (tmp_path / "b_vs_current.png").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--current", "nan"], "--current: must be a finite number"),
        (["--current", "inf"], "--current: must be a finite number"),
        (["--current", "99"], "--current: must be a finite number in [-20, 20] A"),
        (["--sweep", "0:2"], "--sweep: must be START:STOP:STEP"),
        (["--sweep", "0:2:0"], "--sweep: STEP must be a finite number > 0"),
        (["--geometry", "no-such-file.toml"], "no-such-file.toml: file not found"),
        (["--mesh-scale", "0"], "--mesh-scale: must be a number in [0.05, 20]"),
        (["--saturation", "-1"], "--saturation: must be a number in (0, 3] T"),
    ],
)
def test_bad_command_line_values(tmp_path, capsys, args, message):
    assert main(["fem", "--out", str(tmp_path), "--geometry", str(DEFAULT_GEOMETRY), *args]) == 2
    assert message in capsys.readouterr().err


def _geometry(tmp_path, old, new, name="bad.toml"):
    text = DEFAULT_GEOMETRY.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return path


def test_bad_files_name_file_and_field_and_leave_outputs_alone(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "fem.json").write_text('{"earlier": "result"}')
    (tmp_path / "wavy.csv").write_text("H_A_per_m,B_T\n0,0\n100,0.8\n200,0.7\n")
    cases = [
        (
            _geometry(tmp_path, 'core = "AISI 1018"', 'core = "wavy.csv"', "wavy.toml"),
            ["wavy.toml", "materials.core", "wavy.csv", "data row 3", "B_T must increase"],
        ),
        (
            _geometry(tmp_path, 'core = "AISI 1018"', 'core = "missing.csv"', "missing.toml"),
            ["materials.core", "missing.csv", "material file not found"],
        ),
        (
            _geometry(tmp_path, "coil_depth = 0.0040", "coil_depth = 0.0200", "overlap.toml"),
            ["overlap.toml", "piston.coil_depth", "overlaps"],
        ),
        (
            _geometry(tmp_path, "[gap]", "[gap]\nwidth = 1", "unknown.toml"),
            ["unknown.toml", "gap.width", "unknown key"],
        ),
    ]
    for path, fragments in cases:
        assert main(["fem", "--geometry", str(path), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        for fragment in fragments:
            assert fragment in err, (fragment, err)
    assert (out / "fem.json").read_text() == '{"earlier": "result"}'
    assert sorted(p.name for p in out.iterdir()) == ["fem.json"]


def test_help_exits_zero(capsys):
    assert main(["fem", "--help"]) == 0
    assert "--sweep" in capsys.readouterr().out
