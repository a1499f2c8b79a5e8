"""MJCF loop closures in (cbkit.converters.mjcf: ``<equality>`` connect and weld as
``Robot.loops``, ``<actuator>`` as ``Robot.actuated``), held to three references on
mechanisms written here by hand (not by cbkit): MuJoCo's own constraint residual
(``efc_pos``) at arbitrary poses, MuJoCo's soft constrained dynamics of the same file
(within ``validation/loops_check.py``'s softness bound, shrinking as it is stiffened),
and Pinocchio's rigid ``constraintDynamics``, both on Pinocchio's own reading of the same
MJCF (``buildModelAndLegacyConstraintsFromMJCF``) and on loops_check's model of the
imported mechanism."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import cbkit
from cbkit import loops as L
from cbkit.errors import CBKitError, CBKitWarning

mujoco = pytest.importorskip("mujoco", reason="MJCF is read with MuJoCo's compiler (the engines extra)")

from cbkit.converters.mjcf import MJCFImportError, from_mjcf  # noqa: E402

#: a planar four-bar in the x-z plane: crank and coupler in series, the rocker on the
#: ground 0.5 m away, the coupler's tip pinned to the rocker by a body connect (MuJoCo's
#: compiler puts the anchor's point on the rocker where it is at qpos0)
FOUR_BAR = """<mujoco model="four_bar">
  <compiler angle="radian"/>
  <worldbody>
   <body name="ground" pos="0 0 0.1">
    <body name="crank">
      <joint name="crank" axis="0 1 0"/>
      <inertial pos="0.1 0 0" mass="0.5" diaginertia="0.001 0.002 0.002"/>
      <body name="coupler" pos="0.2 0 0">
        <joint name="coupler" axis="0 1 0"/>
        <inertial pos="0.2 0 0.05" mass="0.8" fullinertia="0.002 0.01 0.011 0.0001 -0.0002 0.0003"/>
        <site name="tip" pos="0.4 0 0.25"/>
      </body>
    </body>
    <body name="rocker" pos="0.5 0 0">
      <joint name="rocker" axis="0 1 0"/>
      <inertial pos="-0.05 0 0.15" mass="0.6" diaginertia="0.004 0.005 0.001"/>
      <site name="eye" pos="0.1 0 0.25"/>
    </body>
   </body>
  </worldbody>
  <equality>
    EQUALITY
  </equality>
  ACTUATOR
</mujoco>
"""
PIN = '<connect name="pin" body1="coupler" body2="rocker" anchor="0.4 0 0.25"/>'
MOTOR = '<actuator><motor name="drive" joint="crank"/></actuator>'

#: a spatial mechanism: a 3-hinge arm and a 3-hinge + slide arm on one ground, their
#: ends welded (7 rates, 6 equations: one degree of freedom), oblique axes and full inertias
SPATIAL = """<mujoco model="spatial_weld">
  <compiler angle="radian"/>
  <worldbody>
   <body name="ground">
    <body name="a1" pos="0 0 0.1">
      <joint name="a1" axis="0 0 1"/>
      <inertial pos="0.05 0.01 0.1" mass="0.7" fullinertia="0.003 0.004 0.002 0.0002 0.0001 -0.0003"/>
      <body name="a2" pos="0 0 0.2" euler="0.3 0 0">
        <joint name="a2" axis="0 1 0.2"/>
        <inertial pos="0.1 0 0.02" mass="0.5" diaginertia="0.001 0.003 0.003"/>
        <body name="a3" pos="0.3 0 0" euler="0 0.4 0.2">
          <joint name="a3" axis="1 0.1 0"/>
          <inertial pos="0.05 0.02 0" mass="0.3" diaginertia="0.0005 0.0007 0.0009"/>
          <site name="a_end" pos="0.15 0.02 -0.03" euler="0.2 -0.1 0.4"/>
        </body>
      </body>
    </body>
    <body name="b1" pos="0.45 0.1 0.1">
      <joint name="b1" axis="0 0 1"/>
      <inertial pos="0 0.02 0.1" mass="0.6" diaginertia="0.002 0.002 0.001"/>
      <body name="b2" pos="0 0 0.25">
        <joint name="b2" axis="1 0 0"/>
        <joint name="b2s" type="slide" axis="0 0 1"/>
        <inertial pos="0 0.05 0.05" mass="0.4" fullinertia="0.002 0.001 0.002 0.0001 0 0.0002"/>
        <body name="b3" pos="0 0.1 0.1" euler="0 0 0.5">
          <joint name="b3" axis="0 1 0"/>
          <joint name="b4" axis="0 0 1"/>
          <inertial pos="0.02 0 0.03" mass="0.25" diaginertia="0.0004 0.0005 0.0003"/>
          <site name="b_end" pos="0.05 -0.02 0.1"/>
        </body>
      </body>
    </body>
   </body>
  </worldbody>
  <equality>
    EQUALITY
  </equality>
  <actuator><motor joint="a1"/></actuator>
