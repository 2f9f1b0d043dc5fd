"""The package's one process pool: results in order, progress from the workers, errors, and workers that end with
their parent whatever ends it (SIGKILL included, which no handler in the parent can catch)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mrdesign import parallel
from mrdesign.errors import InputError


def _square_reporting(x):
    for k in range(3):
        parallel.report((x, k))
    return x * x, os.getpid()


def _from_shared(i):
    return parallel.shared()[i]


def _fails(x):
    if x == 2:
        raise InputError("must be < 2", field="x")
    return x


@pytest.mark.parametrize("jobs", [1, 2])
def test_results_in_order_and_every_report_reaches_the_parent(jobs):
    reports = []
    out = parallel.map_in_processes(_square_reporting, range(5), jobs, on_report=lambda i, v: reports.append((i, v)))
    assert [r for r, _ in out] == [0, 1, 4, 9, 16]
    pids = {pid for _, pid in out}
    assert (pids == {os.getpid()}) if jobs == 1 else (os.getpid() not in pids)
    # each task's reports, tagged with its item's index, in the order the task sent them
    assert sorted(reports) == [(i, (i, k)) for i in range(5) for k in range(3)]
    for i in range(5):
        assert [v for j, v in reports if j == i] == [(i, 0), (i, 1), (i, 2)]


@pytest.mark.parametrize("start_method", [None, "spawn"])
def test_the_shared_object_reaches_the_workers(start_method):
    share = {i: f"run {i}" for i in range(4)}
    assert parallel.map_in_processes(_from_shared, range(4), 2, share=share, start_method=start_method) == [
        "run 0",
        "run 1",
        "run 2",
        "run 3",
    ]
    assert parallel.shared() is None  # nothing left behind in this process


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_task_error_reaches_the_caller_whole(jobs):
    with pytest.raises(InputError, match="must be < 2") as err:
        parallel.map_in_processes(_fails, range(4), jobs)
    assert err.value.field == "x"


_PARENT = r"""
import sys, time
from mrdesign import parallel

def forever(i):
    import os
    sys.stdout.write(f"{os.getpid()}\n")  # one write: the two workers share the pipe
    sys.stdout.flush()
    time.sleep(600)

if __name__ == "__main__":
    parallel.map_in_processes(forever, range(2), 2, start_method=sys.argv[1])
"""


def _alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads process states from /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT], ids=["SIGKILL", "SIGTERM", "SIGINT"])
@pytest.mark.parametrize("start_method", ["fork", "spawn"])
def test_workers_end_with_their_parent(tmp_path, sig, start_method):
    script = tmp_path / "parent.py"
    script.write_text(_PARENT)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    parent = subprocess.Popen([sys.executable, str(script), start_method], stdout=subprocess.PIPE, text=True, env=env)
    try:
        workers = [int(parent.stdout.readline()) for _ in range(2)]  # both workers are running a task
        assert all(_alive(w) for w in workers)
        os.kill(parent.pid, sig)
        parent.wait(timeout=30)
        deadline = time.monotonic() + 10
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [w for w in workers if _alive(w)], "worker processes outlived their parent"
    finally:
        if parent.poll() is None:
            parent.kill()
        for w in workers if "workers" in locals() else []:
            if _alive(w):
                os.kill(w, signal.SIGKILL)
