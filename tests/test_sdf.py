"""SDFormat in (cbkit.converters.sdf, read with Drake's parser), held to Drake's own
MultibodyPlant of the same file (inverse dynamics with gravity, mass matrix, every
link's pose) at seeded states: the SDF files of example-robot-data, pybullet_data and
Drake's examples, read or refused with their reason each, and hand-written files with
``pose relative_to``, frames, nested models and prismatic, fixed and free links."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import cbkit
from cbkit.errors import CBKitError, CBKitWarning

from .format_refs import cbkit_dynamics, drake_dynamics, drake_plant, seeded_states, worst

pytest.importorskip("pydrake", reason="SDFormat is read with Drake's parser (the engines extra)")

from cbkit.converters.sdf import SDFImportError, from_sdf  # noqa: E402

TOL = 1e-12


def shipped_sdf() -> list:
    from cbkit.converters.shipped_models import sdf_model_files

    return [pytest.param(p, id=f"{source}/{p.relative_to(folder)}") for source, folder, p in sdf_model_files()]


#: the shipped SDF files cbkit refuses, and why (the docs/converters.md table)
REFUSED = {
    "cassie.sdf": "Joint type (gearbox) not supported for joint 'left-roll-joint'",  # Drake's parser
    # the rod's ball joint in the spanning tree (its other joint pins the heel spring): tests/test_sdf_loops.py
    "cassie_wo_gearbox_spring.sdf": "joint 'left-pitch-rod-joint' is of type 'ball_rpy', which C-B cannot express",
    "plane_stadium.sdf": "no joint moves", "stadium.sdf": "no joint moves", "stadium_no_collision.sdf": "no joint moves",
    "kiva_shelf/model.sdf": "XML Attribute[concave] in element[collision] not defined in SDF",
    "wsg50_one_motor_gripper.sdf": "The supplied link name [world] is reserved",
    "wsg50_one_motor_gripper_no_finger.sdf": "The supplied link name [world] is reserved",
    "wsg50_one_motor_gripper_free_base.sdf": "XML Element[contact], child of element[link], not defined in SDF",
    "wsg50_one_motor_gripper_new.sdf": "XML Element[contact], child of element[link], not defined in SDF",
    "wsg50_one_motor_gripper_new_free_base.sdf": "XML Element[contact], child of element[link], not defined in SDF",
    "wsg50_with_r2d2_gripper.sdf": "XML Element[contact], child of element[link], not defined in SDF",
    "kuka_with_gripper.sdf": "XML Element[contact], child of element[link], not defined in SDF",
    "kuka_with_gripper2.sdf": "XML Element[material], child of element[collision], not defined in SDF",
    "model2.sdf": "Non-unique name[lbr_iiwa] detected 2 times",
    "warehouse.sdf": "no joint moves", "extra_heavy_duty_table.sdf": "no joint moves",
    "planar_gripper.sdf": "at most one floating base",
}


def _refusal(path: Path) -> str | None:
    for key, reason in REFUSED.items():
        if str(path).endswith("/" + key):
            return reason
    return None


def _read(path) -> cbkit.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)  # Drake's notes on unsupported elements
        return from_sdf(path)


def _against_drake(robot, path, seed: int = 0, count: int = 4) -> float:
    plant, ctx = drake_plant(path)
    assert plant.num_velocities() == robot.nv
    err = 0.0
    for q, qd, qdd in seeded_states(robot, count, seed):
        ref = drake_dynamics(plant, ctx, robot, q, qd, qdd)
        err = max(err, worst(ref, cbkit_dynamics(robot, q, qd, qdd, [n for n in ref[2] if n in
                                                                      {f.name for f in robot.frames}])))
    return err


@pytest.mark.parametrize("path", shipped_sdf())
def test_shipped_sdf_files_agree_with_drake_or_are_refused_for_their_reason(path, tmp_path):
    """Every SDF file of example-robot-data (Cassie), pybullet_data and Drake's examples:
    read and equal to Drake's plant of the same file to 1e-12 (tau with gravity, M, every
    link's pose; a mechanism, whose loops Drake's Finalize refuses: its spanning tree
    against Drake's plant of the file without its closing joints), or refused with the
    reason the docs' table gives, one line naming the file."""
    reason = _refusal(path)
    if reason is not None:
        with pytest.raises(SDFImportError) as info:
            _read(path)
        assert reason in str(info.value) and str(path) in str(info.value)
        assert "\n" not in info.value.one_line()
        return
    robot = _read(path)
    if robot.loops:
        from .test_sdf_loops import tree_against_drake

        assert tree_against_drake(robot, path, tmp_path) < TOL
        return
    assert _against_drake(robot, path) < TOL


