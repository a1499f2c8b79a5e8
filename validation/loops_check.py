"""Closed chains against Pinocchio's rigid constraint models (``docs/closed-chains.md``).

The spanning tree is exported with :func:`cbkit.converters.urdf.to_urdf` and read by
``pin.buildModelFromXML`` (with a ``JointModelFreeFlyer`` root for a floating base; mimic
joints, the S joint's ``phi<i>_mimic``, read as their own joints and driven as their
leader, ``-phi``). Each loop becomes a ``pin.RigidConstraintModel`` between the parent
joints of the two frames (the loop's named frames are fixed links of the export, found
as BODY frames) at their placements, in the LOCAL frame of the first: ``point`` is
``CONTACT_3D``, ``weld`` ``CONTACT_6D``; Pinocchio has no rigid hinge, distance or
coupling model, and such a loop is refused (an :class:`~cbkit.errors.EngineError`).
``initConstraintDynamics`` then ``constraintDynamics`` (proximal settings: accuracy 1e-13,
mu 1e-9, which a redundant closure needs and a regular one converges under in one or two
iterations) give the accelerations and ``data.lambda_c``, compared with
:func:`cbkit.loops.constrained_forward_dynamics` by the one error metric
(:func:`cbkit.validation.suite.scaled_error`).

Sign: Pinocchio's ``lambda_c`` of a constraint is the force on its first joint, in the
first frame: the wrench the second frame exerts on the first, as cbkit reports it.

MuJoCo (:func:`check_against_mujoco`): the mechanism by :func:`cbkit.converters.mjcf.to_mjcf` (the one export of loops), each
point loop a ``<connect site1 site2>``, each weld a ``<weld site1 site2>``; MuJoCo's
equalities are soft, so the errors are judged by the softness :class:`SoftCheck` states
from solimp's impedance d and the rigid solution, and shrink in proportion to (1-d)/d as
d rises to MuJoCo's largest, 0.9999 (:func:`mujoco_stiffness_table`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

import cbkit.loops as L
from cbkit.converters.urdf import to_urdf
from cbkit.errors import CBKitError, EngineError
from cbkit.kinematics import resolve_frame
from cbkit.rigid_body import forward_dynamics as cbkit_forward_dynamics
from cbkit.rigid_body import mass_matrix as cbkit_mass_matrix
from cbkit.model import BASE, Joint, JointType, Link, Robot
from cbkit.validation.suite import scaled_error

__all__ = ["LoopCheck", "pinocchio_constraint_dynamics", "check_against_pinocchio", "floating_variant", "loop_states",
           "SoftCheck", "check_against_mujoco", "mujoco_stiffness_table", "MUJOCO_MAX_IMPEDANCE",
           "DrakeCheck", "check_against_drake", "drake_time_step_table", "DRAKE_TIME_STEPS", "DRAKE_CONSTRAINT_BETA",
           "drake_threshold_table", "drake_distance_stiffness_table", "ClosureRow", "closure_checks", "CLOSURE_ENGINES"]

_TYPES = {"point": "CONTACT_3D", "weld": "CONTACT_6D"}


class _PinMechanism:
    """Pinocchio's model of a mechanism's spanning tree and its constraint models."""

    def __init__(self, robot: Robot):
        import pinocchio as pin

        self.pin, self.robot = pin, robot
        text = to_urdf(replace(robot, loops=(), actuated=None))  # the tree: the loops are the constraint models
        m = pin.buildModelFromXML(text, pin.JointModelFreeFlyer()) if robot.floating else pin.buildModelFromXML(text)
        m.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
        m.armature[:] = 0.0
        self.m, self.d = m, m.createData()
        first = 2 if robot.floating else 1
        names = list(m.names)
        skip = 7 if robot.floating else 0
        self.iq, self.iv = [], []
        for name in robot.variable_names[skip:]:
            if name not in names:
                raise EngineError(f"pinocchio: {robot.name}: no joint {name!r} in the exported tree")
            j = m.joints[names.index(name)]
            if j.nq != 1:
                raise EngineError(f"pinocchio: {robot.name}: joint {name!r} has {j.nq} coordinates")
            self.iq.append(j.idx_q)
            self.iv.append(j.idx_v)
        if robot.floating:
            self.iq, self.iv = list(range(7)) + self.iq, list(range(6)) + self.iv
        # the S joints' mimic joints (phi<i>_mimic = -phi<i>): driven by their leader
        self.mimic = []
        for k in range(first, m.njoints):
            if names[k].endswith("_mimic") and names[k][:-6] in robot.variable_names:
                lead = robot.variable_names.index(names[k][:-6])
                self.mimic.append((m.joints[k].idx_q, m.joints[k].idx_v, lead, lead - (1 if robot.floating else 0)))
        self.models = pin.StdVec_RigidConstraintModel()
        for loop in robot.loops:
            kind = _TYPES.get(loop.type)
            if kind is None:
                raise EngineError(f"pinocchio: {robot.name}: loop {loop.name!r}: Pinocchio has no rigid {loop.type} "
                                  "constraint model (point and weld only)")
            ends = []
            for f in loop.frames:
                fid, pose = m.getFrameId(f, pin.FrameType.BODY), np.eye(4)
                if fid >= len(m.frames):  # a frame the export does not write (on an S link): on its link's body
                    _, link, pose = resolve_frame(robot, f)
                    fid = m.getFrameId(robot.link_names[link], pin.FrameType.BODY) if link >= 0 else len(m.frames)
                if fid >= len(m.frames):
                    raise EngineError(f"pinocchio: {robot.name}: loop {loop.name!r}: no body {f!r} in the exported tree")
                ends += [m.frames[fid].parentJoint, m.frames[fid].placement * pin.SE3(pose)]
            self.models.append(pin.RigidConstraintModel(getattr(pin.ContactType, kind), m, *ends,
                                                        pin.ReferenceFrame.LOCAL))
        self.datas = pin.StdVec_RigidConstraintData()
        for cm in self.models:
            self.datas.append(cm.createData())
        pin.initConstraintDynamics(m, self.d, self.models, self.datas)
        self.prox = pin.ProximalSettings(1e-13, 1e-9, 200)

    def dynamics(self, q, qd, tau) -> tuple[np.ndarray, np.ndarray]:
        pin, m = self.pin, self.m
        x, v, t = np.zeros(m.nq), np.zeros(m.nv), np.zeros(m.nv)
        x[self.iq], v[self.iv], t[self.iv] = q, qd, tau
        for iq, iv, lead_q, lead_v in self.mimic:
            x[iq], v[iv] = -q[lead_q], -qd[lead_v]
        a = pin.constraintDynamics(m, self.d, x, v, t, self.models, self.datas, self.prox)
        return np.asarray(a)[self.iv], np.array(self.d.lambda_c)


def pinocchio_constraint_dynamics(robot: Robot, q, qd, tau) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's constrained accelerations (N, nv) and constraint forces (N, m) at states
    (N, nq), (N, nv), (N, nv) of a mechanism (module docstring)."""
    pm = _PinMechanism(robot)
    out = [pm.dynamics(q[i], qd[i], tau[i]) for i in range(len(q))]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


