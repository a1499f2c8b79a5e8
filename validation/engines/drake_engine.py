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

An MJCF is read by Drake's own MJCF parser (``Parser.AddModels`` on the file, independent
of cbkit's reader), the root as the file has it (the world body, or a free body).

Floating, the root is left unwelded and ``Finalize()`` gives it a
``QuaternionFloatingJoint`` whose layout is Drake's own (positions
``qw, qx, qy, qz, x, y, z``, velocities ``wx, wy, wz, vx, vy, vz``, both in the world
frame; the adapter reads the order from ``GetPositionNames``/``GetVelocityNames``),
mapped by :class:`~cbkit.validation.engines.layouts.BaseMap`.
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
from .mjcf_model import is_mjcf_model
from .layouts import BaseMap, base_positions
from cbkit.errors import EngineError

#: the suffixes of Drake's QuaternionFloatingJoint coordinates, as GetPositionNames and
#: GetVelocityNames end them, in the order base_positions("drake") and the map use
_DRAKE_Q = ("qw", "qx", "qy", "qz", "x", "y", "z")
_DRAKE_V = ("wx", "wy", "wz", "vx", "vy", "vz")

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


#: the name Drake is given for a robot named "" (its model instance must have a name)
UNNAMED = "unnamed_robot"


def _drake_text(text: str, keep_transmissions: bool = True) -> tuple[str, dict[str, list[str]]]:
    """The URDF as Drake can take it, and what was changed, by kind (joint names):

    * ``mimic``: ``<mimic>`` elements removed (Drake's parser refuses one on a fixed joint);
    * ``orphans``: ``<transmission>`` elements naming a joint the file does not have, or
      every one without ``keep_transmissions`` (they only carry the rotor inertia the
      normalisation zeroes, and Drake refuses two with one actuator name, as in the xArm
      files);
    * ``inverted``: position limits of a joint whose lower limit is above its upper one
      removed (Drake aborts the process on them; no compared quantity reads them);
    * ``velocity``: negative velocity limits removed (Drake aborts on them, as limits
      [-v, v] with -v > v; nothing compared reads them);
    * ``name``: a robot named ``""`` given the name :data:`UNNAMED` (Drake aborts on a
      model instance without a name).

    These are the inputs known to end the process inside Drake; the pre-check of
    :func:`cbkit.validation.engines.load_engine` catches any other in a worker.
    """
    from lxml import etree

    root = etree.fromstring(text.encode())
    changes: dict[str, list[str]] = {"mimic": [], "orphans": [], "inverted": [], "velocity": [], "name": []}
    for lim in root.iter("limit"):
        joint = lim.getparent().get("name")
        try:
            lo, hi = float(lim.get("lower", "0")), float(lim.get("upper", "0"))
        except ValueError:
            lo = hi = 0.0
        if lo > hi:
            changes["inverted"].append(joint)
            lim.attrib.pop("lower", None)
            lim.attrib.pop("upper", None)
        try:
            velocity = float(lim.get("velocity", "0"))
        except ValueError:
            velocity = 0.0
        if velocity < 0:
            changes["velocity"].append(joint)
            lim.attrib.pop("velocity", None)
    if not (root.get("name") or "").strip(" \t\r\n"):
        changes["name"].append(repr(root.get("name") or ""))
        root.set("name", UNNAMED)
    joints = {j.get("name") for j in root.iter("joint") if j.getparent() is root}
    for el in list(root.iter("mimic")):
        changes["mimic"].append(el.getparent().get("name"))
        el.getparent().remove(el)
    for tr in list(root.iter("transmission")):
        j = tr.find("joint")
        if j is not None and (j.get("name") not in joints or not keep_transmissions):
            changes["orphans"].append(j.get("name"))
            tr.getparent().remove(tr)
    if not any(changes.values()):
        return text, changes
    return etree.tostring(root, encoding="unicode"), changes


