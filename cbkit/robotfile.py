"""Robot files: TOML in the thesis' units (degrees, metres, kg), SI inside.

The format is fixed in ``docs/conventions.md`` ("Robot files"). :func:`load_robot` takes a
bundled name or a path; :func:`robot_from_toml` and :func:`robot_to_toml` read and write
text. Every problem of a file is collected and raised together as one
:class:`~cbkit.errors.RobotFileError` naming the file, the joint (1-based) and the key.
Loading, writing and loading again gives an identical robot: angles are written as the
shortest decimal whose conversion to radians gives back the stored value exactly. (A
robot made in code may hold a radian value that no float of degrees converts to; its
first write moves that angle by one ulp, and it is exact from then on.)
"""

from __future__ import annotations

import math
from dataclasses import replace
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from .errors import ModelError, RobotFileError, RobotNotFoundError
from .files import MAX_MODEL_BYTES
from .model import Frame, Joint, JointType, Link, Loop, Mimic, Robot, mass_property_problems, name_problem
from .settings import MAX_SWEEP_STEPS, PROJECTIONS, SHADES, SPACES, CurveSettings, Settings, SpacesSettings, SweepSettings, View

__all__ = ["read_robot_file", "bundled_robots", "bundled_mechanisms", "robot_from_toml", "robot_to_toml", "write_robot", "MAX_JOINTS",
           "MAX_SWEEP_STEPS"]

_TOP_KEYS = {"name", "source", "gravity", "payload", "joints", "sweep", "spaces", "frames", "loops", "actuated"}
_LOOP_KEYS = {"name", "type", "frames", "length", "joints", "ratio", "offset"}
_TREE_KEYS = {"parent", "link", "mimic"}  # of every joint: trees, link names, couplings
_FRAME_KEYS = {"name", "link", "xyz", "rpy"}
#: the most joints (C-B links, fixed ones included) of a robot file, URDF or DH table
#: cbkit reads (real robots have tens to hundreds; 10,000 load in about 7 s)
MAX_JOINTS = 10_000
_SWEEP_KEYS = {"variable", "steps", "values", "figures"}
_SPACES_KEYS = {"source", "base", "base_value", "section", "fixed", "projections", "views", "curves", "figures"}
_VIEW_KEYS = {"figure", "space", "viewpoint", "shade", "section"}
_LINK_KEYS = {"mass", "inertia", "mu", "com"}
_JOINT_KEYS = {
    JointType.R: {"type", "name", "theta", "h", "r", "alpha", "beta", "limits"},
    JointType.P: {"type", "name", "theta", "h", "r", "alpha", "beta", "limits"},
    JointType.S: {"type", "name", "theta", "a", "phi", "alpha", "beta", "limits", "phi_limits"},
    JointType.F: {"type", "name", "theta", "h", "r", "alpha", "beta"},
    # a free root (floating base): no C-B parameter moves it, but the writer states them (all 0)
    JointType.X: {"type", "name", "theta", "h", "r", "alpha", "beta", "limits"},
    # a universal joint: theta, then alpha (its second variable's reference); its axes cross (no r)
    JointType.U: {"type", "name", "theta", "h", "alpha", "beta", "limits", "alpha_limits"},
}
_OPTIONAL = {"name", "mu", "com"}
_ANGLES = {"theta", "alpha", "beta", "phi"}  # degrees in the file


def _rad(deg: float) -> float:
    return math.radians(deg)


def _deg(rad: float) -> float:
    """The shortest decimal number of degrees that converts back to ``rad`` exactly.

    Tries short decimals of ``degrees(rad)``, then its neighbouring floats; where no
    float of degrees converts to ``rad`` exactly, the one that comes closest.
    """
    raw = math.degrees(rad)
    for digits in range(12, 18):
        cand = float(f"{raw:.{digits}g}")
        if _rad(cand) == rad:
            return cand
    near = [raw]
    up = down = raw
    for _ in range(4):
        up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
        near += [up, down]
    return min(near, key=lambda d: (abs(_rad(d) - rad), near.index(d)))


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite_number(v: Any) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond any float
        return False


def _show(v: Any) -> str:
    """A value for a message, cut short (a file may hold a 400-digit number)."""
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _name_problem(value: str) -> str | None:
    """What is wrong with a name (of the robot, a joint, a link, a frame), or None: the
    one rule of :func:`cbkit.model.name_problem` (no empty or blank name, no control
    character, C0 or C1, which no report, figure title or engine takes as it is)."""
    return name_problem(value)


