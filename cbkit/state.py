"""Checking and shaping the joint-state arrays every algorithm takes."""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError
from .model import Robot

__all__ = ["joint_state", "split_by_joint", "unit_batch", "gravity_payload", "flat_states", "tree_state", "out_array",
           "velocity_like", "positive_int", "random_source", "check_budget", "MAX_BATCH_VALUES", "MAX_ABS_VALUE",
           "check_magnitude"]


def positive_int(name: str, value, *, minimum: int = 1, maximum: int | None = None, limit_name: str = "") -> int:
    """A size argument (a count of states, samples, seeds, steps, points...), checked.

    Parameters
    ----------
    name : str
        The argument as the caller knows it (``"chunk"``, ``"--samples"``), for the message.
    value : int
        A Python or numpy integer (not a bool, not a float: ``2.5`` states is a mistake,
        and ``1e10`` given where a count is meant is refused rather than truncated).
    minimum : int
        The smallest value allowed (1 by default; 0 where "none" is meaningful).
    maximum : int, optional
        The largest value allowed: a bound on what one call may allocate or run.
    limit_name : str
        What ``maximum`` is (the constant's name), said in the message.

    Returns
    -------
    int

    Raises
    ------
    InputError
        Naming the argument, the value and the bound.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name} must be an integer >= {minimum}, got {type(value).__name__} {value!r}")
    value = int(value)
    if value < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        bound = f" ({limit_name})" if limit_name else ""
        raise InputError(f"{name} = {value:,} exceeds the limit of {maximum:,}{bound}")
    return value


def random_source(rng, name: str = "rng") -> np.random.Generator:
    """``numpy.random.default_rng(rng)``, a bad seed (negative, non-integer, NaN) an
    :class:`~cbkit.errors.InputError` naming ``name`` instead of numpy's ValueError.

    Parameters
    ----------
    rng : numpy Generator, int or None
        A generator (returned as it is) or a seed, an integer >= 0.
    name : str
        The argument's name for the message (``"--seed"`` on the command line).
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (bool, np.bool_)) or (rng is not None and not isinstance(rng, (int, np.integer, np.random.SeedSequence,
                                                                                     np.random.BitGenerator))):
        raise InputError(f"{name} must be a numpy Generator or an integer seed >= 0, got {type(rng).__name__} {rng!r}")
    if isinstance(rng, (int, np.integer)) and rng < 0:
        raise InputError(f"{name} must be an integer seed >= 0, got {int(rng)}")
    return np.random.default_rng(rng)


#: the most float64 values the largest arrays of one call may hold (2**28, 2 GiB): past it
#: a command is refused before it allocates (see :func:`check_budget`)
MAX_BATCH_VALUES = 2**28


def check_budget(what: str, states: int, per_state: int, *, limit: int = MAX_BATCH_VALUES) -> None:
    """Refuse work whose arrays would hold more than ``limit`` float64 values.

    The one place the size of a batch is bounded (compare, diff, validate, simulate,
    spaces... call it with what their largest arrays hold per state, e.g.
    ``dof * dof`` for mass matrices or Jacobians).

    Parameters
    ----------
    what : str
        The argument that sets ``states`` (``"--states"``), named in the message.
    states : int
        States (or samples, steps) asked for.
    per_state : int
        Float64 values each one needs in the largest array.
    limit : int
        :data:`MAX_BATCH_VALUES` by default.

    Raises
    ------
    InputError
        Naming ``what``, the product and the limit (with the largest count allowed).
    """
    states, per_state = int(states), max(1, int(per_state))
    if states * per_state > limit:
        raise InputError(f"{what} = {states:,} needs {states * per_state:,} values ({per_state:,} a state); at most "
                         f"{limit:,} (MAX_BATCH_VALUES, {8 * limit / 2**30:g} GiB): give at most {limit // per_state:,}")


#: the largest magnitude of a joint value, rate or acceleration the commands take, and of
#: an IK target's coordinate [SI]: past it products of two of them with a robot's masses
#: and lengths overflow to inf (``cbkit fk --rates 1e300`` printed inf and NaN). The
#: algorithms themselves accept any finite value (their results may then overflow).
MAX_ABS_VALUE = 1e100


