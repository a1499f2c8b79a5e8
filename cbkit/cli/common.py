"""What the command groups share: ROBOT and state arguments, units, tables."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ..state import check_magnitude, positive_int

TYPE_CHECKING = False
if TYPE_CHECKING:
    from ..model import Robot


def integer(minimum: int = 0, maximum: int | None = None, limit_name: str = ""):
    """An argparse ``type`` for a count (states, seeds, samples, steps, a seed): an integer
    from ``minimum`` to ``maximum``, checked when the command line is read (before any
    work) by :func:`cbkit.state.positive_int`; a bad one is a one-line usage error."""

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        try:
            return positive_int("value", value, minimum=minimum, maximum=maximum, limit_name=limit_name)
        except InputError as exc:
            message = str(exc)
            raise argparse.ArgumentTypeError(message.removeprefix("value = " if message.startswith("value = ")
                                                                  else "value ")) from None

    parse.__name__ = "integer"  # argparse names the type in its message
    return parse


def finite(text: str) -> float:
    """An argparse ``type`` for a finite number (NaN and inf refused when read)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def positive(text: str) -> float:
    """An argparse ``type`` for a finite number > 0 (a duration, a step)."""
    value = finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


#: the type of every ``--seed``: an integer >= 0 (numpy's seeds)
SEED = integer(0)


def to_si(robot: Robot, values: Sequence[float] | None, radians: bool, name: str) -> np.ndarray | None:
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


def state(robot: Robot, args) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """The command's q, qd, qdd in SI, each within :data:`cbkit.state.MAX_ABS_VALUE`
    (the algorithms take any finite value; a command does not print an overflow)."""
    q = to_si(robot, args.values, args.radians, "values") if args.values else robot.home
    qd = to_si(robot, args.rates, args.radians, "--rates")
    qdd = to_si(robot, args.accelerations, args.radians, "--accelerations")
    for name, values in (("values", q), ("--rates", qd), ("--accelerations", qdd)):
        if values is not None:
            check_magnitude(f"{name} (SI)", values)
    return q, qd, qdd


#: the largest closure residual [m, rad] (and J_c qd, J_c qdd + Jdot_c qd) at which a
#: mechanism's state counts as closed on the command line
CLOSED = 1e-9


def note(line: str) -> None:
    """One line on stderr, ``cbkit: note: ...``: what a user should know about numbers printed."""
    import sys

    print(f"cbkit: note: {line}", file=sys.stderr)


def _independent(robot: Robot, rates: bool) -> list[int]:
    """Indices into q (or qd with ``rates``) of a mechanism's independent coordinates: a
    floating root's seven (six rates), then the actuated variables (``cbkit.assemble``'s)."""
    if not robot.floating:
        return list(robot.actuated_variables)
    return list(range(6 if rates else 7)) + [k - 1 if rates else k for k in robot.actuated_variables]


def _loop_values(robot: Robot, values, radians: bool, name: str):
    """A mechanism's command-line values: its independent coordinates' (returned with
    True, to be completed by the closure) or every variable's (with False), in SI."""
    rates = name != "values"
    idx = _independent(robot, rates)
    full = robot.nv if rates else robot.nq
    if len(values) == len(idx) and len(idx) != full:
        x = np.array(values, dtype=float)
        if not radians:
            angular = (robot.is_angular_velocity if rates else robot.is_revolute_variable)[idx]
            x = np.where(angular, np.deg2rad(x), x)
        return x, True
    if len(values) != full:
        names = robot.velocity_names if rates else robot.variable_names
        raise InputError(f"{name}: {robot.name} has loops: give its {len(idx)} independent values "
                         f"({', '.join(names[k] for k in idx)}) to complete by the closure, or all {full} "
                         f"({', '.join(names)}), got {len(values)}")
    return to_si(robot, values, radians, name), False


