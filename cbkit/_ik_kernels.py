"""Compiled inverse kinematics (numba): the damped least-squares / Levenberg-Marquardt
solver of :func:`cbkit.ik.inverse_kinematics`, one target at a time in compiled code,
targets in parallel (``prange`` over chunks of targets, numba's thread count).

The algorithm is the numpy path's, step for step (see :mod:`cbkit.ik`): the step
``dq = J^T (J J^T + lambda I)^-1 e`` (Cholesky of the rows x rows matrix), clipped into
the limits, kept if the squared error falls (lambda / 3, at least 1e-12) else lambda * 4;
a seed whose lambda passes 1e6, or whose squared error has not halved in 10 iterations,
restarts from a random point within the limits, its best kept. What differs: a target's
seeds run one after the other (the first to converge ends the target) instead of side by
side, and the random points come from a counter-based generator (splitmix64) keyed by
the seed and the target's index, so a result does not depend on the thread count.

The pose of the frame and its geometric Jacobian come from the frames of
``cbkit._kernels._chain`` (rotations and origins only): for joint a on the path from the
frame's link to the base, with z and J_a the axis and origin of its frame, an R joint (or
an S joint's theta) gives the column ``(z x (p - J_a), z)``, a P joint ``(z, 0)``; an S
joint's phi turns its own link about the body y axis through J_a (``(y x (p - J_a), y)``
for a frame fixed on that link) and only translates the frames after it
(``(y x (J_{a+1} - J_a), 0)``, eq. 2.10). A robot with mimic joints computes on the tree
coordinates ``x = G q + b``, its Jacobian ``J_x G``.

Caching: numba keys a cached kernel by its own file only, not by the functions it
inlines from ``cbkit._kernels``; the kernel here closes over a hash of that module's
source, which numba does put in the key, so an edit there recompiles this one too.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba as nb
import numpy as np

from ._kernels import (PB, PF, RB, RF, S_, P_, R_, F_, U_, X_, WORK_ROWS, YV, _chain, _cross, _get, _lean_q, _run,
                       thread_count)

__all__ = ["solve"]

_DEPENDS = hashlib.sha256(Path(_chain.py_func.__code__.co_filename).read_bytes()).hexdigest()  # cbkit/_kernels.py


@nb.njit(cache=True, inline="always")
def _uniform(state):
    """The next double in [0, 1) of the splitmix64 generator in state[0] (uint64)."""
    s = state[0] + np.uint64(0x9E3779B97F4A7C15)
    state[0] = s
    z = (s ^ (s >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return np.float64(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@nb.njit(cache=True, inline="always")
def _rotvec(R, out, o):
    """Rotation vector of the 3x3 rotation R into out[o:o+3]; accurate at 0 and at pi."""
    vx, vy, vz = 0.5 * (R[2, 1] - R[1, 2]), 0.5 * (R[0, 2] - R[2, 0]), 0.5 * (R[1, 0] - R[0, 1])
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    s = np.sqrt(vx * vx + vy * vy + vz * vz)
    th = np.arctan2(s, c)
    if c > -0.5:  # theta < 2 pi / 3: from the skew part
        f = th / s if s > 1e-12 else 1.0 + s * s / 6.0
        out[o], out[o + 1], out[o + 2] = f * vx, f * vy, f * vz
        return
    # near pi: the axis from the symmetric part (R + R^T) / 2 = c I + (1 - c) u u^T
    k = 0
    if R[1, 1] > R[k, k]:
        k = 1
    if R[2, 2] > R[k, k]:
        k = 2
    d = 1.0 - c
    u = np.empty(3)
    u[k] = np.sqrt(max(0.0, (R[k, k] - c) / d))
    for j in range(3):
        if j != k:
            u[j] = 0.5 * (R[j, k] + R[k, j]) / (d * u[k])
    if u[0] * vx + u[1] * vy + u[2] * vz < 0.0:  # the sign from sin(theta) u
        u[0], u[1], u[2] = -u[0], -u[1], -u[2]
    n = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    out[o], out[o + 1], out[o + 2] = th * u[0] / n, th * u[1] / n, th * u[2] / n


@nb.njit  # not cached on its own: see below
def _pose(ints, L, G, b, coupled, fcb, flink, fpose, q, x, W, Hf, path=None):
    """Frames of q into W (x = G q + b when ``coupled``), the target frame's pose into
    Hf (3, 4): rotation, then origin in column 3. Not inlined: the chain is inlined here
    once, and LLVM inlines this into the solver. Not cached by itself: it inlines
    ``cbkit._kernels._chain``, and numba would key its cache by this file alone, so an
    edit of ``_kernels`` would leave a stale chain here (the solver's kernels, which
    compile it in and carry ``_kernels``' hash in their key, are cached). ``path``: the
    frame's links from the base (the one-frame kernels compute those alone), or None."""
    src = q
    if coupled:
        for r in range(x.shape[0]):
            acc = b[r]
            for c in range(q.shape[0]):
                acc += G[r, c] * q[c]
            x[r] = acc
        src = x
    _chain(ints, L, src, src, src, W, False, False, True, True, None, 0, path)
    if fcb >= 0:
        for r in range(3):
            for c in range(3):
                Hf[r, c] = W[fcb, RF + r, c]
            Hf[r, 3] = W[fcb, PF, r]
    elif flink < 0:
        for r in range(3):
            for c in range(4):
                Hf[r, c] = fpose[r, c]
    else:
        for r in range(3):
            for c in range(4):
                acc = W[flink, PB, r] if c == 3 else 0.0
                for k in range(3):
                    acc += W[flink, RB + r, k] * fpose[k, c]
                Hf[r, c] = acc


@nb.njit(cache=True, inline="always")
def _jacobian(ints, G, coupled, fcb, flink, W, Hf, Jx, J):
    """Geometric Jacobian (6, dof) of the frame in Hf (its origin; base axes) into J,
    through the tree's columns Jx (6, nx) when ``coupled``."""
    n = ints.shape[0] // 4
    jt, par, voff = ints[:n], ints[2 * n:3 * n], ints[3 * n:]
    out = Jx if coupled else J
    for r in range(6):
        for c in range(out.shape[1]):
            out[r, c] = 0.0
    lk = fcb - 1 if fcb >= 0 else flink  # the link the frame is on (-1: the base)
    on_body = fcb < 0  # fixed to the link's body frame (an S joint's phi turns it) or its tip
    p = (Hf[0, 3], Hf[1, 3], Hf[2, 3])
    a = lk
    while a >= 0:
        typ = jt[a]
        if typ != F_:
            o = par[a] + 1
            z = (W[o, RF, 2], W[o, RF + 1, 2], W[o, RF + 2, 2])
            pj = _get(W, o, PF)
            k = voff[a]
            if typ == P_:
                out[0, k], out[1, k], out[2, k] = z[0], z[1], z[2]
            elif typ == X_:  # a free joint, its rates in its body's axes: along them, then about them through its origin
                d = (p[0] - W[a, PB, 0], p[1] - W[a, PB, 1], p[2] - W[a, PB, 2])
                for c in range(3):
                    e = (W[a, RB, c], W[a, RB + 1, c], W[a, RB + 2, c])
                    v = _cross(e, d)
                    out[0, k + c], out[1, k + c], out[2, k + c] = e[0], e[1], e[2]
                    out[0, k + 3 + c], out[1, k + 3 + c], out[2, k + 3 + c] = v[0], v[1], v[2]
                    out[3, k + 3 + c], out[4, k + 3 + c], out[5, k + 3 + c] = e[0], e[1], e[2]
            elif typ == U_:  # theta about z through J_i, alpha about the body's x through its origin (the cross)
                d = (p[0] - pj[0], p[1] - pj[1], p[2] - pj[2])
                v = _cross(z, d)
                out[0, k], out[1, k], out[2, k] = v[0], v[1], v[2]
                out[3, k], out[4, k], out[5, k] = z[0], z[1], z[2]
                e = (W[a, RB, 0], W[a, RB + 1, 0], W[a, RB + 2, 0])
                v = _cross(e, (p[0] - W[a, PB, 0], p[1] - W[a, PB, 1], p[2] - W[a, PB, 2]))
                out[0, k + 1], out[1, k + 1], out[2, k + 1] = v[0], v[1], v[2]
                out[3, k + 1], out[4, k + 1], out[5, k + 1] = e[0], e[1], e[2]
            elif typ == R_ or typ == S_:
                d = (p[0] - pj[0], p[1] - pj[1], p[2] - pj[2])
                v = _cross(z, d)
                out[0, k], out[1, k], out[2, k] = v[0], v[1], v[2]
                out[3, k], out[4, k], out[5, k] = z[0], z[1], z[2]
                if typ == S_:
                    y = _get(W, a, YV)
                    if a == lk and on_body:
                        v = _cross(y, d)
                        out[3, k + 1], out[4, k + 1], out[5, k + 1] = y[0], y[1], y[2]
                    else:
                        v = _cross(y, (W[a + 1, PF, 0] - pj[0], W[a + 1, PF, 1] - pj[1], W[a + 1, PF, 2] - pj[2]))
                    out[0, k + 1], out[1, k + 1], out[2, k + 1] = v[0], v[1], v[2]
        a = par[a]
    if coupled:
        for r in range(6):
            for c in range(J.shape[1]):
                acc = 0.0
                for k in range(Jx.shape[1]):
                    acc += Jx[r, k] * G[k, c]
                J[r, c] = acc


@nb.njit(cache=True, inline="always")
def _error(Hf, P, R, t, rows, e, M):
    """Position error (3) and, with 6 rows, the rotation vector of R_t R^T into e;
    M (3, 3) scratch."""
    for r in range(3):
        e[r] = P[t, r] - Hf[r, 3]
    if rows == 6:
        for r in range(3):
            for c in range(3):
                M[r, c] = R[t, r, 0] * Hf[c, 0] + R[t, r, 1] * Hf[c, 1] + R[t, r, 2] * Hf[c, 2]
        _rotvec(M, e, 3)
    cost = 0.0
    for r in range(rows):
        cost += e[r] * e[r]
    return cost


@nb.njit(cache=True, inline="always")
def _done(e, rows, ptol, otol):
    if np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) > ptol:
        return False
    return rows == 3 or np.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5]) <= otol


