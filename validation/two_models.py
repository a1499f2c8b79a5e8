"""``cbkit compare A B``: two descriptions of one robot, compared by their physics.

A and B are any two models :func:`cbkit.converters.models.load_model` reads (a URDF, a
C-B robot file or bundled name, and every format it learns: MJCF, SDF). Both are read
into C-B; their joint variables are matched by name (a user's map renames A's to B's
where they differ), and where names leave joints on both sides, by structure when every
one of them pairs up (the same type and axis through the same line or place at the zero
pose, hanging from matched joints: :func:`match_by_structure`; said in the note); a
file's body of several joints (two MJCF slides) is one body whatever their order; then

* the **dynamics** are compared on seeded states (uniform within A's limits, rates and
  accelerations in [-2, 2], and the zero pose at rest), B given A's state through the
  matched variables (a variable only one side has is held at its reference, at rest):
  tau, the mass matrix M and the gravity torques g on the matched variables, and the
  pose of every link or named frame both sides name. Errors are the validation metric
  (:func:`cbkit.validation.suite.scaled_error`, against the smaller robot's floors) and a
  quantity agrees when :func:`cbkit.validation.tolerances.within` its tolerance;
* the **differences are located**, as ``cbkit diff`` does, but in terms that do not
  depend on how each format splits a robot into frames: each rigid body (the links a
  matched joint moves, with everything fixed to them) is compared by its mass, centre
  of mass and inertia in its own link frame; each matched joint by the pose of its child
  link frame in its parent's at the zero pose (the joint frame), its axis in the child
  frame, its type and its limits; and the gravity. A difference names the link or joint
  and the parameter, with both values.

Known rewrites of a format that change none of the compared quantities are
**normalisations**, named and not counted as differences: a fixed (static) body fused
into the body it hangs from or into the world (MuJoCo's ``fusestatic``), an inertia
written in another frame (diagonalised with a rotation: MuJoCo's ``diaginertia`` and
``quat``). A rewrite that does change them is a difference whose detail says which
rewrite it looks like (an inertia that broke the triangle inequality and was balanced,
MuJoCo's ``balanceinertia``; a fixed body dropped with its mass).

Verdict: :data:`~cbkit.validation.compare.AGREE` (exit 0) only when both sides loaded,
their joints matched, every compared quantity is within its tolerance and no parameter
differs; :data:`~cbkit.validation.compare.DISAGREE` (exit 1) otherwise;
:data:`~cbkit.validation.compare.NOT_COMPARED` (exit 2) when a side could not be read or
the two have no joint variable in common.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cbkit.errors import CBKitError, InputError
from cbkit.kinematics import forward_kinematics, frame_pose_of, resolve_frame
from cbkit.model import JointType, Robot
from cbkit.randomize import random_states
from cbkit.rigid_body import all_terms

from .compare import AGREE, DISAGREE, NOT_COMPARED, VERDICT_EXIT
from .diff import _same, _units
from .suite import robot_floors, scaled_error
from .tolerances import tolerance, within

__all__ = ["Difference", "TwoModels", "compare_models", "compare_loaded", "two_models_markdown", "read_map",
           "write_two_models"]

SIDES = ("A", "B")

#: the compared quantities: (label, tolerance key)
QUANTITIES = (("tau", "tau"), ("M", "mass_matrix"), ("g", "gravity"), ("poses", "frames"))

#: principal moments may break the triangle inequality by this much (relative to their sum)
_TRIANGLE_SLACK = 1e-9

_ROOT = "<root>"

#: a parameter that differs by at most this, relative to its magnitude, is labelled a
#: rounding (5 significant digits agree: a file printed with 6, as ``mj_saveLastXML``
#: writes); still a difference: the verdict is the tolerances'
ROUNDING = 1e-5


def _rel(x, y, unit: float = 0.0) -> float:
    """``max |x - y| / max(unit, max |x|, max |y|)``: a difference relative to the value's
    own size (inf when not finite, or both zero)."""
    x, y = np.atleast_1d(np.asarray(x, float)), np.atleast_1d(np.asarray(y, float))
    with np.errstate(all="ignore"):
        d = float(np.abs(x - y).max())
        r = d / max(unit, float(np.abs(x).max()), float(np.abs(y).max())) if d else d
    return r if np.isfinite(r) else math.inf


@dataclass(frozen=True)
class Difference:
    """One parameter that differs between A and B (or a normalisation: a rewrite that
    changes nothing compared).

    Attributes
    ----------
    where : str
        The link or joint (A's name; ``A / B`` where the names differ).
    parameter : str
        ``mass``, ``centre of mass``, ``inertia``, ``joint frame``, ``axis``, ``type``,
        ``limits``, ``joint``, ``fixed body``, ``gravity``.
    a, b : str
        The two values as printed (SI; limits in degrees, or m for a prismatic joint).
    detail : str
        What it looks like (which format rewrite), where known.
    normalisation : bool
        A named rewrite of one format that changes no compared quantity: not a difference.
    """

    where: str
    parameter: str
    a: str
    b: str
    detail: str = ""
    normalisation: bool = False
    size: float = math.inf

    @property
    def rounding(self) -> bool:
        """The two values agree to :data:`ROUNDING` relative to their own magnitude (the
        largest entry of the vector or tensor): what a file written with fewer
        significant digits does (MuJoCo's ``mj_saveLastXML`` writes 6)."""
        return bool(within(self.size, ROUNDING))


@dataclass(frozen=True)
class TwoModels:
    """What ``cbkit compare A B`` found.

    Attributes
    ----------
    labels : tuple of str
        How A and B were named.
    refused : dict
        ``{"A" or "B": one-line reason}``: the sides that could not be read.
    pairs : tuple of (str, str)
        Matched variables, A's name and B's.
    unmatched : tuple of (tuple of str, tuple of str)
        A's variables B has no counterpart of, and B's A has none of.
    errors : dict
        ``{quantity: (largest error, tolerance, worst state, where)}`` (``where``: the
        variable, entry of M or link of the worst error).
    differences : tuple of Difference
    normalisations : tuple of Difference
    states : int
        Compared states.
    note : str
        Why nothing was compared, or what was held.
    links : int
        Links and frames whose poses were compared (those both name).
    structural : tuple of (str, str)
        The pairs of ``pairs`` matched by structure, not by name (:func:`match_by_structure`).
    """

    labels: tuple
    refused: dict = field(default_factory=dict)
    pairs: tuple = ()
    unmatched: tuple = ((), ())
    errors: dict = field(default_factory=dict)
    differences: tuple = ()
    normalisations: tuple = ()
    states: int = 0
    note: str = ""
    links: int = 0
    structural: tuple = ()

    @property
    def beyond(self) -> list[str]:
        """The quantities beyond tolerance (a non-finite error included)."""
        return [q for q, (err, tol, _, _) in self.errors.items() if not within(err, tol)]

    @property
    def verdict(self) -> str:
        """NOT_COMPARED when a side was not read or no variable matched; else DISAGREE
        when a quantity is beyond tolerance, a parameter differs or a joint is on one
        side only; else AGREE."""
        if self.refused or not self.pairs or not self.errors:
            return NOT_COMPARED
        if self.beyond or self.differences or any(self.unmatched):
            return DISAGREE
        return AGREE

    @property
    def exit_code(self) -> int:
        """0 agree, 1 disagree, 2 not compared."""
        return VERDICT_EXIT[self.verdict]

    @property
    def unexplained(self) -> list[str]:
        """Quantities beyond tolerance with no parameter difference found to explain them."""
        return self.beyond if not self.differences and not any(self.unmatched) else []


# -- matching -----------------------------------------------------------------------------------------------------

def read_map(values) -> dict[str, str]:
    """``--map`` values as ``{A's name: B's name}``: each value ``a=b``, or a file of such
    lines (``#`` starts a comment; blank lines ignored). A name mapped twice, an empty
    name or a line without ``=`` is an :class:`InputError` naming it (and the file's line)."""
    out: dict[str, str] = {}

    def add(text: str, where: str) -> None:
        if "=" not in text:
            raise InputError(f"--map {where}{text!r}: give A's joint=B's joint (or a file of such lines)")
        a, b = (s.strip() for s in text.split("=", 1))
        if not a or not b:
            raise InputError(f"--map {where}{text!r}: an empty joint name")
        if a in out and out[a] != b:
            raise InputError(f"--map {where}{a!r} is mapped twice ({out[a]!r} and {b!r})")
        out[a] = b

    for value in values or ():
        value = str(value)
        if "=" in value:
            add(value, "")
            continue
        path = Path(value)
        if not path.is_file():
            raise InputError(f"--map {value!r}: neither a=b nor a file")
        from cbkit.files import read_regular_file

        try:
            text = read_regular_file(path).decode("utf-8")
        except (OSError, UnicodeDecodeError, CBKitError) as exc:
            raise InputError(f"--map {value}: cannot read it ({exc})") from None
        for n, line in enumerate(text.splitlines(), start=1):
            line = line.split("#", 1)[0].strip()
            if line:
                add(line, f"{value}, line {n}: ")
    return out


def _joint_key(robot: Robot, name: str) -> str | None:
    """The variable a user's name means: a variable name, or the name of a joint with one
    variable."""
    if name in robot.variable_names:
        return name
    for i, j in enumerate(robot.joints):
        if j.name == name and j.mimic is None and j.type.nvars == 1 and j.type is not JointType.X:
            return robot.variable_names[robot.joint_of_variable.index(i)]
    return None


def _unknown(side: str, label: str, robot: Robot, name: str) -> InputError:
    names = _joint_variables(robot)
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(map(repr, close))}?" if close else f" (its joints: {', '.join(names[:12])}" + (
        ", ..." if len(names) > 12 else "") + ")"
    return InputError(f"--map: {side} ({label}) has no joint {name!r}{hint}")


def _joint_variables(robot: Robot) -> list[str]:
    """The variables matched by name (a floating root's seven are matched as one block)."""
    return list(robot.variable_names[7 if robot.floating else 0:])


def match_variables(a: Robot, b: Robot, mapping=None, labels=("A", "B")) -> tuple[list, list, list]:
    """``(pairs, only_a, only_b)``: A's variables with B's by name, ``mapping`` renaming
    A's names to B's first. A map naming a joint a side does not have is an InputError
    naming the side and the closest names."""
    mapping = dict(mapping or {})
    rename: dict[str, str] = {}
    for x, y in mapping.items():
        ka, kb = _joint_key(a, x), _joint_key(b, y)
        if ka is None:
            raise _unknown("A", labels[0], a, x)
        if kb is None:
            raise _unknown("B", labels[1], b, y)
        if kb in rename.values():
            raise InputError(f"--map: B's joint {y!r} is the target of two of A's")
        rename[ka] = kb
    names_b = _joint_variables(b)
    taken = set(rename.values())
    pairs = []
    for v in _joint_variables(a):
        w = rename.get(v, v if v not in taken else None)
        if w is not None and w in names_b:
            pairs.append((v, w))
    matched_b = {w for _, w in pairs}
    only_a = [v for v in _joint_variables(a) if v not in {p for p, _ in pairs}]
    only_b = [w for w in names_b if w not in matched_b]
    return pairs, only_a, only_b


def _placements(robot: Robot, names) -> dict[str, tuple]:
    """Each one-variable R or P joint's ``(revolute, axis, moment or point)`` at the zero
    pose in the world: an R joint's line as its direction and moment (the same for every
    point of the line), a P joint's direction and its frame's origin (two slides of one
    body along one direction are told apart by where they are)."""
    k = forward_kinematics(robot, _zero(robot))
    out = {}
    for v in names:
        i = robot.joint_of_variable[robot.variable_names.index(v)]
        joint = robot.joints[i]
        if joint.type not in (JointType.R, JointType.P) or joint.mimic is not None:
            continue
        z, p = k.frames[i, :3, 2], k.frames[i, :3, 3]
        revolute = joint.type is JointType.R
        out[v] = (revolute, z, np.cross(p, z) if revolute else p)
    return out


def match_by_structure(a: Robot, b: Robot, only_a, only_b, pairs=()) -> list[tuple[str, str]]:
    """The variables names left unmatched, paired where the joints are the same motion of
    the same place in the tree: the same type (R or P), the same axis, through the same
    line (R) or at the same place (P) at the zero pose, in the world, and hanging from
    joints already matched (by name, ``pairs``, or by this rule: a tree walked from the
    base). A joint with no such partner, or more than one, stays unmatched
    (:func:`compare_loaded` takes these pairs only where every joint left pairs up: the
    same tree named otherwise, not two robots that share a first joint). Two
    descriptions of one robot whose joints are named otherwise (pybullet_data's and
    Gymnasium's pusher: ``shoulder_pan_joint`` and ``r_shoulder_pan_joint``, the object's
    ``object_x, object_y`` and ``obj_slidey, obj_slidex`` in the other order) are
    compared, saying so; the dynamics then decide."""
    if not only_a or not only_b:
        return []
    L = _units(a, b)["length"]
    pa, pb = _placements(a, only_a), _placements(b, only_b)

    def uppers(robot: Robot) -> dict:  # each variable: the joints of the file's body its body hangs from
        bodies = _bodies(robot)  # a file's body of several joints is one body (_stacked), in any order
        of = {k: body for body in bodies.values() for k in body.group}
        out = {}
        for k, body in of.items():
            parent = bodies.get(_parent_key(robot, body)) if body.joint >= 0 else None
            out[k] = frozenset(parent.group) if parent is not None and parent.joint >= 0 else frozenset({""})
        return out

    ua, ub = uppers(a), uppers(b)

    def same(x, y) -> bool:
        return x[0] == y[0] and _same(x[1], y[1], 1.0) and _same(x[2], y[2], L)

    known = {"": "", _ROOT: _ROOT, **dict(pairs)}
    out: list = []
    found = True
    while found:
        found = False
        for v, x in pa.items():
            if v in known or not all(u in known for u in ua.get(v, {None})):
                continue
            up = frozenset(known[u] for u in ua[v])
            hits = [w for w, y in pb.items() if w not in known.values() and ub.get(w) == up and same(x, y)]
            rivals = [u for u, z in pa.items() if u not in known and ua.get(u) == ua[v]
                      and len(hits) == 1 and same(z, pb[hits[0]])]
            if len(hits) == 1 and rivals == [v]:
                known[v] = hits[0]
                out.append((v, hits[0]))
                found = True
    return out


# -- the dynamics ---------------------------------------------------------------------------------------------------

def _indices(robot: Robot, names) -> tuple[list[int], list[int]]:
    """Position and velocity indices of named variables (a floating root's block first)."""
    k0, v0 = (7, 6) if robot.floating else (0, 0)
    q = [robot.variable_names.index(n) for n in names]
    return q, [i - k0 + v0 for i in q]


def _compared_states(a: Robot, b: Robot, pairs, states: int, seed: int):
    """A's and B's arrays of the same motion: seeded states within A's limits and the zero
    pose at rest, B's matched variables given A's values, every other variable held at
    its side's reference with zero rate and acceleration."""
    q, qd, qdd = random_states(a, states, seed)
    zero = np.clip(0.0, a.limits[:, 0], a.limits[:, 1])
    if a.floating:
        zero[:7] = (0, 0, 0, 0, 0, 0, 1)
    q, qd, qdd = np.vstack([q, zero]), np.vstack([qd, 0 * qd[:1]]), np.vstack([qdd, 0 * qdd[:1]])
    qa, va = _indices(a, [x for x, _ in pairs])
    qb, vb = _indices(b, [y for _, y in pairs])
    if a.floating:
        qa, va, qb, vb = list(range(7)) + qa, list(range(6)) + va, list(range(7)) + qb, list(range(6)) + vb
    held_q = [i for i in range(a.nq) if i not in qa]
    held_v = [i for i in range(a.nv) if i not in va]
    q[:, held_q] = a.home[held_q]
    qd[:, held_v] = qdd[:, held_v] = 0.0
    Q = np.tile(b.home, (len(q), 1))
    Qd, Qdd = np.zeros((len(q), b.nv)), np.zeros((len(q), b.nv))
    Q[:, qb], Qd[:, vb], Qdd[:, vb] = q[:, qa], qd[:, va], qdd[:, va]
    return (q, qd, qdd), (Q, Qd, Qdd), va, vb


def _names(robot: Robot) -> list[str]:
    """The names of a robot's physical frames: an import's named frames (its file's links
    or bodies; the C-B links an importer adds, such as ``<joint>.origin``, are its own
    bookkeeping, not part of the description), else a C-B file's link names."""
    return [f.name for f in robot.frames] if robot.frames else list(robot.link_names)


def _poses(robot: Robot, k, names) -> np.ndarray:
    return np.stack([frame_pose_of(k, resolve_frame(robot, n)) for n in names], axis=1)  # (N, links, 4, 4)


def _dynamics(a: Robot, b: Robot, pairs, states: int, seed: int) -> tuple[dict, int, int]:
    (q, qd, qdd), (Q, Qd, Qdd), va, vb = _compared_states(a, b, pairs, states, seed)
    with np.errstate(all="ignore"):  # a non-finite answer is an infinite error, not a warning
        ta, tb = all_terms(a, q, qd, qdd), all_terms(b, Q, Qd, Qdd)
    fa, fb = robot_floors(a), robot_floors(b)
    floor = {k: min(fa[k], fb[k]) for k in fa}
    length = _units(a, b)["length"]
    vnames = list(a.velocity_names[i] for i in va)
    out = {}

    def put(label: str, tol_key: str, x, y, where):
        _, rel = scaled_error(y, x, floor[tol_key])
        worst = int(np.argmax(np.where(np.isfinite(rel), rel, np.inf)))
        out[label] = (float(rel[worst]), tolerance(tol_key), worst, where(worst))

    def column(x, y):
        def at(s):
            with np.errstate(all="ignore"):
                d = np.abs(np.asarray(y[s], float) - np.asarray(x[s], float)).ravel()
            d = np.where(np.isfinite(d), d, np.inf)
            return int(np.argmax(d)) if d.size else 0
        return at

    xa, xb = ta.tau[:, va], tb.tau[:, vb]
    put("tau", "tau", xa, xb, lambda s: vnames[column(xa, xb)(s)] if vnames else "")
    Ma, Mb = ta.mass_matrix[:, va][:, :, va], tb.mass_matrix[:, vb][:, :, vb]
    n = len(va)
    put("M", "mass_matrix", Ma, Mb, lambda s: "M[{}, {}]".format(*(vnames[i] for i in divmod(column(Ma, Mb)(s), n)))
        if n else "")
    ga, gb = ta.gravity[:, va], tb.gravity[:, vb]
    put("g", "gravity", ga, gb, lambda s: vnames[column(ga, gb)(s)] if vnames else "")
    common = [n for n in _names(a) if n in set(_names(b))]
    if common:
        with np.errstate(all="ignore"):
            Pa, Pb = _poses(a, forward_kinematics(a, q), common), _poses(b, forward_kinematics(b, Q), common)
        # rotations against 1, translations against the robots' length (a micrometre arm's too)
        rot = np.abs(Pb[..., :3, :3] - Pa[..., :3, :3]).max(axis=(-1, -2))
        with np.errstate(all="ignore"):
            tra = (np.abs(Pb[..., :3, 3] - Pa[..., :3, 3]).max(axis=-1)
                   / np.maximum(length, np.abs(Pa[..., :3, 3]).max(axis=-1)))
        per = np.maximum(rot, tra)  # (N, links); NaN stays NaN
        finite = np.isfinite(Pa).all(axis=(-1, -2)) & np.isfinite(Pb).all(axis=(-1, -2))
        per = np.where(finite & np.isfinite(per), per, np.inf)
        worst = int(np.argmax(per.max(axis=1)))
        out["poses"] = (float(per[worst].max()), tolerance("frames"), worst, common[int(np.argmax(per[worst]))])
    return out, len(q), len(common)


# -- the parameters -------------------------------------------------------------------------------------------------

def _mover(robot: Robot, i: int) -> int:
    """The joint that moves link i: the first joint at or above it that is not fixed (-1:
    the base)."""
    while i >= 0 and robot.joints[i].type is JointType.F:
        i = robot.parents[i]
    return i


def _key(robot: Robot, j: int) -> str:
    """A moving joint's name for matching: its last variable (an S joint's phi, which moves
    its link as the URDF mechanism's second joint does), a mimic joint's own name, the
    floating root's ``<root>``; ``""`` for the base."""
    if j < 0:
        return ""
    joint = robot.joints[j]
    if joint.type is JointType.X:
        return _ROOT
    if joint.mimic is not None:
        return "mimic " + (joint.name or f"joint{j + 1}")
    return [v for v, i in zip(robot.variable_names, robot.joint_of_variable) if i == j][-1]


@dataclass
class _Body:
    """A rigid body at the zero pose: the links one joint moves, with what is fixed to them."""

    key: str
    joint: int
    links: list
    names: list
    mass: float = 0.0
    com: np.ndarray = None  # world, zero pose
    inertia: np.ndarray = None  # about com, world axes
    frame: str | None = None  # the named frame its properties are expressed in
    pose: np.ndarray = None  # that frame's world pose at zero
    group: tuple = ()  # the keys of the joints that move it, its file's body's (several: _stacked)
    top: int | None = None  # the first of those joints (its parent is the body's parent)


def _zero(robot: Robot) -> np.ndarray:
    q = np.zeros(robot.nq)
    if robot.floating:
        q[6] = 1.0
    return q


def _bodies(robot: Robot) -> dict[str, _Body]:
    """Every rigid body by :func:`_key`, with its mass properties at the zero pose."""
    k = forward_kinematics(robot, _zero(robot))
    R, c = k.link_frames[:, :3, :3], k.com_positions
    bodies: dict[str, _Body] = {}
    for i in range(-1, robot.n):
        m = _mover(robot, i) if i >= 0 else -1
        key = _key(robot, m)
        body = bodies.setdefault(key, _Body(key, m, [], []))
        if i >= 0:
            body.links.append(i)
            if not robot.frames:  # a C-B file: its links are its names
                body.names.append(robot.link_names[i])
    for f in robot.frames:
        key = _key(robot, _mover(robot, f.link) if f.link >= 0 else -1)
        if f.name not in bodies[key].names:
            bodies[key].names.append(f.name)
    for body in bodies.values():
        masses = [(robot.links[i].mass, c[i], R[i] @ robot.links[i].inertia_matrix @ R[i].T) for i in body.links]
        if robot.payload and robot.n - 1 in body.links:
            masses.append((robot.payload, k.positions[-1], np.zeros((3, 3))))
        body.mass = float(sum(m for m, _, _ in masses))
        body.com = (sum(m * x for m, x, _ in masses) / body.mass) if body.mass > 0 else np.zeros(3)
        body.inertia = np.zeros((3, 3))
        for m, x, I in masses:
            d = x - body.com
            body.inertia = body.inertia + I + m * (d @ d * np.eye(3) - np.outer(d, d))
        body.group = (body.key,)
    return _stacked(robot, bodies)


def _parent_key(robot: Robot, body: _Body) -> str:
    """The key of the body ``body`` hangs from (``""``: the base)."""
    j = body.top if body.top is not None else body.joint
    p = robot.parents[j] if j >= 0 else -1
    return _key(robot, _mover(robot, p)) if p >= 0 else ""


def _stacked(robot: Robot, bodies: dict) -> dict:
    """One body for a file's body with several joints: an importer writes MJCF's
    ``<body>`` with two slides as two C-B joints and a link between them that has no mass
    and no name of the file's; that link is merged into the body that hangs from it, which
    then moves with both joints (its ``group``). Two files that list one body's joints in
    another order (Gymnasium's pusher ``obj_slidey, obj_slidex``, pybullet_data's
    ``object_x, object_y``) then have the same bodies."""
    merged = True
    while merged:
        merged = False
        for key, body in bodies.items():
            if body.joint < 0 or key == _ROOT or key.startswith("mimic ") or body.names or body.mass != 0:
                continue
            kids = [k for k, c in bodies.items() if k != key and c.joint >= 0 and _parent_key(robot, c) == key]
            if len(kids) != 1:
                continue
            child = bodies[kids[0]]
            child.links = body.links + child.links
            child.group = body.group + child.group
            child.top = body.top if body.top is not None else body.joint
            del bodies[key]
            merged = True
            break
    return bodies


def _triangle_broken(I: np.ndarray) -> bool:
    p = np.linalg.eigvalsh(0.5 * (I + I.T))
    return bool(p.sum() > 0 and (p[0] + p[1] - p[2]) < -_TRIANGLE_SLACK * p.sum())


def _v(x, unit: float = 1.0) -> str:
    """Nine significant digits (a rounding at the sixth shows); zero below 1e-12 of ``unit``."""
    x = np.atleast_1d(np.asarray(x, float))
    s = ", ".join(f"{v:.9g}" if abs(v) > 1e-12 * unit else "0" for v in x)
    return s if x.size == 1 else f"[{s}]"


def _limits_text(robot: Robot, j: int, k: int) -> str:
    joint = robot.joints[j]
    lim = joint.variable_limits
    if not lim:
        return "-"
    lo, hi = lim[k]
    angle = joint.type is not JointType.P
    return f"[{math.degrees(lo):.9g}, {math.degrees(hi):.9g}] deg" if angle else f"[{lo:.9g}, {hi:.9g}] m"


def _parameters(a: Robot, b: Robot, pairs, only_a, only_b, labels) -> tuple[list, list]:
    """The differences and the normalisations, located to links and joints."""
    units = _units(a, b)
    L, M = units["length"], units["mass"]
    diffs: list[Difference] = []
    norms: list[Difference] = []
    rename = dict(pairs)
    for v in only_a:
        diffs.append(Difference(v, "joint", "present", "absent", f"B ({labels[1]}) has no joint matched to it "
                                "(match it with --map A=B if B names it otherwise)"))
    for w in only_b:
        diffs.append(Difference(w, "joint", "absent", "present", f"A ({labels[0]}) has no joint matched to it"))
    if not _same(a.gravity, b.gravity, 1.0):
        diffs.append(Difference("robot", "gravity", f"{a.gravity:g} m/s^2", f"{b.gravity:g} m/s^2",
                                size=_rel(a.gravity, b.gravity)))
    ba, bb = _bodies(a), _bodies(b)
    names_a, names_b = set(_names(a)), set(_names(b))
    fused: dict = {"A": [], "B": []}  # (name, body) fixed on one side's body that the other does not name
    elsewhere: set = set()  # frames one side places elsewhere on the same body
    relations: list = []  # (child frame, parent frame, A's and B's child in parent, index of its joint-frame line)

    def to_b(key: str) -> str | None:
        if key in ("", _ROOT):
            return key if key in bb else None
        if key.startswith("mimic "):
            return key if key in bb else None
        if len(ba[key].group) > 1:  # a body of several joints: B's body moved by the same joints, in any order
            want = {rename.get(v) for v in ba[key].group}
            for kb, y in bb.items():
                if set(y.group) == want:
                    return kb
        return rename.get(key)

    def label(body: _Body, robot: Robot) -> str:
        if body.joint < 0:
            return "the base"
        return robot.links[body.joint].name or robot.link_names[body.joint]

    # each rigid body: mass, centre of mass and inertia in a frame both name (its own link frame)
    for key, x in ba.items():
        kb = to_b(key)
        y = bb.get(kb) if kb is not None else None
        if y is None:
            if key and x.mass > 0 and key not in rename and not key.startswith(_ROOT):
                pass  # its joint is unmatched: said above
            continue
        where = label(x, a) if label(x, a) == label(y, b) else f"{label(x, a)} / {label(y, b)}"
        missing_b = [n for n in x.names if n not in names_b]
        missing_a = [n for n in y.names if n not in names_a]
        if x.joint < 0 and not (a.floating or b.floating):  # fixed to the world: moves nothing compared
            fused["B"] += [(n, "the world") for n in missing_b]
            fused["A"] += [(n, "the world") for n in missing_a]
            continue
        common = [n for n in x.names if n in y.names]
        frame = label(x, a) if label(x, a) in common else (common[0] if common else None)
        Ta = _frame_at_zero(a, frame) if frame else np.eye(4)
        Tb = _frame_at_zero(b, frame) if frame else np.eye(4)
        Ra, Rb = Ta[:3, :3], Tb[:3, :3]
        ca, cb = Ra.T @ (x.com - Ta[:3, 3]), Rb.T @ (y.com - Tb[:3, 3])
        Ia, Ib = Ra.T @ x.inertia @ Ra, Rb.T @ y.inertia @ Rb
        within_frame = f" (in {frame}'s frame)" if frame else " (world frame, zero pose)"
        changed = []
        in_frame = _same(ca, cb, L) and _same(Ia, Ib, M * L * L)
        if frame and not in_frame and _same(x.mass, y.mass, M) and _same(x.com, y.com, L) and _same(
                x.inertia, y.inertia, M * L * L):  # the same body in the world: its frame is what moved
            elsewhere.add(frame)
            moved = np.linalg.norm(Tb[:3, 3] - Ta[:3, 3])
            turn = math.degrees(math.acos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)))
            diffs.append(Difference(frame, "frame", "xyz " + _v(Ta[:3, 3], L), "xyz " + _v(Tb[:3, 3], L),
                                    f"B's frame named {frame} is elsewhere on the same body (moved by {moved:.3g} m, "
                                    f"turned by {turn:.3g} deg at the zero pose; the body's mass properties agree in "
                                    "the world): a pose asked of that name differs",
                                    size=max(_rel(Ta[:3, 3], Tb[:3, 3]), _rel(Ra, Rb))))
            ca, cb, Ia, Ib = x.com, y.com, x.inertia, y.inertia  # compared in the world instead
            within_frame = " (world frame, zero pose)"
        if not _same(x.mass, y.mass, M):
            changed.append(Difference(where, "mass", f"{x.mass:.9g} kg", f"{y.mass:.9g} kg",
                                      f"{(y.mass - x.mass) / max(x.mass, 1e-300):+.3%}" if x.mass > 0 else "",
                                      size=_rel(x.mass, y.mass)))
        if (x.mass > 0 or y.mass > 0) and not _same(ca, cb, L):
            changed.append(Difference(where, "centre of mass", _v(ca, L) + " m", _v(cb, L) + " m",
                                      f"moved by {np.linalg.norm(cb - ca):.3g} m{within_frame}", size=_rel(ca, cb)))
        if not _same(Ia, Ib, M * L * L):
            detail = within_frame.strip(" ()")
            if _triangle_broken(Ia) != _triangle_broken(Ib):
                broken = "A" if _triangle_broken(Ia) else "B"
                detail = (f"{broken}'s principal moments break the triangle inequality and the other's do not: "
                          "balanced by a format's compiler (MuJoCo's balanceinertia), which changes the dynamics")
            changed.append(Difference(where, "inertia", _v(_six(Ia), M * L * L) + " kg m^2",
                                      _v(_six(Ib), M * L * L) + " kg m^2", detail, size=_rel(Ia, Ib)))
        if any(not d.rounding for d in changed) and (missing_b or missing_a):
            text = "; ".join(f"{side} has no link {', '.join(ms)} (fixed on this body in {other})"
                             for side, other, ms in (("B", "A", missing_b), ("A", "B", missing_a)) if ms)
            changed.append(Difference(where, "fixed body", ", ".join(missing_b) or "-", ", ".join(missing_a) or "-",
                                      text + ": a candidate cause (dropped with its mass, or fused with other "
                                      "mass properties), beside this body's own differences"))
        else:
            fused["B"] += [(n, where) for n in missing_b]
            fused["A"] += [(n, where) for n in missing_a]
        diffs += changed

    for side, other in (("B", "A"), ("A", "B")):
        if fused[side]:
            on: dict = {}
            for n, body in fused[side]:
                on.setdefault(body, []).append(n)
            text = "; ".join(f"{', '.join(ns)} on {body}" for body, ns in on.items())
            norms.append(Difference(f"{len(fused[side])} link(s) of {other}", "fixed body", "named", "absent",
                                    f"{side} has no link or frame of these names, fixed in {other} on bodies whose "
                                    f"mass properties agree (fused into them, as MuJoCo's fusestatic does, or "
                                    f"frames only {other} names): {text}", True))

    # each matched joint: type, axis, frame, limits
    ka, kb = forward_kinematics(a, _zero(a)), forward_kinematics(b, _zero(b))
    for v, w in pairs:
        ia, ib = a.joint_of_variable[a.variable_names.index(v)], b.joint_of_variable[b.variable_names.index(w)]
        ja, jb = a.joints[ia], b.joints[ib]
        where = v if v == w else f"{v} / {w}"
        ra, rb = a.is_revolute_variable[a.variable_names.index(v)], b.is_revolute_variable[b.variable_names.index(w)]
        if ra != rb:
            diffs.append(Difference(where, "type", "revolute" if ra else "prismatic", "revolute" if rb else "prismatic"))
            continue
        xa, xb = ba.get(_key(a, ia)), bb.get(_key(b, ib))
        frame = None
        if xa is not None and xb is not None:
            common = [n for n in xa.names if n in xb.names]
            own = a.links[ia].name
            frame = own if own in common else (common[0] if common else None)
        if ja.type is not JointType.S and jb.type is not JointType.S:
            za, zb = ka.frames[ia, :3, 2], kb.frames[ib, :3, 2]
            in_world = _same(za, zb, 1.0)
            if frame:  # the axis in the child link's frame (fixed in it for R and P)
                za, zb = _frame_at_zero(a, frame)[:3, :3].T @ za, _frame_at_zero(b, frame)[:3, :3].T @ zb
            # an axis that differs in the child's frame and in the world (at the zero pose): the axis itself, not
            # a joint above that turns it, nor the child's frame placed elsewhere
            if not _same(za, zb, 1.0) and not in_world:
                flip = float(np.dot(za, zb)) < -1 + 1e-9
                diffs.append(Difference(where, "axis", _v(za), _v(zb), "flipped: the same line, the opposite "
                                        "sense (q and tau change sign)" if flip else
                                        f"turned by {math.degrees(math.acos(np.clip(np.dot(za, zb), -1, 1))):.4g} deg"
                                        + (f" (in {frame}'s frame)" if frame else " (world, zero pose)"),
                                        size=_rel(za, zb)))
        # the joint frame: the child link frame in the parent body's frame at the zero pose
        if frame and xa is not None and xb is not None:
            pa_, pb_ = _parent_frame(a, ba, xa), _parent_frame(b, bb, xb)
            if pa_ is not None and pb_ is not None and pa_[0] == pb_[0] and not {frame, pa_[0]} & elsewhere:
                Ta = np.linalg.solve(pa_[1], _frame_at_zero(a, frame))
                Tb = np.linalg.solve(pb_[1], _frame_at_zero(b, frame))
                relations.append((frame, pa_[0], Ta, Tb, len(diffs)))
                if not (_same(Ta[:3, 3], Tb[:3, 3], L) and _same(Ta[:3, :3], Tb[:3, :3], 1.0)):
                    moved = np.linalg.norm(Tb[:3, 3] - Ta[:3, 3])
                    turn = math.degrees(math.acos(np.clip((np.trace(Ta[:3, :3].T @ Tb[:3, :3]) - 1) / 2, -1, 1)))
                    diffs.append(Difference(where, "joint frame", "xyz " + _v(Ta[:3, 3], L), "xyz " + _v(Tb[:3, 3], L),
                                            f"{frame} in {pa_[0]} at the zero pose: moved by {moved:.3g} m, "
                                            f"turned by {turn:.3g} deg",
                                            size=max(_rel(Ta[:3, 3], Tb[:3, 3]), _rel(Ta[:3, :3], Tb[:3, :3]))))
        k = _variable_of_joint(a, v)
        kk = _variable_of_joint(b, w)
        la, lb = ja.variable_limits, jb.variable_limits
        if la and lb and not _same(np.asarray(la[k]), np.asarray(lb[kk]), 1.0 if ra else L):
            empty = [side for side, lim in (("A", la[k]), ("B", lb[kk])) if lim[0] == lim[1]]
            detail = (f"{empty[0]}'s range is a single value (lower = upper), the other's is not: read as no limits "
                      "by a format (MuJoCo's URDF import)" if len(empty) == 1 else "")
            diffs.append(Difference(where, "limits", _limits_text(a, ia, k), _limits_text(b, ib, kk), detail,
                                    size=_rel(la[k], lb[kk])))
    return _frames_elsewhere(diffs, relations, L), norms


