"""Command-line options checked by the library's own specifications, before any work starts.

The library validates the values of its functions under their parameter names (``duration_s``,
``output_rate_Hz``; no source, see :func:`mrdesign.schema.check_values`) and never names a command-line flag;
:func:`as_options` turns such an error, with all its problems, into one about the options that carried the
values (``mrdesign.cli.main`` maps a single one whose name is an option's).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from ..errors import InputError
from ..io import check_output_folder
from ..schema import Problems


@contextlib.contextmanager
def as_options(flags: dict):
    """Re-raise a library error about arguments as one about options: ``flags`` maps a parameter name to its
    option (``{"duration_s": "--duration"}``); an unmapped name becomes ``--name-with-dashes``."""
    try:
        yield
    except InputError as exc:
        if exc.source is not None:  # a file's error, not the arguments'
            raise
        problems = Problems("command line")
        for field, message in exc.problems:
            problems.add(flags.get(field) or "--" + str(field).replace("_", "-"), message)
        problems.raise_if_any()


def check_outputs(folders=(), files=()) -> None:
    """Check up front that each ``(path, option)`` folder, and the folder of each ``(path, option)`` file, can
    be written (created if missing); ``None`` paths are skipped."""
    for path, option in folders:
        if path is not None:
            check_output_folder(path, option)
    for path, option in files:
        if path is not None:
            path = Path(path)
            if path.is_dir():
                raise InputError(f"{path} is a folder: give a file name", source="command line", field=option)
            check_output_folder(path.parent, option)
