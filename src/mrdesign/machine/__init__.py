"""The 3-D washing-machine multibody simulator: case on four feet, tub on springs and MR dampers, spinning drum.

The compiled kernels (numba, ``cache=True``) are cached in a folder named after a hash of this package's sources
and of the Bouc–Wen kernel they inline, and recompiled, with a warning, when an entry is unreadable
(`mrdesign.numba_cache`).
"""

from __future__ import annotations

from pathlib import Path

from ..damper import boucwen
from ..numba_cache import guard_module, kernel_cache, kernel_cache_dir

KERNEL_SOURCES = sorted(Path(__file__).parent.glob("*.py")) + [Path(boucwen.__file__)]


def _import_kernels() -> None:
    with kernel_cache(KERNEL_SOURCES):
        from . import bearings, bodies, forces, integrator, layout, model, rotation
    for module in (bearings, bodies, forces, integrator, layout, model, rotation):
        guard_module(module)


_import_kernels()


def kernels_cached() -> bool:
    """Whether the machine's compiled kernels are on disk already (else the first run compiles them: about two
    minutes on two cores, in every worker process)."""
    import os

    folder = Path(os.environ.get("NUMBA_CACHE_DIR") or kernel_cache_dir(KERNEL_SOURCES))
    return folder.is_dir() and any(folder.rglob("integrator.*.nbi"))
