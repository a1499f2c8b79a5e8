"""Pinocchio on a user's original URDF, as the reference for an imported arm.

``cbkit validate --urdf FILE`` imports the arm with
:func:`cbkit.converters.urdf.from_urdf` and compares cbkit on the imported robot with
Pinocchio on the original file (not on a re-export). Joints off the chain are locked at
zero, with zero rate and acceleration, which attaches their links rigidly where they
hang, as the importer does. Compared: the origins of the movable joints and of the tip
link, their velocities and classical accelerations, the joint axes, the tip link's
frame, tau and the joint wrenches, all in the base link's frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from cbkit.converters.urdf_reader import urdf_chain, from_urdf
from cbkit.dynamics import inverse_dynamics
from cbkit.kinematics import forward_kinematics
from cbkit.model import Robot
from cbkit.state import joint_state

__all__ = ["UrdfReference", "UrdfQuantities"]


@dataclass(frozen=True, eq=False)
class UrdfQuantities:
    """The compared quantities, base-link frame, for N states (m movable joints).

    points, velocities, accelerations : (N, m+1, 3)  joint origins then the tip [m, /s, /s^2]
    axes : (N, m, 3)                                  unit joint axes
    tip : (N, 4, 4)                                   the tip link's frame
    tau : (N, m); forces, moments : (N, m, 3)         [N m or N; N; N m about the joint origin]
    """

    points: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    axes: np.ndarray
    tip: np.ndarray
    tau: np.ndarray
    forces: np.ndarray
    moments: np.ndarray


class UrdfReference:
    """An imported arm and Pinocchio's model of its original URDF."""

    def __init__(self, source, base_link: str | None = None, tip_link: str | None = None):
        self.chain = urdf_chain(source, base_link, tip_link)
        self.robot: Robot = from_urdf(source, self.chain.base, self.chain.tip)
        names = [j.name for j in self.chain.movable]
        if isinstance(source, str) and "<robot" in source:
            full = pin.buildModelFromXML(source)
        else:
            full = pin.buildModelFromUrdf(str(source))
        # joints off the chain stay at zero (pin.neutral) with zero rate and acceleration,
        # which is their links attached rigidly where they hang, as the importer does;
        # (buildReducedModel would do the same, but fails on a URDF whose link and joint
        # share a name: "Several frames match the filter")
        self.model = full
        self.model.gravity.linear = np.array([0.0, 0.0, -self.robot.gravity])
        self.data = self.model.createData()
        self.ids = [self.model.getJointId(n) for n in names]
        self.tip_frame = self.model.getFrameId(self.chain.tip, pin.FrameType.BODY)  # a joint may share the name
        self.base_frame = self.model.getFrameId(self.chain.base, pin.FrameType.BODY)
        self.movable = [i for i, j in enumerate(self.robot.joints) if j.type.nvars]
        self.axes_local = [np.asarray(j.axis if j.axis is not None else [1.0, 0, 0], float) for j in self.chain.movable]
        self.axes_local = [a / np.linalg.norm(a) for a in self.axes_local]

    def _pin_q(self, q: np.ndarray) -> np.ndarray:
        out = pin.neutral(self.model)
        for jid, x in zip(self.ids, q):
            jm = self.model.joints[jid]
            if jm.nq == 2:  # continuous: (cos, sin)
                out[jm.idx_q], out[jm.idx_q + 1] = np.cos(x), np.sin(x)
            else:
                out[jm.idx_q] = x
        return out

    def _pin_v(self, v: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        for jid, x in zip(self.ids, v):
            out[self.model.joints[jid].idx_v] = x
        return out

    def reference(self, q, qd, qdd) -> UrdfQuantities:
        """Pinocchio's values on the original URDF."""
        q, qd, qdd = (a.reshape(-1, self.robot.dof) for a in joint_state(self.robot, q, qd, qdd))
        m, d = self.model, self.data
        N, nm = len(q), len(self.ids)
        pts, vel, acc = (np.empty((N, nm + 1, 3)) for _ in range(3))
        axes = np.empty((N, nm, 3))
        tip = np.empty((N, 4, 4))
        tau = np.empty((N, nm))
        forces, moments = np.empty((N, nm, 3)), np.empty((N, nm, 3))
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for s in range(N):
            Q, V, A = self._pin_q(q[s]), self._pin_v(qd[s]), self._pin_v(qdd[s])
            t = pin.rnea(m, d, Q, V, A)
            pin.forwardKinematics(m, d, Q, V, A)
            pin.updateFramePlacements(m, d)
            base = d.oMf[self.base_frame]
            Rb, pb = base.rotation.T, base.translation
            for k, jid in enumerate(self.ids):
                placed = d.oMi[m.parents[jid]] * m.jointPlacements[jid]  # joint frame before its motion
                J = placed.translation
                pts[s, k] = Rb @ (J - pb)
                axes[s, k] = Rb @ (placed.rotation @ self.axes_local[k])
                # velocity and classical acceleration of the point J, fixed to the parent body
                vp = pin.getVelocity(m, d, m.parents[jid], lwa) if m.parents[jid] > 0 else None
                ap = pin.getClassicalAcceleration(m, d, m.parents[jid], lwa) if m.parents[jid] > 0 else None
                if vp is None:
                    vel[s, k] = acc[s, k] = 0.0
                else:
                    r = J - d.oMi[m.parents[jid]].translation
                    w, v0, dw, a0 = vp.angular, vp.linear, ap.angular, ap.linear
                    vel[s, k] = Rb @ (v0 + np.cross(w, r))
                    acc[s, k] = Rb @ (a0 + np.cross(dw, r) + np.cross(w, np.cross(w, r)))
                tau[s, k] = t[m.joints[jid].idx_v]
                oMi = d.oMi[jid]
                F = oMi.rotation @ d.f[jid].linear
                M = oMi.rotation @ d.f[jid].angular + np.cross(oMi.translation - J, F)
                forces[s, k], moments[s, k] = Rb @ F, Rb @ M
            pts[s, nm] = Rb @ (d.oMf[self.tip_frame].translation - pb)
            vel[s, nm] = Rb @ pin.getFrameVelocity(m, d, self.tip_frame, lwa).linear
            acc[s, nm] = Rb @ pin.getFrameClassicalAcceleration(m, d, self.tip_frame, lwa).linear
            tip[s] = (base.inverse() * d.oMf[self.tip_frame]).homogeneous
        return UrdfQuantities(pts, vel, acc, axes, tip, tau, forces, moments)

    def cbkit(self, q, qd, qdd) -> UrdfQuantities:
        """cbkit's values on the imported robot, the same quantities."""
        q, qd, qdd = (a.reshape(-1, self.robot.dof) for a in joint_state(self.robot, q, qd, qdd))
        k = forward_kinematics(self.robot, q, qd, qdd)
        dyn = inverse_dynamics(self.robot, q, qd, qdd)
        idx = self.movable + [self.robot.n]
        return UrdfQuantities(
            k.positions[:, idx], k.velocities[:, idx], k.accelerations[:, idx],
            k.frames[:, self.movable][..., :3, 2], k.frames[:, -1], dyn.tau,
            dyn.forces[:, self.movable], dyn.moments[:, self.movable],
        )
