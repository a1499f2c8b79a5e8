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

from tests.helpers import ARM, cli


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


def test_report_files_replace_a_symlink_never_write_through_it(tmp_path):
    """Symbolic links placed where validate writes its figures and JUnit file, and where
    compare and diff write their reports, each to a file of the user's: every link is
    replaced by the new file, every user file keeps its bytes (the figures were written
    with a plain savefig, the JUnit file with ElementTree.write: through the link)."""
    report = tmp_path / "report"
    report.mkdir()
    names = ["tau_sweep_unimate_2000.png", "errors_unimate_2000.png", "pose_unimate_2000.png", "summary.json",
             "report.md", "report.html"]
    victims = {}
    for name in names + ["junit.xml"]:
        victim = tmp_path / f"precious_{name}"
        victim.write_bytes(b"the user's own bytes\n")
        link = (report / name) if name != "junit.xml" else (tmp_path / name)
        link.symlink_to(victim)
        victims[link] = victim
    r = cli(["validate", "unimate_2000", "--states", "2", "--engines", "pinocchio", "--no-progress",
             "--report", report, "--junit", tmp_path / "junit.xml"])
    assert r.returncode == 0, (r.stdout[-1500:], r.stderr)
    for link, victim in victims.items():
        assert victim.read_bytes() == b"the user's own bytes\n", link
        assert link.is_file() and not link.is_symlink(), link
    assert (report / names[0]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "junit.xml").read_text().startswith("<?xml") and "<testsuites" in (tmp_path / "junit.xml").read_text()


def test_compare_and_diff_reports_replace_a_symlink(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(ARM)
    out = tmp_path / "out"
    out.mkdir()
    victims = []
    for name in ("compare.md", "compare.json", "diff.md", "diff.html"):
        victim = tmp_path / f"precious_{name}"
        victim.write_text("mine\n")
        (out / name).symlink_to(victim)
        victims.append(victim)
    assert cli(["compare", urdf, "--states", "2", "--engines", "pinocchio", "--report", out]).returncode == 0
    assert cli(["diff", "cincinnati_t3", "cincinnati_t3", "--states", "2", "--report", out]).returncode == 0
    assert all(v.read_text() == "mine\n" for v in victims)
    assert all((out / n).is_file() and not (out / n).is_symlink() for n in ("compare.md", "diff.html"))
