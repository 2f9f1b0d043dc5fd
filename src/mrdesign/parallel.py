"""One process pool for the package: work items run ``jobs`` at a time in worker processes that end with this one.

`map_in_processes` is the only place that starts worker processes (the machine comparison's cases, the
comparison figures). It is built on `multiprocessing.Pool` and guarantees three things:

* **Workers die with their parent.** Each worker watches `multiprocessing.parent_process` ``.sentinel`` (a pipe
  the parent holds open; it becomes readable when the parent ends, whatever ended it, SIGKILL included) and exits
  at once. Ctrl-C and SIGTERM reach the parent, which terminates the pool when it leaves `map_in_processes`: the
  workers ignore SIGINT and take SIGTERM's default action (a forked worker would otherwise inherit the command
  line's handler, which turns it into an exception inside the task).
* **Progress from the workers.** A task calls `report` ``(value)``; the parent receives ``on_report(index,
  value)`` (``index`` of the item) in its own thread while it waits, so a progress bar is drawn in one place.
* **One code path for one or many jobs.** With ``jobs <= 1`` the items run here, in order, and `report` and
  `shared` behave the same, so a caller writes its task once.

`shared` gives the tasks an object handed over once per worker (inherited without a copy by a forked worker)
instead of pickling it with every item.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import signal
import threading
from collections.abc import Callable, Iterable
from queue import Empty
from typing import Any

_STATE: dict[str, Any] = {}  # in a worker (or during a serial map): the shared object, the report queue, the index


def report(value) -> None:
    """From a task run by `map_in_processes`: send ``value`` (picklable) to the parent's ``on_report``; nothing
    when the map has no ``on_report``."""
    queue, index = _STATE.get("queue"), _STATE.get("index")
    if queue is not None:
        queue.put((index, value))
    elif _STATE.get("on_report") is not None:
        _STATE["on_report"](index, value)


def shared():
    """From a task run by `map_in_processes`: the ``share`` object of the map (None if none was given)."""
    return _STATE.get("share")


def can_fork() -> bool:
    """Whether this platform starts processes by forking (Linux, macOS): a forked worker inherits ``share``
    without a copy."""
    return "fork" in multiprocessing.get_all_start_methods()


def map_in_processes(
    function: Callable,
    items: Iterable,
    jobs: int = 2,
    *,
    on_report: Callable[[int, Any], None] | None = None,
    share=None,
    start_method: str | None = None,
) -> list:
    """``[function(item) for item in items]``, ``jobs`` items at a time in worker processes.

    Parameters
    ----------
    function : callable
        A module-level function (workers receive it pickled) of one item; it may call `report` and `shared`.
    items : iterable
        The work items (each pickled to its worker).
    jobs : int
        Worker processes; ``<= 1`` (or a single item) runs the items in this process, in order.
    on_report : callable, optional
        ``on_report(index, value)``, called in this process for each ``report(value)`` of the task of item
        ``index``.
    share : object, optional
        What `shared` returns in the tasks: given to each worker once (inherited when forked).
    start_method : str, optional
        ``"fork"``, ``"spawn"`` or ``"forkserver"`` (default: the platform's).

    Returns
    -------
    list
        The results in the order of ``items``. A task's exception is raised here after the other workers are
        terminated; leaving early (an exception, Ctrl-C) terminates every worker.
    """
    items = list(items)
    if jobs <= 1 or len(items) <= 1:
        return _serial(function, items, on_report, share)
    context = multiprocessing.get_context(start_method)
    queue = context.Queue() if on_report is not None else None
    with context.Pool(min(jobs, len(items)), _start_worker, (queue, share)) as pool:
        pending = pool.map_async(_indexed, [(function, i, item) for i, item in enumerate(items)], chunksize=1)
        while not pending.ready():
            if queue is None or on_report is None:  # no reports asked for (queue is None exactly then)
                pending.wait(0.2)
                continue
            try:
                index, value = queue.get(timeout=0.2)
            except Empty:
                continue
            on_report(index, value)
        results = pending.get()  # the first task's exception, if any; leaving the block terminates the workers
    if queue is not None and on_report is not None:  # reports sent just before the last task ended
        while True:
            try:
                index, value = queue.get_nowait()
            except Empty:
                break
            on_report(index, value)
    return results


def _serial(function, items, on_report, share) -> list:
    saved = dict(_STATE)
    _STATE.update(queue=None, on_report=on_report, share=share)
    try:
        results = []
        for index, item in enumerate(items):
            _STATE["index"] = index
            results.append(function(item))
        return results
    finally:
        _STATE.clear()
        _STATE.update(saved)


def _indexed(job):
    function, index, item = job
    _STATE["index"] = index
    return function(item)


def _start_worker(queue, share) -> None:
    """Initializer of a worker: signals as in the module docstring, the watch on the parent, the shared state."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _STATE.update(queue=queue, share=share, on_report=None)
    parent = multiprocessing.parent_process()
    assert parent is not None  # a pool's worker
    sentinel = parent.sentinel  # readable at once if the parent has already gone

    def watch():
        multiprocessing.connection.wait([sentinel])
        os._exit(1)

    threading.Thread(target=watch, name="end-with-parent", daemon=True).start()


__all__ = ["can_fork", "map_in_processes", "report", "shared"]
