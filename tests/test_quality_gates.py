"""Results that are not trustworthy say so, where the user looks (issue 21, item 6): the gates of
:mod:`mrdesign.quality` on the project's own published results, their warnings in the commands' output and at the
top of report.html, and the refusal to feed a fit above the hard limit to the machine unless accepted."""

import json
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from mrdesign import quality
from mrdesign.cli import main
from mrdesign.errors import InputError
from mrdesign.io import output_set
from mrdesign.io import read_toml, toml_text
from mrdesign.pipeline import stages
from mrdesign.pipeline.report import write_report

ROOT = Path(__file__).resolve().parents[1]
CASE_STUDY = ROOT / "results" / "case-study" / "washer-design"
FITTED = CASE_STUDY / "damper.toml"  # the washer's fit as `mrdesign run pipelines/washer-case-study.toml` wrote it
SHIPPED_DAMPER = ROOT / "src" / "mrdesign" / "damper" / "data" / "spencer1997.toml"


def test_the_washer_fit_warns_of_its_unidentified_parameters_not_of_its_misfit():
    # results/fit/washer_summary.json: NRMSE at most 3.6 %; beta's standard error 4.5e11 %, k1 at its lower bound
    # (standard error 3.7e7 %) so x0 = f0/k1 = 844 km: the case-study report said "No warnings." of this fit
    s = json.loads((ROOT / "results" / "fit" / "washer_summary.json").read_text())
    assert max(s["nrmse"].values()) < quality.FIT_NRMSE_WARN < quality.FIT_NRMSE_REFUSE
    found = quality.fit_warnings(s["nrmse"], s["identifiability"]["relative_std_error"], s["parameters"])
    assert len(found) == 2
    assert "beta (4.48e+11 %)" in found[0] and "k1 (3.66e+07 %)" in found[0] and "k0" not in found[0]  # k0: 36 %
    assert "x0 = 8.44e+05 m" in found[1]


def test_a_misfitted_fit_names_its_worst_test():
    # the small pipeline of issue 21: 9.8 million % NRMSE at 0 A, 87 % at full current
    found = quality.fit_warnings({"0 A": 9.8e4, "1 A": 0.87, "0.5 A": 0.05}, {}, {"x0": 0.1})
    assert found == [
        "2 of 3 tests misfit by more than 10 % NRMSE (worst: 0 A, 9.8e+06 %); above 25 % the fit is refused for "
        "the machine; check that test's data (units, sensor faults) or give the fit more evaluations (max_nfev)"
    ]
    assert quality.fit_warnings({"a": float("nan")}, {"k1": float("inf")}, {})[0].startswith("1 of 1 tests")


def test_a_fit_that_does_not_predict_its_held_out_data_says_so():
    # fitted tests at the noise level, the held-out quarter of one test 30 % off: the warning names it
    found = quality.fit_warnings({"a": 0.02, "b": 0.03}, {}, {"x0": 0.1}, held_out={"a": 0.3, "b": 0.04})
    assert found == [
        "1 of 2 held-out parts misfit by more than 10 % NRMSE (worst: a, 30 %): the model does not predict data "
        "it was not fitted on; fit on tests that span the held-out conditions (amplitudes, frequencies, command "
        "levels)"
    ]
    assert quality.fit_warnings({"a": 0.02}, {}, {}, held_out={"a": 0.05}) == []


def test_a_fit_its_integrator_cannot_follow_says_so():
    # benchmarks/fit_lag.py, a periodic programme whose x lags by 1 ms (not searched): the fit absorbed the lag into
    # a near-Coulomb loop (beta 1.8e11 1/m^2); the fit's grid missed its twice-finer grid by 11.2 % of the force
    # range on a test of 18 % NRMSE, and the printed held-out NRMSE was 21.4 % against 3.12 % independently
    found = quality.fit_warnings({"0V": 0.180, "2V": 0.05}, {}, {}, integration_error={"0V": 0.112, "2V": 1e-4})
    stiff = [w for w in found if "integrator" in w]  # beside it, the misfit warning of the 18 % test
    assert len(stiff) == 1 and "misses by 11.2 % of the force range on test 0V" in stiff[0]
    assert "1 test(s)" in stiff[0] and "--motion-lag" in stiff[0]
    s = json.loads((ROOT / "results" / "fit" / "washer_summary.json").read_text())  # a sound fit: no such warning
    assert not any(
        "integrator" in w
        for w in quality.fit_warnings(s["nrmse"], {}, {}, integration_error=s["integration_error_nrmse"])
    )


