"""Compiled kernels (numba) for batched kinematics and exact recursive dynamics.

The reference path of cbkit is numpy (``kinematics.py``: the thesis' derivative matrices;
``dynamics.py``). These kernels compute the same quantities state by state in compiled
loops: the product rule along the chain written on rotations and translations (frame
angular velocity and acceleration, origin velocity and acceleration), which is what the
derivative matrices hold (``Hd = [[w] R, v]``, ``Hdd = [([al] + [w]^2) R, a]``). The
constant part of every C-B factor comes packed per robot from :mod:`cbkit.chain` (its
``FLOAT_FIELDS`` is the layout :func:`_unpack` reads); only the joint's own rotation
``Rz(theta)`` / ``Ry(phi)`` and translation ``Tz(h)`` / ``(a sin phi, 0, a cos phi)`` are
formed here. The tests hold both paths equal to 1e-12.

The mass matrix is a composite-rigid-body algorithm adapted to the C-B S joint (see
:func:`_mass_matrix`); forward dynamics solves it by Cholesky against the bias forces of
the same pass.

Compiled code is cached on disk (``cache=True``), so only the first process ever pays the
compile time.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["fk_frames", "rnea", "rnea_one", "mass_matrix", "forward_dynamics", "end_effector_positions"]

R_, P_, S_, F_ = 0, 1, 2, 3  # cbkit.chain.JOINT_CODES
PARALLEL_MIN = 4096  # states from which the two-thread kernels pay off
WORK_PER_FRAME = 51  # cbkit.chain.WORK_PER_FRAME: frames 24, bodies 27


@nb.njit(cache=True, inline="always")
def _unpack(ints, floats):
    """The chain's named arrays, views into its two buffers, in the order of
    ``cbkit.chain.FLOAT_FIELDS`` (the tests hold the two equal)."""
    n = ints.shape[0] // 2
    jt, qoff = ints[:n], ints[n:]
    o = 0
    KR = floats[o:o + 9 * n].reshape((n, 3, 3))
    o += 9 * n
    Kt = floats[o:o + 3 * n].reshape((n, 3))
    o += 3 * n
    Rz0 = floats[o:o + 9 * n].reshape((n, 3, 3))
    o += 9 * n
    aS = floats[o:o + n]
    o += n
    com = floats[o:o + 3 * n].reshape((n, 3))
    o += 3 * n
    mass = floats[o:o + n]
    o += n
    Ib = floats[o:o + 9 * n].reshape((n, 3, 3))
    return jt, qoff, KR, Kt, Rz0, aS, com, mass, Ib


@nb.njit(cache=True, inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@nb.njit(cache=True, inline="always")
def _axpy(a, x, y):
    """a * x + y for 3-tuples."""
    return (a * x[0] + y[0], a * x[1] + y[1], a * x[2] + y[2])


@nb.njit(cache=True, inline="always")
def _vec(arr):
    return (arr[0], arr[1], arr[2])


@nb.njit(cache=True, inline="always")
def _store(arr, v):
    arr[0], arr[1], arr[2] = v[0], v[1], v[2]


@nb.njit(cache=True, inline="always")
def _matvec(R, x):
    return (R[0, 0] * x[0] + R[0, 1] * x[1] + R[0, 2] * x[2],
            R[1, 0] * x[0] + R[1, 1] * x[1] + R[1, 2] * x[2],
            R[2, 0] * x[0] + R[2, 1] * x[1] + R[2, 2] * x[2])


@nb.njit(cache=True, inline="always")
def _matTvec(R, x):
    return (R[0, 0] * x[0] + R[1, 0] * x[1] + R[2, 0] * x[2],
            R[0, 1] * x[0] + R[1, 1] * x[1] + R[2, 1] * x[2],
            R[0, 2] * x[0] + R[1, 2] * x[1] + R[2, 2] * x[2])


@nb.njit(cache=True, inline="always")
def _matmul(out, A, B):
    for r in range(3):
        for c in range(3):
            out[r, c] = A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c]


@nb.njit(cache=True)
def _chain(jt, KR, Kt, Rz0, aS, qoff, com, q, qd, qdd, Rf, pf, wf, vf, alf, af, Rb, wb, alb, pc, vc, ac, yv,
           with_com=True):
    """One state: frames 0..n (R, p, w, v, al, a), bodies 0..n-1 (R, w, al), centres of
    mass (p, v, a) unless ``with_com`` is False, and each S joint's body y axis."""
    n = jt.shape[0]
    for r in range(3):
        for c in range(3):
            Rf[0, r, c] = 1.0 if r == c else 0.0
        pf[0, r] = vf[0, r] = af[0, r] = wf[0, r] = alf[0, r] = 0.0
    for i in range(n):
        k = qoff[i]
        typ = jt[i]
        z = (Rf[i, 0, 2], Rf[i, 1, 2], Rf[i, 2, 2])
        w, al = _vec(wf[i]), _vec(alf[i])
        p, v, a = _vec(pf[i]), _vec(vf[i]), _vec(af[i])
        if typ == R_ or typ == S_:
            th, thd, thdd = q[k], qd[k], qdd[k]
            c, s = np.cos(th), np.sin(th)
            for r in range(3):  # R Rz(theta)
                x, y = Rf[i, r, 0], Rf[i, r, 1]
                Rb[i, r, 0] = c * x + s * y
                Rb[i, r, 1] = -s * x + c * y
                Rb[i, r, 2] = Rf[i, r, 2]
            w1 = _axpy(thd, z, w)
            al1 = _axpy(thdd, z, _axpy(1.0, _cross(w, (thd * z[0], thd * z[1], thd * z[2])), al))
            if typ == S_:
                ph, phd, phdd = q[k + 1], qd[k + 1], qdd[k + 1]
                y = (Rb[i, 0, 1], Rb[i, 1, 1], Rb[i, 2, 1])
                _store(yv[i], y)
                _matmul(Rf[i + 1], Rb[i], KR[i])  # the tip: R Rz(theta) Rx(alpha) Ry(beta)
                c2, s2 = np.cos(ph), np.sin(ph)
                for r in range(3):  # then Ry(phi) for the body
                    x0, x2 = Rb[i, r, 0], Rb[i, r, 2]
                    Rb[i, r, 0] = c2 * x0 - s2 * x2
                    Rb[i, r, 2] = s2 * x0 + c2 * x2
                wbv = _axpy(phd, y, w1)
                albv = _axpy(phdd, y, _axpy(1.0, _cross(w1, (phd * y[0], phd * y[1], phd * y[2])), al1))
                wtip, altip = w1, al1
                d = (aS[i] * Rb[i, 0, 2], aS[i] * Rb[i, 1, 2], aS[i] * Rb[i, 2, 2])
            else:
                wbv, albv = w1, al1
                wtip, altip = w1, al1
                _matmul(Rf[i + 1], Rb[i], KR[i])
                d = _matvec(Rb[i], Kt[i])
            pb, vb, ab = p, v, a
        elif typ == P_:
            h, hd, hdd = q[k], qd[k], qdd[k]
            _matmul(Rb[i], Rf[i], Rz0[i])
            wbv, albv = w, al
            wtip, altip = w, al
            dz = (h * z[0], h * z[1], h * z[2])
            pb = _axpy(1.0, dz, p)
            vb = _axpy(hd, z, _axpy(1.0, _cross(w, dz), v))
            wz = _cross(w, (hd * z[0], hd * z[1], hd * z[2]))
            ab = _axpy(hdd, z, _axpy(2.0, wz, _axpy(1.0, _cross(w, _cross(w, dz)), _axpy(1.0, _cross(al, dz), a))))
            _matmul(Rf[i + 1], Rb[i], KR[i])
            d = _matvec(Rb[i], Kt[i])
        else:  # F: the body frame is frame i
            for r in range(3):
                for cc in range(3):
                    Rb[i, r, cc] = Rf[i, r, cc]
            wbv, albv = w, al
            wtip, altip = w, al
            pb, vb, ab = p, v, a
            _matmul(Rf[i + 1], Rb[i], KR[i])
            d = _matvec(Rb[i], Kt[i])
        _store(wb[i], wbv)
        _store(alb[i], albv)
        if with_com:
            rc = _matvec(Rb[i], (com[i, 0], com[i, 1], com[i, 2]))
            _store(pc[i], _axpy(1.0, rc, pb))
            _store(vc[i], _axpy(1.0, _cross(wbv, rc), vb))
            _store(ac[i], _axpy(1.0, _cross(wbv, _cross(wbv, rc)), _axpy(1.0, _cross(albv, rc), ab)))
        _store(pf[i + 1], _axpy(1.0, d, pb))
        _store(vf[i + 1], _axpy(1.0, _cross(wbv, d), vb))
        _store(af[i + 1], _axpy(1.0, _cross(wbv, _cross(wbv, d)), _axpy(1.0, _cross(albv, d), ab)))
        _store(wf[i + 1], wtip)
        _store(alf[i + 1], altip)


