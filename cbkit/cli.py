"""The ``cbkit`` command line.

Units on the command line are the robot files' units: joint values in degrees (or
metres for a prismatic h), rates in deg/s (m/s), accelerations in deg/s^2 (m/s^2);
``--radians`` switches every angle to radians. Results are printed in SI units.
A bad file or argument prints one line on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from . import first_run
from .errors import CBKitError, InputError

if TYPE_CHECKING:
    from .model import Robot

__all__ = ["main"]

# The heavy modules (numpy, the solver) are imported by main() after it has installed its
# Ctrl-C handler, so that an interrupt while the command starts also ends in one line and
# exit status 130; the command functions below use these names.
np = inverse_dynamics = forward_kinematics = bundled_robots = load_robot = None


def _import_heavy() -> None:
    global np, inverse_dynamics, forward_kinematics, bundled_robots, load_robot
    import numpy

    from .dynamics import inverse_dynamics as _id
    from .kinematics import forward_kinematics as _fk
    from .robotfile import bundled_robots as _bundled
    from .loading import load_robot as _load

    np, inverse_dynamics, forward_kinematics, bundled_robots, load_robot = numpy, _id, _fk, _bundled, _load

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2

import warnings as _warnings  # noqa: E402

_PYTHON_SHOWWARNING = _warnings.showwarning


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        words = self.prog.split()
        command = "cbkit --help" if len(words) == 1 else f"cbkit {words[-1]} --help"
        self.exit(EXIT_USAGE, f"cbkit: error: {message} (see '{command}')\n")


def _to_si(robot: Robot, values: Sequence[float] | None, radians: bool, name: str) -> np.ndarray | None:
    """Command-line values (deg or rad, m) to SI, checking their count."""
    if values is None:
        return None
    x = np.array(values, dtype=float)
    rates = name != "values"  # rates and accelerations: one per velocity (a floating base has 6 for 7)
    size, names = (robot.nv, robot.velocity_names) if rates else (robot.nq, robot.variable_names)
    if x.shape != (size,):
        raise InputError(f"{name}: {robot.name} needs {size} values ({', '.join(names)}), got {len(values)}")
    if not radians:
        x = np.where(robot.is_angular_velocity if rates else robot.is_revolute_variable, np.deg2rad(x), x)
    return x


def _state(robot: Robot, args) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    q = _to_si(robot, args.values, args.radians, "values") if args.values else robot.home
    return q, _to_si(robot, args.rates, args.radians, "--rates"), _to_si(robot, args.accelerations, args.radians, "--accelerations")


def _table(header: Sequence[str], rows: Sequence[Sequence], fmt: str = "{:>12.6g}") -> str:
    cells = [[str(h) for h in header]] + [[r[0]] + [fmt.format(v).strip() for v in r[1:]] for r in rows]
    widths = [max(len(row[c]) for row in cells) for c in range(len(header))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _cmd_robots(args) -> int:
    rows = []
    for name in bundled_robots():
        r = load_robot(name)
        rows.append((name, r.name, "".join(t.value for t in r.joint_types), r.dof, r.source))
    widths = [max(len(str(row[c])) for row in rows + [("name", "robot", "joints", "dof", "source")]) for c in range(5)]
    for row in [("name", "robot", "joints", "dof", "source")] + rows:
        print("  ".join(str(v).ljust(w) for v, w in zip(row, widths)).rstrip())
    return EXIT_OK


def _cmd_fk(args) -> int:
    robot = _robot(args)
    q, qd, qdd = _state(robot, args)
    k = forward_kinematics(robot, q, qd, qdd)
    moving = qd is not None or qdd is not None
    if args.json:
        frames = []
        for i in range(robot.n + 1):
            entry = {"frame": i + 1, "position": k.positions[i].tolist(), "matrix": k.frames[i].tolist()}
            if moving:
                entry["velocity"] = k.velocities[i].tolist()
                entry["acceleration"] = k.accelerations[i].tolist()
            frames.append(entry)
        print(json.dumps({"robot": robot.name, "variables": list(robot.variable_names), "q": q.tolist(),
                          "qd": None if qd is None else qd.tolist(), "qdd": None if qdd is None else qdd.tolist(),
                          "units": "SI (m, m/s, m/s^2; q in rad or m)", "frames": frames}, indent=2))
        return EXIT_OK
    header = ["frame", "x [m]", "y [m]", "z [m]"]
    if moving:
        header += ["vx [m/s]", "vy [m/s]", "vz [m/s]", "ax [m/s2]", "ay [m/s2]", "az [m/s2]"]
    rows = []
    for i in range(robot.n + 1):
        label = (f"J{i + 1}" if robot.is_chain else ("base" if i == 0 else f"{robot.link_names[i - 1]} tip")) + (
            " (ee)" if i == robot.n else "")
        row = [label, *k.positions[i]]
        if moving:
            row += [*k.velocities[i], *k.accelerations[i]]
        rows.append(row)
    print(f"{robot.name}: frames 1..{robot.n + 1} in the base frame")
    print(_table(header, rows))
    return EXIT_OK


def _cmd_dynamics(args) -> int:
    robot = _robot(args)
    q, qd, qdd = _state(robot, args)
    zeros = np.zeros(robot.dof)
    d = inverse_dynamics(robot, q, zeros if qd is None else qd, zeros if qdd is None else qdd,
                         method=args.method, formulation=args.formulation)
    if args.json:
        print(json.dumps({"robot": robot.name, "method": args.method, "formulation": args.formulation,
                          "variables": list(robot.variable_names), "tau": d.tau.tolist(),
                          "forces": d.forces.tolist(), "moments": d.moments.tolist(),
                          "units": "SI: tau in N m (angles) or N (h); forces N; moments N m about J_i, base frame"},
                         indent=2))
        return EXIT_OK
    rows = [[f"J{i + 1}" if robot.is_chain else robot.joint_names[i], *d.forces[i], np.linalg.norm(d.forces[i]), *d.moments[i], np.linalg.norm(d.moments[i])]
            for i in range(robot.n)]
    print(f"{robot.name}: joint wrenches on link i from link i-1, base frame ({args.method}, {args.formulation})")
    print(_table(["joint", "Fx [N]", "Fy [N]", "Fz [N]", "|F| [N]", "Mx [Nm]", "My [Nm]", "Mz [Nm]", "|M| [Nm]"], rows))
    print()
    units = ["N m" if rev else "N" for rev in robot.is_angular_velocity]
    print(_table(["variable", "tau"], [[f"{n} [{u}]", t] for n, u, t in zip(robot.velocity_names, units, d.tau)]))
    return EXIT_OK


def _cmd_export_urdf(args) -> int:
    from cbkit.converters.urdf import to_urdf, write_urdf

    robot = _robot(args)
    if args.output == "-":
        sys.stdout.write(to_urdf(robot))
    else:
        write_urdf(robot, args.output, force=args.force)
        print(f"wrote {args.output} ({robot.name}, {robot.dof} variables)")
    return EXIT_OK


def _cmd_validate(args) -> int:
    from cbkit.validation.engines import missing_engine_hint, parse_engines, skipped_engines
    from cbkit.validation.run import run_validation

    engines = parse_engines(args.engines)
    if skipped_engines(args.engines):
        print(missing_engine_hint(skipped_engines(args.engines)), file=sys.stderr)
    if args.states < 1:
        raise InputError(f"--states must be at least 1, got {args.states}")
    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}")
    if args.random_robots < 0:
        raise InputError(f"--random-robots must be >= 0, got {args.random_robots}")
    if (args.base or args.tip or args.floating) and not args.urdf:
        raise InputError("--base, --tip and --floating go with --urdf FILE")
    if args.floating and args.tip:
        raise InputError("--floating takes the whole tree; give no --tip")
    if args.report and Path(args.report).exists() and not Path(args.report).is_dir():
        raise InputError(f"--report {args.report}: exists and is not a folder")
    named = args.robots or ([] if (args.urdf or args.random_robots) else list(bundled_robots()))
    return run_validation(
        robots=named,
        states=args.states,
        seed=args.seed,
        report_dir=args.report,
        junit=args.junit,
        progress=not args.no_progress,
        urdf=args.urdf,
        base_link=args.base,
        tip_link=args.tip,
        floating=args.floating,
        random_robots=args.random_robots,
        check_baseline=args.check_baseline,
        update_baseline=args.update_baseline,
        baseline_dir=args.baseline_dir,
        engines=engines,
    )


def _cmd_compare(args) -> int:
    from cbkit.validation.compare import compare_urdf, comparison_markdown
    from cbkit.validation.engines import parse_engines

    if args.states < 1:
        raise InputError(f"--states must be at least 1, got {args.states}")
    engines = parse_engines(args.engines) if args.engines else None  # None: every installed one, the rest named
    if len(args.urdf) > 1 or Path(args.urdf[0]).is_dir() or args.scheduler:
        return _compare_many(args, engines)
    if args.floating and args.tip:
        raise InputError("--floating takes the whole tree; give no --tip")
    result = compare_urdf(args.urdf[0], args.base, args.tip, engines, states=args.states, seed=args.seed,
                          gravity=args.gravity, keep_joint_dynamics=args.keep_joint_dynamics, as_loaded=args.as_loaded,
                          whole=args.tip is None, floating=args.floating)
    text = comparison_markdown(result)
    sys.stdout.write(text)
    if args.report:
        from cbkit.validation.compare import write_comparison

        for path in write_comparison(result, Path(args.report)):
            print(f"wrote {path}")
    return EXIT_OK if result.agree else EXIT_FAIL


def _compare_many(args, engines) -> int:
    from cbkit.validation.compare import compare_many, many_markdown, urdf_sources, write_many

    if args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    rows = compare_many(urdf_sources(args.urdf), jobs=args.jobs, progress=not args.no_progress, base_link=args.base,
                        tip_link=args.tip, engines=engines, states=args.states, seed=args.seed, gravity=args.gravity,
                        keep_joint_dynamics=args.keep_joint_dynamics, as_loaded=args.as_loaded,
                        whole=args.tip is None, floating=args.floating, scheduler=args.scheduler)
    sys.stdout.write(many_markdown(rows))
    if args.report:
        for path in write_many(rows, Path(args.report)):
            print(f"wrote {path}")
    return EXIT_OK if all(r["agree"] for r in rows) else EXIT_FAIL


def _cmd_baseline(args) -> int:
    from cbkit.converters.models import load_model
    from cbkit.validation.regression import baseline_record, write_baseline_file

    if args.states < 1:
        raise InputError(f"--states must be at least 1, got {args.states}")
    robot = load_model(args.model, args.base, args.tip, gravity=args.gravity, floating=args.floating)
    record = baseline_record(robot, args.states, args.seed,
                             model={"spec": str(args.model), "base": args.base, "tip": args.tip, "gravity": args.gravity,
                                    "floating": args.floating})
    path = write_baseline_file(args.output, record)
    print(f"wrote {path}: {robot.name}, {args.states} states (seed {args.seed}), {path.stat().st_size / 1024:.0f} KiB")
    return EXIT_OK


def _cmd_check(args) -> int:
    from cbkit.converters.models import load_model
    from cbkit.validation.regression import check_baseline_file, moved_table, read_baseline_file

    stored = read_baseline_file(args.baseline)["model"]
    spec = args.model or stored.get("spec")
    if spec is None:
        raise InputError(f"{args.baseline}: names no model; give MODEL")
    if args.model is None and not Path(spec).exists() and (Path(args.baseline).parent / spec).exists():
        spec = str(Path(args.baseline).parent / spec)  # a path stored relative to the baseline's folder
    # the base, tip, floating choice and gravity the baseline stored; options given here override them
    base = args.base if args.base is not None else stored.get("base")
    tip = args.tip if args.tip is not None else stored.get("tip")
    floating = args.floating or bool(stored.get("floating"))
    gravity = stored.get("gravity")
    gravity = 9.81 if gravity is None else gravity
    if isinstance(gravity, bool) or not isinstance(gravity, (int, float)) or not np.isfinite(gravity):
        raise InputError(f"{args.baseline}: key 'model.gravity' must be a finite number, got {gravity!r}")
    robot = load_model(spec, base, tip, gravity=float(gravity), floating=floating)
    report = check_baseline_file(args.baseline, robot)
    for note in report.notes:
        print(f"note: {note}")
    if report.passed:
        worst = max(report.errors.values())
        print(f"{args.baseline}: unchanged ({robot.name}; largest change {worst:.1e}, tolerance 1e-9)")
        return EXIT_OK
    print(f"{args.baseline}: {len(report.moved)} quantities moved ({robot.name})\n")
    print(moved_table(report))
    return EXIT_FAIL


def _cmd_diff(args) -> int:
    from cbkit.converters.models import load_model
    from cbkit.validation.diff import diff_markdown, diff_robots

    a = load_model(args.a, args.base, args.tip, floating=args.floating)
    b = load_model(args.b, args.base, args.tip, floating=args.floating)
    d = diff_robots(a, b, states=args.states, seed=args.seed)
    text = diff_markdown(d, str(args.a), str(args.b))
    sys.stdout.write(text)
    if args.report:
        from cbkit.validation.diff import write_diff_report

        for path in write_diff_report(a, b, d, text, Path(args.report)):
            print(f"wrote {path}")
    return EXIT_OK if d.identical else EXIT_FAIL


def _cmd_import_urdf(args) -> int:
    from cbkit.converters.urdf import from_urdf

    from .robotfile import write_robot

    robot = from_urdf(args.file, args.base, args.tip)
    write_robot(robot, args.output)
    movable = [j.name or f"joint{i}" for i, j in enumerate(robot.joints, 1) if j.type.nvars]
    print(f"wrote {args.output}: {robot.name}, {robot.n} C-B links, {robot.dof} variables ({', '.join(movable)})")
    return EXIT_OK


def _cmd_import_dh(args) -> int:
    from cbkit.converters.dh import from_dh

    from .robotfile import write_robot

    robot = from_dh(args.table, args.convention, name=args.name or Path(args.table).stem)
    write_robot(robot, args.output)
    print(f"wrote {args.output}: {robot.name}, {robot.n} C-B links, {robot.dof} variables")
    return EXIT_OK


def _cmd_app(args) -> int:
    from .app import run

    try:
        return run(args.robot, host=args.host, port=args.port, open_browser=not args.no_browser)
    except KeyboardInterrupt:
        if not _CONSOLE:  # main() called from Python: the caller's interpreter goes on
            raise
        # the server has stopped; its threads (websockets, asyncio) may still be inside
        # C++ code, and Python's shutdown can abort the process under them ("FATAL:
        # exception not rethrown", 1 in 6 runs): leave now, with the interrupt's status
        print("cbkit: interrupted", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(130)


def _cmd_table(args) -> int:
    from .tables import parameter_table

    print(parameter_table(_robot(args)))
    return EXIT_OK


def _cmd_spaces(args) -> int:
    import json as _json

    from tqdm import tqdm

    from .files import write_text_atomic
    from .space_figures import projection_figures, view_figures, workspace_figures, workspace_viewer
    from .spaces import kinematic_spaces, write_curves_csv
    from .workspace import sample_workspace

    robot = _robot(args)
    section = None if args.section is None else tuple(np.deg2rad(args.section))
    qd = _to_si(robot, args.rates, args.radians, "--rates")
    qdd = _to_si(robot, args.accelerations, args.radians, "--accelerations")
    spaces = kinematic_spaces(robot, resolution=args.resolution, section=section, revolutions=args.revolutions,
                              rates=qd, accelerations=qdd, reading=args.reading)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(str(args.robot)).stem
    write_curves_csv(spaces, out / f"{stem}_curves.csv")
    files = projection_figures(spaces, out, stem)
    files += view_figures(spaces, out, stem)
    print(f"{robot.name}: {len(spaces.curves)} curves x {args.resolution} points; {len(files)} figures and "
          f"{stem}_curves.csv in {out}")
    if args.samples:
        with tqdm(total=args.samples, desc="workspace", unit="state", disable=args.no_progress, file=sys.stderr) as bar:
            sample = sample_workspace(robot, args.samples, rng=args.seed, progress=lambda done: bar.update(done - bar.n),
                                      volume_points=args.volume_points)
        workspace_figures(sample, robot.name, out, stem)
        workspace_viewer(sample, robot.name, out, stem)
        summary = {"robot": robot.name, "samples": sample.samples, "voxel_m": sample.voxel,
                   "volume_m3": sample.volume, "volume_bounds_m3": list(sample.volume_bounds),
                   "convergence": [{"samples": n, "volume_m3": v} for n, v in sample.convergence],
                   "convex_hull_volume_m3": sample.hull_volume, "maximum_reach_m": sample.reach,
                   "maximum_reach_q": sample.reach_q.tolist(), "total_link_length_m": sample.link_length,
                   "lee_yang_index": sample.lee_yang}
        if sample.estimate is not None:
            e = sample.estimate
            summary["monte_carlo"] = {"volume_m3": e.volume, "standard_error_m3": e.error, "points": e.points,
                                      "ik_miss_rate": e.miss_rate, "box_m": e.box.tolist(),
                                      "convergence": [{"points": m, "volume_m3": v, "standard_error_m3": s}
                                                      for m, v, s in e.convergence]}
        write_text_atomic(out / f"{stem}_workspace.json", _json.dumps(summary, indent=2))
        conv = ", ".join(f"{n:,}: {v:.4g}" for n, v in sample.convergence)
        if sample.estimate is not None:
            e = sample.estimate
            print(f"workspace volume {e.volume:.4g} +/- {e.error:.2g} m^3 (one sigma; Monte Carlo, {e.points:,} points "
                  f"in a {e.box_volume:.4g} m^3 box, reach by position IK, which misses {e.miss_rate:.1%} of "
                  f"known-reachable points)")
        print(f"sampled workspace: voxel volume {sample.volume:.4g} m^3 (bounds {sample.volume_bounds[0]:.4g}-"
              f"{sample.volume_bounds[1]:.4g}; by samples {conv}), convex hull {sample.hull_volume:.4g} m^3, "
              f"maximum reach {sample.reach:.6g} m, Lee-Yang index {sample.lee_yang:.4g}")
    return EXIT_OK


def _cmd_simulate(args) -> int:
    from tqdm import tqdm

    from .figures import simulation_figures
    from .files import write_text_atomic
    from .simulate import simulate

    robot = _robot(args)
    q0 = _to_si(robot, args.values, args.radians, "values") if args.values else robot.home
    qd0 = _to_si(robot, args.rates, args.radians, "--rates")
    with tqdm(total=round(args.duration, 6), desc="simulate", unit="s", disable=args.no_progress, file=sys.stderr,
              bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s") as bar:
        sim = simulate(robot, q0, qd0, duration=args.duration, dt=args.dt,
                       progress=lambda t: bar.update(max(0.0, min(t, args.duration) - bar.n)))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(str(args.robot)).stem
    names = robot.variable_names
    header = ["t_s"] + [f"{n}_{'rad' if a else 'm'}" for n, a in zip(names, robot.is_revolute_variable)]
    header += [f"{n}_dot_{'rad_s' if a else 'm_s'}" for n, a in zip(robot.velocity_names, robot.is_angular_velocity)]
    header += ["kinetic_J", "potential_J", "energy_J"]
    rows = np.column_stack([sim.t, sim.q, sim.qd, sim.kinetic, sim.potential, sim.energy])
    lines = [",".join(header)] + [",".join(f"{v:.17g}" for v in row) for row in rows]
    csv = write_text_atomic(out / f"{stem}_simulation.csv", "\n".join(lines) + "\n")
    files = simulation_figures(sim, robot, out, stem)
    drift = float(sim.energy_drift)
    print(f"{robot.name}: {args.duration:g} s of motion from q0 with no applied torque, output every {float(sim.t[1] - sim.t[0]):g} s "
          f"(DOP853); energy {sim.energy[0]:.6g} J, largest drift {drift:.3g} J "
          f"({drift / max(abs(sim.energy[0]), 1e-300):.2g} relative); wrote {csv} and {len(files)} figures in {out}")
    return EXIT_OK


def _cmd_figures(args) -> int:
    from tqdm import tqdm

    from .gallery import CBKIT_ONLY_PANELS, figure_number, panel_key, write_gallery

    names = args.robots or list(bundled_robots())
    with tqdm(total=len(names), desc="figures", unit="robot", disable=args.no_progress, file=sys.stderr) as bar:
        files = write_gallery(args.out, names, args.resolution, args.revolutions, progress=lambda _: bar.update(1),
                              reading=args.reading)
    numbered = sorted({figure_number(f) for f in files if figure_number(f)}, key=panel_key)
    extra = [n for n in numbered if n in CBKIT_ONLY_PANELS]
    thesis = [n for n in numbered if n not in CBKIT_ONLY_PANELS]
    print(f"wrote {len(files)} files in {args.out}: {len(thesis)} thesis figures and panels ({thesis[0]}-{thesis[-1]}), "
          f"{len(extra)} panels of cbkit's own ({', '.join(extra) or 'none'}) and a drawing of each robot at its "
          "reference pose")
    return EXIT_OK


def _cmd_draw(args) -> int:
    from .drawing import save_drawing

    robot = _robot(args)
    q = _to_si(robot, args.values, args.radians, "values") if args.values else robot.home
    path = Path(args.output or f"{Path(str(args.robot)).stem}_pose.png")
    if path.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise InputError(f"{path}: the drawing is written as .png, .svg or .pdf")
    save_drawing(robot, path, q)
    print(f"wrote {path}: {robot.name} at q = {np.round(q, 6).tolist()} (rad or m)")
    return EXIT_OK


def _cmd_ik(args) -> int:
    from scipy.spatial.transform import Rotation

    from .ik import inverse_kinematics

    robot = _robot(args)
    if len(args.target) not in (3, 6):
        raise InputError(f"target: give X Y Z [m] or X Y Z ROLL PITCH YAW, got {len(args.target)} values")
    xyz = np.array(args.target[:3], dtype=float)
    if len(args.target) == 6:
        rpy = np.array(args.target[3:], dtype=float)
        rpy = rpy if args.radians else np.deg2rad(rpy)
        target = np.eye(4)
        target[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()  # URDF's rpy: Rz(yaw) Ry(pitch) Rx(roll)
        target[:3, 3] = xyz
    else:
        target = xyz
    res = inverse_kinematics(robot, target, frame=args.frame, seeds=args.seeds, rng=args.seed)
    values = np.where(robot.is_revolute_variable & (not args.radians), np.rad2deg(res.q), res.q)
    if args.json:
        print(json.dumps({"robot": robot.name, "variables": list(robot.variable_names), "q": res.q.tolist(),
                          "converged": bool(res.converged), "position_error_m": float(res.position_error),
                          "orientation_error_rad": float(res.orientation_error), "iterations": int(res.iterations),
                          "units": "q in rad or m"}, indent=2))
    else:
        unit = "rad" if args.radians else "deg"
        verdict = "converged" if res.converged else "NOT converged: the closest pose found"
        print(f"{robot.name}, frame {args.frame or robot.n + 1}: {verdict} (position error {float(res.position_error):.3g} m, "
              f"orientation error {float(res.orientation_error):.3g} rad, {int(res.iterations)} iterations)")
        print(_table(["variable", "value"], [[f"{n} [{unit if a else 'm'}]", v]
                                              for n, a, v in zip(robot.variable_names, robot.is_revolute_variable, values)],
                     fmt="{:>14.10g}"))
    return EXIT_OK if res.converged else EXIT_FAIL


def _cmd_sweep(args) -> int:
    from .figures import sweep_figures
    from .sweep import dynamic_sweep, sweep_figure_numbers, write_sweep_csv

    robot = _robot(args)
    qd = _to_si(robot, args.rates, args.radians, "--rates")
    qdd = _to_si(robot, args.accelerations, args.radians, "--accelerations")
    if args.steps is not None and args.steps < 2:
        raise InputError(f"--steps must be at least 2, got {args.steps}")
    formulations = ("thesis", "exact") if args.formulation == "both" else (args.formulation,)
    sweeps = {f: dynamic_sweep(robot, args.joint, steps=args.steps, method=args.method, formulation=f, rates=qd,
                               accelerations=qdd, reading=args.reading) for f in formulations}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(str(args.robot)).stem
    first = next(iter(sweeps.values()))
    csvs = []
    for f, sweep in sweeps.items():
        csvs.append(out / f"{stem}_sweep_{sweep.variable}_{f}.csv")
        write_sweep_csv(sweep, csvs[-1])
    files = sweep_figures(sweeps, out, stem, sweep_figure_numbers(robot, first))
    print(f"{robot.name}: {len(first.values)} points of {first.variable} ({', '.join(formulations)} formulation); "
          f"wrote {', '.join(str(c) for c in csvs)} and {len(files)} figures in {out}")
    return EXIT_OK


def _add_chain_args(p: argparse.ArgumentParser, when: str = "") -> None:
    """``--base`` and ``--tip``: the ends of a URDF's serial chain."""
    note = f"{when}: " if when else ""
    p.add_argument("--base", metavar="LINK", help=f"{note}base link of the chain (default the root)")
    p.add_argument("--tip", metavar="LINK", help=f"{note}tip link of one serial chain (default: the whole tree)")


