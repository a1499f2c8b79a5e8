"""Joint-space rigid-body dynamics: mass matrix, bias and gravity forces, forward dynamics.

Every function here is built on the exact recursive inverse dynamics
(:func:`cbkit.dynamics.inverse_dynamics`, ``formulation="exact"``), which the validation
suite holds equal to the reference engines. The equation of motion in the robot's
generalized coordinates (an S joint contributes theta and phi) is

    tau = M(q) qdd + C(q, qd) qd + g(q)

with the robot's gravity (along -Z of the base frame) and its payload (a point mass at
the end-effector point), both overridable as in ``inverse_dynamics``.
"""

from __future__ import annotations

import numpy as np

from .dynamics import _gravity_payload, inverse_dynamics
from .errors import InputError
from .kinematics import forward_kinematics
from .model import Robot
from .state import joint_state, unit_batch

__all__ = ["mass_matrix", "bias_forces", "gravity_torques", "forward_dynamics", "kinetic_energy", "potential_energy"]


def _id(robot: Robot, q, qd, qdd, gravity, payload) -> np.ndarray:
    return inverse_dynamics(robot, q, qd, qdd, gravity=gravity, payload=payload).tau


def mass_matrix(robot: Robot, q, payload: float | None = None) -> np.ndarray:
    """The joint-space mass matrix M(q).

    Column j is the inverse dynamics of a unit acceleration of variable j with zero
    rates and no gravity, ``M[:, j] = ID(q, 0, e_j)``: ``dof`` exact O(n) recursions,
    run as one batch through the compiled kernel, so O(n^2) per state like the
    composite-rigid-body algorithm (CRBA). Why not CRBA itself: a C-B S joint's phi
    turns link i alone while the links after it only translate (eq. 2.10), which is not a
    joint of a rigid-body tree; CRBA would need the unfolded mimic mechanism and its
    coupling, where these columns reuse the one recursion the engines already confirm.
    The result is symmetrized (``(M + M^T) / 2``), which removes rounding only; the
    kinetic energy of the links, ``qd . M qd / 2 = kinetic_energy(q, qd)``, checks it
    independently (tests).

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., dof)
        Joint values [rad or m].
    payload : float, optional
        Point mass at the end effector [kg]; the robot's when None.

    Returns
    -------
    ndarray, shape (..., dof, dof)
        Symmetric positive definite (for a robot whose links have mass) [kg m^2, kg m, kg].
    """
    q, _, _ = joint_state(robot, q)
    dof = robot.dof
    batch = q.shape[:-1]
    Q, E = unit_batch(q)
    cols = _id(robot, Q, np.zeros_like(Q), E, 0.0, payload).reshape(-1, dof, dof)  # [state, column j, row i]
    M = np.swapaxes(cols, -1, -2)
    M = 0.5 * (M + np.swapaxes(M, -1, -2))
    return M.reshape(batch + (dof, dof))


def gravity_torques(robot: Robot, q, gravity: float | None = None, payload: float | None = None) -> np.ndarray:
    """Generalized gravity forces g(q): the torques that hold the robot still at ``q``.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., dof)
        Joint values [rad or m].
    gravity : float, optional
        Magnitude along -Z of the base frame [m/s^2]; the robot's when None.
    payload : float, optional
        [kg]; the robot's when None.

    Returns
    -------
    ndarray, shape (..., dof)
        [N m for angles, N for h]; ``inverse_dynamics(q, 0, 0).tau``.
    """
    q, qd, qdd = joint_state(robot, q)
    return _id(robot, q, qd, qdd, gravity, payload)


def bias_forces(robot: Robot, q, qd, gravity: float | None = None, payload: float | None = None) -> np.ndarray:
    """Bias forces ``C(q, qd) qd + g(q)`` (Pinocchio's ``nonLinearEffects``).

    Parameters
    ----------
    robot : Robot
    q, qd : array_like, shape (..., dof)
        Joint values [rad or m] and rates [rad/s or m/s].
    gravity, payload : float, optional
        As in :func:`gravity_torques`.

    Returns
    -------
    ndarray, shape (..., dof)
        ``inverse_dynamics(q, qd, 0).tau`` [N m or N]: Coriolis, centrifugal and gravity
        terms; subtract :func:`gravity_torques` for ``C(q, qd) qd`` alone.
    """
    q, qd, qdd = joint_state(robot, q, qd)
    return _id(robot, q, qd, qdd, gravity, payload)


