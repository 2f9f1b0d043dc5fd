"""One chain: the step-by-step route (``mrdesign fit --geometry``) and the pipeline's fit stage make the same damper
from the same design and settings, with the command filter η from the design's step response in both."""

from types import SimpleNamespace
from pathlib import Path

import pytest

from mrdesign.cli import main
from mrdesign.damper.fitted import FittedDamper
from mrdesign.pipeline.stages import Context, fit_stage

GEOMETRY = Path(__file__).resolve().parents[1] / "geometry" / "rd1005-like.toml"
STEP_ETA = 123.0  # 1/s, the stand-in step response's (the transient itself is tested in test_transient.py)


@pytest.fixture
def step_calls(monkeypatch):
    """The transient step response replaced by a fixed first-order lag (it costs tens of seconds); the calls are
    counted, so each route is seen to take η from it."""
    import mrdesign.fit.chain as chain

    calls = []

    def fake_step(design, *args, **kwargs):
        calls.append(design.piston.name)
        times = {"force_t63_s": 1 / STEP_ETA, "force_t90_s": 2.3 / STEP_ETA}
        return SimpleNamespace(eta_per_s=STEP_ETA, eta_residual=0.0, rise_times_s=times)

    monkeypatch.setattr(chain, "force_step", fake_step)
    return calls


def test_step_by_step_fit_equals_the_pipelines_damper(tmp_path, step_calls):
    grid = {"currents_A": [0.0, 2.0], "amplitudes_m": [0.015], "frequencies_Hz": [2.5]}
    settings = {"fit": {**grid, "command": "linearised", "seed": 0, "max_nfev": 30}}
    stage = tmp_path / "stage"
    stage.mkdir()
    fit_stage(Context(design_file=GEOMETRY, stage_dirs={"fem": tmp_path / "cache"}), settings, stage)
    argv = ["fit", "--geometry", str(GEOMETRY), "--currents", "0,2", "--amplitudes", "0.015", "--frequencies", "2.5"]
    out = tmp_path / "cli" / "damper.toml"
    extra = ["--max-nfev", "30", "--cache", str(tmp_path / "cache"), "--out", str(out), "--no-figures", "--quiet"]
    assert main([*argv, *extra]) == 0
    assert step_calls == ["rd1005-like", "rd1005-like"]  # both routes asked the design's step response
    pipeline, cli = FittedDamper.from_toml(stage / "damper.toml"), FittedDamper.from_toml(out)
    assert cli.parameters == pipeline.parameters  # the same identification, bit for bit
    assert cli.parameters.eta == pipeline.parameters.eta == STEP_ETA
    assert (cli.driver.calibration_V, cli.driver.calibration_A) == (
        pipeline.driver.calibration_V,
        pipeline.driver.calibration_A,
    )
    assert cli.coil_resistance_ohm == pipeline.coil_resistance_ohm
    for damper in (cli, pipeline):
        assert damper.provenance["source"]["command_filter"]["eta_per_s"] == STEP_ETA
        assert damper.provenance["force_constants"] == "common"  # virtual tests: no sensor to re-zero


def test_a_stated_eta_is_used_and_recorded(tmp_path, step_calls):
    """``--eta`` with ``--geometry`` states the filter instead of the step response, and the file says so."""
    out = tmp_path / "d.toml"
    argv = ["fit", "--geometry", str(GEOMETRY), "--currents", "0,2", "--amplitudes", "0.015", "--frequencies", "2.5"]
    extra = ["--eta", "250", "--max-nfev", "30", "--cache", str(tmp_path / "c"), "--out", str(out), "--no-figures"]
    assert main([*argv, *extra, "--quiet"]) == 0
    damper = FittedDamper.from_toml(out)
    assert step_calls == [] and damper.parameters.eta == 250.0
    assert damper.provenance["source"]["command_filter"] == {"method": "stated", "eta_per_s": 250.0}
