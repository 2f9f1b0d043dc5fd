"""Checksums of the files mrdesign writes and reuses, and the lock of an output folder.

One implementation for every place that keys or checks files: the FEM cache (`mrdesign.gapfield`), the
stage keys and stage folders of a pipeline run, sweep points and the manifests of output sets
(`mrdesign.io`). A checksum is the SHA-256 of a file's bytes, as ``sha256sum`` prints it.

The lock serialises the commands that write into one output folder: an OS file lock (``fcntl.flock``) on a
hidden file in the folder, released by the OS when the process ends however it ends, so a killed run never
leaves a folder locked. A second command finding the folder locked is refused with a message naming the
holder, instead of waiting for it (a wait could last hours, behind a long run).

Standard library only: the no-change check of ``mrdesign run`` (`mrdesign.pipeline.memo`) uses it
without importing the numerical libraries.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TypeAlias

from .errors import InputError

StrPath: TypeAlias = "str | os.PathLike[str]"
"""A file or folder path: a string or a `pathlib.Path` (any ``os.PathLike`` of text)."""

MANIFEST = ".mrdesign-outputs.json"
"""The manifest of a published output set in its folder (`mrdesign.io.output_set`): the files of the set
with their checksums, written last. A command replaces or deletes only the files a manifest records, and only
while their bytes are still the recorded ones."""

LOCK = ".mrdesign.lock"
"""The lock file of an output folder (removed when the command ends)."""

_HELD: dict[str, int] = {}  # real path of a locked folder -> how many nested holders in this process


def file_sha256(path: StrPath) -> str:
    """SHA-256 (hex) of a file's bytes; an ``OSError`` if it cannot be read."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(2**20), b""):
            digest.update(block)
    return digest.hexdigest()


def json_sha256(data: Any) -> str:
    """SHA-256 (hex) of a JSON-able value in canonical form (sorted keys; NumPy values as the numbers and lists
    JSON reads back, any other object by its ``str``): a checksum a JSON file can carry of its own content, and
    the keys of `mrdesign.cache`."""
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=_canonical).encode()).hexdigest()


def _canonical(value: Any) -> Any:
    # NumPy arrays and scalars by duck typing: this module imports no NumPy
    return value.tolist() if hasattr(value, "tolist") else str(value)


def tree_files(folder: StrPath) -> list[str]:
    """Every regular file under ``folder`` as a POSIX path relative to it, sorted; symbolic links left out."""
    folder = Path(folder)
    found = []
    for path in folder.rglob("*"):
        rel = path.relative_to(folder).as_posix()
        if path.is_file() and not path.is_symlink():
            found.append(rel)
    return sorted(found)


def tree_checksums(folder: StrPath) -> dict[str, str]:
    """{relative path: SHA-256} of every file under ``folder`` (`tree_files`)."""
    return {rel: file_sha256(Path(folder) / rel) for rel in tree_files(folder)}


def tree_problem(folder: StrPath, checksums: object) -> str | None:
    """What is wrong with ``folder`` against its recorded ``checksums`` ({relative path: SHA-256}), in a few
    words naming the file, or None when every recorded file is there with its recorded bytes."""
    if not isinstance(checksums, dict) or not checksums:
        return "has no valid checksums recorded"
    folder = Path(folder)
    for rel, digest in sorted(checksums.items()):
        if rel.startswith("/") or ".." in Path(rel).parts:
            return f"records a file outside itself ({rel!r})"
        path = folder / rel
        if not path.exists():
            return f"{rel} is missing"
        if not path.is_file():
            return f"{rel} is not a file"
        try:
            if file_sha256(path) != digest:
                return f"{rel} was changed after it was written (its checksum differs)"
        except OSError as exc:
            return f"{rel} cannot be read ({exc.strerror})"
    return None


def read_manifest(folder: StrPath, manifest: str = MANIFEST) -> dict[str, Any] | None:
    """The manifest of the set in ``folder`` as ``{"files": [top-level names], "sha256": {relative path:
    checksum}}``, or None if there is none or it cannot be read. A manifest without checksums (written before
    they were recorded) gives ``"sha256": None``."""
    try:
        data = json.loads((Path(folder) / manifest).read_text())
        files = [str(f) for f in data["files"]]
        sums = data.get("sha256")
        if sums is not None and not (isinstance(sums, dict) and all(isinstance(v, str) for v in sums.values())):
            return None
        return {"files": files, "sha256": sums}
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return None


def set_problem(folder: StrPath, manifest: str = MANIFEST) -> str | None:
    """What is wrong with the published set in ``folder`` (a file missing, changed or unreadable; the manifest
    missing or without checksums), or None when it is whole as written."""
    record = read_manifest(folder, manifest)
    if record is None:
        return f"its manifest {manifest} is missing or unreadable"
    if record["sha256"] is None:
        return "its manifest records no checksums (written by an older version)"
    return tree_problem(folder, record["sha256"])


@contextlib.contextmanager
def output_lock(folder: StrPath) -> Iterator[None]:
    """Hold the lock of the output folder ``folder`` (created if missing) for the block.

    Nested calls in one process for the same folder share the lock. Another process holding it is an
    `InputError` naming the folder and that process, raised before the block runs.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    real = os.path.realpath(folder)
    if _HELD.get(real):
        _HELD[real] += 1
        try:
            yield
        finally:
            _HELD[real] -= 1
        return
    fd = _acquire(Path(real) / LOCK, folder)
    _HELD[real] = 1
    try:
        yield
    finally:
        del _HELD[real]
        with contextlib.suppress(OSError):
            os.unlink(Path(real) / LOCK)  # before the unlock: a process waiting on this file then retries
        os.close(fd)


def _acquire(path: Path, folder: Path) -> int:
    """An open, locked descriptor of the lock file ``path``, which holds this process's id."""
    import fcntl

    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 200).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise InputError(
                f"another mrdesign command ({holder}) is writing into the output folder {folder}; wait until it has "
                "finished or choose another output folder",
                source="command line",
                field="--out",
            ) from None
        # the holder before us may have removed the file after we opened it: lock the file that is there now
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, f"pid {os.getpid()}".encode())
            return fd
        os.close(fd)


__all__ = [
    "LOCK",
    "MANIFEST",
    "StrPath",
    "file_sha256",
    "json_sha256",
    "output_lock",
    "read_manifest",
    "set_problem",
    "tree_checksums",
    "tree_files",
    "tree_problem",
]
