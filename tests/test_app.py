"""``cbkit app``'s model without a browser: state in, values out, checked against cbkit's
own functions called directly, against Pinocchio (the cross-check), and against
hand-built robots (the table's edits); files written, refused, read back."""

from __future__ import annotations

import csv
import dataclasses
import math

import numpy as np
import pytest

import cbkit
from cbkit.app.model import ROBOT_FILE_MARK, AppModel, CrossCheck, ReplaceRefused, parse_field
from cbkit.errors import RobotFileError

from tests.helpers import BUNDLED, cli, random_states

pytest.importorskip("viser", reason="the app extra (viser) is not installed")


def _move_to(model: AppModel, q, qd, qdd) -> None:
    """Enter a state the way the sliders and fields do: in file units (deg or m)."""
    shown = np.where(model.robot.is_revolute_variable, np.rad2deg(q), q)
    rates = np.where(model.robot.is_revolute_variable, np.rad2deg(qd), qd)
    accs = np.where(model.robot.is_revolute_variable, np.rad2deg(qdd), qdd)
    for k in range(model.robot.dof):
        model.set_variable(k, shown[k])
        model.set_rate(k, rates[k], accs[k])


@pytest.mark.parametrize("name", BUNDLED)
def test_readouts_are_cbkits_kinematics_and_both_formulations(name):
    model = AppModel(name)
    robot = cbkit.load_robot(name)
    assert model.robot == robot
    q, qd, qdd = random_states(robot, 4, seed=22)
    for s in range(4):
        _move_to(model, q[s], qd[s], qdd[s])
        out = model.readouts()
        np.testing.assert_allclose(out.q, q[s], rtol=1e-13, atol=1e-15)  # deg -> rad and back
        k = cbkit.forward_kinematics(robot, q[s], qd[s], qdd[s])
        np.testing.assert_allclose(out.position, k.positions[-1], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out.velocity, k.velocities[-1], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out.acceleration, k.accelerations[-1], rtol=1e-12, atol=1e-12)
        for f in ("exact", "thesis"):
            d = cbkit.inverse_dynamics(robot, q[s], qd[s], qdd[s], formulation=f)
            got = getattr(out, f)
            np.testing.assert_allclose(got.tau, d.tau, rtol=1e-11, atol=1e-9)
            np.testing.assert_allclose(got.forces, d.forces, rtol=1e-11, atol=1e-9)
            np.testing.assert_allclose(got.moments, d.moments, rtol=1e-11, atol=1e-9)
        # the bars show two different things: the thesis formulation is not the exact one
        assert not np.allclose(out.exact.tau, out.thesis.tau)


def test_sliders_stay_within_the_limits_and_default_to_the_thesis_unity():
    model = AppModel("cincinnati_t3")
    assert np.array_equal(model.q, model.robot.home)
    assert np.array_equal(model.qd, np.ones(6)) and np.array_equal(model.qdd, np.ones(6))
    model.set_variable(2, 30.0)  # theta3's limits are [-150, 0] deg
    assert model.q[2] == model.robot.limits[2, 1] == 0.0
    model.set_variable(2, -400.0)
    assert model.q[2] == model.robot.limits[2, 0] == pytest.approx(math.radians(-150.0))
    model.set_variable(0, 12.5)
    assert model.q[0] == math.radians(12.5)
    model.set_rate(1, 90.0, -45.0)
    assert (model.qd[1], model.qdd[1]) == (math.radians(90.0), math.radians(-45.0))


def test_scene_is_the_drawing_of_cbkit_draw():
    model = AppModel("unimate_2000")
    q, _, _ = random_states(model.robot, 1, seed=3)
    _move_to(model, q[0], np.zeros(model.robot.dof), np.zeros(model.robot.dof))
    sc = model.scene()
    k = cbkit.forward_kinematics(model.robot, q[0])
    np.testing.assert_allclose(sc.frames, k.frames, atol=1e-12)
    np.testing.assert_allclose(sc.coms, k.com_positions, atol=1e-12)
    np.testing.assert_allclose(sc.end_effector, k.positions[-1], atol=1e-12)
    from cbkit.drawing import link_polyline

    for mine, theirs in zip(sc.links, link_polyline(model.robot, k.frames)):
        np.testing.assert_allclose(mine, theirs, atol=1e-12)


