"""The application's model: state in, values out, no browser.

:class:`AppModel` holds what the user has entered (the robot file as a document in the
file's units, the joint state) and answers with values computed by cbkit's public
functions: the readouts of the 3-D view, the drawing's geometry, the trajectory of one
moving joint, the dynamic sweep of both formulations, the kinematic-space curves, the
engines' cross-check at the current state, and the files it writes. It has no numerics
of its own; the viser interface (:mod:`cbkit.app.ui`) only shows what it returns.

Units: the table and the joint sliders are in the robot files' units (degrees, metres,
kg); every computed value is SI, as in the API (``docs/conventions.md``).
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from copy import deepcopy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cbkit import (CBKitError, Robot, RobotFileError, bundled_robots, dynamic_sweep, forward_kinematics,
                   inverse_dynamics, kinematic_spaces, mass_matrix, robot_from_toml, robot_to_toml)
from cbkit.drawing import link_polyline, loop_segments, save_drawing
from cbkit.errors import InputError
from cbkit.loops import (DOF, FOLLOW_STEP_DEG, FOLLOW_STEPS, AssemblyError, acceleration_closure, assemble,
                         assembly_modes, closure_residual, degrees_of_freedom, follow, held_rates, held_variables,
                         mechanism_problems, pose_distance, velocity_closure, wrap_passive)
from cbkit.robotfile import bundled_mechanisms
from cbkit.model import JointType
from cbkit.files import MAX_MODEL_BYTES, carries_mark, read_regular_file, write_text_atomic
from cbkit.validation.live import CrossCheck, LiveCheck

__all__ = ["AppModel", "Visual", "MESH_SUFFIXES", "Readouts", "Scene", "Trajectory", "CrossCheck", "ReplaceRefused", "ROBOT_FILE_MARK",
           "JOINT_KEYS", "TREE_KEYS", "TOP_KEYS", "parse_field", "MAX_APP_JOINTS", "MAX_PATH_CHARS", "NO_LIMIT_RANGE",
           "shown_name", "EVERY_LEAF", "Closure", "ASSEMBLY_STEP_DEG", "ASSEMBLY_STEPS", "MODE_GUESSES"]

#: the first line of every robot file the app writes: what lets it replace its own files
#: without asking (a file without it is the user's, and is replaced only when they say so)
ROBOT_FILE_MARK = "# written by cbkit app"

#: the fields of the table, per joint type, in the robot file's keys and units (X: a
#: floating base, the free root joint of a URDF loaded with its base freed)
JOINT_KEYS = {
    "R": ("theta", "h", "r", "alpha", "beta", "limits", "mass", "mu", "com", "inertia"),
    "P": ("theta", "h", "r", "alpha", "beta", "limits", "mass", "mu", "com", "inertia"),
    "S": ("theta", "a", "phi", "alpha", "beta", "limits", "phi_limits", "mass", "mu", "com", "inertia"),
    "F": ("theta", "h", "r", "alpha", "beta", "mass", "mu", "com", "inertia"),
    "X": ("mass", "mu", "com", "inertia"),
}
#: the tree's columns, shown first in every joint of a robot that has any of them (a
#: whole robot: names, the parent link, the mimic coupling; ``mimic`` of R and P only)
TREE_KEYS = ("name", "link", "parent", "mimic")
#: the floating base's quaternion (kept unit, at its reference): no sliders
_QUATERNION = ("qx", "qy", "qz", "qw")
#: a slider's range for a floating base's position, which has no limits [m]
FREE_RANGE = 2.0
#: the robot-wide fields of the form
TOP_KEYS = ("name", "gravity", "payload")
_LISTS = {"limits": 2, "phi_limits": 2, "com": 3, "inertia": 6}
_PROBLEM = re.compile(r"^(?:joint (\d+), )?key '([^']+)': (.*)$", re.S)
#: the moving joint's trajectory is drawn through this many points of its range
TRAJECTORY_STEPS = 61
#: the most joints the app takes (URDF joints, or C-B joints of a robot file): each is a
#: folder of fields and a slider in the page, and every change recomputes them all; a
#: bigger robot is refused when loaded (the command line takes it), so that one request
#: never stops the server answering (a 2000-deep tree did)
MAX_APP_JOINTS = 256
#: the longest path a file field takes (Linux's PATH_MAX); longer is refused in one line
MAX_PATH_CHARS = 4096
#: a slider's range for a joint the file gives no limits (a URDF's continuous joint, or a
#: revolute one without <limit>): +-180 deg about 0, labelled "no limit" [deg]
NO_LIMIT_RANGE = 180.0
#: the frame picker's entry that follows every leaf with mass (a tree's default)
EVERY_LEAF = "every leaf with mass"
#: a mechanism's slider move is assembled in steps of at most this much of an angle [deg]
#: (of a length: 1/100 of its slider's range), each warm-started from the step before, so
#: that the assembly mode follows the motion (a jump of the actuated values can land
#: Newton on the other branch)
ASSEMBLY_STEP_DEG = FOLLOW_STEP_DEG
#: at most this many steps a move (a longer move takes longer steps)
ASSEMBLY_STEPS = FOLLOW_STEPS
#: the seeded guesses of the passive joints that :meth:`AppModel.assembly_modes` tries
MODE_GUESSES = 24


def _held(robot: Robot) -> list[int]:
    """:func:`cbkit.loops.held_variables` as a list (the app indexes with it)."""
    return list(held_variables(robot))


def _held_rates(robot: Robot) -> list[int]:
    """:func:`cbkit.loops.held_rates` as a list."""
    return list(held_rates(robot))


@dataclass(frozen=True, eq=False)
class Closure:
    """A mechanism's loops at the current state (:meth:`AppModel.closure`).

    Attributes
    ----------
    residual : float
        The closure residual's largest entry at q [m or rad] (``cbkit.closure_residual``).
    loops : dict of str to float
        Each loop's largest residual entry.
    dof : DOF
        ``cbkit.degrees_of_freedom`` at q (Grübler, mobility, the redundant equations).
    passive : dict of str to float
        The passive joint variables, as assembled (SI: rad or m).
    problem : str or None
        Why the last move was refused (the loop and its residual), None when it assembled.
    """

    residual: float
    loops: dict
    dof: DOF
    passive: dict
    problem: str | None = None


def shown_name(name) -> str:
    """A name from a file as the app shows it: control characters (C0, DEL, C1: a CSI
    would drive a terminal) written as escapes, the rest as it is. The page escapes
    HTML where it shows it (``html.escape``); this is the text it escapes."""
    text = str(name)
    return "".join(ch if ch.isprintable() or ch == " " else f"\\x{ord(ch):02x}" if ord(ch) < 256 else
                   f"\\u{ord(ch):04x}" for ch in text)


def _short(text: str, limit: int = 80) -> str:
    """A user's text for a message: at most ``limit`` characters, escaped."""
    text = shown_name(text)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text):,} characters)"


class ReplaceRefused(CBKitError):
    """The file exists and cbkit did not write it: replace it only if the user says so."""

    def __init__(self, path: Path):
        self.path = Path(path)
        super().__init__(f"{path}: exists and was not written by cbkit; confirm to replace it")