def _make_kernels(depends: str):
    """The kernels of a range of targets and of a batch in parallel; ``depends`` (the
    hash of ``cbkit._kernels``' source) enters numba's cache key of both as a closure
    variable."""

    @nb.njit(cache=True)
    def range_kernel(start, stop, ints, L, G, b, coupled, fcb, flink, fpose, P, R, rows, lim, q0, seeds, max_iterations,
                 ptol, otol, seed, window, q_out, conv, err_pos, err_rot, iters):
        """Targets start..stop-1."""
        _ = len(depends)  # noqa: F841 (the dependency's hash, in the cache key)
        n = L.shape[0]
        dof = lim.shape[0]
        nx = G.shape[0]
        W, Wt = np.empty((n + 1, WORK_ROWS, 3)), np.empty((n + 1, WORK_ROWS, 3))  # frames of q, of the trial
        Hf, Ht = np.empty((3, 4)), np.empty((3, 4))
        x = np.empty(nx)
        Jx, J = np.empty((6, nx)), np.empty((6, dof))
        JJ, A = np.empty((6, 6)), np.empty((6, 6))
        y = np.empty(6)
        M = np.empty((3, 3))
        e, et, be = np.zeros(6), np.zeros(6), np.zeros(6)
        q, trial, bq = np.empty(dof), np.empty(dof), np.empty(dof)
        state = np.empty(1, dtype=np.uint64)
        for t in range(start, stop):
            state[0] = np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(t)
            target_score = np.inf
            for sd in range(seeds):
                for j in range(dof):
                    lo, hi = lim[j, 0], lim[j, 1]
                    v = q0[t, j] if sd == 0 else lo + (hi - lo) * _uniform(state)
                    q[j] = min(hi, max(lo, v))
                _pose(ints, L, G, b, coupled, fcb, flink, fpose, q, x, W, Hf)
                cost = _error(Hf, P, R, t, rows, e, M)
                best_cost = cost
                for j in range(dof):
                    bq[j] = q[j]
                for r in range(rows):
                    be[r] = e[r]
                lam = 1e-3
                cost_before = cost
                it = 0
                fresh = True  # q moved: its Jacobian and J J^T to compute
                while it < max_iterations and not _done(be, rows, ptol, otol):
                    if fresh:
                        _jacobian(ints, G, coupled, fcb, flink, W, Hf, Jx, J)
                        for r in range(rows):
                            for c in range(r + 1):
                                acc = 0.0
                                for k in range(dof):
                                    acc += J[r, k] * J[c, k]
                                JJ[r, c] = acc
                        fresh = False
                    # A = J J^T + lam I (rows x rows), its Cholesky factor in place, y = A^-1 e
                    spd = True
                    for c in range(rows):
                        s = JJ[c, c] + lam
                        for k in range(c):
                            s -= A[c, k] * A[c, k]
                        if not s > 0.0:
                            spd = False
                            break
                        d = np.sqrt(s)
                        A[c, c] = d
                        for r in range(c + 1, rows):
                            s2 = JJ[r, c]
                            for k in range(c):
                                s2 -= A[r, k] * A[c, k]
                            A[r, c] = s2 / d
                    better = False
                    c_trial = 0.0
                    if spd:
                        for r in range(rows):
                            s = e[r]
                            for k in range(r):
                                s -= A[r, k] * y[k]
                            y[r] = s / A[r, r]
                        for r in range(rows - 1, -1, -1):
                            s = y[r]
                            for k in range(r + 1, rows):
                                s -= A[k, r] * y[k]
                            y[r] = s / A[r, r]
                        for j in range(dof):
                            acc = q[j]
                            for r in range(rows):
                                acc += J[r, j] * y[r]
                            trial[j] = min(lim[j, 1], max(lim[j, 0], acc))
                        _pose(ints, L, G, b, coupled, fcb, flink, fpose, trial, x, Wt, Ht)
                        c_trial = _error(Ht, P, R, t, rows, et, M)
                        better = c_trial < cost
                    if better:
                        q, trial = trial, q
                        e, et = et, e
                        W, Wt = Wt, W
                        Hf, Ht = Ht, Hf
                        cost = c_trial
                        lam = max(lam / 3.0, 1e-12)
                        fresh = True
                    else:
                        lam *= 4.0
                    it += 1
                    if cost < best_cost:
                        best_cost = cost
                        for j in range(dof):
                            bq[j] = q[j]
                        for r in range(rows):
                            be[r] = e[r]
                    stalled = lam > 1e6
                    if it % window == 0:
                        stalled = stalled or cost > 0.5 * cost_before
                        cost_before = cost
                    if stalled and not _done(e, rows, ptol, otol):
                        for j in range(dof):
                            lo, hi = lim[j, 0], lim[j, 1]
                            q[j] = min(hi, max(lo, lo + (hi - lo) * _uniform(state)))
                        _pose(ints, L, G, b, coupled, fcb, flink, fpose, q, x, W, Hf)
                        cost = _error(Hf, P, R, t, rows, e, M)
                        lam = 1e-3
                        cost_before = cost
                        fresh = True
                ep = np.sqrt(be[0] * be[0] + be[1] * be[1] + be[2] * be[2])
                eo = np.sqrt(be[3] * be[3] + be[4] * be[4] + be[5] * be[5]) if rows == 6 else 0.0
                ok = _done(be, rows, ptol, otol)
                worst = max(ep, eo)
                score = (0.0 if ok else 1.0) + worst / (1.0 + worst)
                if score < target_score:
                    target_score = score
                    for j in range(dof):
                        q_out[t, j] = bq[j]
                    conv[t], err_pos[t], err_rot[t], iters[t] = ok, ep, eo, it
                if ok:
                    break

    @nb.njit(cache=True, parallel=True)
    def ik_batch(chunks, ints, L, G, b, coupled, fcb, flink, fpose, P, R, rows, lim, q0, seeds, max_iterations,
                 ptol, otol, seed, window, q_out, conv, err_pos, err_rot, iters):
        """All targets, in ``chunks`` ranges over numba's threads (``ik_range`` is the
        module's global, not a closure variable: numba's cache key pickles closure
        variables, and a dispatcher does not pickle the same in every process)."""
        _ = len(depends)  # noqa: F841
        N = P.shape[0]
        for ch in nb.prange(chunks):
            ik_range(ch * N // chunks, (ch + 1) * N // chunks, ints, L, G, b, coupled, fcb, flink, fpose, P, R, rows,
                     lim, q0, seeds, max_iterations, ptol, otol, seed, window, q_out, conv, err_pos, err_rot, iters)

    @nb.njit(cache=True)
    def frames_range(start, stop, ints, L, fcb, flink, fpose, G, b, coupled, path, q, H, J):
        """States start..stop-1 of q (N, nq): the pose of one frame (a C-B frame ``fcb``, or
        ``fpose`` on link ``flink``, as :func:`_pose` takes it) into H (N, 4, 4) and, when J
        has states, its geometric Jacobian (origin, base axes) into J (N, 6, nv): the IK's
        own pose and columns, for :func:`cbkit.frame_pose` and :func:`cbkit.jacobian`; only
        the links of ``path`` (the frame's, from the base) computed; mimic joints by the tree
        coordinates ``x = G q + b`` when ``coupled`` (a fixed base: J = J_x G)."""
        _ = len(depends)  # noqa: F841
        n = L.shape[0]
        W = np.empty((n + 1, WORK_ROWS, 3))
        x, Jx = np.empty(G.shape[0]), np.empty((6, G.shape[0]))
        jac = J.shape[0] > 0
        for s in range(start, stop):
            Hs = H[s]
            _pose(ints, L, G, b, coupled, fcb, flink, fpose, q[s], x, W, Hs, path)
            Hs[3, 0], Hs[3, 1], Hs[3, 2], Hs[3, 3] = 0.0, 0.0, 0.0, 1.0
            if jac:
                _jacobian(ints, G, coupled, fcb, flink, W, Hs, Jx, J[s])

    @nb.njit(cache=True, parallel=True)
    def frames_batch(chunks, ints, L, fcb, flink, fpose, G, b, coupled, path, q, H, J):
        _ = len(depends)  # noqa: F841
        N = q.shape[0]
        for ch in nb.prange(chunks):
            frames_range(ch * N // chunks, (ch + 1) * N // chunks, ints, L, fcb, flink, fpose, G, b, coupled, path, q,
                         H, J)

    def frame_one(ints, L, fr, fpose, G, b, q, H, J):
        """The lean single state of :func:`frames_range`: q (nq,) checked here (its length
        fr[2], every entry finite, a free root's quaternion within the lean rule of
        ``cbkit._kernels._lean_q``), then the pose into H (4, 4) and, when fr[3], the Jacobian
        into J (6, nv); fr[4] whether mimic joints couple q (``x = G q + b``), fr[5:] the
        frame's path from the base. False, nothing written, for a state the checked path
        must name."""
        _ = len(depends)  # noqa: F841
        nq = fr[2]
        if not _lean_q(ints, q, nq):
            return False
        n = L.shape[0]
        W = np.empty((n + 1, WORK_ROWS, 3))
        x, Jx = np.empty(G.shape[0]), np.empty((6, G.shape[0]))
        coupled = fr[4] != 0
        _pose(ints, L, G, b, coupled, fr[0], fr[1], fpose, q, x, W, H, fr[5:])
        H[3, 0], H[3, 1], H[3, 2], H[3, 3] = 0.0, 0.0, 0.0, 1.0
        if fr[3]:
            _jacobian(ints, G, coupled, fr[0], fr[1], W, H, Jx, J)
        return True

    return range_kernel, ik_batch, frames_range, frames_batch, _Lazy(_ONE_SIGNATURE, frame_one)


