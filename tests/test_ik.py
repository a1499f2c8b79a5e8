"""The compiled inverse kinematics (cbkit._ik_kernels) against cbkit's forward kinematics
and against the numpy path it replaces: targets reached, success no worse, the same steps
where both paths are deterministic, named frames, mimic joints, limits, threads."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf
from cbkit.ik import inverse_kinematics
from cbkit.kinematics import frame_pose
from tests.helpers import quiet_import
from tests.urdf_writer import random_tree_urdf


@pytest.fixture(scope="module")
def arms():
    return {
        "T3": cbkit.load_robot("cincinnati_t3"),
        "UR5": from_urdf(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), tip_link="tool0"),
        "Panda": from_urdf(example_robot_urdf("panda_description/urdf/panda.urdf"), tip_link="panda_link8"),
    }


def _targets(robot, n, seed, frame=None):
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (n, robot.dof))
    return q, frame_pose(robot, q, frame, backend="numpy")


def _measured(robot, q, T, frame=None):
    """Position [m] and orientation [rad] errors of the frame at q against T, by numpy FK."""
    H = frame_pose(robot, q, frame, backend="numpy")
    pos = np.linalg.norm(H[..., :3, 3] - T[..., :3, 3], axis=-1)
    rot = np.linalg.norm(Rotation.from_matrix((T[..., :3, :3] @ np.swapaxes(H[..., :3, :3], -1, -2)).reshape(-1, 3, 3))
                         .as_rotvec(), axis=-1).reshape(pos.shape)
    return pos, rot


@pytest.mark.parametrize("name", ["T3", "UR5", "Panda"])
def test_compiled_ik_reaches_1000_seeded_targets(arms, name):
    """1000 reachable targets (FK of seeded joint values within the limits): at least
    99.9 % reached to 1e-10, each reported error the one FK measures, every answer
    within the limits; and on the first 150 the numpy path does no better."""
    robot = arms[name]
    _, T = _targets(robot, 1000, seed=2026)
    res = inverse_kinematics(robot, T, rng=1, backend="compiled")
    assert res.converged.mean() >= 0.999
    pos, rot = _measured(robot, res.q, T)
    np.testing.assert_allclose(res.position_error, pos, rtol=1e-6, atol=1e-13)
    np.testing.assert_allclose(res.orientation_error, rot, rtol=1e-6, atol=1e-12)
    assert np.all(pos[res.converged] <= 1e-10) and np.all(rot[res.converged] <= 1e-10)
    assert np.all(np.maximum(pos, rot)[~res.converged] > 1e-10)
    lim = robot.limits
    assert np.all((res.q >= lim[:, 0]) & (res.q <= lim[:, 1]))
    ref = inverse_kinematics(robot, T[:150], rng=1, backend="numpy")
    assert res.converged[:150].sum() >= ref.converged.sum()


@pytest.mark.parametrize("name", ["T3", "Panda"])
def test_compiled_ik_position_only(arms, name):
    robot = arms[name]
    _, T = _targets(robot, 200, seed=7)
    res = inverse_kinematics(robot, T[:, :3, 3], rng=2, backend="compiled")
    assert res.converged.mean() >= 0.999 and np.all(res.orientation_error == 0.0)
    pos, _ = _measured(robot, res.q, T)
    assert np.all(pos[res.converged] <= 1e-10)
    pose = inverse_kinematics(robot, T, rng=2, position_only=True, backend="compiled")
    np.testing.assert_array_equal(pose.q, res.q)


def _step_for_step(robot, frame, position_only=False, n=6, seed=0):
    """Targets a small move from the reference pose: from q0 with one seed both paths
    converge without a restart, so they take the same damped steps."""
    rng = np.random.default_rng(seed)
    lim = robot.limits
    q = np.clip(robot.home + rng.uniform(-0.03, 0.03, (n, robot.dof)), lim[:, 0], lim[:, 1])
    T = frame_pose(robot, q, frame, backend="numpy")
    target = T[:, :3, 3] if position_only else T
    a = inverse_kinematics(robot, target, frame=frame, seeds=1, backend="numpy")
    b = inverse_kinematics(robot, target, frame=frame, seeds=1, backend="compiled")
    assert a.converged.all() and b.converged.all()
    np.testing.assert_array_equal(a.iterations, b.iterations)
    np.testing.assert_allclose(b.q, a.q, atol=1e-9)


def _robots_and_frames():
    cases = []
    for name in cbkit.bundled_robots():
        r = cbkit.load_robot(name)
        cases.append((r, None))
    for s in range(8):  # R, P, S and F joints; a middle C-B frame and a link's own body frame
        r = cbkit.random_robot(s, types="RPSF")
        cases.append((r, max(2, r.n // 2)))
        cases.append((r, r.link_names[r.n // 2]))
    return cases


@pytest.mark.parametrize("robot,frame", _robots_and_frames(), ids=lambda v: getattr(v, "name", str(v)))
def test_compiled_ik_takes_the_numpy_paths_steps(robot, frame):
    position_only = robot.dof < 6
    _step_for_step(robot, frame, position_only=position_only)


@pytest.mark.parametrize("seed", [1, 2, 3, 5, 8])
def test_compiled_ik_on_trees_with_mimic_joints_and_named_frames(seed):
    """Trees from URDF (mimic joints among them): each leaf link as a named frame, position
    only, step for step with the numpy path (which computes J_x G through the tree)."""
    robot = from_urdf(random_tree_urdf(seed).text)
    assert not robot.floating
    leaves = [robot.link_names[i] for i in range(robot.n) if i not in set(robot.parents)]
    for leaf in leaves[:2]:
        _step_for_step(robot, leaf, position_only=True, n=3, seed=seed)


def test_compiled_ik_named_frame_of_an_imported_arm(arms):
    robot = from_urdf(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"))
    frame = "wrist_2_link"
    _, T = _targets(robot, 100, seed=5, frame=frame)
    res = inverse_kinematics(robot, T[:, :3, 3], frame=frame, rng=4, backend="compiled")
    assert res.converged.all()
    pos, _ = _measured(robot, res.q, T, frame)
    assert np.all(pos <= 1e-10)


def test_compiled_ik_does_not_depend_on_the_thread_count(arms):
    robot = arms["UR5"]
    _, T = _targets(robot, 64, seed=9)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = inverse_kinematics(robot, T, rng=5, backend="compiled")
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = inverse_kinematics(robot, T, rng=5, backend="compiled")
    finally:
        numba.set_num_threads(before)
    for field in ("q", "converged", "position_error", "orientation_error", "iterations"):
        np.testing.assert_array_equal(getattr(one, field), getattr(many, field))


def test_compiled_ik_threads_argument(arms, monkeypatch):
    """threads= (and CBKIT_THREADS) choose the solver's threads: the same answers at 1 and
    2, numba's count restored, a bad count named."""
    robot = arms["UR5"]
    _, T = _targets(robot, 32, seed=4)
    before = numba.get_num_threads()
    one = inverse_kinematics(robot, T, rng=2, backend="compiled", threads=1)
    top = inverse_kinematics(robot, T, rng=2, backend="compiled", threads=numba.config.NUMBA_NUM_THREADS)
    assert numba.get_num_threads() == before
    monkeypatch.setenv("CBKIT_THREADS", "1")
    env = inverse_kinematics(robot, T, rng=2, backend="compiled")
    for field in ("q", "converged", "iterations"):
        np.testing.assert_array_equal(getattr(one, field), getattr(top, field))
        np.testing.assert_array_equal(getattr(one, field), getattr(env, field))
    with pytest.raises(cbkit.errors.InputError, match="threads must be a whole number"):
        inverse_kinematics(robot, T[:2], backend="compiled", threads=0)