class _Collector:
    """Gathers every problem of one file before anything is raised."""

    def __init__(self) -> None:
        self.problems: list[str] = []

    def add(self, where: str, key: str, message: str) -> None:
        self.problems.append(f"{where}key '{key}': {message}")

    def name(self, where: str, key: str, value: Any) -> bool:
        """Reports a bad name (see :func:`_name_problem`); True when it is good."""
        problem = _name_problem(value) if isinstance(value, str) else None
        if problem:
            self.add(where, key, problem)
        return problem is None

    def number(self, table: dict, key: str, where: str, required: bool = True) -> float | None:
        if key not in table:
            if required:
                self.add(where, key, "is missing")
            return None
        v = table[key]
        if not _is_number(v):
            self.add(where, key, f"must be a number, got {type(v).__name__} {_show(v)}")
            return None
        if not _finite_number(v):
            self.add(where, key, f"must be finite, got {_show(v)}")
            return None
        return float(v)

    def numbers(self, table: dict, key: str, where: str, length: int, required: bool = True) -> tuple[float, ...] | None:
        if key not in table:
            if required:
                self.add(where, key, "is missing")
            return None
        v = table[key]
        if not isinstance(v, list) or len(v) != length or not all(_is_number(x) for x in v):
            self.add(where, key, f"must be a list of {length} numbers, got {_show(v)}")
            return None
        if not all(_finite_number(x) for x in v):
            self.add(where, key, f"must be finite, got {_show(v)}")
            return None
        return tuple(float(x) for x in v)


def _physical_problems(link: Link) -> list[tuple[str, str]]:
    """Mass properties no body has, which a robot file must not give (a URDF import only
    warns of them): the not-fatal problems of :func:`cbkit.model.mass_property_problems`
    (rotational inertia without mass, principal moments that break the triangle
    inequality); the fatal ones the link itself refused."""
    return [(key, message) for key, message, fatal in mass_property_problems(link.mass, link.inertia) if not fatal]


def _reference_keys(joint: Joint) -> tuple[str, ...]:
    """The robot-file key of each variable's reference value."""
    return {JointType.R: ("theta",), JointType.P: ("h",), JointType.S: ("theta", "phi"), JointType.F: (),
            JointType.X: (), JointType.U: ("theta", "alpha")}[joint.type]  # a free root: its reference is the identity pose, no limits


def _read_joint(entry: Any, i: int, col: _Collector) -> tuple[Joint, Link] | None:
    where = f"joint {i}, "
    if not isinstance(entry, dict):
        col.problems.append(f"joint {i}: must be a table, got {entry!r}")
        return None
    tname = entry.get("type")
    try:
        jtype = JointType(tname)
    except ValueError:
        col.add(where, "type", f"must be one of 'R', 'P', 'S', 'F', 'X', 'U', got {tname!r}" if "type" in entry else "is missing")
        return None
    allowed = _JOINT_KEYS[jtype] | _LINK_KEYS | _TREE_KEYS
    for key in entry:
        if key not in allowed:
            col.add(where, key, f"is not a key of a {jtype.value} joint (allowed: {', '.join(sorted(allowed))})")
    values: dict[str, Any] = {}
    for key in sorted(_JOINT_KEYS[jtype] - {"type", "name", "limits", "phi_limits", "alpha_limits"}):
        v = col.number(entry, key, where)
        if v is not None:
            values[key] = _rad(v) if key in _ANGLES else v
    for key in ("limits", "phi_limits", "alpha_limits"):
        if key in _JOINT_KEYS[jtype]:
            lim = col.numbers(entry, key, where, 2)
            if lim is not None:
                values[key] = tuple(_rad(x) for x in lim) if (jtype is not JointType.P) else lim
    name = entry.get("name")
    if name is not None and not isinstance(name, str):
        col.add(where, "name", f"must be a string, got {name!r}")
        name = None
    elif name is not None:
        col.name(where, "name", name)
    mass = col.number(entry, "mass", where)
    inertia = col.numbers(entry, "inertia", where, 6)
    mu = col.number(entry, "mu", where, required=False)
    com = col.numbers(entry, "com", where, 3, required=False)
    if mu is None and com is None and "mu" not in entry and "com" not in entry:
        mu = 0.5  # the default of docs/conventions.md
    n_before = len(col.problems)
    joint = link = None
    reported = {key for key in ("limits", "phi_limits", "alpha_limits")
                if f"{where}key '{key}'" in " ".join(col.problems[n_before:])}
    for key in ("limits", "phi_limits", "alpha_limits"):
        lim = entry.get(key)
        if key in values and lim[0] > lim[1]:  # said in the file's units, not in radians
            col.add(where, key, f"lo > hi in {list(lim)!r}")
            reported.add(key)
    try:
        joint = Joint(type=jtype, name=name, **values)
    except ModelError as exc:
        for key, msg in exc.problems:
            if key not in reported and not (key in ("phi_limits", "alpha_limits") and key not in values and
                                            f"{where}key '{key}'" in " ".join(col.problems)):
                col.add(where, key, msg)
    except TypeError:
        pass  # a missing key, already reported
    if mass is not None and inertia is not None and ("mu" not in entry or mu is not None) and ("com" not in entry or com is not None):
        try:
            link = Link(mass=mass, inertia=inertia, mu=mu, com=com)
        except ModelError as exc:
            for key, msg in exc.problems:
                col.add(where, key, msg)
    if link is not None and "link" in entry:
        if not isinstance(entry["link"], str):
            col.add(where, "link", f"must be the link's name, a string, got {_show(entry['link'])}")
        elif col.name(where, "link", entry["link"]):
            try:
                link = replace(link, name=entry["link"])
            except ModelError as exc:
                for key, msg in exc.problems:
                    col.add(where, "link", msg)
    if link is not None:
        for key, msg in _physical_problems(link):
            col.add(where, key, msg)
    if joint is not None:
        for (lo, hi), value, key in zip(joint.variable_limits, joint.reference, _reference_keys(joint)):
            if not lo <= value <= hi:
                unit = (lambda x: x) if joint.type is JointType.P and key == "h" else math.degrees
                col.add(where, key, f"reference value {unit(value):g} is outside the limits "
                                    f"[{unit(lo):g}, {unit(hi):g}] ({'m' if unit is not math.degrees else 'deg'})")
    if joint is None or link is None or len(col.problems) > n_before:
        return None
    return joint, link


