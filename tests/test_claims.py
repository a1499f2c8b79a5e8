"""Behaviour that had no test of its own (issue 25): `cbkit draw`, `cbkit figures` for one
robot, `cbkit dynamics --method/--formulation`, ``inertia_tensor``, ``validate_robot``,
``check_baseline_file``, ``write_urdf`` and ``URDFExportError``; and figures checked for
their content (axes, lines, data), not their file size."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest

import cbkit
from cbkit.converters.urdf import EXPORT_MARK, to_urdf, write_urdf
from cbkit.model import inertia_products, inertia_tensor
from tests.helpers import cli, png_has_content
from tests.thesis_reference import thesis_dynamics


# -- cbkit draw --------------------------------------------------------------------------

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


# -- cbkit figures for one robot, and sweep figures by content -------------------------

@pytest.fixture
def drawn_figures(monkeypatch):
    """Every figure cbkit saves, by file name, drawn but not rendered to a file, except the
    ones named in the returned dict's ``render`` set (the gallery test renders them all)."""
    import cbkit.drawing
    import cbkit.figures

    figures = {}
    render = set()
    for module in (cbkit.figures, cbkit.drawing):
        real = module.save_figure_atomic

        def keep(fig, path, real=real):
            figures[path.name] = fig
            return real(fig, path) if path.name in render else path

        monkeypatch.setattr(module, "save_figure_atomic", keep)
    return figures, render


def test_figures_of_one_robot_hold_the_sweep_data(tmp_path, drawn_figures):
    """`cbkit figures ibm_7576_scara`: the SCARA's thesis figures 2.26-2.31 and 3.10-3.11;
    each force panel has one axes, a thesis (solid) and an exact (dashed) line per joint,
    whose data are the sweep's joint forces. (One panel is rendered here; the slow
    gallery test renders every figure of every robot.)"""
    saved_figures, render = drawn_figures
    render.add("fig3_10a_force_x.png")
    r = cli(["figures", "ibm_7576_scara", "--out", tmp_path, "--resolution", "5", "--revolutions", "3", "--no-progress"])
    assert r.returncode == 0, r.stderr
    m = re.search(r"wrote (\d+) files in .*: (\d+) thesis figures and panels \((\S+)-(\S+)\)", r.stdout)
    assert m and (m.group(3), m.group(4)) == ("2.26a", "3.11d")
    html = [p.name for p in tmp_path.iterdir() if p.suffix == ".html"]
    assert int(m.group(1)) == len(saved_figures) + len(html)
    assert {f"fig3_1{n}{p}_{kind}_{c}.{ext}" for n, kind in ((0, "force"), (1, "moment"))
            for p, c in zip("abcd", ("x", "y", "z", "res")) for ext in ("png", "svg")} <= set(saved_figures)
    assert "ibm_7576_scara_pose.png" in saved_figures
    robot = cbkit.load_robot("ibm_7576_scara")
    _, k, q, qd, qdd = cbkit.sweep.sweep_states(robot)
    for panel, comp in zip("abc", range(3)):
        fig = saved_figures[f"fig3_10{panel}_force_{'xyz'[comp]}.png"]
        ax = fig.axes[0]  # (each formulation its own panel where their scales part by more than 2)
        assert fig._suptitle is not None and fig._suptitle.get_text().startswith(f"Fig. 3.10{panel}: IBM 7576 SCARA") \
            or ax.get_title().startswith(f"Fig. 3.10{panel}: IBM 7576 SCARA")
        data = [line for a in fig.axes for line in a.lines if len(line.get_xdata())]
        assert len(data) == 2 * robot.n
        solid = [line for line in data if line.get_linestyle() == "-"]
        dashed = [line for line in data if line.get_linestyle() == "--"]
        assert len(solid) == len(dashed) == robot.n
        np.testing.assert_allclose(solid[0].get_xdata(), np.rad2deg(q[:, k]), rtol=1e-14)
        for formulation, lines in (("thesis", solid), ("exact", dashed)):
            F = cbkit.inverse_dynamics(robot, q, qd, qdd, formulation=formulation).forces
            for i, line in enumerate(lines):
                np.testing.assert_allclose(line.get_ydata(), F[:, i, comp], rtol=1e-12, atol=1e-9)
        legend = next(lg for lg in [a.get_legend() for a in fig.axes] + list(fig.legends) if lg is not None)
        labels = [t.get_text() for t in legend.get_texts()]
        assert labels[:robot.n] == [f"joint {i + 1}" for i in range(robot.n)]
        assert {"thesis formulation", "exact formulation"} <= {label.split(" (")[0] for label in labels} or len(fig.axes) == 2
    fig = saved_figures["ibm_7576_scara_fig2_26a_workspace_xz.png"]
    assert fig.axes and any(len(line.get_xdata()) for ax in fig.axes for line in ax.lines)
    drawn = saved_figures["fig3_10a_force_x.png"]
    w, h = drawn.get_size_inches() * drawn.dpi
    png_has_content(tmp_path / "fig3_10a_force_x.png", (round(h), round(w)))


