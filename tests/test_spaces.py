"""Kinematic spaces and the sampled workspace."""

from __future__ import annotations

import csv
import tomllib
from dataclasses import replace
from importlib import resources
import math

import numpy as np
import pytest

import cbkit
from cbkit.cli import main
from cbkit.errors import InputError
from cbkit.model import Joint, JointType, Link, Robot
from cbkit.spaces import kinematic_spaces
from cbkit.workspace import end_effector_positions, maximum_reach, sample_workspace
from tests.helpers import BUNDLED, cli, png_has_content, T3


@pytest.mark.parametrize("name", BUNDLED)
def test_curves_are_forward_kinematics_of_the_table(name):
    """Each curve rebuilt here from the robot file's table (degrees) equals
    forward_kinematics; revolving about the base axis equals rotating about Z."""
    robot = cbkit.load_robot(name)
    spec = tomllib.loads((resources.files("cbkit.robots") / f"{name}.toml").read_text(encoding="utf-8"))["spaces"]
    spaces = kinematic_spaces(robot, resolution=9, revolutions=5)
    names = robot.variable_names
    si = lambda var, v: math.radians(v) if robot.is_revolute_variable[names.index(var)] else v  # noqa: E731
    assert len(spaces.curves) == len(spec["curves"])
    for curve, row in zip(spaces.curves, spec["curves"]):
        q = robot.home.copy()
        q[names.index(spec["base"])] = si(spec["base"], spec["base_value"])
        for var, v in {**spec.get("fixed", {}), **row["values"]}.items():
            q[names.index(var)] = si(var, v)
        Q = np.tile(q, (9, 1))
        Q[:, names.index(row["sweep"])] = np.linspace(si(row["sweep"], row["range"][0]), si(row["sweep"], row["range"][1]), 9)
        k = cbkit.forward_kinematics(robot, Q, np.ones_like(Q), np.ones_like(Q))
        np.testing.assert_allclose(curve.positions, k.positions[:, -1], atol=1e-14)
        np.testing.assert_allclose(curve.velocities, k.velocities[:, -1], atol=1e-13)
        np.testing.assert_allclose(curve.accelerations, k.accelerations[:, -1], atol=1e-12)
    # the base joint turns about Z_1 = Z: revolving the curve set is a rotation about Z
    c = spaces.curves[0]
    for m, phi in enumerate(spaces.angles):
        d = phi - c.q[0, spaces.base_index]
        Rz = np.array([[np.cos(d), -np.sin(d), 0], [np.sin(d), np.cos(d), 0], [0, 0, 1]])
        np.testing.assert_allclose(spaces.revolved_positions[0, m], c.positions @ Rz.T, atol=1e-12)


def test_t3_maximum_reach_by_hand():
    """The T3 reaches farthest from J_1 with the arm stretched straight up: joint 1 is
    h1 = 1.5 m above J_1, and links 2-5 line up (theta3 = theta4 = 0, both inside their
    limits) along X2 turned up by theta2 = 90 deg (its upper limit):
    1.5 + 1.067 + 1.067 + 0.205 + 0.369 = 4.208 m. No pose does better: |J_7 - J_2| is
    at most the sum of those four lengths, and J_2 is 1.5 m above J_1."""
    robot = cbkit.load_robot("cincinnati_t3")
    by_hand = 1.5 + 1.067 + 1.067 + 0.205 + 0.369
    straight_up = np.deg2rad([30, 90, 0, 0, 0, 0])
    np.testing.assert_allclose(np.linalg.norm(end_effector_positions(robot, straight_up[None])[0]), by_hand, atol=1e-12)
    sample = sample_workspace(robot, 20_000, rng=1)
    assert abs(sample.reach - by_hand) < 1e-6
    assert sample.reach <= by_hand + 1e-12


def test_positions_only_path_equals_forward_kinematics(random_chain):
    rng = np.random.default_rng(41)
    lim = random_chain.limits
    q = rng.uniform(lim[:, 0], lim[:, 1], (257, random_chain.dof))
    np.testing.assert_allclose(end_effector_positions(random_chain, q, chunk=100),
                               cbkit.forward_kinematics(random_chain, q).positions[:, -1], atol=1e-13)


def test_volume_of_a_cartesian_box():
    """Three orthogonal prismatic joints sweep a box of 1.0 x 0.8 x 0.6 m = 0.48 m^3."""
    robot = Robot(
        name="box",
        joints=(
            Joint(JointType.P, h=0.0, beta=math.pi / 2, limits=(0.0, 1.0)),     # along Z; Z2 -> X
            Joint(JointType.P, h=0.0, alpha=-math.pi / 2, limits=(0.0, 0.8)),  # along X; Z3 -> Y
            Joint(JointType.P, h=0.0, limits=(0.0, 0.6)),                      # along Y
        ),
        links=(Link(),) * 3,
    )
    sample = sample_workspace(robot, 300_000, rng=2, voxels_per_reach=60)  # voxel 0.04 m
    lo, hi = sample.volume_bounds
    assert lo <= 0.48 <= hi
    # the voxel estimate's error is about a boundary shell's half-fill noise: ~2 % at this voxel size
    assert abs(sample.volume - 0.48) < 0.03 * 0.48
    assert abs(sample.hull_volume - 0.48) < 0.01 * 0.48


