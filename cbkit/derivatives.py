"""Exact derivatives of the dynamics: ``dtau/dq``, ``dtau/dqd`` and those of forward dynamics.

Method (``docs/derivatives.md``): forward-mode differentiation of the recursive
Newton-Euler algorithm written in spatial form, in world-frame (base-frame) components,
every direction at once and vectorised over the batch. Not finite differences: the
tangent of each quantity is propagated by the product rule, so the result is exact to
rounding.

The robot is seen as a tree of one-axis *spatial joints* made from its C-B joints
(:func:`spatial_tree`): an R joint is a rotation about z of frame i, a P joint a
translation along z after its constant ``Rz(theta)``, an F link a rigid placement, a
free root (X) a six-axis joint whose axes are its body-frame twist, and an S joint the
mechanism of eq. 2.10: a rotation theta about z, a rotation phi about the body y axis
(link i, which carries the mass) and, at ``(0, 0, a)``, a rotation ``-phi`` about y
that keeps the links after it from turning (their frame i+1 does not depend on phi); a
universal joint (U) a rotation theta about z, then alpha about x at ``(0, 0, h)`` (link
i), ``Ry(beta)`` after.
The constant placements come from :func:`cbkit.notation.after_motion` and
:func:`cbkit.notation.shape_matrix`, the one place the C-B product is built.

In world components the configuration enters only through where each axis and each
body is, and moving the coordinate of axis ``j`` by ``d`` moves the whole subtree
below it rigidly by the world twist ``s_j d``. So the tangent of an axis ``S_k`` along
``q_j`` is ``s_j x S_k`` and that of a spatial inertia ``I_k`` is
``s_j x* I_k - I_k s_j x``, for every ``j`` on the path from the root to ``k`` (zero
elsewhere); the tangents of velocities, accelerations, forces and of
``tau_k = S_k^T f_k`` follow by the product rule through the recursion. For a free root
the directions are the columns of ``Ad(oM_root)``: the derivative is taken with respect
to ``q (+) dq = q exp(dq)``, dq the body-frame (LOCAL) twist, linear then angular, as
Pinocchio's ``computeRNEADerivatives`` takes it.

Mimic joints and the S mechanism's ``-phi`` are linear couplings of the spatial
coordinates ``s = E q`` (in the tangent): ``dtau/dq = E^T (dtau_s/ds) E``.

Also here: :func:`integrate` (``q (+) dq``), the discrete transition of semi-implicit
Euler or RK4, :func:`transition` and its Jacobians :func:`transition_derivatives`, the
derivatives of a frame's velocity and acceleration
(:func:`frame_velocity_derivatives`, :func:`frame_acceleration_derivatives`) and of a
closed chain's constrained forward dynamics (:func:`closed_forward_dynamics_derivatives`).

This numpy path is the reference (``backend="numpy"``) that the compiled kernels of
:mod:`cbkit._deriv_kernels` (the default where numba is installed: batched, ``threads=``,
``out=``) are held to, with Pinocchio's analytical derivatives and central differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .backend import compiled_kernels
from .chain import _kept, per_robot
from .model import BASE, JointType, Robot
from .notation import after_motion, com_in_body, free_pose, quaternion_matrix, shape_matrix
from .state import joint_state, velocity_like

__all__ = ["rnea_derivatives", "forward_dynamics_derivatives", "integrate", "dintegrate", "transition", "transition_derivatives", "jacobian_time_derivative",
           "frame_velocity_derivatives", "frame_acceleration_derivatives", "closed_forward_dynamics_derivatives",
           "INTEGRATORS", "SpatialTree", "spatial_tree", "spatial_state",
           "spatial_kinematics", "moved_inertia"]

#: kinds of spatial joints
_RZ, _RY, _RX, _PZ, _FIXED, _FREE = "Rz", "Ry", "Rx", "Pz", "fixed", "free"


@dataclass(frozen=True, eq=False)
class SpatialTree:
    """A robot as a tree of spatial joints (see the module docstring).

    Attributes
    ----------
    parents : tuple of int
        Parent spatial body of each (-1: the world, the base frame).
    placements : ndarray, shape (nb, 4, 4)
        Constant pose of each joint's frame in its parent body's frame (before its motion).
    kinds : tuple of str
        ``"Rz"``, ``"Ry"``, ``"Pz"``, ``"fixed"`` or ``"free"``.
    columns : tuple of tuple of int
        The spatial coordinates (axes) each body's joint moves: one, six (free) or none.
    ancestors : tuple of ndarray
        The axes on the path from the root to each body, its own included.
    link : tuple of int
        The C-B link (0-based) whose mass a body carries; -1 for the massless bodies of
        an S mechanism. The payload rides on link n's body.
    mass, first_moment, inertia_origin : ndarray, shapes (nb,), (nb, 3), (nb, 3, 3)
        Each body's mass [kg], ``m c`` [kg m] and inertia tensor about its frame's
        origin [kg m^2], in its frame (the payload included on link n's body).
    E : ndarray, shape (ns, nv)
        Spatial velocities from the robot's: ``sd = E qd`` (mimic multipliers, ``-phi``).
    Ex, ex : ndarray, shapes (n1, nq), (n1,)
        The one-axis joints' positions from ``q``: ``s = Ex q + ex`` (``ns - 6`` rows
        when floating: the root's pose is ``q[:7]``).
    """

    parents: tuple
    placements: np.ndarray
    kinds: tuple
    columns: tuple
    ancestors: tuple
    link: tuple
    mass: np.ndarray
    first_moment: np.ndarray
    inertia_origin: np.ndarray
    E: np.ndarray
    Ex: np.ndarray
    ex: np.ndarray

    @property
    def ns(self) -> int:
        return self.E.shape[0]

    @property
    def nb(self) -> int:
        return len(self.parents)


def _about_origin(mass: float, com: np.ndarray, I_com: np.ndarray) -> np.ndarray:
    """Inertia tensor about a frame's origin from the one about the centre of mass ``com``
    (parallel axes)."""
    return I_com + mass * (float(com @ com) * np.eye(3) - np.outer(com, com))


def _build(robot: Robot) -> SpatialTree:
    tree = robot.uncoupled
    coms = com_in_body(tree)
    parents, placements, kinds, columns, link = [], [], [], [], []
    axis_of: list[tuple[int, float]] = []  # each axis: (tree velocity index, multiplier)
    last_body = {}  # C-B link -> the spatial body its children hang from
    own_body = {}  # C-B link -> the spatial body that carries its mass
    for i, joint in enumerate(tree.joints):
        p = tree.parents[i]
        if p == BASE:
            parent, pre = -1, np.eye(4)
        else:
            parent, pre = last_body[p], after_motion(tree.joints[p])
        k0 = tree.velocity_offsets[i]

        def add(kind, placement, par, axes, mass_link):
            cols = tuple(range(len(axis_of), len(axis_of) + len(axes)))
            axis_of.extend(axes)
            parents.append(par), placements.append(placement), kinds.append(kind), columns.append(cols)
            link.append(mass_link)
            return len(parents) - 1

        t = joint.type
        if t is JointType.X:
            b = add(_FREE, pre, parent, [(k0 + c, 1.0) for c in range(6)], i)
            own_body[i] = last_body[i] = b
        elif t is JointType.R:
            own_body[i] = last_body[i] = add(_RZ, pre, parent, [(k0, 1.0)], i)
        elif t is JointType.P:
            own_body[i] = last_body[i] = add(_PZ, pre @ shape_matrix(joint.theta, 0.0, 0.0, 0.0, 0.0), parent,
                                             [(k0, 1.0)], i)
        elif t is JointType.F:
            own_body[i] = last_body[i] = add(_FIXED, pre, parent, [], i)
        elif t is JointType.U:  # theta about z, then alpha about x at (0, 0, h) (link i); Ry(beta) after
            b1 = add(_RZ, pre, parent, [(k0, 1.0)], -1)
            own_body[i] = last_body[i] = add(_RX, shape_matrix(0.0, joint.h, 0.0, 0.0, 0.0), b1, [(k0 + 1, 1.0)], i)
        else:  # S: theta about z, phi about the body y (link i), -phi about y at (0, 0, a)
            b1 = add(_RZ, pre, parent, [(k0, 1.0)], -1)
            b2 = add(_RY, np.eye(4), b1, [(k0 + 1, 1.0)], i)
            b3 = add(_RY, shape_matrix(0.0, joint.a, 0.0, 0.0, 0.0), b2, [(k0 + 1, -1.0)], -1)
            own_body[i], last_body[i] = b2, b3
    nb = len(parents)
    mass, first, inertia = np.zeros(nb), np.zeros((nb, 3)), np.zeros((nb, 3, 3))
    for i, l in enumerate(tree.links):
        b = own_body[i]
        mass[b] = l.mass
        first[b] = l.mass * coms[i]
        inertia[b] = _about_origin(l.mass, coms[i], l.inertia_matrix)
    if robot.payload > 0:  # a point at the end-effector point, on link n
        n = tree.n - 1
        tip = _tip_in_body(tree, n)
        b = own_body[n]
        mass[b] += robot.payload
        first[b] += robot.payload * tip
        inertia[b] += _about_origin(robot.payload, tip, np.zeros((3, 3)))
    ancestors = []
    for b, par in enumerate(parents):
        ancestors.append((ancestors[par] if par >= 0 else ()) + columns[b])
    ns = len(axis_of)
    K = np.zeros((ns, tree.nv))
    for c, (k, mult) in enumerate(axis_of):
        K[c, k] = mult
    E = K @ robot.velocity_coupling
    G, bq = robot.coupling
    Gx = G[7:, 7:] if robot.floating else G
    bx = bq[7:] if robot.floating else bq
    k0 = 6 if robot.floating else 0  # a free root's six axes come first; the one-axis joints' after them
    Kx = K[k0:, k0:]
    Ex = Kx @ Gx
    ex = Kx @ bx
    for a in (E, Ex, ex, mass, first, inertia):
        a.setflags(write=False)
    return SpatialTree(tuple(parents), np.array(placements), tuple(kinds), tuple(columns),
                       tuple(np.array(a, dtype=int) for a in ancestors), tuple(link), mass, first, inertia, E, Ex, ex)


def _tip_in_body(tree: Robot, i: int) -> np.ndarray:
    """The end-effector point (origin of frame i+2, the tip of link i) in link i's body frame."""
    j = tree.joints[i]
    if j.type is JointType.S:
        return np.array([0.0, 0.0, j.a])
    return after_motion(j)[:3, 3].copy()


def spatial_tree(robot: Robot) -> SpatialTree:
    """The robot's :class:`SpatialTree`, built once and kept while the robot lives."""
    return per_robot(robot, _build)


# ----------------------------------------------------------------------------------------
# spatial algebra, (linear, angular) ordering, batched on leading axes
# ----------------------------------------------------------------------------------------


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of 3-vectors on the last axis, broadcast (numpy's ``cross`` costs ten times
    more in its axis handling than in the products, for the small arrays here)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def _cross_m(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Motion cross product ``a x b`` of twists (..., 6)."""
    va, wa, vb, wb = a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
    return np.concatenate([cross(wa, vb) + cross(va, wb), cross(wa, wb)], axis=-1)


def _cross_f(a: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Force cross product ``a x* f`` of a twist and a wrench (..., 6)."""
    va, wa, fl, fa = a[..., :3], a[..., 3:], f[..., :3], f[..., 3:]
    return np.concatenate([cross(wa, fl), cross(wa, fa) + cross(va, fl)], axis=-1)


def _mv(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", M, x)


def moved_inertia(R: np.ndarray, p: np.ndarray, m, h: np.ndarray, Io: np.ndarray):
    """A body's first moment and inertia tensor in another frame: given them in the body's
    frame (``h = m c``, ``Io`` about its origin), and the body frame's pose ``(R, p)`` in
    the other frame, return ``(m p + R h, I)`` with I about the other frame's origin
    (parallel axes), shapes (..., 3) and (..., 3, 3)."""
    c = _mv(R, h)
    Ib = R @ Io @ np.swapaxes(R, -1, -2)
    eye = np.eye(3)
    m = np.asarray(m, dtype=float)[..., None, None]
    pp = np.einsum("...i,...i->...", p, p)[..., None, None]
    pc = np.einsum("...i,...i->...", p, c)[..., None, None]
    I = (Ib + m * (pp * eye - p[..., :, None] * p[..., None, :])
         + 2 * pc * eye - p[..., :, None] * c[..., None, :] - c[..., :, None] * p[..., None, :])
    return m[..., 0] * p + c, I


def _world_inertia(H: np.ndarray, m: float, mc: np.ndarray, Io: np.ndarray) -> np.ndarray:
    """Spatial inertia (..., 6, 6) about the world origin of a body at pose H."""
    h, I_world = moved_inertia(H[..., :3, :3], H[..., :3, 3], m, mc, Io)
    out = np.zeros(H.shape[:-2] + (6, 6))
    S = _skew(h)
    out[..., :3, :3] = m * np.eye(3)
    out[..., :3, 3:] = -S
    out[..., 3:, :3] = S
    out[..., 3:, 3:] = I_world
    return out


def _skew(v: np.ndarray) -> np.ndarray:
    out = np.zeros(v.shape + (3,))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _axes(kind: str, H: np.ndarray) -> np.ndarray:
    """World twists (..., k, 6) of a joint's unit rates at its body pose H."""
    R, p = H[..., :3, :3], H[..., :3, 3]
    batch = H.shape[:-2]
    if kind == _FIXED:
        return np.zeros(batch + (0, 6))
    if kind == _FREE:
        S = np.zeros(batch + (6, 6))
        Rt = np.swapaxes(R, -1, -2)  # rows: the body axes
        S[..., :3, :3] = Rt
        S[..., 3:, 3:] = Rt
        S[..., 3:, :3] = cross(p[..., None, :], Rt)
        return S
    axis = R[..., :, 2] if kind in (_RZ, _PZ) else R[..., :, 0] if kind == _RX else R[..., :, 1]
    if kind == _PZ:
        return np.concatenate([axis, np.zeros_like(axis)], axis=-1)[..., None, :]
    return np.concatenate([cross(p, axis), axis], axis=-1)[..., None, :]


def _motion(kind: str, s: np.ndarray) -> np.ndarray:
    """The joint's own motion (..., 4, 4) at its coordinate s (...)."""
    z = np.zeros_like(s)
    if kind == _RZ:
        return shape_matrix(s, z, z, z, z)
    if kind == _RY:
        return shape_matrix(z, z, z, z, s)
    if kind == _RX:
        return shape_matrix(z, z, z, s, z)
    return shape_matrix(z, s, z, z, z)


def spatial_state(robot: Robot, q: np.ndarray) -> list[np.ndarray]:
    """Poses (N, 4, 4) of every spatial body in the base frame, for checked ``q`` (N, nq)."""
    st = spatial_tree(robot)
    x = q[:, 7:] if robot.floating else q
    s = x @ st.Ex.T + st.ex
    H: list[np.ndarray] = []
    k = 0
    for b, (par, kind) in enumerate(zip(st.parents, st.kinds)):
        X = st.placements[b] if par < 0 else H[par] @ st.placements[b]
        if kind == _FREE:
            X = X @ free_pose(q[:, :7])
        elif kind != _FIXED:
            X = X @ _motion(kind, s[:, k])
            k += 1
        H.append(np.broadcast_to(X, (q.shape[0], 4, 4)) if X.ndim == 2 else X)
    return H


def spatial_kinematics(robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray):
    """Poses, world axes (one array (N, ns, 6) of every axis), velocities and
    accelerations (world twists at the origin, gravity as an upward acceleration of the
    base) of every spatial body, for checked (N, ...) states."""
    st = spatial_tree(robot)
    H = spatial_state(robot, q)
    N = q.shape[0]
    sd, sdd = qd @ st.E.T, qdd @ st.E.T
    axes = np.zeros((N, st.ns, 6))
    v = np.zeros((st.nb, N, 6))
    a = np.zeros((st.nb, N, 6))
    a0 = np.zeros((N, 6))
    a0[:, 2] = robot.gravity
    for b, par in enumerate(st.parents):
        cols = list(st.columns[b])
        S = _axes(st.kinds[b], H[b])
        axes[:, cols] = S
        vp, ap = (v[par], a[par]) if par >= 0 else (np.zeros((N, 6)), a0)
        vJ = np.einsum("nkc,nk->nc", S, sd[:, cols])
        v[b] = vp + vJ
        a[b] = ap + np.einsum("nkc,nk->nc", S, sdd[:, cols]) + _cross_m(vp, vJ)
    return H, axes, v, a


def integrate(robot: Robot, q, dv) -> np.ndarray:
    """``q (+) dv``: the configuration reached from ``q`` along the tangent ``dv`` in unit
    time (Pinocchio's ``integrate``): ``q + dv`` for the joint coordinates; a free root's
    pose times ``exp(dv[:6])``, dv[:6] its body-frame (LOCAL) twist, linear then angular
    (the SE(3) exponential, so the quaternion stays unit).

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
    dv : array_like, shape (..., nv)

    Returns
    -------
    ndarray, shape (..., nq)
    """
    q, _, _ = joint_state(robot, q)
    dv = velocity_like(robot, "dv", dv, q)
    if not robot.floating:
        return q + dv
    v, w = dv[..., :3], dv[..., 3:6]
    th = np.linalg.norm(w, axis=-1)[..., None]
    small = th < 1e-6
    t = np.where(small, 1.0, th)
    # V = I + b [w] + c [w]^2 with series where theta is tiny
    b = np.where(small, 0.5 - th**2 / 24, (1 - np.cos(t)) / t**2)
    c = np.where(small, 1.0 / 6 - th**2 / 120, (t - np.sin(t)) / t**3)
    wv = cross(w, v)
    p = v + b * wv + c * cross(w, wv)
    half = np.where(small, 0.5 - th**2 / 48, np.sin(t / 2) / t)
    dqv, dqw = half * w, np.cos(th / 2)
    q0v, q0w = q[..., 3:6], q[..., 6:7]
    quat = np.concatenate([q0w * dqv + dqw * q0v + cross(q0v, dqv), q0w * dqw - np.sum(q0v * dqv, -1, keepdims=True)],
                          axis=-1)
    R0 = quaternion_matrix(q[..., 3:7])
    pos = q[..., :3] + _mv(R0, p)
    return np.concatenate([pos, quat, q[..., 7:] + dv[..., 6:]], axis=-1)


# ----------------------------------------------------------------------------------------
# inverse dynamics and its tangents
# ----------------------------------------------------------------------------------------


def _rnea_tangents(robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray):
    """tau_s (N, ns) and its tangents (N, 2 ns, ns): along each spatial position
    direction, then each spatial velocity direction.

    A body's velocity, acceleration and own wrench depend only on the axes on its path
    from the root (``ancestors``): their tangents are carried in those 2 m directions
    alone (its parent's are the first of them), and scattered into the 2 ns directions of
    the subtree sums on the way back."""
    st = spatial_tree(robot)
    H = spatial_state(robot, q)
    N, ns, nb = q.shape[0], st.ns, st.nb
    D = 2 * ns
    sd, sdd = qd @ st.E.T, qdd @ st.E.T
    axes = np.zeros((N, ns, 6))
    v, a_cur, f = np.zeros((nb, N, 6)), np.zeros((nb, N, 6)), np.zeros((nb, N, 6))
    dv, da = [None] * nb, [None] * nb  # compact: (N, 2 m_b, 6)
    df = np.zeros((nb, N, D, 6))
    S_all, dS_all = [], []
    a0 = np.zeros((N, 6))
    a0[:, 2] = robot.gravity
    zero6 = np.zeros((N, 6))
    for b, par in enumerate(st.parents):
        cols = list(st.columns[b])
        k = len(cols)
        anc = st.ancestors[b]
        m = len(anc)
        S = _axes(st.kinds[b], H[b])  # (N, k, 6)
        axes[:, cols] = S
        Tq = axes[:, anc]  # the twist each position direction moves this body by, (N, m, 6)
        dS = _cross_m(Tq[:, :, None, :], S[:, None, :, :])  # (N, m, k, 6)
        # the parent's tangents, in this body's directions (its ancestors are the first mp)
        dvp, dap = np.zeros((N, 2 * m, 6)), np.zeros((N, 2 * m, 6))
        if par >= 0:
            vp, ap = v[par], a_cur[par]
            mp = len(st.ancestors[par])
            dvp[:, :mp], dvp[:, m:m + mp] = dv[par][:, :mp], dv[par][:, mp:]
            dap[:, :mp], dap[:, m:m + mp] = da[par][:, :mp], da[par][:, mp:]
        else:
            vp, ap = zero6, a0
        vJ = np.einsum("nkc,nk->nc", S, sd[:, cols])
        dvJ = np.zeros((N, 2 * m, 6))
        dvJ[:, :m] = np.einsum("ndkc,nk->ndc", dS, sd[:, cols])
        dvJ[:, 2 * m - k:] += S  # the rate directions of this body's own axes (the last k)
        v[b] = vp + vJ
        dv[b] = dvp + dvJ
        a = ap + np.einsum("nkc,nk->nc", S, sdd[:, cols]) + _cross_m(vp, vJ)
        dab = dap + _cross_m(dvp, vJ[:, None]) + _cross_m(vp[:, None], dvJ)
        dab[:, :m] += np.einsum("ndkc,nk->ndc", dS, sdd[:, cols])
        a_cur[b], da[b] = a, dab
        I = _world_inertia(H[b], st.mass[b], st.first_moment[b], st.inertia_origin[b])
        Ia, Iv = _mv(I, a), _mv(I, v[b])
        # tangent of I x along T: T x* (I x) - I (T x), position directions only
        dIv = _mv(I[:, None], dv[b])
        dIv[:, :m] += _cross_f(Tq, Iv[:, None]) - _mv(I[:, None], _cross_m(Tq, v[b][:, None]))
        f[b] = Ia + _cross_f(v[b], Iv)
        dfb = _mv(I[:, None], dab) + _cross_f(dv[b], Iv[:, None]) + _cross_f(v[b][:, None], dIv)
        dfb[:, :m] += _cross_f(Tq, Ia[:, None]) - _mv(I[:, None], _cross_m(Tq, a[:, None]))
        df[b][:, anc] += dfb[:, :m]
        df[b][:, ns + anc] += dfb[:, m:]
        S_all.append(S), dS_all.append(dS)
    tau = np.zeros((N, ns))
    dtau = np.zeros((N, D, ns))
    for b in range(nb - 1, -1, -1):
        par = st.parents[b]
        cols = list(st.columns[b])
        if cols:
            tau[:, cols] = np.einsum("nkc,nc->nk", S_all[b], f[b])
            dtau[:, :, cols] = np.einsum("nkc,ndc->ndk", S_all[b], df[b])
            dtau[:, st.ancestors[b][:, None], cols] += np.einsum("ndkc,nc->ndk", dS_all[b], f[b])
        if par >= 0:
            f[par] += f[b]
            df[par] += df[b]
    return tau, dtau


#: float64 values the recursion's work arrays may hold at once (2**24, 128 MiB): a batch
#: runs in chunks of states that fit
WORK_VALUES = 2**24


def _flat(robot: Robot, q, qd, third, name: str):
    """Checked states, flat (N, ...), with their batch shape; a batch whose results
    would pass :data:`cbkit.state.MAX_BATCH_VALUES` is refused before anything runs."""
    from .state import check_budget

    q, qd, _ = joint_state(robot, q, qd)
    third = velocity_like(robot, name, third, q)
    batch = q.shape[:-1]
    check_budget("the batch of states", int(np.prod(batch, dtype=np.int64)), 3 * robot.nv * max(robot.nv, 1))
    return batch, q.reshape(-1, robot.nq), qd.reshape(-1, robot.nv), third.reshape(-1, robot.nv)


def chunks(robot: Robot, N: int, per_state: int | None = None):
    """Slices of at most as many states as fit :data:`WORK_VALUES` (``per_state`` values
    each: by default what :func:`_rnea_tangents` holds)."""
    st = spatial_tree(robot)
    per = per_state or 4 * st.nb * 2 * st.ns * 6 + 1
    step = max(1, WORK_VALUES // per)
    return [slice(k, min(N, k + step)) for k in range(0, max(N, 1), step)]


def _derivatives(robot: Robot, Q, V, A):
    """dtau/dq, dtau/dqd (N, nv, nv) of flat checked states, chunk by chunk."""
    N, nv = Q.shape[0], robot.nv
    dq, dqd = np.empty((N, nv, nv)), np.empty((N, nv, nv))
    for c in chunks(robot, N):
        _, dq[c], dqd[c] = _project(robot, *_rnea_tangents(robot, Q[c], V[c], A[c]))
    return dq, dqd


def _project(robot: Robot, tau_s, dtau):
    E = spatial_tree(robot).E
    ns = E.shape[0]
    dq = np.swapaxes(dtau[:, :ns], -1, -2)  # (N, ns out, ns in)
    dqd = np.swapaxes(dtau[:, ns:], -1, -2)
    return tau_s @ E, E.T @ dq @ E, E.T @ dqd @ E


def rnea_derivatives(robot: Robot, q, qd, qdd, *, backend: str = "auto", threads: int | None = None,
                     out=None) -> tuple[np.ndarray, np.ndarray]:
    """Partial derivatives of the inverse dynamics ``tau = ID(q, qd, qdd)``.

    Exact (forward-mode differentiation of the spatial recursive Newton-Euler algorithm,
    see the module docstring), with the robot's gravity and payload; mimic joints are
    coupled (``q`` is the robot's independent coordinates). ``dtau/dqdd`` is the mass
    matrix (:func:`cbkit.mass_matrix`).

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
    qd, qdd : array_like, shape (..., nv)
    backend : {"auto", "numpy", "compiled"}
        ``"auto"``: the compiled kernels (:mod:`cbkit._deriv_kernels`, one pass a state)
        where numba is installed; ``"numpy"``: the reference here, which the tests hold
        them equal to (1e-12).
    threads : int, optional
        Threads of the compiled batch, as in :func:`cbkit.inverse_dynamics`.
    out : tuple of two ndarrays, optional
        The caller's float64 C-contiguous arrays of shape (..., nv, nv) to write
        ``dtau_dq``, ``dtau_dqd`` into; they are returned.

    Returns
    -------
    dtau_dq, dtau_dqd : ndarray, shape (..., nv, nv)
        ``[i, j] = d tau_i / d q_j`` [N m/rad, N/m, ...]. On a floating base the first
        six columns of ``dtau_dq`` differentiate along ``q (+) dq``, dq the root's
        body-frame (LOCAL) twist, linear then angular: Pinocchio's
        ``computeRNEADerivatives`` convention.
    """
    if (type(q) is np.ndarray and q.ndim == 1 and out is None and threads is None
            and (backend == "auto" or backend == "compiled")):
        done = _compiled_one(robot, q, qd, qdd, False)
        if done is not None:
            return done
    kernels = compiled_kernels(backend)
    batch, Q, V, A = _flat(robot, q, qd, qdd, "qdd")
    nv = robot.nv
    shape = batch + (nv, nv)
    into = _outs(out, 2, shape, (q, qd, qdd, Q, V, A))
    if kernels is None:
        dq, dqd = _derivatives(robot, Q, V, A)
        return _placed_into(into, (dq.reshape(shape), dqd.reshape(shape)))
    D1, D2 = (np.empty((Q.shape[0], nv, nv)) if o is None else o.reshape(-1, nv, nv) for o in (into or (None, None)))
    _compiled(robot, kernels, Q, V, A, False, D1, D2, None, threads)
    return (into[0], into[1]) if into is not None else (D1.reshape(shape), D2.reshape(shape))


def forward_dynamics_derivatives(robot: Robot, q, qd, tau, *, backend: str = "auto", threads: int | None = None,
                                 out=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Partial derivatives of the forward dynamics ``qdd = FD(q, qd, tau)``.

    At ``qdd = FD(q, qd, tau)`` (:func:`cbkit.forward_dynamics`), differentiating
    ``ID(q, qd, FD(q, qd, tau)) = tau``: ``dqdd/dq = -M^-1 dtau/dq``,
    ``dqdd/dqd = -M^-1 dtau/dqd``, ``dqdd/dtau = M^-1``, with the exact
    :func:`rnea_derivatives` and the mass matrix :func:`cbkit.mass_matrix` (compiled:
    qdd, M, its Cholesky inverse and the derivatives in one call a state).

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
    qd, tau : array_like, shape (..., nv)
    backend, threads : as in :func:`rnea_derivatives`
    out : tuple of three ndarrays, optional
        The caller's float64 C-contiguous arrays of shape (..., nv, nv) for the three
        results; they are returned.

    Returns
    -------
    dqdd_dq, dqdd_dqd, dqdd_dtau : ndarray, shape (..., nv, nv)
        The floating base's tangent convention as in :func:`rnea_derivatives`
        (Pinocchio's ``computeABADerivatives``).

    Raises
    ------
    InputError
        Bad shapes or non-finite values, or a singular mass matrix.
    """
    from .rigid_body import forward_dynamics, mass_matrix

    if (type(q) is np.ndarray and q.ndim == 1 and out is None and threads is None
            and (backend == "auto" or backend == "compiled")):
        done = _compiled_one(robot, q, qd, tau, True)
        if done is not None:
            return done
    kernels = compiled_kernels(backend)
    batch, Q, V, T = _flat(robot, q, qd, tau, "tau")
    nv = robot.nv
    shape = batch + (nv, nv)
    into = _outs(out, 3, shape, (q, qd, tau, Q, V, T))
    if kernels is None:
        qdd = forward_dynamics(robot, Q, V, T)
        Minv = np.linalg.inv(mass_matrix(robot, Q))
        Minv = 0.5 * (Minv + np.swapaxes(Minv, -1, -2))
        dq, dqd = _derivatives(robot, Q, V, qdd)
        return _placed_into(into, ((-Minv @ dq).reshape(shape), (-Minv @ dqd).reshape(shape), Minv.reshape(shape)))
    D1, D2, D3 = (np.empty((Q.shape[0], nv, nv)) if o is None else o.reshape(-1, nv, nv)
                  for o in (into or (None, None, None)))
    _compiled(robot, kernels, Q, V, T, True, D1, D2, D3, threads)
    if into is not None:
        return into[0], into[1], into[2]
    return D1.reshape(shape), D2.reshape(shape), D3.reshape(shape)


_NO_3D = np.empty((0, 0, 0))
_NO_2D = np.empty((0, 0))


def _singular(robot: Robot):
    from .errors import InputError

    return InputError(f"{robot.name}: the mass matrix is singular (a joint moves no mass or inertia)")


def _kernel_arrays(robot: Robot):
    """What :mod:`cbkit._deriv_kernels` takes besides the states, kept while the robot lives."""
    from ._deriv_kernels import derivative_arrays

    return derivative_arrays(robot)


def _compiled(robot: Robot, kernels, Q, V, third, fd: bool, D1, D2, D3, threads) -> None:
    """The compiled derivatives of flat checked states into D1, D2 (and M^-1 into D3)."""
    from ._deriv_kernels import deriv_batch

    ints, L, g, mp, C, _ = per_robot(robot, _kernel_arrays)
    ok = np.ones(Q.shape[0] if fd else 0, dtype=np.bool_)
    deriv_batch(ints, L, g, mp, C, Q, V, third, fd, D1, D2, D3 if fd else _NO_3D, ok, kernels.thread_count(threads))
    if fd and not ok.all():
        raise _singular(robot)


_ONE: dict = {}  # robot -> (the lean dispatcher, ints, L, g, mp, C, nv), kept while the robot lives


def _one_build(robot: Robot):
    if compiled_kernels("auto") is None:
        return None
    from ._deriv_kernels import deriv_one

    return (deriv_one(),) + per_robot(robot, _kernel_arrays)


def _compiled_one(robot: Robot, q, qd, third, fd: bool):
    """One state (q a float64 vector) by one lean compiled call, which checks its lengths,
    finiteness and a free root's quaternion itself; None where it does not take the state
    (the checked path then accepts or names it) or without numba."""
    hit = _ONE.get(id(robot))
    found = hit[1] if hit is not None and hit[0]() is robot else _kept(_ONE, robot, _one_build)
    if found is None:
        return None
    one, ints, L, g, mp, C, nv = found
    D1, D2 = np.empty((nv, nv)), np.empty((nv, nv))
    D3 = np.empty((nv, nv)) if fd else _NO_2D
    try:
        done = one(ints, L, g, mp, C, q, qd, third, fd, D1, D2, D3)
    except TypeError:  # not writable float64 C vectors: the checked path converts or names them
        return None
    if done == 1:
        return (D1, D2, D3) if fd else (D1, D2)
    if done == 2:
        raise _singular(robot)
    return None


def _outs(out, k: int, shape, inputs):
    """The caller's ``out=`` (a tuple of k arrays of ``shape``), checked, or None."""
    from .errors import InputError
    from .state import out_array

    if out is None:
        return None
    if not isinstance(out, (tuple, list)) or len(out) != k:
        raise InputError(f"out must be a tuple of {k} float64 arrays of shape {tuple(shape)}, got {type(out).__name__}")
    arrays = [out_array(f"out[{i}]", o, shape, inputs) for i, o in enumerate(out)]
    for i in range(k):
        for j in range(i):
            if np.may_share_memory(arrays[i], arrays[j]):
                raise InputError(f"out[{i}] shares memory with out[{j}]: each result needs its own array")
    return arrays


def _placed_into(into, values):
    """``values``, or copied into the caller's arrays and those returned."""
    if into is None:
        return values
    for o, v in zip(into, values):
        np.copyto(o, v)
    return tuple(into)


# ----------------------------------------------------------------------------------------
# the discrete transition: semi-implicit Euler
# ----------------------------------------------------------------------------------------


def _step(dt) -> float:
    from .errors import InputError

    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)) or not 0 < dt <= 1.0:
        raise InputError(f"dt must be a number in (0, 1] s, got {dt!r}")
    return float(dt)


def transition(robot: Robot, q, qd, tau, dt: float, *, integrator: str = "euler") -> tuple[np.ndarray, np.ndarray]:
    """One step of semi-implicit (symplectic) Euler, MuJoCo's ``Euler`` integrator without
    damping: ``qd' = qd + dt FD(q, qd, tau)``, ``q' = q (+) dt qd'`` (:func:`integrate`);
    or, ``integrator="rk4"``, of the classical explicit Runge-Kutta method of order 4
    (MuJoCo's ``RK4``, :func:`_rk4`).

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
    qd, tau : array_like, shape (..., nv)
    dt : float
        The step [s], in (0, 1].
    integrator : {"euler", "rk4"}
        Semi-implicit Euler (the default, as MuJoCo's) or RK4.

    Returns
    -------
    q_next, qd_next : ndarray, shapes (..., nq), (..., nv)
    """
    from .rigid_body import forward_dynamics

    h = _step(dt)
    rk4 = _integrator(integrator)
    q, qd, _ = joint_state(robot, q, qd)
    tau = velocity_like(robot, "tau", tau, q)
    if rk4:
        return _rk4(robot, q, qd, tau, h)[:2]
    qd_next = qd + h * forward_dynamics(robot, q, qd, tau)
    return integrate(robot, q, h * qd_next), qd_next


def dintegrate(robot: Robot, q, dv) -> tuple[np.ndarray, np.ndarray]:
    """The Jacobians of ``q' = q (+) dv`` (:func:`integrate`) in the tangent spaces:
    ``d q' = D0 d q + D1 d dv`` (Pinocchio's ``dIntegrate`` with ``ARG0`` and ``ARG1``).

    The identity for the joint coordinates; for a free root ``D0 = Ad(exp(dv)^-1)`` and
    ``D1`` the right Jacobian of the SE(3) exponential at ``dv[:6]`` (linear then angular).

    Returns
    -------
    D0, D1 : ndarray, shape (..., nv, nv)
    """
    q, _, _ = joint_state(robot, q)
    dv = velocity_like(robot, "dv", dv, q)
    batch, nv = q.shape[:-1], robot.nv
    D0 = np.broadcast_to(np.eye(nv), batch + (nv, nv)).copy()
    D1 = D0.copy()
    if not robot.floating:
        return D0, D1
    rho, phi = dv[..., :3], dv[..., 3:6]
    th = np.linalg.norm(phi, axis=-1)[..., None, None]
    small = th < 1e-4
    t = np.where(small, 1.0, th)
    P, Rh = _skew(phi), _skew(rho)
    # exp(dv): rotation and translation
    a = np.where(small, 1 - th**2 / 6, np.sin(t) / t)
    b = np.where(small, 0.5 - th**2 / 24, (1 - np.cos(t)) / t**2)
    c = np.where(small, 1.0 / 6 - th**2 / 120, (t - np.sin(t)) / t**3)
    d = np.where(small, 1.0 / 24 - th**2 / 720, (t**2 + 2 * np.cos(t) - 2) / (2 * t**4))
    e = np.where(small, 1.0 / 120 - th**2 / 2520, (2 * t - 3 * np.sin(t) + t * np.cos(t)) / (2 * t**5))
    eye = np.eye(3)
    PP = P @ P
    R = eye + a * P + b * PP
    V = eye + b * P + c * PP
    p = _mv(V, rho)
    Rt = np.swapaxes(R, -1, -2)
    # Ad of exp(dv)^-1 = (R^T, -R^T p): [[R^T, -R^T [p]], [0, R^T]]
    D0[..., :3, :3] = Rt
    D0[..., :3, 3:6] = -Rt @ _skew(p)
    D0[..., 3:6, 3:6] = Rt
    # right Jacobian J_r(xi) = J_l(-xi): J_l(phi) = I + b [phi] + c [phi]^2, and Barfoot's Q_l
    def q_left(Rh, P, PP):
        return (0.5 * Rh + c * (P @ Rh + Rh @ P + P @ Rh @ P) + d * (PP @ Rh + Rh @ PP - 3 * P @ Rh @ P)
                + e * (P @ Rh @ PP + PP @ Rh @ P))
    Jr = eye - b * P + c * PP
    D1[..., :3, :3] = Jr
    D1[..., 3:6, 3:6] = Jr
    D1[..., :3, 3:6] = q_left(-Rh, -P, PP)
    return D0, D1


def transition_derivatives(robot: Robot, q, qd, tau, dt: float, *, integrator: str = "euler"
                           ) -> tuple[np.ndarray, np.ndarray]:
    """The transition's Jacobians ``A = dx'/dx`` and ``B = dx'/dtau``, x = (q, qd), as
    MuJoCo's ``mjd_transitionFD`` lays them out (positions, then velocities), exact, from
    :func:`forward_dynamics_derivatives` and :func:`dintegrate` (``D0``, ``D1``: the
    identity on a fixed base). ``integrator="rk4"``: the chain rule through the four
    stages of :func:`_rk4`. Semi-implicit Euler:

        dqd'/dq = dt Fq,                dqd'/dqd = I + dt Fv,       dqd'/dtau = dt M^-1
        dq'/dq  = D0 + D1 dt dqd'/dq,   dq'/dqd  = D1 dt dqd'/dqd,  dq'/dtau  = D1 dt dqd'/dtau

    On a floating base q is taken in the tangent space, Pinocchio's convention (the root's
    body-frame twist; MuJoCo's free joint differs: its linear velocity is in the world
    frame).

    Returns
    -------
    A : ndarray, shape (..., 2 nv, 2 nv)
    B : ndarray, shape (..., 2 nv, nv)

    Raises
    ------
    InputError
        A bad ``dt`` or state.
    """
    from .rigid_body import forward_dynamics

    h = _step(dt)
    if _integrator(integrator):
        q, qd, _ = joint_state(robot, q, qd)
        return _rk4(robot, q, qd, velocity_like(robot, "tau", tau, q), h, derivatives=True)[2:]
    Fq, Fv, Minv = forward_dynamics_derivatives(robot, q, qd, tau)
    nv = robot.nv
    eye = np.eye(nv)
    vq, vv, vu = h * Fq, eye + h * Fv, h * Minv
    if robot.floating:
        q, qd, _ = joint_state(robot, q, qd)
        qd_next = qd + h * forward_dynamics(robot, q, qd, velocity_like(robot, "tau", tau, q))
        D0, D1 = dintegrate(robot, q, h * qd_next)
    else:
        D0, D1 = eye, eye
    A = np.concatenate([np.concatenate([D0 + h * D1 @ vq, h * D1 @ vv], -1), np.concatenate([vq, vv], -1)], -2)
    B = np.concatenate([h * D1 @ vu, vu], -2)
    return A, B


# ----------------------------------------------------------------------------------------
# the Jacobian's time derivative
# ----------------------------------------------------------------------------------------


def _frame_body(robot: Robot, frame) -> tuple[int, np.ndarray]:
    """The spatial body a ``frame=`` argument rides on and the frame's pose in it."""
    from .kinematics import resolve_frame

    cb, link, pose = resolve_frame(robot, frame)
    st = spatial_tree(robot)
    if cb is not None:  # C-B frame cb + 1: the base, or the tip of link cb - 1
        if cb == 0:
            return -1, np.eye(4)
        i = cb - 1
        last = max(b for b, l in enumerate(_body_links(st)) if l == i)  # the tip body of an S mechanism too
        return last, after_motion(robot.uncoupled.joints[i])
    if link < 0:
        return -1, np.asarray(pose, dtype=float)
    return st.link.index(link), np.asarray(pose, dtype=float)


def _body_links(st: SpatialTree) -> list[int]:
    """The C-B link each spatial body belongs to (an S mechanism's three bodies to its link)."""
    out, current = [], -1
    for b, l in enumerate(st.link):
        if l >= 0:
            current = l
        elif st.kinds[b] == _RZ:  # the first body of an S mechanism: the link that follows
            current = next(l2 for l2 in st.link[b:] if l2 >= 0)
        out.append(current)
    return out


def jacobian_time_derivative(robot: Robot, q, qd, *, frame=None) -> tuple[np.ndarray, np.ndarray]:
    """The geometric Jacobian of a frame and its time derivative ``dJ/dt``, exact.

    The Jacobian of :func:`cbkit.jacobian` with ``reference="local_world_aligned"`` (rows
    0-2: the frame origin's linear velocity, 3-5: the frame's angular velocity, base-frame
    axes); its time derivative from the spatial axes' ``d s_c/dt = v_body x s_c``:
    ``dJ_c/dt = (ds_lin + ds_ang x p + s_ang x p_dot, ds_ang)`` (Pinocchio's
    ``getFrameJacobianTimeVariation`` in ``LOCAL_WORLD_ALIGNED``). ``dJ/dt qd`` is
    :func:`cbkit.jacobian_dot_qd` (the frame origin's classical acceleration at
    ``qdd = 0``), computed another way.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
    qd : array_like, shape (..., nv)
    frame : int or str, optional
        A C-B frame number 1..n+1 (None: n+1), a named frame or a link name.

    Returns
    -------
    J, J_dot : ndarray, shape (..., 6, nv)
    """
    q, qd, _ = joint_state(robot, q, qd)
    batch = q.shape[:-1]
    Q, V = q.reshape(-1, robot.nq), qd.reshape(-1, robot.nv)
    N, st = Q.shape[0], spatial_tree(robot)
    body, X = _frame_body(robot, frame)
    H, axes, v, _ = spatial_kinematics(robot, Q, V, np.zeros_like(V))
    ns = st.ns
    J, Jd = np.zeros((N, 6, ns)), np.zeros((N, 6, ns))
    if body >= 0:
        P = H[body] @ X
        p = P[:, :3, 3]
        vb = v[body]
        p_dot = vb[:, :3] + cross(vb[:, 3:], p)
        owner = np.empty(ns, dtype=int)
        for b, cols in enumerate(st.columns):
            owner[list(cols)] = b
        anc = st.ancestors[body]
        s = axes[:, anc]  # (N, m, 6)
        ds = _cross_m(np.swapaxes(v[owner[anc]], 0, 1), s)
        J[:, :3, anc] = np.swapaxes(s[..., :3] + cross(s[..., 3:], p[:, None]), 1, 2)
        J[:, 3:, anc] = np.swapaxes(s[..., 3:], 1, 2)
        Jd[:, :3, anc] = np.swapaxes(ds[..., :3] + cross(ds[..., 3:], p[:, None]) + cross(s[..., 3:], p_dot[:, None]),
                                     1, 2)
        Jd[:, 3:, anc] = np.swapaxes(ds[..., 3:], 1, 2)
    E = st.E
    return (J @ E).reshape(batch + (6, robot.nv)), (Jd @ E).reshape(batch + (6, robot.nv))


# ----------------------------------------------------------------------------------------
# the discrete transition: RK4
# ----------------------------------------------------------------------------------------

#: the integrators of :func:`transition`
INTEGRATORS = ("euler", "rk4")
#: RK4's stages: each stage's state is the first moved by c_i dt times the previous stage's rates
_RK4_C = (0.0, 0.5, 0.5, 1.0)
_RK4_B = (1.0 / 6, 1.0 / 3, 1.0 / 3, 1.0 / 6)


def _integrator(name) -> bool:
    """True for RK4, False for semi-implicit Euler; anything else refused."""
    from .errors import InputError

    if not isinstance(name, str) or name not in INTEGRATORS:
        raise InputError(f"integrator must be one of {', '.join(map(repr, INTEGRATORS))}, got {name!r}")
    return name == "rk4"


def _rk4(robot: Robot, q, qd, tau, h: float, derivatives: bool = False):
    """One step of the classical RK4 (MuJoCo's ``mj_RungeKutta(m, d, 4)``) for checked
    states: stage i at ``q_i = q (+) h c_i v_{i-1}``, ``v_i = qd + h c_i a_{i-1}``,
    ``a_i = FD(q_i, v_i, tau)``; then ``q' = q (+) h sum b_i v_i``, ``qd' = qd + h sum
    b_i a_i`` (c = 0, 1/2, 1/2, 1; b = 1/6, 1/3, 1/3, 1/6). The positions move along the
    tangent, as MuJoCo's ``mj_integratePos`` (a free root: :func:`integrate`, its body twist).

    With ``derivatives``, also ``A``, ``B`` by the chain rule: each stage's tangent with
    respect to (dq, dqd, dtau), ``d q_i = D0 dq + D1 h c_i d v_{i-1}`` (:func:`dintegrate`
    at ``q, h c_i v_{i-1}``), ``d a_i = Fq d q_i + Fv d v_i + M^-1 dtau``
    (:func:`forward_dynamics_derivatives` at the stage).

    Returns ``(q', qd')`` or ``(q', qd', A, B)``.
    """
    from .rigid_body import forward_dynamics

    nv = robot.nv
    batch = q.shape[:-1]
    eye = np.eye(nv)
    zero = np.zeros((nv, nv))
    P0 = np.broadcast_to(np.concatenate([eye, zero, zero], -1), batch + (nv, 3 * nv))  # d q  / d(q, qd, tau)
    V0 = np.broadcast_to(np.concatenate([zero, eye, zero], -1), batch + (nv, 3 * nv))  # d qd / d(q, qd, tau)
    U0 = np.concatenate([zero, zero, eye], -1)
    vs, accs, dvs, das = [], [], [], []
    for c in _RK4_C:
        if c == 0.0:
            qi, vi = q, qd
            dqi, dvi = P0, V0
        else:
            step = h * c * vs[-1]
            qi, vi = integrate(robot, q, step), qd + h * c * accs[-1]
            if derivatives:
                D0, D1 = dintegrate(robot, q, step)
                dqi = D0 @ P0 + h * c * D1 @ dvs[-1]
                dvi = V0 + h * c * das[-1]
        if derivatives:
            Fq, Fv, Minv = forward_dynamics_derivatives(robot, qi, vi, tau)
            dvs.append(dvi)
            das.append(Fq @ dqi + Fv @ dvi + Minv @ U0)
        vs.append(vi)
        accs.append(forward_dynamics(robot, qi, vi, tau))
    step = h * sum(b * v for b, v in zip(_RK4_B, vs))
    q_next = integrate(robot, q, step)
    qd_next = qd + h * sum(b * a for b, a in zip(_RK4_B, accs))
    if not derivatives:
        return q_next, qd_next
    D0, D1 = dintegrate(robot, q, step)
    dq_next = D0 @ P0 + h * D1 @ sum(b * d for b, d in zip(_RK4_B, dvs))
    dv_next = V0 + h * sum(b * d for b, d in zip(_RK4_B, das))
    J = np.concatenate([dq_next, dv_next], -2)  # (..., 2 nv, 3 nv)
    return q_next, qd_next, J[..., :2 * nv], J[..., 2 * nv:]


# ----------------------------------------------------------------------------------------
# derivatives of a frame's velocity and acceleration
# ----------------------------------------------------------------------------------------


def _path_tangents(robot: Robot, Q: np.ndarray, V: np.ndarray, A: np.ndarray, body: int):
    """World twist v and spatial acceleration a (without gravity) of spatial body
    ``body`` at flat checked states, and their tangents along every spatial position and
    rate direction, by the forward pass along the path from the root alone:

        v_b = v_p + S_b sd_b,   a_b = a_p + S_b sdd_b + v_p x (S_b sd_b),   dS_b/ds_j = s_j x S_b

    Returns ``H, axes, v, a, dv_q, dv_v, da_q, da_v`` ((N, ns, 6) tangents; ``da/dsdd``
    is ``dv_v``: the acceleration is ``S sdd`` in sdd, as the velocity is in sd)."""
    st = spatial_tree(robot)
    H = spatial_state(robot, Q)
    N, ns = Q.shape[0], st.ns
    sd, sdd = V @ st.E.T, A @ st.E.T
    axes = np.zeros((N, ns, 6))
    v, a = np.zeros((N, 6)), np.zeros((N, 6))
    dvq, dvv, daq, dav = (np.zeros((N, ns, 6)) for _ in range(4))
    path = []
    b = body
    while b >= 0:
        path.append(b)
        b = st.parents[b]
    for b in reversed(path):
        cols = list(st.columns[b])
        if not cols:
            continue
        S = _axes(st.kinds[b], H[b])  # (N, k, 6)
        axes[:, cols] = S
        anc = st.ancestors[b]
        vJ = np.einsum("nkc,nk->nc", S, sd[:, cols])
        dS = _cross_m(axes[:, anc][:, :, None, :], S[:, None, :, :])  # (N, m, k, 6)
        dvJq = np.zeros((N, ns, 6))
        dvJq[:, anc] = np.einsum("nmkc,nk->nmc", dS, sd[:, cols])
        dvJv = np.zeros((N, ns, 6))
        dvJv[:, cols] = S
        aq = daq + _cross_m(dvq, vJ[:, None]) + _cross_m(v[:, None], dvJq)
        aq[:, anc] += np.einsum("nmkc,nk->nmc", dS, sdd[:, cols])
        dav = dav + _cross_m(dvv, vJ[:, None]) + _cross_m(v[:, None], dvJv)
        daq = aq
        a = a + np.einsum("nkc,nk->nc", S, sdd[:, cols]) + _cross_m(v, vJ)
        v = v + vJ
        dvq, dvv = dvq + dvJq, dvv + dvJv
    return H, axes, v, a, dvq, dvv, daq, dav


def _frame_motion(robot: Robot, Q, V, A, frame, reference: str):
    """A frame's velocity (or acceleration) in ``reference`` and its tangents, (N, 6) and
    (N, 6, ns) each, from :func:`_path_tangents`: the world twist moved to the frame's
    origin p (``lin + ang x p``; ``dp/ds_j = s_j`` at p) and, ``"local"``, turned into
    the frame's axes (``d(R^T x)/ds_j = R^T (dx - w_j x x)``)."""
    from .errors import InputError
    from .kinematics import _REFERENCES

    if reference not in _REFERENCES:
        raise InputError(f"unknown reference {reference!r}; choose one of {', '.join(_REFERENCES)}")
    st = spatial_tree(robot)
    N, ns = Q.shape[0], st.ns
    body, X = _frame_body(robot, frame)
    if body < 0:  # fixed in the base frame: at rest
        z = np.zeros((N, 6))
        Z = np.zeros((N, ns, 6))
        return (z, Z, Z), (z, Z, Z, Z)
    H, axes, v, a, dvq, dvv, daq, dav = _path_tangents(robot, Q, V, A, body)
    P = H[body] @ X
    p, R = P[:, :3, 3], P[:, :3, :3]
    anc = st.ancestors[body]
    dp = np.zeros((N, ns, 3))
    dp[:, anc] = axes[:, anc, :3] + cross(axes[:, anc, 3:], p[:, None])
    w_dir = np.zeros((N, ns, 3))
    w_dir[:, anc] = axes[:, anc, 3:]

    def at_origin(x, dxs, moved: bool):
        """x (N, 6) a world twist; dxs its tangents; ``moved``: the first is along q."""
        if reference == "world":
            return x, dxs
        y = np.concatenate([x[:, :3] + cross(x[:, 3:], p), x[:, 3:]], -1)
        dys = []
        for k, dx in enumerate(dxs):
            lin = dx[..., :3] + cross(dx[..., 3:], p[:, None])
            if moved and k == 0:
                lin = lin + cross(x[:, None, 3:], dp)
            dys.append(np.concatenate([lin, dx[..., 3:]], -1))
        if reference == "local":
            Rt = np.swapaxes(R, -1, -2)
            yl = [y[:, :3], y[:, 3:]]
            out = []
            for k, dy in enumerate(dys):
                parts = []
                for half, yh in zip((slice(0, 3), slice(3, 6)), yl):
                    d = dy[..., half]
                    if k == 0:
                        d = d - cross(w_dir, yh[:, None])
                    parts.append(np.einsum("nij,nmj->nmi", Rt, d))
                out.append(np.concatenate(parts, -1))
            y = np.concatenate([_mv(Rt, y[:, :3]), _mv(Rt, y[:, 3:])], -1)
            dys = out
        return y, dys

    vel, (vq, vv) = at_origin(v, [dvq, dvv], True)
    acc, (aq, av, aa) = at_origin(a, [daq, dav, dvv], True)
    return (vel, vq, vv), (acc, aq, av, aa)


def _frame_derivatives(robot: Robot, q, qd, qdd, frame, reference: str):
    batch, Q, V, A = _flat(robot, q, qd, qdd, "qdd")  # checked, within the batch budget
    st = spatial_tree(robot)
    E = st.E
    parts = [_frame_motion(robot, Q[c], V[c], A[c], frame, reference)
             for c in chunks(robot, Q.shape[0], per_state=24 * st.ns * 6 + 16 * st.nb)]
    vel, acc = ([np.concatenate([p[w][k] for p in parts]) for k in range(len(parts[0][w]))] for w in (0, 1))

    def shaped(x):  # (N, ns, 6) tangents -> (..., 6, nv)
        return (np.swapaxes(x, -1, -2) @ E).reshape(batch + (6, robot.nv))

    return ((vel[0].reshape(batch + (6,)),) + tuple(shaped(x) for x in vel[1:]),
            (acc[0].reshape(batch + (6,)),) + tuple(shaped(x) for x in acc[1:]))


def frame_velocity_derivatives(robot: Robot, q, qd, *, frame=None, reference: str = "local_world_aligned"
                               ) -> tuple[np.ndarray, np.ndarray]:
    """Partial derivatives of a frame's velocity ``v = J(q) qd``: ``dv/dq`` and ``dv/dqd``
    (the latter is the Jacobian, :func:`cbkit.jacobian`), exact.

    Pinocchio's ``getFrameVelocityDerivatives`` (after
    ``computeForwardKinematicsDerivatives``) in the same reference: ``"local_world_aligned"``
    (the default, as :func:`cbkit.jacobian`: rows 0-2 the frame origin's linear velocity,
    3-5 the angular velocity, base-frame axes), ``"world"`` (the spatial velocity at the
    base origin) or ``"local"`` (the frame's own axes). On a floating base ``q`` moves in
    the tangent space (``q (+) dq``, the root's body twist), as Pinocchio's.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
    qd : array_like, shape (..., nv)
    frame : int or str, optional
        A C-B frame number 1..n+1 (None: n+1), a named frame or a link name.
    reference : str

    Returns
    -------
    dv_dq, dv_dqd : ndarray, shape (..., 6, nv)
    """
    q, qd, _ = joint_state(robot, q, qd)
    (_, vq, vv), _ = _frame_derivatives(robot, q, qd, np.zeros(qd.shape), frame, reference)
    return vq, vv


def frame_acceleration_derivatives(robot: Robot, q, qd, qdd, *, frame=None, reference: str = "local_world_aligned"
                                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Partial derivatives of a frame's spatial acceleration ``a = J qdd + dJ/dt qd``
    (without gravity): ``da/dq``, ``da/dqd``, ``da/dqdd`` (the last is the Jacobian), exact.

    Pinocchio's ``getFrameAccelerationDerivatives`` in the same reference (see
    :func:`frame_velocity_derivatives`): the *spatial* acceleration, as Pinocchio's
    ``getFrameAcceleration``; the frame origin's classical acceleration is
    ``a_lin + w x v_lin`` (``"local_world_aligned"``), so its derivatives follow from
    these and :func:`frame_velocity_derivatives` by the product rule.

    Returns
    -------
    da_dq, da_dqd, da_dqdd : ndarray, shape (..., 6, nv)
    """
    _, (_, aq, av, aa) = _frame_derivatives(robot, q, qd, qdd, frame, reference)
    return aq, av, aa


# ----------------------------------------------------------------------------------------
# closed chains: the derivatives of the constrained forward dynamics
# ----------------------------------------------------------------------------------------

#: the loop types whose constrained dynamics :func:`closed_forward_dynamics_derivatives` differentiates
CLOSED_LOOP_TYPES = ("point", "hinge", "weld", "coupling")


def _loop_terms(robot: Robot, loop, Q, V, A, f):
    """One loop's ``dg/dq``, ``dg/dqd`` (g = J_c qdd + Jdot_c qd, its acceleration
    closure) and ``dh/dq`` (h = J_c^T f at fixed f), shapes (N, rows, nv), (N, rows, nv),
    (N, nv, nv), from the LWA frame derivatives of its two frames (module docs:
    ``docs/derivatives.md``, "Closed chains")."""
    N, nv = Q.shape[0], robot.nv
    rows = loop.equations
    if loop.type == "coupling":  # a constant row, no bias
        z = np.zeros((N, rows, nv))
        return z, z, np.zeros((N, nv, nv))
    E = spatial_tree(robot).E

    def project(x):  # (N, ns, 6) -> (N, 6, nv)
        return np.swapaxes(x, -1, -2) @ E

    ends = []
    for fr in loop.frames:
        (v, vq, vv), (a, aq, av, _) = _frame_motion(robot, Q, V, A, fr, "local_world_aligned")
        vq, J, aq, av = project(vq), project(vv), project(aq), project(av)
        w, vl = v[:, 3:], v[:, :3]
        # the classical acceleration: a_lin + w x v_lin
        c = a.copy()
        c[:, :3] += cross(w, vl)
        cq, cv = aq.copy(), av.copy()
        for dc, dv, dj in ((cq, vq, vq), (cv, J, J)):
            dc[:, :3] += np.swapaxes(cross(np.swapaxes(dv[:, 3:], 1, 2), vl[:, None])
                                     + cross(w[:, None], np.swapaxes(dj[:, :3], 1, 2)), 1, 2)
        # the Jacobian's derivative: column i of dJ/dq_j is dv/dq_j at qd = e_i
        eye = np.broadcast_to(np.eye(nv), (N, nv, nv)).reshape(-1, nv)
        (_, hq, _), _ = _frame_motion(robot, np.repeat(Q, nv, 0), eye, np.zeros_like(eye), fr, "local_world_aligned")
        dJ = project(hq).reshape(N, nv, 6, nv)  # [n, i, row, j] = d J[row, i] / d q_j
        pose = _frame_pose(robot, Q, fr)
        ends.append((v, vq, J, c, cq, cv, dJ, pose))
    (vA, vqA, JA, cA, cqA, cvA, dJA, HA), (vB, vqB, JB, cB, cqB, cvB, dJB, _) = ends
    R = HA[:, :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    wA = vA[:, 3:]
    wdir = np.swapaxes(JA[:, 3:], 1, 2)  # (N, nv, 3): the turn of frame A along each q_j
    dv, dvq, dvv = vB - vA, vqB - vqA, JB - JA
    gw = cB - cA
    gq, gv = cqB - cqA, cvB - cvA
    g_halves, gq_halves, gv_halves = [], [], []
    for half in (slice(0, 3), slice(3, 6)):
        x = gw[:, half] - cross(wA, dv[:, half])
        xq = np.swapaxes(gq[:, half], 1, 2) - cross(np.swapaxes(vqA[:, 3:], 1, 2), dv[:, None, half]) \
            - cross(wA[:, None], np.swapaxes(dvq[:, half], 1, 2))
        xv = np.swapaxes(gv[:, half], 1, 2) - cross(np.swapaxes(JA[:, 3:], 1, 2), dv[:, None, half]) \
            - cross(wA[:, None], np.swapaxes(dvv[:, half], 1, 2))
        # g = R_A^T x: along q_j also the turn of A, -w_j x x
        xq = xq - cross(wdir, x[:, None])
        gq_halves.append(np.einsum("nij,nmj->nim", Rt, xq))
        gv_halves.append(np.einsum("nij,nmj->nim", Rt, xv))
    sel = {"point": [0, 1, 2], "hinge": [0, 1, 2, 3, 4], "weld": [0, 1, 2, 3, 4, 5]}[loop.type]
    dg_dq = np.concatenate(gq_halves, 1)[:, sel]
    dg_dqd = np.concatenate(gv_halves, 1)[:, sel]
    # h = dJ^T F, F = R_A f (each half; a hinge's missing moment about z is zero)
    f6 = np.zeros((N, 6))
    f6[:, sel] = f
    F = np.concatenate([_mv(R, f6[:, :3]), _mv(R, f6[:, 3:])], -1)
    dJ = dJB - dJA
    dh = np.einsum("nirj,nr->nij", dJ, F)
    dJc = JB - JA  # (N, 6, nv)
    for half in (slice(0, 3), slice(3, 6)):
        dF = cross(wdir, F[:, None, half])  # (N, nv, 3): along q_j
        dh += np.einsum("nri,njr->nij", dJc[:, half], dF)
    return dg_dq, dg_dqd, dh


def _frame_pose(robot: Robot, Q, frame) -> np.ndarray:
    body, X = _frame_body(robot, frame)
    if body < 0:
        return np.broadcast_to(X, (Q.shape[0], 4, 4))
    return spatial_state(robot, Q)[body] @ X


def closed_forward_dynamics_derivatives(robot: Robot, q, qd, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Partial derivatives of a closed chain's constrained forward dynamics
    (:func:`cbkit.loops.constrained_forward_dynamics`, without drift control):
    ``dqdd/dq``, ``dqdd/dqd``, ``dqdd/dtau``, exact.

    Differentiating the KKT system ``ID(q, qd, qdd) + J_c^T f = tau``,
    ``g(q, qd, qdd) = J_c qdd + Jdot_c qd = 0`` at its solution:

        [[M, J_c^T], [J_c, 0]] [d qdd; d f] = [d tau - dID/dq dq - dID/dqd dqd - d(J_c^T f)/dq dq;
                                               -dg/dq dq - dg/dqd dqd]

    with :func:`rnea_derivatives` for ``ID``, and ``g``'s and ``J_c^T f``'s derivatives from
    the loops' frames' :func:`frame_velocity_derivatives` and
    :func:`frame_acceleration_derivatives` by the product rule (frame A's turn included);
    solved by the Schur complement with the pseudo-inverse of ``J_c M^-1 J_c^T``
    (:data:`cbkit.loops.RCOND`), as the dynamics are, so a redundant closure gives the
    unique derivatives of qdd. The derivatives hold for every direction of (q, qd), also
    those that open the loop (``qdd`` is defined off the closure too), where ``J_c`` keeps
    its rank around the state (full row rank, or a redundancy that holds nearby, as a
    planar mechanism's out-of-plane rows).

    Parameters
    ----------
    robot : Robot
        With loops of the types :data:`CLOSED_LOOP_TYPES` (a ``distance`` loop is refused).
    q : array_like, shape (..., nq)
    qd, tau : array_like, shape (..., nv)

    Returns
    -------
    dqdd_dq, dqdd_dqd, dqdd_dtau : ndarray, shape (..., nv, nv)
        A floating root in the tangent space, as :func:`forward_dynamics_derivatives`.
    """
    from .errors import InputError
    from .loops import RCOND, closure_jacobian, constrained_forward_dynamics
    from .rigid_body import mass_matrix

    if not robot.loops:
        raise InputError(f"{robot.name}: has no loops; closed_forward_dynamics_derivatives needs a robot with [[loops]] "
                         "(forward_dynamics_derivatives is the open tree's)")
    for loop in robot.loops:
        if loop.type not in CLOSED_LOOP_TYPES:
            raise InputError(f"{robot.name}: loop {loop.name!r}: closed_forward_dynamics_derivatives takes "
                             f"{', '.join(CLOSED_LOOP_TYPES)} loops, not {loop.type!r}")
    batch, Q, V, T = _flat(robot, q, qd, tau, "tau")
    nv = robot.nv
    sol = constrained_forward_dynamics(robot, Q, V, T)
    qdd, f = sol.qdd, sol.forces
    M = mass_matrix(robot, Q)
    Jc = closure_jacobian(robot, Q)
    dq, dqd = _derivatives(robot, Q, V, qdd)
    gq, gv = [], []
    k = 0
    for loop in robot.loops:
        a, b, h = _loop_terms(robot, loop, Q, V, qdd, f[:, k:k + loop.equations])
        gq.append(a), gv.append(b)
        dq = dq + h
        k += loop.equations
    gq, gv = np.concatenate(gq, 1), np.concatenate(gv, 1)
    Minv = np.linalg.inv(M)
    Minv = 0.5 * (Minv + np.swapaxes(Minv, -1, -2))
    MJt = Minv @ np.swapaxes(Jc, -1, -2)
    Ainv = np.linalg.pinv(Jc @ MJt, rcond=RCOND, hermitian=True)

    def solve(r1, r2):  # M x + J^T y = r1, J x = r2
        y = Ainv @ (Jc @ (Minv @ r1) - r2)
        return Minv @ r1 - MJt @ y

    shape = batch + (nv, nv)
    eye = np.broadcast_to(np.eye(nv), M.shape)
    return (solve(-dq, -gq).reshape(shape), solve(-dqd, -gv).reshape(shape),
            solve(eye, np.zeros(Jc.shape)).reshape(shape))
