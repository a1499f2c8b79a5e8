"""Regression baselines for any serial arm, and the check that says what moved.

A baseline is plain JSON (sorted keys, 12 significant digits, one state's row per line)
holding seeded states and cbkit's results there: the frames of every C-B frame, tau,
the joint forces and moments, the end effector's Jacobian and the mass matrix; with the
model's content hash (of its physical C-B description, so a reformatted or reordered
URDF hashes alike), and the versions of cbkit and the engines. :func:`check_baseline_file`
recomputes at the stored states and compares each quantity with the ``baseline``
tolerance of :mod:`cbkit.validation.tolerances`; each quantity that moved is named with
its joint, link or frame, the worst state, and the old and new values.

The bundled robots' baselines (``validation/baselines``) are the same records at the
robot's thesis sweep. User guide: ``docs/regression.md``.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cbkit.version import cbkit_version
from cbkit.dynamics import inverse_dynamics
from cbkit.errors import CBKitError
from cbkit.files import write_text_atomic
from cbkit.kinematics import forward_kinematics, jacobian
from cbkit.notation import com_in_body
from cbkit.model import Robot
from cbkit.rigid_body import mass_matrix
from cbkit.randomize import random_states
from cbkit.sweep import sweep_states

from .engines import engine_versions
from .suite import robot_floors, scaled_error
from .tolerances import tolerance

__all__ = ["BaselineError", "Moved", "CheckReport", "model_hash", "baseline_record", "write_baseline_file",
           "read_baseline_file", "baseline_deltas", "check_baseline_file", "moved_table", "baseline_text", "FORMAT",
           "QUANTITIES", "link_changes"]

FORMAT = "cbkit-baseline/1"

#: stored quantities and what their last axes index, for naming what moved
QUANTITIES = ("frames", "tau", "forces", "moments", "jacobian", "mass_matrix")

_DIGITS = 12  # significant digits stored: rounding 5e-13 relative, far below the 1e-9 tolerance


class BaselineError(CBKitError, ValueError):
    """A baseline file that is missing, corrupt, or of another model's shape."""


def model_hash(robot: Robot) -> str:
    """SHA-256 of the robot's physical C-B description: per joint the type, the C-B
    parameters, limits and mass properties to 10 significant digits, then gravity and
    payload (no names, no source). Two files that describe the same chain hash alike
    (a reordered URDF sums its inertials in another order: the last digits differ)."""
    def r(x):
        return [float(f"{v:.10g}") + 0.0 for v in np.atleast_1d(np.asarray(x, dtype=float))]

    com = com_in_body(robot)
    parts = [[j.type.value, r([j.theta, j.h, j.r, j.alpha, j.beta, j.a]), r(np.asarray(j.variable_limits).ravel()),
              r(l.mass), r(l.inertia), r(com[i])] for i, (j, l) in enumerate(zip(robot.joints, robot.links))]
    parts.append(r([robot.gravity, robot.payload]))
    return hashlib.sha256(json.dumps(parts).encode()).hexdigest()


def _states(robot: Robot, states: int | str, seed: int):
    if states == "sweep":
        _, _, q, qd, qdd = sweep_states(robot)
        return q, qd, qdd
    if isinstance(states, bool) or not isinstance(states, int) or not 1 <= states <= 100_000:
        raise CBKitError(f"states must be 'sweep' or an integer 1..100000, got {states!r}")
    return random_states(robot, states, seed)


def _values(robot: Robot, q, qd, qdd) -> dict[str, np.ndarray]:
    d = inverse_dynamics(robot, q, qd, qdd)
    return {
        "frames": forward_kinematics(robot, q).frames[..., :3, :],
        "tau": d.tau,
        "forces": d.forces,
        "moments": d.moments,
        "jacobian": jacobian(robot, q),
        "mass_matrix": mass_matrix(robot, q),
    }