def _check_spaces(spaces: Any, names: list[str] | None, col: _Collector) -> None:
    """The kinematic-space table (thesis curve tables 2.2-2.6); see docs/spaces.md."""
    if not isinstance(spaces, dict):
        col.add("", "spaces", "must be a table")
        return
    for key in spaces:
        if key not in _SPACES_KEYS:
            col.add("spaces: ", key, f"is not a spaces key (allowed: {', '.join(sorted(_SPACES_KEYS))})")

    def variable(where: str, key: str, value: Any) -> None:
        if not isinstance(value, str) or (names is not None and value not in names):
            known = f" ({', '.join(names)})" if names is not None else ""
            col.add(where, key, f"must name a joint variable{known}, got {value!r}")

    def assignments(where: str, key: str, table: Any) -> None:
        if not isinstance(table, dict):
            col.add(where, key, "must be a table of variable = value")
            return
        for var, value in table.items():
            variable(where, f"{key}.{var}", var)
            if not _is_number(value) or not _finite_number(value):
                col.add(where, f"{key}.{var}", f"must be a finite number, got {value!r}")

    variable("spaces: ", "base", spaces.get("base"))
    col.number(spaces, "base_value", "spaces: ")
    if not isinstance(spaces.get("source", ""), str):
        col.add("spaces: ", "source", f"must be a string, got {_show(spaces['source'])}")
    for key in ("section",):
        sec = col.numbers(spaces, key, "spaces: ", 2, required=False)
        if sec is not None and sec[0] > sec[1]:
            col.add("spaces: ", key, f"lo > hi in {list(sec)!r}")
    assignments("spaces: ", "fixed", spaces.get("fixed", {}))
    figures = spaces.get("figures", {})
    if not isinstance(figures, dict) or any(k not in SPACES or not isinstance(v, str)
                                            for k, v in figures.items()):
        col.add("spaces: ", "figures", "must map workspace, velocity, acceleration to thesis figure numbers "
                f"(strings), got {figures!r}")
    proj = spaces.get("projections", ["xz", "yz"])
    if not isinstance(proj, list) or not all(p in PROJECTIONS for p in proj):
        col.add("spaces: ", "projections", f"must be a list of 'xz', 'yz', 'xy', got {proj!r}")
    views = spaces.get("views", [])
    if not isinstance(views, list):
        col.add("spaces: ", "views", f"must be an array of view tables, got {_show(views)}")
        views = []
    for k, view in enumerate(views, start=1):
        where = f"spaces, view {k}, "
        if not isinstance(view, dict):
            col.add(where, "view", "must be a table")
            continue
        for key in view:
            if key not in _VIEW_KEYS:
                col.add(where, key, f"is not a view key (allowed: {', '.join(sorted(_VIEW_KEYS))})")
        if view.get("space") not in SPACES:
            col.add(where, "space", f"must be workspace, velocity or acceleration, got {view.get('space')!r}")
        col.numbers(view, "viewpoint", where, 3)
        if "shade" in view and view["shade"] not in SHADES:
            col.add(where, "shade", f"must be one of {', '.join(SHADES)}, got {view['shade']!r}")
        if "figure" in view and not isinstance(view["figure"], str):
            col.add(where, "figure", f"must be the thesis' figure number, a string, got {_show(view['figure'])}")
        sec = col.numbers(view, "section", where, 2, required=False)
        if sec is not None and sec[0] > sec[1]:
            col.add(where, "section", f"lo > hi in {list(sec)!r}")
    curves = spaces.get("curves")
    if not isinstance(curves, list) or not curves:
        col.add("spaces: ", "curves", "must be a non-empty list of curve tables")
        return
    for k, curve in enumerate(curves, start=1):
        where = f"spaces, curve {k}, "
        if not isinstance(curve, dict):
            col.add(where, "curve", "must be a table")
            continue
        for key in curve:
            if key not in ("sweep", "range", "values"):
                col.add(where, key, "is not a curve key (allowed: range, sweep, values)")
        variable(where, "sweep", curve.get("sweep"))
        col.numbers(curve, "range", where, 2)
        assignments(where, "values", curve.get("values", {}))