def forward_dynamics(robot: Robot, q, qd, tau, gravity: float | None = None, payload: float | None = None) -> np.ndarray:
    """Joint accelerations under applied generalized forces: ``qdd = M^-1 (tau - b)``.

    Solved with the joint-space mass matrix and an LU solve of each state's
    (dof x dof) system, batched in numpy. M is symmetric positive definite, so a Cholesky
    factorisation would do half the work; numpy has no batched triangular solve, and for
    the arms cbkit meets (dof <= 12 or so) the solve costs less than forming M.

    Parameters
    ----------
    robot : Robot
    q, qd : array_like, shape (..., dof)
        Joint values [rad or m] and rates [rad/s or m/s].
    tau : array_like, shape (..., dof)
        Applied generalized forces [N m or N].
    gravity, payload : float, optional
        As in :func:`gravity_torques`.

    Returns
    -------
    ndarray, shape (..., dof)
        [rad/s^2 or m/s^2].

    Raises
    ------
    InputError
        Bad shapes or non-finite values, or a singular mass matrix (a chain whose moving
        links carry no mass or inertia about some joint axis).
    """
    q, qd, tau = joint_state(robot, q, qd, tau)
    M = mass_matrix(robot, q, payload)
    b = bias_forces(robot, q, qd, gravity, payload)
    try:
        return np.linalg.solve(M, (tau - b)[..., None])[..., 0]
    except np.linalg.LinAlgError:
        raise InputError(f"{robot.name}: the mass matrix is singular (a joint moves no mass or inertia)") from None


def kinetic_energy(robot: Robot, q, qd, payload: float | None = None) -> np.ndarray:
    """Kinetic energy summed over the links (and the payload point).

    ``sum_i m_i |v_ci|^2 / 2 + w_i . I_i w_i / 2 + m_p |v_{n+1}|^2 / 2``, from the link
    velocities of :func:`cbkit.forward_kinematics`; it equals ``qd . M(q) qd / 2``.

    Parameters
    ----------
    robot : Robot
    q, qd : array_like, shape (..., dof)
        Joint values [rad or m] and rates [rad/s or m/s].
    payload : float, optional
        [kg]; the robot's when None.

    Returns
    -------
    ndarray, shape (...)
        [J].
    """
    q, qd, _ = joint_state(robot, q, qd)
    _, mp = _gravity_payload(robot, None, payload)
    k = forward_kinematics(robot, q, qd)
    mass = np.array([l.mass for l in robot.links])
    R = k.link_frames[..., :3, :3]
    I_world = R @ np.array([l.inertia_matrix for l in robot.links]) @ np.swapaxes(R, -1, -2)
    w = k.angular_velocities
    rot = np.einsum("...ni,...nij,...nj->...", w, I_world, w)
    trans = np.einsum("n,...ni,...ni->...", mass, k.com_velocities, k.com_velocities)
    tip = mp * np.sum(k.velocities[..., -1, :] ** 2, axis=-1)
    return 0.5 * (rot + trans + tip)


def potential_energy(robot: Robot, q, gravity: float | None = None, payload: float | None = None) -> np.ndarray:
    """Gravitational potential energy, zero at z = 0 of the base frame.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., dof)
        Joint values [rad or m].
    gravity, payload : float, optional
        As in :func:`gravity_torques`.

    Returns
    -------
    ndarray, shape (...)
        ``g (sum_i m_i z_ci + m_p z_{n+1})`` [J]; its gradient in q is
        :func:`gravity_torques`.
    """
    q, _, _ = joint_state(robot, q)
    g, mp = _gravity_payload(robot, gravity, payload)
    k = forward_kinematics(robot, q)
    mass = np.array([l.mass for l in robot.links])
    return g * (k.com_positions[..., 2] @ mass + mp * k.positions[..., -1, 2])
