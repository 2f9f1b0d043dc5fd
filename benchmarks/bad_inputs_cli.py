"""Hostile command lines found in the second round (issue 21, item 7): scheduler addresses that Dask cannot use,
option combinations whose one half would be ignored, a text gain in the start file of ``tune``, conductivity
overrides for regions a design does not have."""

from __future__ import annotations

from bad_inputs import GAINS, SWEEP, Case


def cases() -> list:
    sweep = ["sweep", "{d}/s.toml", "--out", "{d}/o", "--scheduler"]
    out = [
        Case("scheduler address", address, [*sweep, address], {"s.toml": SWEEP})
        for address in ("tcp://", "file:///tmp/x", "inproc://x", "ucx://host:8786", "tcp://[::1:8786", "tcp://h:99999")
    ]
    fem = ["fem", "--out", "{d}/o"]
    out += [
        Case("option combination", "fem --step with --sweep", [*fem, "--step", "1", "--sweep", "0:1:0.5"]),
        Case("option combination", "fem --conductivity without --step", [*fem, "--conductivity", "core=1e5"]),
        Case("option combination", "fem --conductivity unknown key", [*fem, "--step", "1", "--conductivity", "x=1"]),
        Case(
            "option combination",
            "tune --gains with a text gain",
            ["tune", "--controller", "pi", "--gains", "{d}/g.toml", "--budget", "1", "--out", "{d}/o"],
            {"g.toml": GAINS.replace("kp = 314.0", 'kp = "abc"', 1)},
        ),
    ]
    return out