def test_spaces_cli_writes_curves_figures_and_numbers(tmp_path, capsys, saved_figures, monkeypatch):
    assert main(["spaces", "ibm_7576_scara", "--out", str(tmp_path), "--resolution", "7", "--revolutions", "4",
                 "--samples", "5000", "--no-progress"]) == 0
    rows = list(csv.reader(open(tmp_path / "ibm_7576_scara_curves.csv")))
    assert len(rows) == 1 + 4 * 7 and rows[1][:2] == ["1", "theta2"] and float(rows[1][2]) == -136.0
    for space, number in (("workspace", "2_26"), ("velocity", "2_27"), ("acceleration", "2_28")):
        for panel, plane in zip("abc", ("xz", "yz", "xy")):  # the thesis' figure and panel in the name
            png_has_content(tmp_path / f"ibm_7576_scara_fig{number}{panel}_{space}_{plane}.png")
    # the XZ workspace panel draws one line per curve through the CSV's points
    (ax,) = saved_figures["ibm_7576_scara_fig2_26a_workspace_xz.png"].axes
    assert ax.get_title().startswith("Fig. 2.26a: IBM 7576 SCARA") and (ax.get_xlabel(), ax.get_ylabel()) == ("X [m]", "Z [m]")
    xz = np.array([[float(r[3]), float(r[5])] for r in rows[1:]])
    lines = [np.column_stack([line.get_xdata(), line.get_ydata()]) for line in ax.lines]
    assert len(lines) == 4
    for curve, line in enumerate(lines):
        np.testing.assert_allclose(line, xz[7 * curve:7 * curve + 7], atol=1e-12)
    assert (tmp_path / "ibm_7576_scara_fig2_31_workspace_ay.png").exists()
    assert (tmp_path / "ibm_7576_scara_workspace.json").exists()
    # other rates: the velocity space scales with them (here every rate doubled)
    fast = tmp_path / "fast"
    # this run is about the curves' numbers: its figures (checked above) are drawn, not rendered to files
    monkeypatch.setattr("cbkit.figures.save_figure_atomic", lambda fig, path: path)
    assert main(["spaces", "ibm_7576_scara", "--out", str(fast), "--resolution", "7", "--revolutions", "4",
                 "--rates", *["114.59155902616465"] * 3, "2", "--no-progress"]) == 0
    slow_rows = rows
    fast_rows = list(csv.reader(open(fast / "ibm_7576_scara_curves.csv")))
    head = slow_rows[0]
    vx = head.index(next(h for h in head if h.startswith("vx")))
    np.testing.assert_allclose([float(r[vx]) for r in fast_rows[1:]], [2 * float(r[vx]) for r in slow_rows[1:]], rtol=1e-12)
    html = (tmp_path / "ibm_7576_scara_workspace.html").read_text()
    assert "<canvas" in html and "sampled end-effector points" in html
    assert "maximum reach" in capsys.readouterr().out


def test_bad_spaces_table_is_reported(tmp_path):
    text = cbkit.robot_to_toml(cbkit.load_robot("ibm_7576_scara")).replace('sweep = "h3"', 'sweep = "h9"', 1)
    with pytest.raises(cbkit.RobotFileError, match=r"spaces, curve 3, key 'sweep'"):
        cbkit.robot_from_toml(text, "scara.toml")


def test_reach_refinement_never_worse():
    robot = cbkit.random_robot(5, types="RP")
    q0 = robot.home
    reach, q = maximum_reach(robot, q0)
    assert reach >= np.linalg.norm(end_effector_positions(robot, q0[None])[0]) - 1e-12


def test_robot_without_spaces_table_is_a_clear_error(tmp_path):

    path = tmp_path / "plain.toml"
    cbkit.write_robot(cbkit.random_robot(3), path)
    proc = cli(["spaces", str(path), "--out", str(tmp_path)])
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "no [spaces] table" in proc.stderr


def _curve_ends(robot):
    spaces = cbkit.kinematic_spaces(robot, resolution=3, revolutions=2)
    return [(c.positions[0], c.positions[-1]) for c in spaces.curves]


