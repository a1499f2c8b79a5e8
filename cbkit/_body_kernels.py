"""Compiled whole-body quantities (numba): the centre of mass, its Jacobian and the
centroidal momentum matrix from one forward-kinematics pass.

These are post-passes over what :func:`cbkit._kernels.fk_frames` (with ``links``) writes:
the C-B frames H (N, n+1, 4, 4), their origins' rates X, the body frames Hb (N, n, 4, 4)
and the centres of mass C (N, n, 3, 3). No second forward recursion and no kinematics at
unit rates: per state,

1. the centre of mass G (links and the payload, a point mass at the tip of link n);
2. each link's own mass m, first moment h = m (c - G) and rotational inertia about G,
   ``I = R I_c R^T + m (|r|^2 E - r r^T)`` (r = c - G), and, from the leaves to the
   root, the composites of the subtree each joint moves (the link and every link after
   it: their sums);
3. each velocity's column from its motion subspace, as a rigid twist with angular part w
   and velocity vG at G: linear momentum ``m vG + w x h``, angular momentum about G
   ``I w + h x vG`` (the composite's). An R joint (and an S joint's theta) turns its
   subtree about z through J_a: ``(w, vG) = (z, z x (G - J_a))``; a P joint translates it
   along z, ``(0, z)``; a free joint translates it along its body axes e_c, then turns it
   about them through its origin; an S joint's phi turns its own link about the body y
   axis through J_a and only translates the links after it, by ``y x (J_{a+1} - J_a)``
   (eq. 2.10): two twists on the link's own and its descendants' composites.

The centre of mass' Jacobian is the linear rows over the total mass. A robot with mimic
joints computes on the tree and projects the columns by ``G_v`` (``A = A_x G_v``).

Each kernel reads ``ints`` (the chain's joint codes, offsets, parents and velocity
offsets, :class:`cbkit.chain.Chain`) and per-link masses and inertias (body axes, about
the centre of mass) given by the caller; the batch runs in chunks over threads, each
chunk with its own scratch.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .chain import F_, P_, R_, S_, X_

__all__ = ["com_rows", "com_rows_range", "body_constants", "NO_G"]

NO_G = np.empty((0, 0))  # what an uncoupled robot passes for G_v
NO_G.setflags(write=False)
#: rows of a link's constants (:func:`body_constants`)
UC, UI, UK, UT, MASS, BODY_ROWS = 0, 1, 4, 7, 8, 9


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _own(i, m, c0, c1, c2, R, g0, g1, g2, Ib, rows, T):
    """Link i's own mass, first moment about G and (rows 6) inertia about G into T[i]:
    mass m at c, inertia ``R Ib R^T`` about c (R (3, 3) and Ib given as 9-tuples)."""
    r0, r1, r2 = c0 - g0, c1 - g1, c2 - g2
    T[i, 0] = m
    T[i, 1], T[i, 2], T[i, 3] = m * r0, m * r1, m * r2
    if rows == 6:
        R00, R01, R02, R10, R11, R12, R20, R21, R22 = R
        I00, I01, I02, I10, I11, I12, I20, I21, I22 = Ib
        # M = R Ib, then M R^T: the six entries xx yy zz xy xz yz
        M00, M01, M02 = R00 * I00 + R01 * I10 + R02 * I20, R00 * I01 + R01 * I11 + R02 * I21, R00 * I02 + R01 * I12 + R02 * I22
        M10, M11, M12 = R10 * I00 + R11 * I10 + R12 * I20, R10 * I01 + R11 * I11 + R12 * I21, R10 * I02 + R11 * I12 + R12 * I22
        M20, M21, M22 = R20 * I00 + R21 * I10 + R22 * I20, R20 * I01 + R21 * I11 + R22 * I21, R20 * I02 + R21 * I12 + R22 * I22
        rr = r0 * r0 + r1 * r1 + r2 * r2
        T[i, 4] = M00 * R00 + M01 * R01 + M02 * R02 + m * (rr - r0 * r0)
        T[i, 5] = M10 * R10 + M11 * R11 + M12 * R12 + m * (rr - r1 * r1)
        T[i, 6] = M20 * R20 + M21 * R21 + M22 * R22 + m * (rr - r2 * r2)
        T[i, 7] = M00 * R10 + M01 * R11 + M02 * R12 - m * r0 * r1
        T[i, 8] = M00 * R20 + M01 * R21 + M02 * R22 - m * r0 * r2
        T[i, 9] = M10 * R20 + M11 * R21 + M12 * R22 - m * r1 * r2


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _column(out, k, rows, scale, P, i, w0, w1, w2, v0, v1, v2, add):
    """Momentum of composite P[i] moving by the twist (w, v at G) into column k of out:
    linear ``m v + w x h`` (times ``scale``), with 6 rows the angular ``I w + h x v``;
    added to what is there when ``add``."""
    m, h0, h1, h2 = P[i, 0], P[i, 1], P[i, 2], P[i, 3]
    c0, c1, c2 = _cross(w0, w1, w2, h0, h1, h2)
    l0, l1, l2 = scale * (m * v0 + c0), scale * (m * v1 + c1), scale * (m * v2 + c2)
    if add:
        out[0, k] += l0
        out[1, k] += l1
        out[2, k] += l2
    else:
        out[0, k], out[1, k], out[2, k] = l0, l1, l2
    if rows == 6:
        d0, d1, d2 = _cross(h0, h1, h2, v0, v1, v2)
        Ixx, Iyy, Izz, Ixy, Ixz, Iyz = P[i, 4], P[i, 5], P[i, 6], P[i, 7], P[i, 8], P[i, 9]
        a0 = Ixx * w0 + Ixy * w1 + Ixz * w2 + d0
        a1 = Ixy * w0 + Iyy * w1 + Iyz * w2 + d1
        a2 = Ixz * w0 + Iyz * w1 + Izz * w2 + d2
        if add:
            out[3, k] += a0
            out[4, k] += a1
            out[5, k] += a2
        else:
            out[3, k], out[4, k], out[5, k] = a0, a1, a2


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _row(Hs, j, r, L, i, phi, c, sn):
    x, y, z = Hs[j, r, 0], Hs[j, r, 1], Hs[j, r, 2]
    a0 = x * L[i, UK, 0] + y * L[i, UK, 1] + z * L[i, UK, 2]
    a1 = x * L[i, UK + 1, 0] + y * L[i, UK + 1, 1] + z * L[i, UK + 1, 2]
    a2 = x * L[i, UK + 2, 0] + y * L[i, UK + 2, 1] + z * L[i, UK + 2, 2]
    if phi:
        return c * a0 - sn * a2, a1, sn * a0 + c * a2
    return a0, a1, a2


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _rotation(Hs, j, L, i, phi, c, sn):
    """Link i's body axes from the pose of its tip frame j: ``H_j K_i^T`` (K_i: after_motion's
    rotation, rows UK.. of the constants L), turned by Ry(phi) when ``phi`` (an S joint's
    phi, cosine c and sine sn), as a 9-tuple (rows)."""
    a0, a1, a2 = _row(Hs, j, 0, L, i, phi, c, sn)
    b0, b1, b2 = _row(Hs, j, 1, L, i, phi, c, sn)
    d0, d1, d2 = _row(Hs, j, 2, L, i, phi, c, sn)
    return a0, a1, a2, b0, b1, b2, d0, d1, d2


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _state(s, ints, q, L, mp, total, H, Gv, rows, A, com, P, T, O, Y, Ax):
    """One state: the centre of mass into com[s] (3,); with ``rows`` 3 or 6, the columns
    into A[s] (rows, nv): the centre of mass' Jacobian (3) or the centroidal momentum
    matrix (6). L: the links' constants (:func:`body_constants`); P (n, 3), T, O (n, 10),
    Y (n, 3), Ax (6, nx): scratch."""
    n = L.shape[0]
    Hs = H[s]  # one view a state: a 3-index access costs less than a 4-index one
    # 1. each link's centre of mass: c = p_{i+1} + R_{i+1} U (an S joint's body: J_a + R_b com)
    g0 = g1 = g2 = 0.0
    for i in range(n):
        m = L[i, MASS, 0]
        j = i + 1
        if ints[i] == S_:
            o = ints[2 * n + i] + 1
            ph = q[s, ints[n + i] + 1]
            R = _rotation(Hs, j, L, i, True, np.cos(ph), np.sin(ph))
            Y[i, 0], Y[i, 1], Y[i, 2] = R[1], R[4], R[7]
            u0, u1, u2 = L[i, UC, 0], L[i, UC, 1], L[i, UC, 2]
            P[i, 0] = Hs[o, 0, 3] + R[0] * u0 + R[1] * u1 + R[2] * u2
            P[i, 1] = Hs[o, 1, 3] + R[3] * u0 + R[4] * u1 + R[5] * u2
            P[i, 2] = Hs[o, 2, 3] + R[6] * u0 + R[7] * u1 + R[8] * u2
        elif m == 0.0:  # a massless link (a URDF import's origin links): nothing to place
            continue
        else:
            for r in range(3):
                P[i, r] = Hs[j, r, 3] + Hs[j, r, 0] * L[i, UC, 0] + Hs[j, r, 1] * L[i, UC, 1] + Hs[j, r, 2] * L[i, UC, 2]
        g0 += m * P[i, 0]
        g1 += m * P[i, 1]
        g2 += m * P[i, 2]
    g0 = (g0 + mp * Hs[n, 0, 3]) / total
    g1 = (g1 + mp * Hs[n, 1, 3]) / total
    g2 = (g2 + mp * Hs[n, 2, 3]) / total
    com[s, 0], com[s, 1], com[s, 2] = g0, g1, g2
    if rows == 0:
        return
    # 2. own mass, first moment and inertia about G, then the subtrees' sums, leaves first
    e = 10 if rows == 6 else 4
    for i in range(n):
        m = L[i, MASS, 0]
        if m == 0.0:
            for c in range(e):
                T[i, c] = 0.0
        else:
            j = i + 1
            if ints[i] == S_:
                ph = q[s, ints[n + i] + 1]
                R = _rotation(Hs, j, L, i, True, np.cos(ph), np.sin(ph))
                Rt = R
            else:
                Rt = (Hs[j, 0, 0], Hs[j, 0, 1], Hs[j, 0, 2], Hs[j, 1, 0], Hs[j, 1, 1], Hs[j, 1, 2],
                      Hs[j, 2, 0], Hs[j, 2, 1], Hs[j, 2, 2])
            Ib = (L[i, UI, 0], L[i, UI, 1], L[i, UI, 2], L[i, UI + 1, 0], L[i, UI + 1, 1], L[i, UI + 1, 2],
                  L[i, UI + 2, 0], L[i, UI + 2, 1], L[i, UI + 2, 2])
            _own(i, m, P[i, 0], P[i, 1], P[i, 2], Rt, g0, g1, g2, Ib, rows, T)
    if mp != 0.0:  # the payload: a point mass at the tip of link n
        r0, r1, r2 = Hs[n, 0, 3] - g0, Hs[n, 1, 3] - g1, Hs[n, 2, 3] - g2
        i = n - 1
        T[i, 0] += mp
        T[i, 1] += mp * r0
        T[i, 2] += mp * r1
        T[i, 3] += mp * r2
        if rows == 6:
            rr = r0 * r0 + r1 * r1 + r2 * r2
            T[i, 4] += mp * (rr - r0 * r0)
            T[i, 5] += mp * (rr - r1 * r1)
            T[i, 6] += mp * (rr - r2 * r2)
            T[i, 7] -= mp * r0 * r1
            T[i, 8] -= mp * r0 * r2
            T[i, 9] -= mp * r1 * r2
    for i in range(n):
        if ints[i] == S_:  # its own link apart: phi turns it alone
            for c in range(e):
                O[i, c] = T[i, c]
    for i in range(n - 1, 0, -1):  # a parent comes before its children
        p = ints[2 * n + i]
        if p >= 0:
            for c in range(e):
                T[p, c] += T[i, c]
    # 3. the columns: each velocity's twist (w, v at G) on the composite it moves
    coupled = Gv.shape[0] > 0
    out = Ax if coupled else A[s]
    scale = 1.0 / total if rows == 3 else 1.0
    for i in range(n):
        typ = ints[i]
        if typ == F_:
            continue
        k = ints[3 * n + i]
        o = ints[2 * n + i] + 1  # the joint's frame
        if typ == P_:
            _column(out, k, rows, scale, T, i, 0.0, 0.0, 0.0, Hs[o, 0, 2], Hs[o, 1, 2], Hs[o, 2, 2], False)
        elif typ == X_:  # along the body axes, then about them through the body origin
            R = _rotation(Hs, i + 1, L, i, False, 1.0, 0.0)
            t0, t1, t2 = L[i, UT, 0], L[i, UT, 1], L[i, UT, 2]
            b0 = g0 - Hs[i + 1, 0, 3] + R[0] * t0 + R[1] * t1 + R[2] * t2
            b1 = g1 - Hs[i + 1, 1, 3] + R[3] * t0 + R[4] * t1 + R[5] * t2
            b2 = g2 - Hs[i + 1, 2, 3] + R[6] * t0 + R[7] * t1 + R[8] * t2
            for c in range(3):
                e0, e1, e2 = R[c], R[3 + c], R[6 + c]
                _column(out, k + c, rows, scale, T, i, 0.0, 0.0, 0.0, e0, e1, e2, False)
                v0, v1, v2 = _cross(e0, e1, e2, b0, b1, b2)
                _column(out, k + 3 + c, rows, scale, T, i, e0, e1, e2, v0, v1, v2, False)
        else:  # R, S: theta about z through J_a
            z0, z1, z2 = Hs[o, 0, 2], Hs[o, 1, 2], Hs[o, 2, 2]
            b0, b1, b2 = g0 - Hs[o, 0, 3], g1 - Hs[o, 1, 3], g2 - Hs[o, 2, 3]
            v0, v1, v2 = _cross(z0, z1, z2, b0, b1, b2)
            _column(out, k, rows, scale, T, i, z0, z1, z2, v0, v1, v2, False)
            if typ == S_:  # phi: its own link about the body y axis through J_a, the links after it translated
                y0, y1, y2 = Y[i, 0], Y[i, 1], Y[i, 2]
                v0, v1, v2 = _cross(y0, y1, y2, b0, b1, b2)
                _column(out, k + 1, rows, scale, O, i, y0, y1, y2, v0, v1, v2, False)
                for c in range(e):  # the links after it: the subtree less its own link
                    O[i, c] = T[i, c] - O[i, c]
                d0, d1, d2 = Hs[i + 1, 0, 3] - Hs[o, 0, 3], Hs[i + 1, 1, 3] - Hs[o, 1, 3], \
                    Hs[i + 1, 2, 3] - Hs[o, 2, 3]
                v0, v1, v2 = _cross(y0, y1, y2, d0, d1, d2)
                _column(out, k + 1, rows, scale, O, i, 0.0, 0.0, 0.0, v0, v1, v2, True)
    if coupled:
        for r in range(rows):
            for c in range(Gv.shape[1]):
                acc = 0.0
                for j in range(Gv.shape[0]):
                    acc += Ax[r, j] * Gv[j, c]
                A[s, r, c] = acc


@nb.njit(fastmath={"contract"}, cache=True)
def com_rows_range(start, stop, ints, q, L, mp, total, H, Gv, rows, A, com):
    """States start..stop-1 (:func:`_state`), with their own scratch. ``rows`` 0: the
    centre of mass alone (A unread). False, with nothing written, when some entry of those
    states' q is not finite (the lean single state's check; the batch's are checked
    before)."""
    n = L.shape[0]
    for s in range(start, stop):
        for k in range(q.shape[1]):
            if not np.isfinite(q[s, k]):
                return False
    P, Y = np.empty((n, 3)), np.empty((n, 3))
    T, O = np.empty((n, 10)), np.empty((n, 10))
    Ax = np.empty((6, Gv.shape[0]))
    for s in range(start, stop):
        _state(s, ints, q, L, mp, total, H, Gv, rows, A, com, P, T, O, Y, Ax)
    return True


@nb.njit(fastmath={"contract"}, cache=True, parallel=True)
def _rows_parallel(chunks, ints, q, L, mp, total, H, Gv, rows, A, com):
    N = H.shape[0]
    for c in nb.prange(chunks):
        com_rows_range(c * N // chunks, (c + 1) * N // chunks, ints, q, L, mp, total, H, Gv, rows, A, com)


def com_rows(ints, q, L, mp: float, total: float, H, Gv, rows: int, A, com, threads: int = 1) -> None:
    """The centre of mass (into com (N, 3)) and, with ``rows`` 3 or 6, the centre of
    mass' Jacobian or the centroidal momentum matrix (into A (N, rows, nv)) of N checked
    states q (N, nx) from their frames H (N, n+1, 4, 4) (``fk_frames`` without rates), on
    ``threads`` threads (chunks of the batch); L: the links' constants
    (:func:`body_constants`), mp the payload, total the whole mass [kg], Gv the velocity
    coupling of mimic joints (:data:`NO_G` without)."""
    N = H.shape[0]
    if threads > 1 and N >= 2 * threads:
        before = nb.get_num_threads()
        if threads != before:
            nb.set_num_threads(threads)
        try:
            _rows_parallel(threads, ints, q, L, mp, total, H, Gv, rows, A, com)
        finally:
            if threads != before:
                nb.set_num_threads(before)
    else:
        com_rows_range(0, N, ints, q, L, mp, total, H, Gv, rows, A, com)


@nb.njit(fastmath={"contract"}, cache=True)
def tree_coordinates(G, b, q, x):
    """``x = G q + b`` for each state (q (N, nq), x (N, nx)): mimic joints' tree
    coordinates (a plain loop: numpy's matmul calls a threaded BLAS, whose start-up costs
    more than these products)."""
    for s in range(q.shape[0]):
        for r in range(G.shape[0]):
            acc = b[r]
            for c in range(G.shape[1]):
                acc += G[r, c] * q[s, c]
            x[s, r] = acc


def body_constants(chain) -> np.ndarray:
    """Per link, what :func:`com_rows` reads besides the frames, (n, 9, 3) read-only: row
    UC the centre of mass U, rows UI.. the inertia Ip, rows UK.. and UT after_motion's
    rotation K and translation KT, row MASS (mass, 0, 0). The body frame of link i is its
    tip frame times ``K^T``, so the centre of mass is ``p_{i+1} + R_{i+1} U`` with ``U =
    K^T (com - KT)`` and the inertia about it ``R_{i+1} Ip R_{i+1}^T`` with ``Ip = K^T I
    K``; an S joint's body is turned by Ry(phi) besides, its U and Ip the body's own (com
    and I, body axes)."""
    mass = np.array(chain.field("mass"), dtype=float)
    K = np.array(chain.field("tip_rotation"), dtype=float)
    KT = np.array(chain.field("tip_offset"), dtype=float)
    com, I = np.array(chain.field("com"), dtype=float), np.array(chain.field("inertia"), dtype=float)
    Kt = np.swapaxes(K, -1, -2)
    U = np.einsum("nij,nj->ni", Kt, com - KT)
    Ip = Kt @ I @ K
    s = chain.joint_codes == S_
    U[s], Ip[s] = com[s], I[s]
    L = np.zeros((chain.n, BODY_ROWS, 3))
    L[:, UC], L[:, UI:UI + 3], L[:, UK:UK + 3], L[:, UT], L[:, MASS, 0] = U, Ip, K, KT, mass
    L.setflags(write=False)
    return L
