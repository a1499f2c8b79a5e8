"""SDFormat robot models into C-B notation, read with Drake's parser.

No SDFormat Python bindings are part of cbkit's environment; Drake's parser (which is
built on libsdformat: ``pose relative_to``, ``<frame>``, nested and included models,
``//world`` and the model's canonical link all resolved) is the reader, and Drake's
``MultibodyPlant`` the reference the tests hold the result to. :func:`from_sdf` (and
``cbkit.load_robot("model.sdf")``) adds the file's models to a plant *without* finalizing
it, then reads its bodies and joints:

* a revolute joint is an R joint, a prismatic one a P joint (the variable is Drake's
  joint position, named as the joint), a weld (``fixed``) rigid; the joint's axis and
  frames (``X_PF``, ``X_CM``) are Drake's, so the child's pose at ``q`` is Drake's;
* a link no joint connects to its parent is free: the C-B floating base (type X), as
  Drake's ``Finalize`` would float it; one at most, and nothing else may move beside it;
* mass, centre of mass and inertia are Drake's defaults for the body (about its origin,
  moved to the centre of mass here); gravity is the plant's (Drake ignores SDFormat's
  ``<gravity>``: 9.81 m/s^2 along -Z);
* every link is a named frame (scoped ``model::link`` when two models share a name).

* a loop (a link that is the child of two joints, as the links Cassie's rods pin, or
  joints that close a cycle) is the spanning tree (:func:`spanning_tree`: revolute,
  prismatic and fixed joints before the others, in Drake's order) plus one loop closure
  per closing joint, named as the joint, between Drake's two joint frames
  (``<joint>.parent``, ``<joint>.child``): a ball joint a ``point`` closure, a revolute one
  a ``hinge`` (the frames turned so that z is its axis), a fixed one a ``weld``. SDFormat
  has no actuator element (Drake gives every joint with an effort limit an actuator),
  so a mechanism's ``actuated`` joints are every joint but the fewest on each loop's path
  that close it (:func:`_independent_joints`); a note says which, and which joints
  became loops; the home pose must assemble.

Refused, naming the file and the element: a file Drake's parser refuses (its message,
with the line), a joint C-B cannot express in the spanning tree (ball, universal,
planar, screw, ...: Cassie's ``cassie_wo_gearbox_spring.sdf`` hangs a rod on its ball
joint alone), a loop closed by a joint that is not a ball, revolute or fixed one, a
mechanism whose home pose does not assemble, a non-finite number anywhere in the file.
"""

from __future__ import annotations

import logging
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from cbkit.errors import CBKitWarning
from cbkit.model import Robot

from .bodies import Body, BodyJoint, RobotImportError, tree_robot
from .mjcf import _check_numbers, _parse, loop_end_names, with_loops

__all__ = ["from_sdf", "SDFImportError", "is_sdf"]


class SDFImportError(RobotImportError):
    """An SDFormat file that cannot be read as a C-B robot; the message names the file and
    the element (link, joint, line)."""


def is_sdf(spec) -> bool:
    """True for a path whose name ends in ``.sdf`` (any case)."""
    return Path(str(spec)).suffix.lower() == ".sdf"


@contextmanager
def _drake_log(into: list):
    """Drake's log lines (it logs through the ``drake`` logger) collected, not printed."""
    logger = logging.getLogger("drake")

    class Collect(logging.Handler):
        def emit(self, record):
            into.append(" ".join(record.getMessage().split()))

    handler, level, propagate = Collect(), logger.level, logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield into
    finally:
        logger.removeHandler(handler)
        logger.propagate = propagate
        logger.setLevel(level)


def _check_uris(root, path: Path, label: str) -> None:
    """Every file a ``<uri>`` names (an included model, a mesh; ``package://`` and
    ``model://`` ones are Drake's to resolve) a regular file or folder where it exists: an
    include of a pipe ends the process from inside Drake's parser (measured: a C++ failure
    in CollisionFilterGroupResolver, exit 1, no Python exception)."""
    import os
    import stat

    for el in root.iter("uri"):
        text = (el.text or "").strip()
        if not text or "://" in text and not text.startswith("file://"):
            continue
        name = text.removeprefix("file://")
        target = Path(name) if Path(name).is_absolute() else path.resolve().parent / name
        try:
            st = os.stat(target)
        except OSError:
            continue
        if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)) or os.path.realpath(target).startswith(
                ("/proc/", "/sys/", "/dev/")):
            raise SDFImportError(f"{label}: <uri>{text}</uri> (line {el.sourceline}): {os.path.realpath(target)} is "
                                 "not a regular file or folder")


def _matrix(X) -> np.ndarray:
    return np.asarray(X.GetAsMatrix4(), dtype=float)


