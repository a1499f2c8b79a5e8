"""The universal joint (type U): Rz(theta) Tz(h) Rx(alpha) Ry(beta), theta and alpha its
two variables, its axes crossing at the body origin J_i + h z_i (r = 0).

Held to Pinocchio's ``JointModelUniversal(z, x)`` in models built here in code, joint by
joint from the C-B parameters (FK placements, tau by RNEA, M by CRBA, FD by ABA, the
joints' Jacobians: 1e-12 scaled), to cbkit's numpy path (the thesis' derivative matrices,
``d/dalpha Rx(alpha) = Q_x Rx(alpha)``) at 1e-12, one state to the batch bit for bit, and
through the URDF export (two revolute joints and a cross) read by Pinocchio. Seeded random
states; chains, a tree, F links and a floating root among the robots."""

from __future__ import annotations

import re
import numpy as np
import pinocchio as pin
import pytest

import cbkit
from cbkit.errors import ModelError, RobotFileError
from cbkit.model import Joint, JointType, Link, Robot, inertia_products
from cbkit.notation import after_motion, com_in_body, shape_matrix, variable_matrices
from cbkit.robotfile import robot_from_toml, robot_to_toml
from cbkit.converters.urdf import to_urdf
from tests.helpers import scaled

TOL = 1e-12
N = 12


def _link(rng) -> Link:
    """A random body: a box's principal moments (the triangle inequality holds), turned."""
    m = float(rng.uniform(0.5, 3.0))
    d = rng.uniform(0.1, 1.0, 3) ** 2
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    I = Q @ np.diag(m / 12 * np.array([d[1] + d[2], d[0] + d[2], d[0] + d[1]])) @ Q.T
    return Link(mass=m, inertia=inertia_products(I),
                com=tuple(float(x) for x in rng.normal(size=3) * 0.2), mu=None)


def _u(rng, **kw) -> Joint:
    return Joint(JointType.U, theta=float(rng.uniform(-1, 1)), h=float(rng.uniform(-0.5, 0.5)),
                 alpha=float(rng.uniform(-1, 1)), beta=float(rng.uniform(-1, 1)), limits=(-3.0, 3.0),
                 alpha_limits=(-2.0, 2.0), **kw)


def _rp(rng, typ, **kw) -> Joint:
    return Joint(typ, theta=float(rng.uniform(-1, 1)), h=float(rng.uniform(-0.5, 0.5)), r=float(rng.uniform(-0.5, 0.5)),
                 alpha=float(rng.uniform(-1, 1)), beta=float(rng.uniform(-1, 1)),
                 **({} if typ is JointType.F else {"limits": (-2.0, 2.0)}), **kw)


def _robot(kind: str, seed: int = 7) -> Robot:
    rng = np.random.default_rng(seed)
    R, P, F = JointType.R, JointType.P, JointType.F
    if kind == "chain":
        joints = [_u(rng), _rp(rng, R), _u(rng), _rp(rng, P), _u(rng)]
    elif kind == "tree":  # two branches from link 1, an F link inside one
        joints = [_u(rng), _rp(rng, R), _rp(rng, F), _u(rng), _u(rng, parent=0), _rp(rng, P, parent=4)]
    else:  # floating: a free root, then U joints
        joints = [Joint(JointType.X), _u(rng), _rp(rng, R), _u(rng, parent=0)]
    return Robot(f"u_{kind}", tuple(joints), tuple(_link(rng) for _ in joints), gravity=9.81)


KINDS = ("chain", "tree", "floating")


def _states(robot: Robot, seed: int):
    rng = np.random.default_rng(seed)
    q = np.tile(robot.home, (N, 1)).astype(float)
    lim = robot.limits
    for k in range(robot.nx):
        if robot.floating and k < 7:
            continue
        q[:, k] = rng.uniform(lim[k, 0], lim[k, 1], N)
    if robot.floating:
        q[:, :3] = rng.normal(size=(N, 3))
        quat = rng.normal(size=(N, 4))
        q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    qd, qdd = rng.normal(size=(N, robot.nv)), rng.normal(size=(N, robot.nv))
    return q, qd, qdd