def check_magnitude(name: str, values) -> None:
    """Refuse an array with an entry beyond :data:`MAX_ABS_VALUE` (InputError naming
    ``name``, the value and its index)."""
    arr = np.asarray(values, dtype=float)
    if arr.size and not np.abs(arr).max() <= MAX_ABS_VALUE:
        index = tuple(int(i) for i in np.argwhere(~(np.abs(arr) <= MAX_ABS_VALUE))[0])
        raise InputError(f"{name}: |{float(arr[index]):.3g}| at index {index} is beyond {MAX_ABS_VALUE:g} "
                         "(MAX_ABS_VALUE), past which the results overflow")


def _all_finite(arr: np.ndarray) -> bool:
    """True when no entry is NaN or inf: a non-finite entry makes the sum non-finite
    (small arrays are summed in Python, faster than a numpy call)."""
    if arr.size <= 64:
        return math.isfinite(sum(arr.ravel().tolist())) or bool(np.isfinite(arr).all())
    return math.isfinite(arr.sum()) or bool(np.isfinite(arr).all())


def _array(robot: Robot, name: str, value, like: np.ndarray | None) -> np.ndarray:
    size = robot.nq if like is None else robot.nv  # q, or a velocity-like array
    if (type(value) is np.ndarray and value.dtype == np.float64 and value.ndim
            and value.shape[-1] == size and (like is None or value.shape[:-1] == like.shape[:-1])
            and _all_finite(value)):
        return value  # the common case, checked cheaply
    if value is None:
        if like is None:
            raise InputError(f"{name} is required")
        return np.zeros(like.shape[:-1] + (size,))
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric: {exc}") from None
    if arr.ndim == 0 or arr.shape[-1] != size:
        what = "dof" if robot.nq == robot.nv else ("nq" if like is None else "nv")
        raise InputError(
            f"{name} must have shape ({what},) or (N, {what}) with {what} = {size} for {robot.name!r}, got shape {arr.shape}"
        )
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(f"{name} has a non-finite value at index {tuple(int(i) for i in bad)}")
    if like is not None and arr.shape[:-1] != like.shape[:-1]:
        try:
            arr = np.broadcast_to(arr, like.shape[:-1] + (size,))
        except ValueError:
            raise InputError(f"{name} has shape {arr.shape}, q has shape {like.shape}") from None
    return arr


#: how far a floating base's quaternion may be from unit norm (it is normalised then)
QUATERNION_TOLERANCE = 1e-6


def _check_quaternion(robot: Robot, q: np.ndarray) -> None:
    norm = np.linalg.norm(q[..., 3:7], axis=-1)
    bad = np.abs(norm - 1.0) > QUATERNION_TOLERANCE
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(np.atleast_1d(bad))[0]) if q.ndim > 1 else ()
        raise InputError(f"q{list(where) if where else ''}: the floating base's quaternion (qx, qy, qz, qw = q[3:7]) "
                         f"has norm {float(np.atleast_1d(norm)[where or 0]):.6g}; it must be a unit quaternion "
                         f"(within {QUATERNION_TOLERANCE:g})")


