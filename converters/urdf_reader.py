"""URDF into C-B notation (``cbkit.converters.urdf.from_urdf``): one importer.

* The whole tree below the base (:func:`_tree_robot`): every movable joint (revolute,
  continuous, prismatic) becomes a C-B joint whose Z axis is the URDF axis and whose
  variable *is* the URDF joint value, named as the URDF joint, its link as the URDF child
  link; the constant transform before it is a fixed link ``<joint>.origin`` (folded into
  the link before it where C-B can say it there); links joined by fixed joints ride on
  the nearest movable joint's link (inertials combined about the common centre of mass);
  every URDF link is a named frame.
* A chain cut by ``tip_link`` is that tree pruned to the path (:func:`_pruned`): the
  path's C-B links are the tree's, parameters and names unchanged; links off the path
  are frozen with their joints at zero and ride, with their mass and frames, where they
  hang; fixed links ``<tip>.tip`` make the last C-B frame the tip link's frame.
* Read as urdfdom reads: XML declarations anywhere in the prolog, of any version, are
  dropped (line numbers kept); a range no engine enforces (lower above upper, bounds past
  :data:`cbkit.model.BOUNDS`) is read as unlimited with a warning naming the joint.
  Refused, naming file, line and element: what no engine reads (a number that is none, a
  missing required attribute, broken XML), and what C-B cannot express.
* Limits are the URDF's; a continuous joint gets [-180, 180] deg; the reference value of
  every variable is 0, moved into its limits when 0 is outside.
"""

from __future__ import annotations

import io
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from cbkit.errors import CBKitError, InputError, ModelError, URDFImportError
from cbkit.files import read_regular_file
from cbkit.model import BASE, Frame, Joint, JointType, Link, Mimic, Robot, inertia_products
from cbkit.notation import after_motion, frame_with_z, shape_matrix, shape_parameters
from cbkit.notation import com_in_body as com_in_body_of
from cbkit.robotfile import MAX_JOINTS

__all__ = ["from_urdf", "UrdfChain", "urdf_chain", "urdf_bytes", "parse_urdf", "URDF_PARSER"]

_MOVABLE = {"revolute": JointType.R, "continuous": JointType.R, "prismatic": JointType.P}


@dataclass(frozen=True)
class UrdfChain:
    """The serial chain picked out of a URDF tree.

    Attributes
    ----------
    urdf : yourdfpy.URDF
    label : str
        The file name (or ``<string>``) used in messages.
    base, tip : str
        Link names.
    joints : list of yourdfpy.Joint
        From base to tip.
    """

    urdf: yourdfpy.URDF
    label: str
    base: str
    tip: str
    joints: list

    @property
    def movable(self) -> list:
        return [j for j in self.joints if j.type in _MOVABLE]

    @property
    def chain_links(self) -> list[str]:
        return [self.base] + [j.child for j in self.joints]


def urdf_bytes(source) -> tuple[str, bytes]:
    """``(label, bytes)`` of a URDF given as a path or as text: the label is the file name
    (or ``<string>``) for messages.

    Raises
    ------
    URDFImportError
        A file that cannot be read.
    """
    if isinstance(source, Path) or (isinstance(source, str) and "<robot" not in source):
        label = str(source)
        try:  # a regular file of at most MAX_MODEL_BYTES: a pipe or /dev/zero is refused, not read
            return label, read_regular_file(source, "URDF")
        except InputError as exc:
            raise URDFImportError(str(exc)) from None
    return "<string>", source.encode() if isinstance(source, str) else bytes(source)


#: the one XML parser for URDF: strict (a damaged file is an error, never recovered), and
#: safe whatever the lxml version (no entity is resolved, nothing is fetched)
URDF_PARSER = etree.XMLParser(resolve_entities=False, no_network=True, remove_comments=True, recover=False,
                              huge_tree=False)


def _declarations_dropped(text: bytes) -> bytes:
    """The document without the XML declarations of its prolog, which urdfdom (TinyXML)
    never checks and a strict parser refuses: ``<?xml version="0.0" ?>`` (the minitaur
    files), a declaration after a comment or blank lines (``diff_ring.urdf``). Each is
    replaced by as many newlines as it spans, so that every line keeps its number; a
    declared encoding other than UTF-8 is decoded first. Anything after the prolog is
    left to the strict parser."""
    import re

    pos, out, encoding = 0, [], None
    if text.startswith(b"\xef\xbb\xbf"):
        pos = 3
    while True:
        space = re.match(rb"\s*", text[pos:]).end()
        out.append(text[pos:pos + space])
        pos += space
        if text.startswith(b"<!--", pos):
            end = text.find(b"-->", pos)
        elif text.startswith(b"<?", pos):
            end = text.find(b"?>", pos)
        else:
            break
        if end < 0:
            break
        end += 3 if text.startswith(b"<!--", pos) else 2
        piece = text[pos:end]
        if re.match(rb"<\?xml\s", piece):
            found = re.search(rb"""encoding\s*=\s*["']([A-Za-z0-9._-]+)["']""", piece)
            encoding = found.group(1).decode() if found else encoding
            piece = b"\n" * piece.count(b"\n")
        out.append(piece)
        pos = end
    body = b"".join(out) + text[pos:]
    if encoding and encoding.lower().replace("_", "-") not in ("utf-8", "utf8", "ascii", "us-ascii"):
        try:
            body = body.decode(encoding).encode("utf-8")
        except (LookupError, UnicodeDecodeError) as exc:
            raise URDFImportError(f"cannot decode the document as its declared encoding {encoding!r}: {exc}") from None
    return body


