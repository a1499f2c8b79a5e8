"""The whole-body quantities' compiled path (cbkit.whole_body over cbkit._body_kernels):
the centre of mass, its Jacobian and the centroidal momentum matrix.

References: Pinocchio's ``centerOfMass``, ``jacobianCenterOfMass`` and ``ccrba`` on URDF
files cbkit did not write (random trees with prismatic, fixed and mimic joints, on a
fixed and a floating root; the Panda with its mimic fingers), and cbkit's numpy path
(sums over the links of the kinematics at each unit rate: another algorithm) on C-B trees
with S joints, a free root and a payload, which no URDF holds.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf
from cbkit.randomize import random_robot, random_states
from cbkit.state import tree_state

from tests.helpers import pinocchio_q, scaled, tree_states
from tests.urdf_writer import random_tree_urdf

pin = pytest.importorskip("pinocchio")  # in the test extra; the reference engine

QUANTITIES = ("com_jacobian", "centroidal_momentum_matrix")
TOL = 1e-12


def _s_tree(seed: int, floating: bool = True) -> cbkit.Robot:
    """A random C-B tree of R, P, S and F joints (S joints with links after them), on a
    free root when ``floating``, with a payload on its last link."""
    r = random_robot(seed, 9, types="RPSF")
    rng = np.random.default_rng(seed)
    joints = [dataclasses.replace(j, parent=int(rng.integers(-1, i)) if i else None) for i, j in enumerate(r.joints)]
    links = r.links
    if floating:
        free = cbkit.Link(mass=3.0, inertia=(0.1, 0.2, 0.3, 0.01, 0.02, 0.03), mu=None, com=(0.1, -0.2, 0.05))
        joints = [cbkit.Joint(cbkit.JointType.X)] + [
            dataclasses.replace(j, parent=0 if j.parent in (None, -1) else j.parent + 1) for j in joints]
        links = (free,) + links
    return cbkit.Robot(f"s-tree-{seed}", tuple(joints), links, payload=r.payload)


def _all(robot, q, backend):
    return {"com": cbkit.center_of_mass(robot, q, backend=backend)[0],
            **{f: getattr(cbkit, f)(robot, q, backend=backend) for f in QUANTITIES}}


@pytest.mark.parametrize("floating", [True, False], ids=["free root", "fixed"])
@pytest.mark.parametrize("seed", range(6))
def test_compiled_equals_numpy_on_s_trees(seed, floating):
    """S joints whose phi turns their own link and only translates the links after them,
    a payload on a leaf, a free root: every quantity, batched with a leading shape (2, 3),
    equal to the numpy path."""
    robot = _s_tree(seed, floating)
    kinds = {j.type for j in robot.joints}
    assert cbkit.JointType.S in kinds and not robot.is_chain and robot.payload > 0
    q = random_states(robot, 6, seed)[0].reshape(2, 3, -1)
    mine, ref = _all(robot, q, "compiled"), _all(robot, q, "numpy")
    for key in mine:
        assert mine[key].shape == ref[key].shape, key
        assert scaled(mine[key], ref[key]) < TOL, key
    assert np.abs(ref["centroidal_momentum_matrix"]).max() > 1.0  # not a vacuous comparison


def test_an_s_joint_phi_column_moves_its_link_and_translates_the_rest():
    """The phi column of an S joint with links after it, against a central finite
    difference of the centre of mass and of the centroidal momentum (A_G qd at a state
    moved by phi)."""
    robot = _s_tree(0)
    s = next(i for i, j in enumerate(robot.joints) if j.type is cbkit.JointType.S and i in robot.parents)
    k = robot.velocity_offsets[s] + 1  # phi's column
    q = random_states(robot, 1, 3)[0][0]
    kq = robot.offsets[s] + 1
    eps = 1e-6
    up, down = q.copy(), q.copy()
    up[kq] += eps
    down[kq] -= eps
    fd = (cbkit.center_of_mass(robot, up)[0] - cbkit.center_of_mass(robot, down)[0]) / (2 * eps)
    Jc = cbkit.com_jacobian(robot, q)
    assert np.abs(Jc[:, k] - fd).max() < 1e-8 and np.abs(fd).max() > 1e-3
    e = np.zeros(robot.nv)
    e[k] = 1.0
    h = cbkit.centroidal_momentum(robot, q, e, backend="numpy")  # FK at the unit rate: a second algorithm
    assert np.abs(cbkit.centroidal_momentum_matrix(robot, q)[:, k] - h).max() < 1e-12 * max(1.0, np.abs(h).max())


_pin_q = pinocchio_q  # tests/helpers.py


def _pin_columns(model, robot):
    k0 = 6 if robot.floating else 0
    return list(range(k0)) + [model.joints[model.getJointId(n)].idx_v for n in robot.variable_names[k0 + robot.floating:]]


@pytest.mark.parametrize("floating", [False, True], ids=["fixed", "floating"])
@pytest.mark.parametrize("seed", range(0, 24, 3))
def test_random_urdf_trees_match_pinocchio(seed, floating):
    """Random URDF trees (revolute, continuous, prismatic, fixed and mimic joints, oblique
    axes): the compiled centre of mass, its Jacobian and A_G at 5 states, batched and one
    state at a time, against Pinocchio's."""
    tree = random_tree_urdf(seed)
    robot = from_urdf(tree.text, floating=floating)
    root = (pin.JointModelFreeFlyer(),) if floating else ()
    model = pin.buildModelFromXML(tree.text, *root, mimic=robot.coupled)
    data = model.createData()
    iv = _pin_columns(model, robot)
    q = random_states(robot, 5, seed)[0]
    c = cbkit.center_of_mass(robot, q)[0]
    Jc, Ag = cbkit.com_jacobian(robot, q), cbkit.centroidal_momentum_matrix(robot, q)
    m = robot.total_mass
    for s in range(len(q)):
        Q = _pin_q(model, robot, q[s])
        np.testing.assert_allclose(c[s], pin.centerOfMass(model, data, Q), atol=TOL)
        np.testing.assert_allclose(Jc[s], pin.jacobianCenterOfMass(model, data, Q)[:, iv], atol=TOL)
        np.testing.assert_allclose(Ag[s], pin.ccrba(model, data, Q, np.zeros(model.nv))[:, iv], atol=TOL * max(1, m))
        one = _all(robot, q[s], "compiled")  # the lean single state: the batch's numbers, bit for bit
        assert np.array_equal(one["com"], c[s]) and np.array_equal(one["com_jacobian"], Jc[s])
        assert np.array_equal(one["centroidal_momentum_matrix"], Ag[s])