class PinDirect:
    """A Pinocchio model built joint by joint from the robot's C-B parameters: R as
    JointModelRZ, P as JointModelPZ (its constant Rz(theta) in the placement), U as
    JointModelUniversal(z, x) at Tz(h), X as JointModelFreeFlyer; an F link's body appended
    to its parent's joint. Each C-B link's body frame is (joint id, offset in that joint)."""

    def __init__(self, robot: Robot):
        m = pin.Model()
        m.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
        com = com_in_body(robot)
        self.where: list[tuple[int, np.ndarray]] = []
        models = {JointType.R: pin.JointModelRZ, JointType.P: pin.JointModelPZ}
        for i, (j, link) in enumerate(zip(robot.joints, robot.links)):
            p = robot.parents[i]
            jid, off = (0, np.eye(4)) if p < 0 else self.where[p]
            frame = off @ (after_motion(robot.joints[p]) if p >= 0 else np.eye(4))  # frame i in the parent's joint
            inertia = pin.Inertia(link.mass, com[i], link.inertia_matrix)
            if j.type is JointType.F:
                m.appendBodyToJoint(jid, inertia.se3Action(pin.SE3(frame)), pin.SE3.Identity())
                self.where.append((jid, frame))
                continue
            if j.type is JointType.U:
                model, place = pin.JointModelUniversal(np.array([0.0, 0, 1]), np.array([1.0, 0, 0])), \
                    frame @ shape_matrix(0.0, j.h, 0.0, 0.0, 0.0)
            elif j.type is JointType.P:
                model, place = models[j.type](), frame @ shape_matrix(j.theta, 0.0, 0.0, 0.0, 0.0)
            elif j.type is JointType.X:
                model, place = pin.JointModelFreeFlyer(), frame
            else:
                model, place = models[j.type](), frame
            new = m.addJoint(jid, model, pin.SE3(place), f"j{i}")
            m.appendBodyToJoint(new, inertia, pin.SE3.Identity())
            self.where.append((new, np.eye(4)))
        self.model, self.data = m, m.createData()
        assert m.nq == robot.nx and m.nv == robot.nv  # joints added in cbkit's order: q's order too


@pytest.fixture(scope="module", params=KINDS)
def case(request):
    robot = _robot(request.param)
    return robot, PinDirect(robot), _states(robot, 11)


def test_universal_joint_against_pinocchio_built_in_code(case):
    """FK placements of every body, tau (RNEA), M (CRBA), FD (ABA, and cbkit's CRBA path)
    and each moving body's Jacobian, against JointModelUniversal, at 1e-12 scaled."""
    robot, pm, (q, qd, qdd) = case
    m, d = pm.model, pm.data
    k = cbkit.forward_kinematics(robot, q, qd, qdd)
    tau = cbkit.rnea(robot, q, qd, qdd)
    M = cbkit.mass_matrix(robot, q)
    fd = {a: cbkit.forward_dynamics(robot, q, qd, tau, algorithm=a) for a in ("aba", "crba")}
    for s in range(N):
        pin.forwardKinematics(m, d, q[s], qd[s], qdd[s])
        placed = np.array([d.oMi[jid].homogeneous @ off for jid, off in pm.where])
        assert scaled(k.link_frames[s], placed) <= TOL
        assert scaled(tau[s], pin.rnea(m, d, q[s], qd[s], qdd[s])) <= TOL
        Mp = pin.crba(m, d, q[s]).copy()
        assert scaled(M[s], np.triu(Mp) + np.triu(Mp, 1).T) <= TOL
        ref = pin.aba(m, d, q[s], qd[s], tau[s])
        for a, x in fd.items():
            assert scaled(x[s], ref) <= 1e-10, a  # two solves of one system: cond(M) times the rounding
            assert scaled(x[s], qdd[s]) <= 1e-10, a  # and back to the accelerations tau came from
        pin.computeJointJacobians(m, d, q[s])
        for i, (jid, off) in enumerate(pm.where):
            if robot.joints[i].type is JointType.F:
                continue
            J = cbkit.jacobian(robot, q[s], frame=robot.link_names[i])
            assert scaled(J, pin.getJointJacobian(m, d, jid, pin.LOCAL_WORLD_ALIGNED)) <= TOL, i