def parse_urdf(source) -> tuple[yourdfpy.URDF, etree._Element, str]:
    """Parse a URDF strictly and check that it is a tree.

    Returns
    -------
    urdf : yourdfpy.URDF
    root : lxml element
        The ``<robot>`` element, for the extensions yourdfpy does not keep.
    label : str
        The file name, or ``<string>``, for messages.

    Raises
    ------
    URDFImportError
        Unreadable or not well-formed XML (a cut file, garbage after ``</robot>``, an
        undefined entity), a document that is not ``<robot>``, no links, a duplicate link
        or joint name, a joint naming a missing link, a link with two parents, or links
        not connected to the root (a cycle); the message names the file and the culprit.
    """
    label, text = urdf_bytes(source)
    if not text.strip():
        raise URDFImportError(f"{label}: the file is empty (a URDF is a <robot> element)")
    try:
        text = _declarations_dropped(text)
    except URDFImportError as exc:
        raise URDFImportError(f"{label}: {exc}") from None
    try:
        root = etree.fromstring(text, URDF_PARSER)
    except etree.XMLSyntaxError as exc:
        raise URDFImportError(f"{label}: not well-formed XML: {' '.join(str(exc).split())}") from None
    if root.tag != "robot":
        raise URDFImportError(f"{label}: the document is <{root.tag}>, not <robot>")
    joints = sum(1 for child in root if child.tag == "joint")
    if joints > MAX_JOINTS:  # before yourdfpy reads them one by one
        raise URDFImportError(f"{label}: {joints:,} joints; a robot has at most {MAX_JOINTS:,} (MAX_JOINTS)")
    try:
        # the element alone, without any DOCTYPE: nothing left for yourdfpy's parser to expand
        urdf = yourdfpy.URDF.load(io.BytesIO(etree.tostring(root)), load_meshes=False, build_scene_graph=False,
                                  build_collision_scene_graph=False, load_collision_meshes=False)
    except Exception as exc:  # yourdfpy raises assorted types (a bare KeyError among them): say where
        raise URDFImportError(f"{label}: not a readable URDF: {_culprit(root) or _plain_error(exc)}") from None
    if urdf.robot is None or not urdf.robot.links:
        raise URDFImportError(f"{label}: no links in the URDF")
    _check_tree(urdf.robot, label)
    return urdf, root, label


#: the numeric attributes of URDF elements (each a number, or three or four of them)
_NUMBERS = {"xyz", "rpy", "value", "ixx", "ixy", "ixz", "iyy", "iyz", "izz", "lower", "upper", "effort", "velocity",
            "multiplier", "offset", "damping", "friction", "radius", "length", "size", "scale", "rgba",
            "soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity", "rising", "falling"}
#: the attributes without which yourdfpy cannot read an element
_REQUIRED = {"link": ("name",), "joint": ("name", "type"), "parent": ("link",), "child": ("link",), "mass": ("value",),
             "mimic": ("joint",)}


def _where(element) -> str:
    """``line N: <tag ...> of joint 'x'``: an element, its line and the named element it is in."""
    owner = next((e for e in element.iterancestors() if e.tag in ("link", "joint") and e.get("name")), None)
    inside = f" of {owner.tag} {owner.get('name')!r}" if owner is not None else ""
    return f"line {element.sourceline}: <{element.tag}>{inside}"


def _culprit(root) -> str | None:
    """The first element of a URDF that yourdfpy cannot read, with its line: a numeric
    attribute that is no number, or a required attribute missing; None when no such
    element is found."""
    for element in root.iter():
        if not isinstance(element.tag, str):
            continue
        for key in _REQUIRED.get(element.tag, ()):
            if element.getparent() is not None and element.getparent().tag in ("robot", "joint", "inertial", "link") \
                    and element.get(key) is None:
                return f"{_where(element)}: attribute {key!r} is missing"
        for key, value in element.attrib.items():
            if key in _NUMBERS:
                try:
                    [float(v) for v in value.split()]
                except ValueError:
                    return f"{_where(element)}: attribute {key}={value!r} is not a number"
    return None


def _plain_error(exc: Exception) -> str:
    """An exception from a library as one line that says what it is (a bare KeyError's
    text is only the key)."""
    text = " ".join(str(exc).split())
    if isinstance(exc, KeyError):
        return f"an element lacks the attribute {text}"
    return text or type(exc).__name__


