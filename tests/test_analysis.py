"""Jacobians, mass matrix, bias, gravity, forward dynamics, simulation and inverse
kinematics: identities that owe nothing to the engines, finite differences, hand values.
(Agreement with Pinocchio, MuJoCo and Drake is in test_engines.py.)"""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
from cbkit.cli import main
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf
from cbkit.errors import InputError
from cbkit.ik import inverse_kinematics
from cbkit.rigid_body import kinetic_energy, potential_energy
from cbkit.simulate import simulate

from tests.helpers import random_states


def _vee_rate(Rp, Rm, R, h):
    W = (Rp - Rm) / (2 * h) @ np.swapaxes(R, -1, -2)
    return np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], -1)


def _robots():
    return [cbkit.load_robot(n) for n in cbkit.bundled_robots()] + [cbkit.random_robot(s, types="RPSF") for s in range(12)]


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: r.name)
def test_jacobian_equals_central_differences_of_the_frames(robot):
    q, _, _ = random_states(robot, 5, seed=4)
    h = 1e-6
    for frame in (None, max(1, robot.n // 2)):
        J = cbkit.jacobian(robot, q, frame=frame)
        f = robot.n if frame is None else frame - 1
        fd = np.zeros_like(J)
        for j in range(robot.dof):
            e = np.zeros(robot.dof)
            e[j] = h
            Hp, Hm = cbkit.forward_kinematics(robot, q + e).frames[:, f], cbkit.forward_kinematics(robot, q - e).frames[:, f]
            fd[:, :3, j] = (Hp[:, :3, 3] - Hm[:, :3, 3]) / (2 * h)
            fd[:, 3:, j] = _vee_rate(Hp[:, :3, :3], Hm[:, :3, :3], cbkit.forward_kinematics(robot, q).frames[:, f, :3, :3], h)
        np.testing.assert_allclose(J, fd, rtol=0, atol=1e-7)


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: r.name)
def test_jacobian_times_rates_is_the_velocity_and_jdot_the_rate_of_j(robot):
    q, qd, _ = random_states(robot, 6, seed=5)
    k = cbkit.forward_kinematics(robot, q, qd)
    Jqd = np.einsum("nij,nj->ni", cbkit.jacobian(robot, q), qd)
    np.testing.assert_allclose(Jqd[:, :3], k.velocities[:, -1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(Jqd[:, 3:], k.frame_angular_velocities[:, -1], rtol=0, atol=1e-12)
    h = 1e-6  # d/dt J(q(t)) along q(t) = q + t qd, times qd
    dJ = (cbkit.jacobian(robot, q + h * qd) - cbkit.jacobian(robot, q - h * qd)) / (2 * h)
    np.testing.assert_allclose(cbkit.jacobian_dot_qd(robot, q, qd), np.einsum("nij,nj->ni", dJ, qd), rtol=0, atol=2e-6)


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: r.name)
def test_mass_matrix_identities(robot):
    q, qd, qdd = random_states(robot, 8, seed=6)
    M = cbkit.mass_matrix(robot, q)
    np.testing.assert_array_equal(M, np.swapaxes(M, -1, -2))
    assert np.linalg.eigvalsh(M).min() > 0
    # kinetic energy from the link velocities (a second algorithm) is qd.M.qd / 2
    np.testing.assert_allclose(kinetic_energy(robot, q, qd), 0.5 * np.einsum("ni,nij,nj->n", qd, M, qd), rtol=1e-12)
    # the equation of motion
    tau = cbkit.inverse_dynamics(robot, q, qd, qdd).tau
    scale = max(1.0, np.abs(tau).max())
    np.testing.assert_allclose(np.einsum("nij,nj->ni", M, qdd) + cbkit.bias_forces(robot, q, qd), tau, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(cbkit.forward_dynamics(robot, q, qd, tau), qdd, rtol=0, atol=1e-8)


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: r.name)
def test_gravity_is_the_gradient_of_the_potential_energy(robot):
    q, _, _ = random_states(robot, 4, seed=7)
    h = 1e-6
    grad = np.stack([(potential_energy(robot, q + h * e) - potential_energy(robot, q - h * e)) / (2 * h)
                     for e in np.eye(robot.dof)], -1)
    g = cbkit.gravity_torques(robot, q)
    np.testing.assert_allclose(g, grad, rtol=0, atol=1e-6 * max(1.0, np.abs(g).max()))


def test_scara_gravity_by_hand():
    """IBM 7576 SCARA: three vertical revolute axes and the prismatic h3 along the vertical.
    Only h3 carries weight: links 3 and 4 and the payload, (25 + 4) kg... as the robot file
    gives them, times 9.81 (the test takes the masses from the file, not the numbers)."""
    r = cbkit.load_robot("ibm_7576_scara")
    g = cbkit.gravity_torques(r, r.home)
    k = r.joint_types.index(cbkit.JointType.P)
    carried = sum(l.mass for l in r.links[k:]) + r.payload
    z = cbkit.forward_kinematics(r, r.home).frames[k, :3, 2]
    assert abs(z[2]) == pytest.approx(1.0)
    assert g[r.offsets[k]] == pytest.approx(np.sign(z[2]) * carried * r.gravity, rel=1e-12)
    others = [i for i in range(r.dof) if i != r.offsets[k]]
    np.testing.assert_allclose(g[others], 0.0, atol=1e-12)


def test_pendulum_period_by_hand():
    """A single revolute link with its axis horizontal is a physical pendulum:
    small-amplitude period 2 pi sqrt(I_pivot / (m g d))."""
    joint = cbkit.Joint(cbkit.JointType.R, theta=0.0, h=0.0, r=1.0, alpha=np.pi / 2, beta=0.0,
                        limits=(-np.pi, np.pi))
    base = cbkit.Joint(cbkit.JointType.F, theta=0.0, h=0.0, r=0.0, alpha=np.pi / 2, beta=0.0)
    m, d, Izz = 2.0, 0.5, 0.01
    robot = cbkit.Robot("pendulum", (base, joint),
                        (cbkit.Link(mass=0.0, inertia=(0, 0, 0, 0, 0, 0)),
                         cbkit.Link(mass=m, inertia=(0.01, 0.01, Izz, 0, 0, 0), mu=None, com=(d, 0.0, 0.0))))
    # the joint axis (z of frame 2) is horizontal; find the hanging equilibrium
    axis = cbkit.forward_kinematics(robot, [0.0]).frames[1, :3, 2]
    assert abs(axis[2]) < 1e-12
    from scipy.optimize import brentq

    theta = np.linspace(-np.pi, np.pi, 361)
    near = theta[np.argmin(potential_energy(robot, theta[:, None]))]
    rest = brentq(lambda x: cbkit.gravity_torques(robot, [x])[0], near - 0.05, near + 0.05, xtol=1e-14)
    amp = 1e-3  # the finite-amplitude correction, amp^2 / 16, is 6e-8
    sim = simulate(robot, [rest + amp], duration=4.0, dt=1e-3)
    x = sim.q[:, 0] - rest
    k = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    crossings = sim.t[k] - x[k] * (sim.t[k + 1] - sim.t[k]) / (x[k + 1] - x[k])  # linear interpolation
    period = np.diff(crossings).mean()
    expected = 2 * np.pi * np.sqrt((Izz + m * d * d) / (m * robot.gravity * d))
    assert period == pytest.approx(expected, rel=1e-5)


def test_free_motion_conserves_energy_and_the_drift_falls_with_the_step():
    robot = cbkit.load_robot("cincinnati_t3")
    sim = simulate(robot, robot.home, duration=2.0, dt=0.01)
    assert sim.kinetic.max() > 100.0  # it really moves (falls under gravity)
    assert sim.energy_drift < 1e-9 * abs(sim.energy[0])
    # step-limited (loose tolerances): DOP853's error falls like dt^8
    coarse = simulate(robot, robot.home, duration=2.0, dt=0.05, rtol=1e-3, atol=1e-6).energy_drift
    fine = simulate(robot, robot.home, duration=2.0, dt=0.01, rtol=1e-3, atol=1e-6).energy_drift
    assert fine < coarse / 100


def test_simulate_batches_and_applies_torque():
    robot = cbkit.load_robot("ibm_7576_scara")
    q0 = np.stack([robot.home, robot.home])
    # holding torque = gravity torque: the robot stays put
    hold = simulate(robot, q0, tau=lambda t, q, qd: cbkit.gravity_torques(robot, q), duration=0.5, dt=0.01)
    assert hold.q.shape == (51, 2, robot.dof)
    np.testing.assert_allclose(hold.q, np.broadcast_to(q0, hold.q.shape), atol=1e-12)
    with pytest.raises(InputError, match="tau"):
        simulate(robot, robot.home, tau=lambda t, q, qd: np.zeros(2), duration=0.1, dt=0.01)
    with pytest.raises(InputError, match="dt"):
        simulate(robot, robot.home, duration=0.1, dt=-1.0)


@pytest.fixture(scope="module")
def arms():
    return {
        "T3": cbkit.load_robot("cincinnati_t3"),
        "UR5": from_urdf(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), tip_link="tool0"),
    }


@pytest.mark.parametrize("name", ["T3", "UR5"])
def test_ik_reaches_seeded_reachable_targets(arms, name):
    robot = arms[name]
    rng = np.random.default_rng(31)
    q = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (40, robot.dof))
    T = cbkit.forward_kinematics(robot, q).frames[:, -1]
    res = inverse_kinematics(robot, T, rng=3)
    assert res.q.shape == q.shape and res.converged.shape == (40,)
    assert res.converged.mean() >= 0.95
    got = cbkit.forward_kinematics(robot, res.q[res.converged]).frames[:, -1]
    np.testing.assert_allclose(got, T[res.converged], atol=1e-8)
    lim = robot.limits
    assert np.all((res.q >= lim[:, 0] - 1e-15) & (res.q <= lim[:, 1] + 1e-15))
    points = inverse_kinematics(robot, T[:, :3, 3], rng=3)  # position-only targets
    assert points.converged.mean() >= 0.95 and np.all(points.orientation_error == 0)


