"""Compiled kernels (numba) for batched kinematics and exact recursive dynamics.

The reference path of cbkit is numpy (``kinematics.py``: the thesis' derivative matrices;
``dynamics.py``). These kernels compute the same quantities state by state in compiled
loops: the product rule along the chain written on rotations and translations (frame
angular velocity and acceleration, origin velocity and acceleration), which is what the
derivative matrices hold (``Hd = [[w] R, v]``, ``Hdd = [([al] + [w]^2) R, a]``). The
constant part of every C-B factor comes from :func:`cbkit.notation.shape_matrix` through
:func:`pack`; only the joint's own rotation ``Rz(theta)`` / ``Ry(phi)`` and translation
``Tz(h)`` / ``(a sin phi, 0, a cos phi)`` are formed here. The tests hold both paths
equal to 1e-12.

Compiled code is cached on disk (``cache=True``), so only the first process ever pays the
compile time.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["pack", "fk_frames", "fk_bodies", "rnea", "end_effector_positions"]

R_, P_, S_, F_ = 0, 1, 2, 3
PARALLEL_MIN = 4096  # states from which the two-thread kernels pay off


def pack(robot) -> tuple:
    """The robot as flat arrays for the kernels (see the module docstring)."""
    from .kinematics import com_in_body
    from .model import JointType
    from .notation import after_motion, shape_matrix

    n = robot.n
    code = {JointType.R: R_, JointType.P: P_, JointType.S: S_, JointType.F: F_}
    jt = np.array([code[j.type] for j in robot.joints], dtype=np.int64)
    K = np.array([after_motion(j) for j in robot.joints])  # (n, 4, 4)
    Rz0 = np.array([shape_matrix(j.theta, 0.0, 0.0, 0.0, 0.0)[:3, :3] for j in robot.joints])  # P joints' constant Rz
    a = np.array([j.a for j in robot.joints])
    qoff = np.array(robot.offsets, dtype=np.int64)
    com = com_in_body(robot).reshape(n, 3)
    mass = np.array([l.mass for l in robot.links], dtype=float)
    Ib = np.array([l.inertia_matrix for l in robot.links]).reshape(n, 3, 3)
    ints = np.concatenate([jt, qoff])
    floats = np.concatenate([K[:, :3, :3].ravel(), K[:, :3, 3].ravel(), Rz0.ravel(), a, com.ravel(), mass, Ib.ravel()])
    return ints, floats, com


@nb.njit(cache=True, inline="always")
def _unpack(ints, floats):
    """The packed model's arrays (views into the two buffers)."""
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
def _scratch(n):
    """Contiguous per-state arrays of one chain: frames R, p, w, v, al, a; bodies R, w,
    al; centres of mass p, v, a; S joints' y axes."""
    return (np.empty((n + 1, 3, 3)), np.empty((n + 1, 3)), np.empty((n + 1, 3)), np.empty((n + 1, 3)),
            np.empty((n + 1, 3)), np.empty((n + 1, 3)), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)),
            np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)))


@nb.njit(cache=True)
def _fk_range(start, stop, ints, floats, q, qd, qdd, H, X, W, B):
    """States start..stop-1: frames into H (4x4) and X (origin velocity, acceleration on
    axis 2); when W and B have states, the frames' angular velocity and acceleration into
    W and the bodies into B (w, al, centre of mass p, v, a in rows 0-4, the rotation in
    rows 6-8), else into scratch."""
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
    for s in range(start, stop):
        _chain(jt, KR, Kt, Rz0, aS, qoff, com, q[s], qd[s], qdd[s], Rf, pf, wf, vf, alf, af, Rb, wb, alb, pc, vc, ac, yv)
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
            _store(F[s, i], Fi)
            _store(M[s, i], Mi)
            typ = jt[i]
            k = qoff[i]
            z = (Rf[i, 0, 2], Rf[i, 1, 2], Rf[i, 2, 2])
            if typ == R_:
                tau[s, k] = Mi[0] * z[0] + Mi[1] * z[1] + Mi[2] * z[2]
            elif typ == P_:
                tau[s, k] = Fi[0] * z[0] + Fi[1] * z[1] + Fi[2] * z[2]
            elif typ == S_:
                tau[s, k] = Mi[0] * z[0] + Mi[1] * z[1] + Mi[2] * z[2]
                tau[s, k + 1] = ((Mi[0] - Mn[0]) * yv[i, 0] + (Mi[1] - Mn[1]) * yv[i, 1] + (Mi[2] - Mn[2]) * yv[i, 2])
            Fn, Mn = Fi, Mi