def _check_tree(robot, label: str) -> None:
    links, joints, parent = set(), set(), {}
    for l in robot.links:
        if l.name in links:
            raise URDFImportError(f"{label}: link {l.name!r} is defined twice")
        links.add(l.name)
        inertial = l.inertial
        if inertial is not None:
            values = [inertial.mass or 0.0]
            values += [] if inertial.inertia is None else list(np.asarray(inertial.inertia, dtype=float).ravel())
            values += [] if inertial.origin is None else list(np.asarray(inertial.origin, dtype=float).ravel())
            if not np.isfinite(values).all():
                raise URDFImportError(f"{label}: link {l.name!r}: key 'inertial' has a non-finite value")
    for j in robot.joints:
        if j.name in joints:
            raise URDFImportError(f"{label}: joint {j.name!r} is defined twice")
        joints.add(j.name)
        for end, key in ((j.parent, "parent"), (j.child, "child")):
            if end not in links:
                raise URDFImportError(f"{label}: joint {j.name!r}: key '{key}' names a link {end!r} that does not exist")
        if j.child in parent:
            raise URDFImportError(f"{label}: link {j.child!r} has two parent joints ({parent[j.child]!r}, {j.name!r})")
        parent[j.child] = j.name
        if j.axis is not None and j.type in _MOVABLE:  # a fixed joint's axis means nothing (kinova's is 0 0 0)
            axis = np.asarray(j.axis, dtype=float).ravel()
            if axis.shape != (3,) or not np.isfinite(axis).all() or not axis.any():
                raise URDFImportError(f"{label}: joint {j.name!r}: key 'axis' must be a non-zero finite 3-vector, "
                                      f"got {axis.tolist()}")
        if j.origin is not None and not np.isfinite(np.asarray(j.origin, dtype=float)).all():
            raise URDFImportError(f"{label}: joint {j.name!r}: key 'origin' has a non-finite value")
        for key in ("lower", "upper"):
            v = getattr(j.limit, key, None) if j.limit is not None else None
            if v is not None and not np.isfinite(v):
                raise URDFImportError(f"{label}: joint {j.name!r}: key 'limit {key}' must be finite, got {v!r}")
    roots = [l for l in links if l not in parent]
    if not roots:  # every link has a parent: follow them from any link until one repeats
        link, path = next(iter(links)), []
        while link not in path:
            path.append(link)
            link = _joint_parent(robot, parent[link])
        cycle = path[path.index(link):] + [link]
        raise URDFImportError(f"{label}: no root link: the joints form a cycle {' -> '.join(cycle)}")
    if len(roots) != 1:
        raise URDFImportError(f"{label}: expected one root link, found {sorted(roots)}")
    children: dict[str, list[str]] = {}
    for j in robot.joints:
        children.setdefault(j.parent, []).append(j.child)
    seen, todo = set(), [roots[0]]
    while todo:
        link = todo.pop()
        seen.add(link)
        todo += [c for c in children.get(link, []) if c not in seen]
    if seen != links:
        stray = sorted(links - seen)
        raise URDFImportError(f"{label}: links {', '.join(stray)} are not connected to the root {roots[0]!r} (a cycle)")


def _joint_parent(robot, joint_name: str) -> str:
    """The parent link of a URDF joint, by the joint's name."""
    return next(j.parent for j in robot.joints if j.name == joint_name)


def _load(source) -> tuple[yourdfpy.URDF, str]:
    urdf, _, label = parse_urdf(source)
    return urdf, label


def urdf_chain(source, base_link: str | None = None, tip_link: str | None = None) -> UrdfChain:
    """Read a URDF (path or text) and pick the serial chain from base to tip.

    By default the base is the root link and the tip the only leaf at the end of the
    most movable joints; when the tree branches there, the error lists the candidates.
    """
    urdf, label = _load(source)
    joints = urdf.robot.joints
    parent_of = {j.child: j for j in joints}
    links = [l.name for l in urdf.robot.links]
    roots = [l for l in links if l not in parent_of]
    for name, what in ((base_link, "base"), (tip_link, "tip")):
        if name is not None and name not in links:
            raise URDFImportError(f"{label}: no link {name!r} for the {what}{_suggest(name, links) or ''} "
                                  f"(links: {', '.join(links)})")
    base = base_link or roots[0]

    def path(link: str) -> list | None:
        out = []
        while link != base:
            if link not in parent_of:
                return None
            out.append(parent_of[link])
            link = parent_of[link].parent
        return out[::-1]

    if tip_link is None:
        parents = {j.parent for j in joints}
        leaves = [l for l in links if l not in parents and path(l) is not None and l != base]
        if not leaves:
            raise URDFImportError(f"{label}: link {base!r} has no descendants")
        count = {l: sum(j.type in _MOVABLE for j in path(l)) for l in leaves}
        best = max(count.values())
        tips = [l for l in leaves if count[l] == best]
        if len(tips) > 1:
            raise URDFImportError(
                f"{label}: the tree branches; choose a tip link (tip_link=... or --tip) among: {', '.join(tips)}"
            )
        tip_link = tips[0]
    chain = path(tip_link)
    if chain is None:
        raise URDFImportError(f"{label}: tip link {tip_link!r} is not below base link {base!r}")
    for j in chain:
        if j.mimic is not None:
            raise URDFImportError(f"{label}: joint {j.name!r} is a mimic joint, which C-B cannot express as its own variable")
        if j.type not in _MOVABLE and j.type != "fixed":
            raise URDFImportError(f"{label}: joint {j.name!r} is of type {j.type!r}, which C-B cannot express (R, P and fixed only)")
        if j.type in ("revolute", "prismatic") and j.limit is None:
            raise URDFImportError(f"{label}: joint {j.name!r}: key 'limit' is missing (URDF requires it on revolute "
                                  "and prismatic joints)")
    if not any(j.type in _MOVABLE for j in chain):
        raise URDFImportError(f"{label}: no movable joint between {base!r} and {tip_link!r}")
    return UrdfChain(urdf, label, base, tip_link, chain)


