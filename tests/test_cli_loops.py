"""The commands on a mechanism (a robot with loop closures): robots, draw, fk, dynamics, ik,
sweep and the validation commands either assemble the state or say whose numbers they are."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cbkit
from cbkit import loops
from cbkit.robotfile import bundled_mechanisms
from tests.helpers import cli


def _notes(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("cbkit: note:")]


def test_robots_lists_the_mechanisms_apart_with_their_loops_and_dof():
    r = cli(["robots"])
    assert r.returncode == 0
    thesis, _, mechanisms = r.stdout.partition("closed-chain mechanisms")
    for name in bundled_mechanisms():
        assert name not in thesis
    for name in cbkit.bundled_robots():
        assert name in thesis and name not in mechanisms
    rows = {}
    for line in mechanisms.splitlines()[2:]:
        cells = [c.strip() for c in line.split("  ") if c.strip()]  # columns apart by two spaces at least
        if cells:
            rows[cells[0]] = cells
    assert set(rows) == set(bundled_mechanisms())
    for name in bundled_mechanisms():
        robot = cbkit.load_robot(name)
        cells = rows[name]
        assert cells[1] == robot.name
        assert int(cells[2]) == len(robot.loops)
        assert int(cells[3]) == loops.degrees_of_freedom(robot).mobility
        assert int(cells[4]) == robot.nv
    # the textbook mobilities (Grübler on the planar or spatial mechanism): four-bar 1, Stewart 6
    assert rows["four_bar"][3] == "1" and rows["stewart"][3] == "6"


def test_fk_of_the_actuated_values_assembles_and_says_so():
    robot = cbkit.load_robot("four_bar")
    r = cli(["fk", "four_bar", "40", "--rates", "90", "--json"])
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    q, qd = np.array(out["q"]), np.array(out["qd"])
    np.testing.assert_allclose(q, cbkit.assemble(robot, [np.deg2rad(40.0)]), atol=1e-12)
    assert abs(q[robot.actuated_variables[0]] - np.deg2rad(40.0)) < 1e-15
    assert np.abs(loops.closure_residual(robot, q)).max() < 1e-12
    assert np.abs(loops.closure_jacobian(robot, q) @ qd).max() < 1e-12
    assert abs(qd[0] - np.deg2rad(90.0)) < 1e-15
    # the loop's two frames coincide in the printed kinematics
    k = cbkit.forward_kinematics(robot, q, qd)
    np.testing.assert_allclose([f["position"] for f in out["frames"]], k.positions, atol=1e-12)
    (line,) = _notes(r.stderr)
    assert "1 loop" in line and "closed mechanism's" in line and "crank" in line


def test_fk_of_a_tree_pose_that_does_not_close_says_spanning_tree():
    r = cli(["fk", "four_bar", "40", "0", "0"])
    assert r.returncode == 0
    (line,) = _notes(r.stderr)
    assert "does not close" in line and "spanning tree's" in line
    robot = cbkit.load_robot("four_bar")
    residual = np.abs(loops.closure_residual(robot, np.deg2rad([40.0, 0, 0]))).max()
    assert f"q {residual:.1e}" in line


def test_fk_with_neither_count_is_one_line_exit_2():
    r = cli(["fk", "four_bar", "1", "2"])
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "independent values (crank)" in r.stderr and "all 3" in r.stderr


def test_fk_of_out_of_reach_legs_is_one_line_naming_the_loop_exit_2():
    robot = cbkit.load_robot("stewart")
    with pytest.raises(loops.AssemblyError):  # legs of 0.3 m cannot reach the platform
        cbkit.assemble(robot, [0.3] * 6)
    r = cli(["fk", "stewart", *["0.3"] * 6])
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "cannot assemble loop 'leg" in r.stderr


def test_dynamics_on_a_mechanism_is_the_spanning_trees_said_in_one_line():
    robot = cbkit.load_robot("four_bar")
    r = cli(["dynamics", "four_bar", "30", "--rates", "20", "--accelerations", "10", "--json"])
    assert r.returncode == 0, r.stderr
    q = cbkit.assemble(robot, [np.deg2rad(30.0)])
    qd = loops.velocity_closure(robot, q, [np.deg2rad(20.0)])
    qdd = loops.acceleration_closure(robot, q, qd, [np.deg2rad(10.0)])
    tau = cbkit.inverse_dynamics(robot, q, qd, qdd).tau
    np.testing.assert_allclose(json.loads(r.stdout)["tau"], tau, rtol=1e-10, atol=1e-12)
    (line,) = _notes(r.stderr)
    assert "closes them" in line and "spanning tree's" in line and "parallel_inverse_dynamics" in line


@pytest.mark.parametrize("name", ["four_bar", "stewart"])
def test_dynamics_at_a_closed_state_adds_the_mechanisms_actuated_forces(name):
    """The actuated forces printed reproduce the prescribed motion through constrained
    forward dynamics (the KKT system, a second algorithm), the passive joints' zero."""
    robot = cbkit.load_robot(name)
    rng = np.random.default_rng(3)
    n_a = len(robot.actuated_variables)
    qd_a, qdd_a = rng.uniform(-0.3, 0.3, n_a), rng.uniform(-0.5, 0.5, n_a)
    r = cli(["dynamics", name, "--radians", "--rates", *qd_a, "--accelerations", *qdd_a, "--json"])
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    q = robot.home
    qd = loops.velocity_closure(robot, q, qd_a)
    qdd = loops.acceleration_closure(robot, q, qd, qdd_a)
    tau = np.array(out["mechanism"]["tau"])
    passive = np.setdiff1d(np.arange(robot.nv), robot.actuated_variables)
    assert np.all(tau[passive] == 0)
    d = cbkit.constrained_forward_dynamics(robot, q, qd, tau)
    np.testing.assert_allclose(d.qdd, qdd, atol=1e-9 * max(1.0, np.abs(qdd).max()))
    for loop, wrench in loops.loop_forces(robot, q, d.forces).items():
        np.testing.assert_allclose(out["mechanism"]["loop_forces"][loop], wrench,
                                   atol=1e-9 * max(1.0, np.abs(wrench).max()))
    r = cli(["dynamics", name, "--radians", "--rates", *qd_a, "--accelerations", *qdd_a])
    assert "the closed mechanism: actuated forces" in r.stdout


