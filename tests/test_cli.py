"""The command line (cbkit.cli): outputs, units, and one-line errors with exit status 2 for
bad arguments, sizes past a limit and any value of a numeric option (a seeded fuzz over the
parser itself), never a traceback."""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import cbkit
from cbkit.cli import main
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.errors import CBKitWarning
from cbkit.validation.suite import urdf_checks
from cbkit.validation.urdf_ref import UrdfReference
from tests.helpers import FLOATING, quiet_import
from tests.helpers import png_has_content, cli, ARM, t3_text, refused_in_one_line, T3, one_line_error
from tests.thesis_reference import thesis_dynamics


def run(*args):
    return cli(args)


def test_robots_lists_the_five(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in cbkit.bundled_robots():
        assert name in out
    assert "SPRRR" in out and "RRPR" in out


def test_fk_json_in_degrees_matches_api(capsys):
    robot = cbkit.load_robot("bendix_aa_cnc")
    args = ["fk", "bendix_aa_cnc", "10", "20", "0.3", "40", "50", "60", "--rates", "5", "5", "0.1", "5", "5", "5", "--json"]
    assert main(args) == 0
    data = json.loads(capsys.readouterr().out)
    q = np.array([10, 20, 0.3, 40, 50, 60.0])
    qd = np.array([5, 5, 0.1, 5, 5, 5.0])
    rev = robot.is_revolute_variable
    q = np.where(rev, np.deg2rad(q), q)
    qd = np.where(rev, np.deg2rad(qd), qd)
    k = cbkit.forward_kinematics(robot, q, qd)
    np.testing.assert_allclose([f["position"] for f in data["frames"]], k.positions, atol=1e-14)
    np.testing.assert_allclose([f["velocity"] for f in data["frames"]], k.velocities, atol=1e-14)


def test_fk_table_and_radians(capsys):
    assert main(["fk", "ibm_7576_scara", "0", "0", "0", "0", "--radians"]) == 0
    out = capsys.readouterr().out
    # the end-effector row, parsed: r1 + r2 = 0.8 m along x, at the height h1 = 0.5 m
    row = next(line for line in out.splitlines() if line.strip().startswith("J5 (ee)"))
    x, y, z = (float(v) for v in row.split(")", 1)[1].split()[:3])
    assert (x, y, z) == pytest.approx((0.8, 0.0, 0.5), abs=1e-12)


def test_export_urdf_loads(tmp_path):
    path = tmp_path / "t3.urdf"
    proc = run("export-urdf", "cincinnati_t3", "-o", str(path))
    assert proc.returncode == 0, proc.stderr
    assert pin.buildModelFromUrdf(str(path), mimic=True).nq == 6


def test_dynamics_json(capsys):
    assert main(["dynamics", "ibm_7576_scara", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(data["forces"][0], [0, 0, 68 * 9.81], atol=1e-10)


def test_sweep_writes_table_and_figures(tmp_path, saved_figures):
    assert main(["sweep", "cincinnati_t3", "--steps", "7", "--out", str(tmp_path)]) == 0
    robot = cbkit.load_robot("cincinnati_t3")
    q = robot.home.copy()
    q[2] = np.deg2rad(-150.0)
    from cbkit.dynamics import inverse_dynamics

    for formulation in ("thesis", "exact"):
        rows = list(csv.reader(open(tmp_path / f"cincinnati_t3_sweep_theta3_{formulation}.csv")))
        assert rows[0][0] == "theta3 [deg]" and len(rows) == 8
        assert float(rows[1][0]) == -150.0 and float(rows[-1][0]) == 0.0
        d = inverse_dynamics(robot, q, np.ones(6), np.ones(6), formulation=formulation)
        np.testing.assert_allclose([float(v) for v in rows[1][1:4]], d.forces[0], rtol=1e-15)
    # the thesis' figure numbers and panels (figs. 3.4a-d forces, 3.5a-d moments)
    # each panel by its content: one axes, a solid (thesis) and a dashed (exact) line per
    # joint over theta3 from -150 to 0 deg, holding that component of the sweep's wrenches
    sweep_q = np.tile(robot.home, (7, 1))
    sweep_q[:, 2] = np.deg2rad(np.linspace(-150.0, 0.0, 7))
    ones = np.ones_like(sweep_q)
    wrenches = {f: inverse_dynamics(robot, sweep_q, ones, ones, formulation=f) for f in ("thesis", "exact")}
    for number, kind in (("3_4", "force"), ("3_5", "moment")):
        for panel, comp in zip("abcd", ("x", "y", "z", "res")):
            stem = f"fig{number}{panel}_{kind}_{comp}"
            drawn_fig = saved_figures[f"{stem}.png"]
            w, h = drawn_fig.get_size_inches() * drawn_fig.dpi
            png_has_content(tmp_path / f"{stem}.png", (round(h), round(w)))
            assert (tmp_path / f"{stem}.svg").read_text().count("<svg") == 1
            axes = drawn_fig.axes  # (each formulation its own panel where their scales part by more than 2)
            titles = [a.get_title() for a in axes] + ([drawn_fig._suptitle.get_text()] if drawn_fig._suptitle else [])
            assert any(t.startswith(f"Fig. {number.replace('_', '.')}{panel}: Cincinnati Milacron T3") for t in titles)
            lines = [line for a in axes for line in a.lines if len(line.get_xdata())]
            for formulation, style in (("thesis", "-"), ("exact", "--")):
                drawn = [line for line in lines if line.get_linestyle() == style]
                assert len(drawn) == robot.n
                data = wrenches[formulation].forces if kind == "force" else wrenches[formulation].moments
                y = np.linalg.norm(data, axis=-1) if comp == "res" else data[..., "xyz".index(comp)]
                for i, line in enumerate(drawn):
                    np.testing.assert_allclose(line.get_xdata(), np.linspace(-150.0, 0.0, 7), atol=1e-12)
                    np.testing.assert_allclose(line.get_ydata(), y[:, i], rtol=1e-12, atol=1e-9)


def test_sweep_with_other_rates_and_one_formulation(tmp_path, capsys):
    assert main(["sweep", "ibm_7576_scara", "--steps", "3", "--out", str(tmp_path), "--formulation", "exact",
                 "--rates", "0", "0", "0", "0", "--accelerations", "0", "0", "0", "0"]) == 0
    rows = list(csv.reader(open(tmp_path / "ibm_7576_scara_sweep_theta2_exact.csv")))
    robot = cbkit.load_robot("ibm_7576_scara")
    header = rows[0]
    tau = [float(v) for v in rows[1][header.index("tau_theta1 [N m]"):]]
    from cbkit.rigid_body import gravity_torques

    q = robot.home.copy()
    q[1] = robot.limits[1, 0]
    np.testing.assert_allclose(tau, gravity_torques(robot, q), rtol=1e-14, atol=1e-12)  # at rest: the weights
    assert not (tmp_path / "ibm_7576_scara_sweep_theta2_thesis.csv").exists()
    assert main(["sweep", "ibm_7576_scara", "--rates", "1", "2"]) == 2
    assert "--rates" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["fk", "nonexistent_robot"], "neither a robot file nor a bundled robot"),
        (["fk", "cincinnati_t3", "1", "2"], "needs 6 values"),
        (["fk", "missing/file.toml"], "no such robot file"),
        (["fk", "cincinnati_t3", "x"], "must be a number, got 'x'"),
        (["sweep", "cincinnati_t3", "--joint", "h9"], "no joint variable"),
        (["dynamics", "cincinnati_t3", "--method", "lagrange"], "invalid choice"),
        (["export-urdf", "cincinnati_t3", "-o", "/nonexistent/dir/x.urdf"], "No such file"),
    ],
)
def test_bad_arguments_one_line_exit_2(args, message):
    proc = run(*args)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert message in proc.stderr


