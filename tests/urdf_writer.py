"""Seeded random URDF trees for the tests, written with the standard library alone.

Independent of cbkit on purpose (it shares no code with ``cbkit.converters.urdf``, which
writes URDF from C-B robots, nor with the reader): the text goes unchanged to cbkit's
importer and to Pinocchio's parser, and the two are compared on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.etree import ElementTree as ET

import numpy as np

#: the kinds of joint :func:`random_tree_urdf` draws from (a mimic joint is a revolute or
#: prismatic joint with a ``<mimic>`` element)
KINDS = ("revolute", "prismatic", "continuous", "fixed", "mimic")


@dataclass(frozen=True)
class RandomTree:
    """A random URDF tree and what the tests need to know about it.

    Attributes
    ----------
    text : str
        The URDF document.
    links : tuple of str
        Every link's name, the root first.
    leaves : tuple of str
        The links no joint hangs from.
    kinds : tuple of str
        Each joint's kind (one of :data:`KINDS`), in document order.
    depth : int
        Number of joints on the longest path from the root.
    massless : tuple of str
        The links without ``<inertial>``.
    """

    text: str
    links: tuple[str, ...]
    leaves: tuple[str, ...]
    kinds: tuple[str, ...]
    depth: int
    massless: tuple[str, ...]

    @property
    def has_mimic(self) -> bool:
        return "mimic" in self.kinds


def _num(value) -> str:
    """A number as URDF text, every digit of the float64 kept (repr round-trips)."""
    return repr(float(value))


def _fmt(values) -> str:
    return " ".join(_num(v) for v in np.ravel(values))


def _rotation_from_quaternion(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _origin(parent: ET.Element, rng: np.random.Generator, identity_chance: float) -> None:
    """An ``<origin>`` of random rpy and xyz, or none at all (the identity)."""
    if rng.random() < identity_chance:
        return
    xyz = rng.uniform(-0.4, 0.4, 3)
    rpy = rng.uniform(-np.pi, np.pi, 3)
    ET.SubElement(parent, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))


def _axis(rng: np.random.Generator) -> np.ndarray:
    """A unit axis: oblique mostly, sometimes along +-x, +-y or +-z (Pinocchio's own
    joint types for aligned axes)."""
    if rng.random() < 0.25:
        axis = np.zeros(3)
        axis[rng.integers(3)] = rng.choice([-1.0, 1.0])
        return axis
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _inertial(link: ET.Element, rng: np.random.Generator) -> None:
    """Mass in [0.2, 4] kg at a random offset and orientation; the tensor R diag(I) R^T
    about the centre of mass with principal moments that satisfy the triangle
    inequality (each at most the sum of the other two), as a real body's do."""
    mass = rng.uniform(0.2, 4.0)
    while True:
        moments = rng.uniform(0.005, 0.3, 3)
        if 2 * moments.max() <= moments.sum():
            break
    R = _rotation_from_quaternion(rng.normal(size=4))
    I = R @ np.diag(moments) @ R.T
    inertial = ET.SubElement(link, "inertial")
    _origin(inertial, rng, identity_chance=0.1)
    ET.SubElement(inertial, "mass", value=_num(float(mass)))
    ET.SubElement(inertial, "inertia", ixx=_num(I[0, 0]), ixy=_num(I[0, 1]), ixz=_num(I[0, 2]),
                  iyy=_num(I[1, 1]), iyz=_num(I[1, 2]), izz=_num(I[2, 2]))


def _depth_first(parents: list[int]) -> list[int]:
    """The joints (1-based; link k hangs from link ``parents[k - 1]``, 0 the root) in
    depth-first order, each link's children in document order: the order of Pinocchio's
    URDF parser (urdfdom keeps the child joints by name, and the names here sort in
    document order)."""
    children: dict[int, list[int]] = {}
    for k, p in enumerate(parents, start=1):
        children.setdefault(p, []).append(k)
    order, todo = [], list(reversed(children.get(0, [])))
    while todo:
        k = todo.pop()
        order.append(k)
        todo += reversed(children.get(k, []))
    return order


