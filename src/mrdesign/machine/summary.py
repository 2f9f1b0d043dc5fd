"""Post-processing of a run: the tidy time-history table and the summary (peaks, RMS, forces, walking, energy).

Displacements are those of the tub's reference point (on the drum axis) and of the case's centre of mass from the
static equilibrium, in the machine frame: lateral = x, vertical = y, horizontal = z (along the drum axis);
rotations are the rotation vector of the orientation relative to static equilibrium [rad]; ``tub_rel_*`` is the tub's
reference point relative to the case, in the case's axes (free of the case's walking). The case "walks" when its
feet slide: the walking distance is the floor-plane displacement of the centroid of the feet, the rotation is the
heading change about the vertical.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from ..quality import machine_warnings
from .config import REFERENCE_MACHINE
from .equilibrium import foot_positions
from .layout import ACCUMULATORS, CASE, TUB
from .rotation import matrices, rotation_vector

if TYPE_CHECKING:
    from .config import MachineConfig
    from .modes import ModalResult
    from .simulate import SimulationResult

DIRECTIONS = (("lateral", 0), ("vertical", 1), ("horizontal", 2))
SUSPENSION_MODE_LIMIT_HZ = 10.0  # modes below this are the tub's suspension modes (case modes are above 20 Hz)
RESONANCE_MARGIN = 0.2  # the resonance window spans the suspension modes' speeds ±20 %


def relative_rotation(q: NDArray[np.float64], q0: ArrayLike) -> NDArray[np.float64]:
    """Rotation vectors [rad] of conj(q0) ⊗ q (body-frame rotation from the static orientation), shape (n, 3)."""
    q0 = np.asarray(q0, dtype=float)
    w0, v0 = q0[0], -q0[1:]
    w, v = q[:, 0], q[:, 1:]
    rel = np.column_stack([w0 * w - v @ v0, w0 * v + w[:, None] * v0 + np.cross(v0, v)])
    return rotation_vector(rel)


def time_history(result: SimulationResult) -> pd.DataFrame:
    """The run as a table, one row per output sample, one column per quantity (units in the names)."""
    m = result.model
    S, y0 = result.states, result.initial_state
    cols = {"t_s": result.t, "drum_speed_rpm": m.config.spin_rpm(result.t)}
    for i in range(m.n_dampers):
        cols[f"damper{i + 1}_voltage_V"] = result.volts[:, i]
    lay = m.layout
    for body, b in (("tub", TUB), ("case", CASE)):
        d = S[:, lay.position(b)] - y0[lay.position(b)]
        for name, k in DIRECTIONS:
            cols[f"{body}_{name}_m"] = d[:, k]
        rv = relative_rotation(S[:, lay.quaternion(b)], y0[lay.quaternion(b)])
        for k, axis in enumerate("xyz"):
            cols[f"{body}_rot_{axis}_rad"] = rv[:, k]
    # the tub's reference point seen from the case, in the case's axes: what the suspension itself does,
    # free of the case's walking and turning (world-frame displacements include them)
    R = matrices(S[:, lay.quaternion(CASE)])
    r_tc = S[:, lay.position(TUB)] - S[:, lay.position(CASE)]
    r_tc0 = y0[lay.position(TUB)] - y0[lay.position(CASE)]
    rel = np.einsum("nji,nj->ni", R, r_tc) - matrices(y0[lay.quaternion(CASE)])[0].T @ r_tc0
    for name, k in DIRECTIONS:
        cols[f"tub_rel_{name}_m"] = rel[:, k]
    feet0 = foot_positions(m, y0).mean(axis=0)
    walk = np.array([foot_positions(m, s).mean(axis=0) - feet0 for s in S])
    cols["case_walk_x_m"], cols["case_walk_z_m"] = walk[:, 0], walk[:, 2]
    cols["case_walk_m"] = np.hypot(walk[:, 0], walk[:, 2])
    cols["case_heading_rad"] = cols["case_rot_y_rad"]
    for k, name in enumerate(m.aux_names):
        cols[name] = result.aux[:, k]
    cols["energy_J"] = result.energy - result.energy[0]
    work = S[:, lay.work()]
    for k, name in enumerate(ACCUMULATORS):
        cols[name] = work[:, k]
    return pd.DataFrame(cols)


def windows(config: MachineConfig, modes: ModalResult | None = None) -> dict[str, dict[str, Any]]:
    """Time windows [s]: the resonance passage (speeds within ±20 % of the suspension modes' crossing speeds, during
    the spin-up) and top speed (the profile at its highest speed)."""
    t, rpm = config.spin_profile.t, config.spin_profile.rpm
    out: dict[str, dict[str, Any]] = {}
    if modes is not None and len(modes.frequencies_hz):
        f = modes.frequencies_hz[modes.frequencies_hz < SUSPENSION_MODE_LIMIT_HZ]
        if len(f):
            lo, hi = 60 * f.min() * (1 - RESONANCE_MARGIN), 60 * f.max() * (1 + RESONANCE_MARGIN)
            tt = np.linspace(t[0], t[-1], 20001)
            inside = (np.interp(tt, t, rpm) >= lo) & (np.interp(tt, t, rpm) <= hi)
            if inside.any():
                out["resonance"] = {
                    "t_start_s": float(tt[inside][0]),
                    "t_end_s": float(tt[inside][-1]),
                    "rpm_band": [float(lo), float(hi)],
                }
    top = rpm.max()
    if top > 0:
        i = int(np.argmax(rpm >= top))
        out["top_speed"] = {"t_start_s": float(t[i]), "t_end_s": None, "rpm": float(top)}
    return out


def summarise(result: SimulationResult, table: pd.DataFrame, modes: ModalResult | None = None) -> dict[str, Any]:
    """The run's summary: peak and RMS displacements per window, extreme forces, walking, energy, performance."""
    m = result.model
    win = windows(m.config, modes)
    t = table["t_s"].to_numpy()
    source = m.config.source
    if source == str(REFERENCE_MACHINE):
        source = f"{REFERENCE_MACHINE.name} (shipped reference machine)"
    summary: dict[str, Any] = {
        "machine": source,
        "bearing": m.bearing,
        "damper": "linear viscous" if m.config.dampers.model == "linear" else "Bouc-Wen (Spencer 1997)",
        "duration_s": float(t[-1]),
        "voltage_V": np.unique(result.volts).tolist()[:8],
        "displacements": {},
    }
    for key, w in win.items():
        end = w["t_end_s"] if w["t_end_s"] is not None else t[-1]
        sel = (t >= w["t_start_s"]) & (t <= end)
        if sel.sum() < 2:
            continue
        block: dict[str, float] = {"t_start_s": w["t_start_s"], "t_end_s": float(min(end, t[-1]))}
        for body in ("tub", "case"):
            for name, _ in DIRECTIONS:
                d = table[f"{body}_{name}_m"].to_numpy()[sel]
                block[f"{body}_{name}_peak_mm"] = 1e3 * float(np.max(np.abs(d)))
                block[f"{body}_{name}_rms_mm"] = 1e3 * float(np.sqrt(np.mean((d - d.mean()) ** 2)))
        summary["displacements"][key] = block
    nd = m.n_dampers
    summary["max_damper_force_N"] = [float(np.max(np.abs(table[f"damper{i + 1}_force_N"]))) for i in range(nd)]
    summary["max_damper_stroke_mm"] = [1e3 * float(np.max(np.abs(table[f"damper{i + 1}_stroke_m"]))) for i in range(nd)]
    summary["max_case_accel_along_damper_m_s2"] = [
        float(np.max(np.abs(table[f"case_accel_damper{i + 1}_m_s2"]))) for i in range(nd)
    ]
    summary["max_spring_force_N"] = float(np.max(table.filter(regex=r"^spring\d+_force_N$").to_numpy()))
    summary["max_bearing_force_N"] = float(table["bearing_force_N"].max())
    summary["max_tub_cabinet_contact_N"] = float(table.filter(regex="^tub_cabinet_contact").to_numpy().max())
    summary["max_tub_drum_contact_N"] = float(table["tub_drum_contact_N"].max())
    feet_n = table.filter(regex=r"^foot\d+_normal_N$").to_numpy()
    summary["min_foot_normal_N"] = float(feet_n.min())
    summary["walking"] = {
        "final_distance_mm": 1e3 * float(table["case_walk_m"].iloc[-1]),
        "max_distance_mm": 1e3 * float(table["case_walk_m"].max()),
        "final_rotation_deg": float(np.degrees(table["case_heading_rad"].iloc[-1])),
        "max_rotation_deg": float(np.degrees(np.max(np.abs(table["case_heading_rad"])))),
    }
    w = {name: float(table[name].iloc[-1]) for name in ACCUMULATORS}
    dE = float(table["energy_J"].iloc[-1])
    absorbed = w["work_dampers_J"] + w["work_friction_J"] + w["work_other_J"]
    summary["energy"] = {
        **w,
        "energy_change_J": dE,
        "balance_residual_J": w["work_drive_J"] - dE - absorbed,
        "balance_relative": (w["work_drive_J"] - dE - absorbed) / max(abs(w["work_drive_J"]), 1e-30),
    }
    summary["max_constraint_violation_m"] = float(result.max_violation_m)
    summary["integration"] = {
        "rtol": result.rtol,
        "steps": result.steps,
        "rejected_steps": result.rejected,
        "rhs_evaluations": result.rhs_evaluations,
        "wall_s": result.wall_seconds,
        "real_time_factor": result.real_time_factor,
    }
    if modes is not None:
        summary["modes"] = modes.table(m.config.spin_profile.t, m.config.spin_profile.rpm)
        summary["damped_modes_small_amplitude"] = modes.damped_table()
    summary["windows"] = win
    summary["warnings"] = machine_warnings(summary)  # the quality gates (mrdesign.quality)
    return summary
