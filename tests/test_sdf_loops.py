"""SDFormat loops in (cbkit.converters.sdf): a link that is the child of two joints, or
joints that close a cycle, read as the spanning tree plus one loop closure per closing
joint (ball -> point, revolute -> hinge, fixed -> weld, named as the joint). Held to
Drake's plant of the tree (the file without its closing joints: Drake's Finalize refuses
the loops themselves), to the file's own pose (where the closures close), and to
Pinocchio's rigid constraintDynamics (``validation/loops_check.py``'s model of the
mechanism), on example-robot-data's Cassie and on small files written here."""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import cbkit
from cbkit import loops as L
from cbkit.errors import CBKitError, CBKitWarning

pytest.importorskip("pydrake", reason="SDFormat is read with Drake's parser (the engines extra)")

from cbkit.converters.sdf import SDFImportError, file_pose, from_sdf  # noqa: E402

from .format_refs import cbkit_dynamics, drake_dynamics, drake_plant, seeded_states, worst  # noqa: E402


def _cassie(name: str) -> Path:
    from cbkit.converters.example_robots import _robots_folder

    try:
        path = _robots_folder() / "cassie_description" / "robots" / name
    except CBKitError:
        path = None
    if path is None or not path.exists():
        pytest.skip("example-robot-data's cassie_description is not installed")
    return path


def _read(path) -> cbkit.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)
        return from_sdf(path)


def tree_file(path: Path, robot: cbkit.Robot, folder: Path) -> Path:
    """The SDF file without the joints that became loops: Drake finalizes it."""
    root = etree.parse(str(path)).getroot()
    names = {lp.name for lp in robot.loops}
    for el in list(root.iter("joint")):
        if el.get("name") in names:
            el.getparent().remove(el)
    out = folder / f"tree_{path.name}"
    out.write_bytes(etree.tostring(root))
    return out


def tree_against_drake(robot, path, folder, count: int = 4, seed: int = 0) -> float:
    """The spanning tree against Drake's plant of the file without its closing joints:
    tau with gravity, M and every link's pose, scaled error (tests/test_sdf.py's check)."""
    tree = replace(robot, loops=(), actuated=None)
    plant, ctx = drake_plant(tree_file(path, robot, folder))
    assert plant.num_velocities() == tree.nv
    err = 0.0
    for q, qd, qdd in seeded_states(tree, count, seed):
        ref = drake_dynamics(plant, ctx, tree, q, qd, qdd)
        err = max(err, worst(ref, cbkit_dynamics(tree, q, qd, qdd, [n for n in ref[2] if n in
                                                                    {f.name for f in tree.frames}])))
    return err


#: what became loops in example-robot-data's Cassie files (the four ball joints of the rods)
CASSIE_LOOPS = {
    "cassie_v2.sdf": ["left-pitch-rod-joint", "right-pitch-rod-joint", "right-plantar-foot-joint",
                      "left-plantar-foot-joint"],
    "cassie_simple.sdf": ["left-pitch-rod-joint", "right-pitch-rod-joint", "right-plantar-foot-joint",
                          "left-plantar-foot-joint"],
    "cassie_reduced.sdf": ["left-pitch-rod-joint", "right-pitch-rod-joint", "right-plantar-foot-joint",
                           "left-plantar-foot-joint"],
}


