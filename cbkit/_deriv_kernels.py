"""Compiled derivatives of the dynamics (numba): ``dtau/dq``, ``dtau/dqd`` of the RNEA and
``dqdd/dq``, ``dqdd/dqd``, ``M^-1`` of the forward dynamics, exact, one pass a state.

The numpy reference is :mod:`cbkit.derivatives` (forward-mode differentiation of the
spatial RNEA on a tree of one-axis spatial joints); these kernels compute the same
numbers on the kernels' own joint model (``cbkit._kernels``: :func:`_chain`'s frames,
each variable's unit twist :func:`_column`, an S joint's tip twist :func:`_tip_column`)
and the tests hold both equal to 1e-12.

Method, per state, in base-frame spatial vectors (twists ``(w, v)`` angular first, ``v``
the velocity of the point at the base origin; wrenches ``(n, f)``, the moment about the
base origin first), a free root at the origin (the derivatives do not depend on where it
stands):

* every variable k of joint i has two unit twists: ``B_k``, what it gives link i's body,
  and ``T_k``, what it gives the links after it (the same but an S joint's phi, which
  turns link i about its body y axis and only translates its children, eq. 2.10);
* the forward pass: a link's body velocity ``v_i = vt_p + sum B_k qd_k`` and tip velocity
  ``vt_i = vt_p + sum T_k qd_k`` (p: the parent link, whose tip the joint hangs from),
  accelerations ``a_i = at_p + sum B_k qdd_k + vt_p x vJ + c_i`` with ``c_i`` the joint's
  own velocity product (a U or S joint: ``(B_0 qd_0) x (B_1 qd_1)``; the S tip
  ``(B_0 qd_0 + B_1 qd_1) x T_1 qd_1``; a free joint, whose columns ride on its body:
  none), gravity as the base's upward acceleration; the body's own wrench
  ``f_i = I_i a_i + v_i x* I_i v_i``;
* forward mode, the 2 nv directions at once: a variable j on the path from the root moves
  link i and everything after it rigidly by the twist ``T_j``, so each column's tangent
  is ``T_j x B_k`` and an inertia's ``T_j x* I - I T_j x``; a joint's own variable a moves
  its later columns (a U or S joint: ``B_a x B_b`` for b > a, the S tip ``B_a x T_1``; a
  free joint all of them: ``B_a x B_b``) and its own body by ``B_a``. The velocity
  directions of an ancestor j enter as ``dv/dqd_j = T_j``;
* the backward pass: ``tau_k = B_k . f_i + T_k . C_i`` (C_i the children's wrenches),
  differentiated by the product rule; the subtree sums carry every direction.

O(n nv) work a state for the passes (each link's tangents along the directions of its
ancestors only), O(nv^2) for the sums. Mimic joints: on the tree coordinates
``x = G q + b``, projected ``G_v^T D G_v`` in the kernel. Forward dynamics:
``qdd = M^-1 (tau - b)`` (``cbkit._body_kernels.mass_range``' mass matrix and the bias of
``cbkit._kernels._backward``), then ``dqdd/dx = -M^-1 dtau/dx`` at that qdd, ``M^-1`` by
Cholesky.

Entry points as the other kernel modules': ``*_range(start, stop, ...)`` over checked
states with its own scratch, ``*_parallel`` chunks on numba's threads, and a lean single
state (``*_one``: it checks the state's lengths, finiteness and a free root's quaternion
itself and runs the range kernel on it as a batch of one, so one state is the batch's
bits).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba as nb
import numpy as np

from ._body_kernels import mass_range
from ._kernels import (PB, PC, PF, RB, WORK_ROWS, _backward, _chain, _cholesky, _column, _lean_q, _nvel, _sincos,
                       _tip_column, _trig_into)
from .chain import IB, S_, SCALARS, U_, X_

__all__ = ["deriv_range", "deriv_batch", "deriv_one", "derivative_arrays"]

_Z6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_Z3 = (0.0, 0.0, 0.0)


# -- spatial algebra on 6-tuples: twists (w, v), wrenches (n, f), base origin -------------


@nb.njit(fastmath={"contract"}, cache=True)
def _crm(a, b):
    """Motion cross product a x b of twists: (wa x wb, wa x vb + va x wb)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0],
            a[1] * b[5] - a[2] * b[4] + a[4] * b[2] - a[5] * b[1],
            a[2] * b[3] - a[0] * b[5] + a[5] * b[0] - a[3] * b[2],
            a[0] * b[4] - a[1] * b[3] + a[3] * b[1] - a[4] * b[0])