def test_ik_unreachable_target_returns_the_closest_pose(arms):
    robot = arms["T3"]
    res = inverse_kinematics(robot, [10.0, 0.0, 1.5], max_iterations=100)
    assert not res.converged
    tip = cbkit.forward_kinematics(robot, res.q).positions[-1]
    assert res.position_error == pytest.approx(np.linalg.norm(tip - [10.0, 0.0, 1.5]))
    # the arm stretches towards it: about 10 m minus the reach from the shoulder at h1 = 1.5 m
    reach = 1.067 + 1.067 + 0.205 + 0.369
    assert res.position_error == pytest.approx(10.0 - reach, abs=0.05)


def test_ik_bad_input(arms):
    robot = arms["T3"]
    with pytest.raises(InputError, match="non-finite"):
        inverse_kinematics(robot, [np.nan, 0, 0])
    with pytest.raises(InputError, match="shape"):
        inverse_kinematics(robot, np.zeros((2, 5)))
    singular = np.eye(4)
    singular[:3, :3] = 0.0
    with pytest.raises(InputError, match="rotation"):
        inverse_kinematics(robot, singular)
    with pytest.raises(InputError, match="frame"):
        inverse_kinematics(robot, [1.0, 0, 1], frame=99)


def test_jacobian_bad_frame():
    robot = cbkit.load_robot("cincinnati_t3")
    with pytest.raises(InputError, match="1..7"):
        cbkit.jacobian(robot, robot.home, frame=0)