def _link_ref(value: Any, where: str, key: str, link_index: dict[str, int], n: int, col: "_Collector") -> int | None:
    """A link given by number (1..n; 0 the base) or by name, as a 0-based index (-1 the
    base); None after reporting a bad one."""
    if isinstance(value, str):
        if value not in link_index:
            col.add(where, key, f"names a link {value!r} that does not exist (links: {', '.join(link_index)})")
            return None
        return link_index[value]
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= n:
        col.add(where, key, f"must be a link number 0..{n} (0 the base) or a link name, got {_show(value)}")
        return None
    return value - 1


def _read_tree(entries: list, parts: list, frame_entries: Any, col: "_Collector") -> tuple[list, list[Frame]]:
    """The tree keys of the joints (``parent``, ``mimic``) and the ``[[frames]]``, once every
    joint is read: they may name links and joints given anywhere in the file."""
    n = len(parts)
    names = [p[1].name or f"link{i}" for i, p in enumerate(parts, 1)]
    link_index = {nm: i for i, nm in enumerate(names)}
    joint_index = {p[0].name: i for i, p in enumerate(parts) if p[0].name}
    out = []
    for i, (entry, (joint, link)) in enumerate(zip(entries, parts), start=1):
        where = f"joint {i}, "
        changes: dict[str, Any] = {}
        if "parent" in entry:
            p = _link_ref(entry["parent"], where, "parent", link_index, n, col)
            if p is not None:
                changes["parent"] = p
        m = entry.get("mimic")
        if m is not None:
            if not isinstance(m, dict) or "joint" not in m or set(m) - {"joint", "multiplier", "offset"}:
                col.add(where, "mimic", "must be a table { joint = number or name, multiplier = ..., offset = ... }")
            else:
                lead = m["joint"]
                leader = joint_index.get(lead) if isinstance(lead, str) else (
                    lead - 1 if isinstance(lead, int) and not isinstance(lead, bool) and 1 <= lead <= n else None)
                mult, off = m.get("multiplier", 1.0), m.get("offset", 0.0)
                if leader is None:
                    col.add(where, "mimic", f"names a leader joint {_show(lead)} that does not exist")
                elif not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (mult, off)):
                    col.add(where, "mimic", "multiplier and offset must be finite numbers")
                else:
                    off = _rad(off) if joint.type is JointType.R else off
                    changes["mimic"] = Mimic(leader, float(mult), float(off))
        if changes:
            try:
                joint = replace(joint, **changes)
            except ModelError as exc:
                for key, msg in exc.problems:
                    col.add(where, key, msg)
        out.append((joint, link))
    frames: list[Frame] = []
    if not isinstance(frame_entries, list):
        col.add("", "frames", "must be an array of tables [[frames]]")
        return out, frames
    for i, e in enumerate(frame_entries, start=1):
        where = f"frame {i}, "
        if not isinstance(e, dict):
            col.add(where, "frame", "must be a table")
            continue
        for key in set(e) - _FRAME_KEYS:
            col.add(where, key, f"is not a frame key (allowed: {', '.join(sorted(_FRAME_KEYS))})")
        link = _link_ref(e.get("link", 0), where, "link", link_index, n, col)
        xyz = col.numbers(e, "xyz", where, 3, required=False) or (0.0, 0.0, 0.0)
        rpy = col.numbers(e, "rpy", where, 3, required=False) or (0.0, 0.0, 0.0)
        if not isinstance(e.get("name"), str):
            col.add(where, "name", "is missing" if "name" not in e else f"must be a string, got {_show(e['name'])}")
            continue
        if not col.name(where, "name", e["name"]):
            continue
        if link is None:
            continue
        try:
            frames.append(Frame(e["name"], link, _pose(xyz, [_rad(a) for a in rpy])))
        except ModelError as exc:
            for key, msg in exc.problems:
                col.add(where, key, msg)
    return out, frames