def drake_plant(path, label: str | None = None):
    """A ``MultibodyPlant`` (not finalized) holding the file's models, and Drake's log."""
    from . import mjcf

    path = Path(path)
    label = label or str(path)
    try:
        root = _parse(path, label, "SDFormat file")
    except mjcf.MJCFImportError as exc:
        raise SDFImportError(str(exc)) from None
    if root.tag != "sdf":
        raise SDFImportError(f"{label}: the document is <{root.tag}>, not <sdf>")
    try:
        _check_numbers(root, label)
    except mjcf.MJCFImportError as exc:
        raise SDFImportError(str(exc)) from None
    _check_uris(root, path, label)
    try:
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import MultibodyPlant
    except ImportError:
        raise SDFImportError(f"{label}: SDFormat needs Drake, which is not installed: pip install 'cbkit[engines]'") \
            from None
    said: list[str] = []
    plant = MultibodyPlant(0.0)
    with _drake_log(said):
        try:
            Parser(plant).AddModels(str(path))
        except Exception as exc:  # Drake raises RuntimeError with the file and line
            text = " ".join(str(exc).split()).replace("/" + str(path.resolve()), label)
            raise SDFImportError(f"{label}: Drake's parser refused it: {text}") from None
    return plant, said


#: the SDFormat joint types that may close a loop, and the closure each becomes
CLOSURES = {"ball_rpy": "point", "revolute": "hinge", "weld": "weld"}
#: the joint types the spanning tree can hold (C-B joints), preferred as tree joints
TREE_TYPES = ("revolute", "prismatic", "weld")


def spanning_tree(plant, label: str, body_name=None) -> tuple[dict, list]:
    """The spanning tree of a plant's joints: ``{child body index: joint}`` and the joints
    that close a loop, in Drake's joint order. A link that is the child of several joints
    (Cassie's rods, the links their ball joints pin) hangs on one; so does a link whose
    joints close a cycle. The tree takes the joints C-B can hold (revolute, prismatic,
    fixed) before the others (a ball), each in Drake's order, as long as its child has no
    inboard joint yet and it joins two links not yet connected; every other joint closes
    a loop."""
    from pydrake.multibody.tree import JointIndex

    joints = [plant.get_joint(JointIndex(k)) for k in range(plant.num_joints())]
    order = sorted(range(len(joints)), key=lambda k: (joints[k].type_name() not in TREE_TYPES, k))
    up = list(range(plant.num_bodies()))

    def root(b: int) -> int:
        while up[b] != b:
            up[b] = up[up[b]]
            b = up[b]
        return b

    inboard: dict[int, object] = {}
    closing = set()
    for k in order:
        j = joints[k]
        child, parent = int(j.child_body().index()), int(j.parent_body().index())
        if child in inboard or root(child) == root(parent):
            closing.add(k)
            continue
        inboard[child] = j
        up[root(child)] = root(parent)
    return inboard, [joints[k] for k in sorted(closing)]


