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
