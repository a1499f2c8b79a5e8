"""URDF (cbkit.converters.urdf): the export loads in yourdfpy and Pinocchio with the right
structure and ``write_urdf`` keeps files cbkit did not write; the reader refuses damaged,
cyclic or oversized files in one line naming the file, joint and key, keeps what the file
says (massless inertias, missing limits, far mountings), and real arms import as the
engines read them."""

from __future__ import annotations

import dataclasses
import io
import warnings

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import cbkit
from cbkit.cli import main
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import MINIMAL_MASS, frame_link_name, to_urdf, EXPORT_MARK, write_urdf, from_urdf
from cbkit.errors import CBKitWarning, URDFImportError
from cbkit.model import JointType
from cbkit.validation.suite import urdf_checks
from cbkit.validation.urdf_ref import UrdfReference

from tests.helpers import ARM, cli, one_line_error, tree_states, quiet_import


def test_loads_in_yourdfpy_and_pinocchio(bundled, tmp_path):
    path = tmp_path / "robot.urdf"
    path.write_text(to_urdf(bundled))
    urdf = yourdfpy.URDF.load(str(path), load_meshes=False)
    assert tuple(urdf.actuated_joint_names) == bundled.variable_names
    for k in range(1, bundled.n + 2):
        assert frame_link_name(k) in urdf.link_map
    model = pin.buildModelFromUrdf(str(path), mimic=True)
    assert model.nq == bundled.dof
    data = model.createData()
    # the whole mass, payload included, is in the model, plus the two connecting links of
    # each S-joint mechanism (MINIMAL_MASS each, so that MuJoCo loads them)
    pin.computeTotalMass(model, data)
    spherical = sum(j.type is JointType.S for j in bundled.joints)
    np.testing.assert_allclose(data.mass[0], bundled.total_mass + 2 * spherical * MINIMAL_MASS, rtol=1e-15)
    # limits are the robot's
    lim = np.array([[model.lowerPositionLimit[model.joints[model.getJointId(n)].idx_q],
                     model.upperPositionLimit[model.joints[model.getJointId(n)].idx_q]] for n in bundled.variable_names])
    np.testing.assert_allclose(lim, bundled.limits, atol=1e-15)


def test_s_joint_is_a_mimic_mechanism():
    robot = cbkit.load_robot("unimate_2000")
    urdf = yourdfpy.URDF.load(io.BytesIO(to_urdf(robot).encode()), load_meshes=False)
    mimic = urdf.joint_map["phi1_mimic"].mimic
    assert mimic.joint == "phi1" and mimic.multiplier == -1.0
    np.testing.assert_allclose(urdf.joint_map["phi1_mimic"].origin[:3, 3], [0, 0, robot.joints[0].a])


def test_random_chains_export(random_chain):
    model = pin.buildModelFromXML(to_urdf(random_chain), mimic=True)
    assert model.nq == random_chain.dof


# -- URDF import: one importer (a chain is the tree pruned to its path), lenient as urdfdom --

def _site(*parts):
    """A file of the public models on this machine, or a skip naming what is missing."""
    import importlib.util
    from pathlib import Path

    import pytest

    if parts[0] == "pybullet_data":
        spec = importlib.util.find_spec("pybullet_data")
        if spec is None or not spec.origin:
            pytest.skip("pybullet_data is not installed")
        path = Path(spec.origin).parent.joinpath(*parts[1:])
    else:
        from cbkit.converters.example_robots import example_robot_urdf

        path = example_robot_urdf("/".join(parts))
    if not path.is_file():
        pytest.skip(f"{path} is not on this machine")
    return path


#: the files Pinocchio and MuJoCo load that a strict XML reading refused (issue 35)
_LENIENT = [("pybullet_data", "quadruped", n) for n in ("minitaur.urdf", "minitaur_derpy.urdf",
                                                        "minitaur_fixed_knees.urdf", "minitaur_single_motor.urdf",
                                                        "minitaur_v1.urdf", "quadruped.urdf")] + [
    ("pybullet_data", "differential", "diff_ring.urdf"), ("iris_description", "robots", "iris.urdf"),
    ("pybullet_data", "cube_no_rotation.urdf")]


