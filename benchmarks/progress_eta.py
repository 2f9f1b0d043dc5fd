"""How well the progress of an adaptive transient predicts its time left: the measure behind its ETA.

For each shipped design the response-time transient of ``mrdesign map`` (the driver's step to full current,
adaptive steps, 0.1 s window) is run once with a progress that records (wall time, simulated time t) after every
accepted step. Each candidate measure f(t) of "how far" (t / T, sqrt, cube root, and log(t / h0) / log(T / h0) with
h0 the first step, which :func:`mrdesign.magnetics.transient._log_time_percent` uses) gives at every step the ETA
elapsed · (1 − f) / f that a progress bar would show; its ratio to the true time left is summarised over the
middle of the run (0.05 < f < 0.95): the median and the range. 1 is perfect.

Run: python benchmarks/progress_eta.py [--designs rd1005-like,washer]  (about a minute per design)
"""

import argparse
import time

import numpy as np

from mrdesign.damper.design import DamperDesign
from mrdesign.magnetics.geometry import design_path
from mrdesign.magnetics.piston import PistonModel
from mrdesign.magnetics.transient import Drive, step_response

DURATION_S = 0.1
FIRST_STEP_S = DURATION_S * 1e-5  # the adaptive run's default first step


def trace(name):
    """[(wall s, t s)] after every accepted step of the design's response-time transient."""
    design = DamperDesign.from_toml(design_path(name))
    model = PistonModel(design.piston)
    drive = Drive(
        "regulator",
        current_A=design.driver.current_max_A,
        supply_voltage_V=design.driver.supply_voltage_V,
        resistance_ohm=design.piston.coil_resistance,
    )
    rows = []

    class Recorder:  # a Progress that records the adaptive run's log-time updates as simulated time
        def note(self, message):
            pass

        def task(self, description, total=None, unit=""):
            import contextlib

            @contextlib.contextmanager
            def task():
                start = time.monotonic()

                class T:
                    def advance(self, amount=1.0):
                        pass

                    def update(self, completed):
                        t = FIRST_STEP_S * (DURATION_S / FIRST_STEP_S) ** (completed / 100.0)
                        rows.append((time.monotonic() - start, t))

                yield T()

            return task()

    step_response(model, drive, DURATION_S, progress=Recorder())
    return np.array(rows)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--designs", default="rd1005-like,washer")
    args = parser.parse_args()
    measures = {
        "t / T": lambda x: x,
        "sqrt(t / T)": np.sqrt,
        "cbrt(t / T)": np.cbrt,
        "log time": lambda x: (
            np.log(np.maximum(x * DURATION_S, FIRST_STEP_S) / FIRST_STEP_S) / np.log(DURATION_S / FIRST_STEP_S)
        ),
    }
    for name in args.designs.split(","):
        rows = trace(name)
        wall, t = rows[:, 0], np.minimum(rows[:, 1], DURATION_S) / DURATION_S
        total = wall[-1]
        print(f"{name}: {len(rows)} steps, {total:.1f} s; ETA / true time left over 0.05 < f < 0.95:")
        for label, f in measures.items():
            frac = f(t)
            keep = (frac > 0.05) & (frac < 0.95) & (wall < total)
            ratio = wall[keep] * (1 - frac[keep]) / frac[keep] / (total - wall[keep])
            print(f"  {label:<12} median {np.median(ratio):6.2f}  range {ratio.min():6.2f} .. {ratio.max():6.2f}")


if __name__ == "__main__":
    main()