def _frames_elsewhere(diffs: list, relations: list, L: float) -> list:
    """A link frame placed elsewhere on its body: its own joint frame differs by D and every
    joint frame below it by D^-1 (its children are where they were), so one ``frame``
    line replaces those joint frames. ``relations``: (child, parent, A's and B's child in
    parent at the zero pose, where its joint-frame line would be)."""
    drop, extra = set(), []

    def same(X, Y) -> bool:
        return _same(X[:3, 3], Y[:3, 3], L) and _same(X[:3, :3], Y[:3, :3], 1.0)

    for child, parent, Ta, Tb, at in relations:
        if same(Ta, Tb):
            continue
        D = np.linalg.solve(Ta, Tb)  # B's frame in A's
        kids = [r for r in relations if r[1] == child]
        if kids and all(same(ka, D @ kb) for _, _, ka, kb, _ in kids):
            drop |= {at} | {k[4] for k in kids if not same(k[2], k[3])}
            turn = math.degrees(math.acos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1, 1)))
            extra.append(Difference(child, "frame", "xyz " + _v(Ta[:3, 3], L), "xyz " + _v(Tb[:3, 3], L),
                                    f"B's frame named {child} is elsewhere on the same body (moved by "
                                    f"{np.linalg.norm(D[:3, 3]):.3g} m, turned by {turn:.3g} deg; the joints below it "
                                    "are where they were): a pose asked of that name differs",
                                    size=max(_rel(Ta[:3, 3], Tb[:3, 3]), _rel(Ta[:3, :3], Tb[:3, :3]))))
    return [d for i, d in enumerate(diffs) if i not in drop] + extra


