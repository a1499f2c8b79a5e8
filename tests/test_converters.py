"""URDF and DH import: equal to Pinocchio on the original URDF, to roboticstoolbox on DH
tables, and a C-B -> URDF -> C-B round trip."""

from __future__ import annotations

import os


import numpy as np
import pytest

import cbkit
from cbkit.converters.dh import from_dh
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import frame_link_name, from_urdf, to_urdf
from cbkit.dynamics import inverse_dynamics
from cbkit.validation.suite import round_trip_checks, urdf_checks
from cbkit.validation.urdf_ref import UrdfReference
from tests.helpers import random_states, scaled, cli, one_line_error

ARMS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", None, "tool0"),
    "panda": ("panda_description/urdf/panda.urdf", None, "panda_link8"),
}


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_imported_arm_equals_pinocchio_on_original(arm):
    rel, base, tip = ARMS[arm]
    ref = UrdfReference(example_robot_urdf(rel), base, tip)
    q, qd, qdd = random_states(ref.robot, 1000, 31)
    a, b = ref.cbkit(q, qd, qdd), ref.reference(q, qd, qdd)
    for name in ("points", "axes", "tip", "velocities", "accelerations"):
        assert scaled(getattr(a, name), getattr(b, name)) < 1e-10, name
    for name in ("tau", "forces", "moments"):
        assert scaled(getattr(a, name), getattr(b, name)) < 1e-9, name
    assert all(r.passed for r in urdf_checks(ref, 50, 3))


def test_ur5_variables_are_the_urdf_joints():
    robot = from_urdf(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), tip_link="tool0")
    names = [j.name for j in robot.joints if j.type.nvars]
    assert names == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    assert robot.dof == 6 and np.all(robot.home == 0)
    # the UR5's total mass (URDF inertials below the fixed base link): 3.7 + 8.393 + 2.275 + 1.219 + 1.219 + 0.1879
    assert abs(sum(l.mass for l in robot.links) - 16.9939) < 1e-12


def test_panda_hand_is_folded_into_link8():
    robot = from_urdf(example_robot_urdf("panda_description/urdf/panda.urdf"), tip_link="panda_link8")
    assert robot.dof == 7
    # the hand and both fingers (beyond the tip) ride on the last body
    import yourdfpy

    urdf = yourdfpy.URDF.load(str(example_robot_urdf("panda_description/urdf/panda.urdf")), load_meshes=False)
    below = sum(l.inertial.mass for l in urdf.robot.links if l.inertial is not None and l.name != "panda_link0")
    assert abs(robot.total_mass - below) < 1e-12


def test_no_tip_imports_the_whole_tree_and_a_bad_tip_gets_suggestions():
    """Without a tip the UR5's tree (it branches into ee_link and tool0) comes whole: its
    six joints by their URDF names, both leaves as named frames, whose poses are the URDF
    links' (checked against Pinocchio on the original file)."""
    import pinocchio as pin

    path = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    robot = from_urdf(path)
    model = pin.buildModelFromUrdf(str(path))
    assert robot.variable_names == tuple(model.names[1:])
    q = np.random.default_rng(3).uniform(-3, 3, robot.dof)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    for leaf in ("ee_link", "tool0"):
        H = cbkit.frame_pose(robot, q, leaf)
        np.testing.assert_allclose(H, data.oMf[model.getFrameId(leaf, pin.BODY)].homogeneous, atol=1e-14)
    with pytest.raises(cbkit.URDFImportError, match="did you mean 'tool0'"):
        from_urdf(path, tip_link="tool00")


