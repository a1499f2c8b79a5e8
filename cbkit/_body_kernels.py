"""Compiled whole-body quantities (numba): the centre of mass, its Jacobian and the
centroidal momentum matrix, each state in one pass of its own; the mass matrix of one
state and of mimic robots in one call.

One compiled call does everything a state needs (no second kernel, no frames array
between two calls): the tree coordinates of mimic joints (``x = G q + b``), the C-B
frames (a pose-only forward pass written here, :func:`_poses`: the product of
``cbkit._kernels._poses_range``, with its sines and cosines), then, per state,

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
   (eq. 2.10): two twists on the link's own and its descendants' composites;

The centre of mass' Jacobian is the linear rows over the total mass. A robot with mimic
joints computes on the tree and projects the columns by ``G_v`` (``A = A_x G_v``) in the
kernel.

The mass matrix (:func:`mass_range`) is ``cbkit._kernels``' CRBA, with a mimic robot's
``x = G q + b`` and ``G_v^T M_x G_v`` in the kernel, one state one call. (A CRBA at G
from step 3's columns, ``M[a, b] = S_a . F_b``, was as fast on Talos and gave M to
1e-13, but lost digits with the robot carried 10^6 m by prismatic joints, from the
absolute positions: the CRBA of ``cbkit._kernels`` keeps them.)

What a kernel reads, per robot (:func:`body_arrays`): ``ints``, the chain's joint codes,
offsets, parents and velocity offsets (:class:`cbkit.chain.Chain`) then :data:`HEADER`
sizes; ``L``, the chain's link rows (:data:`cbkit.chain.FIELDS`) and each link's centre
of mass and inertia in its tip frame's axes (:func:`body_constants`), then the payload,
the whole mass and mimic joints' ``G | b | G_v``. One state is one call of
:func:`body_one` (it checks q itself); a batch runs :func:`body_range` over chunks of
states on threads, each chunk with its own scratch.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba as nb
import numpy as np

from ._kernels import TRIG_LIMIT, _crba_range, _lean_q, _sincos
from .chain import F_, KR, KT, LINK_ROWS, P_, R_, RZ0, S_, SCALARS, U_, X_

__all__ = ["body_arrays", "body_batch", "body_one", "body_range", "body_constants", "mass_batch", "mass_coupling",
           "mass_one", "mass_range"]

#: rows of a link's constants beyond the chain's (:func:`body_constants`): centre of mass U, inertia Ip
UC, UI, BODY_ROWS = LINK_ROWS, LINK_ROWS + 1, LINK_ROWS + 4
UK, UT = KR, KT  # after_motion's rotation and translation: the chain's own rows


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _trig(a):
    """(sin a, cos a): ``cbkit._kernels._sincos`` (branch-free, the batches' own), libm
    beyond its range."""
    if abs(a) < TRIG_LIMIT:
        return _sincos(a)
    return np.sin(a), np.cos(a)


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _poses(ints, L, x, H):
    """The C-B frames of tree coordinates x (nx,) into H (n+1, 4, 4), base frame [m]:
    each frame built in place from its parent's, a joint's body frame first in its tip
    frame's slot, which the tip then overwrites row by row (``cbkit._kernels._poses_range``'s
    product, with its sines and cosines)."""
    n = L.shape[0]
    for r in range(4):
        for c in range(4):
            H[0, r, c] = 1.0 if r == c else 0.0
    for i in range(n):
        typ, k, o, j = ints[i], ints[n + i], ints[2 * n + i] + 1, i + 1
        if typ == R_ or typ == S_:  # R Rz(theta)
            sg, c = _trig(x[k])
            for r in range(3):
                a, b = H[o, r, 0], H[o, r, 1]
                H[j, r, 0] = c * a + sg * b
                H[j, r, 1] = c * b - sg * a
                H[j, r, 2] = H[o, r, 2]
                H[j, r, 3] = H[o, r, 3]
        elif typ == U_:  # R Rz(theta) Rx(alpha), the origin moved the constant h along z
            sg, c = _trig(x[k])
            s2, c2 = _trig(x[k + 1])
            h = L[i, SCALARS, 2]
            for r in range(3):
                a, b, z = H[o, r, 0], H[o, r, 1], H[o, r, 2]
                y1 = c * b - sg * a
                H[j, r, 0] = c * a + sg * b
                H[j, r, 1] = c2 * y1 + s2 * z
                H[j, r, 2] = c2 * z - s2 * y1
                H[j, r, 3] = H[o, r, 3] + h * z
        elif typ == P_:  # R Rz(theta), the origin moved h along z
            h = x[k]
            for r in range(3):
                a, b, z = H[o, r, 0], H[o, r, 1], H[o, r, 2]
                for c in range(3):
                    H[j, r, c] = a * L[i, RZ0, c] + b * L[i, RZ0 + 1, c] + z * L[i, RZ0 + 2, c]
                H[j, r, 3] = H[o, r, 3] + h * z
        elif typ == X_:  # a free joint: (x, y, z, qx, qy, qz, qw), the quaternion normalized
            qx, qy, qz, qw = x[k + 3], x[k + 4], x[k + 5], x[k + 6]
            nn = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
            qx, qy, qz, qw = qx / nn, qy / nn, qz / nn, qw / nn
            H[j, 0, 0], H[j, 0, 1], H[j, 0, 2] = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)
            H[j, 1, 0], H[j, 1, 1], H[j, 1, 2] = 2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)
            H[j, 2, 0], H[j, 2, 1], H[j, 2, 2] = 2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)
            for r in range(3):
                H[j, r, 3] = x[k + r]
        else:  # F: the parent's frame
            for r in range(3):
                for c in range(4):
                    H[j, r, c] = H[o, r, c]
        # the tip: the body frame (an S joint's before Ry(phi)) times after_motion; its origin
        # the body's plus after_motion's offset, an S joint's a (sin phi, 0, cos phi) instead
        t0, t1, t2 = L[i, KT, 0], L[i, KT, 1], L[i, KT, 2]
        if typ == S_:
            a = L[i, SCALARS, 0]
            sp, cp = _trig(x[k + 1])
            t0, t1, t2 = a * sp, 0.0, a * cp
        for r in range(3):
            a, b, z = H[j, r, 0], H[j, r, 1], H[j, r, 2]
            for c in range(3):
                H[j, r, c] = a * L[i, KR, c] + b * L[i, KR + 1, c] + z * L[i, KR + 2, c]
            H[j, r, 3] += a * t0 + b * t1 + z * t2
        H[j, 3, 0] = H[j, 3, 1] = H[j, 3, 2] = 0.0
        H[j, 3, 3] = 1.0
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
def _state(ints, x, L, mp, total, Hs, Gv, rows, A, com, P, T, O, Y, Ax):
    """One state from its tree coordinates x and frames Hs (n+1, 4, 4): the centre of mass
    into com (3,); with ``rows`` 3 or 6, the columns into A (rows, nv): the centre of
    mass' Jacobian (3) or the centroidal momentum matrix (6). L: the constants
    (:func:`body_constants`); P (n, 3), T, O (n, 10), Y (n, 3), Ax (6, nv of the tree):
    scratch."""
    n = L.shape[0]
    six = rows == 6  # the inertias too
    # 1. each link's centre of mass: c = p_{i+1} + R_{i+1} U (an S joint's body: J_a + R_b com)
    g0 = g1 = g2 = 0.0
    for i in range(n):
        m = L[i, SCALARS, 1]
        j = i + 1
        if ints[i] == S_:
            o = ints[2 * n + i] + 1
            ph = x[ints[n + i] + 1]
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
    com[0], com[1], com[2] = g0, g1, g2
    if rows == 0:
        return
    # 2. own mass, first moment and inertia about G, then the subtrees' sums, leaves first
    e = 10 if six else 4
    for i in range(n):
        m = L[i, SCALARS, 1]
        if m == 0.0:
            for c in range(e):
                T[i, c] = 0.0
        else:
            j = i + 1
            if ints[i] == S_:
                ph = x[ints[n + i] + 1]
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
        if six:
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
    out = Ax if coupled else A
    scale = 1.0 / total if rows == 3 else 1.0
    for i in range(n):
        typ = ints[i]
        if typ == F_:
            continue
        k = ints[3 * n + i]
        o = ints[2 * n + i] + 1  # the joint's frame
        if typ == P_:
            z0, z1, z2 = Hs[o, 0, 2], Hs[o, 1, 2], Hs[o, 2, 2]
            _column(out, k, rows, scale, T, i, 0.0, 0.0, 0.0, z0, z1, z2, False)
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
        else:  # R, S, U: theta about z through J_a
            z0, z1, z2 = Hs[o, 0, 2], Hs[o, 1, 2], Hs[o, 2, 2]
            b0, b1, b2 = g0 - Hs[o, 0, 3], g1 - Hs[o, 1, 3], g2 - Hs[o, 2, 3]
            v0, v1, v2 = _cross(z0, z1, z2, b0, b1, b2)
            _column(out, k, rows, scale, T, i, z0, z1, z2, v0, v1, v2, False)
            if typ == U_:  # alpha: the subtree about the cross' x axis (Rz(theta) x) through J_a + h z
                sg, c = _trig(x[ints[n + i]])  # theta (k is alpha's velocity column less one)
                e0 = c * Hs[o, 0, 0] + sg * Hs[o, 0, 1]
                e1 = c * Hs[o, 1, 0] + sg * Hs[o, 1, 1]
                e2 = c * Hs[o, 2, 0] + sg * Hs[o, 2, 1]
                h = L[i, SCALARS, 2]
                v0, v1, v2 = _cross(e0, e1, e2, b0 - h * z0, b1 - h * z1, b2 - h * z2)
                _column(out, k + 1, rows, scale, T, i, e0, e1, e2, v0, v1, v2, False)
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
                A[r, c] = acc


#: entries of ``ints`` after the chain's 4 n: nq, the tree's coordinates nx and velocities,
#: whether mimic joints couple q, C's rows and columns, n
HEADER = 7


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _unpack(ints, L):
    """n, nq, the tree's nx and nv, coupled, the payload and whole mass [kg], the links'
    constants (n, BODY_ROWS, 3) and C (mimic joints' ``G | b | G_v``; (0, 0) without),
    from what :func:`body_arrays` packs."""
    n = (ints.shape[0] - HEADER) // 4
    h = 4 * n
    nq, nx, tnv, coupled, cr, cc = ints[h], ints[h + 1], ints[h + 2], ints[h + 3] != 0, ints[h + 4], ints[h + 5]
    C = L[n + 1:].reshape(-1)[:cr * cc].reshape((cr, cc))
    return n, nq, nx, tnv, coupled, L[n, 0, 0], L[n, 0, 1], L[:n], C


def _make_kernels(depends: str):
    """The kernels that compile in ``cbkit._kernels``' functions (``_sincos``, the CRBA):
    numba keys a cached kernel by its own file only, so each closes over a hash of that
    module's source (``depends``), which numba does put in the key: an edit there
    recompiles these too (as ``cbkit._ik_kernels``' kernels)."""

    @nb.njit(fastmath={"contract"}, cache=True)
    def body_range(start, stop, ints, L, rows, q, com, A):
        """States start..stop-1 of checked q (N, nq): centre of mass into com (N, 3) and,
        with ``rows`` 3 or 6 (:func:`_state`), the columns into A (N, rows, nv), with their
        own scratch (one buffer)."""
        _ = len(depends)  # noqa: F841
        n, nq, nx, tnv, coupled, mp, total, Ln, C = _unpack(ints, L)
        sizes = ((n + 1) * 16, 3 * n, 3 * n, 10 * n, 10 * n, 6 * tnv, nx)
        at = np.zeros(len(sizes) + 1, dtype=np.int64)
        for k in range(len(sizes)):
            at[k + 1] = at[k] + sizes[k]
        buf = np.empty(at[-1])
        H = buf[at[0]:at[1]].reshape((n + 1, 4, 4))
        P, Y = buf[at[1]:at[2]].reshape((n, 3)), buf[at[2]:at[3]].reshape((n, 3))
        T, O = buf[at[3]:at[4]].reshape((n, 10)), buf[at[4]:at[5]].reshape((n, 10))
        Ax, x = buf[at[5]:at[6]].reshape((6, tnv)), buf[at[6]:at[7]]
        Gv = C[:tnv if coupled else 0, nq + 1:]
        for s in range(start, stop):
            if coupled:  # the tree coordinates x = G q + b (a plain loop, each state's own)
                for r in range(nx):
                    acc = C[r, nq]
                    for c in range(nq):
                        acc += C[r, c] * q[s, c]
                    x[r] = acc
            else:
                for r in range(nx):
                    x[r] = q[s, r]
            _poses(ints, Ln, x, H)
            _state(ints, x, Ln, mp, total, H, Gv, rows, A[s], com[s], P, T, O, Y, Ax)

    @nb.njit(fastmath={"contract"}, cache=True, parallel=True)
    def body_parallel(chunks, ints, L, rows, q, com, A):
        N = q.shape[0]
        for c in nb.prange(chunks):
            body_range(c * N // chunks, (c + 1) * N // chunks, ints, L, rows, q, com, A)

    def body_one(ints, L, rows, q, com, A):
        """The lean single state: q (nq,) checked here (its length, every entry finite, a
        free root's quaternion within the lean rule of ``cbkit._kernels._lean_q``), then
        :func:`body_range` on it as a batch of one (the batch's numbers, bit for bit): com
        (3,), A (rows, nv). False, nothing written, for a state the checked path must
        name."""
        nq = ints[ints.shape[0] - HEADER]
        if not _lean_q(ints, q, nq):
            return False
        body_range(0, 1, ints, L, rows, q.reshape((1, nq)), com.reshape((1, 3)),
                   A.reshape((1, A.shape[0], A.shape[1])))
        return True

    @nb.njit(fastmath={"contract"}, cache=True)
    def mass_range(start, stop, ints, L, mp, C, q, M):
        """States start..stop-1 of checked q (N, nq): the mass matrix (N, nv, nv) into M by
        ``cbkit._kernels``' CRBA on the chain (ints, L); with mimic joints (C: ``G | b |
        G_v``, :func:`mass_coupling`; no rows without) on the tree coordinates ``x = G q +
        b``, then ``G_v^T M_x G_v``, in the kernel."""
        _ = len(depends)  # noqa: F841
        if C.shape[0] == 0:
            _crba_range(start, stop, ints, L, mp, q, M)
            return
        N, nq, nv = stop - start, q.shape[1], M.shape[1]
        nx = C.shape[0]  # the tree's coordinates; its velocities one fewer with a free root
        tnv = nx - 1 if ints[0] == X_ else nx
        X, Mx, W = np.empty((N, nx)), np.empty((N, tnv, tnv)), np.empty(tnv)
        for s in range(N):
            for r in range(nx):
                acc = C[r, nq]
                for c in range(nq):
                    acc += C[r, c] * q[start + s, c]
                X[s, r] = acc
        _crba_range(0, N, ints, L, mp, X, Mx)
        g = nq + 1  # G_v's first column in C
        for s in range(N):
            for c in range(nv):
                for a in range(tnv):  # column c of M_x G_v
                    acc = 0.0
                    for j in range(tnv):
                        acc += Mx[s, a, j] * C[j, g + c]
                    W[a] = acc
                for r in range(nv):
                    acc = 0.0
                    for a in range(tnv):
                        acc += C[a, g + r] * W[a]
                    M[start + s, r, c] = acc

    @nb.njit(fastmath={"contract"}, cache=True, parallel=True)
    def mass_parallel(chunks, ints, L, mp, C, q, M):
        N = q.shape[0]
        for c in nb.prange(chunks):
            mass_range(c * N // chunks, (c + 1) * N // chunks, ints, L, mp, C, q, M)

    def mass_one(ints, L, mp, C, q, M):
        """The lean single state of :func:`mass_range` (q checked as :func:`body_one`'s):
        M (nv, nv); False, nothing written, for a state the checked path must name."""
        nq = C.shape[1] - 1 - M.shape[0]
        if not _lean_q(ints, q, nq):
            return False
        mass_range(0, 1, ints, L, mp, C, q.reshape((1, nq)), M.reshape((1, M.shape[0], M.shape[1])))
        return True

    return body_range, body_parallel, body_one, mass_range, mass_parallel, mass_one


_DEPENDS = hashlib.sha256(Path(_sincos.py_func.__code__.co_filename).read_bytes()).hexdigest()  # cbkit/_kernels.py
body_range, _body_parallel, _body_one, mass_range, _mass_parallel, _mass_one = _make_kernels(_DEPENDS)

_INTS = nb.types.Array(nb.int64, 1, "C", readonly=True)
_CONST = nb.types.Array(nb.float64, 3, "C", readonly=True)
_COUPLING = nb.types.Array(nb.float64, 2, "C", readonly=True)
_QS = (nb.types.Array(nb.float64, 1, "C"), nb.types.Array(nb.float64, 1, "C", readonly=True))
_OUT1, _OUT2 = nb.types.Array(nb.float64, 1, "C"), nb.types.Array(nb.float64, 2, "C")
_ONE_SIGNATURES = {
    "body": [nb.boolean(_INTS, _CONST, nb.int64, Q, _OUT1, _OUT2) for Q in _QS],
    "mass": [nb.boolean(_INTS, _CONST, nb.float64, _COUPLING, Q, _OUT2) for Q in _QS],
}
_ONE: dict = {}


def _dispatcher(name: str, py_func):
    """The dispatcher of a lean single-state kernel for cbkit's own arrays and a float64 C
    vector q (writable or not; anything else is a TypeError at the call, and the caller
    takes its checked path), compiled (or loaded from the cache) on first use, not at
    import. Six arguments: each array an argument costs ~0.15 us to unbox."""
    if name not in _ONE:
        _ONE[name] = nb.njit(_ONE_SIGNATURES[name], fastmath={"contract"}, cache=True)(py_func)
    return _ONE[name]


def body_one():
    """The dispatcher of the whole-body quantities' lean single state (see :func:`_dispatcher`)."""
    return _dispatcher("body", _body_one)


def mass_one():
    """The dispatcher of the mass matrix's lean single state (see :func:`_dispatcher`)."""
    return _dispatcher("mass", _mass_one)


def _batch(range_kernel, parallel_kernel, N: int, threads: int, *args) -> None:
    if threads > 1 and N >= 2 * threads:
        before = nb.get_num_threads()
        if threads != before:
            nb.set_num_threads(threads)
        try:
            parallel_kernel(threads, *args)
        finally:
            if threads != before:
                nb.set_num_threads(before)
    else:
        range_kernel(0, N, *args)


def body_batch(ints, L, rows: int, q, com, A, threads: int = 1) -> None:
    """:func:`body_range` over N checked states q (N, nq), into com (N, 3) and A (N, rows,
    nv), on ``threads`` threads (chunks of the batch)."""
    _batch(body_range, _body_parallel, q.shape[0], threads, ints, L, rows, q, com, A)


def mass_batch(ints, L, mp: float, C, q, M, threads: int = 1) -> None:
    """:func:`mass_range` over N checked states q (N, nq), into M (N, nv, nv), on
    ``threads`` threads."""
    _batch(mass_range, _mass_parallel, q.shape[0], threads, ints, L, mp, C, q, M)


def body_constants(chain) -> np.ndarray:
    """Per link, the chain's rows (:data:`cbkit.chain.FIELDS`) then the centre of mass U
    (row UC) and the inertia Ip (rows UI..) in the tip frame's axes, (n, BODY_ROWS, 3)
    read-only. The body frame of link i is its tip frame times ``K^T`` (K: after_motion's
    rotation, KT its translation), so the centre of mass is ``p_{i+1} + R_{i+1} U`` with
    ``U = K^T (com - KT)`` and the inertia about it ``R_{i+1} Ip R_{i+1}^T`` with ``Ip =
    K^T I K``; an S joint's body is turned by Ry(phi) besides, its U and Ip the body's own
    (com and I, body axes)."""
    K = np.array(chain.field("tip_rotation"), dtype=float)
    KT_ = np.array(chain.field("tip_offset"), dtype=float)
    com, I = np.array(chain.field("com"), dtype=float), np.array(chain.field("inertia"), dtype=float)
    Kt = np.swapaxes(K, -1, -2)
    U = np.einsum("nij,nj->ni", Kt, com - KT_)
    Ip = Kt @ I @ K
    s = chain.joint_codes == S_
    U[s], Ip[s] = com[s], I[s]
    L = np.zeros((chain.n, BODY_ROWS, 3))
    L[:, :LINK_ROWS] = chain.links
    L[:, UC], L[:, UI:UI + 3] = U, Ip
    L.setflags(write=False)
    return L


def mass_coupling(nq: int, nv: int, nx: int, coupling=None, velocity_coupling=None) -> np.ndarray:
    """C of :func:`mass_range`, read-only: mimic joints' ``G | b | G_v`` side by side ((nx,
    nq), (nx,), (the tree's nv, nv) in nx rows), or no rows and the same columns (nq + 1 +
    nv: the lean state reads nq from them)."""
    C = np.zeros((0 if coupling is None else nx, nq + 1 + nv))
    if coupling is not None:
        G, b = (np.asarray(a, dtype=float) for a in coupling)
        Gv = np.asarray(velocity_coupling, dtype=float)
        C[:, :nq], C[:, nq], C[:Gv.shape[0], nq + 1:] = G, b, Gv
    C.setflags(write=False)
    return C


def body_arrays(chain, nq: int, nv: int, payload: float, total: float, coupling=None, velocity_coupling=None):
    """``(ints, L)`` of a chain (a robot's tree) for the kernels here, read-only: ``ints``
    the chain's then :data:`HEADER` entries (nq, nx, the tree's nv, coupled, C's shape,
    n); ``L`` (n + 1 + c, BODY_ROWS, 3): the links' constants (:func:`body_constants`), a
    block holding the payload and the whole mass [kg], then C, mimic joints' ``G | b |
    G_v`` side by side ((nx, nq), (nx,), (the tree's nv, nv); ``coupling`` (G, b) and
    ``velocity_coupling`` G_v, or None), flat: two arrays, so that a call unboxes few."""
    n, nx, tnv = chain.n, chain.dof, chain.nv
    if coupling is None:
        C = np.zeros((0, 0))
    else:
        G, b = (np.asarray(a, dtype=float) for a in coupling)
        C = np.zeros((max(nx, tnv), nq + 1 + nv))
        C[:nx, :nq], C[:nx, nq] = G, b
        C[:tnv, nq + 1:] = np.asarray(velocity_coupling, dtype=float)
    block = BODY_ROWS * 3
    L = np.zeros((n + 1 + -(-C.size // block), BODY_ROWS, 3))
    L[:n] = body_constants(chain)
    L[n, 0, 0], L[n, 0, 1] = payload, total
    L[n + 1:].reshape(-1)[:C.size] = C.reshape(-1)
    ints = np.concatenate([chain.ints, [nq, nx, tnv, int(coupling is not None), C.shape[0], C.shape[1], n]])
    ints = ints.astype(np.int64)
    assert ints.shape[0] == 4 * n + HEADER
    for a in (ints, L):
        a.setflags(write=False)
    return ints, L