def _variable_of_joint(robot: Robot, name: str) -> int:
    """Which of its joint's variables ``name`` is (an S joint's phi: 1)."""
    i = robot.variable_names.index(name)
    return sum(1 for x in robot.joint_of_variable[:i] if x == robot.joint_of_variable[i])


def _six(I: np.ndarray) -> np.ndarray:
    """A tensor as [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] with products of inertia (the robot files')."""
    return np.array([I[0, 0], I[1, 1], I[2, 2], -I[0, 1], -I[1, 2], -I[0, 2]])


def _frame_at_zero(robot: Robot, name: str) -> np.ndarray:
    k = forward_kinematics(robot, _zero(robot))
    return np.asarray(frame_pose_of(k, resolve_frame(robot, name)), float)


def _parent_frame(robot: Robot, bodies: dict, body: _Body) -> tuple[str, np.ndarray] | None:
    """The frame of the body a joint's body hangs from: ``(its name, world pose at zero)``;
    the world for the base."""
    if body.joint < 0:
        return None
    parent_key = _parent_key(robot, body)
    if parent_key == "":
        return ("the world", np.eye(4))
    parent = bodies.get(parent_key)
    if parent is None:
        return None
    own = robot.links[parent.joint].name
    name = own if own in parent.names else (parent.names[0] if parent.names else None)
    return (name, _frame_at_zero(robot, name)) if name else None


