"""Pinocchio (``pin``) as a reference engine.

Read with ``buildModelFromXML(text)`` and *without* ``mimic=True``: a mimic joint is
its own joint and the adapter couples it back, as on the other engines. (With
``mimic=True``, Pinocchio 4.1's ``rnea`` is right on the S-joint mechanism but its
``crba`` is not; ``validation/probes`` watches that.) Jacobians from
``getFrameJacobian(LOCAL_WORLD_ALIGNED)``, d/dt(J) qd as the frame's classical
acceleration at zero joint acceleration, forward dynamics by ``aba``.
The root is fixed (no root joint), or, floating, a ``JointModelFreeFlyer`` root joint
(``buildModelFromXML(text, JointModelFreeFlyer())``), whose layout is cbkit's own
(position, quaternion x, y, z, w; velocity linear then angular in the root frame). ``rnea``, ``crba``, ``computeGeneralizedGravity``
and ``nonLinearEffects`` never apply the URDF's damping or friction; ``model.armature``
is zeroed (the URDF parser sets none). Continuous joints take (cos, sin). An MJCF is read
by Pinocchio's own parser (``buildModelFromMJCF``, independent of cbkit's reader): its
free joint is the free flyer, a body with several joints a composite joint mapped to
the body's joints in order, and the armature it reads zeroed.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from . import Engine
from .mjcf_model import WORLD, is_mjcf_model
from cbkit.errors import EngineError

__all__ = ["PinocchioEngine", "ENGINE"]


class PinocchioEngine(Engine):
    name = "pinocchio"

    def _load(self) -> list[str]:
        if is_mjcf_model(self.model):
            return self._load_mjcf()
        m = pin.buildModelFromXML(self.model.text, pin.JointModelFreeFlyer()) if self.floating else pin.buildModelFromXML(
            self.model.text)
        first = 2 if self.floating else 1  # joint 0 is the universe, 1 the free flyer when floating
        m.gravity.linear = np.array([0.0, 0.0, -self.gravity_magnitude])
        if not self.keep:
            m.armature[:] = 0.0
            self.settings.append("armature zeroed (crba adds model.armature to M)")
        self.settings.append("damping and friction: never applied by rnea, crba or nonLinearEffects")
        self.settings.append("mimic=False: mimic joints read as independent joints")
        self.pm, self.pd = m, m.createData()
        names = list(m.names)[first:]
        self._idx_q = np.array([m.joints[k].idx_q for k in range(first, m.njoints)], int)
        self._idx_v = np.array([m.joints[k].idx_v for k in range(first, m.njoints)], int)
        self._cont = np.array([m.joints[k].nq == 2 for k in range(first, m.njoints)], bool)
        if any(m.joints[k].nv != 1 for k in range(first, m.njoints)):
            raise EngineError(f"pinocchio: {self.model.label}: a joint with more than one velocity (floating or planar)")
        if self.floating:  # the free flyer's q[:7], v[:6] first: cbkit's layout as it is
            self._vsel = np.concatenate([np.arange(6), self._idx_v])
        else:
            self._vsel = self._idx_v
        self._frames = {}
        return names

    def _load_mjcf(self) -> list[str]:
        """Pinocchio's own MJCF parser (``buildModelFromMJCF``) on the file: the free joint
        is its free flyer (cbkit's layout), a body with several joints one composite
        joint, whose joints are the body's in the file's order."""
        m = pin.buildModelFromMJCF(str(self.model.path))
        first = 1
        if self.model.floats:
            if m.njoints < 2 or m.joints[1].shortname() != "JointModelFreeFlyer":
                raise EngineError(f"pinocchio: {self.model.label}: its MJCF parser made no free flyer of the free joint")
            first = 2
        self.missing_why = ("Pinocchio's MJCF parser reads the first body tree of <worldbody> only (measured: the "
                            "joints of the other trees are not in its model)")
        m.gravity.linear = np.array([0.0, 0.0, -self.gravity_magnitude])
        if not self.keep and np.any(m.armature):
            m.armature[:] = 0.0
            self.settings.append("armature zeroed (its MJCF parser reads the file's armature, which crba adds to M; "
                                 "cbkit's reading has none)")
        self.settings.append("read by Pinocchio's own MJCF parser (buildModelFromMJCF): independent of cbkit's reader")
        self.settings.append("damping and friction: never applied by rnea, crba or nonLinearEffects")
        self.pm, self.pd = m, m.createData()
        body_of = {}
        for f in m.frames:
            if f.type == pin.FrameType.BODY and f.parentJoint not in body_of and f.name in self.model.body_joints:
                body_of[f.parentJoint] = f.name
        names, iq, iv, cont = [], [], [], []
        for k in range(first, m.njoints):
            jm = m.joints[k]
            if jm.shortname() == "JointModelComposite":
                subs = self.model.body_joints.get(body_of.get(k, ""), ())
                if len(subs) != jm.nv or jm.nq != jm.nv:
                    raise EngineError(f"pinocchio: {self.model.label}: composite joint {m.names[k]!r} has {jm.nv} "
                                      f"velocities, body {body_of.get(k)!r} {len(subs)} joints")
                names += list(subs)
                iq += [jm.idx_q + i for i in range(jm.nv)]
                iv += [jm.idx_v + i for i in range(jm.nv)]
                cont += [False] * jm.nv
            elif jm.nv == 1:
                names.append(m.names[k])
                iq.append(jm.idx_q)
                iv.append(jm.idx_v)
                cont.append(jm.nq == 2)
            else:
                raise EngineError(f"pinocchio: {self.model.label}: joint {m.names[k]!r} ({jm.shortname()}) has "
                                  f"{jm.nv} velocities")
        self._idx_q, self._idx_v, self._cont = np.array(iq, int), np.array(iv, int), np.array(cont, bool)
        self._vsel = np.concatenate([np.arange(6), self._idx_v]) if self.model.floats else self._idx_v
        self._frames = {}
        return names

    def total_mass(self) -> float:
        """Every body's mass in Pinocchio's model [kg] (the universe's: bodies welded to the world)."""
        return float(sum(I.mass for I in self.pm.inertias))

    def version(self) -> str:
        return pin.__version__

    def _set(self, x, v) -> None:
        q = np.empty(self.pm.nq)
        if self.floating:
            q[:7] = x[:7]
            x = x[7:]
        q[self._idx_q[~self._cont]] = x[~self._cont]
        q[self._idx_q[self._cont]] = np.cos(x[self._cont])
        q[self._idx_q[self._cont] + 1] = np.sin(x[self._cont])
        self._q = q
        self._v = np.empty(self.pm.nv)
        self._v[self._vsel] = v
        pin.forwardKinematics(self.pm, self.pd, q)
        pin.updateFramePlacements(self.pm, self.pd)

    def _fid(self, link: str) -> int:
        if link not in self._frames:
            if is_mjcf_model(self.model) and link == WORLD and not self.pm.existFrame(link, pin.FrameType.BODY):
                self._frames[link] = 0  # the universe
            elif is_mjcf_model(self.model) and link in self.model.unnamed:  # its parser names it <parent>Bis
                self._frames[link] = self.pm.getFrameId(self.model.unnamed[link][1] + "Bis", pin.FrameType.BODY)
            else:
                self._frames[link] = self.pm.getFrameId(link, pin.FrameType.BODY)
            if self._frames[link] >= len(self.pm.frames):
                raise EngineError(f"pinocchio: {self.model.label}: no body {link!r} in its model")
        return self._frames[link]

    def _frame(self, link: str) -> np.ndarray:
        return self.pd.oMf[self._fid(link)].homogeneous

    def _tree(self, vec: np.ndarray) -> np.ndarray:
        return vec[self._vsel]

    def _inverse_dynamics(self, a) -> np.ndarray:
        acc = np.empty(self.pm.nv)
        acc[self._vsel] = a
        return self._tree(pin.rnea(self.pm, self.pd, self._q, self._v, acc))

    def _mass_matrix(self) -> np.ndarray:
        M = np.asarray(pin.crba(self.pm, self.pd, self._q)).reshape(self.pm.nv, self.pm.nv)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        return M[np.ix_(self._vsel, self._vsel)]

    def _bias(self) -> np.ndarray:
        return self._tree(pin.nonLinearEffects(self.pm, self.pd, self._q, self._v))

    def _gravity(self) -> np.ndarray:
        return self._tree(pin.computeGeneralizedGravity(self.pm, self.pd, self._q))

    def _jacobian(self, link: str) -> np.ndarray:
        pin.computeJointJacobians(self.pm, self.pd, self._q)
        J = pin.getFrameJacobian(self.pm, self.pd, self._fid(link), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return np.asarray(J).reshape(6, self.pm.nv)[:, self._vsel]  # eigenpy gives a 6x1 matrix as a vector

    def _jacobian_dot_qd(self, link: str) -> np.ndarray:
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        pin.forwardKinematics(self.pm, self.pd, self._q, self._v, np.zeros(self.pm.nv))
        fid = self._fid(link)
        linear = pin.getFrameClassicalAcceleration(self.pm, self.pd, fid, lwa).linear
        angular = pin.getFrameAcceleration(self.pm, self.pd, fid, lwa).angular
        return np.concatenate([linear, angular])

    def _forward_dynamics(self, tau) -> np.ndarray:
        t = np.empty(self.pm.nv)
        t[self._vsel] = tau
        return self._tree(pin.aba(self.pm, self.pd, self._q, self._v, t))


ENGINE = PinocchioEngine