_ROBOT_HELP = "bundled robot name (see 'cbkit robots'), or path to a robot .toml file or a .urdf (the whole tree)"


def _add_robot_arg(p: argparse.ArgumentParser, extra: str = "") -> None:
    """ROBOT, with ``--base`` and ``--tip`` for a URDF (read by :func:`_robot`)."""
    p.add_argument("robot", metavar="ROBOT", help=_ROBOT_HELP + extra)
    _add_chain_args(p, "a URDF ROBOT")
    p.add_argument("--floating", action="store_true",
                   help="a URDF ROBOT: free its base link (q starts with x y z qx qy qz qw, qd with vx vy vz wx wy wz)")


def _robot(args):
    """The ROBOT of a command: a bundled name, a robot file or a URDF (with --base, --tip)."""
    return load_robot(args.robot, base_link=args.base, tip_link=args.tip, floating=args.floating)


def _add_state_args(p: argparse.ArgumentParser) -> None:
    _add_robot_arg(p)
    p.add_argument("values", nargs="*", type=float, metavar="VALUE",
                   help="joint values in C-B order: deg (rad with --radians) or m for h; default the robot's reference values")
    p.add_argument("--rates", nargs="+", type=float, metavar="QD", help="joint rates: deg/s (rad/s with --radians) or m/s")
    p.add_argument("--accelerations", nargs="+", type=float, metavar="QDD",
                   help="joint accelerations: deg/s^2 (rad/s^2 with --radians) or m/s^2")
    p.add_argument("--radians", action="store_true", help="angles (and their rates) in radians instead of degrees")
    p.add_argument("--json", action="store_true", help="machine-readable output, SI units")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cbkit", description="Kinematics and dynamics of robots in C-B notation (Donoso 1992).")
    import cbkit  # the version comes from the package metadata, read here, after main() holds Ctrl-C

    parser.add_argument("--version", action="version", version=f"cbkit {cbkit.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("robots", help="list the bundled robots")
    p.set_defaults(func=_cmd_robots)

    p = sub.add_parser("fk", help="forward kinematics: frame positions (velocities, accelerations with rates)")
    _add_state_args(p)
    p.set_defaults(func=_cmd_fk)

    p = sub.add_parser("dynamics", help="inverse dynamics of one state: joint forces, moments and tau")
    _add_state_args(p)
    p.add_argument("--method", choices=("recursive", "matrix"), default="recursive")
    p.add_argument("--formulation", choices=("exact", "thesis"), default="exact")
    p.set_defaults(func=_cmd_dynamics)

    p = sub.add_parser("export-urdf", help="write the robot as URDF")
    _add_robot_arg(p)
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="URDF file to write ('-' for stdout)")
    p.add_argument("--force", action="store_true", help="replace an existing file that cbkit did not write")
    p.set_defaults(func=_cmd_export_urdf)

    p = sub.add_parser("validate", help="cross-check cbkit against Pinocchio, MuJoCo and Drake and write a report")
    p.add_argument("robots", nargs="*", metavar="ROBOT", help="bundled names or robot files (default: the five thesis robots)")
    p.add_argument("--states", type=int, default=1000, help="random states per robot (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random states (default 0)")
    p.add_argument("--report", metavar="DIR", default="report", help="folder for report.md, report.html, summary.json (default ./report)")
    p.add_argument("--junit", metavar="FILE", help="also write JUnit XML for CI systems")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--urdf", metavar="FILE", help="also import this URDF and check it against the engines on the original "
                                                 "file (an arm joint by joint; a tree whole)")
    _add_chain_args(p, "with --urdf")
    p.add_argument("--floating", action="store_true", help="with --urdf: free its root link (the whole tree)")
    p.add_argument("--random-robots", type=int, default=0, metavar="N", help="also check N seeded random C-B chains")
    p.add_argument("--check-baseline", action="store_true", help="compare each robot's sweep with its stored baseline")
    p.add_argument("--update-baseline", action="store_true", help="rewrite the stored baselines (on purpose)")
    p.add_argument("--baseline-dir", metavar="DIR", help="baseline folder (default: read the package's validation/baselines, write ./cbkit-baselines)")
    p.add_argument("--engines", metavar="LIST", help="reference engines, comma-separated (default: every installed one of pinocchio,mujoco,drake,pybullet)")
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser("compare", help="a URDF in Pinocchio, MuJoCo, Drake, PyBullet and C-B: do they agree, and if not, why")
    p.add_argument("urdf", metavar="URDF", nargs="+", help="URDF file, or several files or folders (searched for *.urdf): "
                                                         "one summary table")
    _add_chain_args(p)
    p.add_argument("--floating", action="store_true", help="free the root link (every engine's floating base, mapped "
                                                           "to cbkit's layout); the whole tree")
    p.add_argument("--engines", metavar="LIST", help="engines, comma-separated (default: every installed one of pinocchio,mujoco,drake,pybullet)")
    p.add_argument("--jobs", type=int, default=1, help="files compared at once, in a process pool (default 1)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="many files: submit them to this running Dask scheduler "
                                                          "(tcp://host:8786; needs the 'cluster' extra) instead")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (many files)")
    p.add_argument("--states", type=int, default=200, help="seeded random states (default 200; zero pose and limits added)")
    p.add_argument("--seed", type=int, default=0, help="seed of the states (default 0)")
    p.add_argument("--gravity", type=float, default=9.81, help="gravity along -Z of the root link [m/s^2] (default 9.81)")
    p.add_argument("--keep-joint-dynamics", action="store_true",
                   help="keep the URDF's damping, friction, limits and rotor inertia in the engines that read them")
    p.add_argument("--as-loaded", action="store_true",
                   help="each engine with its own defaults (MuJoCo's fusion and limit forces, PyBullet's inertia from "
                        "collision shapes, Drake's floating root): what each default does to this file")
    p.add_argument("--report", metavar="DIR", help="also write compare.md and compare.json there")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("baseline", help="write a regression baseline of any robot (bundled, robot file or URDF)")
    p.add_argument("model", metavar="MODEL", help="bundled name, robot .toml file or .urdf file")
    p.add_argument("-o", "--output", required=True, metavar="FILE.json", help="baseline file to write")
    p.add_argument("--states", type=int, default=20, help="seeded random states (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of the states (default 0)")
    _add_chain_args(p, "for a URDF")
    p.add_argument("--floating", action="store_true", help="a URDF: free its base link (a floating base)")
    p.add_argument("--gravity", type=float, default=9.81, help="URDF: gravity along -Z [m/s^2] (default 9.81)")
    p.set_defaults(func=_cmd_baseline)

    p = sub.add_parser("check", help="recompute a baseline and say what moved (exit 0 unchanged, 1 moved)")
    p.add_argument("baseline", metavar="FILE.json", help="a baseline written by 'cbkit baseline'")
    p.add_argument("model", nargs="?", metavar="MODEL", help="the model to check (default the one the baseline names)")
    _add_chain_args(p, "for a URDF MODEL (default: the baseline's)")
    p.add_argument("--floating", action="store_true", help="a URDF MODEL: free its base (default: the baseline's choice)")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("diff", help="two descriptions of a robot: changed parameters link by link, and their effect")
    p.add_argument("a", metavar="A", help="bundled name, robot file or URDF")
    p.add_argument("b", metavar="B", help="bundled name, robot file or URDF")
    _add_chain_args(p, "for URDFs, both")
    p.add_argument("--floating", action="store_true", help="URDFs: free both base links")
    p.add_argument("--states", type=int, default=200, help="seeded states for the effect (default 200)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--report", metavar="DIR", help="also write diff.md and diff.html (tau along a sweep, A and B)")
    p.set_defaults(func=_cmd_diff)

    p = sub.add_parser("import-urdf", help="a URDF serial arm into a C-B robot file")
    p.add_argument("file", metavar="FILE", help="URDF file")
    _add_chain_args(p)
    p.add_argument("-o", "--output", required=True, metavar="ROBOT.toml", help="robot file to write")
    p.set_defaults(func=_cmd_import_urdf)

    p = sub.add_parser("import-dh", help="a Denavit-Hartenberg table (CSV) into a C-B robot file")
    p.add_argument("table", metavar="TABLE.csv",
                   help="columns type,a,alpha,d,theta,lower,upper [mass,cx,cy,cz,Ixx,Iyy,Izz,Ixy,Iyz,Ixz]; deg and m")
    p.add_argument("--convention", choices=("standard", "modified"), default="standard",
                   help="standard DH, or Craig's modified DH (default standard)")
    p.add_argument("--name", default=None, help="robot name (default the file name)")
    p.add_argument("-o", "--output", required=True, metavar="ROBOT.toml", help="robot file to write")
    p.set_defaults(func=_cmd_import_dh)

    p = sub.add_parser("spaces", help="kinematic spaces (thesis section 2.4): curves, projections, 3-D views, sampled workspace")
    _add_robot_arg(p, " with a [spaces] table")
    p.add_argument("--out", metavar="DIR", default="spaces", help="output folder (default ./spaces)")
    p.add_argument("--section", nargs=2, type=float, metavar=("A", "B"), help="base rotation range of the 3-D views [deg]")
    p.add_argument("--resolution", type=int, default=41, metavar="N", help="points along each curve (default 41)")
    p.add_argument("--revolutions", type=int, default=25, metavar="M", help="base rotations across the section (default 25)")
    p.add_argument("--samples", type=int, default=0, metavar="N", help="also sample the workspace with N uniform joint configurations")
    p.add_argument("--rates", nargs="+", type=float, metavar="QD", help="joint rates of the velocity space (deg/s, m/s; default all 1 rad/s, m/s)")
    p.add_argument("--accelerations", nargs="+", type=float, metavar="QDD", help="joint accelerations (deg/s^2, m/s^2; default all 1)")
    p.add_argument("--radians", action="store_true", help="rates and accelerations in rad/s, rad/s^2")
    p.add_argument("--seed", type=int, default=0, help="seed of the workspace samples")
    p.add_argument("--volume-points", type=int, default=4000, metavar="M",
                   help="with --samples: Monte Carlo points of the volume estimate with its error (default 4000; 0: none)")
    p.add_argument("--reading", choices=("unity", "moving"), default=None,
                   help="the thesis' rates: unity = 1 on every joint (the default), moving = only each curve's "
                        "variable at 1; not with --rates/--accelerations")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_spaces)

    p = sub.add_parser("simulate", help="free motion from a state: CSV and figures of q(t) and the energy")
    _add_robot_arg(p)
    p.add_argument("values", nargs="*", type=float, metavar="VALUE", help="initial joint values (deg, m; default the reference pose)")
    p.add_argument("--rates", nargs="+", type=float, metavar="QD", help="initial rates (deg/s, m/s; default zero)")
    p.add_argument("--radians", action="store_true", help="angles in radians")
    p.add_argument("--duration", type=float, default=2.0, metavar="T", help="simulated time [s] (default 2)")
    p.add_argument("--dt", type=float, default=0.01, metavar="DT", help="output spacing and largest step [s] (default 0.01)")
    p.add_argument("--out", metavar="DIR", default="simulation", help="output folder (default ./simulation)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("figures", help="regenerate every thesis figure cbkit computes (2.5-2.38, 3.4-3.13) and the drawings")
    p.add_argument("robots", nargs="*", metavar="ROBOT", help="bundled names or robot files (default the thesis' five)")
    p.add_argument("--out", metavar="DIR", default="figures", help="output folder (default ./figures)")
    p.add_argument("--resolution", type=int, default=41, metavar="N", help="points along each curve (default 41)")
    p.add_argument("--revolutions", type=int, default=25, metavar="M", help="base rotations of the 3-D views (default 25)")
    p.add_argument("--reading", choices=("unity", "moving"), default=None,
                   help="the thesis' rates: unity = 1 on every joint (appendix C, the default), moving = only the "
                        "moving joint at 1 (section 3.3.3); not with --rates/--accelerations")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_figures)

    p = sub.add_parser("draw", help="a 3-D stick drawing of the robot at a pose (check a C-B table by eye)")
    _add_robot_arg(p)
    p.add_argument("values", nargs="*", type=float, metavar="VALUE", help="joint values (deg, m; default the reference pose)")
    p.add_argument("--radians", action="store_true", help="angles in radians")
    p.add_argument("-o", "--output", metavar="FILE", help="PNG, SVG or PDF (default ROBOT_pose.png)")
    p.set_defaults(func=_cmd_draw)

    p = sub.add_parser("ik", help="inverse kinematics: joint values for a target point or pose of a frame")
    _add_robot_arg(p)
    p.add_argument("target", nargs="+", type=float, metavar="X Y Z [ROLL PITCH YAW]",
                   help="target position [m] in the base frame, optionally roll pitch yaw (deg; URDF's rpy)")
    p.add_argument("--frame", type=int, metavar="K", help="C-B frame 1..n+1 (default n+1, the end effector)")
    p.add_argument("--seeds", type=int, default=8, help="starting points (default 8)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starting points (default 0)")
    p.add_argument("--radians", action="store_true", help="angles in radians (roll pitch yaw and the printed q)")
    p.add_argument("--json", action="store_true", help="print JSON (SI)")
    p.set_defaults(func=_cmd_ik)

    p = sub.add_parser("app", help="the interactive program in the browser: edit the table, move the joints, analyse")
    p.add_argument("robot", nargs="?", metavar="ROBOT", help="bundled name, robot .toml file or URDF (default cincinnati_t3)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; the next free one if taken; 0: any)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1, this machine only)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser; print the address")
    p.set_defaults(func=_cmd_app)

    p = sub.add_parser("table", help="the robot's C-B parameter table (Markdown)")
    _add_robot_arg(p)
    p.set_defaults(func=_cmd_table)

    p = sub.add_parser("sweep", help="dynamic sweep of the thesis' examples: CSV table and figures")
    _add_robot_arg(p)
    p.add_argument("--joint", metavar="K", help="moving variable, by name (theta3, h2, phi1) or 1-based index in q; default the robot file's [sweep]")
    p.add_argument("--steps", type=int, help="points along the range (default the robot file's, else 61)")
    p.add_argument("--out", metavar="DIR", default="sweep", help="output folder (default ./sweep)")
    p.add_argument("--method", choices=("recursive", "matrix"), default="recursive")
    p.add_argument("--formulation", choices=("both", "thesis", "exact"), default="both",
                   help="thesis (solid, as the thesis computed figs. 3.4-3.13), exact (dashed), or both (default)")
    p.add_argument("--rates", nargs="+", type=float, metavar="QD", help="rates of every variable (deg/s, m/s; default all 1 rad/s, m/s)")
    p.add_argument("--accelerations", nargs="+", type=float, metavar="QDD", help="accelerations (deg/s^2, m/s^2; default all 1)")
    p.add_argument("--radians", action="store_true", help="rates and accelerations in rad/s, rad/s^2")
    p.add_argument("--reading", choices=("unity", "moving"), default=None,
                   help="the thesis' rates: unity = 1 on every joint (appendix C, the default), moving = only the "
                        "moving joint at 1 (section 3.3.3); not with --rates/--accelerations")
    p.set_defaults(func=_cmd_sweep)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """cbkit's own warnings as one line on stderr; others as Python prints them."""
    from .errors import CBKitWarning

    if issubclass(category, CBKitWarning):
        print(f"cbkit: warning: {' '.join(str(message).split())}", file=sys.stderr)
    else:
        _PYTHON_SHOWWARNING(message, category, filename, lineno, file, line)


