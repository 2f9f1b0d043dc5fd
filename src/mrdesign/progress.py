"""One progress interface for every long step: notes and counted tasks with an ETA.

Library functions take ``progress=None`` and call `as_progress` on it, then report through two methods:

* ``progress.note(message)`` — one line of news ("FEM table from the cache", "3 Dask workers connected");
* ``with progress.task(description, total, unit) as task: ... task.advance(k)`` — counted work (machine time
  simulated [s], fit levels, sweep points) that the console shows with its rate and time remaining.

The command line passes a `ConsoleProgress` (a `rich <https://rich.readthedocs.io>`_ bar on a terminal,
throttled plain lines with an ETA on a pipe or a CI log), ``--quiet`` and ``--json`` pass nothing. A plain callable
``f(message)`` is still accepted and receives the notes and a line per task at start, every 10 % and at the end.
A progress object is itself such a callable (calling it notes the message), so code written for callbacks keeps
working when given one. ``rich`` is imported only when a console progress on a terminal is made, so importing
this module costs nothing.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any, Protocol, TextIO, runtime_checkable

log = logging.getLogger("mrdesign.progress")


class Task(Protocol):
    """A counted piece of work (see `Progress.task`)."""

    def advance(self, amount: float = 1.0) -> None:
        """Count ``amount`` more units done."""

    def update(self, completed: float) -> None:
        """Set the units done so far."""


@runtime_checkable
class Progress(Protocol):
    """Where long work reports (see the module docstring)."""

    def note(self, message: str) -> None:
        """One line of news."""

    def task(
        self, description: str, total: float | None = None, unit: str = ""
    ) -> contextlib.AbstractContextManager[Task]:
        """A context manager yielding a `Task`; ``total`` in ``unit`` (None: unknown)."""


class _Count:
    """A task's counter; subclasses are told of every change through `_changed`."""

    def __init__(self, description: str, total: float | None, unit: str):
        self.description, self.total, self.unit = description, total, unit
        self.completed = 0.0
        self.start = time.monotonic()

    def advance(self, amount: float = 1.0) -> None:
        self.update(self.completed + amount)

    def update(self, completed: float) -> None:
        self.completed = float(completed)
        self._changed()

    def _changed(self) -> None:
        pass

    def fraction(self) -> float | None:
        return min(self.completed / self.total, 1.0) if self.total else None

    def line(self, final: bool = False) -> str:
        """``description: 12/40 s (30 %), 4.1 s elapsed, about 9.6 s left``."""
        elapsed = time.monotonic() - self.start
        unit = f" {self.unit}" if self.unit else ""
        if self.total is None:  # one piece of work of unknown length: what it counted, if anything, and the time
            return (
                f"{self.description}: " + (f"{self.completed:g}{unit}, " if self.completed else "") + f"{elapsed:.1f} s"
            )
        frac = self.fraction() or 0.0
        if self.unit == "%" and self.total == 100:  # a task counted in per cent: the per cent alone
            text = f"{self.description}: {100 * frac:.0f} %, {elapsed:.1f} s"
        else:
            done, total = (f"{x:.0f}" if float(x).is_integer() else f"{x:.3g}" for x in (self.completed, self.total))
            text = f"{self.description}: {done}/{total}{unit} ({100 * frac:.0f} %), {elapsed:.1f} s"
        if final:
            return text
        if 0.0 < frac < 1.0:
            text += f", about {elapsed * (1 - frac) / frac:.0f} s left"
        return text


class _Callable:
    """A progress is also a legacy ``progress(message)`` callback: calling it notes the message (so code that
    still calls its callback, or passes it to a library function that does, keeps working)."""

    def __call__(self: Progress, message: str) -> None:  # a mixin of progresses: each has its own note
        self.note(message)


class Silent(_Callable):
    """Reports nothing (``--quiet``, ``--json``, library calls without a progress); notes go to the logger."""

    def note(self, message: str) -> None:
        log.info(message)

    @contextlib.contextmanager
    def task(self, description: str, total: float | None = None, unit: str = "") -> Iterator[_Count]:
        yield _Count(description, total, unit)


