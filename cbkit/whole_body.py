"""What legged and humanoid users reach for: the whole robot's centre of mass, its
Jacobian, and the centroidal momentum matrix.

All three are sums over the links (and the payload, a point at the tip of link n) of the
link quantities :func:`cbkit.forward_kinematics` gives; their columns come from the
kinematics at a unit rate of each velocity, as :func:`cbkit.jacobian`'s do. They are
held equal to Pinocchio's ``centerOfMass``, ``jacobianCenterOfMass`` and ``ccrba`` in
the tests.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .kinematics import Kinematics, forward_kinematics
from .model import Robot
from .state import joint_state, tree_state, unit_batch

__all__ = ["center_of_mass", "com_jacobian", "centroidal_momentum_matrix", "centroidal_momentum"]


def _masses(robot: Robot) -> tuple[np.ndarray, float]:
    m = np.array([l.mass for l in robot.links])
    total = float(m.sum() + robot.payload)
    if total <= 0:
        raise InputError(f"{robot.name}: no link has mass, so there is no centre of mass")
    return m, total


def _com(robot: Robot, k: Kinematics, field: str, tip: str) -> np.ndarray:
    m, total = _masses(robot)
    return (np.einsum("n,...ni->...i", m, getattr(k, field)) + robot.payload * getattr(k, tip)[..., -1, :]) / total


def center_of_mass(robot: Robot, q, qd=None, qdd=None, *, backend: str = "auto") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The whole robot's centre of mass, its velocity and acceleration.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
    qd, qdd : array_like, shape (..., nv), optional
        Zeros when None.
    backend : {"auto", "numpy", "compiled"}

    Returns
    -------
    c, c_dot, c_ddot : ndarray, shape (..., 3)
        Base frame [m, m/s, m/s^2]; links and the payload, weighted by mass
        (Pinocchio's ``centerOfMass(model, data, q, v, a)``: ``data.com[0]``, ``vcom[0]``,
        ``acom[0]``).
    """
    k = forward_kinematics(robot, q, qd, qdd, backend=backend)
    return (_com(robot, k, "com_positions", "positions"), _com(robot, k, "com_velocities", "velocities"),
            _com(robot, k, "com_accelerations", "accelerations"))


def _columns(robot: Robot, q, backend: str, quantity) -> np.ndarray:
    """A quantity linear in the rates, as a matrix: ``quantity(tree, k)`` of the kinematics
    at each unit rate (shape (N*nv, rows)) arranged as (..., rows, nv); a mimic joint's
    column added to its leader's by G."""
    if robot.coupled:
        tree, x, _, _ = tree_state(robot, q)
        G = robot.velocity_coupling
    else:
        tree, (x, _, _), G = robot, joint_state(robot, q), None
    batch, nv = x.shape[:-1], tree.nv
    Q, E = unit_batch(x, nv)
    cols = quantity(tree, forward_kinematics(tree, Q, E, backend=backend))
    out = np.swapaxes(cols.reshape(-1, nv, cols.shape[-1]), -1, -2).reshape(batch + (cols.shape[-1], nv))
    return out if G is None else out @ G


def com_jacobian(robot: Robot, q, *, backend: str = "auto") -> np.ndarray:
    """The Jacobian of the centre of mass: ``c_dot = J_c qd``.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)

    Returns
    -------
    ndarray, shape (..., 3, nv)
        Base frame [m/s per unit rate] (Pinocchio's ``jacobianCenterOfMass``).
    """
    return _columns(robot, q, backend, lambda tree, k: _com(tree, k, "com_velocities", "velocities"))


def _momentum(robot: Robot, k: Kinematics, c: np.ndarray) -> np.ndarray:
    """Linear momentum and angular momentum about ``c`` (..., 3), stacked (..., 6)."""
    m, _ = _masses(robot)
    lin = np.einsum("n,...ni->...i", m, k.com_velocities) + robot.payload * k.velocities[..., -1, :]
    R = k.link_frames[..., :3, :3]
    I = R @ np.array([l.inertia_matrix for l in robot.links]) @ np.swapaxes(R, -1, -2)
    spin = np.einsum("...nij,...nj->...i", I, k.angular_velocities)
    r = k.com_positions - c[..., None, :]
    orbital = np.einsum("n,...ni->...i", m, np.cross(r, k.com_velocities))
    orbital += robot.payload * np.cross(k.positions[..., -1, :] - c, k.velocities[..., -1, :])
    return np.concatenate([lin, spin + orbital], axis=-1)


def centroidal_momentum(robot: Robot, q, qd, *, backend: str = "auto") -> np.ndarray:
    """The centroidal momentum ``h_G``: linear momentum, then angular momentum about the
    centre of mass, base-frame axes, shape (..., 6) [kg m/s, kg m^2/s] (Pinocchio's
    ``computeCentroidalMomentum``)."""
    k = forward_kinematics(robot, q, qd, backend=backend)
    return _momentum(robot, k, _com(robot, k, "com_positions", "positions"))


def centroidal_momentum_matrix(robot: Robot, q, *, backend: str = "auto") -> np.ndarray:
    """The centroidal momentum matrix ``A_G``: ``h_G = A_G qd``.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)

    Returns
    -------
    ndarray, shape (..., 6, nv)
        Rows 0-2 linear momentum, rows 3-5 angular momentum about the centre of mass,
        base-frame axes [kg m/s, kg m^2/s per unit rate] (Pinocchio's ``ccrba``,
        ``data.Ag``).
    """
    return _columns(robot, q, backend, lambda tree, k: _momentum(tree, k, _com(tree, k, "com_positions", "positions")))
