"""Kinematic spaces of thesis section 2.4: workspace, velocity and acceleration space.

A robot file's ``[spaces]`` table (``Robot.settings.spaces``, a
:class:`cbkit.settings.SpacesSettings` in SI) holds the thesis' curve table (tables 2.2-2.6): the
base rotation, the values of the joints that stay fixed, and numbered curves, each one
variable sweeping a range with the others at given values. Along every curve the
end-effector position, velocity and acceleration follow from
:func:`cbkit.forward_kinematics` under one of the two readings of the thesis' rates
(:data:`cbkit.sweep.READINGS`): every rate and acceleration 1 (rad/s or m/s, rad/s^2 or
m/s^2; "unity", the default), or only the curve's sweeping variable at 1 ("moving"). The 3-D spaces revolve the curve set about the base joint
axis over a section of the base rotation (thesis section 2.4.1): here by evaluating the
kinematics at every base angle of the section, which is exact for velocities and
accelerations too.
"""

from __future__ import annotations

import csv
import io
from dataclasses import replace
from collections.abc import Mapping
from types import MappingProxyType
from pathlib import Path

import numpy as np

from .errors import InputError
from .files import write_text_atomic
from .kinematics import forward_kinematics
from .model import Robot
from .result import Result, field
from .settings import SpacesSettings, View
from .state import positive_int
from .sweep import reading_rates

#: states of the revolved curves at the most: each holds its frames (a few kB), so 2e6 is
#: a few GB; the thesis' figures need about 1e4
MAX_SPACE_STATES = 2_000_000

__all__ = ["Curve", "KinematicSpaces", "View", "kinematic_spaces", "write_curves_csv", "spaces_spec"]


class Curve(Result):
    """One numbered curve of the curve table, evaluated (a result: compares by identity)."""

    number: int = field("1-based, as in the thesis' table, int.")
    variable: str = field("The sweeping variable's name, str.")
    values: np.ndarray = field("Its values along the curve, shape (N,) [rad or m].")
    q: np.ndarray = field("Joint values along the curve, shape (N, dof) [rad or m].")
    positions: np.ndarray = field("End-effector point, shape (N, 3), base frame [m], at the curve-table base rotation.")
    velocities: np.ndarray = field("End-effector velocity, shape (N, 3), base frame [m/s].")
    accelerations: np.ndarray = field("End-effector acceleration, shape (N, 3), base frame [m/s^2].")


class KinematicSpaces(Result):
    """The curves and their revolution about the base axis (a result: compares by identity)."""

    robot: Robot = field("The robot (Robot).")
    curves: list[Curve] = field("The evaluated curves (list of Curve).")
    base_index: int = field("Index in ``q`` of the base variable, int.")
    angles: np.ndarray = field("Base rotations of the section, shape (M,) [rad].")
    revolved_positions: np.ndarray = field("Every curve at every base rotation, shape (n_curves, M, N, 3), base frame [m].")
    revolved_velocities: np.ndarray = field("Their velocities, shape (n_curves, M, N, 3), base frame [m/s].")
    revolved_accelerations: np.ndarray = field("Their accelerations, shape (n_curves, M, N, 3), base frame [m/s^2].")
    projections: tuple[str, ...] = field("The planar projections to draw (\"xz\", \"yz\", \"xy\"): the thesis' panels a, b, c.")
    views: tuple[View, ...] = field("The 3-D views to draw (tuple of View).")
    reading: str = field("How the rates were chosen: \"unity\", \"moving\" or \"given\" (cbkit.sweep.READINGS).",
                    default="unity")
    rates: np.ndarray | None = field("Joint rates of each curve, shape (n_curves, dof) [rad/s or m/s].", default=None)
    accelerations_used: np.ndarray | None = field("Joint accelerations of each curve, shape (n_curves, dof) [rad/s^2 or m/s^2].",
                               default=None)
    figures: Mapping[str, str] = field("The thesis' figure number of each space's projections (``workspace``, ``velocity``, "
                    "``acceleration``), e.g. \"2.5\"; empty for a robot with none.", default=MappingProxyType({}))


def spaces_spec(robot: Robot) -> SpacesSettings:
    """The robot's curve table (``Robot.settings.spaces``, in SI), or an InputError naming
    the robot."""
    spec = robot.settings.spaces
    if spec is None:
        raise InputError(f"{robot.name}: the robot file has no [spaces] table (the thesis curve table)")
    return spec


