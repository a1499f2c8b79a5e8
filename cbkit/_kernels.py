"""Compiled kernels (numba) for batched kinematics and exact recursive dynamics.

The reference path of cbkit is numpy (``kinematics.py``: the thesis' derivative matrices;
``dynamics.py``). These kernels compute the same quantities state by state in compiled
loops, and the tests hold both paths equal to 1e-12.

How the module is built, top to bottom:

* **The layout** (from :mod:`cbkit.chain`, its one statement): a robot is two arrays,
  ``ints`` (joint codes, offsets, parents) and ``links`` (the constant part of every C-B
  factor); only the joint's own motion (``Rz(theta)``, ``Ry(phi)``, ``Tz(h)``, a U
  joint's ``Rx(alpha)``, a free joint's pose) is formed here.
* **The joint model**: what an algorithm asks of a joint (its variables, its motion
  subspace, the point it turns about, its generalized force, its motion in its own body's
  frame), answered once per joint type (R, P, S with its two stages, X
  free, F fixed, U universal) by the helpers under "the joint model" below; the passes
  ask them.
* **The passes**, each written once for chains and trees (joint i hangs from the tip
  frame of its parent; parents come before children): the forward pass along the tree in
  base axes (:func:`_chain`: frames, rates, centres of mass), the poses alone
  (:func:`_poses_range`), the backward sweep of the wrenches and tau (:func:`_backward`),
  the mass matrix (:func:`_mass_matrix`, a composite-rigid-body algorithm adapted to the
  C-B S joint), the articulated-body algorithm in base axes (:func:`_aba_range`, any
  tree), and, for trees of R, P and F joints, tau and the ABA in the bodies' own frames
  (:func:`_rnea_local_range`, :func:`_aba_local_range`), which need fewer operations.
  The frame convention of each algorithm is chosen by the chain (``Chain.body_frame_tau``,
  ``Chain.joint_frames``), measured in ``docs/performance.md``.
* **The entry points**: ``_<pass>_range(start, stop, ...)`` runs states start..stop-1
  with its own scratch, ``_<pass>_parallel`` runs chunks of them on numba's threads
  (:func:`_run` chooses), the lean single-state kernels (:func:`rnea_one`,
  :func:`rnea_tau_one`) take one fixed signature, and the Python wrappers at the bottom
  (:func:`fk_frames`, :func:`rnea`, :func:`mass_matrix`, ...) are what the rest of cbkit
  calls.

Why it is written as it is (the measurements are in ``docs/performance.md``,
"What made it fast"): every array is indexed in place, never sliced into views, and the per-state
passes are inlined into each entry point at numba's IR level (``inline="always"``),
because numba takes and drops a reference count on an array each time a view or a callee
binds it; the small helpers are ordinary compiled functions that LLVM inlines. The sines
and cosines of a block of 64 states come from one vectorized pass (:func:`_block_trig`),
in the lean single state too, so that a state alone and in a batch agree to the bit.
Every kernel is compiled with ``fastmath={"contract"}`` and no other fast-math licence
(LLVM may fuse a multiply and an add into one FMA; NaN, infinities and signed zeros
kept). Compiled code is cached on disk (``cache=True``): only the first process on a
machine pays the compile time (``cbkit.cli.first_run`` says so before a command compiles).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .chain import COM, F_, IB, KR, KT, P_, R_, RZ0, S_, SCALARS, U_, WORK_ROWS, X_  # noqa: F401  (the layout, one place)

__all__ = ["fk_frames", "rnea", "rnea_one", "rnea_tau_one", "mass_matrix", "forward_dynamics", "articulated_body",
           "end_effector_positions"]

PARALLEL_MIN = 4096  # states from which the two-thread kernels pay off
QUATERNION_LEAN = 1.9e-6  # |norm^2 - 1| of a free root's quaternion the lean single state takes (see _lean_q)


# The layout of ``links`` and the joint codes come from cbkit.chain, their one statement
# (a link of ``links`` is (LINK_ROWS, 3): after_motion's rotation and translation, a P
# joint's Rz(theta), centre of mass, inertia tensor, then (S joint's a, mass, U joint's h)).
# A frame of ``work`` (n+1, WORK_ROWS, 3): frame i's R (3 rows), origin p, angular velocity w,
# origin velocity v, angular acceleration al, origin acceleration a; then body i's R (3
# rows), w, al, centre of mass p, v, a, an S joint's body y axis, and the body origin;
# then the force and the moment (about the link's tip, frame i+1's origin) that the
# joints hanging from link i and the payload exert on it, summed by the backward sweep.
RF, PF, WF, VF, ALF, AF, RB, WB, ALB, PC, VC, AC, YV, PB, FA, MA = 0, 3, 4, 5, 6, 7, 8, 11, 12, 13, 14, 15, 16, 17, 18, 19
# The joint-frame inverse dynamics (:func:`_rnea_local_range`) reads the same scratch by
# other rows of link i: the inertia about the body origin, the body in its parent's frame
# (E, r), velocity, acceleration, force, first moment and mass (body axes).
LIO, LX, LV, LA, LF, LH, LOCAL_ROWS = 0, 3, 7, 9, 11, 13, 15
# ``ints`` is (4 n,): joint codes, each joint's first index in q, each joint's parent link
# (-1: the base), each joint's first index in qd, qdd and tau (past a free joint's 7 in q
# and 6 in qd, one less than in q). Joint i's frame is the tip frame of its parent, W[par[i] + 1]: a chain
# is the tree whose parents are i - 1, and every kernel below walks trees.
# The per-state passes (_chain, _backward, _mass_matrix) read ``ints`` itself (joint i's
# code ints[i], offsets ints[n + i], parent ints[2 n + i], velocity offset ints[3 n + i]):
# each array an IR-inlined pass is given costs a reference count taken and dropped at every
# call, and with the four views (jt, qoff, par, voff) instead, FK, ID and the CRBA ran 5-12 %
# slower.
# Every array is indexed in place (A[i, row, c]), never sliced into views: a numba view
# costs more than the arithmetic of a link.


@nb.njit(fastmath={"contract"}, cache=True)
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@nb.njit(fastmath={"contract"}, cache=True)
def _axpy(a, x, y):
    """a * x + y for 3-tuples."""
    return (a * x[0] + y[0], a * x[1] + y[1], a * x[2] + y[2])


@nb.njit(fastmath={"contract"}, cache=True)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@nb.njit(fastmath={"contract"}, cache=True)
def _get(A, i, row):
    """Row ``row`` of block i as a 3-tuple."""
    return (A[i, row, 0], A[i, row, 1], A[i, row, 2])


@nb.njit(fastmath={"contract"}, cache=True)
def _put(A, i, row, v):
    A[i, row, 0], A[i, row, 1], A[i, row, 2] = v[0], v[1], v[2]


@nb.njit(fastmath={"contract"}, cache=True)
def _col(A, i, row, c):
    """Column c of the 3x3 matrix in rows row..row+2 of block i."""
    return (A[i, row, c], A[i, row + 1, c], A[i, row + 2, c])


@nb.njit(fastmath={"contract"}, cache=True)
def _mv(A, i, row, x):
    """(3x3 matrix at rows row..row+2 of block i) @ x."""
    return (A[i, row, 0] * x[0] + A[i, row, 1] * x[1] + A[i, row, 2] * x[2],
            A[i, row + 1, 0] * x[0] + A[i, row + 1, 1] * x[1] + A[i, row + 1, 2] * x[2],
            A[i, row + 2, 0] * x[0] + A[i, row + 2, 1] * x[1] + A[i, row + 2, 2] * x[2])


@nb.njit(fastmath={"contract"}, cache=True)
def _mtv(A, i, row, x):
    """(3x3 matrix at rows row..row+2 of block i)^T @ x."""
    return (A[i, row, 0] * x[0] + A[i, row + 1, 0] * x[1] + A[i, row + 2, 0] * x[2],
            A[i, row, 1] * x[0] + A[i, row + 1, 1] * x[1] + A[i, row + 2, 1] * x[2],
            A[i, row, 2] * x[0] + A[i, row + 1, 2] * x[1] + A[i, row + 2, 2] * x[2])


@nb.njit(fastmath={"contract"}, cache=True)
def _mm(out, io, ro, A, ia, ra, B, ib, rb):
    """out[io, ro:ro+3] = A[ia, ra:ra+3] @ B[ib, rb:rb+3] (3x3 blocks)."""
    for r in range(3):
        a0, a1, a2 = A[ia, ra + r, 0], A[ia, ra + r, 1], A[ia, ra + r, 2]
        for c in range(3):
            out[io, ro + r, c] = a0 * B[ib, rb, c] + a1 * B[ib, rb + 1, c] + a2 * B[ib, rb + 2, c]


@nb.njit(fastmath={"contract"}, cache=True)
def _quaternion_rows(X, i, o, qx, qy, qz, qw):
    """The rotation of the quaternion (qx, qy, qz, qw), normalized, into rows o..o+2 of
    X[i]: a free joint's body axes in the base frame."""
    nn = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    qx, qy, qz, qw = qx / nn, qy / nn, qz / nn, qw / nn
    X[i, o, 0], X[i, o, 1], X[i, o, 2] = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)
    X[i, o + 1, 0], X[i, o + 1, 1], X[i, o + 1, 2] = 2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)
    X[i, o + 2, 0], X[i, o + 2, 1], X[i, o + 2, 2] = 2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)


# -- the joint model ---------------------------------------------------------------------
# What every algorithm asks of a joint, answered here once per joint type (R, P, S with
# its two stages, X free, F fixed, U universal); the passes below ask these and do not switch on the
# type themselves (the exceptions, named where they are: the S joint's second stage, which
# moves other bodies than its own; the placement in :func:`_chain` and :func:`_poses_range`,
# whose per-type code stays in the pass: as a helper, IR-inlined or not, it cost 1.3-2.2x,
# docs/performance.md; and, for the same reason, the CRBA's and the ABA's per-type terms:
# fixed joints skipped, a P or U joint's lever arm, a free root's or a U joint's velocity
# product):
#   _nvel            a joint's entries of qd, qdd and tau;
#   _axis            base axes: the motion subspace, variable a's unit axis and whether it
#                    turns (about a line through the joint's point) or slides;
#   _joint_point     the point a joint turns about (J_i; a free joint's body origin);
#   _column          the unit twist of variable a at any point (motion subspace, 6-vector);
#   _tip_column      the S joint's second stage: phi's unit twist of the tip body its
#                    children hang from (eq. 2.10; for other joints it is _column);
#   _project         S^T f: variable a's generalized force from the joint's wrench;
#   _axis_point      a point on variable a's axis (a U joint's alpha: its cross);
#   _u_velocity_product  a U joint's share of the base-frame ABA's c = dS/dt qd;
#   _aba_one_column  the ABA's step of one column (R, P, an S joint's theta);
#   _body_frames, _local_axis, _local_motion, _body_in_parent
#                    the bodies' own frames (R, P, F; X for tau): whether a joint takes
#                    them, the subspace's one unit entry, the velocity and its
#                    velocity-product term, the body in its parent.


@nb.njit(fastmath={"contract"}, cache=True)
def _nvel(typ):
    """Entries of qd, qdd and tau of a joint type."""
    return 6 if typ == X_ else (2 if typ == S_ or typ == U_ else (0 if typ == F_ else 1))


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _axis(ints, W, i, a):
    """Variable a of joint i (0 <= a < _nvel), from the frames of :func:`_chain` in W:
    ``(turns, u)``, u its unit axis in base axes, ``turns`` True for a rotation about the
    line through :func:`_joint_point` along u, False for a translation along u. R, and an
    S joint's theta: the joint frame's z; an S joint's phi: link i's body y axis (it turns
    link i alone: :func:`_tip_column` for its children); P: z; X: along the body's axes,
    then about them; U: theta about z, alpha about the body's x axis (through
    :func:`_axis_point`)."""
    typ = ints[i]
    if typ == X_:
        return a >= 3, _col(W, i, RB, a % 3)
    if a == 1:
        if typ == S_:
            return True, _get(W, i, YV)
        if typ == U_:
            return True, _col(W, i, RB, 0)
    o = ints[2 * (ints.shape[0] >> 2) + i] + 1  # ints is (4 n,): a shift, not a division, at every call
    return typ != P_, _col(W, o, RF, 2)


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _joint_point(ints, W, i):
    """The point joint i's rotations are about, base frame: J_i, its frame's origin; a free
    joint's body origin r_i."""
    if ints[i] == X_:
        return _get(W, i, PB)
    return _get(W, ints[2 * (ints.shape[0] >> 2) + i] + 1, PF)


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _axis_point(ints, W, i, a):
    """A point on the line variable a of joint i turns about, base frame: :func:`_joint_point`,
    but a U joint's alpha, whose axis crosses z_i at the body origin J_i + h z_i."""
    if a == 1 and ints[i] == U_:
        return _get(W, i, PB)
    return _joint_point(ints, W, i)


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _column(ints, W, i, a, p0):
    """The unit twist variable a of joint i gives link i's body: (angular, then the linear
    velocity of the point p0), base axes [per rad or m]: (u, (J - p0) x u) for a rotation
    about u through J (:func:`_axis`, :func:`_axis_point`), (0, u) for a translation."""
    turns, u = _axis(ints, W, i, a)
    if not turns:
        return 0.0, 0.0, 0.0, u[0], u[1], u[2]
    j = _axis_point(ints, W, i, a)
    v = _cross((j[0] - p0[0], j[1] - p0[1], j[2] - p0[2]), u)
    return u[0], u[1], u[2], v[0], v[1], v[2]


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _tip_column(ints, L, W, i):
    """An S joint's second stage: the unit twist phi gives the tip body (frame i+1 and the
    links hanging from it), (0, y x (J_{i+1} - J_i)): phi only translates it (eq. 2.10)."""
    v = _cross(_get(W, i, YV), _tip_offset(ints, L, W, i))
    return 0.0, 0.0, 0.0, v[0], v[1], v[2]


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _project(ints, W, i, a, Fi, Mi, Mn):
    """Variable a's generalized force: its unit axis (:func:`_axis`) against the wrench
    joint i transmits, the force Fi and the moment Mi about :func:`_joint_point` (a
    rotation takes the moment, a translation the force). An S joint's phi turns link i
    alone (:func:`_column`) and translates its children (:func:`_tip_column`), which comes
    to (Mi - Mn) . y with Mn the children's moment about J_{i+1}. A U joint's alpha takes
    the moment about its axis' point (:func:`_axis_point`): Mi - (C - J_i) x Fi."""
    turns, u = _axis(ints, W, i, a)
    if a == 1:
        if ints[i] == S_:
            return _dot((Mi[0] - Mn[0], Mi[1] - Mn[1], Mi[2] - Mn[2]), u)
        if ints[i] == U_:
            c, j = _get(W, i, PB), _joint_point(ints, W, i)
            m = _axpy(-1.0, _cross((c[0] - j[0], c[1] - j[1], c[2] - j[2]), Fi), Mi)
            return _dot(m, u)
    return _dot(Mi, u) if turns else _dot(Fi, u)


