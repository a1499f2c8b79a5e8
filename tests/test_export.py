"""URDF export of whole robots: ``to_urdf(from_urdf(f))`` is ``f`` to Pinocchio.

Reference: Pinocchio reading the original file (a file cbkit did not write) and the
export, side by side, at seeded states, fixed and on a free-flyer root: every original
link's frame (Pinocchio's BODY frames), every joint's spatial inertia in the world (the
links' inertias as Pinocchio lumps them onto the joint) and every joint's column of the
world Jacobian (its axis and where it passes). Mimic joints are compared as independent
joints (``mimic=False`` on both sides, every tree coordinate set) so that a file
Pinocchio refuses with ``mimic=True`` (Talos full, Romeo) is still compared; where the
original loads with ``mimic=True`` the export must too, with the same ``q``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import ORIGIN_TOLERANCE, matrix_rpy, rpy_matrix, to_urdf
from cbkit.converters.urdf_reader import from_urdf
from cbkit.errors import URDFExportError, URDFImportError

from tests.helpers import tree_states, FLOATING, PinocchioTwin, quiet_import
from tests.outside_models import outside_urdf_files

pin = pytest.importorskip("pinocchio")  # in the test extra; the reference

TOL = 1e-12
MODELS = outside_urdf_files()


def _quiet(fn, *args, **kw):
    with warnings.catch_warnings():  # the published files carry inertias the importer warns about
        warnings.simplefilter("ignore")
        return fn(*args, **kw)


def pinocchio_model(source, floating: bool, mimic: bool = False):
    """Pinocchio's model of a URDF path or text (a free-flyer root when floating)."""
    root = (pin.JointModelFreeFlyer(),) if floating else ()
    if isinstance(source, str) and "<robot" in source:
        return _quiet(pin.buildModelFromXML, source, *root, mimic=mimic)
    return _quiet(pin.buildModelFromUrdf, str(source), *root, mimic=mimic)


def pinocchio_q(model, robot, q, mimic: bool) -> np.ndarray:
    """Pinocchio's configuration of cbkit's ``q``: by joint name, every tree coordinate
    (``mimic=False``) or the free ones (``mimic=True``); a continuous joint as (cos, sin)."""
    k0 = 7 if robot.floating else 0
    x = q if mimic else robot.coupling[0] @ q + robot.coupling[1]
    names = robot.variable_names if mimic else tuple(j.name for j in robot.joints for _ in range(j.type.nvars))
    Q = np.zeros(model.nq)
    Q[:k0] = q[:k0]
    for name, value in zip(names[k0:], x[k0:]):
        j = model.joints[model.getJointId(name)]
        if j.nq == 2:
            Q[j.idx_q], Q[j.idx_q + 1] = np.cos(value), np.sin(value)
        else:
            Q[j.idx_q] = value
    return Q


def pinocchio_order(model) -> tuple[str, ...]:
    """The names of Pinocchio's joints with a configuration, in the order of its q."""
    joints = [(model.joints[i].idx_q, model.names[i]) for i in range(1, model.njoints) if model.joints[i].nq > 0]
    return tuple(name for _, name in sorted(joints))


