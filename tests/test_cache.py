"""The content-addressed cache module: keys of canonical JSON, checksummed entries, the lock of an entry."""

import hashlib
import json
import multiprocessing
import time

import numpy as np

from mrdesign import cache


def test_a_key_is_the_sha256_of_the_canonical_json():
    # independent: the hash of the JSON text written by hand (sorted keys, NumPy values as plain numbers)
    text = '{"currents": [0.0, 0.5], "gap_m": 0.0009, "name": "washer", "turns": 300}'
    expected = hashlib.sha256(text.encode()).hexdigest()
    described = {"turns": np.int64(300), "name": "washer", "gap_m": np.float64(0.0009), "currents": np.array([0, 0.5])}
    assert cache.key(described, 64) == expected
    assert cache.key(described) == expected[: cache.KEY_LENGTH]
    assert cache.key({**described, "turns": 301}) != cache.key(described)


def test_an_entry_is_trusted_only_while_its_files_are_the_ones_written(tmp_path):
    files = {"table": tmp_path / "a.csv", "meta": tmp_path / "b.json"}
    files["table"].write_text("x\n1\n")
    files["meta"].write_text("{}")
    cache.write_sums(tmp_path / "e.sha256", "k1", files)
    assert json.loads((tmp_path / "e.sha256").read_text())["table_sha256"] == hashlib.sha256(b"x\n1\n").hexdigest()
    assert cache.sums_hold(tmp_path / "e.sha256", "k1", files)
    assert not cache.sums_hold(tmp_path / "e.sha256", "k2", files)  # another key
    files["table"].write_text("x\n2\n")
    assert not cache.sums_hold(tmp_path / "e.sha256", "k1", files)  # edited
    assert not cache.sums_hold(tmp_path / "missing.sha256", "k1", files)
    (tmp_path / "e.sha256").write_text("not json")
    assert not cache.sums_hold(tmp_path / "e.sha256", "k1", files)


def _hold(path, marker, held):
    with cache.entry_lock(path):
        held.set()
        time.sleep(0.5)
        marker.write_text("written by the first holder")


def test_a_second_writer_waits_for_the_first(tmp_path):
    # ordering, not timing: the parent asks for the lock while the child holds it; once it has the lock, the child's
    # write is there (without the lock the parent would find no file)
    marker = tmp_path / "entry.csv"
    held = multiprocessing.get_context("spawn").Event()
    child = multiprocessing.get_context("spawn").Process(target=_hold, args=(tmp_path / "entry", marker, held))
    child.start()
    assert held.wait(60)
    with cache.entry_lock(tmp_path / "entry"):
        assert marker.read_text() == "written by the first holder"
    child.join(60)
    assert child.exitcode == 0
