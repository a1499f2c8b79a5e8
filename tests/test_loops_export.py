"""Export of closed chains (docs/closed-chains.md, docs/converters.md): MJCF holds each loop
as an ``<equality>`` MuJoCo compiles and enforces; URDF holds the spanning tree plus Drake's
``<drake:ball_constraint>`` for each point loop, which Drake's parser reads as constraints
and Pinocchio and yourdfpy ignore (they read the tree); what neither format holds is
refused (MJCF's distance) or warned about by name (URDF's other loops), never dropped
silently."""

from __future__ import annotations

import io
import warnings
from dataclasses import replace

import numpy as np
import pytest
from lxml import etree

import cbkit
from cbkit import loops as L
from cbkit.converters.mjcf import MJCFExportError, to_mjcf
from cbkit.converters.urdf import loop_anchor, to_urdf
from cbkit.errors import CBKitWarning
from cbkit.model import Loop

MECHANISMS = ["four_bar", "slider_crank", "five_bar", "stewart", "cassie_knee"]


def _mujoco():
    return pytest.importorskip("mujoco", reason="MuJoCo compiles and runs the exported MJCF")


@pytest.mark.parametrize("name", MECHANISMS)
def test_mjcf_export_holds_each_loop_as_an_equality_mujoco_enforces(name):
    """The export compiles, has one equality per loop between the loop's two sites, and at
    a closed state the sites coincide in MuJoCo (the tree is cbkit's): the constraint
    residual MuJoCo computes (efc_pos of the equalities) is the closure residual, ~0."""
    mujoco = _mujoco()
    from cbkit.validation import loops_check as C

    robot = cbkit.load_robot(name)
    text = to_mjcf(robot)
    root = etree.fromstring(text.encode())
    eqs = {e.get("name"): e for e in root.find("equality")}
    for loop in robot.loops:
        assert eqs[loop.name].tag == {"point": "connect", "weld": "weld"}[loop.type]
    m = mujoco.MjModel.from_xml_string(text)
    assert m.neq == len(eqs)
    _, m, iq, iv, _ = C._mujoco_model(robot)  # the check builds its model by the exporter: the same text
    data = mujoco.MjData(m)
    q, qd, _ = C.loop_states(robot, 5, seed=3)
    for i in range(5):
        data.qpos[iq] = q[i] if not robot.floating else np.r_[q[i, :7], q[i, 7:]]
        mujoco.mj_forward(m, data)
        for loop in robot.loops:
            s1, s2 = (m.site(nm).id for nm in (eqs[loop.name].get("site1"), eqs[loop.name].get("site2")))
            assert np.abs(data.site_xpos[s1] - data.site_xpos[s2]).max() < 1e-12
        # and off the closure, MuJoCo sees the gap cbkit's residual measures
        bent = q[i].copy()
        bent[iq.index(iq[-1])] += 0.01
        data.qpos[iq] = bent
        mujoco.mj_forward(m, data)
        gap = max(np.linalg.norm(data.site_xpos[m.site(eqs[l.name].get("site1")).id]
                                 - data.site_xpos[m.site(eqs[l.name].get("site2")).id]) for l in robot.loops)
        assert gap == pytest.approx(max(np.linalg.norm(L.closure_residual(robot, bent)[3 * k:3 * k + 3])
                                        for k in range(len(robot.loops))), rel=1e-9)


def test_mjcf_export_agrees_with_the_mujoco_check_numbers():
    """The four-bar's MJCF, as exported, has the check's numbers at d = 0.9999: qdd within
    the stated softness and about (1-d)/d (the table of docs/closed-chains.md: 1.0e-4)."""
    _mujoco()
    from cbkit.validation import loops_check as C

    c = C.check_against_mujoco(cbkit.load_robot("four_bar"), 0.9999, n=10, seed=21)
    assert c.within_softness() and 2e-5 < c.qdd < 1e-3, c


def test_mjcf_export_of_hinge_weld_and_coupling_loops_runs_in_mujoco():
    """A hinge is written as two connects (the origins and a point HINGE_ARM along the
    common axis), a weld as a weld, a coupling as a joint equality: MuJoCo's constrained
    accelerations at a closed state are cbkit's rigid ones within MuJoCo's softness
    (d = 0.9999: at most 2e-2 relative, the rotational rows being the
    stiffest-conditioned: weld 1.3e-2, hinge 7e-3, coupling 1e-4), shrinking tenfold with (1-d)/d."""
    mujoco = _mujoco()
    from tests.test_loops import spatial

    five = cbkit.load_robot("five_bar")  # the two cranks geared 1:1.5 (one degree of freedom left)
    gear = Loop("gear", "coupling", joints=("crank1", "crank2"), ratio=1.5, offset=float(five.home[2] - 1.5 * five.home[0]))
    coupled = replace(five, loops=five.loops + (gear,), actuated=("crank1",))
    for robot in (spatial("hinge"), spatial("weld"), coupled):
        text = to_mjcf(robot)
        act = list(robot.actuated_variables)
        q = L.assemble(robot, robot.home[act] + 0.01)
        assert np.abs(L.closure_residual(robot, q)).max() < 1e-12
        tau = np.random.default_rng(5).uniform(-1, 1, robot.nv)
        ours = L.constrained_forward_dynamics(robot, q, np.zeros(robot.nv), tau)
        scale = max(1.0, np.abs(ours.qdd).max())

        def error(text, d):
            m = mujoco.MjModel.from_xml_string(text)
            m.eq_solimp[:, :2] = d
            data = mujoco.MjData(m)
            iq = [int(m.joint(nm).qposadr[0]) for nm in robot.variable_names]
            iv = [int(m.joint(nm).dofadr[0]) for nm in robot.variable_names]
            data.qpos[iq], data.qfrc_applied[iv] = q, tau
            mujoco.mj_forward(m, data)
            return np.abs(data.qacc[iv] - ours.qdd).max() / scale

        soft, stiff = error(text, 0.999), error(text, 0.9999)
        assert stiff < 2e-2 and stiff < 0.2 * soft, (robot.name, soft, stiff)  # soft, and shrinking with (1-d)/d
        # the tree alone (loops cut) is far from it: the equalities act
        assert error(to_mjcf(replace(robot, loops=(), actuated=None)), 0.9999) > 5 * soft