def _pose(xyz, rpy) -> np.ndarray:
    """The 4x4 transform of a translation and URDF roll-pitch-yaw angles [rad]:
    ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    T = np.eye(4)
    T[:3, :3] = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                 [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                 [-sp, cp * sr, cp * cr]]
    T[:3, 3] = xyz
    return T


def _rpy(T: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw [rad] of a rotation: the inverse of :func:`_pose`."""
    R = T[:3, :3]
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:  # gimbal: roll absorbs yaw
        return math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def robot_from_toml(text: str, path: str = "<string>") -> Robot:
    """Parse a robot file's text.

    Parameters
    ----------
    text : str
        TOML in the robot-file format of ``docs/conventions.md``.
    path : str
        Name used in error messages.

    Raises
    ------
    RobotFileError
        With every problem of the file, each naming the joint and the key.
    """
    if len(text) > MAX_MODEL_BYTES:
        raise RobotFileError(path, [f"{len(text):,} characters; a robot file is at most {MAX_MODEL_BYTES:,} "
                                    "(MAX_MODEL_BYTES)"])
    if text.count("[[joints]]") > MAX_JOINTS:  # before the parse: a huge file is refused at once
        raise RobotFileError(path, [f"key 'joints': {text.count('[[joints]]'):,} joints; a robot has at most "
                                    f"{MAX_JOINTS:,} (MAX_JOINTS)"])
    try:
        data = tomllib.loads(text.removeprefix("\ufeff"))  # a UTF-8 byte-order mark is accepted
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(path, [f"not valid TOML: {exc}"]) from None
    except RecursionError:
        raise RobotFileError(path, ["not valid TOML: arrays or tables nested too deeply"]) from None
    col = _Collector()
    for key in data:
        if key not in _TOP_KEYS:
            col.add("", key, f"is not a robot-file key (allowed: {', '.join(sorted(_TOP_KEYS))})")
    name = data.get("name")
    if not isinstance(name, str):
        col.add("", "name", "is missing" if name is None else f"must be a string, got {name!r}")
    else:
        col.name("", "name", name)
    source = data.get("source", "")
    if not isinstance(source, str):
        col.add("", "source", f"must be a string, got {source!r}")
    gravity = col.number(data, "gravity", "", required=False)
    payload = col.number(data, "payload", "", required=False)
    if payload is not None and payload < 0:
        col.add("", "payload", f"must be >= 0, got {payload!r}")
    entries = data.get("joints")
    parts = []
    if not isinstance(entries, list) or not entries:
        col.add("", "joints", "is missing: give at least one [[joints]] table" if entries is None else "must be an array of tables")
    elif len(entries) > MAX_JOINTS:
        raise RobotFileError(path, [f"key 'joints': {len(entries):,} joints; a robot has at most {MAX_JOINTS:,} "
                                    "(MAX_JOINTS)"])
    else:
        parts = [_read_joint(e, i, col) for i, e in enumerate(entries, start=1)]
    if "sweep" in data:
        _check_sweep(data["sweep"], None, col)
    if "spaces" in data:
        _check_spaces(data["spaces"], None, col)
    frames: list[Frame] = []
    if not col.problems:
        parts, frames = _read_tree(entries, parts, data.get("frames", []), col)
    if col.problems:
        raise RobotFileError(path, col.problems)
    try:
        robot = Robot(
            name=name,
            source=source,
            joints=tuple(p[0] for p in parts),
            links=tuple(p[1] for p in parts),
            gravity=9.81 if gravity is None else gravity,
            payload=0.0 if payload is None else payload,
            frames=tuple(frames),
        )
    except ModelError as exc:
        raise RobotFileError(path, [f"key '{key}': {msg}" for key, msg in exc.problems]) from None
    if "loops" in data or "actuated" in data:  # they name frames, links and variables: read on the robot
        robot = _with_loops(robot, data.get("loops", []), data.get("actuated"), path)
    # the analysis tables, now that the robot's variable names and units are known
    names = list(robot.variable_names)
    if "sweep" in data:
        _check_sweep(data["sweep"], names, col)
    if "spaces" in data:
        _check_spaces(data["spaces"], names, col)
    if col.problems:
        raise RobotFileError(path, col.problems)
    if "sweep" not in data and "spaces" not in data:
        return robot
    revolute = dict(zip(robot.variable_names, (bool(r) for r in robot.is_revolute_variable)))
    try:
        settings = Settings(sweep=_sweep_settings(data["sweep"], revolute) if "sweep" in data else None,
                            spaces=_spaces_settings(data["spaces"], revolute) if "spaces" in data else None)
        return replace(robot, settings=settings)
    except ModelError as exc:  # checked above; a backstop naming the key
        raise RobotFileError(path, [f"key '{key}': {msg}" for key, msg in exc.problems]) from None