#: the URDF element behind a C-B key, for messages about a URDF
_URDF_KEYS = {"limits": "limit", "theta": "origin", "h": "origin", "r": "origin", "alpha": "origin", "beta": "origin"}


@contextmanager
def _joint_named(label: str, name: str):
    """A model error while one URDF joint becomes C-B joints, as a URDFImportError naming
    the file, the joint and the URDF key ("limit", "origin")."""
    try:
        yield
    except ModelError as exc:
        problems = [f"key {_URDF_KEYS.get(k, k)!r}: {m}" for k, m in exc.problems] or [str(exc)]
        raise URDFImportError(f"{label}: joint {name!r}: " + "; ".join(dict.fromkeys(problems))) from None


def _origin(j) -> np.ndarray:
    return np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float)


def _axis_frame(axis, label: str, name: str) -> np.ndarray:
    """A rotation (4x4) whose Z is the joint axis."""
    a = np.array([1.0, 0, 0] if axis is None else axis, dtype=float).ravel()
    norm = np.linalg.norm(a) if a.shape == (3,) else np.nan
    if not np.isfinite(norm) or norm < 1e-12:
        raise URDFImportError(f"{label}: joint {name!r}: key 'axis' must be a non-zero finite 3-vector, got "
                              f"{np.asarray(axis).tolist() if axis is not None else None!r}")
    A = np.eye(4)
    A[:3, :3] = frame_with_z(a)
    return A


def _is_identity(T: np.ndarray) -> bool:
    return bool(np.abs(T - np.eye(4)).max() < 1e-14)


def _combined(items: list, where: str, name: str | None = None) -> Link:
    """One C-B link's mass properties from the URDF inertials riding on it, each
    ``(mass, centre of mass, rotational inertia)`` in its body frame: the total mass, the
    common centre of mass, the inertias moved there (parallel axes) as products of inertia.

    Raises
    ------
    URDFImportError
        Mass properties no link may have, the message starting with ``where``.
    """
    if not items:
        return Link(mass=0.0, mu=None, com=(0.0, 0.0, 0.0), name=name)
    mass = sum(m for m, _, _ in items)
    # a massless inertia (kept, never dropped) adds no parallel-axis term: any point will do
    com = sum(m * c for m, c, _ in items) / mass if mass > 0 else items[0][1]
    I = np.zeros((3, 3))
    for m, c, Ic in items:
        d = c - com
        I += Ic + m * (d @ d * np.eye(3) - np.outer(d, d))
    try:
        return Link(mass=mass, inertia=inertia_products(I), mu=None, com=tuple(float(v) for v in com), name=name)
    except CBKitError as exc:
        raise URDFImportError(f"{where}: {exc}") from None


def _warn_mass_properties(label: str, link: str, mass: float, I: np.ndarray) -> None:
    """Warn (never drop, never change) about an inertial no physical body has: rotational
    inertia without mass, or principal moments that break the triangle inequality (real
    files do, e.g. Talos'); ``cbkit compare`` reports how each engine reads them."""
    import warnings

    from cbkit.errors import CBKitWarning

    from cbkit.model import mass_property_problems

    for _, message, fatal in mass_property_problems(mass, 0.5 * (I + I.T)):  # the one check; fatal: refused later
        if not fatal:
            message = "mass 0 with a non-zero inertia" if message.startswith("is not zero") else message
            warnings.warn(f"{label}: link {link!r}: {message} (kept as given)", CBKitWarning, stacklevel=4)


#: the range of a joint whose URDF range no engine enforces (lower above upper, or a bound
#: past :data:`cbkit.model.BOUNDS`): a revolute joint's is a continuous joint's, a prismatic
#: joint's the metre either way that ``cbkit compare`` samples an unlimited one in
UNLIMITED = {JointType.R: (-np.pi, np.pi), JointType.P: (-1.0, 1.0)}


