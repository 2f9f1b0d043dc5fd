"""Command-line options checked by the library's own specifications, before any work starts.

The library validates the values of its functions under their parameter names (``duration_s``,
``output_rate_Hz``; no source, see `mrdesign.schema.check_values`) and never names a command-line flag;
`as_options` turns such an error, with all its problems, into one about the options that carried the
values (``mrdesign.cli.main`` maps a single one whose name is an option's).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from ..errors import InputError


@contextlib.contextmanager
def as_options(flags: dict):
    """Re-raise a library error about arguments as one about options: ``flags`` maps a parameter name to its
    option (``{"duration_s": "--duration"}``); an unmapped name becomes ``--name-with-dashes``."""
    try:
        yield
    except InputError as exc:
        if exc.source is not None:  # a file's error, not the arguments'
            raise
        from ..schema import Problems

        problems = Problems("command line")
        for field, message in exc.problems:
            problems.add(flags.get(field) or "--" + str(field).replace("_", "-"), message)
        problems.raise_if_any()


INPUT_OPTIONS = ("geometry", "machine", "damper", "gains", "data")
"""The options that name a command's input files (those of them a command has)."""


def input_files(args) -> list:
    """``[(file, option)]`` of the input files named by options on a command line (`INPUT_OPTIONS`)."""
    return [
        (getattr(args, name), f"--{name}")
        for name in INPUT_OPTIONS
        if isinstance(getattr(args, name, None), str) and Path(getattr(args, name)).is_file()
    ]


def check_outputs(folders=(), files=(), inputs=()) -> None:
    """Check up front that each ``(path, option)`` folder, and the folder of each ``(path, option)`` file, can
    be written (created if missing), and that no output would overwrite one of the ``(path, option)`` input
    files: an output file that is an input, or an input that the command's previous set in that folder recorded
    (the new set replaces or removes it); and that an output file does not replace a file of the user's. ``None``
    paths are skipped."""
    from ..io import MANIFEST, check_output_folder, recorded_in

    folders = [(p, o) for p, o in folders if p is not None]
    files = [(Path(p), o) for p, o in files if p is not None]
    for path, option in folders:
        check_output_folder(path, option)
    for path, option in files:
        if path.is_dir():
            raise InputError(f"{path} is a folder: give a file name", source="command line", field=option)
        check_output_folder(path.parent, option)
    for path, given in inputs:
        for out, option in files:
            if out.exists() and out.samefile(path):
                raise InputError(
                    f"{out} is the input file given as {given}: the output would overwrite it; choose another name",
                    source="command line",
                    field=option,
                )
        sets = [(p, MANIFEST, o) for p, o in folders] + [(f.parent, f".{f.stem}.outputs.json", o) for f, o in files]
        for out, manifest, option in sets:
            if recorded_in(out, path, manifest):
                raise InputError(
                    f"the input file {path} ({given}) is an output of an earlier command in {out}, which this "
                    "command replaces: copy it elsewhere first or choose another output folder",
                    source="command line",
                    field=option,
                )
    for out, option in files:  # the output file's name is known: a user's file of that name is refused now
        if (out.exists() or out.is_symlink()) and not recorded_in(out.parent, out, f".{out.stem}.outputs.json"):
            raise InputError(
                f"{out} exists and was not written by mrdesign; it would be replaced: move it away or choose "
                "another name",
                source="command line",
                field=option,
            )


def output_file(text, name: str) -> Path:
    """Where a command whose main output is one TOML file writes it: ``--out`` is the output folder, as for every
    command, and the file is ``name`` inside it; a path ending in ``.toml`` names the file itself (the other
    outputs go beside it). A new path with another suffix is refused."""
    path = Path(text)
    if path.suffix == ".toml":
        return path
    if path.suffix and not path.is_dir():  # "gains.txt" is a mistyped file name more likely than a new folder
        raise InputError(f"must be a folder or a .toml file, got {str(text)!r}", source="command line", field="--out")
    return path / name


def add_quiet_option(p) -> None:
    """``--quiet``, the same on every command that reports progress."""
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr (the summary is still printed)")


def progress_printer(args):
    """The progress of a command (`mrdesign.progress.ConsoleProgress` on stderr: a bar with the time left
    on a terminal, indented lines with an ETA on a pipe), or None with --quiet or --json (whose stdout is the
    summary alone)."""
    if getattr(args, "json", False) or getattr(args, "quiet", False):
        return None
    from ..progress import ConsoleProgress

    return ConsoleProgress()
