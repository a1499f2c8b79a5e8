"""``all_terms``: every term of a state batch from one checked pass.

Reference: the function of each term's name (``forward_kinematics``/``frame_pose``,
``rnea``, ``mass_matrix``, ``gravity_torques``, ``bias_forces``, ``jacobian``,
``jacobian_dot_qd``, ``forward_dynamics``), each of which the validation holds equal to
the engines; and the count of state checks (one for a robot without mimic joints).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf
from cbkit.randomize import random_robot, random_states
from cbkit.rigid_body import all_terms

from tests.urdf_writer import random_tree_urdf


def _each(robot, q, qd, qdd, tau, frames, frame, backend="auto"):
    """The terms from the separate public functions."""
    return {
        "frames": np.stack([cbkit.frame_pose(robot, q, f, backend=backend) for f in frames], axis=-3),
        "tau": cbkit.rnea(robot, q, qd, qdd, backend=backend),
        "mass_matrix": cbkit.mass_matrix(robot, q, backend=backend),
        "gravity": cbkit.gravity_torques(robot, q),
        "bias": cbkit.bias_forces(robot, q, qd),
        "jacobian": cbkit.jacobian(robot, q, frame=frame, backend=backend),
        "jacobian_dot_qd": cbkit.jacobian_dot_qd(robot, q, qd, frame=frame, backend=backend),
        "forward_dynamics": cbkit.forward_dynamics(robot, q, qd, tau, backend=backend),
    }


def _assert_equal_terms(robot, q, qd, qdd, tau=None, frames=None, frame=None, backend="auto"):
    t = all_terms(robot, q, qd, qdd, tau, frames=frames, frame=frame, backend=backend)
    applied = cbkit.rnea(robot, q, qd, qdd) if tau is None else tau
    want = _each(robot, q, qd, qdd, applied, list(range(1, robot.n + 2)) if frames is None else frames, frame, backend)
    for key, value in want.items():
        got = getattr(t, key)
        assert got.shape == value.shape, key
        scale = max(1.0, float(np.abs(value).max()))
        np.testing.assert_allclose(got, value, rtol=0, atol=1e-12 * scale, err_msg=key)
    return t


THESIS = ("cincinnati_t3", "bendix_aa_cnc", "unimate_2000", "ibm_7576_scara", "space_shuttle_rms")


@pytest.mark.parametrize("name", THESIS)
def test_every_term_equals_its_function_on_the_thesis_robots(name):
    robot = cbkit.load_robot(name)
    q, qd, qdd = random_states(robot, 25, 3)
    t = _assert_equal_terms(robot, q, qd, qdd)
    # forward dynamics under the inverse dynamics' own tau returns qdd
    np.testing.assert_allclose(t.forward_dynamics, qdd, atol=1e-8 * max(1.0, np.abs(qdd).max()))


@pytest.mark.parametrize("seed", range(6))
def test_every_term_equals_its_function_on_random_chains_both_backends(seed):
    robot = random_robot(seed, types="RPSF")
    q, qd, qdd = random_states(robot, 7, seed)
    tau = np.random.default_rng(seed).uniform(-3, 3, qd.shape)
    for backend in ("compiled", "numpy"):
        _assert_equal_terms(robot, q, qd, qdd, tau, backend=backend)


@pytest.mark.parametrize("seed", (0, 5, 11))
def test_every_term_equals_its_function_on_trees_with_named_frames(seed):
    tree = random_tree_urdf(seed)
    robot = from_urdf(tree.text)
    q, qd, qdd = random_states(robot, 5, seed)
    _assert_equal_terms(robot, q, qd, qdd, frames=list(tree.links), frame=tree.leaves[0])


def test_a_floating_base_and_its_feet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        robot = from_urdf(example_robot_urdf("solo_description/robots/solo12.urdf"), floating=True)
    q, qd, qdd = random_states(robot, 4, 2)
    _assert_equal_terms(robot, q, qd, qdd, frames=["FL_FOOT", "HR_FOOT", 1], frame="FL_FOOT")


def test_one_state_without_a_batch_dimension():
    robot = cbkit.load_robot("cincinnati_t3")
    q, qd, qdd = random_states(robot, 1, 9)
    t = _assert_equal_terms(robot, q[0], qd[0], qdd[0])
    assert t.tau.shape == (robot.dof,) and t.frames.shape == (robot.n + 1, 4, 4)


def test_the_states_are_checked_once(monkeypatch):
    """One call of the boundary check for q, qd, qdd (the separate functions make eight)."""
    import cbkit.dynamics
    import cbkit.kinematics
    import cbkit.rigid_body
    import cbkit.state

    calls = []
    original = cbkit.state.joint_state

    def counted(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    for module in (cbkit.rigid_body, cbkit.kinematics, cbkit.dynamics):
        monkeypatch.setattr(module, "joint_state", counted)
    robot = cbkit.load_robot("cincinnati_t3")
    q, qd, qdd = random_states(robot, 10, 1)
    all_terms(robot, q, qd, qdd)
    assert len(calls) == 1
    calls.clear()
    _each(robot, q, qd, qdd, qdd, [1, robot.n + 1], None)
    assert len(calls) >= 8


def test_a_bad_state_is_named_once():
    robot = cbkit.load_robot("cincinnati_t3")
    q = robot.home.copy()
    q[2] = np.nan
    with pytest.raises(cbkit.errors.InputError, match="q has a non-finite value at index"):
        all_terms(robot, q, np.zeros(robot.dof), np.zeros(robot.dof))
    with pytest.raises(cbkit.errors.InputError, match="tau must have shape"):
        all_terms(robot, robot.home, np.zeros(robot.dof), np.zeros(robot.dof), np.zeros(robot.dof + 1))


def test_a_massless_joint_gives_nan_forward_dynamics_not_an_error():
    """As the engines return it: the comparison then names a joint that moves no mass."""
    import dataclasses

    robot = random_robot(4, n=3, types="R")
    links = list(robot.links)
    links[-1] = dataclasses.replace(links[-1], mass=0.0, inertia=(0.0,) * 6)
    robot = dataclasses.replace(robot, links=tuple(links), payload=0.0)
    q, qd, qdd = random_states(robot, 3, 0)
    t = all_terms(robot, q, qd, qdd)
    assert np.isnan(t.forward_dynamics).all()
    np.testing.assert_allclose(t.tau, cbkit.rnea(robot, q, qd, qdd), atol=1e-12)