def export_differences(source, robot, n: int = 3, seed: int = 0, mimic: bool = False) -> dict:
    """The largest differences between Pinocchio on ``source`` and on ``to_urdf(robot)``
    over n seeded states: ``frame`` (every BODY frame of the original, inf for one the
    export lacks), ``inertia`` (each joint's spatial inertia in the world, relative to
    max(1, its largest entry)), ``axis`` (each joint's world Jacobian columns), and the
    names of the frames off by more than :data:`TOL`."""
    a = pinocchio_model(source, robot.floating, mimic)
    b = pinocchio_model(to_urdf(robot), robot.floating, mimic)
    da, db = a.createData(), b.createData()
    out = {"frame": 0.0, "inertia": 0.0, "axis": 0.0, "off": set()}
    for q in tree_states(robot, n, seed)[0]:
        for m, d in ((a, da), (b, db)):
            Q = pinocchio_q(m, robot, q, mimic)
            pin.framesForwardKinematics(m, d, Q)
            pin.computeJointJacobians(m, d, Q)
        for f in a.frames:
            if f.type != pin.BODY:
                continue
            if not b.existBodyName(f.name):
                out["frame"] = np.inf
                out["off"].add(f.name)
                continue
            e = float(np.abs(da.oMf[a.getFrameId(f.name, pin.BODY)].homogeneous
                             - db.oMf[b.getFrameId(f.name, pin.BODY)].homogeneous).max())
            out["frame"] = max(out["frame"], e)
            if e > TOL:
                out["off"].add(f.name)
        for ja in range(1, a.njoints):
            jb = b.getJointId(a.names[ja])
            assert jb < b.njoints, f"the export has no joint {a.names[ja]!r}"
            Ia = da.oMi[ja].act(a.inertias[ja]).matrix()
            Ib = db.oMi[jb].act(b.inertias[jb]).matrix()
            out["inertia"] = max(out["inertia"], float(np.abs(Ia - Ib).max()) / max(1.0, float(np.abs(Ia).max())))
            va, vb = a.joints[ja], b.joints[jb]
            Ja = pin.getJointJacobian(a, da, ja, pin.WORLD).reshape(6, -1)[:, va.idx_v:va.idx_v + va.nv]
            Jb = pin.getJointJacobian(b, db, jb, pin.WORLD).reshape(6, -1)[:, vb.idx_v:vb.idx_v + vb.nv]
            out["axis"] = max(out["axis"], float(np.abs(Ja - Jb).max()) if Ja.size else 0.0)
    return out


def _readable(path):
    """The robot cbkit reads from the file, or a skip naming who refuses it and why."""
    try:
        robot = _quiet(from_urdf, path)
    except URDFImportError as exc:
        pytest.skip(f"cbkit refuses it: {str(exc)[-160:]}")
    try:
        pinocchio_model(path, False)
    except (ValueError, RuntimeError) as exc:
        pytest.skip(f"Pinocchio refuses the original: {str(exc)[:160]}")
    return robot


def _id(path) -> str:
    return "/".join(path.parts[-3:])


@pytest.mark.parametrize("path", MODELS, ids=_id)
def test_every_outside_model_exports_as_the_same_robot(path):
    """Every example-robot-data and pybullet_data model cbkit reads, fixed and floating:
    every link frame, inertia and axis of the export equal to the original's in Pinocchio
    to 1e-12 at 3 seeded states; the root keeps its name; where Pinocchio reads the
    original's mimic joints, it reads the export's, with cbkit's q in Pinocchio's order."""
    fixed = _readable(path)
    for robot in (fixed, _quiet(from_urdf, path, floating=True)):
        d = export_differences(path, robot, n=3, seed=len(robot.link_names))
        assert d["frame"] <= TOL and d["inertia"] <= TOL and d["axis"] <= TOL, (robot.floating, d)
    a = pinocchio_model(path, False)
    b = pinocchio_model(to_urdf(fixed), False)
    assert b.names[b.frames[1].parentJoint] == "universe" and b.frames[1].name == a.frames[1].name  # the root link
    try:
        original = pinocchio_model(path, False, mimic=True)
    except ValueError:  # "The parent joint of the mimic joint is not in the kinematic tree" (Talos full, Romeo)
        return
    exported = pinocchio_model(to_urdf(fixed), False, mimic=True)
    assert pinocchio_order(exported) == pinocchio_order(original) == fixed.variable_names
    if fixed.coupled:
        d = export_differences(path, fixed, n=2, seed=1, mimic=True)
        assert d["frame"] <= TOL and d["axis"] <= TOL, d


MUST_SHOW = ("tiago_description/robots/tiago.urdf", "talos_data/robots/talos_reduced.urdf",
             "talos_data/robots/talos_full_v2.urdf", "g1_description/urdf/g1_29dof_rev_1_0.urdf",
             "solo_description/robots/solo12.urdf", "anymal_c_simple_description/urdf/anymal.urdf",
             "baxter_description/urdf/baxter.urdf", "panda_description/urdf/panda.urdf")