def baseline_record(robot: Robot, states: int | str = 20, seed: int = 0, model: dict | None = None) -> dict:
    """The baseline of a robot as JSON-ready data.

    Parameters
    ----------
    robot : Robot
    states : int or "sweep"
        Seeded random states within the limits (rates and accelerations in [-2, 2]), or
        the robot's thesis sweep.
    seed : int
    model : dict, optional
        How the model was named (``spec``, ``base``, ``tip``, ``floating``, ``gravity``),
        stored for ``cbkit check``.

    The record also lists every link's name and mass properties (``links``), so that a
    check of a changed model names the links whose mass, centre of mass or inertia moved.
    """
    # the states as stored (12 digits), so that a check recomputes at exactly these
    q, qd, qdd = (_plain_array(a) for a in _states(robot, states, seed))
    return {
        "format": FORMAT,
        "cbkit": cbkit_version(),
        "engines": engine_versions(),
        "model": {**(model or {}), "name": robot.name, "sha256": model_hash(robot)},
        "states": {"kind": "sweep" if states == "sweep" else "random", "count": len(q), "seed": seed},
        "variables": list(robot.variable_names),
        "joints": list(robot.joint_names),
        "links": _link_records(robot),
        "q": q, "qd": qd, "qdd": qdd,
        "results": _values(robot, q, qd, qdd),
    }


def _link_records(robot: Robot) -> list[dict]:
    com = com_in_body(robot)
    return [{"name": name, "mass": l.mass, "com": list(com[i]), "inertia": list(l.inertia)}
            for i, (name, l) in enumerate(zip(robot.link_names, robot.links))]


def link_changes(stored: list, robot: Robot) -> list[str]:
    """The links whose mass properties differ from a baseline's record, by name: one
    line each, naming what changed (relative change beyond the baseline tolerance)."""
    now = {r["name"]: r for r in _link_records(robot)}
    out = []
    tol = tolerance("baseline")
    for old in stored if isinstance(stored, list) else []:
        if not isinstance(old, dict) or old.get("name") not in now:
            continue
        new = now[old["name"]]
        what = []
        for key in ("mass", "com", "inertia"):
            try:
                a, b = np.atleast_1d(np.asarray(old.get(key), dtype=float)), np.atleast_1d(np.asarray(new[key], dtype=float))
            except (TypeError, ValueError):
                continue
            if a.shape == b.shape and np.abs(a - b).max() > tol * max(1.0, np.abs(a).max()):
                what.append(f"{key} {_plain(a.tolist()) if a.size > 1 else _plain(float(a[0]))} -> "
                            f"{_plain(b.tolist()) if b.size > 1 else _plain(float(b[0]))}")
        if what:
            out.append(f"link {old['name']}: {'; '.join(what)}")
    return out


def _plain_array(a: np.ndarray) -> np.ndarray:
    return np.array(_plain(np.asarray(a, float)), dtype=float)


def _plain(x):
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, float):
        return float(f"{x:.{_DIGITS}g}")
    return x


_INNER = re.compile(r"\[\s*(-?[0-9][^\[\]]*?)\s*\]", re.S)


def baseline_text(record: dict) -> str:
    """The record as diffable JSON: sorted keys, fixed precision, innermost number lists
    on one line each."""
    text = json.dumps(_plain(record), sort_keys=True, indent=1)
    return _INNER.sub(lambda m: "[" + ", ".join(v.strip() for v in m.group(1).split(",")) + "]", text) + "\n"


def write_baseline_file(path, record: dict) -> Path:
    """Write a baseline (complete or not at all); returns the path.

    Raises
    ------
    BaselineError
        A value of the record is not finite (a model whose dynamics overflow): such a
        file would be refused as corrupt when checked, so it is not written."""
    path = Path(path)
    plain = _plain(record)
    where = _first_non_finite(plain)
    if where is not None:
        raise BaselineError(f"{path}: not written: '{where[0]}' is {where[1]} (a baseline stores finite values only)")
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text_atomic(path, baseline_text(plain))