def _limits(label: str, j, jtype: JointType) -> tuple[float, float]:
    """A revolute or prismatic joint's ``<limit>`` range, read as the engines read it:
    as given, or unlimited (:data:`UNLIMITED`, with a warning naming the joint) where no
    engine enforces it: a lower bound above the upper (Pinocchio and MuJoCo load it and
    their dynamics never apply it) or a bound past :data:`cbkit.model.BOUNDS` (``iris.urdf``'s
    +-1e16 rad, a URDF's way of saying "no limit")."""
    import warnings

    from cbkit.errors import CBKitWarning
    from cbkit.model import BOUNDS

    # a <limit> without lower or upper is valid URDF: both default to 0 (non-finite ones were refused)
    lo, hi = float(j.limit.lower or 0.0), float(j.limit.upper or 0.0)
    bound = BOUNDS["angle" if jtype is JointType.R else "length"]
    unit = "rad" if jtype is JointType.R else "m"
    why = None
    if lo > hi:
        why = f"lower {lo:g} above upper {hi:g}, which no engine enforces"
    elif max(abs(lo), abs(hi)) > bound:
        why = f"[{lo:g}, {hi:g}] past {bound:g} {unit}, the file's way of saying unlimited"
    if why is None:
        return lo, hi
    lo, hi = UNLIMITED[jtype]
    warnings.warn(f"{label}: joint {j.name!r}: key 'limit': {why}; read as unlimited [{lo:g}, {hi:g}] {unit}",
                  CBKitWarning, stacklevel=5)
    return lo, hi


def _tree_robot(urdf, label: str, base: str, name: str | None, gravity: float, floating: bool = False,
                keep: frozenset | None = None) -> Robot:
    """The whole tree below ``base`` in C-B notation (see :func:`from_urdf`); with
    ``floating``, ``base`` is the body of a free joint. ``keep`` (the URDF joints of a
    chain that :func:`_pruned` will cut out of this tree): a joint off it that C-B cannot
    express (planar, floating, a revolute without limits, a mimic of a missing leader) is
    read as fixed at zero, which is what the chain makes of it anyway."""
    robot = urdf.robot
    children: dict[str, list] = {}
    for j in robot.joints:
        children.setdefault(j.parent, []).append(j)
    inertial_of = {l.name: l.inertial for l in robot.links}
    joints: list[Joint] = []
    link_names: list[str] = []
    parts: dict[int, list[tuple[float, np.ndarray, np.ndarray]]] = {}
    frames: list[Frame] = []
    mimics: dict[int, object] = {}

    def add_mass(link_name: str, carrier: int, U: np.ndarray) -> None:
        inertial = inertial_of[link_name]
        if inertial is None or carrier < 0:
            return  # massless, or rigid with the fixed base: no part of the dynamics
        mass = float(inertial.mass or 0.0)
        I = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia, dtype=float)
        if mass == 0.0 and not I.any():
            return
        _warn_mass_properties(label, link_name, mass, I)
        T = U @ (np.eye(4) if inertial.origin is None else inertial.origin)
        R = T[:3, :3]
        parts.setdefault(carrier, []).append((mass, T[:3, 3], R @ I @ R.T))

    # (URDF link, the C-B link whose tip it hangs from, that tip frame -> the URDF link's
    # frame, the C-B link carrying its mass, its frame in that link's body frame)
    # depth-first, each link's child joints in the order of their names: the order in which
    # Pinocchio (urdfdom keeps child joints by name) lays out q, so q is the same vector.
    # A context is (the C-B link whose tip a URDF link hangs from, that tip frame -> the
    # URDF link's frame, the C-B link carrying its mass, its frame in that link's body frame).
    for kids in children.values():
        kids.sort(key=lambda j: j.name)
    root = (BASE, np.eye(4), BASE, np.eye(4))
    if floating:  # the base link is the body of a free root joint, named as Pinocchio names it
        joints.append(Joint(JointType.X, name="root_joint"))
        link_names.append(base)
        root = (0, np.eye(4), 0, np.eye(4))

    def visit(link: str, context) -> None:
        frames.append(Frame(name=link, link=context[2], pose=context[3]))
        add_mass(link, context[2], context[3])
        stack.append((iter(children.get(link, [])), context))

    stack: list = []
    visit(base, root)
    while stack:
        pending_joints, (tip_of, pending, carrier, U) = stack[-1]
        j = next(pending_joints, None)
        if j is None:
            stack.pop()
            continue
        off_chain = keep is not None and j.name not in keep
        if j.type == "fixed" or (off_chain and (j.type not in _MOVABLE or (
                j.type in ("revolute", "prismatic") and j.limit is None and j.mimic is None))):
            visit(j.child, (tip_of, pending @ _origin(j), carrier, U @ _origin(j)))
            continue
        with _joint_named(label, j.name):
            if j.type not in _MOVABLE:
                raise URDFImportError(f"{label}: joint {j.name!r} is of type {j.type!r}, which C-B cannot express "
                                      "(revolute, continuous, prismatic and fixed only)")
            if j.type in ("revolute", "prismatic") and j.limit is None and j.mimic is None:
                raise URDFImportError(f"{label}: joint {j.name!r}: key 'limit' is missing (URDF requires it on "
                                      "revolute and prismatic joints)")
            A, parent = place_joint(pending @ _origin(j), _axis_frame(j.axis, label, j.name), tip_of, j.name, joints,
                                    link_names)
            jtype = _MOVABLE[j.type]
            if j.type == "continuous" or j.limit is None:
                lo, hi = -np.pi, np.pi
            else:
                lo, hi = _limits(label, j, jtype)
            ref = float(np.clip(0.0, lo, hi))
            values = {"theta": ref} if jtype is JointType.R else {"h": ref}
            joints.append(Joint(jtype, limits=(lo, hi), name=j.name, parent=parent, **values))
            link_names.append(j.child)
            index = len(joints) - 1
            if j.mimic is not None:
                mimics[index] = j
            Ai = np.linalg.inv(A)
            visit(j.child, (index, Ai, index, Ai))
    joints, link_names, parts, frames, mimics = _fold_origins(joints, link_names, parts, frames, mimics)
    by_name = {jt.name: i for i, jt in enumerate(joints) if jt.type.nvars}
    for index, j in mimics.items():
        leader = by_name.get(j.mimic.joint)
        if keep is not None and j.name not in keep:
            continue  # off the chain: frozen at zero by _pruned, whatever it mimics
        if leader is None:
            raise URDFImportError(f"{label}: joint {j.name!r}: key 'mimic' names a joint {j.mimic.joint!r} that is not "
                                  f"a movable joint below {base!r}")
        if joints[leader].mimic is not None or leader in mimics:
            raise URDFImportError(f"{label}: joint {j.name!r} mimics {j.mimic.joint!r}, which mimics another joint "
                                  "itself (a chain of mimic joints)")
        from dataclasses import replace

        joints[index] = replace(joints[index], mimic=Mimic(leader, float(j.mimic.multiplier if j.mimic.multiplier
                                                                          is not None else 1.0),
                                                          float(j.mimic.offset or 0.0)))
    if not any(jt.type.nvars and jt.mimic is None for jt in joints):
        raise URDFImportError(f"{label}: no movable joint below {base!r}")
    links = [_combined(parts.get(i, []), f"{label}: link {nm!r}", nm) for i, nm in enumerate(link_names)]
    try:
        return Robot(name=name or robot.name, source=f"imported from {label}, the whole tree below {base}"
                     + (", floating" if floating else ""),
                     joints=tuple(joints), links=tuple(links), gravity=gravity, payload=0.0, frames=tuple(frames))
    except CBKitError as exc:
        raise URDFImportError(f"{label}: {exc}") from None