</mujoco>
"""
WELD = '<weld name="glue" body1="a3" body2="b3" anchor="0.05 -0.02 0.1"/>'


def _write(tmp_path: Path, text: str, name: str = "m.xml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _four_bar(tmp_path, equality=PIN, actuator=MOTOR, name="four_bar.xml") -> Path:
    return _write(tmp_path, FOUR_BAR.replace("EQUALITY", equality).replace("ACTUATOR", actuator), name)


def _spatial(tmp_path, equality=WELD, name="spatial.xml") -> Path:
    return _write(tmp_path, SPATIAL.replace("EQUALITY", equality), name)


def _nums(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def _read(path) -> cbkit.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)
        return from_mjcf(path)


def _mj(path):
    m = mujoco.MjModel.from_xml_path(str(path))
    return m, mujoco.MjData(m)


def _columns(robot, m):
    """MuJoCo's qpos and dof addresses of the robot's variables (a fixed base: q is qpos)."""
    iq = [int(m.joint(n).qposadr[0]) for n in robot.variable_names]
    iv = [int(m.joint(n).dofadr[0]) for n in robot.variable_names]
    return iq, iv


# -- what each element becomes ----------------------------------------------------------------

def test_a_connect_is_a_point_loop_and_the_actuators_name_the_actuated_joints(tmp_path):
    path = _four_bar(tmp_path)
    with pytest.warns(CBKitWarning, match=r"actuated \(the joints <actuator> drives\): crank; the other 2 joint"):
        robot = from_mjcf(path)
    assert [(lp.name, lp.type, lp.frames) for lp in robot.loops] == [("pin", "point", ("pin.body1", "pin.body2"))]
    assert robot.actuated == ("crank",) and robot.variable_names == ("crank", "coupler", "rocker")
    dof = L.degrees_of_freedom(robot, robot.home)
    assert (dof.grubler, dof.mobility, dof.redundant) == (0, 1, ("pin.y",))  # planar: the normal row is redundant
    # assembly from the crank alone reaches MuJoCo's closed pose: its residual there is zero too
    q = cbkit.assemble(robot, [0.3])
    m, d = _mj(path)
    iq, _ = _columns(robot, m)
    d.qpos[iq] = q
    mujoco.mj_forward(m, d)
    assert np.abs(d.efc_pos[:3]).max() < 1e-12
    # no actuator: every joint is actuated, and a note says so
    with pytest.warns(CBKitWarning, match=r"every joint actuated \(the joints <actuator> drives: none\)"):
        assert from_mjcf(_four_bar(tmp_path, actuator="", name="bare.xml")).actuated is None


def test_site_connect_and_site_weld_are_the_same_loops_as_the_body_ones(tmp_path):
    """A connect between sites holds the sites' origins, a weld between sites their frames;
    the four-bar by sites is the same mechanism as by bodies (the same closed poses)."""
    body = _read(_four_bar(tmp_path))
    sites = _read(_four_bar(tmp_path, '<connect name="pin" site1="tip" site2="eye"/>', name="sites.xml"))
    q = cbkit.assemble(body, np.linspace(-0.4, 0.4, 9)[:, None])
    assert np.abs(L.closure_residual(sites, q)).max() < 1e-12
    assert np.abs(cbkit.assemble(sites, np.linspace(-0.4, 0.4, 9)[:, None]) - q).max() < 1e-10


#: every form of the two equalities: (equality, mechanism)
FORMS = {
    "connect by bodies": (PIN, "four_bar"),
    "connect by sites": ('<connect name="pin" site1="tip" site2="eye"/>', "four_bar"),
    "connect to the world": ('<connect name="pin" body1="coupler" anchor="0.4 0 0.25"/>', "four_bar"),
    "weld, relpose unset": (WELD, "spatial"),
    "weld, no anchor": ('<weld name="glue" body1="a3" body2="b3"/>', "spatial"),
    "weld, relpose given": ('<weld name="glue" body1="a3" body2="b3" anchor="ANCHOR" relpose="RELPOSE"/>', "spatial"),
    "weld by sites": ('<weld name="glue" site1="a_end" site2="b_end"/>', "spatial"),
    "weld to the world": ('<weld name="glue" body1="a3"/>', "spatial"),
}


def _mujoco_residual_size(m, d) -> tuple[float, float]:
    """MuJoCo's equality residual at its current state: the anchors' distance [m] and the
    rotation angle between the welded frames [rad] (efc_pos holds the vector part of the
    error quaternion, of norm sin(angle / 2))."""
    rows = d.efc_pos[d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY]
    dist = float(np.linalg.norm(rows[:3]))
    angle = 2 * float(np.arcsin(min(1.0, np.linalg.norm(rows[3:6])))) if len(rows) == 6 else 0.0
    return dist, angle


@pytest.mark.parametrize("form", sorted(FORMS))
def test_each_closure_is_zero_exactly_where_mujocos_residual_is(tmp_path, form):
    """At 20 seeded poses that do not close the loop, cbkit's closure residual has the size
    of MuJoCo's own (the anchors' distance, the welded frames' angle) to 1e-12: the frames
    read from eq_data (anchor, relpose, the reference-pose offset the compiler computes
    where they are unset) are those MuJoCo's engine holds together."""
    equality, mechanism = FORMS[form]
    if "RELPOSE" in equality:  # the compiler's offset moved by a few cm and 0.1 rad: closed by the passive joints
        m, _ = _mj(_spatial(tmp_path, name="unset.xml"))
        data = m.eq_data[0]
        turn = np.zeros(4)
        mujoco.mju_mulQuat(turn, data[6:10], np.array([np.cos(0.05), np.sin(0.05), 0.0, 0.0]))
        equality = equality.replace("ANCHOR", _nums((data[0:3] + [0.01, 0.0, 0.02]))).replace(
            "RELPOSE", _nums(([*(data[3:6] + [0.02, -0.01, 0.01]), *turn])))
    path = (_four_bar if mechanism == "four_bar" else _spatial)(tmp_path, equality)
    robot = _read(path)
    assert [lp.type for lp in robot.loops] == ["point" if "connect" in form else "weld"]
    if "RELPOSE" in FORMS[form][0]:  # not closed at qpos0: the import assembled it there, the passive joints moved
        assert np.abs(L.closure_residual(robot, robot.home)).max() > 1e-3
    m, d = _mj(path)
    iq, _ = _columns(robot, m)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(20):
        q = robot.home + rng.uniform(-0.6, 0.6, robot.nq)
        d.qpos[iq] = q
        mujoco.mj_forward(m, d)
        dist, angle = _mujoco_residual_size(m, d)
        r = L.closure_residual(robot, q)
        assert dist > 1e-3  # the pose is open: the test compares something
        worst = max(worst, abs(np.linalg.norm(r[:3]) - dist), abs(np.linalg.norm(r[3:6]) - angle))
    assert worst < 1e-12


