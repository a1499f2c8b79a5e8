"""cbkit.drawing (``cbkit draw``): the chain drawn at a pose, a tree's labels and stars, and
the loop closures, by their numbers (the segments' end points, the labels' boxes), not pixels."""

from __future__ import annotations

import re

import numpy as np
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.drawing import draw, loop_segments

from tests.helpers import cli, png_has_content, FLOATING, quiet_import


def _loop_lines(fig) -> dict[str, np.ndarray]:
    """The dashed loop lines of a drawing: name -> (2, 3) end points read back from matplotlib."""
    ax = fig.axes[0]
    out = {}
    for line in ax.get_lines():
        if line.get_label().startswith("loop "):
            assert line.get_linestyle() == "--"
            out[line.get_label().removeprefix("loop ")] = np.array(line.get_data_3d()).T
    return out


def test_an_open_four_bar_draws_its_loop_between_the_two_frames():
    robot = cbkit.load_robot("four_bar")
    q = np.array([np.deg2rad(60.0), 0.0, 0.0])  # the tree's pose: coupler and rocker not solved
    fig = draw(robot, q)
    lines = _loop_lines(fig)
    (loop,) = robot.loops
    assert set(lines) == {loop.name}
    A, B = (cbkit.frame_pose(robot, q, f)[:3, 3] for f in loop.frames)
    np.testing.assert_allclose(lines[loop.name], np.stack([A, B]), atol=1e-12)
    gap = np.linalg.norm(B - A)
    assert gap > 0.1  # the loop is visibly open
    assert f"OPEN by {gap:.3g} m" in fig.axes[0].get_title()


def test_an_assembled_four_bar_draws_a_closed_loop():
    robot = cbkit.load_robot("four_bar")
    q = cbkit.assemble(robot, [np.deg2rad(60.0)])
    fig = draw(robot, q)
    seg = _loop_lines(fig)["coupler"]
    assert np.linalg.norm(seg[1] - seg[0]) < 1e-12
    A = cbkit.frame_pose(robot, q, robot.loops[0].frames[0])[:3, 3]
    np.testing.assert_allclose(seg[0], A, atol=1e-12)
    assert "1 loop closure (dashed cyan): closed" in fig.axes[0].get_title()


@pytest.mark.parametrize("name", ["stewart", "delta"])
def test_every_loop_of_a_parallel_robot_is_drawn_at_its_frames(name):
    robot = cbkit.load_robot(name)
    q = robot.home
    lines = _loop_lines(draw(robot, q))
    assert set(lines) == {loop.name for loop in robot.loops}
    for loop in robot.loops:
        expected = np.stack([cbkit.frame_pose(robot, q, f)[:3, 3] for f in loop.frames])
        np.testing.assert_allclose(lines[loop.name], expected, atol=1e-12)
    assert set(loop_segments(robot, q)) == set(lines)


def test_a_distance_loop_is_drawn_as_its_rod_and_a_coupling_not_at_all():
    from cbkit.model import Loop
    import dataclasses

    robot = cbkit.load_robot("four_bar")
    q = robot.home
    A, B = (cbkit.frame_pose(robot, q, f)[:3, 3] for f in robot.loops[0].frames)
    rod = Loop("rod", "distance", ("crank_link", "rocker_link"), length=0.2)
    gear = Loop("gear", "coupling", joints=("crank", "rocker"), ratio=2.0)
    robot2 = dataclasses.replace(robot, loops=robot.loops + (rod, gear))
    lines = _loop_lines(draw(robot2, q))
    assert set(lines) == {"coupler", "rod"}
    expected = np.stack([cbkit.frame_pose(robot2, q, f)[:3, 3] for f in rod.frames])
    np.testing.assert_allclose(lines["rod"], expected, atol=1e-12)