_RO_INTS = nb.types.Array(nb.int64, 1, "C", readonly=True)
_RO_2D = nb.types.Array(nb.float64, 2, "C", readonly=True)
# the lean single state's one signature (anything else is a TypeError at the call, and the
# caller takes its checked path): ints, links, fr, the frame's pose, G, b (cbkit's own
# read-only arrays), q (nq,), H (4, 4), J (6, nv)
_ONE_SIGNATURE = nb.boolean(_RO_INTS, nb.types.Array(nb.float64, 3, "C", readonly=True), _RO_INTS, _RO_2D, _RO_2D,
                            nb.types.Array(nb.float64, 1, "C", readonly=True), nb.types.Array(nb.float64, 1, "C"),
                            nb.types.Array(nb.float64, 2, "C"),
                            nb.types.Array(nb.float64, 2, "C"))


class _Lazy:
    """A kernel of one signature compiled (or loaded from the cache) on first use, not at
    import: ``compile()`` gives numba's dispatcher, which the caller keeps."""

    def __init__(self, signature, py_func):
        self.signature, self.py_func, self.dispatcher = signature, py_func, None

    def compile(self):
        if self.dispatcher is None:
            self.dispatcher = nb.njit(self.signature, cache=True)(self.py_func)
        return self.dispatcher


