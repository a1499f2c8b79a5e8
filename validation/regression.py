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
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cbkit.version import cbkit_version
from cbkit.dynamics import inverse_dynamics
from cbkit.errors import CBKitError, InputError
from cbkit.files import read_regular_file, write_text_atomic
from cbkit.kinematics import forward_kinematics, jacobian
from cbkit.notation import com_in_body
from cbkit.model import JointType, Robot, markdown_cell
from cbkit.rigid_body import mass_matrix
from cbkit.randomize import random_states
from cbkit.sweep import sweep_states

from .engines import engine_versions
from .suite import robot_floors, scaled_error
from .tolerances import tolerance

__all__ = ["BaselineError", "Moved", "CheckReport", "model_hash", "baseline_record", "write_baseline_file",
           "read_baseline_file", "baseline_deltas", "check_baseline_file", "moved_table", "baseline_text", "FORMAT",
           "QUANTITIES", "link_changes", "model_changes", "structure_record", "check_text", "stored_model_spec",
           "resolve_model", "HASH_VERSION", "MAX_BASELINE_BYTES"]

FORMAT = "cbkit-baseline/1"

#: stored quantities and what their last axes index, for naming what moved
QUANTITIES = ("frames", "tau", "forces", "moments", "jacobian", "mass_matrix")

_DIGITS = 12  # significant digits stored: rounding 5e-13 relative, far below the 1e-9 tolerance

#: the version of :func:`model_hash`'s content, stored as ``model.hash``: 2 covers names,
#: parents, mimic couplings and a floating base, and rounds on the robot's own scale
#: (version 1, absent from the record, did neither)
HASH_VERSION = 2

#: the largest baseline cbkit reads (a 10^5-state baseline of a 7-joint arm is ~60 MB)
MAX_BASELINE_BYTES = 256 * 2**20


class BaselineError(CBKitError, ValueError):
    """A baseline file that is missing, corrupt, or of another model's shape."""


def _scales(robot: Robot) -> tuple[float, float]:
    """The robot's characteristic length L (its link lengths and centres of mass) and
    mass M (its links' and payload): the scale the hash rounds each quantity on."""
    com = com_in_body(robot)
    L = sum(abs(j.h) + abs(j.r) + abs(j.a) for j in robot.joints) + (float(np.abs(com).max()) if com.size else 0.0)
    M = sum(l.mass for l in robot.links) + robot.payload
    return (L if L > 0 else 1.0), (M if M > 0 else 1.0)


def _rounded(values, unit: float) -> list[float]:
    """10 significant digits, and 0 below 1e-12 of ``unit`` (the robot's scale of the
    quantity): a zero computed as 4.8e-20 by one BLAS kernel and 0.0 by another (a
    centre of mass solved through LAPACK, a trig identity) hashes alike."""
    out = []
    for v in np.atleast_1d(np.asarray(values, dtype=float)).ravel().tolist():
        out.append(0.0 if abs(v) <= 1e-12 * unit else float(f"{v:.10g}") + 0.0)
    return out


def _angle(v: float) -> float:
    """An angle on (-pi, pi], so that -pi and pi (one atan2's sign of a zero apart) hash alike."""
    w = math.remainder(float(v), 2 * math.pi)
    return math.pi if w <= -math.pi + 1e-12 else w


def model_hash(robot: Robot) -> str:
    """SHA-256 of everything a check's verdict depends on (version :data:`HASH_VERSION`):
    per joint its type, name, parent, mimic coupling (leader, multiplier, offset), the
    C-B parameters, limits, the link's name and mass properties; then the variables'
    names, gravity and payload (not the source text, not the file's layout). Numbers
    are rounded to 10 significant digits, and to zero below 1e-12 of the robot's own
    scale (its length, mass, M L^2), so that neither a reordered URDF (its inertials
    summed in another order) nor another CPU's BLAS kernel (a zero computed as 1e-20)
    changes the hash."""
    L, M = _scales(robot)
    com = com_in_body(robot)
    parts: list = [HASH_VERSION]
    for i, (j, l) in enumerate(zip(robot.joints, robot.links)):
        lengths = _rounded([j.h, j.r, j.a], L)
        angles = _rounded([_angle(v) for v in (j.theta, j.alpha, j.beta, j.phi)], 1.0)
        limit_unit = L if j.type is JointType.P else 1.0
        mimic = None if j.mimic is None else [int(j.mimic.leader), *_rounded([j.mimic.multiplier], 1.0),
                                              *_rounded([j.mimic.offset], limit_unit)]
        parts.append([j.type.value, robot.joint_names[i], robot.link_names[i], int(robot.parents[i]), mimic,
                      lengths, angles, _rounded(np.asarray(j.variable_limits, dtype=float), limit_unit),
                      _rounded(l.mass, M), _rounded(l.inertia, M * L * L), _rounded(com[i], L)])
    parts.append(list(robot.variable_names))
    parts.append(_rounded([robot.gravity], 1.0) + _rounded([robot.payload], M))
    return hashlib.sha256(json.dumps(parts, allow_nan=True).encode()).hexdigest()


