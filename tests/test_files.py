"""cbkit.files: the one regular-file reader and the mark check never wait on a FIFO."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

import cbkit
from cbkit.cli import main
from cbkit.errors import InputError
from cbkit.files import carries_mark, read_regular_file


def _in_a_thread(fn):
    """fn's result, from a thread joined with a guard (a hang fails the test, not the run)."""
    out = []

    def run():
        try:
            out.append((True, fn()))
        except Exception as exc:  # raised again in the test's thread
            out.append((False, exc))

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(60)  # a guard against the hang, not a timing
    assert not worker.is_alive(), "blocked on a FIFO"
    ok, value = out[0]
    if not ok:
        raise value
    return value


def test_the_mark_check_is_false_at_once_for_a_fifo_or_a_device(tmp_path):
    fifo = tmp_path / "out.urdf"
    os.mkfifo(fifo)  # nobody writes: a plain read would wait for a writer forever
    assert _in_a_thread(lambda: carries_mark(fifo, "written by cbkit")) is False
    assert carries_mark("/dev/zero", "written by cbkit") is False
    marked = tmp_path / "marked.urdf"
    marked.write_text("<!-- written by cbkit -->\n<robot/>\n")
    assert carries_mark(marked, "written by cbkit") is True
    assert carries_mark(tmp_path / "absent.urdf", "written by cbkit") is False
    late = tmp_path / "late.urdf"
    late.write_text(" " * 2000 + "written by cbkit")
    assert carries_mark(late, "written by cbkit") is False  # only the first 2000 characters


def test_the_reader_refuses_a_fifo_naming_it(tmp_path):
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="fifo.json: a pipe \\(FIFO\\), not a regular file; cbkit reads a baseline"):
        _in_a_thread(lambda: read_regular_file(fifo, "baseline"))


def test_written_files_are_complete_or_absent(tmp_path, monkeypatch):
    """A write that fails half-way leaves the old file untouched and no temporary file."""
    from cbkit import files

    path = tmp_path / "robot.toml"
    cbkit.write_robot(cbkit.load_robot("cincinnati_t3"), path)
    before = path.read_text()

    def broken(fd, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(files.os, "fdopen", broken)
    with pytest.raises(OSError):
        cbkit.write_robot(cbkit.load_robot("ibm_7576_scara"), path)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["robot.toml"]


def test_never_writes_over_a_device(capsys):
    assert main(["export-urdf", "cincinnati_t3", "-o", "/dev/null", "--force"]) == 2
    err = capsys.readouterr().err
    assert "/dev/null: not a regular file" in err and err.count("\n") == 1
    assert Path("/dev/null").is_char_device()
