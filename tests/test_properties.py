"""Property tests on hypothesis-drawn C-B chains (derandomized): the chains are drawn
joint by joint (tests/strategies.py), so a failure shrinks to a small, plain robot."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import cbkit
from cbkit.dynamics import inverse_dynamics
from cbkit.validation.pinocchio_ref import PinocchioReference, reference_dynamics
from tests.helpers import random_states, scaled
from tests.outside_models import tensor_of
from tests.strategies import chains as drawn_chains

chains = drawn_chains()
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
        I = R[:, i] @ tensor_of(link.inertia) @ np.swapaxes(R[:, i], -1, -2)  # the tests' own tensor (eq. 3.14)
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


@profile
@given(robot=chains, seed=st.integers(0, 1000))
def test_mass_matrix_is_the_kinetic_energy(robot, seed):
    """The compiled CRBA against the inverse-dynamics columns, and qd . M qd / 2 against
    the kinetic energy summed from the link velocities (independent of both)."""
    q, qd, _ = random_states(robot, 4, seed)
    M = cbkit.mass_matrix(robot, q)
    assert scaled(M, cbkit.mass_matrix(robot, q, backend="numpy")) <= 1e-12
    energy = 0.5 * np.einsum("ni,nij,nj->n", qd, M, qd)
    np.testing.assert_allclose(energy, cbkit.kinetic_energy(robot, q, qd), rtol=1e-11, atol=1e-11)
