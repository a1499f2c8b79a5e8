"""The commands about a robot's description: list, table, drawing, URDF and DH in and out."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..robotfile import bundled_mechanisms, bundled_robots
from .exits import EXIT_OK
from .common import add_chain_args, add_robot_arg, closed_state, finite, robot_of


def register(sub) -> None:
    """Add this group's commands to the ``cbkit`` parser's subcommands."""
    p = sub.add_parser("robots", help="list the bundled robots (the thesis' five, then the closed-chain mechanisms)")
    p.set_defaults(func=_cmd_robots)

    p = sub.add_parser("table", help="the robot's C-B parameter table (Markdown)")
    add_robot_arg(p)
    p.set_defaults(func=_cmd_table)

    p = sub.add_parser("draw", help="a 3-D stick drawing of the robot at a pose (check a C-B table by eye)")
    add_robot_arg(p)
    p.add_argument("values", nargs="*", type=finite, metavar="VALUE", help="joint values (deg, m; default the reference "
                   "pose); a mechanism's independent (actuated) values alone are assembled")
    p.add_argument("--radians", action="store_true", help="angles in radians")
    p.add_argument("-o", "--output", metavar="FILE", help="PNG, SVG or PDF (default ROBOT_pose.png)")
    p.add_argument("--frame", action="append", metavar="NAME", help="star this frame as an end effector (repeat for "
                   "more; default: a chain's end effector, a tree's leaves with mass)")
    p.set_defaults(func=_cmd_draw)

    p = sub.add_parser("export-urdf", help="write the robot as URDF")
    add_robot_arg(p)
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="URDF file to write ('-' for stdout)")
    p.add_argument("--force", action="store_true", help="replace an existing file that cbkit did not write")
    p.set_defaults(func=_cmd_export_urdf)

    p = sub.add_parser("export", help="write the robot as URDF or MJCF (MuJoCo)")
    add_robot_arg(p)
    p.add_argument("--format", choices=("urdf", "mjcf"), default=None,
                   help="the file's format (default from the name: .xml is MJCF, else URDF)")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="file to write ('-' for stdout)")
    p.add_argument("--limits", action="store_true", help="MJCF: write the joint limits as ranges (default none)")
    p.add_argument("--force", action="store_true", help="replace an existing file that cbkit did not write")
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("import-urdf", help="a URDF serial arm into a C-B robot file")
    p.add_argument("file", metavar="FILE", help="URDF file")
    add_chain_args(p)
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


def _columns(rows) -> None:
    widths = [max(len(str(row[c])) for row in rows) for c in range(len(rows[0]))]
    for row in rows:
        print("  ".join(str(v).ljust(w) for v, w in zip(row, widths)).rstrip())


def _cmd_robots(args) -> int:
    from ..loading import load_robot
    from ..loops import degrees_of_freedom

    rows = [("name", "robot", "joints", "dof", "source")]
    for name in bundled_robots():
        r = load_robot(name)
        rows.append((name, r.name, "".join(t.value for t in r.joint_types), r.dof, r.source))
    _columns(rows)
    rows = [("name", "robot", "loops", "dof", "tree dof", "actuated")]
    for name in bundled_mechanisms():
        r = load_robot(name)
        dof = degrees_of_freedom(r)
        rows.append((name, r.name, len(r.loops), dof.mobility, r.nv, ", ".join(r.variable_names[k] for k in r.actuated_variables)))
    print()
    print("closed-chain mechanisms (docs/closed-chains.md; dof: the mobility, nv - rank J_c at the home pose):")
    _columns(rows)
    return EXIT_OK


def _cmd_table(args) -> int:
    from ..tables import parameter_table

    robot = robot_of(args)
    if robot.loops:  # a mechanism: its home pose must assemble and keep a degree of freedom
        from ..errors import ModelError
        from ..loops import mechanism_problems

        problems = mechanism_problems(robot)
        if problems:
            raise ModelError(f"{args.robot}: " + "; ".join(problems), [("loops", p) for p in problems])
    print(parameter_table(robot))
    return EXIT_OK


def _cmd_draw(args) -> int:
    from ..drawing import save_drawing

    robot = robot_of(args)
    args.rates = args.accelerations = None
    q, _, _, _ = closed_state(robot, args, "the drawing's links")
    path = Path(args.output or f"{Path(str(args.robot)).stem}_pose.png")
    if path.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise InputError(f"{path}: the drawing is written as .png, .svg or .pdf")
    save_drawing(robot, path, q, frames=args.frame)
    print(f"wrote {path}: {robot.name} at q = {np.round(q, 6).tolist()} (rad or m)")
    return EXIT_OK


def _cmd_export_urdf(args) -> int:
    from cbkit.converters.urdf import to_urdf, write_urdf

    robot = robot_of(args)
    if args.output == "-":
        sys.stdout.write(to_urdf(robot))
    else:
        write_urdf(robot, args.output, force=args.force)
        print(f"wrote {args.output} ({robot.name}, {robot.dof} variables)")
    return EXIT_OK


def _cmd_export(args) -> int:
    fmt = args.format or ("mjcf" if str(args.output).lower().endswith(".xml") else "urdf")
    if fmt == "urdf":
        if args.limits:
            raise InputError("--limits applies to --format mjcf (a URDF always has its limits)")
        return _cmd_export_urdf(args)
    from cbkit.converters.mjcf import check_compiles, to_mjcf, write_mjcf

    robot = robot_of(args)
    if args.output == "-":
        text = to_mjcf(robot, limits=args.limits)
        check_compiles(text, robot.name)
        sys.stdout.write(text)
    else:
        write_mjcf(robot, args.output, force=args.force, limits=args.limits)
        print(f"wrote {args.output} ({robot.name}, {robot.dof} variables, MJCF)")
    return EXIT_OK


def _cmd_import_urdf(args) -> int:
    from cbkit.converters.urdf import from_urdf

    from ..robotfile import write_robot

    robot = from_urdf(args.file, args.base, args.tip)
    write_robot(robot, args.output)
    movable = [j.name or f"joint{i}" for i, j in enumerate(robot.joints, 1) if j.type.nvars]
    print(f"wrote {args.output}: {robot.name}, {robot.n} C-B links, {robot.dof} variables ({', '.join(movable)})")
    return EXIT_OK


def _cmd_import_dh(args) -> int:
    from cbkit.converters.dh import from_dh

    from ..robotfile import write_robot

    robot = from_dh(args.table, args.convention, name=args.name or Path(args.table).stem)
    write_robot(robot, args.output)
    print(f"wrote {args.output}: {robot.name}, {robot.n} C-B links, {robot.dof} variables")
    return EXIT_OK