class _Interrupts:
    """Remembers a Ctrl-C even when a library swallows the KeyboardInterrupt it raises
    (then the command still exits 130 instead of finishing as if nothing happened)."""

    def __init__(self):
        self.seen = False

    def __call__(self, signum, frame):
        self.seen = True
        raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cbkit`` command; returns the exit status.

    0 success, 1 a check or comparison failed, 2 bad input (one line on stderr naming the
    file, joint and key), 130 interrupted (files being written are left old or new).
    """
    import signal
    import threading
    import warnings

    interrupts = _Interrupts()
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGINT, interrupts)
    try:
        _import_heavy()
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version, or a usage error (printed as one line)
            return exc.code if isinstance(exc.code, int) else EXIT_USAGE
        first_run.cli_hook(args)  # the kernels this command needs, compiled now if this machine has none yet
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            status = args.func(args)
        if interrupts.seen:
            raise KeyboardInterrupt
        return status
    except CBKitError as exc:
        print(f"cbkit: error: {exc.one_line()}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # `cbkit ... | head`: the reader left; nothing more to say
        sys.stderr.close()
        return EXIT_USAGE
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"cbkit: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("cbkit: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, not bad input: still one line, and the way to see more
        if os.environ.get("CBKIT_DEBUG"):
            raise
        print(f"cbkit: internal error: {type(exc).__name__}: {' '.join(str(exc).split())[:300]} "
              "(set CBKIT_DEBUG=1 for the traceback, and please report it)", file=sys.stderr)
        return EXIT_USAGE
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


#: True when the process is the ``cbkit`` command itself (:func:`console`), not a caller of main()
_CONSOLE = False


def console() -> None:
    """The ``cbkit`` command's entry point: :func:`main`, its status the process's."""
    global _CONSOLE
    _CONSOLE = True
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    console()
