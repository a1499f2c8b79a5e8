"""The analyses of one robot: kinematics, dynamics, IK, sweeps, kinematic spaces, simulation, figures."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..robotfile import bundled_robots
from .exits import EXIT_FAIL, EXIT_OK
from ..robotfile import MAX_SWEEP_STEPS
from ..state import positive_int
from ..workspace import MAX_SAMPLES, MAX_VOLUME_POINTS
from .common import (SEED, add_robot_arg, add_state_args, closed_state, finite, integer, positive, robot_of,
                     spanning_tree_note, table, to_si)


def register(sub) -> None:
    """Add this group's commands to the ``cbkit`` parser's subcommands."""
    p = sub.add_parser("fk", help="forward kinematics: frame positions (velocities, accelerations with rates)")
    add_state_args(p)
    p.set_defaults(func=_cmd_fk)

    p = sub.add_parser("dynamics", help="inverse dynamics of one state: joint forces, moments and tau")
    add_state_args(p)
    p.add_argument("--method", choices=("recursive", "matrix"), default="recursive")
    p.add_argument("--formulation", choices=("exact", "thesis"), default="exact")
    p.set_defaults(func=_cmd_dynamics)

    p = sub.add_parser("ik", help="inverse kinematics: joint values for a target point or pose of a frame")
    add_robot_arg(p)
    p.add_argument("target", nargs="+", type=finite, metavar="X Y Z [ROLL PITCH YAW]",
                   help="target position [m] in the base frame, optionally roll pitch yaw (deg; URDF's rpy)")
    p.add_argument("--frame", type=int, metavar="K", help="C-B frame 1..n+1 (default n+1, the end effector)")
    p.add_argument("--seeds", type=integer(1), default=8, help="starting points (default 8)")
    p.add_argument("--seed", type=SEED, default=0, help="seed of the random starting points (default 0)")
    p.add_argument("--radians", action="store_true", help="angles in radians (roll pitch yaw and the printed q)")
    p.add_argument("--json", action="store_true", help="print JSON (SI)")
    p.set_defaults(func=_cmd_ik)

    p = sub.add_parser("sweep", help="dynamic sweep of the thesis' examples: CSV table and figures")
    add_robot_arg(p)
    p.add_argument("--joint", metavar="K", help="moving variable, by name (theta3, h2, phi1) or 1-based index in q; default the robot file's [sweep]")
    p.add_argument("--steps", type=integer(2, MAX_SWEEP_STEPS, "MAX_SWEEP_STEPS"), help="points along the range (default the robot file's, else 61)")
    p.add_argument("--out", metavar="DIR", default="sweep", help="output folder (default ./sweep)")
    p.add_argument("--method", choices=("recursive", "matrix"), default="recursive")
    p.add_argument("--formulation", choices=("both", "thesis", "exact"), default="both",
                   help="thesis (solid, as the thesis computed figs. 3.4-3.13), exact (dashed), or both (default)")
    p.add_argument("--rates", nargs="+", type=finite, metavar="QD", help="rates of every variable (deg/s, m/s; default all 1 rad/s, m/s)")
    p.add_argument("--accelerations", nargs="+", type=finite, metavar="QDD", help="accelerations (deg/s^2, m/s^2; default all 1)")
    p.add_argument("--radians", action="store_true", help="rates and accelerations in rad/s, rad/s^2")
    p.add_argument("--reading", choices=("unity", "moving"), default=None,
                   help="the thesis' rates: unity = 1 on every joint (appendix C, the default), moving = only the "
                        "moving joint at 1 (section 3.3.3); not with --rates/--accelerations")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("spaces", help="kinematic spaces (thesis section 2.4): curves, projections, 3-D views, sampled workspace")
    add_robot_arg(p, " with a [spaces] table")
    p.add_argument("--out", metavar="DIR", default="spaces", help="output folder (default ./spaces)")
    p.add_argument("--section", nargs=2, type=finite, metavar=("A", "B"), help="base rotation range of the 3-D views [deg]")
    p.add_argument("--resolution", type=integer(2), default=41, metavar="N", help="points along each curve (default 41)")
    p.add_argument("--revolutions", type=integer(2), default=25, metavar="M", help="base rotations across the section (default 25)")
    p.add_argument("--samples", type=integer(0, MAX_SAMPLES, "MAX_SAMPLES"), default=0, metavar="N",
                   help=f"also sample the workspace with N uniform joint configurations (10 to {MAX_SAMPLES:,})")
    p.add_argument("--rates", nargs="+", type=finite, metavar="QD", help="joint rates of the velocity space (deg/s, m/s; default all 1 rad/s, m/s)")
    p.add_argument("--accelerations", nargs="+", type=finite, metavar="QDD", help="joint accelerations (deg/s^2, m/s^2; default all 1)")
    p.add_argument("--radians", action="store_true", help="rates and accelerations in rad/s, rad/s^2")
    p.add_argument("--seed", type=SEED, default=0, help="seed of the workspace samples")
    p.add_argument("--volume-points", type=integer(0, MAX_VOLUME_POINTS, "MAX_VOLUME_POINTS"), default=4000, metavar="M",
                   help="with --samples: Monte Carlo points of the volume estimate with its error (default 4000; 0: none)")
    p.add_argument("--reading", choices=("unity", "moving"), default=None,
                   help="the thesis' rates: unity = 1 on every joint (the default), moving = only each curve's "
                        "variable at 1; not with --rates/--accelerations")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_spaces)

    p = sub.add_parser("simulate", help="free motion from a state: CSV and figures of q(t) and the energy")
    add_robot_arg(p)
    p.add_argument("values", nargs="*", type=finite, metavar="VALUE", help="initial joint values (deg, m; default the reference pose)")
    p.add_argument("--rates", nargs="+", type=finite, metavar="QD", help="initial rates (deg/s, m/s; default zero)")
    p.add_argument("--radians", action="store_true", help="angles in radians")
    p.add_argument("--duration", type=positive, default=2.0, metavar="T", help="simulated time [s] (default 2)")
    p.add_argument("--dt", type=positive, default=0.01, metavar="DT", help="output spacing and largest step [s] (default 0.01)")
    p.add_argument("--out", metavar="DIR", default="simulation", help="output folder (default ./simulation)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("figures", help="regenerate every thesis figure cbkit computes (2.5-2.38, 3.4-3.13) and the drawings")
    p.add_argument("robots", nargs="*", metavar="ROBOT", help="bundled names or robot files (default the thesis' five)")
    p.add_argument("--out", metavar="DIR", default="figures", help="output folder (default ./figures)")
    p.add_argument("--resolution", type=integer(2), default=41, metavar="N", help="points along each curve (default 41)")
    p.add_argument("--revolutions", type=integer(2), default=25, metavar="M", help="base rotations of the 3-D views (default 25)")
    p.add_argument("--reading", choices=("unity", "moving"), default=None,
                   help="the thesis' rates: unity = 1 on every joint (appendix C, the default), moving = only the "
                        "moving joint at 1 (section 3.3.3); not with --rates/--accelerations")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_figures)


def _cmd_fk(args) -> int:
    robot = robot_of(args)
    q, qd, qdd, _ = closed_state(robot, args, "the frames")
    from ..kinematics import forward_kinematics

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
    print(table(header, rows))
    return EXIT_OK


def _cmd_dynamics(args) -> int:
    robot = robot_of(args)
    q, qd, qdd, closed = closed_state(robot, args, "tau and the joint wrenches",
                                      tree="the closed mechanism's actuated and closure forces follow, "
                                           "by cbkit.loops.parallel_inverse_dynamics")
    from ..dynamics import inverse_dynamics

    zeros = np.zeros(robot.dof)
    d = inverse_dynamics(robot, q, zeros if qd is None else qd, zeros if qdd is None else qdd,
                         method=args.method, formulation=args.formulation)
    mechanism = None
    if closed:  # a mechanism at a closed state: its actuated forces (the passive joints' zero) and closure forces
        from ..loops import loop_forces, parallel_inverse_dynamics

        tau_m, f = parallel_inverse_dynamics(robot, q, zeros if qd is None else qd, zeros if qdd is None else qdd)
        mechanism = {"tau": tau_m, "loop_forces": loop_forces(robot, q, f)}
    if args.json:
        extra = {} if mechanism is None else {"mechanism": {
            "tau": mechanism["tau"].tolist(), "loop_forces": {k: v.tolist() for k, v in mechanism["loop_forces"].items()},
            "note": "the closed mechanism: actuated forces (the passive joints' zero) and per loop the wrench its second "
                    "frame exerts on its first, in the first's frame (N, N m)"}}
        print(json.dumps({"robot": robot.name, "method": args.method, "formulation": args.formulation,
                          "variables": list(robot.variable_names), "tau": d.tau.tolist(), **extra,
                          "forces": d.forces.tolist(), "moments": d.moments.tolist(),
                          "units": "SI: tau in N m (angles) or N (h); forces N; moments N m about J_i, base frame"},
                         indent=2))
        return EXIT_OK
    rows = [[f"J{i + 1}" if robot.is_chain else robot.joint_names[i], *d.forces[i], np.linalg.norm(d.forces[i]), *d.moments[i], np.linalg.norm(d.moments[i])]
            for i in range(robot.n)]
    print(f"{robot.name}: joint wrenches on link i from link i-1, base frame ({args.method}, {args.formulation})")
    print(table(["joint", "Fx [N]", "Fy [N]", "Fz [N]", "|F| [N]", "Mx [Nm]", "My [Nm]", "Mz [Nm]", "|M| [Nm]"], rows))
    print()
    units = ["N m" if rev else "N" for rev in robot.is_angular_velocity]
    print(table(["variable", "tau"], [[f"{n} [{u}]", t] for n, u, t in zip(robot.velocity_names, units, d.tau)]))
    if mechanism is not None:
        act = [k - 1 if robot.floating else k for k in robot.actuated_variables]
        print()
        print(f"{robot.name}, the closed mechanism: actuated forces (the passive joints' zero; exact formulation)")
        print(table(["variable", "tau"], [[f"{robot.velocity_names[k]} [{units[k]}]", mechanism["tau"][k]] for k in act]))
        print()
        print("closure forces: per loop the wrench its second frame exerts on its first, in the first's frame")
        rows = [[name, *w] for name, w in mechanism["loop_forces"].items() if len(w) == 6]
        if rows:
            print(table(["loop", "Fx [N]", "Fy [N]", "Fz [N]", "Mx [Nm]", "My [Nm]", "Mz [Nm]"], rows))
        rows = [[name, *w] for name, w in mechanism["loop_forces"].items() if len(w) != 6]
        if rows:
            print(table(["coupling", "force on its leader [N m or N]"], rows))
    return EXIT_OK


def _cmd_ik(args) -> int:
    from scipy.spatial.transform import Rotation

    from ..ik import inverse_kinematics

    robot = robot_of(args)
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
    spanning_tree_note(robot, "the inverse kinematics solves",
                       "the q found need not close them (cbkit.assemble solves the closure for the actuated values)")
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
        print(table(["variable", "value"], [[f"{n} [{unit if a else 'm'}]", v]
                                              for n, a, v in zip(robot.variable_names, robot.is_revolute_variable, values)],
                     fmt="{:>14.10g}"))
    return EXIT_OK if res.converged else EXIT_FAIL


def _cmd_sweep(args) -> int:
    from ..figures import sweep_figures
    from ..sweep import dynamic_sweep, sweep_figure_numbers, write_sweep_csv

    robot = robot_of(args)
    spanning_tree_note(robot, "the sweep moves one variable of",
                       "the others held, its states do not close them (docs/closed-chains.md)")
    qd = to_si(robot, args.rates, args.radians, "--rates")
    qdd = to_si(robot, args.accelerations, args.radians, "--accelerations")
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


def _cmd_spaces(args) -> int:
    import json as _json

    from tqdm import tqdm

    from ..files import write_text_atomic
    from ..space_figures import projection_figures, view_figures, workspace_figures, workspace_viewer
    from ..spaces import kinematic_spaces, write_curves_csv
    from ..workspace import sample_workspace

    if args.samples:  # checked before any work (0: no sampling)
        positive_int("--samples", args.samples, minimum=10)
        if args.volume_points:
            positive_int("--volume-points", args.volume_points, minimum=10)
    robot = robot_of(args)
    section = None if args.section is None else tuple(np.deg2rad(args.section))
    qd = to_si(robot, args.rates, args.radians, "--rates")
    qdd = to_si(robot, args.accelerations, args.radians, "--accelerations")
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

    from ..figures import simulation_figures
    from ..files import write_text_atomic
    from ..simulate import simulate, simulation_steps

    robot = robot_of(args)
    q0 = to_si(robot, args.values, args.radians, "values") if args.values else robot.home
    qd0 = to_si(robot, args.rates, args.radians, "--rates")
    simulation_steps(args.duration, args.dt)  # --duration and --dt checked before the progress bar shows them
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

    from ..gallery import CBKIT_ONLY_PANELS, figure_number, panel_key, write_gallery

    names = args.robots or list(bundled_robots())
    with tqdm(total=len(names), desc="figures", unit="robot", disable=args.no_progress, file=sys.stderr) as bar:
        files = write_gallery(args.out, names, args.resolution, args.revolutions, progress=lambda _: bar.update(1),
                              reading=args.reading)
    numbered = sorted({figure_number(f) for f in files if figure_number(f)}, key=panel_key)
    extra = [n for n in numbered if n in CBKIT_ONLY_PANELS]
    thesis = [n for n in numbered if n not in CBKIT_ONLY_PANELS]
    span = f" ({thesis[0]}-{thesis[-1]})" if thesis else ""
    print(f"wrote {len(files)} files in {args.out}: {len(thesis)} thesis figures and panels{span}, "
          f"{len(extra)} panels of cbkit's own ({', '.join(extra) or 'none'}) and a drawing of each robot at its "
          "reference pose")
    return EXIT_OK