def test_trajectory_runs_one_joint_through_its_range_the_others_held():
    model = AppModel("cincinnati_t3")
    tr = model.trajectory("theta3", steps=7)
    robot = model.robot
    lo, hi = robot.limits[2]
    assert tr.values[0] == lo and tr.values[-1] == hi
    for s in range(7):  # state by state, by hand
        q = robot.home.copy()
        q[2] = lo + (hi - lo) * s / 6
        k = cbkit.forward_kinematics(robot, q, np.ones(6), np.ones(6))
        np.testing.assert_allclose(tr.positions[s], k.positions[-1], atol=1e-12)
        np.testing.assert_allclose(tr.velocities[s], k.velocities[-1], atol=1e-12)
        np.testing.assert_allclose(tr.accelerations[s], k.accelerations[-1], atol=1e-12)


def test_sweep_is_the_dynamic_sweep_of_both_formulations():
    model = AppModel("bendix_aa_cnc")
    sweeps = model.sweep(steps=9)
    for f in ("thesis", "exact"):
        ref = cbkit.dynamic_sweep(model.robot, steps=9, formulation=f)
        assert sweeps[f].variable == ref.variable
        np.testing.assert_allclose(sweeps[f].dynamics.tau, ref.dynamics.tau, rtol=1e-12, atol=1e-9)


# ----------------------------------------------------------------------------- the table


def test_an_edited_c_b_parameter_is_the_robot_built_by_hand():
    model = AppModel("cincinnati_t3")
    original = model.robot
    assert model.set_field(2, "r", "1.2") is True
    hand = dataclasses.replace(original, joints=tuple(dataclasses.replace(j, r=1.2) if i == 1 else j
                                                     for i, j in enumerate(original.joints)))
    assert model.robot == hand
    k = cbkit.forward_kinematics(hand, model.q, model.qd, model.qdd)
    np.testing.assert_allclose(model.readouts().position, k.positions[-1], atol=1e-12)
    np.testing.assert_allclose(model.scene().frames, cbkit.forward_kinematics(hand, model.q).frames, atol=1e-12)
    assert not np.allclose(model.readouts().position,
                           cbkit.forward_kinematics(original, model.q).positions[-1])  # the drawing moved
    # an angle field is in degrees, as in the robot file
    assert model.set_field(4, "alpha", "-90") is True
    assert model.robot.joints[3].alpha == math.radians(-90.0)


def test_an_invalid_mass_shows_its_message_and_keeps_the_last_valid_robot():
    model = AppModel("cincinnati_t3")
    before = model.robot
    assert model.set_field(2, "mass", "-3") is False
    assert "must be >= 0" in model.errors[(2, "mass")]
    assert model.robot == before  # the drawing and readouts keep the last valid robot
    assert model.document["joints"][1]["mass"] == -3.0  # what was typed is kept
    assert model.field_text(2, "mass") == "-3"
    assert model.set_field(2, "mass", "heavy") is False
    assert "must be a number" in model.errors[(2, "mass")]
    with pytest.raises(RobotFileError, match="joint 2, key 'mass'"):
        model.save("never-written.toml")
    assert model.set_field(2, "mass", "7.5") is True
    assert model.errors == {}
    assert model.robot.links[1].mass == 7.5
    d = cbkit.inverse_dynamics(model.robot, model.q, model.qd, model.qdd)
    np.testing.assert_allclose(model.readouts().exact.tau, d.tau, rtol=1e-12)
    assert not np.allclose(d.tau, cbkit.inverse_dynamics(before, model.q, model.qd, model.qdd).tau)