def test_the_whole_robots_users_name_export_as_themselves():
    """Tiago, Talos, G1, Solo12, ANYmal C, Baxter and the Panda are in the list above (read
    by cbkit and Pinocchio, not skipped), and ``to_urdf(load_robot(f))`` is ``f`` in
    Pinocchio to 1e-12 on every frame, inertia and axis, fixed and floating."""
    import cbkit

    for relative in MUST_SHOW:
        path = next(p for p in MODELS if str(p).endswith(relative))
        for floating in (False, True):
            robot = _quiet(cbkit.load_robot, path, floating=floating)
            d = export_differences(path, robot, n=2, seed=7)
            assert d["frame"] <= TOL and d["inertia"] <= TOL and d["axis"] <= TOL, (relative, floating, d)


def test_tiagos_root_keeps_its_name_and_place():
    """Tiago's root is base_footprint; the export's root is base_footprint too, with
    base_link 0.0985 m above it as in the file (the export named its root base_link,
    where base_footprint is)."""
    path = next(p for p in MODELS if str(p).endswith(MUST_SHOW[0]))
    robot = _quiet(from_urdf, path)
    a, b = pinocchio_model(path, False), pinocchio_model(to_urdf(robot), False)
    assert a.frames[1].name == b.frames[1].name == "base_footprint"
    for m in (a, b):
        d = m.createData()
        pin.framesForwardKinematics(m, d, pin.neutral(m))
        z = d.oMf[m.getFrameId("base_link", pin.BODY)].translation[2]
        assert abs(z - 0.0985) < 1e-12, z


# -- rotations at and near gimbal lock --------------------------------------------------

def _usual_rpy(R):
    return (np.arctan2(R[2, 1], R[2, 2]), np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0])), np.arctan2(R[1, 0], R[0, 0]))


@pytest.mark.parametrize("offset", [0.0, 1e-15, 1e-13, 7e-12, 1e-9, 1e-6, 1e-3, 0.3])
def test_rpy_reproduces_the_matrix_at_and_near_gimbal_lock(offset):
    """Rotations with pitch +-pi/2 + offset (either side) and random roll and yaw, composed
    as an exporter composes them (a product of two rotations: entries rounded to 1e-16):
    the rpy written gives back the matrix to 16 ulp, where the usual atan2 formulas lose
    up to 1e-16 / cos(pitch) (the exported Tiago hand turned by 3.7e-6 rad)."""
    rng = np.random.default_rng(int(offset * 1e15) % 1000)
    worst = usual = 0.0
    for _ in range(400):
        pitch = rng.choice([-1, 1]) * np.pi / 2 + rng.choice([-1, 1]) * offset
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        R = Q @ (Q.T @ rpy_matrix((rng.uniform(-np.pi, np.pi), pitch, rng.uniform(-np.pi, np.pi))))
        worst = max(worst, np.abs(rpy_matrix(matrix_rpy(R)) - R).max())
        usual = max(usual, np.abs(rpy_matrix(_usual_rpy(R)) - R).max())
    assert worst <= 16 * np.finfo(float).eps, worst
    if 1e-13 <= offset <= 1e-6:
        assert usual > 1e-10, usual  # the case the branch choice is for


def test_tiagos_hand_at_gimbal_lock_exports_exactly():
    """The joint origin of Tiago's hand_palm_link_joint (pitch 2.9e-12 rad off -pi/2) in a
    two-link file: the export's hand frame equals the original's to 1e-15 in Pinocchio."""
    text = ('<robot name="hand"><link name="base"/><link name="palm"><inertial><mass value="1"/>'
            '<inertia ixx="0.01" iyy="0.02" izz="0.015" ixy="0" ixz="0" iyz="0"/></inertial></link>'
            '<link name="tip"/><joint name="wrist" type="revolute"><parent link="base"/><child link="palm"/>'
            '<origin xyz="0.1 0.2 0.3" rpy="2.356 -1.5707963267879719 2.356"/><axis xyz="0 0 1"/>'
            '<limit lower="-2" upper="2" effort="1" velocity="1"/></joint>'
            '<joint name="palm_tip" type="fixed"><parent link="palm"/><child link="tip"/>'
            '<origin xyz="0 0 0.05" rpy="1.5707963267948966 -1.5707963267948966 0"/></joint></robot>')
    robot = from_urdf(text)
    d = export_differences(text, robot, n=4, seed=2)
    assert d["frame"] <= 1e-15 and d["axis"] <= 1e-15, d