def _pinocchio_state(model, q, qd, qdd):
    """cbkit's fixed-base q (Pinocchio's order of joints) as Pinocchio's q: a continuous
    joint is (cos, sin)."""
    Q, k = [], 0
    for jm in list(model.joints)[1:]:
        if jm.nq == 2:
            Q += [np.cos(q[k]), np.sin(q[k])]
        elif jm.nq == 1:
            Q.append(q[k])
        k += jm.nv
    return np.array(Q), qd, qdd


@__import__("pytest").mark.parametrize("parts", _LENIENT, ids=lambda p: p[-1])
def test_the_files_urdfdom_reads_load_and_agree_with_pinocchio(parts):
    """The nine files a strict reading refused (``<?xml version="0.0" ?>``, a declaration
    after a comment, limits of +-1e16 rad, a lower limit above its upper one) load, whole,
    and agree with Pinocchio on the same file: tau and M to 1e-12 of their scale at seeded
    states; the guesses are warnings naming the joint."""
    import warnings

    from cbkit.errors import CBKitWarning
    from tests.helpers import random_states

    path = _site(*parts)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = cbkit.from_urdf(path)
    notes = [str(w.message) for w in caught if issubclass(w.category, CBKitWarning) and "key 'limit'" in str(w.message)]
    if parts[-1] == "cube_no_rotation.urdf":
        assert any("'x_to_world'" in n and "lower 1 above upper -1" in n for n in notes), notes
        assert dict(zip(robot.variable_names, robot.limits.tolist()))["x_to_world"] == [-1.0, 1.0]
    elif parts[-1] == "iris.urdf":
        assert notes and all("1e+16" in n and "unlimited" in n for n in notes), notes
        assert np.abs(robot.limits).max() <= np.pi
    else:
        assert not notes, notes
    model = pin.buildModelFromUrdf(str(path))
    assert model.nv == robot.dof
    data = model.createData()
    q, qd, qdd = random_states(robot, 6, seed=35)
    tau = cbkit.inverse_dynamics(robot, q, qd, qdd).tau
    M = cbkit.mass_matrix(robot, q)
    for s in range(len(q)):
        Q, V, A = _pinocchio_state(model, q[s], qd[s], qdd[s])
        ref_tau = pin.rnea(model, data, Q, V, A)
        ref_M = pin.crba(model, data, Q)
        ref_M = np.triu(ref_M) + np.triu(ref_M, 1).T
        assert np.abs(tau[s] - ref_tau).max() <= 1e-12 * max(1.0, np.abs(ref_tau).max()), parts
        assert np.abs(M[s] - ref_M).max() <= 1e-12 * max(1.0, np.abs(ref_M).max()), parts


def test_what_no_engine_reads_is_refused_naming_file_line_and_element(tmp_path):
    """An empty file says so; a number that is none, or a missing attribute, names the
    file, the line and the element (never a bare KeyError text); a declaration in the
    prolog is dropped without moving the line numbers."""
    import pytest

    from cbkit.errors import URDFImportError

    empty = tmp_path / "empty.urdf"
    empty.write_text("\n  \n")
    with pytest.raises(URDFImportError, match=r"empty\.urdf: the file is empty"):
        cbkit.from_urdf(empty)
    good = ('<robot name="r">\n<link name="a"/>\n<link name="b"><inertial><mass value="1"/>'
            '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>\n'
            '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>\n'
            '<origin xyz="0 0 1" rpy="0 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>\n</robot>\n')
    bad = tmp_path / "bad.urdf"
    bad.write_text('<!-- a comment -->\n<?xml version="0.0" ?>\n' + good.replace('xyz="0 0 1"', 'xyz="0, 0, 1"'))
    with pytest.raises(URDFImportError) as info:
        cbkit.from_urdf(bad)
    assert str(info.value) == (f"{bad}: not a readable URDF: line 7: <origin> of joint 'j': attribute xyz='0, 0, 1' "
                               "is not a number"), str(info.value)
    nameless = tmp_path / "nameless.urdf"
    nameless.write_text(good.replace('<joint name="j" ', "<joint "))
    with pytest.raises(URDFImportError) as info:
        cbkit.from_urdf(nameless)
    assert "line 4: <joint>: attribute 'name' is missing" in str(info.value), str(info.value)
    declared = tmp_path / "declared.urdf"
    declared.write_text('\n\n<?xml version="0.0" encoding="UTF-8"?>\n' + good)
    assert cbkit.from_urdf(declared).variable_names == ("j",)


