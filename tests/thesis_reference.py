"""An independent implementation of the thesis formulation (Donoso 1992, section 3.3).

Written from the thesis' equations, not from ``cbkit.dynamics``: it imports nothing of
cbkit but the data classes (``Robot``, ``Joint``, ``Link``, ``JointType``) and reads
their numbers. It has its own shape matrix, its own chain product, its own velocities
and accelerations (an 8th-order central finite difference of the joint positions along
the trajectory ``q(t) = q + qd t + qdd t^2 / 2``), its own Euler equation (eq. 3.14 written
out component by component in the link's body frame), its own balance (eq. 3.21-3.22
swept from the end effector) and its own generalized forces (virtual work, with the
virtual displacements of each body from a complex-step derivative of its frame), so an
error in cbkit's kinematics, link loads, balance or projection does not repeat here.

What the thesis leaves open is read as ``docs/thesis-notes.md`` records:

* eq. 3.2 / 2.1: ``T_i = Rz(theta) Tz(h) Tx(r) Rx(alpha) Ry(beta)``; an S joint has
  ``h = a cos(phi)``, ``r = a sin(phi)`` (eq. 2.7, 2.10); frame i+1 = frame i T_i; J_i is
  the origin of frame i;
* the body frame of link i: R ``Rz(theta)``, P ``Rz(theta) Tz(h)``, S ``Rz(theta) Ry(phi)``,
  F frame i; inertia products as in eq. 3.14 (``Ixy = integral x y dm``), in that frame;
* eq. 3.9: a ``mu`` link's C.G. is at ``J_i + mu (J_{i+1} - J_i)`` in the current pose; a
  link given by ``com`` has a body-fixed C.G.;
* eq. 3.10, 3.13: the C.G. acceleration relative to joint i, ``mu (A_{i+1} - A_i)``
  (``a_cg - A_i`` for a ``com`` link);
* eq. 3.15-3.20: a link's angular velocity and acceleration are its own joint's rates:
  R ``theta' z_i``, P zero, S ``theta' z_i + phi' y_b`` (y_b the body y axis);
* eq. 3.21: ``F_i - F_{i+1} = m_i (a_icg - g)``, gravity along -Z;
* eq. 3.22 read with r from J_i to the C.G. (the printed signs hold for the other
  direction): ``M_i - M_{i+1} - r_i x F_i - r'_i x F_{i+1} = N_i`` with
  ``r_i = c_i - J_i``, ``r'_i = J_{i+1} - c_i``;
* the payload is the end-effector load of link n, applied at J_{n+1}, with the
  acceleration of a mu = 1 point of link n: ``A_{n+1} - A_n``; no moment.

Eq. 3.14 as printed has one misprint, fixed here by the cyclic symmetry of its three
lines: the last term of M_z is ``-Ixy (wx^2 - wy^2)`` (printed ``-Ixz``).

The generalized force of a variable is the virtual work of the link loads (and the
payload load) under a unit virtual change of that variable, every body moving rigidly:
``tau_j = sum_i f_i . dc_i/dq_j + N_i . dw_i/dqd_j + f_L . dJ_{n+1}/dq_j``, where c_i is
the material point of link i at the C.G. For a revolute variable this is the moment of
the distal loads about the joint axis; it is computed here without any formula per
joint type.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbkit.model import JointType, Robot

#: 8th-order central difference weights of the second derivative, offsets -4..4
_D2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])
_STEP = 1e-2  # [s]; truncation ~ h^8 |q^(10)|, rounding ~ 1e-16 / h^2 * |x| ~ 1e-12 m
_CSTEP = 1e-30  # complex step


def _mat(*rows):
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def _rz(t):
    c, s, o, z = np.cos(t), np.sin(t), np.ones_like(t), np.zeros_like(t)
    return _mat([c, -s, z, z], [s, c, z, z], [z, z, o, z], [z, z, z, o])


def _rx(t):
    c, s, o, z = np.cos(t), np.sin(t), np.ones_like(t), np.zeros_like(t)
    return _mat([o, z, z, z], [z, c, -s, z], [z, s, c, z], [z, z, z, o])


def _ry(t):
    c, s, o, z = np.cos(t), np.sin(t), np.ones_like(t), np.zeros_like(t)
    return _mat([c, z, s, z], [z, o, z, z], [-s, z, c, z], [z, z, z, o])


def _translate(x, y, z):
    o, n = np.ones_like(x), np.zeros_like(x)
    return _mat([o, n, n, x], [n, o, n, y], [n, n, o, z], [n, n, n, o])


def shape(theta, h, r, alpha, beta):
    """Rz(theta) Tz(h) Tx(r) Rx(alpha) Ry(beta) (thesis eq. 2.1), arrays of shape (N,)
    (real or complex) -> (N, 4, 4)."""
    z = np.zeros_like(theta)
    return _rz(theta) @ _translate(z, z, h) @ _translate(r, z, z) @ _rx(alpha) @ _ry(beta)


def _split(robot: Robot, q):
    """Each joint's columns of q (theta then phi for S), from the joint types alone."""
    out, k = [], 0
    for j in robot.joints:
        m = {JointType.R: 1, JointType.P: 1, JointType.S: 2, JointType.F: 0}[j.type]
        out.append(q[:, k:k + m])
        k += m
    assert k == q.shape[1], "q does not match the joints"
    return out