def test_an_origin_that_does_not_read_back_is_refused():
    """A rotation that is no rotation (scaled by 1 + 1e-9) cannot be written as rpy: the
    export says so instead of writing another pose."""
    from cbkit.converters.urdf import _Writer
    from lxml import etree

    T = np.eye(4)
    T[:3, :3] = rpy_matrix((0.3, 0.2, 0.1)) * (1 + 1e-9)
    with pytest.raises(URDFExportError, match="joint 'wrist': key 'origin' reads back 9.8e-10"):
        _Writer._write_origin(None, etree.Element("joint", name="wrist"), T)
    T2 = T.copy()
    T2[0, 3] = np.nan
    with pytest.raises(URDFExportError, match="not finite"):
        _Writer._write_origin(None, etree.Element("inertial"), T2)
    element = etree.Element("joint")
    T[:3, :3] /= 1 + 1e-9
    _Writer._write_origin(None, element, T)
    back = rpy_matrix([float(v) for v in element[0].get("rpy").split()])
    assert np.abs(back - T[:3, :3]).max() <= ORIGIN_TOLERANCE


# -- wide trees with mimic joints -------------------------------------------------------

def wide_tree(seed: int) -> str:
    """A URDF whose root has 11-16 branches of 1-3 revolute joints about random axes
    (random origins), the last joint of every branch from the fourth on mimicking a joint
    of an earlier branch (leaders before followers in Pinocchio's order). Joint names
    ``b<branch>_<k>`` sort in branch order, so urdfdom's order is the file's."""
    rng = np.random.default_rng(seed)
    links, joints, leaders = ['<link name="root"/>'], [], []

    def origin():
        xyz = " ".join(repr(float(v)) for v in rng.uniform(-0.3, 0.3, 3))
        rpy = " ".join(repr(float(v)) for v in rng.uniform(-np.pi, np.pi, 3))
        return f'<origin xyz="{xyz}" rpy="{rpy}"/>'

    for b in range(int(rng.integers(11, 17))):
        parent = "root"
        depth = int(rng.integers(1, 4))
        for k in range(depth):
            name, child = f"b{b:02d}_{k}", f"l{b:02d}_{k}"
            axis = rng.normal(size=3)
            axis = " ".join(repr(float(v)) for v in axis / np.linalg.norm(axis))
            mimic = ""
            if k == depth - 1 and b >= 3 and leaders:
                mimic = (f'<mimic joint="{leaders[int(rng.integers(len(leaders)))]}" '
                         f'multiplier="{float(rng.uniform(-2, 2))!r}" offset="{float(rng.uniform(-0.5, 0.5))!r}"/>')
            elif b < 3:
                leaders.append(name)
            m, ix, iy, iz = (float(v) for v in rng.uniform([0.5, 0.01, 0.01, 0.01], [2, 0.05, 0.05, 0.05]))
            links.append(f'<link name="{child}"><inertial>{origin()}<mass value="{m!r}"/>'
                         f'<inertia ixx="{ix + iy!r}" iyy="{iy + iz!r}" izz="{ix + iz!r}" ixy="0" ixz="0" iyz="0"/>'
                         '</inertial></link>')
            joints.append(f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                          f'{origin()}<axis xyz="{axis}"/><limit lower="-2" upper="2" effort="1" velocity="1"/>'
                          f'{mimic}</joint>')
            parent = child
    return f'<robot name="wide{seed}">{"".join(links)}{"".join(joints)}</robot>'


