"""The engines' own dynamics of an MJCF or SDFormat file, for tests/test_mjcf.py and
tests/test_sdf.py: MuJoCo (the compiled file), Pinocchio's MJCF parser and Drake's
parsers, each mapped to a cbkit robot's coordinates by joint name, written from the
engines' documented layouts (free joint: MuJoCo ``x y z qw qx qy qz`` with the linear
velocity in the world; Drake ``qw qx qy qz x y z`` with both velocities in the world;
Pinocchio cbkit's own) through ``cbkit.validation.engines.layouts``.

Each function returns ``(tau, M, poses)`` at one state of the cbkit robot: tau for
``(q, qd, qdd)`` with gravity, the mass matrix, and ``{body name: 4x4 world pose}``.
Joint dynamics the C-B robot has not (armature, damping, springs, constraints) are off.
"""

from __future__ import annotations

import logging

import numpy as np

from cbkit.validation.engines.layouts import BaseMap, base_positions


def mujoco_model(path_or_text, text: bool = False):
    """A compiled model with armature zeroed (and ``mj_setConst``: MuJoCo precomputes the
    mass matrix of 'simple' bodies, armature included) and constraints, springs and
    dampers off."""
    import mujoco

    previous = mujoco.get_mju_user_warning()  # its warnings (settotalmass deprecated) not into MUJOCO_LOG.TXT here
    mujoco.set_mju_user_warning(lambda message: None)
    try:
        m = mujoco.MjModel.from_xml_string(path_or_text) if text else mujoco.MjModel.from_xml_path(str(path_or_text))
    finally:
        mujoco.set_mju_user_warning(previous)
    m.dof_armature[:] = 0.0
    d = mujoco.MjData(m)
    mujoco.mj_setConst(m, d)
    bits = mujoco.mjtDisableBit
    m.opt.disableflags |= int(bits.mjDSBL_CONSTRAINT) | int(bits.mjDSBL_SPRING) | int(bits.mjDSBL_DAMPER)
    return m, d


def mujoco_projection(m, robot, columns: list | None = None):
    """``(free, P, b)``: MuJoCo's joint coordinates (non-free, in its qpos order) are
    ``P @ q_rest + b`` of cbkit's non-free coordinates ``q_rest`` (and its velocities
    ``P @ qd_rest``); ``free`` the free joint's (qposadr, dofadr) or None. ``columns``:
    ``(mujoco joint name, cbkit column, multiplier, offset)`` rows; by default MuJoCo's
    joints are cbkit's tree coordinates in order (a robot read from the same file)."""
    import mujoco

    free = None
    rows = []
    for k in range(m.njnt):
        if int(m.jnt_type[k]) == int(mujoco.mjtJoint.mjJNT_FREE):
            free = (int(m.jnt_qposadr[k]), int(m.jnt_dofadr[k]))
        else:
            rows.append(k)
    nfree = 7 if robot.floating else 0
    vfree = 6 if robot.floating else 0
    ncols = robot.nv - vfree
    P, b = np.zeros((m.nv, ncols)), np.zeros(m.nv)
    if columns is None:
        G, g0 = robot.coupling
        G, g0 = G[nfree:, nfree:], g0[nfree:]
        for r, k in enumerate(rows):
            P[int(m.jnt_dofadr[k])] = G[r]
            b[int(m.jnt_dofadr[k])] = g0[r]
    else:
        for name, col, mult, off in columns:
            k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if int(m.jnt_type[k]) == int(mujoco.mjtJoint.mjJNT_FREE):
                continue
            P[int(m.jnt_dofadr[k]), col - vfree] = mult
            b[int(m.jnt_dofadr[k])] = off
    return free, P, b


