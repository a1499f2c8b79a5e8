"""The validation suite (cbkit.validation.suite, run, report): its one error metric, checks
that catch a broken solver and name robot, check and scenario, ``validate_robot``'s
numbers, and the report's lines."""

from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest

import cbkit.dynamics
from cbkit.cli import main
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.errors import CBKitWarning
from cbkit.validation.suite import run_checks, scaled_error, check_result, scenarios

from tests.helpers import cli, FLOATING, quiet_import


def test_passes_on_a_random_chain():
    results = run_checks(cbkit.random_robot(7), states=50, seed=1)
    assert results and all(r.passed for r in results)
    assert {r.scenario for r in results} >= {"random", "edges"}


def test_scaled_error_is_relative_above_one():
    ref = np.array([[100.0, 0.0], [0.5, 0.0]])
    val = ref + np.array([[1.0, 0.0], [0.1, 0.0]])
    abs_err, rel_err = scaled_error(val, ref)
    np.testing.assert_allclose(abs_err, [1.0, 0.1])
    np.testing.assert_allclose(rel_err, [0.01, 0.1])


def test_broken_solver_fails_loudly(monkeypatch, tmp_path, capsys):
    real = cbkit.dynamics._recursive

    def flipped(loads, parents):  # a sign error in the recursion's moments
        forces, moments = real(loads, parents)
        return forces, -moments

    monkeypatch.setattr(cbkit.dynamics, "_recursive", flipped)
    status = main(["validate", "ibm_7576_scara", "--states", "20", "--report", str(tmp_path), "--no-progress",
                   "--junit", str(tmp_path / "junit.xml")])
    assert status == 1
    out = capsys.readouterr().out
    assert "FAILED: IBM 7576 SCARA / moments (recursive, numpy) / random" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["passed"] is False
    failed = [c for c in summary["robots"]["ibm_7576_scara"]["checks"] if not c["passed"]]
    assert {c["check"] for c in failed} >= {"moments (recursive, numpy)", "matrix vs recursive (numpy)"}
    assert "moments (matrix)" not in {c["check"] for c in failed}
    assert "moments (recursive, compiled)" not in {c["check"] for c in failed}
    report = (tmp_path / "report.md").read_text()
    assert "**IBM 7576 SCARA** / moments (recursive, numpy) / random" in report
    assert "<failure" in (tmp_path / "junit.xml").read_text()


def test_validate_writes_the_report(tmp_path, capsys):
    assert main(["validate", "unimate_2000", "--states", "30", "--report", str(tmp_path), "--no-progress"]) == 0
    html = (tmp_path / "report.html").read_text()
    assert "data:image/png;base64," in html and "Thesis formulation" in html
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["passed"] and summary["environment"]["pinocchio"]


def test_validate_prints_the_engine_matrix_and_one_count_everywhere(tmp_path, capsys):
    """Default output: the matrix (robot x engine x FK/tau/M/g), a line for cbkit's own
    checks and one for the probes, the count; -v adds every check. The count is the same
    on the command line, in report.md, report.html, summary.json and the JUnit file."""
    import re
    import xml.etree.ElementTree as ET

    args = ["validate", "ibm_7576_scara", "cincinnati_t3", "--states", "20", "--report", str(tmp_path), "--no-progress",
            "--junit", str(tmp_path / "junit.xml"), "--engines", "pinocchio,mujoco"]
    assert main(args) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert len(lines) < 30, out
    rows = [line.split() for line in lines if re.match(r"^(IBM 7576 SCARA|Cincinnati Milacron T3|\s+)\s+(pinocchio|mujoco|engines pairwise)\s", line)]
    assert len(rows) == 6  # two robots x (two engines and the pair)
    assert all(float(v) < 1e-12 for row in rows for v in row[-4:])
    counted = re.search(r"^(\d+) checks and (\d+) probes: (\d+) failed", out, re.M)
    checks, probes, failed = map(int, counted.groups())
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["counts"]["checks"], summary["counts"]["probes"], summary["counts"]["checks_failed"]) == (checks, probes, 0)
    assert checks == sum(len(r["checks"]) for r in summary["robots"].values()) and probes == len(summary["probes"])
    assert f"{checks} checks and {probes} probes: 0 failed" in (tmp_path / "report.md").read_text()
    assert f"{checks} checks and {probes} probes: 0 failed" in (tmp_path / "report.html").read_text()
    junit = ET.parse(tmp_path / "junit.xml").getroot()
    assert sum(int(s.get("tests")) for s in junit.iter("testsuite")) == checks + probes
    assert "ok   FK [pinocchio]" not in out
    assert main(args + ["-v"]) == 0
    verbose = capsys.readouterr().out
    assert "ok   FK [pinocchio]" in verbose and f"{checks} checks and {probes} probes: 0 failed" in verbose


