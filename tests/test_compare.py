"""``cbkit.validation.compare`` (``cbkit compare``) on a tree: the Jacobian frames it compares
(every moving leaf with mass by default, or the frames named), stacked per frame and each
equal to Pinocchio's, a frame fixed to the base said to be vacuous, and ``--frame`` on the
command line."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import cbkit
from cbkit.converters.urdf import from_urdf

from tests.helpers import cli, pinocchio_q


_TREE = """<robot name="frames">
  <link name="base"/>
  <link name="arm"><inertial><origin xyz="0 0 0.2"/><mass value="2"/>
    <inertia ixx="0.03" iyy="0.03" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="hand"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>
    <inertia ixx="0.002" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"/>
  <link name="wheel"><inertial><mass value="0.5"/>
    <inertia ixx="0.002" iyy="0.002" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="laser"><inertial><mass value="0.1"/>
    <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="arm"/><child link="hand"/><origin xyz="0 0 0.4" rpy="0.3 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="hand"/><child link="tool"/><origin xyz="0.2 0 0"/></joint>
  <joint name="j3" type="continuous"><parent link="base"/><child link="wheel"/><origin xyz="0.3 -0.2 0.1"/>
    <axis xyz="0 1 0"/></joint>
  <joint name="laser_joint" type="fixed"><parent link="base"/><child link="laser"/><origin xyz="0.1 0 0.5"/></joint>
</robot>"""


def test_a_trees_jacobians_default_to_its_moving_leaves_with_mass():
    """The Jacobians of a whole-tree comparison are those of every leaf with mass that a
    joint moves (tool, wheel), not the file's last link (laser, fixed to the base: J = 0
    for every party, as Tiago's rgbd_laser_link was; hand's massless tool frame stands
    for it, a leaf on a body with mass); the frames named are compared
    instead, and a link fixed to the base named there is said to be vacuous."""
    from cbkit.validation.compare import compare_urdf, comparison_markdown, jacobian_frames
    from cbkit.validation.engines import read_urdf

    assert jacobian_frames(read_urdf(_TREE, whole=True)) == (("tool", "wheel"), "every leaf with mass")
    c = compare_urdf(_TREE, engines=["pinocchio"], states=4, whole=True)
    assert c.agree and c.frame == "tool, wheel"
    assert not [f for f in c.findings if f.element == "vacuous"]
    named = compare_urdf(_TREE, engines=["pinocchio"], states=4, whole=True, frame=["hand", "wheel"])
    assert named.agree and named.frame == "hand, wheel"
    assert named.errors[("cbkit", "pinocchio")]["J"][0] < 1e-12
    laser = compare_urdf(_TREE, engines=["pinocchio"], states=4, whole=True, frame=["laser"])
    vacuous = {f.where for f in laser.findings if f.element == "vacuous"}
    assert vacuous == {"J", "Jdot qd"}
    assert "vacuous" in comparison_markdown(laser) and "laser" in comparison_markdown(laser)
    with pytest.raises(cbkit.errors.EngineError, match="no link 'lazer'"):
        compare_urdf(_TREE, engines=["pinocchio"], states=2, whole=True, frame=["lazer"])


def test_stacked_jacobians_are_each_frames(tmp_path):
    """With two frames each party's J holds both frames' Jacobians: cbkit's equal to
    Pinocchio's of each frame on the file (LOCAL_WORLD_ALIGNED), in cbkit's q order."""
    from cbkit.validation.compare import _cbkit_tree_values
    from cbkit.validation.engines import read_urdf

    model = read_urdf(_TREE, whole=True)
    robot = from_urdf(_TREE)
    q = np.array([[0.3, -0.7, 1.1], [1.0, 0.2, -0.4]])
    qd = np.ones_like(q)
    values = _cbkit_tree_values(robot, model, list(model.chain_links), q, qd, qd, False, ("hand", "wheel"))
    m = pin.buildModelFromXML(_TREE)
    d = m.createData()
    for s in range(len(q)):
        Q = pinocchio_q(m, robot, q[s])
        iv = [m.joints[m.getJointId(n)].idx_v for n in robot.variable_names]
        for k, name in enumerate(("hand", "wheel")):
            J = pin.computeFrameJacobian(m, d, Q, m.getFrameId(name, pin.BODY), pin.LOCAL_WORLD_ALIGNED)[:, iv]
            np.testing.assert_allclose(values["jacobian"][s, 6 * k:6 * k + 6], J, atol=1e-12)


def test_compare_and_validate_take_frames_on_the_command_line(tmp_path):
    """``cbkit compare FILE --frame L --frame M`` compares those links' Jacobians; a link
    fixed to the base named there is said to be vacuous; a frame that is no link is one
    line naming the closest; ``validate --frame`` without ``--urdf`` is bad input."""
    path = tmp_path / "frames.urdf"
    path.write_text(_TREE)
    r = cli(["compare", path, "--frame", "hand", "--frame", "wheel", "--engines", "pinocchio", "--states", "2"])
    assert r.returncode == 0 and "hand, wheel" in r.stdout, r.stdout + r.stderr
    r = cli(["compare", path, "--frame", "laser", "--engines", "pinocchio", "--states", "2"])
    assert r.returncode == 0 and "vacuous" in r.stdout and "laser" in r.stdout, r.stdout
    r = cli(["compare", path, "--frame", "lazer", "--engines", "pinocchio", "--states", "2"])
    assert r.returncode == 2 and "no link 'lazer'" in r.stderr and "laser" in r.stderr and "Traceback" not in r.stderr
    r = cli(["validate", "cincinnati_t3", "--frame", "hand"])
    assert r.returncode == 2 and "--frame go with --urdf" in r.stderr