def joint_state(robot: Robot, q, qd=None, qdd=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate ``q``, ``qd``, ``qdd`` and return them as float arrays of one shape.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
        Joint values [rad or m].
    qd, qdd : array_like, shape (..., dof), optional
        Joint rates [rad/s or m/s] and accelerations [rad/s^2 or m/s^2]; zeros when None.

    Returns
    -------
    q, qd, qdd : ndarray, shapes (..., nq), (..., dof), (..., dof)

    Raises
    ------
    InputError
        Wrong shape or a NaN/inf entry.
    """
    q = _array(robot, "q", q, None)
    if robot.floating:
        _check_quaternion(robot, q)
    return q, _array(robot, "qd", qd, q), _array(robot, "qdd", qdd, q)


def velocity_like(robot: Robot, name: str, value, q: np.ndarray) -> np.ndarray:
    """Validate one more velocity-like array (rates, accelerations, forces: shape (..., nv))
    for checked joint values ``q``, as :func:`joint_state` does its ``qd``; zeros when None.
    ``name`` names it in the error."""
    return _array(robot, name, value, q)


def split_by_joint(robot: Robot, x: np.ndarray) -> list[np.ndarray]:
    """Split an array of shape (..., nq) into one (..., nvars) view per joint, or of shape
    (..., nv) (rates, accelerations, forces of a floating robot) into (..., nvel) views."""
    if robot.floating and x.shape[-1] == robot.nv:
        return [x[..., k : k + j.type.nvel] for k, j in zip(robot.velocity_offsets, robot.joints)]
    return [x[..., k : k + j.type.nvars] for k, j in zip(robot.offsets, robot.joints)]


def flat_states(*arrays: np.ndarray) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """The leading batch shape of checked arrays of shape (..., nq) or (..., nv), and each
    as an (N, size) C-contiguous array for the kernels (a view where it already is one)."""
    return arrays[0].shape[:-1], [np.ascontiguousarray(a.reshape(-1, a.shape[-1])) for a in arrays]


def unit_batch(q: np.ndarray, nv: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each state once per velocity, with the unit vectors: ``Q`` of shape (N * nv, nq)
    and ``E`` (N * nv, nv), state s at rows ``s * nv .. s * nv + nv - 1`` and ``E`` the
    identity there; for quantities whose column j is an algorithm run at ``e_j``
    (Jacobian, M). ``nv`` defaults to q's length (a fixed base)."""
    nq = q.shape[-1]
    nv = nq if nv is None else nv
    Q = np.repeat(q.reshape(-1, 1, nq), nv, axis=1).reshape(-1, nq)
    return Q, np.tile(np.eye(nv), (Q.shape[0] // nv, 1))


def gravity_payload(robot: Robot, gravity: float | None, payload: float | None) -> tuple[float, float]:
    """The robot's gravity along -Z [m/s^2] and payload [kg], or the overrides given,
    checked: finite, the payload >= 0."""
    for name, value in (("gravity", gravity), ("payload", payload)):
        if value is not None and (isinstance(value, bool) or np.ndim(value) != 0):
            what = ("a magnitude along -Z of the base frame [m/s^2] (a robot on a slope: turn its base, or "
                    "give a C-B fixed first link)") if name == "gravity" else "a mass [kg]"
            raise InputError(f"{name} must be one number, {what}; got {np.shape(value) or type(value).__name__}")
    try:
        g = robot.gravity if gravity is None else float(gravity)
        mp = robot.payload if payload is None else float(payload)
    except (TypeError, ValueError):
        raise InputError(f"gravity and payload must be numbers, got {gravity!r}, {payload!r}") from None
    if not math.isfinite(g) or not math.isfinite(mp) or mp < 0:
        raise InputError(f"gravity and payload must be finite (payload >= 0), got {g!r}, {mp!r}")
    return g, mp


def tree_state(robot: Robot, q, qd=None, qdd=None) -> tuple[Robot, np.ndarray, np.ndarray, np.ndarray]:
    """Checked ``q``, ``qd``, ``qdd`` of a robot with mimic joints, expanded to the tree
    coordinates the solvers compute on: ``x = G q + b``, ``xd = G qd``, ``xdd = G qdd``
    (``Robot.coupling``), with the uncoupled robot they belong to.

    Returns
    -------
    robot : Robot
        ``robot.uncoupled``.
    x, xd, xdd : ndarray, shape (..., nx)
    """
    q, qd, qdd = joint_state(robot, q, qd, qdd)
    G, b = robot.coupling
    Gv = robot.velocity_coupling
    return robot.uncoupled, q @ G.T + b, qd @ Gv.T, qdd @ Gv.T


def out_array(name: str, value, shape: tuple[int, ...], inputs=()) -> np.ndarray:
    """A caller's result array (an ``out=`` argument), checked: a writeable, C-contiguous
    float64 ndarray of exactly ``shape`` that shares no memory with the ``inputs`` (the
    results would overwrite the states they are computed from).

    Raises
    ------
    InputError
        Naming the argument, the expected shape and what was given.
    """
    shape = tuple(int(k) for k in shape)
    if not isinstance(value, np.ndarray):
        raise InputError(f"{name} must be a float64 array of shape {shape}, got {type(value).__name__}")
    if value.shape != shape or value.dtype != np.float64:
        raise InputError(f"{name} must be a float64 array of shape {shape}, got {value.dtype} of shape {value.shape}")
    if not value.flags.c_contiguous or not value.flags.writeable:
        raise InputError(f"{name} must be a writeable C-contiguous array of shape {shape} (the results are written "
                         f"into it in place), got a {'read-only' if not value.flags.writeable else 'strided'} one")
    if any(a is not None and np.may_share_memory(value, a) for a in inputs):
        raise InputError(f"{name} shares memory with an input: the results would overwrite the states they are "
                         "computed from")
    return value