def test_dynamics_at_an_open_state_prints_no_mechanism_forces():
    r = cli(["dynamics", "four_bar", "30", "0", "0", "--json"])
    assert r.returncode == 0
    assert "mechanism" not in json.loads(r.stdout)
    assert "spanning tree's" in _notes(r.stderr)[0]


def test_a_thesis_robot_gets_no_note():
    for command in (["fk", "bendix_aa_cnc"], ["dynamics", "unimate_2000"]):
        r = cli(command)
        assert r.returncode == 0 and not _notes(r.stderr)


def test_draw_assembles_the_actuated_values(tmp_path):
    robot = cbkit.load_robot("stewart")
    legs = [0.9] * len(robot.actuated_variables)
    out = tmp_path / "s.png"
    r = cli(["draw", "stewart", *legs, "-o", out])
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 10_000
    (line,) = _notes(r.stderr)
    assert "6 loops" in line and "closed mechanism's" in line
    q = cbkit.assemble(robot, legs)
    assert str(np.round(q, 6).tolist()) in r.stdout


@pytest.mark.parametrize("command", [["ik", "four_bar", "0.3", "0.2", "0"], ["sweep", "four_bar", "--steps", "3"]])
def test_ik_and_sweep_say_they_work_on_the_spanning_tree(command, tmp_path):
    if command[0] == "sweep":
        command = command + ["--out", str(tmp_path)]
    r = cli(command)
    assert r.returncode in (0, 1), r.stderr
    (line,) = _notes(r.stderr)
    assert "spanning tree" in line


def test_validate_and_compare_and_baseline_say_the_engines_take_the_spanning_tree(tmp_path):
    r = cli(["validate", "four_bar", "--states", "3", "--engines", "pinocchio", "--report", tmp_path / "v",
             "--no-progress"])
    assert r.returncode == 0, r.stderr
    (line,) = _notes(r.stderr)
    assert "spanning tree" in line and "loops_check" in line
    urdf = tmp_path / "four_bar.urdf"
    assert cli(["export-urdf", "four_bar", "-o", urdf]).returncode == 0
    r = cli(["compare", "four_bar", urdf, "--states", "3"])
    assert r.returncode == 0, r.stderr
    assert len([n for n in _notes(r.stderr) if "loops_check" in n]) == 1
    r = cli(["baseline", "four_bar", "-o", tmp_path / "b.json", "--states", "3"])
    assert r.returncode == 0, r.stderr
    assert len([n for n in _notes(r.stderr) if "loop definitions" in n and "J_c^T f" in n]) == 1
    r = cli(["validate", "bendix_aa_cnc", "--states", "3", "--engines", "pinocchio", "--report", tmp_path / "w",
             "--no-progress"])
    assert not _notes(r.stderr)


