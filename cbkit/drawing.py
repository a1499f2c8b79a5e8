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
from .kinematics import frame_pose

__all__ = ["draw", "link_polyline", "loop_segments", "save_drawing"]


def link_polyline(robot: Robot, frames: np.ndarray, root: np.ndarray | None = None) -> list[np.ndarray]:
    """The drawn shape of each link, base frame [m]: J_i (the tip of its parent link in a
    tree), then J_i + h_i z_i (the C-B product's Rz(theta) Tz(h) leaves the z axis where
    it is), then J_{i+1}, the link's tip; an S link is the straight segment J_i J_{i+1} of
    length a; a floating root runs from its body's origin to its tip.

    Parameters
    ----------
    frames : ndarray, shape (n+1, 4, 4)
        ``forward_kinematics(robot, q).frames`` of one state.
    root : ndarray, shape (3,), optional
        A floating root's body origin [m] (``link_frames[0]``'s), required when floating.
    """
    out = []
    for i, joint in enumerate(robot.joints):
        o = robot.parents[i] + 1
        J0, J1 = frames[o, :3, 3], frames[i + 1, :3, 3]
        if joint.type is JointType.X:
            out.append(np.stack([root, J1]))
        elif joint.type is JointType.S:
            out.append(np.stack([J0, J1]))
        else:
            h = joint.h  # the variable's value for P is in the frame: take it from the geometry
            if joint.type is JointType.P:
                h = float(np.dot(J1 - J0, frames[o, :3, 2]))
            out.append(np.stack([J0, J0 + h * frames[o, :3, 2], J1]))
    return out


def loop_segments(robot: Robot, q) -> dict[str, np.ndarray]:
    """Per loop closure (couplings, which join no frames, left out) the segment from its
    first frame's origin to its second's, base frame [m], shape (2, 3): a point, hinge or
    weld closure's has length 0 on the assembled mechanism (its gap otherwise), a distance
    closure's is its rod."""
    out = {}
    for loop in robot.loops:
        if loop.type != "coupling":
            out[loop.name] = np.stack([frame_pose(robot, q, f)[:3, 3] for f in loop.frames])
    return out


def _loop_gap(robot: Robot, segments: dict[str, np.ndarray]) -> float:
    """The largest distance by which a drawn loop is open [m]: the two frames' origins
    apart (a distance loop's: its length off its rod's)."""
    gaps = [0.0]
    for loop in robot.loops:
        if loop.name in segments:
            d = float(np.linalg.norm(segments[loop.name][1] - segments[loop.name][0]))
            gaps.append(abs(d - loop.length) if loop.type == "distance" else d)
    return max(gaps)


def end_effector_frames(robot: Robot) -> tuple[str, ...]:
    """The frames a drawing stars when the user names none: a chain's end effector (C-B
    frame n+1, ``""``); on a tree's every leaf link whose body has mass (else every
    leaf), the named frames it carries (an import's feet, tools), else the link itself."""
    if robot.is_chain:
        return ("",)
    leaves = [i for i in robot.leaves if robot.joints[i].type is not JointType.X]
    out = []
    for i in [i for i in leaves if robot.links[i].mass > 0] or leaves:  # on each, its tool frames (feet) or itself
        tools = [f.name for f in robot.frames if f.link == i and f.name != robot.link_names[i]]
        out += tools or [robot.link_names[i]]
    return tuple(out)


def _placed_labels(ax, fig, items, fontsize: float) -> list[tuple[np.ndarray, str]]:
    """The labels (3-D point, text) that do not overprint one another once projected:
    greedy in the order given, each label's box (its text's width at ``fontsize``) kept
    only when it overlaps no box already kept."""
    from mpl_toolkits.mplot3d import proj3d

    px = fontsize * fig.dpi / 72.0  # the font's size in pixels
    M = ax.get_proj()
    kept, boxes = [], []
    for P, text in items:
        x, y, _ = proj3d.proj_transform(*P, M)
        X, Y = ax.transData.transform((x, y))
        box = (X, Y, X + 0.6 * px * len(text), Y + 1.3 * px)
        if all(box[2] <= b[0] or b[2] <= box[0] or box[3] <= b[1] or b[3] <= box[1] for b in boxes):
            kept.append((P, text))
            boxes.append(box)
    return kept