ik_range, ik_batch, frames_range, frames_batch, frame_one = _make_kernels(_DEPENDS)


def frames(chain, cb, link: int, pose, q, jacobian: bool, threads=None, coupling=None):
    """One frame's pose (N, 4, 4) and, with ``jacobian``, its geometric Jacobian
    (N, 6, nv) (else an empty array) at N states q (N, nq), validated and C-contiguous; the
    frame as :func:`cbkit.kinematics.resolve_frame` gives it (``cb``: a 0-based index into
    the frames, or None); ``coupling``: a fixed-base robot's mimic joints ``(G, b)``, the
    chain then its tree's."""
    N = q.shape[0]
    G, b = NO_COUPLING if coupling is None else coupling
    H = np.empty((N, 4, 4))
    J = np.empty((N if jacobian else 0, 6, q.shape[1] if coupling is not None else chain.nv))
    _run(frames_range, frames_batch, N, chain.ints, chain.links, -1 if cb is None else int(cb), int(link),
         np.ascontiguousarray(pose, dtype=float), np.ascontiguousarray(G, dtype=float),
         np.ascontiguousarray(b, dtype=float), coupling is not None, frame_path(chain, cb, link), q, H, J,
         threads=threads)
    return H, J


NO_COUPLING = (np.empty((0, 0)), np.empty(0))  # what an uncoupled robot gives the frame kernels for G, b
for _a in NO_COUPLING:
    _a.setflags(write=False)