@pytest.mark.parametrize("name", sorted(CASSIE_LOOPS))
def test_cassie_reads_as_its_spanning_tree_plus_a_point_loop_per_rod_ball_joint(name, tmp_path):
    """Each rod's ball joint closes a loop (a point closure named as the joint, between
    Drake's two joint frames); the tree equals Drake's plant of the file without them to
    1e-12; the closures are closed at the file's pose; the home pose assembles."""
    path = _cassie(name)
    with pytest.warns(CBKitWarning, match=r"4 loop closure\(s\): "):
        robot = from_sdf(path)
    assert [lp.name for lp in robot.loops] == CASSIE_LOOPS[name]
    assert {lp.type for lp in robot.loops} == {"point"}
    assert all(lp.frames == (f"{lp.name}.parent", f"{lp.name}.child") for lp in robot.loops)
    assert np.abs(L.closure_residual(robot, file_pose(robot))).max() < 1e-12
    q, res = cbkit.assemble(robot, robot.home[list(range(7 if robot.floating else 0)) +
                                              list(robot.actuated_variables)], return_residual=True)
    assert float(res) <= 1e-12
    dof = L.degrees_of_freedom(robot, q)
    passive = robot.nv - (6 if robot.floating else 0) - len(robot.actuated_variables)
    assert dof.rank == passive and dof.mobility == robot.nv - passive  # the passive joints close the loops, no more
    print(name, robot.nv, "rates", passive, "passive", dof.redundant)
    assert tree_against_drake(robot, path, tmp_path) < 1e-12


def test_cassie_constrained_dynamics_against_pinocchio():
    """cassie_v2 (a floating pelvis, four point loops, 28 rates) at 20 seeded closed states
    (the pelvis' pose, the rates and forces random) against Pinocchio's constraintDynamics
    on loops_check's model. The achilles rods' loops: equal to 1e-9 (scaled). The plantar
    rods' loops are a point closure on a foot linkage that is planar but for the file's
    rounding (1.5708 for pi/2): their out-of-plane row has a singular value ~2e-12 of
    J_c's largest, below cbkit's RCOND (1e-10), so cbkit takes it as redundant where
    Pinocchio's proximal solver holds it; the four loops then agree to 1e-6 only
    (measured 1.6e-7), the named cause checked here."""
    pytest.importorskip("pinocchio", reason="Pinocchio's constraint models are the rigid reference")
    from cbkit.validation.suite import scaled_error
    from validation.loops_check import pinocchio_constraint_dynamics

    robot = _read(_cassie("cassie_v2.sdf"))
    rng = np.random.default_rng(11)
    n, act = 20, list(robot.actuated_variables)
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    # the joints at the home pose (which assembles exactly), the pelvis anywhere: moving an
    # actuated joint leaves a plantar loop open by ~1e-5 m (measured 9.4e-6 at 0.02 rad),
    # the same out-of-plane row
    qa = np.concatenate([rng.uniform(-1, 1, (n, 3)), quat, np.broadcast_to(robot.home[act], (n, len(act)))], -1)
    q = cbkit.assemble(robot, qa, guess=np.broadcast_to(file_pose(robot), (n, robot.nq)))
    qd = L.velocity_closure(robot, q, rng.uniform(-1, 1, (n, 6 + len(act))))
    tau = rng.uniform(-1, 1, (n, robot.nv))
    achilles = replace(robot, loops=robot.loops[:2])
    assert all("pitch-rod" in lp.name for lp in achilles.loops)
    errors = {}
    for label, mech in (("achilles", achilles), ("all", robot)):
        ours = L.constrained_forward_dynamics(mech, q, qd, tau)
        qdd, lam = pinocchio_constraint_dynamics(mech, q, qd, tau)
        Jt = np.swapaxes(L.closure_jacobian(mech, q), -1, -2)
        P = np.linalg.pinv(Jt, rcond=L.RCOND) @ Jt  # a redundant row's force is not unique: least-norm both
        errors[label] = (float(scaled_error(ours.qdd, qdd)[1].max()),
                         float(scaled_error(np.einsum("nij,nj->ni", P, ours.forces),
                                            np.einsum("nij,nj->ni", P, lam))[1].max()))
    assert max(errors["achilles"]) < 1e-9, errors
    s = np.linalg.svd(L.closure_jacobian(robot, q[0]), compute_uv=False)
    assert 1e-14 < s[-2] / s[0] < L.RCOND  # the near-redundant plantar row: the cause
    assert max(errors["all"]) < 1e-6, errors


