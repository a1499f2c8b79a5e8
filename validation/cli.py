"""The validation's commands: validate, compare, baseline, check, diff (registered on ``cbkit``'s one parser)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from cbkit.cli.exits import EXIT_FAIL, EXIT_OK
from cbkit.cli.common import add_chain_args, spanning_tree_note
from cbkit.errors import CBKitError, InputError
from cbkit.robotfile import bundled_mechanisms, bundled_robots


def register(sub) -> None:
    """Add this group's commands to the ``cbkit`` parser's subcommands."""
    p = sub.add_parser("validate", help="cross-check cbkit against Pinocchio, MuJoCo and Drake and write a report")
    p.add_argument("robots", nargs="*", metavar="ROBOT", help="bundled names or robot files (default: the five thesis robots)")
    p.add_argument("--states", type=int, default=1000, help="random states per robot (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random states (default 0)")
    p.add_argument("--report", metavar="DIR", default="report", help="folder for report.md, report.html, summary.json (default ./report)")
    p.add_argument("--junit", metavar="FILE", help="also write JUnit XML for CI systems")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("-v", "--verbose", action="store_true", help="print every check, not only the engine matrix and "
                                                               "the failures")
    p.add_argument("--urdf", metavar="FILE", help="also import this URDF and check it against the engines on the original "
                                                 "file (an arm joint by joint; a tree whole)")
    add_chain_args(p, "with --urdf")
    p.add_argument("--floating", action="store_true", help="with --urdf: free its root link (the whole tree)")
    p.add_argument("--frame", action="append", metavar="LINK", help="with --urdf, a tree: compare this link's "
                   "Jacobians (repeat for more; default: every leaf with mass a joint moves)")
    p.add_argument("--random-robots", type=int, default=0, metavar="N", help="also check N seeded random C-B chains")
    p.add_argument("--check-baseline", action="store_true", help="compare each robot's sweep with its stored baseline")
    p.add_argument("--update-baseline", action="store_true", help="rewrite the stored baselines (on purpose)")
    p.add_argument("--baseline-dir", metavar="DIR", help="baseline folder (default: read the package's validation/baselines, write ./cbkit-baselines)")
    p.add_argument("--engines", metavar="LIST", help="reference engines, comma-separated (default: every installed one of pinocchio,mujoco,drake,pybullet)")
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser("compare", help="a URDF in Pinocchio, MuJoCo, Drake, PyBullet and C-B: do they agree, and if not, why")
    p.add_argument("urdf", metavar="URDF", nargs="+", help="URDF file, or several files or folders (searched for *.urdf): "
                                                         "one summary table; or A B, two descriptions of one robot "
                                                         "(any formats cbkit reads) compared with each other")
    p.add_argument("--pair", action="store_true", help="A B are two descriptions of one robot: compare them with each "
                   "other (implied when A or B is not a URDF, or with --map; two URDFs without it are two models)")
    p.add_argument("--map", action="append", metavar="A=B", help="two descriptions: A's joint A is B's joint B "
                   "(repeat; or a file of A=B lines); other joints are matched by name")
    add_chain_args(p)
    p.add_argument("--floating", action="store_true", help="free the root link (every engine's floating base, mapped "
                                                           "to cbkit's layout); the whole tree")
    p.add_argument("--frame", action="append", metavar="LINK", help="a tree: compare this link's Jacobian and "
                   "d/dt(J) qd (repeat for more; default: every leaf with mass a joint moves)")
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
    add_chain_args(p, "for a URDF")
    p.add_argument("--floating", action="store_true", help="a URDF: free its base link (a floating base)")
    p.add_argument("--gravity", type=float, default=9.81, help="URDF: gravity along -Z [m/s^2] (default 9.81)")
    p.set_defaults(func=_cmd_baseline)

    p = sub.add_parser("check", help="recompute a baseline and say what moved (exit 0 unchanged, 1 moved)")
    p.add_argument("baseline", metavar="FILE.json", help="a baseline written by 'cbkit baseline'")
    p.add_argument("model", nargs="?", metavar="MODEL", help="the model to check (default the one the baseline names)")
    add_chain_args(p, "for a URDF MODEL (default: the baseline's)")
    p.add_argument("--floating", action="store_true", help="a URDF MODEL: free its base (default: the baseline's choice)")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("diff", help="two descriptions of a robot: changed parameters link by link, and their effect")
    p.add_argument("a", metavar="A", help="bundled name, robot file or URDF")
    p.add_argument("b", metavar="B", help="bundled name, robot file or URDF")
    add_chain_args(p, "for URDFs, both")
    p.add_argument("--floating", action="store_true", help="URDFs: free both base links")
    p.add_argument("--states", type=int, default=200, help="seeded states for the effect (default 200)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--report", metavar="DIR", help="also write diff.md and diff.html (tau along a sweep, A and B)")
    p.set_defaults(func=_cmd_diff)


def _numbers(args, *names: str) -> None:
    """Refuse, one line naming the option, a command-line number these commands cannot
    use: ``--gravity`` not finite (NaN would reach every engine and compare as NaN),
    ``--states`` below 1, ``--seed`` negative (numpy refuses it deep inside)."""
    for name in names:
        value = getattr(args, name, None)
        if value is None:
            continue
        option = "--" + name.replace("_", "-")
        if name == "gravity" and not np.isfinite(value):
            raise InputError(f"{option} must be a finite number [m/s^2], got {value}")
        if name == "states" and value < 1:
            raise InputError(f"{option} must be at least 1, got {value}")
        if name == "seed" and value < 0:
            raise InputError(f"{option} must be >= 0, got {value}")


def _loops_notes(models, what: str, then: str | None = None) -> None:
    """:func:`cbkit.cli.common.spanning_tree_note` for each named robot (bundled or a robot
    file) that has loops; a URDF holds none, and a model that does not load is the
    command's own error to say."""
    from cbkit.converters.models import is_urdf
    from cbkit.errors import CBKitError
    from cbkit.loading import load_robot

    for spec in models:
        if is_urdf(spec) or Path(str(spec)).is_dir() or Path(str(spec)).suffix.lower() == ".xml":
            continue
        try:
            robot = load_robot(spec)
        except (CBKitError, OSError):
            continue
        spanning_tree_note(robot, what, *([then] if then else []))


