"""Atomic writes: flushed to the disk before the rename, and what a killed writer leaves (the old
file, whole, and a temporary file) is cleaned by clean_stale_temps."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import loat_graph.io as lio
from loat_graph.io import atomic_write, atomic_write_json, clean_stale_temps, read_json


def test_temp_file_is_synced_before_the_rename_and_the_folder_after(tmp_path, monkeypatch):
    events: list[str] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd: int) -> None:
        where = os.readlink(f"/proc/self/fd/{fd}") if os.path.exists("/proc/self/fd") else "?"
        events.append(f"fsync {where}")
        real_fsync(fd)

    def replace(src, dst) -> None:
        events.append(f"replace {Path(src).name} -> {Path(dst).name}")
        real_replace(src, dst)

    monkeypatch.setattr(lio.os, "fsync", fsync)
    monkeypatch.setattr(lio.os, "replace", replace)
    atomic_write_json(tmp_path / "out.json", {"a": 1})
    assert read_json(tmp_path / "out.json") == {"a": 1}
    assert len(events) == 3 and events[1].startswith("replace .out.json.")
    if os.path.exists("/proc/self/fd"):
        assert Path(events[0].split(" ", 1)[1]).name.startswith(f".out.json.{os.getpid()}.")
        assert events[2] == f"fsync {tmp_path}"


def test_a_failed_write_leaves_the_old_file_and_no_temp(tmp_path):
    path = atomic_write_json(tmp_path / "t.json", [1])

    def fail(tmp: Path) -> None:
        tmp.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(path, fail)
    assert read_json(path) == [1] and [p.name for p in tmp_path.iterdir()] == ["t.json"]


KILLED_WRITER = """
import os, signal, sys
from loat_graph.io import atomic_write

def write(tmp):
    tmp.write_text("half of the new")
    os.kill(os.getpid(), signal.SIGKILL)

atomic_write(sys.argv[1], write)
"""


def test_a_killed_writer_leaves_the_old_file_and_a_temp_that_is_cleaned(tmp_path):
    path = atomic_write_json(tmp_path / "t.json", {"old": True})
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(path)])
    assert proc.wait(timeout=60) == -9
    assert read_json(path) == {"old": True}  # the old file, whole
    (left,) = [p for p in tmp_path.iterdir() if p.name != "t.json"]
    assert left.name.startswith(f".t.json.{proc.pid}.") and left.name.endswith(".tmp")
    mine = tmp_path / f".u.json.{os.getpid()}.abcd1234.tmp"  # a write in progress here
    mine.write_text("")
    other = tmp_path / "notes.tmp"  # not written by atomic_write
    other.write_text("")
    nested = tmp_path / "sub"
    nested.mkdir()
    (nested / left.name).write_text("")
    assert clean_stale_temps(tmp_path) == [left]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [mine.name, "notes.tmp", "sub", "t.json"]
    )
    assert clean_stale_temps(tmp_path) == [] and clean_stale_temps(tmp_path / "missing") == []


def test_temps_of_running_processes_are_kept(tmp_path):
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        running = tmp_path / f".t.json.{child.pid}.abcd1234.tmp"
        running.write_text("")
        assert clean_stale_temps(tmp_path) == [] and running.exists()
    finally:
        child.kill()
        child.wait()
    assert clean_stale_temps(tmp_path) == [running] and not running.exists()


def test_cached_array_builds_once_and_rebuilds_what_it_cannot_trust(tmp_path, caplog):
    import numpy as np

    from loat_graph.io import cached_array

    calls = []

    def build():
        calls.append(1)
        return np.arange(6, dtype=np.float32).reshape(2, 3)

    path = tmp_path / "c" / "a.npz"
    first = cached_array(path, build, (2, 3), np.float32, "test")
    assert path.exists() and len(calls) == 1
    assert np.array_equal(cached_array(path, build, (2, 3), np.float32, "test"), first)
    assert len(calls) == 1  # read from the file
    bad = {
        "garbage": lambda: path.write_bytes(b"not npz"),
        "shape": lambda: np.savez(open(path, "wb"), array=np.zeros((3, 2), np.float32)),
        "nan": lambda: np.savez(open(path, "wb"), array=np.full((2, 3), np.nan, np.float32)),
        "key": lambda: np.savez(open(path, "wb"), other=first),
        "pickle": lambda: np.savez(open(path, "wb"), array=np.array([{}], dtype=object)),
    }
    for name, damage in bad.items():
        damage()
        caplog.clear()
        with caplog.at_level("WARNING"):
            again = cached_array(path, build, (2, 3), np.float32, "test")
        assert np.array_equal(again, first), name
        assert f"test cache {path} is unusable" in caplog.text, name
    n = len(calls)
    summed = tmp_path / "s.npz"
    ints = lambda: np.arange(4, dtype=np.int16)  # noqa: E731
    cached_array(summed, ints, (4,), np.int16, "sum", checksum=True)
    with np.load(summed) as doc:
        sha = str(doc["sha256"])
    np.savez(open(summed, "wb"), array=np.zeros(4, np.int16), sha256=np.array(sha))
    with caplog.at_level("WARNING"):
        assert np.array_equal(
            cached_array(summed, ints, (4,), np.int16, "sum", checksum=True), ints()
        )
    assert "checksum differs" in caplog.text and len(calls) == n