@nb.njit(fastmath={"contract"}, cache=True)
def _crf(a, f):
    """Force cross product a x* f of a twist and a wrench: (w x n + v x f, w x f)."""
    return (a[1] * f[2] - a[2] * f[1] + a[4] * f[5] - a[5] * f[4],
            a[2] * f[0] - a[0] * f[2] + a[5] * f[3] - a[3] * f[5],
            a[0] * f[1] - a[1] * f[0] + a[3] * f[4] - a[4] * f[3],
            a[1] * f[5] - a[2] * f[4], a[2] * f[3] - a[0] * f[5], a[0] * f[4] - a[1] * f[3])


@nb.njit(fastmath={"contract"}, cache=True)
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])


@nb.njit(fastmath={"contract"}, cache=True)
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3], a[4] - b[4], a[5] - b[5])


@nb.njit(fastmath={"contract"}, cache=True)
def _ax(s, x, y):
    """s x + y of 6-tuples."""
    return (s * x[0] + y[0], s * x[1] + y[1], s * x[2] + y[2], s * x[3] + y[3], s * x[4] + y[4], s * x[5] + y[5])


@nb.njit(fastmath={"contract"}, cache=True)
def _dot6(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]


@nb.njit(fastmath={"contract"}, cache=True)
def _g6(A, i, j):
    return (A[i, j, 0], A[i, j, 1], A[i, j, 2], A[i, j, 3], A[i, j, 4], A[i, j, 5])


@nb.njit(fastmath={"contract"}, cache=True)
def _p6(A, i, j, x):
    A[i, j, 0], A[i, j, 1], A[i, j, 2], A[i, j, 3], A[i, j, 4], A[i, j, 5] = x[0], x[1], x[2], x[3], x[4], x[5]


@nb.njit(fastmath={"contract"}, cache=True)
def _inertia(Ii, i, x):
    """The spatial inertia of body i about the base origin (Ii[i]: m, h = m c, the
    rotational inertia about the origin xx, xy, xz, yy, yz, zz) times the twist x: the
    momentum (I w + h x v, m v + w x h)."""
    m, h0, h1, h2 = Ii[i, 0], Ii[i, 1], Ii[i, 2], Ii[i, 3]
    w0, w1, w2, v0, v1, v2 = x
    return (Ii[i, 4] * w0 + Ii[i, 5] * w1 + Ii[i, 6] * w2 + h1 * v2 - h2 * v1,
            Ii[i, 5] * w0 + Ii[i, 7] * w1 + Ii[i, 8] * w2 + h2 * v0 - h0 * v2,
            Ii[i, 6] * w0 + Ii[i, 8] * w1 + Ii[i, 9] * w2 + h0 * v1 - h1 * v0,
            m * v0 + w1 * h2 - w2 * h1, m * v1 + w2 * h0 - w0 * h2, m * v2 + w0 * h1 - w1 * h0)


# -- the joint model's derivatives: what a joint's own variable does to its columns -------


@nb.njit(fastmath={"contract"}, cache=True)
def _dcol(typ, a, b, tip, Ba, Cb):
    """The tangent of column b of a joint (Cb: its body twist B_b, or with ``tip`` its tip
    twist T_b) along the joint's own variable a (Ba: B_a): a free joint's columns ride on
    its body, ``B_a x C_b`` for every a; a U or S joint's second column turns with the
    first, ``B_0 x C_1``; an S joint's tip twist y x (J_{i+1} - J_i) turns with theta and
    phi, ``B_a x T_1``; R and P columns do not move with their own variable."""
    if typ == X_ or ((typ == U_ or typ == S_) and (a < b or (tip and typ == S_ and b == 1))):
        return _crm(Ba, Cb)
    return _Z6


@nb.njit(fastmath={"contract"}, cache=True)
def _intra(typ, B0, B1, T1, x0, x1):
    """A U or S joint's own velocity products (its second column turns with the first): the
    body's ``(B_0 x0) x (B_1 x1)`` and the tip's (U: the same; S: ``(B_0 x0 + B_1 x1) x T_1
    x1``); zero for the other joints (a free joint's columns ride on its body: the product
    is v_parent x vJ alone)."""
    if typ == U_ or typ == S_:
        ib = _ax(x0 * x1, _crm(B0, B1), _Z6)
        if typ == S_:
            return ib, _ax(x0 * x1, _crm(B0, T1), _ax(x1 * x1, _crm(B1, T1), _Z6))
        return ib, ib
    return _Z6, _Z6