def test_a_real_fit_of_tests_no_damper_explains_warns_and_is_refused_for_the_machine(tmp_path, capsys):
    # sinusoidal motion with a force of random sign, uncorrelated with it: no Bouc-Wen damper follows it, so the
    # misfit is of the order of the force's own RMS over its range (1/2)
    rng = np.random.default_rng(3)
    t = np.arange(400) * 0.002
    rows = [
        pd.DataFrame(
            {
                "test": name,
                "t_s": t,
                "x_m": 0.01 * np.sin(5 * np.pi * t),
                "F_N": rng.choice([-300.0, 300.0], t.size),
                "V_V": volts,
            }
        )
        for name, volts in (("a", 0.0), ("b", 2.0))
    ]
    pd.concat(rows).to_csv(tmp_path / "t.csv", index=False)
    assert (
        main(
            [
                "fit",
                "--data",
                str(tmp_path / "t.csv"),
                "--no-figures",
                "--quiet",
                "--out",
                str(tmp_path / "o"),
                "--json",
            ]
        )
        == 0
    )
    out, err = capsys.readouterr()
    result = json.loads(out)
    assert max(result["nrmse"].values()) > quality.FIT_NRMSE_REFUSE
    misfit = [w for w in result["warnings"] if "misfit by more than 10 % NRMSE" in w]
    assert len(misfit) == 1 and f"mrdesign fit: warning: {misfit[0]}" in err
    assert misfit[0] in read_toml(tmp_path / "o" / "damper.toml")["metadata"]["warnings"]
    assert (
        main(["machine", "--damper", str(tmp_path / "o" / "damper.toml"), "--modes", "--out", str(tmp_path / "m")]) == 2
    )
    assert "above the limit of 25 %" in capsys.readouterr().err


def poor_fit(folder: Path, worst=0.87) -> Path:
    """The washer's fitted damper file with its recorded NRMSE of one test set to ``worst``."""
    data = read_toml(FITTED)
    test = next(iter(data["metadata"]["nrmse"]))
    data["metadata"]["nrmse"][test] = worst
    path = folder / "damper.toml"
    path.write_text(toml_text(data))
    return path


def test_a_fit_above_the_hard_limit_is_refused_for_the_machine_unless_accepted(tmp_path):
    quality.check_fit_for_machine(FITTED)  # the washer's 3.2 %
    quality.check_fit_for_machine(SHIPPED_DAMPER)  # a published set records no fit
    path = poor_fit(tmp_path)
    with pytest.raises(InputError) as err:
        quality.check_fit_for_machine(path)
    assert err.value.source == str(path) and err.value.field == "--damper"
    assert re.search(r"misfits test \S+ by 87 % NRMSE, above the limit of 25 %", err.value.message)
    quality.check_fit_for_machine(path, accept=True)
    path.write_text(path.read_text().replace("0.87", '"many"', 1))  # an edited record is not a pass
    with pytest.raises(InputError, match="by nan % NRMSE"):
        quality.check_fit_for_machine(path)


def test_mrdesign_machine_refuses_a_poor_fit_before_any_work(tmp_path, capsys):
    path = poor_fit(tmp_path)
    code = main(["machine", "--damper", str(path), "--modes", "--out", str(tmp_path / "out")])
    assert code == 2 and "above the limit of 25 %" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_pipeline_machine_stage_refuses_a_poor_fit_unless_accepted(tmp_path):
    (tmp_path / "fit").mkdir()
    poor_fit(tmp_path / "fit")
    settings = {"machine": {"cases": ["off"], "duration_s": 0.01, "bearing": "revolute", "machine": None}}
    ctx = stages.Context(ROOT / "geometry" / "washer.toml", {"fit": tmp_path / "fit"})
    with pytest.raises(InputError) as err:
        stages.machine_stage(ctx, settings, tmp_path / "machine")
    assert err.value.field == "fit" and "mrdesign run --accept, or accept_poor_fit = true in [fit]" in str(err.value)


def test_mrdesign_run_accept_reaches_the_pipeline(tmp_path, monkeypatch):
    import mrdesign.pipeline.run as run_module

    seen = {}

    def fake_run(pipe, out, force=None, progress=None):
        seen["accept"] = pipe.accept_poor_fit
        return run_module.RunResult(Path(out))

    monkeypatch.setattr(run_module, "run_pipeline", fake_run)
    (tmp_path / "p.toml").write_text('[design]\ngeometry = "washer"\n')
    for argv, accepted in ((["--accept"], True), ([], False)):
        assert main(["run", str(tmp_path / "p.toml"), "--out", str(tmp_path / "o"), *argv]) == 0
        assert seen["accept"] is accepted