@pytest.mark.parametrize("kind", KINDS)
def test_universal_joint_compiled_equals_numpy(kind):
    """The compiled kernels against the numpy reference path (derivative matrices) at
    1e-12: every kinematic field, tau and the joint wrenches, M, FD, the Jacobians."""
    robot = _robot(kind)
    q, qd, qdd = _states(robot, 12)
    a, b = (cbkit.forward_kinematics(robot, q, qd, qdd, backend=x) for x in ("compiled", "numpy"))
    for f in ("frames", "velocities", "accelerations", "link_frames", "com_positions", "com_velocities",
              "com_accelerations", "angular_velocities", "angular_accelerations", "frame_angular_velocities",
              "frame_angular_accelerations"):
        assert scaled(getattr(a, f), getattr(b, f)) <= TOL, f
    poses = cbkit.forward_kinematics(robot, q, outputs=("frames",), backend="compiled").frames  # poses alone: their kernel
    assert scaled(poses, b.frames) <= TOL
    a, b = (cbkit.inverse_dynamics(robot, q, qd, qdd, backend=x) for x in ("compiled", "numpy"))
    for f in ("tau", "forces", "moments"):
        assert scaled(getattr(a, f), getattr(b, f)) <= TOL, f
    assert scaled(cbkit.mass_matrix(robot, q, backend="compiled"), cbkit.mass_matrix(robot, q, backend="numpy")) <= TOL
    fa = cbkit.forward_dynamics(robot, q, qd, qdd, backend="compiled")
    fb = cbkit.forward_dynamics(robot, q, qd, qdd, backend="numpy")
    assert scaled(fa, fb) <= 1e-10
    for name in robot.link_names:
        Ja, Jb = (cbkit.jacobian(robot, q, frame=name, backend=x) for x in ("compiled", "numpy"))
        assert scaled(Ja, Jb) <= TOL, name


def test_universal_joint_derivative_matrices():
    """The numpy path's own ingredients: the two single-variable matrices multiply to T,
    and their derivative matrices (Q_z V1, Q_x V2) are T's derivatives by central
    differences."""
    j = _u(np.random.default_rng(3))
    x = np.array([0.4, -0.7])
    V = variable_matrices(j, x)
    T = shape_matrix(x[0], j.h, 0.0, x[1], j.beta)
    np.testing.assert_allclose(V[0].V @ V[1].V, T, rtol=0, atol=1e-15)
    e = 1e-6
    for k in range(2):
        dx = np.eye(2)[k] * e
        num = (shape_matrix(*(x + dx)[:1], j.h, 0.0, (x + dx)[1], j.beta)
               - shape_matrix(*(x - dx)[:1], j.h, 0.0, (x - dx)[1], j.beta)) / (2 * e)
        ana = V[0].dV @ V[1].V if k == 0 else V[0].V @ V[1].dV
        np.testing.assert_allclose(ana, num, rtol=0, atol=1e-9)


@pytest.mark.parametrize("kind", KINDS)
def test_universal_joint_one_state_is_the_batch_to_the_bit(kind):
    robot = _robot(kind)
    q, qd, qdd = _states(robot, 13)
    tau = cbkit.rnea(robot, q, qd, qdd)
    d = cbkit.inverse_dynamics(robot, q, qd, qdd)
    M = cbkit.mass_matrix(robot, q)
    fd = cbkit.forward_dynamics(robot, q, qd, qdd)
    J = cbkit.jacobian(robot, q, frame=robot.link_names[-1])
    for s in (0, 5, N - 1):
        np.testing.assert_array_equal(cbkit.rnea(robot, q[s], qd[s], qdd[s]), tau[s])
        one = cbkit.inverse_dynamics(robot, q[s], qd[s], qdd[s])
        np.testing.assert_array_equal(one.tau, d.tau[s])
        np.testing.assert_array_equal(one.moments, d.moments[s])
        np.testing.assert_array_equal(cbkit.mass_matrix(robot, q[s]), M[s])
        np.testing.assert_array_equal(cbkit.forward_dynamics(robot, q[s], qd[s], qdd[s]), fd[s])
        np.testing.assert_array_equal(cbkit.jacobian(robot, q[s], frame=robot.link_names[-1]), J[s])


