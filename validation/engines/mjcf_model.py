"""An MJCF model as the engines are given it: cbkit's reading of the file (MuJoCo's
compiler, :mod:`cbkit.converters.mjcf`) as the bodies, joints and coordinates every
adapter computes in, and the file itself, which each engine reads with its *own* MJCF
parser (MuJoCo ``MjModel.from_xml_path``, Pinocchio ``buildModelFromMJCF``, Drake
``Parser.AddModels``).

:class:`MjcfModel` is a :class:`~.urdf_model.UrdfModel` (the adapters' protocol is one),
built so:

* the links are MuJoCo's bodies, named as the file names them (the world body is the
  root link ``world`` of a fixed model); a body with several joints is a chain of
  joints through massless links named ``<body>/<joint>`` that are no body of any engine
  and never compared (:attr:`MjcfModel.chain_links` lists the bodies only);
* a hinge is ``revolute`` (``continuous`` when unlimited), a slide ``prismatic``; a
  body without joints is welded (a ``fixed`` joint ``<body>.weld``); an ``<equality>
  <joint>`` coupling is a mimic joint (``x = a1 x_leader + offset``), which every adapter
  computes on the unfolded tree and couples back with ``G``;
* a ``<freejoint>`` on the one body of the world is the floating base
  (:attr:`MjcfModel.floats`): the comparison floats as the file says;
* a body the file leaves unnamed is ``body<index>`` (cbkit's name, MuJoCo's index), which
  each adapter finds its own way (MuJoCo by index, Pinocchio by its parser's name,
  ``<parent>Bis``);
* damping (``dof_damping``), friction loss and armature (``dof_armature``) are read for
  the diagnosis. cbkit's robot has no armature (its reader ignores it, with a warning),
  so the normalisation zeroes it in every engine that reads it.

The MuJoCo engine on an MJCF reads the file with the same compiler as cbkit: their
agreement checks cbkit's *computation* on MuJoCo's reading, not the reading; Pinocchio's
and Drake's parsers are the independent readers (the diagnosis says so: ``mjcf_reader``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cbkit.errors import EngineError

from .urdf_model import UrdfJoint, UrdfLink, UrdfModel

__all__ = ["MjcfModel", "read_mjcf", "is_mjcf_model", "WORLD", "PYBULLET_MJCF"]

#: why the PyBullet adapter reads no MJCF (one line, in its refusal and the diagnosis)
PYBULLET_MJCF = ("pybullet.loadMJCF is PyBullet's own partial importer (one multibody per top-level body of "
                 "<worldbody>, its own compiler defaults); the adapter has no MJCF path validated against it")

#: MuJoCo's name of the world body, the root link of a fixed MJCF model
WORLD = "world"


@dataclass(frozen=True)
class MjcfModel(UrdfModel):
    """A :class:`UrdfModel` read from an MJCF file (see the module docstring).

    Attributes
    ----------
    path : Path
        The file every engine reads with its own parser.
    floats : bool
        The file gives its one root body a free joint.
    bodies : tuple of str
        The bodies below the root, parents before children (the compared frames).
    body_joints : dict of str to tuple of str
        Each body's hinge and slide joints, in the file's order (MuJoCo's, and the order
        of the joints of Pinocchio's composite joint of that body).
    armature : dict of str to float
        ``dof_armature`` of the joints that have it [kg m^2 or kg].
    """

    path: Path = field(default=Path(), repr=False)
    floats: bool = False
    bodies: tuple = ()
    body_joints: dict = field(default_factory=dict, repr=False)
    armature: dict = field(default_factory=dict, repr=False)
    unnamed: dict = field(default_factory=dict, repr=False)

    def body_id(self, link: str) -> int | None:
        """MuJoCo's index of a body the file leaves unnamed (cbkit names it ``body<index>``),
        else None."""
        return self.unnamed[link][0] if link in self.unnamed else None

    @property
    def chain_links(self) -> tuple[str, ...]:
        """The bodies (the root first when it is a body): a ``<body>/<joint>`` link
        between two joints of one body is nobody's frame."""
        return ((self.root,) if self.floats else ()) + tuple(self.bodies)


def is_mjcf_model(model) -> bool:
    return isinstance(model, MjcfModel)


def _pose(pos, quat) -> np.ndarray:
    from cbkit.converters.mjcf import _pose as pose

    return pose(pos, quat)


def read_mjcf(source, base_link: str | None = None, tip_link: str | None = None) -> MjcfModel:
    """Read an MJCF file with MuJoCo's compiler (cbkit's reader) into the engines'
    model: the whole tree, floating where the file gives the root a free joint.

    Raises
    ------
    EngineError
        A file MuJoCo's compiler refuses, a ball joint, a free joint that is not the
        one root's, a loop-closing equality, a base or tip link (an MJCF is compared
        whole); the message names the file and the element.
    """
    from cbkit.converters.mjcf import MJCFImportError, _check_tree_of_files, _compile, mujoco_bodies

    path = Path(source)
    label = str(path)
    if base_link is not None or tip_link is not None:
        raise EngineError(f"{label}: an MJCF model is compared whole, as its file floats or fixes it: "
                          "give no base or tip link")
    try:
        _check_tree_of_files(path, label)
        m, _ = _compile(path, label)
        bodies, couplings, _, _ = mujoco_bodies(m, label)
    except MJCFImportError as exc:
        raise EngineError(exc.one_line()) from None
    import mujoco

    free = [b for b in bodies for j in b.joints if j.kind == "free"]
    floats = bool(free)
    tops = [b for b in bodies if b.parent < 0]
    if floats and (len(free) > 1 or free[0].parent >= 0 or len(tops) > 1 or free[0].joints[0].kind != "free"
                   or len(free[0].joints) > 1):
        raise EngineError(f"{label}: free joint of body {free[0].name!r}: the engines compare one tree, floating on "
                          f"its root's free joint; here {', '.join(b.name for b in free)} float among "
                          f"{len(tops)} bodies of the world")
    root = tops[0].name if floats else WORLD
    names = [b.name for b in bodies]
    links: dict[str, UrdfLink] = {}
    if not floats:
        links[WORLD] = UrdfLink(WORLD, 0.0, np.zeros((3, 3)), np.eye(4), False)
    joints: dict[str, UrdfJoint] = {}
    body_joints: dict[str, tuple] = {}
    armature: dict[str, float] = {}
    damping = {}
    for k in range(m.njnt):
        if int(m.jnt_type[k]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            dof = int(m.jnt_dofadr[k])
            name = m.joint(k).name or f"{names[int(m.jnt_bodyid[k]) - 1]}.joint{k - int(m.body_jntadr[m.jnt_bodyid[k]])}"
            damping[name] = (float(m.dof_damping[dof]), float(m.dof_frictionloss[dof]), float(m.dof_armature[dof]))
            if m.dof_armature[dof]:
                armature[name] = float(m.dof_armature[dof])
    chain: list[str] = []
    for b in bodies:
        T = b.pose
        links[b.name] = UrdfLink(b.name, b.mass, np.asarray(b.inertia, float), _pose(b.com, (1, 0, 0, 0)), True)
        parent = names[b.parent] if b.parent >= 0 else WORLD
        if b.name == root and floats:
            continue
        moving = [j for j in b.joints if j.kind != "free"]
        body_joints[b.name] = tuple(j.name for j in moving)
        if not moving:
            joints[f"{b.name}.weld"] = UrdfJoint(f"{b.name}.weld", "fixed", parent, b.name, T)
            chain.append(f"{b.name}.weld")
            continue
        at = parent
        for n, j in enumerate(moving):
            child = b.name if n == len(moving) - 1 else f"{b.name}/{j.name}"
            if j.kind == "hinge":
                kind = "revolute" if j.limits is not None else "continuous"
            else:
                kind = "prismatic"
            lo, hi = j.limits if j.limits is not None else (None, None)
            d, f, _ = damping.get(j.name, (0.0, 0.0, 0.0))
            mimic = couplings.get(j.name)
            joints[j.name] = UrdfJoint(j.name, kind, at, child, T if n == 0 else np.eye(4), lower=lo, upper=hi,
                                       damping=d, friction=f, mimic=None if mimic is None else tuple(mimic))
            chain.append(j.name)
            at = child
    coords = tuple(n for n in chain if joints[n].type != "fixed" and joints[n].mimic is None)
    if not coords:
        raise EngineError(f"{label}: no hinge or slide joint" + (" besides the free joint" if floats else ""))
    count: dict[str, int] = {root: 0}
    for n in chain:
        j = joints[n]
        count[j.child] = count.get(j.parent, 0) + (j.type != "fixed" and j.mimic is None)
    compared = tuple(b.name for b in bodies if not (floats and b.name == root))
    tip = max(compared, key=lambda l: count.get(l, 0)) if compared else root
    unnamed = {names[k]: (k + 1, names[b.parent] if b.parent >= 0 else WORLD) for k, b in enumerate(bodies)
               if not m.body(k + 1).name}
    text = path.read_text(errors="replace")
    return MjcfModel(label, text, links, joints, root, root, tip, tuple(chain), coords, True, path=path, floats=floats,
                     bodies=compared, body_joints=body_joints, armature=armature, unnamed=unnamed)
