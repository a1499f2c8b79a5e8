"""Floating-base coordinate layouts: cbkit's, and each engine's, mapped explicitly.

cbkit's convention is Pinocchio's free-flyer layout (``docs/engines.md``, "Whole trees and floating bases"):
for a robot whose root link is free,

* ``q[:7] = (x, y, z, qx, qy, qz, qw)``: the root link frame's origin in the world [m]
  and its orientation as a unit quaternion, scalar last;
* ``v[:6] = (v, w)``: the root frame origin's linear velocity [m/s], then the root's
  angular velocity [rad/s], both in the **root link's frame**;
* ``a[:6] = d/dt v[:6]``: the time derivative of those components (Pinocchio's spatial
  acceleration in the root frame, not the classical acceleration of the origin);
* ``tau[:6] = (f, m)``: force [N] then moment [N m] on the root at its origin, in the
  root frame (the dual of ``v[:6]``).

Each engine stores the root's state its own way (:data:`FLOATING_LAYOUTS`). The maps
below take cbkit's root state to the layout of MuJoCo's and Drake's state vectors (and of
PyBullet's world-frame base velocity; its dynamics queries take another one, which the
PyBullet adapter maps itself): positions :func:`base_positions`,
velocities ``v_engine = T v`` with ``T = base_velocity_map(engine, q)`` (6x6), and
accelerations ``a_engine = T a + base_acceleration_offset(engine, q, v)``. Forces,
mass matrices and Jacobians come back through the same ``T``: ``tau = T^T tau_engine``,
``M = T^T M_engine T``, ``J = J_engine T`` (power is the same in both layouts).
The joint coordinates after the root are the same in every engine (mapped by name).
"""

from __future__ import annotations

import numpy as np

__all__ = ["FLOATING_LAYOUTS", "quaternion_matrix", "base_positions", "base_velocity_map", "base_acceleration_offset",
           "engine_base_state", "cbkit_base_positions", "BaseMap"]

#: each engine's floating-base layout, as its documentation and API state it
FLOATING_LAYOUTS = {
    "cbkit": dict(
        joint="free root (Pinocchio's JointModelFreeFlyer layout)",
        q="x, y, z, qx, qy, qz, qw (root link frame in the world)",
        v="vx, vy, vz, wx, wy, wz (root frame origin, root link frame)",
        tau="fx, fy, fz, mx, my, mz (on the root at its origin, root link frame)"),
    "pinocchio": dict(
        joint="JointModelFreeFlyer as the root joint (buildModelFromXML(text, JointModelFreeFlyer()))",
        q="x, y, z, qx, qy, qz, qw (root link frame in the world)",
        v="vx, vy, vz, wx, wy, wz (root link frame)",
        tau="fx, fy, fz, mx, my, mz (root link frame)"),
    "mujoco": dict(
        joint="free joint on the root body (URDF joint of type floating from a link named world)",
        q="x, y, z, qw, qx, qy, qz (quaternion scalar first)",
        v="vx, vy, vz in the world frame, then wx, wy, wz in the root body's frame",
        tau="fx, fy, fz in the world frame, then mx, my, mz in the root body's frame"),
    "drake": dict(
        joint="QuaternionFloatingJoint added by Finalize() to an unwelded root body",
        q="qw, qx, qy, qz, x, y, z (GetPositionNames: *_qw, *_qx, *_qy, *_qz, *_x, *_y, *_z)",
        v="wx, wy, wz, vx, vy, vz, both in the world frame (GetVelocityNames: *_wx ... *_vz)",
        tau="mx, my, mz, fx, fy, fz, both in the world frame"),
    "pybullet": dict(
        joint="base of a multibody loaded with useFixedBase=False (a root of mass 0 stays fixed)",
        q="x, y, z, qx, qy, qz, qw of the root's centre-of-mass frame, not its link frame (reset/getBasePosition"
          "AndOrientation); calculateInverseDynamics composes the quaternion's roll, pitch, yaw as Rx Ry Rz",
        v="reset/getBaseVelocity: centre-of-mass velocity and angular velocity in the world frame; "
          "calculateInverseDynamics and calculateMassMatrix: wx, wy, wz, then vx, vy, vz of the centre of mass, "
          "in its frame (accelerations: its classical acceleration there)",
        tau="fx, fy, fz, then mx, my, mz about the centre of mass, in its frame"),
}