def _cmd_validate(args) -> int:
    from cbkit.validation.engines import missing_engine_hint, parse_engines, skipped_engines
    from cbkit.validation.run import run_validation

    engines = parse_engines(args.engines)
    if skipped_engines(args.engines):
        print(missing_engine_hint(skipped_engines(args.engines)), file=sys.stderr)
    _numbers(args, "states", "seed")
    if args.random_robots < 0:
        raise InputError(f"--random-robots must be >= 0, got {args.random_robots}")
    if (args.base or args.tip or args.floating or args.frame) and not args.urdf:
        raise InputError("--base, --tip, --floating and --frame go with --urdf FILE")
    if args.floating and args.tip:
        raise InputError("--floating takes the whole tree; give no --tip")
    if args.report and Path(args.report).exists() and not Path(args.report).is_dir():
        raise InputError(f"--report {args.report}: exists and is not a folder")
    named = args.robots or ([] if (args.urdf or args.random_robots) else list(bundled_robots()))
    _loops_notes(named, "the validation checks", "its closures against Pinocchio, MuJoCo and Drake in the report's "
                                                 "'Closed chains' section (validation/loops_check.py)")
    # the default run: the thesis' five and the bundled mechanisms' closures
    mechanisms = [] if (args.robots or args.urdf or args.random_robots) else list(bundled_mechanisms())
    return run_validation(
        mechanisms=mechanisms,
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
        frames=args.frame,
        random_robots=args.random_robots,
        check_baseline=args.check_baseline,
        update_baseline=args.update_baseline,
        baseline_dir=args.baseline_dir,
        engines=engines,
        verbose=args.verbose,
    )


def _cmd_compare(args) -> int:
    from cbkit.validation.compare import compare_urdf, comparison_markdown
    from cbkit.validation.engines import parse_engines

    _numbers(args, "states", "seed", "gravity")
    mechanism = _mechanism(args.urdf)
    if mechanism is not None:
        return _compare_mechanism(args, mechanism)
    if _two_descriptions(args):
        return _compare_two(args)
    # None: every installed one, the rest named; "" is refused as "," is
    engines = parse_engines(args.engines) if args.engines is not None else None
    if len(args.urdf) > 1 or Path(args.urdf[0]).is_dir() or args.scheduler is not None:
        return _compare_many(args, engines)
    if args.floating and args.tip:
        raise InputError("--floating takes the whole tree; give no --tip")
    result = compare_urdf(args.urdf[0], args.base, args.tip, engines, states=args.states, seed=args.seed,
                          gravity=args.gravity, keep_joint_dynamics=args.keep_joint_dynamics, as_loaded=args.as_loaded,
                          whole=args.tip is None, floating=args.floating, frame=args.frame)
    from cbkit.validation.compare import printable

    text = comparison_markdown(result)
    sys.stdout.write(printable(text))  # a file name that is not UTF-8, escaped
    if args.report:
        from cbkit.validation.compare import write_comparison

        for path in write_comparison(result, Path(args.report)):
            print(f"wrote {path}")
    return result.exit_code  # 0 agree, 1 disagree, 2 not compared (a party, cbkit too, could not load it)


