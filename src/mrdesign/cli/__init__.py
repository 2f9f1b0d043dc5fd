"""The ``mrdesign`` command line: ``main(argv) -> exit code``, one module per subcommand."""

from __future__ import annotations

import argparse
import importlib
import re
import signal
import sys

from .. import __version__
from ..errors import ConvergenceError, InputError, MrDesignError

SUBCOMMANDS = ("fem", "map", "machine", "fit", "tune", "run", "sweep", "optimize")
"""One module per subcommand, each with add_parser(sub) and run(args) -> exit code. A module is imported only
when its subcommand is parsed (all of them for ``--help`` or a bad command), so a command does not pay for
the numerical libraries of the others."""

EXIT_INPUT, EXIT_CONVERGENCE, EXIT_INTERRUPTED = 2, 3, 130


def subcommand(name: str):
    """The module of the subcommand ``name`` (imported now)."""
    return importlib.import_module(f".{name}", __name__)


def build_parser(only=None) -> argparse.ArgumentParser:
    """The argument parser with every subcommand, or only with the subcommand ``only``."""
    parser = argparse.ArgumentParser(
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


def main(argv=None) -> int:
    """Run the command line; return 0 on success, 2 on bad input, 3 if a solver did not converge."""
    parser = build_parser(only=_command_in(argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    previous = _terminate_as_interrupt()
    try:
        return subcommand(args.command).run(args)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: atomic writers have removed their temporary files
        print(
            f"mrdesign {args.command}: interrupted; outputs already written are complete, the rest not written",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    except ConvergenceError as exc:
        print(f"mrdesign {args.command}: solver did not converge: {exc}", file=sys.stderr)
        return EXIT_CONVERGENCE
    except InputError as exc:
        print(f"mrdesign {args.command}: error: {_as_option(exc, parser, args.command)}", file=sys.stderr)
        return EXIT_INPUT
    except MrDesignError as exc:
        print(f"mrdesign {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _as_option(exc: InputError, parser, command: str) -> InputError:
    """A library error about a call argument (no file, field ``duration``) as the option that gave it
    (``command line: --duration``); any other error as it is."""
    if exc.source is not None or not exc.field:
        return exc
    option = "--" + str(exc.field).replace("_", "-")
    if not re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", parser.commands[command].format_help()):
        return exc  # not one of the command's options
    return InputError(exc.message, source="command line", field=option)


def _terminate_as_interrupt():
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