def test_compiled_ik_batch_shape_and_unreachable(arms):
    robot = arms["T3"]
    _, T = _targets(robot, 6, seed=3)
    res = inverse_kinematics(robot, T.reshape(2, 3, 4, 4), rng=0, backend="compiled")
    assert res.q.shape == (2, 3, robot.dof) and res.converged.shape == (2, 3)
    far = inverse_kinematics(robot, [[10.0, 0.0, 1.5]], max_iterations=50, seeds=2, backend="compiled")
    assert not far.converged[0]
    tip = cbkit.forward_kinematics(robot, far.q[0]).positions[-1]
    assert far.position_error[0] == pytest.approx(np.linalg.norm(tip - [10.0, 0.0, 1.5]), rel=1e-12)


def test_no_cached_ik_kernel_keeps_a_stale_chain():
    """numba keys a cached function by its own file; the IK's functions that compile in
    ``cbkit._kernels._chain`` must see an edit of ``_kernels``. The solver's two kernels
    carry the hash of ``_kernels``' source as a closure variable (in numba's key), and
    ``_pose``, which inlines the chain, is not cached on its own. (A cached ``_pose``
    kept the old chain's signature after ``_chain`` changed: a fresh machine then failed
    to compile the IK, a warm one passed on its stale cache.)"""
    import hashlib
    from pathlib import Path

    from numba.core.caching import NullCache

    from cbkit import _ik_kernels, _kernels

    assert isinstance(_ik_kernels._pose._cache, NullCache)
    here = hashlib.sha256(Path(_kernels.__file__).read_bytes()).hexdigest()
    assert _ik_kernels._DEPENDS == here
    for kernel in (_ik_kernels.ik_range, _ik_kernels.ik_batch):
        cells = dict(zip(kernel.py_func.__code__.co_freevars, (c.cell_contents for c in kernel.py_func.__closure__)))
        assert cells.get("depends") == here, kernel


