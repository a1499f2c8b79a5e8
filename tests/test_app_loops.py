"""``cbkit app`` on a closed-chain mechanism (issue 34), without a browser: the sliders are
the actuated joints, a move assembles the mechanism (warm-started, so the assembly mode
follows the motion), a pose out of reach is refused with the loop and its residual and
the last good pose kept, bad values are refused in one line. References: the closure
residual and Jacobian of :mod:`cbkit.loops`, the four-bar's closed form (the rocker tip
as the intersection of two circles), finite differences of the app's own moves."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cbkit
from cbkit.app.model import AppModel
from cbkit.drawing import loop_segments
from cbkit.errors import InputError
from cbkit.loops import closure_jacobian, closure_residual, degrees_of_freedom
from cbkit.robotfile import bundled_mechanisms
from tests.helpers import cli

pytest.importorskip("viser", reason="the app extra (viser) is not installed")

#: each bundled mechanism's sliders (the actuated joints; a floating base's position) and mobility
SLIDERS = {"four_bar": (["crank"], 1), "slider_crank": (["crank"], 1), "five_bar": (["crank1", "crank2"], 2),
           "delta": (["arm1", "arm2", "arm3"], 3), "stewart": ([f"leg{i}" for i in range(1, 7)], 6),
           "cassie_knee": (["pelvis.x", "pelvis.y", "pelvis.z", "hip_pitch", "knee"], 8)}


def test_every_bundled_mechanism_is_known_here():
    assert set(SLIDERS) == set(bundled_mechanisms())


@pytest.mark.parametrize("name", sorted(SLIDERS))
def test_a_mechanism_loads_by_name_with_sliders_for_its_actuated_joints_only(name):
    model = AppModel(name)
    robot = cbkit.load_robot(name)
    assert model.robot == robot and model.is_mechanism and model.bundled == name
    sliders, mobility = SLIDERS[name]
    assert [robot.variable_names[k] for k in model.slider_variables()] == sliders
    c = model.closure()
    assert c.residual <= 1e-12 and np.abs(closure_residual(robot, model.q)).max() <= 1e-12
    assert c.dof.mobility == mobility == degrees_of_freedom(robot, model.q).mobility
    held = set(model.slider_variables()) | (set(range(3, 7)) if robot.floating else set())
    assert set(c.passive) == {robot.variable_names[k] for k in range(robot.nq) if k not in held}
    # the rates are the closed mechanism's: J_c qd = 0, and J_c qdd + Jdot_c qd = 0 via acceleration_closure
    np.testing.assert_allclose(closure_jacobian(robot, model.q) @ model.qd, 0.0, atol=1e-12)


def test_a_mechanism_refuses_floating_in_one_line_and_the_cli_exits_2():
    with pytest.raises(InputError, match="only a URDF's base can be freed"):
        AppModel("four_bar", floating=True)
    r = cli(["app", "four_bar", "--floating", "--no-browser", "--port", "0"])
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "four_bar" in r.stderr


@pytest.mark.parametrize("name", ["four_bar", "slider_crank", "five_bar", "delta", "stewart", "cassie_knee"])
def test_a_slider_move_assembles_the_mechanism_to_round_off(name):
    model = AppModel(name)
    robot = model.robot
    rng = np.random.default_rng(34)
    for _ in range(6):
        k = int(rng.choice(model.slider_variables()))
        lo, hi = model.slider_limits(k)
        shown = model.file_units(model.q)[k]
        step = 8.0 if robot.is_revolute_variable[k] else 0.02 * (hi - lo)  # a drag: near the current pose
        value = float(np.clip(shown + rng.uniform(-step, step), lo, hi))
        model.set_variable(k, value)
        assert model.problem is None
        expected = math.radians(value) if robot.is_revolute_variable[k] else value
        assert model.q[k] == pytest.approx(expected, abs=1e-15)  # the actuated value as given
        assert np.abs(closure_residual(robot, model.q)).max() <= 1e-12
        np.testing.assert_allclose(closure_jacobian(robot, model.q) @ model.qd, 0.0, atol=1e-11)
        out = model.readouts()  # the readouts at the assembled pose
        assert out.closure.residual <= 1e-12 and np.array_equal(out.q, model.q)


def _rocker_tips(crank: float) -> tuple[np.ndarray, np.ndarray]:
    """The four-bar's two assembly modes, closed form: the rocker tip at the intersections
    of the circle of the coupler (b about the crank tip) and of the rocker (c about its
    pivot); ordered by the side of the line crank tip -> pivot they lie on (left, right)."""
    a, b, c, d = 0.1, 0.35, 0.3, 0.4  # robots/mechanisms/four_bar.toml's source line
    P, O = a * np.array([math.cos(crank), math.sin(crank)]), np.array([d, 0.0])
    e = O - P
    L = float(np.linalg.norm(e))
    x = (b * b - c * c + L * L) / (2 * L)
    h = math.sqrt(b * b - x * x)
    mid, n = P + x * e / L, np.array([-e[1], e[0]]) / L
    return mid + h * n, mid - h * n


def _tip(model: AppModel) -> np.ndarray:
    return cbkit.frame_pose(model.robot, model.q, "rocker_tip")[:2, 3]


def _mode(model: AppModel) -> int:
    left, right = _rocker_tips(model.q[0])
    tip = _tip(model)
    return 0 if np.linalg.norm(tip - left) < np.linalg.norm(tip - right) else 1


def test_the_warm_start_follows_the_assembly_mode_the_user_chose():
    model = AppModel("four_bar")
    home = _mode(model)
    assert model.next_mode()  # the other mode at the same crank angle: the crossed four-bar
    assert _mode(model) == 1 - home and model.q[0] == model.robot.home[0]
    np.testing.assert_allclose(_tip(model), _rocker_tips(model.q[0])[1 - home], atol=1e-10)
    # a jump of 140 deg (Newton from the pose before, at once, lands in the open mode there), a whole turn
    # of the crank in drags of 15 deg, a jump of 170 deg: the crossed mode kept
    for value in [200.0, *np.arange(60.0, 360.0, 15.0), 175.0]:
        model.set_variable(0, float(value))
        assert model.problem is None and _mode(model) == 1 - home, value
        np.testing.assert_allclose(_tip(model), _rocker_tips(model.q[0])[1 - home], atol=1e-10)
    model.reset_pose()  # home again, in the file's mode
    assert _mode(model) == home and np.allclose(model.q, model.robot.home, atol=1e-12)


def test_the_rates_of_a_move_are_the_finite_difference_of_the_moves():
    model = AppModel("five_bar")
    model.set_rate(0, 30.0, 0.0)  # crank1 at 30 deg/s, crank2 at 1 rad/s (the default: the thesis' unity)
    model.set_variable(0, 95.0)
    q0, qd = model.q.copy(), model.qd.copy()
    h = 1e-4  # deg
    moved = []
    for sign in (1, -1):
        model.set_variable(0, 95.0 + sign * h)
        moved.append(model.q.copy())
    dq_dcrank = (moved[0] - moved[1]) / (2 * math.radians(h))
    model.set_variable(0, 95.0)
    np.testing.assert_allclose(model.q, q0, atol=1e-12)
    moved = []
    c2 = model.file_units(model.q)[2]
    for sign in (1, -1):
        model.set_variable(2, c2 + sign * h)
        moved.append(model.q.copy())
    dq_dcrank2 = (moved[0] - moved[1]) / (2 * math.radians(h))
    fd = dq_dcrank * math.radians(30.0) + dq_dcrank2 * 1.0
    np.testing.assert_allclose(qd, fd, rtol=1e-6, atol=1e-8)


def test_a_pose_that_cannot_be_assembled_says_so_and_keeps_the_last_good_pose():
    model = AppModel("stewart")
    k = model.robot.variable_names.index("leg1")
    model.set_variable(k, 0.85)  # reachable: a little longer than at home (0.837 m)
    good = model.q.copy()
    model.set_variable(k, 1.5)  # one leg at 1.5 m, the five others held: out of reach
    assert "cannot be assembled" in model.problem and "loop 'leg1'" in model.problem
    assert "residual" in model.problem and "leg1 = 0.85 m" in model.problem and "\n" not in model.problem
    assert np.array_equal(model.q, good)  # the last good pose kept
    out = model.readouts()
    assert out.closure.problem == model.problem and out.closure.residual <= 1e-12
    model.set_variable(k, 0.86)  # reachable again: the message goes
    assert model.problem is None and np.abs(closure_residual(model.robot, model.q)).max() <= 1e-12


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), 1e300, -1e12, "12", None, True])
def test_bad_slider_values_are_refused_in_one_line_and_change_nothing(value):
    model = AppModel("four_bar")
    q, qd = model.q.copy(), model.qd.copy()
    with pytest.raises(InputError) as e:
        model.set_variable(0, value)
    assert "\n" not in str(e.value) and "crank" in str(e.value)
    assert np.array_equal(model.q, q) and np.array_equal(model.qd, qd) and model.problem is None


def test_a_passive_joint_is_read_only():
    model = AppModel("four_bar")
    q = model.q.copy()
    with pytest.raises(InputError, match="rocker is a passive joint"):
        model.set_variable(2, 10.0)
    with pytest.raises(InputError, match="passive joint's rate"):
        model.set_rate(2, 10.0, 0.0)
    assert np.array_equal(model.q, q)


def test_the_scene_draws_the_loops_closed_and_the_trajectory_is_assembled():
    model = AppModel("four_bar")
    model.set_variable(0, 75.0)
    sc = model.scene()
    ref = loop_segments(model.robot, model.q)
    assert list(sc.loops) == ["coupler"]
    np.testing.assert_array_equal(sc.loops["coupler"], ref["coupler"])
    assert np.linalg.norm(np.diff(sc.loops["coupler"], axis=0)) <= 1e-12  # closed: the two ends at one point
    tr = model.trajectory("crank")
    assert np.isfinite(tr.q).all()  # the crank-rocker's crank turns fully
    assert np.abs(closure_residual(model.robot, tr.q)).max() <= 1e-12
    np.testing.assert_allclose(tr.q[:, 0], tr.values, atol=1e-15)
    for s in range(0, len(tr.values), 10):  # the followed frame's position at each assembled pose
        np.testing.assert_allclose(tr.positions[s], cbkit.frame_pose(model.robot, tr.q[s], tr.frame)[:3, 3],
                                   atol=1e-12)


def test_the_app_never_throws_on_a_mechanism_and_shows_the_refusal():
    from cbkit.app.ui import App

    app = App(AppModel("stewart"), port=0)
    try:
        k = app.model.robot.variable_names.index("leg1")
        app._move(k, 1.5)
        assert app.status.content == ""  # no internal error
        assert "cannot be assembled" in app.assembly_html.content and "leg1" in app.assembly_html.content
        app._move(k, float("nan"))
        assert app.status.content == "" and "finite number" in app.assembly_html.content
        app._load("four_bar")
        assert "mobility 1" in app.title.content and app.mode_button.visible
        app._mechanism("mode")
        assert app.status.content == "" and _mode(app.model) != _mode(AppModel("four_bar"))
        app._load("cincinnati_t3")
        assert not app.mode_button.visible and app.assembly_html.content == ""
    finally:
        app.stop()


def test_a_table_edit_that_breaks_the_mechanism_is_a_problem_and_the_last_valid_one_stays(tmp_path):
    model = AppModel("four_bar")
    model.set_variable(0, 80.0)
    assert model.set_field(1, "r", "0.12")  # a longer crank: still a crank-rocker, re-assembled at once
    assert model.robot.joints[0].r == 0.12 and np.abs(closure_residual(model.robot, model.q)).max() <= 1e-12
    assert model.q[0] == pytest.approx(math.radians(80.0), abs=1e-15)
    before = model.robot
    assert not model.set_field(1, "r", "2.0")  # 2 m: the coupler and rocker cannot reach it anywhere
    (problem,) = model.errors.values()
    assert "loop 'coupler'" in problem and "residual" in problem and "\n" not in problem
    assert model.robot is before and np.abs(closure_residual(model.robot, model.q)).max() <= 1e-12
    # the same file loaded: refused in one line, naming the loop
    from importlib import resources

    text = (resources.files("cbkit.robots") / "mechanisms" / "four_bar.toml").read_text(encoding="utf-8")
    path = tmp_path / "broken.toml"
    path.write_text(text.replace("r = 0.1\n", "r = 2.0\n", 1))
    with pytest.raises(InputError, match="loop 'coupler'") as e:
        model.load(str(path))
    assert "\n" not in str(e.value) and model.robot is before


def test_the_page_says_what_is_the_spanning_trees():
    from cbkit.app.ui import App

    app = App(AppModel("five_bar"), port=0)
    try:
        assert "loop closure (tip)" in app.table_msg.content and "kept from the file" in app.table_msg.content
        assert "spanning tree" in app.bars_html.content
        app._refresh_dynamics()
        assert "spanning tree is swept" in app.dyn_msg.content
    finally:
        app.stop()


@pytest.mark.parametrize("name", ["delta", "stewart"])
def test_a_parallel_robots_readouts_follow_its_platform(name):
    """The platform's origin is the P chain's (z, x, y: the variables pz/px/py or z/x/y of
    the files): the readouts against those passive variables and their closed rates."""
    model = AppModel(name)
    assert model.followed_frames() == ["platform"]
    rng = np.random.default_rng(7)
    for _ in range(3):
        k = int(rng.choice(model.slider_variables()))
        step = 3.0 if model.robot.is_revolute_variable[k] else 0.01
        model.set_variable(k, float(model.file_units(model.q)[k] + step))
        assert model.problem is None
        out = model.readouts()
        zxy = [0, 1, 2]  # the tree's first three joints: P along z, x, y
        np.testing.assert_allclose(out.position, model.q[zxy][[1, 2, 0]], atol=1e-12)
        np.testing.assert_allclose(out.velocity, model.qd[zxy][[1, 2, 0]], atol=1e-12)
        np.testing.assert_allclose(out.acceleration, model.qdd[zxy][[1, 2, 0]], atol=1e-12)
