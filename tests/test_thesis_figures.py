"""Figures and numbers of the thesis reading (issue 24, items 2, 8-12): the content of
each figure (axes, lines, legend placement, data ranges), not its pixels."""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

import cbkit
from cbkit import load_robot

from tests.helpers import cli, png_has_content


def _boxes(fig):
    FigureCanvasAgg(fig).draw()
    r = fig.canvas.get_renderer()
    return r


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_error_figure_groups_the_checks_and_keeps_its_legend_off_the_axes():
    from validation.report import _error_groups, _error_plot
    from validation.run import validate_robot

    robot = load_robot("ibm_7576_scara")
    rep = validate_robot("ibm_7576_scara", robot, 12, 0, engines=("pinocchio",))
    groups = _error_groups(rep)
    random_checks = [r for r in rep.results if r.scenario == "random" and len(r.rel_errors)]
    # every random-state error lands in exactly one group
    assert sum(len(v) for v in groups.values()) == sum(np.size(r.rel_errors) for r in random_checks)
    assert len(groups) < len(random_checks) / 3
    fig = _error_plot(rep)
    renderer = _boxes(fig)
    (ax,) = fig.axes
    (legend,) = fig.legends
    assert len(legend.get_texts()) == len(groups) + 2  # the groups and the two tolerance lines
    lb, ab = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
    assert not _overlap(lb, ab), (lb, ab)
    title = ax.title.get_window_extent(renderer)
    assert not _overlap(lb, title) and title.x0 >= 0 and title.x1 <= fig.bbox.x1


# --- item 10: the two readings of the rates ---------------------------------------

def test_readings_set_the_rates_and_refuse_rates_given_beside_them():
    from cbkit.errors import InputError
    from cbkit.sweep import dynamic_sweep, sweep_states

    robot = load_robot("cincinnati_t3")
    name, k, q, qd, qdd = sweep_states(robot, reading="moving")
    expected = np.zeros(robot.dof)
    expected[k] = 1.0
    assert name == "theta3" and np.array_equal(qd[0], expected) and np.array_equal(qdd[-1], expected)
    assert np.array_equal(sweep_states(robot)[3], np.ones_like(qd))  # the default stays the appendix' unity
    assert dynamic_sweep(robot, reading="moving", steps=3).reading == "moving"
    assert dynamic_sweep(robot, rates=np.ones(robot.dof), steps=3).reading == "given"
    with pytest.raises(InputError, match="not both"):
        sweep_states(robot, reading="moving", rates=np.ones(robot.dof))
    with pytest.raises(InputError, match="reading must be one of"):
        sweep_states(robot, reading="half")


def test_moving_reading_of_the_spaces_matches_a_finite_difference_along_each_curve():
    """Under 'moving' the velocity space of a curve is d(position)/d(variable): a
    central difference of the positions along the curve, an independent reference."""
    from cbkit.spaces import kinematic_spaces

    robot = load_robot("cincinnati_t3")
    spaces = kinematic_spaces(robot, resolution=401, revolutions=2, reading="moving")
    assert spaces.reading == "moving"
    for c in spaces.curves:
        dv = np.gradient(c.positions, c.values, axis=0)[1:-1]
        assert np.allclose(c.velocities[1:-1], dv, atol=1e-3 * max(1.0, np.abs(dv).max())), c.number


# --- item 12: figure names and panels of the sweeps ---------------------------------

def _sweeps(name, **kw):
    from cbkit.sweep import dynamic_sweep

    robot = load_robot(name)
    return {f: dynamic_sweep(robot, formulation=f, **kw) for f in ("thesis", "exact")}


def test_a_thesis_figure_is_named_only_for_the_thesis_sweep(tmp_path):
    from cbkit.figures import sweep_figures
    from cbkit.sweep import sweep_figure_numbers

    robot = load_robot("cincinnati_t3")
    assert sweep_figure_numbers(robot, _sweeps("cincinnati_t3", steps=5)["thesis"]) == ("3.4", "3.5")
    assert sweep_figure_numbers(robot, _sweeps("cincinnati_t3", steps=5, reading="moving")["thesis"]) == ("3.4", "3.5")
    other = _sweeps("cincinnati_t3", variable="theta2", steps=5)
    assert sweep_figure_numbers(robot, other["thesis"]) == ("", "")
    given = _sweeps("cincinnati_t3", steps=5, rates=np.full(robot.dof, 0.5))
    assert sweep_figure_numbers(robot, given["thesis"]) == ("", "")
    files = sweep_figures(other, tmp_path, "t3", sweep_figure_numbers(robot, other["thesis"]), formats=("png",))
    assert files and not any("fig3" in f.name for f in files)