def chain(robot: Robot, q):
    """Frames 1..n+1 (N, n+1, 4, 4) and link body frames (N, n, 4, 4), base frame."""
    N = q.shape[0]
    full = lambda v: np.full(N, v, dtype=q.dtype)  # noqa: E731
    H = np.broadcast_to(np.eye(4, dtype=q.dtype), (N, 4, 4))
    frames, bodies = [H], []
    for j, x in zip(robot.joints, _split(robot, q)):
        if j.type is JointType.R:
            T = shape(x[:, 0], full(j.h), full(j.r), full(j.alpha), full(j.beta))
            B = _rz(x[:, 0])
        elif j.type is JointType.P:
            T = shape(full(j.theta), x[:, 0], full(j.r), full(j.alpha), full(j.beta))
            B = _rz(full(j.theta)) @ _translate(full(0.0), full(0.0), x[:, 0])
        elif j.type is JointType.S:
            T = shape(x[:, 0], j.a * np.cos(x[:, 1]), j.a * np.sin(x[:, 1]), full(j.alpha), full(j.beta))
            B = _rz(x[:, 0]) @ _ry(x[:, 1])
        else:
            T = shape(full(j.theta), full(j.h), full(j.r), full(j.alpha), full(j.beta))
            B = np.broadcast_to(np.eye(4, dtype=q.dtype), (N, 4, 4))
        bodies.append(H @ B)
        H = H @ T
        frames.append(H)
    return np.stack(frames, 1), np.stack(bodies, 1)


def _points(robot: Robot, q, com_body):
    """Joint centres (N, n+1, 3) and C.G. points (N, n, 3) in the current pose (eq. 3.9)."""
    frames, bodies = chain(robot, q)
    J = frames[..., :3, 3]
    cg = []
    for i, link in enumerate(robot.links):
        if link.com is None:
            cg.append(J[:, i] + link.mu * (J[:, i + 1] - J[:, i]))
        else:
            cg.append(bodies[:, i, :3, :3] @ com_body[i] + bodies[:, i, :3, 3])
    return J, np.stack(cg, 1)


def _second_derivative(robot, q, qd, qdd, com_body):
    """d^2/dt^2 of the joint centres and C.G. points along q + qd t + qdd t^2/2 at t = 0."""
    J2 = C2 = 0.0
    for w, k in zip(_D2, range(-4, 5)):
        t = k * _STEP
        J, C = _points(robot, q + qd * t + 0.5 * qdd * t * t, com_body)
        J2, C2 = J2 + w * J, C2 + w * C
    return J2 / _STEP**2, C2 / _STEP**2


def euler_3_14(I6, w, a):
    """Eq. 3.14, component by component: the moment about the C.G. [N m] from the
    products-convention inertia [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] and the angular velocity w
    and acceleration a, all in the same (body) frame. Shapes (6,), (N, 3), (N, 3)."""
    Ixx, Iyy, Izz, Ixy, Iyz, Ixz = I6
    wx, wy, wz = w.T
    ax, ay, az = a.T
    Mx = Ixx * ax + wy * wz * (Izz - Iyy) + Ixy * (wz * wx - ay) - Ixz * (az + wy * wx) - Iyz * (wy**2 - wz**2)
    My = Iyy * ay + wz * wx * (Ixx - Izz) + Iyz * (wx * wy - az) - Ixy * (ax + wz * wy) - Ixz * (wz**2 - wx**2)
    Mz = Izz * az + wx * wy * (Iyy - Ixx) + Ixz * (wy * wz - ax) - Iyz * (ay + wx * wz) - Ixy * (wx**2 - wy**2)
    return np.stack([Mx, My, Mz], -1)