def parse_field(key: str, text: str) -> Any:
    """A form field's text as the robot file would hold it: a number, a list of numbers,
    a string. Text that is not a number is kept as typed, so that the robot file's own
    parser reports it (``must be a number, got str 'abc'``): one set of rules for the
    form and the file. An empty field is a missing key."""
    text = text.strip()
    if key in ("name", "type", "source", "link"):
        return text or None if key == "link" else text
    if text == "":
        return None
    if key == "parent":  # a link number (0 the base) or a link name
        return int(text) if text.isdigit() else text
    if key == "mimic":  # "leader, multiplier, offset": the leader a joint number or name
        parts = [p.strip() for p in text.strip("{}[]() ").split(",")]
        out: dict = {"joint": int(parts[0]) if parts[0].isdigit() else parts[0]}
        for name, part in zip(("multiplier", "offset"), parts[1:3]):
            try:
                out[name] = float(part)
            except ValueError:
                out[name] = part
        if len(parts) > 3:
            out["extra"] = ", ".join(parts[3:])  # the parser names what it does not know
        return out

    def one(t: str) -> Any:
        try:
            return float(t)
        except ValueError:
            return t

    if key in _LISTS:
        parts = [p for p in re.split(r"[,\s;]+", text.strip("[]() ")) if p]
        return [one(p) for p in parts]
    return one(text)


def _show_value(value: Any) -> str:
    """A document value as the form shows it."""
    if value is None:
        return ""
    if isinstance(value, dict):  # mimic
        return ", ".join(_show_value(value.get(k)) for k in ("joint", "multiplier", "offset") if k in value)
    if isinstance(value, list):
        return ", ".join(_show_value(v) for v in value)
    if isinstance(value, float):
        return f"{value:.12g}"
    return str(value)


class Readouts:
    """The live values at one state (SI, base frame); see :meth:`AppModel.readouts`.

    Attributes
    ----------
    q, qd, qdd : ndarray, shape (dof,)
        The state [rad or m, /s, /s^2].
    points : dict of str to tuple of ndarray
        Per frame followed (:meth:`AppModel.followed_frames`; a chain's end effector is
        ``"end effector"``): its origin's position [m], velocity [m/s] and acceleration
        [m/s^2], base frame.
    position, velocity, acceleration : ndarray, shape (3,)
        The first followed frame's (a chain's end effector: ``positions[-1]``...).
    exact, thesis : Dynamics
        ``inverse_dynamics`` of the exact and of the thesis' formulation (tau, forces,
        moments of every joint); ``thesis`` is None on a floating base, which the thesis'
        formulation does not describe. A mechanism's: its spanning tree's.
    closure : Closure or None
        A mechanism's loops (:meth:`AppModel.closure`); None without loops.
    """

    def __init__(self, q, qd, qdd, points, exact, thesis, closure=None):
        self.q, self.qd, self.qdd = q, qd, qdd
        self.points = points
        self.position, self.velocity, self.acceleration = next(iter(points.values()))
        self.exact, self.thesis = exact, thesis
        self.closure = closure