def structure_record(robot: Robot) -> list[dict]:
    """Per joint, the naming and coupling facts a check compares by name: the joint,
    its type, its link, the link it hangs from (``"base"``), its mimic coupling
    (``{"leader", "multiplier", "offset"}`` or None) and its variables' limits."""
    names, links = robot.joint_names, robot.link_names
    out = []
    for i, j in enumerate(robot.joints):
        p = robot.parents[i]
        mimic = None if j.mimic is None else {"leader": names[j.mimic.leader], "multiplier": float(j.mimic.multiplier),
                                              "offset": float(j.mimic.offset)}
        limits = [] if j.type is JointType.X else [[float(lo), float(hi)] for lo, hi in j.variable_limits]
        out.append({"joint": names[i], "type": j.type.value, "link": links[i], "parent": "base" if p < 0 else links[p],
                    "mimic": mimic, "limits": limits})
    return out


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
        "model": {**(model or {}), "name": robot.name, "sha256": model_hash(robot), "hash": HASH_VERSION},
        "states": {"kind": "sweep" if states == "sweep" else "random", "count": len(q), "seed": seed},
        "variables": list(robot.variable_names),
        "joints": list(robot.joint_names),
        "links": _link_records(robot),
        "structure": structure_record(robot),
        "q": q, "qd": qd, "qdd": qdd,
        "results": _values(robot, q, qd, qdd),
        **({"mechanism": _mechanism_record(robot, len(q), seed)} if robot.loops else {}),
    }


def _mechanism_values(robot: Robot, q, qd, tau) -> dict[str, np.ndarray]:
    """The closed mechanism's constrained accelerations and generalized constraint force
    ``-J_c^T f`` (unique where a redundant closure's f is not) under ``tau``."""
    from cbkit.loops import closure_jacobian, constrained_forward_dynamics

    d = constrained_forward_dynamics(robot, q, qd, tau)
    return {"qdd": d.qdd, "constraint_force": -np.einsum("...ji,...j->...i", closure_jacobian(robot, q), d.forces)}


def _mechanism_record(robot: Robot, states: int, seed: int) -> dict:
    """A mechanism's part of its baseline: its loop definitions and actuated set
    (:func:`cbkit.validation.diff.loop_records`), ``states`` seeded closed states (the
    actuated values near home, assembled; closed rates; random forces: as the closure
    checks take them) and the constrained quantities there (:func:`_mechanism_values`)."""
    from .diff import loop_records
    from .loops_check import loop_states

    q, qd, tau = (_plain_array(a) for a in loop_states(robot, states, seed))
    return {**loop_records(robot), "q": q, "qd": qd, "tau": tau, "results": _mechanism_values(robot, q, qd, tau)}


#: the constrained quantities a mechanism's baseline stores, and the floor each is judged against
MECHANISM_QUANTITIES = {"qdd": "forward_dynamics", "constraint_force": "tau"}


def _link_records(robot: Robot) -> list[dict]:
    com = com_in_body(robot)
    return [{"name": name, "mass": l.mass, "com": list(com[i]), "inertia": list(l.inertia)}
            for i, (name, l) in enumerate(zip(robot.link_names, robot.links))]


def _riders(robot: Robot, i: int) -> list[str]:
    """The named frames (an import's URDF links) riding on C-B link i."""
    return [f.name for f in robot.frames if f.link == i]