def floating_variant(robot: Robot, mass: float = 2.0) -> Robot:
    """The mechanism on a free-floating body: a free joint (X) and a root link of ``mass``
    [kg] (a 0.2 m cube) first, every joint that hung from the base hanging from it."""
    s = 0.2
    root = Joint(JointType.X, name="root")
    joints = [root] + [replace(j, parent=0 if j.parent == BASE else (None if j.parent is None else j.parent + 1),
                               mimic=None if j.mimic is None else replace(j.mimic, leader=j.mimic.leader + 1))
                       for j in robot.joints]
    links = [Link(mass=mass, inertia=(mass * s * s / 6,) * 3 + (0.0,) * 3, mu=None, com=(0.0, 0.0, 0.0),
                  name="root_link")] + list(robot.links)
    frames = tuple(replace(f, link=0 if f.link == BASE else f.link + 1) for f in robot.frames)
    return replace(robot, name=robot.name + " (floating)", joints=tuple(joints), links=tuple(links), frames=frames)


def loop_states(robot: Robot, n: int, seed: int, spread: float = 0.01):
    """Seeded closed states: actuated values near home (a floating root at a random pose),
    assembled; closed rates from random independent ones; random generalized forces."""
    rng = np.random.default_rng(seed)
    act = list(robot.actuated_variables)
    qa = robot.home[act] + rng.uniform(-spread, spread, (n, len(act)))
    if robot.floating:
        quat = rng.normal(size=(n, 4))
        quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
        qa = np.concatenate([rng.uniform(-1, 1, (n, 3)), quat, qa], -1)
    q = L.assemble(robot, qa)
    nind = len(act) + (6 if robot.floating else 0)
    qd = L.velocity_closure(robot, q, rng.uniform(-1, 1, (n, nind)))
    return q, qd, rng.uniform(-1, 1, (n, robot.nv))


@dataclass(frozen=True)
class LoopCheck:
    """cbkit's constrained dynamics against Pinocchio's at seeded states.

    qdd, forces : float
        Largest scaled error (:func:`~cbkit.validation.suite.scaled_error`, floor 1) of the
        accelerations and of the constraint forces over the states.
    states : int
    """

    robot: str
    states: int
    qdd: float
    forces: float

    def agree(self, tol: float = 1e-9) -> bool:
        return bool(self.qdd <= tol and self.forces <= tol)


