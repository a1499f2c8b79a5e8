"""MJCF in and out (cbkit.converters.mjcf), held to MuJoCo's own dynamics of the same file
(mj_inverse, mj_fullM, body poses), to Pinocchio's MJCF parser and to Drake's, on the
MJCF models pybullet_data and Gymnasium ship, on hand-written files that use the
compiler's rules, and on the round trips URDF -> cbkit -> MJCF -> MuJoCo and
MJCF -> cbkit -> MJCF -> MuJoCo."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import cbkit
from cbkit.converters.mjcf import MJCFExportError, MJCFImportError, from_mjcf, mjcf_joint_map, to_mjcf, write_mjcf
from cbkit.converters.mjcf import _joint_plan
from cbkit.errors import CBKitError, CBKitWarning
from cbkit.robotfile import bundled_robots

from .format_refs import (cbkit_dynamics, drake_dynamics, drake_plant, mujoco_dynamics, mujoco_model, seeded_states,
                          worst)

mujoco = pytest.importorskip("mujoco", reason="MJCF is read with MuJoCo's compiler (the engines extra)")

TOL = 1e-12


def _folder(package: str, *parts: str) -> Path | None:
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.origin:
        return None
    return Path(spec.origin).parent.joinpath(*parts)


PYBULLET = _folder("pybullet_data", "mjcf")
GYMNASIUM = _folder("gymnasium", "envs", "mujoco", "assets")

#: the shipped models cbkit refuses, and why (the docs/converters.md table); every other one is read
REFUSED = {
    "pybullet_data/ground.xml": "joint 'left_hip_y' not found in tendon",  # a tendon fragment of humanoid_symmetric
    "pybullet_data/ground_plane.xml": "plane size(3) must be positive",
    "pybullet_data/half_cheetah.xml": "required attribute missing: 'pos'",  # MuJoCo < 2 syntax
    "pybullet_data/hopper.xml": "global coordinates no longer supported",
    "pybullet_data/walker2d.xml": "global coordinates no longer supported",
    "pybullet_data/humanoid_fixed.xml": "invalid keyword: 'fixed'",
    "pybullet_data/humanoid_symmetric.xml": "material 'geom' not found",
    "pybullet_data/swimmer.xml": "unrecognized attribute: 'collision'",
    "pybullet_data/inverted_double_pendulum.xml": "is not along Z",  # gravity 1e-5 0 -9.81
    "gymnasium/inverted_double_pendulum.xml": "is not along Z",
    "pybullet_data/striker.xml": "moves but is not below the floating base 'target'",  # a free ball beside the arm
    "pybullet_data/thrower.xml": "moves but is not below the floating base 'object'",
}


def shipped_models() -> list:
    from cbkit.converters.shipped_models import mjcf_model_files

    return [pytest.param(p, id=f"{source}/{p.name}") for source, p in mjcf_model_files()]


def _key(path: Path) -> str:
    return ("gymnasium/" if "gymnasium" in str(path) else "pybullet_data/") + path.name


def _read(path) -> cbkit.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)  # armature ignored, MuJoCo's deprecation notes
        return from_mjcf(path)


def _against_mujoco(robot, m, d, seed: int = 0, columns=None, count: int = 4, sites: bool = False) -> float:
    err = 0.0
    for q, qd, qdd in seeded_states(robot, count, seed):
        ref = mujoco_dynamics(m, d, robot, q, qd, qdd, columns, sites)
        ours = cbkit_dynamics(robot, q, qd, qdd, [n for n in ref[2] if n in {f.name for f in robot.frames}])
        err = max(err, worst(ref, ours))
    return err


@pytest.mark.skipif(not shipped_models(), reason="neither pybullet_data nor gymnasium is installed")
@pytest.mark.parametrize("path", shipped_models())
def test_shipped_models_agree_with_mujoco_or_are_refused_for_their_reason(path):
    """Every MJCF model of pybullet_data and Gymnasium: read, and equal to MuJoCo's own
    dynamics of the file (tau, M, every body's pose) to 1e-12 at seeded states; or refused
    with the reason the docs' table gives (one line naming the file)."""
    key = _key(path)
    if key in REFUSED:
        with pytest.raises(MJCFImportError) as info:
            _read(path)
        assert REFUSED[key] in str(info.value) and str(path) in str(info.value)
        assert "\n" not in info.value.one_line()
        return
    robot = _read(path)
    m, d = mujoco_model(path)
    assert robot.nv == m.nv - sum(j.mimic is not None for j in robot.joints)
    assert _against_mujoco(robot, m, d) < TOL
    if m.nsite:  # every site a named frame, where MuJoCo puts it
        assert {m.site(k).name for k in range(m.nsite)} - {f.name.removesuffix(".site") for f in robot.frames} == set()
        assert _against_mujoco(robot, m, d, sites=True) < TOL


def _pinocchio_columns(pm, m, robot):
    """For each Pinocchio joint (by its name; a composite named after its first MuJoCo
    joint, its parts that body's joints in order), the cbkit variable of each of its q."""
    names = list(robot.variable_names)
    out = []
    for k in range(1, pm.njoints):
        j, n = pm.joints[k], pm.names[k]
        if j.shortname() == "JointModelFreeFlyer":
            continue
        if j.shortname() == "JointModelComposite":
            first = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n.removeprefix("Composite_"))
            subs = [m.joint(first + s).name for s in range(j.nq)]
        else:
            subs = [n]
        out += [names.index(s) for s in subs]
    return out


