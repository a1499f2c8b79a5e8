"""A URDF as the engines are given it: the chain, its coordinates, the coupling of mimic
joints, the elements engines read differently, and the normalised text.

Every engine adapter loads the same :class:`UrdfModel`, so they compute in the same
generalized coordinates: the movable joints on the chain from the base link to the tip
link that are not mimic joints, in chain order. Every other movable joint of the tree
is a function of them, ``x_tree = G q + c``:

* a joint on or off the chain that mimics another, ``x = multiplier * x_leader + offset``
  (a C-B S joint's ``phi<i>_mimic`` is ``-phi<i>``);
* a joint off the chain (a gripper finger, a second arm) is held at zero, as
  :func:`cbkit.converters.urdf.from_urdf` attaches its link rigidly where it hangs.

An engine that computes on the unfolded tree (the mimic as its own joint) gives
``tau = G^T tau_tree`` and ``M = G^T M_tree G``: the virtual work of the coupled tree
(G is constant, so no G-dot term enters the bias).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from lxml import etree

from cbkit.converters.urdf_reader import URDF_PARSER, parse_urdf
from cbkit.errors import EngineError, URDFImportError

__all__ = ["UrdfModel", "UrdfJoint", "UrdfLink", "read_urdf", "MOVABLE"]

MOVABLE = ("revolute", "continuous", "prismatic")



@dataclass(frozen=True, eq=False)
class UrdfJoint:
    """What the engines read of one URDF joint (SI units)."""

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray = field(repr=False)
    lower: float | None = None
    upper: float | None = None
    damping: float = 0.0
    friction: float = 0.0
    mimic: tuple[str, float, float] | None = None  # (leader, multiplier, offset)
    rotor_inertia: float = 0.0  # Drake's <drake:rotor_inertia> of the joint's actuator [kg m^2]
    gear_ratio: float = 1.0  # Drake's <drake:gear_ratio>


@dataclass(frozen=True, eq=False)
class UrdfLink:
    """A link's inertial as the URDF gives it (``mass`` 0 and no inertia when absent)."""

    name: str
    mass: float
    inertia: np.ndarray = field(repr=False)  # 3x3 tensor about the CoM, in the inertial frame
    origin: np.ndarray = field(repr=False)  # 4x4 inertial frame in the link frame
    has_inertial: bool = False


@dataclass(frozen=True)
class UrdfModel:
    """A URDF read for the engines.

    Attributes
    ----------
    label : str
        The file name, or ``<string>``, for messages.
    text : str
        The URDF without ``<visual>``, ``<collision>`` and engine extension elements
        (``<mujoco>``, ``<gazebo>``): geometry never enters the dynamics compared here,
        and no engine needs the mesh files.
    links : dict of str to UrdfLink
    joints : dict of str to UrdfJoint
        Every joint of the tree, by name, in file order.
    root, base, tip : str
        The root link, and the chain's ends.
    chain : tuple of str
        Joint names from base to tip.
    coordinates : tuple of str
        The generalized coordinates: the movable, non-mimic joints of the chain.
    whole : bool
        The model is the whole tree below ``base`` (:func:`read_urdf` with
        ``whole=True``): ``chain`` holds every joint of that subtree (parents before
        children) and ``coordinates`` every movable, non-mimic one; ``tip`` is the leaf
        reached through the most movable joints (the first of them on a tie), for the
        quantities of one link (Jacobians).
    """

    label: str
    text: str = field(repr=False)
    links: dict = field(repr=False)
    joints: dict = field(repr=False)
    root: str = ""
    base: str = ""
    tip: str = ""
    chain: tuple = ()
    coordinates: tuple = ()
    whole: bool = False

    @property
    def dof(self) -> int:
        return len(self.coordinates)

    @property
    def movable(self) -> tuple[str, ...]:
        """Every movable joint of the tree, file order."""
        return tuple(n for n, j in self.joints.items() if j.type in MOVABLE)

    @property
    def chain_links(self) -> tuple[str, ...]:
        """The base link and every link below it on the chain (the whole subtree when
        :attr:`whole`), parents before children."""
        return (self.base,) + tuple(self.joints[j].child for j in self.chain)

    def closest_links(self, name: str, n: int = 3) -> list[str]:
        """The link names most like ``name`` (for a message on a name that is not there)."""
        return close_names(name, self.links, n)

    def coupling(self, tree_joints) -> tuple[np.ndarray, np.ndarray]:
        """``G`` (len(tree_joints), dof) and ``c`` such that ``x_tree = G q + c``.

        Parameters
        ----------
        tree_joints : sequence of str
            An engine's one-variable joints, in its own order.
        """
        rows: dict[str, tuple[np.ndarray, float]] = {}

        def row(name: str, depth: int = 0) -> tuple[np.ndarray, float]:
            if name in rows:
                return rows[name]
            if depth > len(self.joints):
                raise EngineError(f"{self.label}: joint {name!r}: mimic joints form a cycle")
            j = self.joints.get(name)
            if j is None:
                raise EngineError(f"{self.label}: an engine reports a joint {name!r} the URDF does not have")
            g = np.zeros(self.dof)
            if name in self.coordinates:
                g[self.coordinates.index(name)] = 1.0
                out = (g, 0.0)
            elif j.mimic is not None:
                lead, mult, off = j.mimic
                if lead not in self.joints:
                    raise EngineError(f"{self.label}: joint {name!r}: key 'mimic': no joint {lead!r}")
                gl, cl = row(lead, depth + 1)
                out = (mult * gl, mult * cl + off)
            else:
                out = (g, 0.0)  # off the chain: held at zero
            rows[name] = out
            return out

        pairs = [row(n) for n in tree_joints]
        G = np.array([p[0] for p in pairs]).reshape(len(pairs), self.dof)
        return G, np.array([p[1] for p in pairs])

    def carried_links(self) -> frozenset:
        """Links moved by a coordinate (below the child of one): their bodies ride on the
        compared chain or tree, wherever they hang."""
        children: dict[str, list[str]] = {}
        for j in self.joints.values():
            children.setdefault(j.parent, []).append(j.child)
        out, stack = set(), [self.joints[n].child for n in self.coordinates]
        while stack:
            link = stack.pop()
            if link not in out:
                out.add(link)
                stack.extend(children.get(link, []))
        return frozenset(out)