def check_against_pinocchio(robot: Robot, n: int = 200, seed: int = 0) -> LoopCheck:
    """:class:`LoopCheck` of a mechanism at ``n`` seeded closed states (:func:`loop_states`)."""
    q, qd, tau = loop_states(robot, n, seed)
    ours = L.constrained_forward_dynamics(robot, q, qd, tau)
    qdd, lam = pinocchio_constraint_dynamics(robot, q, qd, tau)
    # a redundant closure's forces are not unique: both sides' least-norm representative
    # (the one with the same generalized constraint force J_c^T f) is compared
    Jt = np.swapaxes(L.closure_jacobian(robot, q), -1, -2)
    P = np.linalg.pinv(Jt, rcond=L.RCOND) @ Jt
    ours_f, pin_f = (np.einsum("nij,nj->ni", P, f) for f in (ours.forces, lam))
    return LoopCheck(robot.name, n, float(scaled_error(ours.qdd, qdd)[1].max()),
                     float(scaled_error(ours_f, pin_f)[1].max()))


# -- MuJoCo: soft equality constraints ---------------------------------------------------------

#: MuJoCo's largest constraint impedance (mjMAXIMP): solimp's d is clamped to it
MUJOCO_MAX_IMPEDANCE = 0.9999
_MJ_TYPES = {"point": "connect", "weld": "weld"}


@dataclass(frozen=True)
class SoftCheck:
    """cbkit's rigid constrained dynamics against a soft engine's, at one stiffness.

    impedance : float
        MuJoCo's solimp d (both ends of the range), as applied (at most
        :data:`MUJOCO_MAX_IMPEDANCE`).
    qdd, constraint_force : float
        Largest scaled error (floor 1) of the accelerations and of the generalized constraint
        force (MuJoCo's ``qfrc_constraint`` against ``-J_c^T f``).
    qdd_bound, force_bound : float
        The softness the errors are judged by, stated from the rigid solution: MuJoCo
        regularises each constraint row by ``R_ii = (1 - d)/d * A_ii`` (``A = J M^-1 J^T``),
        so its forces solve ``(A + R) f' = b`` where the rigid ones solve ``A f = b``:
        ``|f' - f| <= s |f|`` with ``s = |R| |A^+| = (1 - d)/d * max_i A_ii / lambda_min(A)``
        (the smallest nonzero eigenvalue: a redundant row has A_ii = 0 and no
        regularisation); the accelerations then differ by ``M^-1 J^T (f' - f)`` and the
        generalized force by ``J^T (f' - f)``: ``s |M^-1 J^T| |f|`` and ``s |J^T| |f|``
        (2-norms), scaled as the errors are; the largest over the states.
    """

    robot: str
    states: int
    impedance: float
    qdd: float
    constraint_force: float
    qdd_bound: float
    force_bound: float

    def within_softness(self) -> bool:
        return bool(self.qdd <= self.qdd_bound and self.constraint_force <= self.force_bound)


def _mujoco_model(robot: Robot):
    """MuJoCo's model of the mechanism: :func:`cbkit.converters.mjcf.to_mjcf` of the robot,
    its tree and each point loop a ``connect``, each weld a ``weld`` between two sites (the
    exporter's; a hinge, distance or coupling loop is not compared here and is refused)."""
    import mujoco

    from cbkit.converters.mjcf import to_mjcf

    for loop in robot.loops:
        if loop.type not in _MJ_TYPES:
            raise EngineError(f"mujoco: {robot.name}: loop {loop.name!r}: no MuJoCo equality for a {loop.type} closure "
                              "is compared (connect and weld only)")
    from cbkit.converters.urdf import MINIMAL_INERTIA, MINIMAL_MASS

    text = to_mjcf(robot)
    try:
        spec = mujoco.MjSpec.from_string(text)
        # an S joint's back body (its phi undone, ``<joint>.phi.back``) carries no mass, which MuJoCo's
        # compiler refuses for a moving body: it gets the URDF export's MINIMAL_MASS, as Pinocchio's and
        # Drake's S-joint links do, and its joint is driven as its leader (-phi)
        for body in spec.bodies:
            if body.mass == 0 and any(j.name.endswith(".phi.back") for j in body.joints):
                body.mass, body.inertia, body.explicitinertial = MINIMAL_MASS, [MINIMAL_INERTIA] * 3, True
        m = spec.compile()
    except ValueError as exc:  # its compiler's refusal of the exported tree, on one line
        raise EngineError(f"mujoco: {robot.name}: the exported tree does not compile: {' '.join(str(exc).split())}") from None
    skip = 7 if robot.floating else 0
    iq = [int(m.joint(n).qposadr[0]) for n in robot.variable_names[skip:]]
    iv = [int(m.joint(n).dofadr[0]) for n in robot.variable_names[skip:]]
    if robot.floating:
        iq, iv = list(range(7)) + iq, list(range(6)) + iv
    back = []  # (qpos, dof, leader's index in q, in qd) of each S joint's back joint
    for k in range(m.njnt):
        name = m.joint(k).name
        if name.endswith(".phi.back") and name[:-5] in robot.variable_names:
            lead = robot.variable_names.index(name[:-5])
            back.append((int(m.jnt_qposadr[k]), int(m.jnt_dofadr[k]), lead, lead - (1 if robot.floating else 0)))
    if m.nq != len(iq) + len(back) or m.nv != len(iv) + len(back):
        raise EngineError(f"mujoco: {robot.name}: the exported tree has {m.nv} dofs, cbkit {len(iv)} and "
                          f"{len(back)} S-joint back joints")
    return mujoco, m, iq, iv, back