@nb.njit(fastmath={"contract"}, cache=True)
def _body_frames(typ):
    """Whether the bodies' own-frame passes take the joint (:func:`_rnea_local_range`: R, P,
    F and a free root X; ``cbkit.chain.Chain.body_frame_tau`` says the same of a chain);
    an S or U joint has more than one unit entry or a subspace that moves in its body."""
    return typ == R_ or typ == P_ or typ == F_ or typ == X_


@nb.njit(fastmath={"contract"}, cache=True)
def _local_axis(typ):
    """The bodies' own frames (R, P, F joints): the one unit entry of the joint's motion
    subspace in its body's spatial 6-vector (angular, linear): R 2 (about z), P 5 (along
    z), F -1 (none)."""
    return 2 if typ == R_ else (5 if typ == P_ else -1)


@nb.njit(fastmath={"contract"}, cache=True)
def _local_motion(typ, w0, w1, w2, v0, v1, v2, x):
    """The bodies' own frames: a joint's rate x (its qd entry) added to the parent's motion
    (w, v) seen in the body, and the velocity-product term c = (w, v) x_m (S x) the
    acceleration gains (R: S = angular z; P: linear z; F: no motion). Returns the body's
    (w, v), then c."""
    if typ == R_:
        return w0, w1, w2 + x, v0, v1, v2, w1 * x, -w0 * x, 0.0, v1 * x, -v0 * x, 0.0
    if typ == P_:
        return w0, w1, w2, v0, v1, v2 + x, 0.0, 0.0, 0.0, w1 * x, -w0 * x, 0.0
    return w0, w1, w2, v0, v1, v2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _chain(ints, L, q, qd, qdd, W, with_com=True, rates=True, place=True, accelerations=True, T=None, at=0, path=None):
    """One state along the tree into ``work`` W: frames 0..n (R, p, w, v, al, a), bodies
    0..n-1 (R, w, al), centres of mass (p, v, a) unless ``with_com`` is False, each S
    joint's body y axis. Joint i starts from its parent's tip frame; parents come before
    their children, so one forward pass serves. Without ``rates`` only rotations and
    positions (qd, qdd unread; the rows of rates left as they were). Without ``place`` a
    free root's body sits at the world origin: the dynamics do not depend on where the
    robot stands (gravity is uniform), and positions near the origin keep every digit of
    a robot 100 km away. Without ``accelerations`` (the ABA's pass, which needs the
    velocities only) the accelerations are neither computed nor written (qdd unread).
    ``T``, ``at``: the state's sines and cosines in a block of :func:`_block_trig` (entry
    k at T[:, at + k]); without, libm's per joint. ``path``: the links to compute,
    ascending, each with its parents among them (one frame's path from the base,
    :func:`cbkit._ik_kernels.frames`); the others' rows are left as they were. None
    (every call but the one-frame kernels'): all."""
    n = L.shape[0]
    zero = (0.0, 0.0, 0.0)
    for r in range(3):
        for c in range(3):
            W[0, RF + r, c] = 1.0 if r == c else 0.0
        W[0, PF, r] = W[0, WF, r] = W[0, VF, r] = W[0, ALF, r] = W[0, AF, r] = 0.0
    for ii in range(n if path is None else path.shape[0]):
        i = ii if path is None else path[ii]
        k, kv = ints[n + i], ints[3 * n + i]
        typ = ints[i]
        o = ints[2 * n + i] + 1  # the joint's frame
        z = _col(W, o, RF, 2)
        w, al = _get(W, o, WF), _get(W, o, ALF)
        p, v, a = _get(W, o, PF), _get(W, o, VF), _get(W, o, AF)
        if typ == R_ or typ == S_:
            thd, thdd = qd[kv], qdd[kv]
            if T is None:
                c, s = np.cos(q[k]), np.sin(q[k])
            else:
                c, s = T[1, at + k], T[0, at + k]
            for r in range(3):  # R Rz(theta)
                x, y = W[o, RF + r, 0], W[o, RF + r, 1]
                W[i, RB + r, 0] = c * x + s * y
                W[i, RB + r, 1] = -s * x + c * y
                W[i, RB + r, 2] = W[o, RF + r, 2]
            w1, al1 = zero, zero
            if rates:
                w1 = _axpy(thd, z, w)
                if accelerations:
                    al1 = _axpy(thdd, z, _axpy(1.0, _cross(w, (thd * z[0], thd * z[1], thd * z[2])), al))
            if typ == S_:
                phd, phdd = qd[kv + 1], qdd[kv + 1]
                y = _col(W, i, RB, 1)
                _put(W, i, YV, y)
                _mm(W, i + 1, RF, W, i, RB, L, i, KR)  # the tip: R Rz(theta) Rx(alpha) Ry(beta)
                if T is None:
                    c2, s2 = np.cos(q[k + 1]), np.sin(q[k + 1])
                else:
                    c2, s2 = T[1, at + k + 1], T[0, at + k + 1]
                for r in range(3):  # then Ry(phi) for the body
                    x0, x2 = W[i, RB + r, 0], W[i, RB + r, 2]
                    W[i, RB + r, 0] = c2 * x0 - s2 * x2
                    W[i, RB + r, 2] = s2 * x0 + c2 * x2
                wbv, albv = zero, zero
                if rates:
                    wbv = _axpy(phd, y, w1)
                    if accelerations:
                        albv = _axpy(phdd, y, _axpy(1.0, _cross(w1, (phd * y[0], phd * y[1], phd * y[2])), al1))
                wtip, altip = w1, al1
                aS = L[i, SCALARS, 0]
                d = (aS * W[i, RB, 2], aS * W[i, RB + 1, 2], aS * W[i, RB + 2, 2])
            else:
                wbv, albv = w1, al1
                wtip, altip = w1, al1
                _mm(W, i + 1, RF, W, i, RB, L, i, KR)
                d = _mv(W, i, RB, _get(L, i, KT))
            pb, vb, ab = p, v, a
        elif typ == U_:  # R Rz(theta) Tz(h) Rx(alpha): about z_i, then about the body's x through the cross p + h z
            c, s, c2, s2 = ((np.cos(q[k]), np.sin(q[k]), np.cos(q[k + 1]), np.sin(q[k + 1])) if T is None else
                            (T[1, at + k], T[0, at + k], T[1, at + k + 1], T[0, at + k + 1]))
            for r in range(3):
                x, y, zr = W[o, RF + r, 0], W[o, RF + r, 1], W[o, RF + r, 2]
                y1 = -s * x + c * y
                W[i, RB + r, 0] = c * x + s * y
                W[i, RB + r, 1] = c2 * y1 + s2 * zr
                W[i, RB + r, 2] = c2 * zr - s2 * y1
            dz = (L[i, SCALARS, 2] * z[0], L[i, SCALARS, 2] * z[1], L[i, SCALARS, 2] * z[2])  # h z
            pb, xb = _axpy(1.0, dz, p), _col(W, i, RB, 0)
            wbv, albv, vb, ab = zero, zero, zero, zero
            if rates:
                thd, ald = qd[kv], qd[kv + 1]
                w1 = _axpy(thd, z, w)
                wbv = _axpy(ald, xb, w1)
                vb = _axpy(1.0, _cross(w, dz), v)
                if accelerations:
                    al1 = _axpy(qdd[kv], z, _axpy(1.0, _cross(w, (thd * z[0], thd * z[1], thd * z[2])), al))
                    albv = _axpy(qdd[kv + 1], xb, _axpy(1.0, _cross(w1, (ald * xb[0], ald * xb[1], ald * xb[2])), al1))
                    ab = _axpy(1.0, _cross(w, _cross(w, dz)), _axpy(1.0, _cross(al, dz), a))
            wtip, altip = wbv, albv
            _mm(W, i + 1, RF, W, i, RB, L, i, KR)
            d = _mv(W, i, RB, _get(L, i, KT))
        elif typ == P_:
            h, hd, hdd = q[k], qd[kv], qdd[kv]
            _mm(W, i, RB, W, o, RF, L, i, RZ0)
            wbv, albv = w, al
            wtip, altip = w, al
            dz = (h * z[0], h * z[1], h * z[2])
            pb = _axpy(1.0, dz, p)
            vb, ab = zero, zero
            if rates:
                vb = _axpy(hd, z, _axpy(1.0, _cross(w, dz), v))
                if accelerations:
                    wz = _cross(w, (hd * z[0], hd * z[1], hd * z[2]))
                    ab = _axpy(hdd, z, _axpy(2.0, wz, _axpy(1.0, _cross(w, _cross(w, dz)), _axpy(1.0, _cross(al, dz), a))))
            _mm(W, i + 1, RF, W, i, RB, L, i, KR)
            d = _mv(W, i, RB, _get(L, i, KT))
        elif typ == X_:  # a free joint: the body's pose from (x, y, z, qx, qy, qz, qw), its rates in its frame
            _quaternion_rows(W, i, RB, q[k + 3], q[k + 4], q[k + 5], q[k + 6])
            pb = (q[k], q[k + 1], q[k + 2]) if place else zero
            wbv, albv, vb, ab = zero, zero, zero, zero
            if rates:
                vl, wl = (qd[kv], qd[kv + 1], qd[kv + 2]), (qd[kv + 3], qd[kv + 4], qd[kv + 5])
                al_l = (qdd[kv], qdd[kv + 1], qdd[kv + 2])
                wbv, vb = _mv(W, i, RB, wl), _mv(W, i, RB, vl)
                albv = _mv(W, i, RB, (qdd[kv + 3], qdd[kv + 4], qdd[kv + 5]))
                ab = _mv(W, i, RB, _axpy(1.0, _cross(wl, vl), al_l))  # classical: R (dv/dt + w x v), body axes
            wtip, altip = wbv, albv
            _mm(W, i + 1, RF, W, i, RB, L, i, KR)
            d = _mv(W, i, RB, _get(L, i, KT))
        else:  # F: the body frame is frame i
            for r in range(3):
                for cc in range(3):
                    W[i, RB + r, cc] = W[o, RF + r, cc]
            wbv, albv = w, al
            wtip, altip = w, al
            pb, vb, ab = p, v, a
            _mm(W, i + 1, RF, W, i, RB, L, i, KR)
            d = _mv(W, i, RB, _get(L, i, KT))
        _put(W, i, PB, pb)
        _put(W, i + 1, PF, _axpy(1.0, d, pb))
        if with_com:
            rc = _mv(W, i, RB, _get(L, i, COM))
            _put(W, i, PC, _axpy(1.0, rc, pb))
            if rates:
                _put(W, i, VC, _axpy(1.0, _cross(wbv, rc), vb))
                if accelerations:
                    _put(W, i, AC, _axpy(1.0, _cross(wbv, _cross(wbv, rc)), _axpy(1.0, _cross(albv, rc), ab)))
        if rates:
            _put(W, i, WB, wbv)
            _put(W, i + 1, VF, _axpy(1.0, _cross(wbv, d), vb))
            _put(W, i + 1, WF, wtip)
            if accelerations:
                _put(W, i, ALB, albv)
                _put(W, i + 1, AF, _axpy(1.0, _cross(wbv, _cross(wbv, d)), _axpy(1.0, _cross(albv, d), ab)))
                _put(W, i + 1, ALF, altip)


@nb.njit(fastmath={"contract"}, cache=True)
def _scratch(n):
    return np.empty((n + 1, WORK_ROWS, 3))


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _backward(ints, L, g, mp, W, tau, F, M, keep):
    """The backward sweep of one state: joint wrenches about J_i (into F, M (n, 3) when
    ``keep``) and tau, from the leaves and the payload (on link n, at its tip) to the base.
    Each link's wrench is added to its parent's sums (rows FA, MA): children have larger
    indices than their parents, so one pass from the last link serves the whole tree."""
    n = L.shape[0]
    for i in range(n):
        for r in range(3):
            W[i, FA, r] = 0.0
            W[i, MA, r] = 0.0
    W[n - 1, FA, 0], W[n - 1, FA, 1], W[n - 1, FA, 2] = mp * W[n, AF, 0], mp * W[n, AF, 1], mp * (W[n, AF, 2] + g)
    for i in range(n - 1, -1, -1):
        o = ints[2 * n + i] + 1
        # the point moments are taken about: J_i, the joint's frame origin; for a free joint
        # its body's origin (about the world origin a robot far away would lose its digits)
        jx, jy, jz = _joint_point(ints, W, i)
        m = L[i, SCALARS, 1]
        f = (m * W[i, AC, 0], m * W[i, AC, 1], m * (W[i, AC, 2] + g))
        wl = _mtv(W, i, RB, _get(W, i, WB))  # body components
        al = _mtv(W, i, RB, _get(W, i, ALB))
        Iw = _mv(L, i, IB, wl)
        nw = _mv(W, i, RB, _axpy(1.0, _mv(L, i, IB, al), _cross(wl, Iw)))
        Fn, Mn = _get(W, i, FA), _get(W, i, MA)
        Fi = _axpy(1.0, f, Fn)
        r1 = (W[i + 1, PF, 0] - jx, W[i + 1, PF, 1] - jy, W[i + 1, PF, 2] - jz)
        rc = (W[i, PC, 0] - jx, W[i, PC, 1] - jy, W[i, PC, 2] - jz)
        Mi = _axpy(1.0, nw, _axpy(1.0, _cross(rc, f), _axpy(1.0, _cross(r1, Fn), Mn)))
        if keep:
            F[i, 0], F[i, 1], F[i, 2] = Fi[0], Fi[1], Fi[2]
            M[i, 0], M[i, 1], M[i, 2] = Mi[0], Mi[1], Mi[2]
        k = ints[3 * n + i]
        for a in range(_nvel(ints[i])):  # S^T f (a free joint: the force, then the moment, in its body's axes)
            tau[k + a] = _project(ints, W, i, a, Fi, Mi, Mn)
        if o > 0:  # into the parent's sums: about its tip, which is J_i
            for r in range(3):
                W[o - 1, FA, r] += Fi[r]
                W[o - 1, MA, r] += Mi[r]


@nb.njit(fastmath={"contract"}, cache=True)
def _homogeneous(out, s, i, W, i_w, rot, origin):
    """out[s, i] = the 4x4 frame with rotation rows rot.. and origin row ``origin`` of W."""
    for r in range(3):
        out[s, i, r, 0], out[s, i, r, 1], out[s, i, r, 2] = W[i_w, rot + r, 0], W[i_w, rot + r, 1], W[i_w, rot + r, 2]
        out[s, i, r, 3] = W[i_w, origin, r]
    out[s, i, 3, 0] = out[s, i, 3, 1] = out[s, i, 3, 2] = 0.0
    out[s, i, 3, 3] = 1.0


