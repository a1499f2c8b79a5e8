"""The compiled kernels and the numpy reference path give the same results (1e-12)."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
from cbkit.dynamics import inverse_dynamics
from conftest import BUNDLED, random_states

FIELDS = ("frames", "velocities", "accelerations", "frames_dot", "frames_ddot", "frame_angular_velocities",
          "frame_angular_accelerations", "link_frames", "com_positions", "com_velocities", "com_accelerations",
          "angular_velocities", "angular_accelerations")


def _robots():
    return [cbkit.load_robot(n) for n in BUNDLED] + [cbkit.random_robot(800 + s, types="RPSF") for s in range(25)]


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: r.name)
@pytest.mark.parametrize("n_states", [1, 5000])  # serial and two-thread kernels
def test_compiled_equals_reference(robot, n_states):
    q, qd, qdd = random_states(robot, n_states, 51)
    ref = cbkit.forward_kinematics(robot, q, qd, qdd, backend="numpy")
    fast = cbkit.forward_kinematics(robot, q, qd, qdd, backend="compiled")
    for name in FIELDS:
        a, b = getattr(fast, name), getattr(ref, name)
        scale = max(1.0, np.abs(b).max())
        assert np.abs(a - b).max() <= 1e-12 * scale, name
    d_ref = inverse_dynamics(robot, q, qd, qdd, backend="numpy")
    d_fast = inverse_dynamics(robot, q, qd, qdd, backend="compiled")
    for name in ("tau", "forces", "moments"):
        a, b = getattr(d_fast, name), getattr(d_ref, name)
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max()), name


def test_batch_shapes_on_the_compiled_path():
    robot = cbkit.load_robot("unimate_2000")
    q = np.tile(robot.home, (2, 3, 1))
    k = cbkit.forward_kinematics(robot, q, q, q, backend="compiled")
    assert k.frames.shape == (2, 3, 6, 4, 4) and k.link_frames.shape == (2, 3, 5, 4, 4)
    d = inverse_dynamics(robot, q, q, q, backend="compiled", gravity=3.0, payload=1.0)
    assert d.tau.shape == (2, 3, 6) and d.moments.shape == (2, 3, 5, 3)
    ref = inverse_dynamics(robot, q, q, q, backend="numpy", gravity=3.0, payload=1.0)
    np.testing.assert_allclose(d.tau, ref.tau, rtol=0, atol=1e-10)


def test_unknown_backend_is_a_clear_error():
    robot = cbkit.load_robot("cincinnati_t3")
    with pytest.raises(cbkit.InputError, match="unknown backend"):
        cbkit.forward_kinematics(robot, robot.home, backend="gpu")


@pytest.mark.parametrize("robot", _robots()[:12], ids=lambda r: r.name)
def test_end_effector_positions_both_paths(robot):
    from cbkit.workspace import end_effector_positions

    q, _, _ = random_states(robot, 5000, 52)
    a = end_effector_positions(robot, q, backend="compiled")
    b = end_effector_positions(robot, q, backend="numpy")
    assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max())