def test_sweep_figures_give_each_formulation_its_axis_when_their_scales_differ():
    from cbkit.figures import SEPARATE_PANELS_RATIO, sweep_figure

    rms = _sweeps("space_shuttle_rms", steps=21)
    t3 = _sweeps("cincinnati_t3", steps=21)
    for sweeps, kind in ((rms, "force"), (rms, "moment"), (t3, "force")):
        fig = sweep_figure(sweeps, kind, "x", "3.x")
        renderer = _boxes(fig)
        n = sweeps["thesis"].robot.n
        peaks = {f: np.abs(getattr(s.dynamics, kind + "s")[..., 0]).max() for f, s in sweeps.items()}
        separate = max(peaks.values()) > SEPARATE_PANELS_RATIO * min(peaks.values())
        assert len(fig.axes) == (2 if separate else 1)
        assert sum(len(ax.get_lines()) for ax in fig.axes) == 2 * n  # a line a joint and formulation
        for ax, (f, s) in zip(fig.axes, sweeps.items()) if separate else ():
            y = np.concatenate([line.get_ydata() for line in ax.get_lines()])
            assert np.isclose(np.abs(y).max(), peaks[f])  # each axis holds its own formulation
            lo, hi = ax.get_ylim()
            assert lo <= y.min() and y.max() <= hi and (hi - lo) < 1.5 * (y.max() - y.min())
        (legend,) = fig.legends
        assert len(legend.get_texts()) == n + 2
        for ax in fig.axes:
            assert not _overlap(legend.get_window_extent(renderer), ax.get_window_extent(renderer))
        assert "rates: " in fig.axes[-1].get_xlabel()
    assert len(sweep_figure(rms, "force", "x").axes) == 2  # the RMS: exact about five times the thesis


@pytest.mark.parametrize("reading,text", [(None, "every joint"), ("moving", "only theta3 moves")])
def test_every_sweep_caption_states_its_reading(reading, text):
    from cbkit.figures import sweep_figure

    fig = sweep_figure(_sweeps("cincinnati_t3", steps=5, reading=reading), "moment", "res")
    assert text in fig.axes[-1].get_xlabel()


# --- item 8: a volume estimate that converges, with its error -----------------------

def _cartesian_box(strokes=(1.0, 0.5, 0.25)):
    """Three P joints along the base x, y and z: the workspace is a box of the strokes'
    product (a volume known by hand)."""
    from cbkit.model import Joint, JointType, Link, Robot

    h = np.pi / 2
    joints = (Joint(JointType.P, beta=h, limits=(0.0, strokes[0])),        # along z, then z -> x
              Joint(JointType.P, alpha=-h, limits=(0.0, strokes[1])),      # along x, then z -> y
              Joint(JointType.P, limits=(0.0, strokes[2])))                # along y
    links = tuple(Link(mass=1.0, inertia=(0.1, 0.1, 0.1, 0.0, 0.0, 0.0), mu=0.5) for _ in joints)
    return Robot(name="cartesian box", source="tests/test_thesis_figures.py", joints=joints, links=links)


def test_monte_carlo_volume_of_a_box_robot_is_its_volume_within_the_stated_error():
    from cbkit.workspace import end_effector_positions, workspace_volume

    robot = _cartesian_box()
    corners = end_effector_positions(robot, np.array([[0, 0, 0], [1.0, 0.5, 0.25]]))
    exact = float(np.prod(np.abs(corners[1] - corners[0])))  # the box by forward kinematics
    assert np.isclose(exact, 0.125)
    v = workspace_volume(robot, 2000, rng=3, seeds=2000)
    assert v.miss_rate == 0.0
    assert abs(v.volume - exact) < 3 * v.error, (v.volume, v.error, exact)
    assert v.error < 0.05 * exact