# -- the whole comparison -------------------------------------------------------------------------------------------

def _load(spec, base, tip, gravity, floating):
    from cbkit.converters.models import load_model

    options = {}
    if Path(str(spec)).suffix.lower() in (".xml", ".sdf"):  # an MJCF or SDFormat model floats where its file says
        floating = False
    if base is not None or tip is not None or floating:
        options = dict(base_link=base, tip_link=tip, floating=floating)
    return load_model(spec, gravity=gravity, **options)


def compare_models(a, b, mapping=None, states: int = 200, seed: int = 0, gravity: float = 9.81,
                   base_link: str | None = None, tip_link: str | None = None, floating: bool = False) -> TwoModels:
    """Read A and B (anything :func:`cbkit.converters.models.load_model` reads) and
    compare them (:func:`compare_loaded`). A side that cannot be read is ``refused`` with
    the reason (verdict not compared); a ``mapping`` naming a joint a side lacks raises
    :class:`InputError`."""
    labels = (str(a), str(b))
    refused, robots = {}, []
    for side, spec in zip(SIDES, (a, b)):
        try:
            robots.append(_load(spec, base_link, tip_link, gravity, floating))
        except CBKitError as exc:
            refused[side] = exc.one_line()
            robots.append(None)
    if refused:
        return TwoModels(labels, refused, note="; ".join(f"{s} ({labels[SIDES.index(s)]}) could not be read: {w}"
                                                         for s, w in refused.items()))
    return compare_loaded(robots[0], robots[1], mapping, states, seed, labels)