def draw(robot: Robot, q=None, title: str | None = None, *, labels: bool | None = None,
         frames=None) -> Figure:
    """A 3-D stick drawing of the robot at ``q`` (the reference pose by default).

    Links as polylines (:func:`link_polyline`), every branch of a tree; each C-B frame
    1..n+1 as a triad (x red, y green, z blue) at its origin; R joints as a z-axis arrow, P
    joints as a square on theirs, S joints as a circle; the end effector (the last link's
    tip) as a star; base frame, metres, equal scales on the three axes. A tree's many
    fixed links (an imported URDF's origins) draw no triad of their own. A mechanism's
    loop closures (:func:`loop_segments`) as a dashed cyan line from the loop's first
    frame to its second, each end an open circle, labelled with the loop's name; the
    title counts the loops and says by how much they are open when ``q`` does not close
    them (draw an assembled pose: ``cbkit.assemble``).

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (dof,), optional
        Joint values [rad or m].
    title : str, optional
    labels : bool, optional
        Write moving links' names at their tips (default: for a tree, when it has at most
        40 moving links; a chain numbers its frames): the leaves first, then the others,
        each only where it overprints no label already written (Solo12's and Talos'
        coinciding joints); the title says how many were left out.
    frames : sequence of str, optional
        The frames (link or named frame names) starred as end effectors; default
        :func:`end_effector_frames` (a chain's end effector; a tree's leaves with mass).

    Returns
    -------
    matplotlib.figure.Figure
        Save it with ``fig.savefig(path)`` (PNG, SVG, PDF by the name's suffix).
    """
    q = robot.home if q is None else q
    q, _, _ = joint_state(robot, q)
    if q.ndim != 1:
        raise InputError(f"draw takes one state, shape ({robot.nq},); got shape {q.shape}")
    named = [f for f in (tuple(frames) if frames else end_effector_frames(robot)) if f]
    stars = np.array([frame_pose(robot, q, f)[:3, 3] for f in named]) if named else None
    k = forward_kinematics(robot, q, links=robot.floating or not robot.is_chain)
    frames = k.frames
    if stars is None:  # a chain's end effector
        stars = frames[-1:, :3, 3]
    points = frames[:, :3, 3]
    lines = link_polyline(robot, frames, k.link_frames[0, :3, 3] if robot.floating else None)
    moving = [i for i, j in enumerate(robot.joints) if j.type is not JointType.F]
    if labels is None:
        labels = not robot.is_chain and len(moving) <= 40
    extra = [(k.link_frames[f.link] @ f.matrix)[None, :3, 3] for f in robot.frames if f.link >= 0] if not robot.is_chain else []
    loops = loop_segments(robot, q)
    allp = np.concatenate(lines + [points] + extra + list(loops.values()))
    span = max(float(np.ptp(allp, axis=0).max()), 1e-6)
    size = 0.12 * span
    fig = Figure(figsize=(7, 6.5), dpi=110)
    ax = fig.add_subplot(projection="3d")
    for i, seg in enumerate(lines):
        ax.plot(*seg.T, "-", color="0.25", lw=3, solid_capstyle="round")
    triads = range(robot.n + 1) if robot.is_chain else [0] + [i + 1 for i in moving]
    for c in triads:
        o = points[c]
        for axis, color in zip(range(3), ("tab:red", "tab:green", "tab:blue")):
            d = frames[c, :3, axis] * size
            ax.plot(*np.stack([o, o + d]).T, color=color, lw=1.2)
        if robot.is_chain:
            ax.text(*(o + 0.04 * span), f"{c + 1}", fontsize=8, color="0.2")
    if not robot.is_chain:  # named frames off the links' own (an import's feet, tools): a thin spoke each
        own = set(robot.link_names)
        for f in robot.frames:
            if f.link >= 0 and f.name not in own:
                P = (k.link_frames[f.link] @ f.matrix)[:3, 3]
                o = points[robot.parents[f.link] + 1]
                ax.plot(*np.stack([o, P]).T, "-", color="0.55", lw=1.0)
                ax.scatter(*P, s=8, color="0.35")
    for i, joint in enumerate(robot.joints):
        o, z = points[robot.parents[i] + 1], frames[robot.parents[i] + 1, :3, 2]
        if joint.type is JointType.R:
            ax.quiver(*o, *(1.6 * size * z), color="tab:purple", lw=1.5, arrow_length_ratio=0.3)
        elif joint.type is JointType.P:
            ax.quiver(*o, *(1.6 * size * z), color="tab:orange", lw=1.5, arrow_length_ratio=0.3)
            ax.scatter(*o, marker="s", s=40, color="tab:orange")
        elif joint.type is JointType.S:
            ax.scatter(*o, marker="o", s=70, facecolors="none", edgecolors="tab:purple", linewidths=1.5)
    for P in stars:
        ax.scatter(*P, marker="*", s=160, color="gold", edgecolors="k", zorder=5)
    for name, seg in loops.items():  # each loop closure: dashed, between its two frames
        ax.plot(*seg.T, "--", color="tab:cyan", lw=2.2, label=f"loop {name}", zorder=6)
        ax.scatter(*seg.T, marker="o", s=90, facecolors="none", edgecolors="tab:cyan", linewidths=2, zorder=6)
        ax.text(*(seg.mean(axis=0) + 0.03 * span), name, fontsize=7, color="tab:cyan")
    allp = np.concatenate([allp, stars])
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
    if robot.is_chain:
        default = f"{robot.name} ({types}): C-B frames 1..{robot.n + 1} (x red, y green, z blue)"
    else:
        default = (f"{robot.name}: {'floating ' if robot.floating else ''}tree of {len(moving)} moving links, "
                   f"{robot.dof} dof (frames: x red, y green, z blue)")
    if robot.loops:
        gap = _loop_gap(robot, loops)
        default += (f"\n{len(robot.loops)} loop closure{'s' if len(robot.loops) > 1 else ''} (dashed cyan): "
                    + ("closed" if gap <= 1e-9 else f"OPEN by {gap:.3g} m (q not assembled)"))
    left_out = 0
    if labels:
        leaves = set(robot.leaves)
        order = sorted(moving, key=lambda i: (i not in leaves, i))
        items = [(points[i + 1] + 0.02 * span, robot.link_names[i]) for i in order]
        kept = _placed_labels(ax, fig, items, 6)
        for P, text in kept:
            ax.text(*P, text, fontsize=6, color="0.15")
        left_out = len(items) - len(kept)
        if left_out:
            default += f"\n{left_out} of {len(items)} link labels left out where they would overprint"
    ax.set_title(title or default, fontsize=9)
    fig.tight_layout()
    fig.cbkit_labels_left_out = left_out  # what the title says, for a caller (and the tests)
    return fig


def save_drawing(robot: Robot, path, q=None, frames=None) -> Path:
    """Draw and save (the format from the file's suffix); ``frames`` starred as in
    :func:`draw`."""
    return save_figure_atomic(draw(robot, q, frames=frames), Path(path))
