"""The robot model: immutable descriptions of joints, links and robots.

A :class:`Robot` holds only what does not change while the robot moves. Joint values,
rates and every result travel as arrays and result objects, never as attributes of
the robot. All values are SI (radians, metres, kilograms); robot files use degrees and
are converted by :mod:`cbkit.robotfile`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType

import numpy as np

from .errors import ModelError
from .settings import Settings

__all__ = ["JointType", "Joint", "Link", "Mimic", "Frame", "Loop", "LOOP_TYPES", "Robot", "inertia_tensor", "inertia_products", "BASE",
           "name_problem", "markdown_cell", "mass_property_problems", "NAME_LENGTH"]

#: The parent index of a joint that hangs from the base (frame 1).
BASE = -1


class JointType(enum.Enum):
    """Kinematic pair of a C-B joint (thesis section 2.2.2 C)."""

    R = "R"  #: revolute: variable theta
    P = "P"  #: prismatic: variable h
    S = "S"  #: spherical: variables theta, phi (eq. 2.7-2.10)
    F = "F"  #: fixed C-B link: no variable, a constant shape matrix (for imported arms)
    X = "X"  #: free joint: a floating base (position and unit quaternion; 7 in q, 6 in qd)
    U = "U"  #: universal joint: variables theta, alpha (Rz(theta) Tz(h) Rx(alpha) Ry(beta), r = 0)

    @property
    def variables(self) -> tuple[str, ...]:
        """Names of the joint's variables, in the order they appear in ``q``."""
        return _VARIABLES[self.value]

    @property
    def nvars(self) -> int:
        """Number of entries the joint contributes to ``q``."""
        return len(_VARIABLES[self.value])

    @property
    def velocities(self) -> tuple[str, ...]:
        """Names of the joint's entries in ``qd``, ``qdd`` and ``tau``."""
        return _VELOCITIES.get(self.value, _VARIABLES[self.value])

    @property
    def nvel(self) -> int:
        """Number of entries the joint contributes to ``qd``, ``qdd`` and ``tau``."""
        return len(self.velocities)


_VARIABLES = MappingProxyType({"R": ("theta",), "P": ("h",), "S": ("theta", "phi"), "F": (),
                               "X": ("x", "y", "z", "qx", "qy", "qz", "qw"), "U": ("theta", "alpha")})
#: a free joint's velocity: the root's linear then angular velocity, in its own frame
_VELOCITIES = MappingProxyType({"X": ("vx", "vy", "vz", "wx", "wy", "wz")})