def _mechanism(models):
    """``compare MECHANISM``: one bundled mechanism's name, robot file, MJCF (its connect
    and weld equalities) or SDF (its closing joints) that has loops, loaded; None for
    anything else (compared as before: a URDF holds no loop)."""
    from cbkit.converters.models import is_urdf
    from cbkit.loading import load_robot
    from cbkit.robotfile import read_robot_file

    if len(models) != 1:
        return None
    spec = str(models[0])
    if spec in bundled_mechanisms() or (Path(spec).suffix.lower() == ".toml" and Path(spec).is_file()
                                        and not is_urdf(spec)):
        robot = read_robot_file(spec)  # a file that does not read: its one line, exit 2
        return robot if robot.loops else None
    if Path(spec).suffix.lower() in (".xml", ".sdf") and Path(spec).is_file():
        try:
            robot = load_robot(spec)
        except CBKitError:
            return None  # compared as before, which names why it does not read
        if robot.loops:
            names = ", ".join(loop.name for loop in robot.loops)
            print(f"{spec}: cbkit reads its {len(robot.loops)} loop closure(s) ({names}); the engines hold the "
                  "closed mechanism as cbkit read it (validation/loops_check.py builds their models from it), not "
                  "the file itself", file=sys.stderr)
            return robot
    return None


def _compare_mechanism(args, robot) -> int:
    from cbkit.validation.compare import compare_mechanism, mechanism_markdown, printable, write_mechanism_comparison
    from cbkit.validation.engines import parse_engines

    tree_only = [o for o, v in (("--base", args.base), ("--tip", args.tip), ("--floating", args.floating),
                                ("--frame", args.frame), ("--map", args.map), ("--pair", args.pair),
                                ("--scheduler", args.scheduler), ("--jobs", args.jobs != 1),
                                ("--as-loaded", args.as_loaded), ("--keep-joint-dynamics", args.keep_joint_dynamics),
                                ("--gravity", args.gravity != 9.81)) if v]
    if tree_only:
        raise InputError(f"{', '.join(tree_only)}: not for a mechanism ({robot.name} has loops: its closures are "
                         "compared, with the robot file's own base and gravity)")
    from cbkit.state import check_budget
    from cbkit.validation.compare import _work_per_state

    check_budget("--states", args.states, _work_per_state(robot.nv, robot.n + 2))  # before the states are allocated
    engines = parse_engines(args.engines) if args.engines is not None else None
    c = compare_mechanism(robot, engines, states=args.states, seed=args.seed)
    sys.stdout.write(printable(mechanism_markdown(c)))
    if args.report:
        for path in write_mechanism_comparison(c, Path(args.report)):
            print(f"wrote {path}")
    return c.exit_code  # 0 agree (Pinocchio exact, MuJoCo and Drake within their softness), 1 disagree, 2 not compared


def _two_descriptions(args) -> bool:
    """``compare A B`` of two descriptions: ``--pair`` or ``--map``, or two models of which
    one is not a URDF (nor a folder): two URDFs alone stay two models against the engines."""
    from cbkit.converters.models import is_urdf

    if args.pair or args.map:
        return True
    return len(args.urdf) == 2 and not all(is_urdf(x) or Path(x).is_dir() for x in args.urdf)


def _compare_two(args) -> int:
    from cbkit.validation.two_models import compare_models, two_models_markdown, write_two_models

    if len(args.urdf) != 2:
        raise InputError(f"two descriptions of one robot: give A and B (got {len(args.urdf)} models)")
    engine_only = [o for o, v in (("--engines", args.engines), ("--frame", args.frame), ("--scheduler", args.scheduler),
                                  ("--jobs", args.jobs != 1), ("--as-loaded", args.as_loaded),
                                  ("--keep-joint-dynamics", args.keep_joint_dynamics)) if v]
    if engine_only:
        raise InputError(f"{', '.join(engine_only)}: for a model across engines, not for two descriptions A B")
    if args.floating and args.tip:
        raise InputError("--floating takes the whole tree; give no --tip")
    from cbkit.validation.two_models import read_map

    _loops_notes(args.urdf, "the comparison takes")
    t = compare_models(args.urdf[0], args.urdf[1], read_map(args.map), states=args.states, seed=args.seed,
                       gravity=args.gravity, base_link=args.base, tip_link=args.tip, floating=args.floating)
    if t.refused:  # one line: which side, and why
        raise InputError(t.note)
    from cbkit.validation.compare import printable

    sys.stdout.write(printable(two_models_markdown(t)))
    if args.report:
        for path in write_two_models(t, Path(args.report)):
            print(f"wrote {path}")
    return t.exit_code  # 0 the same robot, 1 differ, 2 not compared