NESTED = """<?xml version="1.0"?>
<sdf version="1.9">
  <model name="rig">
    <link name="base"><inertial><mass>3</mass><inertia><ixx>0.1</ixx><iyy>0.2</iyy><izz>0.25</izz>
      <ixy>0.01</ixy><ixz>0</ixz><iyz>-0.02</iyz></inertia></inertial></link>
    <joint name="anchor" type="fixed"><parent>world</parent><child>base</child>
      <pose>0.1 0.2 0.3 0.1 0.2 0.3</pose></joint>
    <frame name="mount" attached_to="base"><pose>0 0 0.2 0 0.5 0</pose></frame>
    <link name="upper"><pose relative_to="mount">0.05 0 0.1 0.3 -0.2 0.1</pose>
      <inertial><pose>0.1 0 0.02 0.2 0.1 0</pose><mass>1.2</mass><inertia><ixx>0.01</ixx><iyy>0.02</iyy>
        <izz>0.025</izz><ixy>0.001</ixy><ixz>-0.002</ixz><iyz>0.0005</iyz></inertia></inertial></link>
    <joint name="shoulder" type="revolute"><pose relative_to="upper">0 0 -0.05 0 0 0</pose><parent>base</parent>
      <child>upper</child><axis><xyz expressed_in="mount">0.2 1 0.1</xyz><limit><lower>-2</lower><upper>2</upper></limit>
      </axis></joint>
    <model name="slider">
      <pose relative_to="upper">0.3 0 0 0 0 0.4</pose>
      <link name="carriage"><inertial><mass>0.5</mass><inertia><ixx>0.002</ixx><iyy>0.003</iyy><izz>0.004</izz>
        <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial></link>
      <link name="tool"><pose>0 0 0.1 0 0 0</pose><inertial><mass>0.2</mass><inertia><ixx>0.001</ixx>
        <iyy>0.001</iyy><izz>0.001</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial></link>
      <joint name="wrist" type="revolute"><parent>carriage</parent><child>tool</child>
        <axis><xyz>0 0 1</xyz></axis></joint>
    </model>
    <joint name="slide" type="prismatic"><parent>upper</parent><child>slider::carriage</child>
      <axis><xyz>1 0 0</xyz><limit><lower>-0.1</lower><upper>0.3</upper></limit></axis></joint>
  </model>
</sdf>
"""


def test_pose_relative_to_frames_and_a_nested_model_as_drake(tmp_path):
    """A pose relative_to a frame, an axis expressed in another frame, a joint frame
    off its child's, a rotated inertial, a nested model joined by a prismatic joint and a
    continuous joint without limits: cbkit's robot equals Drake's plant."""
    path = tmp_path / "rig.sdf"
    path.write_text(NESTED)
    robot = _read(path)
    assert robot.variable_names == ("shoulder", "slide", "wrist") and not robot.floating
    assert robot.limits[0].tolist() == [-2, 2] and robot.limits[1].tolist() == [-0.1, 0.3]
    assert {"base", "upper", "carriage", "tool"} <= {f.name for f in robot.frames}
    assert robot.total_mass == pytest.approx(1.2 + 0.5 + 0.2)  # the welded base rides on the world
    assert _against_drake(robot, path, seed=4, count=6) < TOL


def test_a_link_without_a_joint_floats_as_drake_floats_it(tmp_path):
    path = tmp_path / "free.sdf"
    path.write_text(NESTED.replace('<joint name="anchor" type="fixed"><parent>world</parent><child>base</child>\n'
                                   '      <pose>0.1 0.2 0.3 0.1 0.2 0.3</pose></joint>', ""))
    robot = _read(path)
    assert robot.floating and robot.nv == 9 and robot.total_mass == pytest.approx(4.9)
    assert _against_drake(robot, path, seed=5) < TOL


HOSTILE = {
    "ball joint": NESTED.replace('type="revolute"><pose relative_to="upper">', 'type="ball"><pose relative_to="upper">'),
    "NaN mass": NESTED.replace("<mass>1.2</mass>", "<mass>nan</mass>"),
    "not sdf": "<robot name='r'><link name='a'/></robot>",
    "not XML": "no XML here <",
    "empty": "",
    "loop": NESTED.replace("</model>\n</sdf>", '<joint name="closure" type="prismatic"><parent>base</parent><child>slider::tool'
                           '</child><axis><xyz>1 0 0</xyz></axis></joint></model>\n</sdf>'),
    "unknown element": NESTED.replace("<model name=\"rig\">", "<model name=\"rig\"><bogus/>"),
    "include of a device": NESTED.replace("<model name=\"slider\">", "<include><uri>/dev/zero</uri></include>"
                                          "<model name=\"slider\">"),
}
EXPECTED = {
    "ball joint": "joint 'shoulder' is of type 'ball", "NaN mass": "holds a non-finite number 'nan'",
    "not sdf": "the document is <robot>, not <sdf>", "not XML": "not well-formed XML", "empty": "the file is empty",
    "loop": "joint 'closure' closes a loop (link 'tool' is already the child of joint 'wrist') and is of type 'prismatic'",
    "unknown element": "Drake's parser refused it",
    "include of a device": "<uri>/dev/zero</uri> (line 15): /dev/zero is not a regular file or folder",
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_sdf_files_are_one_clear_line(tmp_path, case):
    path = tmp_path / "hostile.sdf"
    path.write_text(HOSTILE[case])
    with pytest.raises(CBKitError) as info:
        _read(path)
    message = info.value.one_line()
    assert str(path) in message and EXPECTED[case] in message, message
    assert len(message) < 700


def test_load_robot_reads_sdf_and_a_missing_file_is_one_line(tmp_path):
    path = tmp_path / "rig.sdf"
    path.write_text(NESTED)
    assert cbkit.load_robot(path) == _read(path)
    with pytest.raises(CBKitError, match="cannot read"):
        cbkit.load_robot(tmp_path / "missing.sdf")
    with pytest.raises(CBKitError, match="apply to a URDF"):
        cbkit.load_robot(path, floating=True)
    moved = cbkit.load_robot(path)
    assert np.isfinite(cbkit.rnea(moved, moved.home, np.ones(moved.nv), np.ones(moved.nv))).all()
