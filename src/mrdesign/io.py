"""File input and output: TOML reading and atomic writing of text, JSON and figures.

Outputs are written to a temporary file in the target folder and renamed into place, so an interrupted
or failed run never leaves a half-written or corrupted file where a good one was. A command's outputs as a
whole are published by `output_set`: written into a hidden staging folder beside the output folder and
moved in together at the end, so a failed or interrupted run leaves the previous set intact and complete. The
set's manifest records the checksum of every file, and a command replaces or removes only files a manifest
records (`foreign_files`): a user's file is never lost to an output. A full disk is an `InputError`.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import signal
import sys
import tempfile
import threading
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .errors import InputError
from .integrity import (
    LOCK,
    MANIFEST,
    StrPath,
    file_sha256,
    output_lock,
    read_manifest,
    tree_checksums,
    tree_files,
)

if TYPE_CHECKING:
    import pandas as pd


MAX_INPUT_BYTES = 64 * 2**20
"""Largest text input file read [bytes] (a design, material or table file is far smaller)."""


def read_text(path: StrPath, missing: str = "file not found") -> str:
    """The text of a user's file, UTF-8 (a byte-order mark allowed).

    A missing path, a folder, a special file, an oversized file or one that is not UTF-8 text is an
    `InputError` naming the file; its content is never quoted in the message.
    """
    path = Path(path)
    try:
        if not path.exists():
            raise InputError(missing, source=str(path))
        if path.is_dir():
            raise InputError("is a folder, not a file", source=str(path))
        if not path.is_file():
            raise InputError("is not a regular file", source=str(path))
        if path.stat().st_size > MAX_INPUT_BYTES:
            raise InputError(f"is larger than {MAX_INPUT_BYTES // 2**20} MiB: not an input file", source=str(path))
        data = path.read_bytes()
    except PermissionError:
        raise InputError("cannot be read (permission denied)", source=str(path)) from None
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror})", source=str(path)) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"is not UTF-8 text (undecodable byte at offset {exc.start}); save it as UTF-8", source=str(path)
        ) from None
    if "\x00" in text:
        raise InputError("is not a text file (it contains NUL bytes)", source=str(path))
    return text


def check_output_folder(path: StrPath, option: str = "--out") -> Path:
    """Check before any work that ``path`` can be an output folder: not an existing file, writable (created if
    missing) and with at least `MIN_FREE_BYTES` free on its device. Raises `InputError` naming the
    option."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{path} is an existing file: give a folder", source="command line", field=option)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-check-"):
            pass
        free = shutil.disk_usage(path).free
    except OSError as exc:
        raise InputError(f"cannot write into {path} ({exc.strerror})", source="command line", field=option) from None
    if free < MIN_FREE_BYTES:
        raise InputError(
            f"only {free / 2**20:.1f} MiB free on the device of {path}; the outputs need at least "
            f"{MIN_FREE_BYTES // 2**20} MiB: free some space or choose another folder",
            source="command line",
            field=option,
        )
    return path


def read_toml(path: StrPath) -> dict[str, Any]:
    """Read a TOML file, turning a missing file, a non-text file or a syntax error into an `InputError`."""
    path = Path(path)
    return parse_toml(read_text(path), str(path))


def parse_toml(text: str, source: str = "text") -> dict[str, Any]:
    """Parse TOML text, turning a syntax error into an `InputError` naming ``source``."""
    try:
        data: dict[str, Any] = tomllib.loads(text)
        return data
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML ({exc})", source=source) from None


def toml_text(data: dict[str, Any]) -> str:
    """TOML for a dict of TOML-able values (tomlkit, the package's one TOML writer, which also edits a user's file
    keeping its comments: `mrdesign.control.tune.replace_section`); NumPy scalars and arrays become Python
    numbers and lists.

    Non-finite floats are written as TOML's ``inf``, ``-inf`` and ``nan``.
    """
    import tomlkit

    return tomlkit.dumps(_plain(data))


def write_toml(path: StrPath, data: dict[str, Any]) -> Path:
    """Write ``data`` as TOML (`toml_text`) to ``path`` atomically and return the path."""
    return write_text(path, toml_text(data))


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


