"""Library messages go through :mod:`logging` (the CLI's callbacks still see them, unchanged)."""

import logging

import numpy as np

from mrdesign.damper.boucwen import BoucWenParameters, simulate
from mrdesign.fit.identify import FitOptions, identify
from mrdesign.fit.testdata import DamperRecord


def _records():
    p = BoucWenParameters.thesis()
    t = np.linspace(0.0, 0.8, 801)
    w = 2 * np.pi * 2.5
    records = []
    for v in (0.0, 2.25):
        sim = simulate(p, t, lambda s: 0.01 * np.sin(w * s), v, xdot=lambda s: 0.01 * w * np.cos(w * s))
        records.append(
            DamperRecord(
                f"{v}V",
                sim.t_s.to_numpy(),
                sim.x_m.to_numpy(),
                sim.xdot_m_s.to_numpy(),
                sim.F_N.to_numpy(),
                v,
                None,
                "table",
            )
        )
    return records


def test_identify_logs_each_stage_and_still_calls_the_callback(caplog):
    seen = []
    with caplog.at_level(logging.INFO, logger="mrdesign.fit.identify"):
        identify(_records(), FitOptions(maxiter=3, popsize=4, max_nfev=20), progress=seen.append)
    logged = [r.getMessage() for r in caplog.records if r.name == "mrdesign.fit.identify"]
    assert logged and all(m in seen for m in logged)  # the callback also sees the task lines (start, ETA)
    assert any(m.startswith("level 0 V:") for m in logged) and any(m.startswith("joint fit:") for m in logged)


def test_without_a_callback_the_messages_are_still_logged(caplog):
    with caplog.at_level(logging.INFO, logger="mrdesign.fit.identify"):
        identify(_records(), FitOptions(maxiter=3, popsize=4, max_nfev=20))
    assert any(r.name == "mrdesign.fit.identify" and "joint fit" in r.getMessage() for r in caplog.records)