def _cb_tree(seed: int) -> cbkit.Robot:
    """A C-B tree written natively: joints of every kind whose parents are links earlier
    than the previous one (branches at a moving joint), which a URDF import never makes
    (it puts a fixed origin link before every joint, so each joint's parent is the link
    just before it)."""
    from dataclasses import replace

    rng = np.random.default_rng(seed)
    chain = cbkit.random_robot(seed, 8, "RPS")
    joints = []
    for i, j in enumerate(chain.joints):
        joints.append(replace(j, parent=int(rng.integers(-1, i - 1)) if i >= 2 and rng.random() < 0.5 else i - 1))
    tree = replace(chain, name=f"cb_tree_{seed}", joints=tuple(joints))
    assert any(p not in (i - 1,) for i, p in enumerate(tree.parents))
    return tree


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_ik_reaches_every_leaf_of_a_native_cb_tree(seed):
    """IK of each leaf of a native C-B tree (branches at moving joints): every reachable
    target converged, the answer checked by the numpy FK, and step for step with the numpy
    path (independent code: the derivative matrices' Jacobian) from a nearby seed."""
    robot = _cb_tree(seed)
    leaves = [i for i in range(robot.n) if i not in set(robot.parents)]
    assert len(leaves) >= 2
    for leaf in leaves:
        frame = leaf + 2  # the leaf's tip, a C-B frame number
        _, T = _targets(robot, 40, seed=seed, frame=frame)
        res = inverse_kinematics(robot, T[:, :3, 3], frame=frame, rng=seed, backend="compiled")
        assert res.converged.mean() == 1.0, (leaf, res.converged.mean())
        pos, _ = _measured(robot, res.q, T, frame)
        assert np.all(pos <= 1e-9), leaf
        _step_for_step(robot, frame, position_only=True, n=3, seed=seed)
        _step_for_step(robot, robot.link_names[leaf], position_only=True, n=3, seed=seed)


def test_ik_reaches_a_named_frame_of_a_tree():
    """Inverse kinematics of the Panda's hand (a URDF link, a named frame), on its whole
    tree with the mimic finger: 20 seeded reachable targets, every one converged, and the
    solution puts the frame on the target."""
    robot = quiet_import(example_robot_urdf("panda_description/urdf/panda.urdf"))
    rng = np.random.default_rng(8)
    lim = robot.limits
    q_true = rng.uniform(lim[:, 0], lim[:, 1], (20, robot.dof))
    targets = cbkit.frame_pose(robot, q_true, "panda_hand")
    ik = cbkit.inverse_kinematics(robot, targets, frame="panda_hand")
    assert ik.converged.all()
    np.testing.assert_allclose(cbkit.frame_pose(robot, ik.q, "panda_hand"), targets, atol=1e-9)