@pytest.mark.parametrize("seed", range(4))
def test_wide_trees_with_mimic_joints_export_and_reread_in_pinocchio(seed):
    """The export of a tree branching more than ten ways at one link, with mimic joints
    across branches, read by Pinocchio with ``mimic=True``: the same q as the original
    (cbkit's order, the leaders where they were) and every frame and axis to 1e-12 at
    seeded states, so the branch joints' names keep urdfdom's order."""
    text = wide_tree(seed)
    robot = from_urdf(text)
    assert robot.coupled and len([i for i, p in enumerate(robot.parents) if p < 0]) > 10
    original = pinocchio_model(text, False, mimic=True)
    exported = pinocchio_model(to_urdf(robot), False, mimic=True)
    assert pinocchio_order(exported) == pinocchio_order(original) == robot.variable_names
    for mimic in (True, False):
        d = export_differences(text, robot, n=3, seed=seed, mimic=mimic)
        assert d["frame"] <= TOL and d["inertia"] <= TOL and d["axis"] <= TOL, (mimic, d)


def test_a_link_frame_no_joint_can_carry_is_written_as_its_child():
    """A link whose own named frame sits off its joint axis (a URDF revolute joint's frame
    must be on its axis): the C-B body is written as ``<link>.body`` and the link's frame
    as its fixed child, so the frame of that name is where cbkit has it, in Pinocchio."""
    from dataclasses import replace

    import cbkit

    robot = from_urdf(wide_tree(0))
    assert "l00_0" in robot.link_names
    pose = np.eye(4)
    pose[:3, :3] = rpy_matrix((0.3, -0.2, 0.1))
    pose[:3, 3] = (0.05, -0.02, 0.1)
    frames = tuple(replace(f, pose=tuple(pose.ravel())) if f.name == "l00_0" else f for f in robot.frames)
    moved = replace(robot, frames=frames)
    exported = to_urdf(moved)
    assert '<link name="l00_0.body">' in exported
    model = pinocchio_model(exported, False, mimic=True)
    data = model.createData()
    for q in tree_states(moved, 3, 4)[0]:
        pin.framesForwardKinematics(model, data, pinocchio_q(model, moved, q, mimic=True))
        for name in ("l00_0", "l05_0"):
            H = data.oMf[model.getFrameId(name, pin.BODY)].homogeneous
            np.testing.assert_allclose(H, cbkit.frame_pose(moved, q, name), atol=1e-12, err_msg=name)


@pytest.mark.parametrize("relative, floating", [("solo_description/robots/solo12.urdf", True),
                                                ("panda_description/urdf/panda.urdf", False)])
def test_the_export_loads_in_every_engine_as_the_robot(relative, floating):
    """The export of Solo12 (floating) and of the Panda (its fingers, one a mimic) in every
    installed engine and in C-B: every pair agrees on every link's frame, tau, M, g, the
    bias, the leaves' Jacobians and FD (``compare_urdf`` on the exported text)."""
    from cbkit.validation.compare import compare_urdf

    path = next(p for p in MODELS if str(p).endswith(relative))
    text = to_urdf(_quiet(from_urdf, path, floating=floating))
    c = _quiet(compare_urdf, text, states=4, seed=3, whole=True, floating=floating)
    assert len(c.parties) >= 3 and c.agree, (c.refused, c.disagreements)


def test_export_of_a_floating_robot_reads_back_free():
    """to_urdf of a floating import writes the root as the URDF's root link: Pinocchio
    with a free-flyer on it computes the same tau as on the original file."""
    path = example_robot_urdf(FLOATING["solo12"])
    robot = quiet_import(path, floating=True)
    again = PinocchioTwin.__new__(PinocchioTwin)
    again.model = pin.buildModelFromXML(to_urdf(robot), pin.JointModelFreeFlyer())
    again.data = again.model.createData()
    again.model.gravity.linear = np.array([0, 0, -robot.gravity])
    again.robot, again.k0, again.v0 = robot, 7, 6
    again.joints = [again.model.joints[again.model.getJointId(n)] for n in robot.variable_names[7:]]
    again.iv = list(range(6)) + [j.idx_v for j in again.joints]
    twin = PinocchioTwin(path, robot)
    q, qd, qdd = tree_states(robot, 3, 4)
    for s in range(3):
        a = pin.rnea(twin.model, twin.data, twin.q(q[s]), twin.v(qd[s]), twin.v(qdd[s]))[twin.iv]
        b = pin.rnea(again.model, again.data, again.q(q[s]), again.v(qd[s]), again.v(qdd[s]))[again.iv]
        np.testing.assert_allclose(a, b, atol=1e-12)