@contextlib.contextmanager
def atomic_path(path: StrPath) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds.

    The temporary name keeps the suffix of ``path`` so that writers that choose the format by suffix
    (matplotlib, meshio) still work.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.errno in DISK_ERRORS:
            raise InputError(
                f"cannot be written: {DISK_ERRORS[exc.errno]} (no half-written file was left); free some space "
                "and run again",
                source=str(path),
            ) from None
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path: StrPath, text: str) -> Path:
    """Write ``text`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_csv(path: StrPath, table: pd.DataFrame) -> Path:
    """Write a pandas DataFrame to ``path`` as CSV (no index) atomically and return the path."""
    return write_text(path, table.to_csv(index=False))


def write_vtu(
    path: StrPath,
    points: npt.ArrayLike,
    triangles: npt.ArrayLike,
    point_data: Mapping[str, npt.ArrayLike] | None = None,
    cell_data: Mapping[str, npt.ArrayLike] | None = None,
) -> Path:
    """Write a triangle mesh with fields to a VTU file (ParaView) through meshio, atomically.

    Parameters
    ----------
    points : ndarray
        Vertex coordinates, shape (2, n) or (3, n) [m].
    triangles : ndarray
        Vertex indices, shape (3, m).
    point_data, cell_data : dict of str to ndarray, optional
        Fields per vertex (length n) and per triangle (length m).
    """
    import meshio

    points = np.asarray(points, dtype=float)
    xyz = np.vstack([points, np.zeros((3 - points.shape[0], points.shape[1]))]).T
    mesh = meshio.Mesh(
        xyz,
        [("triangle", np.asarray(triangles).T)],
        point_data=point_data or {},
        cell_data={k: [np.asarray(v)] for k, v in (cell_data or {}).items()},
    )
    with atomic_path(path) as tmp:
        meshio.write(tmp, mesh, file_format="vtu")
    return Path(path)


def write_json(path: StrPath, data: Any) -> Path:
    """Write ``data`` as indented JSON to ``path`` atomically and return the path."""
    return write_text(path, json.dumps(data, indent=2, default=_json_default) + "\n")


def json_ready(data: Any) -> Any:
    """``data`` in JSON's own types, as `write_json` writes it and ``json.load`` reads it back (NumPy scalars
    and arrays as numbers and lists): what a checksum of a JSON file's content is taken over."""
    return json.loads(json.dumps(data, default=_json_default))


def _json_default(value: object) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


MIN_FREE_BYTES = 50 * 2**20
"""Free space an output folder needs before a command starts [bytes]: a conservative floor (a pipeline run's
outputs are about 5 MB, a machine run's table at the default output rate a few MB)."""

DISK_ERRORS = {errno.ENOSPC: "no space left on the device", errno.EDQUOT: "disk quota exceeded"}


class OutputSet:
    """A set of outputs being written into `staging` and published into `folder` by
    `output_set`.

    Attributes
    ----------
    folder : Path
        Where the outputs are published.
    staging : Path
        The hidden folder beside it that the command writes into.
    """

    def __init__(self, folder: Path, staging: Path):
        self.folder, self.staging = folder, staging

    def final(self, paths: Iterable[StrPath]) -> list[Path]:
        """The published path of each staged path (others unchanged), for messages and summaries."""
        out = []
        for p in paths:
            p = Path(p)
            try:
                out.append(self.folder / p.relative_to(self.staging))
            except ValueError:
                out.append(p)
        return out


