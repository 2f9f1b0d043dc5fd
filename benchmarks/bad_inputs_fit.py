"""Hostile and awkward measured-test input to ``mrdesign fit --data`` (issues 21 and 22).

Options that contradict the table or make no sense must be clear errors; the inputs a real lab produces (a command
that rings around its range, a saturated load cell on a few samples, a DAQ header ``t,x,F`` with a unit row) must
fit (``expect="ok"``) and say what was done; unit mistakes must name the column at fault.
"""

from __future__ import annotations

import math
from pathlib import Path

from bad_inputs import Case

CATEGORY = "fit from measurements"
FIT = ["fit", "--data", "{d}/t.csv", "--out", "{d}/o", "--no-figures"]


def _table(header="test,t_s,x_m,F_N,V_V", unit_row=None, rows=600, scale=(1.0, 1.0, 1.0), command=None, force=None):
    """Two sinusoidal tests (0 and 2 V, 2.5 Hz, 10 mm, 1 kHz) of a plausible damper force, in the given units."""
    st, sx, sf = scale
    lines = [header] + ([unit_row] if unit_row else [])
    for test, volts in (("a", 0.0), ("b", 2.0)):
        for i in range(rows):
            t = i * 0.001
            x = 0.01 * math.sin(2 * math.pi * 2.5 * t)
            f = (300 + 400 * volts) * math.tanh(50 * 0.157 * math.cos(2 * math.pi * 2.5 * t))
            f = force(f, i) if force else f
            v = command(volts, i) if command else volts
            lines.append(f"{test},{t * st!r},{x * sx!r},{f * sf!r},{v!r}")
    return "\n".join(lines) + "\n"


def _ringing(volts, i):
    """The measured command of a switching driver: a transient dip below 0 V / above the level every 100 samples."""
    return volts + (0.4 if volts else -0.3) * (i % 100 == 1) + 0.005 * math.sin(7.0 * i)


def _noise(i):
    """A deterministic stand-in for force-cell noise (+-10 N, no period the fit could follow)."""
    return 10.0 * math.sin(0.37 * i * i)


def _clipped_peak(force, i):
    """A noisy force with a 10 % peak around sample 400 (a force maximum) that a 1150 N load cell clips (about 40
    samples of test b)."""
    noisy = force * (1 + 0.1 * math.exp(-(((i - 400) / 15) ** 2))) + _noise(i)
    return max(min(noisy, 1150.0), -1150.0)


def _reported(phrase):
    def check(folder: Path, returncode: int, stderr: str) -> str | None:
        if returncode == 0 and phrase not in stderr:
            return f"fitted without reporting {phrase!r}"
        if returncode == 0 and not (folder / "o" / "damper.toml").exists():
            return "exit 0 but no parameter file"
        return None

    return check


def cases() -> list:
    current_table = _table().replace("F_N,V_V", "F_N,I_A")
    out = [
        Case(CATEGORY, "--command-range 0:1e9", FIT + ["--command-range", "0:1e9"], {"t.csv": _table()}),
        Case(CATEGORY, "--units x=mm,x=m", FIT + ["--units", "x=mm,x=m"], {"t.csv": _table()}),
        Case(CATEGORY, "--units I=mA against a column I_A", FIT + ["--units", "I=mA"], {"t.csv": current_table}),
        Case(
            CATEGORY,
            "unit row against the column names",
            FIT,
            {"t.csv": _table(unit_row="-,ms,mm,N,V", scale=(1e3, 1e3, 1.0))},
        ),
        Case(CATEGORY, "--holdout 0.95", FIT + ["--holdout", "0.95"], {"t.csv": _table()}),
        Case(CATEGORY, "--holdout-tests of no test", FIT + ["--holdout-tests", "zz"], {"t.csv": _table()}),
        Case(CATEGORY, "--holdout-tests of every test", FIT + ["--holdout-tests", "a,b"], {"t.csv": _table()}),
        Case(
            CATEGORY,
            "t_ms holding seconds",
            FIT,
            {"t.csv": _table(header="test,t_ms,x_m,F_N,V_V")},
        ),
        Case(CATEGORY, "x_mm holding metres", FIT, {"t.csv": _table(header="test,t_s,x_mm,F_N,V_V")}),
        Case(
            CATEGORY,
            "force in kN of a 5 kN damper, named F_N",
            FIT,
            {"t.csv": _table(scale=(1.0, 1.0, 5.5 / 1100))},
        ),
        Case(
            CATEGORY,
            "command of a 0-5 V driver on the 0-2.25 V default",
            FIT,
            {"t.csv": _table(command=lambda v, i: 2.5 * v)},
        ),
        Case(
            CATEGORY,
            "load cell saturated on half of a test",
            FIT,
            {"t.csv": _table(force=lambda f, i: max(min(f + _noise(i), 250.0), -250.0))},
        ),
        Case(
            CATEGORY,
            "measured command ringing around its range",
            FIT,
            {"t.csv": _table(command=_ringing)},
            fast=False,
            expect="ok",
            check=_reported("clipped to its nominal range"),
        ),
        Case(
            CATEGORY,
            "load cell saturated on a few samples",
            FIT,
            {"t.csv": _table(force=_clipped_peak)},
            fast=False,
            expect="ok",
            check=_reported("saturated"),
        ),
        Case(
            CATEGORY,
            "DAQ header t,x,F,V with a unit row",
            FIT,
            {"t.csv": _table(header="test,t,x,F,V", unit_row="-,ms,mm,N,V", scale=(1e3, 1e3, 1.0))},
            fast=False,
            expect="ok",
            check=_reported(""),
        ),
    ]
    return out