# -- cbkit dynamics --method / --formulation --------------------------------------------

@pytest.mark.parametrize("method", ["recursive", "matrix"])
def test_dynamics_method_and_formulation_from_the_command_line(method):
    """The Unimate (S and P joints) at a moving state in the file's units: the thesis
    formulation the command prints is the independent reference's, and differs from the
    exact formulation's."""
    robot = cbkit.load_robot("unimate_2000")
    values = ["90", "10", "1.5", "20", "-30", "45"]
    rates = ["30", "-20", "0.3", "40", "10", "-50"]   # deg/s, m/s for h2
    accs = ["-60", "25", "-0.5", "15", "35", "20"]
    rev = robot.is_revolute_variable
    si = lambda v: np.where(rev, np.deg2rad(np.array(v, float)), np.array(v, float))  # noqa: E731
    args = ["dynamics", "unimate_2000", *values, "--rates", *rates, "--accelerations", *accs, "--json", "--method", method]
    thesis = json.loads(cli([*args, "--formulation", "thesis"]).stdout)
    exact = json.loads(cli([*args, "--formulation", "exact"]).stdout)
    assert (thesis["method"], thesis["formulation"]) == (method, "thesis")
    ref = thesis_dynamics(robot, si(values)[None], si(rates)[None], si(accs)[None])
    np.testing.assert_allclose(thesis["tau"], ref.tau[0], rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(thesis["forces"], ref.forces[0], rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(exact["tau"], cbkit.inverse_dynamics(robot, si(values), si(rates), si(accs)).tau,
                               rtol=1e-12, atol=1e-10)
    assert np.abs(np.subtract(thesis["tau"], exact["tau"])).max() > 1.0
    # the table prints the same numbers
    table = cli(["dynamics", "unimate_2000", *values, "--rates", *rates, "--accelerations", *accs, "--method", method,
                 "--formulation", "thesis"]).stdout
    assert f"({method}, thesis)" in table
    rows = {line.split()[0]: float(line.split()[-1]) for line in table.splitlines() if line.strip().startswith(("theta", "phi", "h"))}
    np.testing.assert_allclose([rows[f"{n}"] for n in robot.variable_names], ref.tau[0], rtol=1e-5, atol=1e-4)


# -- inertia_tensor ------------------------------------------------------------------------

def test_inertia_tensor_of_point_masses_is_the_definition():
    """For point masses m_k at r_k, the products are Ixy = sum m x y (eq. 3.14) and the
    tensor is sum m (|r|^2 E - r r^T): inertia_tensor of the first is the second."""
    rng = np.random.default_rng(41)
    m, r = rng.uniform(0.5, 2.0, 5), rng.normal(size=(5, 3))
    x, y, z = r.T
    products = [np.sum(m * (y**2 + z**2)), np.sum(m * (x**2 + z**2)), np.sum(m * (x**2 + y**2)),
                np.sum(m * x * y), np.sum(m * y * z), np.sum(m * x * z)]
    I = sum(mk * (rk @ rk * np.eye(3) - np.outer(rk, rk)) for mk, rk in zip(m, r))
    np.testing.assert_allclose(inertia_tensor(products), I, rtol=1e-14, atol=1e-14)
    assert inertia_products(I) == pytest.approx(products, rel=1e-14, abs=1e-14)
    # by hand: [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] = [1, 2, 3, 0.1, 0.2, 0.3]
    np.testing.assert_array_equal(inertia_tensor([1, 2, 3, 0.1, 0.2, 0.3]),
                                  [[1, -0.1, -0.3], [-0.1, 2, -0.2], [-0.3, -0.2, 3]])
    batch = rng.normal(size=(2, 4, 6))
    T = inertia_tensor(batch)
    assert T.shape == (2, 4, 3, 3)
    np.testing.assert_array_equal(T[1, 2], inertia_tensor(batch[1, 2]))


# -- validate_robot, check_baseline_file -----------------------------------------------

def test_validate_robot_reports_real_numbers(monkeypatch):
    from cbkit.validation import run as run_module

    robot = cbkit.load_robot("ibm_7576_scara")
    rep = run_module.validate_robot("ibm_7576_scara", robot, states=4, seed=3, engines=("pinocchio",))
    assert rep.passed and rep.key == "ibm_7576_scara" and rep.robot is robot
    assert {r.engine for r in rep.results} == {"pinocchio", ""}
    assert all(np.isfinite(r.max_rel) and r.max_rel <= r.tolerance and r.states > 0 for r in rep.results)
    assert {r.quantity for r in rep.results if r.engine == "pinocchio"} >= {"FK", "tau", "M"}
    # the report's sweep: cbkit's tau along the thesis sweep, and Pinocchio's, agree
    assert rep.sweep_variable == "theta2" and rep.sweep_tau.shape == rep.sweep_tau_pinocchio.shape
    np.testing.assert_allclose(rep.sweep_tau, rep.sweep_tau_pinocchio, rtol=1e-9, atol=1e-9)
    # engines holding another robot (link 4 heavier): the engine checks fail, by name
    heavier = dataclasses.replace(robot, links=robot.links[:3] + (dataclasses.replace(robot.links[3], mass=3.0),))
    real = run_module.robot_engines
    monkeypatch.setattr(run_module, "robot_engines", lambda r, names: real(heavier, names))
    bad = run_module.validate_robot("ibm_7576_scara", robot, states=4, seed=3, engines=("pinocchio",))
    failed = {r.quantity for r in bad.results if not r.passed}
    assert not bad.passed and {"tau", "M"} <= failed and "FK" not in failed


def test_check_baseline_file_names_what_moved(tmp_path):
    from cbkit.validation.regression import baseline_record, check_baseline_file, write_baseline_file

    robot = cbkit.load_robot("ibm_7576_scara")
    path = write_baseline_file(tmp_path / "scara.json", baseline_record(robot, states=3, seed=1))
    same = check_baseline_file(path, robot)
    assert not same.moved and same.same_model and max(same.errors.values()) < 1e-12
    assert same.path == str(path)
    heavier = dataclasses.replace(robot, links=robot.links[:3] + (dataclasses.replace(robot.links[3], mass=3.0),))
    moved = check_baseline_file(path, heavier)
    assert not moved.same_model and any("differs" in n for n in moved.notes)
    names = {m.quantity for m in moved.moved}
    assert "tau" in names and not any(n.startswith(("frames", "positions")) for n in names)  # kinematics unchanged
    tau = next(m for m in moved.moved if m.quantity == "tau")
    assert tau.error > 1e-3 and tau.old != tau.new and np.isfinite([tau.old, tau.new]).all()


# -- write_urdf and URDFExportError -----------------------------------------------------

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