def link_changes(stored: list, robot: Robot) -> list[str]:
    """The links whose mass properties differ from a baseline's record, by name: one
    line each, naming what changed (relative change beyond the baseline tolerance) and
    by how much; for a C-B link that sums several URDF links (fixed joints fold them
    into one body), the links it sums, since the numbers are their total."""
    now = {r["name"]: (i, r) for i, r in enumerate(_link_records(robot))}
    out = []
    tol = tolerance("baseline")
    for old in stored if isinstance(stored, list) else []:
        if not isinstance(old, dict) or old.get("name") not in now:
            continue
        i, new = now[old["name"]]
        what = []
        for key in ("mass", "com", "inertia"):
            try:
                a, b = np.atleast_1d(np.asarray(old.get(key), dtype=float)), np.atleast_1d(np.asarray(new[key], dtype=float))
            except (TypeError, ValueError):
                continue
            if a.shape != b.shape or np.abs(a - b).max() > tol * max(1.0, np.abs(a).max()):
                change = f"{key} {_plain(a.tolist()) if a.size > 1 else _plain(float(a[0]))} -> " \
                         f"{_plain(b.tolist()) if b.size > 1 else _plain(float(b[0]))}"
                if key == "mass" and a.shape == b.shape:
                    change += f" ({float(b[0] - a[0]):+.6g} kg)"
                what.append(change)
        if what:
            riders = [r for r in _riders(robot, i) if r != old["name"]]
            label = (f"link {old['name']} (the C-B link summing URDF links {', '.join([old['name']] + riders)}: "
                     "the numbers are their total)" if riders else f"link {old['name']}")
            out.append(f"{label}: {'; '.join(what)}")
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
    if not os.path.lexists(path):
        raise BaselineError(f"{path}: no such baseline")
    try:
        # the one reader of user files: a FIFO, a device or a huge file is refused at once
        data = json.loads(read_regular_file(path, "baseline", MAX_BASELINE_BYTES).decode("utf-8"))
    except InputError as exc:
        raise BaselineError(exc.one_line()) from None
    except UnicodeDecodeError as exc:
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
    for key in ("variables", "joints"):
        names = data.get(key)
        if names is not None and (not isinstance(names, list) or not all(isinstance(v, str) for v in names)):
            _corrupt(path, f"'{key}' must be a list of names, got {_short(names)}")
    links = data.get("links")
    if links is not None:
        if not isinstance(links, list) or not all(isinstance(l, dict) and isinstance(l.get("name"), str) for l in links):
            _corrupt(path, f"'links' must be a list of tables with a name, got {_short(links)}")
        for k, link in enumerate(links):
            for key, size in (("mass", None), ("com", 3), ("inertia", 6)):  # every key: none ignored
                if key not in link:
                    _corrupt(path, f"'links[{k}].{key}' is missing (link {link['name']!r})")
                a = _array(path, f"links[{k}].{key}", [link[key]], 1 if size is None else 2)  # one row: the walk's shape
                if size is not None and a.shape != (1, size):
                    _corrupt(path, f"'links[{k}].{key}' must be {size} numbers, got {a.shape[-1]} (link {link['name']!r})")
            extra = sorted(set(link) - {"name", "mass", "com", "inertia"})
            if extra:
                _corrupt(path, f"'links[{k}]' has unknown key(s) {', '.join(extra)} (link {link['name']!r})")
    _check_structure(path, data.get("structure"))
    if data.get("mechanism") is not None:
        data = {**data, "mechanism": _checked_mechanism(path, data["mechanism"])}
    if model.get("hash") is not None and (type(model["hash"]) is not int or not 1 <= model["hash"] <= HASH_VERSION):
        _corrupt(path, f"'model.hash' must be a hash version 1..{HASH_VERSION}, got {_short(model['hash'])}")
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


