"""Dynamic sweeps (thesis section 3.3.3): one joint through its range.

The moving variable runs from its lower to its upper limit; the others stay at the
values the robot file's ``[sweep]`` table gives (``values``), else at their reference
values. Every rate and acceleration is 1 (rad/s or m/s, rad/s^2 or m/s^2) unless
given: the thesis says its examples move with "unity" velocity and acceleration, and
this is the reading cbkit takes (``docs/thesis-notes.md``). ``[sweep]`` also names the
example's moving variable and the thesis' force and moment figures (``figures``).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from .dynamics import inverse_dynamics
from .errors import InputError
from .files import write_text_atomic
from .model import Robot
from .result import Result, field

__all__ = ["Sweep", "sweep_states", "sweep_pose", "dynamic_sweep", "write_sweep_csv", "resolve_variable",
           "sweep_figure_numbers"]


class Sweep(Result):
    """A dynamic sweep's states and results (a result: compares by identity)."""

    robot = field("The robot swept (Robot).")
    variable = field("Name of the moving variable (``theta3``, ``h3``, ``phi1``), str.")
    index = field("Its index in ``q``, int.")
    q = field("Joint values at each step, shape (steps, dof) [rad or m].")
    qd = field("Joint rates at each step, shape (steps, dof) [rad/s or m/s].")
    qdd = field("Joint accelerations at each step, shape (steps, dof) [rad/s^2 or m/s^2].")
    dynamics = field("Inverse dynamics at every state (Dynamics: tau, forces, moments; base frame).")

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
    if variable is None:
        return robot.settings.get("sweep", {}).get("variable", names[0])
    text = str(variable)
    if text in names:
        return text
    if text.isdigit() and 1 <= int(text) <= len(names):
        return names[int(text) - 1]
    raise InputError(f"{robot.name}: no joint variable {text!r}; choose one of {', '.join(names)} or 1..{len(names)}")


def sweep_pose(robot: Robot) -> np.ndarray:
    """The pose the other variables keep during the sweep, shape (dof,) [rad or m]: the
    ``[sweep] values`` of the robot file (deg, or m for h), else the reference values."""
    q = robot.home.copy()
    for name, value in robot.settings.get("sweep", {}).get("values", {}).items():
        k = robot.variable_names.index(name)
        q[k] = np.deg2rad(value) if robot.is_revolute_variable[k] else value
    return q


def sweep_states(robot: Robot, variable: str | int | None = None, steps: int | None = None, rates=None,
                 accelerations=None):
    """States of the sweep: ``(name, index, q, qd, qdd)``, arrays of shape (steps, dof).

    Parameters
    ----------
    robot : Robot
    variable : str or int, optional
        Name or 1-based index in q; by default the robot file's ``[sweep] variable``.
    steps : int, optional
        Points from the lower to the upper limit; by default ``[sweep] steps``, else 61.
    rates, accelerations : array_like, shape (dof,), optional
        [rad/s or m/s, rad/s^2 or m/s^2]; every one 1 when None (the thesis' "unity").
    """
    name = resolve_variable(robot, variable)
    steps = int(steps or robot.settings.get("sweep", {}).get("steps", 61))
    from .robotfile import MAX_SWEEP_STEPS

    if not 2 <= steps <= MAX_SWEEP_STEPS:
        raise InputError(f"steps must be from 2 to {MAX_SWEEP_STEPS}, got {steps}")
    k = robot.variable_names.index(name)
    lo, hi = robot.limits[k]
    q = np.tile(sweep_pose(robot), (steps, 1))
    q[:, k] = np.linspace(lo, hi, steps)
    out = []
    for label, given in (("rates", rates), ("accelerations", accelerations)):
        x = np.ones(robot.dof) if given is None else np.asarray(given, dtype=float)
        if x.shape != (robot.dof,) or not np.isfinite(x).all():
            raise InputError(f"{label} must be {robot.dof} finite values ({', '.join(robot.variable_names)})")
        out.append(np.tile(x, (steps, 1)))
    return name, k, q, out[0], out[1]


def dynamic_sweep(
    robot: Robot,
    variable: str | int | None = None,
    *,
    steps: int | None = None,
    method: str = "recursive",
    formulation: str = "exact",
    rates=None,
    accelerations=None,
) -> Sweep:
    """Joint wrenches along a sweep of one variable (see the module docstring and
    :func:`sweep_states`)."""
    name, k, q, qd, qdd = sweep_states(robot, variable, steps, rates, accelerations)
    d = inverse_dynamics(robot, q, qd, qdd, method=method, formulation=formulation)
    return Sweep(robot, name, k, q, qd, qdd, d)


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


def sweep_figure_numbers(robot: Robot) -> tuple[str, str]:
    """The thesis' force and moment figure numbers of the robot's sweep (``[sweep]
    figures``), e.g. ``("3.4", "3.5")``; empty strings for a robot with none."""
    figures = robot.settings.get("sweep", {}).get("figures", ("", ""))
    return str(figures[0]), str(figures[1])