def test_validate_urdf_and_random_robots(tmp_path, capsys):
    from cbkit.converters.example_robots import example_robot_urdf

    ur5 = str(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"))
    status = main(["validate", "--urdf", ur5, "--tip", "tool0", "--random-robots", "2", "--states", "40",
                   "--report", str(tmp_path), "--no-progress"])
    assert status == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["robots"]) == {ur5, "random-0", "random-1"}
    checks = {c["check"] for c in summary["robots"][ur5]["checks"]}
    assert {"original URDF: tau", "original URDF: tip frame", "original URDF: moments"} <= checks


def test_broken_compiled_kernel_fails_loudly(monkeypatch, tmp_path, capsys):
    from cbkit import _kernels

    real = _kernels.rnea

    def flipped(*args, **kwargs):  # a sign error in the compiled tau
        tau, forces, moments = real(*args, **kwargs)
        return -tau, forces, moments

    monkeypatch.setattr(_kernels, "rnea", flipped)
    status = main(["validate", "cincinnati_t3", "--states", "20", "--report", str(tmp_path), "--no-progress"])
    assert status == 1
    out = capsys.readouterr().out
    assert "FAILED: Cincinnati Milacron T3 / tau (recursive, compiled) / random" in out
    assert "tau (recursive, numpy)" not in out.split("FAILED")[-1]


def _scaled_robot(robot, length, mass):
    import dataclasses

    joints = [dataclasses.replace(j, h=j.h * length, r=j.r * length, a=j.a * length,
                                  limits=tuple(v * length for v in j.limits) if j.type.value == "P" else j.limits)
              for j in robot.joints]
    links = [dataclasses.replace(l, mass=l.mass * mass, inertia=tuple(v * mass * length ** 2 for v in l.inertia),
                                 com=None if l.com is None else tuple(v * length for v in l.com)) for l in robot.links]
    return dataclasses.replace(robot, joints=tuple(joints), links=tuple(links), payload=robot.payload * mass)


def test_the_metric_scales_with_the_robot():
    """The T3 shrunk to micrometres and nanograms: the thesis formulation, known to be wrong
    in its inertial terms, scored below 1e-9 under the old metric max(1, |reference|)
    (absolute below 1 N m) and would have passed. With the robot's floors it is judged
    against its own magnitudes: at unit rates the inertial share of the loads shrinks like
    L w^2 / g (4e-7 here), and the thesis formulation fails the 1e-9 tolerance by that
    much; cbkit still agrees with Pinocchio on the shrunk robot."""
    from cbkit.validation.suite import robot_floors

    small = _scaled_robot(cbkit.load_robot("cincinnati_t3"), 1e-6, 1e-9)
    rng = np.random.default_rng(3)
    q = rng.uniform(small.limits[:, 0], small.limits[:, 1], (50, small.dof))
    qd, qdd = rng.uniform(-2, 2, q.shape), rng.uniform(-2, 2, q.shape)
    exact = cbkit.inverse_dynamics(small, q, qd, qdd).tau
    thesis = cbkit.inverse_dynamics(small, q, qd, qdd, formulation="thesis").tau
    assert scaled_error(thesis, exact)[1].max() < 1e-9  # the old metric: would pass
    assert scaled_error(thesis, exact, robot_floors(small)["tau"])[1].max() > 1e-7
    results = run_checks(small, states=20, seed=2, engines=("pinocchio",))
    # forward dynamics is left out: its input tau is almost all weight (g / (L w^2) = 2e6),
    # so tau - b cancels six digits before M^-1 amplifies them, in any engine: the problem's
    # conditioning, not the metric's
    bad = [(r.check, r.max_rel) for r in results if not r.passed and r.quantity != "FD"]
    assert not bad and len(results) > 40


def test_validate_robot_reports_real_numbers(monkeypatch):
    from cbkit.validation import run as run_module

    robot = cbkit.load_robot("ibm_7576_scara")
    rep = run_module.validate_robot("ibm_7576_scara", robot, states=4, seed=3, engines=("pinocchio",))
    assert rep.passed and rep.key == "ibm_7576_scara" and rep.robot is robot
    assert {r.engine for r in rep.results} == {"pinocchio", ""}
    assert all(np.isfinite(r.max_rel) and r.max_rel <= r.tolerance and r.states > 0 for r in rep.results)
    assert {r.quantity for r in rep.results if r.engine == "pinocchio"} >= {"FK", "tau", "M"}
    # the report's sweep: cbkit's tau along the thesis sweep, and Pinocchio's, agree
    assert rep.sweep_variable == "theta2" and rep.sweep_tau.shape == rep.sweep_tau_pinocchio.shape
    np.testing.assert_allclose(rep.sweep_tau, rep.sweep_tau_pinocchio, rtol=1e-9, atol=1e-9)
    # engines holding another robot (link 4 heavier): the engine checks fail, by name
    heavier = dataclasses.replace(robot, links=robot.links[:3] + (dataclasses.replace(robot.links[3], mass=3.0),))
    real = run_module.robot_engines
    monkeypatch.setattr(run_module, "robot_engines", lambda r, names: real(heavier, names))
    bad = run_module.validate_robot("ibm_7576_scara", robot, states=4, seed=3, engines=("pinocchio",))
    failed = {r.quantity for r in bad.results if not r.passed}
    assert not bad.passed and {"tau", "M"} <= failed and "FK" not in failed


