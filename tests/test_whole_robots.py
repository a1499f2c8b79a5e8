"""Whole robots on a floating base, the whole-body quantities, external wrenches, robot
files of trees and the commands on URDF trees.

References: Pinocchio reading the original example-robot-data URDF files (files cbkit
did not write) with ``JointModelFreeFlyer`` as the root (its free-flyer layout is cbkit's:
q[:7] = position and quaternion x y z w, v[:6] = linear then angular velocity in the root
frame), finite differences of the configuration for the quaternion rate, and the
conservation of energy for the simulation.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf, to_urdf

from tests.helpers import cli, tree_states

pin = pytest.importorskip("pinocchio")  # in the test extra; the reference engine

FLOATING = {
    "solo12": "solo_description/robots/solo12.urdf",
    "anymal_c": "anymal_c_simple_description/urdf/anymal.urdf",
    "talos_reduced": "talos_data/robots/talos_reduced.urdf",
}


def _quiet_import(path, **kw):
    with warnings.catch_warnings():  # example-robot-data files carry massless inertias the importer warns about
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        return from_urdf(path, **kw)


class PinocchioTwin:
    """The same URDF in Pinocchio, and the map from cbkit's q, qd to Pinocchio's (by joint
    name; Pinocchio stores a continuous joint as (cos, sin))."""

    def __init__(self, path, robot: cbkit.Robot):
        root = (pin.JointModelFreeFlyer(),) if robot.floating else ()
        self.model = pin.buildModelFromUrdf(str(path), *root, mimic=robot.coupled)
        self.data = self.model.createData()
        self.model.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
        self.k0, self.v0 = (7, 6) if robot.floating else (0, 0)
        self.joints = [self.model.joints[self.model.getJointId(n)] for n in robot.variable_names[self.k0:]]
        self.iv = list(range(self.v0)) + [j.idx_v for j in self.joints]

    def q(self, q):
        Q = np.zeros(self.model.nq)
        Q[:self.k0] = q[:self.k0]
        for j, x in zip(self.joints, q[self.k0:]):
            if j.nq == 2:
                Q[j.idx_q], Q[j.idx_q + 1] = np.cos(x), np.sin(x)
            else:
                Q[j.idx_q] = x
        return Q

    def v(self, v):
        V = np.zeros(self.model.nv)
        V[self.iv] = v
        return V


@pytest.fixture(scope="module", params=sorted(FLOATING))
def floating(request):
    path = example_robot_urdf(FLOATING[request.param])
    robot = _quiet_import(path, floating=True)
    return path, robot, PinocchioTwin(path, robot)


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


def test_whole_body_quantities_and_external_wrenches_agree_with_pinocchio(floating):
    """Centre of mass (position, velocity, acceleration), its Jacobian, the centroidal
    momentum and its matrix, and rnea with external wrenches on two feet (Pinocchio's
    fext: each wrench moved to its joint's frame)."""
    path, robot, twin = floating
    m, d = twin.model, twin.data
    q, qd, qdd = tree_states(robot, 4, 5)
    c, cd, cdd = cbkit.center_of_mass(robot, q, qd, qdd)
    Jc = cbkit.com_jacobian(robot, q)
    Ag = cbkit.centroidal_momentum_matrix(robot, q)
    hg = cbkit.centroidal_momentum(robot, q, qd)
    rng = np.random.default_rng(9)
    feet = [robot.link_names[i] for i in robot.leaves[:2]]
    ext = {f: rng.normal(size=(len(q), 6)) for f in feet}
    tau_ext = cbkit.rnea(robot, q, qd, qdd, external=ext)
    assert np.abs(tau_ext - cbkit.rnea(robot, q, qd, qdd)).max() > 1e-3  # the wrenches act
    for s in range(len(q)):
        Q, V, A = twin.q(q[s]), twin.v(qd[s]), twin.v(qdd[s])
        pin.centerOfMass(m, d, Q, V, A)
        for mine, ref in ((c[s], d.com[0]), (cd[s], d.vcom[0]), (cdd[s], d.acom[0])):
            np.testing.assert_allclose(mine, ref, atol=1e-12)
        np.testing.assert_allclose(Jc[s], pin.jacobianCenterOfMass(m, d, Q)[:, twin.iv], atol=1e-12)
        np.testing.assert_allclose(Ag[s], pin.ccrba(m, d, Q, V)[:, twin.iv], atol=1e-11 * robot.total_mass)
        np.testing.assert_allclose(hg[s], d.hg.vector, atol=1e-11 * robot.total_mass)
        pin.framesForwardKinematics(m, d, Q)
        fext = [pin.Force.Zero() for _ in range(m.njoints)]
        for f, w in ext.items():
            fid = m.getFrameId(f, pin.BODY)
            P = d.oMf[fid].translation
            joint = m.frames[fid].parentJoint
            fext[joint] += d.oMi[joint].actInv(pin.Force(w[s, :3], w[s, 3:] + np.cross(P, w[s, :3])))
        np.testing.assert_allclose(tau_ext[s], pin.rnea(m, d, Q, V, A, fext)[twin.iv], atol=1e-11 * robot.total_mass)


def test_a_quaternion_off_unit_norm_is_named():
    robot = _quiet_import(example_robot_urdf(FLOATING["solo12"]), floating=True)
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

    robot = _quiet_import(example_robot_urdf(FLOATING["solo12"]), floating=True)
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


def test_export_of_a_floating_robot_reads_back_free():
    """to_urdf of a floating import writes the root as the URDF's root link: Pinocchio
    with a free-flyer on it computes the same tau as on the original file."""
    path = example_robot_urdf(FLOATING["solo12"])
    robot = _quiet_import(path, floating=True)
    again = PinocchioTwin.__new__(PinocchioTwin)
    again.model = pin.buildModelFromXML(to_urdf(robot), pin.JointModelFreeFlyer())
    again.data = again.model.createData()
    again.model.gravity.linear = np.array([0, 0, -robot.gravity])
    again.k0, again.v0 = 7, 6
    again.joints = [again.model.joints[again.model.getJointId(n)] for n in robot.variable_names[7:]]
    again.iv = list(range(6)) + [j.idx_v for j in again.joints]
    twin = PinocchioTwin(path, robot)
    q, qd, qdd = tree_states(robot, 3, 4)
    for s in range(3):
        a = pin.rnea(twin.model, twin.data, twin.q(q[s]), twin.v(qd[s]), twin.v(qdd[s]))[twin.iv]
        b = pin.rnea(again.model, again.data, again.q(q[s]), again.v(qd[s]), again.v(qdd[s]))[again.iv]
        np.testing.assert_allclose(a, b, atol=1e-12)


TREE_FILE = """
name = "two-armed torso"
gravity = 9.81

[[joints]]
type = "R"
link = "torso"
theta = 0.0
h = 0.5
r = 0.0
alpha = 90.0
beta = 0.0
limits = [-180.0, 180.0]
mass = 5.0
inertia = [0.2, 0.25, 0.15, 0.01, 0.0, 0.02]
mu = 0.5

[[joints]]
type = "R"
name = "left"
link = "left_arm"
parent = "torso"
theta = 0.0
h = 0.3
r = 0.2
alpha = 0.0
beta = 0.0
limits = [-90.0, 90.0]
mass = 1.0
inertia = [0.01, 0.01, 0.005, 0.0, 0.0, 0.0]
com = [0.1, 0.0, 0.1]

[[joints]]
type = "R"
name = "right"
link = "right_arm"
parent = 1
theta = 10.0
h = -0.3
r = 0.2
alpha = 0.0
beta = 30.0
limits = [-90.0, 90.0]
mass = 1.0
inertia = [0.01, 0.01, 0.005, 0.0, 0.0, 0.0]
com = [0.1, 0.0, -0.1]
mimic = { joint = "left", multiplier = -1.0, offset = 10.0 }

[[frames]]
name = "left_hand"
link = "left_arm"
xyz = [0.2, 0.0, 0.3]
rpy = [0.0, 90.0, 0.0]
"""


def test_a_robot_file_tree_with_mimic_and_frames_round_trips(tmp_path):
    """A tree written by hand as a robot file: the parents, names, mimic coupling and
    frame read back from robot_to_toml unchanged, the kinematics of the mimic joint is its
    coupling (x = -x_left + 10 deg), and both backends agree on tau and M."""
    path = tmp_path / "torso.toml"
    path.write_text(TREE_FILE)
    robot = cbkit.load_robot(path)
    assert robot.parents == (-1, 0, 0) and not robot.is_chain and robot.children == ((1, 2), (), ())
    assert robot.link_names == ("torso", "left_arm", "right_arm") and robot.variable_names == ("theta1", "left")
    assert robot.dof == 2 and robot.nx == 3 and robot.coupled
    G, b = robot.coupling
    np.testing.assert_allclose(G, [[1, 0], [0, 1], [0, -1]])
    np.testing.assert_allclose(b, [0, 0, np.radians(10.0)])
    again = cbkit.robot_from_toml(cbkit.robot_to_toml(robot))
    assert again.joints == robot.joints and again.links == robot.links
    q = np.array([0.3, 0.4])
    np.testing.assert_allclose(cbkit.frame_pose(again, q, "left_hand"), cbkit.frame_pose(robot, q, "left_hand"), atol=1e-15)
    # the mimic joint's frame: the uncoupled tree at x = G q + b
    x = G @ q + b
    np.testing.assert_allclose(cbkit.forward_kinematics(robot, q).frames,
                               cbkit.forward_kinematics(robot.uncoupled, x).frames, atol=1e-15)
    qd, qdd = np.array([0.5, -1.0]), np.array([1.5, 0.2])
    for fn in (lambda bk: cbkit.rnea(robot, q, qd, qdd, backend=bk), lambda bk: cbkit.mass_matrix(robot, q, backend=bk)):
        np.testing.assert_allclose(fn("compiled"), fn("numpy"), atol=1e-12)
    # M = G^T M_x G and tau = G^T tau_x, the virtual work of the coupled tree
    Mx = cbkit.mass_matrix(robot.uncoupled, x)
    np.testing.assert_allclose(cbkit.mass_matrix(robot, q), G.T @ Mx @ G, atol=1e-14)
    # the table shows the parent column and the coupling
    table = cli(["table", path]).stdout
    assert "| parent |" in table and "1 (torso)" in table and "= -1 x left + 10" in table


@pytest.mark.parametrize("change, message", [
    ('parent = "torso"', None),
    ('parent = "nowhere"', "joint 2, key 'parent': names a link 'nowhere' that does not exist"),
    ("parent = 3", "hangs from link 3, which comes after it"),
    ('mimic = { joint = "elbow" }', "joint 2, key 'mimic': names a leader joint 'elbow' that does not exist"),
])
def test_robot_file_tree_errors_name_the_joint_and_key(tmp_path, change, message):
    text = TREE_FILE.replace('parent = "torso"', change, 1)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    result = cli(["table", path])
    if message is None:
        assert result.returncode == 0
    else:
        assert result.returncode == 2 and message in result.stderr and "Traceback" not in result.stderr
        assert result.stderr.count("\n") == 1 and "bad.toml" in result.stderr


def test_a_cycle_of_parents_is_named():
    joints = (cbkit.Joint(cbkit.JointType.R), cbkit.Joint(cbkit.JointType.R, parent=2),
              cbkit.Joint(cbkit.JointType.R, parent=1))
    links = tuple(cbkit.Link(mass=1.0, name=n) for n in ("a", "b", "c"))
    with pytest.raises(cbkit.ModelError, match="cycle: b -> c -> b"):
        cbkit.Robot(name="loop", joints=joints, links=links)


def test_commands_take_a_urdf_tree_and_a_floating_base():
    """fk, dynamics and table on the Panda's whole tree (the joints by their URDF names)
    and on Solo12 floating (the root's six velocities named); a bad combination is one
    line, exit 2."""
    panda = example_robot_urdf("panda_description/urdf/panda.urdf")
    out = cli(["dynamics", panda, "--json"])
    assert out.returncode == 0
    import json

    data = json.loads(out.stdout)
    robot = _quiet_import(panda)
    assert data["variables"] == list(robot.variable_names)
    np.testing.assert_allclose(data["tau"], cbkit.rnea(robot, robot.home, np.zeros(robot.nv), np.zeros(robot.nv)),
                               atol=1e-12)
    solo = example_robot_urdf(FLOATING["solo12"])
    out = cli(["dynamics", solo, "--floating"])
    assert out.returncode == 0 and "root_joint.vz [N]" in out.stdout and "root_joint.wz [N m]" in out.stdout
    bad = cli(["fk", "cincinnati_t3", "--floating"])
    assert bad.returncode == 2 and "apply to a URDF" in bad.stderr
    bad = cli(["fk", panda, "--tip", "panda_hnad"])
    assert bad.returncode == 2 and "did you mean 'panda_hand'" in bad.stderr


def test_ik_reaches_a_named_frame_of_a_tree():
    """Inverse kinematics of the Panda's hand (a URDF link, a named frame), on its whole
    tree with the mimic finger: 20 seeded reachable targets, every one converged, and the
    solution puts the frame on the target."""
    robot = _quiet_import(example_robot_urdf("panda_description/urdf/panda.urdf"))
    rng = np.random.default_rng(8)
    lim = robot.limits
    q_true = rng.uniform(lim[:, 0], lim[:, 1], (20, robot.dof))
    targets = cbkit.frame_pose(robot, q_true, "panda_hand")
    ik = cbkit.inverse_kinematics(robot, targets, frame="panda_hand")
    assert ik.converged.all()
    np.testing.assert_allclose(cbkit.frame_pose(robot, ik.q, "panda_hand"), targets, atol=1e-9)


def test_check_of_a_floating_quadruped_names_the_link_whose_mass_changed(tmp_path):
    """A baseline of Solo12 floating: an unchanged copy passes (the baseline's floating
    choice reused without options), a 1 % mass change on FR_LOWER_LEG exits 1 naming the
    link and its old and new mass."""
    import re

    original = example_robot_urdf(FLOATING["solo12"]).read_text()
    urdf = tmp_path / "solo.urdf"
    urdf.write_text(original)
    baseline = tmp_path / "solo.json"
    assert cli(["baseline", urdf, "--floating", "-o", baseline, "--states", "5"]).returncode == 0
    same = cli(["check", baseline])
    assert same.returncode == 0 and "unchanged" in same.stdout
    link = re.search(r'<link name="FR_LOWER_LEG">.*?<mass value="([^"]+)"', original, re.S)
    mass = float(link.group(1))
    changed = original[:link.start(1)] + repr(mass * 1.01) + original[link.end(1):]
    urdf.write_text(changed)
    moved = cli(["check", baseline])
    assert moved.returncode == 1
    line = next(l for l in moved.stdout.splitlines() if l.startswith("note: link "))
    assert line.startswith("note: link FR_LOWER_LEG") and ": mass " in line  # (a fused C-B link says which URDF links)
    old, new = (float(v) for v in re.search(r"mass ([0-9.e-]+) -> ([0-9.e-]+)", line).groups())
    assert abs(new / old - 1.0 - 0.01 * mass / old) < 1e-6  # the link's C-B body: FR_LOWER_LEG and its fixed foot


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_floating_dynamics_do_not_depend_on_where_the_robot_stands(backend):
    """Solo12 at 1 m, 1 km and 100 km from the world origin: tau, M and FD equal to 1e-12
    relative to the robot at the origin (gravity is uniform, so they must not change; the
    solvers compute about the root, not the world origin)."""
    robot = _quiet_import(example_robot_urdf(FLOATING["solo12"]), floating=True)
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


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
@pytest.mark.parametrize("name", ["cincinnati_t3", "unimate_2000"])
def test_fixed_base_dynamics_do_not_depend_on_where_the_robot_is_mounted(name, backend):
    """A thesis robot mounted by a leading fixed C-B link at 1 m, 1 km and 100 km from the
    base origin (and turned 0.4 rad): tau, the joint forces, the moving links' moments, M
    and FD equal to 1e-12 relative to the robot mounted at 1 m (they used to lose digits
    with the square of the distance: M off by 3e-9, FD by 8e-7 at 100 km); the mount's own
    moment, about the base origin, is the statics of what it carries; frames stay where
    they are."""
    import dataclasses

    base = cbkit.load_robot(name)
    q, qd, qdd = tree_states(base, 30, 8)
    applied = np.random.default_rng(2).normal(size=qd.shape)

    def mounted(d):
        mount = cbkit.Joint(cbkit.JointType.F, theta=0.4, h=0.64 * d, r=0.77 * d)
        return dataclasses.replace(base, joints=(mount,) + base.joints, links=(cbkit.Link(),) + base.links,
                                   settings=cbkit.settings.Settings())  # its [sweep] names variables by number

    def values(robot):
        d = cbkit.inverse_dynamics(robot, q, qd, qdd, backend=backend)
        return (d.tau, d.forces, d.moments[:, 1:], cbkit.mass_matrix(robot, q, backend=backend),
                cbkit.forward_dynamics(robot, q, qd, applied, backend=backend))

    ref = values(mounted(1.0))
    for d in (1e3, 1e5):
        robot = mounted(d)
        for a, b in zip(values(robot), ref):
            assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
        k = cbkit.forward_kinematics(robot, q, backend=backend)
        assert np.abs(k.positions[:, -1, 2] - 0.64 * d).max() < 10.0  # the kinematics keep the placement
        # the mount itself (massless, fixed): its moment about its joint centre, the base
        # origin, is the statics of what it carries, M_0 = M_1 + (J_1 - J_0) x F_1
        w = cbkit.inverse_dynamics(robot, q, qd, qdd, backend=backend)
        statics = w.moments[:, 1] + np.cross(k.positions[:, 1] - k.positions[:, 0], w.forces[:, 1])
        assert np.abs(w.moments[:, 0] - statics).max() <= 1e-12 * np.abs(statics).max()
        one = cbkit.inverse_dynamics(robot, q[3], qd[3], qdd[3], backend=backend)  # one state: the lean path
        for a, b in zip((one.tau, one.forces, one.moments), (w.tau[3], w.forces[3], w.moments[3])):
            assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()


@pytest.mark.parametrize("tip", [None, "tool0"])
def test_a_urdf_mounted_far_away_keeps_every_digit(tip):
    """The UR5 of example-robot-data with its world mounting moved to 1 m, 1 km and 100 km
    (and turned): cbkit's import (the whole tree, or the chain to tool0) against Pinocchio
    reading the same text, M to 1e-13 and tau to 1e-12 relative at every distance (the
    chain importer used to find mass properties through the base frame: 1e-11 at 100 km)."""
    import re

    text = example_robot_urdf("ur_description/urdf/ur5_robot.urdf").read_text()
    for d in (1.0, 1e3, 1e5):
        moved = re.sub(r'(<joint name="world_joint" type="fixed">.*?)<origin[^>]*/>',
                       lambda m: m.group(1) + f'<origin xyz="{0.6 * d} {0.8 * d} 0.3" rpy="0 0 0.4"/>', text, flags=re.S)
        assert moved != text
        robot = _quiet_import(moved, base_link="world", tip_link=tip)
        model = pin.buildModelFromXML(moved)
        data = model.createData()
        q, qd, qdd = tree_states(robot, 10, 3)
        order = [model.names[model.joints[k].id] for k in range(1, model.njoints)]
        assert order == list(robot.variable_names)
        M = cbkit.mass_matrix(robot, q)
        tau = cbkit.rnea(robot, q, qd, qdd)
        for s in range(len(q)):
            Mp = pin.crba(model, data, q[s])
            Mp = np.triu(Mp) + np.triu(Mp, 1).T
            assert np.abs(M[s] - Mp).max() <= 1e-13 * np.abs(Mp).max()
            tp = pin.rnea(model, data, q[s], qd[s], qdd[s])
            assert np.abs(tau[s] - tp).max() <= 1e-12 * np.abs(tp).max()


def test_a_simulation_ends_at_its_duration_when_dt_does_not_divide_it(tmp_path):
    """duration 1 s, dt 0.6 s: the output is 0, 0.5, 1 s (it used to run to 1.2 s)."""
    from cbkit.simulate import simulate

    robot = cbkit.load_robot("cincinnati_t3")
    sim = simulate(robot, robot.home, duration=1.0, dt=0.6)
    np.testing.assert_allclose(sim.t, [0.0, 0.5, 1.0])
    sim = simulate(robot, robot.home, duration=0.9, dt=0.3)
    assert sim.t[-1] == 0.9 and len(sim.t) == 4


def test_a_floating_robot_round_trips_through_a_robot_file(tmp_path):
    """Solo12 on a free root written as a robot file and read back (the reader refused the
    type-X joint the writer wrote, with a KeyError): the same variables, tau and M to 1e-15
    of their size, and the file a CLI command accepts."""
    from cbkit.robotfile import robot_to_toml, write_robot

    robot = _quiet_import(example_robot_urdf(FLOATING["solo12"]), floating=True)
    again = cbkit.robotfile.robot_from_toml(robot_to_toml(robot))
    assert again.floating and (again.nq, again.nv) == (robot.nq, robot.nv)
    assert again.variable_names == robot.variable_names
    q, qd, qdd = tree_states(robot, 4, 11)
    for a, b in ((cbkit.rnea(again, q, qd, qdd), cbkit.rnea(robot, q, qd, qdd)),
                 (cbkit.mass_matrix(again, q), cbkit.mass_matrix(robot, q))):
        assert np.abs(a - b).max() <= 1e-13 * np.abs(b).max()
    write_robot(robot, tmp_path / "solo.toml")
    r = cli(["table", tmp_path / "solo.toml"])
    assert r.returncode == 0 and "root_joint" in r.stdout, r.stderr


# -- the frames of a tree's Jacobians, vacuous checks, reports that name the file -------

_TREE = """<robot name="frames">
  <link name="base"/>
  <link name="arm"><inertial><origin xyz="0 0 0.2"/><mass value="2"/>
    <inertia ixx="0.03" iyy="0.03" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="hand"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>
    <inertia ixx="0.002" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"/>
  <link name="wheel"><inertial><mass value="0.5"/>
    <inertia ixx="0.002" iyy="0.002" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="laser"><inertial><mass value="0.1"/>
    <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="arm"/><child link="hand"/><origin xyz="0 0 0.4" rpy="0.3 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="hand"/><child link="tool"/><origin xyz="0.2 0 0"/></joint>
  <joint name="j3" type="continuous"><parent link="base"/><child link="wheel"/><origin xyz="0.3 -0.2 0.1"/>
    <axis xyz="0 1 0"/></joint>
  <joint name="laser_joint" type="fixed"><parent link="base"/><child link="laser"/><origin xyz="0.1 0 0.5"/></joint>
</robot>"""


def test_a_trees_jacobians_default_to_its_moving_leaves_with_mass():
    """The Jacobians of a whole-tree comparison are those of every leaf with mass that a
    joint moves (tool, wheel), not the file's last link (laser, fixed to the base: J = 0
    for every party, as Tiago's rgbd_laser_link was; hand's massless tool frame stands
    for it, a leaf on a body with mass); the frames named are compared
    instead, and a link fixed to the base named there is said to be vacuous."""
    from cbkit.validation.compare import compare_urdf, comparison_markdown, jacobian_frames
    from cbkit.validation.engines import read_urdf

    assert jacobian_frames(read_urdf(_TREE, whole=True)) == (("tool", "wheel"), "every leaf with mass")
    c = compare_urdf(_TREE, engines=["pinocchio"], states=4, whole=True)
    assert c.agree and c.frame == "tool, wheel"
    assert not [f for f in c.findings if f.element == "vacuous"]
    named = compare_urdf(_TREE, engines=["pinocchio"], states=4, whole=True, frame=["hand", "wheel"])
    assert named.agree and named.frame == "hand, wheel"
    assert named.errors[("cbkit", "pinocchio")]["J"][0] < 1e-12
    laser = compare_urdf(_TREE, engines=["pinocchio"], states=4, whole=True, frame=["laser"])
    vacuous = {f.where for f in laser.findings if f.element == "vacuous"}
    assert vacuous == {"J", "Jdot qd"}
    assert "vacuous" in comparison_markdown(laser) and "laser" in comparison_markdown(laser)
    with pytest.raises(cbkit.errors.EngineError, match="no link 'lazer'"):
        compare_urdf(_TREE, engines=["pinocchio"], states=2, whole=True, frame=["lazer"])


def test_stacked_jacobians_are_each_frames(tmp_path):
    """With two frames each party's J holds both frames' Jacobians: cbkit's equal to
    Pinocchio's of each frame on the file (LOCAL_WORLD_ALIGNED), in cbkit's q order."""
    from cbkit.validation.compare import _cbkit_tree_values
    from cbkit.validation.engines import read_urdf

    model = read_urdf(_TREE, whole=True)
    robot = from_urdf(_TREE)
    q = np.array([[0.3, -0.7, 1.1], [1.0, 0.2, -0.4]])
    qd = np.ones_like(q)
    values = _cbkit_tree_values(robot, model, list(model.chain_links), q, qd, qd, False, ("hand", "wheel"))
    m = pin.buildModelFromXML(_TREE)
    d = m.createData()
    for s in range(len(q)):
        Q = PinocchioTwin.q(type("T", (), {"model": m, "k0": 0, "joints": [m.joints[m.getJointId(n)] for n in
                                                                          robot.variable_names]})(), q[s])
        iv = [m.joints[m.getJointId(n)].idx_v for n in robot.variable_names]
        for k, name in enumerate(("hand", "wheel")):
            J = pin.computeFrameJacobian(m, d, Q, m.getFrameId(name, pin.BODY), pin.LOCAL_WORLD_ALIGNED)[:, iv]
            np.testing.assert_allclose(values["jacobian"][s, 6 * k:6 * k + 6], J, atol=1e-12)


def test_reports_name_the_file_and_say_floating():
    """The validation report's first line names the URDF file and says floating (it said
    "1 robots"), and a floating robot's few own checks are explained."""
    from types import SimpleNamespace

    from cbkit.validation.report import own_checks_note, robots_phrase

    path = example_robot_urdf(FLOATING["solo12"])
    robot = _quiet_import(path, floating=True)
    rep = SimpleNamespace(robot=robot, results=[SimpleNamespace(quantity="")] * 3)
    assert robots_phrase([rep]) == "1 robot: solo12.urdf (solo), floating"
    assert own_checks_note(rep).startswith("solo12.urdf (solo), floating: 3 of cbkit's own checks (a floating base: no ")
    fixed = SimpleNamespace(robot=cbkit.load_robot("cincinnati_t3"), results=[])
    assert robots_phrase([fixed, rep]) == "2 robots (solo12.urdf (solo), floating among them)"
    assert own_checks_note(fixed) == ""


@pytest.mark.parametrize("name, floating", [("solo12", True), ("talos_reduced", False)])
def test_draw_labels_a_tree_without_overprinting_and_stars_its_feet(name, floating, tmp_path):
    """``cbkit draw`` on Solo12 and Talos: the link labels written, as matplotlib renders
    them, overlap none of the others (they overprinted at coinciding joints); the title
    says how many were left out; the stars are the leaves' named frames (Solo12's feet),
    or the frames named with --frame."""
    from cbkit.drawing import draw, end_effector_frames

    path = example_robot_urdf(FLOATING[name])
    robot = _quiet_import(path, floating=floating)
    from matplotlib.transforms import Bbox
    from mpl_toolkits.mplot3d import proj3d

    fig = draw(robot)
    fig.canvas.draw()
    ax = fig.axes[0]
    boxes = []  # each label as rendered: its anchor projected with the final view, its text's rendered size
    for t in ax.texts:
        x, y, _ = proj3d.proj_transform(t._x, t._y, t._z, ax.get_proj())
        X, Y = ax.transData.transform((x, y))
        size = t.get_window_extent()
        boxes.append(Bbox([[X, Y], [X + size.width, Y + size.height]]))
    assert len(boxes) >= 8
    for a in range(len(boxes)):
        for b in range(a + 1, len(boxes)):
            assert not boxes[a].overlaps(boxes[b]), (ax.texts[a].get_text(), ax.texts[b].get_text())
    moving = sum(j.type is not cbkit.JointType.F for j in robot.joints)
    assert fig.cbkit_labels_left_out == moving - len(ax.texts) > 0
    assert f"{fig.cbkit_labels_left_out} of {moving} link labels left out" in ax.get_title()
    if name == "solo12":
        assert end_effector_frames(robot) == ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")
    out = tmp_path / "drawn.png"
    r = cli(["draw", path, *(["--floating"] if floating else []), "--frame", robot.link_names[-1], "-o", out])
    assert r.returncode == 0 and out.stat().st_size > 1000, r.stderr


def test_compare_and_validate_take_frames_on_the_command_line(tmp_path):
    """``cbkit compare FILE --frame L --frame M`` compares those links' Jacobians; a link
    fixed to the base named there is said to be vacuous; a frame that is no link is one
    line naming the closest; ``validate --frame`` without ``--urdf`` is bad input."""
    path = tmp_path / "frames.urdf"
    path.write_text(_TREE)
    r = cli(["compare", path, "--frame", "hand", "--frame", "wheel", "--engines", "pinocchio", "--states", "2"])
    assert r.returncode == 0 and "hand, wheel" in r.stdout, r.stdout + r.stderr
    r = cli(["compare", path, "--frame", "laser", "--engines", "pinocchio", "--states", "2"])
    assert r.returncode == 0 and "vacuous" in r.stdout and "laser" in r.stdout, r.stdout
    r = cli(["compare", path, "--frame", "lazer", "--engines", "pinocchio", "--states", "2"])
    assert r.returncode == 2 and "no link 'lazer'" in r.stderr and "laser" in r.stderr and "Traceback" not in r.stderr
    r = cli(["validate", "cincinnati_t3", "--frame", "hand"])
    assert r.returncode == 2 and "--frame go with --urdf" in r.stderr


def test_validate_refuses_frames_it_would_not_use(tmp_path):
    """``validate --urdf ARM --frame L`` on a serial arm (checked as one chain, whose
    Jacobian is its tip's): one line saying so, not a silent run on the tip."""
    from tests.helpers import ARM

    path = tmp_path / "arm.urdf"
    path.write_text(ARM)
    r = cli(["validate", "--urdf", path, "--frame", "l1", "--engines", "pinocchio", "--states", "2", "--report",
             tmp_path / "r"])
    assert r.returncode == 2 and "--frame l1" in r.stderr and "one chain" in r.stderr and "(l2)" in r.stderr, r.stderr
    assert not (tmp_path / "r").exists()