def _compare_many(args, engines) -> int:
    from cbkit.validation.compare import (compare_many, many_exit_code, many_markdown, pool_size, urdf_sources,
                                          usable_cores, write_many)

    sources = urdf_sources(args.urdf)
    jobs = pool_size(args.jobs, len(sources))  # refuses < 1 and absurd values
    if args.scheduler is None and jobs < args.jobs:
        print(f"cbkit: note: --jobs {args.jobs}: {jobs} at once ({len(sources)} files, {usable_cores()} cores)",
              file=sys.stderr)
    rows = compare_many(sources, jobs=jobs, progress=not args.no_progress, base_link=args.base,
                        tip_link=args.tip, engines=engines, states=args.states, seed=args.seed, gravity=args.gravity,
                        keep_joint_dynamics=args.keep_joint_dynamics, as_loaded=args.as_loaded,
                        whole=args.tip is None, floating=args.floating, scheduler=args.scheduler, frame=args.frame)
    sys.stdout.write(many_markdown(rows))
    if args.report:
        for path in write_many(rows, Path(args.report)):
            print(f"wrote {path}")
    return many_exit_code(rows)  # 1 any disagrees, else 2 any not compared, else 0


def _cmd_baseline(args) -> int:
    from cbkit.converters.models import load_model
    from cbkit.validation.regression import baseline_record, write_baseline_file

    _numbers(args, "states", "seed", "gravity")
    robot = load_model(args.model, args.base, args.tip, gravity=args.gravity, floating=args.floating)
    spanning_tree_note(robot, "the baseline records", "and the closed mechanism: its loop definitions and actuated "
                                                      "set, and its constrained qdd and J_c^T f at assembled states")
    from cbkit.state import check_budget
    from cbkit.validation.compare import _work_per_state
    from cbkit.validation.regression import stored_model_spec

    check_budget("--states", args.states, _work_per_state(robot.nv, robot.n + 2))  # before the sweep allocates

    record = baseline_record(robot, args.states, args.seed,
                             model={"spec": stored_model_spec(args.model, args.output), "base": args.base, "tip": args.tip,
                                    "gravity": args.gravity, "floating": args.floating})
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
    if args.model is None:  # stored relative to the baseline's folder (older: to the working folder); names the paths tried
        from cbkit.validation.regression import resolve_model

        spec = resolve_model(args.baseline, spec)
    # the base, tip, floating choice and gravity the baseline stored; options given here override them
    base = args.base if args.base is not None else stored.get("base")
    tip = args.tip if args.tip is not None else stored.get("tip")
    floating = args.floating or bool(stored.get("floating"))
    gravity = stored.get("gravity")  # checked finite by read_baseline_file
    gravity = 9.81 if gravity is None else gravity
    robot = load_model(spec, base, tip, gravity=float(gravity), floating=floating)
    spanning_tree_note(robot, "the check recomputes", "and the closed mechanism's constrained qdd and J_c^T f, and "
                                                      "compares its loop definitions, if the baseline records them")
    report = check_baseline_file(args.baseline, robot)
    for note in report.notes:
        print(f"note: {note}")
    if report.passed:
        worst = max(report.errors.values())
        print(f"{args.baseline}: unchanged ({robot.name}; largest change {worst:.1e}, tolerance 1e-9)")
        return EXIT_OK
    from cbkit.validation.regression import check_text

    print(check_text(report, robot.name))
    return EXIT_FAIL


def _cmd_diff(args) -> int:
    from cbkit.converters.models import load_model
    from cbkit.validation.diff import diff_markdown, diff_robots

    _numbers(args, "states", "seed")
    a = load_model(args.a, args.base, args.tip, floating=args.floating)
    b = load_model(args.b, args.base, args.tip, floating=args.floating)
    for robot in (a, b):
        spanning_tree_note(robot, "the diff compares", "and its loop closures by definition (type, frames, "
                                                       "parameters, the actuated set)")
    d = diff_robots(a, b, states=args.states, seed=args.seed)
    text = diff_markdown(d, str(args.a), str(args.b))
    sys.stdout.write(text)
    if args.report:
        from cbkit.validation.diff import write_diff_report

        for path in write_diff_report(a, b, d, text, Path(args.report)):
            print(f"wrote {path}")
    return EXIT_OK if d.identical else EXIT_FAIL
