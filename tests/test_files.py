"""cbkit.files: the one regular-file reader (never waits on a FIFO; devices, /proc and files
past MAX_MODEL_BYTES refused unread) and the one atomic writer (a file complete or absent;
a symbolic link replaced, never written through; a device or a FIFO written directly or
refused), as every command's outputs and reports use them."""

from __future__ import annotations

import os
import stat
import threading
from pathlib import Path

import pytest

import cbkit
from cbkit.cli import main
from cbkit.errors import InputError
from cbkit.files import carries_mark, read_regular_file

from tests.helpers import ARM, cli, T3, one_line_error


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


def test_a_link_to_a_device_is_written_through_never_replaced(tmp_path):
    from cbkit.files import write_text_atomic

    link = tmp_path / "out.json"
    link.symlink_to("/dev/null")
    write_text_atomic(link, "{}\n")
    assert link.is_symlink() and os.readlink(link) == "/dev/null" and Path("/dev/null").is_char_device()
    full = tmp_path / "full.json"
    full.symlink_to("/dev/full")
    with pytest.raises(OSError) as err:
        write_text_atomic(full, "x" * 10)
    assert err.value.errno == 28 and full.is_symlink() and Path("/dev/full").is_char_device()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full.json", "out.json"]  # no temporary file left


def test_a_link_to_a_regular_file_is_replaced_never_written_through(tmp_path):
    """A symbolic link where cbkit writes (placed in a report folder, say) is replaced by
    the new file; the file it pointed to keeps its bytes (issue 23, item 10). A dangling
    link likewise: nothing is created where it pointed."""
    from cbkit.files import save_figure_atomic, write_text_atomic

    (tmp_path / "data").mkdir()
    target = tmp_path / "data" / "report.md"
    target.write_text("old\n")
    link = tmp_path / "report.md"
    link.symlink_to("data/report.md")
    write_text_atomic(link, "new\n")
    assert not link.is_symlink() and link.read_text() == "new\n"
    assert target.read_text() == "old\n"
    dangling = tmp_path / "fig.png"
    dangling.symlink_to("data/fig.png")
    from matplotlib.figure import Figure

    fig = Figure()
    fig.add_subplot().plot([0, 1], [1, 0])
    save_figure_atomic(fig, dangling)
    assert not dangling.is_symlink() and dangling.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == ["report.md"]


def test_a_fifo_is_written_directly_with_a_reader_and_refused_without(tmp_path):
    import threading

    from cbkit.files import write_text_atomic

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OSError, match="a pipe with no reader"):
        write_text_atomic(fifo, "lost\n")  # no wait
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo, "rb").read()))
    reader.start()
    import time

    for _ in range(200):  # the reader opens the FIFO: then the write finds it
        try:
            write_text_atomic(fifo, "through the pipe\n" * 1000)
            break
        except OSError:
            time.sleep(0.01)
    reader.join(10)
    assert got == [b"through the pipe\n" * 1000] and stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_the_kernels_files_block_devices_and_folders_are_refused(tmp_path):
    from cbkit.files import write_text_atomic

    link = tmp_path / "knob"
    link.symlink_to("/proc/sys/vm/overcommit_ratio")
    before = Path("/proc/sys/vm/overcommit_ratio").read_text()
    for target in (link, "/proc/sys/vm/overcommit_ratio", tmp_path):
        with pytest.raises(OSError, match="/proc, /sys|not a regular file"):
            write_text_atomic(target, "1\n")
    assert Path("/proc/sys/vm/overcommit_ratio").read_text() == before and link.is_symlink()
    blocks = [p for p in Path("/dev").iterdir() if p.is_block_device()]
    for dev in blocks[:1]:
        with pytest.raises(OSError, match="not a regular file"):
            write_text_atomic(dev, "x")


@pytest.mark.parametrize("redirect", ["file", "append", "pipe"])
def test_dev_stdout_stays_a_link_and_gets_the_text(tmp_path, redirect):
    """A subprocess smoke test (the process's own fd 1 must be the file or the pipe):
    what Python printed before stays before, what it prints after comes after."""
    import subprocess
    import sys

    # a link of its own to /proc/self/fd/1, as /dev/stdout is: the machine's /dev/stdout is
    # never the one at stake (an old writer replaced it with a regular file)
    link = tmp_path / "stdout"
    link.symlink_to("/proc/self/fd/1")
    code = (f"from cbkit.files import write_text_atomic; import os; print('before'); "
            f"write_text_atomic({str(link)!r}, 'A' * 70000 + '\\n'); print('after'); "
            f"import sys; sys.stderr.write(str(os.path.islink({str(link)!r})))")
    old = b"kept\n" if redirect == "append" else b""
    if redirect != "pipe":
        out = tmp_path / "out.txt"
        out.write_bytes(old)
        with open(out, "ab" if redirect == "append" else "wb") as fh:
            p = subprocess.run([sys.executable, "-c", code], stdout=fh, stderr=subprocess.PIPE, timeout=120)
        data = out.read_bytes()
    else:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
        data = p.stdout
    assert p.returncode == 0 and p.stderr == b"True", p.stderr[-300:]
    assert data == old + b"before\n" + b"A" * 70000 + b"\nafter\n"
    assert link.is_symlink() and os.readlink(link) == "/proc/self/fd/1"


def test_export_urdf_to_a_fifo_does_not_hang(tmp_path):
    fifo = tmp_path / "arm.urdf"
    os.mkfifo(fifo)
    one_line_error(cli(["export-urdf", T3, "-o", fifo]), "arm.urdf", "not a regular file")


@pytest.mark.parametrize("command", [["table"], ["fk"], ["draw", "-o", "{tmp}/d.png"]])
@pytest.mark.parametrize("kind", ["fifo.toml", "fifo.urdf", "/dev/zero", "/dev/null", "/proc/self/status"])
def test_non_regular_files_are_refused_not_read(tmp_path, command, kind):
    path = kind
    if kind.startswith("fifo"):
        path = tmp_path / kind
        os.mkfifo(path)  # nobody writes: reading it would hang
    argv = [command[0], path] + [a.format(tmp=tmp_path) for a in command[1:]]
    line = one_line_error(cli(argv), str(path))
    assert "not a regular file" in line or "/proc, /sys" in line
    assert not (tmp_path / "d.png").exists()


def test_model_files_beyond_the_size_limit_are_refused_unread(tmp_path):
    from cbkit.files import MAX_MODEL_BYTES

    for name in ("big.toml", "big.urdf", "big.csv"):
        path = tmp_path / name
        with open(path, "wb") as fh:  # sparse: 50 MB that are never written, nor read
            fh.truncate(50 * 2**20)
        argv = ["import-dh", path, "-o", tmp_path / "x.toml"] if name.endswith(".csv") else ["table", path]
        one_line_error(cli(argv), name, f"52,428,800 bytes; a ", f"at most {MAX_MODEL_BYTES:,} bytes (MAX_MODEL_BYTES)")
