"""The 3-D washing-machine multibody simulator: case on four feet, tub on springs and MR dampers, spinning drum.

The compiled kernels (numba, ``cache=True``) are cached in a folder named after a hash of this package's sources.
Numba's own cache only checks the file that defines a function, so a kernel that inlines code from another module
(the integrator inlines the model, the model the force laws) could otherwise be loaded stale after an edit or an
upgrade and silently compute with old physics.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def _kernel_cache_dir() -> str:
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(root / "mrdesign" / "numba" / digest.hexdigest()[:16])


def _import_kernels():
    import numba

    previous = numba.config.CACHE_DIR
    if not os.environ.get("NUMBA_CACHE_DIR"):  # a user's explicit choice wins
        numba.config.CACHE_DIR = _kernel_cache_dir()
    try:
        from . import bearings, bodies, forces, integrator, model, rotation  # noqa: F401
    finally:
        numba.config.CACHE_DIR = previous


_import_kernels()