@pytest.mark.skipif(not shipped_models(), reason="neither pybullet_data nor gymnasium is installed")
@pytest.mark.parametrize("path", [p for p in shipped_models() if _key(p.values[0]) not in REFUSED])
def test_shipped_models_agree_with_pinocchios_mjcf_parser(path):
    """Pinocchio's own MJCF parser (pin.buildModelFromMJCF), an independent reader of the
    format: tau and M on its joints (it reads only the first tree below the world: the
    pusher's and reacher's arm; their other trees are independent of it) to 1e-12."""
    pin = pytest.importorskip("pinocchio")
    robot = _read(path)
    try:
        pm = pin.buildModelFromMJCF(str(path))
    except Exception as exc:  # noqa: BLE001 - a reader's refusal is its own
        pytest.skip(f"Pinocchio's MJCF parser refuses it: {' '.join(str(exc).split())[:100]}")
    m, _ = mujoco_model(path)
    if any(pm.joints[k].shortname() not in ("JointModelFreeFlyer", "JointModelComposite", "JointModelRX", "JointModelRY",
                                            "JointModelRZ", "JointModelPX", "JointModelPY", "JointModelPZ",
                                            "JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned")
           for k in range(1, pm.njoints)):
        pytest.skip("a joint Pinocchio's parser makes that this test does not map")
    floating = pm.joints[1].shortname() == "JointModelFreeFlyer"
    assert floating == robot.floating
    cols = _pinocchio_columns(pm, m, robot)
    base = 7 if floating else 0
    qi = list(range(base)) + [base + c - base for c in cols] if floating else cols
    vi = list(range(6)) + [c - 1 for c in cols] if floating else cols
    pm.armature[:] = 0.0
    data = pm.createData()
    err = 0.0
    for q, qd, qdd in seeded_states(robot, 3, 1):
        tau = pin.rnea(pm, data, q[qi], qd[vi], qdd[vi])
        M = pin.crba(pm, data, q[qi])
        M = np.triu(M) + np.triu(M, 1).T
        tc, Mc = cbkit.rnea(robot, q, qd, qdd)[vi], cbkit.mass_matrix(robot, q)[np.ix_(vi, vi)]
        err = max(err, np.abs(tau - tc).max() / max(1, np.abs(tc).max()), np.abs(M - Mc).max() / max(1, np.abs(Mc).max()))
    if _key(path) in PINOCCHIO_DIFFERS:  # the cause holds: Pinocchio's bodies weigh otherwise
        assert err > 1e-3, f"Pinocchio now agrees ({err:.1e}): {PINOCCHIO_DIFFERS[_key(path)]} no longer holds"
        first = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, pm.names[1].removeprefix("Composite_"))
        subtree = float(m.body_subtreemass[m.jnt_bodyid[first]])  # what MuJoCo weighs below Pinocchio's first joint
        assert abs(sum(I.mass for I in pm.inertias) - subtree) > 1e-3
    else:
        assert err < TOL


