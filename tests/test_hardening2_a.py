"""Hardening II (issue 23), the validation side: no NaN that agrees (item 1), no baseline
that lies (item 2), diff judged against the robot's own magnitudes (item 6), an engine
that aborts costs one row, not the run (item 8), every report file through the atomic
writer (item 10). The reproducers of the issue, called in-process."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cbkit
from cbkit.validation.suite import check_result, scaled_error, scenarios

from conftest import cli

ARM = """<robot name="arm">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.2"/><mass value="2"/>
    <inertia ixx="0.03" iyy="0.03" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
    <inertia ixx="0.002" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
</robot>"""

#: the issue's URDFs of item 1: a prismatic limit of 1e300, an origin of 1e300
HUGE = {
    "prismatic_limit": ARM.replace('type="revolute"><parent link="l1"', 'type="prismatic"><parent link="l1"')
                          .replace('lower="-2" upper="2"', 'lower="-1e300" upper="1e300"'),
    "origin": ARM.replace('origin xyz="0 0 0.4"', 'origin xyz="0 0 1e300"'),
}


def _one_line_error(r, *words):
    assert r.returncode == 2, (r.returncode, r.stdout[-500:], r.stderr)
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    for w in words:
        assert w in r.stderr, (w, r.stderr)


# ----------------------------------------------------------------------------- item 1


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


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
@pytest.mark.parametrize("command", ["compare", "baseline"])
def test_non_finite_gravity_is_refused_naming_the_option(tmp_path, command, value):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(ARM)
    args = [command, urdf, f"--gravity={value}"] + (["-o", tmp_path / "b.json"] if command == "baseline" else [])
    _one_line_error(cli(args), "--gravity", value.lstrip("-"))
    assert not (tmp_path / "b.json").exists()


@pytest.mark.parametrize("kind", sorted(HUGE))
@pytest.mark.parametrize("tip", [None, "l2"])
def test_a_urdf_of_1e300_never_agrees(tmp_path, kind, tip):
    """The engines return infinities or NaN on these files: compare reports a
    disagreement (the engine's failure), never "agree"; no NaN cell."""
    urdf = tmp_path / f"{kind}.urdf"
    urdf.write_text(HUGE[kind])
    r = cli(["compare", urdf, "--states", "3", "--engines", "pinocchio,mujoco"] + (["--tip", tip] if tip else []))
    first = r.stdout.splitlines()[0] if r.stdout else ""
    assert r.returncode == 1 and "agree" not in first.replace("DISAGREE", ""), (r.returncode, first, r.stderr)
    table = [line for line in r.stdout.splitlines() if line.startswith("| pinocchio vs")]
    assert table and "nan" not in " ".join(table)
    assert "Warning" not in r.stderr


def test_validate_with_an_engine_returning_nan_fails(monkeypatch, tmp_path):
    """``validate`` where Pinocchio's inverse dynamics returns NaN: its tau checks fail,
    exit 1 (they passed as NaN <= tol is false only by luck of the comparison's sign)."""
    from cbkit.validation.engines.pinocchio_engine import PinocchioEngine

    original = PinocchioEngine.inverse_dynamics
    monkeypatch.setattr(PinocchioEngine, "inverse_dynamics", lambda self, q, qd, qdd: original(self, q, qd, qdd) * np.nan)
    r = cli(["validate", "unimate_2000", "--states", "3", "--engines", "pinocchio", "--no-progress",
             "--report", tmp_path / "report"])
    assert r.returncode == 1, (r.stdout[-2000:], r.stderr)
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    text = json.dumps(summary)
    assert "tau [pinocchio]" in text


def test_assert_engines_agree_fails_on_a_non_finite_file(tmp_path):
    """The pytest plugin's assertion (cbkit.validation.testing) on the 1e300 origin."""
    from cbkit.validation.testing import assert_engines_agree

    urdf = tmp_path / "origin.urdf"
    urdf.write_text(HUGE["origin"])
    with pytest.raises(AssertionError, match="DISAGREE"):
        assert_engines_agree(str(urdf), engines=("pinocchio", "mujoco"), states=3)
