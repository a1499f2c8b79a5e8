"""``cbkit app``'s model without a browser: state in, values out, checked against cbkit's
own functions called directly, against Pinocchio (the cross-check), and against
hand-built robots (the table's edits); files written, refused, read back."""

from __future__ import annotations

import csv
import html
import json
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
def test_cbkit_app_serves_with_its_token_and_stops_on_ctrl_c():
    """The command in a subprocess (a smoke test): on 0.0.0.0 it warns, serves the page
    to 127.0.0.1 with the printed URL's token (403 without), and SIGINT stops it with one
    line and exit status 130, the port free again."""
    import re
    import signal
    import socket
    import subprocess
    import sys
    import time
    import urllib.request

    import urllib.error

    # every interface (a random port), reached through 127.0.0.1 only
    proc = subprocess.Popen([sys.executable, "-m", "cbkit.cli", "app", "--no-browser", "--port", "0", "--host", "0.0.0.0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = None
        deadline = time.monotonic() + 120
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            m = re.search(r"cbkit app: .* at (http://127\.0\.0\.1:(\d+)/\?token=[\w.~-]+) ", line)
            if m:
                url, port = m.group(1), int(m.group(2))
        assert url is not None, proc.stderr.read() if proc.poll() is not None else "no address printed"
        page = urllib.request.urlopen(url, timeout=30).read().decode("utf-8", "replace")
        assert "<html" in page.lower()
        with pytest.raises(urllib.error.HTTPError) as exc:  # without the token: refused
            urllib.request.urlopen(url.split("?")[0], timeout=30)
        assert exc.value.code == 403
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1] == "cbkit: interrupted" and "Traceback" not in err
    assert [l for l in err.splitlines() if "warning" in l][0].startswith(  # after a compile notice, if any
        "cbkit: warning: serving on 0.0.0.0, beyond this machine"), err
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


def _check_frame_motion(robot, q, qd, qdd, points):
    """Each followed frame's position, velocity and acceleration against independent
    routes: ``frame_pose``, ``jacobian(frame=) @ qd``, and the second central difference
    of ``frame_pose`` along q(t) = q + qd t + qdd t^2 / 2 (q's entries: a fixed base)."""
    h = 1e-4
    for name, (p, v, a) in points.items():
        np.testing.assert_allclose(p, cbkit.frame_pose(robot, q, name)[:3, 3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(v, (cbkit.jacobian(robot, q, frame=name) @ qd)[:3], rtol=0, atol=1e-10)
        at = [cbkit.frame_pose(robot, q + qd * t + qdd * t * t / 2, name)[:3, 3] for t in (-h, 0.0, h)]
        np.testing.assert_allclose(a, (at[0] - 2 * at[1] + at[2]) / h**2, rtol=0, atol=2e-4 * (1 + np.abs(a).max()))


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
    # a tree's readouts follow its leaves with mass (the fingers), not "the last link"
    assert list(out.points) == ["panda_leftfinger", "panda_rightfinger"] == model.followed_frames()
    _check_frame_motion(robot, q[0], qd[0], qdd[0], out.points)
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


# ----------------------------------------------------------------------------- exposure and hangs (issue 31, items 12, 16-18)

def _root_model(tmp_path):
    root = tmp_path / "root"
    root.mkdir()
    return AppModel("cincinnati_t3", root=root), root


def test_a_path_outside_the_root_is_refused_before_anything_is_read_or_written(tmp_path, monkeypatch):
    import cbkit.app.model as app_model

    model, root = _root_model(tmp_path)
    read = []
    real_read = app_model.read_regular_file
    monkeypatch.setattr(app_model, "read_regular_file", lambda path, *a, **k: read.append(str(path)) or real_read(path, *a, **k))
    (tmp_path / "outside.toml").write_text(cbkit.robot_to_toml(cbkit.load_robot("unimate_2000")))
    (root / "link.toml").symlink_to(tmp_path / "outside.toml")  # a link inside that leads out
    for spec in ("/etc/shadow", str(tmp_path / "outside.toml"), "../outside.toml", "link.toml"):
        with pytest.raises(cbkit.CBKitError, match="outside the folder the app reads and writes in") as exc:
            model.load(spec)
        assert "\n" not in str(exc.value)
    assert read == [] and model.robot == cbkit.load_robot("cincinnati_t3")  # nothing read, the robot kept
    for write in (model.save, model.export_urdf, model.write_outputs):
        for spec in ("out/../../trav.toml", str(tmp_path / "trav.toml"), "/tmp/../" + str(tmp_path / "t.toml")):
            with pytest.raises(cbkit.CBKitError, match="outside the folder"):
                write(spec)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["outside.toml", "root"]
    # inside: relative to the root, not to the working folder
    monkeypatch.chdir(tmp_path)
    assert model.save("sub/../t3.toml") == root / "t3.toml" and cbkit.load_robot(root / "t3.toml") == model.robot
    model.load("t3.toml")
    assert model.source == root / "t3.toml" and read == [str(root / "t3.toml")]


def test_a_path_of_5000_characters_is_a_one_line_refusal(tmp_path):
    model, _ = _root_model(tmp_path)
    free = AppModel("cincinnati_t3")  # no root: the same rule
    for m in (model, free):
        for call in (m.load, m.save, m.export_urdf, m.write_outputs):
            with pytest.raises(cbkit.CBKitError, match="too long for a path") as exc:
                call("a" * 5000 + ".toml")
            text = exc.value.one_line()
            assert "\n" not in text and len(text) < 300 and "5,005 characters" in text
        with pytest.raises(cbkit.CBKitError, match="control characters"):
            m.save("x\x9b[2J.toml")


def test_save_onto_a_pipe_or_a_device_is_refused_at_once_and_later_saves_work(tmp_path):
    import os
    import threading

    model = AppModel("cincinnati_t3")
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    outcome = []

    def attempt():
        for target in (fifo, "/dev/null"):
            try:
                model.save(target)
                outcome.append("written")
            except cbkit.CBKitError as exc:
                outcome.append(exc.one_line())
        outcome.append(str(model.save(tmp_path / "after.toml")))

    worker = threading.Thread(target=attempt, daemon=True)
    worker.start()
    worker.join(60)  # a guard against the old hang (a blocked read of the FIFO's mark), not a timing
    assert not worker.is_alive(), "the save onto a FIFO blocked"
    assert "a pipe (FIFO), not a regular file" in outcome[0] and str(fifo) in outcome[0]
    assert "a character device, not a regular file" in outcome[1]
    assert outcome[2] == str(tmp_path / "after.toml") and cbkit.load_robot(tmp_path / "after.toml") == model.robot
    with pytest.raises(cbkit.CBKitError, match="a pipe"):
        model.export_urdf(fifo)


def test_an_error_while_writing_names_the_users_path_never_a_temporary_file(tmp_path, monkeypatch):
    import errno
    import os

    model = AppModel("cincinnati_t3")

    def refuse(src, dst):
        raise OSError(errno.EACCES, "Permission denied", str(src))  # the temporary file's name, as the OS gives it

    monkeypatch.setattr(os, "replace", refuse)
    for call, name in ((model.save, "x.toml"), (model.export_urdf, "x.urdf")):
        with pytest.raises(cbkit.CBKitError) as exc:
            call(tmp_path / name)
        text = exc.value.one_line()
        assert text == f"{tmp_path / name}: cannot write: Permission denied", text
    assert not [p for p in tmp_path.iterdir()]  # no temporary file left


def _deep_urdf(n: int) -> str:
    links = [f"<link name='l{i}'><inertial><mass value='1'/><inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' "
             "ixz='0' iyz='0'/></inertial></link>" for i in range(n + 1)]
    joints = [f"<joint name='j{i}' type='revolute'><parent link='l{i - 1}'/><child link='l{i}'/><origin xyz='0 0 0.1'/>"
              "<axis xyz='0 1 0'/><limit lower='-1' upper='1' effort='1' velocity='1'/></joint>" for i in range(1, n + 1)]
    return "<robot name='deep'>" + "".join(links + joints) + "</robot>"


def test_a_2000_deep_tree_and_a_huge_upload_are_refused_before_they_are_parsed(tmp_path, monkeypatch):
    import cbkit.converters.urdf_reader as reader
    from cbkit.app.model import MAX_APP_JOINTS
    from cbkit.files import MAX_MODEL_BYTES

    model = AppModel("cincinnati_t3")
    deep = tmp_path / "deep_2000.urdf"
    deep.write_text(_deep_urdf(2000))

    def parsed(*args, **kwargs):
        raise AssertionError("parsed")

    monkeypatch.setattr(reader, "parse_urdf", parsed)
    monkeypatch.setattr(cbkit, "from_urdf", parsed)
    for load in (lambda: model.load(str(deep)), lambda: model.load_text(deep.read_bytes(), "deep_2000.urdf")):
        with pytest.raises(cbkit.CBKitError, match=f"2,000 joints; the app shows at most {MAX_APP_JOINTS}"):
            load()
    big = b"<robot name='big'>" + b" " * (MAX_MODEL_BYTES + 1) + b"</robot>"
    with pytest.raises(cbkit.CBKitError, match="a robot file or URDF is at most 33,554,432 bytes"):
        model.load_text(big, "big.urdf")
    with pytest.raises(cbkit.CBKitError, match="not UTF-8 text"):
        model.load_text(b"\xff\xfe<robot", "bad.toml")
    assert model.robot == cbkit.load_robot("cincinnati_t3")
    monkeypatch.undo()
    small = AppModel("cincinnati_t3")
    small.load_text(_deep_urdf(MAX_APP_JOINTS), "deep.urdf")  # at the bound: taken
    assert small.robot.dof == MAX_APP_JOINTS


def test_names_from_a_file_are_escaped_in_the_page(app, tmp_path):
    from cbkit.app.model import shown_name

    assert shown_name("a\x9b[2J\x85\x7fb") == "a\\x9b[2J\\x85\\x7fb"
    urdf = tmp_path / "evil.urdf"
    urdf.write_text(_deep_urdf(2).replace("name='j1'", "name='&lt;img src=x onerror=alert(1)&gt;&#x9b;'"))
    app._load(str(urdf))  # a control character in a name: refused, and the refusal escaped
    assert "Not loaded" in app.load_msg.content and "<img" not in app.load_msg.content
    assert "\x9b" not in app.load_msg.content
    text = _deep_urdf(2).replace("name='j1'", "name='&lt;img src=x onerror=alert(1)&gt;'")
    urdf.write_text(text.replace("name='deep'", "name='&lt;b&gt;deep'"))
    app._load(str(urdf))
    assert app.model.robot.name == "<b>deep", app.load_msg.content
    page = app.readout_html.content + app.bars_html.content + app.title.content
    assert "<img" not in page and "&lt;img src=x onerror=alert(1)&gt;" in page
    assert "<b>deep" not in app.title.content
    app._load("cincinnati_t3")


# ----------------------------------------------------------------------------- frames, limits, meshes (issue 32, item 3)

def test_a_trees_readouts_follow_its_leaves_with_mass_or_the_frame_picked():
    solo = _example_urdf("solo_description", "robots", "solo12.urdf")
    model = AppModel(solo)
    robot = cbkit.load_robot(solo)
    assert model.followed_frames() == ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]
    before = model.readouts().points
    model.set_variable(robot.variable_names.index("FL_HFE"), 30.0)  # deg: the front left leg moves, only it
    after = model.readouts().points
    moved = {f for f in before if np.abs(after[f][0] - before[f][0]).max() > 1e-6}
    assert moved == {"FL_FOOT"}
    q, qd, qdd = random_states(robot, 1, seed=11)
    _move_to(model, q[0], qd[0], qdd[0])
    _check_frame_motion(robot, q[0], qd[0], qdd[0], model.readouts().points)
    assert model.frame_choices()[0] == "every leaf with mass" and "FL_LOWER_LEG" in model.frame_choices()
    model.set_follow("FL_LOWER_LEG")
    out = model.readouts()
    assert list(out.points) == ["FL_LOWER_LEG"]
    _check_frame_motion(robot, q[0], qd[0], qdd[0], out.points)
    tr = model.trajectory("FL_KFE", steps=5)  # the trajectory follows the picked frame
    Q = np.tile(q[0], (5, 1))
    Q[:, robot.variable_names.index("FL_KFE")] = tr.values
    np.testing.assert_allclose(tr.positions, cbkit.frame_pose(robot, Q, "FL_LOWER_LEG")[:, :3, 3], atol=1e-12)
    assert tr.frame == "FL_LOWER_LEG"
    with pytest.raises(cbkit.CBKitError, match="no frame named"):
        model.set_follow("nowhere")
    model.set_follow(None)
    assert len(model.readouts().points) == 4
    t3 = AppModel("cincinnati_t3")  # a chain: its end effector, as before
    assert t3.followed_frames() == [None] and t3.frame_choices()[0] == "end effector (C-B frame 7)"
    np.testing.assert_allclose(t3.readouts().position, cbkit.forward_kinematics(t3.robot, t3.q).positions[-1], atol=0)


def test_a_link_fixed_to_the_base_is_never_a_default_frame(tmp_path):
    from cbkit.model import BASE, Joint, JointType

    body = "<inertial><mass value='1'/><inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/></inertial>"
    arm = cbkit.from_urdf(f"<robot name='scout'><link name='base'>{body}</link><link name='arm'>{body}</link>"
                          f"<link name='hand'>{body}</link><joint name='shoulder' type='revolute'><parent link='base'/>"
                          "<child link='arm'/><origin xyz='0 0 0.3'/><axis xyz='0 1 0'/><limit lower='-1' upper='1' "
                          "effort='1' velocity='1'/></joint><joint name='wrist' type='fixed'><parent link='arm'/>"
                          "<child link='hand'/><origin xyz='0 0 0.4'/></joint></robot>")
    laser = Joint(JointType.F, theta=0.0, h=0.1, r=0.2, alpha=0.0, beta=0.0, parent=BASE, name="laser_mount")
    scout = dataclasses.replace(arm, joints=arm.joints + (laser,),  # a leaf with mass, fixed to the base
                                links=arm.links + (dataclasses.replace(arm.links[-1], name="laser"),))
    (tmp_path / "scout.toml").write_text(cbkit.robot_to_toml(scout))
    model = AppModel(tmp_path / "scout.toml")
    assert model.robot.link_names[model.robot.leaves[-1]] == "laser" and model.robot.links[-1].mass > 0
    assert model.followed_frames() == ["hand"]
    tiago = _example_urdf("tiago_description", "robots", "tiago.urdf")
    model = AppModel(tiago)
    r = model.robot
    defaults = model.followed_frames()
    assert defaults and "rgbd_laser_link" not in defaults
    for name in defaults:  # each is moved by some joint: its position changes with one variable
        _, link, _ = __import__("cbkit.kinematics", fromlist=["resolve_frame"]).resolve_frame(r, name)
        assert any(r.joints[j].type.value not in ("F", "X") for j in r.ancestors[link]), name


def test_sliders_read_as_the_files_limits(tmp_path):
    urdf = tmp_path / "limits.urdf"
    body = ("<inertial><mass value='1'/><inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/>"
            "</inertial>")
    urdf.write_text(
        f"<robot name='lim'><link name='a'>{body}</link><link name='b'>{body}</link><link name='c'>{body}</link>"
        f"<link name='d'>{body}</link>"
        "<joint name='spin' type='continuous'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/></joint>"
        "<joint name='wide' type='revolute'><parent link='b'/><child link='c'/><origin xyz='0 0 0.2'/>"
        "<axis xyz='0 1 0'/><limit lower='-10' upper='10' effort='1' velocity='1'/></joint>"
        "<joint name='slide' type='prismatic'><parent link='c'/><child link='d'/><origin xyz='0 0 0.2'/>"
        "<axis xyz='0 0 1'/><limit lower='-0.1' upper='0.25' effort='1' velocity='1'/></joint></robot>")
    model = AppModel(urdf)
    names = model.robot.variable_names
    spin, wide, slide = (names.index(n) for n in ("spin", "wide", "slide"))
    assert model.slider_limits(spin) == (-180.0, 180.0) and model.slider_label(spin) == "spin [deg, no limit]"
    assert model.unlimited(spin) and not model.unlimited(wide)
    lo, hi = model.slider_limits(wide)  # the file's +-10 rad, in degrees, and said as the file says it
    assert (lo, hi) == (math.degrees(-10), math.degrees(10)) and model.slider_label(wide) == "wide [deg; file -10 .. 10 rad]"
    assert model.slider_limits(slide) == (-0.1, 0.25) and model.slider_label(slide) == "slide [m]"
    model.load(urdf, floating=True)
    assert model.slider_label(0) == "root_joint.x [m, no limit]" and model.slider_limits(0) == (-2.0, 2.0)
    t3 = AppModel("cincinnati_t3")  # a robot file: its limits, no "file" note
    assert t3.slider_label(0) == "theta1 [deg]"
    assert t3.slider_limits(0) == tuple(math.degrees(x) for x in t3.robot.limits[0])


def test_the_visual_meshes_sit_where_the_urdfs_own_kinematics_puts_them():
    """Each visual's pose against yourdfpy's forward kinematics of the same file (a
    second implementation), at a random state of the Panda."""
    import yourdfpy

    panda = _example_urdf("panda_description", "urdf", "panda.urdf")
    model = AppModel(panda)
    visuals, problems = model.visuals()
    assert problems == [] and len(visuals) == 11 and all(v.kind == "mesh" and v.file.is_file() for v in visuals)
    q, _, _ = random_states(model.robot, 1, seed=5)
    model.q = q[0].copy()
    ref = yourdfpy.URDF.load(str(panda), load_meshes=False, build_collision_scene_graph=False)
    ref.update_cfg({n: q[0][k] for k, n in enumerate(model.robot.variable_names)})
    poses = model.visual_poses()
    for v in visuals:
        np.testing.assert_allclose(poses[v.name], ref.get_transform(v.frame) @ v.origin, atol=1e-12, err_msg=v.name)


def test_a_missing_or_outside_mesh_is_named_and_package_uris_resolve(tmp_path, monkeypatch):
    import trimesh

    pkg = tmp_path / "ros" / "my_robot"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "urdf").mkdir()
    trimesh.creation.box(extents=(0.1, 0.2, 0.3)).export(pkg / "meshes" / "box.stl")
    text = _deep_urdf(2)
    visual = ("<visual><origin xyz='0 0 0.05'/><geometry><mesh filename='{}'/></geometry></visual>"
              "<visual><geometry><cylinder radius='0.02' length='0.1'/></geometry></visual>")
    text = text.replace("<link name='l1'>", "<link name='l1'>" + visual.format("package://my_robot/meshes/box.stl"))
    text = text.replace("<link name='l2'>", "<link name='l2'>" + visual.format("package://my_robot/meshes/gone.stl"))
    urdf = pkg / "urdf" / "r.urdf"
    urdf.write_text(text)
    model = AppModel(urdf)
    visuals, problems = model.visuals()
    kinds = sorted((v.frame, v.kind) for v in visuals)
    assert kinds == [("l1", "cylinder"), ("l1", "mesh"), ("l2", "cylinder")]
    assert next(v.file for v in visuals if v.kind == "mesh") == pkg / "meshes" / "box.stl"
    model.q = np.array([0.4, -0.7])
    shift = np.eye(4)
    shift[2, 3] = 0.05  # the visual's <origin>, on its link's frame
    mesh = next(v for v in visuals if v.kind == "mesh")
    np.testing.assert_allclose(model.visual_poses()[mesh.name], cbkit.frame_pose(model.robot, model.q, "l1") @ shift,
                               atol=1e-12)
    assert problems == ["l2: mesh package://my_robot/meshes/gone.stl: not found; the stick figure shows it"]
    elsewhere = tmp_path / "elsewhere" / "r.urdf"  # the package found through ROS_PACKAGE_PATH
    elsewhere.parent.mkdir()
    elsewhere.write_text(text)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ros"))
    assert sum(v.kind == "mesh" for v in AppModel(elsewhere).visuals()[0]) == 1
    held = AppModel(elsewhere, root=tmp_path / "elsewhere")  # a mesh outside the root is not read
    assert any("outside the folder the app reads in" in p for p in held.visuals()[1])
    uploaded = AppModel("cincinnati_t3")
    uploaded.load_text(text, "r.urdf")
    assert all("uploaded URDF's meshes cannot be found" in p for p in uploaded.visuals()[1])
    assert AppModel("cincinnati_t3").visuals() == ([], [])


def test_the_page_draws_meshes_beside_the_stick_figure_switchably(app):
    panda = _example_urdf("panda_description", "urdf", "panda.urdf")
    app._load(str(panda))
    meshes = [n for n in app._nodes if n.startswith("/meshes/")]
    assert len(meshes) == 11 and "/robot/links" in app._nodes and "11 visuals from the URDF" in app.mesh_msg.content
    app.show_stick.value = False
    app._redraw()
    assert not app._nodes["/robot/links"].visible and app._nodes["/meshes/0"].visible
    app.show_meshes.value = False
    app.show_stick.value = True
    app._redraw()
    assert app._nodes["/robot/links"].visible and not app._nodes["/meshes/0"].visible
    app.show_meshes.value = True
    app._follow("panda_link4")
    assert list(json.loads(html.unescape(app.readout_html.content.split("data-values='")[1].split("'")[0]))["frames"]) \
        == ["panda_link4"]
    assert app.status.content == ""
    app._load("cincinnati_t3")
    assert not [n for n in app._nodes if n.startswith("/meshes/")] or app.mesh_msg.content == ""


# ----------------------------------------------------------------------------- the server: host, token, root, Ctrl-C

def test_cli_host_is_checked_at_once():
    for bad in ("999.1.1.1", "example.com", ""):
        r = cli(["app", "--host", bad, "--no-browser"])
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "is not an IP address" in r.stderr, r.stderr
    from cbkit.app import check_host

    assert check_host("localhost") == "127.0.0.1" and check_host("0.0.0.0") == "0.0.0.0"
    r = cli(["app", "--root", "/no/such/folder", "--no-browser", "--port", "70000"])
    assert r.returncode == 2 and r.stderr.count("\n") == 1


def test_every_request_needs_the_token_and_beyond_loopback_it_warns(monkeypatch, capsys, tmp_path):
    """The server bound to 0.0.0.0 on a free port, reached through 127.0.0.1 only."""
    import urllib.error
    import urllib.request

    import cbkit.app.ui as ui
    from cbkit.app import run

    seen = {}
    monkeypatch.setattr(ui, "serve", lambda robot, **kw: seen.update(kw))
    monkeypatch.chdir(tmp_path)
    run(host="0.0.0.0", port=0, open_browser=False)
    err = capsys.readouterr().err
    assert err.startswith("cbkit: warning: serving on 0.0.0.0, beyond this machine") and err.count("\n") == 1
    assert seen["root"] == tmp_path.resolve() and len(seen["token"]) >= 32
    run(port=0, open_browser=False)  # loopback: no warning, no root unless given
    assert capsys.readouterr().err == "" and seen["root"] is None
    run(port=0, open_browser=False, root=tmp_path)
    assert seen["root"] == tmp_path.resolve()
    monkeypatch.undo()

    served = ui.App(AppModel("cincinnati_t3", root=tmp_path), host="0.0.0.0", port=0)
    try:
        port = served.server.get_port()
        assert served.url == f"http://127.0.0.1:{port}/?token={served.token}"
        base = f"http://127.0.0.1:{port}/"
        for url in (base, base + "?token=wrong", base + "index.html", base + f"?token={served.token[:-1]}"):
            with pytest.raises(urllib.error.HTTPError) as exc:
                urllib.request.urlopen(url, timeout=30)
            assert exc.value.code == 403 and b"needs its token" in exc.value.read()
        ok = urllib.request.urlopen(served.url, timeout=30)
        assert ok.status == 200 and f"cbkit_app_token_{port}={served.token}" in ok.headers["Set-Cookie"]
        cookie = urllib.request.Request(base + "index.html", headers={"Cookie": f"cbkit_app_token_{port}={served.token}"})
        assert urllib.request.urlopen(cookie, timeout=30).status == 200
        served._load("/etc/shadow")
        assert "outside the folder the app reads and writes in" in served.load_msg.content
        served._write("save", "out/../../trav.toml")
        assert "outside the folder" in served.out_msg.content and not (tmp_path.parent / "trav.toml").exists()
    finally:
        served.stop()


def test_the_serving_loop_stops_on_an_interrupt_a_library_swallowed():
    import threading

    from cbkit.app.ui import serve

    interrupted = threading.Event()
    started = []
    with pytest.raises(KeyboardInterrupt):
        serve("cincinnati_t3", port=0, open_browser=False, interrupted=interrupted,
              ready=lambda a: (started.append(a), interrupted.set()))
    assert len(started) == 1


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.5, 1.5, 6.0, 10.0])
def test_ctrl_c_while_the_app_starts_stops_it(delay):
    """SIGINT at moments of the start (importing, loading, making the server and the first
    views, where a library swallowed it): exit 130, one line, never left serving."""
    import signal
    import subprocess
    import sys
    import time

    proc = subprocess.Popen([sys.executable, "-m", "cbkit.cli", "app", "--no-browser", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    lines = [l for l in err.replace("\r", "\n").splitlines() if l.strip() and not l.startswith(("compiling", "cbkit: compiling"))]
    assert lines == ["cbkit: interrupted"], err


def test_ipv6_every_interface_works_or_is_refused_in_one_line():
    """``--host ::`` (printed nothing for 240 s): served, reached through ::1 only, with its
    token; or, where IPv6 is off, refused at once with the system's reason."""
    import urllib.error
    import urllib.request

    from cbkit.app import check_host
    from cbkit.app.ui import App

    try:
        host = check_host("::")
    except cbkit.CBKitError as exc:
        assert str(exc).startswith("--host ::: cannot serve on it here:") and "\n" not in str(exc)
        return
    served = App(AppModel("cincinnati_t3"), host=host, port=0)
    try:
        assert served.url.startswith("http://[::1]:")
        assert urllib.request.urlopen(served.url, timeout=30).status == 200
        with pytest.raises(urllib.error.HTTPError) as exc:
            urllib.request.urlopen(served.url.split("?")[0], timeout=30)
        assert exc.value.code == 403
    finally:
        served.stop()


def test_floating_base_and_tip_reach_the_app_as_in_every_robot_command(monkeypatch):
    import cbkit.app.ui as ui
    from cbkit.app import run
    from cbkit.cli import build_parser

    solo = _example_urdf("solo_description", "robots", "solo12.urdf")
    args = build_parser().parse_args(["app", str(solo), "--floating", "--tip", "FL_FOOT", "--root", ".",
                                      "--token", "a" * 16])
    assert (args.floating, args.tip, args.base, args.root, args.token) == (True, "FL_FOOT", None, ".", "a" * 16)
    seen = {}
    monkeypatch.setattr(ui, "serve", lambda robot, **kw: seen.update(kw, robot=robot))
    args.func(args)
    assert seen["floating"] and seen["tip_link"] == "FL_FOOT" and seen["token"] == "a" * 16
    with pytest.raises(cbkit.CBKitError, match="--token must be 16 to 256 characters"):
        run(port=0, token="short")
    model = AppModel(solo, floating=True)
    assert model.robot == cbkit.load_robot(solo, floating=True) and model.robot.floating
    chain = AppModel(solo, tip_link="FL_FOOT")
    assert chain.robot == cbkit.load_robot(solo, tip_link="FL_FOOT")
