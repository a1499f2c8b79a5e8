"""Hardening II (issue 23), the command line's and cbkit's side: size arguments, DH
import, writes through links to devices, tracebacks, resources, messages, and a seeded
fuzz of every command's numeric options.

Each test holds one reproducer of the issue; the CLI is called in this process.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import stat
from pathlib import Path

import numpy as np
import pytest

import cbkit
from cbkit.errors import CBKitError, CBKitWarning, InputError
from cbkit.simulate import simulate

from tests.helpers import cli


def _one_line_error(result, *words):
    """Exit 2, one line on stderr starting 'cbkit: error:', no traceback, naming ``words``."""
    err = result.stderr.strip()
    assert result.returncode == 2, (result.returncode, err[-400:])
    assert "Traceback" not in err and "internal error" not in err, err[-400:]
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("cbkit: error:"), lines[-5:]
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


# ---------------------------------------------------------------- item 5: size arguments

T3 = "cincinnati_t3"


def test_end_effector_positions_chunk_is_checked_and_chunks_agree():
    from cbkit.workspace import end_effector_positions

    robot = cbkit.load_robot(T3)
    rng = np.random.default_rng(5)
    q = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (7, robot.dof))
    for bad in (-1, 0, 2.5, True, "3", None):
        with pytest.raises(InputError, match="chunk must be an integer >= 1"):
            end_effector_positions(robot, q, chunk=bad, backend="numpy")
    reference = cbkit.forward_kinematics(robot, q, backend="numpy").positions[:, -1]
    for chunk in (1, 2, 3, 7, 100):  # every chunking gives the full FK's end point, no uninitialised rows
        np.testing.assert_allclose(end_effector_positions(robot, q, chunk=chunk, backend="numpy"), reference,
                                   rtol=0, atol=1e-14)


@pytest.mark.parametrize("call, match", [
    (lambda r: cbkit.workspace.sample_workspace(r, 5), "samples must be an integer >= 10"),
    (lambda r: cbkit.workspace.sample_workspace(r, 20, chunk=0), "chunk must be an integer >= 1"),
    (lambda r: cbkit.workspace.sample_workspace(r, 20, keep=-1), "keep must be an integer >= 0"),
    (lambda r: cbkit.workspace.sample_workspace(r, 20, volume_points=3), "volume_points must be an integer >= 10"),
    (lambda r: cbkit.workspace.sample_workspace(r, 10**12), "exceeds the limit of 10,000,000 \\(MAX_SAMPLES\\)"),
    (lambda r: cbkit.workspace.sample_workspace(r, 20, rng=-1), "seed >= 0"),
    (lambda r: cbkit.workspace.workspace_volume(r, 0), "points must be an integer >= 10"),
    (lambda r: cbkit.workspace.workspace_volume(r, 100, seeds=2.5), "seeds must be an integer >= 10"),
    (lambda r: cbkit.workspace.workspace_volume(r, 100, check_points=-1), "check_points must be an integer >= 0"),
    (lambda r: cbkit.inverse_kinematics(r, [1.0, 0.0, 1.0], seeds=0), "seeds must be an integer >= 1"),
    (lambda r: cbkit.inverse_kinematics(r, [1.0, 0.0, 1.0], max_iterations=-4), "max_iterations must be an integer"),
    (lambda r: cbkit.inverse_kinematics(r, [1.0, 0.0, 1.0], rng=-1), "seed >= 0"),
    (lambda r: cbkit.inverse_kinematics(r, [1.0, 0.0, 1.0], seeds=10**8), "MAX_BATCH_VALUES"),
    (lambda r: cbkit.kinematic_spaces(r, resolution=2.5), "resolution must be an integer >= 2"),
    (lambda r: cbkit.kinematic_spaces(r, revolutions=-3), "revolutions must be an integer >= 2"),
    (lambda r: cbkit.dynamic_sweep(r, steps=2.7), "steps must be an integer >= 2"),
    (lambda r: cbkit.dynamic_sweep(r, steps=10**6), "MAX_SWEEP_STEPS"),
    (lambda r: simulate(r, r.home, duration=np.inf), "duration must be a positive finite number"),
    (lambda r: simulate(r, r.home, duration=1e300, dt=1e-10), "MAX_SIMULATION_STEPS"),
    (lambda r: cbkit.randomize.random_states(r, -1), "n must be an integer >= 0"),
    (lambda r: cbkit.random_robot(0, n=0), "n must be an integer >= 1"),
    (lambda r: cbkit.random_robot(-2), "seed >= 0"),
])
def test_size_arguments_are_refused_by_name(call, match):
    import cbkit.randomize  # noqa: F401
    import cbkit.workspace  # noqa: F401

    robot = cbkit.load_robot(T3)
    with pytest.raises(InputError, match=match):
        call(robot)


def test_the_size_helpers():
    from cbkit.state import MAX_BATCH_VALUES, check_budget, positive_int, random_source

    assert positive_int("n", np.int64(3)) == 3 and type(positive_int("n", np.int64(3))) is int
    assert positive_int("n", 0, minimum=0) == 0
    with pytest.raises(InputError, match=r"n = 11 exceeds the limit of 10 \(TEN\)"):
        positive_int("n", 11, maximum=10, limit_name="TEN")
    for bad in (1.0, np.float64(2), True, "1", None, np.nan):
        with pytest.raises(InputError, match="n must be an integer"):
            positive_int("n", bad)
    check_budget("--states", MAX_BATCH_VALUES // 36, 36)  # at the limit: allowed
    with pytest.raises(InputError, match=r"--states = 7,456,541 needs .* at most 268,435,456 \(MAX_BATCH_VALUES"):
        check_budget("--states", MAX_BATCH_VALUES // 36 + 1, 36)
    g = np.random.default_rng(3)
    assert random_source(g) is g
    assert random_source(4).uniform() == np.random.default_rng(4).uniform()
    for bad in (-1, 1.5, "x", True):
        with pytest.raises(InputError, match="--seed"):
            random_source(bad, "--seed")


def test_empty_batches_give_empty_results():
    robot = cbkit.load_robot(T3)
    sim = simulate(robot, np.zeros((0, robot.dof)), duration=0.1, dt=0.05)
    assert sim.q.shape == (3, 0, robot.dof) and sim.energy.shape == (3, 0)
    np.testing.assert_allclose(sim.t, [0.0, 0.05, 0.1], rtol=0, atol=1e-15)
    res = cbkit.inverse_kinematics(robot, np.zeros((0, 3)))
    assert res.q.shape == (0, robot.dof) and np.shape(res.converged) == (0,)
    from cbkit.workspace import end_effector_positions

    assert end_effector_positions(robot, np.zeros((0, robot.dof)), backend="numpy").shape == (0, 3)


# ---------------------------------------------------------------- item 7: DH limits

@pytest.mark.parametrize("row, words", [
    ("R,0.1,90,0.2,0,0,0", ["row 1", "columns 'lower', 'upper'", "zero-width"]),
    ("R,0.1,90,0.2,120,-90,90", ["row 1", "column 'theta'", "120 deg is outside the limits [-90 deg, 90 deg]"]),
    ("P,0.1,90,0.5,0,0.1,0.3", ["row 1", "column 'd'", "0.5 m is outside the limits [0.1 m, 0.3 m]"]),
    ("R,0.1,90,0.2,0,30,-30", ["row 1", "lower 30 deg is above upper -30 deg"]),
])
@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_import_dh_refuses_limits_that_would_not_load(tmp_path, row, words, convention):
    table = tmp_path / "arm.csv"
    table.write_text(f"type,a,alpha,d,theta,lower,upper\n{row}\nR,0.3,0,0,0,-90,90\n")
    out = tmp_path / "arm.toml"
    _one_line_error(cli(["import-dh", table, "--convention", convention, "-o", out]), "arm.csv", *words)
    assert not out.exists()


def test_import_dh_of_a_good_table_loads_and_its_fk_is_the_dh_product(tmp_path):
    table = tmp_path / "arm.csv"
    table.write_text("type,a,alpha,d,theta,lower,upper\nR,0.1,90,0.2,10,-90,90\nP,0.3,0,0.4,0,0.1,0.5\n")
    out = tmp_path / "arm.toml"
    assert cli(["import-dh", table, "-o", out]).returncode == 0
    robot = cbkit.load_robot(str(out))
    # standard DH by hand: Rz(theta) Tz(d) Tx(a) Rx(alpha) per row
    def dh(theta, d, a, alpha):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])
    T = dh(np.radians(10), 0.2, 0.1, np.radians(90)) @ dh(0.0, 0.4, 0.3, 0.0)
    np.testing.assert_allclose(cbkit.forward_kinematics(robot, robot.home).frames[-1], T, rtol=0, atol=1e-14)


def test_a_dh_robot_made_in_code_whose_offset_lies_outside_is_not_written_as_a_file_that_fails(tmp_path):
    from cbkit.converters.dh import from_dh
    from cbkit.errors import RobotFileError
    from cbkit.robotfile import write_robot

    rows = [dict(type="R", a=0.1, alpha=0.0, d=0.0, theta=0.0, limits=(0.5, 1.0))]  # an offset, as roboticstoolbox's
    robot = from_dh(rows)
    assert robot.joints[0].theta == 0.0  # the robot itself works
    out = tmp_path / "r.toml"
    with pytest.raises(RobotFileError, match="not written, it would not load: joint 1, key 'theta'"):
        write_robot(robot, out)
    assert not out.exists()
    with pytest.raises(cbkit.DHTableError, match="key 'limits': zero-width"):
        from_dh([dict(rows[0], limits=(0.5, 0.5))])


# ---------------------------------------------------------------- item 9: the one writer and links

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
    _one_line_error(cli(["export-urdf", T3, "-o", fifo]), "arm.urdf", "not a regular file")


# ---------------------------------------------------------------- item 11: tracebacks

def _ur5() -> str:
    from cbkit.converters.example_robots import example_robot_urdf

    return str(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"))




@pytest.mark.parametrize("argv", [
    ["ik", T3, "1", "0", "1", "--seed", "-1"],
    ["spaces", T3, "--samples", "20", "--seed", "-1"],
    ["validate", T3, "--states", "2", "--seed", "-1", "--no-progress"],
    ["baseline", T3, "--seed", "-1", "-o", "{tmp}/b.json"],
    ["compare", "{ur5}", "--states", "2", "--seed", "-1"],
    ["diff", T3, "ibm_7576_scara", "--seed", "-1"],
])
def test_a_negative_seed_is_one_line(tmp_path, argv):
    argv = [a.format(tmp=tmp_path, ur5=_ur5() if "{ur5}" in a else "") for a in argv]
    _one_line_error(cli(argv + (["--out", str(tmp_path / "o")] if argv[0] == "spaces" else [])), "seed")
    assert not (tmp_path / "b.json").exists() and not (tmp_path / "o").exists()


def test_simulate_of_a_step_count_beyond_any_float_is_one_line(tmp_path):
    r = cli(["simulate", T3, "--duration", "1e300", "--dt", "1e-10", "--out", tmp_path / "s"])
    _one_line_error(r, "duration / dt", "MAX_SIMULATION_STEPS")
    assert not (tmp_path / "s").exists()


def test_figures_of_a_robot_file_without_figure_tables_is_one_line(tmp_path):
    from cbkit.robotfile import write_robot

    path = tmp_path / "plain.toml"
    write_robot(cbkit.random_robot(3), path)
    _one_line_error(cli(["figures", path, T3, "--out", tmp_path / "f", "--no-progress"]), "plain.toml",
                    "neither a [sweep] nor a [spaces] table")
    assert not (tmp_path / "f").exists()  # refused before the first robot's figures
    only = tmp_path / "only_spaces.toml"
    robot = cbkit.load_robot(T3)
    import dataclasses

    write_robot(dataclasses.replace(robot, settings=cbkit.settings.Settings(spaces=robot.settings.spaces)), only)
    r = cli(["figures", only, "--out", tmp_path / "g", "--no-progress", "--resolution", "5", "--revolutions", "3"])
    assert r.returncode == 0 and "thesis figures and panels (2.5" in r.stdout, r.stderr


# ---------------------------------------------------------------- items 12, 13: resources

@pytest.mark.parametrize("argv, words", [
    (["ik", T3, "1", "0", "1", "--seeds", "100000000"], ["seeds x targets = 100,000,000", "MAX_BATCH_VALUES"]),
    (["spaces", T3, "--samples", "10000000000"], ["--samples", "MAX_SAMPLES"]),
    (["spaces", T3, "--samples", "1e10"], ["--samples", "must be an integer"]),
    (["spaces", T3, "--samples", "20", "--volume-points", "5"], ["--volume-points must be an integer >= 10"]),
    (["spaces", T3, "--resolution", "100000", "--revolutions", "1000"], ["at most 2,000,000"]),
    (["sweep", T3, "--steps", "100000000"], ["--steps", "MAX_SWEEP_STEPS"]),
    (["simulate", T3, "--duration", "1e6", "--dt", "1e-3"], ["MAX_SIMULATION_STEPS"]),
])
def test_commands_refuse_what_they_cannot_hold_before_any_work(tmp_path, argv, words):
    out = tmp_path / "out"
    _one_line_error(cli(argv + (["--out", out] if argv[0] in ("spaces", "sweep", "simulate") else [])), *words)
    assert not out.exists()


@pytest.mark.parametrize("command", [["table"], ["fk"], ["draw", "-o", "{tmp}/d.png"]])
@pytest.mark.parametrize("kind", ["fifo.toml", "fifo.urdf", "/dev/zero", "/dev/null", "/proc/self/status"])
def test_non_regular_files_are_refused_not_read(tmp_path, command, kind):
    path = kind
    if kind.startswith("fifo"):
        path = tmp_path / kind
        os.mkfifo(path)  # nobody writes: reading it would hang
    argv = [command[0], path] + [a.format(tmp=tmp_path) for a in command[1:]]
    line = _one_line_error(cli(argv), str(path))
    assert "not a regular file" in line or "/proc, /sys" in line
    assert not (tmp_path / "d.png").exists()


def test_a_dh_table_that_is_a_fifo_is_refused(tmp_path):
    fifo = tmp_path / "arm.csv"
    os.mkfifo(fifo)
    _one_line_error(cli(["import-dh", fifo, "-o", tmp_path / "a.toml"]), "arm.csv", "a pipe (FIFO), not a regular file")


def test_model_files_beyond_the_size_limit_are_refused_unread(tmp_path):
    from cbkit.files import MAX_MODEL_BYTES

    for name in ("big.toml", "big.urdf", "big.csv"):
        path = tmp_path / name
        with open(path, "wb") as fh:  # sparse: 50 MB that are never written, nor read
            fh.truncate(50 * 2**20)
        argv = ["import-dh", path, "-o", tmp_path / "x.toml"] if name.endswith(".csv") else ["table", path]
        _one_line_error(cli(argv), name, f"52,428,800 bytes; a ", f"at most {MAX_MODEL_BYTES:,} bytes (MAX_MODEL_BYTES)")


def _chain_toml(n: int, inline: bool) -> str:
    keys = ['type = "R"', "theta = 0.0", "h = 0.0", "r = 0.1", "alpha = 0.0", "beta = 0.0", "limits = [-90.0, 90.0]",
            "mass = 1.0", "inertia = [0.01, 0.01, 0.01, 0.0, 0.0, 0.0]"]
    if inline:
        return 'name = "long"\njoints = [\n' + ",\n".join("{ " + ", ".join(keys) + " }" for _ in range(n)) + "\n]\n"
    return 'name = "long"\n' + "".join("[[joints]]\n" + "\n".join(keys) + "\n" for _ in range(n))


@pytest.mark.parametrize("inline", [False, True])
def test_robot_files_beyond_the_joint_limit_are_refused(tmp_path, inline):
    from cbkit.robotfile import MAX_JOINTS

    path = tmp_path / "long.toml"
    path.write_text(_chain_toml(MAX_JOINTS + 1, inline))
    _one_line_error(cli(["table", path]), "long.toml", f"key 'joints': {MAX_JOINTS + 1:,} joints",
                    f"at most {MAX_JOINTS:,} (MAX_JOINTS)")
    path.write_text(_chain_toml(3, inline))  # the same joints, a robot's number of them: loads
    robot = cbkit.load_robot(str(path))
    assert robot.dof == 3
    np.testing.assert_allclose(cbkit.forward_kinematics(robot, robot.home).positions[-1], [0.3, 0.0, 0.0], atol=1e-15)


def test_urdfs_beyond_the_joint_limit_are_refused_before_they_are_read_whole(tmp_path):
    from cbkit.robotfile import MAX_JOINTS

    n = MAX_JOINTS + 1
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(f'<joint name="j{i}" type="fixed"><parent link="l{i}"/><child link="l{i + 1}"/></joint>'
                     for i in range(n))
    path = tmp_path / "long.urdf"
    path.write_text(f'<robot name="long">{links}{joints}</robot>')
    _one_line_error(cli(["table", path]), "long.urdf", f"{n:,} joints", "MAX_JOINTS")


# ---------------------------------------------------------------- item 14: messages

def test_a_urdf_limit_beyond_the_bound_is_read_as_unlimited_naming_the_file_and_each_joint():
    """iris.urdf's +-1e16 rad rotors: urdfdom and every engine read them, so cbkit does too
    (issue 35), as unlimited, with one warning a joint naming the file and the joint."""
    from cbkit.converters.example_robots import example_robot_urdf

    path = example_robot_urdf("iris_description/robots/iris.urdf")
    result = cli(["table", path])
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr[-400:]
    warnings = [ln for ln in result.stderr.splitlines() if ln.startswith("cbkit: warning:")]
    assert len(warnings) == 4, result.stderr[-800:]
    for k, line in enumerate(warnings):
        assert f"iris.urdf: joint 'iris__rotor_{k}_joint': key 'limit': [-1e+16, 1e+16] past 1e+06 rad" in line, line
        assert "read as unlimited" in line and line.count(f"iris__rotor_{k}_joint") == 1, line


def test_a_chain_urdf_origin_beyond_the_bound_names_the_joint(tmp_path):
    path = tmp_path / "far.urdf"
    path.write_text('<robot name="far"><link name="a"/><link name="b"/>'
                    '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><origin xyz="1e300 0 0"/>'
                    '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>')
    for extra in ([], ["--tip", "b"]):
        _one_line_error(cli(["table", path, *extra]), "far.urdf: joint 'j1': key 'origin':")


def test_library_logging_and_warnings_are_one_line_each(monkeypatch):
    import logging
    import warnings

    import cbkit.cli.analysis as analysis

    def noisy(args):
        logging.getLogger("yourdfpy.urdf").warning("Unable to resolve filename:\n  meshes/a.stl")
        logging.getLogger("yourdfpy.urdf").warning("Unable to resolve filename:\n  meshes/a.stl")  # said once
        logging.getLogger("trimesh").error("no graph engine")
        logging.getLogger("matplotlib.font_manager").info("findfont: quiet below WARNING")
        warnings.warn_explicit("Glyph 12354 missing\nfrom font", UserWarning,
                               "/x/site-packages/matplotlib/backends/backend_agg.py", 10)
        warnings.warn(CBKitWarning("t3.urdf: link 'a': mass 0 with a non-zero inertia"))
        print("done")
        return 0

    monkeypatch.setattr(analysis, "_cmd_fk", noisy)
    r = cli(["fk", T3])
    assert r.returncode == 0 and r.stdout == "done\n"
    assert r.stderr.splitlines() == [
        "cbkit: warning: yourdfpy: Unable to resolve filename: meshes/a.stl",
        "cbkit: warning: trimesh: no graph engine",
        "cbkit: warning: matplotlib: UserWarning: Glyph 12354 missing from font",
        "cbkit: warning: t3.urdf: link 'a': mass 0 with a non-zero inertia",
    ]
    assert not any(isinstance(h, logging.Handler) and type(h).__name__ == "Handler"
                   for h in logging.getLogger().handlers)  # removed when the command ends


@pytest.mark.parametrize("turned_into", ["ImportError", "EngineError", "RuntimeError"])
def test_a_ctrl_c_a_library_turns_into_another_error_is_still_an_interrupt(monkeypatch, turned_into):
    """numpy's import turns a Ctrl-C into an ImportError, an engine's import wrapper into
    'drake: not installed': the command says it was interrupted, status 130."""
    import signal
    import time

    import cbkit.cli.analysis as analysis

    def interrupted_import(args):
        try:
            signal.raise_signal(signal.SIGINT)
            time.sleep(1)
        except KeyboardInterrupt:
            if turned_into == "ImportError":
                raise ImportError("numpy: the C extensions failed to import") from None
            if turned_into == "EngineError":
                raise cbkit.EngineError("drake: not installed") from None
            raise RuntimeError("swallowed") from None
        return 0

    monkeypatch.setattr(analysis, "_cmd_fk", interrupted_import)
    r = cli(["fk", T3])
    assert r.returncode == 130 and r.stderr == "cbkit: interrupted\n", r.stderr


@pytest.mark.parametrize("where, old, new, key", [
    ("robot", 'name = "Cincinnati Milacron T3"', 'name = ""', "key 'name': must not be empty"),
    ("robot", 'name = "Cincinnati Milacron T3"', 'name = "   "', "key 'name': must not be empty or blank"),
    ("robot", 'name = "Cincinnati Milacron T3"', 'name = "T3\\u0000x"', "key 'name': holds a control character (U+0000"),
    ("robot", 'name = "Cincinnati Milacron T3"', 'name = "T3\\nx"', "key 'name': holds a control character (U+000A"),
    ("robot", 'name = "Cincinnati Milacron T3"', 'name = "T3\\u001bx"', "key 'name': holds a control character (U+001B"),
    ("joint", 'type = "R"', 'type = "R"\nname = "j\\u0007"', "joint 1, key 'name': holds a control character (U+0007"),
    ("joint", 'type = "R"', 'type = "R"\nname = ""', "joint 1, key 'name': must not be empty"),
    ("joint", 'type = "R"', 'type = "R"\nlink = "l\\u0000"', "joint 1, key 'link': holds a control character"),
])
def test_names_empty_or_with_control_characters_are_refused_with_the_key(tmp_path, where, old, new, key):
    from importlib import resources

    text = (resources.files("cbkit.robots") / "cincinnati_t3.toml").read_text()  # the source tree's or a wheel's
    assert old in text
    path = tmp_path / "t3.toml"
    path.write_text(text.replace(old, new, 1))
    _one_line_error(cli(["table", path]), "t3.toml", key)
    ok = tmp_path / "ok.toml"
    ok.write_text(text.replace('name = "Cincinnati Milacron T3"', 'name = "Cincinnati Milacron T3 — ロボット"', 1))
    assert cbkit.load_robot(str(ok)).name == "Cincinnati Milacron T3 — ロボット"  # any printable text is a name


# ---------------------------------------------------------------- the Must-show fuzz over numbers

#: the numbers every numeric option meets, and (seeded) draws among the others
SPECIAL = ("nan", "inf", "-inf", "0", "-1", "1e300")
OTHERS = ("-0", "1e-300", "-1e300", "2.5", "1e10", "NaN", "+inf", "-2", "0x10", "1_0", "")
#: commands whose legal values are all run (the others: the first legal value only, each a full run)
CHEAP = {"fk", "dynamics", "ik"}


def _numeric_actions():
    """(command, action) for every option or positional of every command whose type reads
    a number, taken from the parser itself: a new option is fuzzed without a change here."""
    from cbkit.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = []
    for name, p in sub.choices.items():
        for action in p._actions:
            if action.type is None or action.dest == "help":
                continue
            numeric = False
            for text in ("1", "2", "10"):  # a count may start at 2
                try:
                    numeric = numeric or isinstance(action.type(text), (int, float))
                except Exception:
                    pass
            if numeric:
                out.append((name, action))
    return out


def _t3_log(tmp: Path) -> Path:
    """A small noisy log of the T3 (the model's own torques) for ``cbkit identify``."""
    path = tmp / "t3_log.npz"
    if not path.exists():
        from cbkit.randomize import random_states

        robot = cbkit.load_robot(T3)
        q, qd, qdd = random_states(robot, 60, 0)
        tau = cbkit.rnea(robot, q, qd, qdd)
        np.savez(path, q=q, qd=qd, qdd=qdd, tau=tau + 0.01 * np.random.default_rng(0).normal(size=tau.shape))
    return path


def _base(command: str, tmp: Path) -> list[str]:
    """The command with small work (few states, points, steps), its output in ``tmp``."""
    ur5 = _ur5()
    return {
        "draw": ["draw", T3, "-o", tmp / "d.png"],
        "fk": ["fk", T3], "dynamics": ["dynamics", T3],
        "ik": ["ik", T3, "1", "0", "1", "--seeds", "2"],
        "sweep": ["sweep", T3, "--out", tmp / "o", "--steps", "3"],
        "spaces": ["spaces", T3, "--out", tmp / "o", "--resolution", "3", "--revolutions", "2", "--no-progress"],
        "simulate": ["simulate", T3, "--duration", "0.02", "--dt", "0.01", "--out", tmp / "o", "--no-progress"],
        "figures": ["figures", "ibm_7576_scara", "--out", tmp / "o", "--resolution", "3", "--revolutions", "2",
                    "--no-progress"],
        "validate": ["validate", T3, "--states", "2", "--no-progress", "--engines", "pinocchio", "--report", tmp / "o"],
        "compare": ["compare", ur5, "--states", "2", "--engines", "pinocchio"],
        "baseline": ["baseline", T3, "--states", "2", "-o", tmp / "b.json"],
        "diff": ["diff", T3, T3, "--states", "2"],
        "app": ["app", "--no-browser"],
        "identify": ["identify", T3, _t3_log(tmp)],
    }[command]


def _with(command: str, action, value: str, tmp: Path) -> list[str]:
    argv = [str(a) for a in _base(command, tmp)]
    if not action.option_strings:  # a positional: the values of fk/dynamics/draw/simulate, the target of ik
        if action.dest == "target":
            return argv[:2] + [value, "0", "1"] + argv[5:]
        return argv[:2] + [value] + ["0"] * 5 + argv[2:]
    count = {"+": 6, "*": 6}.get(action.nargs, action.nargs if isinstance(action.nargs, int) else 1)
    rest = {6: ["0"] * 5, 2: ["90"]}.get(count, [])
    return argv + [action.option_strings[-1], value, *rest]


def _fuzz_cases():
    rng = np.random.default_rng(23)
    cases = []
    for command, action in _numeric_actions():
        values = list(SPECIAL) + [str(v) for v in rng.choice(OTHERS, 3, replace=False)]
        option = action.option_strings[-1] if action.option_strings else action.dest
        cases.append(pytest.param(command, action.dest, values, id=f"{command}-{option}"))
    return cases


def _action(command: str, dest: str):
    return next(a for c, a in _numeric_actions() if c == command and a.dest == dest)


@pytest.mark.parametrize("command, dest, values", _fuzz_cases())
def test_fuzzed_numbers_on_every_numeric_option_are_one_line_or_a_result(tmp_path, command, dest, values, request):
    action = _action(command, dest)
    from cbkit.cli import build_parser

    parser = build_parser()
    legal_runs = 0
    for value in values:
        argv = _with(command, action, value, tmp_path)
        try:
            with contextlib.redirect_stderr(io.StringIO()):
                parser.parse_args(argv)
            legal = True
        except SystemExit:
            legal = False
        if legal and command == "app":  # the server would run until stopped: only the refusals are run
            continue
        if legal and command not in CHEAP and legal_runs:  # one full run of a legal value is enough
            continue
        legal_runs += legal
        r = cli(argv)
        err = r.stderr.strip()
        where = f"{argv}: {r.returncode} {err[-300:]!r}"
        assert "Traceback" not in err and "internal error" not in err, where
        assert r.returncode in (0, 1, 2), where
        if r.returncode == 2:
            lines = [ln for ln in err.splitlines() if not ln.startswith("cbkit: warning:")]
            assert len(lines) == 1 and lines[0].startswith("cbkit: error:"), where
        else:  # a legal value: a result without a non-finite number in it
            words = r.stdout.lower().replace(",", " ").split()
            assert not {"nan", "inf", "-inf", "infinity"} & set(words), where


def test_the_fuzz_covers_every_numeric_option_of_the_parser():
    found = {(c, a.dest) for c, a in _numeric_actions()}
    assert {("ik", "seeds"), ("ik", "seed"), ("spaces", "samples"), ("simulate", "dt"), ("fk", "values"),
            ("validate", "states"), ("compare", "gravity"), ("app", "port"), ("sweep", "steps")} <= found
    assert len(found) >= 30
