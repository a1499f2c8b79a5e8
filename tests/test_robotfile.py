"""Robot files: round trips and every malformed-file case of the conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cbkit
from conftest import BUNDLED, cli

GOOD = """
name = "two links"
source = "test"
gravity = 9.81
payload = 1.0

[[joints]]
type = "R"
theta = 30.0
h = 0.5
r = 0.2
alpha = 90.0
beta = 0.0
limits = [-120.0, 120.0]
mass = 1.4
inertia = [2.0, 2.0, 0.5, 0.0, 0.0, 0.0]
mu = 0.5

[[joints]]
type = "S"
theta = 10.0
a = 0.4
phi = 5.0
alpha = 0.0
beta = 0.0
limits = [-90.0, 90.0]
phi_limits = [-30.0, 30.0]
mass = 2.0
inertia = [1.0, 1.0, 1.0, 0.1, 0.0, 0.0]
com = [0.0, 0.0, 0.2]
"""


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_round_trip(name, tmp_path):
    robot = cbkit.load_robot(name)
    path = tmp_path / f"{name}.toml"
    cbkit.write_robot(robot, path)
    again = cbkit.load_robot(path)
    assert again == robot
    assert cbkit.robot_to_toml(again) == cbkit.robot_to_toml(robot)


def test_random_robot_round_trip():
    """A robot made in code may hold radians with no exact decimal-degree image: the
    first write moves an angle by at most one ulp; from then on it is exact."""
    for seed in range(20):
        robot = cbkit.random_robot(seed)
        once = cbkit.robot_from_toml(cbkit.robot_to_toml(robot))
        assert cbkit.robot_from_toml(cbkit.robot_to_toml(once)) == once
        for a, b in zip(robot.joints, once.joints):
            for key in ("theta", "h", "r", "alpha", "beta", "a", "phi"):
                assert abs(getattr(a, key) - getattr(b, key)) <= 4.5e-16
        assert robot.links == once.links


def test_units_are_converted():
    robot = cbkit.robot_from_toml(GOOD)
    assert robot.joints[0].theta == math.radians(30.0)
    assert robot.joints[0].limits == (math.radians(-120.0), math.radians(120.0))
    assert robot.joints[1].phi == math.radians(5.0)
    assert robot.dof == 3 and robot.variable_names == ("theta1", "theta2", "phi2")
    np.testing.assert_allclose(robot.home, np.deg2rad([30.0, 10.0, 5.0]))
    assert robot.links[1].com == (0.0, 0.0, 0.2) and robot.links[1].mu is None


def test_thesis_values_are_in_the_files():
    t3 = cbkit.load_robot("cincinnati_t3")
    assert t3.payload == 25.0 and [l.mass for l in t3.links] == [1.4, 6.8, 6.8, 1.8, 1.4, 2.6]
    rms = cbkit.load_robot("space_shuttle_rms")
    assert rms.gravity == 0.0 and rms.payload == 100.0
    uni = cbkit.load_robot("unimate_2000")
    assert uni.joint_types[0] is cbkit.JointType.S and uni.joints[0].a == 1.0
    sweeps = {n: cbkit.load_robot(n).settings["sweep"]["variable"] for n in BUNDLED}
    assert sweeps == {"cincinnati_t3": "theta3", "bendix_aa_cnc": "h3", "unimate_2000": "phi1",
                      "ibm_7576_scara": "theta2", "space_shuttle_rms": "theta2"}


def _replace(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


BAD = {
    "unknown key": (lambda t: _replace(t, "mu = 0.5", "mu = 0.5\ncolour = 3"), "joint 1, key 'colour'"),
    "unknown top key": (lambda t: "speed = 1\n" + t, "key 'speed'"),
    "missing key": (lambda t: _replace(t, "h = 0.5\n", ""), "joint 1, key 'h': is missing"),
    "missing name": (lambda t: _replace(t, 'name = "two links"\n', ""), "key 'name': is missing"),
    "wrong type": (lambda t: _replace(t, "r = 0.2", 'r = "far"'), "joint 1, key 'r': must be a number"),
    "NaN": (lambda t: _replace(t, "a = 0.4", "a = nan"), "joint 2, key 'a': must be finite"),
    "inf": (lambda t: _replace(t, "beta = 0.0", "beta = inf"), "joint 1, key 'beta': must be finite"),
    "negative mass": (lambda t: _replace(t, "mass = 2.0", "mass = -2.0"), "joint 2, key 'mass': must be >= 0"),
    "mu outside": (lambda t: _replace(t, "mu = 0.5", "mu = 1.5"), "joint 1, key 'mu': must be in [0, 1]"),
    "not PSD": (lambda t: _replace(t, "[1.0, 1.0, 1.0, 0.1", "[1.0, 1.0, 1.0, 3.0"), "joint 2, key 'inertia': is not positive semidefinite"),
    "lo > hi": (lambda t: _replace(t, "[-30.0, 30.0]", "[30.0, -30.0]"), "joint 2, key 'phi_limits': lo > hi"),
    "bad type": (lambda t: _replace(t, 'type = "S"', 'type = "Q"'), "joint 2, key 'type': must be one of"),
    "mu and com": (lambda t: _replace(t, "com = [0.0, 0.0, 0.2]", "com = [0.0, 0.0, 0.2]\nmu = 0.3"), "joint 2, key 'mu': give exactly one"),
    "S with h": (lambda t: _replace(t, "a = 0.4", "a = 0.4\nh = 1.0"), "joint 2, key 'h': is not a key of a S joint"),
    "not TOML": (lambda t: t + "\n[[joints]\n", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_file_is_rejected_with_file_joint_and_key(case, tmp_path):
    mutate, expected = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(mutate(GOOD))
    with pytest.raises(cbkit.RobotFileError) as info:
        cbkit.load_robot(path)
    assert str(path) in str(info.value)
    assert expected in str(info.value)
    # and through the CLI: exit 2, one line on stderr, no traceback
    proc = cli(["fk", str(path)])
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and expected in proc.stderr


def test_all_problems_reported_together(tmp_path):
    text = _replace(_replace(_replace(GOOD, "mass = 2.0", "mass = -2.0"), "mu = 0.5", "mu = 7"), "r = 0.2", "r = nan")
    with pytest.raises(cbkit.RobotFileError) as info:
        cbkit.robot_from_toml(text, "many.toml")
    problems = info.value.problems
    assert len(problems) == 3
    assert any("joint 2, key 'mass'" in p for p in problems)
    assert any("joint 1, key 'mu'" in p for p in problems)
    assert any("joint 1, key 'r'" in p for p in problems)


def test_unknown_robot_name():
    with pytest.raises(cbkit.RobotNotFoundError, match="bundled"):
        cbkit.load_robot("no_such_robot")


def test_model_is_immutable():
    robot = cbkit.load_robot("cincinnati_t3")
    with pytest.raises(AttributeError):
        robot.payload = 3.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        robot.settings["sweep"] = {}  # type: ignore[index]
