"""A tree of rigid bodies and joints, as MuJoCo and Drake compile a model, into C-B notation.

The MJCF reader (:mod:`cbkit.converters.mjcf`) and the SDFormat reader
(:mod:`cbkit.converters.sdf`) both describe what a compiler made of a file as a list of
:class:`Body` (parents before children), each with its pose in its parent's frame, its
joints (applied in order, each in the body frame moved by the ones before it: MuJoCo's
rule) and its mass properties; :func:`tree_robot` is the one place that turns such a
tree into a C-B :class:`~cbkit.model.Robot`, as the URDF tree importer does:

* each hinge (slide) is an R (P) joint whose Z axis is the joint axis through its
  anchor, whose variable *is* the file's joint value (MuJoCo's ``qpos``), named as the
  file's joint; the constant transform before it is a fixed link ``<joint>.origin``
  (folded into the link before it where C-B can say it there); a joint's reference value
  (MuJoCo's ``ref``, the value at which the body has the pose the file gives) is
  undone after the joint, so the pose at ``q`` is the file's;
* a free joint on a body of the world is the C-B free joint (type X, ``q[:7]`` the
  body's position and unit quaternion x, y, z, w in the world, ``qd[:6]`` its linear and
  angular velocity in its own frame: ``docs/conventions.md``);
* a body without joints rides on the C-B link of the nearest joint above it (its mass
  properties combined there); a body rigid with the world carries no dynamics;
* every body is a named frame (``Robot.frames``) on the link that carries it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from cbkit.errors import CBKitError
from cbkit.model import BASE, Frame, Joint, JointType, Mimic, Robot
from cbkit.notation import frame_with_z, shape_matrix

__all__ = ["Body", "BodyJoint", "RobotImportError", "tree_robot", "UNLIMITED_SLIDE"]

#: the range [m] given to a slide joint the file leaves unlimited: cbkit's limits are
#: finite (they are the sampling range of checks, not a stop); a hinge gets [-pi, pi]
UNLIMITED_SLIDE = (-1.0, 1.0)


class RobotImportError(CBKitError, ValueError):
    """A robot file (MJCF, SDFormat) that cannot be read as a C-B robot; the message
    names the file and the element (body, joint, equality constraint) at fault."""


@dataclass(frozen=True)
class BodyJoint:
    """One joint of a body.

    Attributes
    ----------
    name : str
    kind : str
        ``"hinge"``, ``"slide"`` or ``"free"``.
    axis, anchor : ndarray, shape (3,)
        In the body frame as moved by the body's earlier joints (the anchor of a slide is
        not used).
    ref : float
        The value at which the body has the pose the file gives it [rad or m].
    limits : (float, float) or None
        None: unlimited.
    """

    name: str
    kind: str
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    anchor: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ref: float = 0.0
    limits: tuple[float, float] | None = None


@dataclass(frozen=True)
class Body:
    """One rigid body.

    Attributes
    ----------
    name : str
    parent : int
        Index of the parent body in the list, -1 for the world.
    pose : ndarray, shape (4, 4)
        The body's frame in its parent's frame, its joints at their ``ref``.
    joints : tuple of BodyJoint
    mass : float
    com : ndarray, shape (3,)
        In the body frame [m].
    inertia : ndarray, shape (3, 3)
        About the centre of mass, in the body frame's axes [kg m^2].
    """

    name: str
    parent: int
    pose: np.ndarray
    joints: tuple = ()
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def tree_robot(bodies: list[Body], *, label: str, name: str, source: str, gravity: float,
               couplings: dict | None = None, sites: list | None = None) -> Robot:
    """The C-B robot of a tree of bodies (see the module docstring).

    Parameters
    ----------
    bodies : list of Body
        Parents before children.
    label : str
        The file, for messages.
    couplings : dict, optional
        ``{follower joint: (leader joint, multiplier, offset)}``: the follower's value is
        ``multiplier * leader + offset`` (a C-B mimic joint, no entry in ``q``).
    sites : list, optional
        ``(name, body index, 4x4 pose in that body's frame)``: more named frames (MJCF
        sites). One named as a body and on that body's frame is that frame (a model cbkit
        wrote); another named as a body is ``<name>.site``, with a warning.

    Raises
    ------
    RobotImportError
        A free joint C-B cannot place (not on a body of the world, not alone in its body,
        a second one, another moving body beside it), a coupling naming a joint that is
        not a hinge or slide, or mass properties no link may have; naming file and element.
    """
    from .urdf_reader import _combined, _fold_origins, place_joint  # the tree importers' one placement, combination and folding

    couplings = dict(couplings or {})
    joints: list[Joint] = []
    link_names: list[str] = []
    parts: dict[int, list] = {}
    frames: list[Frame] = []
    contexts: dict[int, tuple] = {-1: (BASE, np.eye(4), BASE, np.eye(4))}
    free = [b for b in bodies if any(j.kind == "free" for j in b.joints)]
    if free:
        body = free[0]
        if len(free) > 1:
            raise RobotImportError(f"{label}: bodies {', '.join(repr(b.name) for b in free)} each have a free joint; "
                                   "a C-B robot has at most one floating base")
        if body.parent != -1 or len(body.joints) != 1:
            raise RobotImportError(f"{label}: body {body.name!r}: a free joint must be the only joint of a body of "
                                   "the world")
        below = {bodies.index(body)}
        for k, b in enumerate(bodies):
            if b.parent in below:
                below.add(k)
        moving = [b.name for k, b in enumerate(bodies) if k not in below and b.joints]
        if moving:
            raise RobotImportError(f"{label}: body {moving[0]!r} moves but is not below the floating base "
                                   f"{body.name!r}; a C-B robot is one tree on one base")
    for k, body in enumerate(bodies):
        tip_of, pending, carrier, U = contexts[body.parent]
        cur, curU = pending @ body.pose, U @ body.pose
        for n_joint, bj in enumerate(body.joints):
            last = n_joint == len(body.joints) - 1
            link_name = body.name if last else f"{body.name}.{bj.name}"
            if bj.kind == "free":
                joints.append(Joint(JointType.X, name=bj.name))
                link_names.append(link_name)
                tip_of = carrier = len(joints) - 1
                cur = curU = np.eye(4)
                continue
            axis = np.asarray(bj.axis, dtype=float)
            if axis.shape != (3,) or not np.isfinite(axis).all() or np.linalg.norm(axis) < 1e-12:
                raise RobotImportError(f"{label}: joint {bj.name!r}: its axis must be a non-zero finite 3-vector, "
                                       f"got {axis.tolist()}")
            Z = np.eye(4)
            Z[:3, :3] = frame_with_z(axis)
            at = cur @ _translation(bj.anchor) if bj.kind == "hinge" else cur
            try:
                A, parent = place_joint(at, Z, tip_of, bj.name, joints, link_names)
                jtype = JointType.R if bj.kind == "hinge" else JointType.P
                lo, hi = bj.limits if bj.limits is not None else ((-np.pi, np.pi) if jtype is JointType.R
                                                                   else UNLIMITED_SLIDE)
                ref = float(np.clip(bj.ref, lo, hi))
                joints.append(Joint(jtype, limits=(float(lo), float(hi)), name=bj.name, parent=parent,
                                    **({"theta": ref} if jtype is JointType.R else {"h": ref})))
            except CBKitError as exc:
                raise RobotImportError(f"{label}: joint {bj.name!r}: {exc}") from None
            link_names.append(link_name)
            tip_of = carrier = len(joints) - 1
            Ai = np.linalg.inv(A)
            if bj.kind == "hinge":  # body = J Rz(q) Rz(-ref) A^-1 Tr(-anchor)
                cur = shape_matrix(-bj.ref, 0, 0, 0, 0) @ Ai @ _translation(-np.asarray(bj.anchor, dtype=float))
            else:  # body = J Tz(q) Tz(-ref) A^-1
                cur = shape_matrix(0, -bj.ref, 0, 0, 0) @ Ai
            curU = cur
        frames.append(Frame(name=body.name, link=carrier, pose=curU))
        if carrier != BASE and (body.mass != 0.0 or np.any(body.inertia)):
            R = curU[:3, :3]
            parts.setdefault(carrier, []).append((float(body.mass), curU[:3, :3] @ body.com + curU[:3, 3],
                                                  R @ body.inertia @ R.T))
        contexts[k] = (tip_of, cur, carrier, curU)
    taken = {f.name: f for f in frames}
    for site_name, k, pose in sites or ():
        _, _, carrier, curU = contexts[k]
        frame = Frame(name=site_name, link=carrier, pose=curU @ pose)
        if site_name in taken:
            if taken[site_name].link == carrier and np.abs(taken[site_name].matrix - frame.matrix).max() < 1e-12:
                continue
            import warnings

            from cbkit.errors import CBKitWarning

            warnings.warn(f"{label}: site {site_name!r} is named as a body: its frame is {site_name + '.site'!r}",
                          CBKitWarning, stacklevel=3)
            frame = Frame(name=site_name + ".site", link=carrier, pose=frame.matrix)
        taken[frame.name] = frame
        frames.append(frame)
    mimics: dict[int, object] = {}
    joints, link_names, parts, frames, mimics = _fold_origins(joints, link_names, parts, frames, mimics)
    index = {j.name: i for i, j in enumerate(joints) if j.type in (JointType.R, JointType.P)}
    for follower, (leader, multiplier, offset) in couplings.items():
        for role, nm in (("follower", follower), ("leader", leader)):
            if nm not in index:
                raise RobotImportError(f"{label}: equality joint coupling {follower!r} <- {leader!r}: the {role} "
                                       f"{nm!r} is not a hinge or slide joint")
        if leader in couplings:
            raise RobotImportError(f"{label}: equality joint coupling {follower!r} <- {leader!r}: the leader is "
                                   "coupled to another joint itself (a chain of couplings)")
        try:
            joints[index[follower]] = replace(joints[index[follower]],
                                              mimic=Mimic(index[leader], float(multiplier), float(offset)))
        except CBKitError as exc:
            raise RobotImportError(f"{label}: equality joint coupling {follower!r} <- {leader!r}: {exc}") from None
    if not any(j.type.nvars and j.mimic is None for j in joints):
        raise RobotImportError(f"{label}: no joint moves (no hinge, slide or free joint): nothing for C-B to compute")
    try:
        links = [_combined(parts.get(i, []), f"{label}: body {nm!r}", nm) for i, nm in enumerate(link_names)]
        return Robot(name=name, source=source, joints=tuple(joints), links=tuple(links), gravity=gravity,
                     payload=0.0, frames=tuple(frames))
    except CBKitError as exc:
        raise RobotImportError(exc.one_line() if str(exc).startswith(label) else f"{label}: {exc.one_line()}") from None
