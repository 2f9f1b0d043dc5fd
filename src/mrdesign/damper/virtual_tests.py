"""Sinusoidal "virtual tests" of the physical damper: force–time, force–displacement, force–velocity.

A test drives the rod with x(t) = X sin(2πft) at a constant coil current, as a damper test rig does
(Spencer et al. 1997 identified their model on 2.5 Hz, 1.5 cm tests). With a finite bulk modulus the
rebound-chamber pressure and the gas volume are integrated in time (see `.hydraulics`), which gives
the pre-yield stiffness and the hysteresis of real dampers; with ``bulk_modulus_Pa = inf`` the force is
the steady force at each instant.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from ..errors import ConvergenceError, InputError
from ..integrity import StrPath
from ..progress import Progress, as_progress
from .design import ATMOSPHERE_PA, DamperDesign
from .hydraulics import MRDamper
from .maps import check_grid


MAX_TESTS = 2000
"""Largest number of virtual tests in one table (currents × amplitudes × frequencies)."""


def check_test_count(n_currents: int, n_amplitudes: int, n_frequencies: int) -> None:
    """Refuse a test table of more than `MAX_TESTS` tests (every combination of the three grids)."""
    n_tests = n_currents * n_amplitudes * n_frequencies
    if n_tests > MAX_TESTS:
        raise InputError(
            f"{n_currents} currents x {n_amplitudes} amplitudes x {n_frequencies} frequencies make {n_tests} "
            f"tests; at most {MAX_TESTS} (each takes a fraction of a second)",
            field="frequencies",
        )


@dataclass(frozen=True)
class SineTest:
    """One sinusoidal test.

    Parameters
    ----------
    amplitude_m : float
        Displacement amplitude X [m].
    frequency_Hz : float
        Frequency f [Hz].
    current_A : float
        Constant coil current [A].
    cycles : int
        Cycles simulated; the first ones let the start-up transient die out [-].
    keep_cycles : int
        Last cycles returned [-].
    samples_per_cycle : int
        Output samples per cycle [-].
    """

    amplitude_m: float
    frequency_Hz: float
    current_A: float
    cycles: int = 3
    keep_cycles: int = 1
    samples_per_cycle: int = 400

    @property
    def peak_velocity_m_s(self) -> float:
        """2πfX [m/s]."""
        return float(2 * np.pi * self.frequency_Hz * self.amplitude_m)


def run_sine_test(damper: MRDamper, test: SineTest, rtol: float = 1e-8) -> pd.DataFrame:
    """Simulate one test; return its last ``keep_cycles`` cycles, time from their start.

    Parameters
    ----------
    damper : MRDamper
        The damper, with its gap field.
    test : SineTest
        The test.
    rtol : float
        Relative tolerance of the time integration [-].

    Returns
    -------
    DataFrame with t_s, x_m, xdot_m_s, F_N, p1_Pa, p2_Pa, flow_m3_s, friction_N.
    """
    h = damper.hydraulics
    damper.check_position(test.amplitude_m, field="amplitude_m")
    omega = 2 * np.pi * test.frequency_Hz
    period = 1.0 / test.frequency_Hz
    n = test.samples_per_cycle * test.keep_cycles
    t_out = (test.cycles - test.keep_cycles) * period + np.arange(n + 1) * period / test.samples_per_cycle
    x = test.amplitude_m * np.sin(omega * t_out)
    xdot = test.amplitude_m * omega * np.cos(omega * t_out)
    friction = h.friction_N * np.tanh(xdot / h.friction_velocity_m_s)

    if not np.isfinite(h.bulk_modulus_Pa):
        steady = damper.steady_force(x, xdot, test.current_A)
        p2 = damper.gas_pressure(damper.gas_volume(x))
        p1 = p2 + steady.pressure_drop_Pa
        force = steady.gap_force_N + steady.gas_force_N + friction
        flow = damper.annulus_area_m2 * xdot
    else:
        max_flow = 4 * damper.full_area_m2 * test.peak_velocity_m_s + 1e-9
        flow_law = damper.flow_law(test.current_A, max_flow)
        v1_0, vg_0 = damper.rebound_volume(0.0), h.gas_volume_m3
        beta, p_v = h.bulk_modulus_Pa, h.vapour_pressure_Pa

        def pressures(
            t: float | NDArray[np.float64], y: NDArray[np.float64]
        ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            xt = test.amplitude_m * np.sin(omega * t)
            v1 = damper.rebound_volume(xt)
            p1 = p_v + beta * np.maximum(y[0] * v1_0 - v1, 0.0) / v1
            return p1, damper.gas_pressure(y[1] * vg_0)

        def rates(t: float, y: NDArray[np.float64]) -> list[NDArray[np.float64]]:
            p1, p2 = pressures(t, y)
            q = flow_law(p1 - p2)
            xdot_t = test.amplitude_m * omega * np.cos(omega * t)
            return [-q / v1_0, (damper.full_area_m2 * xdot_t - q) / vg_0]

        y0 = [1.0 + (h.gas_pressure_Pa - p_v) / beta, 1.0]
        sol = solve_ivp(
            rates,
            (0.0, t_out[-1]),
            y0,
            method="LSODA",
            t_eval=t_out,
            rtol=rtol,
            atol=[1e-13, 1e-12],
            max_step=period / 200,
        )
        if not sol.success:
            raise ConvergenceError(f"virtual test {test} did not integrate: {sol.message}", history=[])
        p1, p2 = pressures(sol.t, sol.y)
        flow = flow_law(p1 - p2)
        force = damper.annulus_area_m2 * (p1 - p2) - damper.rod_area_m2 * (p2 - ATMOSPHERE_PA) + friction
    return pd.DataFrame(
        {
            "t_s": t_out - t_out[0],
            "x_m": x,
            "xdot_m_s": xdot,
            "F_N": force,
            "p1_Pa": p1,
            "p2_Pa": p2,
            "flow_m3_s": flow,
            "friction_N": friction,
        }
    )


def loop_energy(x: ArrayLike, force: ArrayLike) -> float:
    """Energy dissipated over a closed F–x loop, ∮F dx, by the trapezoidal rule [J]."""
    x, force = np.asarray(x, dtype=np.float64), np.asarray(force, dtype=np.float64)
    return float(np.sum(0.5 * (force[1:] + force[:-1]) * np.diff(x)))


def virtual_test_table(
    design: MRDamper | DamperDesign | StrPath,
    currents_A: ArrayLike,
    amplitudes_m: ArrayLike,
    frequencies_Hz: ArrayLike,
    cache_dir: StrPath | None = None,
    keep_cycles: int = 2,
    samples_per_cycle: int = 200,
    progress: Progress | Callable[[str], None] | None = None,
) -> pd.DataFrame:
    """Run every combination of current, amplitude and frequency; one tidy table of all tests.

    Parameters
    ----------
    design : MRDamper, DamperDesign or path
        The damper with its gap field (which must cover the currents), or its design (file).
    currents_A : array_like
        Coil currents [A], within the driver's range.
    amplitudes_m, frequencies_Hz : array_like
        Displacement amplitudes [m] and frequencies [Hz].
    cache_dir : path or None
        FEM cache folder (see `mrdesign.gapfield.gap_field`); unused when a damper is given.
    keep_cycles, samples_per_cycle : int
        Cycles kept per test and samples per cycle.
    progress : mrdesign.progress.Progress, callable or None
        Where the count of finished tests goes (`mrdesign.progress.as_progress`).

    Returns
    -------
    DataFrame with test, t_s, x_m, xdot_m_s, F_N, I_A, V_V, amplitude_m, frequency_Hz (the measured-test
    format ``mrdesign fit --data`` reads, plus the command voltage the driver needs for each current).
    """
    damper: MRDamper | None = None
    if isinstance(design, MRDamper):
        damper, design = design, design.design
    elif not isinstance(design, DamperDesign):
        design = DamperDesign.from_toml(Path(design))
    currents = check_grid(currents_A, "currents", "A", 0.0, design.driver.current_max_A)
    amplitudes = check_grid(amplitudes_m, "amplitudes", "m", 1e-6, design.hydraulics.stroke_m / 2)
    frequencies = check_grid(frequencies_Hz, "frequencies", "Hz", 1e-3, 200.0)
    check_test_count(currents.size, amplitudes.size, frequencies.size)
    if damper is None:
        damper = MRDamper.from_design(design, currents, cache_dir=cache_dir)
    frames = []
    progress = as_progress(progress)
    with progress.task("virtual tests", total=currents.size * amplitudes.size * frequencies.size, unit="tests") as task:
        for current, amplitude, frequency in itertools.product(currents, amplitudes, frequencies):
            test = SineTest(
                amplitude,
                frequency,
                current,
                cycles=keep_cycles + 2,
                keep_cycles=keep_cycles,
                samples_per_cycle=samples_per_cycle,
            )
            frame = run_sine_test(damper, test)
            name = f"I{current:.3g}A_X{amplitude * 1e3:.3g}mm_f{frequency:.3g}Hz"
            frames.append(
                frame[["t_s", "x_m", "xdot_m_s", "F_N"]].assign(
                    test=name,
                    I_A=current,
                    V_V=float(design.driver.voltage(current)),
                    amplitude_m=amplitude,
                    frequency_Hz=frequency,
                )
            )
            task.advance()
    if not frames:
        raise InputError("no test to run", source="virtual tests", field="currents")
    table = pd.concat(frames, ignore_index=True)
    return table[["test", "t_s", "x_m", "xdot_m_s", "F_N", "I_A", "V_V", "amplitude_m", "frequency_Hz"]]
