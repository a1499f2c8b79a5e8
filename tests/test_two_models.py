"""``cbkit compare A B`` (issue 35, item 5): two descriptions of one robot compared by their
physics, every difference located to the link or joint and the parameter that causes it.

References: the same file twice and a C-B robot against its own URDF export (the same
robot: agree); hand-edited URDF copies with one known change each (found, named, and its
dynamic effect equal to Pinocchio's on the two files); MuJoCo's own conversion of public
URDFs (``mj_saveLastXML``: fused static bodies and 6-digit printing are named, a 1 % mass
change on one link is found beside them)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from lxml import etree

import cbkit
from cbkit.converters import urdf as urdf_io
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.errors import InputError
from cbkit.validation import two_models
from cbkit.validation.compare import AGREE, DISAGREE, NOT_COMPARED
from cbkit.validation.suite import scaled_error
from cbkit.validation.two_models import compare_loaded, compare_models, read_map, two_models_markdown

from tests.helpers import cli

UR5 = "ur_description/urdf/ur5_robot.urdf"


def _ur5() -> Path:
    return example_robot_urdf(UR5)


def _edited(tmp_path, name: str, edit, source: Path | None = None) -> Path:
    """A copy of ``source`` (the UR5) with ``edit(root)`` applied."""
    root = etree.fromstring((source or _ur5()).read_bytes())
    edit(root)
    path = tmp_path / f"{name}.urdf"
    path.write_bytes(etree.tostring(root))
    return path


def _el(root, tag: str, name: str):
    found = root.find(f"{tag}[@name='{name}']")
    assert found is not None, name
    return found


def _only(t, parameter: str):
    """The differences (not roundings) of one parameter."""
    return [d for d in t.differences if d.parameter == parameter and not d.rounding]


# -- the same robot ---------------------------------------------------------------------------------------------------

def test_the_same_file_twice_agrees_exactly_and_exits_0():
    t = compare_models(_ur5(), _ur5(), states=20)
    assert t.verdict == AGREE and t.exit_code == 0 and not t.differences
    assert len(t.pairs) == 6 and all(x == y for x, y in t.pairs)
    assert {q: e[0] for q, e in t.errors.items()} == {"tau": 0.0, "M": 0.0, "g": 0.0, "poses": 0.0}
    assert t.links >= 9  # every URDF link's pose compared
    r = cli(["compare", _ur5(), _ur5(), "--pair", "--states", "5"])
    assert r.returncode == 0 and "agree (the same robot)" in r.stdout.splitlines()[0], r.stdout


@pytest.mark.parametrize("name", ["cincinnati_t3", "unimate_2000", "space_shuttle_rms"])
def test_a_robot_file_against_its_own_urdf_export_is_the_same_robot(tmp_path, name):
    """A C-B file (an S joint on the Unimate: one joint in C-B, a mimic mechanism in URDF)
    and its URDF: the variables match by name, tau, M, g and the link poses agree to
    rounding, and the export's extra frames (cb_frame*, payload) are a named
    normalisation, not a difference."""
    robot = cbkit.load_robot(name)
    path = tmp_path / f"{name}.urdf"
    path.write_text(urdf_io.to_urdf(robot))
    t = compare_models(name, path, states=30, gravity=robot.gravity)  # a URDF says no gravity: given
    assert t.verdict == AGREE, two_models_markdown(t)
    assert [x for x, _ in t.pairs] == list(robot.variable_names)
    assert all(e < 1e-12 for e, *_ in t.errors.values()), t.errors
    assert t.normalisations and all(d.normalisation for d in t.normalisations)
    r = cli(["compare", name, path, "--states", "5", "--gravity", str(robot.gravity)])  # two descriptions, no --pair
    assert r.returncode == 0, r.stdout + r.stderr
    if robot.gravity == 0:  # the URDF at the default 9.81: the gravity is the one difference
        t = compare_models(name, path, states=5)
        assert [(d.where, d.parameter) for d in t.differences] == [("robot", "gravity")] and "g" in t.beyond


# -- hand-edited copies: each change found and named ---------------------------------------------------------------

def _pinocchio_tau_error(a: Path, b: Path, t) -> float:
    """The largest tau error of the two files in Pinocchio at the states compare used:
    the independent reference of the reported dynamic effect."""
    pin = pytest.importorskip("pinocchio")
    ra, rb = cbkit.load_robot(a), cbkit.load_robot(b)
    (q, qd, qdd), _, va, _ = two_models._compared_states(ra, rb, t.pairs, t.states - 1, 0)
    ma, mb = pin.buildModelFromUrdf(str(a)), pin.buildModelFromUrdf(str(b))
    da, db = ma.createData(), mb.createData()
    order = [ma.getJointId(n) for n in ra.variable_names]
    idx = [ma.joints[j].idx_q for j in order]  # cbkit's i-th variable in Pinocchio's q (revolute: nq = nv = 1)
    out_a, out_b = [], []
    for s in range(len(q)):
        x, xd, xdd = (np.zeros(ma.nq) for _ in range(3))
        x[idx], xd[idx], xdd[idx] = q[s], qd[s], qdd[s]
        out_a.append(pin.rnea(ma, da, x, xd, xdd)[idx])
        out_b.append(pin.rnea(mb, db, x, xd, xdd)[idx])
    floor = min(two_models.robot_floors(ra)["tau"], two_models.robot_floors(rb)["tau"])
    return float(scaled_error(np.array(out_b), np.array(out_a), floor)[1].max())


def test_one_percent_more_mass_on_one_link_is_found_named_and_its_effect_is_pinocchio_s(tmp_path):
    def heavier(root):
        m = _el(root, "link", "forearm_link").find("inertial/mass")
        m.set("value", repr(float(m.get("value")) * 1.01))

    b = _edited(tmp_path, "heavier", heavier)
    t = compare_models(_ur5(), b, states=40)
    assert t.verdict == DISAGREE and t.exit_code == 1
    (d,) = t.differences
    assert (d.where, d.parameter) == ("forearm_link", "mass") and not d.rounding
    assert d.a == "2.275 kg" and d.b == f"{2.275 * 1.01:.9g} kg" and d.detail == "+1.000%"
    assert set(t.beyond) == {"tau", "M", "g"} and t.errors["poses"][0] == 0.0  # mass moves no pose
    assert t.errors["tau"][0] == pytest.approx(_pinocchio_tau_error(_ur5(), b, t), rel=1e-9)
    r = cli(["compare", _ur5(), b, "--pair", "--states", "5"])
    assert r.returncode == 1 and "| forearm_link | mass | 2.275 kg |" in r.stdout, r.stdout


def test_a_moved_joint_origin_is_that_joint_s_frame_and_nothing_below_it(tmp_path):
    def moved(root):
        o = _el(root, "joint", "wrist_1_joint").find("origin")
        xyz = [float(v) for v in o.get("xyz").split()]
        o.set("xyz", " ".join(map(repr, (xyz[0], xyz[1], xyz[2] + 0.01))))

    t = compare_models(_ur5(), _edited(tmp_path, "moved", moved), states=20)
    assert t.verdict == DISAGREE
    (d,) = t.differences  # the links below keep their mass properties in their own frames
    assert (d.where, d.parameter) == ("wrist_1_joint", "joint frame")
    assert "wrist_1_link in forearm_link" in d.detail and "moved by 0.01 m" in d.detail
    assert "poses" in t.beyond and t.errors["poses"][3] != "forearm_link"


def test_a_flipped_axis_is_named_flipped(tmp_path):
    t = compare_models(_ur5(), _edited(tmp_path, "flipped",
                                       lambda r: _el(r, "joint", "elbow_joint").find("axis").set("xyz", "0 -1 0")),
                       states=20)
    (d,) = t.differences
    assert (d.where, d.parameter, d.a, d.b) == ("elbow_joint", "axis", "[0, 1, 0]", "[0, -1, 0]")
    assert d.detail.startswith("flipped")
    assert {"tau", "M", "poses"} <= set(t.beyond)


def test_changed_limits_differ_though_the_dynamics_agree(tmp_path):
    t = compare_models(_ur5(), _edited(tmp_path, "limits", lambda r: _el(r, "joint", "shoulder_lift_joint").find(
        "limit").set("lower", "-2.0")), states=20)
    (d,) = t.differences
    assert (d.where, d.parameter) == ("shoulder_lift_joint", "limits")
    assert d.a == "[-360, 360] deg" and d.b == f"[{math.degrees(-2.0):.9g}, 360] deg"
    assert not t.beyond and t.verdict == DISAGREE and t.exit_code == 1  # a parameter differs: not the same robot


def test_a_dropped_fixed_body_with_mass_is_named_on_the_body_it_was_fixed_to(tmp_path):
    def camera(root):
        root.append(etree.fromstring('<joint name="camera_joint" type="fixed"><parent link="wrist_3_link"/>'
                                     '<child link="camera"/><origin xyz="0 0.05 0.02" rpy="0 0 0"/></joint>'))
        root.append(etree.fromstring('<link name="camera"><inertial><origin xyz="0.01 0 0"/><mass value="0.5"/>'
                                     '<inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/>'
                                     '</inertial></link>'))

    t = compare_models(_edited(tmp_path, "camera", camera), _ur5(), states=20)
    found = {(d.where, d.parameter) for d in t.differences}
    assert found == {("wrist_3_link", p) for p in ("mass", "centre of mass", "inertia", "fixed body")}
    (fixed,) = _only(t, "fixed body")
    assert fixed.a == "camera" and "B has no link camera" in fixed.detail
    mass = _only(t, "mass")[0]
    assert mass.a == f"{0.1879 + 0.5:.9g} kg" and mass.b == "0.1879 kg"


def test_a_massless_fixed_body_fused_away_is_a_normalisation(tmp_path):
    """ee_link and tool0 (massless, fixed on wrist_3_link) removed: the same robot."""
    def fuse(root):
        for name in ("ee_link", "tool0"):
            root.remove(_el(root, "link", name))
        for name in ("ee_fixed_joint", "wrist_3_link-tool0_fixed_joint"):
            root.remove(_el(root, "joint", name))

    t = compare_models(_ur5(), _edited(tmp_path, "fused", fuse), states=20)
    assert t.verdict == AGREE, two_models_markdown(t)
    (n,) = [d for d in t.normalisations if "wrist_3_link" in d.detail]
    assert n.normalisation and "ee_link, tool0 on wrist_3_link" in n.detail


# -- hostile inputs -------------------------------------------------------------------------------------------------

def test_a_side_that_cannot_be_read_is_not_compared_in_one_line_naming_the_side(tmp_path):
    bad = tmp_path / "nan.urdf"
    bad.write_bytes(_ur5().read_bytes().replace(b'<mass value="2.275"/>', b'<mass value="nan"/>'))
    for args, side in (([_ur5(), tmp_path / "missing.urdf"], "B"), ([bad, _ur5()], "A"),
                       ([tmp_path / "nothing.toml", _ur5()], "A")):
        t = compare_models(*args)
        assert t.verdict == NOT_COMPARED and t.exit_code == 2 and set(t.refused) == {side}
        r = cli(["compare", *args, "--pair"])
        assert r.returncode == 2 and r.stdout == "", r.stdout
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"cbkit: error: {side} ({args['AB'.index(side)]})"), r.stderr
    assert "nan" in compare_models(bad, _ur5()).refused["A"].lower()


def test_no_joint_in_common_is_not_compared_and_says_how_to_map(tmp_path):
    t = compare_models("cincinnati_t3", _ur5(), states=5)
    assert t.verdict == NOT_COMPARED and not t.pairs and "--map" in t.note and "theta1" in t.note
    r = cli(["compare", "cincinnati_t3", _ur5()])
    assert r.returncode == 2 and "no joint in common" in r.stdout


def test_a_map_matches_joints_named_otherwise_and_a_map_to_nothing_is_refused(tmp_path):
    robot = cbkit.load_robot("cincinnati_t3")
    text = urdf_io.to_urdf(robot)
    for k in range(1, 7):
        text = text.replace(f'"theta{k}"', f'"axis_{k}"')
    path = tmp_path / "renamed.urdf"
    path.write_text(text)
    mapping = {f"theta{k}": f"axis_{k}" for k in range(1, 7)}
    by_structure = compare_models("cincinnati_t3", path, states=10)  # the same tree named otherwise: said in the note
    assert by_structure.structural == tuple(mapping.items()) and "matched by structure" in by_structure.note
    assert by_structure.verdict == AGREE, two_models_markdown(by_structure)
    t = compare_models("cincinnati_t3", path, mapping, states=10)
    assert t.verdict == AGREE and t.pairs == tuple(mapping.items())
    mapfile = tmp_path / "map.txt"
    mapfile.write_text("# A = B\n" + "\n".join(f"{a} = {b}" for a, b in mapping.items()) + "\n")
    assert read_map([str(mapfile)]) == mapping
    assert cli(["compare", "cincinnati_t3", path, "--map", mapfile, "--states", "3"]).returncode == 0
    for bad, what in ((["theta9=axis_1"], "A (cincinnati_t3) has no joint 'theta9'"),
                      (["theta1=axis_9"], "has no joint 'axis_9'; did you mean"),
                      (["theta1=axis_1", "theta1=axis_2"], "mapped twice"), (["theta1"], "neither a=b nor a file")):
        with pytest.raises(InputError, match=None) as err:
            compare_models("cincinnati_t3", path, read_map(bad))
        assert what in err.value.one_line(), err.value.one_line()
        r = cli(["compare", "cincinnati_t3", path, *sum((["--map", x] for x in bad), [])])
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and what in r.stderr, r.stderr


def test_different_dof_names_the_joints_on_one_side_and_compares_the_rest(tmp_path):
    """B with wrist_3_joint fixed: the joint absent from B is named, and wrist_3_link is
    then part of wrist_2_link's body in B (its mass, centre of mass and inertia differ by
    wrist_3_link's); the common five are compared with it held at zero, where both robots
    are the same (within tolerance)."""
    def weld(root):
        j = _el(root, "joint", "wrist_3_joint")
        j.set("type", "fixed")
        for tag in ("axis", "limit", "dynamics"):
            j.remove(j.find(tag))

    t = compare_models(_ur5(), _edited(tmp_path, "welded", weld), states=20)
    assert t.unmatched == (("wrist_3_joint",), ()) and len(t.pairs) == 5
    assert {(d.where, d.parameter) for d in t.differences} == {("wrist_3_joint", "joint"), ("wrist_2_link", "mass"),
                                                                ("wrist_2_link", "centre of mass"),
                                                                ("wrist_2_link", "inertia")}
    (mass,) = _only(t, "mass")
    assert (mass.a, mass.b) == ("1.219 kg", f"{1.219 + 0.1879:.9g} kg")  # wrist_3_link's 0.1879 kg welded on
    assert not t.beyond and t.verdict == DISAGREE and t.exit_code == 1


def test_a_non_finite_answer_is_never_agreement(monkeypatch):
    """Both sides read, but one side's dynamics NaN (a loader that let a NaN through):
    infinite error, DISAGREE, never exit 0."""
    import dataclasses

    robot = cbkit.load_robot("cincinnati_t3")
    other = dataclasses.replace(robot, name="copy")  # the same robot, the side poisoned
    real = two_models.all_terms

    def poisoned(r, q, qd, qdd):
        t = real(r, q, qd, qdd)
        if r.name != "copy":
            return t
        tau = np.array(t.tau)
        tau[3, 0] = np.nan
        return SimpleNamespace(tau=tau, mass_matrix=t.mass_matrix, gravity=t.gravity)

    monkeypatch.setattr(two_models, "all_terms", poisoned)
    assert compare_loaded(robot, other, states=10).verdict == DISAGREE
    t = compare_loaded(robot, other, states=10)
    assert t.errors["tau"][0] == math.inf and "tau" in t.beyond and t.verdict == DISAGREE and t.exit_code == 1


def test_engine_options_are_refused_with_two_descriptions_and_the_report_is_written(tmp_path):
    r = cli(["compare", "cincinnati_t3", _ur5(), "--engines", "mujoco"])
    assert r.returncode == 2 and "--engines" in r.stderr and "two descriptions" in r.stderr
    out = tmp_path / "rep"
    r = cli(["compare", _ur5(), _ur5(), "--pair", "--states", "3", "--report", out])
    assert r.returncode == 0
    data = json.loads((out / "compare.json").read_text())
    assert data["verdict"] == AGREE and len(data["pairs"]) == 6 and data["errors"]["tau"]["error"] == 0.0
    assert (out / "compare.md").read_text().startswith("# ")


def test_two_urdfs_without_pair_stay_two_models_against_the_engines(tmp_path):
    """The existing meaning of ``compare a.urdf b.urdf``: a summary table of two files."""
    r = cli(["compare", _ur5(), _ur5(), "--engines", "pinocchio", "--states", "2", "--no-progress"])
    assert r.returncode == 0 and r.stdout.startswith("# cbkit compare: 2 of 2 files agree"), r.stdout[:300]


# -- MuJoCo's own conversion of public URDFs -------------------------------------------------------------------------

#: ten example-robot-data URDFs MuJoCo converts (Romeo with balanceinertia, as MuJoCo's message asks: two of its
#: inertias break the triangle inequality)
CONVERTED = ("ur_description/urdf/ur5_robot.urdf", "ur_description/urdf/ur10_robot.urdf",
             "panda_description/urdf/panda.urdf", "kinova.urdf", "z1_description/urdf/z1.urdf",
             "xarm_description/urdf/xarm7.urdf", "solo12.urdf", "baxter_description/urdf/baxter.urdf",
             "talos_left_arm.urdf", "romeo_description/urdf/romeo_small.urdf")


def mujoco_conversion(urdf: Path, folder: Path) -> tuple[Path, Path]:
    """``(urdf, xml)``: the URDF without its meshes (MuJoCo would look for them) and the
    MJCF MuJoCo compiled from it, saved by ``mj_saveLastXML``; with ``balanceinertia``
    only where MuJoCo refuses the file and asks for it."""
    mujoco = pytest.importorskip("mujoco")
    root = etree.fromstring(urdf.read_bytes())
    for el in list(root.iter("visual", "collision")):
        el.getparent().remove(el)
    src = folder / (urdf.stem + ".urdf")
    src.write_bytes(etree.tostring(root))
    try:
        model = mujoco.MjModel.from_xml_path(str(src))
    except ValueError as exc:
        if "balanceinertia" not in str(exc):
            raise
        root.insert(0, etree.fromstring('<mujoco><compiler balanceinertia="true"/></mujoco>'))
        src.write_bytes(etree.tostring(root))
        model = mujoco.MjModel.from_xml_path(str(src))
    xml = folder / (urdf.stem + ".xml")
    mujoco.mj_saveLastXML(str(xml), model)
    return src, xml


def _mjcf_loader_reason() -> str | None:
    from cbkit.converters import models

    try:
        models.load_model  # noqa: B018
        from cbkit.converters.mjcf import is_mjcf  # noqa: F401
    except ImportError:
        return "cbkit.converters.mjcf (the MJCF loader of issue 35, item 2) is not there yet"
    import inspect

    if "mjcf" not in inspect.getsource(models):
        return "load_model does not read .xml yet (the MJCF loader of issue 35, item 2)"
    return None


needs_mjcf = pytest.mark.skipif(_mjcf_loader_reason() is not None, reason=str(_mjcf_loader_reason()))


@needs_mjcf
@pytest.mark.parametrize("name", CONVERTED)
def test_mujoco_s_own_conversion_differs_only_by_named_roundings_and_normalisations(tmp_path, name):
    """Every difference on MuJoCo's conversion is located and named: the 6-digit printing of
    mj_saveLastXML (roundings), static bodies fused into the world or into their moving
    parent, and balanced inertias; none is unexplained."""
    src, xml = mujoco_conversion(example_robot_urdf(name), tmp_path)
    t = compare_models(src, xml, states=20)
    assert not t.refused and not any(t.unmatched), two_models_markdown(t)
    assert not t.unexplained
    for d in t.differences:
        assert d.rounding or "balanceinertia" in d.detail or "lower = upper" in d.detail, d
    assert all(err < 1e-5 for err, *_ in t.errors.values()) or any("balanceinertia" in d.detail
                                                                        for d in t.differences), t.errors
    assert any(d.parameter == "fixed body" for d in t.normalisations)  # the fused static root, at least
    balanced = sorted(d.where for d in t.differences if "balanceinertia" in d.detail)
    assert balanced == (["RElbowYawLink", "RShoulderYawLink"] if "romeo" in name else []), balanced


@needs_mjcf
@pytest.mark.parametrize("name", CONVERTED[:4])
def test_a_one_percent_change_in_mujoco_s_conversion_is_found_beside_the_roundings(tmp_path, name):
    src, xml = mujoco_conversion(example_robot_urdf(name), tmp_path)
    root = etree.fromstring(xml.read_bytes())
    bodies = [b for b in root.iter("body") if b.find("joint") is not None and b.find("inertial") is not None]
    body = bodies[len(bodies) // 2]
    inertial = body.find("inertial")
    inertial.set("mass", repr(float(inertial.get("mass")) * 1.01))
    xml.write_bytes(etree.tostring(root))
    t = compare_models(src, xml, states=20)
    real = [d for d in t.differences if not d.rounding]
    assert [(d.where, d.parameter) for d in real] == [(body.get("name"), "mass")], two_models_markdown(t)
    assert real[0].detail == "+1.000%"


def test_absurd_states_are_refused_before_anything_is_allocated(tmp_path):
    path = tmp_path / "t3.urdf"
    path.write_text(urdf_io.to_urdf(cbkit.load_robot("cincinnati_t3")))
    r = cli(["compare", "cincinnati_t3", path, "--states", "100000000"])
    assert r.returncode == 2 and r.stdout == "" and "--states = 100,000,000 needs" in r.stderr, r.stderr
    with pytest.raises(InputError, match="at most"):
        compare_models("cincinnati_t3", path, states=10**8)


def _rz(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _rpy_matrix(r, p, y) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return (np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
            @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]]))


def _rpy(R: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in (math.atan2(R[2, 1], R[2, 2]), -math.asin(R[2, 0]),
                                              math.atan2(R[1, 0], R[0, 0])))


def test_a_link_frame_placed_elsewhere_on_the_same_body_is_that_frame_not_its_joint_axis_or_mass(tmp_path):
    """forearm_link's frame turned by 0.5 rad about its z, with its axis, inertial and child
    joint written in the turned frame: the same body (tau and M agree), the frame named
    forearm_link elsewhere (its pose differs): one `frame` line, no axis, mass or joint line."""
    Rt = _rz(-0.5)  # old frame -> new frame components

    def turn(root):
        elbow = _el(root, "joint", "elbow_joint")
        elbow.find("origin").set("rpy", "0 0 0.5")
        elbow.find("axis").set("xyz", " ".join(repr(float(v)) for v in Rt @ [0, 1, 0]))
        inertial = _el(root, "link", "forearm_link").find("inertial/origin")
        com = [float(v) for v in inertial.get("xyz").split()]
        inertial.set("xyz", " ".join(repr(float(v)) for v in Rt @ com))
        inertial.set("rpy", _rpy(Rt @ _rpy_matrix(*map(float, (inertial.get("rpy") or "0 0 0").split()))))
        child = _el(root, "joint", "wrist_1_joint").find("origin")
        child.set("xyz", " ".join(repr(float(v)) for v in Rt @ [float(v) for v in child.get("xyz").split()]))
        child.set("rpy", _rpy(Rt @ _rpy_matrix(*map(float, child.get("rpy").split()))))

    t = compare_models(_ur5(), _edited(tmp_path, "turned", turn), states=20)
    assert t.beyond == ["poses"] and t.errors["poses"][3] == "forearm_link", t.errors
    assert len(t.differences) == 1, [(d.where, d.parameter, d.a, d.b, d.detail) for d in t.differences]
    (d,) = t.differences
    assert (d.where, d.parameter) == ("forearm_link", "frame") and "turned by 28.6 deg" in d.detail, d


def test_an_sdf_beside_its_urdf_floats_where_its_file_does_and_its_differences_are_named():
    """pybullet_data's KUKA iiwa, model.urdf and model.sdf (the SDF's base is free: --floating
    frees the URDF's, the SDF floats as its file says): 7 joints matched; the base link's
    mass (0 kg in the URDF, 1 kg in the SDF) found and named; the SDF's 5-digit limits are
    roundings."""
    pytest.importorskip("pydrake", reason="SDFormat is read with Drake's parser")
    data = pytest.importorskip("pybullet_data")
    folder = Path(data.getDataPath()) / "kuka_iiwa"
    t = compare_models(folder / "model.urdf", folder / "model.sdf", states=10, floating=True)
    assert not t.refused and len(t.pairs) == 7 and not any(t.unmatched), t.note
    real = [(d.where, d.parameter, d.a, d.b) for d in t.differences if not d.rounding]
    assert ("lbr_iiwa_link_0", "mass", "0 kg", "1 kg") in real, real
    assert {d.parameter for d in t.differences if d.rounding} >= {"limits"}
    assert compare_models(folder / "model.urdf", folder / "model.sdf", states=3).note.startswith(
        "A has a fixed base and B floats")


# -- joints named otherwise: matched by structure ---------------------------------------------------------------------

def _pushers() -> tuple[Path, Path]:
    data = pytest.importorskip("pybullet_data")
    gym = pytest.importorskip("gymnasium", reason="Gymnasium ships the other pusher")
    return (Path(data.getDataPath()) / "mjcf" / "pusher.xml",
            Path(gym.__file__).parent / "envs" / "mujoco" / "assets" / "pusher.xml")


def test_pybullet_datas_pusher_and_gymnasiums_are_one_robot_matched_by_structure():
    """The two pushers name every joint otherwise (``shoulder_pan_joint`` and
    ``r_shoulder_pan_joint``; the object's slides ``object_x, object_y`` and ``obj_slidey,
    obj_slidex``, in the other order) and every body but the object: matched by structure,
    the 11 joints pair up (the object's x slide with the other's x slide, whatever their
    order in the file) and the two agree, as MuJoCo says of the two files; the note says
    how they were matched. Before, no joint was in common (not compared), and with the
    names mapped by hand the object's and target's bodies were reported as moved by 0.53
    and 0.56 m (the body split at the other joint: a false DISAGREE)."""
    import mujoco

    a, b = _pushers()
    t = compare_models(a, b, states=20)
    assert t.verdict == AGREE and not any(t.unmatched), two_models_markdown(t)
    assert dict(t.structural) == {"shoulder_pan_joint": "r_shoulder_pan_joint",
                                  "shoulder_lift_joint": "r_shoulder_lift_joint",
                                  "upper_arm_roll_joint": "r_upper_arm_roll_joint",
                                  "elbow_flex_joint": "r_elbow_flex_joint", "forearm_roll_joint": "r_forearm_roll_joint",
                                  "wrist_flex_joint": "r_wrist_flex_joint", "wrist_roll_joint": "r_wrist_roll_joint",
                                  "object_x": "obj_slidex", "object_y": "obj_slidey", "target_x": "goal_slidex",
                                  "target_y": "goal_slidey"}
    assert "11 joint(s) named otherwise matched by structure" in two_models_markdown(t)
    # the independent reference: MuJoCo's own mass matrices of the two files, joints paired as above
    ma, mb = mujoco.MjModel.from_xml_path(str(a)), mujoco.MjModel.from_xml_path(str(b))
    da, db = mujoco.MjData(ma), mujoco.MjData(mb)
    rng = np.random.default_rng(7)
    adr = lambda m, n: m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]  # noqa: E731
    order = [(adr(ma, x), adr(mb, y)) for x, y in t.structural]
    for _ in range(3):
        q = rng.uniform(-1, 1, len(order))
        for k, (ia, ib) in enumerate(order):
            da.qpos[ia], db.qpos[ib] = q[k], q[k]
        mujoco.mj_forward(ma, da)
        mujoco.mj_forward(mb, db)
        Ma, Mb = np.zeros((ma.nv, ma.nv)), np.zeros((mb.nv, mb.nv))
        mujoco.mj_fullM(ma, da, Ma)  # MuJoCo 4: (model, data, dst)
        mujoco.mj_fullM(mb, db, Mb)
        ia, ib = [x for x, _ in order], [y for _, y in order]
        Ma, Mb = Ma - np.diag(ma.dof_armature), Mb - np.diag(mb.dof_armature)  # armature is no C-B parameter
        assert np.abs(Ma[np.ix_(ia, ia)] - Mb[np.ix_(ib, ib)]).max() < 1e-12


def test_a_changed_body_is_still_found_when_joints_are_matched_by_structure(tmp_path):
    """Matching by structure hides nothing: Gymnasium's pusher with a 1 kg object against a
    copy whose joints are all renamed, the object's two slides listed in the other order and
    its geoms 1 % denser: the 11 joints pair up by structure and the mass difference is
    named on the object's body (both slides' body, in either order) with both values; a
    copy whose first joint turns about another axis pairs no joints that way (the tree is
    not the same: the joints stay unmatched, not guessed)."""
    _, b = _pushers()

    def copy(name: str, density: float, rename: bool, turn: bool = False) -> Path:
        root = etree.fromstring(b.read_bytes())
        body = root.find(".//body[@name='object']")
        for geom in body.findall("geom"):
            geom.set("density", repr(density))
        if rename:
            for joint in root.iter("joint"):
                if joint.get("name"):
                    joint.set("name", "other_" + joint.get("name"))
            for motor in root.iter("motor"):  # the actuators name the joints they drive
                motor.set("joint", "other_" + motor.get("joint"))
            y, x = body.findall("joint")
            body.remove(y)
            body.append(y)  # the x slide first now
        if turn:
            root.find(".//joint[@name='other_r_shoulder_pan_joint']").set("axis", "0 1 0")
        path = tmp_path / f"{name}.xml"
        path.write_bytes(etree.tostring(root))
        return path

    a = copy("pusher_1kg", 1000.0, False)
    t = compare_models(a, copy("pusher_renamed_heavier", 1010.0, True), states=10)
    assert len(t.structural) == 11 and ("obj_slidex", "other_obj_slidex") in t.structural, t.note
    masses = _only(t, "mass")
    assert t.verdict == DISAGREE and len(masses) == 1 and masses[0].where.startswith("object"), two_models_markdown(t)
    assert masses[0].detail == "+1.000%", masses[0]
    assert compare_models(a, copy("pusher_renamed", 1000.0, True), states=5).verdict == AGREE
    t = compare_models(a, copy("pusher_turned", 1000.0, True, turn=True), states=3)
    assert not t.structural and t.verdict == NOT_COMPARED and "no joint in common" in t.note, t.note