@nb.njit(fastmath={"contract"}, cache=True)
def _dintra(typ, B0, B1, T1, dB0, dB1, dT1, x0, x1):
    """The tangent of :func:`_intra` along a direction that moves the columns by dB0, dB1, dT1."""
    if typ == U_ or typ == S_:
        ib = _ax(x0 * x1, _add(_crm(dB0, B1), _crm(B0, dB1)), _Z6)
        if typ == S_:
            return ib, _ax(x0 * x1, _add(_crm(dB0, T1), _crm(B0, dT1)),
                           _ax(x1 * x1, _add(_crm(dB1, T1), _crm(B1, dT1)), _Z6))
        return ib, ib
    return _Z6, _Z6


@nb.njit(fastmath={"contract"}, cache=True)
def _intra_rate(typ, a, B0, B1, T1, x0, x1):
    """The derivative of :func:`_intra` along the joint's own rate a."""
    if typ == U_ or typ == S_:
        ib = _ax(x1 if a == 0 else x0, _crm(B0, B1), _Z6)
        if typ == S_:
            if a == 0:
                return ib, _ax(x1, _crm(B0, T1), _Z6)
            return ib, _ax(x0, _crm(B0, T1), _ax(2.0 * x1, _crm(B1, T1), _Z6))
        return ib, ib
    return _Z6, _Z6


