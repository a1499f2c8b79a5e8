"""Forward kinematics: Pinocchio on the exported URDF, finite differences, the literal
sums of eq. 2.21/2.30, and a hand-worked T3 pose."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
import cbkit.kinematics
import cbkit.notation
from cbkit.validation.pinocchio_ref import PinocchioReference
from tests.helpers import random_states, scaled

TOL = 1e-10


def _compare_with_pinocchio(robot, n, seed):
    q, qd, qdd = random_states(robot, n, seed)
    k = cbkit.forward_kinematics(robot, q, qd, qdd)
    p = PinocchioReference(robot).kinematics(q, qd, qdd)
    assert scaled(k.frames, p.frames) < TOL
    assert scaled(k.velocities, p.velocities) < TOL
    assert scaled(k.accelerations, p.accelerations) < TOL


def test_bundled_equal_pinocchio(bundled):
    _compare_with_pinocchio(bundled, 300, 11)


def test_random_chains_equal_pinocchio(random_chain):
    _compare_with_pinocchio(random_chain, 30, 12)


def _trajectory(robot, q, qd, qdd, t):
    return cbkit.forward_kinematics(robot, q + qd * t + 0.5 * qdd * t * t)


@pytest.mark.parametrize("seed", range(10))
def test_central_differences(seed):
    """Velocities and accelerations of joints and centres of mass, and link angular
    velocities, against central differences along q(t) = q + qd t + qdd t^2 / 2."""
    robot = cbkit.random_robot(100 + seed)
    q, qd, qdd = random_states(robot, 5, seed, spread=1.0)
    k = cbkit.forward_kinematics(robot, q, qd, qdd)
    h = 1e-4
    plus, zero, minus = (_trajectory(robot, q, qd, qdd, t) for t in (h, 0.0, -h))
    # truncation O(h^2) * third derivative ~ 1e-8, rounding eps / h^2 ~ 1e-8
    for field, vel, acc, tol in (("positions", "velocities", "accelerations", 1e-6),
                                 ("com_positions", "com_velocities", "com_accelerations", 1e-6)):
        p1, p0, m1 = getattr(plus, field), getattr(zero, field), getattr(minus, field)
        np.testing.assert_allclose(getattr(k, vel), (p1 - m1) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(getattr(k, acc), (p1 - 2 * p0 + m1) / h**2, atol=tol)
    R1, R0, Rm = (x.link_frames[..., :3, :3] for x in (plus, zero, minus))
    W = ((R1 - Rm) / (2 * h)) @ np.swapaxes(R0, -1, -2)
    omega = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], -1)
    np.testing.assert_allclose(k.angular_velocities, omega, atol=1e-7)
    # angular acceleration: central difference of the analytic angular velocity
    wp = cbkit.forward_kinematics(robot, q + qd * h + 0.5 * qdd * h * h, qd + qdd * h).angular_velocities
    wm = cbkit.forward_kinematics(robot, q - qd * h + 0.5 * qdd * h * h, qd - qdd * h).angular_velocities
    np.testing.assert_allclose(k.angular_accelerations, (wp - wm) / (2 * h), atol=1e-7)


@pytest.mark.parametrize("seed", range(8))
def test_recursion_equals_literal_sums(seed):
    robot = cbkit.random_robot(200 + seed)
    q, qd, qdd = random_states(robot, 4, seed)
    k = cbkit.forward_kinematics(robot, q, qd, qdd)
    H, Hd, Hdd = cbkit.kinematics.derivative_sums(robot, q, qd, qdd)
    np.testing.assert_allclose(k.frames, H, atol=1e-13)
    np.testing.assert_allclose(k.frames_dot, Hd, atol=1e-12)
    np.testing.assert_allclose(k.frames_ddot, Hdd, atol=1e-11)


def test_bundled_recursion_equals_literal_sums(bundled):
    q, qd, qdd = random_states(bundled, 3, 5)
    k = cbkit.forward_kinematics(bundled, q, qd, qdd)
    _, Hd, Hdd = cbkit.kinematics.derivative_sums(bundled, q, qd, qdd)
    assert scaled(k.frames_dot, Hd) < 1e-13 and scaled(k.frames_ddot, Hdd) < 1e-13


def test_t3_end_effector_by_hand():
    """T3 at its table position theta = (30, 45, -90, 0, 0, 0) deg (table A.1a).

    Frame 2 = Rz(30) Tz(1.5) Rx(90): J2 = (0, 0, 1.5), its X axis x2 = (cos30, sin30, 0),
    its Y axis y2 = Rz(30) Rx(90) e_y = (0, 0, 1). Joints 2-4 turn about Z2, so J3..J5
    lie in the plane of x2 and y2 at cumulative angles 45, 45 - 90 = -45, -45 + 0:
      J3 - J2 = 1.067 (cos45 x2 + sin45 y2)
      J4 - J3 = 1.067 (cos45 x2 - sin45 y2)
      J5 - J4 = 0.205 (cos45 x2 - sin45 y2)
    Joint 4's alpha = 270 deg twists about X5, which keeps X5; with theta5 = 0,
    J6 - J5 = 0.369 along X5, the direction of J5 - J4.
    Link 6 has zero length, so J7 = J6. In the (x2, y2) plane:
      along x2: 1.067 c45 * 2 + (0.205 + 0.369) c45 = 1.508966 + 0.405879 = 1.914845
      along y2: 1.067 s45 - 1.067 s45 - 0.574 s45 = -0.405879
    End effector = J2 + 1.914845 x2 - 0.405879 y2
      = (1.914845 cos30, 1.914845 sin30, 1.5 - 0.405879) = (1.658305, 0.957423, 1.094121).
    """
    robot = cbkit.load_robot("cincinnati_t3")
    np.testing.assert_allclose(np.rad2deg(robot.home), [30, 45, -90, 0, 0, 0], atol=1e-12)
    c45 = np.cos(np.pi / 4)
    along_x2 = 2 * 1.067 * c45 + (0.205 + 0.369) * c45
    along_y2 = -(0.205 + 0.369) * c45
    expected = [along_x2 * np.cos(np.pi / 6), along_x2 * np.sin(np.pi / 6), 1.5 + along_y2]
    k = cbkit.forward_kinematics(robot, robot.home)
    np.testing.assert_allclose(k.positions[-1], expected, atol=1e-12)
    np.testing.assert_allclose(k.positions[-1], [1.658305, 0.957423, 1.094121], atol=1e-6)


def test_batch_shapes_and_rest():
    robot = cbkit.load_robot("unimate_2000")
    q = np.tile(robot.home, (2, 3, 1))
    k = cbkit.forward_kinematics(robot, q)
    assert k.frames.shape == (2, 3, robot.n + 1, 4, 4)
    assert k.positions.shape == (2, 3, robot.n + 1, 3)
    assert k.com_accelerations.shape == (2, 3, robot.n, 3)
    assert np.all(k.velocities == 0) and np.all(k.accelerations == 0)
    single = cbkit.forward_kinematics(robot, robot.home)
    np.testing.assert_allclose(k.frames[1, 2], single.frames, atol=0)


@pytest.mark.parametrize(
    "q, message",
    [([0.0, 1.0], "shape"), ([[np.nan] * 6], "non-finite"), ("abc", "numeric"),
     (np.array([np.inf, -np.inf, 0, 0, 0, 0]), "non-finite")],
)
def test_bad_state_is_a_clear_error(q, message):
    robot = cbkit.load_robot("cincinnati_t3")
    with pytest.raises(cbkit.InputError, match=message):
        cbkit.forward_kinematics(robot, q)


@pytest.mark.parametrize("seed", range(15))
def test_chains_with_fixed_links(seed):
    """Fixed C-B links (type F) between, before and after movable joints: Pinocchio on the
    export and the literal sums agree."""
    robot = cbkit.random_robot(500 + seed, n=7, types="RPSF")
    _compare_with_pinocchio(robot, 20, seed)
    q, qd, qdd = random_states(robot, 3, seed)
    k = cbkit.forward_kinematics(robot, q, qd, qdd)
    H, Hd, Hdd = cbkit.kinematics.derivative_sums(robot, q, qd, qdd)
    assert scaled(k.frames_ddot, Hdd) < 1e-12 and scaled(k.frames_dot, Hd) < 1e-12


def test_huge_finite_values_are_accepted():
    """The quick finiteness check may overflow on huge values; that must not reject them."""
    robot = cbkit.load_robot("cincinnati_t3")
    k = cbkit.forward_kinematics(robot, robot.home, qd=np.full(6, 1e307), qdd=np.zeros(6))
    # accepted, and the positions (which no rate touches) are the finite ones of the pose
    assert np.isfinite(k.positions).all()
    np.testing.assert_array_equal(k.positions, cbkit.forward_kinematics(robot, robot.home).positions)
    assert np.isfinite(k.velocities[0]).all() and np.abs(k.velocities[1:]).max() > 1e300  # J_1 is fixed


def test_link_quantities_do_not_follow_a_later_change_of_the_inputs():
    """Regression: the compiled path computed link quantities lazily from the caller's
    arrays, so changing q after the call changed com_positions (1.05 m on the T3)."""
    robot = cbkit.load_robot("cincinnati_t3")
    q = np.tile(robot.home, (3, 1))
    qd = np.ones_like(q)
    for backend in ("numpy", "compiled"):
        k = cbkit.forward_kinematics(robot, q, qd, qd, backend=backend)
        ref = cbkit.forward_kinematics(robot, q.copy(), qd.copy(), qd.copy(), backend=backend)
        a, b = q.copy(), qd.copy()
        q[:], qd[:] = 0.0, 5.0
        for name in ("com_positions", "angular_velocities", "link_frames", "com_accelerations"):
            np.testing.assert_array_equal(getattr(k, name), getattr(ref, name))
        q[:], qd[:] = a, b


def _native_tree(seed: int) -> cbkit.Robot:
    """A C-B tree written natively (parents earlier than the previous link), of R, P, S and
    F joints."""
    from dataclasses import replace

    rng = np.random.default_rng(seed)
    chain = cbkit.random_robot(seed, 9, "RPSF")
    joints = [replace(j, parent=int(rng.integers(-1, i - 1)) if i >= 2 and rng.random() < 0.5 else i - 1)
              for i, j in enumerate(chain.joints)]
    return replace(chain, name=f"native_tree_{seed}", joints=tuple(joints))


def _frame_robots():
    import warnings

    from cbkit.converters.example_robots import example_robot_urdf
    from cbkit.converters.urdf import from_urdf
    from tests.urdf_writer import random_tree_urdf

    robots = [_native_tree(s) for s in range(4)] + [from_urdf(random_tree_urdf(s).text) for s in (1, 2, 3)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        robots.append(from_urdf(example_robot_urdf("solo_description/robots/solo12.urdf"), floating=True))
        robots.append(from_urdf(random_tree_urdf(4).text, floating=True))
    return robots


@pytest.mark.parametrize("robot", _frame_robots(), ids=lambda r: r.name)
def test_the_frame_kernel_equals_the_numpy_path_at_every_frame(robot):
    """frame_pose and jacobian(frame=...) by the compiled one-frame kernel (one state, the
    lean path, and a batch) against the numpy derivative matrices, at every C-B frame
    number and every link name, in the three references: native C-B trees (branches at
    moving joints), URDF trees (mimic joints among them), floating bases."""
    from cbkit.randomize import random_states as states

    q = states(robot, 5, 7)[0]
    frames = list(range(1, robot.n + 2)) + list(robot.link_names) + [f.name for f in robot.frames][:5]
    for frame in frames:
        H = cbkit.frame_pose(robot, q, frame, backend="numpy")
        np.testing.assert_allclose(cbkit.frame_pose(robot, q, frame), H, atol=1e-12, err_msg=str(frame))
        np.testing.assert_allclose(cbkit.frame_pose(robot, q[1], frame), H[1], atol=1e-12, err_msg=str(frame))
        for reference in ("local_world_aligned", "world", "local"):
            J = cbkit.jacobian(robot, q, frame=frame, reference=reference, backend="numpy")
            np.testing.assert_allclose(cbkit.jacobian(robot, q, frame=frame, reference=reference), J, atol=1e-12,
                                       err_msg=f"{frame} {reference}")
            np.testing.assert_allclose(cbkit.jacobian(robot, q[2], frame=frame, reference=reference), J[2],
                                       atol=1e-12, err_msg=f"{frame} {reference}")


def test_the_lean_frame_path_refuses_what_the_batch_refuses():
    """One state takes exactly what a batch takes: a bad length, a NaN, an int array, a
    read-only array, a bool for a frame, an unknown name."""
    robot = _native_tree(0)
    q = np.zeros(robot.dof)
    for bad in (np.zeros(robot.dof + 1), np.full(robot.dof, np.nan)):
        for call in (lambda x: cbkit.frame_pose(robot, x, 3), lambda x: cbkit.jacobian(robot, x, frame=3)):
            with pytest.raises(cbkit.InputError):
                call(bad)
            with pytest.raises(cbkit.InputError):
                call(bad[None])
    ro = q.copy()
    ro.setflags(write=False)
    H = cbkit.frame_pose(robot, q, 3)
    for same in (ro, np.zeros(robot.dof, dtype=int), q[::1].copy(order="F")):
        np.testing.assert_array_equal(cbkit.frame_pose(robot, same, 3), H)
    with pytest.raises(cbkit.InputError, match="frame must be a C-B frame number"):
        cbkit.frame_pose(robot, q, True)
    cbkit.frame_pose(robot, q, 1)  # frame 1 remembered, then True is still refused
    with pytest.raises(cbkit.InputError, match="frame must be a C-B frame number"):
        cbkit.jacobian(robot, q, frame=True)
    with pytest.raises(cbkit.InputError, match="no frame or link named"):
        cbkit.frame_pose(robot, q, "nope")
