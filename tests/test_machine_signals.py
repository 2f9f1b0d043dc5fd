"""``mrdesign machine --compare`` stopped by a signal, even one it cannot catch, takes its worker processes with it."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads child processes from /proc")


def _children(pid):
    kids = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids |= {int(k) for k in (task / "children").read_text().split()}
        except OSError:
            pass
    return kids


def _alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has ended (it waits only for its exit status to be read)


@pytest.mark.parametrize(
    "sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL], ids=["SIGTERM", "SIGINT", "SIGKILL"]
)  # SIGKILL: the parent runs no code at all, the workers see it gone (`mrdesign.parallel`)
def test_compare_workers_end_with_the_parent(tmp_path, sig):
    parent = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mrdesign",
            "machine",
            "--compare",
            "off,on,pi,pid",
            "--duration",
            "60",
            "--out",
            str(tmp_path),
            "--no-figures",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        workers = set()
        while len(workers) < 2 and time.monotonic() < deadline and parent.poll() is None:
            workers = _children(parent.pid)
            time.sleep(0.1)
        assert len(workers) >= 2, "the comparison did not start its worker processes"
        time.sleep(1.0)  # the workers are simulating now
        os.kill(parent.pid, sig)
        parent.wait(timeout=30)
        deadline = time.monotonic() + 10
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [w for w in workers if _alive(w)], "worker processes outlived the comparison"
    finally:
        if parent.poll() is None:
            parent.kill()