def _softness_bounds(robot: Robot, q, ours, eps: float):
    """The closure Jacobian, the rigid generalized constraint force ``-J_c^T f`` and the
    bounds of :class:`SoftCheck` on the accelerations and that force when each constraint
    row is regularised by ``R_ii = eps * A_ii`` (``A = J_c M^-1 J_c^T``):
    ``s = eps max_i A_ii / lambda_min(A)``, ``s |M^-1 J_c^T| |f|`` and ``s |J_c^T| |f|``,
    scaled as the errors are (one place for MuJoCo's and Drake's softness)."""
    Jc = L.closure_jacobian(robot, q)
    gen = -np.einsum("nji,nj->ni", Jc, ours.forces)
    M = cbkit_mass_matrix(robot, q)
    MJt = np.linalg.solve(M, np.swapaxes(Jc, -1, -2))
    A = Jc @ MJt
    eig = np.linalg.eigvalsh(A)
    low = np.array([e[e > L.RCOND * e[-1]].min() for e in eig])
    s = eps * np.diagonal(A, axis1=-2, axis2=-1).max(-1) / low
    fnorm = np.linalg.norm(ours.forces, axis=-1)
    qdd_bound = s * np.linalg.norm(MJt, 2, axis=(-2, -1)) * fnorm / np.maximum(1.0, np.abs(ours.qdd).max(-1))
    force_bound = s * np.linalg.norm(Jc, 2, axis=(-2, -1)) * fnorm / np.maximum(1.0, np.abs(gen).max(-1))
    return Jc, gen, qdd_bound, force_bound


def check_against_mujoco(robot: Robot, impedance: float = MUJOCO_MAX_IMPEDANCE, n: int = 50,
                         seed: int = 0) -> SoftCheck:
    """:class:`SoftCheck` of a mechanism at ``n`` seeded closed states (:func:`loop_states`)
    with every equality's solimp set to ``(impedance, impedance, ...)``. At a closed state
    (r = 0, J_c qd = 0) MuJoCo's reference acceleration (solref's spring and damper) is zero,
    so the regularisation alone separates the two."""
    mujoco, m, iq, iv, back_joints = _mujoco_model(robot)
    d = min(float(impedance), MUJOCO_MAX_IMPEDANCE)
    m.eq_solimp[:, 0] = d
    m.eq_solimp[:, 1] = d
    data = mujoco.MjData(m)
    q, qd, tau = loop_states(robot, n, seed)
    ours = L.constrained_forward_dynamics(robot, q, qd, tau)
    d = min(float(impedance), MUJOCO_MAX_IMPEDANCE)
    Jc, gen, qdd_bound, force_bound = _softness_bounds(robot, q, ours, (1 - d) / d)
    acc, frc = np.zeros_like(ours.qdd), np.zeros_like(gen)
    for i in range(n):
        x, v, t, back = _engine_state("mujoco", robot, q[i], qd[i], tau[i])
        data.qpos[iq], data.qvel[:], data.qfrc_applied[:] = x, 0.0, 0.0
        data.qvel[iv], data.qfrc_applied[iv] = v, t
        for jq, jv, lead_q, lead_v in back_joints:
            data.qpos[jq], data.qvel[jv] = -x[lead_q], -v[lead_v]
        mujoco.mj_forward(m, data)
        acc[i], frc[i] = data.qacc[iv], data.qfrc_constraint[iv]
        if back is not None:  # back to cbkit's layout: a = T^-1 (a_e - offset), tau = T^T tau_e
            acc[i], frc[i] = back.acceleration_back(acc[i]), back.force(frc[i])
    return SoftCheck(robot.name, n, d, float(scaled_error(acc, ours.qdd)[1].max()),
                     float(scaled_error(frc, gen)[1].max()), float(qdd_bound.max()), float(force_bound.max()))


def mujoco_stiffness_table(robot: Robot, impedances=(0.9, 0.99, 0.999, 0.9999), n: int = 20, seed: int = 0) -> str:
    """A Markdown table of the errors against MuJoCo as its equalities are stiffened."""
    rows = ["| solimp d | (1-d)/d | qdd error | its bound | constraint force error | its bound |",
            "|---|---|---|---|---|---|"]
    for imp in impedances:
        c = check_against_mujoco(robot, imp, n, seed)
        rows.append(f"| {c.impedance:g} | {(1 - c.impedance) / c.impedance:.3g} | {c.qdd:.3g} | {c.qdd_bound:.3g} | "
                    f"{c.constraint_force:.3g} | {c.force_bound:.3g} |")
    return "\n".join(rows)


