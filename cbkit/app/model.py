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
import re
import tomllib
from copy import deepcopy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cbkit import (CBKitError, Robot, RobotFileError, bundled_robots, dynamic_sweep, forward_kinematics,
                   inverse_dynamics, kinematic_spaces, mass_matrix, robot_from_toml, robot_to_toml)
from cbkit.drawing import link_polyline, save_drawing
from cbkit.errors import InputError
from cbkit.files import carries_mark, write_text_atomic

__all__ = ["AppModel", "Readouts", "Scene", "Trajectory", "CrossCheck", "ReplaceRefused", "ROBOT_FILE_MARK",
           "JOINT_KEYS", "TREE_KEYS", "TOP_KEYS", "parse_field"]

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
    position, velocity, acceleration : ndarray, shape (3,)
        The end effector's point [m, m/s, m/s^2] (``forward_kinematics(...).positions[-1]``...).
    exact, thesis : Dynamics
        ``inverse_dynamics`` of the exact and of the thesis' formulation (tau, forces,
        moments of every joint); ``thesis`` is None on a floating base, which the thesis'
        formulation does not describe.
    """

    def __init__(self, q, qd, qdd, kin, exact, thesis):
        self.q, self.qd, self.qdd = q, qd, qdd
        self.position = kin.positions[-1]
        self.velocity = kin.velocities[-1]
        self.acceleration = kin.accelerations[-1]
        self.exact, self.thesis = exact, thesis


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
    """

    frames: np.ndarray
    links: list
    coms: np.ndarray
    joint_types: tuple
    size: float

    @property
    def end_effector(self) -> np.ndarray:
        return self.frames[-1, :3, 3]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The end effector while one variable runs through its range, the others held
    (RaMIP's kinematic analysis). Arrays of shape (steps, 3), base frame, SI."""

    variable: str
    values: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


@dataclass(frozen=True, eq=False)
class CrossCheck:
    """Engines against cbkit at one state.

    Attributes
    ----------
    tau : dict of str to ndarray, shape (dof,)
        ``cbkit`` (exact formulation) and each engine that loaded, C-B order.
    mass_matrix : dict of str to ndarray, shape (dof, dof)
    errors : dict of str to dict of str to float
        Per engine: the validation metric's error of tau and M against cbkit.
    refused : dict of str to str
        Engines that could not load the exported URDF, and why.
    causes : tuple of str
        The diagnosis' findings that explain a disagreement (empty when they agree).
    """

    tau: dict
    mass_matrix: dict
    errors: dict
    refused: dict
    causes: tuple = ()
    tolerance: dict = field(default_factory=dict)

    @property
    def agree(self) -> bool:
        from cbkit.validation.tolerances import within  # the one rule: finite and <= (a NaN never agrees)

        return bool(self.errors) and all(within(e[k], self.tolerance[k]) for e in self.errors.values() for k in e)

    @property
    def badge(self) -> str:
        if not self.errors:
            return "no engine could load the robot: " + "; ".join(f"{k}: {v}" for k, v in self.refused.items())
        if self.agree:
            worst = max(v for e in self.errors.values() for v in e.values())
            return f"agree ({', '.join(self.errors)}; largest error {worst:.1e})"
        return "disagree: " + ("; ".join(self.causes) if self.causes else "no known cause (please report it)")


class AppModel:
    """The application's state and what it computes from it.

    Parameters
    ----------
    robot : str or Path, optional
        A bundled name, a robot file or a URDF (``cincinnati_t3`` by default).
    """

    def __init__(self, robot: str | Path | None = None):
        self.errors: dict[tuple[int | None, str], str] = {}
        self.source: Path | None = None
        self.bundled: str | None = None  # the bundled robot's name, when one is loaded
        self._engines: tuple | None = None
        self.load(robot or "cincinnati_t3")

    # ------------------------------------------------------------------ input data
    def load(self, spec: str | Path, tip_link: str | None = None, floating: bool = False) -> Robot:
        """Load a bundled robot, a robot file or a URDF (:func:`cbkit.load_robot`): a
        URDF whole, its tree and mimic joints kept, unless ``tip_link`` cuts one chain
        out of it; ``floating`` frees its base. The table and state follow."""
        from cbkit.converters.models import is_urdf, load_model

        urdf = is_urdf(str(spec))
        if floating and not urdf:
            raise InputError(f"{spec}: only a URDF's base can be freed here (a robot file's base is fixed)")
        robot = load_model(str(spec), tip_link=tip_link if urdf else None, floating=floating)
        bundled = isinstance(spec, str) and spec in bundled_robots()
        self.source = None if bundled else Path(spec)
        self.bundled = spec if bundled else None
        self._set_robot(robot, fresh=True)
        return robot

    def load_text(self, text: str, filename: str, tip_link: str | None = None, floating: bool = False) -> Robot:
        """An uploaded file, parsed by the same strict parsers as a file on disk."""
        if filename.lower().endswith(".urdf"):
            from cbkit import from_urdf

            robot = from_urdf(text, tip_link=tip_link, name=Path(filename).stem, floating=floating)
        else:
            robot = robot_from_toml(text, filename)
        self.source = None
        self.bundled = None
        self._set_robot(robot, fresh=True)
        return robot

    def _set_robot(self, robot: Robot, fresh: bool) -> None:
        old = getattr(self, "robot", None)
        self.robot = robot
        if fresh:
            self.document = tomllib.loads(robot_to_toml(robot))
            self.errors = {}
        self._engines = None
        if fresh or old is None or old.dof != robot.dof:
            self.q = robot.home.copy()
            self.qd = np.ones(robot.dof)  # the thesis' "unity" rates and accelerations
            self.qdd = np.ones(robot.dof)
        else:
            self.q = np.clip(self.q, robot.limits[:, 0], robot.limits[:, 1])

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
        self.errors = {}
        self._set_robot(robot, fresh=False)
        return True

    # ------------------------------------------------------------------ state
    def variable_units(self) -> list[str]:
        return ["deg" if a else "m" for a in self.robot.is_revolute_variable]

    def slider_variables(self) -> list[int]:
        """The entries of ``q`` (0-based) that get a slider: all but a floating base's
        quaternion, which stays unit at its reference."""
        r = self.robot
        skip = set(range(3, 7)) if r.floating else set()
        return [k for k in range(r.nq) if k not in skip]

    def slider_limits(self, k: int) -> tuple[float, float]:
        """Variable k's range in file units; a floating base's position, unlimited,
        :data:`FREE_RANGE` about its reference."""
        r = self.robot
        lo, hi = (math.degrees(x) if r.is_revolute_variable[k] else float(x) for x in r.limits[k])
        ref = float(r.home[k])
        return (lo if math.isfinite(lo) else ref - FREE_RANGE), (hi if math.isfinite(hi) else ref + FREE_RANGE)

    def rate_units(self) -> list[str]:
        """Units of ``qd`` entries in the fields (deg/s or m/s; a floating base's six
        are m/s and deg/s in its frame)."""
        return ["deg" if a else "m" for a in self.robot.is_angular_velocity]

    def set_variable(self, k: int, value: float) -> None:
        """Variable k (0-based) in file units (deg, or m for h), clipped to its limits."""
        x = math.radians(value) if self.robot.is_revolute_variable[k] else float(value)
        lo, hi = self.robot.limits[k]
        self.q[k] = min(max(x, lo), hi)

    def set_rate(self, k: int, rate: float, acceleration: float) -> None:
        """Rate and acceleration of entry k of ``qd`` (``velocity_names[k]``) in file units
        (deg/s, deg/s^2 or m/s, m/s^2)."""
        f = math.radians(1.0) if self.robot.is_angular_velocity[k] else 1.0
        if not (math.isfinite(rate) and math.isfinite(acceleration)):
            raise CBKitError(f"{self.robot.velocity_names[k]}: rate and acceleration must be finite")
        self.qd[k], self.qdd[k] = rate * f, acceleration * f

    def file_units(self, x: np.ndarray) -> np.ndarray:
        """SI joint values to the sliders' units (deg, or m for h)."""
        return np.where(self.robot.is_revolute_variable, np.rad2deg(x), x)

    def rate_file_units(self, x: np.ndarray) -> np.ndarray:
        """SI rates (or accelerations), shape (dof,), to the fields' units (deg/s, m/s)."""
        return np.where(self.robot.is_angular_velocity, np.rad2deg(x), x)

    # ------------------------------------------------------------------ values out
    def readouts(self) -> Readouts:
        """End-effector position, velocity, acceleration; joint wrenches and tau of the
        exact and the thesis formulation, at the current state."""
        r, q, qd, qdd = self.robot, self.q.copy(), self.qd.copy(), self.qdd.copy()
        kin = forward_kinematics(r, q, qd, qdd, links=False)
        return Readouts(q, qd, qdd, kin, inverse_dynamics(r, q, qd, qdd, formulation="exact"),
                        None if r.floating else inverse_dynamics(r, q, qd, qdd, formulation="thesis"))

    def scene(self) -> Scene:
        """The drawing at the current state (the elements ``cbkit draw`` draws)."""
        kin = forward_kinematics(self.robot, self.q)
        frames = kin.frames
        root = kin.link_frames[0, :3, 3] if self.robot.floating else None
        lines = link_polyline(self.robot, frames, root)
        span = max(float(np.ptp(np.concatenate(lines + [frames[:, :3, 3]]), axis=0).max()), 1e-6)
        return Scene(frames, lines, kin.com_positions, tuple(t.value for t in self.robot.joint_types), 0.12 * span)

    def trajectory(self, variable: str | int, steps: int = TRAJECTORY_STEPS) -> Trajectory:
        """The end effector while ``variable`` (name or 0-based index) runs from its lower
        to its upper limit, the other variables, rates and accelerations as now."""
        k = variable if isinstance(variable, int) else self.robot.variable_names.index(variable)
        lo, hi = self.slider_limits(k)  # a floating base's position: about its reference
        if self.robot.is_revolute_variable[k]:
            lo, hi = math.radians(lo), math.radians(hi)
        Q = np.tile(self.q, (steps, 1))
        Q[:, k] = np.linspace(lo, hi, steps)
        kin = forward_kinematics(self.robot, Q, np.tile(self.qd, (steps, 1)), np.tile(self.qdd, (steps, 1)), links=False)
        return Trajectory(self.robot.variable_names[k], Q[:, k], kin.positions[:, -1], kin.velocities[:, -1],
                          kin.accelerations[:, -1])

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
        (or at ``state``, from :meth:`state`) beside cbkit's, on the exported URDF, with
        the validation suite's metric and tolerances; a disagreement carries the findings
        of ``cbkit compare``'s diagnosis. The engines load once per robot."""
        from cbkit.validation.compare import diagnose
        from cbkit.validation.suite import robot_floors, scaled_error
        from cbkit.validation.tolerances import tolerance, within

        r, q_, qd_, qdd_ = state or self.state()
        if r.floating:
            return CrossCheck({}, {}, {}, {"every engine": "the live check is of fixed bases; `cbkit compare "
                                                           "--floating FILE.urdf` compares a floating robot"})
        if self._engines is None or self._engines[0] != r:
            from cbkit.converters.urdf import frame_link_name, to_urdf
            from cbkit.validation.engines import ENGINE_NAMES, load_engine, read_urdf

            if r.is_chain:
                model = read_urdf(to_urdf(r), tip_link=frame_link_name(r.n + 1))
            else:  # a tree: whole, its joints by name
                model = read_urdf(to_urdf(r), whole=True)
            loaded, refused = {}, {}
            for name in engines or ENGINE_NAMES:
                try:
                    loaded[name] = load_engine(name, model, r.gravity)
                except CBKitError as exc:
                    refused[name] = exc.one_line()
            index = [list(model.coordinates).index(v) for v in r.variable_names]
            self._engines = (r, model, loaded, refused, np.array(index))
        _, model, loaded, refused, index = self._engines
        q, qd, qdd = q_[None], qd_[None], qdd_[None]
        tau = {"cbkit": inverse_dynamics(r, q, qd, qdd).tau[0]}
        M = {"cbkit": mass_matrix(r, q)[0]}

        def engine_order(x):
            out = np.empty_like(x)
            out[..., index] = x
            return out

        floors = robot_floors(r)
        errors = {}
        for name, engine in loaded.items():
            tau[name] = engine.inverse_dynamics(engine_order(q), engine_order(qd), engine_order(qdd))[0][index]
            M[name] = engine.mass_matrix(engine_order(q))[0][np.ix_(index, index)]
            errors[name] = {
                "tau": float(scaled_error(tau[name][None], tau["cbkit"][None], floors["tau"])[1][0]),
                "mass_matrix": float(scaled_error(M[name][None], M["cbkit"][None], floors["mass_matrix"])[1][0]),
            }
        tol = {"tau": tolerance("tau"), "mass_matrix": tolerance("mass_matrix")}
        causes: tuple = ()
        if any(not within(e[k], tol[k]) for e in errors.values() for k in e):
            findings = diagnose(model, engine_order(q))
            bad = {(n, k) for n, e in errors.items() for k, v in e.items() if not within(v, tol[k])}
            label = {"tau": "tau", "mass_matrix": "M"}
            causes = tuple(f"{f.element} at {f.where}: {f.detail}" for f in findings
                           if any(f.explains("cbkit", n, label[k]) for n, k in bad))
        return CrossCheck(tau, M, errors, refused, causes, tol)

    # ------------------------------------------------------------------ output
    def save(self, path: str | Path, *, replace: bool = False) -> Path:
        """Write the table as a robot file, complete or absent.

        A file that exists and does not begin with :data:`ROBOT_FILE_MARK` is replaced only
        with ``replace=True`` (else :class:`ReplaceRefused`); an invalid table is not
        written (the :class:`~cbkit.errors.RobotFileError` names its problems).
        """
        path = Path(path).expanduser()
        if self.robot.floating:
            raise InputError(f"{path}: a robot file holds a fixed base, and {self.robot.name}'s is free; "
                             "Export URDF writes it")
        if self.errors:
            raise RobotFileError(str(path), [m if k.startswith("problem ") else
                                             f"{'' if j is None else f'joint {j}, '}key '{k}': {m}"
                                             for (j, k), m in self.errors.items()])
        _check_replace(path, ROBOT_FILE_MARK, replace)
        text = f"{ROBOT_FILE_MARK}: {self.robot.name}\n" + robot_to_toml(self.robot)
        robot_from_toml(text, str(path))  # what is written reads back
        return write_text_atomic(path, text)

    def export_urdf(self, path: str | Path, *, replace: bool = False) -> Path:
        """Write the robot as URDF (:func:`cbkit.write_urdf`): a file cbkit did not write
        is replaced only with ``replace=True`` (else :class:`ReplaceRefused`)."""
        from cbkit.converters.urdf import EXPORT_MARK, write_urdf

        path = Path(path).expanduser()
        _check_replace(path, EXPORT_MARK, replace)
        return write_urdf(self.robot, path, force=replace)

    def write_outputs(self, folder: str | Path, variable: str | None = None, formats=("png", "svg")) -> list[Path]:
        """Figures (PNG and SVG) and tables (CSV) into ``folder`` (made if absent): the
        drawing at the current state, the end-effector trajectory of ``variable``, the
        dynamic sweep's force and moment figures of both formulations, and for the thesis
        robots the kinematic-space curves and projections."""
        from cbkit.figures import sweep_figures
        from cbkit.sweep import sweep_figure_numbers, write_sweep_csv

        out = Path(folder).expanduser()
        if out.exists() and not out.is_dir():
            raise CBKitError(f"{out}: exists and is not a folder")
        out.mkdir(parents=True, exist_ok=True)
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


def _check_replace(path: Path, mark: str, replace: bool) -> None:
    if path.is_dir():
        raise CBKitError(f"{path}: is a folder")
    if path.exists() and not replace and not carries_mark(path, mark):
        raise ReplaceRefused(path)