def mujoco_dynamics(m, d, robot, q, qd, qdd, columns=None, sites: bool = False):
    """``sites``: the poses of the sites (a model cbkit wrote: its frames), not of the bodies."""
    import mujoco

    free, P, b = mujoco_projection(m, robot, columns)
    T = np.zeros((m.nv, robot.nv))
    off = np.zeros(m.nv)
    qpos = np.zeros(m.nq)
    rest_q = q[7:] if robot.floating else q
    if robot.floating:
        bm = BaseMap("mujoco", q[:7], qd[:6])
        qpos[free[0]:free[0] + 7] = base_positions("mujoco", q[:7])
        T[free[1]:free[1] + 6, :6] = bm.T
        off[free[1]:free[1] + 6] = bm.o
        T[:, 6:] = P
    else:
        T[:] = P
    x = P @ rest_q + b  # by dof address; hinge and slide dofs are one per qpos entry
    for k in range(m.njnt):
        if int(m.jnt_type[k]) != int(mujoco.mjtJoint.mjJNT_FREE):
            qpos[int(m.jnt_qposadr[k])] = x[int(m.jnt_dofadr[k])]
    d.qpos[:] = qpos
    d.qvel[:] = T @ qd
    d.qacc[:] = T @ qdd + off
    mujoco.mj_inverse(m, d)
    tau = T.T @ d.qfrc_inverse
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    poses = {}
    for k in range(m.nsite) if sites else range(1, m.nbody):
        X = np.eye(4)
        if sites:
            X[:3, :3], X[:3, 3] = d.site_xmat[k].reshape(3, 3), d.site_xpos[k]
            if m.site_sameframe[k]:  # MuJoCo takes a site within its tolerance of its body's frame as that frame
                R = np.zeros(9)  # (tiago's wrist_ft_link, 1e-11 rad off): its pose composed from MuJoCo's own numbers
                mujoco.mju_quat2Mat(R, m.site_quat[k])
                b = m.site_bodyid[k]
                X[:3, :3] = d.xmat[b].reshape(3, 3) @ R.reshape(3, 3)
                X[:3, 3] = d.xpos[b] + d.xmat[b].reshape(3, 3) @ m.site_pos[k]
            name = m.site(k).name
            b = int(m.site_bodyid[k])
            body = np.eye(4)
            body[:3, :3], body[:3, 3] = d.xmat[b].reshape(3, 3), d.xpos[b]
            if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name) >= 0 and np.abs(X - body).max() > 1e-12:
                name += ".site"  # cbkit's name of a site named as a body (and off its frame)
            poses[name] = X
        else:
            X[:3, :3], X[:3, 3] = d.xmat[k].reshape(3, 3), d.xpos[k]
            poses[m.body(k).name] = X
    return tau, T.T @ M @ T, poses


def drake_plant(path):
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    level = logging.getLogger("drake").level
    logging.getLogger("drake").setLevel(logging.ERROR)
    try:
        plant = MultibodyPlant(0.0)
        Parser(plant).AddModels(str(path))
        from pydrake.multibody.tree import JointActuatorIndex

        for k in range(plant.num_actuators()):  # MJCF armature: Drake's reflected (rotor) inertia, in M
            plant.get_joint_actuator(JointActuatorIndex(k)).set_default_rotor_inertia(0.0)
        plant.Finalize()
    finally:
        logging.getLogger("drake").setLevel(level)
    return plant, plant.CreateDefaultContext()


def drake_dynamics(plant, ctx, robot, q, qd, qdd):
    """Drake's joints matched to cbkit's variables by name (a robot without couplings)."""
    from pydrake.multibody.tree import BodyIndex, JointIndex, MultibodyForces

    names = list(robot.variable_names)
    nv = plant.num_velocities()
    qD, T, off = np.zeros(plant.num_positions()), np.zeros((nv, robot.nv)), np.zeros(nv)
    for k in range(plant.num_joints()):
        j = plant.get_joint(JointIndex(k))
        if j.type_name() == "quaternion_floating":
            bm = BaseMap("drake", q[:7], qd[:6])
            qD[j.position_start():j.position_start() + 7] = base_positions("drake", q[:7])
            s = j.velocity_start()
            T[s:s + 6, :6], off[s:s + 6] = bm.T, bm.o
        elif j.num_positions() == 1:
            i = names.index(j.name())
            qD[j.position_start()] = q[i]
            T[j.velocity_start(), i - (1 if robot.floating else 0)] = 1.0
        elif j.num_positions():
            raise AssertionError(f"joint {j.name()} of type {j.type_name()}")
    plant.SetPositions(ctx, qD)
    plant.SetVelocities(ctx, T @ qd)
    tau = T.T @ (plant.CalcInverseDynamics(ctx, T @ qdd + off, MultibodyForces(plant))
                 - plant.CalcGravityGeneralizedForces(ctx))
    M = T.T @ plant.CalcMassMatrix(ctx) @ T
    poses = {}
    for b in range(1, plant.num_bodies()):
        body = plant.get_body(BodyIndex(b))
        poses[body.name()] = np.asarray(plant.EvalBodyPoseInWorld(ctx, body).GetAsMatrix4())
    return tau, M, poses


def seeded_states(robot, count: int, seed: int):
    """``count`` states (q, qd, qdd) within [-1, 1] (a unit quaternion for a free root)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = rng.uniform(-1, 1, robot.nq)
        if robot.floating:
            q[3:7] /= np.linalg.norm(q[3:7])
        yield q, rng.uniform(-1, 1, robot.nv), rng.uniform(-1, 1, robot.nv)


def cbkit_dynamics(robot, q, qd, qdd, bodies):
    import cbkit

    return (cbkit.rnea(robot, q, qd, qdd), cbkit.mass_matrix(robot, q),
            {b: cbkit.frame_pose(robot, q, b) for b in bodies})


def worst(a, b) -> float:
    """The largest difference of (tau, M, poses) pairs, relative to max(1, |a|)."""
    out = 0.0
    for x, y in zip(a[:2], b[:2]):
        out = max(out, float(np.abs(x - y).max() / max(1.0, np.abs(x).max())))
    for name, X in a[2].items():
        if name in b[2]:
            out = max(out, float(np.abs(X - b[2][name]).max() / max(1.0, np.abs(X[:3, 3]).max())))
    return out