@nb.njit(cache=True)
def _views(work, n):
    """The per-state arrays of one chain, views into ``work`` (WORK_PER_FRAME floats a
    frame): frames R, p, w, v, al, a (n+1); bodies R, w, al, centres of mass p, v, a, and
    each S joint's body y axis (n)."""
    if work.shape[0] < WORK_PER_FRAME * (n + 1):
        raise ValueError("cbkit._kernels: scratch buffer too small for the chain")
    m = n + 1
    Rf = work[:9 * m].reshape((m, 3, 3))
    o = 9 * m
    fr = work[o:o + 15 * m].reshape((5, m, 3))
    o += 15 * m
    Rb = work[o:o + 9 * n].reshape((n, 3, 3))
    o += 9 * n
    bo = work[o:o + 18 * n].reshape((6, n, 3))
    return Rf, fr[0], fr[1], fr[2], fr[3], fr[4], Rb, bo[0], bo[1], bo[2], bo[3], bo[4], bo[5]


@nb.njit(cache=True)
def _scratch(n):
    return _views(np.empty(WORK_PER_FRAME * (n + 1)), n)


@nb.njit(cache=True)
def _backward(jt, qoff, mass, Ib, g, mp, Rf, pf, af, Rb, wb, alb, pc, ac, yv, tau, F, M, keep):
    """The backward sweep of one state: joint wrenches about J_i (into F, M when ``keep``)
    and tau, from the end effector's payload to the base."""
    n = jt.shape[0]
    Fn = (mp * af[n, 0], mp * af[n, 1], mp * (af[n, 2] + g))
    Mn = (0.0, 0.0, 0.0)
    for i in range(n - 1, -1, -1):
        m = mass[i]
        f = (m * ac[i, 0], m * ac[i, 1], m * (ac[i, 2] + g))
        wl = _matTvec(Rb[i], _vec(wb[i]))  # body components
        al = _matTvec(Rb[i], _vec(alb[i]))
        Iw = _matvec(Ib[i], wl)
        nb_ = _axpy(1.0, _matvec(Ib[i], al), _cross(wl, Iw))
        nw = _matvec(Rb[i], nb_)
        Fi = _axpy(1.0, f, Fn)
        r1 = (pf[i + 1, 0] - pf[i, 0], pf[i + 1, 1] - pf[i, 1], pf[i + 1, 2] - pf[i, 2])
        rc = (pc[i, 0] - pf[i, 0], pc[i, 1] - pf[i, 1], pc[i, 2] - pf[i, 2])
        Mi = _axpy(1.0, nw, _axpy(1.0, _cross(rc, f), _axpy(1.0, _cross(r1, Fn), Mn)))
        if keep:
            _store(F[i], Fi)
            _store(M[i], Mi)
        typ = jt[i]
        k = qoff[i]
        z = (Rf[i, 0, 2], Rf[i, 1, 2], Rf[i, 2, 2])
        if typ == R_:
            tau[k] = Mi[0] * z[0] + Mi[1] * z[1] + Mi[2] * z[2]
        elif typ == P_:
            tau[k] = Fi[0] * z[0] + Fi[1] * z[1] + Fi[2] * z[2]
        elif typ == S_:
            tau[k] = Mi[0] * z[0] + Mi[1] * z[1] + Mi[2] * z[2]
            tau[k + 1] = ((Mi[0] - Mn[0]) * yv[i, 0] + (Mi[1] - Mn[1]) * yv[i, 1] + (Mi[2] - Mn[2]) * yv[i, 2])
        Fn, Mn = Fi, Mi