def _with_loops(robot: Robot, entries: Any, actuated: Any, path: str) -> Robot:
    """The robot with its ``[[loops]]`` and ``[actuated]`` tables (every problem of them
    collected, each naming the loop and the key); a coupling's offset is in degrees when
    its follower is an angle."""
    col = _Collector()
    loops: list[Loop] = []
    revolute = dict(zip(robot.variable_names, (bool(r) for r in robot.is_revolute_variable)))
    if not isinstance(entries, list):
        col.add("", "loops", "must be an array of tables [[loops]]")
        entries = []
    for i, e in enumerate(entries, start=1):
        if not isinstance(e, dict):
            col.add(f"loop {i}, ", "loops", "must be a table")
            continue
        label = e.get("name")
        where = f"loop {label!r}, " if isinstance(label, str) and not name_problem(label) else f"loop {i}, "
        for key in set(e) - _LOOP_KEYS:
            col.add(where, key, f"is not a loop key (allowed: {', '.join(sorted(_LOOP_KEYS))})")
        if not isinstance(label, str):
            col.add(where, "name", "is missing" if label is None else f"must be a string, got {_show(label)}")
            continue
        kind = e.get("type")
        if not isinstance(kind, str):
            col.add(where, "type", "is missing" if kind is None else f"must be a string, got {_show(kind)}")
            continue
        args: dict[str, Any] = {"name": label, "type": kind}
        for key in ("frames", "joints"):
            if key in e:
                v = e[key]
                if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
                    col.add(where, key, f"must be a list of two names, got {_show(v)}")
                    continue
                args[key] = tuple(v)
        for key in ("length", "ratio", "offset"):
            if key in e:
                v = col.number(e, key, where)
                if v is not None:
                    args[key] = v
        joints = args.get("joints", ())
        if "offset" in args and len(joints) == 2 and revolute.get(joints[1], False):
            args["offset"] = _rad(args["offset"])
        try:
            loops.append(Loop(**args))
        except ModelError as exc:
            for key, msg in exc.problems:
                col.add(where, key, msg)
    names = None
    if actuated is not None:
        if not isinstance(actuated, dict) or set(actuated) - {"joints"} or "joints" not in actuated:
            col.add("", "actuated", "must be a table [actuated] with joints = [names]")
        elif not isinstance(actuated["joints"], list) or not all(isinstance(x, str) for x in actuated["joints"]):
            col.add("actuated, ", "joints", f"must be a list of joint names, got {_show(actuated['joints'])}")
        else:
            names = tuple(actuated["joints"])
    if col.problems:
        raise RobotFileError(path, col.problems)
    try:
        return replace(robot, loops=tuple(loops), actuated=names)
    except ModelError as exc:
        raise RobotFileError(path, [f"key '{key}': {msg}" for key, msg in exc.problems]) from None


def _loops_tables(robot: Robot) -> list[dict[str, Any]]:
    """The ``[[loops]]`` of a robot, in the file's units (the inverse of :func:`_with_loops`)."""
    revolute = dict(zip(robot.variable_names, (bool(r) for r in robot.is_revolute_variable)))
    out = []
    for loop in robot.loops:
        e: dict[str, Any] = {"name": loop.name, "type": loop.type}
        if loop.type == "coupling":
            e["joints"] = list(loop.joints)
            e["ratio"] = loop.ratio
            e["offset"] = _deg(loop.offset) if revolute.get(loop.joints[1], False) else loop.offset
        else:
            e["frames"] = list(loop.frames)
        if loop.length is not None:
            e["length"] = loop.length
        out.append(e)
    return out


def _check_sweep(sweep: Any, names: list[str] | None, col: _Collector) -> None:
    """The dynamic example's table (thesis section 3.3.3); variable names are checked
    when ``names`` (the robot's) are given."""
    if not isinstance(sweep, dict):
        col.add("", "sweep", "must be a table")
        return
    if names is None:
        for key in sweep:
            if key not in _SWEEP_KEYS:
                col.add("sweep: ", key, f"is not a sweep key (allowed: {', '.join(sorted(_SWEEP_KEYS))})")
    var = sweep.get("variable")
    if not isinstance(var, str) or (names is not None and var not in names):
        known = f" ({', '.join(names)})" if names is not None else ""
        col.add("sweep: ", "variable", f"must name a joint variable{known}, got {var!r}")
    values = sweep.get("values", {})
    if names is not None:
        for var_name in values:
            if var_name not in names:
                col.add("sweep: values: ", var_name, f"is not a joint variable ({', '.join(names)})")
        return
    steps = sweep.get("steps", 61)
    if not isinstance(steps, int) or isinstance(steps, bool) or not 2 <= steps <= MAX_SWEEP_STEPS:
        col.add("sweep: ", "steps", f"must be an integer from 2 to {MAX_SWEEP_STEPS}, got {_show(steps)}")
    if not isinstance(values, dict):
        col.add("sweep: ", "values", "must be a table of variable = value (deg, or m for h)")
    else:
        for var_name, value in values.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not _finite_number(value):
                col.add("sweep: values: ", var_name, f"must be a finite number, got {value!r}")
    figures = sweep.get("figures", ["", ""])
    if not (isinstance(figures, list) and len(figures) == 2 and all(isinstance(f, str) for f in figures)):
        col.add("sweep: ", "figures", f"must be two strings, the thesis' force and moment figures, got {figures!r}")


def _to_si(revolute: dict[str, bool], name: str, value: float) -> float:
    """A variable's value from the file's unit (deg, or m for h) to SI."""
    return _rad(value) if revolute[name] else float(value)


def _from_si(revolute: dict[str, bool], name: str, value: float) -> float:
    """A variable's value from SI to the file's unit, exactly (see :func:`_deg`)."""
    return _deg(value) if revolute[name] else value


def _sweep_settings(raw: dict, revolute: dict[str, bool]) -> SweepSettings:
    """The checked ``[sweep]`` table in SI."""
    return SweepSettings(
        variable=raw["variable"],
        steps=raw.get("steps", 61),
        values=tuple((k, _to_si(revolute, k, v)) for k, v in raw.get("values", {}).items()),
        figures=tuple(raw.get("figures", ("", ""))),
    )