def quaternion_matrix(quat_xyzw) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion ``(qx, qy, qz, qw)``."""
    x, y, z, w = np.asarray(quat_xyzw, float)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _skew(a) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def base_positions(engine: str, q7) -> np.ndarray:
    """The engine's root position coordinates from cbkit's ``q[:7]`` (7,).

    PyBullet's base is its inertial frame: see :func:`engine_base_state`, which needs
    the root link's inertial offset."""
    q7 = np.asarray(q7, float)
    p, (x, y, z, w) = q7[:3], q7[3:7]
    if engine in ("cbkit", "pinocchio", "pybullet"):
        return q7.copy()
    if engine == "mujoco":
        return np.array([*p, w, x, y, z])
    if engine == "drake":
        return np.array([w, x, y, z, *p])
    raise ValueError(f"no floating layout for engine {engine!r}")


def cbkit_base_positions(engine: str, qe) -> np.ndarray:
    """Inverse of :func:`base_positions`: cbkit's ``q[:7]`` from the engine's (7,)."""
    qe = np.asarray(qe, float)
    if engine in ("cbkit", "pinocchio", "pybullet"):
        return qe.copy()
    if engine == "mujoco":
        return np.array([*qe[:3], *qe[4:7], qe[3]])
    if engine == "drake":
        return np.array([*qe[4:7], *qe[1:4], qe[0]])
    raise ValueError(f"no floating layout for engine {engine!r}")


def base_velocity_map(engine: str, q7, com=None) -> np.ndarray:
    """``T`` (6, 6) with ``v_engine[:6] = T @ v[:6]`` at root pose ``q[:7]``.

    Parameters
    ----------
    engine : str
    q7 : array (7,)
        cbkit's root pose.
    com : array (3,), optional
        PyBullet only: the root's centre of mass in its link frame [m] (PyBullet's base
        velocity is its centre of mass's).
    """
    R = quaternion_matrix(np.asarray(q7, float)[3:7])
    T = np.zeros((6, 6))
    if engine in ("cbkit", "pinocchio"):
        return np.eye(6)
    if engine == "mujoco":
        T[:3, :3], T[3:, 3:] = R, np.eye(3)
    elif engine == "drake":
        T[:3, 3:], T[3:, :3] = R, R
    elif engine == "pybullet":
        c = np.zeros(3) if com is None else np.asarray(com, float)
        T[:3, :3] = R  # v_com = R (v + w x c) = R v - R [c]x w
        T[:3, 3:] = -R @ _skew(c)
        T[3:, 3:] = R
    else:
        raise ValueError(f"no floating layout for engine {engine!r}")
    return T