@nb.njit(cache=True, parallel=True)
def _rnea_parallel(chunks, ints, floats, g, mp, q, qd, qdd, tau, F, M):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _rnea_range(c * N // chunks, (c + 1) * N // chunks, ints, floats, g, mp, q, qd, qdd, tau, F, M)


_NO_BODIES = np.empty((0, 0, 9, 3))
_NO_RATES = np.empty((0, 0, 2, 3))


def fk_frames(packed, q, qd, qdd, bodies: bool):
    """Frames of N states: H (N, n+1, 4, 4) and X (N, n+1, 2, 3), each frame origin's
    velocity and acceleration; with ``bodies`` also W (N, n+1, 2, 3), each frame's angular
    velocity and acceleration, and B (N, n, 9, 3): each body's w, al, centre-of-mass p, v,
    a (rows 0-4) and rotation (rows 6-8).

    q, qd, qdd : ndarray, shape (N, dof), validated and C-contiguous.
    """
    ints, floats, _ = packed
    n = ints.shape[0] // 2
    N = q.shape[0]
    H = np.empty((N, n + 1, 4, 4))
    X = np.empty((N, n + 1, 2, 3))
    W = np.empty((N, n + 1, 2, 3)) if bodies else _NO_RATES
    B = np.empty((N, n, 9, 3)) if bodies else _NO_BODIES
    if N >= PARALLEL_MIN:
        _fk_parallel(nb.get_num_threads(), ints, floats, q, qd, qdd, H, X, W, B)
    else:
        _fk_range(0, N, ints, floats, q, qd, qdd, H, X, W, B)
    if not bodies:
        return H, X
    return H, X, W, B


def fk_bodies(packed, q, qd, qdd):
    """Frames' angular velocity and acceleration (N, n+1, 3), bodies' R (N, n, 3, 3), w,
    al, and centres of mass' p, v, a (N, n, 3) of N states."""
    _, _, W, B = fk_frames(packed, q, qd, qdd, True)
    return W[:, :, 0], W[:, :, 1], B[:, :, 6:9], B[:, :, 0], B[:, :, 1], B[:, :, 2], B[:, :, 3], B[:, :, 4]


def rnea(packed, gravity: float, payload: float, q, qd, qdd):
    """Exact recursive Newton-Euler: tau (N, dof), F and M (N, n, 3), base frame."""
    ints, floats, _ = packed
    n = ints.shape[0] // 2
    N, dof = q.shape
    tau = np.zeros((N, dof))
    F = np.empty((N, n, 3))
    M = np.empty((N, n, 3))
    args = (ints, floats, float(gravity), float(payload), q, qd, qdd, tau, F, M)
    if N >= PARALLEL_MIN:
        _rnea_parallel(nb.get_num_threads(), *args)
    else:
        _rnea_range(0, N, *args)
    return tau, F, M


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


def end_effector_positions(packed, q):
    """End-effector point (N, 3) of N configurations (q of shape (N, dof), C-contiguous)."""
    ints, floats, _ = packed
    out = np.empty((q.shape[0], 3))
    if q.shape[0] >= PARALLEL_MIN:
        _ee_parallel(nb.get_num_threads(), ints, floats, q, out)
    else:
        _ee_range(0, q.shape[0], ints, floats, q, out)
    return out