_VISUAL = "Pinocchio gives no mass to geoms with contype = conaffinity = 0 (it takes them as visual); MuJoCo does"
PINOCCHIO_DIFFERS = {
    "gymnasium/half_cheetah.xml": "Pinocchio ignores <compiler settotalmass>",
    "gymnasium/pusher.xml": _VISUAL, "gymnasium/pusher_v5.xml": _VISUAL, "pybullet_data/pusher.xml": _VISUAL,
    "gymnasium/swimmer.xml": _VISUAL,
}


#: models Drake's MJCF parser reads differently, and why (measured; cbkit equals MuJoCo on each)
_CHAINED = "a body with several hinges: Drake chains them otherwise than MuJoCo (moving its first hinge alone moves it)"
DRAKE_DIFFERS = {
    "gymnasium/half_cheetah.xml": "Drake ignores <compiler settotalmass>",
    "gymnasium/humanoid.xml": _CHAINED, "gymnasium/humanoidstandup.xml": _CHAINED,
    "pybullet_data/humanoid.xml": _CHAINED, "pybullet_data/humanoid_symmetric_no_ground.xml": _CHAINED,
}

@pytest.mark.skipif(not shipped_models(), reason="neither pybullet_data nor gymnasium is installed")
@pytest.mark.parametrize("path", [p for p in shipped_models() if _key(p.values[0]) not in REFUSED])
def test_shipped_models_against_drakes_mjcf_parser(path):
    """Drake's MJCF parser, a third reader: where it reads the file, tau, M and body poses
    to 1e-12; where it reads it differently, the difference is the named cause."""
    pytest.importorskip("pydrake")
    robot = _read(path)
    try:
        plant, ctx = drake_plant(path)
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"Drake's MJCF parser refuses it: {' '.join(str(exc).split())[:100]}")
    if plant.num_velocities() != robot.nv:
        pytest.skip(f"Drake makes {plant.num_velocities()} velocities of it, cbkit {robot.nv}")
    err = 0.0
    for q, qd, qdd in seeded_states(robot, 3, 2):
        ref = drake_dynamics(plant, ctx, robot, q, qd, qdd)
        err = max(err, worst(ref, cbkit_dynamics(robot, q, qd, qdd, [n for n in ref[2] if n in
                                                                      {f.name for f in robot.frames}])))
    if _key(path) in DRAKE_DIFFERS:  # the cause holds: a mass difference, or none at the home pose
        assert err > 1e-3, f"Drake now agrees ({err:.1e}): {DRAKE_DIFFERS[_key(path)]} no longer holds"
        if "settotalmass" in DRAKE_DIFFERS[_key(path)]:
            from pydrake.multibody.tree import BodyIndex

            total = sum(plant.get_body(BodyIndex(b)).default_mass() for b in range(1, plant.num_bodies()))
            assert abs(total - robot.total_mass) > 1e-3
        else:  # several hinges in one body, and at the home pose every body where MuJoCo (and cbkit) puts it
            m, _ = mujoco_model(path)
            assert any(int(n) > 1 for n in m.body_jntnum)
            home = drake_dynamics(plant, ctx, robot, robot.home, np.zeros(robot.nv), np.zeros(robot.nv))[2]
            ours = cbkit_dynamics(robot, robot.home, np.zeros(robot.nv), np.zeros(robot.nv),
                                  [n for n in home if n in {f.name for f in robot.frames}])[2]
            assert max(np.abs(home[n] - X).max() for n, X in ours.items()) < TOL
    else:
        assert err < TOL


# --- the compiler's rules, on files written here -------------------------------------------