@nb.njit(fastmath={"contract"}, cache=True)
def _tangents(ints, L, g, mp, x, xd, xdd, W, Col, Lk, Ii, RI, dirs, nd, dVt, dAt, dAtv, dFo, dFov, dC, dCv, Dx, Dxv):
    """dtau/dx (Dx) and dtau/dxd (Dxv), (tnv, tnv), of the tree at x, xd, xdd, from the
    frames :func:`cbkit._kernels._chain` left in W (poses and centres of mass; the rates are
    not read): the forward pass with its 2 tnv tangents, then the backward sums (module
    docstring). Row k, column j: d tau_k / d x_j."""
    n = L.shape[0]
    tnv = Dx.shape[0]
    g6 = (0.0, 0.0, 0.0, 0.0, 0.0, g)  # gravity as the base's upward acceleration
    for i in range(n):
        typ, k0, p = ints[i], ints[3 * n + i], ints[2 * n + i]
        nvi = _nvel(typ)
        for a in range(nvi):
            c = _column(ints, W, i, a, _Z3)
            _p6(Col, 0, k0 + a, c)
            _p6(Col, 1, k0 + a, _tip_column(ints, L, W, i) if typ == S_ and a == 1 else c)
        na = 0 if p < 0 else nd[p]
        for d in range(na):
            dirs[i, d] = dirs[p, d]
        for a in range(nvi):
            dirs[i, na + a] = k0 + a
        nd[i] = na + nvi
        vp, ap = (_Z6, g6) if p < 0 else (_g6(Lk, p, 0), _g6(Lk, p, 1))
        vJ, vJt, aJ, aJt = _Z6, _Z6, _Z6, _Z6
        for a in range(nvi):
            Bk, Tk = _g6(Col, 0, k0 + a), _g6(Col, 1, k0 + a)
            vJ, aJ = _ax(xd[k0 + a], Bk, vJ), _ax(xdd[k0 + a], Bk, aJ)
            vJt, aJt = _ax(xd[k0 + a], Tk, vJt), _ax(xdd[k0 + a], Tk, aJt)
        two = typ == U_ or typ == S_
        B0 = _g6(Col, 0, k0) if two else _Z6
        B1 = _g6(Col, 0, k0 + 1) if two else _Z6
        T1 = _g6(Col, 1, k0 + 1) if two else _Z6
        x0 = xd[k0] if two else 0.0
        x1 = xd[k0 + 1] if two else 0.0
        ib, it = _intra(typ, B0, B1, T1, x0, x1)
        v, vt = _add(vp, vJ), _add(vp, vJt)
        acc = _add(_add(ap, aJ), _add(_crm(vp, vJ), ib))
        at = _add(_add(ap, aJt), _add(_crm(vp, vJt), it))
        _p6(Lk, i, 0, vt)
        _p6(Lk, i, 1, at)
        # the body's spatial inertia about the base origin (the payload: a point at link n's tip)
        m = L[i, SCALARS, 1]
        c0, c1, c2 = W[i, PC, 0], W[i, PC, 1], W[i, PC, 2]
        for r in range(3):
            for cc in range(3):
                RI[r, cc] = W[i, RB + r, 0] * L[i, IB, cc] + W[i, RB + r, 1] * L[i, IB + 1, cc] + W[i, RB + r, 2] * L[i, IB + 2, cc]
        cs = c0 * c0 + c1 * c1 + c2 * c2
        cv = (c0, c1, c2)
        e = 4
        for r in range(3):
            for cc in range(r, 3):
                Iw = RI[r, 0] * W[i, RB + cc, 0] + RI[r, 1] * W[i, RB + cc, 1] + RI[r, 2] * W[i, RB + cc, 2]
                Ii[i, e] = Iw + m * ((cs if r == cc else 0.0) - cv[r] * cv[cc])
                e += 1
        Ii[i, 0], Ii[i, 1], Ii[i, 2], Ii[i, 3] = m, m * c0, m * c1, m * c2
        if i == n - 1 and mp != 0.0:
            t = (W[n, PF, 0], W[n, PF, 1], W[n, PF, 2])
            ts = t[0] * t[0] + t[1] * t[1] + t[2] * t[2]
            e = 4
            for r in range(3):
                for cc in range(r, 3):
                    Ii[i, e] += mp * ((ts if r == cc else 0.0) - t[r] * t[cc])
                    e += 1
            Ii[i, 0] += mp
            for r in range(3):
                Ii[i, 1 + r] += mp * t[r]
        Ia, Iv = _inertia(Ii, i, acc), _inertia(Ii, i, v)
        _p6(Lk, i, 2, _add(Ia, _crf(v, Iv)))
        _p6(Lk, i, 3, _Z6)
        # the tangents along the positions, then along the rates, of the path's variables. A
        # link's tip keeps them relative to the rigid motion: dVt, dAt hold dv - T_j x v and
        # da - T_j x a (T_j: the twist variable j moves the links after its joint by), which
        # along an ancestor's variable pass down as dv' = dv_p, da' = da_p + dv_p x vJ (the
        # Jacobi identity: the rest of the product rule is the rigid motion), and the wrench's
        # tangent is T_j x* f + I da' + dv' x* I v + v x* I dv'
        f = _add(Ia, _crf(v, Iv))
        for d in range(nd[i]):
            j = dirs[i, d]
            if d < na:  # an ancestor's variable: this link and its subtree move rigidly by T_j
                M = _g6(Col, 1, j)
                dvp, dap = _g6(dVt, p, j), _g6(dAt, p, j)
                dat = _add(dap, _crm(dvp, vJt))
                da = _add(dap, _crm(dvp, vJ)) if typ == S_ else dat
                _p6(dVt, i, j, dvp)
                _p6(dAt, i, j, dat)
                df = _add(_add(_crf(M, f), _inertia(Ii, i, da)), _add(_crf(dvp, Iv), _crf(v, _inertia(Ii, i, dvp))))
                _p6(dFo, i, j, df)
                continue
            # the joint's own variable a: its body moves by B_a, its later columns turn
            aa = j - k0
            M = _g6(Col, 0, j)
            dvJ, dvJt, daJ, daJt = _Z6, _Z6, _Z6, _Z6
            dB0, dB1, dT1 = _Z6, _Z6, _Z6
            for b in range(nvi):
                dBb = _dcol(typ, aa, b, False, M, _g6(Col, 0, k0 + b))
                dTb = _dcol(typ, aa, b, True, M, _g6(Col, 1, k0 + b))
                dvJ, daJ = _ax(xd[k0 + b], dBb, dvJ), _ax(xdd[k0 + b], dBb, daJ)
                dvJt, daJt = _ax(xd[k0 + b], dTb, dvJt), _ax(xdd[k0 + b], dTb, daJt)
                if b == 0:
                    dB0 = dBb
                elif b == 1:
                    dB1, dT1 = dBb, dTb
            dib, dit = _dintra(typ, B0, B1, T1, dB0, dB1, dT1, x0, x1)
            dv = dvJ
            da = _add(daJ, _add(_crm(vp, dvJ), dib))
            Tj = _g6(Col, 1, j)  # the tip's tangents, relative to the children's rigid motion
            _p6(dVt, i, j, _sub(dvJt, _crm(Tj, vt)))
            _p6(dAt, i, j, _sub(_add(daJt, _add(_crm(vp, dvJt), dit)), _crm(Tj, at)))
            # d(I a + v x* I v): the inertia's tangent M x* I - I M x
            dIv = _add(_sub(_crf(M, Iv), _inertia(Ii, i, _crm(M, v))), _inertia(Ii, i, dv))
            df = _add(_add(_sub(_crf(M, Ia), _inertia(Ii, i, _crm(M, acc))), _inertia(Ii, i, da)),
                      _add(_crf(dv, Iv), _crf(v, dIv)))
            _p6(dFo, i, j, df)
        for d in range(nd[i]):
            j = dirs[i, d]
            if d < na:
                dvb = _g6(Col, 1, j)
                dap = _g6(dAtv, p, j)
                da, dat = _add(dap, _crm(dvb, vJ)), _add(dap, _crm(dvb, vJt))
            else:
                dvb = _g6(Col, 0, j)
                vib, vit = _intra_rate(typ, j - k0, B0, B1, T1, x0, x1)
                da, dat = _add(_crm(vp, dvb), vib), _add(_crm(vp, _g6(Col, 1, j)), vit)
            _p6(dAtv, i, j, dat)
            _p6(dFov, i, j, _add(_inertia(Ii, i, da), _add(_crf(dvb, Iv), _crf(v, _inertia(Ii, i, dvb)))))
    # the backward sums: tau_k = B_k . f_i + T_k . C_i, C_i the children's wrenches
    for i in range(n):
        for j in range(tnv):
            for c in range(6):
                dC[i, j, c] = 0.0
                dCv[i, j, c] = 0.0
    for i in range(n - 1, -1, -1):
        typ, k0, p = ints[i], ints[3 * n + i], ints[2 * n + i]
        nvi = _nvel(typ)
        na = 0 if p < 0 else nd[p]
        f, Ci = _g6(Lk, i, 2), _g6(Lk, i, 3)
        for a in range(nvi):
            k = k0 + a
            Bk, Tk = _g6(Col, 0, k), _g6(Col, 1, k)
            for j in range(tnv):
                Dx[k, j] = _dot6(Tk, _g6(dC, i, j))
                Dxv[k, j] = _dot6(Tk, _g6(dCv, i, j))
            for d in range(nd[i]):
                j = dirs[i, d]
                if d < na:
                    M = _g6(Col, 1, j)
                    dBk, dTk = _crm(M, Bk), _crm(M, Tk)
                else:
                    M = _g6(Col, 0, j)
                    dBk, dTk = _dcol(typ, j - k0, a, False, M, Bk), _dcol(typ, j - k0, a, True, M, Tk)
                Dx[k, j] += _dot6(Bk, _g6(dFo, i, j)) + _dot6(dBk, f) + _dot6(dTk, Ci)
                Dxv[k, j] += _dot6(Bk, _g6(dFov, i, j))
        if p >= 0:
            _p6(Lk, p, 3, _add(_g6(Lk, p, 3), _add(f, Ci)))
            for j in range(tnv):
                for c in range(6):
                    dC[p, j, c] += dC[i, j, c]
                    dCv[p, j, c] += dCv[i, j, c]
            for d in range(nd[i]):
                j = dirs[i, d]
                for c in range(6):
                    dC[p, j, c] += dFo[i, j, c]
                    dCv[p, j, c] += dFov[i, j, c]