def compare_loaded(a: Robot, b: Robot, mapping=None, states: int = 200, seed: int = 0, labels=("A", "B")) -> TwoModels:
    """Two C-B robots compared: joints matched by name (``mapping``: A's name to B's),
    dynamics on seeded states, differences located (module docstring)."""
    if isinstance(states, bool) or not isinstance(states, (int, np.integer)) or states < 1:
        raise InputError(f"states must be a positive integer, got {states!r}")
    labels = tuple(labels)
    if a.floating != b.floating:
        return TwoModels(labels, note=f"A {'floats' if a.floating else 'has a fixed base'} and B "
                                      f"{'floats' if b.floating else 'has a fixed base'}: their motions cannot be "
                                      "compared state by state")
    from cbkit.state import check_budget

    from .compare import _work_per_state

    # before the states are drawn: each side's terms hold every frame's pose and the Jacobians' kinematics
    check_budget("--states", states, 2 * _work_per_state(max(a.nv, b.nv), max(a.n, b.n) + len(a.frames) + 2))
    pairs, only_a, only_b = match_variables(a, b, mapping, labels)
    structural = match_by_structure(a, b, only_a, only_b, pairs)
    if len(structural) != max(len(only_a), len(only_b)):  # by structure only where every joint left pairs up
        structural = []
    if structural:
        pairs = pairs + structural
        only_a = [v for v in only_a if v not in {x for x, _ in structural}]
        only_b = [w for w in only_b if w not in {y for _, y in structural}]
    if not pairs:
        show = lambda r: ", ".join(_joint_variables(r)[:8]) + (", ..." if len(_joint_variables(r)) > 8 else "")  # noqa
        return TwoModels(labels, unmatched=(tuple(only_a), tuple(only_b)),
                         note=f"no joint in common: A has {show(a) or 'none'}; B has {show(b) or 'none'} "
                              "(match them with --map A=B)")
    errors, n, links = _dynamics(a, b, pairs, states, seed)
    diffs, norms = _parameters(a, b, pairs, only_a, only_b, labels)
    notes = []
    if structural:
        notes.append(f"{len(structural)} joint(s) named otherwise matched by structure (the same type and axis, "
                     "through the same line or at the same place at the zero pose; check with --map A=B): "
                     + ", ".join(f"{x}={y}" for x, y in structural))
    if only_a or only_b:
        notes.append("the joints on one side only were held at their reference, at rest; the rest compared on the "
                     "matched joints")
    return TwoModels(labels, {}, tuple(pairs), (tuple(only_a), tuple(only_b)), errors, tuple(diffs), tuple(norms), n,
                     "; ".join(notes), links, tuple(structural))