@dataclass
class ThesisResult:
    tau: np.ndarray      # (N, dof)
    forces: np.ndarray   # (N, n, 3): F_i on link i from link i-1, base frame
    moments: np.ndarray  # (N, n, 3): M_i about J_i


def thesis_dynamics(robot: Robot, q, qd, qdd, *, gravity=None, payload=None) -> ThesisResult:
    """The thesis formulation's joint wrenches and generalized forces, shapes (N, dof) in."""
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    g = robot.gravity if gravity is None else gravity
    mp = robot.payload if payload is None else payload
    gvec = np.array([0.0, 0.0, -g])
    n, N = robot.n, q.shape[0]
    com_body = [None if l.com is None else np.array(l.com, dtype=float) for l in robot.links]

    frames, bodies = chain(robot, q)
    J, C = _points(robot, q, com_body)
    A, Acg = _second_derivative(robot, q, qd, qdd, com_body)

    # eq. 3.10, 3.13 (relative C.G. accelerations) and eq. 3.15-3.20 (own joint rates)
    f = np.zeros((N, n, 3))
    Nm = np.zeros((N, n, 3))
    for i, (joint, link, x, xd, xdd) in enumerate(zip(robot.joints, robot.links, _split(robot, q),
                                                       _split(robot, qd), _split(robot, qdd))):
        a_rel = link.mu * (A[:, i + 1] - A[:, i]) if link.com is None else Acg[:, i] - A[:, i]
        f[:, i] = link.mass * (a_rel - gvec)
        w = np.zeros((N, 3))
        al = np.zeros((N, 3))
        if joint.type in (JointType.R, JointType.S):
            z = frames[:, i, :3, 2]
            w += z * xd[:, :1]
            al += z * xdd[:, :1]
        if joint.type is JointType.S:
            y = bodies[:, i, :3, 1]
            w += y * xd[:, 1:2]
            al += y * xdd[:, 1:2]
        Rb = bodies[:, i, :3, :3]
        wb = np.einsum("nji,nj->ni", Rb, w)
        ab = np.einsum("nji,nj->ni", Rb, al)
        Nm[:, i] = np.einsum("nij,nj->ni", Rb, euler_3_14(link.inertia, wb, ab))
    fL = mp * (A[:, n] - A[:, n - 1] - gvec)

    # eq. 3.21-3.22 from the end effector back
    F = np.zeros((N, n, 3))
    M = np.zeros((N, n, 3))
    F_next, M_next = fL, np.zeros((N, 3))
    for i in range(n - 1, -1, -1):
        F[:, i] = F_next + f[:, i]
        r, rp = C[:, i] - J[:, i], J[:, i + 1] - C[:, i]
        M[:, i] = Nm[:, i] + M_next + np.cross(r, F[:, i]) + np.cross(rp, F_next)
        F_next, M_next = F[:, i], M[:, i]

    # virtual work: the body frames' derivatives by complex step
    dof = q.shape[1]
    local_c = np.einsum("nkji,nkj->nki", bodies[..., :3, :3], C - bodies[..., :3, 3])   # C.G. in body frames
    local_L = np.einsum("nji,nj->ni", bodies[:, -1, :3, :3], J[:, n] - bodies[:, -1, :3, 3])
    tau = np.zeros((N, dof))
    for jv in range(dof):
        qc = q.astype(complex)
        qc[:, jv] += 1j * _CSTEP
        dB = chain(robot, qc)[1].imag / _CSTEP                                    # (N, n, 4, 4)
        dc = np.einsum("nkij,nkj->nki", dB[..., :3, :3], local_c) + dB[..., :3, 3]
        W = dB[..., :3, :3] @ np.swapaxes(bodies[..., :3, :3], -1, -2)             # skew(dw)
        dw = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], -1)
        dL = dB[:, -1, :3, :3] @ local_L[..., None]
        dL = dL[..., 0] + dB[:, -1, :3, 3]
        tau[:, jv] = np.sum(f * dc, (-1, -2)) + np.sum(Nm * dw, (-1, -2)) + np.sum(fL * dL, -1)
    return ThesisResult(tau=tau, forces=F, moments=M)