ROBOTS = {"panda (fingers, mimic)": ("panda_description/urdf/panda.urdf", False),
          "solo12": ("solo_description/robots/solo12.urdf", True),
          "talos reduced": ("talos_data/robots/talos_reduced.urdf", True)}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def whole(request):
    rel, floating = ROBOTS[request.param]
    path = str(example_robot_urdf(rel))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        robot = from_urdf(path, floating=floating)
    root = (pin.JointModelFreeFlyer(),) if floating else ()
    model = pin.buildModelFromUrdf(path, *root, mimic=robot.coupled)
    return robot, model


def test_whole_robots_match_pinocchio_and_numpy(whole):
    """The benchmark's robots (bench_frames.py): compiled one state and batch against
    Pinocchio and the numpy path."""
    robot, model = whole
    data = model.createData()
    iv = _pin_columns(model, robot)
    q = random_states(robot, 4, 1)[0]
    mine, ref = _all(robot, q, "compiled"), _all(robot, q, "numpy")
    for key in mine:
        assert scaled(mine[key], ref[key]) < TOL, key
    for s in range(len(q)):
        Q = _pin_q(model, robot, q[s])
        one = _all(robot, q[s], "auto")
        np.testing.assert_allclose(one["com"], pin.centerOfMass(model, data, Q), atol=TOL)
        np.testing.assert_allclose(one["com_jacobian"], pin.jacobianCenterOfMass(model, data, Q)[:, iv], atol=TOL)
        np.testing.assert_allclose(one["centroidal_momentum_matrix"], pin.ccrba(model, data, Q, np.zeros(model.nv))[:, iv],
                                   atol=TOL * robot.total_mass)


