"""Atomic output writing: a failure while writing leaves the earlier file as it was."""

import pytest

from mrdesign.io import atomic_path, write_json


def test_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "fem.json"
    write_json(target, {"value": 1})
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text('{"value": 2, "trunc')
            raise RuntimeError("disk full halfway")
    assert target.read_text() == '{\n  "value": 1\n}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fem.json"]


def test_json_accepts_numpy_scalars(tmp_path):
    import numpy as np

    write_json(tmp_path / "a.json", {"n": np.int32(3), "x": np.float64(0.5), "v": np.arange(2)})
    assert (tmp_path / "a.json").read_text().split() == [
        "{",
        '"n":',
        "3,",
        '"x":',
        "0.5,",
        '"v":',
        "[",
        "0,",
        "1",
        "]",
        "}",
    ]