def test_check_and_diff_say_they_take_the_spanning_tree(tmp_path):
    base = tmp_path / "b.json"
    assert cli(["baseline", "four_bar", "-o", base, "--states", "3"]).returncode == 0
    r = cli(["check", base, "four_bar"])
    assert r.returncode == 0, r.stderr
    assert len([n for n in _notes(r.stderr) if "spanning tree" in n and "J_c^T f" in n]) == 1
    r = cli(["diff", "four_bar", "four_bar", "--states", "3"])
    assert r.returncode == 0, r.stderr
    notes = _notes(r.stderr)
    assert len(notes) == 2 and all("loop closures by definition" in n for n in notes)
    assert "Loop closures (type, frames and where they sit" in r.stdout and "the same: coupler" in r.stdout
    r = cli(["diff", "cincinnati_t3", "cincinnati_t3", "--states", "3"])
    assert r.returncode == 0 and not _notes(r.stderr)


# -- compare MECHANISM: the closures against the engines --------------------------------------

def test_compare_of_a_mechanism_compares_its_constrained_dynamics_and_names_the_softness(tmp_path):
    pytest.importorskip("pinocchio", reason="the rigid reference")
    pytest.importorskip("mujoco", reason="the soft engine whose softness the verdict names")
    r = cli(["compare", "four_bar", "--engines", "pinocchio,mujoco", "--states", "8", "--report", tmp_path])
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.startswith("# Planar four-bar: agree")
    assert "unexplained" not in r.stdout
    lines = {line.split(":")[0][2:]: line for line in r.stdout.splitlines() if line.startswith("- ")}
    assert lines["pinocchio"].startswith("- pinocchio: agree, rigid, to the tolerance 1e-09")
    assert "agree within its softness, the cause of the difference: MuJoCo's soft equality constraints" in lines["mujoco"]
    assert "drake: skipped: not installed or not asked for" in lines["drake"]
    data = json.loads((tmp_path / "compare.json").read_text())
    assert data["verdict"] == "agree" and data["exit_code"] == 0
    pin = next(c for c in data["checks"] if c["engine"] == "pinocchio" and c["quantity"] == "qdd")
    assert pin["states"] == 8 and 0 <= pin["error"] < 1e-12
    mj = next(c for c in data["checks"] if c["engine"] == "mujoco" and c["quantity"] == "qdd")
    assert mj["bound"] / 100 < mj["error"] <= mj["bound"] < 0.01


def test_compare_of_a_robot_file_with_loops_is_the_mechanism_comparison(tmp_path):
    from cbkit.robotfile import robot_to_toml

    path = tmp_path / "mine.toml"
    path.write_text(robot_to_toml(cbkit.load_robot("slider_crank")))
    r = cli(["compare", path, "--engines", "pinocchio", "--states", "5"])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "| pinocchio | qdd | 5 |" in r.stdout


def test_compare_of_an_mjcf_with_a_connect_is_the_mechanism_comparison(tmp_path):
    """An MJCF four-bar written by hand (its connect a loop closure), not by cbkit: compare
    takes the closed mechanism, says whose reading the engines hold, and agrees with
    Pinocchio exactly (before: exit 2, the engines' open-tree reader refused the connect)."""
    from tests.test_mjcf_loops import FOUR_BAR, MOTOR

    path = tmp_path / "four_bar.xml"
    path.write_text(FOUR_BAR.replace("EQUALITY", '<connect name="pin" site1="tip" site2="eye"/>')
                    .replace("ACTUATOR", MOTOR))
    r = cli(["compare", path, "--engines", "pinocchio", "--states", "5"])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "1 loop closure(s) (pin)" in r.stderr and "not the file itself" in r.stderr
    assert "| pinocchio | qdd | 5 |" in r.stdout and "pinocchio: agree, rigid" in r.stdout