def _spaces_settings(raw: dict, revolute: dict[str, bool]) -> SpacesSettings:
    """The checked ``[spaces]`` table in SI (the section in the base variable's unit)."""
    base = raw["base"]

    def pairs(table: dict) -> tuple[tuple[str, float], ...]:
        return tuple((k, _to_si(revolute, k, v)) for k, v in table.items())

    def base_range(value: Any) -> tuple[float, float] | None:
        return None if value is None else (_to_si(revolute, base, value[0]), _to_si(revolute, base, value[1]))

    return SpacesSettings(
        base=base,
        base_value=_to_si(revolute, base, raw["base_value"]),
        curves=tuple(CurveSettings(sweep=c["sweep"], range=(_to_si(revolute, c["sweep"], c["range"][0]),
                                                            _to_si(revolute, c["sweep"], c["range"][1])),
                                   values=pairs(c.get("values", {}))) for c in raw["curves"]),
        section=base_range(raw.get("section")),
        fixed=pairs(raw.get("fixed", {})),
        projections=tuple(raw.get("projections", ("xz", "yz"))),
        views=tuple(View(space=v["space"], viewpoint=tuple(v["viewpoint"]), figure=v.get("figure", ""),
                         shade=v.get("shade"), section=base_range(v.get("section"))) for v in raw.get("views", [])),
        figures=tuple(raw.get("figures", {}).items()),
        source=raw.get("source", ""),
    )


def _sweep_table(s: SweepSettings, revolute: dict[str, bool]) -> dict[str, Any]:
    """``[sweep]`` in the file's units: every key the file gave (steps always)."""
    out: dict[str, Any] = {"variable": s.variable, "steps": s.steps}
    if s.figures != ("", ""):
        out["figures"] = list(s.figures)
    if s.values:
        out["values"] = {k: _from_si(revolute, k, v) for k, v in s.values}
    return out


def _spaces_table(s: SpacesSettings, revolute: dict[str, bool]) -> dict[str, Any]:
    """``[spaces]`` in the file's units: every key the file gave (projections always)."""

    def base_range(pair: tuple[float, float]) -> list[float]:
        return [_from_si(revolute, s.base, x) for x in pair]

    out: dict[str, Any] = {}
    if s.source:
        out["source"] = s.source
    out["base"] = s.base
    out["base_value"] = _from_si(revolute, s.base, s.base_value)
    if s.section is not None:
        out["section"] = base_range(s.section)
    if s.fixed:
        out["fixed"] = {k: _from_si(revolute, k, v) for k, v in s.fixed}
    out["projections"] = list(s.projections)
    if s.figures:
        out["figures"] = dict(s.figures)
    views = []
    for v in s.views:
        view: dict[str, Any] = {"figure": v.figure} if v.figure else {}
        view["space"] = v.space
        view["viewpoint"] = list(v.viewpoint)
        if v.shade is not None:
            view["shade"] = v.shade
        if v.section is not None:
            view["section"] = base_range(v.section)
        views.append(view)
    if views:
        out["views"] = views
    curves = []
    for c in s.curves:
        curve: dict[str, Any] = {"sweep": c.sweep, "range": [_from_si(revolute, c.sweep, x) for x in c.range]}
        if c.values:
            curve["values"] = {k: _from_si(revolute, k, v) for k, v in c.values}
        curves.append(curve)
    out["curves"] = curves
    return out


def robot_to_toml(robot: Robot) -> str:
    """The robot as robot-file text (degrees, metres, kg); reads back identical."""
    doc: dict[str, Any] = {"name": robot.name}
    if robot.source:
        doc["source"] = robot.source
    doc["gravity"] = robot.gravity
    doc["payload"] = robot.payload
    revolute = dict(zip(robot.variable_names, (bool(r) for r in robot.is_revolute_variable)))
    if robot.settings.sweep is not None:
        doc["sweep"] = _sweep_table(robot.settings.sweep, revolute)
    if robot.settings.spaces is not None:
        doc["spaces"] = _spaces_table(robot.settings.spaces, revolute)
    joints = []
    for joint, link in zip(robot.joints, robot.links):
        e: dict[str, Any] = {"type": joint.type.value}
        if joint.name is not None:
            e["name"] = joint.name
        if link.name is not None:
            e["link"] = link.name
        if joint.parent is not None:
            p = joint.parent
            e["parent"] = robot.link_names[p] if p >= 0 and robot.links[p].name else p + 1
        if joint.mimic is not None:
            m = joint.mimic
            e["mimic"] = {"joint": robot.joints[m.leader].name or m.leader + 1, "multiplier": m.multiplier,
                          "offset": _deg(m.offset) if joint.type is JointType.R else m.offset}
        keys = {JointType.S: ("theta", "a", "phi", "alpha", "beta"), JointType.U: ("theta", "h", "alpha", "beta")}.get(
            joint.type, ("theta", "h", "r", "alpha", "beta"))
        for key in keys:
            v = getattr(joint, key)
            e[key] = _deg(v) if key in _ANGLES else v
        lim_conv = (lambda x: x) if joint.type is JointType.P else _deg
        if joint.type is not JointType.F:
            e["limits"] = [lim_conv(x) for x in joint.limits]
        if joint.phi_limits is not None:
            e["phi_limits"] = [_deg(x) for x in joint.phi_limits]
        if joint.alpha_limits is not None:
            e["alpha_limits"] = [_deg(x) for x in joint.alpha_limits]
        e["mass"] = link.mass
        e["inertia"] = list(link.inertia)
        if link.com is not None:
            e["com"] = list(link.com)
        else:
            e["mu"] = link.mu
        joints.append(e)
    doc["joints"] = joints
    if robot.frames:
        doc["frames"] = [{"name": f.name, "link": (robot.link_names[f.link] if robot.links[f.link].name else f.link + 1)
                          if f.link >= 0 else 0, "xyz": [float(v) for v in f.matrix[:3, 3]],
                          "rpy": [_deg(a) for a in _rpy(f.matrix)]} for f in robot.frames]
    if robot.loops:
        doc["loops"] = _loops_tables(robot)
    if robot.actuated is not None:
        doc["actuated"] = {"joints": list(robot.actuated)}
    return tomli_w.dumps(doc)