@pytest.mark.parametrize("kind", ("chain", "tree"))
def test_universal_joint_urdf_export_read_by_pinocchio(kind):
    """URDF has no universal joint: the export writes theta<i> about z at (0, 0, h), a cross
    link of minimal mass, then alpha<i> about its x axis; Pinocchio's model of that file
    agrees with cbkit (the cross' 1e-12 kg: 1e-9)."""
    robot = _robot(kind)
    text = to_urdf(robot)
    assert 'name="link1_cross"' in text and 'name="alpha1"' in text
    m = pin.buildModelFromXML(text)
    m.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
    d = m.createData()
    order = np.array([m.joints[m.getJointId(n)].idx_q for n in robot.variable_names])
    assert m.nq == robot.dof and sorted(order) == list(range(robot.dof))
    q, qd, qdd = _states(robot, 14)
    tau = cbkit.rnea(robot, q, qd, qdd)
    M = cbkit.mass_matrix(robot, q)
    for s in range(N):
        Q, V, A = (np.zeros(m.nq) for _ in range(3))
        Q[order], V[order], A[order] = q[s], qd[s], qdd[s]
        assert scaled(tau[s], pin.rnea(m, d, Q, V, A)[order]) <= 1e-9
        Mp = pin.crba(m, d, Q).copy()
        assert scaled(M[s], (np.triu(Mp) + np.triu(Mp, 1).T)[np.ix_(order, order)]) <= 1e-9
        pin.framesForwardKinematics(m, d, Q)
        for i, name in enumerate(robot.link_names):
            assert scaled(cbkit.frame_pose(robot, q[s], name), d.oMf[m.getFrameId(name)].homogeneous) <= 1e-12


def test_universal_joint_robot_file_round_trip_and_refusals():
    robot = _robot("tree")
    text = robot_to_toml(robot)
    assert 'type = "U"' in text and "alpha_limits" in text
    back = robot_from_toml(text)
    assert back == robot
    cut = re.sub(r"alpha_limits = \[[^\]]*\]\n", "", text, count=1)  # joint 1's
    with pytest.raises(RobotFileError, match=r"joint 1, key 'alpha_limits'"):
        robot_from_toml(cut)
    with pytest.raises(RobotFileError, match=r"joint 1, key 'r'.*not a key of a U joint"):
        robot_from_toml(text.replace('type = "U"\n', 'type = "U"\nr = 0.1\n', 1))


def test_universal_joint_problems():
    """Joint.problems: crossing axes (r = 0), alpha's limits required for U and only there,
    no mimic; the reference values theta and alpha within their limits are q's home."""
    base = dict(type=JointType.U, h=0.2, alpha=0.3, limits=(-1.0, 1.0), alpha_limits=(-1.0, 1.0))
    assert Joint(**base).reference == (0.0, 0.3)
    assert Joint(**base).variable_limits == ((-1.0, 1.0), (-1.0, 1.0))
    for change, key in ((dict(r=0.1), "r"), (dict(alpha_limits=None), "alpha_limits"),
                        (dict(alpha_limits=(1.0, -1.0)), "alpha_limits"), (dict(mimic=cbkit.model.Mimic(0)), "mimic")):
        with pytest.raises(ModelError) as exc:
            Joint(**{**base, **change})
        assert key in [k for k, _ in exc.value.problems], change
    with pytest.raises(ModelError, match="only a U joint has alpha_limits"):
        Joint(JointType.R, alpha_limits=(-1.0, 1.0))
    assert JointType.U.variables == ("theta", "alpha") and JointType.U.nvel == 2


def test_universal_joint_in_the_parameter_table():
    from cbkit.tables import parameter_table

    robot = _robot("chain")
    table = parameter_table(robot)
    row = next(line for line in table.splitlines() if line.startswith("| 1 |"))
    assert "| U |" in row and row.count("*") == 2 and "alpha -114.592 / 114.592 deg" in row


def test_universal_joint_mjcf_export_refuses_in_one_line():
    from cbkit.converters.mjcf import MJCFExportError, to_mjcf

    robot = _robot("chain")
    with pytest.raises(MJCFExportError, match=r"u_chain: joint 1 \(.*\) is a universal \(U\) joint") as exc:
        to_mjcf(robot)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("kind", KINDS)
def test_universal_joint_whole_body_compiled_equals_numpy(kind):
    """The whole-body kernels' U joint (cbkit/_body_kernels.py: its poses and the alpha
    column about the cross' x axis) against the numpy path; one state equal to the batch."""
    robot = _robot(kind)
    q, _, _ = _states(robot, 15)
    for name in ("center_of_mass", "com_jacobian", "centroidal_momentum_matrix"):
        def f(*args, **kwargs):  # center_of_mass: c (its rates are the Jacobian's, checked next)
            out = getattr(cbkit, name)(*args, **kwargs)
            return out[0] if isinstance(out, tuple) else out

        a, b = (f(robot, q, backend=x) for x in ("compiled", "numpy"))
        assert scaled(a, b) <= TOL, name
        assert np.array_equal(f(robot, q[3]), a[3]), name
