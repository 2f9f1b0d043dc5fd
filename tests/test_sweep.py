"""``mrdesign sweep``: the same table in-process and on a real dask.distributed cluster started on loopback;
a failing point recorded while the others go on; a sweep resumes from the points it had."""

import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import mrdesign.pipeline.sweep as sweep_module
from mrdesign.cli import main
from mrdesign.errors import InputError
from mrdesign.io import toml_text
from mrdesign.pipeline.sweep import Sweep, point_design, run_sweep
from mrdesign.io import read_toml

ROOT = Path(__file__).resolve().parents[1]
TIMES = ["seconds", "cpu_seconds"]  # wall and CPU time of each point: the only columns that may differ

SWEEP = """
name = "tiny-sweep"
combine = "zip"
[design]
geometry = "design.toml"
[parameters]   # every value fits the design alone; the second point's together do not: it must fail alone
"gap.height" = [0.0008, 0.0009, 0.0010]
"coil.turns" = [200, 400, 200]
"coil.wire_diameter" = [0.000255, 0.0003, 0.000255]
[evaluate]
currents_A = [0.0, 1.0]
"""


def make_sweep(tmp_path: Path) -> Path:
    text = (ROOT / "geometry" / "washer.toml").read_text().replace("gap_elements = 5", "gap_elements = 2")
    (tmp_path / "design.toml").write_text(text)
    (tmp_path / "sweep.toml").write_text(SWEEP)
    return tmp_path / "sweep.toml"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    path = make_sweep(tmp)
    return path, run_sweep(Sweep.from_toml(path), tmp / "serial", scheduler="in-process", figures=False)


def test_in_process_table(in_process):
    _, result = in_process
    t = result.table
    assert list(t["status"]) == ["ok", "error", "ok"] and result.failed == 1 and result.computed == 3
    assert "coil.turns" in t.loc[1, "error"] and "400 turns of 0.3 mm wire need a fill factor" in t.loc[1, "error"]
    ok = t[t["status"] == "ok"]
    # a wider gap lowers the yield force (tau_y L_a / g, with less field): monotone, and the range is as defined
    assert ok["force_on_N"].iloc[0] > ok["force_on_N"].iloc[1] > 0
    gas = ok["gas_force_N"]
    np.testing.assert_allclose(ok["dynamic_range"], (ok["force_on_N"] - gas) / (ok["force_off_N"] - gas), rtol=1e-12)
    np.testing.assert_allclose(ok["time_constant_s"], ok["inductance_on_H"] / ok["coil_resistance_ohm"], rtol=1e-12)


def test_resumes_from_finished_points(in_process, tmp_path, monkeypatch):
    path, first = in_process
    out = tmp_path / "resume"
    shutil.copytree(path.parent / "serial", out)
    (out / "points" / f"{first.table.loc[2, 'key']}.json").unlink()  # as if killed before the last point
    calls = []
    real = sweep_module.evaluate_point
    monkeypatch.setattr(sweep_module, "evaluate_point", lambda *a, **k: calls.append(a) or real(*a, **k))
    again = run_sweep(Sweep.from_toml(path), out, scheduler="in-process", figures=False)
    assert (again.computed, again.cached, len(calls)) == (1, 2, 1)
    pd.testing.assert_frame_equal(again.table.drop(columns=TIMES), first.table.drop(columns=TIMES))


