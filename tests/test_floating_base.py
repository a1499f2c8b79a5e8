"""The floating base (a free root, type X): tau, M, FD, poses and Jacobians of whole robots
on a free root, their configuration rate and simulation, and dynamics that do not depend
on where the robot stands.

References: Pinocchio reading the original example-robot-data URDF files (files cbkit
did not write) with ``JointModelFreeFlyer`` as the root (its free-flyer layout is cbkit's:
q[:7] = position and quaternion x y z w, v[:6] = linear then angular velocity in the root
frame), finite differences of the configuration for the quaternion rate, and the
conservation of energy for the simulation.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf

from tests.helpers import tree_states, FLOATING, quiet_import


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_floating_base_agrees_with_pinocchio_free_flyer(floating, backend):
    """tau, M, FD, every link's pose and a foot's Jacobian in the three references, at 8
    seeded states, against Pinocchio's free-flyer on the original file."""
    path, robot, twin = floating
    assert robot.floating and robot.nq == robot.nv + 1 and robot.variable_names[:7] == tuple(
        f"root_joint.{v}" for v in ("x", "y", "z", "qx", "qy", "qz", "qw"))
    m, d = twin.model, twin.data
    q, qd, qdd = tree_states(robot, 8, 11)
    tau = cbkit.rnea(robot, q, qd, qdd, backend=backend)
    M = cbkit.mass_matrix(robot, q, backend=backend)
    applied = np.random.default_rng(3).normal(size=qd.shape)
    qdd_c = cbkit.forward_dynamics(robot, q, qd, applied, backend=backend)
    leaf = robot.link_names[robot.leaves[0]]
    for s in range(len(q)):
        Q, V, A = twin.q(q[s]), twin.v(qd[s]), twin.v(qdd[s])
        np.testing.assert_allclose(tau[s], pin.rnea(m, d, Q, V, A)[twin.iv], atol=1e-11 * max(1, robot.total_mass))
        Mp = pin.crba(m, d, Q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(M[s], Mp[np.ix_(twin.iv, twin.iv)], atol=1e-11 * max(1, robot.total_mass))
        fd = pin.aba(m, d, Q, V, twin.v(applied[s]))[twin.iv]
        assert np.abs(qdd_c[s] - fd).max() <= 1e-9 * max(1.0, np.abs(fd).max())
        pin.framesForwardKinematics(m, d, Q)
        for f in robot.frames:
            if m.existBodyName(f.name):
                H = d.oMf[m.getFrameId(f.name, pin.BODY)].homogeneous
                np.testing.assert_allclose(cbkit.frame_pose(robot, q[s], f.name, backend=backend), H, atol=1e-12)
        fid = m.getFrameId(leaf, pin.BODY)
        for ref, pref in (("local_world_aligned", pin.LOCAL_WORLD_ALIGNED), ("world", pin.WORLD),
                          ("local", pin.LOCAL)):
            Jp = pin.computeFrameJacobian(m, d, Q, fid, pref)[:, twin.iv]
            np.testing.assert_allclose(cbkit.jacobian(robot, q[s], frame=leaf, reference=ref, backend=backend), Jp,
                                       atol=1e-12)


def test_a_quaternion_off_unit_norm_is_named():
    robot = quiet_import(example_robot_urdf(FLOATING["solo12"]), floating=True)
    q = robot.home.copy()
    q[3:7] = [0.0, 0.0, 0.0, 0.5]
    with pytest.raises(cbkit.InputError, match=r"quaternion .* has norm 0.5"):
        cbkit.rnea(robot, q, np.zeros(robot.nv), np.zeros(robot.nv))
    with pytest.raises(cbkit.InputError, match=r"qd must have shape \(nv,\)"):
        cbkit.rnea(robot, robot.home, np.zeros(robot.nq), np.zeros(robot.nv))


def test_floating_simulation_keeps_energy_and_integrates_the_quaternion():
    """Free fall of Solo12 with its legs moving: the configuration rate against central
    differences of the integrated configuration, the quaternion stays unit, the energy
    drifts by less than 1e-9 of its scale over 0.5 s."""
    from cbkit.simulate import configuration_rate, simulate  # (importing the module shadows cbkit.simulate)

    robot = quiet_import(example_robot_urdf(FLOATING["solo12"]), floating=True)
    rng = np.random.default_rng(2)
    q0 = robot.home.copy()
    q0[7:] = rng.uniform(-1, 1, 12)
    qd0 = rng.normal(size=robot.nv)
    sim = simulate(robot, q0, qd0, duration=0.5, dt=0.005)
    assert np.abs(np.linalg.norm(sim.q[:, 3:7], axis=1) - 1).max() < 1e-12
    scale = np.abs(sim.kinetic).max() + np.abs(sim.potential).max()
    assert sim.energy_drift < 1e-9 * scale
    dq = (sim.q[2:] - sim.q[:-2]) / (2 * 0.005)
    rate = configuration_rate(robot, sim.q[1:-1], sim.qd[1:-1])
    assert np.abs(dq - rate).max() < 1e-3 * np.abs(rate).max()  # O(dt^2) of the central difference
    with pytest.raises(cbkit.InputError, match="fixed base"):
        cbkit.inverse_kinematics(robot, np.eye(4), frame=robot.link_names[-1])


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_floating_dynamics_do_not_depend_on_where_the_robot_stands(backend):
    """Solo12 at 1 m, 1 km and 100 km from the world origin: tau, M and FD equal to 1e-12
    relative to the robot at the origin (gravity is uniform, so they must not change; the
    solvers compute about the root, not the world origin)."""
    robot = quiet_import(example_robot_urdf(FLOATING["solo12"]), floating=True)
    q, qd, qdd = tree_states(robot, 20, 6)
    applied = np.random.default_rng(1).normal(size=qd.shape)

    def values(Q):
        return (cbkit.rnea(robot, Q, qd, qdd, backend=backend), cbkit.mass_matrix(robot, Q, backend=backend),
                cbkit.forward_dynamics(robot, Q, qd, applied, backend=backend),
                cbkit.inverse_dynamics(robot, Q, qd, qdd, backend=backend).moments)

    q[:, :3] = 0.0
    ref = values(q)
    for distance in (1.0, 1e3, 1e5):
        Q = q.copy()
        Q[:, :3] = distance * np.array([0.6, -0.48, 0.64])
        for a, b in zip(values(Q), ref):
            assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
