"""Content-addressed cache entries: keys, checksummed entries and the lock of an entry.

One implementation for every cache of the package: the FEM cache (`mrdesign.gapfield`), the fit chain's
fitted dampers (`mrdesign.fit.chain`), the stage keys of a pipeline run and the points of a sweep
(`mrdesign.pipeline`).

- A **key** is the SHA-256 of the canonical JSON of a description of everything that determines the entry
  (`mrdesign.integrity.json_sha256`: sorted keys, NumPy values as numbers and lists), cut to a length
  that names a file; a file's part of a description is its `mrdesign.integrity.file_sha256`.
- An entry is **checked** by a small JSON file written last, holding the key and the SHA-256 of each of the
  entry's files (`write_sums`, `sums_hold`): an entry half written, edited or of another key is
  recomputed, never trusted.
- Writers of one entry are serialised by an OS file lock (`entry_lock`, ``fcntl.flock``) beside it, so
  two processes computing the same entry (workers of a sweep, two notebooks) do it once: the second waits and
  then finds the entry. The OS releases the lock when its holder ends, however it ends.

A shared module: it imports only `mrdesign.integrity` and `mrdesign.io`.

Examples
--------
>>> key({"gap_m": 0.001, "turns": 300})
'07c63f48c856bbe4'
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from .integrity import StrPath, file_sha256, json_sha256
from .io import write_json

KEY_LENGTH = 16
"""Hex digits of a key in a file name (64 bits: no collision among the entries one cache ever holds)."""


def key(description: Any, length: int = KEY_LENGTH) -> str:
    """The key of a cache entry: SHA-256 (hex) of the canonical JSON of ``description``, its first ``length``
    digits.

    Parameters
    ----------
    description : JSON-able
        Everything that determines the entry (inputs, settings, version); dicts, lists, numbers, strings, NumPy
        values; any other object by its ``str``.
    length : int
        Hex digits kept, 1 to 64 [-].
    """
    return json_sha256(description)[:length]


def write_sums(path: StrPath, entry_key: str, files: Mapping[str, StrPath]) -> None:
    """Write the checksum file ``path`` of an entry (after its files): the key and ``{name: SHA-256}`` of
    ``files`` (``{name: path}``), atomically."""
    write_json(path, {"key": entry_key, **{f"{name}_sha256": file_sha256(file) for name, file in files.items()}})


def sums_hold(path: StrPath, entry_key: str, files: Mapping[str, StrPath]) -> bool:
    """Whether the checksum file ``path`` records ``entry_key`` and the present bytes of every file of
    ``files`` (``{name: path}``); False for a missing or unreadable one."""
    try:
        sums = json.loads(Path(path).read_text())
        return (
            isinstance(sums, dict)
            and sums.get("key") == entry_key
            and all(sums.get(f"{name}_sha256") == file_sha256(file) for name, file in files.items())
        )
    except (OSError, ValueError, UnicodeDecodeError):
        return False


@contextlib.contextmanager
def entry_lock(path: StrPath) -> Iterator[None]:
    """Hold the lock of the cache entry ``path`` (a file ``<path>.lock`` beside it) for the block, waiting for a
    holder in another process to finish. The lock file stays: removing it would let a waiter lock a file
    that a third process no longer sees."""
    import fcntl

    lock = Path(f"{path}.lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


__all__ = ["KEY_LENGTH", "entry_lock", "key", "sums_hold", "write_sums"]