def test_monte_carlo_volume_converges_with_its_error_on_the_t3():
    from cbkit.workspace import workspace_volume

    robot = load_robot("cincinnati_t3")
    v = workspace_volume(robot, 1600, rng=7, seeds=5000)
    m, vol, err = (np.array(x) for x in zip(*v.convergence))
    assert list(m) == sorted(m) and m[-1] == 1600
    # the standard error falls as 1/sqrt(points), and every nested estimate lies within
    # 3 of its sigmas of the final one
    assert np.allclose(err * np.sqrt(m), err[-1] * np.sqrt(m[-1]), rtol=0.3)
    assert np.all(np.abs(vol - v.volume) <= 3 * np.hypot(err, v.error))
    # an independent seed agrees within the combined error; the convex hull bounds it
    w = workspace_volume(robot, 1600, rng=8, seeds=5000)
    assert abs(w.volume - v.volume) < 3 * np.hypot(v.error, w.error)
    assert v.miss_rate < 0.02
    from scipy.spatial import ConvexHull
    from cbkit.workspace import end_effector_positions

    q = np.random.default_rng(9).uniform(*robot.limits.T, (20000, robot.dof))
    assert v.volume - 3 * v.error < ConvexHull(end_effector_positions(robot, q)).volume * 1.05


def test_volume_convergence_figure_shows_both_estimates_and_an_uncut_title():
    from cbkit.space_figures import volume_convergence_figure
    from cbkit.workspace import sample_workspace

    robot = load_robot("cincinnati_t3")
    s = sample_workspace(robot, 20_000, rng=1, volume_points=400)
    fig = volume_convergence_figure(s, robot.name)
    renderer = _boxes(fig)
    (ax,) = fig.axes
    title = ax.title.get_window_extent(renderer)
    assert fig.bbox.x0 <= title.x0 and title.x1 <= fig.bbox.x1 and title.y1 <= fig.bbox.y1
    (legend,) = fig.legends
    assert not _overlap(legend.get_window_extent(renderer), ax.get_window_extent(renderer))
    assert len(legend.get_texts()) == 3
    lo, hi = ax.get_ylim()
    assert lo <= min(v for _, v in s.convergence) and max(s.hull_volume, s.estimate.volume) <= hi
    assert s.lee_yang == pytest.approx(s.estimate.volume / s.link_length**3)


# --- the command line: --reading on sweep and spaces, the thesis name only for its sweep

def test_sweep_command_takes_the_reading_and_names_only_the_thesis_sweep(tmp_path):
    from tests.helpers import cli

    r = cli(["sweep", "cincinnati_t3", "--steps", "5", "--reading", "moving", "--formulation", "thesis",
             "--out", tmp_path / "a"])
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "a" / "fig3_4a_force_x.png").is_file()
    rows = (tmp_path / "a" / "cincinnati_t3_sweep_theta3_thesis.csv").read_text().splitlines()
    assert len(rows) == 6
    r = cli(["sweep", "cincinnati_t3", "--steps", "5", "--joint", "theta2", "--formulation", "thesis",
             "--out", tmp_path / "b"])
    assert r.returncode == 0 and (tmp_path / "b" / "cincinnati_t3_force_x.png").is_file()
    assert not list((tmp_path / "b").glob("fig3*"))
    r = cli(["sweep", "cincinnati_t3", "--reading", "moving", "--rates", *["1"] * 6, "--out", tmp_path / "c"])
    assert r.returncode == 2 and "not both" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_spaces_caption_states_the_reading():
    from cbkit.space_figures import spaces_rates_caption
    from cbkit.spaces import kinematic_spaces

    robot = load_robot("ibm_7576_scara")
    assert "every joint" in spaces_rates_caption(kinematic_spaces(robot, resolution=3, revolutions=2))
    moving = kinematic_spaces(robot, resolution=3, revolutions=2, reading="moving")
    assert "only each curve's variable moves" in spaces_rates_caption(moving)
    # each curve's rates: 1 on its own sweeping variable only
    for c, qd in zip(moving.curves, moving.rates):
        assert qd[robot.variable_names.index(c.variable)] == 1.0 and qd.sum() == 1.0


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