def random_tree_urdf(seed: int, n_joints: tuple[int, int] = (4, 12)) -> RandomTree:
    """A seeded random URDF tree.

    Each joint hangs from a random earlier link (half the time the newest one, so that
    long branches occur next to short ones); its kind is drawn from :data:`KINDS`; every
    joint origin has random rpy and xyz (a few none); axes are oblique unit vectors (a
    quarter aligned with a base axis); a mimic joint follows a random revolute or
    prismatic joint anywhere in the tree before it in depth-first order (Pinocchio 4.1
    refuses a leader after its follower: "The parent joint of the mimic joint is not in
    the kinematic tree"), with multiplier in [-2, 2] and offset in [-0.5, 0.5] of its
    own unit, and is itself revolute or prismatic, either of its leader's type or the
    other. Every link a movable joint moves carries mass and a full rotated inertia
    tensor with an offset, rotated origin; half the links hung by fixed joints are
    massless (no ``<inertial>``); the root sometimes has mass (which the fixed base
    carries: no part of the dynamics).

    Parameters
    ----------
    seed : int
    n_joints : (int, int)
        Inclusive range of the number of joints.

    Returns
    -------
    RandomTree
    """
    rng = np.random.default_rng(seed)
    n = int(rng.integers(n_joints[0], n_joints[1] + 1))
    parents = [0 if k == 1 else (k - 1 if rng.random() < 0.5 else int(rng.integers(k))) for k in range(1, n + 1)]
    kinds = [str(rng.choice(KINDS, p=[0.3, 0.2, 0.15, 0.2, 0.15])) for _ in range(n)]
    leader_of: dict[int, int] = {}
    candidates: list[int] = []  # revolute and prismatic joints, in depth-first order
    for k in _depth_first(parents):
        if kinds[k - 1] == "mimic":
            if candidates:
                leader_of[k] = candidates[int(rng.integers(len(candidates)))]
                continue
            kinds[k - 1] = "revolute"
        if kinds[k - 1] in ("revolute", "prismatic"):
            candidates.append(k)
    if not candidates and all(kind == "fixed" for kind in kinds):
        kinds[-1] = "prismatic"  # one variable at least
    width = len(str(n))
    joint_name = {k: f"joint_{k:0{width}d}" for k in range(1, n + 1)}
    link_name = {0: "base", **{k: f"link_{k:0{width}d}" for k in range(1, n + 1)}}

    robot = ET.Element("robot", name=f"random_tree_{seed}")
    root = ET.SubElement(robot, "link", name="base")
    massless = []
    if rng.random() < 0.5:
        _inertial(root, rng)
    else:
        massless.append("base")
    depth = {0: 0}
    for k in range(1, n + 1):
        kind, parent = kinds[k - 1], parents[k - 1]
        urdf_type = str(rng.choice(["revolute", "prismatic"])) if kind == "mimic" else kind
        joint = ET.SubElement(robot, "joint", name=joint_name[k], type=urdf_type)
        ET.SubElement(joint, "parent", link=link_name[parent])
        ET.SubElement(joint, "child", link=link_name[k])
        _origin(joint, rng, identity_chance=0.15)
        if kind != "fixed":
            ET.SubElement(joint, "axis", xyz=_fmt(_axis(rng)))
        if urdf_type == "revolute":
            ET.SubElement(joint, "limit", lower=_num(-rng.uniform(1.0, 3.0)), upper=_num(rng.uniform(1.0, 3.0)),
                          effort="100", velocity="10")
        elif urdf_type == "prismatic":
            ET.SubElement(joint, "limit", lower=_num(-rng.uniform(0.1, 0.6)), upper=_num(rng.uniform(0.1, 0.6)),
                          effort="100", velocity="10")
        if kind == "mimic":
            ET.SubElement(joint, "mimic", joint=joint_name[leader_of[k]], multiplier=_num(rng.uniform(-2.0, 2.0)),
                          offset=_num(rng.uniform(-0.5, 0.5)))
        link = ET.SubElement(robot, "link", name=link_name[k])
        if kind != "fixed" or rng.random() < 0.5:
            _inertial(link, rng)
        else:
            massless.append(link_name[k])
        depth[k] = depth[parent] + 1
    text = ET.tostring(robot, encoding="unicode")
    return RandomTree(
        text='<?xml version="1.0"?>\n' + text,
        links=tuple(link_name[k] for k in range(n + 1)),
        leaves=tuple(link_name[k] for k in range(n + 1) if k not in parents),
        kinds=tuple(kinds),
        depth=max(depth.values()),
        massless=tuple(massless),
    )