def drake_bodies(plant, label: str, closures: list | None = None) -> list[Body]:
    """The bodies of a plant that is not finalized (world excluded), parents first.

    ``closures``: a list that receives the joints closing a loop (:func:`spanning_tree`)
    as ``(joint name, loop type, ((frame, body position, pose), (frame, body position,
    pose)))``: a ball joint a ``point`` loop between its two joint frames (Drake's
    ``frame_on_parent`` and ``frame_on_child``), a revolute one a ``hinge`` (those frames
    turned so that z is the axis), a weld a ``weld`` (the parent's frame moved by the
    weld's fixed pose); without it (None) a loop is refused, naming the joint.

    Raises
    ------
    SDFImportError
        A loop (without ``closures``) or a closing joint of another type (prismatic,
        universal, ...), naming the joint; a joint type C-B cannot express in the tree.
    """
    from pydrake.multibody.tree import BodyIndex

    counts: dict[str, int] = {}
    bodies = [plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies())]
    for b in bodies:
        counts[b.name()] = counts.get(b.name(), 0) + 1

    def body_name(b) -> str:
        return b.name() if counts[b.name()] == 1 else f"{plant.GetModelInstanceName(b.model_instance())}::{b.name()}"

    inboard, closing = spanning_tree(plant, label)
    for j in closing:
        child = int(j.child_body().index())
        why = (f"link {body_name(j.child_body())!r} is already the child of joint {inboard[child].name()!r}"
               if child in inboard else f"links {body_name(j.parent_body())!r} and {body_name(j.child_body())!r} "
                                        "are already connected")
        if closures is None:
            raise SDFImportError(f"{label}: joint {j.name()!r} closes a loop: {why}; the engines' reader compares "
                                 "open trees")
        if j.type_name() not in CLOSURES:
            raise SDFImportError(f"{label}: joint {j.name()!r} closes a loop ({why}) and is of type "
                                 f"{j.type_name()!r}; a loop closes with a ball (a point closure), revolute (hinge) "
                                 "or fixed (weld) joint")
    world = int(plant.world_body().index())
    # parents first: from the world and each free body, down the joints
    kids: dict[int, list[int]] = {}
    for child, j in inboard.items():
        kids.setdefault(int(j.parent_body().index()), []).append(child)
    roots = [world] + [int(b.index()) for b in bodies if int(b.index()) != world and int(b.index()) not in inboard]
    order, todo = [], list(reversed(roots))
    seen = set()
    while todo:
        b = todo.pop()
        if b in seen:  # a cycle through the free bodies
            raise SDFImportError(f"{label}: joint {inboard[b].name()!r} closes a loop through link "
                                 f"{body_name(plant.get_body(BodyIndex(b)))!r}")
        seen.add(b)
        order.append(b)
        todo += sorted(kids.get(b, []), reverse=True)
    stray = [b for b in inboard if b not in seen]
    if stray:
        j = inboard[stray[0]]
        raise SDFImportError(f"{label}: joint {j.name()!r} closes a loop (its links are connected to no root)")
    position = {b: k - 1 for k, b in enumerate(order)}  # world -> -1
    for j in closing if closures is not None else ():
        X_PF = _matrix(j.frame_on_parent().GetFixedPoseInBodyFrame())
        X_CM = _matrix(j.frame_on_child().GetFixedPoseInBodyFrame())
        kind = j.type_name()
        if kind == "revolute":
            from cbkit.notation import frame_with_z

            Z = np.eye(4)
            Z[:3, :3] = frame_with_z(np.asarray(j.revolute_axis(), dtype=float))
            X_PF, X_CM = X_PF @ Z, X_CM @ Z
        elif kind == "weld":
            X_PF = X_PF @ _matrix(j.X_FM())
        closures.append((j.name(), CLOSURES[kind], (
            (f"{j.name()}.parent", position[int(j.parent_body().index())], X_PF),
            (f"{j.name()}.child", position[int(j.child_body().index())], X_CM))))
    out: list[Body] = []
    for b in order[1:]:
        body = plant.get_body(BodyIndex(b))
        j = inboard.get(b)
        if j is None:
            parent, pose, joints = -1, np.eye(4), (BodyJoint(name=f"{body_name(body)}.free", kind="free"),)
        else:
            kind = j.type_name()
            X_PF = _matrix(j.frame_on_parent().GetFixedPoseInBodyFrame())
            X_CM = _matrix(j.frame_on_child().GetFixedPoseInBodyFrame())
            parent = position[int(j.parent_body().index())]
            if kind == "weld":
                pose, joints = X_PF @ _matrix(j.X_FM()) @ np.linalg.inv(X_CM), ()
            elif kind in ("revolute", "prismatic"):
                pose = X_PF @ np.linalg.inv(X_CM)
                axis = np.asarray(j.revolute_axis() if kind == "revolute" else j.translation_axis(), dtype=float)
                lo, hi = float(j.position_lower_limits()[0]), float(j.position_upper_limits()[0])
                limited = np.isfinite(lo) and np.isfinite(hi)
                joints = (BodyJoint(name=j.name(), kind="hinge" if kind == "revolute" else "slide",
                                    axis=X_CM[:3, :3] @ axis, anchor=X_CM[:3, 3].copy(), ref=0.0,
                                    limits=(lo, hi) if limited else None),)
            else:
                raise SDFImportError(f"{label}: joint {j.name()!r} is of type {kind!r}, which C-B cannot express "
                                     "(revolute, prismatic and fixed joints, and one free link)")
        mass = float(body.default_mass())
        com = np.asarray(body.default_com(), dtype=float).ravel() if mass > 0 else np.zeros(3)
        I_o = np.asarray(body.default_rotational_inertia().CopyToFullMatrix3(), dtype=float)
        I_c = I_o - mass * (com @ com * np.eye(3) - np.outer(com, com))
        out.append(Body(name=body_name(body), parent=parent, pose=pose, joints=joints, mass=mass, com=com,
                        inertia=I_c))
    return out


def file_pose(robot: Robot) -> np.ndarray:
    """The pose the SDFormat file draws: every joint at 0 (Drake's default positions; a
    floating base at the identity), which may lie outside a joint's limits (Cassie's
    ``*-tarsus-crank-joint``), where cbkit's home pose takes the limit nearest 0."""
    q = np.zeros(robot.nq)
    if robot.floating:
        q[6] = 1.0
    return q