def _checked_mechanism(path, mech) -> dict:
    """``mechanism`` (see :func:`_mechanism_record`) checked: its loop definitions' types
    and its arrays (numbers, finite, of consistent shapes), converted."""
    if not isinstance(mech, dict):
        _corrupt(path, f"'mechanism' must be a table, got {_short(mech)}")
    missing = [k for k in ("loops", "actuated", "q", "qd", "tau", "results") if k not in mech]
    if missing:
        _corrupt(path, f"'mechanism' misses {', '.join(missing)}")
    if not isinstance(mech["actuated"], list) or not all(isinstance(v, str) for v in mech["actuated"]):
        _corrupt(path, f"'mechanism.actuated' must be a list of names, got {_short(mech['actuated'])}")
    if not isinstance(mech["loops"], list):
        _corrupt(path, f"'mechanism.loops' must be a list of tables, got {_short(mech['loops'])}")
    for k, loop in enumerate(mech["loops"]):
        where = f"mechanism.loops[{k}]"
        if not isinstance(loop, dict) or sorted(loop) != ["frames", "joints", "length", "name", "offset", "ratio", "type"]:
            _corrupt(path, f"'{where}' must be a table of name, type, frames, length, joints, ratio, offset")
        if not isinstance(loop["name"], str) or not isinstance(loop["type"], str):
            _corrupt(path, f"'{where}.name' and '.type' must be names")
        if not isinstance(loop["joints"], list) or not all(isinstance(v, str) for v in loop["joints"]):
            _corrupt(path, f"'{where}.joints' must be a list of names")
        for key in ("ratio", "offset") + (("length",) if loop["length"] is not None else ()):
            if type(loop[key]) not in (int, float) or not math.isfinite(loop[key]):
                _corrupt(path, f"'{where}.{key}' must be a finite number, got {_short(loop[key])}")
        if not isinstance(loop["frames"], list):
            _corrupt(path, f"'{where}.frames' must be a list of tables")
        for i, f in enumerate(loop["frames"]):
            if (not isinstance(f, dict) or sorted(f) != ["link", "name", "rotation", "xyz"]
                    or not isinstance(f["name"], str) or not isinstance(f["link"], str)):
                _corrupt(path, f"'{where}.frames[{i}]' must be a table of name, link, xyz, rotation")
            for key, size in (("xyz", 3), ("rotation", 9)):
                if _array(path, f"{where}.frames[{i}].{key}", [f[key]], 2).shape != (1, size):
                    _corrupt(path, f"'{where}.frames[{i}].{key}' must be {size} numbers")
    if not isinstance(mech["results"], dict) or sorted(mech["results"]) != sorted(MECHANISM_QUANTITIES):
        _corrupt(path, f"'mechanism.results' must be a table of {', '.join(MECHANISM_QUANTITIES)}")
    q, qd, tau = (_array(path, f"mechanism.{key}", mech[key], 2) for key in ("q", "qd", "tau"))
    results = {k: _array(path, f"mechanism.results.{k}", mech["results"][k], 2) for k in MECHANISM_QUANTITIES}
    if len(qd) != len(q) or tau.shape != qd.shape or any(r.shape != qd.shape for r in results.values()):
        _corrupt(path, f"the mechanism's states disagree in shape: q {q.shape}, qd {qd.shape}, tau {tau.shape}, "
                       + ", ".join(f"{k} {r.shape}" for k, r in results.items()))
    return {**mech, "q": q, "qd": qd, "tau": tau, "results": results}