# -- output ---------------------------------------------------------------------------------------------------------

def verdict_text(t: TwoModels) -> str:
    if t.verdict == AGREE:
        return "agree (the same robot)"
    if t.verdict == NOT_COMPARED:
        return "NOT COMPARED"
    parts = []
    real = [d for d in t.differences if not d.rounding]
    if real:
        parts.append(f"{len(real)} difference(s)")
    if len(real) < len(t.differences):
        parts.append(f"{len(t.differences) - len(real)} rounding(s)")
    if t.beyond:
        parts.append(f"{', '.join(t.beyond)} beyond tolerance")
    return "DISAGREE (" + "; ".join(parts) + ")"


def _cell(text) -> str:
    from cbkit.model import markdown_cell

    return markdown_cell(str(text))


def two_models_markdown(t: TwoModels) -> str:
    """The comparison as Markdown: verdict, what was matched, the quantities, the
    differences located, the normalisations."""
    from .compare import printable

    a, b = (printable(x) for x in t.labels)
    lines = [f"# {a} vs {b}: {verdict_text(t)}", ""]
    if t.note:
        lines += [f"Note: {t.note}", ""]
    if t.verdict == NOT_COMPARED:
        return "\n".join(lines)
    renamed = [(x, y) for x, y in t.pairs if x != y]
    lines.append(f"Joints matched: {len(t.pairs)} (A has {len(t.pairs) + len(t.unmatched[0])}, B "
                 f"{len(t.pairs) + len(t.unmatched[1])})" + (f"; renamed: {', '.join(f'{x}={y}' for x, y in renamed)}"
                                                             if renamed else "") + ".")
    lines += ["", f"Compared on {t.states} states (seeded, within A's limits, and the zero pose at rest); "
              f"poses of {t.links} links and frames both name.", "",
              "| quantity | largest error | tolerance | worst at | state |", "|---|---|---|---|---|"]
    for q, (err, tol, state, where) in t.errors.items():
        mark = "" if within(err, tol) else " **!**"
        lines.append(f"| {q} | {err:.2e}{mark} | {tol:.0e} | {_cell(where)} | {state} |")
    lines.append("")
    real = sorted((d for d in t.differences if not d.rounding), key=lambda d: -d.size)
    roundings = [d for d in t.differences if d.rounding]
    for title, group in ((f"## Differences ({len(real)})", real),
                         (f"## Roundings ({len(roundings)}: parameters equal to {ROUNDING:.0e} of their size, as a file "
                          "printed with 6 significant digits; they still move the dynamics)", roundings)):
        if group:
            lines += [title, "", "| where | parameter | A | B | relative | detail |", "|---|---|---|---|---|---|"]
            lines += [f"| {_cell(d.where)} | {d.parameter} | {_cell(d.a)} | {_cell(d.b)} | "
                      f"{d.size:.1e} | {_cell(d.detail)} |" for d in group]
            lines.append("")
    if t.unexplained:
        lines += [f"Unexplained: {', '.join(t.unexplained)} beyond tolerance and no parameter found that differs "
                  "(a reader's bug, or a difference finer than the parameter check's 1e-9)", ""]
    if t.normalisations:
        lines += [f"## Normalisations ({len(t.normalisations)}: a format's rewrites that change nothing compared)", ""]
        lines += [f"- {d.where}: {d.parameter}: {d.detail}" for d in t.normalisations]
        lines.append("")
    return "\n".join(lines)


def two_models_data(t: TwoModels) -> dict:
    """The comparison as JSON-ready data (a non-finite error as null)."""
    def num(x):
        return float(x) if np.isfinite(x) else None

    return {"a": t.labels[0], "b": t.labels[1], "verdict": t.verdict, "refused": dict(t.refused),
            "pairs": [list(p) for p in t.pairs], "only_a": list(t.unmatched[0]), "only_b": list(t.unmatched[1]),
            "states": t.states, "note": t.note,
            "errors": {q: {"error": num(e), "tolerance": tol, "state": s, "where": w}
                       for q, (e, tol, s, w) in t.errors.items()},
            "differences": [d.__dict__ for d in t.differences],
            "normalisations": [d.__dict__ for d in t.normalisations]}


def write_two_models(t: TwoModels, out) -> list:
    """``compare.md`` and ``compare.json`` in folder ``out`` (each complete or absent)."""
    import json

    from cbkit.files import write_text_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return [write_text_atomic(out / "compare.md", two_models_markdown(t)),
            write_text_atomic(out / "compare.json", json.dumps(two_models_data(t), indent=1, allow_nan=False))]