def test_cassie_without_its_gearbox_springs_is_refused_naming_the_ball_joint_of_its_tree():
    """cassie_wo_gearbox_spring hangs each achilles rod on its ball joint alone (the rod's
    other joint pins the heel spring): the ball joint is then in the spanning tree, where
    C-B has no ball joint."""
    path = _cassie("cassie_wo_gearbox_spring.sdf")
    with pytest.raises(SDFImportError, match=r"joint 'left-pitch-rod-joint' is of type 'ball_rpy'"):
        _read(path)


# -- small files written here ------------------------------------------------------------------

#: a planar four-bar in SDFormat: crank and coupler from the ground, the rocker from the
#: ground, and the joint CLOSING (of type KIND) from the rocker to the coupler
FOUR_BAR = """<?xml version="1.0"?>
<sdf version="1.9">
  <model name="four_bar">
    <link name="ground"><inertial><mass>1</mass><inertia><ixx>0.1</ixx><iyy>0.1</iyy><izz>0.1</izz><ixy>0</ixy>
      <ixz>0</ixz><iyz>0</iyz></inertia></inertial></link>
    <joint name="anchor" type="fixed"><parent>world</parent><child>ground</child></joint>
    <link name="crank"><pose>0 0 0 0 0 0</pose><inertial><pose>0.1 0 0 0 0 0</pose><mass>0.5</mass><inertia>
      <ixx>0.001</ixx><iyy>0.002</iyy><izz>0.002</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial></link>
    <joint name="crank_joint" type="revolute"><parent>ground</parent><child>crank</child><axis><xyz>0 1 0</xyz></axis></joint>
    <link name="coupler"><pose>0.2 0 0.05 0 0 0</pose><inertial><pose>0.2 0 0.05 0 0 0</pose><mass>0.8</mass><inertia>
      <ixx>0.002</ixx><iyy>0.01</iyy><izz>0.011</izz><ixy>0.0001</ixy><ixz>-0.0002</ixz><iyz>0.0003</iyz></inertia>
      </inertial></link>
    <joint name="coupler_joint" type="revolute"><parent>crank</parent><child>coupler</child><axis><xyz>0 1 0</xyz></axis>
      </joint>
    <link name="rocker"><pose>0.5 0 0 0 0 0</pose><inertial><pose>-0.05 0 0.15 0 0 0</pose><mass>0.6</mass>
      <inertia><ixx>0.004</ixx><iyy>0.005</iyy><izz>0.001</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial></link>
    <joint name="rocker_joint" type="revolute"><parent>ground</parent><child>rocker</child><axis><xyz>0 1 0</xyz></axis>
      </joint>
    <joint name="pin" type="KIND"><pose>0.4 0 0.25 0 0 0</pose><parent>rocker</parent><child>coupler</child>
      <axis><xyz>0 1 0</xyz></axis></joint>
  </model>
</sdf>
"""


def _four_bar(tmp_path, kind: str) -> Path:
    path = tmp_path / f"four_bar_{kind}.sdf"
    path.write_text(FOUR_BAR.replace("KIND", kind))
    return path


@pytest.mark.parametrize("kind,loop", [("ball", "point"), ("revolute", "hinge"), ("fixed", "weld")])
def test_the_closing_joint_becomes_its_closure_named_after_it(tmp_path, kind, loop):
    """The coupler is the child of two joints: the revolute one from the crank is its tree
    joint, the other closes the loop as a point (ball), a hinge (revolute: the frames'
    z along its axis) or a weld (fixed); closed at the file's pose; the tree equals
    Drake's plant of the file without the closing joint."""
    path = _four_bar(tmp_path, kind)
    robot = _read(path)
    assert [(lp.name, lp.type) for lp in robot.loops] == [("pin", loop)]
    assert robot.variable_names == ("crank_joint", "coupler_joint", "rocker_joint")
    assert np.abs(L.closure_residual(robot, file_pose(robot))).max() < 1e-15
    dof = L.degrees_of_freedom(robot, robot.home)
    assert dof.mobility == {"point": 1, "hinge": 1, "weld": 0}[loop]
    if loop != "weld":  # the passive joints nearest the closing joint close it: the rocker drives
        assert robot.actuated == ("rocker_joint",)
    assert tree_against_drake(robot, path, tmp_path) < 1e-12


