"""Dynamic sweeps (thesis section 3.3.3): one joint through its range.

The moving variable runs from its lower to its upper limit; the others stay at the
values the robot file's ``[sweep]`` table gives (``values``; ``Robot.settings.sweep``), else
at their reference values. The rates are one of two readings of the thesis (``READINGS``; ``reading=``):

* ``"unity"`` (the default): every joint rate and acceleration is 1 (rad/s or m/s,
  rad/s^2 or m/s^2), as appendix C's tables say ("Joint velocities and accelerations are
  assigned unity");
* ``"moving"``: only the moving variable has rate and acceleration 1, every other is 0,
  as section 3.3.3 says ("actuated by the motion of one joint while all others remain
  fixed").

Given ``rates``/``accelerations`` replace both (the reading is then ``"given"``). The
thesis does not say which one its figures used; ``docs/thesis-notes.md`` compares them.
The robot's ``settings.sweep`` (:class:`cbkit.settings.SweepSettings`, the file's ``[sweep]``
in SI) also names the example's moving variable and the thesis' force and moment
figures (``figures``), which name a sweep only when it is the thesis' (its variable,
either reading).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from .dynamics import Dynamics, inverse_dynamics
from .errors import InputError
from .files import write_text_atomic
from .model import Robot
from .result import Result, field
from .settings import MAX_SWEEP_STEPS
from .state import positive_int

__all__ = ["READINGS", "reading_rates", "Sweep", "sweep_states", "sweep_pose", "dynamic_sweep", "write_sweep_csv", "resolve_variable",
           "sweep_figure_numbers"]


#: the two readings of the thesis' rates, and what each says (used in every caption)
READINGS = {
    "unity": "unit rates and accelerations on every joint (appendix C's 'unity')",
    "moving": "only the moving joint moves, at unit rate and acceleration (section 3.3.3)",
}


def reading_rates(robot: Robot, moving: int, reading: str | None = None, rates=None, accelerations=None):
    """Joint rates and accelerations of one reading: ``(qd, qdd, reading)``.

    Parameters
    ----------
    robot : Robot
    moving : int
        Index in ``q`` of the moving variable.
    reading : {"unity", "moving"}, optional
        See :data:`READINGS`; "unity" by default. Not with ``rates``/``accelerations``.
    rates, accelerations : array_like, shape (dof,), optional
        Given values [rad/s or m/s, rad/s^2 or m/s^2]: the reading is then "given"
        (either may be given alone: the other follows the default reading).

    Returns
    -------
    qd, qdd : ndarray, shape (dof,)
    reading : str
        "unity", "moving" or "given".
    """
    if reading is not None and reading not in READINGS:
        raise InputError(f"reading must be one of {', '.join(READINGS)}, got {reading!r}")
    if reading is not None and (rates is not None or accelerations is not None):
        raise InputError("give the rates or a reading, not both (a reading decides the rates)")
    base = np.ones(robot.dof)
    if reading == "moving":
        base = np.zeros(robot.dof)
        base[moving] = 1.0
    out = []
    for label, given in (("rates", rates), ("accelerations", accelerations)):
        x = base.copy() if given is None else np.asarray(given, dtype=float)
        if x.shape != (robot.dof,) or not np.isfinite(x).all():
            raise InputError(f"{label} must be {robot.dof} finite values ({', '.join(robot.variable_names)})")
        out.append(x)
    used = "given" if rates is not None or accelerations is not None else (reading or "unity")
    return out[0], out[1], used


class Sweep(Result):
    """A dynamic sweep's states and results (a result: compares by identity)."""

    robot: Robot = field("The robot swept (Robot).")
    variable: str = field("Name of the moving variable (``theta3``, ``h3``, ``phi1``), str.")
    index: int = field("Its index in ``q``, int.")
    q: np.ndarray = field("Joint values at each step, shape (steps, dof) [rad or m].")
    qd: np.ndarray = field("Joint rates at each step, shape (steps, dof) [rad/s or m/s].")
    qdd: np.ndarray = field("Joint accelerations at each step, shape (steps, dof) [rad/s^2 or m/s^2].")
    dynamics: Dynamics = field("Inverse dynamics at every state (Dynamics: tau, forces, moments; base frame).")
    reading: str = field("How the rates were chosen: \"unity\", \"moving\" (see READINGS) or \"given\".", default="unity")

    @property
    def values(self) -> np.ndarray:
        """The moving variable at each step, shape (steps,) [rad or m]."""
        return self.q[:, self.index]

    @property
    def is_angle(self) -> bool:
        return bool(self.robot.is_revolute_variable[self.index])


def resolve_variable(robot: Robot, variable: str | int | None) -> str:
    """A variable name from a name, a 1-based index in ``q``, or the file's [sweep]."""
    names = robot.variable_names
    first = 7 if robot.floating else 0  # a floating base's seven coordinates are not swept
    if variable is None:
        return robot.settings.sweep.variable if robot.settings.sweep is not None else names[first]
    text = str(variable)
    if text in names[first:]:
        return text
    if text.isdigit() and first + 1 <= int(text) <= len(names):
        return names[int(text) - 1]
    if text in names:
        raise InputError(f"{robot.name}: {text!r} is a coordinate of the floating base, which a sweep does not move; "
                         f"choose a joint: {', '.join(names[first:])}")
    raise InputError(f"{robot.name}: no joint variable {text!r}; choose one of {', '.join(names)} or 1..{len(names)}")