def _deepest_leaf(tree) -> str:
    """The URDF link with the most movable joints above it (first by name on a tie)."""
    depth = {f.name: sum(tree.joints[i].type.nvars > 0 for i in tree.ancestors[f.link])
             for f in tree.frames if f.link >= 0}
    return max(sorted(depth), key=lambda n: depth[n])


def _twenty_arms():
    from cbkit.converters.example_robots import example_robot_files

    return example_robot_files()


def test_a_chain_is_the_tree_pruned_to_its_path_on_twenty_example_robot_data_arms():
    """``from_urdf(tip_link=...)`` is the tree importer's robot pruned to the path, on the
    first 20 example-robot-data models whose chain to the deepest leaf imports: every C-B
    link of the chain is the tree's link of the same name with identical C-B parameters
    (and identical mass properties where nothing off the path rides on it); every URDF
    link is a frame of the chain, at the tree's pose; M and g of the chain are the tree's
    on the path's coordinates with every other joint at zero (to 1e-12)."""
    import warnings

    from cbkit.errors import URDFImportError
    from tests.helpers import random_states

    done, pruned = [], 0
    for path in _twenty_arms():
        if len(done) == 20:
            break
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                tree = cbkit.from_urdf(path)
                tip = _deepest_leaf(tree)
                chain = cbkit.from_urdf(path, tip_link=tip)
            except URDFImportError:
                continue  # a file cbkit refuses whole, or a chain through a mimic joint
        done.append(path.name)
        assert chain.is_chain and chain.link_names[-1] in (tip, f"{tip}.tip", f"{tip}.tip_turn")
        index = {n: i for i, n in enumerate(tree.link_names)}
        on_path = [n for n in chain.link_names if not n.startswith(f"{tip}.tip")]
        riders = {tree.link_names[p] for i, p in enumerate(tree.parents) if p >= 0
                  and tree.link_names[i] not in on_path}
        for k, name in enumerate(on_path):
            a, b = chain.joints[k], tree.joints[index[name]]
            assert (a.type, a.theta, a.h, a.r, a.alpha, a.beta, a.limits, a.name) == \
                   (b.type, b.theta, b.h, b.r, b.alpha, b.beta, b.limits, b.name), (path.name, name)
            if name not in riders:
                assert chain.links[k] == tree.links[index[name]], (path.name, name)
        pruned += chain.n < tree.n
        reference = tree.uncoupled  # a joint off the path stays at zero, its leader's motion or not
        q, _, _ = random_states(chain, 3, seed=len(done))
        Q = np.zeros((len(q), reference.nq))
        column = {n: i for i, n in enumerate(reference.variable_names)}
        cols = [column[n] for n in chain.variable_names]
        Q[:, cols] = q
        for name in {f.name for f in tree.frames}:
            np.testing.assert_allclose(cbkit.frame_pose(chain, q[0], name), cbkit.frame_pose(reference, Q[0], name),
                                       atol=1e-12, err_msg=f"{path.name} {name}")
        M, Mt = cbkit.mass_matrix(chain, q), cbkit.mass_matrix(reference, Q)[:, cols][:, :, cols]
        assert np.abs(M - Mt).max() <= 1e-12 * np.abs(Mt).max(), path.name
        g, gt = cbkit.gravity_torques(chain, q), cbkit.gravity_torques(reference, Q)[:, cols]
        assert np.abs(g - gt).max() <= 1e-12 * max(1.0, np.abs(gt).max()), path.name
    assert len(done) == 20, done
    assert pruned >= 12, (pruned, done)  # most are trees: the pruning is what is tested


