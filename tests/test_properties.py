"""Property tests on hypothesis-drawn random C-B chains (seeded, derandomized)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import cbkit
from cbkit.dynamics import inverse_dynamics
from cbkit.validation.pinocchio_ref import PinocchioReference, reference_dynamics
from conftest import random_states, scaled

chains = st.builds(
    cbkit.random_robot,
    rng=st.integers(0, 2**32 - 1),
    n=st.integers(1, 7),
    types=st.sampled_from(["RPS", "RPSF", "R", "P", "S", "RF"]),
    gravity=st.floats(0.0, 20.0),
)
profile = settings(max_examples=40, deadline=None, derandomize=True)


@profile
@given(robot=chains, seed=st.integers(0, 1000))
def test_kinematics_and_dynamics_equal_pinocchio(robot, seed):
    q, qd, qdd = random_states(robot, 5, seed)
    k = cbkit.forward_kinematics(robot, q, qd, qdd)
    ref = PinocchioReference(robot)
    p = ref.kinematics(q, qd, qdd)
    assert scaled(k.frames, p.frames) < 1e-10
    assert scaled(k.accelerations, p.accelerations) < 1e-10
    d = inverse_dynamics(robot, q, qd, qdd)
    pd = reference_dynamics(ref, q, qd, qdd)
    assert scaled(d.tau, pd.tau) < 1e-9
    assert scaled(d.moments[:, pd.joints], pd.moments) < 1e-9


@profile
@given(robot=chains, seed=st.integers(0, 1000))
def test_power_balance(robot, seed):
    """Without gravity, tau . qd equals the rate of change of kinetic energy, computed
    here from the link velocities (an identity owing nothing to either solver's sweep)."""
    q, qd, qdd = random_states(robot, 3, seed)
    k = cbkit.forward_kinematics(robot, q, qd, qdd)
    d = inverse_dynamics(robot, q, qd, qdd, gravity=0.0)
    R = k.link_frames[..., :3, :3]
    power = np.zeros(len(q))
    for i, link in enumerate(robot.links):
        I = R[:, i] @ link.inertia_matrix @ np.swapaxes(R[:, i], -1, -2)
        w, a = k.angular_velocities[:, i], k.angular_accelerations[:, i]
        power += link.mass * np.sum(k.com_velocities[:, i] * k.com_accelerations[:, i], -1)
        power += np.einsum("ni,nij,nj->n", w, I, a)  # d/dt (w.Iw/2) = w.I a (w x Iw is orthogonal to w)
    power += robot.payload * np.sum(k.velocities[:, -1] * k.accelerations[:, -1], -1)
    np.testing.assert_allclose(np.sum(d.tau * qd, -1), power, atol=1e-9 * max(1.0, np.abs(power).max()))


@profile
@given(robot=chains)
def test_file_round_trip_is_stable(robot):
    once = cbkit.robot_from_toml(cbkit.robot_to_toml(robot))
    assert cbkit.robot_from_toml(cbkit.robot_to_toml(once)) == once