def test_the_hinge_four_bar_moves_as_the_point_one_and_both_as_pinocchio(tmp_path):
    """Planar, so the hinge's two extra equations are redundant: the hinge four-bar's
    constrained accelerations equal the point four-bar's (a second closure type, a
    second algorithm's rows) to 1e-12 at 50 closed states, and the point four-bar's
    equal Pinocchio's constraintDynamics to 1e-9 (200 states, loops_check)."""
    pytest.importorskip("pinocchio", reason="Pinocchio's constraint models are the rigid reference")
    from cbkit.validation.suite import scaled_error
    from validation.loops_check import check_against_pinocchio, loop_states

    point, hinge = _read(_four_bar(tmp_path, "ball")), _read(_four_bar(tmp_path, "revolute"))
    q, qd, tau = loop_states(point, 50, 2)
    assert np.abs(L.closure_residual(hinge, q)).max() < 1e-12
    a, b = (L.constrained_forward_dynamics(r, q, qd, tau).qdd for r in (point, hinge))
    assert float(scaled_error(a, b)[1].max()) < 1e-12
    c = check_against_pinocchio(point, n=200, seed=4)
    assert c.agree(1e-9), c


def _link(name: str, x: float) -> str:
    return (f'<link name="{name}"><pose>{x} 0 0 0 0 0</pose><inertial><pose>0.1 0 0.02 0 0 0</pose><mass>0.4</mass>'
            '<inertia><ixx>0.001</ixx><iyy>0.002</iyy><izz>0.002</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>'
            '</inertial></link>')


def _joint(name: str, kind: str, parent: str, child: str) -> str:
    return (f'<joint name="{name}" type="{kind}"><parent>{parent}</parent><child>{child}</child>'
            '<axis><xyz>0 1 0</xyz></axis></joint>')


def test_joints_closing_a_cycle_are_a_loop_named_after_the_closing_joint(tmp_path):
    """A ring of three links no joint ties to the world (each the child of one joint:
    a -> b -> c -> a) floats, and the joint that closes the cycle is its loop."""
    path = tmp_path / "ring.sdf"
    path.write_text('<?xml version="1.0"?><sdf version="1.9"><model name="ring">' + _link("a", 0) + _link("b", 0.3)
                    + _link("c", 0.6) + _joint("ab", "revolute", "a", "b") + _joint("bc", "revolute", "b", "c")
                    + _joint("ca", "ball", "c", "a") + "</model></sdf>")
    robot = _read(path)
    assert [(lp.name, lp.type) for lp in robot.loops] == [("ca", "point")]
    assert robot.floating and robot.variable_names[7:] == ("ab", "bc")
    assert np.abs(L.closure_residual(robot, file_pose(robot))).max() < 1e-15


def test_a_prismatic_closing_joint_is_refused_naming_it(tmp_path):
    path = _four_bar(tmp_path, "prismatic")
    with pytest.raises(SDFImportError) as info:
        _read(path)
    message = info.value.one_line()
    expected = "joint 'pin' closes a loop (link 'coupler' is already the child of joint 'coupler_joint') and is of " \
               "type 'prismatic'"
    assert str(path) in message and expected in message, message
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "cbkit", "table", str(path)], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 2 and expected in run.stderr, run.stderr
    assert [line for line in run.stderr.splitlines() if line.startswith("cbkit:")] == [run.stderr.strip().splitlines()[-1]]


def test_the_point_four_bar_within_drakes_ball_constraint_softness(tmp_path):
    """Drake's parser refuses the SDF loop itself (Finalize), so Drake holds the imported
    mechanism as loops_check gives it to Drake (its tree as URDF, the loop a
    drake:ball_constraint, one SAP step from rest): within the stated softness, the tree
    alone to round-off."""
    from validation.loops_check import check_against_drake

    robot = _read(_four_bar(tmp_path, "ball"))
    c = check_against_drake(robot, n=10)
    assert c.within_softness() and c.tree_qdd < 1e-12, c
