"""Valid but hard input to ``mrdesign fem --step`` (issue 24): every drive, current and step the CLI accepts must
give a converged, settled answer, and out-of-range time options a clear error.

The ``ok`` cases check the answer, not only the exit code: the written ``step_response.json`` must say the run
settled, its rise times must be measured against the static end state, and its energy balance must close.
Before issue 24 an ideal current step failed with exit 3 (Newton oscillating), and a voltage step's times were
measured to the end of the window (0.96 of the current).
"""

from __future__ import annotations

import json
from pathlib import Path

from bad_inputs import ROOT, Case

CATEGORY = "transient step (fem --step)"
DEFAULT = (ROOT / "geometry" / "rd1005-like.toml").read_text()
BRIDGE = DEFAULT.replace("height = 0.0007 ", "height = 0.0010 ").replace(
    "rod_radius = 0.0050", "rod_radius = 0.0050\nbridge_thickness = 0.0005", 1
)
FAST_MODEL = ["--order", "2", "--mesh-scale", "3", "--no-figures"]


def _settled_answer(folder: Path, returncode: int, stderr: str) -> str | None:
    """Harm: a result whose rise times are not those of the settled response, or whose energy does not balance."""
    path = folder / "o" / "step_response.json"
    if returncode != 0 or not path.exists():
        return None  # no result claimed (the classification reports the exit code)
    summary = json.loads(path.read_text())
    if "settled" not in summary:
        final = summary.get("final_current_A")
        return f"rise times measured to the window's end (final current {final:.4g} A), settledness not stated"
    if not summary["settled"]:
        return f"not settled, yet exit 0 ({summary['least_settled']} at {summary['settled_fraction']})"
    residual = summary["energy_balance_J"]["relative_residual"]
    if abs(residual) > 1e-3:
        return f"energy balance off by {100 * residual:+.2f} %"
    return None


def cases() -> list[Case]:
    out = ["--out", "{d}/o"]
    ideal = [
        Case(
            CATEGORY,
            f"ideal current step {current} A, {name}",
            ["fem", "--geometry", "{d}/p.toml", "--step", current, "--drive", "current", *FAST_MODEL, *out],
            {"p.toml": text},
            fast=False,
            expect="ok",
            check=_settled_answer,
        )
        for name, text, current in (("default", DEFAULT, "1.0"), ("bridge", BRIDGE, "0.25"), ("bridge", BRIDGE, "2.0"))
    ]
    voltage = Case(
        CATEGORY,
        "voltage step, 0.1 s window shorter than settling",
        ["fem", "--geometry", "{d}/p.toml", "--step", "1.0", "--drive", "voltage", *FAST_MODEL, *out],
        {"p.toml": DEFAULT},
        fast=False,
        expect="ok",
        check=_settled_answer,
    )
    bad = [
        Case(CATEGORY, f"--{option} {value}", ["fem", "--step", "1.0", f"--{option}", value, *out])
        for option, value in (("steps", "1"), ("duration", "0"), ("duration", "nan"), ("duration", "1e9"))
    ]
    return [*ideal, voltage, *bad]
