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

Refused, naming the file and the element: a file Drake's parser refuses (its message,
with the line), a loop (a link that is the child of two joints, as Cassie's ``*-rod``
closures: the joint that closes it is named), a joint type C-B cannot express (ball,
universal, planar, screw, ...), a non-finite number anywhere in the file.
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
from .mjcf import _check_numbers, _parse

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


def drake_bodies(plant, label: str) -> list[Body]:
    """The bodies of a plant that is not finalized (world excluded), parents first.

    Raises
    ------
    SDFImportError
        A loop, naming the joint that closes it; a joint type C-B cannot express.
    """
    from pydrake.multibody.tree import BodyIndex, JointIndex

    counts: dict[str, int] = {}
    bodies = [plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies())]
    for b in bodies:
        counts[b.name()] = counts.get(b.name(), 0) + 1

    def body_name(b) -> str:
        return b.name() if counts[b.name()] == 1 else f"{plant.GetModelInstanceName(b.model_instance())}::{b.name()}"

    inboard: dict[int, object] = {}
    for k in range(plant.num_joints()):
        j = plant.get_joint(JointIndex(k))
        child = int(j.child_body().index())
        if child in inboard:
            raise SDFImportError(f"{label}: joint {j.name()!r} closes a loop: link {body_name(j.child_body())!r} is "
                                 f"already the child of joint {inboard[child].name()!r}; cbkit reads open trees only "
                                 "(loop closures come with the closed-chains work)")
        inboard[child] = j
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
    bodies = drake_bodies(plant, label)
    for note in said:
        if "warning" in note.lower():
            warnings.warn(f"{label}: Drake warned: {note}", CBKitWarning, stacklevel=2)
    g = np.asarray(plant.gravity_field().gravity_vector(), dtype=float)
    from pydrake.multibody.tree import BodyIndex

    models = [plant.GetModelInstanceName(plant.get_body(BodyIndex(i)).model_instance())
              for i in range(1, plant.num_bodies())]
    try:
        return tree_robot(bodies, label=label, name=name or (models[0] if models else path.stem),
                          source=f"imported from {label} (SDFormat, read by Drake's parser)", gravity=float(-g[2]))
    except RobotImportError as exc:
        raise SDFImportError(str(exc)) from None
