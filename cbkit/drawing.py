"""Stick drawings of a robot at a pose: how a user checks a C-B table by eye."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .files import save_figure_atomic
from .kinematics import forward_kinematics
from .model import JointType, Robot
from .state import joint_state
from .errors import InputError

__all__ = ["draw", "link_polyline", "save_drawing"]


def link_polyline(robot: Robot, frames: np.ndarray) -> list[np.ndarray]:
    """The drawn shape of each link, base frame [m]: J_i, then J_i + h_i z_i (the C-B
    product's Rz(theta) Tz(h) leaves the z axis where it is), then J_{i+1}; an S link is
    the straight segment J_i J_{i+1} of length a.

    Parameters
    ----------
    frames : ndarray, shape (n+1, 4, 4)
        ``forward_kinematics(robot, q).frames`` of one state.
    """
    out = []
    for i, joint in enumerate(robot.joints):
        J0, J1 = frames[i, :3, 3], frames[i + 1, :3, 3]
        if joint.type is JointType.S:
            out.append(np.stack([J0, J1]))
        else:
            h = joint.h  # the variable's value for P is in the frame: take it from the geometry
            if joint.type is JointType.P:
                h = float(np.dot(J1 - J0, frames[i, :3, 2]))
            out.append(np.stack([J0, J0 + h * frames[i, :3, 2], J1]))
    return out


def draw(robot: Robot, q=None, title: str | None = None) -> Figure:
    """A 3-D stick drawing of the chain at ``q`` (the reference pose by default).

    Links as polylines (:func:`link_polyline`); each C-B frame 1..n+1 as a triad (x red,
    y green, z blue) at its origin J_k; R joints as a z-axis arrow, P joints as a square on
    theirs, S joints as a circle; the end effector as a star; base frame, metres, equal
    scales on the three axes.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (dof,), optional
        Joint values [rad or m].
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Save it with ``fig.savefig(path)`` (PNG, SVG, PDF by the name's suffix).
    """
    q = robot.home if q is None else q
    q, _, _ = joint_state(robot, q)
    if q.ndim != 1:
        raise InputError(f"draw takes one state, shape ({robot.dof},); got shape {q.shape}")
    frames = forward_kinematics(robot, q, links=False).frames
    points = frames[:, :3, 3]
    lines = link_polyline(robot, frames)
    allp = np.concatenate(lines + [points])
    span = max(float(np.ptp(allp, axis=0).max()), 1e-6)
    size = 0.12 * span
    fig = Figure(figsize=(7, 6.5), dpi=110)
    ax = fig.add_subplot(projection="3d")
    for i, seg in enumerate(lines):
        ax.plot(*seg.T, "-", color="0.25", lw=3, solid_capstyle="round")
    for k in range(robot.n + 1):
        o = points[k]
        for axis, color in zip(range(3), ("tab:red", "tab:green", "tab:blue")):
            d = frames[k, :3, axis] * size
            ax.plot(*np.stack([o, o + d]).T, color=color, lw=1.2)
        ax.text(*(o + 0.04 * span), f"{k + 1}", fontsize=8, color="0.2")
    for i, joint in enumerate(robot.joints):
        o, z = points[i], frames[i, :3, 2]
        if joint.type is JointType.R:
            ax.quiver(*o, *(1.6 * size * z), color="tab:purple", lw=1.5, arrow_length_ratio=0.3)
        elif joint.type is JointType.P:
            ax.quiver(*o, *(1.6 * size * z), color="tab:orange", lw=1.5, arrow_length_ratio=0.3)
            ax.scatter(*o, marker="s", s=40, color="tab:orange")
        elif joint.type is JointType.S:
            ax.scatter(*o, marker="o", s=70, facecolors="none", edgecolors="tab:purple", linewidths=1.5)
    ax.scatter(*points[-1], marker="*", s=160, color="gold", edgecolors="k", zorder=5)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    mid, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-6) * 1.1
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_zlabel("Z [m]")
    types = "".join(t.value for t in robot.joint_types)
    ax.set_title(title or f"{robot.name} ({types}): C-B frames 1..{robot.n + 1} (x red, y green, z blue)", fontsize=9)
    fig.tight_layout()
    return fig


def save_drawing(robot: Robot, path, q=None) -> Path:
    """Draw and save (the format from the file's suffix)."""
    return save_figure_atomic(draw(robot, q), Path(path))