def test_an_explicit_relpose_equal_to_the_compilers_is_the_same_robot(tmp_path):
    """The weld without relpose (the compiler's reference-pose offset) and the same weld
    with that offset written out as relpose and anchor read as one mechanism."""
    unset = _spatial(tmp_path)
    m, _ = _mj(unset)
    data = m.eq_data[0]
    explicit = _spatial(tmp_path, f'<weld name="glue" body1="a3" body2="b3" anchor="{_nums((data[0:3]))}" '
                                  f'relpose="{_nums((data[3:10]))}"/>', name="explicit.xml")
    a, b = _read(unset), _read(explicit)
    q = cbkit.assemble(a, np.array([[0.1], [-0.2]]))
    assert np.abs(L.closure_residual(b, q)).max() < 1e-12
    assert np.abs(L.closure_residual(a, a.home)).max() < 1e-15  # the compiler's offset closes it at qpos0


def test_torquescale_zero_weld_is_a_point_and_an_inactive_equality_is_a_note(tmp_path):
    with pytest.warns(CBKitWarning, match=r"<equality><weld> 'glue' holds no rotation \(torquescale 0\)"):
        robot = from_mjcf(_spatial(tmp_path, WELD.replace("/>", ' torquescale="0"/>')))
    assert [lp.type for lp in robot.loops] == ["point"]
    text = PIN + '<weld name="spare" body1="crank" body2="rocker" active="false"/>'
    with pytest.warns(CBKitWarning, match=r"<equality><weld> 'spare' is inactive .*not a loop closure"):
        robot = from_mjcf(_four_bar(tmp_path, text, name="inactive.xml"))
    assert [lp.name for lp in robot.loops] == ["pin"]


# -- held to MuJoCo's and Pinocchio's dynamics ------------------------------------------------