@nb.njit(cache=True)
def _fk_range(start, stop, ints, floats, q, qd, qdd, H, X, W, B):
    """States start..stop-1: frames into H (4x4) and X (origin velocity, acceleration on
    axis 2); when W and B have states, in the same pass the frames' angular velocity and
    acceleration into W and the bodies into B (w, al, centre of mass p, v, a in rows 0-4,
    the rotation in rows 6-8)."""
    jt, qoff, KR, Kt, Rz0, aS, com, mass, Ib = _unpack(ints, floats)
    n = jt.shape[0]
    keep = B.shape[0] > 0
    Rf, pf, wf, vf, alf, af, Rb, wb, alb, pc, vc, ac, yv = _scratch(n)  # contiguous (fast), copied out
    for s in range(start, stop):
        _chain(jt, KR, Kt, Rz0, aS, qoff, com, q[s], qd[s], qdd[s], Rf, pf, wf, vf, alf, af, Rb, wb, alb, pc, vc, ac,
               yv, keep)
        Hs, Xs = H[s], X[s]
        for i in range(n + 1):
            for r in range(3):
                Hs[i, r, 0], Hs[i, r, 1], Hs[i, r, 2], Hs[i, r, 3] = Rf[i, r, 0], Rf[i, r, 1], Rf[i, r, 2], pf[i, r]
                Xs[i, 0, r], Xs[i, 1, r] = vf[i, r], af[i, r]
            Hs[i, 3, 0] = Hs[i, 3, 1] = Hs[i, 3, 2] = 0.0
            Hs[i, 3, 3] = 1.0
        if keep:
            Ws, Bs = W[s], B[s]
            for i in range(n + 1):
                for r in range(3):
                    Ws[i, 0, r], Ws[i, 1, r] = wf[i, r], alf[i, r]
            for i in range(n):
                for r in range(3):
                    Bs[i, 0, r], Bs[i, 1, r], Bs[i, 2, r] = wb[i, r], alb[i, r], pc[i, r]
                    Bs[i, 3, r], Bs[i, 4, r] = vc[i, r], ac[i, r]
                    Bs[i, 6 + r, 0], Bs[i, 6 + r, 1], Bs[i, 6 + r, 2] = Rb[i, r, 0], Rb[i, r, 1], Rb[i, r, 2]