def test_help_loads_no_urdf_library_no_kernels_and_no_engine():
    """`cbkit --help` and a command's --help build the parser only: yourdfpy (and through
    it trimesh, scipy, networkx), numba and the engines are not imported (they took 11 s)."""
    import subprocess
    import sys

    heavy = ("yourdfpy", "trimesh", "scipy", "networkx", "numba", "pinocchio", "mujoco", "pydrake", "pybullet",
             "matplotlib", "viser", "cbkit.loading", "cbkit.converters")
    code = ("import sys\nfrom cbkit.cli import main\nfor argv in (['--help'], ['compare', '--help'], ['--version']):\n"
            "    assert main(argv) == 0\n"
            f"print(sorted(m for m in sys.modules if m in {heavy!r}), file=sys.stderr)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and "usage: cbkit" in proc.stdout, proc.stderr[-1000:]
    assert proc.stderr.strip().splitlines()[-1] == "[]"


def test_a_missing_extra_is_said_before_anything_compiles_or_loads(monkeypatch, capsys):
    """`cbkit app` without viser: one line naming the extra and how to install it from a
    checkout, status 2, before the kernels compile (it used to compile 96 s first) or the
    robot loads."""
    import importlib.util

    from cbkit.cli import first_run

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "viser" else real(name, *a))

    def never(*args, **kwargs):
        raise AssertionError("compiled or loaded before saying the extra is missing")

    monkeypatch.setattr(first_run, "missing", never)
    monkeypatch.setattr(first_run, "prepare", never)
    monkeypatch.setattr(cbkit.loading, "load_robot", never)
    assert main(["app", "cincinnati_t3", "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert err == ("cbkit: error: cbkit app needs the 'app' extra (viser is not installed): "
                   "pip install '.[app]' from a checkout of cbkit\n")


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


@pytest.mark.parametrize("argv, message", [
    (["validate", "--states", "0"], "--states must be at least 1"),
    (["validate", "--states", "-1"], "--states must be at least 1"),
    (["validate", "--seed", "-1"], "--seed must be >= 0"),
    (["validate", "--base", "foo"], "--base, --tip, --floating and --frame go with --urdf"),
    (["validate", "--check-baseline", "--update-baseline"], "choose one"),
    (["sweep", "cincinnati_t3", "--steps", "0"], "--steps: must be an integer >= 2, got 0"),
])
def test_cli_refuses_bad_arguments_before_any_work(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_validate_report_naming_a_file_fails_first(tmp_path, capsys):
    target = tmp_path / "report"
    target.write_text("not a folder")
    assert main(["validate", "ibm_7576_scara", "--states", "2", "--report", str(target), "--no-progress"]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert target.read_text() == "not a folder"


def test_an_unexpected_error_is_one_line_not_a_traceback(monkeypatch, capsys):
    import cbkit.cli

    def boom(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.delenv("CBKIT_DEBUG", raising=False)
    parser_func = cbkit.cli.build_parser
    monkeypatch.setattr(cbkit.cli, "build_parser", lambda: _with_func(parser_func(), "robots", boom))
    assert main(["robots"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cbkit: internal error: ZeroDivisionError: a bug") and err.count("\n") == 1


def _with_func(parser, command, func):
    for action in parser._subparsers._group_actions:
        action.choices[command].set_defaults(func=func)
    return parser


def test_resource_bounds_refuse_before_allocating(tmp_path, capsys):
    text = t3_text().replace("steps = 61", "steps = 1000000000", 1)
    path = tmp_path / "steps.toml"
    path.write_text(text)
    assert main(["table", str(path)]) == 2
    assert "key 'steps': must be an integer from 2 to 100000" in capsys.readouterr().err
    assert main(["spaces", "cincinnati_t3", "--resolution", "100000", "--revolutions", "1000", "--out", str(tmp_path)]) == 2
    assert "at most 2,000,000" in capsys.readouterr().err


def _mutations(text: str, rng: np.random.Generator, count: int) -> list[str]:
    """Seeded damage: cut the text, duplicate or drop a line, swap two lines, replace a
    number by a hostile value."""
    lines = text.splitlines(keepends=True)
    hostile = ["nan", "inf", "-1", "1e308", "0", "-0.0", "1" + "0" * 40, '"x"', "[]", "true"]
    out = []
    for _ in range(count):
        kind = rng.integers(5)
        if kind == 0:
            out.append(text[: int(rng.integers(1, len(text)))])
            continue
        ls = list(lines)
        i, j = (int(v) for v in rng.integers(0, len(ls), 2))
        if kind == 1:
            ls.insert(i, ls[j])
        elif kind == 2:
            del ls[i]
        elif kind == 3:
            ls[i], ls[j] = ls[j], ls[i]
        else:
            import re

            nums = [m for m in re.finditer(r"-?\d+\.?\d*(e-?\d+)?", ls[i])]
            if nums:
                m = nums[int(rng.integers(len(nums)))]
                ls[i] = ls[i][: m.start()] + str(rng.choice(hostile)) + ls[i][m.end():]
        out.append("".join(ls))
    return out


@pytest.mark.parametrize("kind", ["toml", "urdf"])
def test_fuzzed_files_give_one_line_errors_or_robots_that_hold(kind, tmp_path, capsys):
    """Seeded mutations of a bundled robot file and of a URDF: `cbkit table` / `cbkit
    import-urdf` either refuse with one line and exit 2, or give a robot whose dynamics
    Pinocchio confirms (for URDF: on the mutated file itself); never a traceback, never a
    silently shorter robot."""
    rng = np.random.default_rng(20261213)
    source = t3_text() if kind == "toml" else ARM
    ok = refused = 0
    for k, text in enumerate(_mutations(source, rng, 60)):
        path = tmp_path / f"m{k}.{kind}"
        path.write_text(text)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CBKitWarning)
            argv = ["table", str(path)] if kind == "toml" else ["import-urdf", str(path), "-o", str(tmp_path / f"m{k}.toml")]
            status = main(argv)
        out, err = capsys.readouterr()
        assert "Traceback" not in err and "internal error" not in err, (k, err)
        if status == 2:
            assert err.count("\n") == 1 and str(path) in err, (k, err)
            refused += 1
            continue
        assert status == 0, (k, status, err)
        ok += 1
        if kind == "urdf":
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", CBKitWarning)
                ref = UrdfReference(str(path))
            # every movable joint of the file is in the robot: not silently shorter, and each
            # where the file puts it: joint origins, axes and the tip frame against Pinocchio
            # on the mutated file, state by state
            assert ref.robot.dof == len(ref.chain.movable)
            checks = urdf_checks(ref, states=5)
            assert {"joint origins and tip", "joint axes", "tip frame"} <= {r.check.split(": ", 1)[1] for r in checks}
            assert all(r.passed and r.states > 0 for r in checks), [(r.check, r.max_rel) for r in checks if not r.passed]
    assert refused > 10 and ok > 3  # the seeds exercise both outcomes


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
@pytest.mark.parametrize("command", ["compare", "baseline"])
def test_non_finite_gravity_is_refused_naming_the_option(tmp_path, command, value):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(ARM)
    args = [command, urdf, f"--gravity={value}"] + (["-o", tmp_path / "b.json"] if command == "baseline" else [])
    refused_in_one_line(cli(args), "--gravity", value.lstrip("-"))
    assert not (tmp_path / "b.json").exists()


def _ur5() -> str:
    from cbkit.converters.example_robots import example_robot_urdf

    return str(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"))


@pytest.mark.parametrize("argv", [
    ["ik", T3, "1", "0", "1", "--seed", "-1"],
    ["spaces", T3, "--samples", "20", "--seed", "-1"],
    ["validate", T3, "--states", "2", "--seed", "-1", "--no-progress"],
    ["baseline", T3, "--seed", "-1", "-o", "{tmp}/b.json"],
    ["compare", "{ur5}", "--states", "2", "--seed", "-1"],
    ["diff", T3, "ibm_7576_scara", "--seed", "-1"],
])
def test_a_negative_seed_is_one_line(tmp_path, argv):
    argv = [a.format(tmp=tmp_path, ur5=_ur5() if "{ur5}" in a else "") for a in argv]
    one_line_error(cli(argv + (["--out", str(tmp_path / "o")] if argv[0] == "spaces" else [])), "seed")
    assert not (tmp_path / "b.json").exists() and not (tmp_path / "o").exists()


def test_simulate_of_a_step_count_beyond_any_float_is_one_line(tmp_path):
    r = cli(["simulate", T3, "--duration", "1e300", "--dt", "1e-10", "--out", tmp_path / "s"])
    one_line_error(r, "duration / dt", "MAX_SIMULATION_STEPS")
    assert not (tmp_path / "s").exists()


def test_figures_of_a_robot_file_without_figure_tables_is_one_line(tmp_path):
    from cbkit.robotfile import write_robot

    path = tmp_path / "plain.toml"
    write_robot(cbkit.random_robot(3), path)
    one_line_error(cli(["figures", path, T3, "--out", tmp_path / "f", "--no-progress"]), "plain.toml",
                    "neither a [sweep] nor a [spaces] table")
    assert not (tmp_path / "f").exists()  # refused before the first robot's figures
    only = tmp_path / "only_spaces.toml"
    robot = cbkit.load_robot(T3)
    import dataclasses

    write_robot(dataclasses.replace(robot, settings=cbkit.settings.Settings(spaces=robot.settings.spaces)), only)
    r = cli(["figures", only, "--out", tmp_path / "g", "--no-progress", "--resolution", "5", "--revolutions", "3"])
    assert r.returncode == 0 and "thesis figures and panels (2.5" in r.stdout, r.stderr


@pytest.mark.parametrize("argv, words", [
    (["ik", T3, "1", "0", "1", "--seeds", "100000000"], ["seeds x targets = 100,000,000", "MAX_BATCH_VALUES"]),
    (["spaces", T3, "--samples", "10000000000"], ["--samples", "MAX_SAMPLES"]),
    (["spaces", T3, "--samples", "1e10"], ["--samples", "must be an integer"]),
    (["spaces", T3, "--samples", "20", "--volume-points", "5"], ["--volume-points must be an integer >= 10"]),
    (["spaces", T3, "--resolution", "100000", "--revolutions", "1000"], ["at most 2,000,000"]),
    (["sweep", T3, "--steps", "100000000"], ["--steps", "MAX_SWEEP_STEPS"]),
    (["simulate", T3, "--duration", "1e6", "--dt", "1e-3"], ["MAX_SIMULATION_STEPS"]),
])
def test_commands_refuse_what_they_cannot_hold_before_any_work(tmp_path, argv, words):
    out = tmp_path / "out"
    one_line_error(cli(argv + (["--out", out] if argv[0] in ("spaces", "sweep", "simulate") else [])), *words)
    assert not out.exists()


def test_library_logging_and_warnings_are_one_line_each(monkeypatch):
    import logging
    import warnings

    import cbkit.cli.analysis as analysis

    def noisy(args):
        logging.getLogger("yourdfpy.urdf").warning("Unable to resolve filename:\n  meshes/a.stl")
        logging.getLogger("yourdfpy.urdf").warning("Unable to resolve filename:\n  meshes/a.stl")  # said once
        logging.getLogger("trimesh").error("no graph engine")
        logging.getLogger("matplotlib.font_manager").info("findfont: quiet below WARNING")
        warnings.warn_explicit("Glyph 12354 missing\nfrom font", UserWarning,
                               "/x/site-packages/matplotlib/backends/backend_agg.py", 10)
        warnings.warn(CBKitWarning("t3.urdf: link 'a': mass 0 with a non-zero inertia"))
        print("done")
        return 0

    monkeypatch.setattr(analysis, "_cmd_fk", noisy)
    r = cli(["fk", T3])
    assert r.returncode == 0 and r.stdout == "done\n"
    assert r.stderr.splitlines() == [
        "cbkit: warning: yourdfpy: Unable to resolve filename: meshes/a.stl",
        "cbkit: warning: trimesh: no graph engine",
        "cbkit: warning: matplotlib: UserWarning: Glyph 12354 missing from font",
        "cbkit: warning: t3.urdf: link 'a': mass 0 with a non-zero inertia",
    ]
    assert not any(isinstance(h, logging.Handler) and type(h).__name__ == "Handler"
                   for h in logging.getLogger().handlers)  # removed when the command ends


#: the numbers every numeric option meets, and (seeded) draws among the others
SPECIAL = ("nan", "inf", "-inf", "0", "-1", "1e300")


OTHERS = ("-0", "1e-300", "-1e300", "2.5", "1e10", "NaN", "+inf", "-2", "0x10", "1_0", "")


#: commands whose legal values are all run (the others: the first legal value only, each a full run)
CHEAP = {"fk", "dynamics", "ik"}


def _numeric_actions():
    """(command, action) for every option or positional of every command whose type reads
    a number, taken from the parser itself: a new option is fuzzed without a change here."""
    from cbkit.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = []
    for name, p in sub.choices.items():
        for action in p._actions:
            if action.type is None or action.dest == "help":
                continue
            numeric = False
            for text in ("1", "2", "10"):  # a count may start at 2
                try:
                    numeric = numeric or isinstance(action.type(text), (int, float))
                except Exception:
                    pass
            if numeric:
                out.append((name, action))
    return out


def _t3_log(tmp: Path) -> Path:
    """A small noisy log of the T3 (the model's own torques) for ``cbkit identify``."""
    path = tmp / "t3_log.npz"
    if not path.exists():
        from cbkit.randomize import random_states

        robot = cbkit.load_robot(T3)
        q, qd, qdd = random_states(robot, 60, 0)
        tau = cbkit.rnea(robot, q, qd, qdd)
        np.savez(path, q=q, qd=qd, qdd=qdd, tau=tau + 0.01 * np.random.default_rng(0).normal(size=tau.shape))
    return path


def _base(command: str, tmp: Path) -> list[str]:
    """The command with small work (few states, points, steps), its output in ``tmp``."""
    ur5 = _ur5()
    return {
        "draw": ["draw", T3, "-o", tmp / "d.png"],
        "fk": ["fk", T3], "dynamics": ["dynamics", T3],
        "ik": ["ik", T3, "1", "0", "1", "--seeds", "2"],
        "sweep": ["sweep", T3, "--out", tmp / "o", "--steps", "3"],
        "spaces": ["spaces", T3, "--out", tmp / "o", "--resolution", "3", "--revolutions", "2", "--no-progress"],
        "simulate": ["simulate", T3, "--duration", "0.02", "--dt", "0.01", "--out", tmp / "o", "--no-progress"],
        "figures": ["figures", "ibm_7576_scara", "--out", tmp / "o", "--resolution", "3", "--revolutions", "2",
                    "--no-progress"],
        "validate": ["validate", T3, "--states", "2", "--no-progress", "--engines", "pinocchio", "--report", tmp / "o"],
        "compare": ["compare", ur5, "--states", "2", "--engines", "pinocchio"],
        "baseline": ["baseline", T3, "--states", "2", "-o", tmp / "b.json"],
        "diff": ["diff", T3, T3, "--states", "2"],
        "app": ["app", "--no-browser"],
        "identify": ["identify", T3, _t3_log(tmp)],
    }[command]


def _with(command: str, action, value: str, tmp: Path) -> list[str]:
    argv = [str(a) for a in _base(command, tmp)]
    if not action.option_strings:  # a positional: the values of fk/dynamics/draw/simulate, the target of ik
        if action.dest == "target":
            return argv[:2] + [value, "0", "1"] + argv[5:]
        return argv[:2] + [value] + ["0"] * 5 + argv[2:]
    count = {"+": 6, "*": 6}.get(action.nargs, action.nargs if isinstance(action.nargs, int) else 1)
    rest = {6: ["0"] * 5, 2: ["90"]}.get(count, [])
    return argv + [action.option_strings[-1], value, *rest]


def _fuzz_cases():
    rng = np.random.default_rng(23)
    cases = []
    for command, action in _numeric_actions():
        values = list(SPECIAL) + [str(v) for v in rng.choice(OTHERS, 3, replace=False)]
        option = action.option_strings[-1] if action.option_strings else action.dest
        cases.append(pytest.param(command, action.dest, values, id=f"{command}-{option}"))
    return cases


def _action(command: str, dest: str):
    return next(a for c, a in _numeric_actions() if c == command and a.dest == dest)


@pytest.mark.parametrize("command, dest, values", _fuzz_cases())
def test_fuzzed_numbers_on_every_numeric_option_are_one_line_or_a_result(tmp_path, command, dest, values, request):
    action = _action(command, dest)
    from cbkit.cli import build_parser

    parser = build_parser()
    legal_runs = 0
    for value in values:
        argv = _with(command, action, value, tmp_path)
        try:
            with contextlib.redirect_stderr(io.StringIO()):
                parser.parse_args(argv)
            legal = True
        except SystemExit:
            legal = False
        if legal and command == "app":  # the server would run until stopped: only the refusals are run
            continue
        if legal and command not in CHEAP and legal_runs:  # one full run of a legal value is enough
            continue
        legal_runs += legal
        r = cli(argv)
        err = r.stderr.strip()
        where = f"{argv}: {r.returncode} {err[-300:]!r}"
        assert "Traceback" not in err and "internal error" not in err, where
        assert r.returncode in (0, 1, 2), where
        if r.returncode == 2:
            lines = [ln for ln in err.splitlines() if not ln.startswith("cbkit: warning:")]
            assert len(lines) == 1 and lines[0].startswith("cbkit: error:"), where
        else:  # a legal value: a result without a non-finite number in it
            words = r.stdout.lower().replace(",", " ").split()
            assert not {"nan", "inf", "-inf", "infinity"} & set(words), where


def test_the_fuzz_covers_every_numeric_option_of_the_parser():
    found = {(c, a.dest) for c, a in _numeric_actions()}
    assert {("ik", "seeds"), ("ik", "seed"), ("spaces", "samples"), ("simulate", "dt"), ("fk", "values"),
            ("validate", "states"), ("compare", "gravity"), ("app", "port"), ("sweep", "steps")} <= found
    assert len(found) >= 30


def test_commands_take_a_urdf_tree_and_a_floating_base():
    """fk, dynamics and table on the Panda's whole tree (the joints by their URDF names)
    and on Solo12 floating (the root's six velocities named); a bad combination is one
    line, exit 2."""
    panda = example_robot_urdf("panda_description/urdf/panda.urdf")
    out = cli(["dynamics", panda, "--json"])
    assert out.returncode == 0
    import json

    data = json.loads(out.stdout)
    robot = quiet_import(panda)
    assert data["variables"] == list(robot.variable_names)
    np.testing.assert_allclose(data["tau"], cbkit.rnea(robot, robot.home, np.zeros(robot.nv), np.zeros(robot.nv)),
                               atol=1e-12)
    solo = example_robot_urdf(FLOATING["solo12"])
    out = cli(["dynamics", solo, "--floating"])
    assert out.returncode == 0 and "root_joint.vz [N]" in out.stdout and "root_joint.wz [N m]" in out.stdout
    bad = cli(["fk", "cincinnati_t3", "--floating"])
    assert bad.returncode == 2 and "apply to a URDF" in bad.stderr
    bad = cli(["fk", panda, "--tip", "panda_hnad"])
    assert bad.returncode == 2 and "did you mean 'panda_hand'" in bad.stderr