def closed_state(robot: Robot, args, what: str, tree: str = "") -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None,
                                                                         bool | None]:
    """:func:`state` for a ROBOT command, a mechanism's (a robot with loops) completed by its
    closure: given only its independent (actuated) values, q is assembled
    (``cbkit.assemble`` from the home pose), the rates and accelerations completed
    (``velocity_closure``, ``acceleration_closure``); given every variable's, they are
    taken as they are. Either way one line on stderr says whether the state closes the
    loops (the residuals) and so whose numbers follow: the closed mechanism's, or the
    spanning tree's (``what``: what the command prints; ``tree``: when it is the tree's even
    at a closed state, as inverse dynamics without the closure forces is, where to find
    the mechanism's). The fourth value: whether the state closes the loops (None without loops)."""
    if not robot.loops:
        return state(robot, args) + (None,)
    from .. import loops

    assembled = []
    if args.values:
        q, short = _loop_values(robot, args.values, args.radians, "values")
        check_magnitude("values (SI)", q)
        if short:
            q = loops.assemble(robot, q)
            assembled.append("q")
    else:
        q = robot.home
    qd = qdd = None
    if args.rates:
        qd, short = _loop_values(robot, args.rates, args.radians, "--rates")
        check_magnitude("--rates (SI)", qd)
        if short:
            qd = loops.velocity_closure(robot, q, qd)
            assembled.append("qd")
    if args.accelerations:
        qdd, short = _loop_values(robot, args.accelerations, args.radians, "--accelerations")
        check_magnitude("--accelerations (SI)", qdd)
        if short:
            qdd = loops.acceleration_closure(robot, q, np.zeros(robot.nv) if qd is None else qd, qdd)
            assembled.append("qdd")
    r = float(np.abs(loops.closure_residual(robot, q)).max())
    worst = {"q": r}
    Jc = loops.closure_jacobian(robot, q)
    if qd is not None:
        worst["qd"] = float(np.abs(Jc @ qd).max())
    if qdd is not None:
        bias = loops.closure_bias(robot, q, np.zeros(robot.nv) if qd is None else qd)
        worst["qdd"] = float(np.abs(Jc @ qdd + bias).max())
    closed = all(v <= CLOSED for v in worst.values())
    k = len(robot.loops)
    head = f"{robot.name} has {k} loop{'s' if k > 1 else ''}"
    rates = bool(assembled) and assembled[0] != "q"  # only rates or accelerations were completed
    given = ", ".join((robot.velocity_names if rates else robot.variable_names)[k] for k in _independent(robot, rates))
    how = f"{', '.join(assembled)} completed by the closure from the independent values given ({given}); " if assembled else ""
    sizes = ", ".join(f"{key} {value:.1e}" for key, value in worst.items())
    if not closed:
        note(f"{head}: the state given does not close them (residuals {sizes}; give only the independent "
             f"values to assemble it): {what} are the spanning tree's (the loops cut open)")
    elif tree:
        note(f"{head}: {how}the state closes them (residuals {sizes}), but {what} "
             f"are the spanning tree's (the loops cut open, no closure forces; {tree})")
    else:
        note(f"{head}: {how}the state closes them (residuals {sizes}): {what} are the closed mechanism's")
    return q, qd, qdd, closed


#: where a mechanism's closures are checked against the engines (the validation commands' note)
LOOPS_CHECKED = ("the closures are checked against Pinocchio, MuJoCo and Drake by validation/loops_check.py "
                 "(cbkit.validation.loops_check)")


def spanning_tree_note(robot: Robot, what: str, then: str = LOOPS_CHECKED) -> None:
    """For a robot with loops, one line on stderr: ``what`` its spanning tree (the
    validation commands, which check the tree's kinematics and dynamics; ik, sweep), then
    ``then`` (by default where its closures are checked)."""
    if robot.loops:
        k = len(robot.loops)
        note(f"{robot.name} has {k} loop{'s' if k > 1 else ''}: {what} its spanning tree (the loops cut open); {then}")


