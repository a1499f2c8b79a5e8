"""The inertial-parameter regressor (issue 36): ``Y pi = tau`` against cbkit's own
dynamics, ``Y`` against Pinocchio's ``computeJointTorqueRegressor`` (and the energy
regressors) after the map from cbkit's link frames to Pinocchio's joint frames, and the
base parameters."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf
from cbkit.derivatives import moved_inertia
from cbkit.randomize import random_states
from cbkit.regressor import (PARAMETER_NAMES, base_parameters, energy_regressors, inertial_parameters,
                             joint_torque_regressor, link_of_parameters, parameters_of, physical_problems,
                             static_regressor)

from tests.helpers import scaled, tree_states
from tests.test_derivatives import FLOATING, PinocchioReference, _quiet
from tests.urdf_writer import random_tree_urdf

pin = pytest.importorskip("pinocchio", reason="the reference regressors are Pinocchio's")


def _robots():
    for name in cbkit.bundled_robots():
        yield cbkit.load_robot(name), None
    for seed in (0, 3, 8):
        yield cbkit.random_robot(seed, types="RPSF"), None
    for seed in (0, 2, 5):
        tree = random_tree_urdf(seed)
        yield _quiet(from_urdf, tree.text), tree.text
    path = example_robot_urdf(FLOATING[0])
    yield _quiet(from_urdf, path, floating=True), path.read_text()
    ur5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    yield _quiet(from_urdf, ur5), ur5.read_text()


ROBOTS = list(_robots())
IDS = [r.name + ("" if t is None else " (its own file)") for r, t in ROBOTS]


def _states(robot, n, seed):
    return tree_states(robot, n, seed) if robot.floating or not robot.is_chain else random_states(robot, n, seed)


@pytest.mark.parametrize("robot, text", ROBOTS, ids=IDS)
def test_regressor_times_the_parameters_is_tau(robot, text):
    q, qd, qdd = _states(robot, 200, 36)
    Y = joint_torque_regressor(robot, q, qd, qdd)
    assert Y.shape == (200, robot.nv, 10 * robot.n)
    assert scaled(Y @ inertial_parameters(robot), cbkit.rnea(robot, q, qd, qdd)) <= 1e-12


def _parameter_map(robot, ref: PinocchioReference, q0) -> np.ndarray:
    """P (10 (njoints - 1), 10 n): cbkit's link parameters to Pinocchio's joint-body
    parameters. Link i is in the body of the joint its URDF link's frame hangs from; its
    C-B body frame sits at ``oMi^-1 B_i`` in that joint's frame (identity for the R and
    P links of cbkit's export)."""
    e = ref.engine
    pm, pd = e.pm, e.pd
    ref._state(q0, np.zeros(robot.nv))
    B = cbkit.forward_kinematics(robot, q0).link_frames
    P = np.zeros((10 * (pm.njoints - 1), 10 * robot.n))
    joint_of = {}
    for i, name in enumerate(robot.link_names):
        if pm.existFrame(name):
            j = pm.frames[pm.getFrameId(name)].parentJoint
        else:  # a link the importer added (a joint's fixed origin): on its parent's body
            assert robot.joint_types[i] is cbkit.JointType.F, name
            j = joint_of.get(robot.parents[i], 0)
        joint_of[i] = j
        if j == 0:  # fixed to the base: no parameter of it moves anything
            continue
        X = np.linalg.inv(pd.oMi[j].homogeneous) @ B[i]
        for k in range(10):
            pi = np.zeros(10)
            pi[k] = 1.0
            h, I = moved_inertia(X[:3, :3], X[:3, 3], pi[0], pi[1:4], _tensor(pi[4:]))
            P[10 * (j - 1):10 * j, 10 * i + k] += parameters_of(pi[0], h, I)
    return P


def _tensor(p6):
    xx, xy, yy, xz, yz, zz = p6
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


@pytest.mark.parametrize("robot, text", ROBOTS, ids=IDS)
def test_regressor_matches_pinocchio_after_the_parameter_map(robot, text):
    ref = PinocchioReference(robot, text)
    q, qd, qdd = _states(robot, 200, 7)
    P = _parameter_map(robot, ref, q[0])
    e = ref.engine
    Y = joint_torque_regressor(robot, q, qd, qdd)
    eT, eV = energy_regressors(robot, q, qd)
    pinY, pinT, pinV = [], [], []
    for s in range(len(q)):
        G, sel = ref._state(q[s], qd[s])
        a = np.empty(e.pm.nv)
        a[sel] = G @ ref._engine_vector(qdd[s], ref.vperm)
        Yp = pin.computeJointTorqueRegressor(e.pm, e.pd, e._q, e._v, a)
        pinY.append((G.T @ Yp[sel])[ref.vperm] @ P)
        pinT.append(pin.computeKineticEnergyRegressor(e.pm, e.pd, e._q, e._v) @ P)
        pinV.append(pin.computePotentialEnergyRegressor(e.pm, e.pd, e._q) @ P)
    assert scaled(Y, np.array(pinY)) <= 1e-12
    assert scaled(eT, np.array(pinT)) <= 1e-12
    # a link fixed to the base has a (constant) potential energy in cbkit's and none in
    # Pinocchio's, which leaves the universe's body out: the columns of the moving links
    moving = np.abs(P).sum(axis=0) > 0
    assert scaled(eV[:, moving], np.array(pinV)[:, moving]) <= 1e-12


