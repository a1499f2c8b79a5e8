"""The engines on an MJCF file (validation/engines/mjcf_model.py and each adapter's MJCF
path): MuJoCo's own compiler, Pinocchio's and Drake's MJCF parsers against cbkit's
reading (MuJoCo's compiler), the armature normalisation, and each reader's known
difference named as a cause of what it moves, checked against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cbkit.errors import EngineError
from cbkit.validation.compare import AGREE, DISAGREE, NOT_COMPARED, compare_urdf
from cbkit.validation.engines import available_engines, load_engine, read_model

ENGINES = ("pinocchio", "mujoco", "drake")
pytestmark = pytest.mark.skipif(not set(ENGINES) <= set(available_engines()),
                                reason="needs MuJoCo and Drake (the engines extra)")

_INERTIAL = '<inertial pos="0 0 -0.5" mass="{m}" diaginertia="0.1 0.2 0.3"/>'


def _file(tmp_path, body: str, name: str = "m", extra: str = "") -> str:
    path = tmp_path / f"{name}.xml"
    path.write_text(f'<mujoco model="{name}"><compiler angle="radian"/>{extra}<worldbody>{body}</worldbody></mujoco>')
    return str(path)


def _gym(name: str):
    pytest.importorskip("gymnasium", reason="Gymnasium ships the MJCF models")
    from cbkit.converters.shipped_models import mjcf_model_files

    paths = [p for source, p in mjcf_model_files() if source == "gymnasium" and p.name == name]
    if not paths:
        pytest.skip(f"Gymnasium has no {name} here")
    return paths[0]


def _causes(c, a: str, b: str) -> set:
    return {f.element for d in c.disagreements if {d.a, d.b} == {a, b} for f in d.causes}


@pytest.mark.parametrize("name", ["hopper.xml", "walker2d.xml", "ant.xml"])
def test_gymnasium_models_agree_in_cbkit_mujoco_pinocchio_and_drake(name):
    """Three Gymnasium models (a planar fixed one, one with unnamed bodies floating on a
    free joint) read by three independent MJCF parsers agree with cbkit to 1e-12 on
    every quantity, frames of every body included (the unnamed ones found by index in
    MuJoCo and by Pinocchio's own name)."""
    c = compare_urdf(_gym(name), engines=ENGINES, states=4)
    assert c.verdict == AGREE, (c.refused, [(d.a, d.b, d.quantity, d.error) for d in c.disagreements])
    assert set(c.parties) == {"cbkit", *ENGINES}
    worst = max(e for pair in c.errors.values() for e, _ in pair.values())
    assert worst < 1e-12, c.errors
    assert c.floating == (name == "ant.xml")
    assert {f.element for f in c.findings} >= {"mjcf_reader", "armature", "pybullet_mjcf"}


def test_armature_is_zeroed_in_every_engine_and_mujoco_recomputes_its_constants(tmp_path):
    """cbkit's reading has no armature; every engine's M is cbkit's (armature 0.5 on a
    hinge zeroed); kept, MuJoCo's, Pinocchio's and Drake's M carry it on the diagonal
    (cbkit's M + 0.5; Drake only on a joint with an actuator: here none), and MuJoCo's constants derived from it (dof_invweight0) are those
    of the same file written without armature (mj_setConst after zeroing)."""
    import mujoco

    body = ('<body name="a" pos="0 0 1"><joint name="j" type="hinge" axis="0 1 0" armature="{a}"/>' + _INERTIAL.format(m=2)
            + '<body name="b" pos="0 0 -1"><joint name="k" type="slide" axis="1 0 0"/>' + _INERTIAL.format(m=1)
            + "</body></body>")
    path = _file(tmp_path, body.format(a=0.5))
    c = compare_urdf(path, engines=ENGINES, states=3)
    assert c.verdict == AGREE, [(d.a, d.b, d.quantity, d.error) for d in c.disagreements]
    model = read_model(path)
    assert model.armature == {"j": 0.5}
    q = np.array([[0.3, 0.1]])
    from cbkit.converters.mjcf import from_mjcf
    from cbkit.rigid_body import all_terms

    from cbkit.errors import CBKitWarning

    with pytest.warns(CBKitWarning, match="armature on 1 joint"):  # cbkit's reader says it leaves it out
        robot = from_mjcf(path)
    M = all_terms(robot, q, np.zeros_like(q), np.zeros_like(q), frames=["b"], frame="b").mass_matrix[0]
    for name in ENGINES:
        kept = load_engine(name, model, 9.81, keep_joint_dynamics=True, precheck=False).mass_matrix(q)[0]
        # Drake's parser makes armature the rotor inertia of the joint's actuator: here there is none
        assert kept[0, 0] - M[0, 0] == pytest.approx(0.0 if name == "drake" else 0.5, abs=1e-12), name
        assert np.allclose(np.delete(kept.ravel(), 0), np.delete(M.ravel(), 0), atol=1e-12), name
    engine = load_engine("mujoco", model, 9.81, precheck=False)
    plain = mujoco.MjModel.from_xml_path(_file(tmp_path, body.format(a=0), name="plain"))
    assert engine.mm.dof_armature.max() == 0.0
    assert np.allclose(engine.mm.dof_invweight0, plain.dof_invweight0, rtol=1e-12)
    assert not np.allclose(mujoco.MjModel.from_xml_path(path).dof_invweight0, plain.dof_invweight0, rtol=1e-6)


def test_drake_turns_a_bodys_earlier_joints_about_the_parent_origin_named_drake_joint_order(tmp_path):
    """A body of two hinges at pos 0 0 1: its child at q = (0.5, 0) is at
    (0, sin 0.5, 1 - cos 0.5) in cbkit, MuJoCo and Pinocchio (the first hinge turns about
    the body's anchor); Drake's differs, and every Drake disagreement is named
    ``drake_joint_order``; nobody else disagrees."""
    body = ('<body name="a" pos="0 0 1"><joint name="j1" axis="1 0 0"/><joint name="j2" axis="0 1 0"/>'
            + _INERTIAL.format(m=1) + '<body name="b" pos="0 0 -1">' + _INERTIAL.format(m=1) + "</body></body>")
    path = _file(tmp_path, body)
    model = read_model(path)
    q = np.array([[0.5, 0.0]])
    want = np.array([0.0, math.sin(0.5), 1 - math.cos(0.5)])
    for name in ("pinocchio", "mujoco"):
        assert np.allclose(load_engine(name, model, 9.81).frames(q, ["b"])[0, 0, :3, 3], want, atol=1e-12), name
    drake = load_engine("drake", model, 9.81, precheck=False).frames(q, ["b"])[0, 0, :3, 3]
    assert np.abs(drake - want).max() > 0.1
    from cbkit.converters.mjcf import from_mjcf
    from cbkit.rigid_body import all_terms

    mine = all_terms(from_mjcf(path), q, np.zeros_like(q), np.zeros_like(q), frames=["b"], frame="b").frames
    assert np.allclose(mine[0, 0, :3, 3], want, atol=1e-12)
    c = compare_urdf(path, engines=ENGINES, states=3)
    assert c.verdict == DISAGREE
    assert all("drake" in (d.a, d.b) and "drake_joint_order" in {f.element for f in d.causes} for d in c.disagreements)


def test_pinocchio_welds_a_placed_body_at_the_world_origin_named_pinocchio_world_weld(tmp_path):
    """A jointless body at pos 0 0 1.4 on the world: Pinocchio's frames are 1.4 m lower
    (measured against MuJoCo's, which put the body where the file says), its dynamics the
    same; its FK disagreement alone, named ``pinocchio_world_weld``."""
    body = ('<body name="torso" pos="0 0 1.4">' + _INERTIAL.format(m=3) + '<body name="a" pos="0 0 -0.2">'
            '<joint name="j" axis="0 1 0"/>' + _INERTIAL.format(m=1) + "</body></body>")
    path = _file(tmp_path, body)
    model = read_model(path)
    q = np.array([[0.2]])
    mj = load_engine("mujoco", model, 9.81).frames(q, ["a"])[0, 0]
    pn = load_engine("pinocchio", model, 9.81).frames(q, ["a"])[0, 0]
    assert np.allclose(mj[:3, 3] - pn[:3, 3], [0, 0, 1.4], atol=1e-12) and mj[2, 3] == pytest.approx(1.2, abs=1e-12)
    c = compare_urdf(path, engines=ENGINES, states=3)
    bad = {(d.a, d.b, d.quantity) for d in c.disagreements}
    assert bad and all("pinocchio" in (a, b) and quantity == "FK" for a, b, quantity in bad), bad
    assert all("pinocchio_world_weld" in {f.element for f in d.causes} for d in c.disagreements)


def test_pinocchio_reading_one_tree_of_two_is_refused_naming_the_joints(tmp_path):
    """Two body trees on the world (Gymnasium's reacher has its target beside the arm):
    Pinocchio's parser reads the first only, so it is not a party ("no joint 'k'"), never
    a silently missing coordinate; the others agree."""
    body = ('<body name="a"><joint name="j" axis="0 1 0"/>' + _INERTIAL.format(m=1) + "</body>"
            '<body name="t" pos="1 0 0"><joint name="k" type="slide" axis="1 0 0"/>' + _INERTIAL.format(m=1) + "</body>")
    path = _file(tmp_path, body)
    with pytest.raises(EngineError, match="no joint 'k'.*first body tree"):
        load_engine("pinocchio", read_model(path), 9.81)
    c = compare_urdf(path, engines=ENGINES, states=3)
    assert c.verdict == NOT_COMPARED and "pinocchio" in c.refused and set(c.parties) == {"cbkit", "mujoco", "drake"}
    assert not c.disagreements


def test_settotalmass_is_named_with_both_masses(tmp_path):
    """``<compiler settotalmass="5">``: MuJoCo (and cbkit) scale the masses to 5 kg,
    Pinocchio's and Drake's parsers keep the file's 2 kg: each disagreement of theirs with
    cbkit is named ``mjcf_mass``, whose detail gives both totals and the attribute."""
    body = ('<body name="a"><joint name="j" axis="0 1 0"/>' + _INERTIAL.format(m=1)
            + '<body name="b" pos="0 0 -1"><joint name="k" axis="0 1 0"/>' + _INERTIAL.format(m=1) + "</body></body>")
    path = _file(tmp_path, body, extra='<compiler settotalmass="5"/>')
    c = compare_urdf(path, engines=ENGINES, states=3)
    masses = [f for f in c.findings if f.element == "mjcf_mass"]
    assert {f.where for f in masses} == {"pinocchio", "drake"}
    assert all("2 kg" in f.detail and "5 kg" in f.detail and 'settotalmass="5"' in f.detail for f in masses)
    assert c.disagreements and all(_causes(c, d.a, d.b) >= {"mjcf_mass"} for d in c.disagreements)
    assert not [d for d in c.disagreements if {d.a, d.b} in ({"cbkit", "mujoco"}, {"pinocchio", "drake"})]


def test_pybullet_is_refused_with_its_reason_and_an_mjcf_floats_as_its_file_says(tmp_path):
    """PyBullet named explicitly: refused with the reason (no MJCF path), the verdict not
    compared; by default it is no party and the diagnosis says why. ``--floating`` on a
    file whose root has no free joint: refused, naming the file; a base or tip: refused."""
    body = '<body name="a"><joint name="j" axis="0 1 0"/>' + _INERTIAL.format(m=1) + "</body>"
    path = _file(tmp_path, body)
    if "pybullet" in available_engines():
        c = compare_urdf(path, engines=("mujoco", "pybullet"), states=2)
        assert c.verdict == NOT_COMPARED and "loadMJCF" in c.refused["pybullet"]
    c = compare_urdf(path, states=2)
    assert "pybullet" not in c.parties and "pybullet_mjcf" in {f.element for f in c.findings}
    with pytest.raises(EngineError, match="m.xml: --floating: the file gives its root no free joint"):
        compare_urdf(path, engines=ENGINES, floating=True)
    with pytest.raises(EngineError, match="compared whole"):
        compare_urdf(path, engines=ENGINES, tip_link="a")


def test_a_hostile_mjcf_is_refused_in_one_line_before_any_engine_reads_it(tmp_path):
    """A NaN mass (MuJoCo would replace it with a density mass and merely warn), an
    ``<include>`` out of the model's folder, a URDF named ``.xml``: each an EngineError
    naming the file, raised by the engines' reader before an engine sees the file."""
    nan = _file(tmp_path, '<body name="a"><joint name="j"/><inertial pos="0 0 0" mass="nan" diaginertia="1 1 1"/></body>',
                name="nan")
    (tmp_path / "outside.xml").write_text("<mujoco/>")
    sub = tmp_path / "sub"
    sub.mkdir()
    escape = sub / "escape.xml"
    escape.write_text('<mujoco model="e"><include file="../outside.xml"/><worldbody/></mujoco>')
    urdf = tmp_path / "robot.xml"
    urdf.write_text('<robot name="r"><link name="a"/></robot>')
    for path, why in ((nan, "nan"), (escape, "outside"), (urdf, "<mujoco>")):
        with pytest.raises(EngineError, match=str(path).replace(".", r"\.")) as err:
            compare_urdf(path, engines=ENGINES, states=2)
        assert why in str(err.value) and "\n" not in str(err.value), str(err.value)