def _mujoco_soft(robot, path, impedance=None, n=20, seed=0):
    """Largest scaled qdd error of MuJoCo's forward dynamics of the file against cbkit's
    rigid constrained dynamics at n closed states, and loops_check's bound for it."""
    from cbkit.validation.suite import scaled_error
    from validation.loops_check import _softness_bounds, loop_states

    m, d = _mj(path)
    if impedance is not None:
        m.eq_solimp[:, 0] = m.eq_solimp[:, 1] = impedance
    dz = float(m.eq_solimp[0, 0])  # the impedance at zero violation (a closed state)
    iq, iv = _columns(robot, m)
    q, qd, tau = loop_states(robot, n, seed)
    ours = L.constrained_forward_dynamics(robot, q, qd, tau)
    _, _, qdd_bound, _ = _softness_bounds(robot, q, ours, (1 - dz) / dz)
    acc = np.zeros_like(ours.qdd)
    for i in range(n):
        d.qpos[iq], d.qvel[iv], d.qfrc_applied[iv] = q[i], qd[i], tau[i]
        mujoco.mj_forward(m, d)
        acc[i] = d.qacc[iv]
    return float(scaled_error(acc, ours.qdd)[1].max()), float(qdd_bound.max())


@pytest.mark.parametrize("mechanism", ["four_bar", "spatial"])
def test_constrained_dynamics_agree_with_mujocos_reading_of_the_file_within_its_softness(tmp_path, mechanism):
    """MuJoCo's qacc of the very file (its default solimp, then stiffened to its largest
    impedance): within loops_check's softness bound, and the error falls with (1-d)/d."""
    path = (_four_bar if mechanism == "four_bar" else _spatial)(tmp_path)
    robot = _read(path)
    errors = []
    for d in (None, 0.99, 0.9999):
        err, bound = _mujoco_soft(robot, path, d)
        assert err <= bound, (d, err, bound)
        errors.append(err)
    print(f"{mechanism}: against MuJoCo at d = file's, 0.99, 0.9999: {errors}")
    assert errors[0] > errors[1] > errors[2] and errors[2] < 0.01 * errors[0], errors
    if mechanism == "four_bar":  # well conditioned: the error is proportional to the softness (1-d)/d
        per = [e / ((1 - d) / d) for e, d in zip(errors[1:], (0.99, 0.9999))]
        assert 0.8 < per[1] / per[0] < 1.25, per


def _pinocchio_of_the_file(path):
    """Pinocchio's own reading of the MJCF: its model and its rigid constraint models."""
    pin = pytest.importorskip("pinocchio", reason="Pinocchio's MJCF parser is the rigid reference")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model, constraints = pin.buildModelAndLegacyConstraintsFromMJCF(str(path))
    models = pin.StdVec_RigidConstraintModel()
    for c in constraints:
        models.append(c)
    return pin, model, models


def _pinocchio_columns(model, path, robot):
    """Pinocchio's q and v indices of the robot's variables: a body with several MuJoCo
    joints is one ``Composite_<body>`` joint of Pinocchio's, its coordinates in the body's
    joint order."""
    m, _ = _mj(path)
    names = list(model.names)
    iq, iv = [], []
    for n in robot.variable_names:
        k = int(m.joint(n).id)
        b = int(m.jnt_bodyid[k])
        j = model.joints[names.index(n) if n in names else names.index(f"Composite_{m.body(b).name}")]
        offset = 0 if n in names else k - int(m.body_jntadr[b])
        iq.append(j.idx_q + offset)
        iv.append(j.idx_v + offset)
    return iq, iv


@pytest.mark.parametrize("form", ["connect by bodies", "weld, relpose unset", "weld, no anchor"])
def test_constrained_dynamics_equal_pinocchios_reading_of_the_same_file(tmp_path, form):
    """Pinocchio's MJCF parser (its own reader: bodies, joints, inertias and the
    equalities as RigidConstraintModels) and constraintDynamics at 50 seeded closed
    states: cbkit's accelerations equal its to 1e-9 (scaled), the generalized constraint
    forces J_c^T f too."""
    from cbkit.validation.suite import scaled_error
    from validation.loops_check import loop_states

    equality, mechanism = FORMS[form]
    path = (_four_bar if mechanism == "four_bar" else _spatial)(tmp_path, equality)
    robot = _read(path)
    pin, model, models = _pinocchio_of_the_file(path)
    assert model.nv == robot.nv and len(models) == 1
    model.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
    data = model.createData()
    datas = pin.StdVec_RigidConstraintData()
    for c in models:
        datas.append(c.createData())
    pin.initConstraintDynamics(model, data, models, datas)
    prox = pin.ProximalSettings(1e-13, 1e-9, 200)
    iq, iv = _pinocchio_columns(model, path, robot)
    q, qd, tau = loop_states(robot, 50, 3)
    ours = L.constrained_forward_dynamics(robot, q, qd, tau)
    theirs, gen_theirs = np.zeros_like(ours.qdd), np.zeros_like(ours.qdd)
    for i in range(len(q)):
        x, v, t = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
        x[iq], v[iv], t[iv] = q[i], qd[i], tau[i]
        a = np.asarray(pin.constraintDynamics(model, data, x, v, t, models, datas, prox))
        theirs[i] = a[iv]
        M = pin.crba(model, data, x)
        M = np.triu(M) + np.triu(M, 1).T
        gen_theirs[i] = (t - M @ a - pin.nle(model, data, x, v))[iv]  # J_c^T lambda
    gen_ours = np.einsum("nji,nj->ni", L.closure_jacobian(robot, q), ours.forces)
    errors = float(scaled_error(theirs, ours.qdd)[1].max()), float(scaled_error(gen_theirs, gen_ours)[1].max())
    print(f"{form}: against Pinocchio's MJCF reading: qdd {errors[0]:.2g}, J_c^T f {errors[1]:.2g}")
    assert max(errors) < 1e-9, errors