@contextlib.contextmanager
def output_set(folder: StrPath, name: str | None = None, replace: bool = False) -> Iterator[OutputSet]:
    """Write a command's outputs as one set: yield an `OutputSet` whose ``staging`` folder (hidden, beside
    ``folder``) receives every output; when the block succeeds, move them all into ``folder`` at once (signals
    held back meanwhile), remove the files of the previous set that the new one no longer has, and write the
    manifest `MANIFEST` last. When the block fails or is interrupted (Ctrl-C, SIGTERM), the staging folder
    is removed and ``folder`` keeps its previous set untouched. Staging folders left by a killed run (its process
    gone) are removed on the next call.

    Files that no set recorded are never replaced or removed: an output whose name is taken by such a file is an
    `InputError` (nothing published), and so is a ``replace`` folder holding one. The folder is locked
    (`mrdesign.integrity.output_lock`) while the set is written; the staging folder is on the device of the
    real folder (a symbolic link followed), so the moves are renames. A full disk is an `InputError`.

    Parameters
    ----------
    folder : path
        The output folder.
    name : str, optional
        The set's name when several sets share a folder (``mrdesign fit --out my.toml`` writes the set ``my``
        beside other files): its manifest is ``.<name>.outputs.json`` instead of `MANIFEST`.
    replace : bool
        The folder belongs to the set alone (a pipeline stage's folder): it is replaced as a whole by renames.
    """
    folder = Path(folder)
    where = Path(os.path.realpath(folder))
    tag = name or where.name
    manifest = f".{name}.outputs.json" if name else MANIFEST
    (where if name else where.parent).mkdir(parents=True, exist_ok=True)
    with output_lock(where.parent if replace else where), _disk_errors(folder):
        if replace:
            refuse_foreign(where)
        _remove_stale_staging(where, tag)
        staging = Path(tempfile.mkdtemp(dir=where if name else where.parent, prefix=f".{tag}.staging-{os.getpid()}-"))
        os.chmod(staging, 0o777 & ~_umask())  # mkdtemp makes 0700; a published folder gets the usual permissions
        try:
            yield OutputSet(folder, staging)
            with _signals_held():
                if replace:
                    _replace(staging, where)
                else:
                    _publish(staging, where, manifest)
        finally:
            shutil.rmtree(staging, ignore_errors=True)


@contextlib.contextmanager
def _disk_errors(folder: StrPath) -> Iterator[None]:
    """A full disk while a set is written or moved, or a move across file systems, as an `InputError`
    naming the folder."""
    try:
        yield
    except OSError as exc:
        if exc.errno == errno.EXDEV:  # a mount point inside the folder: renames cannot cross it
            raise InputError(
                "the outputs cannot be moved into place across file systems (a mount point inside the output "
                "folder?); the previous outputs are unchanged: choose an output folder on one file system",
                source=str(folder),
            ) from None
        if exc.errno not in DISK_ERRORS:
            raise
        raise InputError(
            f"{DISK_ERRORS[exc.errno]} while writing the outputs; nothing was published and the previous outputs "
            "are unchanged: free some space and run again",
            source=str(folder),
        ) from None


def _recorded(rel: str, record: dict[str, Any] | None) -> bool:
    """Whether the file ``rel`` (relative to its folder) belongs to the recorded set."""
    if record is None:
        return False
    if record["sha256"] is not None:
        return rel in record["sha256"]
    return rel.split("/")[0] in record["files"]  # an older manifest: its top-level names cover what is below


def foreign_files(folder: StrPath, manifest: str = MANIFEST, under: str | None = None) -> list[str]:
    """Files under ``folder`` (or only under its entry ``under``) that its set's manifest does not record: a
    user's files, which no command may replace or remove. A folder without a readable manifest holds only
    foreign files; the manifest itself and mrdesign's hidden working files are not counted."""
    folder = Path(folder)
    if not folder.exists():
        return []
    if not folder.is_dir():
        return [folder.name]
    record = read_manifest(folder, manifest)
    root = folder / under if under else folder
    if not root.is_dir() or root.is_symlink():
        rel = root.relative_to(folder).as_posix()
        return [] if _recorded(rel, record) else [rel]
    prefix = f"{under}/" if under else ""
    return [
        prefix + rel
        for rel in tree_files(root)
        if not _own(prefix + rel, manifest) and not _recorded(prefix + rel, record)
    ]


def recorded_in(folder: StrPath, path: StrPath, manifest: str = MANIFEST) -> bool:
    """Whether the file ``path`` lies in ``folder`` and the set with the manifest ``manifest`` there records it: an
    output that the next set written there replaces or removes."""
    folder, path = Path(os.path.realpath(folder)), Path(os.path.realpath(path))
    if not path.is_relative_to(folder):
        return False
    return _recorded(path.relative_to(folder).as_posix(), read_manifest(folder, manifest))