COMPILER_RULES = """<mujoco model="rules">
  <compiler angle="degree" eulerseq="zyx" autolimits="true"/>
  <option gravity="0 0 -3.7"/>
  <default>
    <joint damping="0.3" armature="0.01"/>
    <default class="arm"><joint axis="0 1 0" range="-90 90"/><geom type="capsule" size="0.04" density="800"/></default>
  </default>
  <worldbody>
    <body name="base" pos="0.1 0.2 0.3" euler="10 20 30">
      <joint name="yaw" type="hinge" axis="0.3 -0.2 0.9" pos="0.05 0 0" ref="15"/>
      <geom type="box" size="0.1 0.2 0.05" mass="2"/>
      <frame pos="0 0 0.1" euler="0 0 45">
        <body name="upper" childclass="arm">
          <joint name="shoulder" class="arm"/>
          <joint name="twist" type="hinge" axis="1 0 0" pos="0 0 0.02"/>
          <geom fromto="0 0 0 0.4 0 0.1"/>
          <body name="lower" pos="0.4 0 0.1" quat="0.9 0.1 0.3 0.1">
            <joint name="slide" type="slide" axis="0 0 1" range="-0.1 0.2" ref="0.05"/>
            <inertial pos="0.1 0.02 -0.03" quat="0.7 0.1 0.6 0.2" mass="0.7" diaginertia="0.01 0.02 0.025"/>
            <body name="hand" pos="0.2 0 0" axisangle="1 1 0 40">
              <joint name="wrist" type="hinge" axis="0 0 1"/>
              <inertial pos="0 0 0.05" mass="0.3" fullinertia="0.002 0.003 0.004 0.0003 -0.0002 0.0001"/>
              <site name="tcp" pos="0.01 0.02 0.03" euler="10 0 5"/>
              <site name="lower" pos="0 0.05 0"/>
              <body name="tool" pos="0 0 0.1"><geom type="sphere" size="0.03" mass="0.1"/></body>
            </body>
          </body>
        </body>
      </frame>
    </body>
  </worldbody>
</mujoco>
"""


def test_the_compilers_rules_hold_as_in_mujoco(tmp_path):
    """Degrees, an euler sequence, axis-angle and quaternion poses, a <frame>, defaults and
    child classes, autolimits, inertia from geoms (a capsule from fromto, a box, a
    sphere on a body without joints), full and rotated diagonal inertials, two joints in
    one body, ref on a hinge and a slide: cbkit's robot moves and weighs as MuJoCo's."""
    path = tmp_path / "rules.xml"
    path.write_text(COMPILER_RULES)
    with pytest.warns(CBKitWarning, match="armature on 5 joint"):
        with pytest.warns(CBKitWarning, match="site 'lower' is named as a body: its frame is 'lower.site'"):
            robot = from_mjcf(path)
    assert robot.gravity == pytest.approx(3.7) and robot.name == "rules"
    assert robot.variable_names == ("yaw", "shoulder", "twist", "slide", "wrist")
    assert {"base", "upper", "lower", "hand", "tool", "tcp", "lower.site"} <= {f.name for f in robot.frames}
    limits = dict(zip(robot.variable_names, robot.limits.tolist()))
    assert limits["shoulder"] == pytest.approx([-np.pi / 2, np.pi / 2]) and limits["slide"] == [-0.1, 0.2]
    assert robot.home[0] == pytest.approx(np.radians(15)) and robot.home[3] == pytest.approx(0.05)
    m, d = mujoco_model(path)
    assert _against_mujoco(robot, m, d, seed=3, count=6) < TOL
    assert _against_mujoco(robot, m, d, seed=3, count=6, sites=True) < TOL  # the sites, "lower.site" too


def test_an_include_is_compiled_and_one_outside_the_folder_refused(tmp_path):
    (tmp_path / "arm.xml").write_text('<mujocoinclude><body name="link"><joint name="j" axis="0 1 0"/>'
                                      '<geom size="0.1" mass="1"/></body></mujocoinclude>')
    (tmp_path / "main.xml").write_text('<mujoco><worldbody><include file="arm.xml"/></worldbody></mujoco>')
    robot = _read(tmp_path / "main.xml")
    m, d = mujoco_model(tmp_path / "main.xml")
    assert robot.variable_names == ("j",) and _against_mujoco(robot, m, d) < TOL
    inner = tmp_path / "model"
    inner.mkdir()
    (inner / "evil.xml").write_text('<mujoco><worldbody><include file="../arm.xml"/></worldbody></mujoco>')
    with pytest.raises(MJCFImportError, match=r"evil.xml: <include file='../arm.xml'> \(line 1\) points outside"):
        from_mjcf(inner / "evil.xml")
    (inner / "abs.xml").write_text('<mujoco><worldbody><include file="/etc/passwd"/></worldbody></mujoco>')
    with pytest.raises(MJCFImportError, match="points outside the model's folder"):
        from_mjcf(inner / "abs.xml")