JUNK = ["", "  ", "abc", "nan", "inf", "-inf", "1e400", "-1", "0", "[1, 2", "1,2,3,4,5,6,7", "0x10", "1;2",
        "[]", "1e-400", "--5", "\u00e9", "'1'", "1e308"]


@pytest.mark.parametrize("name", ["cincinnati_t3", "space_shuttle_rms"])
def test_no_text_in_any_field_raises(name):
    """A bad table never crashes: every field, every junk text: a bool and messages."""
    rng = np.random.default_rng(5)
    model = AppModel(name)
    fields = [(None, k) for k in ("name", "gravity", "payload")]
    fields += [(i, k) for i, e in enumerate(model.document["joints"], 1) for k in e if k != "type"]
    for joint, key in fields:
        keep = model.field_text(joint, key)
        for text in rng.permutation(JUNK)[:8]:
            ok = model.set_field(joint, key, str(text))
            assert isinstance(ok, bool)
            if not ok:
                assert model.errors, (joint, key, text)
            model.readouts()  # the last valid robot still answers
        assert model.set_field(joint, key, keep) is True, (joint, key, model.errors)
    assert model.robot == cbkit.load_robot(name)


def test_joint_type_and_rows():
    model = AppModel("ibm_7576_scara")
    dof = model.robot.dof
    assert model.set_joint_type(2, "S") is True, model.errors
    assert model.robot.joints[1].type is cbkit.JointType.S and model.robot.dof == dof + 1
    assert "a" in model.document["joints"][1] and "h" not in model.document["joints"][1]
    assert model.set_joint_type(2, "R") is True, model.errors
    assert model.robot.dof == dof
    assert model.add_joint() is True and model.robot.n == 5 and len(model.q) == model.robot.dof
    assert model.remove_joint(5) is True and model.robot.n == 4


def test_problems_of_the_sweep_and_spaces_tables_are_all_listed():
    model = AppModel("cincinnati_t3")
    assert model.remove_joint(6) is False  # [spaces] fixes theta6, which is gone
    listed = [m for (j, k), m in model.errors.items() if k.startswith("problem ")]
    assert listed and all("theta6" in m for m in listed)
    assert len(listed) == sum("theta6" in p for p in _problems_of_t3_without_joint_6())
    with pytest.raises(RobotFileError, match="theta6"):
        model.save("never.toml")


def _problems_of_t3_without_joint_6():
    import tomllib

    import tomli_w

    doc = tomllib.loads(cbkit.robot_to_toml(cbkit.load_robot("cincinnati_t3")))
    del doc["joints"][5]
    with pytest.raises(RobotFileError) as exc:
        cbkit.robot_from_toml(tomli_w.dumps(doc))
    return exc.value.problems


def test_parse_field_keeps_what_is_not_a_number():
    assert parse_field("mass", " 2.5 ") == 2.5
    assert parse_field("inertia", "[1, 2 3;4 5 6]") == [1, 2, 3, 4, 5, 6]
    assert parse_field("mass", "two") == "two"
    assert parse_field("mu", "") is None
    assert parse_field("name", " T3 ") == "T3"


# ----------------------------------------------------------------------------- cross-check