def _own(rel: str, manifest: str) -> bool:
    """mrdesign's own bookkeeping in an output folder: the manifest, the lock, staging and old folders."""
    top = rel.split("/")[0]
    return rel in (manifest, LOCK) or top.startswith(".") and (".staging-" in top or ".old-" in top)


def refuse_foreign(folder: StrPath, manifest: str = MANIFEST, under: str | None = None, option: str = "--out") -> None:
    """An `InputError` naming ``folder`` and its first foreign files (`foreign_files`), if any."""
    found = foreign_files(folder, manifest, under)
    if found:
        where = Path(folder) / under if under else Path(folder)
        shown = ", ".join(found[:3]) + (f" and {len(found) - 3} more" if len(found) > 3 else "")
        raise InputError(
            f"{where} exists and holds files mrdesign did not write ({shown}); it would be replaced: move it away "
            "or choose another output folder",
            source="command line",
            field=option,
        )


def _record(folder: Path) -> dict[str, Any]:
    """The manifest of the set staged in ``folder``: its top-level names and the checksum of every file."""
    return {"files": sorted(p.name for p in folder.iterdir()), "sha256": tree_checksums(folder), "complete": True}


def _replace(staging: Path, folder: Path) -> None:
    """Put a whole staged folder in place of ``folder`` (renames only; the old one removed after)."""
    write_json(staging / MANIFEST, _record(staging))
    old = None
    if folder.exists():
        old = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.old-"))
        os.replace(folder, old / folder.name)
    os.replace(staging, folder)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _publish(staging: Path, folder: Path, manifest: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    previous = read_manifest(folder, manifest)
    record = _record(staging)
    names = record["files"]
    for name in names:  # before anything moves: a user's file in the way stops the publication
        if (folder / name).exists() or (folder / name).is_symlink():
            refuse_foreign(folder, manifest, under=name)
    # while the set changes, its manifest records the old and the new files (a crash leaves none of them foreign)
    old_files, old_sums = (previous["files"], previous["sha256"] or {}) if previous else ([], {})
    interim = {"files": sorted({*names, *old_files}), "sha256": {**old_sums, **record["sha256"]}, "complete": False}
    write_json(folder / manifest, interim)
    for name in names:
        target = folder / name
        if target.is_dir() and not target.is_symlink():
            old = Path(tempfile.mkdtemp(dir=folder, prefix=f".{name}.old-"))
            os.replace(target, old / name)
            os.replace(staging / name, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging / name, target)
    if previous is not None:
        _remove_stale(folder, previous, set(names))
    write_json(folder / manifest, record)  # renames keep the bytes: the staged checksums are the published ones


def _remove_stale(folder: Path, previous: dict[str, Any], kept: set[str]) -> None:
    """Remove the files of the previous set that the new one does not have, each only if its bytes are still the
    recorded ones (a manifest cannot make a command delete a file it did not write, nor one edited since)."""
    sums = previous["sha256"] or {}
    for rel, digest in sorted(sums.items()):
        parts = Path(str(rel)).parts
        if not parts or parts[0] in kept or ".." in parts or Path(str(rel)).is_absolute():
            continue
        path = folder / rel
        with contextlib.suppress(OSError):
            if path.is_file() and not path.is_symlink() and Path(os.path.realpath(path)).parent.is_relative_to(folder):
                if file_sha256(path) == digest:
                    path.unlink()
    for name in {Path(str(r)).parts[0] for r in sums} - kept:  # folders the removals left empty
        path = folder / name
        if path.is_dir() and not path.is_symlink():
            for sub in sorted((p for p in path.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts)):
                with contextlib.suppress(OSError):
                    sub.rmdir()
            with contextlib.suppress(OSError):
                path.rmdir()


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back while a set is moved into place (main thread only); they arrive after."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _remove_stale_staging(folder: Path, tag: str) -> None:
    """Remove the staging folders of a set whose process is gone (a run killed with SIGKILL)."""
    for path in [*folder.parent.glob(f".{tag}.staging-*"), *folder.glob(f".{tag}.staging-*")]:
        pid = path.name[len(f".{tag}.staging-") :].split("-")[0]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(path, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