def _check_structure(path, structure) -> None:
    """``structure`` (see :func:`structure_record`): a list of tables of names, a type,
    a mimic coupling of a leader's name and two finite numbers, and limits."""
    if structure is None:
        return
    if not isinstance(structure, list):
        _corrupt(path, f"'structure' must be a list of one table a joint, got {_short(structure)}")
    for k, entry in enumerate(structure):
        where = f"structure[{k}]"
        if not isinstance(entry, dict):
            _corrupt(path, f"'{where}' must be a table, got {_short(entry)}")
        for key in ("joint", "type", "link", "parent"):
            if not isinstance(entry.get(key), str):
                _corrupt(path, f"'{where}.{key}' must be a name, got {_short(entry.get(key))}")
        if entry["type"] not in [t.value for t in JointType]:
            _corrupt(path, f"'{where}.type' must be one of R, P, S, F, X, got {_short(entry['type'])}")
        mimic = entry.get("mimic")
        if mimic is not None:
            if not isinstance(mimic, dict) or not isinstance(mimic.get("leader"), str) or not all(
                    type(mimic.get(x)) in (int, float) and math.isfinite(mimic[x]) for x in ("multiplier", "offset")):
                _corrupt(path, f"'{where}.mimic' must be a table of a leader's name, a finite multiplier and offset, "
                               f"got {_short(mimic)}")
        limits = entry.get("limits", [])
        if not isinstance(limits, list) or not all(
                isinstance(l, list) and len(l) == 2 and all(type(v) in (int, float) for v in l) for l in limits):
            _corrupt(path, f"'{where}.limits' must be a list of [lo, hi] pairs, got {_short(limits)}")
        extra = sorted(set(entry) - {"joint", "type", "link", "parent", "mimic", "limits"})
        if extra:
            _corrupt(path, f"'{where}' has unknown key(s) {', '.join(extra)}")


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
    changes : tuple of str
        What differs between the model and the one the baseline was written from, by
        name (``joint jb1 is now jb1_new``, a mimic multiplier, a parent, a limit, the
        order of the variables); any of them fails the check.
    """

    path: str
    moved: tuple
    errors: dict
    same_model: bool
    notes: tuple
    changes: tuple = ()

    @property
    def passed(self) -> bool:
        """Nothing moved and the model is the baseline's: a renamed joint, link or
        variable, a changed coupling, parent or limit fails a check although no number moves."""
        return not self.moved and not self.changes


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


def _pairs(old: list, new: list) -> list[tuple[str, str]]:
    return [(a, b) for a, b in zip(old, new) if a != b]


def _differs(a: float, b: float) -> bool:
    return abs(a - b) > tolerance("baseline") * max(1.0, abs(a), abs(b))


def _coupling(m: dict | None) -> str:
    if m is None:
        return "its own variable"
    return f"{m['leader']} x {float(m['multiplier']):.12g} {'+' if m['offset'] >= 0 else '-'} {abs(float(m['offset'])):.12g}"


def _derived_rename(line: str, renamed: dict[str, str]) -> bool:
    """``joint a.origin is now b.origin`` (or ``link``) where joint a is now b."""
    m = re.fullmatch(r"(?:joint|link) (.+)\.origin is now (.+)\.origin", line)
    return bool(m) and renamed.get(m.group(1)) == m.group(2)


def model_changes(data: dict, robot: Robot) -> list[str]:
    """What differs between ``robot`` and the model a baseline record was written from,
    by name: renamed joints, links and variables ("joint jb1 is now jb1_new"),
    variables in another order, another type, parent, mimic coupling or limits, a
    joint more or fewer. Each entry is one line; an empty list: the same names and
    couplings (the stored numbers are compared by :func:`check_baseline_file`)."""
    out: list[str] = []
    now = structure_record(robot)
    stored = data.get("structure")
    new_joints = [e["joint"] for e in now]
    renamed: dict[str, str] = {}
    # both stored lists of joint names are compared (neither is read in place of the other)
    for old_joints in ([e["joint"] for e in stored] if stored is not None else None, data.get("joints")):
        if old_joints is None:
            continue
        if len(old_joints) != len(new_joints):
            out.append(f"the baseline's model has {len(old_joints)} joints, this one {len(new_joints)}")
        for a, b in _pairs(old_joints, new_joints):
            renamed[a] = b
            out.append(f"joint {a} is now {b}")
    old_joints = [e["joint"] for e in stored] if stored is not None else data.get("joints")
    link_map: dict[str, str] = {"base": "base"}
    records = data.get("links")
    for old_links in ([e["link"] for e in stored] if stored is not None else None,
                      None if records is None else [l["name"] for l in records]):
        if old_links is None:
            continue
        if len(old_links) != len(now):
            out.append(f"the baseline's model has {len(old_links)} links, this one {len(now)}")
        for a, b in zip(old_links, [e["link"] for e in now]):
            link_map.setdefault(a, b)
            if a != b:
                out.append(f"link {a} is now {b}")
    if stored is not None:
        for old, new in zip(stored, now):
            name = new["joint"]
            if old["type"] != new["type"]:
                out.append(f"joint {name}: type {old['type']} -> {new['type']}")
            if link_map.get(old["parent"], old["parent"]) != new["parent"]:
                out.append(f"joint {name} now hangs from {new['parent']} (was {old['parent']})")
            a, b = old.get("mimic"), new["mimic"]
            if (a is None) != (b is None) or (a is not None and (
                    renamed.get(a["leader"], a["leader"]) != b["leader"] or _differs(a["multiplier"], b["multiplier"])
                    or _differs(a["offset"], b["offset"]))):
                out.append(f"joint {name} follows {_coupling(b)} (was {_coupling(a)})")
            la, lb = old.get("limits", []), new["limits"]
            if len(la) != len(lb) or any(_differs(x, y) for pa, pb in zip(la, lb) for x, y in zip(pa, pb)):
                out.append(f"joint {name}: limits {_plain(la)} -> {_plain(lb)}")
    # a URDF import's fixed origin link before each joint is named after it: its rename is the joint's
    out = [line for line in dict.fromkeys(out) if not _derived_rename(line, renamed)]
    old_vars, new_vars = data.get("variables"), list(robot.variable_names)
    if old_vars is not None and old_vars != new_vars:
        if sorted(old_vars) == sorted(new_vars):
            out.append(f"the variables are in another order: the baseline's {', '.join(old_vars)}; the model's "
                       f"{', '.join(new_vars)}")
        elif len(old_vars) != len(new_vars):
            out.append(f"the baseline stores {len(old_vars)} variables ({', '.join(old_vars)}), the model has "
                       f"{len(new_vars)} ({', '.join(new_vars)})")
        else:
            out += [f"variable {a} is now {b}" for a, b in _pairs(old_vars, new_vars) if renamed.get(a) != b]
    mech = data.get("mechanism")
    if robot.loops and mech is None:
        out.append(f"the model has loop closures ({', '.join(l.name for l in robot.loops)}) that the baseline does "
                   "not record (written from a robot without loops, or by a cbkit before loops were recorded)")
    elif mech is not None and not robot.loops:
        out.append(f"the baseline records loop closures ({', '.join(l['name'] for l in mech['loops'])}); the model "
                   "has none")
    elif mech is not None:
        from .diff import loop_changes, loop_records

        out += loop_changes(mech, loop_records(robot), _scales(robot)[0], ("the baseline", "the model"))
    return out


def check_baseline_file(path, robot: Robot) -> CheckReport:
    """Recompute ``robot`` at the baseline's states and compare, quantity by quantity,
    and the model's names and couplings with the stored ones (:func:`model_changes`).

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
        errors[name] = float(rel.max()) if np.isfinite(rel).all() else float("inf")
        if not rel.max() <= tol:  # a NaN moved too
            s = int(np.nanargmax(np.where(np.isfinite(rel), rel, np.inf)))
            index = np.unravel_index(int(np.nanargmax(np.where(np.isfinite(new[s] - old[s]), np.abs(new[s] - old[s]),
                                                                np.inf))), new.shape[1:])
            moved.append(Moved(name, _where(robot, name, tuple(int(i) for i in index)), s, float(old[s][index]),
                               float(new[s][index]), float(rel[s])))
    mech = data.get("mechanism")
    if mech is not None and robot.loops:  # the closed mechanism at its stored closed states
        if mech["q"].shape[1] != robot.nq or mech["qd"].shape[1] != robot.nv:
            moved.append(Moved("mechanism", f"shape {mech['q'].shape} of the closed states -> {robot.nq} variables",
                               0, float("nan"), float("nan"), float("inf")))
        else:
            now = _mechanism_values(robot, mech["q"], mech["qd"], mech["tau"])
            floors = robot_floors(robot)
            for name, kind in MECHANISM_QUANTITIES.items():
                new, old = now[name], mech["results"][name]
                _, rel = scaled_error(new, old, floors[kind])
                key = f"mechanism {name}"
                errors[key] = float(rel.max()) if np.isfinite(rel).all() else float("inf")
                if not rel.max() <= tol:
                    s = int(np.nanargmax(np.where(np.isfinite(rel), rel, np.inf)))
                    k = int(np.nanargmax(np.where(np.isfinite(new[s] - old[s]), np.abs(new[s] - old[s]), np.inf)))
                    moved.append(Moved(key, f"{robot.velocity_names[k]} (the closed mechanism)", s, float(old[s][k]),
                                       float(new[s][k]), float(rel[s])))
    version = data["model"].get("hash") or 1
    same = version == HASH_VERSION and data["model"].get("sha256") == model_hash(robot)
    changes = model_changes(data, robot)
    if version != HASH_VERSION:
        notes = [f"the baseline was written by a cbkit whose model hash (version {version}) covered no names: its "
                 "names and mass properties are compared instead"]
    elif same and changes:
        notes = ["the baseline's stored names disagree with its own model hash, which is this model's: the baseline "
                 "file was edited after it was written"]
    else:
        notes = [("the model is the one the baseline was written from" if same else
                  "the model differs from the one the baseline was written from (content hash)")]
    if not same:
        links = link_changes(data.get("links"), robot)
        notes += links
        if version == HASH_VERSION and not changes and not moved and not links:
            changes = ["the model differs from the one the baseline was written from (content hash), in a fact that "
                       "moves no stored quantity at the stored states (a C-B parameter or mass property that the "
                       "states do not reach): rewrite the baseline if the change is intended"]
    stored = data.get("engines") or {}
    notes += [f"written with {k} {stored.get(k, 'unknown')}, installed {v}" for k, v in engine_versions().items()
              if stored.get(k) != v]
    if data.get("cbkit") != cbkit_version():
        notes.append(f"written with cbkit {data.get('cbkit')}, installed {cbkit_version()}")
    return CheckReport(str(path), tuple(moved), errors, same, tuple(notes), tuple(changes))