def test_the_ur10_chain_check_and_diff_name_forearm_link(tmp_path):
    """A 1 % mass change on the UR10's forearm_link, with ``--tip forearm_link``: ``cbkit
    check`` and ``cbkit diff`` name the URDF link (the chain keeps the tree's names), as
    they do without ``--tip``."""
    from tests.helpers import cli

    source = _site("ur_description", "urdf", "ur10_robot.urdf")
    text = source.read_text()
    at = text.index('<link name="forearm_link"')
    start = text.index('<mass value="', at) + len('<mass value="')
    end = text.index('"', start)
    changed = tmp_path / "ur10_changed.urdf"
    changed.write_text(text[:start] + repr(float(text[start:end]) * 1.01) + text[end:])
    original = tmp_path / "ur10.urdf"
    original.write_text(text)
    baseline = tmp_path / "base.json"
    assert cli(["baseline", original, "--tip", "forearm_link", "-o", baseline, "--states", "5"]).returncode == 0
    check = cli(["check", baseline, changed, "--tip", "forearm_link"])
    assert check.returncode == 1, check
    assert "link forearm_link" in check.stdout + check.stderr and "link6" not in check.stdout + check.stderr, check
    diff = cli(["diff", original, changed, "--tip", "forearm_link", "--states", "5"])
    assert diff.returncode == 1, diff
    rows = [line for line in diff.stdout.splitlines() if "**" in line]
    assert len(rows) == 1 and "| elbow_joint | forearm_link |" in rows[0], diff.stdout


def test_write_urdf_marks_its_files_and_keeps_others(tmp_path):
    import pinocchio as pin

    robot = cbkit.load_robot("unimate_2000")
    path = write_urdf(robot, tmp_path / "u.urdf")
    text = path.read_text()
    assert EXPORT_MARK in text and text.replace(f"<!-- {EXPORT_MARK} {robot.name!r}: C-B frames as cb_frame<k> links -->\n", "") == to_urdf(robot)
    assert pin.buildModelFromUrdf(str(path)).nq == robot.dof + 1  # theta1, phi1, its mimic, h2, theta3-5
    write_urdf(robot, path)  # its own file: replaced
    foreign = tmp_path / "other.urdf"
    foreign.write_text("<robot name='mine'/>")
    with pytest.raises(cbkit.URDFExportError, match="other.urdf: exists and was not written by cbkit"):
        write_urdf(robot, foreign)
    assert foreign.read_text() == "<robot name='mine'/>"
    write_urdf(robot, foreign, force=True)
    assert EXPORT_MARK in foreign.read_text()
    link = tmp_path / "link.urdf"
    link.symlink_to(path)
    with pytest.raises(cbkit.URDFExportError, match="symbolic link"):
        write_urdf(robot, link, force=True)
    assert link.is_symlink() and EXPORT_MARK in path.read_text()


def test_urdf_export_error_names_the_robot(tmp_path):
    """A robot name no XML can hold: to_urdf raises URDFExportError naming it, and the
    command exits 2 with one line and writes nothing."""
    with pytest.raises(cbkit.ModelError, match="control character"):  # the one name rule refuses it first
        dataclasses.replace(cbkit.load_robot("ibm_7576_scara"), name="arm\x01one")
    robot = cbkit.load_robot("ibm_7576_scara")
    object.__setattr__(robot, "name", "arm\x01one")  # past the model's check: the exporter's own defence
    with pytest.raises(cbkit.URDFExportError, match="cannot write URDF"):
        to_urdf(robot)
    with pytest.raises(cbkit.URDFExportError):
        write_urdf(robot, tmp_path / "x.urdf")
    assert not (tmp_path / "x.urdf").exists()


@pytest.mark.filterwarnings("ignore::cbkit.errors.CBKitWarning")
def test_massless_inertia_is_kept_not_dropped():
    """bolt.urdf (example-robot-data), tip FL_FOOT: the foot has mass 0 and an inertia.
    Dropping it failed validation against Pinocchio on the original file at 3e-6."""
    path = example_robot_urdf("bolt_description/robots/bolt.urdf")
    with pytest.warns(CBKitWarning, match="FL_FOOT.*mass 0 with a non-zero inertia") as record:
        ref = UrdfReference(str(path), None, "FL_FOOT")
    assert {str(w.message).split("'")[1] for w in record} <= {"FL_FOOT", "FR_FOOT"}
    results = urdf_checks(ref, states=30)
    assert all(r.passed for r in results), [(r.check, r.max_rel) for r in results if not r.passed]
    assert max(r.max_rel for r in results) < 1e-12


