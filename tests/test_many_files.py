"""``cbkit compare`` on many files: the pool's size, its workers when the parent is killed
or interrupted, the scheduler's address, names that are not UTF-8, the size of the work,
and the rows every file keeps."""

from __future__ import annotations

import http.server
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from cbkit.errors import CBKitError, InputError
from tests.helpers import ARM, cli, gone, wait_gone

CBKIT = [sys.executable, "-c", "from cbkit.cli import console; console()"]


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (children, their children...), from /proc."""
    parent_of = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    parent_of[int(entry)] = int(fh.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent_of.items() if pp == p]
        out += kids
        todo += kids
    return out


def test_the_pool_is_capped_at_files_and_cores_and_absurd_jobs_are_refused():
    from cbkit.validation.compare import MAX_JOBS, pool_size, usable_cores

    cores = usable_cores()
    assert pool_size(1, 5) == 1
    assert pool_size(MAX_JOBS, 3) == min(3, cores)
    assert pool_size(2, 1) == 1
    assert pool_size(cores + 1, cores + 5) == cores
    for bad in (0, -1, MAX_JOBS + 1, 1_000_000_000, True, 2.0):
        with pytest.raises(InputError) as err:
            pool_size(bad, 3)
        assert "--jobs" in err.value.one_line()


def test_a_pool_of_workers_computes_on_one_thread_each(tmp_path, monkeypatch):
    """compare_many with --jobs 2 runs its pool inside one_thread_per_worker (each forked
    worker's BLAS and OpenMP on one thread: tests/test_zoo.py holds that it does so in the
    worker), and one process alone is left its threads; the rows are the same either way."""
    from cbkit.validation import compare as C

    if C.usable_cores() < 2:
        pytest.skip("one usable core: a pool of two is capped to one process, which keeps its threads")
    entered = []
    real = C.one_thread_per_worker

    class Spy(real):
        def __enter__(self):
            entered.append(self.jobs)
            return super().__enter__()

    monkeypatch.setattr(C, "one_thread_per_worker", Spy)
    files = []
    for k in range(2):
        files.append(tmp_path / f"arm{k}.urdf")
        files[-1].write_text(ARM)
    pooled = C.compare_many(files, jobs=2, progress=False, engines=("pinocchio",), states=3)
    assert entered == [2]
    alone = C.compare_many(files, jobs=1, progress=False, engines=("pinocchio",), states=3)
    assert entered == [2] and [r["verdict"] for r in pooled] == [r["verdict"] for r in alone]


def test_absurd_jobs_on_the_command_line_is_one_line_and_a_capped_one_is_said(tmp_path):
    (tmp_path / "a.urdf").write_text(ARM)
    r = cli(["compare", tmp_path / "a.urdf", tmp_path / "a.urdf", "--jobs", "1000000000", "--no-progress"])
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip().splitlines()[-1].startswith("cbkit: error: --jobs 1,000,000,000: at most 1024")


_POOL_PARENT = """
import time
from cbkit.validation.compare import _pool
pool = _pool(2)
futures = [pool.submit(time.sleep, 600) for _ in range(4)]
time.sleep(1.0)
print(" ".join(str(p) for p in pool._processes), flush=True)
time.sleep(600)
"""


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_parent_leaves_no_pool_worker(how):
    parent = subprocess.Popen([sys.executable, "-c", _POOL_PARENT], stdout=subprocess.PIPE, text=True)
    try:
        workers = [int(p) for p in parent.stdout.readline().split()]
        assert len(workers) == 2 and not any(gone(w) for w in workers)
        parent.send_signal(how)
        parent.wait(30)
        assert wait_gone(workers, 30) == [], "pool workers outlived their killed parent"
    finally:
        parent.kill()
        parent.wait()


def _files(folder: Path, n: int) -> list[Path]:
    out = []
    for k in range(n):
        path = folder / f"arm{k}.urdf"
        path.write_text(ARM.replace('name="arm"', f'name="arm{k}"'))
        out.append(path)
    return out


def test_ctrl_c_into_compare_jobs_2_is_130_one_line_and_no_worker_left(tmp_path):
    files = _files(tmp_path, 6)
    run = subprocess.Popen(CBKIT + ["compare", *map(str, files), "--jobs", "2", "--no-progress", "--states", "3000",
                                    "--engines", "pinocchio,mujoco"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        end = time.monotonic() + 280  # a bound on the wait for the pool (a cold compile cache first compiles)
        while len(_descendants(run.pid)) < 2 and run.poll() is None and time.monotonic() < end:
            time.sleep(0.2)
        workers = _descendants(run.pid)
        assert run.poll() is None and len(workers) >= 2, "the pool never started"
        time.sleep(1.0)
        os.killpg(run.pid, signal.SIGINT)  # as a terminal does: the whole process group
        out, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait()
    assert run.returncode == 130, err
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("cbkit: note:")
             and "compil" not in ln]
    assert lines == ["cbkit: interrupted"], err
    assert "Traceback" not in err
    assert wait_gone(workers, 30) == [], "workers left after Ctrl-C"


@pytest.fixture
def http_port():
    """A loopback port where an HTTP server listens (and answers nothing until asked)."""
    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()
    server.server_close()


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # closed when the socket is


def test_scheduler_addresses_that_are_not_a_dask_scheduler_are_one_line_each(tmp_path, http_port):
    pytest.importorskip("distributed", reason="the 'cluster' extra (dask.distributed) is not installed")
    (tmp_path / "a.urdf").write_text(ARM)
    cases = {
        "tls://127.0.0.1:8786": "protocol is not supported",
        "ucx://127.0.0.1:8786": "protocol is not supported",
        f"tcp://127.0.0.1:{_closed_port()}": "cannot connect",
        f"tcp://127.0.0.1:{http_port}": "not speak as a Dask scheduler",
        "": "an empty address",
        "tcp://127.0.0.1": "not HOST:PORT",
    }
    for address, words in cases.items():
        r = cli(["compare", tmp_path / "a.urdf", "--scheduler", address, "--no-progress"])
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and r.stdout == "" and len(lines) == 1, (address, r)
        assert lines[0].startswith("cbkit: error: --scheduler") and words in lines[0], (address, lines)


def test_a_dask_scheduler_s_first_bytes_pass_the_probe_and_an_http_reply_does_not():
    """The probe against the bytes a Dask server writes first (its handshake's length, as
    ``distributed.comm.tcp`` writes it) and against a server that speaks HTTP at once."""
    import struct

    from cbkit.validation.compare import probe_scheduler

    def serve(first: bytes) -> int:
        listener = socket.socket()
        listener.bind(("127.0.0.1", 0))
        listener.listen(1)

        def answer():
            conn, _ = listener.accept()
            conn.sendall(first)
            time.sleep(0.5)
            conn.close()
            listener.close()

        threading.Thread(target=answer, daemon=True).start()
        return listener.getsockname()[1]

    probe_scheduler(f"tcp://127.0.0.1:{serve(struct.pack('<Q', 231) + b'x' * 231)}")
    with pytest.raises(CBKitError) as err:
        probe_scheduler(f"127.0.0.1:{serve(b'HTTP/1.0 400 Bad Request')}")
    assert "not a Dask scheduler" in err.value.one_line() and "b'HTTP/1.0'" in err.value.one_line()


def test_a_folder_with_a_name_that_is_not_utf8_gives_every_row_the_name_escaped(tmp_path):
    from cbkit.validation.compare import compare_many, many_markdown, urdf_sources

    folder = tmp_path / "dir"
    folder.mkdir()
    (folder / "good.urdf").write_text(ARM)
    with open(os.path.join(os.fsencode(folder), b"bad\xff.urdf"), "w") as fh:
        fh.write(ARM)
    (folder / "broken.urdf").write_text("<robot")
    rows = compare_many(urdf_sources([folder]), jobs=1, progress=False, engines=["pinocchio"], states=2, whole=True)
    assert [Path(r["urdf"]).name for r in rows] == ["bad\\xff.urdf", "broken.urdf", "good.urdf"]
    text = many_markdown(rows)
    text.encode("utf-8")  # prints: no lone surrogate left
    assert text.count("xff.urdf") == 1 and "good.urdf" in text  # escaped (the table may escape the backslash too)
    assert "error" in rows[1] and "error" not in rows[0] and "error" not in rows[2]


def test_empty_engines_is_refused_as_a_comma_is(tmp_path):
    (tmp_path / "a.urdf").write_text(ARM)
    for given in ("", ",", " , "):
        r = cli(["compare", tmp_path / "a.urdf", "--engines", given, "--no-progress"])
        assert r.returncode == 2 and r.stdout == "", (given, r)
        assert r.stderr.strip().splitlines()[-1].startswith("cbkit: error: --engines: unknown engine (none)"), given


def test_a_many_file_run_whose_files_are_all_bad_exits_2_with_a_row_each(tmp_path):
    bad = [tmp_path / "broken.urdf", tmp_path / "nan_mimic.urdf"]
    bad[0].write_text("<robot")
    bad[1].write_text(ARM.replace("</robot>", """<link name="l3"/><joint name="j3" type="revolute"><parent link="l2"/>
      <child link="l3"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
      <mimic joint="j2" multiplier="nan"/></joint></robot>"""))
    r = cli(["compare", *bad, "--no-progress", "--engines", "pinocchio", "--states", "2"])
    assert r.returncode == 2, r
    assert "broken.urdf" in r.stdout and "nan_mimic.urdf" in r.stdout and "joint 'j3'" in r.stdout


def test_pybullet_refusal_is_one_row_and_the_good_file_s_row_is_kept_with_jobs_1(tmp_path):
    pytest.importorskip("pybullet", reason="the 'engines' extra (pybullet) is not installed")
    from cbkit.validation.compare import compare_many

    bad, good = tmp_path / "empty_joint_name.urdf", tmp_path / "good.urdf"
    bad.write_text(ARM.replace('name="j2"', 'name=""'))
    good.write_text(ARM)
    rows = compare_many([bad, good], jobs=1, progress=False, engines=["pinocchio", "pybullet"], states=3)
    assert rows[0]["refused"]["pybullet"].startswith("refused (a joint without a name): ")
    assert rows[1]["agree"] and rows[1]["pairs"] and not rows[1]["refused"]


def test_a_comparison_too_large_to_hold_is_refused_with_its_size_before_any_work(tmp_path):
    from cbkit.validation.compare import check_compare_size, compare_urdf
    from cbkit.validation.engines import read_urdf

    with pytest.raises(InputError) as err:
        compare_urdf(ARM, states=10_000_000, engines=["pinocchio"])
    line = err.value.one_line()
    assert "--states 10,000,000" in line and "GiB" in line and "give --states" in line
    fits = int(line.rsplit("give --states ", 1)[1].split()[0].replace(",", ""))
    model = read_urdf(ARM)
    check_compare_size(model, fits, parties=2)  # the advice fits
    with pytest.raises(InputError):
        check_compare_size(model, fits + 1, parties=2)


def test_cbkit_s_answers_in_blocks_of_states_are_the_answers_at_once(monkeypatch):
    """The blocks that keep cbkit's work below the budget change no number: a tiny budget
    (blocks of one or two states) against the default (one block)."""
    import cbkit.state
    from cbkit.validation import compare

    whole = compare.compare_urdf(ARM, states=7, engines=["pinocchio"], whole=True)
    calls = []
    real = compare._in_blocks

    def counted(fn, robot, q, qd, qdd):
        calls.append(len(q))
        return real(lambda *s: calls.append(len(s[0])) or fn(*s), robot, q, qd, qdd)

    monkeypatch.setattr(compare, "_in_blocks", counted)
    monkeypatch.setattr(compare, "_work_per_state", lambda nv, frames: cbkit.state.MAX_BATCH_VALUES // 8 // 2)
    blocks = compare.compare_urdf(ARM, states=7, engines=["pinocchio"], whole=True)
    assert calls == [12] + [2] * 6  # 7 random, the zero pose, 2 x 2 limit states: six blocks of two
    assert whole.errors.keys() == blocks.errors.keys()
    for pair, row in whole.errors.items():
        for quantity, (error, worst) in row.items():
            assert abs(blocks.errors[pair][quantity][0] - error) <= 1e-12 * max(1.0, error), (pair, quantity)
            assert blocks.errors[pair][quantity][0] < 1e-9 and error < 1e-9, (pair, quantity)


def test_baseline_states_beyond_the_budget_is_one_line_before_work(tmp_path):
    r = cli(["baseline", "cincinnati_t3", "-o", tmp_path / "b.json", "--states", "100000000"])
    assert r.returncode == 2 and not (tmp_path / "b.json").exists()
    assert r.stderr.strip().splitlines()[-1].startswith("cbkit: error: --states = 100,000,000 needs ")
