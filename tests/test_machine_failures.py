"""A machine run that cannot go on stops with its own error (a ConvergenceError, exit code 3) and the state there."""

import numpy as np
import pytest

from mrdesign.cli import main
from mrdesign.errors import ConvergenceError
from mrdesign.machine.config import REFERENCE_MACHINE
from mrdesign.machine.equilibrium import static_equilibrium
from mrdesign.machine.failures import ContactPenetrationError, StepSizeCollapseError
from mrdesign.machine.model import I_KN, PENETRATION_LIMIT_M, build_model
from mrdesign.machine.simulate import simulate

from machine_support import reference


def test_step_size_collapse_names_the_stiff_states():
    """Feet 1e30 N/m stiff (a typo of 24 orders): the case's vertical motion has an eigenvalue of ~1e14 1/s, no step
    above 1e-12 s is stable, and the error names the case velocities, not the dampers or the tub."""
    model = build_model(reference(), "revolute")
    y0 = static_equilibrium(model)
    model.par[0][I_KN] = 1e30
    with pytest.raises(StepSizeCollapseError) as info:
        simulate(model, 0.02, initial_state=y0)
    err = info.value
    assert isinstance(err, ConvergenceError) and err.t == 0.0 and err.step < 1e-12
    assert np.array_equal(err.state, y0) and len(err.state_names) == model.n_state
    assert err.worst[0][0].startswith("case_v") and "case_v" in str(err)


def test_contact_penetration_beyond_the_bound_stops_the_run():
    """Feet of 100 N/m instead of 5e5 N/m, started from the real machine's equilibrium: the case sinks into the
    floor under its 0.8 kN weight (free fall reaches 20 mm after sqrt(2 * 0.02 / 9.81) = 64 ms)."""
    stiff = build_model(reference(), "revolute")
    y0 = static_equilibrium(stiff)
    soft = build_model(reference().replace("feet", k_normal=100.0), "revolute")
    with pytest.raises(ContactPenetrationError) as info:
        simulate(soft, 1.0, initial_state=y0)
    err = info.value
    assert err.depth > PENETRATION_LIMIT_M == err.limit
    assert 0.064 <= err.t <= 0.1 and err.state[1] < y0[1] - 0.015  # the case's centre has gone down with it
    # the same run on the real feet passes the bound nowhere
    assert simulate(stiff, 0.2, initial_state=y0).aux_column("max_penetration_m").max() < 1e-3


def test_cli_exits_3_on_a_failed_run(tmp_path, capsys):
    text = REFERENCE_MACHINE.read_text()
    assert "k_normal = 5.0e5" in text
    machine = tmp_path / "soft-feet.toml"
    machine.write_text(text.replace("k_normal = 5.0e5", "k_normal = 1000.0"))  # the softest feet the file allows
    assert (
        main(["machine", "--machine", str(machine), "--duration", "1", "--out", str(tmp_path / "out"), "--no-figures"])
        == 3
    )
    assert "contact penetration" in capsys.readouterr().err
