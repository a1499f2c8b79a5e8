"""Drake (``drake``, module ``pydrake``) as a reference engine.

A continuous ``MultibodyPlant(0.0)`` from ``Parser.AddModelsFromString(text, "urdf")``;
the root link is welded to the world (Drake floats an unwelded root), except a root
named ``world``, which Drake's parser takes for its own world body. Drake's
``CalcInverseDynamics`` with no applied forces leaves gravity out, so tau is
``CalcInverseDynamics(vdot) - CalcGravityGeneralizedForces``; the mass matrix is
``CalcMassMatrix`` and the bias ``CalcBiasTerm - CalcGravityGeneralizedForces``; the
Jacobians ``CalcJacobianSpatialVelocity`` and ``CalcBiasSpatialAcceleration`` (whose
translational part is the point's classical acceleration). Drake's Python API has no
forward dynamics for given joint forces on a continuous plant outside a simulation, so
its qdd is ``solve(M, tau - bias)`` from its own M and bias. Rotor
inertia from ``<drake:rotor_inertia>`` (reflected as rotor_inertia * gear_ratio^2 into
M) is zeroed unless the user keeps the joint dynamics; damping is never applied
(no force elements enter). A continuous plant ignores ``<mimic>`` (Drake couples
joints only in discrete SAP plants): the mimic joint is its own joint here.
"""

from __future__ import annotations

import logging
from contextlib import contextmanager
from importlib import metadata

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces

from . import Engine
from cbkit.errors import EngineError

__all__ = ["DrakeEngine", "ENGINE"]


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(" ".join(record.getMessage().split()))


@contextmanager
def _drake_warnings():
    """Collect what Drake's parser warns (it logs to the ``drake`` logger) instead of
    printing it: the warnings say what Drake changed or ignored, and go in describe()."""
    logger = logging.getLogger("drake")
    handler, propagate = _Collect(), logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield handler.messages
    finally:
        logger.removeHandler(handler)
        logger.propagate = propagate


class DrakeEngine(Engine):
    name = "drake"

    def _load(self) -> list[str]:
        plant = MultibodyPlant(0.0)
        with _drake_warnings() as warnings:
            Parser(plant).AddModelsFromString(self.model.text, "urdf")
        self.warnings = tuple(w.split("warning: ", 1)[-1] for w in warnings)
        self.settings += [f"Drake warned: {w}" for w in self.warnings]
        if self.model.root == "world":
            self.settings.append("the root link is named 'world': Drake's parser makes it the world body (fixed)")
        else:
            plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(self.model.root))
            self.settings.append(f"root link {self.model.root!r} welded to the world")
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -self.gravity_magnitude])
        if not self.keep:
            for idx in plant.GetJointActuatorIndices():
                act = plant.get_joint_actuator(idx)
                act.set_default_rotor_inertia(0.0)
            self.settings.append("rotor inertia zeroed; damping never applied (no force elements)")
        else:
            self.settings.append("rotor inertia kept; damping applied through the force elements")
        plant.Finalize()
        self.plant, self.ctx = plant, plant.CreateDefaultContext()
        names, qadr, vadr = [], [], []
        for idx in plant.GetJointIndices():
            j = plant.get_joint(idx)
            if j.num_velocities() == 0:
                continue
            if j.num_velocities() != 1:
                raise EngineError(f"drake: {self.model.label}: joint {j.name()!r} has {j.num_velocities()} velocities")
            names.append(j.name())
            qadr.append(j.position_start())
            vadr.append(j.velocity_start())
        self._qadr, self._vadr = np.array(qadr, int), np.array(vadr, int)
        self._forces = MultibodyForces(plant)
        self._bodies = {}
        return names

    def version(self) -> str:
        return metadata.version("drake")

    def _set(self, x, v) -> None:
        q = np.zeros(self.plant.num_positions())
        q[self._qadr] = x
        w = np.zeros(self.plant.num_velocities())
        w[self._vadr] = v
        self.plant.SetPositions(self.ctx, q)
        self.plant.SetVelocities(self.ctx, w)

    def _frame(self, link: str) -> np.ndarray:
        if link not in self._bodies:
            self._bodies[link] = self.plant.world_body() if link == "world" else self.plant.GetBodyByName(link)
        return self.plant.EvalBodyPoseInWorld(self.ctx, self._bodies[link]).GetAsMatrix4()

    def _applied(self):
        if self.keep:
            self.plant.CalcForceElementsContribution(self.ctx, self._forces)  # gravity and damping
            return self._forces, 0.0
        self._forces.SetZero()
        return self._forces, self.plant.CalcGravityGeneralizedForces(self.ctx)

    def _inverse_dynamics(self, a) -> np.ndarray:
        vdot = np.zeros(self.plant.num_velocities())
        vdot[self._vadr] = a
        forces, tau_g = self._applied()
        return (self.plant.CalcInverseDynamics(self.ctx, vdot, forces) - tau_g)[self._vadr]

    def _mass_matrix(self) -> np.ndarray:
        return self.plant.CalcMassMatrix(self.ctx)[np.ix_(self._vadr, self._vadr)]

    def _bias(self) -> np.ndarray:
        return (self.plant.CalcBiasTerm(self.ctx) - self.plant.CalcGravityGeneralizedForces(self.ctx))[self._vadr]

    def _gravity(self) -> np.ndarray:
        return -self.plant.CalcGravityGeneralizedForces(self.ctx)[self._vadr]

    def _body_frame(self, link: str):
        self._frame(link)
        return self._bodies[link].body_frame()

    def _jacobian(self, link: str) -> np.ndarray:
        w = self.plant.world_frame()
        J = self.plant.CalcJacobianSpatialVelocity(self.ctx, JacobianWrtVariable.kV, self._body_frame(link),
                                                   np.zeros(3), w, w)
        return np.concatenate([J[3:], J[:3]])[:, self._vadr]  # Drake: angular rows first

    def _jacobian_dot_qd(self, link: str) -> np.ndarray:
        w = self.plant.world_frame()
        a = self.plant.CalcBiasSpatialAcceleration(self.ctx, JacobianWrtVariable.kV, self._body_frame(link),
                                                   np.zeros(3), w, w)
        return np.concatenate([a.translational(), a.rotational()])


ENGINE = DrakeEngine
