"""The articulated-body algorithm (O(n) forward dynamics, the C-B S joint included) against
the composite-rigid-body mass matrix and a Cholesky solve (a second algorithm), and against
Pinocchio on files cbkit did not write (the floating robots of tests/test_floating_base.py and
the random trees of tests/test_trees.py run the default path, which is this one) and on
cbkit's exported URDF of robots with S joints (Pinocchio reads the S mechanism with its mimic
joint as its own joint; the adapter couples it back: ``solve(G^T M G, G^T (tau - b))``)."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
from cbkit.randomize import random_states

from tests.helpers import BUNDLED


def _bound(robot, q) -> float:
    """What the comparison of two exact solvers may differ by: cond(M) x 1e-14, at least
    1e-12 (relative to the largest acceleration)."""
    return max(1e-12, 1e-14 * float(np.linalg.cond(cbkit.mass_matrix(robot, q)).max()))


def _states(robot, n, seed):
    q, qd, _ = random_states(robot, n, seed)
    return q, qd, np.random.default_rng(seed + 1).uniform(-5, 5, qd.shape)


def _relative(a, b):
    return np.abs(a - b).max(axis=-1) / np.maximum(1.0, np.abs(b).max(axis=-1))


def _agree(robot, n=200, seed=0):
    q, qd, tau = _states(robot, n, seed)
    a = cbkit.forward_dynamics(robot, q, qd, tau, algorithm="aba")
    b = cbkit.forward_dynamics(robot, q, qd, tau, algorithm="crba")
    err = _relative(a, b)
    assert err.max() <= _bound(robot, q), (robot.name, err.max())
    # and it is forward dynamics: inverse dynamics of the result gives tau back
    np.testing.assert_allclose(cbkit.rnea(robot, q, qd, a), tau, atol=1e-9 * max(1.0, robot.total_mass))
    return err.max()


@pytest.mark.parametrize("name", BUNDLED)
def test_aba_equals_crba_on_the_thesis_robots(name):
    _agree(cbkit.load_robot(name))


@pytest.mark.parametrize("seed", range(50))
def test_aba_equals_crba_on_random_chains_with_s_joints(seed):
    _agree(cbkit.random_robot(seed, n=2 + seed % 9, types="RPSF"), n=200, seed=seed)


def test_the_random_chains_hold_s_joints_and_s_joints_with_children():
    """The 50 chains above exercise the S joint's two stages with a subtree on its tip and
    without one (an S joint last), R, P and F alike."""
    robots = [cbkit.random_robot(seed, n=2 + seed % 9, types="RPSF") for seed in range(50)]
    kinds = [j.type.name for r in robots for j in r.joints]
    assert {"R", "P", "S", "F"} <= set(kinds)
    s_inner = sum(1 for r in robots for i, j in enumerate(r.joints) if j.type.name == "S" and i < r.n - 1)
    s_last = sum(1 for r in robots if r.joints[-1].type.name == "S")
    assert s_inner >= 10 and s_last >= 3, (s_inner, s_last)


def test_aba_with_an_s_joint_on_a_tree_and_a_payload():
    """Two branches hang from an S joint's tip (its tip body carries both subtrees), the
    payload on the last link."""
    J, L = cbkit.Joint, cbkit.Link
    T = cbkit.JointType
    joints = (J(T.R, h=0.3, r=0.1, alpha=0.35), J(T.S, a=0.4, alpha=-0.5, beta=0.25, phi_limits=(-2.0, 2.0)), J(T.R, h=0.1, r=0.25, parent=1),
              J(T.P, theta=0.7, r=0.05, parent=1), J(T.S, a=0.2, beta=0.2, parent=3, phi_limits=(-2.0, 2.0)))
    links = tuple(L(mass=1.0 + 0.3 * i, inertia=(0.02, 0.03, 0.01 + 0.005 * i, 0.001, -0.002, 0.0005), name=f"b{i}")
                  for i in range(5))
    robot = cbkit.Robot("s-tree", joints, links, payload=0.7)
    assert robot.children[1] == (2, 3)
    _agree(robot, n=200, seed=4)


def _pinocchio(robot):
    from cbkit.validation.suite import robot_engines

    return robot_engines(robot, ["pinocchio"])["pinocchio"]


@pytest.mark.parametrize("seed", range(0, 50, 5))
def test_aba_with_s_joints_equals_pinocchio(seed):
    robot = cbkit.random_robot(seed, n=2 + seed % 9, types="RPSF")
    q, qd, tau = _states(robot, 200, seed)
    engine = _pinocchio(robot)
    ref = engine.forward_dynamics(q, qd, tau)
    err = _relative(cbkit.forward_dynamics(robot, q, qd, tau, algorithm="aba"), ref)
    assert err.max() <= max(1e-9, 1e-13 * float(np.linalg.cond(engine.mass_matrix(q)).max())), err.max()


def test_aba_on_the_unimate_equals_pinocchio():
    robot = cbkit.load_robot("unimate_2000")
    q, qd, tau = _states(robot, 200, 3)
    err = _relative(cbkit.forward_dynamics(robot, q, qd, tau, algorithm="aba"), _pinocchio(robot).forward_dynamics(q, qd, tau))
    assert err.max() <= 1e-9, err.max()


def test_aba_is_refused_with_a_mimic_joint_and_auto_falls_back():
    """A mimic joint couples two joints' variables by a constraint the tree's recursion does
    not see: algorithm='aba' is refused with the reason, 'auto' takes the CRBA of the
    coupled M."""
    J, L = cbkit.Joint, cbkit.Link
    joints = (J(cbkit.JointType.R, h=0.3, r=0.2), J(cbkit.JointType.R, r=0.3), J(cbkit.JointType.R, r=0.2,
                                                                                 mimic=cbkit.Mimic(1, -0.5, 0.1)))
    links = tuple(L(mass=1.0, inertia=(0.01, 0.02, 0.03, 0, 0, 0), name=f"b{i}") for i in range(3))
    robot = cbkit.Robot("mimic", joints, links)
    assert robot.coupled
    q, qd, _ = random_states(robot, 5, 2)
    tau = np.ones_like(qd)
    with pytest.raises(cbkit.InputError, match="no mimic joint"):
        cbkit.forward_dynamics(robot, q, qd, tau, algorithm="aba")
    np.testing.assert_array_equal(cbkit.forward_dynamics(robot, q, qd, tau),
                                  cbkit.forward_dynamics(robot, q, qd, tau, algorithm="crba"))


@pytest.mark.parametrize("seed", range(25))
def test_the_joint_frame_aba_equals_the_base_frame_aba(seed):
    """Trees of R, P and F joints on a fixed root run the ABA in the bodies' own frames
    (:func:`cbkit._kernels._aba_local_range`); it is held to the base-frame ABA (the one
    that also takes S joints and free roots, a second formulation of the same recursion),
    to the CRBA + Cholesky path, and to inverse dynamics, on seeded chains and trees with a
    payload on odd seeds."""
    import dataclasses

    from cbkit import _kernels
    from cbkit.chain import dynamics_chain
    from cbkit.randomize import random_robot
    from tests.urdf_writer import random_tree_urdf

    robot = random_robot(seed, 3 + seed % 10, types="RPF")
    if seed % 3 == 2:  # a tree of the tests' own URDF writer (its mimic joints cut away: a plain tree)
        import re

        robot = cbkit.from_urdf(re.sub(r"<mimic[^>]*/>", "", random_tree_urdf(seed).text))
    if seed % 2:
        robot = dataclasses.replace(robot, payload=1.7)
    chain = dynamics_chain(robot)
    codes = set(chain.ints[:chain.n].tolist())
    assert codes <= {_kernels.R_, _kernels.P_, _kernels.F_} and (_kernels.R_ in codes or _kernels.P_ in codes)
    q, qd, tau = _states(robot, 120, seed)
    q, qd, tau = (np.ascontiguousarray(x, dtype=float) for x in (q, qd, tau))
    local, base = np.empty_like(tau), np.empty_like(tau)
    ok_l, ok_b = np.empty(len(q), dtype=bool), np.empty(len(q), dtype=bool)
    _kernels._aba_local_range(0, len(q), chain.ints, chain.links, robot.gravity, robot.payload, q, qd, tau, local, ok_l)
    _kernels._aba_range(0, len(q), chain.ints, chain.links, robot.gravity, robot.payload, q, qd, tau, base, ok_b)
    assert ok_l.all() and ok_b.all()
    assert _relative(local, base).max() <= _bound(robot, q)
    _agree(robot, n=120, seed=seed)  # the default path (now the joint-frame one) against the CRBA