def test_centre_of_mass_at_rest_and_moving_agree():
    """center_of_mass(q) (the frames alone, rates zero) and with rates (the kinematics
    with its link quantities): the same position; zero velocity and acceleration at rest."""
    robot = _s_tree(2)
    q, qd, qdd = random_states(robot, 5, 2)
    c0, v0, a0 = cbkit.center_of_mass(robot, q)
    c1, v1, a1 = cbkit.center_of_mass(robot, q, qd, qdd)
    assert scaled(c0, c1) < TOL and np.abs(v1).max() > 1e-3
    assert not v0.any() and not a0.any() and v0.shape == a0.shape == c0.shape == (5, 3)
    assert scaled(v1, np.einsum("sij,sj->si", cbkit.com_jacobian(robot, q), qd)) < TOL


def test_states_the_lean_path_does_not_take_are_checked_or_converted():
    """One state: a list and a strided view give the numpy path's numbers, float32 the
    numpy path's of the same float32 state; NaN, a wrong length and a quaternion far off unit are
    InputErrors naming q, on the compiled and the numpy path alike, the mass matrix's too; a
    batch with one NaN too."""
    robot = _s_tree(1)
    q = random_states(robot, 1, 4)[0][0]
    ref = cbkit.com_jacobian(robot, q, backend="numpy")
    wide = np.zeros((robot.nq, 2))
    wide[:, 0] = q
    for variant in (list(q), wide[:, 0]):
        assert scaled(cbkit.com_jacobian(robot, variant), ref) < TOL
    assert scaled(cbkit.com_jacobian(robot, q.astype(np.float32)),
                  cbkit.com_jacobian(robot, q.astype(np.float32), backend="numpy")) < TOL
    bad_nan, bad_quat = q.copy(), q.copy()
    bad_nan[-1] = np.nan
    bad_quat[3:7] = [0.0, 0.0, 0.0, 0.5]
    for backend in ("compiled", "numpy"):
        for f in (cbkit.com_jacobian, cbkit.centroidal_momentum_matrix, lambda r, x, **k: cbkit.center_of_mass(r, x, **k),
                  cbkit.mass_matrix):
            with pytest.raises(cbkit.InputError, match="q"):
                f(robot, bad_nan, backend=backend)
            with pytest.raises(cbkit.InputError, match="q"):
                f(robot, q[:-1], backend=backend)
            with pytest.raises(cbkit.InputError, match="quaternion"):
                f(robot, bad_quat, backend=backend)
            with pytest.raises(cbkit.InputError, match="q"):
                f(robot, np.stack([q, bad_nan]), backend=backend)


def test_a_robot_without_mass_is_named_on_both_paths():
    r = random_robot(3, 3, types="RP")
    massless = dataclasses.replace(r, links=tuple(dataclasses.replace(l, mass=0.0) for l in r.links), payload=0.0)
    q = random_states(massless, 2, 0)[0]
    for backend in ("compiled", "numpy"):
        for f in (cbkit.com_jacobian, cbkit.centroidal_momentum_matrix):
            with pytest.raises(cbkit.InputError, match="no link has mass"):
                f(massless, q, backend=backend)
            with pytest.raises(cbkit.InputError, match="no link has mass"):
                f(massless, q[0], backend=backend)