def sweep_pose(robot: Robot) -> np.ndarray:
    """The pose the other variables keep during the sweep, shape (dof,) [rad or m]: the
    robot's ``settings.sweep.values``, else the reference values."""
    q = robot.home.copy()
    if robot.settings.sweep is not None:
        for name, value in robot.settings.sweep.values:
            q[robot.variable_names.index(name)] = value
    return q


def sweep_states(robot: Robot, variable: str | int | None = None, steps: int | None = None, rates=None,
                 accelerations=None, *, reading: str | None = None):
    """States of the sweep: ``(name, index, q, qd, qdd)``, arrays of shape (steps, dof).

    Parameters
    ----------
    robot : Robot
    variable : str or int, optional
        Name or 1-based index in q; by default the robot file's ``[sweep] variable``.
    steps : int, optional
        Points from the lower to the upper limit; by default ``[sweep] steps``, else 61.
    rates, accelerations : array_like, shape (dof,), optional
        [rad/s or m/s, rad/s^2 or m/s^2]; by default those of ``reading``.
    reading : {"unity", "moving"}, optional
        Which reading of the thesis' rates (:data:`READINGS`); "unity" by default.
    """
    name = resolve_variable(robot, variable)
    steps = (robot.settings.sweep.steps if robot.settings.sweep is not None else 61) if steps is None else steps
    steps = positive_int("steps", steps, minimum=2, maximum=MAX_SWEEP_STEPS, limit_name="MAX_SWEEP_STEPS")
    k = robot.variable_names.index(name)
    lo, hi = robot.limits[k]
    q = np.tile(sweep_pose(robot), (steps, 1))
    q[:, k] = np.linspace(lo, hi, steps)
    qd, qdd, _ = reading_rates(robot, _velocity_index(robot, k), reading, rates, accelerations)
    return name, k, q, np.tile(qd, (steps, 1)), np.tile(qdd, (steps, 1))


def _velocity_index(robot: Robot, k: int) -> int:
    """The entry of qd of variable k of q (one less past a floating base's quaternion)."""
    return k - 1 if robot.floating else k


def dynamic_sweep(
    robot: Robot,
    variable: str | int | None = None,
    *,
    steps: int | None = None,
    method: str = "recursive",
    formulation: str = "exact",
    rates=None,
    accelerations=None,
    reading: str | None = None,
) -> Sweep:
    """Joint wrenches along a sweep of one variable (see the module docstring and
    :func:`sweep_states`; ``reading`` is "unity" or "moving")."""
    name, k, q, qd, qdd = sweep_states(robot, variable, steps, rates, accelerations, reading=reading)
    used = reading_rates(robot, _velocity_index(robot, k), reading, rates, accelerations)[2]
    d = inverse_dynamics(robot, q, qd, qdd, method=method, formulation=formulation)
    return Sweep(robot, name, k, q, qd, qdd, d, reading=used)


def write_sweep_csv(sweep: Sweep, path: str | Path) -> None:
    """One row a point: the moving variable, each joint's force and moment components and
    resultants, then tau. Angles of the moving variable in degrees; forces N, moments N m
    about J_i in the base frame, tau in N m or N."""
    unit = "deg" if sweep.is_angle else "m"
    header = [f"{sweep.variable} [{unit}]"]
    for i in range(1, sweep.robot.n + 1):
        header += [f"F{c}{i} [N]" for c in "xyz"] + [f"Fres{i} [N]"]
        header += [f"M{c}{i} [N m]" for c in "xyz"] + [f"Mres{i} [N m]"]
    header += [f"tau_{v} [{'N m' if a else 'N'}]" for v, a in zip(sweep.robot.variable_names, sweep.robot.is_revolute_variable)]
    x = np.rad2deg(sweep.values) if sweep.is_angle else sweep.values
    d = sweep.dynamics
    fh = io.StringIO(newline="")  # the table, then written whole: complete or absent
    w = csv.writer(fh)
    w.writerow(header)
    for s in range(len(x)):
        row = [x[s]]
        for i in range(sweep.robot.n):
            F, M = d.forces[s, i], d.moments[s, i]
            row += [*F, np.linalg.norm(F), *M, np.linalg.norm(M)]
        row += list(d.tau[s])
        w.writerow([repr(float(v)) for v in row])
    write_text_atomic(path, fh.getvalue())


def sweep_figure_numbers(robot: Robot, sweep: Sweep | None = None) -> tuple[str, str]:
    """The thesis' force and moment figure numbers of the robot's sweep (``[sweep]
    figures``), e.g. ``("3.4", "3.5")``; empty strings for a robot with none, and for a
    ``sweep`` that is not the thesis' (another moving variable, or given rates)."""
    settings = robot.settings.sweep
    if settings is None:
        return "", ""
    if sweep is not None and (sweep.variable != settings.variable or sweep.reading not in READINGS):
        return "", ""
    return settings.figures