class _LineTask(_Count):
    """A task reported as lines: at start, at every ``step`` of the total (or ``interval_s``) and at the end."""

    def __init__(
        self,
        emit: Callable[[str], None],
        description: str,
        total: float | None,
        unit: str,
        step: float = 0.1,
        interval_s: float = 10.0,
    ):
        super().__init__(description, total, unit)
        self.emit, self.step, self.interval_s = emit, step, interval_s
        self._last_fraction, self._last_time = 0.0, self.start

    def _changed(self) -> None:
        now, frac = time.monotonic(), self.fraction()
        if (frac is not None and frac - self._last_fraction >= self.step and frac < 1.0) or (
            now - self._last_time >= self.interval_s
        ):
            self._last_fraction, self._last_time = frac or 0.0, now
            self.emit(self.line())


class LineProgress(_Callable):
    """Notes and task lines through a callable ``emit(line)`` (a legacy ``progress(message)`` callback, a pipe)."""

    def __init__(self, emit: Callable[[str], None]):
        self.emit = emit

    def note(self, message: str) -> None:
        log.info(message)
        self.emit(message)

    @contextlib.contextmanager
    def task(self, description: str, total: float | None = None, unit: str = "") -> Iterator[_LineTask]:
        task = _LineTask(self.emit, description, total, unit)
        self.emit(f"{description} ...")
        yield task
        self.emit(task.line(final=True))


class _RichTask(_Count):
    def __init__(self, bar: Any, task_id: Any, description: str, total: float | None, unit: str):
        super().__init__(description, total, unit)
        self.bar, self.task_id = bar, task_id

    def _changed(self) -> None:
        self.bar.update(self.task_id, completed=self.completed)


class ConsoleProgress(_Callable):
    """What the command line shows on stderr: a rich bar with the time remaining on a terminal, plain
    indented lines (start, every 10 %, end, each with its ETA) when stderr is a pipe or a log."""

    def __init__(self, stream: TextIO | None = None):
        self.stream = stream or sys.stderr
        self._lines = LineProgress(lambda text: print(f"  {text}", file=self.stream, flush=True))
        self._console = None
        self._bar: Any = None  # the live rich display while a task runs (a nested task is a second line in it)
        if self.stream.isatty():
            from rich.console import Console

            self._console = Console(file=self.stream)

    def note(self, message: str) -> None:
        if self._console is None:
            self._lines.note(message)
        else:
            log.info(message)
            self._console.print(f"  {message}", highlight=False, markup=False)

    @contextlib.contextmanager
    def task(self, description: str, total: float | None = None, unit: str = "") -> Iterator[_Count]:
        if self._console is None:
            with self._lines.task(description, total, unit) as task:
                yield task
            return
        if self._bar is not None:  # rich allows one live display: a task inside another gets a line in it
            task_id = self._bar.add_task(description, total=total)
            try:
                yield _RichTask(self._bar, task_id, description, total, unit)
            finally:
                self._bar.remove_task(task_id)
            return
        from rich import progress as rp

        columns = [
            rp.TextColumn("  {task.description}"),
            rp.BarColumn(),
            rp.TaskProgressColumn(),
            rp.TimeElapsedColumn(),
            rp.TextColumn("left"),
            rp.TimeRemainingColumn(),
        ]
        with rp.Progress(*columns, console=self._console, transient=False) as bar:
            self._bar = bar
            try:
                task_id = bar.add_task(description, total=total)
                yield _RichTask(bar, task_id, description, total, unit)
            finally:
                self._bar = None


def as_progress(progress: Progress | Callable[[str], None] | None) -> Progress:
    """The `Progress` behind a ``progress=`` argument: itself, a callable's `LineProgress`, or
    `Silent` for None."""
    if progress is None:
        return Silent()
    if isinstance(progress, Progress):
        return progress
    if callable(progress):
        return LineProgress(progress)
    raise TypeError(f"progress must be a Progress, a callable or None, got {progress!r}")