def write_robot(robot: Robot, path: str | Path) -> None:
    """Write the robot file ``path`` (see :func:`robot_to_toml`).

    Raises
    ------
    RobotFileError
        The text would not load back (a reference value outside its limits, say): the
        problems as loading would name them, nothing written. A robot file cbkit writes
        is one cbkit reads.
    """
    from .files import write_text_atomic

    text = robot_to_toml(robot)
    try:
        robot_from_toml(text, str(path))
    except RobotFileError as exc:
        raise RobotFileError(str(path), [f"not written, it would not load: {p}" for p in exc.problems]) from None
    write_text_atomic(path, text)


def bundled_robots() -> tuple[str, ...]:
    """Names of the robots shipped with cbkit (the thesis' five)."""
    root = resources.files("cbkit.robots")
    return tuple(sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml")))


def bundled_mechanisms() -> tuple[str, ...]:
    """Names of the closed-chain mechanisms shipped with cbkit (``robots/mechanisms/``: the
    four-bar, the slider-crank, the five-bar, the Delta, the Gough-Stewart platform, a Cassie-like knee); they
    load by name like the thesis' robots but are not among :func:`bundled_robots`."""
    root = resources.files("cbkit.robots") / "mechanisms"
    if not root.is_dir():
        return ()
    return tuple(sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml")))


def read_robot_file(name_or_path: str | Path) -> Robot:
    """Load a bundled robot by name (``"cincinnati_t3"``) or a robot file by path.

    Raises
    ------
    RobotNotFoundError
        Neither a bundled name nor an existing file.
    RobotFileError
        The file has problems (all of them are listed).
    """
    text_name = str(name_or_path)
    path = Path(text_name)
    # a bare bundled name is the bundled robot, even if a file of that name lies in the
    # working folder (write ./cincinnati_t3 for the file)
    bare = isinstance(name_or_path, str) and path.parent == Path(".") and not text_name.startswith(".")
    if bare and text_name in bundled_robots():
        res = resources.files("cbkit.robots") / f"{text_name}.toml"
        return robot_from_toml(res.read_text(encoding="utf-8"), f"{text_name}.toml (bundled)")
    if path.is_dir():
        raise RobotNotFoundError(f"{text_name}: is a folder, not a robot file")
    if path.exists():  # a regular file of at most MAX_MODEL_BYTES; a pipe or a device is refused, not read
        from .errors import InputError
        from .files import read_regular_file

        try:
            text = read_regular_file(path, "robot file").decode("utf-8")
        except InputError as exc:
            raise RobotFileError(text_name, [str(exc).removeprefix(f"{text_name}: ")]) from None
        except UnicodeDecodeError as exc:
            raise RobotFileError(text_name, [f"cannot be read: not UTF-8 text (byte {exc.start})"]) from None
        return robot_from_toml(text, text_name)
    if text_name in bundled_robots():
        res = resources.files("cbkit.robots") / f"{text_name}.toml"
        return robot_from_toml(res.read_text(encoding="utf-8"), f"{text_name}.toml (bundled)")
    if bare and text_name in bundled_mechanisms():
        res = resources.files("cbkit.robots") / "mechanisms" / f"{text_name}.toml"
        return robot_from_toml(res.read_text(encoding="utf-8"), f"mechanisms/{text_name}.toml (bundled)")
    if path.suffix == ".toml" or path.parent != Path("."):
        raise RobotNotFoundError(f"{text_name}: no such robot file")
    raise RobotNotFoundError(f"{text_name!r} is neither a robot file nor a bundled robot ({', '.join(bundled_robots())})")