def test_draw_writes_the_chain_at_the_given_pose(tmp_path, saved_figures):
    """`cbkit draw` in degrees: the links drawn through the joint centres of forward
    kinematics at that pose, the end effector starred, equal axis spans, the pose printed
    in radians."""
    robot = cbkit.load_robot("cincinnati_t3")
    deg = [10.0, 40.0, -80.0, 20.0, 30.0, 0.0]
    out = tmp_path / "t3.png"
    r = cli(["draw", "cincinnati_t3", *deg, "-o", out])
    assert r.returncode == 0, r.stderr
    printed = [float(v) for v in re.search(r"q = \[([^\]]*)\]", r.stdout).group(1).split(",")]
    np.testing.assert_allclose(printed, np.round(np.deg2rad(deg), 6), atol=1e-12)
    fig = saved_figures["t3.png"]
    (ax,) = fig.axes
    assert ax.name == "3d"
    J = cbkit.forward_kinematics(robot, np.deg2rad(deg)).positions
    links = [np.array(line.get_data_3d()).T for line in ax.lines[:robot.n]]
    for i, seg in enumerate(links):  # link i from J_i to J_{i+1}
        np.testing.assert_allclose(seg[0], J[i], atol=1e-12)
        np.testing.assert_allclose(seg[-1], J[i + 1], atol=1e-12)
    spans = [np.diff(lim)[0] for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
    np.testing.assert_allclose(spans, spans[0], rtol=1e-9)
    for lim, axis in zip((ax.get_xlim(), ax.get_ylim(), ax.get_zlim()), range(3)):
        assert lim[0] <= J[:, axis].min() and J[:, axis].max() <= lim[1]
    assert "RRRRRR" in ax.get_title() and ax.get_xlabel() == "X [m]"
    png_has_content(out, (round(6.5 * 110), round(7 * 110)))


def test_draw_refuses_a_format_it_cannot_write(tmp_path):
    r = cli(["draw", "unimate_2000", "-o", tmp_path / "u.jpg"])
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "u.jpg" in r.stderr
    assert not (tmp_path / "u.jpg").exists()


@pytest.mark.parametrize("name, floating", [("solo12", True), ("talos_reduced", False)])
def test_draw_labels_a_tree_without_overprinting_and_stars_its_feet(name, floating, tmp_path):
    """``cbkit draw`` on Solo12 and Talos: the link labels written, as matplotlib renders
    them, overlap none of the others (they overprinted at coinciding joints); the title
    says how many were left out; the stars are the leaves' named frames (Solo12's feet),
    or the frames named with --frame."""
    from cbkit.drawing import draw, end_effector_frames

    path = example_robot_urdf(FLOATING[name])
    robot = quiet_import(path, floating=floating)
    from matplotlib.transforms import Bbox
    from mpl_toolkits.mplot3d import proj3d

    fig = draw(robot)
    fig.canvas.draw()
    ax = fig.axes[0]
    boxes = []  # each label as rendered: its anchor projected with the final view, its text's rendered size
    for t in ax.texts:
        x, y, _ = proj3d.proj_transform(t._x, t._y, t._z, ax.get_proj())
        X, Y = ax.transData.transform((x, y))
        size = t.get_window_extent()
        boxes.append(Bbox([[X, Y], [X + size.width, Y + size.height]]))
    assert len(boxes) >= 8
    for a in range(len(boxes)):
        for b in range(a + 1, len(boxes)):
            assert not boxes[a].overlaps(boxes[b]), (ax.texts[a].get_text(), ax.texts[b].get_text())
    moving = sum(j.type is not cbkit.JointType.F for j in robot.joints)
    assert fig.cbkit_labels_left_out == moving - len(ax.texts) > 0
    assert f"{fig.cbkit_labels_left_out} of {moving} link labels left out" in ax.get_title()
    if name == "solo12":
        assert end_effector_frames(robot) == ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")
    out = tmp_path / "drawn.png"
    r = cli(["draw", path, *(["--floating"] if floating else []), "--frame", robot.link_names[-1], "-o", out])
    assert r.returncode == 0 and out.stat().st_size > 1000, r.stderr