def test_mjcf_refuses_a_distance_loop_in_one_line():
    from tests.test_loops import spatial

    with pytest.raises(MJCFExportError, match=r"loop 'closure': MuJoCo 3 removed the distance equality"):
        to_mjcf(spatial("distance"))


def _drake_plant(text: str):
    pytest.importorskip("pydrake", reason="Drake's parser reads its URDF extension")
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import DiscreteContactApproximation, MultibodyPlant

    plant = MultibodyPlant(1e-3)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    Parser(plant).AddModelsFromString(text, "urdf")
    plant.Finalize()
    return plant


@pytest.mark.parametrize("name", ["four_bar", "stewart", "cassie_knee"])
def test_urdf_export_holds_point_loops_as_drake_ball_constraints(name):
    """Drake reads one constraint per point loop (none else: these have no S joint, whose
    mimic Drake would read as a coupler), and at a closed state the two points the export
    names (body and offset) coincide in Drake's kinematics, apart off the closure."""
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RigidTransform

    from cbkit.validation import loops_check as C

    robot = cbkit.load_robot(name)
    plant = _drake_plant(to_urdf(robot))
    assert plant.num_constraints() == len(robot.loops)
    assert _drake_plant(to_urdf(replace(robot, loops=(), actuated=None))).num_constraints() == 0
    q = C.loop_states(robot, 1, seed=4)[0][0]
    ctx = plant.CreateDefaultContext()
    skip = 7 if robot.floating else 0

    def gaps(q):
        x = plant.GetPositions(ctx)
        for nm, v in zip(robot.variable_names[skip:], q[skip:]):
            x[plant.GetJointByName(nm).position_start()] = v
        plant.SetPositions(ctx, x)
        if robot.floating:
            plant.SetFreeBodyPose(ctx, plant.GetBodyByName(robot.link_names[0]),
                                  RigidTransform(Quaternion(q[3:7] / np.linalg.norm(q[3:7])), q[:3]))
        out = []
        for loop in robot.loops:
            (a, pa), (b, pb) = (loop_anchor(robot, f) for f in loop.frames)
            PA = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(a)) @ pa
            QB = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(b)) @ pb
            out.append(np.linalg.norm(PA - QB))
        return np.array(out)

    assert gaps(q).max() < 1e-12
    bent = q.copy()
    bent[-1] += 0.05
    res = L.closure_residual(robot, bent)
    np.testing.assert_allclose(gaps(bent), [np.linalg.norm(res[3 * k:3 * k + 3]) for k in range(len(robot.loops))],
                               rtol=1e-9, atol=1e-14)


def test_urdf_export_with_loops_is_still_the_tree_for_pinocchio_and_yourdfpy():
    pin = pytest.importorskip("pinocchio", reason="Pinocchio reads the tree and ignores Drake's extension")
    import yourdfpy

    robot = cbkit.load_robot("four_bar")
    text = to_urdf(robot)
    assert "drake:ball_constraint" in text
    tree = to_urdf(replace(robot, loops=(), actuated=None))
    m, m0 = pin.buildModelFromXML(text), pin.buildModelFromXML(tree)
    assert (m.nq, m.nv, [*m.names]) == (m0.nq, m0.nv, [*m0.names]) and m.nq == robot.nv
    q = L.assemble(robot, [0.4])
    np.testing.assert_allclose(pin.crba(m, m.createData(), q), cbkit.mass_matrix(robot, q), atol=1e-12)
    u = yourdfpy.URDF.load(io.BytesIO(text.encode()), build_scene_graph=False, load_meshes=False)
    assert sorted(j.name for j in u.robot.joints if j.type != "fixed") == sorted(robot.variable_names)


def test_urdf_export_warns_by_name_of_each_loop_it_cannot_hold():
    from tests.test_loops import spatial

    for kind in ("weld", "hinge", "distance"):
        robot = spatial(kind)
        with pytest.warns(CBKitWarning, match=rf"loop 'closure' \({kind}\) not written"):
            text = to_urdf(robot)
        assert "drake:ball_constraint>" not in text and f"loop 'closure' ({kind}) not written" in text
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        to_urdf(cbkit.load_robot("four_bar"))  # a point loop: written, no warning