@pytest.mark.parametrize("mechanism", ["four_bar", "spatial"])
def test_constrained_dynamics_equal_pinocchio_on_loops_checks_model(tmp_path, mechanism):
    """loops_check's exact reference (the imported tree exported as URDF, each loop a
    RigidConstraintModel) at 200 states, fixed and on a floating base."""
    from validation.loops_check import check_against_pinocchio, floating_variant

    pytest.importorskip("pinocchio", reason="Pinocchio's constraint models are the rigid reference")
    robot = _read((_four_bar if mechanism == "four_bar" else _spatial)(tmp_path))
    for r in (robot, floating_variant(robot)):
        c = check_against_pinocchio(r, n=200 if r is robot else 50, seed=1)
        assert c.agree(1e-9), c


# -- bad input ---------------------------------------------------------------------------------

BAD = {
    "missing body": (PIN.replace('body2="rocker"', 'body2="nowhere"'), "MuJoCo's compiler refused it"),
    "cannot assemble": ('<connect name="pin" site1="tip" site2="eye"/>'.replace('site2="eye"', 'site2="far"'),
                        "<equality><connect> 'pin': the mechanism does not assemble at MuJoCo's reference pose"),
    "tendon equality": ('<tendon name="t" tendon1="fixed"/>', "<equality><tendon> 't' constrains a tendon's length"),
    "distance": ('<distance name="rod" geom1="g1" geom2="g2" distance="0.3"/>',
                 "MuJoCo 3 removed the distance equality"),
    "one link": ('<weld name="stuck" body1="ground"/>', "<equality><weld> 'stuck': loops: loop 'stuck': frames: 'stuck.body1' and 'stuck.body2' are both on the base"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_equalities_are_one_line_naming_file_and_element(tmp_path, case):
    equality, expected = BAD[case]
    text = FOUR_BAR.replace("EQUALITY", equality).replace("ACTUATOR", MOTOR)
    if case == "cannot assemble":  # a site out of the rocker's reach: no crank angle closes the loop
        text = text.replace('<site name="eye" pos="0.1 0 0.25"/>', '<site name="eye" pos="0.1 0 0.25"/>'
                                                                     '<site name="far" pos="3 0 0"/>')
    if case == "tendon equality":
        text = text.replace("<equality>", '<tendon><fixed name="fixed"><joint joint="crank" coef="1"/></fixed>'
                                          '</tendon><equality>')
    path = _write(tmp_path, text, "bad.xml")
    with pytest.raises(MJCFImportError) as info:
        _read(path)
    message = info.value.one_line()
    assert str(path) in message and expected in message, message
    assert "Traceback" not in message and len(message) < 600
    run = subprocess.run([sys.executable, "-m", "cbkit", "table", str(path)], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2, run.stderr
    assert expected in run.stderr and len(run.stderr.strip().splitlines()) == 1, run.stderr


def test_the_public_mjcf_with_a_weld_is_refused_for_its_reason():
    """The one public MJCF with a connect or weld on this machine (MuJoCo's own
    testdata/model.xml: a weld of the world to a free cylinder) is refused before its
    equality is reached: a ball joint (and several free bodies) are no C-B tree."""
    path = Path(mujoco.__file__).parent / "testdata" / "model.xml"
    if not path.exists():
        pytest.skip("MuJoCo's testdata/model.xml is not installed with this MuJoCo")
    with pytest.raises(MJCFImportError, match=r"joint 'wheel_0' \(body '[^']*'\) is a ball joint"):
        _read(path)