def read_baseline_file(path) -> dict:
    """Read a baseline, checking its format, its structure and every stored number.

    The returned record holds the states (``q``, ``qd``, ``qdd``) and ``results`` as
    float arrays, checked: numbers only (no strings, booleans or nulls), rectangular, of
    the rank of their quantity, one row per stored state, of shapes consistent with each
    other (tau of one entry per velocity, M square, J of 6 rows, frames of 3 x 4), and
    finite: a NaN, an infinity or a number beyond float range (``1e400``) is not a
    stored result but a corrupt file, named by its entry.

    Raises
    ------
    BaselineError
        Missing, unreadable, not JSON (a truncated file), not a cbkit baseline, or
        corrupt (one line naming the key, and the entry of a bad number).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BaselineError(f"{path}: no such baseline") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BaselineError(f"{path}: cannot be read: {exc}") from None
    except RecursionError:
        raise BaselineError(f"{path}: corrupt baseline (JSON nested too deeply)") from None
    except ValueError as exc:
        raise BaselineError(f"{path}: corrupt baseline (not JSON: {exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        fmt = data.get("format") if isinstance(data, dict) else None
        raise BaselineError(f"{path}: not a cbkit baseline (format {_short(fmt)}, expected {FORMAT!r})")
    missing = [k for k in ("q", "qd", "qdd", "results", "model") if k not in data]
    if isinstance(data.get("results"), dict):
        missing += [f"results.{k}" for k in QUANTITIES if k not in data["results"]]
    if missing:
        raise BaselineError(f"{path}: corrupt baseline: missing {', '.join(missing)}")
    return _checked(path, data)


#: the rank of each stored quantity's array: (states, ...)
_RANK = {"frames": 4, "tau": 2, "forces": 3, "moments": 3, "jacobian": 3, "mass_matrix": 3}


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _corrupt(path, what: str):
    raise BaselineError(f"{path}: corrupt baseline: {what}")


def _array(path, key: str, value, rank: int) -> np.ndarray:
    """A stored array of ``rank`` dimensions of finite numbers, or a BaselineError
    naming ``key`` (and the entry of a bad number). Walked level by level, not
    recursively: nesting deeper than the rank is refused at the rank."""
    level = [value]
    for _ in range(rank):
        if not all(isinstance(v, list) for v in level):
            _corrupt(path, f"'{key}' must be an array of {rank} dimensions of numbers")
        level = [x for v in level for x in v]
    if not all(type(x) in (int, float) for x in level):
        bad = next(x for x in level if type(x) not in (int, float))
        _corrupt(path, f"'{key}' holds {_short(bad)}, not a number")
    try:
        a = np.array(value, dtype=float)
    except (ValueError, OverflowError):
        _corrupt(path, f"'{key}' is not a rectangular array of numbers (rows of different lengths, or a number "
                       "beyond float range)")
    if a.ndim != rank or a.size == 0:
        _corrupt(path, f"'{key}' must be a non-empty array of {rank} dimensions, got shape {a.shape}")
    if not np.isfinite(a).all():
        index = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        count = int(np.count_nonzero(~np.isfinite(a)))
        _corrupt(path, f"'{key}' entry {list(index)} is {float(a[index])} (a stored value must be finite; "
                       f"{count} of {a.size} entries are not)")
    return a


def _checked(path, data: dict) -> dict:
    """The record with its arrays checked and converted (see :func:`read_baseline_file`)."""
    model = data["model"]
    if not isinstance(model, dict):
        _corrupt(path, f"'model' must be a table of how the model was named, got {_short(model)}")
    for key in ("spec", "base", "tip", "name", "sha256"):
        if model.get(key) is not None and not isinstance(model[key], str):
            _corrupt(path, f"'model.{key}' must be a string, got {_short(model[key])}")
    if model.get("floating") is not None and not isinstance(model["floating"], bool):
        _corrupt(path, f"'model.floating' must be true or false, got {_short(model['floating'])}")
    gravity = model.get("gravity")
    if gravity is not None and (type(gravity) not in (int, float) or not np.isfinite(gravity)):
        _corrupt(path, f"'model.gravity' must be a finite number, got {_short(gravity)}")
    engines = data.get("engines")
    if engines is not None and (not isinstance(engines, dict) or not all(isinstance(v, str) for v in engines.values())):
        _corrupt(path, f"'engines' must be a table of engine versions, got {_short(engines)}")
    if data.get("cbkit") is not None and not isinstance(data["cbkit"], str):
        _corrupt(path, f"'cbkit' must be a version string, got {_short(data['cbkit'])}")
    if data.get("states") is not None and not isinstance(data["states"], dict):
        _corrupt(path, f"'states' must be a table (kind, count, seed), got {_short(data['states'])}")
    links = data.get("links")
    if links is not None:
        if not isinstance(links, list) or not all(isinstance(l, dict) and isinstance(l.get("name"), str) for l in links):
            _corrupt(path, f"'links' must be a list of tables with a name, got {_short(links)}")
        for k, link in enumerate(links):
            for key, rank in (("mass", 0), ("com", 1), ("inertia", 1)):
                if key in link:
                    _array(path, f"links[{k}].{key}", [link[key]], rank + 1)  # one row: the walk's shape
    results = data["results"]
    if not isinstance(results, dict):
        _corrupt(path, f"'results' must be a table of the stored quantities, got {_short(results)}")
    out = dict(data)
    q, qd, qdd = (_array(path, key, data[key], 2) for key in ("q", "qd", "qdd"))
    if qd.shape[0] != len(q) or qdd.shape != qd.shape:
        _corrupt(path, f"the states disagree in shape: q {q.shape}, qd {qd.shape}, qdd {qdd.shape}")
    out.update(q=q, qd=qd, qdd=qdd)
    arrays = {name: _array(path, f"results.{name}", results[name], _RANK[name]) for name in QUANTITIES}
    N, nv = qd.shape
    expected = {"tau": (N, nv), "mass_matrix": (N, nv, nv), "jacobian": (N, 6, nv),
                "forces": (N, arrays["forces"].shape[1], 3), "moments": arrays["forces"].shape,
                "frames": (N, arrays["frames"].shape[1], 3, 4)}
    for name, shape in expected.items():
        if arrays[name].shape != shape:
            _corrupt(path, f"'results.{name}' has shape {arrays[name].shape}, expected {shape} for {N} stored "
                           f"states of {nv} velocities")
    out["results"] = {**results, **arrays}
    where = _first_non_finite(data)  # the arrays were named above; any other stored number too
    if where is not None:
        _corrupt(path, f"'{where[0]}' is {where[1]} (a stored value must be finite)")
    return out


def _first_non_finite(data) -> tuple[str, float] | None:
    """The dotted key of the first non-finite number anywhere in a JSON tree, and the
    number (walked with a stack: no recursion limit)."""
    stack = [("", data)]
    while stack:
        key, node = stack.pop()
        if isinstance(node, dict):
            stack += [(f"{key}.{k}" if key else str(k), v) for k, v in reversed(list(node.items()))]
        elif isinstance(node, list):
            stack += [(f"{key}[{k}]", v) for k, v in reversed(list(enumerate(node)))]
        elif type(node) is float and not np.isfinite(node):
            return key, node
    return None


@dataclass(frozen=True)
class Moved:
    """A quantity that moved beyond tolerance."""

    quantity: str
    where: str
    state: int
    old: float
    new: float
    error: float


@dataclass(frozen=True)
class CheckReport:
    """What ``cbkit check`` found.

    Attributes
    ----------
    path : str
    moved : tuple of Moved
    errors : dict of str to float
        Largest scaled error per quantity.
    same_model : bool
        The model's content hash equals the stored one.
    notes : tuple of str
        Version changes and the model-hash verdict.
    """

    path: str
    moved: tuple
    errors: dict
    same_model: bool
    notes: tuple

    @property
    def passed(self) -> bool:
        return not self.moved


def _where(robot: Robot, quantity: str, index: tuple[int, ...]) -> str:
    names, joints = robot.velocity_names, robot.joint_names

    def var(k):
        return f"{names[k]} (joint {joints[_joint_of(robot, k)]})"

    links = robot.link_names
    if quantity == "frames":
        k = index[0]
        row, col = index[1], index[2]
        part = "origin" if col == 3 else f"rotation[{row}][{col}]"
        if robot.is_chain:
            frame = f"C-B frame {k + 1}" + (" (tip)" if k == robot.n else f" (joint {joints[k]})")
        else:
            frame = f"C-B frame {k + 1} (" + ("the base" if k == 0 else f"tip of link {links[k - 1]}") + ")"
        return f"{frame}, {part}"
    if quantity == "tau":
        return var(index[0])
    if quantity in ("forces", "moments"):
        return f"joint {joints[index[0]]} (link {links[index[0]]}), {'xyz'[index[1]]}"
    if quantity == "jacobian":
        return f"end-effector Jacobian row {index[0]} ({'v' if index[0] < 3 else 'w'}{'xyz'[index[0] % 3]}), column {var(index[1])}"
    return f"M[{names[index[0]]}, {names[index[1]]}] (joints {joints[_joint_of(robot, index[0])]}, {joints[_joint_of(robot, index[1])]})"


def _joint_of(robot: Robot, k: int) -> int:
    """The joint of entry k of qd (and tau)."""
    free = [i for i, j in enumerate(robot.joints) if j.mimic is None for _ in range(j.type.nvel)]
    return free[k]


def baseline_deltas(path, robot: Robot) -> tuple[dict, dict, np.ndarray]:
    """The stored and recomputed results of a baseline: ``(stored data, {quantity: (new,
    old)}, q)``, the recomputation at the baseline's own states.

    Raises
    ------
    BaselineError
        The file is missing or corrupt, or its states do not fit the robot (another
        number of variables).
    """
    data = read_baseline_file(path)  # its arrays checked: numbers, finite, shapes consistent
    q, qd, qdd = data["q"], data["qd"], data["qdd"]
    if (q.ndim != 2 or q.shape[1] != robot.nq or qd.shape != (len(q), robot.nv) or qdd.shape != qd.shape):
        raise BaselineError(f"{path}: the baseline's states have shape {q.shape}; {robot.name} has {robot.nq} "
                            f"variables" + (f" and {robot.nv} velocities" if robot.nv != robot.nq else ""))
    now = _values(robot, q, qd, qdd)
    pairs = {name: (now[name], data["results"][name]) for name in QUANTITIES}
    return data, pairs, q


def check_baseline_file(path, robot: Robot) -> CheckReport:
    """Recompute ``robot`` at the baseline's states and compare, quantity by quantity.

    Raises
    ------
    BaselineError
        See :func:`baseline_deltas`.
    """
    data, pairs, _ = baseline_deltas(path, robot)
    tol = tolerance("baseline")
    moved, errors = [], {}
    for name, (new, old) in pairs.items():
        if old.shape != new.shape:
            moved.append(Moved(name, f"shape {old.shape} -> {new.shape} (the chain changed)", 0, float("nan"),
                               float("nan"), float("inf")))
            errors[name] = float("inf")
            continue
        _, rel = scaled_error(new, old, robot_floors(robot)[name])
        errors[name] = float(rel.max())
        if rel.max() > tol:
            s = int(np.argmax(rel))
            index = np.unravel_index(int(np.argmax(np.abs(new[s] - old[s]))), new.shape[1:])
            moved.append(Moved(name, _where(robot, name, tuple(int(i) for i in index)), s, float(old[s][index]),
                               float(new[s][index]), float(rel[s])))
    same = data["model"].get("sha256") == model_hash(robot)
    notes = [("the model is the one the baseline was written from" if same else
              "the model differs from the one the baseline was written from (content hash)")]
    if not same:
        notes += link_changes(data.get("links"), robot)
    stored = data.get("engines") or {}
    notes += [f"written with {k} {stored.get(k, 'unknown')}, installed {v}" for k, v in engine_versions().items()
              if stored.get(k) != v]
    if data.get("cbkit") != cbkit_version():
        notes.append(f"written with cbkit {data.get('cbkit')}, installed {cbkit_version()}")
    return CheckReport(str(path), tuple(moved), errors, same, tuple(notes))


def moved_table(report: CheckReport) -> str:
    """The quantities that moved, as a Markdown table (empty string if none)."""
    if not report.moved:
        return ""
    lines = ["| quantity | where | worst state | old | new | error |", "|---|---|---|---|---|---|"]
    lines += [f"| {m.quantity} | {m.where} | #{m.state} | {m.old:.10g} | {m.new:.10g} | {m.error:.2e} |" for m in report.moved]
    return "\n".join(lines)