@nb.njit(fastmath={"contract"}, cache=True)
def _inverse(M, Lw, Minv):
    """M^-1 of a symmetric positive definite M (nv, nv) by Cholesky (the lower factor in
    Lw), into Minv, exactly symmetric; False when a pivot is not positive."""
    m = M.shape[0]
    if not _cholesky(M, Lw):
        return False
    for c in range(m):  # column c: L y = e_c (y[:c] = 0), then L^T x = y; the rows r >= c kept
        for i in range(c, m):
            s = 1.0 if i == c else 0.0
            for k in range(c, i):
                s -= Lw[i, k] * Minv[k, c]
            Minv[i, c] = s / Lw[i, i]
        for i in range(m - 1, -1, -1):
            s = Minv[i, c] if i >= c else 0.0
            for k in range(i + 1, m):
                s -= Lw[k, i] * Minv[k, c]
            Minv[i, c] = s / Lw[i, i]
    for r in range(m):
        for c in range(r + 1, m):
            Minv[r, c] = Minv[c, r]
    return True


def _make_kernels(depends: str):
    """The kernels, closing over a hash of the modules whose functions they compile in
    (``cbkit._kernels``, ``cbkit._body_kernels``): numba keys a cached kernel by its own
    file only, and puts that hash in the key, so an edit there recompiles these too."""

    @nb.njit(fastmath={"contract"}, cache=True)
    def deriv_range(start, stop, ints, L, g, mp, C, q, qd, third, fd, D1, D2, Minv, ok):
        """States start..stop-1 of checked q (N, nq), qd (N, nv) and ``third`` (N, nv):
        without ``fd``, third is qdd and D1, D2 (N, nv, nv) get dtau/dq, dtau/dqd (Minv, ok
        not read); with ``fd``, third is tau and D1, D2 get dqdd/dq, dqdd/dqd, Minv (N, nv,
        nv) M^-1 and ok (N,) whether M is positive definite (False: the state's three
        matrices NaN). C: mimic joints' ``G | b | G_v`` (``cbkit._body_kernels.mass_coupling``;
        no rows without). Its own scratch."""
        _ = len(depends)  # noqa: F841
        n = L.shape[0]
        tnv = _nvel(ints[n - 1]) + ints[4 * n - 1]  # the tree's velocities
        nq, nv = q.shape[1], qd.shape[1]
        coupled = C.shape[0] > 0
        nx = C.shape[0] if coupled else nq
        gv = nq + 1  # G_v's first column in C
        if fd and stop > start:
            mass_range(start, stop, ints, L, mp, C, q, Minv)  # M, inverted in place below
        # the scratch: one float buffer and one int buffer (an allocation each, not twenty)
        sizes = ((n + 1) * WORK_ROWS * 3, 2 * nx, 12 * tnv, 24 * n, 10 * n, 9, 7 * n * tnv * 6, nx, 3 * tnv,
                 2 * tnv * tnv, 2 * nv * nv + tnv * nv, 2 * nv * nv + 2 * nv)
        at = np.zeros(len(sizes) + 1, dtype=np.int64)
        for k in range(len(sizes)):
            at[k + 1] = at[k] + sizes[k]
        buf = np.empty(at[-1])
        W = buf[at[0]:at[1]].reshape((n + 1, WORK_ROWS, 3))
        Tr = buf[at[1]:at[2]].reshape((2, nx))
        Col, Lk = buf[at[2]:at[3]].reshape((2, tnv, 6)), buf[at[3]:at[4]].reshape((n, 4, 6))
        Ii, RI = buf[at[4]:at[5]].reshape((n, 10)), buf[at[5]:at[6]].reshape((3, 3))
        tg = buf[at[6]:at[7]].reshape((7, n, tnv, 6))
        dVt, dAt, dAtv, dFo, dFov, dC, dCv = tg[0], tg[1], tg[2], tg[3], tg[4], tg[5], tg[6]
        x = buf[at[7]:at[8]]
        xd, xdd, bx = buf[at[8]:at[8] + tnv], buf[at[8] + tnv:at[8] + 2 * tnv], buf[at[8] + 2 * tnv:at[9]]
        Dx, Dxv = buf[at[9]:at[9] + tnv * tnv].reshape((tnv, tnv)), buf[at[9] + tnv * tnv:at[10]].reshape((tnv, tnv))
        o = at[10]
        P, Pv = buf[o:o + nv * nv].reshape((nv, nv)), buf[o + nv * nv:o + 2 * nv * nv].reshape((nv, nv))
        tmp = buf[o + 2 * nv * nv:at[11]].reshape((tnv, nv))
        o = at[11]
        Mw, Lw = buf[o:o + nv * nv].reshape((nv, nv)), buf[o + nv * nv:o + 2 * nv * nv].reshape((nv, nv))
        rhs, qdd = buf[o + 2 * nv * nv:o + 2 * nv * nv + nv], buf[o + 2 * nv * nv + nv:at[12]]
        ibuf = np.empty(n * tnv + n, dtype=np.int64)
        dirs, nd = ibuf[:n * tnv].reshape((n, tnv)), ibuf[n * tnv:]
        none = W[0]  # the wrenches' place, never written (keep=False)
        for s in range(start, stop):
            if coupled:  # the tree's coordinates: x = G q + b, xd = G_v qd
                for r in range(nx):
                    acc = C[r, nq]
                    for c in range(nq):
                        acc += C[r, c] * q[s, c]
                    x[r] = acc
                for r in range(tnv):
                    acc = 0.0
                    for c in range(nv):
                        acc += C[r, gv + c] * qd[s, c]
                    xd[r] = acc
            else:
                for r in range(nx):
                    x[r] = q[s, r]
                for r in range(tnv):
                    xd[r] = qd[s, r]
            _trig_into(x, 0, nx, Tr)
            if fd:
                for r in range(tnv):
                    xdd[r] = 0.0
            # the frames (forward dynamics: with the rates at qdd = 0, for the bias b)
            _chain(ints, L, x, xd, xdd, W, rates=fd, accelerations=fd, place=False, T=Tr, at=0)
            if fd:  # qdd = M^-1 (tau - b)
                _backward(ints, L, g, mp, W, bx, none, none, False)
                for r in range(nv):
                    for c in range(nv):
                        Mw[r, c] = Minv[s, r, c]
                ok[s] = _inverse(Mw, Lw, Minv[s])
                if not ok[s]:
                    for r in range(nv):
                        for c in range(nv):
                            Minv[s, r, c] = D1[s, r, c] = D2[s, r, c] = np.nan
                    continue
                for r in range(nv):
                    acc = third[s, r]
                    if coupled:
                        for a in range(tnv):
                            acc -= C[a, gv + r] * bx[a]
                    else:
                        acc -= bx[r]
                    rhs[r] = acc
                for r in range(nv):
                    acc = 0.0
                    for c in range(nv):
                        acc += Minv[s, r, c] * rhs[c]
                    qdd[r] = acc
                for r in range(tnv):
                    if coupled:
                        acc = 0.0
                        for c in range(nv):
                            acc += C[r, gv + c] * qdd[c]
                        xdd[r] = acc
                    else:
                        xdd[r] = qdd[r]
            else:
                if coupled:
                    for r in range(tnv):
                        acc = 0.0
                        for c in range(nv):
                            acc += C[r, gv + c] * third[s, c]
                        xdd[r] = acc
                else:
                    for r in range(tnv):
                        xdd[r] = third[s, r]
            _tangents(ints, L, g, mp, x, xd, xdd, W, Col, Lk, Ii, RI, dirs, nd, dVt, dAt, dAtv, dFo, dFov, dC, dCv,
                      Dx, Dxv)
            # the robot's coordinates: G_v^T D G_v (mimic joints), then -M^-1 D for forward dynamics
            for w in range(2):
                Dw = Dx if w == 0 else Dxv
                Pw = P if w == 0 else Pv
                if coupled:
                    for a in range(tnv):
                        for c in range(nv):
                            acc = 0.0
                            for j in range(tnv):
                                acc += Dw[a, j] * C[j, gv + c]
                            tmp[a, c] = acc
                    for r in range(nv):
                        for c in range(nv):
                            acc = 0.0
                            for a in range(tnv):
                                acc += C[a, gv + r] * tmp[a, c]
                            Pw[r, c] = acc
                else:
                    for r in range(nv):
                        for c in range(nv):
                            Pw[r, c] = Dw[r, c]
                Out = D1 if w == 0 else D2
                if fd:
                    for r in range(nv):
                        for c in range(nv):
                            acc = 0.0
                            for k in range(nv):
                                acc -= Minv[s, r, k] * Pw[k, c]
                            Out[s, r, c] = acc
                else:
                    for r in range(nv):
                        for c in range(nv):
                            Out[s, r, c] = Pw[r, c]

    @nb.njit(fastmath={"contract"}, cache=True, parallel=True)
    def deriv_parallel(chunks, ints, L, g, mp, C, q, qd, third, fd, D1, D2, Minv, ok):
        N = q.shape[0]
        for c in nb.prange(chunks):
            deriv_range(c * N // chunks, (c + 1) * N // chunks, ints, L, g, mp, C, q, qd, third, fd, D1, D2, Minv, ok)

    def deriv_one(ints, L, g, mp, C, q, qd, third, fd, D1, D2, Minv):
        """The lean single state: q (nq,), qd and third (nv,) checked here (lengths, every
        entry finite, a free root's quaternion within ``cbkit._kernels._takes``' lean rule),
        then :func:`deriv_range` on them as a batch of one (the batch's bits). 0: not taken
        (nothing to trust written; the checked path names the problem), 1: done, 2: M not
        positive definite (forward dynamics)."""
        nq, nv = C.shape[1] - 1 - D1.shape[0], D1.shape[0]
        if qd.shape[0] != nv or third.shape[0] != nv or not _lean_q(ints, q, nq):
            return 0
        for k in range(nv):
            if not (np.isfinite(qd[k]) and np.isfinite(third[k])):
                return 0
        ok = np.ones(1, dtype=np.bool_)
        deriv_range(0, 1, ints, L, g, mp, C, q.reshape((1, nq)), qd.reshape((1, nv)), third.reshape((1, nv)), fd,
                    D1.reshape((1, nv, nv)), D2.reshape((1, nv, nv)), Minv.reshape((1, Minv.shape[0], Minv.shape[1])),
                    ok)
        return 1 if ok[0] else 2

    return deriv_range, deriv_parallel, deriv_one


_DEPENDS = hashlib.sha256(b"".join(Path(f.py_func.__code__.co_filename).read_bytes()
                                   for f in (_sincos, mass_range))).hexdigest()  # cbkit/_kernels.py, _body_kernels.py
deriv_range, _deriv_parallel, _deriv_one = _make_kernels(_DEPENDS)

_INTS = nb.types.Array(nb.int64, 1, "C", readonly=True)
_LINKS = nb.types.Array(nb.float64, 3, "C", readonly=True)
_COUPLING = nb.types.Array(nb.float64, 2, "C", readonly=True)
_OUT2 = nb.types.Array(nb.float64, 2, "C")
_VEC = nb.types.Array(nb.float64, 1, "C")
_ONE_SIGNATURE = nb.int64(_INTS, _LINKS, nb.float64, nb.float64, _COUPLING, _VEC, _VEC, _VEC, nb.boolean, _OUT2, _OUT2,
                          _OUT2)
_ONE: list = []


def deriv_one():
    """The dispatcher of the lean single state (``deriv_one`` above) for cbkit's own arrays
    and writable float64 C vectors (anything else is a TypeError at the call and
    the caller takes its checked path), compiled (or loaded from the cache) on first use."""
    if not _ONE:
        _ONE.append(nb.njit(_ONE_SIGNATURE, fastmath={"contract"}, cache=True)(_deriv_one))
    return _ONE[0]


def deriv_batch(ints, L, g: float, mp: float, C, q, qd, third, fd: bool, D1, D2, Minv, ok, threads: int = 1) -> None:
    """:func:`deriv_range` over N checked states, on ``threads`` threads (as many chunks,
    each with its own scratch); one thread, or fewer than two states a thread, in the
    calling thread."""
    N = q.shape[0]
    args = (ints, L, float(g), float(mp), C, q, qd, third, bool(fd), D1, D2, Minv, ok)
    if threads > 1 and N >= 2 * threads:
        before = nb.get_num_threads()
        if threads != before:
            nb.set_num_threads(threads)
        try:
            _deriv_parallel(threads, *args)
        finally:
            if threads != before:
                nb.set_num_threads(before)
    else:
        deriv_range(0, N, *args)


def derivative_arrays(robot) -> tuple:
    """What the kernels take besides the states, per robot (the caller keeps it): ``(ints,
    L, gravity, payload, C, nv)``, the chain the dynamics run on
    (:func:`cbkit.chain.dynamics_chain` of the robot's tree) and mimic joints' ``G | b |
    G_v`` (:func:`cbkit._body_kernels.mass_coupling`; no rows without)."""
    from ._body_kernels import mass_coupling
    from .chain import dynamics_chain

    chain = dynamics_chain(robot.uncoupled)
    coupling = (robot.coupling, robot.velocity_coupling) if robot.coupled else (None, None)
    C = mass_coupling(robot.nq, robot.nv, chain.dof, *coupling)
    return chain.ints, chain.links, float(robot.gravity), float(robot.payload), C, robot.nv