class DrakeEngine(Engine):
    name = "drake"

    def _load(self) -> list[str]:
        plant = MultibodyPlant(0.0)
        if is_mjcf_model(self.model):
            with _drake_warnings() as warnings:
                Parser(plant).AddModels(str(self.model.path))
            self.warnings = tuple(w.split("warning: ", 1)[-1] for w in warnings)
            self.settings.append("read by Drake's own MJCF parser (Parser.AddModels): independent of cbkit's reader")
            if self.warnings:  # one line: Drake warns once per geom of what it ignores (contact filters, friction)
                self.settings.append(f"Drake warned {len(self.warnings)} times, first: {self.warnings[0]}")
            return self._finish(plant)
        text, changes = _drake_text(self.model.text, keep_transmissions=self.keep)
        mimic, orphans, inverted = changes["mimic"], changes["orphans"], changes["inverted"]
        if changes["name"]:
            self.settings.append(f"robot named {changes['name'][0]}: given the name {UNNAMED!r} (Drake aborts the process "
                                 "on a model instance without a name)")
        if changes["velocity"]:
            self.settings.append(f"negative velocity limits removed (Drake aborts the process on them; nothing compared "
                                 f"reads them): {', '.join(changes['velocity'])}")
        if inverted:
            self.settings.append(f"position limits with lower > upper removed (Drake aborts the process on them; "
                                 f"nothing compared reads them): {', '.join(inverted)}")
        if mimic:
            self.settings.append(f"<mimic> elements removed before parsing (a continuous plant ignores them, and Drake's "
                                 f"parser refuses one on a fixed joint); the adapter couples them with G: {', '.join(mimic)}")
        if orphans:
            self.settings.append(("<transmission> elements removed (they carry only the rotor inertia normalised away; "
                                  "Drake's parser refuses duplicate actuator names and missing joints): " if not self.keep
                                  else "<transmission> elements of joints the file does not have removed (Drake's parser "
                                  "refuses them; they carry no body): ") + ", ".join(orphans))
        with _drake_warnings() as warnings:
            Parser(plant).AddModelsFromString(text, "urdf")
        self.warnings = tuple(w.split("warning: ", 1)[-1] for w in warnings)
        self.settings += [f"Drake warned: {w}" for w in self.warnings]
        return self._finish(plant)

    def _finish(self, plant) -> list[str]:
        """The root welded or floating, gravity, the normalisation, and the joints."""
        if is_mjcf_model(self.model):
            self.settings.append("the root as the file has it: " + (f"{self.model.root!r} free (its free joint)"
                                                                      if self.model.floats else "the world body"))
        elif self.model.root == "world":
            if self.floating:
                raise EngineError(f"drake: {self.model.label}: the root link is named 'world', which Drake's parser makes "
                                  "its world body; it cannot float")
            self.settings.append("the root link is named 'world': Drake's parser makes it the world body (fixed)")
        elif self.floating:
            self.settings.append(f"root link {self.model.root!r} left unwelded: Finalize() adds its floating joint")
        elif self.as_loaded:
            self.settings.append(f"as loaded: root link {self.model.root!r} not welded, so Drake floats it; held at the "
                                 "world's origin at rest for the compared states, free in forward dynamics (zero wrench on it)")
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
        self._free = None
        self._hidden = None  # as loaded: Drake's own floating root under a fixed-base state
        if self.floating or (self.as_loaded and self.model.root != "world"):
            body = plant.GetBodyByName(self.model.root)
            if not body.is_floating_base_body():
                raise EngineError(f"drake: {self.model.label}: Drake did not float the root {self.model.root!r}")
            q0, v0 = body.floating_positions_start(), body.floating_velocities_start_in_v()
            qn = [n.rsplit("_", 1)[-1] for n in plant.GetPositionNames(add_model_instance_prefix=False)[q0:q0 + 7]]
            vn = [n.rsplit("_", 1)[-1] for n in plant.GetVelocityNames(add_model_instance_prefix=False)[v0:v0 + 6]]
            if tuple(qn) != _DRAKE_Q or tuple(vn) != _DRAKE_V:
                raise EngineError(f"drake: {self.model.label}: the floating joint's coordinates are {qn} and {vn}, "
                                  f"not the layout this adapter maps ({_DRAKE_Q}, {_DRAKE_V})")
            if self.floating:
                self._free = (q0, v0)
            else:
                self._hidden = (q0, v0)
        skip = self._free or self._hidden
        for idx in plant.GetJointIndices():
            j = plant.get_joint(idx)
            if j.num_velocities() == 0:
                continue
            if skip is not None and j.position_start() == skip[0] and j.num_velocities() == 6:
                continue
            if j.num_velocities() != 1:
                raise EngineError(f"drake: {self.model.label}: joint {j.name()!r} has {j.num_velocities()} velocities")
            names.append(j.name())
            qadr.append(j.position_start())
            vadr.append(j.velocity_start())
        self._qadr, self._vadr = np.array(qadr, int), np.array(vadr, int)
        self._vsel = self._vadr if self._free is None else np.concatenate([self._free[1] + np.arange(6), self._vadr])
        self._map = None
        self._forces = MultibodyForces(plant)
        self._bodies = {}
        return names

    def total_mass(self) -> float:
        """Every body's mass in Drake's plant but the world's [kg]."""
        from pydrake.multibody.tree import BodyIndex

        bodies = (self.plant.get_body(BodyIndex(i)) for i in range(1, self.plant.num_bodies()))  # 0: the world
        return float(sum(b.default_mass() for b in bodies))

    def version(self) -> str:
        return metadata.version("drake")

    def _set(self, x, v) -> None:
        q = np.zeros(self.plant.num_positions())
        w = np.zeros(self.plant.num_velocities())
        if self._free is not None:
            self._map = BaseMap("drake", x[:7], v[:6])
            q[self._free[0]:self._free[0] + 7] = base_positions("drake", x[:7])
            x, v = x[7:], self._map.velocity(v)
        elif self._hidden is not None:
            q[self._hidden[0]] = 1.0  # qw: the identity, at the origin, at rest
        q[self._qadr] = x
        w[self._vsel] = v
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
        vdot[self._vsel] = a if self._map is None else self._map.acceleration(a)
        forces, tau_g = self._applied()
        tau = (self.plant.CalcInverseDynamics(self.ctx, vdot, forces) - tau_g)[self._vsel]
        return tau if self._map is None else self._map.force(tau)

    def _engine_M(self) -> np.ndarray:
        return self.plant.CalcMassMatrix(self.ctx)[np.ix_(self._vsel, self._vsel)]

    def _mass_matrix(self) -> np.ndarray:
        M = self._engine_M()
        return M if self._map is None else self._map.matrix(M)

    def _bias(self) -> np.ndarray:
        b = (self.plant.CalcBiasTerm(self.ctx) - self.plant.CalcGravityGeneralizedForces(self.ctx))[self._vsel]
        return b if self._map is None else self._map.bias(b, self._engine_M())

    def _gravity(self) -> np.ndarray:
        g = -self.plant.CalcGravityGeneralizedForces(self.ctx)[self._vsel]
        return g if self._map is None else self._map.force(g)

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """As loaded (a hidden floating root): Drake's accelerations with its root free
        under zero wrench: the coupled system over the root's six velocities and the
        coordinates, ``[M_bb, M_bj G; G^T M_jb, G^T M_jj G] [a_b; qdd] = [-b_b; tau - G^T b_j]``;
        otherwise the protocol's."""
        if self._hidden is None:
            return super().forward_dynamics(q, qd, tau)
        batch, (Q, V, T) = self._states(q, qd, tau)
        out = np.empty(V.shape)
        root = self._hidden[1] + np.arange(6)
        rows = np.concatenate([root, self._vadr])
        G = np.zeros((6 + self.G.shape[0], 6 + self.G.shape[1]))
        G[:6, :6], G[6:, 6:] = np.eye(6), self.G
        for s in range(len(Q)):
            self._set(self._x(Q[s]), self.G @ V[s])
            forces, tau_g = self._applied()
            bias = (self.plant.CalcInverseDynamics(self.ctx, np.zeros(self.plant.num_velocities()), forces) - tau_g)[rows]
            M = self.plant.CalcMassMatrix(self.ctx)[np.ix_(rows, rows)]
            rhs = np.concatenate([np.zeros(6), T[s]]) - G.T @ bias
            try:
                out[s] = np.linalg.solve(G.T @ M @ G, rhs)[6:]
            except np.linalg.LinAlgError:  # singular: no qdd
                out[s] = np.nan
        return out.reshape(batch + (self.nv,))

    def _body_frame(self, link: str):
        self._frame(link)
        return self._bodies[link].body_frame()

    def _jacobian(self, link: str) -> np.ndarray:
        w = self.plant.world_frame()
        J = self.plant.CalcJacobianSpatialVelocity(self.ctx, JacobianWrtVariable.kV, self._body_frame(link),
                                                   np.zeros(3), w, w)
        J = np.concatenate([J[3:], J[:3]])[:, self._vsel]  # Drake: angular rows first
        return J if self._map is None else self._map.jacobian(J)

    def _jacobian_dot_qd(self, link: str) -> np.ndarray:
        w = self.plant.world_frame()
        a = self.plant.CalcBiasSpatialAcceleration(self.ctx, JacobianWrtVariable.kV, self._body_frame(link),
                                                   np.zeros(3), w, w)
        out = np.concatenate([a.translational(), a.rotational()])
        if self._map is not None:  # at a = 0 the floating joint's vdot is the map's offset
            J = self.plant.CalcJacobianSpatialVelocity(self.ctx, JacobianWrtVariable.kV, self._body_frame(link),
                                                       np.zeros(3), w, w)
            out = out + np.concatenate([J[3:], J[:3]])[:, self._vsel[:6]] @ self._map.o
        return out


ENGINE = DrakeEngine