def test_rms_workspace_boundary_closes():
    """Table 2.6: curves 1-6 of the RMS bound its XZ workspace. With curve 6 read as
    theta4 from -120 to 0 (the printed '120/0' with a sign reconstructed), every end of
    curves 1-6 meets an end of another of them: exactly where the joint values agree,
    within 0.35 m where the table's 2 deg offsets (theta3 = 2 against 0) part them on a
    15 m arm. Read as 0/120, curve 6 ends 2.3 m from anything."""
    robot = cbkit.load_robot("space_shuttle_rms")
    ends = _curve_ends(robot)[:6]

    def gap(i, point):
        return min(np.linalg.norm(point - p) for j, pair in enumerate(ends) if j != i for p in pair)

    gaps = [gap(i, p) for i, pair in enumerate(ends) for p in pair]
    assert max(gaps) < 0.35, gaps
    assert sorted(gaps)[:6] == pytest.approx([0.0] * 6, abs=1e-9)  # curves 2-3, 3-4, 4-5, 5-6 meet exactly
    # the printed reading leaves the boundary open
    spec = robot.settings.spaces
    curves = list(spec.curves)
    curves[5] = replace(curves[5], range=(0.0, math.radians(120.0)))
    printed = replace(robot, settings=replace(robot.settings, spaces=replace(spec, curves=tuple(curves))))
    ends = _curve_ends(printed)[:6]
    assert max(gap(i, p) for i, pair in enumerate(ends) for p in pair) > 2.0


@pytest.mark.slow
def test_gallery_has_every_thesis_figure_the_docs_list(tmp_path, capsys):
    """docs/figures.md lists every thesis figure of chapters 2 and 3 that cbkit computes,
    with its file; `cbkit figures` writes each of them."""
    from pathlib import Path

    doc = (Path(__file__).parent.parent / "docs" / "figures.md").read_text()
    listed = {}
    for line in doc.splitlines():
        cells = [c.strip() for c in line.split("|")]
        if len(cells) > 4 and cells[1][:2] in ("2.", "3."):
            listed[cells[1]] = [f.strip("`") for f in cells[3].split(", ")]
    from cbkit.gallery import thesis_panels

    assert sorted(listed) == sorted(thesis_panels()) and len(listed) == 90  # one row a thesis panel
    assert main(["figures", "--out", str(tmp_path), "--resolution", "5", "--revolutions", "3", "--no-progress"]) == 0
    for number, files in listed.items():
        for f in files:
            png_has_content(tmp_path / f"{f}.png")
    for name in cbkit.bundled_robots():
        assert (tmp_path / f"{name}_pose.png").is_file()
    out = capsys.readouterr().out
    assert "90 thesis figures and panels (2.5a-3.13d), 2 panels of cbkit's own (2.27c, 2.28c)" in out


@pytest.mark.parametrize("name", cbkit.bundled_robots())
def test_drawing_follows_the_cb_table(name):
    """The drawn links are the C-B product: J_i, then h along z_i, then r (or, for S, a
    straight a) to J_{i+1}; the polyline ends at the frames of forward kinematics."""
    from cbkit.drawing import draw, link_polyline

    robot = cbkit.load_robot(name)
    frames = cbkit.forward_kinematics(robot, robot.home).frames
    for i, (joint, seg) in enumerate(zip(robot.joints, link_polyline(robot, frames))):
        np.testing.assert_allclose(seg[0], frames[i, :3, 3], atol=1e-12)
        np.testing.assert_allclose(seg[-1], frames[i + 1, :3, 3], atol=1e-12)
        if joint.type is JointType.S:
            assert np.linalg.norm(seg[1] - seg[0]) == pytest.approx(joint.a)
        else:
            assert np.linalg.norm(seg[1] - seg[0]) == pytest.approx(abs(joint.h), abs=1e-12)
            assert np.linalg.norm(seg[2] - seg[1]) == pytest.approx(abs(joint.r), abs=1e-12)
    fig = draw(robot)
    assert fig.axes and robot.name in fig.axes[0].get_title()


def test_end_effector_positions_chunk_is_checked_and_chunks_agree():
    from cbkit.workspace import end_effector_positions

    robot = cbkit.load_robot(T3)
    rng = np.random.default_rng(5)
    q = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (7, robot.dof))
    for bad in (-1, 0, 2.5, True, "3", None):
        with pytest.raises(InputError, match="chunk must be an integer >= 1"):
            end_effector_positions(robot, q, chunk=bad, backend="numpy")
    reference = cbkit.forward_kinematics(robot, q, backend="numpy").positions[:, -1]
    for chunk in (1, 2, 3, 7, 100):  # every chunking gives the full FK's end point, no uninitialised rows
        np.testing.assert_allclose(end_effector_positions(robot, q, chunk=chunk, backend="numpy"), reference,
                                   rtol=0, atol=1e-14)