def test_the_case_study_machine_runs_warn_where_the_case_walks():
    # the shipped case study: passive-off walks 0.055 mm at 0.09 g; passive-on 85 mm at 1.7 g
    off, on = (json.loads((CASE_STUDY / f"summary_{c}.json").read_text()) for c in ("off", "on"))
    assert quality.machine_warnings(off) == []
    walk, accel = quality.machine_warnings(on)
    assert "walks 84.7 mm" in walk and "limit 10 mm" in walk
    assert "16.5 m/s^2 (1.7 g)" in accel


def test_cavitation_and_fem_error_gates():
    assert quality.map_warnings([(0.0, 0.1, False), (1.0, -0.2, False)]) == []
    (found,) = quality.map_warnings([(0.9, 0.25, True), (1.0, -0.25, True), (1.0, 0.1, False)])
    assert "cavitates at 2 map points (0.9 to 1 A, |v| 0.25 to 0.25 m/s)" in found
    # results/fem/accuracy.md: the default solve is within 0.2 %; its estimate of 0.1 % passes, 2 % does not
    assert quality.fem_warnings([(1, 1.0, 0.5, 0.0005), (2, 1.0, 0.5, None)]) == []
    (found,) = quality.fem_warnings([(1, 1.0, 0.5, 0.0005), (2, 1.0, 0.5, 0.01)])
    assert found.startswith("pole 2 at 1 A") and "2 % of 0.5 T" in found


def test_mrdesign_map_warns_when_the_rebound_chamber_cavitates(tmp_path, capsys):
    # the washer with its gas charged to 1.1 bar absolute: full current at 25 cm/s pulls the rebound chamber
    # below the vapour pressure (the pressure drop of 1 A alone is several bar)
    text = (ROOT / "geometry" / "washer.toml").read_text().replace("gap_elements = 5", "gap_elements = 2")
    assert "gas_pressure_Pa = 0.8e6" in text
    (tmp_path / "d.toml").write_text(text.replace("gas_pressure_Pa = 0.8e6", "gas_pressure_Pa = 1.1e5"))
    argv = ["map", "--geometry", str(tmp_path / "d.toml"), "--currents", "0,1", "--velocities=-0.25:0.25:0.25"]
    code = main(
        [*argv, "--test-currents", "1", "--no-response-time", "--no-figures", "--out", str(tmp_path / "o"), "--json"]
    )
    out, err = capsys.readouterr()
    table = pd.read_csv(tmp_path / "o" / "force_velocity.csv")
    assert code == 0 and table["cavitating"].any()
    assert "mrdesign map: warning: the rebound chamber cavitates" in err
    assert json.loads(out)["warnings"] == quality.map_warnings(
        zip(table["current_A"], table["velocity_m_s"], table["cavitating"])
    )


def record(warnings, stage):
    return {
        "stage": stage,
        "key": "0" * 64,
        "components": {},
        "finished_utc": "2026-01-01T00:00:00+00:00",
        "seconds": 1.0,
        "warnings": warnings,
    }


def test_report_html_puts_every_warning_at_the_top(tmp_path):
    pipe = SimpleNamespace(
        name="r", path=tmp_path / "p.toml", design_file=tmp_path / "d.toml", settings={"report": {"title": None}}
    )
    dirs = {}

    def publish(stage, warnings):  # a stage folder as a run publishes it: its record and manifest
        with output_set(dirs[stage], replace=True) as outputs:
            (outputs.staging / "stage.json").write_text(json.dumps(record(warnings, stage)))

    for stage, warnings in (("fem", []), ("fit", ["parameters not identified: beta"]), ("machine", None)):
        dirs[stage] = tmp_path / stage
        if warnings is not None:
            publish(stage, warnings)
    html = write_report(tmp_path, pipe, dirs, tmp_path).read_text()
    assert "No stage raised a warning." not in html
    top = html.index("id='top-warnings'")
    assert top < html.index("<section id='summary'>")
    assert html.index("<b>fit</b>: parameters not identified: beta") < html.index("<section id='summary'>")
    assert html.index("<b>machine</b>: this stage has no finished result") < html.index("<section id='summary'>")
    publish("machine", [])
    publish("fit", [])
    assert "No stage raised a warning." in write_report(tmp_path, pipe, dirs, tmp_path).read_text()
