"""A corrupt compiled-kernel cache (truncated data, empty or garbage index) is cleared and recompiled with a warning,
instead of crashing this run and every later one."""

import os
import subprocess
import sys

RUN = """
import warnings
import numpy as np
warnings.simplefilter("always")
from mrdesign.machine.config import MachineConfig
from mrdesign.machine.model import build_model, spin_state, tub_node_motion
model = build_model(MachineConfig.reference())
y = np.zeros(model.n_state)
y[3] = y[16] = 1.0
y[14] = -0.01
disp, vel = np.zeros((2, 3)), np.zeros((2, 3))
tub_node_motion(y, np.ones((2, 3)), np.zeros((2, 3)), disp, vel)
print(repr(model.energy(0.0, y)), repr(spin_state(model.par[10], 10.0)), repr(disp.sum()))
"""


def _run(cache_home):
    env = dict(os.environ, XDG_CACHE_HOME=str(cache_home))
    env.pop("NUMBA_CACHE_DIR", None)
    done = subprocess.run([sys.executable, "-c", RUN], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout, done.stderr


def test_corrupt_kernel_cache_is_recompiled_with_a_warning(tmp_path):
    first, err = _run(tmp_path)  # compiles the three kernels into a cache of its own
    assert "KernelCacheWarning" not in err

    def entry(name, suffix):
        found = sorted(tmp_path.glob(f"mrdesign/numba/*/*/model.{name}-*{suffix}"))
        assert found, f"no cache entry of {name}"
        return found[0]

    data = entry("mechanical_energy", ".nbc")
    data.write_bytes(data.read_bytes()[:100])  # truncated data file
    entry("tub_node_motion", ".nbi").write_bytes(b"")  # empty index
    entry("spin_state", ".nbi").write_bytes(os.urandom(300))  # garbage index
    second, err = _run(tmp_path)
    assert second == first
    for name in ("mechanical_energy", "tub_node_motion", "spin_state"):
        assert f"KernelCacheWarning: compiled-kernel cache of {name}" in err
    third, err = _run(tmp_path)  # the entries were written anew: nothing to report
    assert third == first and "KernelCacheWarning" not in err