def test_compare_of_a_mechanism_that_cbkit_gets_wrong_disagrees_exit_1(monkeypatch):
    pytest.importorskip("mujoco", reason="the soft engine beyond whose softness cbkit then is")
    real = loops.constrained_forward_dynamics

    def off(*args, **kwargs):
        d = real(*args, **kwargs)
        return loops.ConstrainedDynamics(d.qdd * 1.05, d.forces)

    monkeypatch.setattr(loops, "constrained_forward_dynamics", off)
    r = cli(["compare", "five_bar", "--engines", "pinocchio,mujoco", "--states", "5"])
    assert r.returncode == 1, r.stdout
    assert r.stdout.startswith("# Planar five-bar: disagree")
    assert "- pinocchio: disagree, rigid" in r.stdout and "- mujoco: disagree: beyond the softness of MuJoCo's" in r.stdout


def test_compare_of_a_mechanism_an_engine_refuses_is_not_compared_exit_2(tmp_path):
    from dataclasses import replace

    from cbkit.model import Loop
    from cbkit.robotfile import robot_to_toml

    robot = cbkit.load_robot("four_bar")
    path = tmp_path / "hinge.toml"
    path.write_text(robot_to_toml(replace(robot, loops=(Loop("coupler", "hinge", ("coupler_tip", "rocker_tip")),))))
    r = cli(["compare", path, "--engines", "pinocchio", "--states", "3"])
    assert r.returncode == 2, r.stdout
    assert r.stdout.startswith("# Planar four-bar: not compared")
    assert "- pinocchio: not compared: pinocchio: Planar four-bar: loop 'coupler': Pinocchio has no rigid hinge" in r.stdout


@pytest.mark.parametrize("option", [["--tip", "x"], ["--floating"], ["--gravity", "3"], ["--jobs", "2"]])
def test_compare_of_a_mechanism_refuses_the_tree_options_in_one_line(option):
    r = cli(["compare", "four_bar", "--engines", "pinocchio", *option])
    assert r.returncode == 2 and not r.stdout
    assert len(r.stderr.strip().splitlines()) == 1 and "not for a mechanism" in r.stderr


# -- diff, baseline and check of a mechanism: the loop definitions and the closed dynamics ----

def _variant(tmp_path, name: str, old: str, new: str):
    from importlib import resources

    # the installed package's file (cbkit.robots), not a checkout's: CI runs on a built wheel
    text = (resources.files("cbkit.robots") / "mechanisms" / "four_bar.toml").read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return path


def test_diff_names_a_changed_loop_and_the_actuated_set(tmp_path):
    base = _variant(tmp_path, "a.toml", 'type = "point"', 'type = "point"')
    hinge = _variant(tmp_path, "b.toml", 'type = "point"', 'type = "hinge"')
    r = cli(["diff", base, hinge, "--states", "3"])
    assert r.returncode == 1, r.stdout + r.stderr
    assert "- **loop 'coupler': type: point -> hinge**" in r.stdout
    assert r.stdout.startswith(f"# {base} vs {hinge}: 1 parameter(s) differ")
    both = _variant(tmp_path, "c.toml", '"crank",\n]', '"crank",\n    "rocker",\n]')
    r = cli(["diff", base, both, "--states", "3"])
    assert r.returncode == 1 and "- **actuated: crank -> crank, rocker**" in r.stdout


def test_diff_of_a_moved_loop_frame_and_of_a_removed_loop(tmp_path):
    from dataclasses import replace

    from cbkit.validation.diff import diff_robots

    a = cbkit.load_robot("four_bar")
    f = a.frames[1]
    pose = np.array(f.pose, float).reshape(4, 4)
    pose[0, 3] += 0.01
    moved = replace(a, frames=(a.frames[0], replace(f, pose=tuple(pose.ravel()))))
    d = diff_robots(a, moved, states=3)
    assert d.loops == (f"loop 'coupler': frame 'rocker_tip' moved on rocker_link: xyz [{pose[0, 3] - 0.01:g}, 0, 0] -> "
                       f"[{pose[0, 3]:g}, 0, 0]",) and not d.identical
    pose[0, 3] -= 0.01 - 1e-13  # below the robots' 1e-9 of their length: the same
    assert diff_robots(a, replace(moved, frames=(a.frames[0], replace(f, pose=tuple(pose.ravel())))), states=3).identical
    d = diff_robots(a, replace(a, loops=()), states=3)
    assert d.loops[0] == "loop 'coupler': removed (in A only: point between coupler_tip, rocker_tip)"


