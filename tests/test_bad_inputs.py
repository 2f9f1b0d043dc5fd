"""The fast part of ``benchmarks/bad_inputs.py`` (issue 13): every hostile input refused before any work is a
clear error — exit 2, one message naming the input — and never a traceback or a result; a case whose right
answer is a result (``expect="ok"``) gives exit 0; and no case does the harm its check looks for."""

import os
import sys
from pathlib import Path

import pytest

from mrdesign.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bad_inputs import cases  # noqa: E402

CASES = [c for c in cases() if c.fast]


@pytest.mark.parametrize("case", CASES, ids=[f"{c.category}: {c.name}" for c in CASES])
def test_a_bad_input_is_a_clear_error(case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = case.materialise(tmp_path)
    code = main(argv)  # an exception escaping main would be a traceback for the user
    err = capsys.readouterr().err
    harm = case.check(tmp_path, code, err) if case.check else None
    assert harm is None, harm
    if case.expect == "ok":
        assert code == 0, f"exit {code}: {err[-500:]}"
    else:
        assert code == 2, f"exit {code}: {err[-500:]}"
        assert "error" in err
    assert "Traceback" not in err
    assert len(err) < 4000  # a message, not a dump
    assert not [p for p in Path(tmp_path).rglob(".*staging*")]  # nothing hidden left behind
    assert os.getcwd() == str(tmp_path)