def test_export_link_frames_are_pinocchios_joint_frames_on_r_and_p_chains():
    """The frames statement of docs/derivatives.md: on cbkit's export of an R/P chain the
    map is the identity (link i's body frame is the frame of URDF joint i after its
    motion)."""
    robot = cbkit.load_robot("cincinnati_t3")
    ref = PinocchioReference(robot)
    P = _parameter_map(robot, ref, robot.home)
    np.testing.assert_allclose(P, np.eye(10 * robot.n), atol=1e-12)


def test_energy_regressors_give_cbkits_energies():
    robot = cbkit.random_robot(5, types="RPSF")
    q, qd, _ = random_states(robot, 50, 5)
    eT, eV = energy_regressors(robot, q, qd)
    pi = inertial_parameters(robot)
    assert scaled(eT @ pi, cbkit.kinetic_energy(robot, q, qd)) <= 1e-12
    assert scaled(eV @ pi, cbkit.potential_energy(robot, q)) <= 1e-12


def test_static_regressor_gives_gravity_and_uses_no_inertia():
    robot = cbkit.load_robot("unimate_2000")
    q, _, _ = random_states(robot, 30, 2)
    Ys = static_regressor(robot, q)
    assert scaled(Ys @ inertial_parameters(robot), cbkit.gravity_torques(robot, q)) <= 1e-12
    inertia_columns = [10 * i + k for i in range(robot.n) for k in range(4, 10)]
    assert np.abs(Ys[..., inertia_columns]).max() == 0.0


@pytest.mark.parametrize("name", ["cincinnati_t3", "unimate_2000", "ibm_7576_scara"])
def test_base_parameters_reproduce_tau_at_new_states(name):
    robot = cbkit.load_robot(name)
    base = base_parameters(robot, rng=1)
    assert 0 < base.rank < 10 * robot.n
    q, qd, qdd = random_states(robot, 100, 99)  # states the QR never saw
    Y = joint_torque_regressor(robot, q, qd, qdd)
    pi = inertial_parameters(robot)
    tau = cbkit.rnea(robot, q, qd, qdd)
    assert scaled(base.regressor(Y) @ (base.K @ pi), tau) <= 1e-10
    # any parameters, not only the robot's: Y pi = Y_b K pi
    other = np.random.default_rng(3).normal(size=pi.shape)
    assert scaled(base.regressor(Y) @ (base.K @ other), Y @ other) <= 1e-9
    # the base regressor has full column rank (its columns scaled: masses and inertias
    # differ by orders of magnitude)
    Yb = base.regressor(Y).reshape(-1, base.rank)
    assert np.linalg.matrix_rank(Yb / np.abs(Yb).max(axis=0)) == base.rank
    # and the same rank from another seed
    assert base_parameters(robot, rng=2).rank == base.rank


@pytest.mark.parametrize("name", ["ibm_7576_scara", "bendix_aa_cnc"])
def test_base_rank_is_the_svd_rank_of_the_regressor_at_other_states(name):
    """A second algorithm: the pivoted QR's rank equals the SVD rank (numpy's
    matrix_rank) of the column-scaled regressor stacked at 400 states it never saw."""
    robot = cbkit.load_robot(name)
    base = base_parameters(robot)
    q, qd, qdd = random_states(robot, 400, 5)
    Y = joint_torque_regressor(robot, q, qd, qdd).reshape(-1, 10 * robot.n)
    scale = np.abs(Y).max(0)
    scale[scale == 0] = 1.0
    assert base.rank == np.linalg.matrix_rank(Y / scale)


def test_parameters_round_trip_and_physical_consistency():
    robot = cbkit.load_robot("cincinnati_t3")
    pi = inertial_parameters(robot)
    for i, link in enumerate(robot.links[:-1]):  # the last carries the payload
        m, c, Ic = link_of_parameters(pi[10 * i:10 * i + 10])
        assert m == pytest.approx(link.mass)
        np.testing.assert_allclose(Ic, link.inertia_matrix, atol=1e-12)
        assert physical_problems(pi[10 * i:10 * i + 10]) == []
    bad = pi[:10].copy()
    bad[0] = -1.0
    assert "not positive" in physical_problems(bad)[0]
    bad = parameters_of(1.0, np.zeros(3), np.diag([1.0, 1.0, 5.0]))
    assert "triangle" in physical_problems(bad)[0]
    assert PARAMETER_NAMES[:5] == ("m", "mcx", "mcy", "mcz", "Ixx") and PARAMETER_NAMES[5] == "Ixy"


def test_top_level_name_and_bad_input():
    assert cbkit.joint_torque_regressor is joint_torque_regressor
    robot = cbkit.load_robot("cincinnati_t3")
    with pytest.raises(cbkit.InputError, match="qd must have shape"):
        joint_torque_regressor(robot, robot.home, np.zeros(3), np.zeros(6))
    with pytest.raises(cbkit.InputError, match="states"):
        base_parameters(robot, states=0)
    with pytest.raises(cbkit.InputError, match="tolerance"):
        base_parameters(robot, tolerance=float("nan"))