def test_batches_of_every_size_and_thread_count_agree():
    """Batches of 1 to 9 states on one and two threads (chunks of uneven sizes): the
    same numbers as one state at a time, bit for bit; an empty batch has the right shape."""
    robot = _s_tree(4)
    q = random_states(robot, 9, 5)[0]
    rows = np.array([cbkit.centroidal_momentum_matrix(robot, x) for x in q])
    for threads in (1, 2):
        for N in (1, 2, 3, 4, 7, 9):
            assert np.array_equal(cbkit.centroidal_momentum_matrix(robot, q[:N], threads=threads), rows[:N]), (N, threads)
    assert cbkit.com_jacobian(robot, q[:0]).shape == (0, 3, robot.nv)
    assert cbkit.center_of_mass(robot, q[:0])[0].shape == (0, 3)


def _pin_mass_matrix(model, data, tree, x):
    """Pinocchio's crba of the tree (every joint its own) at tree coordinates x, in the
    tree's variables, both triangles."""
    iv = _pin_columns(model, tree)
    M = pin.crba(model, data, _pin_q(model, tree, x))
    M = np.triu(M) + np.triu(M, 1).T
    return M[np.ix_(iv, iv)]


def _tree_and_coupling(robot, q):
    if robot.coupled:
        tree, x, _, _ = tree_state(robot, q)
        return tree, x, np.asarray(robot.velocity_coupling)
    return robot, q, np.eye(robot.nv)


@pytest.mark.parametrize("floating", [False, True], ids=["fixed", "floating"])
@pytest.mark.parametrize("seed", range(0, 24, 3))
def test_mass_matrix_in_one_call_matches_pinocchio(seed, floating):
    """Random URDF trees (prismatic, fixed and mimic joints): the compiled mass matrix (a
    mimic robot's ``x = G q + b`` and ``G_v^T M_x G_v`` in the kernel), batched and one
    state at a time (bit for bit the batch's), against Pinocchio's crba of the tree mapped
    by G_v, and the numpy path (inverse dynamics at unit accelerations)."""
    text = random_tree_urdf(seed).text
    robot = from_urdf(text, floating=floating)
    model = pin.buildModelFromXML(text, *((pin.JointModelFreeFlyer(),) if floating else ()))
    data = model.createData()
    q = random_states(robot, 5, seed)[0]
    M = cbkit.mass_matrix(robot, q)
    tree, x, G = _tree_and_coupling(robot, q)
    for s in range(len(q)):
        ref = G.T @ _pin_mass_matrix(model, data, tree, x[s]) @ G
        np.testing.assert_allclose(M[s], ref, atol=TOL * max(1.0, np.abs(ref).max()))
        assert np.array_equal(cbkit.mass_matrix(robot, q[s]), M[s])
    assert scaled(M, cbkit.mass_matrix(robot, q, backend="numpy")) < TOL


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_mass_matrix_of_the_benchmark_robots_matches_pinocchio(name):
    """Talos, Solo12 and the Panda with its mimic fingers (bench_frames.py): one state in one
    compiled call (the batch's bits) and a batch of 7 on two threads, against Pinocchio's
    crba of the tree mapped by G_v and the numpy path."""
    rel, floating = ROBOTS[name]
    path = str(example_robot_urdf(rel))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        robot = from_urdf(path, floating=floating)
    assert robot.coupled == ("panda" in name)
    model = pin.buildModelFromUrdf(path, *((pin.JointModelFreeFlyer(),) if floating else ()))
    data = model.createData()
    q = random_states(robot, 7, 2)[0]
    M = cbkit.mass_matrix(robot, q, threads=2)
    tree, x, G = _tree_and_coupling(robot, q)
    for s in range(len(q)):
        ref = G.T @ _pin_mass_matrix(model, data, tree, x[s]) @ G
        np.testing.assert_allclose(M[s], ref, atol=TOL * max(1.0, np.abs(ref).max()))
        assert np.array_equal(cbkit.mass_matrix(robot, q[s]), M[s])
    assert scaled(M, cbkit.mass_matrix(robot, q, backend="numpy")) < TOL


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