def _cross3(a, b) -> np.ndarray:
    """The cross product of two 3-vectors (np.cross costs 20 times more on them: the zoo's
    floating models call this at every state of every query)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def base_acceleration_offset(engine: str, q7, v6, com=None) -> np.ndarray:
    """``d/dt(T) v[:6]`` (6,): ``a_engine[:6] = T a[:6] + offset``; zero where the
    engine's velocity is in the root frame like cbkit's."""
    R = quaternion_matrix(np.asarray(q7, float)[3:7])
    v6 = np.asarray(v6, float)
    lin, ang = v6[:3], v6[3:]
    out = np.zeros(6)
    if engine in ("cbkit", "pinocchio"):
        return out
    if engine == "mujoco":
        out[:3] = R @ _cross3(ang, lin)  # d/dt (R v) = R (a + w x v)
    elif engine == "drake":
        out[3:] = R @ _cross3(ang, lin)  # d/dt (R w) = R (dw/dt + w x w) = R dw/dt
    elif engine == "pybullet":
        c = np.zeros(3) if com is None else np.asarray(com, float)
        out[:3] = R @ _cross3(ang, lin + _cross3(ang, c))
    else:
        raise ValueError(f"no floating layout for engine {engine!r}")
    return out


def engine_base_state(engine: str, q7, v6=None, a6=None, com=None):
    """cbkit's root state in an engine's layout: ``(q_e, v_e, a_e)`` (7,), (6,), (6,)
    (None where not given). For PyBullet ``com`` is the root's centre of mass in its link
    frame and the position is that of the inertial frame (orientation: the root link's,
    for an inertial frame not rotated from it)."""
    q_e = base_positions(engine, q7)
    if engine == "pybullet" and com is not None:
        q_e[:3] = q_e[:3] + quaternion_matrix(q7[3:7]) @ np.asarray(com, float)
    T = base_velocity_map(engine, q7, com)
    v_e = None if v6 is None else T @ np.asarray(v6, float)
    a_e = None if a6 is None else T @ np.asarray(a6, float) + base_acceleration_offset(engine, q7, v6, com)
    return q_e, v_e, a_e


class BaseMap:
    """cbkit's free-flyer layout to an engine's at one state, on tree vectors whose first
    six entries are the root's (in cbkit's layout on one side, the engine's on the other).

    Parameters
    ----------
    engine : str
    q7, v6 : array (7,), (6,)
        cbkit's root pose and velocity at the state.
    com : array (3,), optional
        PyBullet: the root's centre of mass in its link frame [m].

    Notes
    -----
    With ``v_e = T v`` and ``a_e = T a + o`` (``o`` = :func:`base_acceleration_offset`),
    the engine's equations ``M_e a_e + b_e = tau_e`` become cbkit's with
    ``M = T^T M_e T``, ``b = T^T (b_e + M_e[:, root] o)``, ``tau = T^T tau_e``; a point's
    classical acceleration at ``a = 0`` is the engine's at ``a_e = o``.
    """

    def __init__(self, engine: str, q7, v6, com=None):
        self.T = base_velocity_map(engine, q7, com)
        self.o = base_acceleration_offset(engine, q7, v6, com)
        self._T_inv = None

    @property
    def T_inv(self) -> np.ndarray:
        """``T``'s inverse, computed when first asked (forward dynamics only)."""
        if self._T_inv is None:
            self._T_inv = np.linalg.inv(self.T)
        return self._T_inv

    def _full(self, n: int) -> np.ndarray:
        out = np.eye(n)
        out[:6, :6] = self.T
        return out

    def velocity(self, v) -> np.ndarray:
        """Engine rates from cbkit's."""
        out = np.array(v, float)
        out[:6] = self.T @ out[:6]
        return out

    def acceleration(self, a) -> np.ndarray:
        """Engine accelerations from cbkit's."""
        out = np.array(a, float)
        out[:6] = self.T @ out[:6] + self.o
        return out

    def acceleration_back(self, a_e) -> np.ndarray:
        """cbkit's accelerations from the engine's."""
        out = np.array(a_e, float)
        out[:6] = self.T_inv @ (out[:6] - self.o)
        return out

    def force(self, tau_e) -> np.ndarray:
        """cbkit's generalized forces from the engine's."""
        out = np.array(tau_e, float)
        out[:6] = self.T.T @ out[:6]
        return out

    def force_to_engine(self, tau) -> np.ndarray:
        """The engine's generalized forces from cbkit's."""
        out = np.array(tau, float)
        out[:6] = self.T_inv.T @ out[:6]
        return out

    def matrix(self, M_e) -> np.ndarray:
        """cbkit's mass matrix from the engine's."""
        Tf = self._full(len(M_e))
        return Tf.T @ M_e @ Tf

    def bias(self, b_e, M_e) -> np.ndarray:
        """cbkit's bias C v + g from the engine's bias and mass matrix."""
        return self.force(np.asarray(b_e, float) + np.asarray(M_e)[:, :6] @ self.o)

    def jacobian(self, J_e) -> np.ndarray:
        """A Jacobian's columns in cbkit's rates from the engine's."""
        out = np.array(J_e, float)
        out[:, :6] = out[:, :6] @ self.T
        return out