def table(header: Sequence[str], rows: Sequence[Sequence], fmt: str = "{:>12.6g}") -> str:
    cells = [[str(h) for h in header]] + [[r[0]] + [fmt.format(v).strip() for v in r[1:]] for r in rows]
    widths = [max(len(row[c]) for row in cells) for c in range(len(header))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def add_chain_args(p: argparse.ArgumentParser, when: str = "") -> None:
    """``--base`` and ``--tip``: the ends of a URDF's serial chain."""
    note = f"{when}: " if when else ""
    p.add_argument("--base", metavar="LINK", help=f"{note}base link of the chain (default the root)")
    p.add_argument("--tip", metavar="LINK", help=f"{note}tip link of one serial chain (default: the whole tree)")


ROBOT_HELP = "bundled robot name (see 'cbkit robots'), or path to a robot .toml file or a .urdf (the whole tree)"


def add_robot_arg(p: argparse.ArgumentParser, extra: str = "") -> None:
    """ROBOT, with ``--base`` and ``--tip`` for a URDF (read by :func:`robot_of`)."""
    p.add_argument("robot", metavar="ROBOT", help=ROBOT_HELP + extra)
    add_chain_args(p, "a URDF ROBOT")
    p.add_argument("--floating", action="store_true",
                   help="a URDF ROBOT: free its base link (q starts with x y z qx qy qz qw, qd with vx vy vz wx wy wz)")


def robot_of(args):
    """The ROBOT of a command: a bundled name, a robot file or a URDF (with --base, --tip)."""
    from ..loading import load_robot  # here, not at the top: `cbkit --help` reads no URDF library

    return load_robot(args.robot, base_link=args.base, tip_link=args.tip, floating=args.floating)


def add_state_args(p: argparse.ArgumentParser) -> None:
    add_robot_arg(p)
    p.add_argument("values", nargs="*", type=finite, metavar="VALUE",
                   help="joint values in C-B order: deg (rad with --radians) or m for h; default the robot's reference values")
    p.add_argument("--rates", nargs="+", type=finite, metavar="QD", help="joint rates: deg/s (rad/s with --radians) or m/s")
    p.add_argument("--accelerations", nargs="+", type=finite, metavar="QDD",
                   help="joint accelerations: deg/s^2 (rad/s^2 with --radians) or m/s^2")
    p.add_argument("--radians", action="store_true", help="angles (and their rates) in radians instead of degrees")
    p.add_argument("--json", action="store_true", help="machine-readable output, SI units")


#: command -> (the extra it needs, the modules of that extra it imports); checked by
#: :func:`check_extras` before the command compiles or loads anything
EXTRAS = {"app": ("app", ("viser", "plotly"))}


def install_hint(extra: str) -> str:
    """How to install an extra: cbkit is on no package index, so from a checkout."""
    return f"pip install '.[{extra}]' from a checkout of cbkit"


def check_extras(command: str) -> None:
    """Refuse ``command`` at once (one line, status 2) when a module of the extra it needs
    is not installed (found by ``importlib.util.find_spec``, nothing imported): `cbkit app`
    without viser used to compile the kernels for a minute and a half first."""
    import importlib.util

    extra, modules = EXTRAS.get(command, (None, ()))
    for module in modules:
        if importlib.util.find_spec(module) is None:
            raise InputError(f"cbkit {command} needs the '{extra}' extra ({module} is not installed): "
                             f"{install_hint(extra)}")


def robot_loads(args) -> bool:
    """Whether the ROBOT of a command (when it has one) loads: the command line compiles
    the kernels a command needs only then (a typo is its one-line error at once; the
    command reads the robot again and says why)."""
    from ..errors import CBKitError
    from ..loading import load_robot

    if getattr(args, "robot", None) is None:
        return True
    try:
        if hasattr(args, "floating"):
            robot_of(args)
        else:  # a command that reads its ROBOT whole itself (the app): read as it will be
            load_robot(args.robot)
    except CBKitError:
        return False
    return True