# -- Drake: SAP's near-rigid constraints -------------------------------------------------------

#: the time steps [s] of :func:`drake_time_step_table`
DRAKE_TIME_STEPS = (1e-2, 1e-3, 1e-4, 1e-5)
#: the near-rigid beta of Drake's SAP holonomic constraints: Drake's own constant ``kBeta = 0.1``
#: in ``SapBallConstraint``, ``SapWeldConstraint``, ``SapCouplerConstraint`` and
#: ``SapFixedConstraint::MakeSapHolonomicConstraintParameters`` (multibody/contact_solvers/sap/,
#: "TODO: consider exposing this parameter"), not the plant's ``set_sap_near_rigid_threshold``,
#: which the SAP driver keeps for contact constraints only (measured: 1, 0.1, 0.01 and 0 set
#: before Finalize leave every error unchanged to 7 digits, :func:`drake_threshold_table`)
DRAKE_CONSTRAINT_BETA = 0.1


@dataclass(frozen=True)
class DrakeCheck:
    """cbkit's rigid constrained dynamics against Drake's discrete SAP plant.

    Drake's constraints (``AddBallConstraint`` read from the export's
    ``drake:ball_constraint``; ``AddWeldConstraint``, ``AddDistanceConstraint`` and
    ``AddCouplerConstraint`` added in code; Drake has no hinge) are compliant: SAP gives a
    rigid holonomic constraint a *near-rigid* regularisation (Castro et al., "An
    unconstrained convex formulation of compliant contact", IEEE T-RO 2022):
    ``R_ii = beta^2 / (4 pi^2) W_ii``, W the Delassus operator's diagonal. R and W both
    scale with the time step, so this softness does not shrink with dt (the table of
    :func:`drake_time_step_table` shows the error flat over three decades of dt) and Drake
    offers no setting that stiffens it (beta is a constant of Drake's source, the plant's
    near-rigid threshold is contact's: :func:`drake_threshold_table`); the check states
    ``eps = beta^2 / (4 pi^2)`` with beta :data:`DRAKE_CONSTRAINT_BETA`, carried to the
    accelerations as MuJoCo's is
    (:func:`_softness_bounds`, ``R = eps A_ii``).

    Drake's acceleration is ``(v_next - v) / dt`` of one discrete step (a ``Simulator``
    advanced by dt) from a closed state at rest (qd = 0): SAP linearises each constraint at
    the velocity level (``g + dt J v_next``), so at qd != 0 its step leaves out the
    acceleration closure's ``Jdot_c qd`` (an O(1) difference in the accelerations, O(dt^2)
    in positions) and is no reference for qdd. The tree without loops (``tree_qdd``) is
    stepped the same way at the same states with their rates against cbkit's forward
    dynamics (round-off), so the integrator is shown not to be the difference.

    qdd, tree_qdd : float
        Largest scaled error (floor 1) of the constrained accelerations (qd = 0) and of the
        tree's accelerations (loops cut, the states' rates), over the states.
    qdd_bound : float
        The stated softness carried to the accelerations (the largest over the states).
    """

    robot: str
    states: int
    time_step: float
    qdd: float
    tree_qdd: float
    qdd_bound: float

    @property
    def softness(self) -> float:
        return DRAKE_CONSTRAINT_BETA ** 2 / (4 * np.pi ** 2)

    def within_softness(self) -> bool:
        return bool(self.qdd <= self.qdd_bound)