def place_joint(at: np.ndarray, axis: np.ndarray, tip_of: int, name: str, joints: list, link_names: list):
    """Where a movable joint goes in a C-B tree (the URDF, MJCF and SDF importers' one rule).

    The joint sits at ``at`` (4, 4), its origin in the tip frame of link ``tip_of``; its
    axis is the Z axis of ``axis`` (4, 4, a rotation). The joint frame is turned about its
    axis so that no residual twist is left; unless it then coincides with that tip frame, a
    fixed link ``<name>.origin`` is appended to ``joints`` and ``link_names`` to carry it.

    Returns
    -------
    A : ndarray, shape (4, 4)
        The joint frame in the frame at ``at``.
    parent : int
        The joint's parent link: ``tip_of``, or the ``<name>.origin`` link appended.
    """
    _, gamma = shape_parameters(at @ axis)
    A = axis @ shape_matrix(-gamma, 0, 0, 0, 0)
    C = at @ A
    parent = tip_of
    if not _is_identity(C):
        (theta, h, r, alpha, beta), _ = shape_parameters(C)
        joints.append(Joint(JointType.F, theta=theta, h=h, r=r, alpha=alpha, beta=beta, parent=parent,
                            name=f"{name}.origin"))
        link_names.append(f"{name}.origin")
        parent = len(joints) - 1
    return A, parent


def _fold_origins(joints, link_names, parts, frames, mimics):
    """Fold each ``<joint>.origin`` fixed link into the link it hangs from where C-B can
    say it there: an R link whose own tip is its body frame (h = r = alpha = beta = 0) and
    from which nothing else hangs takes the origin's h, r, alpha, beta when its theta is
    0 (a P link the same, when h is 0 too), as the chain importer does. The tree then has
    a link less, and the kernels a step less, per folded joint; frames, masses and mimic
    leaders are renumbered."""
    from dataclasses import replace

    parents = [(i - 1 if j.parent is None else j.parent) for i, j in enumerate(joints)]
    kids: dict[int, list[int]] = {}
    for i, p in enumerate(parents):
        kids.setdefault(p, []).append(i)
    folded: set[int] = set()
    joints = list(joints)
    for f, jf in enumerate(joints):
        p = parents[f]
        if jf.type is not JointType.F or p < 0 or kids.get(p) != [f] or abs(jf.theta) > 1e-15:
            continue
        jp = joints[p]
        if jp.h == jp.r == jp.alpha == jp.beta == 0.0 and (jp.type is JointType.R or
                                                             (jp.type is JointType.P and abs(jf.h) < 1e-15)):
            joints[p] = replace(jp, h=jf.h if jp.type is JointType.R else jp.h, r=jf.r, alpha=jf.alpha, beta=jf.beta)
            folded.add(f)
            for c in kids.get(f, []):
                parents[c] = p
            kids[p] = kids.get(f, [])
    if not folded:
        return joints, link_names, parts, frames, mimics
    keep = [i for i in range(len(joints)) if i not in folded]
    new = {old: k for k, old in enumerate(keep)}
    new[BASE] = BASE
    out = [replace(joints[i], parent=new[parents[i]]) for i in keep]
    return (out, [link_names[i] for i in keep], {new[i]: v for i, v in parts.items()},
            [replace(fr, link=new[fr.link]) for fr in frames], {new[i]: v for i, v in mimics.items()})