@nb.njit(fastmath={"contract"}, cache=True)
def _fk_range(start, stop, ints, L, links, q, qd, qdd, H, X, Wf, Hb, Bw, C):
    """States start..stop-1: frames into H (4x4) and X (origin velocity, acceleration);
    with ``links``, in the same pass the frames' angular velocity and acceleration into
    Wf, the body frames into Hb (4x4), the bodies' w, al into Bw and the centres of mass'
    p, v, a into C (without, those four are not read: pass empty arrays). (Poses alone:
    :func:`_poses_range`.)"""
    n, dof = L.shape[0], q.shape[1]
    keep = links
    W = _scratch(n)
    T = _trig_scratch(start, stop, q)
    for s in range(start, stop):
        at = ((s - start) % TRIG_BLOCK) * dof
        if at == 0:
            _block_trig(q, s, min(s + TRIG_BLOCK, stop), T)
        _chain(ints, L, q[s], qd[s], qdd[s], W, with_com=keep, T=T, at=at)
        for i in range(n + 1):
            _homogeneous(H, s, i, W, i, RF, PF)
        for i in range(n + 1):
            for r in range(3):
                X[s, i, 0, r], X[s, i, 1, r] = W[i, VF, r], W[i, AF, r]
        if keep:
            for i in range(n + 1):
                for r in range(3):
                    Wf[s, i, 0, r], Wf[s, i, 1, r] = W[i, WF, r], W[i, ALF, r]
            for i in range(n):
                _homogeneous(Hb, s, i, W, i, RB, PB)
                for r in range(3):
                    Bw[s, i, 0, r], Bw[s, i, 1, r] = W[i, WB, r], W[i, ALB, r]
                    C[s, i, 0, r], C[s, i, 1, r], C[s, i, 2, r] = W[i, PC, r], W[i, VC, r], W[i, AC, r]


@nb.njit(fastmath={"contract"}, cache=True, parallel=True)
def _fk_parallel(chunks, ints, L, links, q, qd, qdd, H, X, Wf, Hb, Bw, C):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _fk_range(c * N // chunks, (c + 1) * N // chunks, ints, L, links, q, qd, qdd, H, X, Wf, Hb, Bw, C)


# sin and cos by fdlibm's method (FreeBSD msun: __ieee754_rem_pio2's medium-size reduction,
# three-part Cody-Waite with pi/2 split as below; __kernel_sin and __kernel_cos polynomials
# on [-pi/4, pi/4]), without branches, so that a loop over many angles vectorizes (glibc's
# sincos is a call LLVM cannot). Within 1 ulp of glibc for |x| < TRIG_LIMIT (the tests hold
# it there); beyond it the callers use libm.
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1, _PIO2_1T = 1.57079632673412561417e+00, 6.07710050650619224932e-11
_PIO2_2, _PIO2_2T = 6.07710050630396597660e-11, 2.02226624879595063154e-21
_PIO2_3, _PIO2_3T = 2.02226624871116645580e-21, 8.47842766036889956997e-32
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
#: |angle| [rad] below which :func:`_sincos` is used (fdlibm's medium reduction holds to 2^19 pi/2)
TRIG_LIMIT = 1.0e6


@nb.njit(cache=True)  # no contraction: the reduction's error terms must round as written
def _sincos(x):
    """(sin x, cos x) [x in rad, |x| < TRIG_LIMIT], without branches: x reduced by the nearest
    multiple n of pi/2 to y0 + y1 in [-pi/4, pi/4], the two kernels' polynomials, the
    quadrant n mod 4 choosing and signing them."""
    fn = np.rint(x * _INVPIO2)
    r = x - fn * _PIO2_1
    t = r
    w = fn * _PIO2_2
    r = t - w
    w = fn * _PIO2_2T - ((t - r) - w)
    t = r
    w = fn * _PIO2_3
    r = t - w
    w = fn * _PIO2_3T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w
    z = y0 * y0
    zz = z * z
    v = z * y0
    rs = _S2 + z * (_S3 + z * _S4) + z * zz * (_S5 + z * _S6)
    sn = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * _S1)
    rc = z * (_C1 + z * (_C2 + z * _C3)) + zz * zz * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w2 = 1.0 - hz
    cs = w2 + (((1.0 - w2) - hz) + (z * rc - y0 * y1))
    n = np.int64(fn) & 3
    so = cs if (n & 1) == 1 else sn
    co = sn if (n & 1) == 1 else cs
    so = -so if (n & 2) == 2 else so
    co = -co if ((n + 1) & 2) == 2 else co
    return so, co


#: states whose sines and cosines the kernels compute in one vectorized pass (:func:`_block_trig`)
TRIG_BLOCK = 64


@nb.njit(fastmath={"contract"}, cache=True)
def _trig_into(flat, first, m, T):
    """Sines (T[0, :m]) and cosines (T[1, :m]) of flat[first:first + m]: :func:`_sincos`
    in one loop that LLVM vectorizes, libm beyond ``TRIG_LIMIT``."""
    for t in range(m):
        T[0, t], T[1, t] = _sincos(flat[first + t])
    for t in range(m):
        x = flat[first + t]
        if not abs(x) < TRIG_LIMIT:
            T[0, t], T[1, t] = np.sin(x), np.cos(x)


@nb.njit(fastmath={"contract"}, cache=True)
def _block_trig(q, b0, b1, T):
    """Sines (T[0]) and cosines (T[1]) of every entry of states b0..b1-1 of q (N, dof),
    in q's order (entry k of state s at (s - b0) dof + k), by :func:`_trig_into`. Called
    once a block, so its view and reference counts cost nothing a state. The kernels read
    the entries of angles (R joints, an S joint's two) and ignore the rest. Each kernel
    writes out the three lines that find a state's offset and start a block: as a helper
    called every state (plain or IR-inlined), T3 tau went 0.21 -> 0.23 us and forward
    dynamics 0.61 -> 0.64."""
    dof = q.shape[1]
    _trig_into(q.reshape(-1), b0 * dof, (b1 - b0) * dof, T)


@nb.njit(fastmath={"contract"}, cache=True)
def _trig_scratch(start, stop, q):
    """The scratch :func:`_block_trig` fills: (2, states of one block x dof)."""
    return np.empty((2, min(TRIG_BLOCK, stop - start) * q.shape[1]))


@nb.njit(fastmath={"contract"}, cache=True)
def _poses_range(start, stop, ints, L, q, H):
    """States start..stop-1: the frames alone into H (N, n+1, 4, 4), base frame [m]. The
    same product as :func:`_chain` (the tests hold them equal), written for poses only:
    each frame built in place in H from its parent's frame there (no scratch, no copy),
    the sines and cosines of a block of states computed first (:func:`_block_trig`). A
    joint's body frame goes into its tip frame's slot, which the tip then overwrites row
    by row."""
    n, dof = L.shape[0], q.shape[1]
    T = _trig_scratch(start, stop, q)
    for s in range(start, stop):
        at = ((s - start) % TRIG_BLOCK) * dof
        if at == 0:
            _block_trig(q, s, min(s + TRIG_BLOCK, stop), T)
        for r in range(4):
            for c in range(4):
                H[s, 0, r, c] = 1.0 if r == c else 0.0
        for i in range(n):
            typ, k, o, j = ints[i], ints[n + i], ints[2 * n + i] + 1, i + 1
            if typ == R_ or typ == S_:  # R Rz(theta)
                c, sg = T[1, at + k], T[0, at + k]
                for r in range(3):
                    x, y = H[s, o, r, 0], H[s, o, r, 1]
                    H[s, j, r, 0] = c * x + sg * y
                    H[s, j, r, 1] = c * y - sg * x
                    H[s, j, r, 2] = H[s, o, r, 2]
                    H[s, j, r, 3] = H[s, o, r, 3]
            elif typ == U_:  # R Rz(theta) Rx(alpha), the origin moved the constant h along z
                c, sg, c2, s2 = T[1, at + k], T[0, at + k], T[1, at + k + 1], T[0, at + k + 1]
                h = L[i, SCALARS, 2]
                for r in range(3):
                    x, y, z = H[s, o, r, 0], H[s, o, r, 1], H[s, o, r, 2]
                    y1 = c * y - sg * x
                    H[s, j, r, 0] = c * x + sg * y
                    H[s, j, r, 1] = c2 * y1 + s2 * z
                    H[s, j, r, 2] = c2 * z - s2 * y1
                    H[s, j, r, 3] = H[s, o, r, 3] + h * z
            elif typ == P_:  # R Rz(theta), the origin moved h along z
                h = q[s, k]
                for r in range(3):
                    x, y, z = H[s, o, r, 0], H[s, o, r, 1], H[s, o, r, 2]
                    for c in range(3):
                        H[s, j, r, c] = x * L[i, RZ0, c] + y * L[i, RZ0 + 1, c] + z * L[i, RZ0 + 2, c]
                    H[s, j, r, 3] = H[s, o, r, 3] + h * z
            elif typ == X_:  # a free joint: (x, y, z, qx, qy, qz, qw)
                _quaternion_rows(H[s], j, 0, q[s, k + 3], q[s, k + 4], q[s, k + 5], q[s, k + 6])
                for r in range(3):
                    H[s, j, r, 3] = q[s, k + r]
            else:  # F: the parent's frame
                for r in range(3):
                    for c in range(4):
                        H[s, j, r, c] = H[s, o, r, c]
            # the tip: the body frame (an S joint's before Ry(phi)) times after_motion; its origin
            # the body's plus after_motion's offset, an S joint's a (sin phi, 0, cos phi) instead
            t0, t1, t2 = L[i, KT, 0], L[i, KT, 1], L[i, KT, 2]
            if typ == S_:
                a = L[i, SCALARS, 0]
                t0, t1, t2 = a * T[0, at + k + 1], 0.0, a * T[1, at + k + 1]
            for r in range(3):
                x, y, z = H[s, j, r, 0], H[s, j, r, 1], H[s, j, r, 2]
                for c in range(3):
                    H[s, j, r, c] = x * L[i, KR, c] + y * L[i, KR + 1, c] + z * L[i, KR + 2, c]
                H[s, j, r, 3] += x * t0 + y * t1 + z * t2
            H[s, j, 3, 0] = H[s, j, 3, 1] = H[s, j, 3, 2] = 0.0
            H[s, j, 3, 3] = 1.0