def kinematic_spaces(
    robot: Robot,
    *,
    resolution: int = 41,
    section: tuple[float, float] | None = None,
    revolutions: int = 25,
    rates=None,
    accelerations=None,
    reading: str | None = None,
) -> KinematicSpaces:
    """Evaluate the curve table and revolve it about the base axis.

    Parameters
    ----------
    robot : Robot
        With a ``[spaces]`` table.
    resolution : int
        Points along each curve.
    section : (float, float), optional
        Range of the base rotation for the 3-D spaces [rad]; the file's by default.
    revolutions : int
        Base rotations sampled over the section.
    rates, accelerations : array_like, shape (dof,), optional
        Joint rates [rad/s or m/s] and accelerations [rad/s^2 or m/s^2] of the velocity
        and acceleration spaces; by default those of ``reading``.
    reading : {"unity", "moving"}, optional
        Every rate 1 ("unity", the default), or only each curve's sweeping variable
        ("moving"); see :data:`cbkit.sweep.READINGS`. Not with ``rates``/``accelerations``.
    """
    resolution = positive_int("resolution", resolution, minimum=2, maximum=MAX_SPACE_STATES, limit_name="MAX_SPACE_STATES")
    revolutions = positive_int("revolutions", revolutions, minimum=2, maximum=MAX_SPACE_STATES,
                               limit_name="MAX_SPACE_STATES")
    spec = spaces_spec(robot)
    states = resolution * revolutions * len(spec.curves)
    if states > MAX_SPACE_STATES:
        raise InputError(f"resolution x revolutions x curves = {states:,} states; at most {MAX_SPACE_STATES:,} "
                         f"(the 3-D views hold the frames of every one)")
    b = robot.variable_names.index(spec.base)
    q0 = robot.home.copy()
    q0[b] = spec.base_value
    for var, value in spec.fixed:
        q0[robot.variable_names.index(var)] = value
    if section is None:
        section = spec.section if spec.section is not None else (q0[b], q0[b])
    if section[0] > section[1]:
        raise InputError(f"section: lo > hi in {section}")
    angles = np.linspace(section[0], section[1], revolutions)
    curves, qs = [], []
    for number, c in enumerate(spec.curves, start=1):
        q = np.tile(q0, (resolution, 1))
        for var, value in c.values:
            q[:, robot.variable_names.index(var)] = value
        k = robot.variable_names.index(c.sweep)
        values = np.linspace(c.range[0], c.range[1], resolution)
        q[:, k] = values
        qs.append((number, c.sweep, values, q))
    Q = np.stack([q for *_, q in qs])  # (C, N, dof)
    per_curve = [reading_rates(robot, robot.variable_names.index(var), reading, rates, accelerations) for _, var, _, _ in qs]
    used = per_curve[0][2]
    qd = np.stack([r[0] for r in per_curve])[:, None, :]  # (C, 1, dof)
    qdd = np.stack([r[1] for r in per_curve])[:, None, :]
    k = forward_kinematics(robot, Q, np.broadcast_to(qd, Q.shape), np.broadcast_to(qdd, Q.shape), links=False)
    for i, (number, var, values, q) in enumerate(qs):
        curves.append(Curve(number, var, values, q, k.positions[i, :, -1], k.velocities[i, :, -1], k.accelerations[i, :, -1]))
    R = np.repeat(Q[:, None], revolutions, axis=1)  # (C, M, N, dof)
    R[..., b] = angles[None, :, None]
    kr = forward_kinematics(robot, R, np.broadcast_to(qd[:, None], R.shape), np.broadcast_to(qdd[:, None], R.shape),
                            links=False)
    views = tuple(v if v.section is not None else replace(v, section=tuple(section)) for v in spec.views)
    return KinematicSpaces(
        robot=robot,
        curves=curves,
        base_index=b,
        angles=angles,
        revolved_positions=kr.positions[..., -1, :],
        revolved_velocities=kr.velocities[..., -1, :],
        revolved_accelerations=kr.accelerations[..., -1, :],
        projections=spec.projections,
        figures=dict(spec.figures),
        views=views,
        reading=used,
        rates=qd[:, 0].copy(),
        accelerations_used=qdd[:, 0].copy(),
    )


def write_curves_csv(spaces: KinematicSpaces, path: str | Path) -> None:
    """Every curve point: curve, variable, value (deg or m), position, velocity and
    acceleration of the end effector (m, m/s, m/s^2)."""
    robot = spaces.robot
    fh = io.StringIO(newline="")  # the table, then written whole: complete or absent
    w = csv.writer(fh)
    w.writerow(["curve", "variable", "value [deg or m]", "x [m]", "y [m]", "z [m]", "vx [m/s]", "vy [m/s]", "vz [m/s]",
                "ax [m/s2]", "ay [m/s2]", "az [m/s2]"])
    for c in spaces.curves:
        angle = robot.is_revolute_variable[robot.variable_names.index(c.variable)]
        shown = np.rad2deg(c.values) if angle else c.values
        for s in range(len(shown)):
            w.writerow([c.number, c.variable, repr(float(shown[s])), *(repr(float(v)) for v in c.positions[s]),
                        *(repr(float(v)) for v in c.velocities[s]), *(repr(float(v)) for v in c.accelerations[s])])
    write_text_atomic(path, fh.getvalue())