class _DrakeMechanism:
    """A discrete SAP MultibodyPlant of the mechanism: :func:`to_urdf`'s tree and point
    loops (``drake:ball_constraint``), the other loops added in code."""

    def __init__(self, robot: Robot, time_step: float, loops: bool = True, near_rigid_threshold: float | None = None,
                 distance_stiffness: float = float("inf")):
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import DiscreteContactApproximation, MultibodyPlant
        from pydrake.multibody.tree import JointIndex

        self.robot = robot
        plant = MultibodyPlant(float(time_step))
        plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
        if near_rigid_threshold is not None:  # before Finalize, where the SAP driver reads it
            plant.set_sap_near_rigid_threshold(float(near_rigid_threshold))
        coded = [l for l in robot.loops if l.type != "point"] if loops else []
        for loop in coded:
            if loop.type == "hinge":
                raise EngineError(f"drake: {robot.name}: loop {loop.name!r}: Drake has no hinge constraint "
                                  "(ball, weld, distance and coupler only)")
        tree = robot if loops else replace(robot, loops=(), actuated=None)
        import warnings

        from cbkit.errors import CBKitWarning

        with warnings.catch_warnings():  # the non-point loops the URDF cannot hold are added below
            warnings.simplefilter("ignore", CBKitWarning)
            text = to_urdf(tree)
        Parser(plant).AddModelsFromString(text, "urdf")
        root_body = None
        if not robot.floating:
            root_body = plant.GetBodyByName(_root_link(text))
            plant.WeldFrames(plant.world_frame(), root_body.body_frame())
        from cbkit.converters.urdf import loop_anchor

        for loop in coded:
            if loop.type == "coupling":
                a, b = (plant.GetJointByName(n) for n in loop.joints)
                # Drake's q0 = rho q1 + dq with joint0 the follower b: q_b = ratio q_a + offset, as cbkit's
                plant.AddCouplerConstraint(b, a, float(loop.ratio), float(loop.offset))
                continue
            (na, pa), (nb, pb) = (loop_anchor(robot, f) for f in loop.frames)
            A, B = plant.GetBodyByName(na), plant.GetBodyByName(nb)
            if loop.type == "distance":
                # stiffness inf (Drake's default): SAP's near-rigid regime; finite: a compliant rod, no damping
                plant.AddDistanceConstraint(A, pa, B, pb, float(loop.length), float(distance_stiffness), 0.0)
            else:  # weld: the frames (A's pose in its body) coincide
                from pydrake.math import RigidTransform

                XA, XB = (self._pose_in_body(robot, f) for f in loop.frames)
                plant.AddWeldConstraint(A, RigidTransform(XA), B, RigidTransform(XB))
        plant.Finalize()
        self.plant, self.ctx = plant, plant.CreateDefaultContext()
        skip = 7 if robot.floating else 0
        self.iq = [plant.GetJointByName(n).position_start() for n in robot.variable_names[skip:]]
        self.iv = [plant.GetJointByName(n).velocity_start() for n in robot.variable_names[skip:]]
        if robot.floating:
            body = plant.GetBodyByName(robot.link_names[0])
            q0, v0 = body.floating_positions_start(), body.floating_velocities_start_in_v()
            self.iq, self.iv = list(range(q0, q0 + 7)) + self.iq, list(range(v0, v0 + 6)) + self.iv
        # the S joints' mimic joints (phi<i>_mimic = -phi<i>, Drake's coupler constraints): driven by their leader
        self.mimic = []
        for k in range(plant.num_joints()):
            joint = plant.get_joint(JointIndex(k))
            if joint.name().endswith("_mimic") and joint.name()[:-6] in robot.variable_names:
                lead = robot.variable_names.index(joint.name()[:-6])
                self.mimic.append((joint.position_start(), joint.velocity_start(), lead,
                                   lead - (1 if robot.floating else 0)))
        if (plant.num_positions() != len(self.iq) + len(self.mimic)
                or plant.num_velocities() != len(self.iv) + len(self.mimic)):
            raise EngineError(f"drake: {robot.name}: the exported tree has {plant.num_positions()} positions, "
                              f"cbkit {len(self.iq)} and {len(self.mimic)} mimic joints")
        self.tau_port = plant.get_applied_generalized_force_input_port()
        from pydrake.systems.analysis import Simulator

        self.sim = Simulator(plant, self.ctx)
        self.dt = float(time_step)

    @staticmethod
    def _pose_in_body(robot: Robot, frame: str) -> np.ndarray:
        from cbkit.converters.urdf import _link_frame_offset

        _, link, pose = resolve_frame(robot, frame)
        return pose if link < 0 else np.linalg.inv(_link_frame_offset(robot, link)) @ pose

    def qdd(self, q, qd, tau) -> np.ndarray:
        """``(v_next - v) / dt`` of one discrete step from (q, qd) under tau, in cbkit's layout."""
        plant, ctx = self.plant, self.ctx
        x, v, t, back = _engine_state("drake", self.robot, q, qd, tau)
        X, V, TAU = np.zeros(plant.num_positions()), np.zeros(plant.num_velocities()), np.zeros(plant.num_velocities())
        X[self.iq], V[self.iv], TAU[self.iv] = x, v, t
        for iq, iv, lead_q, lead_v in self.mimic:
            X[iq], V[iv] = -x[lead_q], -v[lead_v]
        plant.SetPositions(ctx, X)
        plant.SetVelocities(ctx, V)
        self.tau_port.FixValue(ctx, TAU)
        ctx.SetTime(0.0)  # one step of a Simulator (Drake 1.51's plant declares no unique periodic update
        self.sim.Initialize()  # that EvalUniquePeriodicDiscreteUpdate could evaluate)
        self.sim.AdvanceTo(self.dt)
        a = ((plant.GetVelocities(ctx) - V) / self.dt)[self.iv]
        return a if back is None else back.acceleration_back(a)