def test_cli_simulate_and_ik(tmp_path, capsys):
    assert main(["simulate", "ibm_7576_scara", "--duration", "0.2", "--dt", "0.05", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    lines = (tmp_path / "ibm_7576_scara_simulation.csv").read_text().splitlines()
    assert lines[0].startswith("t_s,theta1_rad") and lines[0].endswith("energy_J")
    assert len(lines) == 1 + 5
    assert (tmp_path / "ibm_7576_scara_energy.png").is_file() and (tmp_path / "ibm_7576_scara_q.svg").is_file()
    capsys.readouterr()
    robot = cbkit.load_robot("cincinnati_t3")
    x, y, z = cbkit.forward_kinematics(robot, robot.home).positions[-1]
    assert main(["ik", "cincinnati_t3", str(x), str(y), str(z)]) == 0
    assert "converged" in capsys.readouterr().out
    assert main(["ik", "cincinnati_t3", "20", "0", "0"]) == 1
    assert "NOT converged" in capsys.readouterr().out
    assert main(["ik", "cincinnati_t3", "1", "2"]) == 2
    assert "X Y Z" in capsys.readouterr().err


def test_a_simulation_ends_at_its_duration_when_dt_does_not_divide_it(tmp_path):
    """duration 1 s, dt 0.6 s: the output is 0, 0.5, 1 s (it used to run to 1.2 s)."""
    from cbkit.simulate import simulate

    robot = cbkit.load_robot("cincinnati_t3")
    sim = simulate(robot, robot.home, duration=1.0, dt=0.6)
    np.testing.assert_allclose(sim.t, [0.0, 0.5, 1.0])
    sim = simulate(robot, robot.home, duration=0.9, dt=0.3)
    assert sim.t[-1] == 0.9 and len(sim.t) == 4