def test_a_mechanisms_baseline_records_and_checks_its_closed_dynamics(tmp_path):
    from cbkit.validation.regression import check_baseline_file, read_baseline_file

    path = _variant(tmp_path, "m.toml", 'type = "point"', 'type = "point"')
    base = tmp_path / "b.json"
    assert cli(["baseline", path, "-o", base, "--states", "4"]).returncode == 0
    mech = read_baseline_file(base)["mechanism"]
    assert [l["name"] for l in mech["loops"]] == ["coupler"] and mech["actuated"] == ["crank"]
    robot = cbkit.load_robot(path)
    # the stored closed states close the loops (to the 12 digits stored) and hold the mechanism's dynamics
    assert np.abs(loops.closure_residual(robot, mech["q"])).max() < 1e-10
    assert np.abs(loops.closure_jacobian(robot, mech["q"]) @ mech["qd"][..., None]).max() < 1e-10
    d = loops.constrained_forward_dynamics(robot, mech["q"], mech["qd"], mech["tau"])
    assert np.abs(d.qdd - mech["results"]["qdd"]).max() < 1e-9 * max(1, np.abs(d.qdd).max())
    report = check_baseline_file(base, robot)
    assert report.passed and report.errors["mechanism qdd"] < 1e-10 and "mechanism constraint_force" in report.errors
    # a changed closure: named, and the closed dynamics move (the tree's do not)
    weld = _variant(tmp_path, "m.toml", 'type = "point"', 'type = "weld"')
    r = cli(["check", base, weld])
    assert r.returncode == 1, r.stdout + r.stderr
    assert "- loop 'coupler': type: point -> weld" in r.stdout
    assert "| mechanism qdd |" in r.stdout and "| tau |" not in r.stdout


def test_a_baseline_of_a_tree_checked_against_a_mechanism_says_the_loops_are_not_recorded(tmp_path):
    from dataclasses import replace

    from cbkit.validation.regression import baseline_record, check_baseline_file, write_baseline_file

    robot = cbkit.load_robot("four_bar")
    write_baseline_file(tmp_path / "t.json", baseline_record(replace(robot, loops=(), actuated=None), 3))
    report = check_baseline_file(tmp_path / "t.json", robot)
    assert not report.passed
    assert report.changes[-1].startswith("the model has loop closures (coupler) that the baseline does not record")


@pytest.mark.parametrize("edit, message", [
    (lambda m: m.pop("tau"), "'mechanism' misses tau"),
    (lambda m: m["results"]["qdd"][0].__setitem__(0, "x"), "'mechanism.results.qdd' holds 'x', not a number"),
    (lambda m: m["qd"].pop(), "the mechanism's states disagree in shape"),
    (lambda m: m["loops"][0].__setitem__("ratio", None), "'mechanism.loops[0].ratio' must be a finite number"),
    (lambda m: m["loops"][0]["frames"][0].__setitem__("xyz", [0, 0]), "frames[0].xyz' must be 3 numbers"),
])
def test_a_corrupt_mechanism_record_is_one_line_naming_the_key(tmp_path, edit, message):
    from cbkit.validation.regression import BaselineError, baseline_record, read_baseline_file, write_baseline_file

    path = tmp_path / "b.json"
    write_baseline_file(path, baseline_record(cbkit.load_robot("four_bar"), 3))
    data = json.loads(path.read_text())
    edit(data["mechanism"])
    path.write_text(json.dumps(data))
    with pytest.raises(BaselineError, match=message.replace("(", r"\(").replace("[", r"\[")):
        read_baseline_file(path)


def test_compare_of_a_mechanism_that_cannot_assemble_or_of_absurd_states_is_one_line_exit_2(tmp_path):
    far = _variant(tmp_path, "far.toml", 'name = "rocker_tip"\nlink = "rocker_link"\nxyz = [\n    0.3,',
                   'name = "rocker_tip"\nlink = "rocker_link"\nxyz = [\n    5.0,')
    r = cli(["compare", far, "--engines", "pinocchio"])
    assert r.returncode == 2 and not r.stdout
    assert len(r.stderr.strip().splitlines()) == 1 and "loop 'coupler'" in r.stderr
    r = cli(["compare", "stewart", "--engines", "pinocchio", "--states", "100000000000"])
    assert r.returncode == 2 and not r.stdout and "--states" in r.stderr