def test_same_table_on_a_real_cluster(in_process, tmp_path):
    path, serial = in_process
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    bindir = Path(sys.executable).parent
    procs = [
        subprocess.Popen(
            [str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        procs.append(
            subprocess.Popen(
                [
                    str(bindir / "dask"),
                    "worker",
                    address,
                    "--nworkers",
                    "2",
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            workers = client.scheduler_info()["workers"]
            assert len(workers) == 2 and all(w.startswith("tcp://127.0.0.1:") for w in workers)
        out = tmp_path / "cluster"
        assert main(["sweep", str(path), "--out", str(out), "--scheduler", address, "--no-figures"]) == 0
        table = pd.read_parquet(out / "sweep.parquet")
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    assert list(table["status"]) == ["ok", "error", "ok"]
    columns = [c for c in serial.table.columns if c not in TIMES]
    numeric = [c for c in columns if pd.api.types.is_float_dtype(serial.table[c])]
    np.testing.assert_allclose(table[numeric].to_numpy(float), serial.table[numeric].to_numpy(float), rtol=1e-9)
    for column in ("key", "error", "warnings"):
        assert list(table[column]) == list(serial.table[column])


def test_bad_sweep_files(tmp_path, capsys):
    path = make_sweep(tmp_path)
    for text, field in (
        (SWEEP.replace('"gap.height"', '"gapheight"'), "parameters.gapheight"),
        (SWEEP.replace("[evaluate]", "[evaluate]\nspeed = 2"), "evaluate.speed"),
        (SWEEP.replace("[0.0008, 0.0009, 0.0010]", "[]"), "parameters.gap.height"),
    ):
        path.write_text(text)
        with pytest.raises(InputError) as err:
            Sweep.from_toml(path)
        assert err.value.field == field and err.value.source == str(path)
    assert main(["sweep", str(path), "--scheduler", "localhost:8786"]) == 2
    assert "--scheduler" in capsys.readouterr().err


def test_point_design_round_trips(tmp_path):
    base = read_toml(ROOT / "geometry" / "washer.toml")
    data = point_design(base, {"gap.height": 0.001, "coil.turns": 250}, ROOT / "geometry")
    (tmp_path / "p.toml").write_text(toml_text(data))
    back = read_toml(tmp_path / "p.toml")
    assert back["gap"]["height"] == 0.001 and back["coil"]["turns"] == 250 and back["piston"] == base["piston"]
    assert base["gap"]["height"] == 0.0009  # the base is not changed


MACHINE_SWEEP = """
name = "unbalance"
kind = "machine"
combine = "zip"
[machine]
duration_s = 0.3
[parameters]   # the reference machine's feet; then friction values that each fit alone but not together
controller = ["off", "off"]              # (kinetic above static): that point must fail alone
"feet.mu_static" = [0.4, 0.35]
"feet.mu_kinetic" = [0.3, 0.38]
"""


def test_machine_scenario_sweep(tmp_path):
    from mrdesign.control.compare import Case, run_case

    (tmp_path / "machine.toml").write_text(MACHINE_SWEEP)
    result = run_sweep(Sweep.from_toml(tmp_path / "machine.toml"), tmp_path / "out", scheduler="in-process")
    t = result.table
    assert list(t["status"]) == ["ok", "error"] and "feet.mu_kinetic: must be <= feet.mu_static" in t.loc[1, "error"]
    # the point at the shipped value is the shipped machine: the same as running it directly
    table, summary = run_case(Case("off", duration_s=0.3))
    assert t.loc[0, "tub_rel_vertical_peak_mm"] == pytest.approx(
        1e3 * np.abs(table["tub_rel_vertical_m"]).max(), rel=1e-9
    )
    assert t.loc[0, "walking_final_mm"] == pytest.approx(summary["walking"]["final_distance_mm"], rel=1e-9)
    assert (tmp_path / "out" / "sweep.png").is_file()


def test_an_address_without_a_scheduler_is_a_clear_input_error():
    from mrdesign.errors import InputError
    from mrdesign.pipeline.sweep import connect

    with pytest.raises(InputError, match="no Dask scheduler answers") as info:
        connect("tcp://127.0.0.1:1", timeout_s=1.0)  # port 1: nothing listens there
    assert info.value.field == "scheduler"


def test_a_machine_sweep_reads_its_damper_once(tmp_path, monkeypatch):
    """The damper file of a machine sweep is read once, before the points, and every point gets the FittedDamper
    object (picklable: Dask ships it as it is): no point reads the file, and each point's results equal, to the
    last bit, a run given the file itself (`run_case` reading it)."""
    import pickle

    from mrdesign.control.compare import Case, run_case
    from mrdesign.damper.fitted import FittedDamper

    shutil.copyfile(ROOT / "results" / "fit" / "washer.toml", tmp_path / "damper.toml")
    text = MACHINE_SWEEP.replace("duration_s = 0.3", 'duration_s = 0.3\ndamper = "damper.toml"')
    (tmp_path / "machine.toml").write_text(
        text.replace('"feet.mu_kinetic" = [0.3, 0.38]', '"feet.mu_kinetic" = [0.3, 0.3]')
    )
    sweep = Sweep.from_toml(tmp_path / "machine.toml")
    damper = FittedDamper.from_toml(tmp_path / "damper.toml")
    assert pickle.loads(pickle.dumps(damper)) == damper and damper.provenance  # its fit record travels with it
    reads = []
    real = FittedDamper.from_toml.__func__
    monkeypatch.setattr(FittedDamper, "from_toml", classmethod(lambda cls, p: reads.append(p) or real(cls, p)))
    result = run_sweep(sweep, tmp_path / "out", scheduler="in-process", figures=False)
    assert reads == [str(tmp_path / "damper.toml")]  # once, for all points
    t = result.table
    assert list(t["status"]) == ["ok", "ok"], list(t["error"])
    # the point given the file, as points were before: the same results to the last bit
    machine = point_design(read_toml(sweep.machine["file"]), {"feet.mu_static": 0.35, "feet.mu_kinetic": 0.3}, ROOT)
    by_file = sweep_module.evaluate_machine_point(machine, "off", sweep.machine)
    assert sweep.machine["damper"] == str(tmp_path / "damper.toml")
    for column, value in by_file.items():
        if column not in TIMES:
            np.testing.assert_equal(t.loc[1, column], value, err_msg=column)  # NaN equal to NaN
    # and the shipped machine's point is the shipped machine run directly with that damper file
    table, summary = run_case(Case("off", damper=str(tmp_path / "damper.toml"), duration_s=0.3))
    assert t.loc[0, "tub_rel_vertical_peak_mm"] == pytest.approx(
        1e3 * np.abs(table["tub_rel_vertical_m"]).max(), rel=1e-9
    )
    assert t.loc[0, "max_damper_force_N"] == pytest.approx(max(summary["max_damper_force_N"]), rel=1e-9)
