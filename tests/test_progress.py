"""The one progress interface (mrdesign.progress): notes, counted tasks with an ETA, legacy callables."""

import io

import pytest

from mrdesign.progress import ConsoleProgress, LineProgress, Progress, Silent, as_progress


def test_as_progress_wraps_callables_and_none():
    lines = []
    assert isinstance(as_progress(None), Silent)
    wrapped = as_progress(lines.append)
    assert isinstance(wrapped, LineProgress) and isinstance(wrapped, Progress)
    assert as_progress(wrapped) is wrapped
    wrapped.note("FEM table from the cache")
    assert lines == ["FEM table from the cache"]
    with pytest.raises(TypeError, match="progress must be"):
        as_progress(42)


def test_line_task_reports_start_tenths_and_end_with_eta():
    lines = []
    with LineProgress(lines.append).task("machine off", total=10.0, unit="s") as task:
        for _ in range(10):
            task.advance(1.0)
    assert lines[0] == "machine off ..."
    assert lines[-1].startswith("machine off: 10/10 s (100 %)")
    middle = lines[1:-1]
    assert 5 <= len(middle) <= 9  # one line per tenth, not per call
    assert all("left" in line for line in middle)


def test_console_progress_on_a_pipe_prints_plain_lines():
    stream = io.StringIO()  # not a terminal: no rich live display, no escape codes
    progress = ConsoleProgress(stream)
    progress.note("3 Dask workers connected")
    with progress.task("sweep points", total=4) as task:
        task.update(4)
    text = stream.getvalue()
    assert "\x1b[" not in text
    assert "  3 Dask workers connected\n" in text
    assert "  sweep points: 4/4 (100 %)" in text


def test_silent_reports_nothing(capsys):
    with Silent().task("fit", total=3) as task:
        task.advance()
    Silent().note("hidden")
    assert capsys.readouterr() == ("", "")


def test_a_per_cent_task_shows_its_per_cent_and_counts_show_no_float_noise():
    lines = []
    progress = LineProgress(lines.append)
    with progress.task("transient to 100 ms (log time)", total=100.0, unit="%") as task:
        task.update(50.123456)
    assert lines[1].startswith("transient to 100 ms (log time): 50 %,") and "left" in lines[1]
    with progress.task("points", total=3, unit="points") as task:
        task.advance(1.0)
    assert lines[-2].startswith("points: 1/3 points (33 %)")


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_task_inside_another_on_a_terminal_is_a_second_bar_not_an_error():
    stream = _Terminal()  # rich allows one live display at a time: the inner task must join the outer one
    progress = ConsoleProgress(stream)
    with progress.task("sweep", total=2) as outer:
        with progress.task("FEM", total=3) as inner:
            inner.advance(3)
        outer.advance(2)
    with progress.task("again", total=1) as task:  # the live display was released
        task.advance()
    assert "sweep" in stream.getvalue() and "FEM" in stream.getvalue() and "again" in stream.getvalue()


def test_a_progress_is_also_a_legacy_callback():
    lines = []
    for progress in (LineProgress(lines.append), ConsoleProgress(io.StringIO()), Silent()):
        progress("a message")  # code written for progress(message) callbacks keeps working
    assert lines == ["a message"]


def test_machine_kernels_cached_reads_the_kernel_folder(tmp_path, monkeypatch):
    from mrdesign.machine import kernels_cached

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not kernels_cached()  # an empty folder: the first run compiles
    (tmp_path / "machine_x").mkdir()
    (tmp_path / "machine_x" / "integrator.integrate_interval-67.py311.nbi").write_bytes(b"")
    assert kernels_cached()


def test_pooled_machine_runs_say_first_that_the_workers_compile(monkeypatch):
    """Without compiled kernels on disk the pooled comparison's first progress line would come only after every
    worker compiled (~2 min): a note says so at once."""
    import mrdesign.machine
    from mrdesign.control.compare import Case, run_cases

    monkeypatch.setattr(mrdesign.machine, "kernels_cached", lambda: False)
    lines = []
    run_cases([Case("off", duration_s=0.2), Case("on", duration_s=0.2)], jobs=2, progress=LineProgress(lines.append))
    assert "compile" in lines[0] and lines[1].startswith("machine: off, on")