def close_names(name: str, names, n: int = 3) -> list[str]:
    """Up to ``n`` of ``names`` most like ``name`` (difflib's ratio, case-insensitive),
    best first; at least one when ``names`` is not empty."""
    import difflib

    names = list(names)
    lower = {k.lower(): k for k in names}
    hits = difflib.get_close_matches(name.lower(), list(lower), n=n, cutoff=0.4)
    if not hits:
        hits = sorted(lower, key=lambda k: -difflib.SequenceMatcher(None, name.lower(), k).ratio())[:1]
    return [lower[h] for h in hits]


def _origin(j) -> np.ndarray:
    return np.eye(4) if j.origin is None else np.asarray(j.origin, float)


def _drake_actuators(root) -> dict[str, tuple[float, float]]:
    """``{joint: (rotor_inertia, gear_ratio)}`` from Drake's transmission extensions."""
    out = {}
    drake = "{http://drake.mit.edu}"
    for tr in root.iter("transmission"):
        joint = tr.find("joint")
        if joint is None:
            continue
        rotor = tr.find(f".//{drake}rotor_inertia")
        gear = tr.find(f".//{drake}gear_ratio")
        out[joint.get("name")] = (
            float(rotor.get("value", 0.0)) if rotor is not None else 0.0,
            float(gear.get("value", 1.0)) if gear is not None else 1.0,
        )
    return out


def _normalised_text(root, label: str = "<string>") -> str:
    """The document without visuals, collisions and simulator tags, as the engines read it.

    Raises
    ------
    EngineError
        The document uses an entity its own DTD declares (``<!DOCTYPE robot [<!ENTITY e
        "...">]>``): the safe parser resolves none, and each engine would read the name
        its own way (Drake's parser aborted on a robot whose name was such an entity)."""
    try:
        root = etree.fromstring(etree.tostring(root), URDF_PARSER)  # a copy
    except etree.XMLSyntaxError as exc:
        raise EngineError(f"{label}: uses an XML entity declared in its DTD, which cbkit does not resolve ({exc}); "
                          "write the entity's value into the file") from None
    for tag in ("visual", "collision", "mujoco", "gazebo"):
        for el in list(root.iter(tag)):
            el.getparent().remove(el)
    return etree.tostring(root, encoding="unicode")