def _frame_motion(robot: Robot, k, frame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration (..., 3) of a frame's origin in computed
    kinematics ``k``: a C-B frame's from ``k`` itself, a named frame's or a link's by
    :mod:`cbkit.kinematics` (its point on the link, from the link's motion)."""
    from cbkit.kinematics import frame_motion, resolve_frame

    H, v, a = frame_motion(k, resolve_frame(robot, frame))
    return H[..., :3, 3], v, a


@dataclass(frozen=True, eq=False)
class Scene:
    """What the 3-D view draws at one state (``cbkit draw``'s elements), base frame [m].

    Attributes
    ----------
    frames : ndarray, shape (n+1, 4, 4)
        C-B frames 1..n+1.
    links : list of ndarray, shape (k, 3)
        Each link's polyline (:func:`cbkit.drawing.link_polyline`).
    coms : ndarray, shape (n, 3)
        Centres of mass of the links.
    joint_types : tuple of str
    size : float
        The drawing's scale (0.12 of its span), for triads and axes [m].
    followed : ndarray, shape (k, 3)
        The origins of the frames the readouts follow (:meth:`AppModel.followed_frames`).
    loops : dict of str to ndarray, shape (2, 3)
        A mechanism's loop closures, each from its first frame's origin to its second's
        (:func:`cbkit.drawing.loop_segments`: length 0 when a point loop is closed).
    """

    frames: np.ndarray
    links: list
    coms: np.ndarray
    joint_types: tuple
    size: float
    followed: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    loops: dict = field(default_factory=dict)

    @property
    def end_effector(self) -> np.ndarray:
        return self.frames[-1, :3, 3]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The end effector (or the readouts' first frame, ``frame``) while one variable
    runs through its range, the others held (RaMIP's kinematic analysis). Arrays of
    shape (steps, 3), base frame, SI."""

    variable: str
    values: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    frame: str = "end effector"
    q: np.ndarray | None = None  # a mechanism's: the assembled poses (NaN rows out of reach)


#: the mesh files the app reads for a URDF's visuals (trimesh reads them)
MESH_SUFFIXES = (".stl", ".dae", ".obj", ".ply", ".glb", ".gltf", ".off")


@dataclass(frozen=True, eq=False)
class Visual:
    """One ``<visual>`` of the URDF, placed on the robot's frame of its link.

    Attributes
    ----------
    name : str
        A unique name (``link/index``).
    frame : str
        The URDF link it belongs to (a named frame of the robot, or one of its links).
    origin : ndarray, shape (4, 4)
        The visual in that link's frame [m].
    kind : {"mesh", "box", "cylinder", "sphere"}
    size : tuple of float
        The box's dimensions, the cylinder's (radius, length), the sphere's (radius,),
        or the mesh's scale (x, y, z).
    file : Path or None
        The mesh file found (None for a primitive).
    color : tuple of float
        RGBA, 0..1 (the material's, else grey).
    """

    name: str
    frame: str
    origin: np.ndarray
    kind: str
    size: tuple
    file: Path | None = None
    color: tuple = (0.7, 0.7, 0.72, 1.0)


class AppModel:
    """The application's state and what it computes from it.

    Parameters
    ----------
    robot : str or Path, optional
        A bundled name, a robot file or a URDF (``cincinnati_t3`` by default).
    root : str or Path, optional
        The folder the file fields (load, save, export, outputs) are kept in: a path
        outside it (``/etc/shadow``, ``out/../x.toml``, a link leading out) is refused
        before anything is read or written, and a relative path is relative to it. None:
        anywhere, relative to the working folder (the app on loopback). The robot given
        here (the command line's) is not held to it.
    base_link, tip_link, floating : optional
        For a URDF ``robot``: as :meth:`load`.
    """

    def __init__(self, robot: str | Path | None = None, *, root: str | Path | None = None,
                 base_link: str | None = None, tip_link: str | None = None, floating: bool = False):
        self.errors: dict[tuple[int | None, str], str] = {}
        self.source: Path | None = None
        self.bundled: str | None = None  # the bundled robot's name, when one is loaded
        self.root: Path | None = None if root is None else Path(root).resolve()
        self._engines: LiveCheck | None = None  # the engines of the live check, loaded once per robot
        self.urdf = None  # the URDF loaded (yourdfpy's), for its visuals and its joints' limits
        self.urdf_folder: Path | None = None  # where its mesh files are looked for
        self.follow = None  # the frame picker's choice: None the default (:meth:`followed_frames`)
        self._load(robot or "cincinnati_t3", base_link, tip_link, floating, held=False)

    # ------------------------------------------------------------------ paths
    def resolve_path(self, text: str | Path, what: str = "file") -> Path:
        """The path a file field names, checked before anything is read or written: at
        most :data:`MAX_PATH_CHARS` characters, no NUL, and with :attr:`root` inside it
        (links followed; ``~`` not expanded there). One line naming the path and why.

        Raises
        ------
        InputError
        """
        text = str(text).strip()
        if not text:
            raise InputError(f"no {what} given")
        if len(text) > MAX_PATH_CHARS or any(len(part.encode("utf-8", "surrogateescape")) > 255
                                             for part in text.split("/")):
            raise InputError(f"{_short(text, 60)}: too long for a path (at most {MAX_PATH_CHARS:,} characters, "
                             "255 bytes a name)")
        if "\0" in text or any(not (ch.isprintable() or ch == " ") for ch in text):
            raise InputError(f"{_short(text)}: a path with control characters")
        if self.root is None:
            return Path(text).expanduser()
        path = Path(text)
        full = Path(os.path.realpath(self.root / path))  # absolute stays absolute; links followed
        if full != self.root and self.root not in full.parents:
            raise InputError(f"{_short(text)}: outside the folder the app reads and writes in ({self.root}); "
                             "give a path inside it")
        return full

    # ------------------------------------------------------------------ input data
    def load(self, spec: str | Path, tip_link: str | None = None, floating: bool = False,
             base_link: str | None = None) -> Robot:
        """Load a bundled robot, a robot file or a URDF (:func:`cbkit.load_robot`): a
        URDF whole, its tree and mimic joints kept, unless ``tip_link`` cuts one chain
        out of it; ``floating`` frees its base. The table and state follow. A path is
        held to :attr:`root`; a file is read only if regular and at most
        :data:`~cbkit.files.MAX_MODEL_BYTES`; a robot of more than
        :data:`MAX_APP_JOINTS` joints is refused."""
        return self._load(spec, base_link, tip_link, floating, held=True)

    def _load(self, spec, base_link, tip_link, floating, held: bool) -> Robot:
        from cbkit.converters.models import is_urdf, load_model

        # a bundled name (the thesis' robots; the mechanisms, as cbkit.load_robot reads
        # them: unless a file of that name lies in the working folder)
        bundled = isinstance(spec, str) and (spec in bundled_robots() or (
            spec in bundled_mechanisms() and not Path(spec).exists()))
        urdf = not bundled and is_urdf(str(spec))
        if floating and not urdf:
            raise InputError(f"{_short(str(spec))}: only a URDF's base can be freed here (a robot file's base, "
                             "and a bundled robot's or mechanism's, is as its file gives it)")
        path = None
        if not bundled:
            path = self.resolve_path(spec, "robot file") if held else Path(spec)
            data = read_regular_file(path, "URDF" if urdf else "robot file")  # a pipe or a huge file: refused
            _check_size(str(path), data, urdf)
        robot = load_model(spec if bundled else str(path), base_link=base_link if urdf else None,
                           tip_link=tip_link if urdf else None, floating=floating)
        info = None
        if urdf:  # read: its visuals and its joints' limits as the file gives them
            from cbkit.converters.urdf_reader import parse_urdf

            info = parse_urdf(data)[0]
        _check_joints(str(spec) if bundled else str(path), robot)
        _check_mechanism(str(spec) if bundled else str(path), robot)
        self.source = None if bundled else path
        self.bundled = spec if bundled else None
        self.urdf, self.urdf_folder = info, (path.parent if urdf else None)
        self._visuals = None
        self._set_robot(robot, fresh=True)
        return robot

    def load_text(self, text: str | bytes, filename: str, tip_link: str | None = None, floating: bool = False) -> Robot:
        """An uploaded file, parsed by the same strict parsers as a file on disk, after
        the same checks: at most :data:`~cbkit.files.MAX_MODEL_BYTES` (before it is
        decoded or parsed), UTF-8, at most :data:`MAX_APP_JOINTS` joints."""
        label = _short(Path(str(filename)).name or "upload")
        data = text.encode("utf-8") if isinstance(text, str) else bytes(text)
        if len(data) > MAX_MODEL_BYTES:
            raise InputError(f"{label}: {len(data):,} bytes; a robot file or URDF is at most {MAX_MODEL_BYTES:,} "
                             "bytes (MAX_MODEL_BYTES)")
        urdf = str(filename).lower().endswith(".urdf")
        _check_size(label, data, urdf)
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            raise InputError(f"{label}: not UTF-8 text") from None
        info = None
        if urdf:
            from cbkit import from_urdf
            from cbkit.converters.urdf_reader import parse_urdf

            robot = from_urdf(text, tip_link=tip_link, name=Path(str(filename)).stem or "upload", floating=floating)
            info = parse_urdf(data)[0]
        else:
            if floating:
                raise InputError(f"{label}: only a URDF's base can be freed here (a robot file's base is fixed)")
            robot = robot_from_toml(text, label)
        _check_joints(label, robot)
        _check_mechanism(label, robot)
        self.source = None
        self.bundled = None
        self.urdf, self.urdf_folder = info, None  # an upload has no folder: its meshes cannot be found
        self._set_robot(robot, fresh=True)
        return robot

    def _set_robot(self, robot: Robot, fresh: bool) -> None:
        old = getattr(self, "robot", None)
        self.robot = robot
        if fresh:
            self.document = tomllib.loads(robot_to_toml(robot))
            self.errors = {}
        self._engines = None
        if fresh or (self.follow is not None and self.follow not in self.frame_choices()):
            self.follow = None
        if fresh or old is None or old.dof != robot.dof:
            self.q = robot.home.copy()
            self.qd = np.ones(robot.dof)  # the thesis' "unity" rates and accelerations
            self.qdd = np.ones(robot.dof)
        else:
            self.q = np.clip(self.q, robot.limits[:, 0], robot.limits[:, 1])
        self.problem = None  # a mechanism's last refused move (the loop and its residual)
        self._modes = None  # the assembly modes found at the current actuated values (next_mode)
        self._trajectories = {}  # a mechanism's trajectories, assembled along the motion (by key)
        if robot.loops:
            self._close(self.q if not fresh and old is not None and old.dof == robot.dof else None)

    @property
    def editable(self) -> bool:
        """Whether the table can be edited: not for a floating base, which robot files do
        not hold (its table is shown; Export URDF writes it)."""
        return not self.robot.floating

    @property
    def is_tree(self) -> bool:
        """A whole robot: its joints have names, parents or couplings (the table shows
        those columns)."""
        return any(k in e for e in self.document["joints"] for k in TREE_KEYS)

    def joint_keys(self, joint: int) -> tuple[str, ...]:
        """The form's fields of ``joint`` (1-based): the tree's columns of a whole robot
        (:data:`TREE_KEYS`), then its type's :data:`JOINT_KEYS`."""
        jtype = str(self.document["joints"][joint - 1].get("type"))
        tree = tuple(k for k in TREE_KEYS if k != "mimic" or jtype in ("R", "P")) if self.is_tree else ()
        if jtype == "X":
            tree = tuple(k for k in tree if k in ("name", "link"))
        return tree + JOINT_KEYS.get(jtype, ())

    def field_text(self, joint: int | None, key: str) -> str:
        """The form's text of a field: ``joint`` 1-based, or None for the robot's."""
        table = self.document if joint is None else self.document["joints"][joint - 1]
        return _show_value(table.get(key))

    def set_field(self, joint: int | None, key: str, text: str) -> bool:
        """Enter a field's text; the robot file's parser checks the whole document.

        Returns True when the document is a valid robot (which then replaces the
        robot); else the problems are in :attr:`errors` by ``(joint, key)`` and the last
        valid robot stays. Nothing typed is dropped: the document keeps the text.
        """
        if not self.editable:
            raise InputError(f"{self.robot.name}: a floating base's table is not edited here (robot files hold "
                             "fixed bases); load the URDF without freeing its base to edit it")
        table = self.document if joint is None else self.document["joints"][joint - 1]
        value = parse_field(key, text)
        if value is None or value == []:
            table.pop(key, None)
        else:
            table[key] = value
        return self._revalidate()

    def set_joint_type(self, joint: int, jtype: str) -> bool:
        """Change a joint's type, mapping its keys (R/P <-> S: a = hypot(h, r))."""
        entry = self.document["joints"][joint - 1]
        old = entry.get("type")
        entry["type"] = jtype
        if jtype == "S" and old != "S":
            entry["a"] = math.hypot(float(entry.pop("h", 0.0) or 0.0), float(entry.pop("r", 0.0) or 0.0))
            entry.setdefault("phi", 0.0)
            entry.setdefault("phi_limits", [-90.0, 90.0])
        elif jtype != "S" and old == "S":
            entry["h"], entry["r"] = 0.0, float(entry.pop("a", 0.0) or 0.0)
            entry.pop("phi", None)
            entry.pop("phi_limits", None)
        if jtype == "F":
            entry.pop("limits", None)
        elif "limits" not in entry:
            entry["limits"] = [-1.0, 1.0] if jtype == "P" else [-180.0, 180.0]
        if jtype == "P" and old != "P":
            h = float(entry.get("h", 0.0) or 0.0)
            entry["limits"] = [min(h, 0.0), max(h, 1.0)]
        return self._revalidate()

    def add_joint(self) -> bool:
        """Append a copy of the last joint."""
        self.document["joints"].append(deepcopy(self.document["joints"][-1]))
        return self._revalidate()

    def remove_joint(self, joint: int) -> bool:
        """Remove a joint (1-based); the last one stays."""
        if len(self.document["joints"]) > 1:
            del self.document["joints"][joint - 1]
        return self._revalidate()

    def document_text(self) -> str:
        """The document as robot-file text (what Save writes)."""
        import tomli_w

        return tomli_w.dumps(self.document)

    def _revalidate(self) -> bool:
        try:
            robot = robot_from_toml(self.document_text(), "the table")
        except RobotFileError as exc:
            self.errors = {}
            for n, problem in enumerate(exc.problems):
                m = _PROBLEM.match(problem)
                if m:
                    where = int(m.group(1)) if m.group(1) else None
                    self.errors.setdefault((where, m.group(2)), m.group(3))
                else:  # a problem of the [sweep] or [spaces] tables: shown above the form
                    self.errors[(None, f"problem {n + 1}")] = problem
            return False
        problems = mechanism_problems(robot) if robot.loops else []
        if problems:  # a mechanism whose home pose does not assemble: the last valid robot stays
            self.errors = {(None, f"problem {n + 1}"): p for n, p in enumerate(problems)}
            return False
        self.errors = {}
        self._set_robot(robot, fresh=False)
        return True

    # ------------------------------------------------------------------ mechanisms
    @property
    def is_mechanism(self) -> bool:
        """Whether the robot has loop closures: its sliders are the actuated joints', each
        move is assembled (:func:`cbkit.assemble`), the passive joints follow."""
        return bool(self.robot.loops)

    def _close(self, guess) -> None:
        """Assemble the mechanism at its held values of ``guess`` from ``guess`` (a table
        edit: the pose before it), else from the home pose; complete the rates and
        accelerations (:meth:`_complete_rates`). A pose that cannot be assembled from
        either keeps ``q`` and says so in :attr:`problem`."""
        r = self.robot
        held = _held(r)
        for start in ([] if guess is None else [guess]) + [r.home]:
            try:
                self.q = self._wrapped(assemble(r, np.asarray(start)[held], start))
                self.problem = None
                break
            except AssemblyError as exc:
                self.problem = f"{shown_name(r.name)}: the pose does not assemble: {_loop_part(exc)}"
        self._complete_rates(self.qd[_held_rates(r)], self.qdd[_held_rates(r)])

    def _complete_rates(self, qd_held, qdd_held) -> None:
        """The full rates and accelerations of the closed mechanism from the held ones
        (:func:`cbkit.loops.velocity_closure`, :func:`~cbkit.loops.acceleration_closure`)."""
        r = self.robot
        self.qd = velocity_closure(r, self.q, np.asarray(qd_held, dtype=float))
        self.qdd = acceleration_closure(r, self.q, self.qd, np.asarray(qdd_held, dtype=float))

    def _wrapped(self, q: np.ndarray) -> np.ndarray:
        """``q`` with each passive angle moved by whole turns into its limits
        (:func:`cbkit.loops.wrap_passive`)."""
        return wrap_passive(self.robot, q)

    def _assemble_to(self, target: np.ndarray) -> np.ndarray:
        """The mechanism assembled at the held values ``target``, followed from the
        current pose (:func:`cbkit.loops.follow`, in steps of at most
        :data:`ASSEMBLY_STEP_DEG` or 1/100 of a length's slider range), so that the
        assembly mode follows the motion. Raises the :class:`~cbkit.loops.AssemblyError`
        of a pose out of reach."""
        r = self.robot
        scale = [math.radians(ASSEMBLY_STEP_DEG) if r.is_revolute_variable[k] else
                 max(float(np.ptp(self.slider_limits(k))) / 100, 1e-9) for k in _held(r)]
        q, followed = follow(r, self.q, target, scale=scale)
        if not followed:
            self._trajectories = {}  # a jump: perhaps into another assembly mode
        return q

    def closure(self) -> Closure | None:
        """The loops at the current state (residual, degrees of freedom, the passive joints'
        values, the last refused move), None for a robot without loops."""
        r = self.robot
        if not r.loops:
            return None
        res = np.abs(closure_residual(r, self.q))
        per, k = {}, 0
        for loop in r.loops:
            per[loop.name] = float(res[k:k + loop.equations].max(initial=0.0))
            k += loop.equations
        held = set(_held(r))
        passive = {r.variable_names[k]: float(self.q[k]) for k in range(r.nq) if k not in held}
        return Closure(float(res.max(initial=0.0)), per, degrees_of_freedom(r, self.q), passive, self.problem)

    def reset_pose(self) -> None:
        """Back to the home pose, assembled (the file's assembly mode)."""
        self.problem = None
        self._modes = None
        self._trajectories = {}
        self.q = self.robot.home.copy()
        if self.is_mechanism:
            self._close(None)

    def assembly_modes(self) -> list[np.ndarray]:
        """The distinct assembly modes at the current actuated values, the current pose
        first (:func:`cbkit.loops.assembly_modes`, :data:`MODE_GUESSES` seeded guesses),
        kept while the actuated values stay."""
        r = self.robot
        if not r.loops:
            return [self.q.copy()]
        key = tuple(self.q[_held(r)])
        if self._modes is None or self._modes[0] != key:
            self._modes = (key, assembly_modes(r, self.q, guesses=MODE_GUESSES))
        return self._modes[1]

    def _distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """:func:`cbkit.loops.pose_distance` [rad or m]."""
        return pose_distance(self.robot, a, b)

    def next_mode(self) -> bool:
        """Switch to the next assembly mode at the current actuated values
        (:meth:`assembly_modes`, in turn); False when the search found no other."""
        modes = self.assembly_modes()
        if len(modes) < 2:
            return False
        at = min(range(len(modes)), key=lambda i: self._distance(modes[i], self.q))
        qd_held, qdd_held = self.qd[_held_rates(self.robot)], self.qdd[_held_rates(self.robot)]
        self.q = modes[(at + 1) % len(modes)].copy()
        self._complete_rates(qd_held, qdd_held)
        self.problem = None
        self._trajectories = {}
        return True

    # ------------------------------------------------------------------ state
    def variable_units(self) -> list[str]:
        return ["deg" if a else "m" for a in self.robot.is_revolute_variable]

    def slider_variables(self) -> list[int]:
        """The entries of ``q`` (0-based) that get a slider: all but a floating base's
        quaternion, which stays unit at its reference."""
        r = self.robot
        skip = set(range(3, 7)) if r.floating else set()
        shown = _held(r) if r.loops else range(r.nq)  # a mechanism: the actuated joints (and a free base)
        return [k for k in shown if k not in skip]

    def rate_variables(self) -> list[int]:
        """The entries of ``qd`` that get a rate field: all, or a mechanism's held ones
        (the others follow by the velocity closure)."""
        return _held_rates(self.robot) if self.robot.loops else list(range(self.robot.dof))

    def unlimited(self, k: int) -> bool:
        """Whether the file gives variable k (0-based) no limits: a floating base's
        position, or a URDF joint that is continuous or has no ``<limit>`` (cbkit gives it
        +-pi; its slider spans :data:`NO_LIMIT_RANGE` and says "no limit")."""
        r = self.robot
        if r.floating and k < 7:
            return True
        if self.urdf is None:
            return False
        joint = self.urdf.joint_map.get(r.variable_names[k])
        return joint is not None and (joint.type == "continuous" or (joint.type == "revolute" and joint.limit is None))

    def slider_limits(self, k: int) -> tuple[float, float]:
        """Variable k's range in file units: the file's limits (degrees, metres); a
        joint without limits (:meth:`unlimited`) +-:data:`NO_LIMIT_RANGE` deg about 0,
        a floating base's position :data:`FREE_RANGE` m about its reference."""
        r = self.robot
        if r.floating and k < 3:
            ref = float(r.home[k])
            return ref - FREE_RANGE, ref + FREE_RANGE
        if self.unlimited(k) and r.is_revolute_variable[k]:
            return -NO_LIMIT_RANGE, NO_LIMIT_RANGE
        lo, hi = (math.degrees(x) if r.is_revolute_variable[k] else float(x) for x in r.limits[k])
        ref = float(r.home[k])
        return (lo if math.isfinite(lo) else ref - FREE_RANGE), (hi if math.isfinite(hi) else ref + FREE_RANGE)

    def slider_label(self, k: int) -> str:
        """Variable k's slider label: its name, unit, and "no limit" where the file has none."""
        r = self.robot
        unit, name = self.variable_units()[k], shown_name(r.variable_names[k])
        if self.unlimited(k):
            return f"{name} [{unit}, no limit]"
        if self.urdf is not None and r.is_revolute_variable[k]:  # the file's numbers, in its radians
            lo, hi = r.limits[k]
            return f"{name} [deg; file {lo:.6g} .. {hi:.6g} rad]"
        return f"{name} [{unit}]"

    # ------------------------------------------------------------------ frames
    def frame_choices(self) -> list[str]:
        """What the frame picker offers: for a chain the end effector (C-B frame n+1) first;
        for a tree :data:`EVERY_LEAF` first; then every named frame (an imported robot's
        URDF links) and every link, by name."""
        r = self.robot
        first = [self._ee_label()] if r.is_chain else [EVERY_LEAF]
        names = [f.name for f in r.frames]
        names += [n for n in r.link_names if n not in set(names)]
        return first + [n for n in names if n not in first]

    def _ee_label(self) -> str:
        return f"end effector (C-B frame {self.robot.n + 1})"

    def set_follow(self, choice: str | None) -> None:
        """The frame(s) the readouts and the trajectory follow: a choice of
        :meth:`frame_choices` (None: the default, its first)."""
        if choice is not None and choice not in self.frame_choices():
            raise InputError(f"{shown_name(self.robot.name)}: no frame named {_short(str(choice))}")
        self.follow = None if choice in (None, self.frame_choices()[0]) else choice

    def default_frames(self) -> list[str]:
        """A tree's default frames: every leaf link with mass that a joint moves (a link
        fixed to the base, as Tiago's laser, moves with no joint: its readouts would be
        constant), by the URDF name of its last frame; else every moved leaf; else the
        last link. A parallel mechanism's: the link that most of its loops close on, when
        one link carries two or more loops' frames and no other as many (the Delta's and
        the Stewart platform's platform: its origin the end effector)."""
        r = self.robot
        platform = _platform(r)
        if platform is not None:
            return [r.link_names[platform]]
        moved = [i for i in r.leaves
                 if any(r.joints[j].type not in (JointType.F, JointType.X) for j in r.ancestors[i])]
        heavy = [i for i in moved if r.links[i].mass > 0]
        chosen = heavy or moved or [r.n - 1]
        by_link: dict[int, str] = {}
        for f in r.frames:  # the last named frame on a link: the URDF leaf fused into it
            by_link[f.link] = f.name
        return [by_link.get(i, r.link_names[i]) for i in chosen]

    def followed_frames(self) -> list:
        """The frames the readouts follow now: names (a tree's or the picker's choice), or
        ``[None]`` for a chain's end effector (C-B frame n+1)."""
        if self.follow is not None:
            return [self.follow]
        return [None] if self.robot.is_chain else self.default_frames()

    def rate_units(self) -> list[str]:
        """Units of ``qd`` entries in the fields (deg/s or m/s; a floating base's six
        are m/s and deg/s in its frame)."""
        return ["deg" if a else "m" for a in self.robot.is_angular_velocity]

    def set_variable(self, k: int, value: float) -> None:
        """Variable k (0-based) in file units (deg, or m for h), clipped to its limits.

        A mechanism's (:attr:`is_mechanism`): an actuated variable (or a free base's
        position) within its slider's range, else refused in one line; the mechanism is
        then assembled there, followed from the current pose (:meth:`_assemble_to`), and
        the rates completed. A pose that cannot be assembled keeps the last one that
        could, and :attr:`problem` names the loop and its residual."""
        r = self.robot
        name = shown_name(r.variable_names[k]) if isinstance(k, int) and 0 <= k < r.nq else None
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(
                value):
            raise InputError(f"{name or 'a variable'}: a joint value must be a finite number, got {_short(repr(value))}")
        if not r.loops:
            x = math.radians(value) if r.is_revolute_variable[k] else float(value)
            lo, hi = r.limits[k]
            self.q[k] = min(max(x, lo), hi)
            return
        if k not in self.slider_variables():
            raise InputError(f"{shown_name(r.name)}: {name} is a passive joint: it follows the actuated ones "
                             f"({', '.join(shown_name(r.variable_names[j]) for j in self.slider_variables())})")
        lo, hi = self.slider_limits(k)
        unit = self.variable_units()[k]
        if not lo <= value <= hi:
            raise InputError(f"{shown_name(r.name)}: {name} = {value:.6g} {unit} is outside its range "
                             f"{lo:.6g} .. {hi:.6g} {unit}")
        held = _held(r)
        target = self.q[held].copy()
        target[held.index(k)] = math.radians(value) if r.is_revolute_variable[k] else float(value)
        qd_held, qdd_held = self.qd[_held_rates(r)], self.qdd[_held_rates(r)]
        try:
            q = self._assemble_to(target)
        except AssemblyError as exc:
            last = self.file_units(self.q)[k]
            self.problem = (f"{name} = {value:.6g} {unit}: the mechanism cannot be assembled: {_loop_part(exc)}; "
                            f"it stays at the last pose that assembles ({name} = {last:.6g} {unit})")
            return
        self.q = self._wrapped(q)
        self.problem = None
        self._complete_rates(qd_held, qdd_held)

    def set_rate(self, k: int, rate: float, acceleration: float) -> None:
        """Rate and acceleration of entry k of ``qd`` (``velocity_names[k]``) in file units
        (deg/s, deg/s^2 or m/s, m/s^2)."""
        f = math.radians(1.0) if self.robot.is_angular_velocity[k] else 1.0
        if not (math.isfinite(rate) and math.isfinite(acceleration)):
            raise CBKitError(f"{self.robot.velocity_names[k]}: rate and acceleration must be finite")
        if not self.robot.loops:
            self.qd[k], self.qdd[k] = rate * f, acceleration * f
            return
        held = _held_rates(self.robot)
        if k not in held:
            raise InputError(f"{shown_name(self.robot.name)}: {shown_name(self.robot.velocity_names[k])} is a passive "
                             "joint's rate: it follows the actuated ones (the velocity closure)")
        qd_held, qdd_held = self.qd[held], self.qdd[held]
        qd_held[held.index(k)], qdd_held[held.index(k)] = rate * f, acceleration * f
        self._complete_rates(qd_held, qdd_held)

    def file_units(self, x: np.ndarray) -> np.ndarray:
        """SI joint values to the sliders' units (deg, or m for h)."""
        return np.where(self.robot.is_revolute_variable, np.rad2deg(x), x)

    def rate_file_units(self, x: np.ndarray) -> np.ndarray:
        """SI rates (or accelerations), shape (dof,), to the fields' units (deg/s, m/s)."""
        return np.where(self.robot.is_angular_velocity, np.rad2deg(x), x)

    # ------------------------------------------------------------------ values out
    def readouts(self) -> Readouts:
        """The followed frames' positions, velocities, accelerations (a chain's end
        effector, a tree's leaves with mass, or the picked frame); joint wrenches and tau
        of the exact and the thesis formulation, at the current state."""
        r, q, qd, qdd = self.robot, self.q.copy(), self.qd.copy(), self.qdd.copy()
        frames = self.followed_frames()
        kin = forward_kinematics(r, q, qd, qdd, links=any(f is not None for f in frames))
        points = {("end effector" if f is None else f): _frame_motion(r, kin, f) for f in frames}
        return Readouts(q, qd, qdd, points, inverse_dynamics(r, q, qd, qdd, formulation="exact"),
                        None if r.floating else inverse_dynamics(r, q, qd, qdd, formulation="thesis"), self.closure())

    def scene(self) -> Scene:
        """The drawing at the current state (the elements ``cbkit draw`` draws)."""
        kin = forward_kinematics(self.robot, self.q)
        frames = kin.frames
        root = kin.link_frames[0, :3, 3] if self.robot.floating else None
        lines = link_polyline(self.robot, frames, root)
        span = max(float(np.ptp(np.concatenate(lines + [frames[:, :3, 3]]), axis=0).max()), 1e-6)
        followed = np.array([_frame_motion(self.robot, kin, f)[0] for f in self.followed_frames()])
        loops = loop_segments(self.robot, self.q) if self.robot.loops else {}
        return Scene(frames, lines, kin.com_positions, tuple(t.value for t in self.robot.joint_types), 0.12 * span,
                     followed, loops)

    def trajectory(self, variable: str | int, steps: int = TRAJECTORY_STEPS) -> Trajectory:
        """The end effector (a tree's: the readouts' first frame) while ``variable`` (name or 0-based index) runs from its lower
        to its upper limit, the other variables, rates and accelerations as now."""
        k = variable if isinstance(variable, int) else self.robot.variable_names.index(variable)
        lo, hi = self.slider_limits(k)  # a floating base's position: about its reference
        if self.robot.is_revolute_variable[k]:
            lo, hi = math.radians(lo), math.radians(hi)
        frame = self.followed_frames()[0]  # the readouts' first frame
        if self.robot.loops:
            return self._mechanism_trajectory(k, np.linspace(lo, hi, steps), frame)
        Q = np.tile(self.q, (steps, 1))
        Q[:, k] = np.linspace(lo, hi, steps)
        kin = forward_kinematics(self.robot, Q, np.tile(self.qd, (steps, 1)), np.tile(self.qdd, (steps, 1)),
                                 links=frame is not None)
        p, v, a = _frame_motion(self.robot, kin, frame)
        return Trajectory(self.robot.variable_names[k], Q[:, k], p, v, a, "end effector" if frame is None else frame)

    def _mechanism_trajectory(self, k: int, values: np.ndarray, frame) -> Trajectory:
        """A mechanism's trajectory: assembled at each value, followed from the current
        pose up and down the range (the current assembly mode), the rates completed by
        the closures; NaN where the mechanism cannot be assembled (beyond the first
        value out of reach on either side). Kept while the other held values, the held
        rates and the followed frame are the same (a move of variable k itself does not
        change its trajectory)."""
        r = self.robot
        held, rates = _held(r), _held_rates(r)
        if k not in held:
            raise InputError(f"{shown_name(r.name)}: {shown_name(r.variable_names[k])} is a passive joint; a "
                             "trajectory moves an actuated one")
        others = tuple(float(self.q[j]) for j in held if j != k)
        key = (k, others, tuple(self.qd[rates]), tuple(self.qdd[rates]), frame, len(values))
        if key in self._trajectories:
            return self._trajectories[key]
        steps = len(values)
        Q = np.full((steps, r.nq), np.nan)
        at = int(np.argmin(np.abs(values - self.q[k])))
        before = next((t for t in self._trajectories.values() if t.variable == r.variable_names[k]
                       and len(t.values) == steps and t.q is not None and np.isfinite(t.q).all()), None)
        if before is not None:  # the last curve of this variable as the guesses: one batched solve
            target = np.tile(self.q[held], (steps, 1))
            target[:, held.index(k)] = values
            try:
                Q = assemble(r, target, before.q)
                if self._distance(assemble(r, self.q[held], Q[at]), self.q) > 1e-6:  # not the pose's mode
                    raise AssemblyError("another assembly mode")
                before = True
            except AssemblyError:
                Q, before = np.full((steps, r.nq), np.nan), None
        for order in () if before else (range(at, steps), range(at - 1, -1, -1)):
            q = self.q
            for s in order:
                target = q[held].copy()
                target[held.index(k)] = values[s]
                try:
                    q = assemble(r, target, q)
                except AssemblyError:
                    break
                Q[s] = q
        ok = np.isfinite(Q).all(axis=1)
        p, v, a = (np.full((steps, 3), np.nan) for _ in range(3))
        if ok.any():
            qd = velocity_closure(r, Q[ok], np.tile(self.qd[rates], (int(ok.sum()), 1)))
            qdd = acceleration_closure(r, Q[ok], qd, np.tile(self.qdd[rates], (int(ok.sum()), 1)))
            kin = forward_kinematics(r, Q[ok], qd, qdd, links=frame is not None)
            p[ok], v[ok], a[ok] = _frame_motion(r, kin, frame)
        out = Trajectory(r.variable_names[k], values, p, v, a, "end effector" if frame is None else frame, Q)
        if len(self._trajectories) > 16:
            self._trajectories.clear()
        self._trajectories[key] = out
        return out

    def sweep(self, variable: str | None = None, steps: int | None = None) -> dict:
        """The dynamic sweep of one variable (:func:`cbkit.dynamic_sweep`), both
        formulations, by name: ``{"thesis": Sweep, "exact": Sweep}`` (only ``"exact"`` on a
        floating base)."""
        forms = ("exact",) if self.robot.floating else ("thesis", "exact")  # the thesis': fixed bases
        return {f: dynamic_sweep(self.robot, variable, steps=steps, formulation=f) for f in forms}

    def spaces(self):
        """The thesis' kinematic-space curves (:func:`cbkit.kinematic_spaces`), or None
        for a robot without a ``[spaces]`` table."""
        if self.robot.settings.spaces is None:
            return None
        return kinematic_spaces(self.robot, revolutions=2)

    def state(self) -> tuple:
        """``(robot, q, qd, qdd)`` now, copies: what :meth:`cross_check` may be given to
        check on another thread while the state moves on."""
        return self.robot, self.q.copy(), self.qd.copy(), self.qdd.copy()

    def cross_check(self, engines=None, state: tuple | None = None) -> CrossCheck:
        """Pinocchio's (and the other installed engines') tau and M at the current state
        (or at ``state``, from :meth:`state`) beside cbkit's, on the exported URDF
        (:class:`cbkit.validation.live.LiveCheck`: the suite's metric and tolerances, the
        diagnosis' findings where they disagree). The engines load once per robot."""
        wanted = None if engines is None else tuple(engines)
        if self._engines is None or self._engines.engines != wanted:
            self._engines = LiveCheck(wanted)
        r, q, qd, qdd = state or self.state()
        return self._engines.check(r, q, qd, qdd)

    # ------------------------------------------------------------------ visuals
    def visuals(self) -> tuple[list[Visual], list[str]]:
        """The URDF's visuals the app can draw, and one line for each it cannot (a mesh
        file missing, outside :attr:`root`, of an unknown kind, too big; an upload's
        meshes, which have no folder to be found in; a link cut off the chain). Empty
        for a robot file. Computed once per robot loaded."""
        if getattr(self, "_visuals", None) is not None and self._visuals[0] is self.robot:
            return self._visuals[1], self._visuals[2]
        from cbkit.kinematics import resolve_frame

        shown, problems = [], []
        robot = self.urdf.robot if self.urdf is not None else None
        colors = {m.name: m.color.rgba for m in (robot.materials if robot is not None else []) or []
                  if m.name and m.color is not None}
        for link in robot.links if robot is not None else []:
            for i, v in enumerate(link.visuals or []):
                label = f"{shown_name(link.name)}"
                try:
                    resolve_frame(self.robot, link.name)
                except CBKitError:
                    problems.append(f"{label}: not part of the robot loaded (cut off the chain); not drawn")
                    break
                g = v.geometry
                origin = np.eye(4) if v.origin is None else np.asarray(v.origin, dtype=float)
                rgba = None
                if v.material is not None:
                    rgba = v.material.color.rgba if v.material.color is not None else colors.get(v.material.name)
                color = tuple(float(c) for c in rgba) if rgba is not None else Visual.color
                name = f"{link.name}/{i}"
                if g is None:
                    continue
                if g.box is not None:
                    shown.append(Visual(name, link.name, origin, "box", tuple(map(float, g.box.size)), None, color))
                elif g.cylinder is not None:
                    shown.append(Visual(name, link.name, origin, "cylinder",
                                        (float(g.cylinder.radius), float(g.cylinder.length)), None, color))
                elif g.sphere is not None:
                    shown.append(Visual(name, link.name, origin, "sphere", (float(g.sphere.radius),), None, color))
                elif g.mesh is not None:
                    found = self._mesh_file(g.mesh.filename)
                    if isinstance(found, str):
                        problems.append(f"{label}: mesh {_short(g.mesh.filename)}: {found}; the stick figure shows it")
                        continue
                    scale = g.mesh.scale
                    scale = (1.0, 1.0, 1.0) if scale is None else tuple(float(x) for x in np.broadcast_to(scale, (3,)))
                    shown.append(Visual(name, link.name, origin, "mesh", scale, found, color))
        self._visuals = (self.robot, shown, problems)
        return shown, problems

    def _mesh_file(self, filename: str) -> Path | str:
        """A visual's mesh file: ``package://PKG/rest`` looked for as ROS does (each
        folder of ``ROS_PACKAGE_PATH``, then the URDF's folder and its parents: a folder
        named PKG, or one holding PKG), ``file://`` and plain paths from the URDF's
        folder. The file, or why not (a sentence)."""
        if self.urdf_folder is None:
            return "an uploaded URDF's meshes cannot be found (no folder); load the file by its path"
        text = str(filename)
        candidates: list[Path] = []
        if text.startswith("package://"):
            package, _, rest = text[len("package://"):].partition("/")
            roots = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
            roots += [self.urdf_folder, *self.urdf_folder.parents]
            for folder in roots:
                candidates += [folder / rest] if folder.name == package else []
                candidates.append(folder / package / rest)
        else:
            text = text[len("file://"):] if text.startswith("file://") else text
            candidates.append(self.urdf_folder / text)
        found = next((c for c in candidates if c.is_file()), None)
        if found is None:
            return "not found"
        if self.root is not None:
            real = Path(os.path.realpath(found))
            if real != self.root and self.root not in real.parents:
                return f"outside the folder the app reads in ({self.root}); not read"
        if found.suffix.lower() not in MESH_SUFFIXES:
            return f"not a mesh file the app reads ({', '.join(MESH_SUFFIXES)})"
        if found.stat().st_size > MAX_MODEL_BYTES:
            return f"more than {MAX_MODEL_BYTES:,} bytes"
        return found

    def visual_poses(self) -> dict[str, np.ndarray]:
        """Each drawable visual's pose (4, 4) in the base frame at the current state: its
        link's frame by cbkit's kinematics (:func:`cbkit.kinematics.frame_pose_of`), times
        the visual's origin."""
        from cbkit.kinematics import frame_pose_of, resolve_frame

        shown, _ = self.visuals()
        if not shown:
            return {}
        kin = forward_kinematics(self.robot, self.q)
        where = {v.frame: resolve_frame(self.robot, v.frame) for v in shown}
        poses = {f: frame_pose_of(kin, w) for f, w in where.items()}
        return {v.name: poses[v.frame] @ v.origin for v in shown}

    # ------------------------------------------------------------------ output
    def save(self, path: str | Path, *, replace: bool = False) -> Path:
        """Write the table as a robot file, complete or absent.

        The path is held to :attr:`root` (:meth:`resolve_path`); only a regular file (or
        nothing) is written: a pipe, a device or a folder there is refused at once. A file
        that exists and does not begin with :data:`ROBOT_FILE_MARK` is replaced only
        with ``replace=True`` (else :class:`ReplaceRefused`); an invalid table is not
        written (the :class:`~cbkit.errors.RobotFileError` names its problems).
        """
        path = self.resolve_path(path, "robot file to write")
        if self.robot.floating:
            raise InputError(f"{_short(str(path))}: a robot file holds a fixed base, and {shown_name(self.robot.name)}'s "
                             "is free; Export URDF writes it")
        if self.errors:
            raise RobotFileError(str(path), [m if k.startswith("problem ") else
                                             f"{'' if j is None else f'joint {j}, '}key '{k}': {m}"
                                             for (j, k), m in self.errors.items()])
        _check_replace(path, ROBOT_FILE_MARK, replace)
        text = f"{ROBOT_FILE_MARK}: {self.robot.name}\n" + robot_to_toml(self.robot)
        robot_from_toml(text, str(path))  # what is written reads back
        with _written(path):
            return write_text_atomic(path, text)

    def export_urdf(self, path: str | Path, *, replace: bool = False) -> Path:
        """Write the robot as URDF (:func:`cbkit.write_urdf`), with :meth:`save`'s checks
        of the path: a file cbkit did not write is replaced only with ``replace=True``
        (else :class:`ReplaceRefused`)."""
        from cbkit.converters.urdf import EXPORT_MARK, write_urdf

        path = self.resolve_path(path, "URDF to write")
        _check_replace(path, EXPORT_MARK, replace)
        with _written(path):
            return write_urdf(self.robot, path, force=replace)

    def write_outputs(self, folder: str | Path, variable: str | None = None, formats=("png", "svg")) -> list[Path]:
        """Figures (PNG and SVG) and tables (CSV) into ``folder`` (made if absent): the
        drawing at the current state, the end-effector trajectory of ``variable``, the
        dynamic sweep's force and moment figures of both formulations, and for the thesis
        robots the kinematic-space curves and projections."""
        out = self.resolve_path(folder, "folder for figures and tables")
        if out.exists() and not out.is_dir():
            raise CBKitError(f"{_short(str(out))}: exists and is not a folder")
        with _written(out):
            out.mkdir(parents=True, exist_ok=True)
            return self._write_outputs(out, variable, formats)

    def _write_outputs(self, out: Path, variable, formats) -> list[Path]:
        from cbkit.figures import sweep_figures
        from cbkit.sweep import sweep_figure_numbers, write_sweep_csv

        stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", self.robot.name).strip("_") or "robot"
        written = [save_drawing(self.robot, out / f"{stem}_pose.{fmt}", self.q) for fmt in formats]
        sweeps = self.sweep(variable)
        for f, s in sweeps.items():
            path = out / f"{stem}_sweep_{s.variable}_{f}.csv"
            write_sweep_csv(s, path)
            written.append(path)
        written += sweep_figures(sweeps, out, f"{stem}_sweep", sweep_figure_numbers(self.robot), formats=formats)
        traj = self.trajectory(variable or sweeps["exact"].variable)
        lines = ["value [rad or m],x [m],y [m],z [m],vx [m/s],vy [m/s],vz [m/s],ax [m/s2],ay [m/s2],az [m/s2]"]
        for s in range(len(traj.values)):
            row = [traj.values[s], *traj.positions[s], *traj.velocities[s], *traj.accelerations[s]]
            lines.append(",".join(repr(float(v)) for v in row))
        written.append(write_text_atomic(out / f"{stem}_trajectory_{traj.variable}.csv", "\n".join(lines) + "\n"))
        spaces = self.spaces()
        if spaces is not None:
            from cbkit.space_figures import projection_figures
            from cbkit.spaces import write_curves_csv

            write_curves_csv(spaces, out / f"{stem}_curves.csv")
            written.append(out / f"{stem}_curves.csv")
            written += projection_figures(spaces, out, stem, formats=formats)
        return written


def _loop_part(exc: AssemblyError) -> str:
    """An assembly error's reason without the robot's name it begins with (the page names
    the robot): ``cannot assemble loop 'coupler': residual ...``."""
    text = " ".join(str(exc).split())
    head, sep, rest = text.partition(": ")
    return rest if sep and rest.startswith("cannot assemble") else text


def _check_replace(path: Path, mark: str, replace: bool) -> None:
    """A file to write: nothing there, or a regular file (a pipe would block the read of
    its mark, and every later save behind it), which is replaced only if cbkit wrote it
    or the user says so."""
    import stat

    try:
        st = os.stat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise InputError(f"{_short(str(path))}: cannot write: {exc.strerror or 'error'}") from None
    if not stat.S_ISREG(st.st_mode):
        from cbkit.files import file_kind

        raise InputError(f"{_short(str(path))}: {file_kind(st.st_mode)}, not a regular file; the app writes regular "
                         "files only")
    if not replace and not carries_mark(path, mark):
        raise ReplaceRefused(path)


class _written:
    """An OS error while writing ``path`` as one line naming the user's path and the
    cause (never the temporary file's name, nor a traceback)."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if isinstance(exc, OSError):
            raise InputError(f"{_short(str(self.path))}: cannot write: {exc.strerror or 'error'}") from None
        return False


def _check_size(label: str, data: bytes, urdf: bool) -> None:
    """Refuse a file of more than :data:`MAX_APP_JOINTS` joints before it is parsed (its
    ``<joint`` elements, or its ``[[joints]]`` tables, counted in the bytes)."""
    count = data.count(b"<joint") if urdf else data.count(b"[[joints]]")
    if count > MAX_APP_JOINTS:
        raise InputError(f"{label}: {count:,} joints; the app shows at most {MAX_APP_JOINTS} (MAX_APP_JOINTS), "
                         "each a row of the table and a slider; cbkit's commands (fk, compare, ...) take it")


def _platform(robot: Robot) -> int | None:
    """The link (0-based) that two or more loops close on and no other link as many (a
    parallel robot's moving platform), or None."""
    on = {f.name: f.link for f in robot.frames}
    on.update({name: i for i, name in enumerate(robot.link_names)})
    count: dict[int, int] = {}
    for loop in robot.loops:
        for link in {on.get(f) for f in loop.frames} - {None, -1}:
            count[link] = count.get(link, 0) + 1
    ranked = sorted(count.items(), key=lambda item: -item[1])
    if ranked and ranked[0][1] >= 2 and (len(ranked) == 1 or ranked[1][1] < ranked[0][1]):
        return ranked[0][0]
    return None


def _check_mechanism(label: str, robot: Robot) -> None:
    """Refuse a mechanism that does not work at its home pose (it does not assemble there,
    or its closures remove every degree of freedom): one line naming the loop
    (:func:`cbkit.loops.mechanism_problems`, as ``cbkit table`` does)."""
    problems = mechanism_problems(robot) if robot.loops else []
    if problems:
        raise InputError(f"{label}: " + "; ".join(problems))


def _check_joints(label: str, robot: Robot) -> None:
    if robot.n > 2 * MAX_APP_JOINTS:  # a URDF's joints become at most two C-B joints each
        raise InputError(f"{label}: {robot.n:,} C-B joints; the app shows at most {2 * MAX_APP_JOINTS}; cbkit's "
                         "commands (fk, compare, ...) take it")