@pytest.mark.parametrize("name", BUNDLED)
def test_cross_check_is_pinocchio_beside_cbkit(name):
    from cbkit.validation.pinocchio_ref import PinocchioReference
    import pinocchio as pin

    model = AppModel(name)
    q, qd, qdd = random_states(model.robot, 1, seed=11)
    _move_to(model, q[0], qd[0], qdd[0])
    c = model.cross_check(engines=("pinocchio",))
    assert c.agree, c.badge
    assert c.badge.startswith("agree (pinocchio")
    ref = PinocchioReference(model.robot)
    np.testing.assert_allclose(c.tau["pinocchio"], ref.rnea(model.q, model.qd, model.qdd), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(c.tau["cbkit"], ref.rnea(model.q, model.qd, model.qdd), rtol=1e-9, atol=1e-8)
    M = pin.crba(ref.model, ref.data, ref.to_pin(model.q))
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(c.mass_matrix["pinocchio"], M[np.ix_(ref.index, ref.index)], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c.mass_matrix["cbkit"], M[np.ix_(ref.index, ref.index)], rtol=1e-9, atol=1e-9)


def test_the_badge_says_disagree_beyond_tolerance():
    tol = {"tau": 1e-9, "mass_matrix": 1e-9}
    ok = CrossCheck({}, {}, {"pinocchio": {"tau": 1e-14, "mass_matrix": 2e-15}}, {}, (), tol)
    assert ok.agree and ok.badge == "agree (pinocchio; largest error 1.0e-14)"
    bad = CrossCheck({}, {}, {"mujoco": {"tau": 3e-6, "mass_matrix": 0.0}}, {}, ("limits at theta2: ...",), tol)
    assert not bad.agree and bad.badge == "disagree: limits at theta2: ..."
    none = CrossCheck({}, {}, {}, {"drake": "not installed"}, (), tol)
    assert not none.agree and "drake: not installed" in none.badge


# ----------------------------------------------------------------------------- files


def test_save_is_atomic_marked_and_reads_back(tmp_path):
    model = AppModel("unimate_2000")
    model.set_field(3, "r", "0.25")
    path = model.save(tmp_path / "u.toml")
    assert path.read_text().startswith(ROBOT_FILE_MARK)
    assert cbkit.load_robot(path) == model.robot
    model.set_field(3, "r", "0.3")
    model.save(path)  # the app's own file: replaced without asking
    assert cbkit.load_robot(path).joints[2].r == 0.3
    assert [p.name for p in tmp_path.iterdir()] == ["u.toml"]  # no temporary file left
    back = AppModel(str(path))
    assert back.robot == model.robot and back.source == path


def test_never_over_a_file_cbkit_did_not_write_without_asking(tmp_path):
    model = AppModel("cincinnati_t3")
    mine = tmp_path / "mine.toml"
    mine.write_text("# my notes\n")
    with pytest.raises(ReplaceRefused):
        model.save(mine)
    assert mine.read_text() == "# my notes\n"
    urdf = tmp_path / "mine.urdf"
    urdf.write_text("<robot name='x'/>")
    with pytest.raises(ReplaceRefused):
        model.export_urdf(urdf)
    assert urdf.read_text() == "<robot name='x'/>"
    model.save(mine, replace=True)  # the user said yes
    assert cbkit.load_robot(mine) == model.robot
    model.export_urdf(urdf, replace=True)
    model.export_urdf(urdf)  # now it is cbkit's: no question
    from cbkit.converters.urdf import frame_link_name

    back = AppModel()
    back.load(urdf, tip_link=frame_link_name(model.robot.n + 1))
    assert back.robot.dof == model.robot.dof


def test_outputs_figures_and_tables(tmp_path):
    model = AppModel("cincinnati_t3")
    files = model.write_outputs(tmp_path / "out", formats=("png",))
    names = {p.name for p in files}
    assert all(p.exists() and p.stat().st_size > 0 for p in files)
    assert "Cincinnati_Milacron_T3_pose.png" in names and "Cincinnati_Milacron_T3_curves.csv" in names
    with open(tmp_path / "out" / "Cincinnati_Milacron_T3_sweep_theta3_thesis.csv") as fh:
        rows = list(csv.reader(fh))
    ref = cbkit.dynamic_sweep(model.robot, formulation="thesis")
    tau = np.array([[float(v) for v in r[-6:]] for r in rows[1:]])
    np.testing.assert_allclose(tau, ref.dynamics.tau, rtol=1e-12)
    (tmp_path / "file").write_text("x")
    with pytest.raises(cbkit.CBKitError, match="not a folder"):
        model.write_outputs(tmp_path / "file")


def test_uploads_go_through_the_strict_parsers(tmp_path):
    model = AppModel()
    text = cbkit.robot_to_toml(cbkit.load_robot("bendix_aa_cnc")).replace("mass = 1", "mass = -1", 1)
    with pytest.raises(RobotFileError, match="up.toml: .*key 'mass'"):
        model.load_text(text, "up.toml")
    assert model.robot == cbkit.load_robot("cincinnati_t3")  # unchanged
    from cbkit.converters.urdf import frame_link_name

    urdf = cbkit.to_urdf(cbkit.load_robot("ibm_7576_scara"))  # branches at the tip: the payload link
    model.load_text(urdf, "u.urdf", tip_link=frame_link_name(cbkit.load_robot("ibm_7576_scara").n + 1))
    assert model.robot.dof == 4
    with pytest.raises(cbkit.CBKitError):
        model.load_text("<robot", "broken.urdf")


def test_cli_app_bad_input_is_one_line():
    r = cli(["app", "no_such_robot", "--no-browser"])
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no_such_robot" in r.stderr
    r = cli(["app", "--port", "70000", "--no-browser"])
    assert r.returncode == 2 and "--port must be from 0 to 65535" in r.stderr


@pytest.mark.slow
def test_cbkit_app_serves_on_loopback_and_stops_on_ctrl_c():
    """The command in a subprocess (a smoke test): it serves the page on 127.0.0.1, and
    SIGINT stops it with one line and exit status 130, the port free again."""
    import re
    import signal
    import socket
    import subprocess
    import sys
    import time
    import urllib.request

    proc = subprocess.Popen([sys.executable, "-m", "cbkit.cli", "app", "--no-browser", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = None
        deadline = time.monotonic() + 120
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            m = re.search(r"cbkit app: .* at (http://127\.0\.0\.1:(\d+))", line)
            if m:
                url, port = m.group(1), int(m.group(2))
        assert url is not None, proc.stderr.read() if proc.poll() is not None else "no address printed"
        page = urllib.request.urlopen(url, timeout=30).read().decode("utf-8", "replace")
        assert "<html" in page.lower()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1] == "cbkit: interrupted" and "Traceback" not in err
    with socket.socket() as s:  # the server let go of its port: a new server (SO_REUSEADDR, as servers bind) gets it
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
        s.listen()


# ----------------------------------------------------------------------------- the interface, without a browser


@pytest.fixture(scope="module")
def app():
    from cbkit.app.ui import App

    a = App(AppModel("cincinnati_t3"), port=0)
    yield a
    a.stop()


def test_the_page_shows_the_message_under_the_field(app):
    app._load("cincinnati_t3")
    app._edit(2, "mass", "-3")
    box = app._field_errors[(2, "mass")]
    assert box.visible and "must be &gt;= 0, got -3.0" in box.content
    assert not app._field_errors[(1, "mass")].visible
    assert "last valid robot" in app.table_msg.content
    app._edit(2, "mass", "6.8")
    assert not box.visible and app.table_msg.content == ""
    assert app.model.robot == cbkit.load_robot("cincinnati_t3")


def test_a_bug_in_a_callback_is_shown_not_raised(app, monkeypatch):
    def boom(k, value):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(app.model, "set_variable", boom)
    app._move(0, 10.0)  # does not raise: the server goes on
    assert "internal error in _move: ZeroDivisionError: a bug" in app.status.content


def test_saving_every_valid_edit_goes_to_the_users_file_only(app, tmp_path):
    app._load("cincinnati_t3")
    target = tmp_path / "auto.toml"
    app.save_path.value = str(target)
    app.autosave.value = True
    try:
        app._edit(3, "r", "1.1")
        assert cbkit.load_robot(target).joints[2].r == 1.1
        app._edit(3, "r", "-")  # invalid: nothing written
        assert cbkit.load_robot(target).joints[2].r == 1.1
        app._edit(3, "r", "1.2")
        assert cbkit.load_robot(target).joints[2].r == 1.2
    finally:
        app.autosave.value = False
    assert [p.name for p in tmp_path.iterdir()] == ["auto.toml"]


# ----------------------------------------------------------------------------- whole robots: trees, mimic, floating

def _example_urdf(*parts):
    """A URDF of example-robot-data (the cmeel prefix in site-packages), or skip."""
    import sysconfig
    from pathlib import Path

    path = Path(sysconfig.get_paths()["purelib"], "cmeel.prefix", "share", "example-robot-data", "robots", *parts)
    if not path.exists():
        pytest.skip(f"example-robot-data is not installed ({path} is absent)")
    return path


def test_a_urdf_tree_loads_whole_with_its_parents_names_and_mimic_joints():
    panda = _example_urdf("panda_description", "urdf", "panda.urdf")
    model = AppModel(panda)
    robot = cbkit.load_robot(panda)
    assert model.robot == robot and not robot.is_chain and robot.coupled
    assert model.is_tree
    # the table's tree columns: every joint's name, link and parent, the mimic coupling of the second finger
    finger2 = robot.joint_names.index("panda_finger_joint2") + 1
    assert model.joint_keys(finger2)[:4] == ("name", "link", "parent", "mimic")
    assert model.field_text(finger2, "mimic") == "panda_finger_joint1, 1, 0"
    assert model.field_text(finger2, "parent") == robot.link_names[robot.joints[finger2 - 1].parent]
    assert model.field_text(finger2, "link") == "panda_rightfinger"
    # the sliders are q's entries (the mimic joint has none); readouts are cbkit's
    assert [robot.variable_names[k] for k in model.slider_variables()] == list(robot.variable_names)
    q, qd, qdd = random_states(robot, 1, seed=7)
    _move_to(model, q[0], qd[0], qdd[0])
    out = model.readouts()
    k = cbkit.forward_kinematics(robot, q[0], qd[0], qdd[0])
    np.testing.assert_allclose(out.position, k.positions[-1], rtol=1e-12, atol=1e-12)
    for f in ("exact", "thesis"):
        np.testing.assert_allclose(getattr(out, f).tau, cbkit.inverse_dynamics(robot, q[0], qd[0], qdd[0],
                                                                               formulation=f).tau, rtol=1e-11, atol=1e-9)
    assert len(model.scene().links) == robot.n  # every branch drawn


def test_editing_a_trees_mimic_and_parent_is_the_robot_built_by_hand():
    panda = _example_urdf("panda_description", "urdf", "panda.urdf")
    model = AppModel(panda)
    robot = cbkit.robot_from_toml(cbkit.robot_to_toml(model.robot), "the table")  # the form's, in file units
    finger2 = robot.joint_names.index("panda_finger_joint2") + 1
    assert model.set_field(finger2, "mimic", "panda_finger_joint1, 2, 0.001")
    j = robot.joints[finger2 - 1]
    hand = dataclasses.replace(robot, joints=tuple(
        dataclasses.replace(x, mimic=dataclasses.replace(j.mimic, multiplier=2.0, offset=0.001)) if i == finger2 - 1
        else x for i, x in enumerate(robot.joints)))
    assert model.robot == hand
    x = hand.coupling[0] @ model.q + hand.coupling[1]  # the tree coordinates: finger 2 = 2 finger 1 + 0.001 m
    assert x[hand.offsets[finger2 - 1]] == pytest.approx(2 * x[hand.offsets[robot.joint_names.index("panda_finger_joint1")]] + 0.001)
    # a parent that does not exist: its message beside the field, the last valid robot kept
    assert not model.set_field(finger2, "parent", "nowhere")
    assert "names a link 'nowhere' that does not exist" in model.errors[(finger2, "parent")]
    assert model.robot == hand
    assert not model.set_field(finger2, "mimic", "panda_finger_joint1, twice")
    assert "multiplier and offset must be finite numbers" in model.errors[(finger2, "mimic")]


def test_a_robot_file_with_parent_keys_is_a_tree_in_the_table(tmp_path):
    robot = cbkit.load_robot(_example_urdf("panda_description", "urdf", "panda.urdf"))
    path = tmp_path / "panda.toml"
    path.write_text(cbkit.robot_to_toml(robot))
    model = AppModel(path)
    assert model.robot == cbkit.load_robot(path) and model.is_tree
    out = model.save(tmp_path / "again.toml")
    assert cbkit.load_robot(out) == model.robot


def test_a_floating_base_is_shown_moved_and_not_edited(tmp_path):
    solo = _example_urdf("solo_description", "robots", "solo.urdf")
    model = AppModel("cincinnati_t3")
    model.load(solo, floating=True)
    robot = cbkit.load_robot(solo, floating=True)
    assert model.robot == robot and robot.floating
    assert model.document["joints"][0]["type"] == "X" and model.joint_keys(1)[:2] == ("name", "link")
    # sliders: the base's position and every joint, not the quaternion (kept unit)
    names = [robot.variable_names[k] for k in model.slider_variables()]
    assert names[:3] == ["root_joint.x", "root_joint.y", "root_joint.z"] and len(names) == robot.nq - 4
    assert model.slider_limits(0) == (-2.0, 2.0)
    before = model.readouts().position
    model.set_variable(0, 0.3)  # x of the base, m
    out = model.readouts()
    np.testing.assert_allclose(out.position - before, [0.3, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(out.exact.tau, cbkit.inverse_dynamics(robot, model.q, model.qd, model.qdd).tau,
                               rtol=1e-12, atol=1e-9)
    assert out.thesis is None and len(model.qd) == robot.nv == 14
    assert len(model.scene().links) == robot.n
    assert not model.editable
    with pytest.raises(cbkit.CBKitError, match="floating base's table is not edited"):
        model.set_field(2, "mass", "1")
    with pytest.raises(cbkit.CBKitError, match="Export URDF writes it"):
        model.save(tmp_path / "solo.toml")
    assert not (tmp_path / "solo.toml").exists()
    assert model.cross_check().refused and not model.cross_check().errors
    with pytest.raises(cbkit.CBKitError, match="only a URDF's base can be freed"):
        model.load("cincinnati_t3", floating=True)


def test_cross_check_of_a_tree_is_the_engines_beside_cbkit():
    model = AppModel(_example_urdf("panda_description", "urdf", "panda.urdf"))
    q, qd, qdd = random_states(model.robot, 1, seed=3)
    _move_to(model, q[0], qd[0], qdd[0])
    c = model.cross_check(engines=("pinocchio",))
    assert c.agree, c.badge
    np.testing.assert_allclose(c.tau["pinocchio"], c.tau["cbkit"], rtol=1e-8, atol=1e-8)


def test_the_form_of_a_tree_and_of_a_floating_base(app):
    panda = _example_urdf("panda_description", "urdf", "panda.urdf")
    app.float_in.value = False
    app._load(str(panda))
    assert "a tree, mimic joints" in app.title.content and app.status.content == ""
    finger2 = app.model.robot.joint_names.index("panda_finger_joint2") + 1
    app._edit(finger2, "parent", "nowhere")
    box = app._field_errors[(finger2, "parent")]
    assert box.visible and "does not exist" in box.content
    app._edit(finger2, "parent", app.model.field_text(finger2, "parent") or "panda_finger_joint2.origin")
    app.float_in.value = True
    try:
        app._load(str(_example_urdf("solo_description", "robots", "solo.urdf")))
    finally:
        app.float_in.value = False
    assert "floating base" in app.title.content and app.status.content == ""
    assert "the table is shown, not edited" in app.table_msg.content
    app._move(0, 0.25)
    assert app.status.content == "" and app.model.q[0] == 0.25
    app._load("cincinnati_t3")


# ----------------------------------------------------------------------------- safety (issue 22, item 8)

def test_the_server_listens_on_loopback_unless_asked_and_shares_nothing(app):
    import socket
    import urllib.request

    from cbkit.app import run

    assert app.server.get_host() == "127.0.0.1"
    assert urllib.request.urlopen(app.url, timeout=30).status == 200
    assert app.server.request_share_url() is None  # viser's relay would publish the page
    import inspect

    assert inspect.signature(run).parameters["host"].default == "127.0.0.1"
    # nothing answers on this machine's other addresses
    others = {a[4][0] for a in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)} - {"127.0.0.1"}
    for addr in others:
        if addr.startswith("127."):
            continue
        with socket.socket() as s:
            s.settimeout(2)
            assert s.connect_ex((addr, app.server.get_port())) != 0, addr


def test_files_are_written_only_where_the_user_chose(app, tmp_path, monkeypatch):
    work, chosen = tmp_path / "cwd", tmp_path / "chosen"
    work.mkdir()
    chosen.mkdir()
    monkeypatch.chdir(work)
    app._load("unimate_2000")
    app._edit(2, "r", "0.3")
    app._move(0, 12.0)
    app._refresh_dynamics()
    app._write("save", str(chosen / "u.toml"))
    app._write("urdf", str(chosen / "u.urdf"))
    app._write("outputs", str(chosen / "figs"))
    assert "Wrote" in app.out_msg.content
    assert list(work.iterdir()) == []  # nothing in the folder the app runs in
    assert sorted(p.name for p in chosen.iterdir()) == ["figs", "u.toml", "u.urdf"]
    written = {p.name for p in (chosen / "figs").iterdir()}
    assert written == {p.name for p in app.model.write_outputs(tmp_path / "again", app.dyn_var.value)}
    app._load("cincinnati_t3")


def test_a_bad_table_or_file_never_stops_the_server(app, tmp_path):
    import urllib.request

    app._load("cincinnati_t3")
    for key, junk in (("mass", "-1"), ("inertia", "1, 2"), ("limits", "10, -10"), ("theta", "nan"), ("h", "[[")):
        app._edit(1, key, junk)
        assert app._field_errors[(1, key)].visible, key
        app._edit(1, key, cbkit.robot_to_toml(cbkit.load_robot("cincinnati_t3")) and app.model.field_text(1, key))
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/></joint></robot>")
    app._load(str(bad))
    assert "Not loaded" in app.load_msg.content and str(bad) in app.load_msg.content
    app._load(str(tmp_path / "absent.toml"))
    assert "Not loaded" in app.load_msg.content
    assert urllib.request.urlopen(app.url, timeout=30).status == 200  # still serving
    app._move(0, 5.0)
    assert app.status.content == ""


def test_the_bundled_list_names_the_robot_loaded_or_says_a_file_is(app, tmp_path):
    """The list used to keep showing cincinnati_t3 while a URDF was loaded."""
    from cbkit.app.ui import _FROM_FILE

    app._load("unimate_2000")
    assert app.bundled.value == "unimate_2000" and _FROM_FILE not in app.bundled.options
    path = tmp_path / "arm.urdf"
    cbkit.write_urdf(cbkit.load_robot("ibm_7576_scara"), path)
    app._load(str(path))
    assert app.model.robot.n == cbkit.load_robot("ibm_7576_scara").n
    assert app.bundled.value == _FROM_FILE and app.bundled.options[0] == _FROM_FILE
    app._load_bundled()  # the placeholder is not a robot: a message, the URDF stays
    assert "Choose a bundled robot" in app.load_msg.content and app.model.source == path
    app.bundled.value = "cincinnati_t3"
    app._load_bundled()
    assert app.model.robot == cbkit.load_robot("cincinnati_t3") and app.bundled.value == "cincinnati_t3"