def check_text(report: CheckReport, model_name: str) -> str:
    """What ``cbkit check`` and ``assert_dynamics_unchanged`` say of a report that did
    not pass: the model's changes by name, then the table of what moved."""
    lines = []
    if report.changes:
        lines.append(f"{report.path}: the model is not the baseline's ({model_name}):")
        lines += [f"- {c}" for c in report.changes]
    if report.moved:
        lines += ([""] if lines else []) + [f"{report.path}: {len(report.moved)} quantities moved ({model_name})", "",
                                             moved_table(report)]
    return "\n".join(lines)


def stored_model_spec(model, baseline) -> str:
    """How a baseline names its model: a bundled name as given; a file relative to the
    baseline's folder, so that ``cbkit check`` finds it from any working folder and the
    two can move together (a repository checked out elsewhere)."""
    from cbkit.robotfile import bundled_robots

    text = str(model)
    if text in bundled_robots() or "<robot" in text or not Path(text).exists():
        return text
    return os.path.relpath(Path(text).resolve(), Path(baseline).resolve().parent)


def resolve_model(baseline, spec: str) -> str:
    """The model a baseline names (``model.spec``), to load: a bundled name as is; a
    relative path taken from the baseline's folder (where :func:`stored_model_spec`
    puts it), else from the working folder (baselines of older cbkit stored the path
    as typed).

    Raises
    ------
    BaselineError
        Neither exists: the message names every path tried.
    """
    from cbkit.robotfile import bundled_robots

    if spec in bundled_robots():
        return spec
    given = Path(spec)
    tried = [given] if given.is_absolute() else [Path(baseline).resolve().parent / given, Path.cwd() / given]
    for candidate in tried:
        if candidate.exists():
            return str(candidate)
    where = " nor ".join(f"{t}" + ("" if given.is_absolute() else " (relative to the baseline)" if k == 0 else
                                   " (relative to the working folder)") for k, t in enumerate(tried))
    found = f"which is neither {where}" if len(tried) > 1 else f"which does not exist at {where}"
    raise BaselineError(f"{baseline}: names the model {spec!r}, {found}; give MODEL")


def moved_table(report: CheckReport) -> str:
    """The quantities that moved, as a Markdown table (empty string if none)."""
    if not report.moved:
        return ""
    lines = ["| quantity | where | worst state | old | new | error |", "|---|---|---|---|---|---|"]
    lines += [f"| {m.quantity} | {markdown_cell(m.where)} | #{m.state} | {m.old:.10g} | {m.new:.10g} | {m.error:.2e} |"
              for m in report.moved]
    return "\n".join(lines)
