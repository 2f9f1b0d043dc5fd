"""``mrdesign map``: force–velocity maps F(v, I) and sinusoidal virtual tests of a damper, FEM included."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ..errors import InputError
from .fem import DEFAULT_GEOMETRY
from .options import add_quiet_option, check_outputs, input_files, progress_printer


def add_parser(sub):
    """Register the ``map`` subcommand."""
    p = sub.add_parser(
        "map",
        help="force-velocity maps and virtual sinusoidal tests of a damper (FEM included)",
        description="Solve the gap field for each current (cached per geometry and materials), "
        "then the steady force-velocity map, its dynamic range and sinusoidal virtual tests.",
    )
    p.add_argument("--geometry", default=DEFAULT_GEOMETRY, help=f"damper design file (default {DEFAULT_GEOMETRY})")
    p.add_argument(
        "--currents",
        default=None,
        help="coil currents [A]: START:STOP:STEP or a,b,c, within the "
        "driver's range (default: 11 from 0 to the driver's largest, 0:2:0.2 for the shipped design)",
    )
    p.add_argument(
        "--velocities",
        default="-0.25:0.25:0.0125",
        help="rod velocities [m/s]: START:STOP:STEP or a,b,c (default -0.25:0.25:0.0125, 41 points); write a "
        "negative start as --velocities=-0.1:0.1:0.01",
    )
    p.add_argument("--amplitudes", default="0.015", help="virtual-test amplitudes [m] (default 0.015)")
    p.add_argument("--frequencies", default="2.5", help="virtual-test frequencies [Hz] (default 2.5)")
    p.add_argument(
        "--test-currents",
        default=None,
        help="currents of the virtual tests [A] (default: 5 from 0 to the driver's largest)",
    )
    p.add_argument("--out", default="out/map", help="output folder (default out/map)")
    p.add_argument("--cache", default="out/cache", help="FEM cache folder (default out/cache; 'none' disables)")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv", help="table format (default csv)")
    p.add_argument(
        "--no-response-time",
        dest="response_time",
        action="store_false",
        help="skip the response-time rating (the transient step of the driver to full current, eddy "
        "currents included; writes force_step.csv)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_quiet_option(p)
    return p


def parse_grid(text: str, option: str, unit: str):
    """Values from ``START:STOP:STEP`` (STOP included when on the grid) or a comma-separated list, an array."""
    import numpy as np

    from ..schema import grid_range

    try:
        return grid_range(text) if ":" in text else np.array([float(x) for x in text.split(",")])
    except InputError as exc:
        raise InputError(f"{exc.message} [{unit}], got {text!r}", source="command line", field=option) from None
    except ValueError:
        raise InputError(
            f"must be START:STOP:STEP or a,b,c in {unit}, got {text!r}", source="command line", field=option
        ) from None


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit code."""
    import numpy as np

    from ..api import force_velocity_map, virtual_tests
    from ..damper.design import DamperDesign
    from ..damper.figures import plot_force_velocity, plot_virtual_tests
    from ..damper.response import force_step
    from ..damper.virtual_tests import check_test_count
    from ..io import check_output_folder, output_set, write_csv, write_json
    from ..progress import as_progress
    from ..quality import map_warnings

    start = time.perf_counter()
    design = DamperDesign.from_toml(args.geometry)
    i_max = design.driver.current_max_A
    currents = (
        _option_grid(args.currents, "--currents", "A", 0.0, i_max) if args.currents else np.linspace(0.0, i_max, 11)
    )
    velocities = _option_grid(args.velocities, "--velocities", "m/s", -10.0, 10.0)
    test_currents = (
        _option_grid(args.test_currents, "--test-currents", "A", 0.0, i_max)
        if args.test_currents
        else np.linspace(0.0, i_max, 5)
    )
    amplitudes = _option_grid(args.amplitudes, "--amplitudes", "m", 1e-6, design.hydraulics.stroke_m / 2)
    frequencies = _option_grid(args.frequencies, "--frequencies", "Hz", 1e-3, 200.0)
    check_test_count(test_currents.size, amplitudes.size, frequencies.size)  # before the FEM
    if args.format == "parquet":
        _require_parquet()
    cache = None if args.cache.lower() == "none" else check_output_folder(args.cache, "--cache")
    check_outputs(folders=[(args.out, "--out")], inputs=input_files(args))
    progress = as_progress(progress_printer(args))
    progress.note(
        f"gap field at {np.union1d(currents, test_currents).size} currents (FEM, or the cache) and the steady map"
    )
    t0 = time.perf_counter()
    dmap = force_velocity_map(
        design, currents, velocities, extra_currents_A=test_currents, cache_dir=cache, progress=progress
    )
    t_map = time.perf_counter() - t0
    t0 = time.perf_counter()
    tests = virtual_tests(dmap.damper, test_currents, amplitudes, frequencies, progress=progress)
    t_tests = time.perf_counter() - t0
    t0 = time.perf_counter()
    step = force_step(design, progress=progress) if args.response_time else None
    t_step = time.perf_counter() - t0

    table, ranges = dmap.table, dmap.dynamic_range
    with output_set(args.out) as outputs:  # published as one set when all is written
        out = outputs.staging
        files = [
            _write_table(out / f"force_velocity.{args.format}", table),
            _write_table(out / f"dynamic_range.{args.format}", ranges),
            _write_table(out / f"virtual_tests.{args.format}", tests),
            write_csv(out / "gap_field.csv", dmap.damper.field.poles),
        ]
        if not args.no_figures:
            files += [
                plot_force_velocity(table, out / "force_velocity.png", title=f"{design.piston.name}: steady force"),
                plot_virtual_tests(tests, out / "virtual_tests.png", title=f"{design.piston.name}: virtual tests"),
            ]
        summary = dict(dmap.ratings)
        summary["warnings"] = map_warnings(  # the quality gates (mrdesign.quality)
            zip(table["current_A"], table["velocity_m_s"], table["cavitating"])
        )
        if step is not None:
            summary["response_time"] = step.summary()
            files.append(write_csv(out / "force_step.csv", step.to_frame()))
        summary["seconds"] = {
            "fem_and_map": t_map,
            "virtual_tests": t_tests,
            "response_time": t_step,
            "total": time.perf_counter() - start,
        }
        files.append(write_json(out / "map.json", summary))
    files = outputs.final(files)
    summary["files"] = [str(f) for f in files]
    print(json.dumps(summary, indent=2, default=float) if args.json else _format(summary, ranges))
    for warning in summary["warnings"]:
        print(f"mrdesign map: warning: {warning}", file=sys.stderr)
    return 0


