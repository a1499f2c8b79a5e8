"""Named frames of whole robots, one state and a batch (issue 32.4): ``frame_pose`` and
``jacobian(frame=...)`` by the lean single state (:mod:`cbkit._frame_kernels`, one
compiled call) and by the batch kernel, against Pinocchio's frame placement and
``computeFrameJacobian`` (LOCAL_WORLD_ALIGNED) on the benchmark's robots, and the single
state equal to the batch bit for bit."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf
from cbkit.randomize import random_states

from tests.test_whole_body import _pin_columns, _pin_q

pin = pytest.importorskip("pinocchio")  # in the test extra; the reference engine

ROBOTS = {  # bench_frames.py's: file, floating, frames (the benchmark's first)
    "talos reduced": ("talos_data/robots/talos_reduced.urdf", True, ("gripper_left_base_link", "right_sole_link")),
    "solo12": ("solo_description/robots/solo12.urdf", True, ("FL_FOOT", "HR_LOWER_LEG")),
    "panda (fingers, mimic)": ("panda_description/urdf/panda.urdf", False, ("panda_hand", "panda_rightfinger")),
}


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_named_frames_of_whole_robots_match_pinocchio(name):
    """At 4 states: each frame's pose and Jacobian, one state at a time (the lean path) and
    batched, against Pinocchio (1e-12), the one state equal to the batch bit for bit."""
    rel, floating, frames = ROBOTS[name]
    path = str(example_robot_urdf(rel))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        robot = from_urdf(path, floating=floating)
    model = pin.buildModelFromUrdf(path, *((pin.JointModelFreeFlyer(),) if floating else ()), mimic=robot.coupled)
    data = model.createData()
    iv = _pin_columns(model, robot)
    q = random_states(robot, 4, 11)[0]
    for frame in frames:
        fid = model.getFrameId(frame)
        H, J = cbkit.frame_pose(robot, q, frame), cbkit.jacobian(robot, q, frame=frame)
        for s in range(len(q)):
            Q = _pin_q(model, robot, q[s])
            pin.forwardKinematics(model, data, Q)
            pin.updateFramePlacement(model, data, fid)
            np.testing.assert_allclose(H[s], data.oMf[fid].homogeneous, atol=1e-12, err_msg=frame)
            Jp = pin.computeFrameJacobian(model, data, Q, fid, pin.LOCAL_WORLD_ALIGNED)[:, iv]
            np.testing.assert_allclose(J[s], Jp, atol=1e-12, err_msg=frame)
            assert np.array_equal(cbkit.frame_pose(robot, q[s], frame), H[s]), frame
            assert np.array_equal(cbkit.jacobian(robot, q[s], frame=frame), J[s]), frame
        assert np.abs(J).max() > 0.1  # not a vacuous comparison


def test_the_lean_frame_state_sends_what_it_does_not_take_to_the_checked_path():
    """A floating robot's one state: a quaternion far off unit is an InputError naming it,
    NaN and a wrong length InputErrors, as the batch's; a read-only q the same numbers."""
    rel, floating, frames = ROBOTS["solo12"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        robot = from_urdf(str(example_robot_urdf(rel)), floating=floating)
    q = random_states(robot, 1, 3)[0][0]
    ro = q.copy()
    ro.setflags(write=False)
    assert np.array_equal(cbkit.jacobian(robot, ro, frame=frames[0]), cbkit.jacobian(robot, q, frame=frames[0]))
    bad_quat, bad_nan = q.copy(), q.copy()
    bad_quat[3:7] = [0.0, 0.0, 0.0, 0.5]
    bad_nan[8] = np.nan
    for call in (lambda x: cbkit.frame_pose(robot, x, frames[0]), lambda x: cbkit.jacobian(robot, x, frame=frames[0])):
        with pytest.raises(cbkit.InputError, match="quaternion"):
            call(bad_quat)
        for bad in (bad_nan, q[:-1]):
            with pytest.raises(cbkit.InputError, match="q"):
                call(bad)