def test_validate_urdf_where_a_link_and_a_joint_share_a_name(tmp_path):
    """b1-z1.urdf (example-robot-data): buildReducedModel raised 'Several frames match the
    filter'; off-chain joints are now held at zero in the full model."""
    from cbkit.validation.run import run_validation

    path = example_robot_urdf("b1_description/urdf/b1-z1.urdf")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)
        status = run_validation([], states=5, report_dir=None, progress=False, urdf=str(path), tip_link="gripperMover",
                                engines=("pinocchio",), probes=False)
    assert status == 0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_the_error_metric_makes_a_non_finite_state_infinitely_wrong(bad):
    """scaled_error, the one metric: a state with NaN or an infinity on either side (or
    both alike, where |a - b| is NaN) has an infinite error; the finite states keep
    theirs (measured against a hand calculation)."""
    ref = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    val = ref + np.array([[1e-12, 0.0], [0.0, 0.0], [0.0, 0.0]])
    val[1, 0] = bad
    both = ref.copy()
    both[2, 1] = bad
    for a, b in ((val, ref), (ref, val), (both, both)):
        abs_err, rel = scaled_error(a, b)
        bad_state = 1 if a is val or b is val else 2
        assert np.isinf(rel[bad_state]) and np.isinf(abs_err[bad_state])
        assert not np.isnan(rel).any()
    _, rel = scaled_error(val, ref)
    assert rel[0] == pytest.approx(1e-12 / 2.0, rel=1e-3) and rel[2] == 0.0


def test_an_overflowing_difference_is_infinitely_wrong_not_nan():
    big = np.array([[1e308, -1e308]])
    abs_err, rel = scaled_error(big, -big)
    assert np.isinf(rel).all() and np.isinf(abs_err).all()


def test_a_check_of_nan_against_nan_fails_validate():
    """The validation suite's check (what ``validate`` reports): NaN against NaN fails."""
    robot = cbkit.load_robot("unimate_2000")
    scen = scenarios(robot, 3, 0)[1]
    nan = np.full((3, robot.nv), np.nan)
    r = check_result(robot, "tau [test]", scen, nan, nan, "tau")
    assert not r.passed and np.isinf(r.max_rel)
    good = check_result(robot, "tau [test]", scen, np.ones((3, robot.nv)), np.ones((3, robot.nv)), "tau")
    assert good.passed and good.max_rel == 0.0


def test_reports_name_the_file_and_say_floating():
    """The validation report's first line names the URDF file and says floating (it said
    "1 robots"), and a floating robot's few own checks are explained."""
    from types import SimpleNamespace

    from cbkit.validation.report import own_checks_note, robots_phrase

    path = example_robot_urdf(FLOATING["solo12"])
    robot = quiet_import(path, floating=True)
    rep = SimpleNamespace(robot=robot, results=[SimpleNamespace(quantity="")] * 3)
    assert robots_phrase([rep]) == "1 robot: solo12.urdf (solo), floating"
    assert own_checks_note(rep).startswith("solo12.urdf (solo), floating: 3 of cbkit's own checks (a floating base: no ")
    fixed = SimpleNamespace(robot=cbkit.load_robot("cincinnati_t3"), results=[])
    assert robots_phrase([fixed, rep]) == "2 robots (solo12.urdf (solo), floating among them)"
    assert own_checks_note(fixed) == ""


def test_validate_refuses_frames_it_would_not_use(tmp_path):
    """``validate --urdf ARM --frame L`` on a serial arm (checked as one chain, whose
    Jacobian is its tip's): one line saying so, not a silent run on the tip."""
    from tests.helpers import ARM

    path = tmp_path / "arm.urdf"
    path.write_text(ARM)
    r = cli(["validate", "--urdf", path, "--frame", "l1", "--engines", "pinocchio", "--states", "2", "--report",
             tmp_path / "r"])
    assert r.returncode == 2 and "--frame l1" in r.stderr and "one chain" in r.stderr and "(l2)" in r.stderr, r.stderr
    assert not (tmp_path / "r").exists()