def _engine_state(engine: str, robot: Robot, q, qd, tau):
    """A state in ``engine``'s root layout (validation/engines/layouts.py): ``(x, v, t, back)``,
    ``back`` the :class:`BaseMap` that turns the engine's accelerations and forces back into
    cbkit's (None for a fixed base)."""
    from cbkit.validation.engines.layouts import BaseMap, base_positions

    x, v, t = (np.array(a, float) for a in (q, qd, tau))
    if not robot.floating:
        return x, v, t, None
    back = BaseMap(engine, x[:7], v[:6])
    x[:7] = base_positions(engine, x[:7])
    return x, back.velocity(v), back.force_to_engine(t), back


def _root_link(urdf_text: str) -> str:
    """The root link of a URDF (the link no joint has as its child)."""
    from lxml import etree

    root = etree.fromstring(urdf_text.encode())
    children = {c.get("link") for c in root.iter("child")}
    return next(l.get("name") for l in root.iter("link") if l.get("name") not in children)


def check_against_drake(robot: Robot, time_step: float = 1e-3, n: int = 20, seed: int = 0,
                        near_rigid_threshold: float | None = None, distance_stiffness: float = float("inf")) -> DrakeCheck:
    """:class:`DrakeCheck` of a mechanism at ``n`` seeded closed states (:func:`loop_states`;
    the constrained accelerations at rest, the tree's at the states' rates)."""
    try:
        import pydrake  # noqa: F401
    except ImportError:
        raise EngineError("drake: not installed (pip install drake)") from None
    q, qd, tau = loop_states(robot, n, seed)
    rest = np.zeros_like(qd)
    ours = L.constrained_forward_dynamics(robot, q, rest, tau)
    tree_ours = cbkit_forward_dynamics(robot, q, qd, tau)
    _, _, qdd_bound, _ = _softness_bounds(robot, q, ours, DRAKE_CONSTRAINT_BETA ** 2 / (4 * np.pi ** 2))
    closed = _DrakeMechanism(robot, time_step, near_rigid_threshold=near_rigid_threshold,
                             distance_stiffness=distance_stiffness)
    tree = _DrakeMechanism(robot, time_step, loops=False, near_rigid_threshold=near_rigid_threshold)
    acc = np.array([closed.qdd(q[i], rest[i], tau[i]) for i in range(n)])
    tacc = np.array([tree.qdd(q[i], qd[i], tau[i]) for i in range(n)])
    return DrakeCheck(robot.name, n, float(time_step), float(scaled_error(acc, ours.qdd)[1].max()),
                      float(scaled_error(tacc, tree_ours)[1].max()), float(qdd_bound.max()))


def drake_time_step_table(robot: Robot, time_steps=DRAKE_TIME_STEPS, n: int = 10, seed: int = 0) -> str:
    """A Markdown table of the errors against Drake as the time step shrinks."""
    rows = ["| time step [s] | qdd error (qd = 0) | its bound | tree qdd error |", "|---|---|---|---|"]
    for dt in time_steps:
        c = check_against_drake(robot, dt, n, seed)
        rows.append(f"| {dt:g} | {c.qdd:.3g} | {c.qdd_bound:.3g} | {c.tree_qdd:.3g} |")
    return "\n".join(rows)


def drake_threshold_table(robot: Robot, thresholds=(1.0, 0.1, 0.01, 0.0), n: int = 10, seed: int = 0) -> str:
    """A Markdown table of the errors against Drake as the plant's ``sap_near_rigid_threshold``
    (set before ``Finalize``, where the SAP driver reads it) shrinks: it is contact's
    near-rigid parameter; the holonomic constraints' beta is Drake's constant
    :data:`DRAKE_CONSTRAINT_BETA`, so the error does not move."""
    rows = ["| sap_near_rigid_threshold | qdd error (qd = 0) | its bound |", "|---|---|---|"]
    for th in thresholds:
        c = check_against_drake(robot, 1e-3, n, seed, near_rigid_threshold=th)
        rows.append(f"| {th:g} | {c.qdd:.6g} | {c.qdd_bound:.3g} |")
    return "\n".join(rows)


def drake_distance_stiffness_table(robot: Robot, stiffnesses=(1e4, 1e6, 1e7, 1e8, float("inf")), n: int = 6,
                                   seed: int = 0) -> str:
    """A Markdown table of the errors against Drake as its distance constraints are
    stiffened (``AddDistanceConstraint``'s stiffness [N/m], no damping; inf: Drake's default,
    SAP's near-rigid regime, where the stated bound applies): the one Drake constraint
    whose stiffness Drake exposes."""
    rows = ["| distance stiffness [N/m] | qdd error (qd = 0) |", "|---|---|"]
    for k in stiffnesses:
        c = check_against_drake(robot, 1e-3, n, seed, distance_stiffness=k)
        rows.append(f"| {k:g} | {c.qdd:.3g}" + (f" (bound {c.qdd_bound:.3g})" if np.isinf(k) else "") + " |")
    return "\n".join(rows)