def _independent_joints(robot: Robot, closures: list) -> list[str]:
    """The joints a mechanism read from SDFormat takes as actuated (its independent
    coordinates): SDFormat has no actuator element (Drake gives every joint with an
    effort limit an actuator, which Cassie's files give every joint), so the passive ones
    are chosen to close the loops: per loop, the joints on its path through the tree
    (those whose home is not the file's 0 first, then nearest the closing joint), each
    kept when its column of the closure Jacobian
    at the file's pose (:func:`file_pose`, where the loops close) adds to the rank, until
    the rank is that of the whole Jacobian."""
    from dataclasses import replace

    from cbkit.loops import RCOND, closure_jacobian
    from cbkit.model import Loop

    mech = replace(robot, loops=tuple(Loop(nm, kind, frames=tuple(f for f, *_ in frames))
                                      for nm, kind, _, frames in closures))
    J = closure_jacobian(mech, file_pose(robot))
    skip = 6 if robot.floating else 0
    full = np.linalg.matrix_rank(J[:, skip:], tol=RCOND * max(1.0, np.abs(J).max()))
    link_of = {f.name: f.link for f in robot.frames}
    order: list[int] = []
    for loop in mech.loops:
        paths = [mech.ancestors[link_of[f]] if link_of[f] >= 0 else () for f in loop.frames]
        common = set(paths[0]) & set(paths[1])
        for path in reversed(paths):
            order += [i for i in reversed(path) if i not in common and i not in order]
    # a joint whose home is not the file's 0 (its limits exclude 0) first: held at the file's
    # values, the others close the loops at the file's pose, and the home pose assembles there
    off = {i for i in order if robot.joint_names[i] in robot.variable_names
           and robot.home[robot.variable_names.index(robot.joint_names[i])] != 0.0}
    order = [i for i in order if i in off] + [i for i in order if i not in off]
    column = {i: robot.variable_names.index(robot.joint_names[i]) - (1 if robot.floating else 0) for i in order
              if robot.joint_names[i] in robot.variable_names}
    passive: list[int] = []
    for i in order:
        if i in column and np.linalg.matrix_rank(J[:, [column[k] for k in passive + [i]]],
                                                 tol=RCOND * max(1.0, np.abs(J).max())) > len(passive):
            passive.append(i)
            if len(passive) == full:
                break
    names = {robot.joint_names[i] for i in passive}
    return [nm for nm, j in zip(robot.joint_names, robot.joints) if j.type.nvars and j.type.name != "X"
            and nm not in names]


def from_sdf(path, name: str | None = None) -> Robot:
    """A robot from an SDFormat file, read by Drake's parser (see the module docstring).

    Parameters
    ----------
    path : str or Path
    name : str, optional
        The robot's name; by default the first model's, else the file's stem.

    Returns
    -------
    Robot
        ``q``: the joints' positions in the order of a depth-first walk from the world
        (each link's child joints in the order Drake holds them), a free link's seven
        first (x, y, z, qx, qy, qz, qw of the link frame in the world).

    Raises
    ------
    SDFImportError
        Naming the file and the element.
    """
    path = Path(path)
    label = str(path)
    plant, said = drake_plant(path, label)
    closures: list = []
    bodies = drake_bodies(plant, label, closures)
    for note in said:
        if "warning" in note.lower():
            warnings.warn(f"{label}: Drake warned: {note}", CBKitWarning, stacklevel=2)
    g = np.asarray(plant.gravity_field().gravity_vector(), dtype=float)
    from pydrake.multibody.tree import BodyIndex

    models = [plant.GetModelInstanceName(plant.get_body(BodyIndex(i)).model_instance())
              for i in range(1, plant.num_bodies())]
    used = {b.name for b in bodies}
    ends = []
    for k, (nm, kind, frames) in enumerate(closures):  # the ends' frames named apart from every link
        named = loop_end_names(frames, used)
        closures[k] = (nm, kind, f"joint {nm!r} (a {kind} closure)", tuple(named))
        ends += named
    try:
        robot = tree_robot(bodies, label=label, name=name or (models[0] if models else path.stem),
                           source=f"imported from {label} (SDFormat, read by Drake's parser)", gravity=float(-g[2]),
                           sites=ends)
        if not closures:
            return robot
        driven = _independent_joints(robot, closures)
        robot, notes = with_loops(robot, closures, label, driven, "SDFormat names no actuator: every joint but the "
                                  "fewest on each loop's path that close it",
                                  "cbkit's home pose (the actuated joints at 0 or their limit nearest 0)",
                                  guess=file_pose(robot))
    except RobotImportError as exc:
        raise SDFImportError(str(exc)) from None
    loops = ", ".join(f"{lp.name} ({lp.type})" for lp in robot.loops)
    for note in [f"{len(robot.loops)} loop closure(s): {loops}"] + notes:
        warnings.warn(f"{label}: {note}", CBKitWarning, stacklevel=2)
    return robot