def read_urdf(source, base_link: str | None = None, tip_link: str | None = None, whole: bool = False) -> UrdfModel:
    """Read a URDF (path or text) and pick the chain from base to tip, or the whole tree.

    By default the base is the root link and the tip the leaf reached through the most
    movable joints (an error lists the candidates when several tie). With ``whole=True``
    (and no tip) the model is every joint below the base (see :attr:`UrdfModel.whole`).

    Raises
    ------
    EngineError
        A file that cannot be read or is not URDF (see
        :func:`cbkit.converters.urdf_reader.parse_urdf`), a floating or planar joint, an
        unknown base or tip; the message names the file and the joint or link.
    """
    try:
        urdf, root, label = parse_urdf(source)
    except URDFImportError as exc:
        raise EngineError(exc.one_line()) from None
    robot = urdf.robot
    links = {}
    for l in robot.links:
        inertial = l.inertial
        links[l.name] = UrdfLink(
            l.name,
            float(inertial.mass or 0.0) if inertial is not None else 0.0,
            np.asarray(inertial.inertia, float) if inertial is not None and inertial.inertia is not None else np.zeros((3, 3)),
            np.asarray(inertial.origin, float) if inertial is not None and inertial.origin is not None else np.eye(4),
            inertial is not None,
        )
    actuators = _drake_actuators(root)
    joints: dict[str, UrdfJoint] = {}
    parent_of: dict[str, str] = {}
    for j in robot.joints:
        if j.type not in MOVABLE + ("fixed",):
            raise EngineError(f"{label}: joint {j.name!r} is of type {j.type!r}; the engines compare trees of revolute, continuous, prismatic and fixed joints (a free root: floating=True on the adapters)")
        parent_of[j.child] = j.name
        if j.mimic is not None:
            for key, value in (("multiplier", j.mimic.multiplier), ("offset", j.mimic.offset)):
                if value is not None and not math.isfinite(float(value)):
                    # NaN or inf would reach every engine's positions (Drake aborts the process on them)
                    raise EngineError(f"{label}: joint {j.name!r}: <mimic {key}=\"{float(value)}\">: not a finite number")
        lim, dyn = j.limit, j.dynamics
        rotor, gear = actuators.get(j.name, (0.0, 1.0))
        joints[j.name] = UrdfJoint(
            j.name, j.type, j.parent, j.child, _origin(j),
            lower=None if lim is None or lim.lower is None else float(lim.lower),
            upper=None if lim is None or lim.upper is None else float(lim.upper),
            damping=float(dyn.damping or 0.0) if dyn is not None else 0.0,
            friction=float(dyn.friction or 0.0) if dyn is not None else 0.0,
            mimic=None if j.mimic is None else (j.mimic.joint, float(j.mimic.multiplier if j.mimic.multiplier is not None else 1.0),
                                                float(j.mimic.offset or 0.0)),
            rotor_inertia=rotor, gear_ratio=gear,
        )
    roots = [l for l in links if l not in parent_of]  # one, by parse_urdf
    for name, what in ((base_link, "base"), (tip_link, "tip")):
        if name is not None and name not in links:
            raise EngineError(f"{label}: no link {name!r} for the {what} (closest: {', '.join(close_names(name, links))})")
    if whole and tip_link is not None:
        raise EngineError(f"{label}: a tip link ({tip_link!r}) cuts a chain; the whole tree has none")
    base = base_link or roots[0]

    def path(link: str) -> list[str] | None:
        out: list[str] = []
        while link != base:
            if link not in parent_of or len(out) > len(joints):
                return None
            out.append(parent_of[link])
            link = joints[parent_of[link]].parent
        return out[::-1]

    if tip_link is None:
        parents = {j.parent for j in joints.values()}
        leaves = {l: p for l in links if l not in parents and l != base and (p := path(l)) is not None}
        if not leaves:
            raise EngineError(f"{label}: link {base!r} has no descendants")
        count = {l: sum(joints[j].type in MOVABLE and joints[j].mimic is None for j in p) for l, p in leaves.items()}
        tips = [l for l, c in count.items() if c == max(count.values())]
        if len(tips) > 1 and not whole:
            raise EngineError(f"{label}: the tree branches; choose a tip link (--tip) among: {', '.join(tips)}")
        tip_link = tips[0]
    if whole:
        children: dict[str, list[str]] = {}
        for j in joints.values():
            children.setdefault(j.parent, []).append(j.name)
        chain, stack = [], list(reversed(children.get(base, [])))
        while stack:  # depth first, file order among siblings: parents before children
            name = stack.pop()
            chain.append(name)
            stack.extend(reversed(children.get(joints[name].child, [])))
    else:
        chain = path(tip_link)
        if chain is None:
            below = [l for l in links if l != base and path(l) is not None]
            raise EngineError(f"{label}: tip link {tip_link!r} is not below base link {base!r}"
                              + (f" (closest below it: {', '.join(close_names(tip_link, below))})" if below else ""))
    coords = tuple(n for n in chain if joints[n].type in MOVABLE and joints[n].mimic is None)
    if not coords:
        raise EngineError(f"{label}: no movable joint " + (f"below {base!r}" if whole else f"between {base!r} and {tip_link!r}"))
    return UrdfModel(label, _normalised_text(root, label), links, joints, roots[0], base, tip_link, tuple(chain), coords, whole)