def from_urdf(
    source, base_link: str | None = None, tip_link: str | None = None, name: str | None = None, gravity: float = 9.81,
    *, floating: bool = False,
) -> Robot:
    """A robot from a URDF, in C-B notation: the whole tree, or the chain to ``tip_link``.

    Without ``tip_link``, every link below the base becomes part of a C-B tree: each
    movable joint (revolute, continuous, prismatic) is a C-B joint whose Z axis is the URDF
    axis and whose variable is the URDF joint value, named as the URDF joint, its link as
    the URDF child link; the constant transform before it is a fixed C-B link named
    ``<joint>.origin`` hanging from the link it comes from; links joined by fixed joints
    ride on the C-B link of the nearest movable joint above them (their inertials combined
    about the common centre of mass); every URDF link is a named frame (``Robot.frames``),
    so ``frame_pose(robot, q, "tool0")`` is the URDF link's own frame. A mimic joint is a
    coupled coordinate (``Joint.mimic``) with no entry in ``q``.

    Parameters
    ----------
    source : str or Path
        A URDF file's path, or URDF text.
    base_link : str, optional
        The link the robot is fixed on; by default the root link.
    tip_link : str, optional
        Cut one serial chain from the base to this link (links off it rigidly attached
        where they hang from it, their joints at zero).
    name : str, optional
        The robot's name; by default the URDF's.
    gravity : float
        [m/s^2] along -Z of the base link (URDF does not say).
    floating : bool
        Free the base link: it becomes the body of a free joint ``root_joint`` (type X,
        Pinocchio's free-flyer layout: ``q[:7]`` its position and unit quaternion x, y,
        z, w in the world, ``qd[:6]`` its linear and angular velocity in its own frame);
        the whole tree only (no ``tip_link``).

    Returns
    -------
    Robot
        ``q`` is the URDF values of the movable joints (not mimic), depth-first from the
        base with each link's child joints in the order of their names (Pinocchio's order
        of q), chain order for a chain cut by ``tip_link``; frames in the base link's frame. No payload:
        every URDF mass is in the links.

    Raises
    ------
    URDFImportError
        Unreadable file, a joint C-B cannot express (floating, planar), a mimic joint whose
        leader does not exist, named in the message.
    """
    if tip_link is not None and floating:
        raise URDFImportError(f"{urdf_bytes(source)[0]}: a floating base takes the whole tree; give no tip link")
    if tip_link is not None:  # the tree's robot pruned to the path: one importer, every name kept
        chain = urdf_chain(source, base_link, tip_link)
        tree = _tree_robot(chain.urdf, chain.label, chain.base, name, gravity, keep=frozenset(j.name for j in chain.joints))
        return _pruned(tree, chain)
    if tip_link is None:
        urdf, label = _load(source)
        links = [l.name for l in urdf.robot.links]
        parents = {j.child for j in urdf.robot.joints}
        base = base_link or next(l for l in links if l not in parents)
        if base not in links:
            raise URDFImportError(f"{label}: no link {base!r} for the base{_suggest(base, links)}")
        return _tree_robot(urdf, label, base, name, gravity, floating)


def _suggest(name: str, names) -> str:
    """'; did you mean ...' with the closest names, or nothing."""
    import difflib

    close = difflib.get_close_matches(name, list(names), n=3, cutoff=0.5)
    return f"; did you mean {', '.join(map(repr, close))}?" if close else ""


def _frozen_motion(joint: Joint) -> np.ndarray:
    """A joint's own motion at x = 0: from frame i to link i's body frame (R ``Rz(0)``,
    P ``Rz(theta) Tz(0)``, F none; docs/conventions.md)."""
    return shape_matrix(joint.theta, 0.0, 0.0, 0.0, 0.0) if joint.type is JointType.P else np.eye(4)


def _own_tail(tree: Robot, tip, start: np.ndarray, turned: bool) -> list[str]:
    """The names of the fixed links ``<x>.tip`` (and ``<x>.tip_turn`` when ``turned``)
    that :func:`_pruned` made and cbkit's URDF export wrote, when the tree has them where
    the tail to the tip starts (``<x>.tip`` on the tip's C-B link at ``start``, the last
    path joint's frame after its motion): a chain re-imported from cbkit's own export
    then names its tip links as the exported robot did, not ``<tip>.tip1``; ``[]``
    otherwise."""
    names = {f.name for f in tree.frames if f.link == tip.link}
    for f in tree.frames:
        if f.link == tip.link and f.name.endswith(".tip") and np.allclose(f.matrix, start, rtol=0.0, atol=1e-12):
            if not turned:
                return [f.name]
            if f.name + "_turn" in names:
                return [f.name, f.name + "_turn"]
    return []