# -- the closed chains in the validation report ------------------------------------------------

#: the engines the closure checks run, in the report's order
CLOSURE_ENGINES = ("pinocchio", "mujoco", "drake")


@dataclass(frozen=True)
class ClosureRow:
    """One closure check of a mechanism in ``cbkit validate``'s report.

    error : float
        The largest scaled error over the states (nan when not run).
    bound : float
        What the error is judged by: the rigid tolerance (``closure_rigid``, Pinocchio,
        and ``forward_dynamics`` for Drake's tree with the loops cut), or the engine's
        stated softness (MuJoCo, Drake), the error passing when at most it
        (``closure_soft``: the ratio at most 1).
    status : str
        ``pass``, ``FAIL``, ``not compared`` (the engine refused the mechanism: ``why``)
        or ``skipped`` (the engine is not installed or not asked for: ``why``).
    """

    robot: str
    engine: str
    quantity: str
    states: int
    error: float
    bound: float
    basis: str
    status: str
    why: str = ""

    @property
    def passed(self) -> bool:
        return self.status in ("pass", "skipped")

    def as_dict(self) -> dict:
        return {"robot": self.robot, "engine": self.engine, "quantity": self.quantity, "states": self.states,
                "error": self.error, "bound": self.bound, "basis": self.basis, "status": self.status, "why": self.why}


def _judged(robot, engine, quantity, states, error, bound, basis) -> ClosureRow:
    from cbkit.validation.tolerances import tolerance, within

    ok = within(error, bound) if basis != "closure_soft" else within(error / bound if bound > 0 else np.inf,
                                                                     tolerance("closure_soft"))
    return ClosureRow(robot, engine, quantity, states, float(error), float(bound), basis, "pass" if ok else "FAIL")


def closure_checks(robot: Robot, engines=CLOSURE_ENGINES, seed: int = 0, states: int = 200) -> list[ClosureRow]:
    """The closure checks of one mechanism for the validation report: against Pinocchio's
    rigid ``constraintDynamics`` at ``states`` seeded closed states (exact, ``closure_rigid``),
    MuJoCo's soft equalities at solimp d = :data:`MUJOCO_MAX_IMPEDANCE` (50 states) and
    Drake's SAP constraints at dt = 1 ms (20 states, at rest), each within its stated
    softness (``closure_soft``). An engine not in ``engines`` (not installed, or not asked
    for) is one ``skipped`` row; one that refuses the mechanism is one ``not compared``
    row with its reason, which fails the report as a refused engine does."""
    from cbkit.validation.tolerances import tolerance

    out, name = [], robot.name
    for engine in CLOSURE_ENGINES:
        if engine not in engines:
            out.append(ClosureRow(name, engine, "", 0, float("nan"), float("nan"), "", "skipped",
                                  "not installed or not asked for (--engines)"))
            continue
        try:
            if engine == "pinocchio":
                c = check_against_pinocchio(robot, states, seed)
                out += [_judged(name, engine, "qdd", c.states, c.qdd, tolerance("closure_rigid"), "closure_rigid"),
                        _judged(name, engine, "constraint forces", c.states, c.forces, tolerance("closure_rigid"),
                                "closure_rigid")]
            elif engine == "mujoco":
                c = check_against_mujoco(robot, MUJOCO_MAX_IMPEDANCE, min(states, 50), seed)
                out += [_judged(name, engine, "qdd", c.states, c.qdd, c.qdd_bound, "closure_soft"),
                        _judged(name, engine, "J_c^T f", c.states, c.constraint_force, c.force_bound, "closure_soft")]
            else:
                c = check_against_drake(robot, 1e-3, min(states, 20), seed)
                out += [_judged(name, engine, "qdd (at rest)", c.states, c.qdd, c.qdd_bound, "closure_soft"),
                        _judged(name, engine, "tree qdd (loops cut)", c.states, c.tree_qdd,
                                tolerance("forward_dynamics"), "forward_dynamics")]
        except ImportError as exc:
            out.append(ClosureRow(name, engine, "", 0, float("nan"), float("nan"), "", "skipped",
                                  f"not installed ({exc.name or exc})"))
        except CBKitError as exc:  # the engine refused the mechanism (or its export): one line, its reason
            out.append(ClosureRow(name, engine, "", 0, float("nan"), float("nan"), "", "not compared", exc.one_line()))
    for engine in engines:
        if engine not in CLOSURE_ENGINES:  # PyBullet: its tree is compared as any robot's, no loop closure
            out.append(ClosureRow(name, engine, "", 0, float("nan"), float("nan"), "", "skipped",
                                  "its loop closures are not compared (Pinocchio, MuJoCo and Drake are)"))
    return out