@nb.njit(cache=True, parallel=True)
def _fk_parallel(chunks, ints, floats, q, qd, qdd, H, X, W, B):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _fk_range(c * N // chunks, (c + 1) * N // chunks, ints, floats, q, qd, qdd, H, X, W, B)


@nb.njit(cache=True)
def _rnea_range(start, stop, ints, floats, g, mp, q, qd, qdd, tau, F, M):
    jt, qoff, KR, Kt, Rz0, aS, com, mass, Ib = _unpack(ints, floats)
    n = jt.shape[0]
    Rf, pf, wf, vf, alf, af, Rb, wb, alb, pc, vc, ac, yv = _scratch(n)
    keep = F.shape[0] > 0
    none = np.empty((0, 3))
    for s in range(start, stop):
        _chain(jt, KR, Kt, Rz0, aS, qoff, com, q[s], qd[s], qdd[s], Rf, pf, wf, vf, alf, af, Rb, wb, alb, pc, vc, ac, yv)
        _backward(jt, qoff, mass, Ib, g, mp, Rf, pf, af, Rb, wb, alb, pc, ac, yv, tau[s],
                  F[s] if keep else none, M[s] if keep else none, keep)


@nb.njit(cache=True, parallel=True)
def _rnea_parallel(chunks, ints, floats, g, mp, q, qd, qdd, tau, F, M):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _rnea_range(c * N // chunks, (c + 1) * N // chunks, ints, floats, g, mp, q, qd, qdd, tau, F, M)


@nb.njit(cache=True)
def rnea_one(ints, floats, work, g, mp, q, qd, qdd, tau, F, M):
    """One state of exact inverse dynamics into ``tau`` (dof,) and, when they have rows,
    the wrenches ``F``, ``M`` (n, 3); scratch in ``work``; False (and nothing written)
    when an entry of q, qd or qdd is not finite. Called straight from Python: the lean
    path, no allocation."""
    for k in range(q.shape[0]):
        if not (np.isfinite(q[k]) and np.isfinite(qd[k]) and np.isfinite(qdd[k])):
            return False
    jt, qoff, KR, Kt, Rz0, aS, com, mass, Ib = _unpack(ints, floats)
    n = jt.shape[0]
    Rf, pf, wf, vf, alf, af, Rb, wb, alb, pc, vc, ac, yv = _views(work, n)
    _chain(jt, KR, Kt, Rz0, aS, qoff, com, q, qd, qdd, Rf, pf, wf, vf, alf, af, Rb, wb, alb, pc, vc, ac, yv)
    _backward(jt, qoff, mass, Ib, g, mp, Rf, pf, af, Rb, wb, alb, pc, ac, yv, tau, F, M, F.shape[0] > 0)
    return True


@nb.njit(cache=True, inline="always")
def _apply(m, h, IO, w, v):
    """Momentum (angular about the base origin, linear) of a body or composite with mass
    m, first moment h = m c and rotational inertia IO about the base origin, moving with
    the twist (w, v), v the velocity of the point at the base origin."""
    L = _axpy(1.0, _matvec(IO, w), _cross(h, v))
    p = _axpy(m, v, _cross(w, h))
    return L, p


@nb.njit(cache=True, inline="always")
def _pair(w, v, L, p):
    """Power of a twist against a momentum: w . L + v . p."""
    return w[0] * L[0] + w[1] * L[1] + w[2] * L[2] + v[0] * p[0] + v[1] * p[1] + v[2] * p[2]


@nb.njit(cache=True)
def _link_inertia(i, mass, Ib, mp, pf, Rb, pc, I):
    """Link i about the base origin, base frame: its mass, first moment m c, and its
    rotational inertia ``R Ib R^T + m (|c|^2 E - c c^T)`` into I; the last link carries
    the payload, a point at J_{n+1}."""
    n = mass.shape[0]
    m = mass[i]
    c = pc[i]
    cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
    for r in range(3):
        for k in range(3):
            acc = 0.0
            for a in range(3):
                acc += Rb[i, r, a] * (Ib[i, a, 0] * Rb[i, k, 0] + Ib[i, a, 1] * Rb[i, k, 1] + Ib[i, a, 2] * Rb[i, k, 2])
            I[r, k] = acc + m * ((cc if r == k else 0.0) - c[r] * c[k])
    h = (m * c[0], m * c[1], m * c[2])
    if i == n - 1 and mp != 0.0:
        t = pf[n]
        tt = t[0] * t[0] + t[1] * t[1] + t[2] * t[2]
        for r in range(3):
            for k in range(3):
                I[r, k] += mp * ((tt if r == k else 0.0) - t[r] * t[k])
        h = _axpy(mp, _vec(t), h)
        m = m + mp
    return m, h


@nb.njit(cache=True)
def _mass_matrix(jt, qoff, mass, Ib, mp, Rf, pf, Rb, pc, yv, cm, ch, cI, Iown, D, f, diag, Mout):
    """The joint-space mass matrix of one state, a composite-rigid-body algorithm in
    base-frame components about the base origin.

    Composite i holds links i..n and the payload (a point on link n at J_{n+1}). A
    variable j of joint i moves composite i rigidly with the unit twist S_j (R and an S
    joint's theta: rotation about z_i through J_i; P: translation along z_i), so its
    momentum is f_j = Ic_i S_j. An S joint's phi is not a rigid motion of the subtree
    (eq. 2.10): it turns link i alone about its body y axis through J_i (twist T_a) and
    translates links i+1..n with y x (J_{i+1} - J_i) (twist T_b), so
    f_phi = I_i T_a + Ic_{i+1} T_b. For k < j every body that j moves is past joint k's
    own link or rigid with it, so M_kj = D_k . f_j with D_k the twist k gives those
    bodies (S_k, or T_b for a phi); the diagonal of a phi is T_a . I_i T_a + T_b . Ic_{i+1} T_b.
    """
    n = jt.shape[0]
    dof = Mout.shape[0]
    for i in range(n - 1, -1, -1):  # composites, from the tip
        m, h = _link_inertia(i, mass, Ib, mp, pf, Rb, pc, cI[i])
        cm[i] = m
        _store(ch[i], h)
        if i + 1 < n:
            cm[i] += cm[i + 1]
            for r in range(3):
                ch[i, r] += ch[i + 1, r]
                for k in range(3):
                    cI[i, r, k] += cI[i + 1, r, k]
    for i in range(n):
        typ = jt[i]
        if typ == F_:
            continue
        j = qoff[i]
        p = _vec(pf[i])
        z = (Rf[i, 0, 2], Rf[i, 1, 2], Rf[i, 2, 2])
        if typ == P_:
            w, v = (0.0, 0.0, 0.0), z
        else:
            w, v = z, _cross(p, z)
        L, mom = _apply(cm[i], _vec(ch[i]), cI[i], w, v)
        D[j, 0], D[j, 1], D[j, 2], D[j, 3], D[j, 4], D[j, 5] = w[0], w[1], w[2], v[0], v[1], v[2]
        f[j, 0], f[j, 1], f[j, 2], f[j, 3], f[j, 4], f[j, 5] = L[0], L[1], L[2], mom[0], mom[1], mom[2]
        diag[j] = _pair(w, v, L, mom)
        if typ == S_:
            j += 1
            y = _vec(yv[i])
            wa, va = y, _cross(p, y)
            d = (pf[i + 1, 0] - p[0], pf[i + 1, 1] - p[1], pf[i + 1, 2] - p[2])
            wt, vt = (0.0, 0.0, 0.0), _cross(y, d)
            m_own, h_own = _link_inertia(i, mass, Ib, mp, pf, Rb, pc, Iown)
            La, pa = _apply(m_own, h_own, Iown, wa, va)
            if i + 1 < n:
                Lb, pb = _apply(cm[i + 1], _vec(ch[i + 1]), cI[i + 1], wt, vt)
            else:
                Lb, pb = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
            D[j, 0], D[j, 1], D[j, 2], D[j, 3], D[j, 4], D[j, 5] = 0.0, 0.0, 0.0, vt[0], vt[1], vt[2]
            for r in range(3):
                f[j, r] = La[r] + Lb[r]
                f[j, 3 + r] = pa[r] + pb[r]
            diag[j] = _pair(wa, va, La, pa) + _pair(wt, vt, Lb, pb)
    for j in range(dof):
        Mout[j, j] = diag[j]
        for k in range(j):
            v = (D[k, 0] * f[j, 0] + D[k, 1] * f[j, 1] + D[k, 2] * f[j, 2]
                 + D[k, 3] * f[j, 3] + D[k, 4] * f[j, 4] + D[k, 5] * f[j, 5])
            Mout[k, j] = v
            Mout[j, k] = v


@nb.njit(cache=True)
def _cholesky_solve(A, b, x):
    """Solve A x = b for a symmetric positive definite A by Cholesky, in place in A
    (lower factor); False when a pivot is not positive (A singular or indefinite)."""
    m = A.shape[0]
    for j in range(m):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, m):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(m):  # L y = b
        s = b[i]
        for k in range(i):
            s -= A[i, k] * x[k]
        x[i] = s / A[i, i]
    for i in range(m - 1, -1, -1):  # L^T x = y
        s = x[i]
        for k in range(i + 1, m):
            s -= A[k, i] * x[k]
        x[i] = s / A[i, i]
    return True


@nb.njit(cache=True)
def _dynamics_range(start, stop, ints, floats, g, mp, q, qd, tau, Mout, qdd, ok):
    """States start..stop-1: the mass matrix into Mout (when it has states) and, when qdd
    has states, forward dynamics: the bias forces of the same pass, then M qdd = tau - b
    by Cholesky (ok[s] False where M is not positive definite)."""
    jt, qoff, KR, Kt, Rz0, aS, com, mass, Ib = _unpack(ints, floats)
    n = jt.shape[0]
    dof = q.shape[1]
    Rf, pf, wf, vf, alf, af, Rb, wb, alb, pc, vc, ac, yv = _scratch(n)
    cm, ch, cI, Iown = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((3, 3))
    D, f, diag = np.empty((dof, 6)), np.empty((dof, 6)), np.empty(dof)
    M, b, rhs = np.empty((dof, dof)), np.empty(dof), np.empty(dof)
    zero = np.zeros(dof)
    none = np.empty((0, 3))
    solve = qdd.shape[0] > 0
    for s in range(start, stop):
        _chain(jt, KR, Kt, Rz0, aS, qoff, com, q[s], qd[s] if solve else zero, zero, Rf, pf, wf, vf, alf, af, Rb,
               wb, alb, pc, vc, ac, yv)
        _mass_matrix(jt, qoff, mass, Ib, mp, Rf, pf, Rb, pc, yv, cm, ch, cI, Iown, D, f, diag,
                     M if solve else Mout[s])
        if solve:
            _backward(jt, qoff, mass, Ib, g, mp, Rf, pf, af, Rb, wb, alb, pc, ac, yv, b, none, none, False)
            for k in range(dof):
                rhs[k] = tau[s, k] - b[k]
            ok[s] = _cholesky_solve(M, rhs, qdd[s])


@nb.njit(cache=True, parallel=True)
def _dynamics_parallel(chunks, ints, floats, g, mp, q, qd, tau, Mout, qdd, ok):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _dynamics_range(c * N // chunks, (c + 1) * N // chunks, ints, floats, g, mp, q, qd, tau, Mout, qdd, ok)


@nb.njit(cache=True)
def _ee_range(start, stop, ints, floats, q, out):
    jt, qoff, KR, Kt, Rz0, aS, com, mass, Ib = _unpack(ints, floats)
    n = jt.shape[0]
    Rf, pf, wf, vf, alf, af, Rb, wb, alb, pc, vc, ac, yv = _scratch(n)
    zero = np.zeros(q.shape[1])
    for s in range(start, stop):
        _chain(jt, KR, Kt, Rz0, aS, qoff, com, q[s], zero, zero, Rf, pf, wf, vf, alf, af, Rb, wb, alb, pc, vc, ac,
               yv, False)
        out[s, 0], out[s, 1], out[s, 2] = pf[n, 0], pf[n, 1], pf[n, 2]


@nb.njit(cache=True, parallel=True)
def _ee_parallel(chunks, ints, floats, q, out):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _ee_range(c * N // chunks, (c + 1) * N // chunks, ints, floats, q, out)


_NO_STATES = np.empty((0, 0, 0, 0))
_NO_ROWS = np.empty((0, 0))
_NO_3D = np.empty((0, 0, 3))


def _run(serial, parallel, N, *args):
    """A kernel over N states: two threads from PARALLEL_MIN states on, else one."""
    if N >= PARALLEL_MIN:
        parallel(nb.get_num_threads(), *args)
    else:
        serial(0, N, *args)


def fk_frames(chain, q, qd, qdd, bodies: bool):
    """Frames of N states: H (N, n+1, 4, 4) and X (N, n+1, 2, 3), each frame origin's
    velocity and acceleration; with ``bodies``, in the same pass, W (N, n+1, 2, 3), each
    frame's angular velocity and acceleration, and B (N, n, 9, 3): each body's w, al,
    centre-of-mass p, v, a (rows 0-4) and rotation (rows 6-8).

    chain : cbkit.chain.Chain
    q, qd, qdd : ndarray, shape (N, dof), validated and C-contiguous.
    """
    n, N = chain.n, q.shape[0]
    H = np.empty((N, n + 1, 4, 4))
    X = np.empty((N, n + 1, 2, 3))
    W = np.empty((N, n + 1, 2, 3)) if bodies else _NO_STATES
    B = np.empty((N, n, 9, 3)) if bodies else _NO_STATES
    _run(_fk_range, _fk_parallel, N, chain.ints, chain.floats, q, qd, qdd, H, X, W, B)
    return (H, X, W, B) if bodies else (H, X)


def rnea(chain, gravity: float, payload: float, q, qd, qdd, wrenches: bool = True):
    """Exact recursive Newton-Euler of N states: tau (N, dof) and, with ``wrenches``,
    F and M (N, n, 3), base frame (else two empty arrays)."""
    N = q.shape[0]
    tau = np.empty((N, chain.dof))
    F = np.empty((N, chain.n, 3)) if wrenches else _NO_3D
    M = np.empty((N, chain.n, 3)) if wrenches else _NO_3D
    _run(_rnea_range, _rnea_parallel, N, chain.ints, chain.floats, float(gravity), float(payload), q, qd, qdd, tau,
         F, M)
    return tau, F, M


def mass_matrix(chain, payload: float, q):
    """Mass matrices (N, dof, dof) of N configurations (q (N, dof), C-contiguous)."""
    N, dof = q.shape
    out = np.empty((N, dof, dof))
    _run(_dynamics_range, _dynamics_parallel, N, chain.ints, chain.floats, 0.0, float(payload), q, q, q, out,
         _NO_ROWS, np.empty(0, dtype=np.bool_))
    return out


def forward_dynamics(chain, gravity: float, payload: float, q, qd, tau):
    """Joint accelerations (N, dof) of N states and a flag (N,) per state, False where
    the mass matrix is not positive definite (q, qd, tau (N, dof), C-contiguous)."""
    N, dof = q.shape
    qdd = np.empty((N, dof))
    ok = np.empty(N, dtype=np.bool_)
    _run(_dynamics_range, _dynamics_parallel, N, chain.ints, chain.floats, float(gravity), float(payload), q, qd, tau,
         _NO_3D, qdd, ok)
    return qdd, ok


def end_effector_positions(chain, q):
    """End-effector point (N, 3) of N configurations (q of shape (N, dof), C-contiguous)."""
    out = np.empty((q.shape[0], 3))
    _run(_ee_range, _ee_parallel, q.shape[0], chain.ints, chain.floats, q, out)
    return out