def _pruned(tree: Robot, chain: UrdfChain) -> Robot:
    """The chain from ``chain.base`` to ``chain.tip`` cut out of the tree importer's
    robot: the C-B links on the path from the base to the link carrying the tip link
    are the tree's, parameters and names unchanged; every other link is frozen with its
    joints at zero and rides, with its mass and its named frames, on the path link it
    hangs from (or on the base, where it carries no part of the dynamics); fixed links
    ``<tip>.tip`` (and ``<tip>.tip_turn``, a rotation about z) then make the last C-B
    frame the tip link's frame."""
    from dataclasses import replace

    label = chain.label
    by_name = {f.name: f for f in tree.frames}
    tip = by_name[chain.tip]
    if tip.link == BASE:
        raise URDFImportError(f"{label}: no movable joint between {chain.base!r} and {chain.tip!r}")
    path = tree.ancestors[tip.link]
    new = {old: k for k, old in enumerate(path)}
    new[BASE] = BASE
    parents = tree.parents
    coms = com_in_body_of(tree)
    anchor: dict[int, int] = {}  # a frozen link -> the path link (or BASE) it rides on
    U: dict[int, np.ndarray] = {}  # its body frame in that link's body frame (the base frame for BASE)
    for k in range(tree.n):
        if k in new:
            continue
        p = parents[k]
        if p in new:
            anchor[k], start = p, (np.eye(4) if p == BASE else after_motion(tree.joints[p]))
        else:
            anchor[k], start = anchor[p], U[p] @ after_motion(tree.joints[p])
        U[k] = start @ _frozen_motion(tree.joints[k])
    riders: dict[int, list[int]] = {}
    for k, a in anchor.items():
        riders.setdefault(a, []).append(k)
    joints, links = [], []
    for i in path:
        j = tree.joints[i]
        mimic = j.mimic
        if mimic is not None:
            if mimic.leader not in new:
                raise URDFImportError(f"{label}: joint {j.name!r} mimics {tree.joints[mimic.leader].name!r}, which is "
                                      f"not on the chain from {chain.base!r} to {chain.tip!r}")
            mimic = replace(mimic, leader=new[mimic.leader])
        joints.append(replace(j, parent=None, mimic=mimic))
        link = tree.links[i]
        moved = [k for k in riders.get(i, []) if tree.links[k].mass > 0 or any(tree.links[k].inertia)]
        if moved:  # the frozen links' inertials join this link's, about the common centre of mass
            items = [(link.mass, coms[i], link.inertia_matrix)]
            for k in moved:
                R, p = U[k][:3, :3], U[k][:3, 3]
                items.append((tree.links[k].mass, R @ coms[k] + p, R @ tree.links[k].inertia_matrix @ R.T))
            link = _combined(items, f"{label}: link {tree.link_names[i]!r}", link.name)
        links.append(link)
    frames = []
    for f in tree.frames:
        if f.link in new:
            frames.append(replace(f, link=new[f.link]))
        else:
            frames.append(replace(f, link=new[anchor[f.link]], pose=U[f.link] @ f.matrix))
    tail = np.linalg.inv(after_motion(tree.joints[path[-1]])) @ tip.matrix  # the last tip frame -> the tip link
    if not _is_identity(tail):
        (theta, h, r, alpha, beta), gamma = shape_parameters(tail)
        own = _own_tail(tree, tip, after_motion(tree.joints[path[-1]]), abs(gamma) > 0.0)
        if own:  # cbkit's own export re-imported: its tip links keep their names (and are links again, not frames)
            frames = [f for f in frames if f.name not in own]
        taken = {nm for nm in tree.link_names} | {f.name for f in tree.frames} | set(tree.joint_names)
        unique = lambda base: next(n for n in (base + ("" if k == 0 else str(k)) for k in range(len(taken) + 1))  # noqa: E731
                                   if n not in taken)
        names = [own[0] if own else unique(f"{chain.tip}.tip")]
        joints.append(Joint(JointType.F, theta=theta, h=h, r=r, alpha=alpha, beta=beta, name=names[0]))
        links.append(Link(mass=0.0, mu=None, com=(0.0, 0.0, 0.0), name=names[0]))
        if abs(gamma) > 0.0:
            taken.add(names[0])
            turn = own[1] if own else unique(f"{chain.tip}.tip_turn")
            joints.append(Joint(JointType.F, theta=gamma, name=turn))
            links.append(Link(mass=0.0, mu=None, com=(0.0, 0.0, 0.0), name=turn))
    try:
        return Robot(name=tree.name, source=f"imported from {label}, {chain.base} to {chain.tip}",
                     joints=tuple(joints), links=tuple(links), gravity=tree.gravity, payload=0.0, frames=tuple(frames))
    except CBKitError as exc:
        raise URDFImportError(f"{label}: {exc}") from None
