"""The ``mrdesign`` command line: ``main(argv) -> exit code``, one module per subcommand.

Building the parsers imports no numerical package (each subcommand module imports its library in ``run``;
the values its help shows come from `.constants`), so ``--help`` and ``--version`` answer at once.

Errors print one line on stderr; under ``--json`` stdout also receives one JSON object instead of the summary,
``{"error": {"kind", "message", "field", "source", "problems", "exit_code", "command", ...}}`` (see
`error_record`), so that stdout under ``--json`` is always exactly one JSON document. Exit codes: 0 done,
2 bad input or usage, 3 a solver did not converge, 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
import signal
import sys
from typing import Any

from .. import __version__
from ..errors import ConvergenceError, InputError, MrDesignError

SUBCOMMANDS = ("fem", "map", "machine", "fit", "tune", "run", "sweep", "optimize")
"""One module per subcommand, each with add_parser(sub) and run(args) -> exit code. A module is imported only
when its subcommand is parsed (all of them for ``--help`` or a bad command, which stays light: a module imports
its numerical libraries in ``run``)."""

EXIT_INPUT, EXIT_CONVERGENCE, EXIT_INTERRUPTED = 2, 3, 130


class UsageError(MrDesignError):
    """A command line argparse refused (unknown option, missing argument, bad choice); ``field`` is the option
    it names, if any."""

    def __init__(self, message: str, parser: argparse.ArgumentParser):
        self.message, self.parser = message, parser
        match = (
            re.match(r"argument ([^:\s]+)", message)
            or re.search(r"required: (\S+?)(?:,|$)", message)
            or re.search(r"unrecognized arguments: (\S+)", message)
        )
        self.field = match.group(1).split("/")[0] if match else None
        super().__init__(message)


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors raise `UsageError` (so ``main`` can report them under
    ``--json`` too) instead of printing and exiting."""

    commands: dict[str, argparse.ArgumentParser]  # name -> its parser (set by build_parser)

    def error(self, message):
        raise UsageError(message, self)


def subcommand(name: str):
    """The module of the subcommand ``name`` (imported now)."""
    return importlib.import_module(f".{name}", __name__)


def build_parser(only: str | None = None) -> Parser:
    """The argument parser with every subcommand, or only with the subcommand ``only``."""
    parser = Parser(
        prog="mrdesign", description="MR-damper design from the piston drawing to the vibration it removes."
    )
    parser.add_argument("--version", action="version", version=f"mrdesign {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parser.commands = {}  # name -> its parser (argparse keeps them only in private attributes)
    for name in SUBCOMMANDS:
        if only is None or name == only:
            parser.commands[name] = subcommand(name).add_parser(sub)
    return parser


def _command_in(argv) -> str | None:
    """The subcommand named by ``argv`` if its first word is one (options before it: None, parse them all)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    return argv[0] if argv and argv[0] in SUBCOMMANDS else None


def error_record(exc: BaseException, exit_code: int, command: str | None) -> dict:
    """The JSON object printed on stdout for an error under ``--json``.

    ``kind`` is ``usage`` (the command line did not parse), ``input`` (a bad value or file: ``field`` and
    ``source`` name it, ``problems`` lists every ``{field, message}`` found at once), ``convergence`` (with the
    solver's ``residual_history``) or ``interrupted``; ``message`` is the line printed on stderr without the
    ``mrdesign <command>:`` prefix.
    """
    record: dict[str, Any] = {"kind": "error", "message": str(exc), "field": None, "source": None, "problems": []}
    if isinstance(exc, UsageError):
        record.update(
            kind="usage",
            message=exc.message,
            field=exc.field,
            source="command line",
            problems=[{"field": exc.field, "message": exc.message}],
        )
    elif isinstance(exc, InputError):
        record.update(
            kind="input",
            message=exc.message,
            field=None if exc.field is None else str(exc.field),
            source=exc.source,
            problems=[{"field": None if f is None else str(f), "message": m} for f, m in exc.problems],
        )
    elif isinstance(exc, ConvergenceError):
        record.update(kind="convergence", residual_history=[float(r) for r in exc.history])
    elif isinstance(exc, KeyboardInterrupt):
        record.update(kind="interrupted", message="interrupted; outputs already written are complete")
    record.update(exit_code=exit_code, command=command)
    return {"error": record}


def main(argv=None) -> int:
    """Run the command line; return 0 on success, 2 on bad input, 3 if a solver did not converge, 130 if
    interrupted. Under ``--json`` an error is also printed on stdout as `error_record`."""
    argv = sys.argv[1:] if argv is None else list(argv)
    command = _command_in(argv)
    as_json = "--json" in argv[: argv.index("--")] if "--" in argv else "--json" in argv
    try:
        parser = build_parser(only=command)
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help or --version (0)
        return int(exc.code or 0)
    except UsageError as exc:
        exc.parser.print_usage(sys.stderr)
        print(f"{exc.parser.prog}: error: {exc.message}", file=sys.stderr)
        return _report_json(exc, EXIT_INPUT, command) if as_json else EXIT_INPUT
    as_json = bool(getattr(args, "json", False))
    previous = terminate_as_interrupt()
    try:
        return subcommand(args.command).run(args)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: atomic writers have removed their temporary files
        print(
            f"mrdesign {args.command}: interrupted; outputs already written are complete, the rest not written",
            file=sys.stderr,
        )
        return _report_json(exc, EXIT_INTERRUPTED, args.command) if as_json else EXIT_INTERRUPTED
    except ConvergenceError as exc:
        print(f"mrdesign {args.command}: solver did not converge: {exc}", file=sys.stderr)
        return _report_json(exc, EXIT_CONVERGENCE, args.command) if as_json else EXIT_CONVERGENCE
    except InputError as exc:
        exc = _as_option(exc, parser, args.command)
        print(f"mrdesign {args.command}: error: {exc}", file=sys.stderr)
        return _report_json(exc, EXIT_INPUT, args.command) if as_json else EXIT_INPUT
    except MrDesignError as exc:
        print(f"mrdesign {args.command}: error: {exc}", file=sys.stderr)
        return _report_json(exc, EXIT_INPUT, args.command) if as_json else EXIT_INPUT
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _report_json(exc: BaseException, exit_code: int, command: str | None) -> int:
    """Print the error record of ``exc`` on stdout; return ``exit_code``."""
    print(json.dumps(error_record(exc, exit_code, command), indent=2, default=str), flush=True)
    return exit_code


def _as_option(exc: InputError, parser, command: str) -> InputError:
    """A library error about a call argument (no file, field ``duration``) as the option that gave it
    (``command line: --duration``); any other error as it is."""
    if exc.source is not None or not exc.field:
        return exc
    option = "--" + str(exc.field).replace("_", "-")
    if not re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", parser.commands[command].format_help()):
        return exc  # not one of the command's options
    return InputError(exc.message, source="command line", field=option)


def terminate_as_interrupt():
    """Make SIGTERM raise KeyboardInterrupt (so ``finally`` blocks and atomic writers clean up) while a
    command runs in the main thread; returns the previous handler (None if it could not be set)."""

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread (e.g. called from a worker)
        return None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