def _plain(value):
    """A value as a message shows it: numbers as Python floats (never ``np.float64(...)``),
    sequences as lists of them, long texts cut short."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return float(value)
    text = repr(value)
    return value if len(text) <= 60 else text[:57] + "..."


def _finite(value: float) -> bool:
    try:
        return isinstance(value, (int, float)) and math.isfinite(value)
    except OverflowError:  # an int beyond any float
        return False


#: Largest magnitudes a robot may have. Beyond them the products of the recursions (mass
#: times lever arm times rate squared, lever arms times forces) overflow to inf or lose
#: every digit: 1e6 m is a thousand times the RMS's 15 m reach and 1e12 kg far past any
#: machine; 1e6 m/s^2 is 1e5 g. A value past these is refused, not computed into NaN.
BOUNDS = {"length": 1e6, "angle": 1e6, "mass": 1e12, "inertia": 1e18, "gravity": 1e6}


def _bound_problems(key: str, value: float, kind: str) -> list[tuple[str, str]]:
    if _finite(value) and abs(value) > BOUNDS[kind]:
        unit = {"length": "m", "angle": "rad", "mass": "kg", "inertia": "kg m^2", "gravity": "m/s^2"}[kind]
        return [(key, f"|{value:.3g}| exceeds {BOUNDS[kind]:g} {unit}, past which the dynamics overflow")]
    return []


def _limit_problems(key: str, limits: tuple[float, float] | None) -> list[tuple[str, str]]:
    if limits is None:
        return []
    if len(limits) != 2 or not all(_finite(v) for v in limits):
        return [(key, f"must be two finite numbers [lo, hi], got {_plain(list(limits))!r}")]
    if limits[0] > limits[1]:
        return [(key, f"lo > hi in {_plain(list(limits))!r}")]
    return []


#: the longest name of a robot, joint, link or frame
NAME_LENGTH = 200

#: bidirectional embeddings, overrides and isolates (category Cf): they reorder what a
#: terminal or a report shows around them ("trojan source"), so no name holds one
_BIDI = frozenset("\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")


def name_problem(value) -> str | None:
    """What is wrong with a name (of a robot, a joint, a link, a frame), or None.

    The one rule for names, wherever they come from (a robot file, a URDF, Python):
    a string, not empty or blank (Unicode whitespace only counts as blank), at most
    :data:`NAME_LENGTH` characters, without a control character (Unicode category Cc:
    C0 ``U+0000``-``U+001F``, DEL ``U+007F`` and the C1 range ``U+0080``-``U+009F``,
    which terminals act on: ``U+009B`` opens an escape sequence), a lone surrogate,
    a line or paragraph separator, or a bidirectional override. Any other printable
    text is a name (``|`` too: Markdown output escapes it with :func:`markdown_cell`).
    """
    import unicodedata

    if not isinstance(value, str):
        return f"must be a string, got {type(value).__name__} {_plain(value)!r}"
    if not value.strip():
        return f"must not be empty or blank, got {value!r}"
    for k, ch in enumerate(value):
        if unicodedata.category(ch) in ("Cc", "Cs", "Zl", "Zp") or ch in _BIDI:
            shown = ascii(value)
            return (f"holds a control character (U+{ord(ch):04X} at position {k + 1}): "
                    f"{shown if len(shown) <= 60 else shown[:57] + '...'}")
    if len(value) > NAME_LENGTH:
        return f"is {len(value)} characters long; at most {NAME_LENGTH}"
    return None


def markdown_cell(text) -> str:
    """``text`` safe inside one cell of a Markdown table: ``|`` escaped, line breaks (a
    file name may hold one; a name never does) shown as ``\\n``, so a row stays one row."""
    text = str(text)
    for old, new in (("\\", "\\\\"), ("|", "\\|"), ("\r\n", "\\n"), ("\n", "\\n"), ("\r", "\\r")):
        text = text.replace(old, new)
    return "".join(ch if ch.isprintable() or ch == " " else ascii(ch)[1:-1] for ch in text)


def mass_property_problems(mass, inertia) -> list[tuple[str, str, bool]]:
    """The one check of a body's mass properties: ``(key, message, fatal)`` triples.

    ``inertia`` is the thesis' ``[Ixx, Iyy, Izz, Ixy, Iyz, Ixz]`` or a 3x3 tensor.
    Fatal (no computation can use them): a mass that is not a finite number >= 0, an
    inertia that is not finite, not symmetric or not positive semidefinite, a magnitude
    past :data:`BOUNDS`. Not fatal (no rigid body has them, but real URDFs do: a URDF
    import warns and keeps them, a robot file refuses them): rotational inertia without
    mass, principal moments that break the triangle inequality (each at most the sum of
    the other two).
    """
    out: list[tuple[str, str, bool]] = []
    if not _finite(mass):
        out.append(("mass", f"must be a finite number, got {_plain(mass)!r}", True))
    elif mass < 0:
        out.append(("mass", f"must be >= 0, got {_plain(mass)!r}", True))
    else:
        out += [(k, m, True) for k, m in _bound_problems("mass", mass, "mass")]
    values = inertia.ravel().tolist() if isinstance(inertia, np.ndarray) else list(inertia)
    if (len(values) not in (6, 9) or not all(_finite(v) for v in values)):
        out.append(("inertia", f"must be 6 finite numbers [Ixx, Iyy, Izz, Ixy, Iyz, Ixz], got {_plain(values)!r}", True))
        return out
    for v in values:
        out += [(k, m, True) for k, m in _bound_problems("inertia", v, "inertia")]
    I = inertia_tensor(values) if len(values) == 6 else np.asarray(values, dtype=float).reshape(3, 3)
    scale = max(1.0, float(np.abs(I).max()))
    if np.abs(I - I.T).max() > 1e-12 * scale:
        out.append(("inertia", f"is not symmetric ({_plain(I.tolist())!r})", True))
        return out
    eig = np.linalg.eigvalsh(0.5 * (I + I.T))
    if eig[0] < -1e-12 * max(1.0, abs(eig[-1])):
        out.append(("inertia", f"is not positive semidefinite (eigenvalues {np.round(eig, 12).tolist()})", True))
        return out
    if _finite(mass) and mass == 0.0 and np.abs(I).max() > 0.0:
        out.append(("inertia", "is not zero although mass is 0: a body without mass has no rotational inertia", False))
    if eig.sum() > 0 and 2 * eig.max() > eig.sum() * (1 + 1e-9):
        out.append(("inertia", f"principal moments {np.round(eig, 9).tolist()} violate the triangle inequality "
                               "(each must be at most the sum of the other two)", False))
    return out


@dataclass(frozen=True)
class Mimic:
    """A coupled joint variable: ``x = multiplier * x_leader + offset`` (URDF ``<mimic>``).

    Attributes
    ----------
    leader : int
        0-based index (in ``Robot.joints``) of the R or P joint whose variable leads.
    multiplier : float
        Dimensionless (rad per rad, m per m, or across types rad per m and m per rad).
    offset : float
        [rad or m], in the follower's unit.
    """

    leader: int
    multiplier: float = 1.0
    offset: float = 0.0

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if isinstance(self.leader, bool) or not isinstance(self.leader, (int, np.integer)) or self.leader < 0:
            out.append(("mimic", f"leader must be a joint index >= 0, got {_plain(self.leader)!r}"))
        for key in ("multiplier", "offset"):
            if not _finite(getattr(self, key)):
                out.append(("mimic", f"{key} must be a finite number, got {_plain(getattr(self, key))!r}"))
            else:
                out += _bound_problems("mimic", getattr(self, key), "angle")
        return out


@dataclass(frozen=True)
class Joint:
    """One C-B joint and the constant parameters of its shape matrix (SI units).

    Attributes
    ----------
    type : JointType
    theta : float
        Rotation about Z_i [rad]; for R, S and U joints the reference (home) value of the
        variable. A fixed (F) link's five parameters are all constants.
    h : float
        Translation along Z_i [m]; for a P joint the reference value of the variable.
        Unused (0) for S joints, whose h = a cos(phi).
    r : float
        Translation along the rotated X axis [m]. Unused (0) for S joints.
    alpha, beta : float
        Bryant twist angles about X and Y [rad]; a U joint's alpha is its second
        variable (its reference value), turning about the X axis after Rz(theta) Tz(h),
        which crosses Z_i (r = 0).
    a : float
        Link length of an S joint [m] (0 for R and P).
    phi : float
        Reference value of an S joint's phi [rad] (0 for R and P).
    limits : tuple of float
        Range of the joint's first variable [rad, or m for P].
    phi_limits : tuple of float or None
        Range of phi [rad]; S joints only.
    alpha_limits : tuple of float or None
        Range of alpha [rad]; U joints only.
    name : str or None
        Optional label (the URDF joint name of an imported robot): an R or P joint's
        variable is then called by it; ``Robot.variable_names`` derives names when absent.
    parent : int or None
        0-based index of the link this joint hangs from: the joint's frame is the tip
        frame of that link (frame ``parent + 2``), and its C-B parameters are taken in it,
        exactly as in a chain. :data:`BASE` (-1) hangs it from the base frame; None (the
        default) from the previous link, which makes an open chain.
    mimic : Mimic or None
        An R or P joint whose variable is coupled to another's: it has no entry in ``q``.
    """

    type: JointType
    theta: float = 0.0
    h: float = 0.0
    r: float = 0.0
    alpha: float = 0.0
    beta: float = 0.0
    a: float = 0.0
    phi: float = 0.0
    limits: tuple[float, float] = (-math.pi, math.pi)
    phi_limits: tuple[float, float] | None = None
    alpha_limits: tuple[float, float] | None = None
    name: str | None = None
    parent: int | None = None
    mimic: Mimic | None = None

    def __post_init__(self) -> None:
        for key in ("limits", "phi_limits", "alpha_limits"):  # lists in, tuples kept: a joint must hash
            value = getattr(self, key)
            if isinstance(value, (list, np.ndarray)):
                object.__setattr__(self, key, tuple(float(v) if _finite(v) else v for v in value))
        if not isinstance(self.type, JointType):
            raise ModelError(f"joint type must be a JointType, got {self.type!r}", [("type", "not a JointType")])
        problems = self.problems()
        if problems:
            raise ModelError("; ".join(f"{k}: {m}" for k, m in problems), problems)

    def problems(self) -> list[tuple[str, str]]:
        """Every inconsistency of this joint, as (key, message) pairs."""
        out: list[tuple[str, str]] = []
        for key in ("theta", "h", "r", "alpha", "beta", "a", "phi"):
            if not _finite(getattr(self, key)):
                out.append((key, f"must be a finite number, got {_plain(getattr(self, key))!r}"))
            out += _bound_problems(key, getattr(self, key), "length" if key in ("h", "r", "a") else "angle")
        if self.type is not JointType.X:  # a free joint has no limits
            out += _limit_problems("limits", self.limits)
        if self.parent is not None and (isinstance(self.parent, bool) or not isinstance(self.parent, (int, np.integer))
                                        or self.parent < BASE):
            out.append(("parent", f"must be a link index >= 0 or BASE (-1), got {_plain(self.parent)!r}"))
        if self.name is not None and (problem := name_problem(self.name)):
            out.append(("name", problem))
        if self.mimic is not None:
            if not isinstance(self.mimic, Mimic):
                out.append(("mimic", f"must be a Mimic, got {_plain(self.mimic)!r}"))
            else:
                out += self.mimic.problems()
                if self.type not in (JointType.R, JointType.P):
                    out.append(("mimic", f"only an R or P joint can mimic another (this is {self.type.value})"))
        for key in ("limits", "phi_limits", "alpha_limits") if self.type is not JointType.X else ():
            for v in getattr(self, key) or ():
                out += _bound_problems(key, v, "length" if self.type is JointType.P and key == "limits" else "angle")
        if self.type is JointType.S:
            if self.phi_limits is None:
                out.append(("phi_limits", "is required for an S joint"))
            out += _limit_problems("phi_limits", self.phi_limits)
            if self.h != 0.0 or self.r != 0.0:
                out.append(("h", "an S joint has `a` instead of h and r"))
        else:
            if self.a != 0.0 or self.phi != 0.0 or self.phi_limits is not None:
                out.append(("a", f"only an S joint has a, phi and phi_limits (this is {self.type.value})"))
        if self.type is JointType.U:
            if self.alpha_limits is None:
                out.append(("alpha_limits", "is required for a U joint"))
            out += _limit_problems("alpha_limits", self.alpha_limits)
            if self.r != 0.0:
                out.append(("r", "a U joint's two axes cross (r = 0): Rz(theta) Tz(h) Rx(alpha) Ry(beta)"))
        elif self.alpha_limits is not None:
            out.append(("alpha_limits", f"only a U joint has alpha_limits (this is {self.type.value})"))
        return out

    @property
    def reference(self) -> tuple[float, ...]:
        """Reference values of the joint's variables [rad or m], in ``q`` order (a free
        joint: the root at the origin, the identity quaternion)."""
        if self.type is JointType.X:
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        return tuple(getattr(self, v) for v in self.type.variables)

    @property
    def variable_limits(self) -> tuple[tuple[float, float], ...]:
        """Limits of each variable, in ``q`` order (a free joint: none on its position,
        [-1, 1] on each quaternion component)."""
        if self.type is JointType.F:
            return ()
        if self.type is JointType.X:
            return ((-math.inf, math.inf),) * 3 + ((-1.0, 1.0),) * 4
        if self.type is JointType.S:
            return (self.limits, self.phi_limits)  # type: ignore[return-value]
        if self.type is JointType.U:
            return (self.limits, self.alpha_limits)  # type: ignore[return-value]
        return (self.limits,)


def inertia_tensor(products: tuple[float, ...] | np.ndarray) -> np.ndarray:
    """The 3x3 inertia tensor from the thesis' list ``[Ixx, Iyy, Izz, Ixy, Iyz, Ixz]``.

    Ixy, Iyz, Ixz are products of inertia (Ixy = integral of x*y dm), so the tensor's
    off-diagonal entries are their negatives (``docs/conventions.md``, "Mass properties").

    Parameters
    ----------
    products : array_like, shape (..., 6)
        [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] [kg m^2].

    Returns
    -------
    ndarray, shape (..., 3, 3)
        The symmetric inertia tensor [kg m^2].
    """
    p = np.asarray(products, dtype=float)
    ixx, iyy, izz, ixy, iyz, ixz = np.moveaxis(p, -1, 0)
    return np.stack(
        [
            np.stack([ixx, -ixy, -ixz], -1),
            np.stack([-ixy, iyy, -iyz], -1),
            np.stack([-ixz, -iyz, izz], -1),
        ],
        -2,
    )


def inertia_products(tensor) -> tuple[float, float, float, float, float, float]:
    """The thesis' list ``(Ixx, Iyy, Izz, Ixy, Iyz, Ixz)`` from a 3x3 inertia tensor: the
    inverse of :func:`inertia_tensor` (the products are the negated off-diagonal
    entries), the one conversion the importers and the random robots use.

    Parameters
    ----------
    tensor : array_like, shape (3, 3)
        Symmetric inertia tensor [kg m^2]; its upper triangle is read.

    Returns
    -------
    tuple of 6 float
        [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] [kg m^2], as a :class:`Link` takes them.
    """
    I = np.asarray(tensor, dtype=float)
    return (float(I[0, 0]), float(I[1, 1]), float(I[2, 2]), float(-I[0, 1]), float(-I[1, 2]), float(-I[0, 2]))


@dataclass(frozen=True)
class Link:
    """Mass properties of link i, the body between J_i and J_{i+1}.

    Attributes
    ----------
    mass : float
        [kg], >= 0.
    inertia : tuple of 6 float
        About the centre of mass, in the link body frame, as
        [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] with products of inertia [kg m^2].
    mu : float or None
        Thesis' centre-of-mass parameter, 0 <= mu <= 1 (eq. 3.8); used when ``com`` is
        None.
    com : tuple of 3 float or None
        Centre of mass in the link body frame [m]; excludes ``mu``.
    name : str or None
        The link's name (the URDF link name of an imported robot); ``Robot.link_names``
        derives ``link<i>`` when absent.
    """

    mass: float = 0.0
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6
    mu: float | None = 0.5
    com: tuple[float, float, float] | None = None
    name: str | None = None

    def __post_init__(self) -> None:
        for key in ("inertia", "com"):  # lists in, tuples kept: a link must hash
            value = getattr(self, key)
            if isinstance(value, (list, np.ndarray)):
                object.__setattr__(self, key, tuple(value))
        problems = self.problems()
        if problems:
            raise ModelError("; ".join(f"{k}: {m}" for k, m in problems), problems)

    def problems(self) -> list[tuple[str, str]]:
        """Every inconsistency of these mass properties, as (key, message) pairs."""
        out: list[tuple[str, str]] = []
        if self.name is not None and (problem := name_problem(self.name)):
            out.append(("name", problem))
        inertia = self.inertia if len(self.inertia) == 6 else ()  # a 3x3 given here is no thesis list
        out += [(k, m) for k, m, fatal in mass_property_problems(self.mass, inertia) if fatal]
        for v in self.com or ():
            out += _bound_problems("com", v, "length")
        if (self.mu is None) == (self.com is None):
            out.append(("mu", "give exactly one of mu and com"))
        if self.mu is not None and (not _finite(self.mu) or not 0.0 <= self.mu <= 1.0):
            out.append(("mu", f"must be in [0, 1], got {_plain(self.mu)!r}"))
        if self.com is not None and (len(self.com) != 3 or not all(_finite(v) for v in self.com)):
            out.append(("com", f"must be 3 finite numbers [x, y, z], got {_plain(list(self.com))!r}"))
        return out

    @property
    def inertia_matrix(self) -> np.ndarray:
        """Inertia tensor about the centre of mass in the body frame, (3, 3) [kg m^2]."""
        return inertia_tensor(self.inertia)


@dataclass(frozen=True)
class Frame:
    """A named frame fixed on a link (Pinocchio's operational frame; a URDF link's own
    frame where the C-B body frame of its link is turned to put the joint axis on z).

    Attributes
    ----------
    name : str
    link : int
        0-based index of the link it is fixed on, or :data:`BASE` for the base frame.
    pose : tuple of 16 float
        The frame in that link's body frame (the base frame for BASE), a 4x4 homogeneous
        transform, row-major [m in the last column].
    """

    name: str
    link: int
    pose: tuple[float, ...] = tuple(np.eye(4).ravel().tolist())

    def __post_init__(self) -> None:
        if isinstance(self.pose, np.ndarray):
            object.__setattr__(self, "pose", tuple(float(v) for v in self.pose.ravel()))
        problems = []
        if problem := name_problem(self.name):
            problems.append(("name", problem))
        if isinstance(self.link, bool) or not isinstance(self.link, (int, np.integer)) or self.link < BASE:
            problems.append(("link", f"must be a link index >= 0 or BASE (-1), got {_plain(self.link)!r}"))
        if len(self.pose) != 16 or not all(_finite(v) for v in self.pose):
            problems.append(("pose", "must be 16 finite numbers (a 4x4 transform, row-major)"))
        else:
            T = np.asarray(self.pose).reshape(4, 4)
            if np.abs(T[:3, :3] @ T[:3, :3].T - np.eye(3)).max() > 1e-9 or np.abs(T[3] - [0, 0, 0, 1]).max() > 0:
                problems.append(("pose", "is not a rigid transform (rotation not orthonormal, or last row not 0 0 0 1)"))
        if problems:
            raise ModelError(f"frame {_plain(self.name)!r}: " + "; ".join(f"{k}: {m}" for k, m in problems), problems)

    @property
    def matrix(self) -> np.ndarray:
        """The pose as a (4, 4) array."""
        return np.asarray(self.pose, dtype=float).reshape(4, 4)


#: closure types of a :class:`Loop` and the number of equations each adds (coupling: 1)
LOOP_TYPES = MappingProxyType({"point": 3, "hinge": 5, "weld": 6, "distance": 1, "coupling": 1})


@dataclass(frozen=True)
class Loop:
    """A loop closure: a frame on one link held to a frame on another (``docs/closed-chains.md``).

    Attributes
    ----------
    name : str
    type : str
        ``"point"`` (the two origins coincide: 3 equations, a spherical closure), ``"hinge"``
        (point and common z axes: 5), ``"weld"`` (the frames coincide: 6), ``"distance"``
        (the origins ``length`` apart: 1, a rod with ball ends), ``"coupling"`` (a linear
        relation of two joint variables, ``q[b] = ratio * q[a] + offset``: 1, a gear).
    frames : tuple of 2 str
        Named frames (``Robot.frames``) or link names; the first is the loop's reference:
        its residual, Jacobian rows and constraint force are in that frame. Empty for a coupling.
    length : float or None
        [m] > 0, the distance of a ``distance`` closure (None for the other types).
    joints : tuple of 2 str
        A coupling's leader and follower variables (``Robot.variable_names``: a named R or P
        joint's name); empty for the other types.
    ratio, offset : float
        A coupling's ratio (follower unit per leader unit) and offset [rad or m, the
        follower's unit]; 1 and 0 for the other types.
    """

    name: str
    type: str
    frames: tuple[str, ...] = ()
    length: float | None = None
    joints: tuple[str, ...] = ()
    ratio: float = 1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for key in ("frames", "joints"):  # lists in, tuples kept: a loop must hash
            value = getattr(self, key)
            if isinstance(value, (list, np.ndarray)):
                object.__setattr__(self, key, tuple(value))
        problems = self.problems()
        if problems:
            raise ModelError(f"loop {_plain(self.name)!r}: " + "; ".join(f"{k}: {m}" for k, m in problems), problems)

    @property
    def equations(self) -> int:
        """Number of closure equations (rows of the loop's ``J_c``)."""
        return LOOP_TYPES[self.type]

    def problems(self) -> list[tuple[str, str]]:
        """Every inconsistency of the loop on its own, as (key, message) pairs (the robot
        checks what it names: :meth:`Robot.loop_problems`)."""
        out: list[tuple[str, str]] = []
        if problem := name_problem(self.name):
            out.append(("name", problem))
        if not isinstance(self.type, str) or self.type not in LOOP_TYPES:
            out.append(("type", f"must be one of {', '.join(LOOP_TYPES)}, got {_plain(self.type)!r}"))
            return out
        coupling = self.type == "coupling"
        own, other = ("joints", "frames") if coupling else ("frames", "joints")
        given = getattr(self, own)
        if not isinstance(given, tuple) or len(given) != 2 or not all(isinstance(v, str) for v in given):
            out.append((own, f"must be two names, got {_plain(given)!r}"))
        else:
            out += [(own, f"{v!r} {p}") for v in given if (p := name_problem(v))]
            if given[0] == given[1]:
                out.append((own, f"names {given[0]!r} twice: a closure joins two different "
                                 f"{'variables' if coupling else 'frames'}"))
        if getattr(self, other):
            out.append((other, f"a {self.type} closure has no {other}"))
        if self.type == "distance":
            if not _finite(self.length) or self.length <= 0:
                out.append(("length", f"must be a finite number > 0 [m], got {_plain(self.length)!r}"))
            else:
                out += _bound_problems("length", self.length, "length")
        elif self.length is not None:
            out.append(("length", f"only a distance closure has a length (this is {self.type})"))
        for key in ("ratio", "offset"):
            v = getattr(self, key)
            if not _finite(v):
                out.append((key, f"must be a finite number, got {_plain(v)!r}"))
            elif not coupling and v != (1.0 if key == "ratio" else 0.0):
                out.append((key, f"only a coupling has a {key} (this is {self.type})"))
            else:
                out += _bound_problems(key, v, "angle")
        if coupling and _finite(self.ratio) and self.ratio == 0:
            out.append(("ratio", "must not be 0 (the follower would be fixed, not coupled)"))
        return out


@dataclass(frozen=True)
class Robot:
    """A tree of C-B joints with their links (SI units); an open chain is the tree whose
    every joint hangs from the link before it.

    Immutable and hashable: robots that are equal field by field hash equal, so a robot
    can key a cache or sit in a set.

    Attributes
    ----------
    name, source : str
        Display name and the provenance of its numbers.
    joints : tuple of Joint
        In an order where every joint's parent link comes before it (``Joint.parent``).
    links : tuple of Link
        ``links[i]`` is the body moved by ``joints[i]``.
    gravity : float
        Magnitude of gravity along -Z of the base frame [m/s^2].
    payload : float
        Point mass at the end-effector point (the tip of the last link), rigidly on link n [kg].
    settings : Settings
        The file's optional analysis tables, typed and in SI (:class:`cbkit.settings.Settings`:
        ``settings.sweep``, ``settings.spaces``, each None when absent); a mapping
        ``{"sweep": ..., "spaces": ...}`` of those objects is accepted too.
    frames : tuple of Frame
        Named frames fixed on links (an imported robot's URDF link frames), found by name
        wherever a ``frame=`` is taken.
    loops : tuple of Loop
        Loop closures (a closed or combined chain; ``docs/closed-chains.md``): the tree is
        the spanning tree, each loop holds two of its frames together. Empty for a tree.
    actuated : tuple of str or None
        Names of the actuated joints (or variables), the independent coordinates of a
        mechanism (:attr:`actuated_variables`); None: every joint is actuated.
    """

    name: str
    joints: tuple[Joint, ...]
    links: tuple[Link, ...]
    source: str = ""
    gravity: float = 9.81
    payload: float = 0.0
    settings: Settings = field(default_factory=Settings)
    frames: tuple[Frame, ...] = ()
    loops: tuple[Loop, ...] = ()
    actuated: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "links", tuple(self.links))
        object.__setattr__(self, "frames", tuple(self.frames))
        object.__setattr__(self, "loops", tuple(self.loops))
        if isinstance(self.actuated, (list, np.ndarray)):
            object.__setattr__(self, "actuated", tuple(self.actuated))
        object.__setattr__(self, "settings", Settings.coerce(self.settings))
        problems = []
        if not any(j.type.nvars and j.mimic is None for j in self.joints):
            problems.append(("joints", "a robot needs at least one movable joint (R, P or S)"))
        if len(self.joints) != len(self.links):
            problems.append(("links", f"{len(self.links)} links for {len(self.joints)} joints"))
        if not _finite(self.gravity):
            problems.append(("gravity", f"must be a finite number, got {_plain(self.gravity)!r}"))
        if not _finite(self.payload) or self.payload < 0:
            problems.append(("payload", f"must be a finite number >= 0, got {_plain(self.payload)!r}"))
        problems += _bound_problems("gravity", self.gravity, "gravity") + _bound_problems("payload", self.payload, "mass")
        if problem := name_problem(self.name):
            problems.append(("name", problem))
        problems += self._tree_problems()
        if not problems:
            problems += self.loop_problems()
        if not problems:
            names = set(self.variable_names)
            problems += [("settings", f"{key} names {var!r}, which is not a variable of the robot "
                                      f"({', '.join(self.variable_names)})")
                         for key, var in self.settings.variables() if var not in names]
        if problems:
            raise ModelError("; ".join(f"{k}: {m}" for k, m in problems), problems)

    def _tree_problems(self) -> list[tuple[str, str]]:
        """Parents that do not exist or come later, names used twice, mimic joints whose
        leader is missing or coupled itself, frames on missing links."""
        out: list[tuple[str, str]] = []
        n = len(self.joints)
        names = [j.name or f"joint{i}" for i, j in enumerate(self.joints, 1)]
        for i, j in enumerate(self.joints):
            p = i - 1 if j.parent is None else j.parent
            if p >= n:
                out.append(("parent", f"joint {names[i]!r}: parent link {p + 1} does not exist ({n} links)"))
            elif p >= i:
                chain, k = [i], p  # follow the parents: a cycle, or a parent listed after its child
                while k >= i and k < n and k not in chain:
                    chain.append(k)
                    nxt = self.joints[k].parent
                    k = k - 1 if nxt is None else nxt
                lnames = [self.links[c].name or f"link{c + 1}" for c in chain] if len(self.links) == n else chain
                if k in chain:
                    out.append(("parent", "the parents form a cycle: " + " -> ".join(map(str, lnames + [lnames[0]]))))
                else:
                    out.append(("parent", f"joint {names[i]!r} hangs from link {p + 1}, which comes after it; list "
                                          "every parent before its children"))
        for what, seq in (("joint", [j.name for j in self.joints]), ("link", [l.name for l in self.links])):
            seen: set[str] = set()
            for nm in seq:
                if nm is not None and nm in seen:
                    out.append(("name", f"two {what}s are named {nm!r}"))
                seen.add(nm)
        for i, j in enumerate(self.joints):
            if j.type is JointType.X and (i != 0 or j.parent not in (None, BASE) or j.mimic is not None):
                out.append(("type", f"joint {names[i]!r}: a free joint (X) can only be the first, on the base"))
        for i, j in enumerate(self.joints):
            m = j.mimic
            if m is None or not isinstance(m, Mimic):
                continue
            if not 0 <= m.leader < n or m.leader == i:
                out.append(("mimic", f"joint {names[i]!r}: leader joint {m.leader + 1} does not exist"))
            elif self.joints[m.leader].type not in (JointType.R, JointType.P) or self.joints[m.leader].mimic is not None:
                out.append(("mimic", f"joint {names[i]!r}: its leader {names[m.leader]!r} must be an R or P joint that "
                                     "mimics no other"))
        seen = set()
        for f in self.frames:
            if f.link >= n:
                out.append(("frames", f"frame {f.name!r} is on link {f.link + 1}, which does not exist"))
            if f.name in seen:
                out.append(("frames", f"two frames are named {f.name!r}"))
            seen.add(f.name)
        return out

    def _frame_link(self, name: str) -> int | None:
        """The link (0-based; BASE for the base) a loop's frame name is on: a named frame,
        else a link name; None when neither."""
        for f in self.frames:
            if f.name == name:
                return f.link
        return self.link_names.index(name) if name in self.link_names else None

    def loop_problems(self) -> list[tuple[str, str]]:
        """What is wrong with the loops and the actuated joints as parts of this robot
        (each loop's own problems are the :class:`Loop`'s): (key, message) pairs, each
        message naming the loop. An unknown frame or variable, both frames on one link,
        two loops of one name, an actuated name that is no movable joint."""
        out: list[tuple[str, str]] = []
        seen: set = set()
        known = [f.name for f in self.frames] + [n for n in self.link_names if n not in {f.name for f in self.frames}]
        base = set(self.variable_names[:7]) if self.floating else set()
        for loop in self.loops:
            if not isinstance(loop, Loop):
                out.append(("loops", f"must be Loop objects, got {_plain(loop)!r}"))
                continue
            where = f"loop {loop.name!r}: "
            if loop.name in seen:
                out.append(("loops", f"two loops are named {loop.name!r}"))
            seen.add(loop.name)
            if loop.type == "coupling":
                for v in loop.joints:
                    if v not in self.variable_names or v in base:
                        out.append(("loops", where + f"joints: {v!r} is not a joint variable of the robot "
                                                     f"({', '.join(self.variable_names[len(base):][:20])})"))
                continue
            links = [self._frame_link(f) for f in loop.frames]
            for f, link in zip(loop.frames, links):
                if link is None:
                    out.append(("loops", where + f"frames: {f!r} is neither a named frame nor a link "
                                                 f"(frames: {', '.join(known[:20])})"))
            if None not in links and links[0] == links[1]:
                on = "the base" if links[0] == BASE else f"link {self.link_names[links[0]]!r}"
                out.append(("loops", where + f"frames: {loop.frames[0]!r} and {loop.frames[1]!r} are both on {on}; "
                                             "a closure joins two different links"))
        if self.actuated is not None:
            if not isinstance(self.actuated, tuple) or not all(isinstance(a, str) for a in self.actuated):
                return out + [("actuated", f"must be joint names, got {_plain(self.actuated)!r}")]
            movable = {nm for nm, j in zip(self.joint_names, self.joints)
                       if j.type.nvars and j.type is not JointType.X and j.mimic is None}
            names = set(self.variable_names[len(base):]) | movable
            for a in self.actuated:
                if a not in names:
                    out.append(("actuated", f"{a!r} is not a movable joint of the robot ({', '.join(sorted(movable)[:20])})"))
            if len(set(self.actuated)) != len(self.actuated):
                out.append(("actuated", "names a joint twice"))
        return out

    @cached_property
    def actuated_variables(self) -> tuple[int, ...]:
        """Indices into ``q`` of the actuated (independent) joint variables, in ``q`` order:
        every joint variable when ``actuated`` is None (a floating base's seven are never
        actuated); the variables of the joints (or variables) ``actuated`` names."""
        start = 7 if self.floating else 0
        if self.actuated is None:
            return tuple(range(start, self.nq))
        chosen = set(self.actuated)
        joints = self.joint_of_variable
        return tuple(k for k in range(start, self.nq)
                     if self.variable_names[k] in chosen or self.joint_names[joints[k]] in chosen)

    @cached_property
    def closure_equations(self) -> int:
        """Number of loop-closure equations (rows of ``J_c``)."""
        return sum(loop.equations for loop in self.loops)

    def __hash__(self) -> int:
        """Equal robots hash equal; computed once (a robot never changes)."""
        cached = self.__dict__.get("_hash")
        if cached is None:
            cached = hash((self.name, self.joints, self.links, self.source, self.gravity, self.payload,
                           self.settings, self.frames, self.loops, self.actuated))
            object.__setattr__(self, "_hash", cached)
        return cached

    def __repr__(self) -> str:
        kind = ("floating " if self.floating else "") + ("chain" if self.is_chain else "tree")
        return (f"Robot({self.name!r}: {kind} of {self.n} joints ({''.join(t.value for t in self.joint_types)}), "
                f"dof {self.dof}, {self.total_mass:.6g} kg)")

    @property
    def n(self) -> int:
        """Number of joints (and links)."""
        return len(self.joints)

    @cached_property
    def parents(self) -> tuple[int, ...]:
        """0-based parent link of each joint; :data:`BASE` (-1) for the base. Joint i's
        frame is ``Kinematics.frames[..., parents[i] + 1]``."""
        return tuple(i - 1 if j.parent is None else int(j.parent) for i, j in enumerate(self.joints))

    @cached_property
    def children(self) -> tuple[tuple[int, ...], ...]:
        """The joints (0-based) that hang from each link."""
        out: list[list[int]] = [[] for _ in self.joints]
        for i, p in enumerate(self.parents):
            if p != BASE:
                out[p].append(i)
        return tuple(tuple(c) for c in out)

    @cached_property
    def is_chain(self) -> bool:
        """True for an open chain: every joint hangs from the link before it."""
        return all(p == i - 1 for i, p in enumerate(self.parents))

    @cached_property
    def ancestors(self) -> tuple[tuple[int, ...], ...]:
        """Each link's path from the base: the links (0-based) from the root down to it,
        itself included."""
        out: list[tuple[int, ...]] = []
        for i, p in enumerate(self.parents):
            out.append((out[p] if p != BASE else ()) + (i,))
        return tuple(out)

    @cached_property
    def leaves(self) -> tuple[int, ...]:
        """The links (0-based) no joint hangs from."""
        return tuple(i for i, c in enumerate(self.children) if not c)

    @cached_property
    def nx(self) -> int:
        """Number of tree coordinates: the variables of every joint, the mimic ones too."""
        return sum(j.type.nvars for j in self.joints)

    @cached_property
    def floating(self) -> bool:
        """True when the root is free: joint 1 is a free joint (X), a floating base."""
        return bool(self.joints) and self.joints[0].type is JointType.X

    @cached_property
    def nq(self) -> int:
        """Length of ``q`` (mimic joints have no entry; a floating base has 7)."""
        return sum(j.type.nvars for j in self.joints if j.mimic is None)

    @cached_property
    def nv(self) -> int:
        """Length of ``qd``, ``qdd`` and ``tau``: the degrees of freedom (a floating base
        has 6); ``nq - 1`` when floating, else ``nq``."""
        return sum(j.type.nvel for j in self.joints if j.mimic is None)

    @property
    def dof(self) -> int:
        """Degrees of freedom: the length of ``q`` for a fixed base (``nq``); of ``qd``
        for a floating one (``nv``)."""
        return self.nv

    @cached_property
    def offsets(self) -> tuple[int, ...]:
        """Index of each joint's first variable in the tree coordinates (in ``q`` when no
        joint mimics another)."""
        out, k = [], 0
        for j in self.joints:
            out.append(k)
            k += j.type.nvars
        return tuple(out)

    @cached_property
    def velocity_offsets(self) -> tuple[int, ...]:
        """Index of each joint's first entry in the tree's velocities (equal to
        ``offsets`` past a free joint's six, which take seven places in ``q``)."""
        out, k = [], 0
        for j in self.joints:
            out.append(k)
            k += j.type.nvel
        return tuple(out)

    @cached_property
    def coupled(self) -> bool:
        """True when some joint mimics another (``q`` is shorter than the tree coordinates)."""
        return any(j.mimic is not None for j in self.joints)

    def _coupling_matrix(self, velocities: bool) -> tuple[np.ndarray, np.ndarray]:
        width = (lambda t: t.nvel) if velocities else (lambda t: t.nvars)
        offsets = self.velocity_offsets if velocities else self.offsets
        rows = sum(width(j.type) for j in self.joints)
        cols = sum(width(j.type) for j in self.joints if j.mimic is None)
        G, b = np.zeros((rows, cols)), np.zeros(rows)
        col, free_col = 0, {}
        for i, j in enumerate(self.joints):
            if j.mimic is None:
                for k in range(width(j.type)):
                    G[offsets[i] + k, col] = 1.0
                    free_col[(i, k)] = col
                    col += 1
        for i, j in enumerate(self.joints):
            if j.mimic is not None:
                G[offsets[i], free_col[(j.mimic.leader, 0)]] = j.mimic.multiplier
                b[offsets[i]] = 0.0 if velocities else j.mimic.offset
        G.setflags(write=False)
        b.setflags(write=False)
        return G, b

    @cached_property
    def coupling(self) -> tuple[np.ndarray, np.ndarray]:
        """``(G, b)``: the tree coordinates are ``x = G q + b``, shapes (nx, nq) and (nx,)
        (read-only); the identity on a floating root's seven."""
        return self._coupling_matrix(velocities=False)

    @cached_property
    def velocity_coupling(self) -> np.ndarray:
        """``G_v``: the tree's rates are ``xd = G_v qd`` (and accelerations alike), shape
        (nx_v, nv) (read-only); generalized forces, the mass matrix and Jacobians project by
        it: ``tau = G_v^T tau_x``, ``M = G_v^T M_x G_v``, ``J = J_x G_v``. It is ``coupling``'s
        G but on a floating base (six rates for seven positions)."""
        return self._coupling_matrix(velocities=True)[0]

    @cached_property
    def uncoupled(self) -> "Robot":
        """This robot with every mimic joint made independent: the tree the kernels compute
        on (``q`` of it is the tree coordinates). The robot itself when nothing mimics."""
        if not self.coupled:
            return self
        from dataclasses import replace

        return replace(self, joints=tuple(replace(j, mimic=None) for j in self.joints))

    @property
    def home(self) -> np.ndarray:
        """Reference joint values from the robot file, shape (dof,) [rad or m]."""
        return np.array([v for j in self.joints if j.mimic is None for v in j.reference], dtype=float)

    @property
    def limits(self) -> np.ndarray:
        """Lower and upper limit of each variable, shape (dof, 2) [rad or m]."""
        return np.array([lim for j in self.joints if j.mimic is None for lim in j.variable_limits],
                        dtype=float).reshape(-1, 2)

    @property
    def joint_types(self) -> tuple[JointType, ...]:
        return tuple(j.type for j in self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """One name a joint: its own ``name`` or ``joint<i>`` (1-based)."""
        return tuple(j.name or f"joint{i}" for i, j in enumerate(self.joints, start=1))

    @cached_property
    def link_names(self) -> tuple[str, ...]:
        """One name a link: its own ``name`` (the URDF link name of an import) or
        ``link<i>`` (1-based)."""
        return tuple(l.name or f"link{i}" for i, l in enumerate(self.links, start=1))

    @cached_property
    def variable_names(self) -> tuple[str, ...]:
        """One name an entry of ``q``: a named R or P joint's name (the URDF joint name of
        an import); else ``theta1``, ``h3``, ``phi1`` (variable and 1-based joint), and
        ``<name>.theta``, ``<name>.phi`` for a named S joint. Mimic joints have none; a
        floating base gives its seven first: ``x, y, z, qx, qy, qz, qw`` (prefixed by the
        free joint's name and a dot when it has one)."""
        out = []
        for i, j in enumerate(self.joints, start=1):
            if j.mimic is not None:
                continue
            if j.type is JointType.X:
                out += [f"{j.name}.{v}" if j.name else v for v in j.type.variables]
            elif j.name and j.type.nvars == 1:
                out.append(j.name)
            else:
                out += [f"{j.name}.{v}" if j.name else f"{v}{i}" for v in j.type.variables]
        return tuple(out)

    @cached_property
    def velocity_names(self) -> tuple[str, ...]:
        """One name an entry of ``qd``, ``qdd`` and ``tau``: ``variable_names`` but for a
        floating base, whose six are ``vx, vy, vz, wx, wy, wz`` (its frame's axes)."""
        if not self.floating:
            return self.variable_names
        j = self.joints[0]
        return tuple(f"{j.name}.{v}" if j.name else v for v in j.type.velocities) + self.variable_names[7:]

    @cached_property
    def joint_of_variable(self) -> tuple[int, ...]:
        """The joint (0-based) of each entry of ``q``."""
        return tuple(i for i, j in enumerate(self.joints) if j.mimic is None for _ in range(j.type.nvars))

    @property
    def is_revolute_variable(self) -> np.ndarray:
        """Boolean mask, shape (dof,): True where the variable is an angle."""
        return np.array([v not in ("h", "x", "y", "z", "qx", "qy", "qz", "qw") for j in self.joints if j.mimic is None
                         for v in j.type.variables], dtype=bool)

    @property
    def is_angular_velocity(self) -> np.ndarray:
        """Boolean mask, shape (nv,): True where the entry of qd (and of tau) is angular
        (rad/s, and N m in tau); ``is_revolute_variable`` but for a floating base."""
        if not self.floating:
            return self.is_revolute_variable
        return np.concatenate([[False] * 3 + [True] * 3, self.is_revolute_variable[7:]]).astype(bool)

    @property
    def total_mass(self) -> float:
        """Sum of link masses and payload [kg]."""
        return float(sum(l.mass for l in self.links) + self.payload)
