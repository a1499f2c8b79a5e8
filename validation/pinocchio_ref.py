"""Pinocchio as the reference engine, on the URDF that cbkit exports.

:class:`PinocchioReference` exports a robot with :func:`cbkit.converters.urdf.to_urdf`,
builds a Pinocchio model from it (mimic joints on), and answers in cbkit's terms: joint
variables in C-B order, every vector in base-frame components, SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from cbkit.converters.urdf import frame_link_name, to_urdf
from cbkit.model import Robot
from cbkit.state import joint_state
from cbkit.errors import EngineError

__all__ = ["PinocchioReference", "ReferenceKinematics"]


@dataclass(frozen=True, eq=False)
class ReferenceKinematics:
    """Pinocchio's answer for a batch of states (shapes as in :class:`cbkit.Kinematics`).

    Attributes
    ----------
    frames : ndarray, shape (N, n+1, 4, 4)
        C-B frames 1..n+1 in the base frame.
    velocities : ndarray, shape (N, n+1, 3)
        Linear velocity of each frame's origin [m/s].
    accelerations : ndarray, shape (N, n+1, 3)
        Classical linear acceleration of each frame's origin [m/s^2].
    """

    frames: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


class PinocchioReference:
    """A Pinocchio model of a cbkit robot, built from its exported URDF.

    Parameters
    ----------
    robot : Robot
    urdf_text : str, optional
        The URDF to load; by default ``to_urdf(robot)``.
    """

    def __init__(self, robot: Robot, urdf_text: str | None = None):
        self.robot = robot
        self.urdf = to_urdf(robot) if urdf_text is None else urdf_text
        self.model = pin.buildModelFromXML(self.urdf, mimic=True)
        self.model.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
        self.data = self.model.createData()
        if self.model.nq != robot.dof:
            raise EngineError(f"pinocchio: model has nq = {self.model.nq}, robot has dof = {robot.dof}")
        # index in Pinocchio's q (and v) of each C-B variable, by joint name
        self.index = np.array([self.model.joints[self.model.getJointId(name)].idx_q for name in robot.variable_names])
        self.frame_ids = [self.model.getFrameId(frame_link_name(k)) for k in range(1, robot.n + 2)]

    def to_pin(self, x: np.ndarray) -> np.ndarray:
        """Reorder a C-B vector, shape (..., dof), into Pinocchio's order."""
        out = np.empty_like(x)
        out[..., self.index] = x
        return out

    def from_pin(self, x: np.ndarray) -> np.ndarray:
        """Reorder a Pinocchio vector, shape (..., nv), into C-B order."""
        return x[..., self.index]

    def _states(self, q, qd, qdd):
        q, qd, qdd = joint_state(self.robot, q, qd, qdd)
        batch = q.shape[:-1]
        flat = [self.to_pin(a.reshape(-1, self.robot.dof)) for a in (q, qd, qdd)]
        return batch, flat

    def kinematics(self, q, qd=None, qdd=None) -> ReferenceKinematics:
        """C-B frames, origin velocities and classical accelerations from Pinocchio.

        Parameters
        ----------
        q, qd, qdd : array_like, shape (..., dof)
            C-B order [rad or m, /s, /s^2]; rates and accelerations zero when None.
        """
        batch, (Q, V, A) = self._states(q, qd, qdd)
        m, d = self.model, self.data
        nf = len(self.frame_ids)
        frames = np.empty((len(Q), nf, 4, 4))
        vel = np.empty((len(Q), nf, 3))
        acc = np.empty((len(Q), nf, 3))
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for s in range(len(Q)):
            pin.forwardKinematics(m, d, Q[s], V[s], A[s])
            pin.updateFramePlacements(m, d)
            for k, fid in enumerate(self.frame_ids):
                frames[s, k] = d.oMf[fid].homogeneous
                vel[s, k] = pin.getFrameVelocity(m, d, fid, lwa).linear
                acc[s, k] = pin.getFrameClassicalAcceleration(m, d, fid, lwa).linear
        shape = lambda a: a.reshape(batch + a.shape[1:])  # noqa: E731
        return ReferenceKinematics(shape(frames), shape(vel), shape(acc))

    def rnea(self, q, qd, qdd) -> np.ndarray:
        """Generalized forces from ``pinocchio.rnea``, shape (..., dof), C-B order."""
        batch, (Q, V, A) = self._states(q, qd, qdd)
        tau = np.array([pin.rnea(self.model, self.data, Q[s], V[s], A[s]) for s in range(len(Q))])
        return self.from_pin(tau).reshape(batch + (self.robot.dof,))


@dataclass(frozen=True, eq=False)
class ReferenceDynamics:
    """Pinocchio's RNEA in cbkit's terms.

    Attributes
    ----------
    tau : ndarray, shape (N, dof)
        ``pinocchio.rnea``, C-B order.
    forces, moments : ndarray, shape (N, m, 3)
        ``data.f`` of each movable C-B joint, rotated into the base frame, moment moved
        to J_i (a fixed C-B link has no Pinocchio joint).
    joints : ndarray of int, shape (m,)
        Index of each of those joints among the robot's joints (for
        ``Dynamics.forces[..., joints, :]``).
    """

    tau: np.ndarray
    forces: np.ndarray
    moments: np.ndarray
    joints: np.ndarray


def _wrench_joint_ids(ref: "PinocchioReference") -> tuple[list[int], list[int]]:
    """For each movable C-B joint i: i, and the Pinocchio joint whose child is link i
    (for S: the phi joint)."""
    names = ref.robot.variable_names
    movable = [i for i, j in enumerate(ref.robot.joints) if j.type.nvars]
    ids = [ref.model.getJointId(names[ref.robot.offsets[i] + ref.robot.joints[i].type.nvars - 1]) for i in movable]
    return movable, ids


def reference_dynamics(ref: PinocchioReference, q, qd, qdd) -> ReferenceDynamics:
    """Run ``pinocchio.rnea`` state by state and convert ``data.f`` to joint wrenches.

    ``data.f[j]`` is the spatial force transmitted through joint j, in joint j's frame
    after its motion, about that frame's origin O; the wrench about J_i (the origin of
    C-B frame i) is ``M_J = M_O + (O - J_i) x F`` (a P joint's O has slid by h).
    """
    batch, (Q, V, A) = ref._states(q, qd, qdd)
    m, d = ref.model, ref.data
    movable, ids = _wrench_joint_ids(ref)
    frame_ids = [ref.frame_ids[ref.robot.parents[i] + 1] for i in movable]  # J_i: the parent link's tip
    N, n = len(Q), len(movable)
    tau = np.empty((N, ref.robot.dof))
    forces = np.empty((N, n, 3))
    moments = np.empty((N, n, 3))
    for s in range(N):
        tau[s] = ref.from_pin(pin.rnea(m, d, Q[s], V[s], A[s]))
        pin.forwardKinematics(m, d, Q[s])
        pin.updateFramePlacements(m, d)
        for i, (jid, fid) in enumerate(zip(ids, frame_ids)):
            oMi = d.oMi[jid]
            F = oMi.rotation @ d.f[jid].linear
            M_O = oMi.rotation @ d.f[jid].angular
            forces[s, i] = F
            moments[s, i] = M_O + np.cross(oMi.translation - d.oMf[fid].translation, F)
    dof = ref.robot.dof
    return ReferenceDynamics(
        tau.reshape(batch + (dof,)), forces.reshape(batch + (n, 3)), moments.reshape(batch + (n, 3)), np.array(movable)
    )