def _format(s: dict, ranges) -> str:
    lines = [
        f"mrdesign map: {s['design']}; annulus {s['areas_m2']['annulus'] * 1e4:.2f} cm^2, gap "
        f"{s['gap']['height_m'] * 1e3:.2f} mm, poles {', '.join(f'{x * 1e3:g}' for x in s['gap']['pole_lengths_m'])} mm, "
        f"yield model '{s['gap']['yield_model']}'",
        f"coil {s['coil']['wire_length_m']:.1f} m of wire, R = {s['coil']['resistance_ohm']:.2f} ohm at "
        f"{s['coil']['temperature_C']:g} C, L(1 A) = {s['coil']['inductance_at_1A_H'] * 1e3:.0f} mH, "
        f"L/R = {s['coil']['time_constant_s'] * 1e3:.1f} ms, 90 % rise to 1 A in "
        f"{s['coil']['rise_time_90pct_to_1A_s'] * 1e3:.1f} ms at full supply",
        "",
    ]
    for r in s["ratings"]:
        lines.append(
            f"peak-to-peak force at {r['velocity_m_s'] * 1e2:g} cm/s, {r['current_A']:g} A: "
            f"{r['force_pp_N']:.0f} N" + ("  (rebound chamber cavitates)" if r["cavitating"] else "")
        )
    fast = ranges.iloc[(ranges["velocity_m_s"] - 0.1).abs().argmin()]
    lines += [f"dynamic range at {fast['velocity_m_s'] * 1e2:.3g} cm/s: {fast['dynamic_range']:.1f}"]
    if "response_time" in s:
        r = s["response_time"]
        lines.append(
            f"response to a full-current command at {r['velocity_m_s'] * 1e2:g} cm/s (eddy currents "
            f"included): force 63 % in {r['rise_times_s']['force_t63_s'] * 1e3:.1f} ms, 90 % in "
            f"{r['rise_times_s']['force_t90_s'] * 1e3:.1f} ms; command filter eta = {r['eta_per_s']:.0f} 1/s "
            f"(RMS misfit {100 * r['eta_residual']:.1f} %)"
        )
    lines += [
        "",
        "time: FEM and map {fem_and_map:.2f} s, virtual tests {virtual_tests:.2f} s, response time "
        "{response_time:.2f} s, total {total:.2f} s".format(**s["seconds"]),
        "",
    ]
    lines += [f"wrote {f}" for f in s["files"]]
    return "\n".join(lines)


def _option_grid(text, option, unit, low, high):
    from ..damper.maps import check_grid

    grid = parse_grid(text, option, unit)
    try:
        return check_grid(grid, option, unit, low, high)
    except InputError as exc:
        raise InputError(exc.message, source="command line", field=option) from None


def _require_parquet():
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise InputError(
            "needs pyarrow: pip install '.[parquet]' (or pyarrow); use --format csv otherwise",
            source="command line",
            field="--format",
        ) from None


def _write_table(path: Path, table) -> Path:
    from ..io import atomic_path, write_csv

    if path.suffix == ".parquet":
        with atomic_path(path) as tmp:
            table.to_parquet(tmp, index=False)
        return path
    return write_csv(path, table)
