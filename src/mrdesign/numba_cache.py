"""The on-disk cache of the compiled (numba) kernels of every stage: where it lives, and recovery from a corrupt
entry. Package-wide infrastructure (the Bouc–Wen kernel, the fit's simulator, the machine and the control laws use
it); it imports numba and nothing of mrdesign.

Numba keeps each cached function in an index file (``.nbi``) and one data file per signature (``.nbc``), both
pickles. A truncated, emptied or overwritten file makes numba's loader raise (EOFError, UnpicklingError, ...) at
the function's first call, in this run and every later one, until someone deletes the file by hand. Here every
cached kernel of the machine (and of the control laws) loads through a guard instead: an entry that cannot be
read is reported with a `KernelCacheWarning`, its index cleared, and the kernel compiled again and saved
over it, so only the run that finds it pays the compilation. Numba has no public hook for this: the folder is set
through its public ``config.CACHE_DIR`` (``NUMBA_CACHE_DIR``), but the guard wraps the dispatcher's cache loader
(``_cache.load_overload``), which numba does not expose. Numba's own fix (a corrupt file treated as a cache miss,
numba issue #10434, pull request #10656) was still open in 2026-06; once released, `guard` can go.

Numba's own cache only checks the file that defines a function, so a kernel that inlines code from another module
(the machine's integrator inlines its model, the model and the fit's simulator the Bouc–Wen kernel of
`.boucwen`) could be loaded stale after an edit or an upgrade and silently compute with old physics. Such
kernels are cached in a folder named after a hash of all the sources they inline (`kernel_cache`).
"""

from __future__ import annotations

import hashlib
import os
import warnings
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType
from typing import Any, Literal, TypedDict, TypeVar

from numba import njit
from numba.core.dispatcher import Dispatcher


_F = TypeVar("_F", bound=Callable[..., object])


class KernelOptions(TypedDict):
    """The keyword arguments of ``numba.njit`` that `KERNEL_OPTIONS` sets (typed, so ``njit(**KERNEL_OPTIONS)``
    is checked against numba's signature)."""

    cache: bool
    error_model: Literal["python", "numpy"]


KERNEL_OPTIONS: KernelOptions = {"cache": True, "error_model": "numpy"}
"""The numba options of every compiled kernel: cached on disk, and numpy's error model, under which a float division
by zero gives inf or nan (caught by the callers' finiteness checks: the integrators' error norms, the command range
check) instead of a test before every division and a Python exception. The results are the same bit for bit; the
machine runs 10-11 % faster (benchmarks/machine.py)."""


class KernelCacheWarning(RuntimeWarning):
    """A cached compiled kernel could not be read; it is compiled again."""


def kernel_cache_dir(sources: Iterable[str | os.PathLike[str]]) -> str:
    """The cache folder for kernels compiled from the files ``sources``: named after a hash of their contents."""
    digest = hashlib.sha256()
    for path in sorted(Path(p) for p in sources):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(root / "mrdesign" / "numba" / digest.hexdigest()[:16])


@contextmanager
def kernel_cache(sources: Iterable[str | os.PathLike[str]]) -> Iterator[str]:
    """Kernels decorated inside this block cache in `kernel_cache_dir` of ``sources`` (unless the user set
    NUMBA_CACHE_DIR); yields that folder."""
    import numba

    # numba.config sets its settings from the environment at run time: its stubs cannot declare them
    config: Any = numba.config
    folder = kernel_cache_dir(sources)
    previous = config.CACHE_DIR
    if not os.environ.get("NUMBA_CACHE_DIR"):  # a user's explicit choice wins
        config.CACHE_DIR = folder
    try:
        yield folder
    finally:
        config.CACHE_DIR = previous


def guard(dispatcher: Dispatcher[_F]) -> Dispatcher[_F]:
    """Make ``dispatcher`` (a ``cache=True`` kernel) recompile, with a warning, when its cache entry is unreadable."""
    cache: Any = getattr(dispatcher, "_cache", None)  # numba's private cache object: not in its stubs
    if cache is None or getattr(cache, "_mrdesign_guarded", False):
        return dispatcher
    load = cache.load_overload

    def load_overload(sig: Any, target_context: Any) -> Any:
        try:
            return load(sig, target_context)
        except Exception as exc:  # any unreadable entry: numba raises what unpickling its bytes raises
            warnings.warn(
                f"compiled-kernel cache of {dispatcher.py_func.__qualname__} in {cache.cache_path} is "
                f"unreadable ({type(exc).__name__}: {exc}); cleared, compiling it again",
                KernelCacheWarning,
                stacklevel=2,
            )
            try:
                cache.flush()  # an empty index: the next save writes a whole new entry
            except OSError:
                cache.disable()  # a cache folder we cannot write: compile in memory only
            return None

    cache.load_overload = load_overload
    cache._mrdesign_guarded = True
    return dispatcher


def guard_module(module: ModuleType) -> None:
    """`guard` every compiled kernel defined in ``module``."""
    for value in vars(module).values():
        if isinstance(value, Dispatcher) and value.py_func.__module__ == module.__name__:
            guard(value)


def compiled(py_func: _F, signature: Any, sources: Iterable[str | os.PathLike[str]] | None = None) -> Dispatcher[_F]:
    """``py_func`` compiled now for ``signature`` only (as ``njit(signature, **KERNEL_OPTIONS)``), loaded through
    `guard`; cached in `kernel_cache_dir` of ``sources`` if given (else numba's default folder)."""
    if sources is None:
        dispatcher = guard(njit(**KERNEL_OPTIONS)(py_func))  # lazy: the guard is in place before the first load
    else:
        with kernel_cache(sources):
            dispatcher = guard(njit(**KERNEL_OPTIONS)(py_func))
    dispatcher.compile(signature)
    dispatcher.disable_compile()  # arguments convert to this signature (a law's dispatcher to its function type)
    return dispatcher