@pytest.mark.parametrize("cut", [0.3, 0.5, 0.8, 0.95])
def test_a_cut_urdf_is_an_error_not_a_shorter_robot(tmp_path, capsys, cut):
    text = ARM[: int(len(ARM) * cut)]
    with pytest.raises(URDFImportError, match="not well-formed XML"):
        from_urdf(text)
    path = tmp_path / "cut.urdf"
    path.write_text(text)
    assert main(["import-urdf", str(path), "-o", str(tmp_path / "cut.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and not (tmp_path / "cut.toml").exists()


@pytest.mark.parametrize("text, match", [
    (ARM + "garbage", "not well-formed"),
    (ARM + ARM, "not well-formed"),
    (ARM.replace('name="arm"', 'name="&undefined;"'), "not well-formed"),
    (ARM.replace('<child link="l2"/>', '<child link="l1"/>'), "two parent joints"),
    (ARM.replace('<joint name="j2"', '<joint name="j1"'), "joint 'j1' is defined twice"),
    (ARM.replace('<link name="l2">', '<link name="l1">'), "link 'l1' is defined twice"),
    (ARM.replace('<child link="l2"/>', '<child link="nowhere"/>'), "does not exist"),
])
def test_damaged_or_non_tree_urdf_is_refused(text, match):
    with pytest.raises(URDFImportError, match=match):
        from_urdf(text)


def test_a_cycle_is_refused_at_once():
    """A joint that is its own parent, or a loop beside the tree, made the chain search
    grow without bound (MemoryError after ~55 s)."""
    loop = ARM.replace("</robot>", '''<link name="a"/><link name="b"/>
      <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
      <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>''')
    with pytest.raises(URDFImportError, match="not connected to the root"):
        from_urdf(loop, tip_link="b")
    self_loop = ARM.replace("</robot>", '''<link name="c"/>
      <joint name="cc" type="fixed"><parent link="c"/><child link="c"/></joint></robot>''')
    with pytest.raises(URDFImportError, match="not connected to the root"):
        from_urdf(self_loop)


def test_urdf_inertia_breaking_the_triangle_inequality_imports_with_a_warning():
    text = ARM.replace('ixx="0.002" iyy="0.01" izz="0.01"', 'ixx="0.001" iyy="0.001" izz="0.05"')
    with pytest.warns(CBKitWarning, match="link 'l2'.*triangle inequality"):
        robot = from_urdf(text)
    moments = np.linalg.eigvalsh(robot.links[-1].inertia_matrix)  # kept as given (in the C-B body axes)
    np.testing.assert_allclose(moments, [0.001, 0.001, 0.05], atol=1e-15)


def test_round_trip_of_a_massless_inertia_through_urdf():
    robot = cbkit.random_robot(3, types="RP")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)
        link = robot.links[0]
        massless = cbkit.Robot(robot.name, robot.joints,
                               (cbkit.Link(mass=0.0, inertia=link.inertia, mu=None, com=(0.0, 0.0, 0.0)),) + robot.links[1:])
        again = from_urdf(to_urdf(massless), tip_link=frame_link_name(massless.n + 1), gravity=massless.gravity)
    rng = np.random.default_rng(0)
    q = rng.uniform(massless.limits[:, 0], massless.limits[:, 1], (20, massless.dof))
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    np.testing.assert_allclose(cbkit.inverse_dynamics(again, q, qd, qdd).tau,
                               cbkit.inverse_dynamics(massless, q, qd, qdd).tau, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("edit, message", [
    (('<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>'), "key 'axis' must be a non-zero finite 3-vector"),
    (('<origin xyz="0 0 0.4"/>', '<origin xyz="0 nan 0.4"/>'), "key 'origin' has a non-finite value"),
])
def test_bad_urdf_vectors_name_the_joint(tmp_path, capsys, edit, message):
    path = tmp_path / "bad.urdf"
    path.write_text(ARM.replace(*edit, 1))
    for argv in (["import-urdf", str(path), "-o", str(tmp_path / "x.toml")], ["compare", str(path)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and str(path) in err and err.count("\n") == 1


def test_export_urdf_never_overwrites_a_foreign_file_nor_writes_through_a_link(tmp_path, capsys):
    own = tmp_path / "t3.urdf"
    assert main(["export-urdf", "cincinnati_t3", "-o", str(own)]) == 0
    assert main(["export-urdf", "cincinnati_t3", "-o", str(own)]) == 0  # its own file: replaced
    foreign = tmp_path / "mine.urdf"
    foreign.write_text("<robot name='mine'/>")
    assert main(["export-urdf", "cincinnati_t3", "-o", str(foreign)]) == 2
    assert foreign.read_text() == "<robot name='mine'/>" and "--force" in capsys.readouterr().err
    assert main(["export-urdf", "cincinnati_t3", "-o", str(foreign), "--force"]) == 0
    link = tmp_path / "link.urdf"
    link.symlink_to(own)
    before = own.read_text()
    assert main(["export-urdf", "cincinnati_t3", "-o", str(link), "--force"]) == 2
    assert own.read_text() == before and link.is_symlink()


def test_urdf_limit_without_lower_and_upper_defaults_to_zero():
    text = ARM.replace('<limit lower="-2" upper="2" effort="1" velocity="1"/>', '<limit effort="1" velocity="1"/>')
    robot = from_urdf(text)
    np.testing.assert_array_equal(robot.limits[-1], [0.0, 0.0])


@pytest.mark.filterwarnings("ignore::cbkit.errors.CBKitWarning")
@pytest.mark.parametrize("relative, tip", [("anymal_c_simple_description/urdf/anymal.urdf", "LF_FOOT"),
                                           ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector")])
def test_real_arms_import_as_the_engines_read_them(relative, tip):
    """anymal_c's leg (near a Bryant gimbal: was 1.6e-5 off) and the Kinova (a fixed joint
    with axis 0 0 0, which is valid URDF) agree with all four engines."""
    from cbkit.validation.compare import compare_urdf
    from cbkit.validation.engines import ENGINE_NAMES

    c = compare_urdf(example_robot_urdf(relative), tip_link=tip, states=20)
    assert c.agree, c.disagreements
    assert c.parties == ("cbkit",) + ENGINE_NAMES


def test_urdfs_beyond_the_joint_limit_are_refused_before_they_are_read_whole(tmp_path):
    from cbkit.robotfile import MAX_JOINTS

    n = MAX_JOINTS + 1
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(f'<joint name="j{i}" type="fixed"><parent link="l{i}"/><child link="l{i + 1}"/></joint>'
                     for i in range(n))
    path = tmp_path / "long.urdf"
    path.write_text(f'<robot name="long">{links}{joints}</robot>')
    one_line_error(cli(["table", path]), "long.urdf", f"{n:,} joints", "MAX_JOINTS")


def test_a_urdf_limit_beyond_the_bound_is_read_as_unlimited_naming_the_file_and_each_joint():
    """iris.urdf's +-1e16 rad rotors: urdfdom and every engine read them, so cbkit does too
    (issue 35), as unlimited, with one warning a joint naming the file and the joint."""
    from cbkit.converters.example_robots import example_robot_urdf

    path = example_robot_urdf("iris_description/robots/iris.urdf")
    result = cli(["table", path])
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr[-400:]
    warnings = [ln for ln in result.stderr.splitlines() if ln.startswith("cbkit: warning:")]
    assert len(warnings) == 4, result.stderr[-800:]
    for k, line in enumerate(warnings):
        assert f"iris.urdf: joint 'iris__rotor_{k}_joint': key 'limit': [-1e+16, 1e+16] past 1e+06 rad" in line, line
        assert "read as unlimited" in line and line.count(f"iris__rotor_{k}_joint") == 1, line


def test_a_chain_urdf_origin_beyond_the_bound_names_the_joint(tmp_path):
    path = tmp_path / "far.urdf"
    path.write_text('<robot name="far"><link name="a"/><link name="b"/>'
                    '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><origin xyz="1e300 0 0"/>'
                    '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>')
    for extra in ([], ["--tip", "b"]):
        one_line_error(cli(["table", path, *extra]), "far.urdf: joint 'j1': key 'origin':")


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
        robot = quiet_import(moved, base_link="world", tip_link=tip)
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