def test_a_joint_coupling_is_a_mimic_joint_and_agrees_with_mujoco_projected(tmp_path):
    """<equality><joint polycoef="a0 a1 0 0 0"> with refs: y - y0 = a0 + a1 (x - x0) is the
    mimic y = a1 x + (y0 + a0 - a1 x0); M and tau equal MuJoCo's tree projected on it."""
    path = tmp_path / "coupled.xml"
    path.write_text("""<mujoco><compiler angle="radian"/><worldbody>
      <body name="a"><joint name="x" axis="0 1 0" ref="0.2"/><geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
        <body name="b" pos="0.3 0 0"><joint name="y" axis="0 1 0" ref="-0.3"/><geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
          <body name="c" pos="0.3 0 0"><joint name="z" type="slide" axis="1 0 0"/><geom size="0.05" mass="0.5"/></body>
        </body></body></worldbody>
      <equality><joint name="couple" joint1="y" joint2="x" polycoef="0.05 -0.5 0 0 0"/></equality></mujoco>""")
    robot = _read(path)
    follower = robot.joints[[j.name for j in robot.joints].index("y")]
    assert follower.mimic is not None
    assert follower.mimic.multiplier == -0.5 and follower.mimic.offset == pytest.approx(-0.3 + 0.05 + 0.5 * 0.2)
    assert robot.variable_names == ("x", "z")
    m, d = mujoco_model(path)
    assert _against_mujoco(robot, m, d, seed=5) < TOL