@nb.njit(fastmath={"contract"}, cache=True, parallel=True)
def _poses_parallel(chunks, ints, L, q, H):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _poses_range(c * N // chunks, (c + 1) * N // chunks, ints, L, q, H)


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _rnea_states(start, stop, ints, L, g, mp, q, qd, qdd, tau, F, M, wrenches):
    """The base-frame inverse dynamics of states start..stop-1 (:func:`_chain`, then
    :func:`_backward`): tau, and with ``wrenches`` the joint wrenches into F, M."""
    n, dof = L.shape[0], q.shape[1]
    W = _scratch(n)
    none = np.empty((0, 3))
    T = _trig_scratch(start, stop, q)
    for s in range(start, stop):
        at = ((s - start) % TRIG_BLOCK) * dof
        if at == 0:
            _block_trig(q, s, min(s + TRIG_BLOCK, stop), T)
        _chain(ints, L, q[s], qd[s], qdd[s], W, place=False, T=T, at=at)
        _backward(ints, L, g, mp, W, tau[s], F[s] if wrenches else none, M[s] if wrenches else none, wrenches)


@nb.njit(fastmath={"contract"}, cache=True)
def _rnea_range(start, stop, ints, L, g, mp, q, qd, qdd, tau, F, M):
    """States start..stop-1: tau (N, nv) and the joint wrenches F, M (N, n, 3) about J_i,
    base frame, by the base-frame pass."""
    _rnea_states(start, stop, ints, L, g, mp, q, qd, qdd, tau, F, M, True)


@nb.njit(fastmath={"contract"}, cache=True)
def _rnea_tau_range(start, stop, ints, L, g, mp, q, qd, qdd, tau):
    """:func:`_rnea_range` without the wrenches: tau alone by the base-frame pass (the
    trees :func:`_rnea_local_range` does not take: an S joint)."""
    none = np.empty((0, 0, 3))  # the wrenches' place, never written
    _rnea_states(start, stop, ints, L, g, mp, q, qd, qdd, tau, none, none, False)


@nb.njit(fastmath={"contract"}, cache=True, parallel=True)
def _rnea_parallel(chunks, ints, L, g, mp, q, qd, qdd, tau, F, M):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _rnea_range(c * N // chunks, (c + 1) * N // chunks, ints, L, g, mp, q, qd, qdd, tau, F, M)


@nb.njit(fastmath={"contract"}, cache=True, parallel=True)
def _rnea_tau_parallel(chunks, ints, L, g, mp, q, qd, qdd, tau):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _rnea_tau_range(c * N // chunks, (c + 1) * N // chunks, ints, L, g, mp, q, qd, qdd, tau)


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _lean_q(ints, q, nq):
    """Whether a lean single state takes the coordinates q: its length nq, every entry
    finite, a free root's quaternion of unit length (else False, and the caller's checked
    path names the problem). The one lean rule of every compiled single-state entry point
    (this module's, ``_body_kernels``', ``_frame_kernels``', ``_ik_kernels``'): one state
    and a batch accept exactly the same inputs."""
    if q.shape[0] != nq:
        return False
    for k in range(nq):
        if not np.isfinite(q[k]):
            return False
    # a unit quaternion: taken only well inside the checked path's rule (|norm - 1| <= 1e-6,
    # cbkit.state.QUATERNION_TOLERANCE); |norm^2 - 1| <= 1.9e-6 keeps |norm - 1| below 0.95e-6
    # whatever the rounding, and anything else goes to the checked path, which accepts or
    # names it
    if ints[0] == X_ and abs(q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6] - 1.0) > QUATERNION_LEAN:
        return False
    return True


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _takes(ints, L, work, q, qd, qdd, tau):
    """Whether the lean single-state path takes this state: q by :func:`_lean_q`, qd and
    qdd of the chain's velocity length, every entry finite."""
    n = L.shape[0]
    dof = tau.shape[0]
    if work.shape[0] < n + 1 or work.shape[1] < WORK_ROWS:
        raise ValueError("cbkit._kernels: scratch buffer too small for the chain")
    nq = dof + 1 if ints[0] == X_ else dof  # a floating base: one more in q than in qd
    if qd.shape[0] != dof or qdd.shape[0] != dof or not _lean_q(ints, q, nq):
        return False
    for k in range(dof):
        if not (np.isfinite(qd[k]) and np.isfinite(qdd[k])):
            return False
    return True


@nb.njit(fastmath={"contract"}, cache=True)
def _one_state(ints, L, work, g, mp, q, qd, qdd, tau, F, M, keep):
    """One state by the base-frame pass (:func:`_chain`, :func:`_backward`) into tau and,
    with ``keep``, the wrenches F, M. A compiled function of its own (not inlined), which
    both lean entry points call: compiled once (4 s), not in each (``keep`` is passed as
    a run-time value, so that numba does not compile one version a literal). Its sines
    and cosines as the batched kernels take them (the same bits)."""
    T = np.empty((2, q.shape[0]))
    _trig_into(q, 0, q.shape[0], T)
    _chain(ints, L, q, qd, qdd, work, place=False, T=T, at=0)
    _backward(ints, L, g, mp, work, tau, F, M, keep)


# The lean single-state entry points take exactly these types (compiled on first use, no
# other signature is ever compiled): anything else raises TypeError at the call, before
# any work, and the caller falls back to its checked path.
_INTS = nb.types.Array(nb.int64, 1, "C", readonly=True)
_LINKS = nb.types.Array(nb.float64, 3, "C", readonly=True)
_WORK = nb.types.Array(nb.float64, 3, "C")
_VEC = nb.types.Array(nb.float64, 1, "C")  # contiguous: q[None, :] is then the batch's (1, dof) C array, one compiled kernel
_OUT = nb.types.Array(nb.float64, 2, "C")


class _Lean:
    """A lean entry point compiled on first use, for its one signature only: its first
    call compiles (or loads from the cache) ``nb.njit(signature)`` and puts that
    dispatcher in the module in its place, so ``_kernels.rnea_one`` is then numba's own
    (no wrapper on the hot path). Importing this module compiles nothing."""

    def __init__(self, signature, py_func):
        self.signature, self.py_func, self.__name__ = signature, py_func, py_func.__name__
        self.dispatcher = None
        self.__doc__ = py_func.__doc__

    def compile(self):
        if self.dispatcher is None:
            self.dispatcher = nb.njit(self.signature, fastmath={"contract"}, cache=True)(self.py_func)
            globals()[self.__name__] = self.dispatcher
        return self.dispatcher

    def __call__(self, *args):  # only a caller that kept this object before the first call comes here
        return self.compile()(*args)


def _lean(signature):
    return lambda py_func: _Lean(signature, py_func)


@_lean(nb.boolean(_INTS, _LINKS, _WORK, nb.float64, nb.float64, _VEC, _VEC, _VEC, _VEC, _OUT, _OUT))
def rnea_one(ints, L, work, g, mp, q, qd, qdd, tau, F, M):
    """One state of exact inverse dynamics into ``tau`` (dof,) and the wrenches ``F``,
    ``M`` (n, 3); scratch in ``work`` (n+1, WORK_ROWS, 3). False, and nothing to trust
    written, when q, qd or qdd has the wrong length or a non-finite entry. Called
    straight from Python: the lean path, with no allocation but the (2, nq) scratch of
    its sines and cosines."""
    if not _takes(ints, L, work, q, qd, qdd, tau):
        return False
    _one_state(ints, L, work, g, mp, q, qd, qdd, tau, F, M, np.bool_(True))
    return True


@_lean(nb.boolean(_INTS, _LINKS, _WORK, nb.float64, nb.float64, _VEC, _VEC, _VEC, _VEC))
def rnea_tau_one(ints, L, work, g, mp, q, qd, qdd, tau):
    """:func:`rnea_one` without the wrenches: tau (dof,) alone, by the kernel the batch
    runs (:func:`_rnea_local_range` on a tree of R, P and F joints, fixed or free root)."""
    if not _takes(ints, L, work, q, qd, qdd, tau):
        return False
    n = L.shape[0]
    for i in range(n):
        if not _body_frames(ints[i]):  # an S or U joint: the base-frame pass
            unused = work[0]  # the wrenches' place, never written (keep=False): no allocation
            _one_state(ints, L, work, g, mp, q, qd, qdd, tau, unused, unused, np.bool_(False))
            return True
    # a tree of R, P and F joints (fixed or free root): the batch's joint-frame pass, the same bits
    one = np.int64(1)  # not the literal 1, for which numba would compile the kernel once more
    _rnea_local_range(one - one, one, ints, L, g, mp, q[None, :], qd[None, :], qdd[None, :], tau[None, :], work)
    return True


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _apply(m, h, IO, j, w, v):
    """Momentum (angular about the base origin, linear) of a body or composite with mass
    m, first moment h = m c and rotational inertia IO[j] (3x3) about the base origin,
    moving with the twist (w, v), v the velocity of the point at the base origin."""
    Iw = _mv(IO, j, 0, w)
    return _axpy(1.0, Iw, _cross(h, v)), _axpy(m, v, _cross(w, h))


@nb.njit(fastmath={"contract"}, cache=True)
def _pair(w, v, L, p):
    """Power of a twist against a momentum: w . L + v . p."""
    return _dot(w, L) + _dot(v, p)


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _link_inertia(i, L, mp, W, I, j, c, tip):
    """Link i about a reference point, base axes: its mass, first moment m c, and its
    rotational inertia ``R Ib R^T + m (|c|^2 E - c c^T)`` into I[j] (3x3), c its centre
    of mass from that point; the last link carries the payload, a point at J_{n+1}, ``tip``
    from that point (:func:`_about`, :func:`_about_own`)."""
    n = L.shape[0]
    m = L[i, SCALARS, 1]
    cc = _dot(c, c)
    # T = Ib R^T (column k of T is Ib times row k of R), then R T; symmetric, so k >= r
    t0, t1, t2 = _mv(L, i, IB, _get(W, i, RB)), _mv(L, i, IB, _get(W, i, RB + 1)), _mv(L, i, IB, _get(W, i, RB + 2))
    for r in range(3):
        row = _get(W, i, RB + r)
        for k in range(r, 3):
            t = t0 if k == 0 else (t1 if k == 1 else t2)
            v = _dot(row, t) + m * ((cc if r == k else 0.0) - c[r] * c[k])
            I[j, r, k] = v
            I[j, k, r] = v
    h = (m * c[0], m * c[1], m * c[2])
    if i == n - 1 and mp != 0.0:
        m, h = _with_point(I, j, m, h, mp, tip)
    return m, h


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _about(W, i, p0):
    """Link i's centre of mass and the tip J_{n+1} (the payload's point) from the point p0."""
    n = W.shape[0] - 1
    return ((W[i, PC, 0] - p0[0], W[i, PC, 1] - p0[1], W[i, PC, 2] - p0[2]),
            (W[n, PF, 0] - p0[0], W[n, PF, 1] - p0[1], W[n, PF, 2] - p0[2]))


@nb.njit(fastmath={"contract"}, cache=True)
def _tip_offset(ints, L, W, i):
    """J_{i+1} - r_i (W[i + 1, PF] - W[i, PB]) from link i's rotation alone, as :func:`_chain`
    adds it: R_b t of after_motion, an S joint's a times its body z axis."""
    if ints[i] == S_:
        a = L[i, SCALARS, 0]
        return (a * W[i, RB, 2], a * W[i, RB + 1, 2], a * W[i, RB + 2, 2])
    return _mv(W, i, RB, _get(L, i, KT))


@nb.njit(fastmath={"contract"}, cache=True)
def _about_own(ints, L, W, i):
    """:func:`_about` from link i's own origin r_i = W[i, PB], from rotations alone (no
    position from the base origin enters): R_b c of its centre of mass, and the tip."""
    n = L.shape[0]
    return _mv(W, i, RB, _get(L, i, COM)), (_tip_offset(ints, L, W, n - 1) if i == n - 1 else (0.0, 0.0, 0.0))


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _with_point(I, j, m, h, mp, t):
    """A point mass mp at t added to a body of mass m, first moment h and rotational
    inertia I[j] (3x3, about the point t is taken from): I[j] += mp (|t|^2 E - t t^T), in
    place; returns the new (m, h). The payload, a point at the last link's tip."""
    tt = _dot(t, t)
    for r in range(3):
        for k in range(3):
            I[j, r, k] += mp * ((tt if r == k else 0.0) - t[r] * t[k])
    return m + mp, _axpy(mp, t, h)


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _mass_matrix(ints, L, mp, q, W, cm, ch, cI, Iown, D, f, diag, Mout):
    """The joint-space mass matrix of one state, a composite-rigid-body algorithm in
    base-frame axes, each composite about its own moving origin.

    Composite i holds link i and every link below it in the tree, with the payload (a
    point on link n at its tip) where link n is among them; its mass, first moment and
    rotational inertia are taken about link i's body origin r_i (W[i, PB]: J_i for R, S
    and F joints, the origin moved along z by h for a P or U joint (a U joint's cross, on
    both its axes), a free body's origin), and
    a child's are moved to its parent's point by the parallel-axis rule with the first
    moment. A variable j of joint i moves composite i rigidly with the unit twist S_j at
    r_i (R and an S joint's theta: (z, 0), rotation about z_i through J_i = r_i; P: (0,
    z_i); a free joint six: along, then about, its body's axes), so its momentum is f_j =
    Ic_i S_j (angular about r_i, linear). An S joint's phi is not a rigid motion of the
    subtree (eq. 2.10): it turns link i alone about its body y axis through J_i (twist
    T_a = (y, 0)) and translates the composites of its children with y x (J_{i+1} - J_i)
    (twist T_b), so f_phi = I_i T_a + sum_c Ic_c T_b (the children's momenta moved to
    r_i). For k a variable of joint i's ancestors (or of joint i before j) every body that
    j moves is below joint k's own link or rigid with it, so M_kj = D_k . f_j with D_k
    the twist k gives those bodies (S_k, or T_b for a phi) and f_j's angular part moved
    from r_i to joint k's point (``L += (r_i - r_k) x p``, link by link up the tree); the
    diagonal of a phi is T_a . I_i T_a + T_b . sum_c Ic_c T_b. Variables of joints on
    different branches move no common body: M_kj = 0.

    Every lever arm is a difference of neighbouring points, never a position from the
    base origin: M does not depend on where the robot is, and a robot a prismatic joint
    has carried 1000 km keeps the digits of one at the origin (about one fixed point, the
    products |c|^2 of 1e6 m against link inertias of 1e-2 lost them as distance squared).
    """
    n = L.shape[0]
    dof = Mout.shape[0]
    for i in range(n):  # each link alone, about its own origin; r_i - r_parent into row FA (free until _backward)
        c, t = _about_own(ints, L, W, i)
        m, h = _link_inertia(i, L, mp, W, cI, i, c, t)
        cm[i] = m
        ch[i, 0], ch[i, 1], ch[i, 2] = h[0], h[1], h[2]
        p = ints[2 * n + i]
        if p >= 0:  # J_i - r_p, then r_i - J_i: a P joint's own travel h z, a U joint's constant h z
            e = _tip_offset(ints, L, W, p)
            if ints[i] == P_:
                e = _axpy(q[ints[n + i]], _col(W, p + 1, RF, 2), e)
            elif ints[i] == U_:
                e = _axpy(L[i, SCALARS, 2], _col(W, p + 1, RF, 2), e)
            _put(W, i, FA, e)
    for i in range(n - 1, 0, -1):  # composites, from the leaves: children come after parents
        p = ints[2 * n + i]
        if p >= 0:  # moved from r_i to r_p: I + 2 (h.d) E - h d^T - d h^T + m (|d|^2 E - d d^T), h + m d
            m = cm[i]
            d = _get(W, i, FA)
            hc = (ch[i, 0], ch[i, 1], ch[i, 2])
            hd, dd = _dot(hc, d), _dot(d, d)
            for r in range(3):
                for k in range(3):
                    cI[p, r, k] += (cI[i, r, k] + ((2.0 * hd + m * dd) if r == k else 0.0) - hc[r] * d[k]
                                    - d[r] * hc[k] - m * d[r] * d[k])
            cm[p] += m
            for r in range(3):
                ch[p, r] += hc[r] + m * d[r]
    for i in range(n):
        typ = ints[i]
        if typ == F_:
            continue
        j = ints[3 * n + i]
        hi = (ch[i, 0], ch[i, 1], ch[i, 2])
        zero = (0.0, 0.0, 0.0)
        # each variable's unit twist of composite i at its origin r_i, which is on every
        # rotation's axis (J_i; a free body's origin): (u, 0) or (0, u); an S joint's phi
        # (its second stage, which moves link i and the children differently) after
        for a in range(_nvel(typ) if typ != S_ else 1):
            turns, u = _axis(ints, W, i, a)
            w, v = (u, zero) if turns else (zero, u)
            Lm, mom = _apply(cm[i], hi, cI, i, w, v)
            D[j + a, 0], D[j + a, 1], D[j + a, 2], D[j + a, 3], D[j + a, 4], D[j + a, 5] = w[0], w[1], w[2], v[0], v[1], v[2]
            f[j + a, 0], f[j + a, 1], f[j + a, 2] = Lm[0], Lm[1], Lm[2]
            f[j + a, 3], f[j + a, 4], f[j + a, 5] = mom[0], mom[1], mom[2]
            diag[j + a] = _pair(w, v, Lm, mom)
        if typ == S_:  # phi: link i alone about y (T_a), its children translated (T_b)
            j += 1
            y = _get(W, i, YV)
            tb = _tip_column(ints, L, W, i)
            wt, vt = zero, (tb[3], tb[4], tb[5])  # y x (J_{i+1} - J_i), from the rotation
            c, t = _about_own(ints, L, W, i)
            m_own, h_own = _link_inertia(i, L, mp, W, Iown, 0, c, t)
            La, pa = _apply(m_own, h_own, Iown, 0, y, zero)
            Lb, pb = zero, zero
            for c in range(i + 1, n):
                if ints[2 * n + c] == i:  # the child's momentum, moved from r_c to r_i
                    Lc, pc = _apply(cm[c], (ch[c, 0], ch[c, 1], ch[c, 2]), cI, c, wt, vt)
                    rc = _get(W, c, FA)
                    Lb, pb = _axpy(1.0, _axpy(1.0, _cross(rc, pc), Lc), Lb), _axpy(1.0, pc, pb)
            D[j, 0], D[j, 1], D[j, 2], D[j, 3], D[j, 4], D[j, 5] = 0.0, 0.0, 0.0, vt[0], vt[1], vt[2]
            for r in range(3):
                f[j, r] = La[r] + Lb[r]
                f[j, 3 + r] = pa[r] + pb[r]
            diag[j] = _pair(y, zero, La, pa) + _pair(wt, vt, Lb, pb)
    for j in range(dof):
        for k in range(dof):
            Mout[j, k] = 0.0
    for i in range(n):
        typ = ints[i]
        if typ == F_:
            continue
        j0 = ints[3 * n + i]
        for j in range(j0, j0 + _nvel(typ)):
            Mout[j, j] = diag[j]
            # f_j's angular part about the point of the joint it meets (r_i first), moved up
            # link by link: each lever arm a difference of neighbouring origins
            L0, L1, L2, p0, p1, p2 = f[j, 0], f[j, 1], f[j, 2], f[j, 3], f[j, 4], f[j, 5]
            d0 = d1 = d2 = 0.0  # r_(last joint met) - r_a, summed link by link
            a = i
            while a >= 0:  # the joint itself (its earlier variable), then its ancestors
                if ints[a] != F_:
                    if d0 != 0.0 or d1 != 0.0 or d2 != 0.0:
                        L0 += d1 * p2 - d2 * p1
                        L1 += d2 * p0 - d0 * p2
                        L2 += d0 * p1 - d1 * p0
                        d0 = d1 = d2 = 0.0
                    k0 = ints[3 * n + a]
                    for k in range(k0, k0 + _nvel(ints[a])):
                        if k < j:
                            v = (D[k, 0] * L0 + D[k, 1] * L1 + D[k, 2] * L2
                                 + D[k, 3] * p0 + D[k, 4] * p1 + D[k, 5] * p2)
                            Mout[k, j] = v
                            Mout[j, k] = v
                if ints[2 * n + a] >= 0:
                    d0, d1, d2 = d0 + W[a, FA, 0], d1 + W[a, FA, 1], d2 + W[a, FA, 2]
                a = ints[2 * n + a]


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _cholesky(M, Lw):
    """The lower Cholesky factor of a symmetric positive definite M (m, m) into the lower
    triangle of Lw, which may be M itself (in place: each entry of M is read before it is
    overwritten); False when a pivot is not positive (M singular or indefinite)."""
    m = M.shape[0]
    for j in range(m):
        s = M[j, j]
        for k in range(j):
            s -= Lw[j, k] * Lw[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        Lw[j, j] = d
        for i in range(j + 1, m):
            s = M[i, j]
            for k in range(j):
                s -= Lw[i, k] * Lw[j, k]
            Lw[i, j] = s / d
    return True


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _cholesky_solve(A, b, x):
    """Solve A x = b for a symmetric positive definite A by Cholesky (:func:`_cholesky`),
    in place in A (lower factor); False when a pivot is not positive (A singular or
    indefinite)."""
    m = A.shape[0]
    if not _cholesky(A, A):
        return False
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


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _crba_states(start, stop, ints, L, g, mp, q, qd, tau, Mout, qdd, ok, solve):
    """States start..stop-1 by the CRBA (:func:`_mass_matrix`): without ``solve`` the mass
    matrix into Mout (qd, tau, qdd, ok not read); with it, forward dynamics: the bias
    forces of the same pass (:func:`_backward`), then M qdd = tau - b by Cholesky (ok[s]
    False where M is not positive definite; Mout not read)."""
    n = L.shape[0]
    dof = _nvel(ints[n - 1]) + ints[4 * n - 1]  # of qd, tau and M
    W = _scratch(n)
    cm, ch, cI, Iown = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((1, 3, 3))
    D, f, diag = np.empty((dof, 6)), np.empty((dof, 6)), np.empty(dof)
    M, b, rhs = np.empty((dof, dof)), np.empty(dof), np.empty(dof)
    zero = np.zeros(dof)
    none = np.empty((0, 3))
    nq = q.shape[1]
    T = _trig_scratch(start, stop, q)
    for s in range(start, stop):
        at = ((s - start) % TRIG_BLOCK) * nq
        if at == 0:
            _block_trig(q, s, min(s + TRIG_BLOCK, stop), T)
        _chain(ints, L, q[s], qd[s] if solve else zero, zero, W, rates=solve, place=False, T=T, at=at)
        _mass_matrix(ints, L, mp, q[s], W, cm, ch, cI, Iown, D, f, diag, M if solve else Mout[s])
        if solve:
            _backward(ints, L, g, mp, W, b, none, none, False)
            for k in range(dof):
                rhs[k] = tau[s, k] - b[k]
            ok[s] = _cholesky_solve(M, rhs, qdd[s])


@nb.njit(fastmath={"contract"}, cache=True)
def _crba_range(start, stop, ints, L, mp, q, Mout):
    """States start..stop-1: the mass matrix (N, nv, nv) of each configuration into Mout."""
    _crba_states(start, stop, ints, L, 0.0, mp, q, q, q, Mout, np.empty((0, 0)), np.empty(0, dtype=np.bool_), False)


@nb.njit(fastmath={"contract"}, cache=True)
def _crba_fd_range(start, stop, ints, L, g, mp, q, qd, tau, qdd, ok):
    """States start..stop-1: forward dynamics by the CRBA and Cholesky into qdd, ok."""
    _crba_states(start, stop, ints, L, g, mp, q, qd, tau, np.empty((0, 0, 0)), qdd, ok, True)


@nb.njit(fastmath={"contract"}, cache=True, parallel=True)
def _crba_parallel(chunks, ints, L, mp, q, Mout):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _crba_range(c * N // chunks, (c + 1) * N // chunks, ints, L, mp, q, Mout)


@nb.njit(fastmath={"contract"}, cache=True, parallel=True)
def _crba_fd_parallel(chunks, ints, L, g, mp, q, qd, tau, qdd, ok):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _crba_fd_range(c * N // chunks, (c + 1) * N // chunks, ints, L, g, mp, q, qd, tau, qdd, ok)


@nb.njit(fastmath={"contract"}, cache=True)
def _crm(v, x):
    """Motion cross product ``v x_m x`` of spatial 6-vectors (angular, then the linear part
    at the reference point)."""
    w, v0 = (v[0], v[1], v[2]), (v[3], v[4], v[5])
    a, b = (x[0], x[1], x[2]), (x[3], x[4], x[5])
    top = _cross(w, a)
    bot = _axpy(1.0, _cross(w, b), _cross(v0, a))
    return (top[0], top[1], top[2], bot[0], bot[1], bot[2])


@nb.njit(fastmath={"contract"}, cache=True)
def _crf(v, f):
    """Force cross product ``v x_f f`` (f: moment about the reference point, then force)."""
    w, v0 = (v[0], v[1], v[2]), (v[3], v[4], v[5])
    n, fl = (f[0], f[1], f[2]), (f[3], f[4], f[5])
    top = _axpy(1.0, _cross(w, n), _cross(v0, fl))
    bot = _cross(w, fl)
    return (top[0], top[1], top[2], bot[0], bot[1], bot[2])


@nb.njit(fastmath={"contract"}, cache=True)
def _u_velocity_product(S, i, t, x, cc):
    """A U joint's velocity-product term in the base-frame ABA: cc (its parent's velocity
    x_m S qd) plus (s_theta theta') x_m (s_alpha alpha'), since alpha's column turns with
    theta (t, x: theta', alpha')."""
    e = _crm((S[i, 0, 0] * t, S[i, 1, 0] * t, S[i, 2, 0] * t, S[i, 3, 0] * t, S[i, 4, 0] * t, S[i, 5, 0] * t),
             (S[i, 0, 1] * x, S[i, 1, 1] * x, S[i, 2, 1] * x, S[i, 3, 1] * x, S[i, 4, 1] * x, S[i, 5, 1] * x))
    return cc[0] + e[0], cc[1] + e[1], cc[2] + e[2], cc[3] + e[3], cc[4] + e[4], cc[5] + e[5]


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _llt_solve(Lf, i, m, X, r):
    """Solve ``L L^T x = X[r, :m]`` in place, L the lower Cholesky factor in Lf[i, :m, :m]."""
    for a in range(m):
        t = X[r, a]
        for b in range(a):
            t -= Lf[i, a, b] * X[r, b]
        X[r, a] = t / Lf[i, a, a]
    for a in range(m - 1, -1, -1):
        t = X[r, a]
        for b in range(a + 1, m):
            t -= Lf[i, b, a] * X[r, b]
        X[r, a] = t / Lf[i, a, a]


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _aba_s_motion(ints, L, W, i, tdot, pdot, S, V, C, Sb, Cb, Cy, IT, pT):
    """An S joint's second stage in the ABA's first pass (:func:`_aba_range`): the tip
    body's column s_b (:func:`_tip_column`) into Sb[i], the velocity products of link i
    under phi (C[i]), of the yaw body under theta (Cy[i]) and of the tip body (Cb[i]); the
    tip body's articulated inertia and bias (IT[i], pT[i]) cleared for its children."""
    yb = _get(W, i, YV)
    col = (S[i, 0, 0], S[i, 1, 0], S[i, 2, 0], S[i, 3, 0], S[i, 4, 0], S[i, 5, 0])  # s_t
    ca = (S[i, 0, 1], S[i, 1, 1], S[i, 2, 1], S[i, 3, 1], S[i, 4, 1], S[i, 5, 1])  # s_a
    sb = _tip_column(ints, L, W, i)
    yd = (sb[3], sb[4], sb[5])
    for r in range(6):
        Sb[i, r] = sb[r]
    # the yaw body's velocity v_y = v_i - s_a phi', the parent's v_y - s_t theta'
    vy = (V[i, 0] - ca[0] * pdot, V[i, 1] - ca[1] * pdot, V[i, 2] - ca[2] * pdot,
          V[i, 3] - ca[3] * pdot, V[i, 4] - ca[4] * pdot, V[i, 5] - ca[5] * pdot)
    st = (col[0] * tdot, col[1] * tdot, col[2] * tdot, col[3] * tdot, col[4] * tdot, col[5] * tdot)
    vp = (vy[0] - st[0], vy[1] - st[1], vy[2] - st[2], vy[3] - st[3], vy[4] - st[4], vy[5] - st[5])
    cy = _crm(vp, st)
    cl = _crm(vy, (ca[0] * pdot, ca[1] * pdot, ca[2] * pdot, ca[3] * pdot, ca[4] * pdot, ca[5] * pdot))
    # d/dt (y x d) = w_y x (y x d) + phi' y x (y x d): d turns with link i
    wy = (vy[0], vy[1], vy[2])
    tb = _axpy(pdot, _cross(yb, yd), _cross(wy, yd))
    for r in range(6):
        Cy[i, r] = cy[r]
        C[i, r] = cl[r]
    Cb[i, 0], Cb[i, 1], Cb[i, 2] = 0.0, 0.0, 0.0
    Cb[i, 3], Cb[i, 4], Cb[i, 5] = tb[0] * pdot, tb[1] * pdot, tb[2] * pdot
    for r in range(6):
        pT[i, r] = 0.0
        for c in range(6):
            IT[i, r, c] = 0.0


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _aba_s_articulate(i, root, tth, tph, I6, pA, S, U, D, u, IT, pT, C, Cy, Sb, Cb, y):
    """An S joint in the ABA's pass from the leaves, its two stages: phi moves link i
    (I6[i], pA[i]) by s_a and the tip body (IT, pT) by s_b, both from the yaw body (U =
    I_i s_a + I_T s_b, D = s_a.I_i s_a + s_b.I_T s_b); then theta as a revolute joint on
    the yaw body. Unless ``root``: I6[i] becomes the yaw body's articulated inertia less
    theta's, y the bias it passes to the parent. False where a D is not positive."""
    good = True
    dphi, uphi = 0.0, tph
    for r in range(6):
        ua, ub, ba, bb = 0.0, 0.0, pA[i, r], pT[i, r]
        for c in range(6):
            ua += I6[i, r, c] * S[i, c, 1]
            ub += IT[i, r, c] * Sb[i, c]
            ba += I6[i, r, c] * C[i, c]
            bb += IT[i, r, c] * Cb[i, c]
        U[i, r, 1] = ua + ub
        dphi += S[i, r, 1] * ua + Sb[i, r] * ub
        uphi -= S[i, r, 1] * ba + Sb[i, r] * bb
        y[r] = ba + bb
    if not dphi > 0.0:
        good, dphi = False, 1.0
    D[i, 1, 1], u[i, 1] = dphi, uphi
    # the yaw body's articulated inertia and bias, then theta as a revolute joint
    for r in range(6):
        for c in range(6):
            I6[i, r, c] += IT[i, r, c] - U[i, r, 1] * U[i, c, 1] / dphi
        pA[i, r] = y[r] + U[i, r, 1] * uphi / dphi
    return _aba_one_column(i, tth, root, I6, pA, S, U, D, u, Cy, y) and good


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _aba_one_column(i, tj, root, I6, pA, S, U, D, u, C, y):
    """A joint of one column S[i, :, 0] (R, P, an S joint's theta on its yaw body) in the
    ABA's pass from the leaves: U = I^A s, D = s^T U, u = tj - s^T p^A (into U[i, :, 0],
    D[i, 0, 0], u[i, 0]); unless ``root``, I6[i] becomes I^a = I^A - U U^T / D (symmetric:
    its upper triangle, mirrored) and y = p^A + I^a c + U u / D (c = C[i]), the bias it
    passes to the parent. False where D is not positive (D is then taken as 1)."""
    good = True
    dj, uj = 0.0, tj
    for r in range(6):
        acc = 0.0
        for c in range(6):
            acc += I6[i, r, c] * S[i, c, 0]
        U[i, r, 0] = acc
        dj += S[i, r, 0] * acc
        uj -= S[i, r, 0] * pA[i, r]
    if not dj > 0.0:
        good, dj = False, 1.0
    D[i, 0, 0], u[i, 0] = dj, uj
    if root:
        return good
    inv = 1.0 / dj
    for r in range(6):
        ur = U[i, r, 0] * inv
        for c in range(r, 6):
            v = I6[i, r, c] - ur * U[i, c, 0]
            I6[i, r, c] = v
            I6[i, c, r] = v
    for r in range(6):
        acc = pA[i, r] + U[i, r, 0] * uj * inv
        for c in range(6):
            acc += I6[i, r, c] * C[i, c]
        y[r] = acc
    return good


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _aba_block_articulate(i, nv, root, tau, s, k, I6, pA, S, U, D, u, C, y, Z, Y):
    """A joint of nv != 1 columns (a free joint; a fixed one, nv = 0) in the ABA's pass from
    the leaves: U = I^A S, D = S^T U (its Cholesky factor in place, lower), u = tau[s, k:]
    - S^T p^A; unless ``root``,
    I6[i] becomes Ia = I^A - U D^-1 U^T and y = p^A + Ia c + U D^-1 u, the bias it passes
    to the parent. False where D is not positive definite."""
    good = True
    for r in range(6):
        for a in range(nv):
            acc = 0.0
            for c in range(6):
                acc += I6[i, r, c] * S[i, c, a]
            U[i, r, a] = acc
    for a in range(nv):
        for b in range(nv):
            acc = 0.0
            for r in range(6):
                acc += S[i, r, a] * U[i, r, b]
            D[i, a, b] = acc
        acc = tau[s, k + a]
        for r in range(6):
            acc -= S[i, r, a] * pA[i, r]
        u[i, a] = acc
    for a in range(nv):  # Cholesky of D in place (lower), nv <= 6
        d = D[i, a, a]
        for b in range(a):
            d -= D[i, a, b] * D[i, a, b]
        if not d > 0.0:
            good, d = False, 1.0
        D[i, a, a] = np.sqrt(d)
        for r in range(a + 1, nv):
            t = D[i, r, a]
            for b in range(a):
                t -= D[i, r, b] * D[i, a, b]
            D[i, r, a] = t / D[i, a, a]
    if root:
        return good
    for r in range(6):  # Z = U D^-1, row by row
        for a in range(nv):
            Z[r, a] = U[i, r, a]
        _llt_solve(D, i, nv, Z, r)
    for a in range(nv):  # D^-1 u
        Y[0, a] = u[i, a]
    _llt_solve(D, i, nv, Y, 0)
    for r in range(6):
        for c in range(6):
            acc = I6[i, r, c]
            for a in range(nv):
                acc -= U[i, r, a] * Z[c, a]
            I6[i, r, c] = acc  # now Ia
    for r in range(6):
        acc = pA[i, r]
        for c in range(6):
            acc += I6[i, r, c] * C[i, c]
        for a in range(nv):
            acc += U[i, r, a] * Y[0, a]
        y[r] = acc
    return good


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _aba_s_accelerate(i, p, g, s, k, qdd, S, U, D, u, A, AT, C, Cy, Sb, Cb, y):
    """An S joint in the ABA's pass from the root: theta'' from the yaw body's
    acceleration (the parent's, AT[p], or gravity at the root, plus Cy), then phi'' from
    the yaw body's after theta, into qdd[s, k:k+2]; link i's acceleration into A[i], the
    tip body's into AT[i]."""
    for r in range(6):
        y[r] = (AT[p, r] if p >= 0 else (g if r == 5 else 0.0)) + Cy[i, r]
    t = u[i, 0]
    for r in range(6):
        t -= U[i, r, 0] * y[r]
    tdd = t / D[i, 0, 0]
    t = u[i, 1]
    for r in range(6):
        y[r] += S[i, r, 0] * tdd  # the yaw body's acceleration
        t -= U[i, r, 1] * y[r]
    pdd = t / D[i, 1, 1]
    qdd[s, k], qdd[s, k + 1] = tdd, pdd
    for r in range(6):
        A[i, r] = y[r] + C[i, r] + S[i, r, 1] * pdd
        AT[i, r] = y[r] + Cb[i, r] + Sb[i, r] * pdd


@nb.njit(fastmath={"contract"}, cache=True)
def _aba_range(start, stop, ints, L, g, mp, q, qd, tau, qdd, ok):
    """Forward dynamics of states start..stop-1 by the articulated-body algorithm (O(n)),
    for trees of R, P, S, F joints on a fixed or free root (no mimic: the caller checks), in
    base axes about a point p0 among the links: motion (w, v at p0), force (moment about
    p0, f); the joints' columns from :func:`_column`, an S joint's second stage in
    :func:`_aba_s_motion`, :func:`_aba_s_articulate`, :func:`_aba_s_accelerate` (docs/
    analysis.md). Gravity is the base's acceleration (0, 0, 0, 0, 0, g). ok[s] is False
    where a joint's articulated inertia D = S^T I^A S is not positive definite."""
    n = L.shape[0]
    jt, par, voff = ints[:n], ints[2 * n:3 * n], ints[3 * n:]
    W = _scratch(n)
    I6, S, U, D = np.empty((n, 6, 6)), np.empty((n, 6, 6)), np.empty((n, 6, 6)), np.empty((n, 6, 6))  # I^A, columns, U, D
    pA, V, C, A = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))  # bias, velocity, c, acceleration
    AT, u = np.empty((n, 6)), np.empty((n, 6))  # AT: the acceleration of the body the children hang from
    # an S joint's own: its children's articulated inertia and bias at the tip body, the
    # tip's column s_b, and the velocity products of the tip (phi) and of the yaw body (theta)
    nS = n if (jt == S_).any() else 0
    IT, pT, Sb, Cb, Cy = np.zeros((nS, 6, 6)), np.zeros((nS, 6)), np.zeros((nS, 6)), np.zeros((nS, 6)), np.zeros((nS, 6))
    Io, y, Y, Z = np.empty((1, 3, 3)), np.empty(6), np.empty((1, 6)), np.empty((6, 6))  # Y: a right-hand side for _llt_solve
    nq = q.shape[1]
    T = _trig_scratch(start, stop, q)
    for s in range(start, stop):
        at = ((s - start) % TRIG_BLOCK) * nq
        if at == 0:
            _block_trig(q, s, min(s + TRIG_BLOCK, stop), T)
        _chain(ints, L, q[s], qd[s], qd[s], W, place=False, accelerations=False, T=T, at=at)  # velocities only
        p0 = (0.0, 0.0, 0.0)
        for i in range(n):
            p0 = _axpy(1.0 / n, _get(W, i, PC), p0)
        ok[s] = True
        for i in range(n):  # the links' spatial inertias about p0, velocities, joint columns
            c, t = _about(W, i, p0)
            m, h = _link_inertia(i, L, mp, W, Io, 0, c, t)
            hx = ((0.0, -h[2], h[1]), (h[2], 0.0, -h[0]), (-h[1], h[0], 0.0))  # skew(h)
            for r in range(3):
                for c in range(3):
                    I6[i, r, c] = Io[0, r, c]
                    I6[i, 3 + r, 3 + c] = m if r == c else 0.0
                    I6[i, r, 3 + c] = hx[r][c]
                    I6[i, 3 + r, c] = -hx[r][c]
            w = _get(W, i, WB)
            rc = (W[i, PC, 0] - p0[0], W[i, PC, 1] - p0[1], W[i, PC, 2] - p0[2])
            v0 = _axpy(-1.0, _cross(w, rc), _get(W, i, VC))  # the body's velocity at p0
            V[i, 0], V[i, 1], V[i, 2], V[i, 3], V[i, 4], V[i, 5] = w[0], w[1], w[2], v0[0], v0[1], v0[2]
            typ, k = jt[i], voff[i]
            nv = _nvel(typ)
            for a in range(nv):  # the joint's columns (an S joint's: s_t, then s_a of link i)
                col = _column(ints, W, i, a, p0)
                for r in range(6):
                    S[i, r, a] = col[r]
            if typ == S_:  # its second stage
                _aba_s_motion(ints, L, W, i, qd[s, k], qd[s, k + 1], S, V, C, Sb, Cb, Cy, IT, pT)
            else:  # c = v_parent x_m (S qd), the parent's velocity v - S qd (a free root's: 0)
                sq = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
                for a in range(nv):
                    x = qd[s, k + a]
                    sq = (sq[0] + S[i, 0, a] * x, sq[1] + S[i, 1, a] * x, sq[2] + S[i, 2, a] * x,
                          sq[3] + S[i, 3, a] * x, sq[4] + S[i, 4, a] * x, sq[5] + S[i, 5, a] * x)
                vp = (V[i, 0] - sq[0], V[i, 1] - sq[1], V[i, 2] - sq[2], V[i, 3] - sq[3], V[i, 4] - sq[4], V[i, 5] - sq[5])
                cc = _crm(vp, sq) if typ != X_ else (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # a free root's columns move with it
                if typ == U_:  # alpha's axis turns with theta: + (s_theta theta') x_m (s_alpha alpha')
                    cc = _u_velocity_product(S, i, qd[s, k], qd[s, k + 1], cc)
                for r in range(6):
                    C[i, r] = cc[r]
            for r in range(6):  # bias force v x_f (I v)
                acc = 0.0
                for c in range(6):
                    acc += I6[i, r, c] * V[i, c]
                y[r] = acc
            bf = _crf((V[i, 0], V[i, 1], V[i, 2], V[i, 3], V[i, 4], V[i, 5]), (y[0], y[1], y[2], y[3], y[4], y[5]))
            for r in range(6):
                pA[i, r] = bf[r]
        for i in range(n - 1, -1, -1):  # articulated inertias, from the leaves
            typ, k, p = jt[i], voff[i], par[i]
            nv = _nvel(typ)
            if typ == S_:
                if not _aba_s_articulate(i, p < 0, tau[s, k], tau[s, k + 1], I6, pA, S, U, D, u, IT, pT, C, Cy, Sb, Cb, y):
                    ok[s] = False
            elif nv == 1:  # R, P: one column, D a number
                if not _aba_one_column(i, tau[s, k], p < 0, I6, pA, S, U, D, u, C, y):
                    ok[s] = False
            elif not _aba_block_articulate(i, nv, p < 0, tau, s, k, I6, pA, S, U, D, u, C, y, Z, Y):  # F: nv = 0
                ok[s] = False
            if p < 0:
                continue
            if jt[p] == S_:  # into the parent's tip body
                for r in range(6):
                    pT[p, r] += y[r]
                    for c in range(6):
                        IT[p, r, c] += I6[i, r, c]
            else:
                for r in range(6):
                    pA[p, r] += y[r]
                    for c in range(r, 6):
                        v = I6[p, r, c] + I6[i, r, c]
                        I6[p, r, c] = v
                        I6[p, c, r] = v
        for i in range(n):  # accelerations, from the root
            typ, k, p = jt[i], voff[i], par[i]
            nv = _nvel(typ)
            if typ == S_:
                _aba_s_accelerate(i, p, g, s, k, qdd, S, U, D, u, A, AT, C, Cy, Sb, Cb, y)
                continue
            for r in range(6):
                A[i, r] = (AT[p, r] if p >= 0 else (g if r == 5 else 0.0)) + C[i, r]
            if nv == 1:
                t = u[i, 0]
                for r in range(6):
                    t -= U[i, r, 0] * A[i, r]
                x = t / D[i, 0, 0]
                qdd[s, k] = x
                for r in range(6):
                    A[i, r] += S[i, r, 0] * x
                    AT[i, r] = A[i, r]
                continue
            for a in range(nv):
                t = u[i, a]
                for r in range(6):
                    t -= U[i, r, a] * A[i, r]
                Y[0, a] = t
            _llt_solve(D, i, nv, Y, 0)
            for a in range(nv):
                qdd[s, k + a] = Y[0, a]
                for r in range(6):
                    A[i, r] += S[i, r, a] * Y[0, a]
            for r in range(6):
                AT[i, r] = A[i, r]


@nb.njit(fastmath={"contract"}, cache=True, parallel=True)
def _aba_parallel(chunks, ints, L, g, mp, q, qd, tau, qdd, ok):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _aba_range(c * N // chunks, (c + 1) * N // chunks, ints, L, g, mp, q, qd, tau, qdd, ok)


@nb.njit(fastmath={"contract"}, cache=True, parallel=True)
def _aba_local_parallel(chunks, ints, L, g, mp, q, qd, tau, qdd, ok):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _aba_local_range(c * N // chunks, (c + 1) * N // chunks, ints, L, g, mp, q, qd, tau, qdd, ok)


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _congruence_into(X, o, i, IA, p, Z):
    """IA[p] += X^T IA[i] X: body i's articulated inertia [[A, B], [B^T, C]] (its axes,
    about its origin) in its parent's axes about the parent's origin (E, r in X[i] from row
    o, as in :func:`_to_parent`), by blocks: rotated,
    A' = E A E^T, B' = E B E^T, C' = E C E^T; then moved to the parent's origin by r,
    B'' = B' + [r] C' and A'' = A' + [r] B'^T - B'' [r] (A'' and C' symmetric).
    Z: (7, 3, 3) scratch (E A, E B, E C, A', B', C', B'')."""
    for a in range(3):
        for b in range(3):
            Z[0, a, b] = X[i, o + a, 0] * IA[i, 0, b] + X[i, o + a, 1] * IA[i, 1, b] + X[i, o + a, 2] * IA[i, 2, b]
            Z[1, a, b] = X[i, o + a, 0] * IA[i, 0, 3 + b] + X[i, o + a, 1] * IA[i, 1, 3 + b] + X[i, o + a, 2] * IA[i, 2, 3 + b]
            Z[2, a, b] = X[i, o + a, 0] * IA[i, 3, 3 + b] + X[i, o + a, 1] * IA[i, 4, 3 + b] + X[i, o + a, 2] * IA[i, 5, 3 + b]
    for a in range(3):
        for b in range(3):
            Z[4, a, b] = Z[1, a, 0] * X[i, o + b, 0] + Z[1, a, 1] * X[i, o + b, 1] + Z[1, a, 2] * X[i, o + b, 2]
            if b >= a:
                Z[3, a, b] = Z[0, a, 0] * X[i, o + b, 0] + Z[0, a, 1] * X[i, o + b, 1] + Z[0, a, 2] * X[i, o + b, 2]
                Z[5, a, b] = Z[2, a, 0] * X[i, o + b, 0] + Z[2, a, 1] * X[i, o + b, 1] + Z[2, a, 2] * X[i, o + b, 2]
                Z[3, b, a] = Z[3, a, b]
                Z[5, b, a] = Z[5, a, b]
    r0, r1, r2 = X[i, o + 3, 0], X[i, o + 3, 1], X[i, o + 3, 2]
    for b in range(3):  # B'' = B' + [r] C'
        Z[6, 0, b] = Z[4, 0, b] - r2 * Z[5, 1, b] + r1 * Z[5, 2, b]
        Z[6, 1, b] = Z[4, 1, b] + r2 * Z[5, 0, b] - r0 * Z[5, 2, b]
        Z[6, 2, b] = Z[4, 2, b] - r1 * Z[5, 0, b] + r0 * Z[5, 1, b]
    for a in range(3):
        # row a of [r] B'^T: ([r] B'^T)[a, b] = ([r] row a) . (B' row b)
        ra = (0.0, -r2, r1) if a == 0 else ((r2, 0.0, -r0) if a == 1 else (-r1, r0, 0.0))
        # row a of B'' [r]: columns (B''[a,1] r2 - B''[a,2] r1, B''[a,2] r0 - B''[a,0] r2, B''[a,0] r1 - B''[a,1] r0)
        q0 = Z[6, a, 1] * r2 - Z[6, a, 2] * r1
        q1 = Z[6, a, 2] * r0 - Z[6, a, 0] * r2
        q2 = Z[6, a, 0] * r1 - Z[6, a, 1] * r0
        for b in range(a, 3):
            rb = ra[0] * Z[4, b, 0] + ra[1] * Z[4, b, 1] + ra[2] * Z[4, b, 2]
            v = Z[3, a, b] + rb - (q0 if b == 0 else (q1 if b == 1 else q2))
            IA[p, a, b] += v
            if b != a:
                IA[p, b, a] += v
            c = Z[5, a, b]
            IA[p, 3 + a, 3 + b] += c
            if b != a:
                IA[p, 3 + b, 3 + a] += c
        for b in range(3):
            IA[p, a, 3 + b] += Z[6, a, b]
            IA[p, 3 + b, a] += Z[6, a, b]


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _to_parent(X, o, i, x0, x1, x2, y0, y1, y2):
    """A force (moment (x) about the origin of body i, force (y)) in body i's axes, in its
    parent's axes about the parent's origin: (E x + r x E y, E y); E = X[i, o:o+3] the
    body's axes in the parent's, r = X[i, o+3] its origin there (:func:`_body_in_parent`)."""
    r0, r1, r2 = X[i, o + 3, 0], X[i, o + 3, 1], X[i, o + 3, 2]
    f0 = X[i, o, 0] * y0 + X[i, o, 1] * y1 + X[i, o, 2] * y2
    f1 = X[i, o + 1, 0] * y0 + X[i, o + 1, 1] * y1 + X[i, o + 1, 2] * y2
    f2 = X[i, o + 2, 0] * y0 + X[i, o + 2, 1] * y1 + X[i, o + 2, 2] * y2
    n0 = X[i, o, 0] * x0 + X[i, o, 1] * x1 + X[i, o, 2] * x2 + r1 * f2 - r2 * f1
    n1 = X[i, o + 1, 0] * x0 + X[i, o + 1, 1] * x1 + X[i, o + 1, 2] * x2 + r2 * f0 - r0 * f2
    n2 = X[i, o + 2, 0] * x0 + X[i, o + 2, 1] * x1 + X[i, o + 2, 2] * x2 + r0 * f1 - r1 * f0
    return n0, n1, n2, f0, f1, f2


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _from_parent(X, o, i, w0, w1, w2, v0, v1, v2):
    """A motion (w, v of the parent's origin) in the parent's axes, in body i's axes at its
    origin: (E^T w, E^T (v + w x r)), E and r in X[i] from row o as in :func:`_to_parent`."""
    r0, r1, r2 = X[i, o + 3, 0], X[i, o + 3, 1], X[i, o + 3, 2]
    u0, u1, u2 = v0 + w1 * r2 - w2 * r1, v1 + w2 * r0 - w0 * r2, v2 + w0 * r1 - w1 * r0
    return (X[i, o, 0] * w0 + X[i, o + 1, 0] * w1 + X[i, o + 2, 0] * w2,
            X[i, o, 1] * w0 + X[i, o + 1, 1] * w1 + X[i, o + 2, 1] * w2,
            X[i, o, 2] * w0 + X[i, o + 1, 2] * w1 + X[i, o + 2, 2] * w2,
            X[i, o, 0] * u0 + X[i, o + 1, 0] * u1 + X[i, o + 2, 0] * u2,
            X[i, o, 1] * u0 + X[i, o + 1, 1] * u1 + X[i, o + 2, 1] * u2,
            X[i, o, 2] * u0 + X[i, o + 1, 2] * u1 + X[i, o + 2, 2] * u2)


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _origin_inertia(L, i, mp, Io):
    """Link i about its body origin, body axes (constant): its rotational inertia
    ``Ib + m (|c|^2 E - c c^T)`` into Io[i] (3x3), and its mass and first moment h = m c
    returned; the last link carries the payload mp, a point at its tip (body offset KT)."""
    n = L.shape[0]
    m = L[i, SCALARS, 1]
    c = (L[i, COM, 0], L[i, COM, 1], L[i, COM, 2])
    cc = _dot(c, c)
    for a in range(3):
        for b in range(3):
            Io[i, a, b] = L[i, IB + a, b] + m * ((cc if a == b else 0.0) - c[a] * c[b])
    h = (m * c[0], m * c[1], m * c[2])
    if i == n - 1 and mp != 0.0:  # the payload, a point at the tip
        m, h = _with_point(Io, i, m, h, mp, (L[i, KT, 0], L[i, KT, 1], L[i, KT, 2]))
    return m, h


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _body_in_parent(L, i, typ, p, x, cx, sx, X, o):
    """Body i (an R, P or F joint's; ``x`` its q entry, read for P; ``cx``, ``sx`` its
    cosine and sine, read for R) in its parent's body frame, into X[i] from row o: E (rows
    o..o+2, its axes in the parent's) and r (row o+3, its origin there [m]):
    E = K Q, r = t_K + K t, with K, t_K the parent's tip constants (KR, KT; the identity
    and zero for the base) and the joint's own motion Q, t (R: Rz(x), 0; P: the constant
    Rz(theta), x e_z; F: the identity, 0). The joint's axis is E's third column."""
    c0, s0, hh = 1.0, 0.0, 0.0
    if typ == R_:
        c0, s0 = cx, sx
    elif typ == P_:
        c0, s0, hh = L[i, RZ0, 0], L[i, RZ0 + 1, 0], x  # Rz(theta): its first column (cos, sin)
    for a in range(3):  # columns K e0 c + K e1 s, -K e0 s + K e1 c, K e2
        k0 = L[p, KR + a, 0] if p >= 0 else (1.0 if a == 0 else 0.0)
        k1 = L[p, KR + a, 1] if p >= 0 else (1.0 if a == 1 else 0.0)
        k2 = L[p, KR + a, 2] if p >= 0 else (1.0 if a == 2 else 0.0)
        X[i, o + a, 0] = k0 * c0 + k1 * s0
        X[i, o + a, 1] = -k0 * s0 + k1 * c0
        X[i, o + a, 2] = k2
        X[i, o + 3, a] = (L[p, KT, a] if p >= 0 else 0.0) + k2 * hh


@nb.njit(fastmath={"contract"}, cache=True)
def _aba_local_range(start, stop, ints, L, g, mp, q, qd, tau, qdd, ok):
    """:func:`_aba_range` for trees of R, P and F joints on a fixed root, in the bodies' own
    frames (Featherstone's ABA as Pinocchio runs it): body i's frame is its joint's frame
    after the joint's motion (R: Rz(theta); P: Tz(h) then the constant Rz(theta)), so its
    motion subspace is a unit vector (R: the angular z, P: the linear z), U a column of
    I^A and D an entry; each link's spatial inertia about its body origin is constant.
    Body i in its parent's frame: E = KR_p Q_i (axes), r = KT_p + KR_p t_i (origin), from
    the parent's tip constants and the joint's own rotation Q and translation t. Same
    quantities and conventions as :func:`_aba_range` (motion (w, v at the origin), force
    (moment about the origin, f), gravity as the base's acceleration (0, 0, 0, 0, 0, g), the
    payload a point at the last link's tip); ok[s] False where a D is not positive."""
    n = L.shape[0]
    jt, qoff, par, voff = ints[:n], ints[n:2 * n], ints[2 * n:3 * n], ints[3 * n:]
    I0 = np.zeros((n, 6, 6))  # each link's spatial inertia about its body origin, body axes
    for i in range(n):
        m, h = _origin_inertia(L, i, mp, I0)
        hx = ((0.0, -h[2], h[1]), (h[2], 0.0, -h[0]), (-h[1], h[0], 0.0))
        for a in range(3):
            I0[i, 3 + a, 3 + a] = m
            for b in range(3):
                I0[i, a, 3 + b] = hx[a][b]
                I0[i, 3 + a, b] = -hx[a][b]
    IA = np.empty((n, 6, 6))
    pA = np.empty((n, 6))
    C = np.empty((n, 6))
    V = np.empty((n, 6))
    A = np.empty((n, 6))
    X = np.empty((n, 4, 3))  # body i in its parent's frame: E (3 rows), r (:func:`_body_in_parent`)
    T = np.empty((1, 6))
    Z = np.empty((7, 3, 3))
    U = np.empty((n, 6))  # U = I^A S: the column j of I^A (R: 2, P: 5)
    D = np.empty(n)
    u = np.empty(n)
    dof = q.shape[1]
    Tr = _trig_scratch(start, stop, q)
    for s in range(start, stop):
        ok[s] = True
        at = ((s - start) % TRIG_BLOCK) * dof
        if at == 0:
            _block_trig(q, s, min(s + TRIG_BLOCK, stop), Tr)
        for i in range(n):  # the bodies' frames in their parents', velocities, bias terms
            typ, p, k, kq = jt[i], par[i], voff[i], qoff[i]
            _body_in_parent(L, i, typ, p, q[s, kq], Tr[1, at + kq], Tr[0, at + kq], X, 0)
            if p >= 0:
                w0, w1, w2, v0, v1, v2 = _from_parent(X, 0, i, V[p, 0], V[p, 1], V[p, 2], V[p, 3], V[p, 4], V[p, 5])
            else:
                w0 = w1 = w2 = v0 = v1 = v2 = 0.0
            x = qd[s, k] if typ != F_ else 0.0
            w0, w1, w2, v0, v1, v2, c0, c1, c2, c3, c4, c5 = _local_motion(typ, w0, w1, w2, v0, v1, v2, x)
            C[i, 0], C[i, 1], C[i, 2], C[i, 3], C[i, 4], C[i, 5] = c0, c1, c2, c3, c4, c5
            V[i, 0], V[i, 1], V[i, 2], V[i, 3], V[i, 4], V[i, 5] = w0, w1, w2, v0, v1, v2
            for a in range(6):  # I^A = I, p^A = v x_f (I v)
                acc = 0.0
                for b in range(6):
                    v = I0[i, a, b]
                    IA[i, a, b] = v
                    acc += v * V[i, b]
                T[0, a] = acc
            bf = _crf((w0, w1, w2, v0, v1, v2), (T[0, 0], T[0, 1], T[0, 2], T[0, 3], T[0, 4], T[0, 5]))
            for a in range(6):
                pA[i, a] = bf[a]
        for i in range(n - 1, -1, -1):  # articulated inertias, from the leaves
            typ, p = jt[i], par[i]
            j = _local_axis(typ)
            if j >= 0:
                for a in range(6):
                    U[i, a] = IA[i, a, j]
                d = U[i, j]
                if not d > 0.0:
                    ok[s] = False
                    d = 1.0
                D[i] = d
                u[i] = tau[s, voff[i]] - pA[i, j]
            if p < 0:
                continue
            ud = 0.0
            if j >= 0:  # Ia = I^A - U U^T / D (symmetric); pa = pA + Ia c + U u / D
                inv = 1.0 / D[i]
                ud = u[i] * inv
                for a in range(6):
                    ua = U[i, a] * inv
                    for b in range(a, 6):
                        v = IA[i, a, b] - ua * U[i, b]
                        IA[i, a, b] = v
                        IA[i, b, a] = v
            for a in range(6):  # pa into V[i] (the velocities are not read again)
                acc = pA[i, a] + (U[i, a] * ud if j >= 0 else 0.0)
                for b in range(6):
                    acc += IA[i, a, b] * C[i, b]
                V[i, a] = acc
            # into the parent: pA_p += X^T pa, I_p += X^T Ia X
            n0, n1, n2, f0, f1, f2 = _to_parent(X, 0, i, V[i, 0], V[i, 1], V[i, 2], V[i, 3], V[i, 4], V[i, 5])
            pA[p, 0] += n0
            pA[p, 1] += n1
            pA[p, 2] += n2
            pA[p, 3] += f0
            pA[p, 4] += f1
            pA[p, 5] += f2
            _congruence_into(X, 0, i, IA, p, Z)
        for i in range(n):  # accelerations, from the root
            typ, p = jt[i], par[i]
            if p >= 0:
                a0, a1, a2, a3, a4, a5 = _from_parent(X, 0, i, A[p, 0], A[p, 1], A[p, 2], A[p, 3], A[p, 4], A[p, 5])
            else:
                a0, a1, a2, a3, a4, a5 = _from_parent(X, 0, i, 0.0, 0.0, 0.0, 0.0, 0.0, g)
            a0, a1, a2, a3, a4, a5 = a0 + C[i, 0], a1 + C[i, 1], a2 + C[i, 2], a3 + C[i, 3], a4 + C[i, 4], a5 + C[i, 5]
            j = _local_axis(typ)
            if j >= 0:  # qdd = (u - U . a) / D, then a += S qdd
                x = (u[i] - (U[i, 0] * a0 + U[i, 1] * a1 + U[i, 2] * a2 + U[i, 3] * a3 + U[i, 4] * a4
                             + U[i, 5] * a5)) / D[i]
                qdd[s, voff[i]] = x
                a2, a5 = (a2 + x, a5) if j == 2 else (a2, a5 + x)
            A[i, 0], A[i, 1], A[i, 2], A[i, 3], A[i, 4], A[i, 5] = a0, a1, a2, a3, a4, a5


@nb.njit(fastmath={"contract"}, cache=True, inline="always")
def _inertia_times(S, i, w0, w1, w2, v0, v1, v2):
    """Body i's spatial inertia (about its origin, body axes: Io in rows LIO, h = m c in
    row LH, m in row LH + 1 of S) times a motion (w, v): (Io w + h x v, m v - h x w)."""
    h0, h1, h2, m = S[i, LH, 0], S[i, LH, 1], S[i, LH, 2], S[i, LH + 1, 0]
    return (S[i, LIO, 0] * w0 + S[i, LIO, 1] * w1 + S[i, LIO, 2] * w2 + h1 * v2 - h2 * v1,
            S[i, LIO + 1, 0] * w0 + S[i, LIO + 1, 1] * w1 + S[i, LIO + 1, 2] * w2 + h2 * v0 - h0 * v2,
            S[i, LIO + 2, 0] * w0 + S[i, LIO + 2, 1] * w1 + S[i, LIO + 2, 2] * w2 + h0 * v1 - h1 * v0,
            m * v0 - h1 * w2 + h2 * w1, m * v1 - h2 * w0 + h0 * w2, m * v2 - h0 * w1 + h1 * w0)


@nb.njit(fastmath={"contract"}, cache=True)
def _rnea_local_range(start, stop, ints, L, g, mp, q, qd, qdd, tau, S):
    """Tau of states start..stop-1 in the bodies' own frames, for trees of R, P and F
    joints on a fixed or a free root: the recursive Newton-Euler algorithm in spatial vectors as
    Pinocchio runs it, on the frames and constant inertias of :func:`_aba_local_range`
    (:func:`_body_in_parent`, :func:`_origin_inertia`). From the root, each body's
    velocity v_i = X_i v_p + S qd and acceleration a_i = X_i a_p + S qdd + v_i x S qd
    (gravity as the base's acceleration (0, 0, 0, 0, 0, g)), and its force f_i = I_i a_i +
    v_i x* I_i v_i; from the leaves, tau_i = S^T f_i and f_p += X_i^T f_i. The same tau as
    the base-frame pass (:func:`_chain`, :func:`_backward`; the tests hold them to 1e-12)
    at about 0.6 of its cost: no base-frame rotation of every body, and each inertia is a
    constant of its body, applied as I (w, v) = (Io w + h x v, m v - h x w). A free
    root's twist and acceleration are its qd and qdd themselves (its body axes: linear,
    then angular), its frame in the base from the quaternion, and its tau the force, then
    the moment about its origin, in its axes (as the base-frame pass reports them).

    Scratch S (>= n, LOCAL_ROWS, 3), rows of link i: Io (LIO, 3 rows: the inertia about
    the body origin), E and r (LX, 4 rows), V (LV: w, then v at the body origin), A (LA),
    the force (LF: moment about the body origin, then force), h = m c (LH), m (LH + 1);
    body axes. The single-state path passes its robot's ``work``. Everything is indexed
    in place and the state loop is written out here: a numba view, or an IR-inlined
    callee with loops, takes and drops a reference count on each array at every use (as
    a per-state callee this pass ran 0.39 us a T3 state instead of 0.24)."""
    n, dof = L.shape[0], q.shape[1]
    for i in range(n):
        m, h = _origin_inertia(L, i, mp, S)
        S[i, LH, 0], S[i, LH, 1], S[i, LH, 2], S[i, LH + 1, 0] = h[0], h[1], h[2], m
    T = _trig_scratch(start, stop, q)
    for s in range(start, stop):
        at = ((s - start) % TRIG_BLOCK) * dof
        if at == 0:
            _block_trig(q, s, min(s + TRIG_BLOCK, stop), T)
        for i in range(n):
            typ, p, k, kq = ints[i], ints[2 * n + i], ints[3 * n + i], ints[n + i]
            if typ == X_:  # a free root: its twist and acceleration come in its own axes (linear, then angular)
                _quaternion_rows(S, i, LX, q[s, kq + 3], q[s, kq + 4], q[s, kq + 5], q[s, kq + 6])
                v0, v1, v2, w0, w1, w2 = qd[s, k], qd[s, k + 1], qd[s, k + 2], qd[s, k + 3], qd[s, k + 4], qd[s, k + 5]
                a3, a4, a5, a0, a1, a2 = (qdd[s, k], qdd[s, k + 1], qdd[s, k + 2], qdd[s, k + 3], qdd[s, k + 4],
                                          qdd[s, k + 5])
                # its spatial acceleration: (dw/dt, dv/dt) of these body-axis rates, plus gravity as
                # the base's upward acceleration g, in body axes (E^T (0, 0, g): E's third row)
                a3, a4, a5 = a3 + S[i, LX + 2, 0] * g, a4 + S[i, LX + 2, 1] * g, a5 + S[i, LX + 2, 2] * g
            else:
                _body_in_parent(L, i, typ, p, q[s, kq], T[1, at + kq], T[0, at + kq], S, LX)
                if p >= 0:
                    w0, w1, w2, v0, v1, v2 = _from_parent(S, LX, i, S[p, LV, 0], S[p, LV, 1], S[p, LV, 2],
                                                          S[p, LV + 1, 0], S[p, LV + 1, 1], S[p, LV + 1, 2])
                    a0, a1, a2, a3, a4, a5 = _from_parent(S, LX, i, S[p, LA, 0], S[p, LA, 1], S[p, LA, 2],
                                                          S[p, LA + 1, 0], S[p, LA + 1, 1], S[p, LA + 1, 2])
                else:
                    w0 = w1 = w2 = v0 = v1 = v2 = 0.0
                    a0, a1, a2, a3, a4, a5 = _from_parent(S, LX, i, 0.0, 0.0, 0.0, 0.0, 0.0, g)
            j = _local_axis(typ)
            if j >= 0:  # a += S qdd + v x S qd (v before S qd is added: the same), v += S qd
                x, y = qd[s, k], qdd[s, k]
                w0, w1, w2, v0, v1, v2, c0, c1, c2, c3, c4, c5 = _local_motion(typ, w0, w1, w2, v0, v1, v2, x)
                a0, a1, a2, a3, a4, a5 = a0 + c0, a1 + c1, a2 + c2, a3 + c3, a4 + c4, a5 + c5
                a2, a5 = (a2 + y, a5) if j == 2 else (a2, a5 + y)
            S[i, LV, 0], S[i, LV, 1], S[i, LV, 2], S[i, LV + 1, 0], S[i, LV + 1, 1], S[i, LV + 1, 2] = w0, w1, w2, v0, v1, v2
            S[i, LA, 0], S[i, LA, 1], S[i, LA, 2], S[i, LA + 1, 0], S[i, LA + 1, 1], S[i, LA + 1, 2] = a0, a1, a2, a3, a4, a5
            p0, p1, p2, l0, l1, l2 = _inertia_times(S, i, w0, w1, w2, v0, v1, v2)  # the momentum I v
            n0, n1, n2, f0, f1, f2 = _inertia_times(S, i, a0, a1, a2, a3, a4, a5)
            # f = I a + v x* (I v), with v x* (p, l) = (w x p + v x l, w x l)
            S[i, LF, 0] = n0 + w1 * p2 - w2 * p1 + v1 * l2 - v2 * l1
            S[i, LF, 1] = n1 + w2 * p0 - w0 * p2 + v2 * l0 - v0 * l2
            S[i, LF, 2] = n2 + w0 * p1 - w1 * p0 + v0 * l1 - v1 * l0
            S[i, LF + 1, 0] = f0 + w1 * l2 - w2 * l1
            S[i, LF + 1, 1] = f1 + w2 * l0 - w0 * l2
            S[i, LF + 1, 2] = f2 + w0 * l1 - w1 * l0
        for i in range(n - 1, -1, -1):  # from the leaves: tau, then the force into the parent's
            typ, p, k = ints[i], ints[2 * n + i], ints[3 * n + i]
            j = _local_axis(typ)
            if j >= 0:  # S^T f: the force's entry on the joint's axis
                tau[s, k] = S[i, LF + j // 3, j % 3]
            elif typ == X_:  # the force, then the moment about the body's origin, in its axes
                for r in range(3):
                    tau[s, k + r] = S[i, LF + 1, r]
                    tau[s, k + 3 + r] = S[i, LF, r]
            if p >= 0:
                n0, n1, n2, f0, f1, f2 = _to_parent(S, LX, i, S[i, LF, 0], S[i, LF, 1], S[i, LF, 2],
                                                    S[i, LF + 1, 0], S[i, LF + 1, 1], S[i, LF + 1, 2])
                S[p, LF, 0] += n0
                S[p, LF, 1] += n1
                S[p, LF, 2] += n2
                S[p, LF + 1, 0] += f0
                S[p, LF + 1, 1] += f1
                S[p, LF + 1, 2] += f2


@nb.njit(fastmath={"contract"}, cache=True)
def _rnea_local_one(start, stop, ints, L, g, mp, q, qd, qdd, tau):
    """:func:`_rnea_local_range` in the calling thread, with its own scratch."""
    _rnea_local_range(start, stop, ints, L, g, mp, q, qd, qdd, tau, np.empty((L.shape[0], LOCAL_ROWS, 3)))


@nb.njit(fastmath={"contract"}, cache=True, parallel=True)
def _rnea_local_parallel(chunks, ints, L, g, mp, q, qd, qdd, tau):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _rnea_local_range(c * N // chunks, (c + 1) * N // chunks, ints, L, g, mp, q, qd, qdd, tau,
                          np.empty((L.shape[0], LOCAL_ROWS, 3)))


@nb.njit(fastmath={"contract"}, cache=True)
def _ee_range(start, stop, ints, L, q, out):
    n = L.shape[0]
    W = _scratch(n)
    zero = np.zeros(_nvel(ints[n - 1]) + ints[4 * n - 1])
    nq = q.shape[1]
    T = _trig_scratch(start, stop, q)
    for s in range(start, stop):
        at = ((s - start) % TRIG_BLOCK) * nq
        if at == 0:
            _block_trig(q, s, min(s + TRIG_BLOCK, stop), T)
        _chain(ints, L, q[s], zero, zero, W, with_com=False, rates=False, T=T, at=at)
        out[s, 0], out[s, 1], out[s, 2] = W[n, PF, 0], W[n, PF, 1], W[n, PF, 2]


@nb.njit(fastmath={"contract"}, cache=True, parallel=True)
def _ee_parallel(chunks, ints, L, q, out):
    N = q.shape[0]
    for c in nb.prange(chunks):
        _ee_range(c * N // chunks, (c + 1) * N // chunks, ints, L, q, out)


_NO_ROWS = np.empty((0, 0))
_NO_3D = np.empty((0, 0, 3))
_NO_4D = np.empty((0, 0, 2, 3))

#: environment variable: the number of threads the batched kernels use (default: numba's)
THREADS_VARIABLE = "CBKIT_THREADS"


def thread_count(threads=None) -> int:
    """The threads a batched call runs on: ``threads`` when given, else the environment
    variable ``CBKIT_THREADS`` when set, else numba's current count (all cores unless
    ``NUMBA_NUM_THREADS`` or ``numba.set_num_threads`` said otherwise); checked to be a
    whole number from 1 to ``numba.config.NUMBA_NUM_THREADS``."""
    import os

    from .errors import InputError

    source = "threads"
    if threads is None:
        env = os.environ.get(THREADS_VARIABLE, "").strip()
        if not env:
            return nb.get_num_threads()
        source, threads = f"the environment variable {THREADS_VARIABLE}", env
        try:
            threads = int(env)
        except ValueError:
            pass
    top = nb.config.NUMBA_NUM_THREADS
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or not 1 <= threads <= top:
        raise InputError(f"{source} must be a whole number from 1 to {top} (numba's NUMBA_NUM_THREADS on this "
                         f"machine), got {threads!r}")
    return int(threads)


def _run(serial, parallel, N, *args, threads=None):
    """A kernel over N states on ``thread_count(threads)`` threads: the batch in as many
    chunks as threads, each chunk a serial loop with its own scratch, so memory besides
    the results does not grow with N. One thread, or fewer than PARALLEL_MIN states (six
    joints; fewer for longer chains), runs the serial loop in the calling thread. The
    thread count numba had is restored after the call."""
    t = thread_count(threads)
    n = args[1].shape[0]  # the links
    if t > 1 and N >= max(2 * t, PARALLEL_MIN * 6 // max(6, n)):
        before = nb.get_num_threads()
        if t != before:
            nb.set_num_threads(t)
        try:
            parallel(t, *args)
        finally:
            if t != before:
                nb.set_num_threads(before)
    else:
        serial(0, N, *args)


def _or_new(out, k, shape, dtype=np.float64):
    """out[k] when the caller gave result arrays (checked by the caller), else a new one."""
    return np.empty(shape, dtype=dtype) if out is None or out[k] is None else out[k]


def fk_frames(chain, q, qd, qdd, links: bool, rates: bool = True, out=None, threads=None):
    """Frames of N states: H (N, n+1, 4, 4) and X (N, n+1, 2, 3), each frame origin's
    velocity and acceleration (without ``rates``: poses alone, by :func:`_poses_range`; X
    empty, qd and qdd unread); with
    ``links``, computed in the same pass, also Wf (N, n+1, 2, 3), each frame's angular
    velocity and acceleration, Hb (N, n, 4, 4), the body frames, Bw (N, n, 2, 3), the
    bodies' angular velocity and acceleration, and C (N, n, 3, 3), the centres of mass'
    position, velocity and acceleration; base frame. ``links`` needs ``rates``.

    chain : cbkit.chain.Chain
    q, qd, qdd : ndarray, shape (N, dof), validated and C-contiguous.
    out : sequence of ndarray or None, optional
        The six arrays (H, X, Wf, Hb, Bw, C; None for one to allocate), C-contiguous
        float64 of the shapes above, checked by the caller.
    """
    n, N = chain.n, q.shape[0]
    H = _or_new(out, 0, (N, n + 1, 4, 4))
    if not rates:
        _run(_poses_range, _poses_parallel, N, chain.ints, chain.links, q, H, threads=threads)
        return H, _NO_4D
    X = _or_new(out, 1, (N, n + 1, 2, 3))
    M = N if links else 0
    Wf, Hb, Bw, C = (_or_new(out, 2, (M, n + 1, 2, 3)), _or_new(out, 3, (M, n, 4, 4)), _or_new(out, 4, (M, n, 2, 3)),
                     _or_new(out, 5, (M, n, 3, 3)))
    _run(_fk_range, _fk_parallel, N, chain.ints, chain.links, bool(links), q, qd, qdd, H, X, Wf, Hb, Bw, C,
         threads=threads)
    return (H, X, Wf, Hb, Bw, C) if links else (H, X)


def rnea(chain, gravity: float, payload: float, q, qd, qdd, wrenches: bool = True, out=None, threads=None):
    """Exact recursive Newton-Euler of N states: tau (N, dof) and, with ``wrenches``,
    F and M (N, n, 3), base frame (else two empty arrays); into ``out`` (tau, F, M, each
    None to allocate) when given. Tau alone, on a tree of R, P and F joints (on a fixed or
    a free root), runs in the bodies' own frames (:func:`_rnea_local_range`); with an S
    joint, and always with the wrenches (they are reported in the base frame), the
    base-frame pass (:func:`_rnea_range`)."""
    N = q.shape[0]
    tau = _or_new(out, 0, (N, chain.nv))
    args = (chain.ints, chain.links, float(gravity), float(payload), q, qd, qdd, tau)
    if wrenches:
        F, M = _or_new(out, 1, (N, chain.n, 3)), _or_new(out, 2, (N, chain.n, 3))
        _run(_rnea_range, _rnea_parallel, N, *args, F, M, threads=threads)
        return tau, F, M
    if chain.body_frame_tau:
        _run(_rnea_local_one, _rnea_local_parallel, N, *args, threads=threads)
    else:
        _run(_rnea_tau_range, _rnea_tau_parallel, N, *args, threads=threads)
    return tau, _NO_3D, _NO_3D


def mass_matrix(chain, payload: float, q, out=None, threads=None):
    """Mass matrices (N, dof, dof) of N configurations (q (N, dof), C-contiguous), into
    ``out`` when given."""
    N, dof = q.shape[0], chain.nv
    if out is None:
        out = np.empty((N, dof, dof))
    _run(_crba_range, _crba_parallel, N, chain.ints, chain.links, float(payload), q, out, threads=threads)
    return out


def forward_dynamics(chain, gravity: float, payload: float, q, qd, tau, out=None, threads=None):
    """Joint accelerations (N, dof) of N states (into ``out`` when given) by the CRBA and
    Cholesky, and a flag (N,) per state, False where the mass matrix is not positive
    definite (q, qd, tau (N, dof), C-contiguous)."""
    N, dof = q.shape[0], chain.nv
    qdd = np.empty((N, dof)) if out is None else out
    ok = np.empty(N, dtype=np.bool_)
    _run(_crba_fd_range, _crba_fd_parallel, N, chain.ints, chain.links, float(gravity), float(payload), q, qd, tau,
         qdd, ok, threads=threads)
    return qdd, ok


def articulated_body(chain, gravity: float, payload: float, q, qd, tau, out=None, threads=None):
    """Forward dynamics by the articulated-body algorithm, O(n) a state: joint
    accelerations (N, nv) (into ``out`` when given) and a flag (N,), False where an
    articulated inertia is not positive definite. Trees of R, P, F joints on a fixed root
    run in the bodies' own frames (:func:`_aba_local_range`); with an S joint or a free
    root, in base-frame spatial vectors (:func:`_aba_range`). q (N, nq), qd and tau
    (N, nv), C-contiguous."""
    N = q.shape[0]
    qdd = np.empty((N, chain.nv)) if out is None else out
    ok = np.empty(N, dtype=np.bool_)
    serial, parallel = (_aba_local_range, _aba_local_parallel) if chain.joint_frames else (_aba_range, _aba_parallel)
    _run(serial, parallel, N, chain.ints, chain.links, float(gravity), float(payload), q, qd, tau, qdd, ok,
         threads=threads)
    return qdd, ok


def end_effector_positions(chain, q, threads=None):
    """End-effector point (N, 3) of N configurations (q of shape (N, dof), C-contiguous)."""
    out = np.empty((q.shape[0], 3))
    _run(_ee_range, _ee_parallel, q.shape[0], chain.ints, chain.links, q, out, threads=threads)
    return out