def frame_path(chain, cb, link: int) -> np.ndarray:
    """The links (0-based, ascending) from the base to the one that carries a frame (a
    C-B frame ``cb``: link cb - 1), whose frames are all a frame's pose and Jacobian need."""
    n = chain.n
    par = chain.ints[2 * n:3 * n]
    a = cb - 1 if cb is not None else link
    path = []
    while a >= 0:
        path.append(int(a))
        a = int(par[a])
    return np.array(path[::-1], dtype=np.int64)

_NO_R = np.empty((0, 3, 3))


def solve(chain, G, b, coupled: bool, frame: tuple, P, R, lim, q0, seeds: int, max_iterations: int, ptol: float,
          otol: float, seed: int, window: int = 10, threads: int | None = None):
    """Solve N targets: ``(q (N, dof), converged (N,), position error (N,) [m],
    orientation error (N,) [rad], iterations (N,))``.

    chain : cbkit.chain.Chain
    G, b : ndarray (nx, dof), (nx,)
        Tree coordinates ``x = G q + b`` (used when ``coupled``).
    frame : (cb, link, pose)
        :func:`cbkit.kinematics.resolve_frame`'s answer.
    P : ndarray (N, 3); R : ndarray (N, 3, 3) or None (position only)
        Targets, base frame [m].
    lim : ndarray (dof, 2); q0 : ndarray (N, dof)
        Limits and the first seed per target.
    threads : int, optional
        As :func:`cbkit._kernels.thread_count` reads it; numba's count is restored after.
    """
    cb, link, pose = frame
    N, dof = P.shape[0], lim.shape[0]
    q = np.empty((N, dof))
    conv = np.empty(N, dtype=np.bool_)
    ep, eo = np.empty(N), np.empty(N)
    it = np.empty(N, dtype=np.int64)
    if N == 0:
        return q, conv, ep, eo, it
    rows = 3 if R is None else 6
    threads = thread_count(threads)  # checked (an InputError naming it) before any work
    f = np.ascontiguousarray
    args = (chain.ints, chain.links, f(G, dtype=float), f(b, dtype=float), bool(coupled),
            -1 if cb is None else int(cb), int(link), f(pose, dtype=float), f(P, dtype=float),
             _NO_R if R is None else f(R, dtype=float), rows, f(lim, dtype=float), f(q0, dtype=float), int(seeds),
             int(max_iterations), float(ptol), float(otol), int(seed) & 0x7FFFFFFFFFFFFFFF, int(window), q, conv, ep,
             eo, it)
    if threads > 1 and N > 1:
        before = nb.get_num_threads()
        nb.set_num_threads(threads)
        try:
            ik_batch(min(N, 8 * threads), *args)
        finally:
            nb.set_num_threads(before)
    else:
        ik_range(0, N, *args)
    return q, conv, ep, eo, it