URDF_BAD = """<?xml version="1.0"?>
<robot name="bad">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="j1" type="{type}"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>{extra}</joint>
  <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.mark.parametrize(
    "kind, extra, message",
    [
        ("floating", "", "joint 'j1' is of type 'floating'"),
        ("planar", "", "joint 'j1' is of type 'planar'"),
        ("revolute", '<limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="nope"/>',
         "joint 'j1': key 'mimic' names a joint 'nope'"),
        ("revolute", "", "joint 'j1': key 'limit'"),
    ],
)
def test_unsupported_urdf_is_a_clear_error(kind, extra, message, tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(URDF_BAD.format(type=kind, extra=extra))
    with pytest.raises(cbkit.URDFImportError, match=message):
        from_urdf(path)
    proc = cli(["import-urdf", str(path), "-o", str(tmp_path / "x.toml")])
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and message in proc.stderr


def test_malformed_urdf_file(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='x'><link name='a'></robot")
    proc = cli(["validate", "--urdf", str(path), "--no-progress"])
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "broken.urdf" in proc.stderr


def test_continuous_joint_and_any_axis(tmp_path):
    """A continuous joint (Pinocchio's nq = 2), a tilted negative axis and a prismatic joint."""
    text = """<robot name="odd">
      <link name="a"/>
      <link name="b"><inertial><origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.1"/><mass value="2"/>
        <inertia ixx="0.3" ixy="0.01" ixz="-0.02" iyy="0.4" iyz="0.03" izz="0.5"/></inertial></link>
      <link name="c"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
      <link name="d"><inertial><origin xyz="0 0 0.2"/><mass value="0.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
      <joint name="j1" type="continuous"><parent link="a"/><child link="b"/><origin xyz="0.1 -0.2 0.5" rpy="0.4 0.5 0.6"/><axis xyz="0 -0.6 -0.8"/></joint>
      <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/><origin xyz="0.3 0 0" rpy="0 1.2 0"/><axis xyz="1 1 0"/>
        <limit lower="-0.2" upper="0.4" effort="1" velocity="1"/></joint>
      <joint name="j3" type="revolute"><parent link="c"/><child link="d"/><origin xyz="0 0.2 0.1" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
    </robot>"""
    ref = UrdfReference(text)
    assert [j.type for j in ref.robot.joints if j.type.nvars] == [cbkit.JointType.R, cbkit.JointType.P, cbkit.JointType.R]
    q, qd, qdd = random_states(ref.robot, 200, 32)
    a, b = ref.cbkit(q, qd, qdd), ref.reference(q, qd, qdd)
    for name in ("points", "axes", "tip", "velocities", "accelerations", "tau", "forces", "moments"):
        assert scaled(getattr(a, name), getattr(b, name)) < 1e-10, name


@pytest.mark.parametrize("name", ["cincinnati_t3", "bendix_aa_cnc", "ibm_7576_scara", "space_shuttle_rms"])
def test_cb_urdf_cb_round_trip(name):
    results = round_trip_checks(cbkit.load_robot(name), 200, 4)
    assert len(results) == 6 and all(r.passed for r in results)


@pytest.mark.parametrize("seed", range(10))
def test_random_round_trip(seed):
    robot = cbkit.random_robot(700 + seed, types="RPF")
    again = from_urdf(to_urdf(robot), tip_link=frame_link_name(robot.n + 1), gravity=robot.gravity)
    q, qd, qdd = random_states(robot, 30, seed)
    np.testing.assert_allclose(inverse_dynamics(again, q, qd, qdd).tau, inverse_dynamics(robot, q, qd, qdd).tau, atol=1e-9)
    np.testing.assert_allclose(cbkit.forward_kinematics(again, q).frames[:, -1], cbkit.forward_kinematics(robot, q).frames[:, -1], atol=1e-12)


def _rtb_rows(model):
    return [dict(type="P" if L.isprismatic else "R", a=L.a, alpha=L.alpha, d=L.d, theta=L.offset, limits=tuple(L.qlim),
                 mass=L.m, com=tuple(L.r), inertia=(L.I[0, 0], L.I[1, 1], L.I[2, 2], -L.I[0, 1], -L.I[1, 2], -L.I[0, 2]))
            for L in model.links]


@pytest.mark.parametrize("maker, convention", [("Puma560", "standard"), ("Panda", "modified")])
def test_dh_equals_roboticstoolbox(maker, convention):
    """Puma 560 (standard DH) and Panda (Craig's modified DH) from roboticstoolbox, motor
    inertia and friction zeroed: frames and tau agree."""
    # only this test needs it: the rest of the file runs without the test extra
    rtb = pytest.importorskip("roboticstoolbox", reason="roboticstoolbox-python (test extra) gives the independent DH reference")
    model = getattr(rtb.models.DH, maker)()
    assert bool(model.mdh) == (convention == "modified")
    robot = from_dh(_rtb_rows(model), convention)
    plain = model.nofriction(coulomb=True, viscous=True)
    for link in plain.links:
        link.Jm = 0.0
    rng = np.random.default_rng(33)
    q = rng.uniform(-1, 1, (50, model.n))
    qd, qdd = rng.uniform(-1, 1, q.shape), rng.uniform(-1, 1, q.shape)
    offset = np.array([L.offset for L in model.links])
    tau_rtb = plain.rne(q, qd, qdd, gravity=[0, 0, -9.81])
    tau = inverse_dynamics(robot, q + offset, qd, qdd).tau
    assert scaled(tau, tau_rtb) < 1e-9
    T_rtb = np.array([(model.base.inv() * model.fkine(x) * model.tool.inv()).A for x in q])
    assert scaled(cbkit.forward_kinematics(robot, q + offset).frames[:, -1], T_rtb) < 1e-10


def test_dh_csv_and_cli(tmp_path):
    """The Puma 560's standard DH table (Corke) as CSV; the flange at q = 0 by hand.

    Frame 1 = Tz(0.6718) Rx(90): origin (0, 0, 0.6718), z1 = -y0. Link 2 adds a2 = 0.4318
    along x1 = x0. Link 3 adds d3 = 0.15 along z2 = z1 = -y0 and a3 = 0.0203 along x0, and
    its Rx(-90) undoes Rx(90): z3 = z0. Link 4 adds d4 = 0.4318 along z0; links 5, 6 have
    zero length. Flange = (0.4318 + 0.0203, -0.15, 0.6718 + 0.4318)."""
    csv_text = """type,a,alpha,d,theta,lower,upper
R,0,90,0.6718,0,-160,160
R,0.4318,0,0,0,-45,225
R,0.0203,-90,0.15,0,-225,45
R,0,90,0.4318,0,-110,170
R,0,-90,0,0,-100,100
R,0,0,0,0,-266,266
"""
    path = tmp_path / "puma.csv"
    path.write_text(csv_text)
    robot = from_dh(path)
    k = cbkit.forward_kinematics(robot, np.zeros(6))
    np.testing.assert_allclose(k.positions[-1], [0.4318 + 0.0203, -0.15, 0.6718 + 0.4318], atol=1e-12)
    out = tmp_path / "puma.toml"
    proc = cli(["import-dh", str(path), "-o", str(out)])
    assert proc.returncode == 0, proc.stderr
    assert cbkit.load_robot(out).joints == robot.joints
    bad = tmp_path / "bad.csv"
    bad.write_text(csv_text.replace("R,0,-90,0,0,-100,100", "Q,0,-90,x,0,-100,100"))
    proc = cli(["import-dh", str(bad), "-o", str(out)])
    assert proc.returncode == 2 and "row 5, column 'd'" in proc.stderr and "row 5, column 'type'" in proc.stderr


# -- whole trees: the order of q and folded origins, against Pinocchio on the file ------

def _pinocchio(text_or_path):
    import warnings

    pin = pytest.importorskip("pinocchio")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if isinstance(text_or_path, str) and "<robot" in text_or_path:
            return pin.buildModelFromXML(text_or_path)
        return pin.buildModelFromUrdf(str(text_or_path))


def _pinocchio_q_names(model, skip=()) -> tuple[str, ...]:
    """Pinocchio's joints with a configuration in the order of its q (mimic joints read
    as independent ones, then dropped by name)."""
    joints = sorted((model.joints[i].idx_q, model.names[i]) for i in range(1, model.njoints) if model.joints[i].nq)
    return tuple(name for _, name in joints if name not in skip)


def _quiet_urdf(source, **kw):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return from_urdf(source, **kw)


def _outside_models():
    from tests.outside_models import outside_urdf_files

    return outside_urdf_files()


@pytest.mark.parametrize("path", _outside_models(), ids=lambda p: "/".join(p.parts[-3:]))
def test_q_is_in_pinocchios_order_on_every_outside_model(path):
    """cbkit's q of a whole tree is Pinocchio's (depth first, child joints by name, as
    urdfdom keeps them) on every example-robot-data and pybullet_data model both read:
    Talos, Tiago, the humanoids, whose files list joints in another order than their
    names'. A file either refuses is skipped with the refusal as the reason."""
    from cbkit.errors import URDFImportError

    try:
        robot = _quiet_urdf(path)
    except URDFImportError as exc:
        pytest.skip(f"cbkit refuses it: {str(exc)[-160:]}")
    try:
        model = _pinocchio(path)
    except (ValueError, RuntimeError) as exc:
        pytest.skip(f"Pinocchio refuses it: {str(exc)[:160]}")
    mimics = {j.name for j in robot.joints if j.mimic is not None}
    assert _pinocchio_q_names(model, mimics) == robot.variable_names


def test_q_is_in_pinocchios_order_on_random_trees_named_out_of_document_order():
    """Random trees whose joint names are a seeded shuffle (so the file's order is not the
    names' order, as in Talos): cbkit's q in Pinocchio's order on each; on most the
    file's order of the joints is another."""
    import re

    from tests.urdf_writer import random_tree_urdf

    other = 0
    for seed in range(0, 60, 5):
        text = random_tree_urdf(seed).text
        names = sorted(set(re.findall(r'"(joint_\d+)"', text)))
        shuffled = dict(zip(names, np.random.default_rng(seed).permutation(names)))
        text = re.sub(r'"(joint_\d+)"', lambda m: f'"{shuffled[m.group(1)]}_"', text)
        robot = from_urdf(text)
        mimics = {j.name for j in robot.joints if j.mimic is not None}
        order = _pinocchio_q_names(_pinocchio(text), mimics)
        assert order == robot.variable_names, seed
        other += list(order) != sorted(order, key=lambda n: text.index(f'name="{n}"'))
    assert other >= 6, other


@pytest.mark.parametrize("seed", range(8))
def test_whole_tree_imports_that_fold_origins_equal_pinocchio(seed):
    """Random R chains written by the independent writer (tests/outside_models.py: each
    origin ``Tz(h) Tx(r) Rx(alpha) Ry(beta)``) read as whole trees, where C-B folds the
    fixed origins into the R link before them (the random trees of test_trees.py never
    fold): every link's pose, tau and M against Pinocchio on the file, at seeded states."""
    pin = pytest.importorskip("pinocchio")
    from tests.outside_models import urdf_of_robot

    chain = cbkit.random_robot(900 + seed, types="R")
    text = urdf_of_robot(chain, seed=seed)
    robot = from_urdf(text)
    folded = chain.n - 1 - sum(n.endswith(".origin") for n in robot.link_names[1:])
    if seed in (0, 1, 4):  # these chains fold every origin after the first joint's
        assert folded == chain.n - 1, robot.link_names
    model = _pinocchio(text)
    model.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
    data = model.createData()
    index = [model.joints[model.getJointId(n)].idx_q for n in robot.variable_names]
    q, qd, qdd = random_states(robot, 5, seed)
    tau, M = cbkit.rnea(robot, q, qd, qdd), cbkit.mass_matrix(robot, q)
    for s in range(len(q)):
        Q, V, A = (np.zeros(model.nq) for _ in range(3))
        Q[index], V[index], A[index] = q[s], qd[s], qdd[s]
        pin.framesForwardKinematics(model, data, Q)
        for f in robot.frames:
            H = data.oMf[model.getFrameId(f.name, pin.BODY)].homogeneous
            np.testing.assert_allclose(cbkit.frame_pose(robot, q[s], f.name), H, atol=1e-12, err_msg=f.name)
        np.testing.assert_allclose(tau[s], pin.rnea(model, data, Q, V, A)[index], atol=1e-10)
        Mp = pin.crba(model, data, Q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(M[s], Mp[np.ix_(index, index)], atol=1e-10)


def test_dh_table_with_missing_columns_names_the_row():
    from cbkit.converters.dh import from_dh
    from cbkit.errors import DHTableError

    with pytest.raises(DHTableError, match="row 1: key 'a' is missing"):
        from_dh([{"type": "R"}], "modified")


def test_dh_table_problems_are_named(tmp_path):
    from cbkit.converters.dh import read_dh_csv
    from cbkit.errors import DHTableError

    good = "type,a,alpha,d,theta,lower,upper\nR,0.1,90,0.2,0,-90,90\n"
    cases = {
        "latin1.csv": (good.replace("R,0.1", "R,0.1").encode() + "# é\n".encode("latin-1"), "not UTF-8"),
        "dup.csv": (good.replace("type,a,", "type,type,a,").encode(), "column 'type' appears 2 times"),
        "extra.csv": (good.replace("-90,90\n", "-90,90,7\n").encode(), "row 1: 8 values for 7 columns"),
        "mass.csv": (good.replace("upper\n", "upper,mass\n").replace("90\n", "90,2\n").encode(), "without cx"),
        "huge.csv": (good.replace("R,0.1", "R," + "1" * 131072).encode(), "not a readable CSV"),
    }
    for name, (data, message) in cases.items():
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(DHTableError, match=message):
            read_dh_csv(path)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + good.encode())
    assert read_dh_csv(bom)[0]["type"] == "R"


@pytest.mark.parametrize("row, words", [
    ("R,0.1,90,0.2,0,0,0", ["row 1", "columns 'lower', 'upper'", "zero-width"]),
    ("R,0.1,90,0.2,120,-90,90", ["row 1", "column 'theta'", "120 deg is outside the limits [-90 deg, 90 deg]"]),
    ("P,0.1,90,0.5,0,0.1,0.3", ["row 1", "column 'd'", "0.5 m is outside the limits [0.1 m, 0.3 m]"]),
    ("R,0.1,90,0.2,0,30,-30", ["row 1", "lower 30 deg is above upper -30 deg"]),
])
@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_import_dh_refuses_limits_that_would_not_load(tmp_path, row, words, convention):
    table = tmp_path / "arm.csv"
    table.write_text(f"type,a,alpha,d,theta,lower,upper\n{row}\nR,0.3,0,0,0,-90,90\n")
    out = tmp_path / "arm.toml"
    one_line_error(cli(["import-dh", table, "--convention", convention, "-o", out]), "arm.csv", *words)
    assert not out.exists()


def test_import_dh_of_a_good_table_loads_and_its_fk_is_the_dh_product(tmp_path):
    table = tmp_path / "arm.csv"
    table.write_text("type,a,alpha,d,theta,lower,upper\nR,0.1,90,0.2,10,-90,90\nP,0.3,0,0.4,0,0.1,0.5\n")
    out = tmp_path / "arm.toml"
    assert cli(["import-dh", table, "-o", out]).returncode == 0
    robot = cbkit.load_robot(str(out))
    # standard DH by hand: Rz(theta) Tz(d) Tx(a) Rx(alpha) per row
    def dh(theta, d, a, alpha):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])
    T = dh(np.radians(10), 0.2, 0.1, np.radians(90)) @ dh(0.0, 0.4, 0.3, 0.0)
    np.testing.assert_allclose(cbkit.forward_kinematics(robot, robot.home).frames[-1], T, rtol=0, atol=1e-14)


def test_a_dh_robot_made_in_code_whose_offset_lies_outside_is_not_written_as_a_file_that_fails(tmp_path):
    from cbkit.converters.dh import from_dh
    from cbkit.errors import RobotFileError
    from cbkit.robotfile import write_robot

    rows = [dict(type="R", a=0.1, alpha=0.0, d=0.0, theta=0.0, limits=(0.5, 1.0))]  # an offset, as roboticstoolbox's
    robot = from_dh(rows)
    assert robot.joints[0].theta == 0.0  # the robot itself works
    out = tmp_path / "r.toml"
    with pytest.raises(RobotFileError, match="not written, it would not load: joint 1, key 'theta'"):
        write_robot(robot, out)
    assert not out.exists()
    with pytest.raises(cbkit.DHTableError, match="key 'limits': zero-width"):
        from_dh([dict(rows[0], limits=(0.5, 0.5))])


def test_a_dh_table_that_is_a_fifo_is_refused(tmp_path):
    fifo = tmp_path / "arm.csv"
    os.mkfifo(fifo)
    one_line_error(cli(["import-dh", fifo, "-o", tmp_path / "a.toml"]), "arm.csv", "a pipe (FIFO), not a regular file")