HOSTILE = {
    "ball joint": ('<mujoco><worldbody><body name="b"><joint name="sph" type="ball"/><geom size="1"/></body></worldbody>'
                   '</mujoco>', "joint 'sph' (body 'b') is a ball joint"),
    "tendon equality": ('<mujoco><worldbody><body name="a"><joint name="j"/><geom size="1"/></body></worldbody>'
                        '<tendon><fixed name="t"><joint joint="j" coef="1"/></fixed></tendon><equality>'
                        '<tendon name="hold" tendon1="t"/></equality></mujoco>', "<equality><tendon> 'hold' constrains"),
    "locked joint": ('<mujoco><worldbody><body name="a"><joint name="j"/><geom size="1"/></body></worldbody><equality>'
                     '<joint name="lock" joint1="j"/></equality></mujoco>', "'lock' locks joint 'j'"),
    "quadratic coupling": ('<mujoco><worldbody><body name="a"><joint name="j"/><geom size="1"/><body name="b">'
                           '<joint name="k"/><geom size="1"/></body></body></worldbody><equality><joint name="q" '
                           'joint1="k" joint2="j" polycoef="0 1 0.5 0 0"/></equality></mujoco>', "is not linear"),
    "oblique gravity": ('<mujoco><option gravity="0 -9.81 0"/><worldbody><body name="a"><joint name="j"/><geom size="1"/>'
                        '</body></worldbody></mujoco>', "is not along Z"),
    "NaN mass": ('<mujoco><worldbody><body name="a"><joint name="j"/><geom name="g" size="1" mass="nan"/></body>'
                 '</worldbody></mujoco>', "<geom name='g'> (line 1): attribute 'mass' holds a non-finite number 'nan'"),
    "inf position": ('<mujoco><worldbody><body name="a" pos="0 inf 0"><joint name="j"/><geom size="1"/></body>'
                     '</worldbody></mujoco>', "attribute 'pos' holds a non-finite number 'inf'"),
    "huge mass": ('<mujoco><worldbody><body name="a"><joint name="j"/><geom size="1" mass="1e30"/></body></worldbody>'
                  '</mujoco>', "body 'a'"),
    "huge length": ('<mujoco><worldbody><body name="a" pos="1e9 0 0"><joint name="j"/><geom size="1"/></body>'
                    '</worldbody></mujoco>', "joint 'j'"),
    "empty mujoco": ("<mujoco/>", "no joint moves"),
    "static only": ('<mujoco><worldbody><body name="a"><geom size="1"/></body></worldbody></mujoco>', "no joint moves"),
    "not mujoco": ("<robot name='r'><link name='a'/></robot>", "the document is <robot>, not <mujoco> (a URDF"),
    "not XML": ("this is no XML <", "not well-formed XML"),
    "empty file": ("", "the file is empty"),
    "cut file": ('<mujoco><worldbody><body name="a">', "not well-formed XML"),
    "unknown element": ('<mujoco><worldbody><bogus/></worldbody></mujoco>', "MuJoCo's compiler refused it: "
                        "XML Error: Schema violation: unrecognized element"),
    "entity": ('<!DOCTYPE m [<!ENTITY x SYSTEM "file:///etc/passwd">]><mujoco model="&x;"/>', "external entity 'x'"),
    "two free bodies": ('<mujoco><worldbody><body name="a"><freejoint/><geom size="1"/></body><body name="b"><freejoint/>'
                        '<geom size="1"/></body></worldbody></mujoco>', "at most one floating base"),
    "replicate bomb": ('<mujoco><worldbody><replicate count="1000" offset="1 0 0"><replicate count="1000" offset="0 1 0">'
                       '<body name="b"><joint name="j"/><geom size=".1"/></body></replicate></replicate></worldbody>'
                       '</mujoco>', "<replicate> (line 1) makes 1,000,000 copies"),
    "mesh from a device": ('<mujoco><asset><mesh name="m" file="/dev/zero"/></asset><worldbody><body name="a">'
                           '<joint name="j"/><geom type="mesh" mesh="m"/></body></worldbody></mujoco>',
                           "<mesh file='/dev/zero'> (line 1): /dev/zero is not a regular file"),
    "mesh from a pipe": ('<mujoco><asset><mesh name="m" file="pipe.stl"/></asset><worldbody><body name="a">'
                         '<joint name="j"/><geom type="mesh" mesh="m"/></body></worldbody></mujoco>',
                         "<mesh file='pipe.stl'> (line 1): "),
    "free joint not alone": ('<mujoco><worldbody><body name="a"><freejoint/><joint name="h"/><geom size="1"/></body>'
                             '</worldbody></mujoco>', "body 'a'"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_files_are_one_clear_line_naming_file_and_element(tmp_path, case):
    text, expected = HOSTILE[case]
    path = tmp_path / "hostile.xml"
    path.write_text(text)
    if case == "mesh from a pipe":  # MuJoCo's read of it waits for a writer for ever (measured)
        import os

        os.mkfifo(tmp_path / "pipe.stl")
        expected += f"{tmp_path / 'pipe.stl'} is not a regular file"
    with pytest.raises(CBKitError) as info:
        _read(path)
    message = info.value.one_line()
    assert str(path) in message and expected in message, message
    assert "Traceback" not in message and len(message) < 600


def test_a_missing_file_and_a_folder_are_refused_by_the_loader(tmp_path):
    for spec, expected in ((tmp_path / "nothing.xml", "cannot read"), (tmp_path, "not a regular file")):
        target = spec if spec.suffix else tmp_path / "dir.xml"
        if not spec.suffix:
            target.mkdir()
        with pytest.raises(CBKitError, match=expected) as info:
            cbkit.load_robot(target)
        assert str(target) in str(info.value)
    with pytest.raises(CBKitError, match="apply to a URDF"):
        cbkit.load_robot(tmp_path / "nothing.xml", tip_link="x")


def test_load_robot_and_the_commands_read_mjcf(tmp_path):
    path = tmp_path / "rules.xml"
    path.write_text(COMPILER_RULES)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)
        assert cbkit.load_robot(path) == from_mjcf(path)
    out = subprocess.run([sys.executable, "-m", "cbkit", "table", str(path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "| R | shoulder |" in out.stdout and "armature" in out.stderr


# --- out ---------------------------------------------------------------------------------

def _round_trip_error(robot, seed: int = 7) -> float:
    """to_mjcf's model compiled by MuJoCo against cbkit's robot (MuJoCo's joints projected
    on cbkit's variables by mjcf_joint_map: an S joint's -phi, a mimic's multiplier)."""
    text = to_mjcf(robot)
    m, d = mujoco_model(text, text=True)
    plan = _joint_plan(robot)[0]
    columns = [(nm, col, mult, off) for nm, col, mult, off in plan]
    assert [(nm, col, mult) for nm, col, mult, _ in plan] == mjcf_joint_map(robot)
    assert m.nv == len(plan) + (5 if robot.floating else 0)
    if robot.frames:
        assert m.nsite == len(robot.frames)
    assert m.neq == sum(1 for _, _, mult, _ in plan if mult != 1.0) + sum(j.mimic is not None and
                                                                          j.mimic.multiplier == 1.0 for j in robot.joints)
    if m.neq:  # the couplings as written: MuJoCo's equality residuals are zero on coupled states
        full = mujoco.MjModel.from_xml_string(text)
        data = mujoco.MjData(full)
        for q, _, _ in seeded_states(robot, 3, seed):
            mujoco_dynamics(m, data, robot, q, np.zeros(robot.nv), np.zeros(robot.nv), columns)
            mujoco.mj_forward(full, data)
            rows = data.efc_type[:data.nefc] == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
            assert rows.sum() == m.neq and np.abs(data.efc_pos[:data.nefc][rows]).max() < 1e-12
    return _against_mujoco(robot, m, d, seed=seed, columns=columns, count=5, sites=True)


@pytest.mark.parametrize("name", bundled_robots())
def test_the_thesis_robots_round_trip_through_mjcf(name):
    """The five thesis robots (payloads, mu centres of mass, the Unimate's S joint as two
    hinges and a coupled -phi) and full rotated inertias of them, written as MJCF:
    MuJoCo's tau and M equal cbkit's to 1e-12."""
    from .outside_models import full_inertia

    robot = cbkit.load_robot(name)
    assert _round_trip_error(robot) < TOL
    assert _round_trip_error(full_inertia(robot, seed=4)) < TOL


def _arms() -> list:
    from cbkit.converters.example_robots import example_robot_urdf

    names = ["ur_description/urdf/ur5_robot.urdf", "ur_description/urdf/ur10_robot.urdf",
             "panda_description/urdf/panda.urdf", "kinova_description/robots/kinova.urdf",
             "baxter_description/urdf/baxter.urdf", "double_pendulum_description/urdf/double_pendulum.urdf",
             "iiwa_description/urdf/iiwa.urdf", "talos_data/robots/talos_left_arm.urdf",
             "tiago_description/robots/tiago.urdf", "so_arm_description/urdf/so101.urdf"]
    out = []
    for n in names:
        try:
            out.append(pytest.param(example_robot_urdf(n), id=n.split("/")[-1]))
        except CBKitError:
            continue
    return out


@pytest.mark.parametrize("path", _arms())
def test_public_urdfs_round_trip_through_mjcf(path):
    """URDF -> cbkit -> MJCF -> MuJoCo: example-robot-data models (mimic joints too),
    fixed and floating, to 1e-12 against cbkit."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)
        try:
            robot = cbkit.load_robot(path)
        except CBKitError as exc:
            pytest.skip(f"cbkit refuses it: {exc.one_line()[:100]}")
        floating = cbkit.load_robot(path, floating=True)
    for r in (robot, floating):
        try:
            text = to_mjcf(r)
            mujoco_model(text, text=True)
        except Exception as exc:  # noqa: BLE001
            pytest.skip(f"MuJoCo refuses the MJCF of it: {' '.join(str(exc).split())[:120]}")
        assert _round_trip_error(r) < TOL


def _outside() -> list:
    from .outside_models import outside_urdf_files

    return [pytest.param(p, id=f"{p.parent.name}/{p.name}") for p in outside_urdf_files()]


#: what MuJoCo refuses in an inertia as given (to_mjcf alters none): a moving body without mass or
#: rotational inertia, an inertia not positive definite, principal moments against the triangle inequality
MUJOCO_INERTIA_REFUSALS = ("mass and inertia of moving bodies must be larger than mjMINVAL",
                           "inertia must have positive eigenvalues", "inertia must satisfy A + B >= C")


@pytest.mark.parametrize("path", _outside())
def test_every_public_urdf_round_trips_or_mujoco_names_the_inertia_it_refuses(path, tmp_path):
    """Every example-robot-data and pybullet_data URDF with a movable joint (cbkit reads 103
    of 109): its MJCF compiles to cbkit's dynamics to 1e-12 (88 files, measured 4.3e-15),
    or MuJoCo refuses an inertia as given (15: massless moving links, inertias that are
    not positive definite or break the triangle inequality) and write_mjcf writes nothing."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)
        try:
            robot = cbkit.load_robot(path)
        except CBKitError as exc:
            pytest.skip(f"cbkit refuses it: {exc.one_line()[:100]}")
    try:
        mujoco_model(to_mjcf(robot), text=True)
    except ValueError as exc:
        assert any(r in str(exc) for r in MUJOCO_INERTIA_REFUSALS), str(exc)
        with pytest.raises(MJCFExportError, match="MuJoCo refuses the MJCF written"):
            write_mjcf(robot, tmp_path / "out.xml")
        assert not (tmp_path / "out.xml").exists()
        return
    assert _round_trip_error(robot, seed=13) < TOL


@pytest.mark.skipif(GYMNASIUM is None, reason="gymnasium is not installed")
@pytest.mark.parametrize("name", ["ant.xml", "humanoid.xml", "hopper.xml", "pusher.xml", "walker2d.xml",
                                  "half_cheetah.xml", "reacher.xml", "swimmer.xml"])
def test_mjcf_out_of_an_mjcf_model_compiles_to_the_same_dynamics(name):
    """MJCF -> cbkit -> MJCF: the written model equals cbkit's robot, and so the original
    file's MuJoCo dynamics (both against the same states) to 1e-12."""
    robot = _read(GYMNASIUM / name)
    assert _round_trip_error(robot, seed=11) < TOL
    again = from_mjcf_text(to_mjcf(robot))
    m, d = mujoco_model(GYMNASIUM / name)
    assert again.variable_names == robot.variable_names
    assert _against_mujoco(again, m, d, seed=12) < TOL


def from_mjcf_text(text: str) -> cbkit.Robot:
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "again.xml"
        path.write_text(text)
        return _read(path)


def test_write_mjcf_is_complete_or_absent(tmp_path):
    robot = cbkit.load_robot("unimate_2000")
    path = write_mjcf(robot, tmp_path / "u.xml")
    assert path.read_text().startswith("<!-- written by cbkit")
    write_mjcf(robot, path)  # cbkit's own file: replaced
    mine = tmp_path / "mine.xml"
    mine.write_text("<mujoco/>")
    with pytest.raises(MJCFExportError, match="exists and was not written by cbkit"):
        write_mjcf(robot, mine)
    assert mine.read_text() == "<mujoco/>"
    link = tmp_path / "link.xml"
    link.symlink_to(path)
    with pytest.raises(MJCFExportError, match="symbolic link"):
        write_mjcf(robot, link)
    # a model MuJoCo refuses (a massless link moving two others) is never written
    from cbkit.model import Joint, JointType, Link, Robot

    bad = Robot(name="bad", joints=(Joint(JointType.R), Joint(JointType.R, parent=0, h=0.1),
                                    Joint(JointType.R, parent=0, r=0.1)),
                links=(Link(mass=0.0), Link(mass=1.0, inertia=(1, 1, 1, 0, 0, 0)),
                       Link(mass=1.0, inertia=(1, 1, 1, 0, 0, 0))))
    with pytest.raises(MJCFExportError, match="MuJoCo refuses the MJCF written: .*mjMINVAL"):
        write_mjcf(bad, tmp_path / "bad.xml")
    assert not (tmp_path / "bad.xml").exists()


def test_export_format_mjcf_writes_a_file_that_loads_back(tmp_path):
    out = tmp_path / "t3.xml"
    run = subprocess.run([sys.executable, "-m", "cbkit", "export", "cincinnati_t3", "--format", "mjcf", "-o", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    robot, back = cbkit.load_robot("cincinnati_t3"), _read(out)
    for q, qd, qdd in seeded_states(robot, 3, 9):
        assert np.abs(cbkit.rnea(robot, q, qd, qdd) - cbkit.rnea(back, q, qd, qdd)).max() < 1e-11
    stdout = subprocess.run([sys.executable, "-m", "cbkit", "export", "cincinnati_t3", "--format", "mjcf", "-o", "-"],
                            capture_output=True, text=True, timeout=120)
    assert stdout.returncode == 0 and stdout.stdout.lstrip().startswith("<mujoco")
