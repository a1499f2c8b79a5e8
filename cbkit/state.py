"""Checking and shaping the joint-state arrays every algorithm takes."""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError
from .model import Robot

__all__ = ["joint_state", "split_by_joint", "unit_batch", "gravity_payload", "flat_states", "tree_state"]


def _all_finite(arr: np.ndarray) -> bool:
    """True when no entry is NaN or inf: a non-finite entry makes the sum non-finite
    (small arrays are summed in Python, faster than a numpy call)."""
    if arr.size <= 64:
        return math.isfinite(sum(arr.ravel().tolist())) or bool(np.isfinite(arr).all())
    return math.isfinite(arr.sum()) or bool(np.isfinite(arr).all())


def _array(robot: Robot, name: str, value, like: np.ndarray | None) -> np.ndarray:
    if (type(value) is np.ndarray and value.dtype == np.float64 and value.ndim
            and value.shape[-1] == robot.dof and (like is None or value.shape == like.shape)
            and _all_finite(value)):
        return value  # the common case, checked cheaply
    if value is None:
        if like is None:
            raise InputError(f"{name} is required")
        return np.zeros_like(like)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric: {exc}") from None
    if arr.ndim == 0 or arr.shape[-1] != robot.dof:
        raise InputError(
            f"{name} must have shape (dof,) or (N, dof) with dof = {robot.dof} for {robot.name!r}, got shape {arr.shape}"
        )
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(f"{name} has a non-finite value at index {tuple(int(i) for i in bad)}")
    if like is not None and arr.shape != like.shape:
        try:
            arr = np.broadcast_to(arr, like.shape)
        except ValueError:
            raise InputError(f"{name} has shape {arr.shape}, q has shape {like.shape}") from None
    return arr


def joint_state(robot: Robot, q, qd=None, qdd=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate ``q``, ``qd``, ``qdd`` and return them as float arrays of one shape.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., dof)
        Joint values [rad or m].
    qd, qdd : array_like, shape (..., dof), optional
        Joint rates [rad/s or m/s] and accelerations [rad/s^2 or m/s^2]; zeros when None.

    Returns
    -------
    q, qd, qdd : ndarray, shape (..., dof)

    Raises
    ------
    InputError
        Wrong shape or a NaN/inf entry.
    """
    q = _array(robot, "q", q, None)
    return q, _array(robot, "qd", qd, q), _array(robot, "qdd", qdd, q)


def split_by_joint(robot: Robot, x: np.ndarray) -> list[np.ndarray]:
    """Split an array of shape (..., dof) into one (..., nvars) view per joint."""
    return [x[..., k : k + j.type.nvars] for k, j in zip(robot.offsets, robot.joints)]


def flat_states(*arrays: np.ndarray) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """The leading batch shape of checked arrays of shape (..., dof), and each as an
    (N, dof) C-contiguous array for the kernels (a view where it already is one)."""
    dof = arrays[0].shape[-1]
    return arrays[0].shape[:-1], [np.ascontiguousarray(a.reshape(-1, dof)) for a in arrays]


def unit_batch(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each state once per variable, with the unit vectors: ``Q`` and ``E`` of shape
    (N * dof, dof), state s at rows ``s * dof .. s * dof + dof - 1`` and ``E`` the identity
    there; for quantities whose column j is an algorithm run at ``e_j`` (Jacobian, M)."""
    dof = q.shape[-1]
    Q = np.repeat(q.reshape(-1, 1, dof), dof, axis=1).reshape(-1, dof)
    return Q, np.tile(np.eye(dof), (Q.shape[0] // dof, 1))


def gravity_payload(robot: Robot, gravity: float | None, payload: float | None) -> tuple[float, float]:
    """The robot's gravity along -Z [m/s^2] and payload [kg], or the overrides given,
    checked: finite, the payload >= 0."""
    g = robot.gravity if gravity is None else float(gravity)
    mp = robot.payload if payload is None else float(payload)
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
    return robot.uncoupled, q @ G.T + b, qd @ G.T, qdd @ G.T
