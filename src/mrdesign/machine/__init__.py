"""The 3-D washing-machine multibody simulator: case on four feet, tub on springs and MR dampers, spinning drum.

The compiled kernels (numba, ``cache=True``) are cached in a folder named after a hash of this package's sources
and recompiled, with a warning, when an entry is unreadable (:mod:`.kernel_cache`).
"""

from __future__ import annotations

import os

from .kernel_cache import guard_module, kernel_cache_dir

KERNEL_CACHE_DIR = kernel_cache_dir()


def _import_kernels():
    import numba

    previous = numba.config.CACHE_DIR
    if not os.environ.get("NUMBA_CACHE_DIR"):  # a user's explicit choice wins
        numba.config.CACHE_DIR = KERNEL_CACHE_DIR
    try:
        from . import bearings, bodies, forces, integrator, model, rotation
    finally:
        numba.config.CACHE_DIR = previous
    for module in (bearings, bodies, forces, integrator, model, rotation):
        guard_module(module)


_import_kernels()
