"""Closed and combined chains: loop closures on a C-B tree (``docs/closed-chains.md``).

A mechanism is its spanning tree (a :class:`~cbkit.model.Robot`) plus loop closures
(:class:`~cbkit.model.Loop`), each holding a frame A on one link to a frame B on another.
Every quantity here stacks the loops in the robot's order; a loop's rows are in the
frame of its first frame A:

* ``point``  (3): ``R_A^T (p_B - p_A)``
* ``hinge``  (5): the point's 3, then ``-(R_A^T z_B)_y`` and ``(R_A^T z_B)_x`` (the z axes aligned)
* ``weld``   (6): the point's 3, then ``log(R_A^T R_B)``
* ``distance`` (1): ``|p_B - p_A| - length``
* ``coupling`` (1): ``q_b - ratio q_a - offset``

The closure Jacobian ``J_c`` (..., m, nv) maps the rates to the relative motion of B
with respect to A, in A's axes: rows ``R_A^T (v_B - v_A)`` (origins' velocities) and
``R_A^T (w_B - w_A)`` (the angular rows a hinge and a weld hold), ``u^T (v_B - v_A)``
for a distance along ``u = (p_B - p_A)/|p_B - p_A|``, ``e_b - ratio e_a`` for a coupling.
On the closed mechanism it is the derivative of the residual; the velocity closure is
``J_c qd = 0`` and the acceleration closure ``J_c qdd + Jdot_c qd = 0``.

Constraint forces: ``f`` (..., m) in the same rows, the wrench that B exerts on A, in
A's frame (force at A's origin, then moment); the equation of motion is
``M qdd + C qd + g = tau - J_c^T f``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import CBKitError, InputError
from .kinematics import frame_pose, jacobian, jacobian_dot_qd
from .model import Robot
from .result import Result, field
from .rigid_body import bias_forces, kinetic_energy, mass_matrix, potential_energy
from .simulate import Simulation, _torque
from .state import check_budget, joint_state

__all__ = ["AssemblyError", "closure_residual", "closure_jacobian", "closure_bias", "equation_names", "assemble",
           "velocity_closure", "acceleration_closure", "mechanism_jacobian", "DOF", "degrees_of_freedom",
           "Singularities", "singularities", "held_variables", "held_rates", "pose_distance", "wrap_passive",
           "follow", "assembly_modes", "FOLLOW_STEP_DEG", "FOLLOW_STEPS",
           "constrained_forward_dynamics", "ConstrainedDynamics", "loop_forces", "parallel_inverse_dynamics",
           "ClosedSimulation", "simulate_closed", "mechanism_problems", "RCOND"]

#: relative cut-off of the singular values in every pseudo-inverse here (rank of J_c,
#: redundant closures): a singular value below RCOND times the largest is zero
RCOND = 1e-10


class AssemblyError(CBKitError, ValueError):
    """The closure equations have no solution from the guess: names the loop whose
    residual is largest and the residual."""


_ROWS = {"point": ("x", "y", "z"), "hinge": ("x", "y", "z", "rx", "ry"), "weld": ("x", "y", "z", "rx", "ry", "rz"),
         "distance": ("length",), "coupling": ("ratio",)}


def equation_names(robot: Robot) -> tuple[str, ...]:
    """One name a closure equation (a row of ``J_c``): ``<loop>.<row>``, rows x, y, z
    (the point), rx, ry, rz (about A's axes), length, ratio."""
    return tuple(f"{loop.name}.{row}" for loop in robot.loops for row in _ROWS[loop.type])


def _velocity_index(robot: Robot, name: str) -> int:
    k = robot.variable_names.index(name)
    return k - 1 if robot.floating else k


def _skew(v: np.ndarray) -> np.ndarray:
    z = np.zeros(v.shape[:-1])
    x, y, w = np.moveaxis(v, -1, 0)
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


def _log3(R: np.ndarray) -> np.ndarray:
    """The rotation vector of rotation matrices (..., 3, 3) (angle below pi)."""
    c = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    th = np.arccos(c)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    s = np.sin(th)
    k = np.where(th < 1e-8, 0.5 + th ** 2 / 12, th / (2 * np.where(th < 1e-8, 1.0, s)))
    return v * k[..., None]


def _jr_inv(w: np.ndarray) -> np.ndarray:
    """Inverse of the right Jacobian of SO(3) at rotation vectors (..., 3): d log(R) =
    Jr^-1 (log R) times the body-frame angular velocity."""
    th = np.linalg.norm(w, axis=-1)
    W = _skew(w)
    small = th < 1e-6
    ts = np.where(small, 1.0, th)
    coef = np.where(small, 1 / 12 + th ** 2 / 720, (1 / ts ** 2 - (1 + np.cos(ts)) / (2 * ts * np.sin(ts))))
    return np.eye(3) + 0.5 * W + coef[..., None, None] * (W @ W)


def _parts(robot: Robot, q: np.ndarray, jac: bool = True):
    """Per loop (not couplings): (H_A, H_B, J_A, J_B) at checked q."""
    out = {}
    for loop in robot.loops:
        if loop.type == "coupling":
            continue
        H = [frame_pose(robot, q, f) for f in loop.frames]
        J = [jacobian(robot, q, frame=f) for f in loop.frames] if jac else [None, None]
        out[loop.name] = (H[0], H[1], J[0], J[1])
    return out


def _coupling_row(robot: Robot, loop, batch) -> np.ndarray:
    row = np.zeros(batch + (1, robot.nv))
    row[..., 0, _velocity_index(robot, loop.joints[1])] += 1.0
    row[..., 0, _velocity_index(robot, loop.joints[0])] -= loop.ratio
    return row


def _check(robot: Robot, q, qd=None, qdd=None):
    if not robot.loops:
        raise InputError(f"{robot.name}: has no loops; loop closures need a robot with [[loops]]")
    return joint_state(robot, q, qd, qdd)


def closure_residual(robot: Robot, q) -> np.ndarray:
    """The closure equations' residual at ``q``: shape (..., m), m = ``robot.closure_equations``,
    the loops in order, each in its first frame's axes [m, rad] (module docstring)."""
    q, _, _ = _check(robot, q)
    return _residual(robot, q, _parts(robot, q, jac=False))


def _residual(robot: Robot, q: np.ndarray, parts) -> np.ndarray:
    rows = []
    for loop in robot.loops:
        if loop.type == "coupling":
            a, b = (robot.variable_names.index(v) for v in loop.joints)
            rows.append((q[..., b] - loop.ratio * q[..., a] - loop.offset)[..., None])
            continue
        HA, HB, _, _ = parts[loop.name]
        RA = HA[..., :3, :3]
        d = HB[..., :3, 3] - HA[..., :3, 3]
        local = np.einsum("...ji,...j->...i", RA, d)
        if loop.type == "point":
            rows.append(local)
        elif loop.type == "hinge":
            zb = np.einsum("...ji,...j->...i", RA, HB[..., :3, 2])
            rows.append(np.concatenate([local, -zb[..., 1:2], zb[..., 0:1]], -1))
        elif loop.type == "weld":
            rows.append(np.concatenate([local, _log3(np.swapaxes(RA, -1, -2) @ HB[..., :3, :3])], -1))
        else:  # distance
            rows.append((np.linalg.norm(d, axis=-1) - loop.length)[..., None])
    return np.concatenate(rows, -1)


def _jacobians(robot: Robot, q: np.ndarray, parts, exact: bool) -> np.ndarray:
    """J_c (exact=False) or the residual's derivative (exact=True; equal on the closed
    mechanism), (..., m, nv)."""
    batch = q.shape[:-1]
    rows = []
    for loop in robot.loops:
        if loop.type == "coupling":
            rows.append(_coupling_row(robot, loop, batch))
            continue
        HA, HB, JA, JB = parts[loop.name]
        RAt = np.swapaxes(HA[..., :3, :3], -1, -2)
        d = HB[..., :3, 3] - HA[..., :3, 3]
        dv = JB[..., :3, :] - JA[..., :3, :]
        dw = JB[..., 3:, :] - JA[..., 3:, :]
        if loop.type == "distance":
            u = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)
            rows.append(np.einsum("...i,...ij->...j", u, dv)[..., None, :])
            continue
        lin = RAt @ dv
        if exact:
            lin = lin + RAt @ _skew(d) @ JA[..., 3:, :]
        if loop.type == "point":
            rows.append(lin)
            continue
        if loop.type == "hinge":
            if exact:
                dc = -(RAt @ _skew(HB[..., :3, 2]) @ dw)
                ang = np.concatenate([-dc[..., 1:2, :], dc[..., 0:1, :]], -2)
            else:
                ang = (RAt @ dw)[..., :2, :]
        else:  # weld
            if exact:
                RB = HB[..., :3, :3]
                ang = _jr_inv(_log3(RAt @ RB)) @ np.swapaxes(RB, -1, -2) @ dw
            else:
                ang = RAt @ dw
        rows.append(np.concatenate([lin, ang], -2))
    return np.concatenate(rows, -2)


def closure_jacobian(robot: Robot, q) -> np.ndarray:
    """The closure Jacobian ``J_c`` at ``q``, shape (..., m, nv): the loops in order, each
    loop's rows in its first frame's axes (module docstring)."""
    q, _, _ = _check(robot, q)
    return _jacobians(robot, q, _parts(robot, q), exact=False)


def closure_bias(robot: Robot, q, qd) -> np.ndarray:
    """``Jdot_c qd``, shape (..., m): the acceleration closure is ``J_c qdd + Jdot_c qd = 0``.

    Rows ``R_A^T((a_B - a_A) - w_A x (v_B - v_A))`` with the classical accelerations of the
    origins at ``qdd = 0``, the angular ones alike, ``d/dt(u)^T (v_B - v_A) + u^T (a_B - a_A)``
    for a distance, 0 for a coupling."""
    q, qd, _ = _check(robot, q, qd)
    return _bias(robot, q, qd, _parts(robot, q))


def _bias(robot: Robot, q: np.ndarray, qd: np.ndarray, parts) -> np.ndarray:
    batch = q.shape[:-1]
    rows = []
    for loop in robot.loops:
        if loop.type == "coupling":
            rows.append(np.zeros(batch + (1,)))
            continue
        HA, HB, JA, JB = parts[loop.name]
        aA, aB = (jacobian_dot_qd(robot, q, qd, frame=f) for f in loop.frames)
        vA, vB = np.einsum("...ij,...j->...i", JA, qd), np.einsum("...ij,...j->...i", JB, qd)
        RAt = np.swapaxes(HA[..., :3, :3], -1, -2)
        dv, dw = vB[..., :3] - vA[..., :3], vB[..., 3:] - vA[..., 3:]
        wA = vA[..., 3:]
        if loop.type == "distance":
            d = HB[..., :3, 3] - HA[..., :3, 3]
            n = np.linalg.norm(d, axis=-1, keepdims=True)
            u = d / n
            ud = (dv - u * np.sum(u * dv, -1, keepdims=True)) / n
            rows.append(np.sum(ud * dv, -1, keepdims=True) + np.sum(u * (aB[..., :3] - aA[..., :3]), -1, keepdims=True))
            continue
        lin = np.einsum("...ij,...j->...i", RAt, aB[..., :3] - aA[..., :3] - np.cross(wA, dv))
        ang = np.einsum("...ij,...j->...i", RAt, aB[..., 3:] - aA[..., 3:] - np.cross(wA, dw))
        rows.append({"point": lin, "hinge": np.concatenate([lin, ang[..., :2]], -1),
                     "weld": np.concatenate([lin, ang], -1)}[loop.type])
    return np.concatenate(rows, -1)


# -- assembly ------------------------------------------------------------------------------

def _integrate(robot: Robot, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """``q`` moved by the tangent step ``dv`` (..., nv): added on a fixed base; a floating
    root's position by ``R v`` and its quaternion by ``exp(w)`` on the right."""
    if not robot.floating:
        return q + dv
    from .notation import quaternion_matrix

    out = np.array(q, dtype=float)
    R = quaternion_matrix(q[..., 3:7])
    out[..., :3] += np.einsum("...ij,...j->...i", R, dv[..., :3])
    w = dv[..., 3:6]
    th = np.linalg.norm(w, axis=-1, keepdims=True)
    s = np.where(th > 1e-12, np.sin(th / 2) / np.where(th > 1e-12, th, 1.0), 0.5)
    dq = np.concatenate([w * s, np.cos(th / 2)], -1)  # (x, y, z, w)
    x1, y1, z1, w1 = np.moveaxis(q[..., 3:7], -1, 0)
    x2, y2, z2, w2 = np.moveaxis(dq, -1, 0)
    quat = np.stack([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2], -1)
    out[..., 3:7] = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    out[..., 7:] += dv[..., 6:]
    return out


def _independent(robot: Robot) -> tuple[int, ...]:
    """Indices into q held by assembly: a floating root's seven, then the actuated variables."""
    return (tuple(range(7)) if robot.floating else ()) + robot.actuated_variables


def _passive_velocity(robot: Robot) -> np.ndarray:
    held = set(_independent(robot))
    vel = [k - 1 if robot.floating else k for k in range(robot.nq) if k not in held]
    return np.array(vel, dtype=int)


def _worst(robot: Robot, r: np.ndarray) -> tuple[str, float]:
    """The loop with the largest residual (max norm over the batch) and that residual."""
    best, k = ("", -1.0), 0
    flat = np.abs(r).reshape(-1, r.shape[-1]) if r.size else np.zeros((1, 0))
    for loop in robot.loops:
        value = float(np.nan_to_num(flat[:, k:k + loop.equations], nan=np.inf).max())
        if value > best[1]:
            best = (loop.name, value)
        k += loop.equations
    return best


def assemble(robot: Robot, q_actuated, guess=None, *, tol: float = 1e-12, max_iter: int = 60,
             return_residual: bool = False):
    """Solve the closure for the passive (dependent) joint values.

    Gauss-Newton on the residual in the passive variables (the least-squares step by
    SVD, so a redundant closure's dependent equations cost nothing), each step halved
    until the residual's norm decreases (a backtracking line search), from ``guess`` or
    the home pose. An assembly mode (elbow up or down, the four-bar's open or crossed
    form) is chosen by the guess: Newton converges to the mode nearest it.

    Parameters
    ----------
    robot : Robot
        With loops.
    q_actuated : array_like, shape (..., n_a)
        The independent coordinates: the values of ``robot.actuated_variables`` (a
        floating base's seven first) [rad or m].
    guess : array_like, shape (..., nq), optional
        The full q to start from; the home pose when None.
    tol : float
        Largest residual accepted [m, rad] (max norm over the equations).
    return_residual : bool
        Return ``(q, residual)`` (the residual's max norm, shape (...)).

    Returns
    -------
    ndarray, shape (..., nq)
        The full joint values, actuated ones as given.

    Raises
    ------
    AssemblyError
        The closure has no solution within ``tol`` from the guess (an input out of
        reach): names the loop with the largest residual and that residual.
    """
    if not robot.loops:
        raise InputError(f"{robot.name}: has no loops to assemble")
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol) or tol <= 0:
        raise InputError(f"tol must be a positive finite number [m or rad], got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or not 1 <= max_iter <= 10_000:
        raise InputError(f"max_iter must be an integer in 1..10000, got {max_iter!r}")
    indep = np.array(_independent(robot), dtype=int)
    qa = np.asarray(q_actuated, dtype=float)
    if qa.ndim == 0 or qa.shape[-1] != len(indep) or not np.isfinite(qa).all():
        raise InputError(f"{robot.name}: q_actuated must be finite values of shape (..., {len(indep)}) "
                         f"({', '.join(robot.variable_names[k] for k in indep)}), got shape {qa.shape}")
    batch = qa.shape[:-1]
    check_budget("q_actuated", int(np.prod(batch, dtype=int)), robot.closure_equations * robot.nv * 3)
    start = robot.home if guess is None else guess
    q = np.array(np.broadcast_to(np.asarray(start, dtype=float), batch + (robot.nq,)))
    q, _, _ = joint_state(robot, q)
    q = np.array(q)
    q[..., indep] = qa
    passive = _passive_velocity(robot)
    if robot.floating:
        passive = passive[passive >= 6]
    r = closure_residual(robot, q)
    cost = np.sum(r * r, -1)
    polish = 1e-3 * tol  # converge past the tolerance while steps still help: a result to round-off
    for _ in range(max_iter):
        if np.abs(r).max(initial=0.0) <= polish:
            break
        J = _jacobians(robot, q, _parts(robot, q), exact=True)[..., passive]
        step = -np.einsum("...ij,...j->...i", np.linalg.pinv(J, rcond=RCOND), r)
        alpha = np.ones(batch)
        active = np.abs(r).max(-1, initial=0.0) > polish
        for _ in range(30):
            dv = np.zeros(batch + (robot.nv,))
            dv[..., passive] = step * (alpha * active)[..., None]
            trial = _integrate(robot, q, dv)
            rt = closure_residual(robot, trial)
            ct = np.sum(rt * rt, -1)
            worse = active & ~(ct < cost)
            if not worse.any():
                break
            alpha = np.where(worse, alpha / 2, alpha)
        better = ct < cost
        q = np.where(better[..., None], trial, q)
        r = np.where(better[..., None], rt, r)
        cost = np.where(better, ct, cost)
        if not better.any():
            break
    res = np.abs(r).max(-1, initial=0.0)
    if not (res <= tol).all():
        name, value = _worst(robot, r)
        raise AssemblyError(f"{robot.name}: cannot assemble loop {name!r}: residual {value:.3g} (m or rad) "
                            f"after Gauss-Newton from the {'home pose' if guess is None else 'guess'} "
                            f"(tolerance {tol:g}); the input may be out of reach")
    return (q, res) if return_residual else q


# -- velocity and acceleration closure, mechanism Jacobian -----------------------------------

def held_variables(robot: Robot) -> tuple[int, ...]:
    """The entries of ``q`` that :func:`assemble` holds (its ``q_actuated``, in order): a
    floating base's seven, then ``robot.actuated_variables``."""
    return _independent(robot)


def held_rates(robot: Robot) -> tuple[int, ...]:
    """The entries of ``qd`` that :func:`velocity_closure` is given (its ``qd_actuated``):
    a floating base's six, then the actuated variables' rates."""
    return (tuple(range(6)) if robot.floating else ()) + tuple(k - 1 if robot.floating else k
                                                              for k in robot.actuated_variables)


def pose_distance(robot: Robot, a, b) -> float:
    """The largest difference of two poses' variables (nq,), angles by whole turns [rad or m]."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d = np.where(np.asarray(robot.is_revolute_variable), np.angle(np.exp(1j * d)), d)
    return float(np.abs(d).max(initial=0.0))


def wrap_passive(robot: Robot, q) -> np.ndarray:
    """``q`` (nq,) with each passive angle moved by whole turns into its limits where that
    brings it inside: the same pose (an assembly followed along a motion drifts by turns)."""
    q = np.array(q, dtype=float)
    held = set(_independent(robot))
    for k in range(robot.nq):
        if k in held or not robot.is_revolute_variable[k]:
            continue
        lo, hi = robot.limits[k]
        if not lo <= q[k] <= hi:
            shifted = q[k] - 2 * math.pi * math.floor((q[k] - lo) / (2 * math.pi))
            if lo <= shifted <= hi:
                q[k] = shifted
    return q


#: [deg] the largest step of an angle :func:`follow` takes from one assembled pose to the next
FOLLOW_STEP_DEG = 5.0
#: the most steps :func:`follow` takes
FOLLOW_STEPS = 100


def follow(robot: Robot, q, target, *, scale=None) -> tuple[np.ndarray, bool]:
    """The mechanism moved from an assembled pose ``q`` (nq,) to the held values ``target``
    (:func:`held_variables`' entries) along the straight path between them, in steps of at
    most ``scale`` (one per held entry; angles :data:`FOLLOW_STEP_DEG`, lengths 1 cm when
    None; at most :data:`FOLLOW_STEPS` steps), each assembled warm-started from the one
    before: the assembly mode follows the motion, as a Newton solve from far off may not.
    If a step fails (the path crosses a pose out of reach), assembled at ``target`` at once
    from ``q``. Returns the pose and whether it was followed (False: the jump, perhaps into
    another mode). Raises the :class:`AssemblyError` of that last attempt."""
    q, _, _ = _check(robot, q)
    held = list(_independent(robot))
    target = np.asarray(target, dtype=float)
    if q.ndim != 1 or target.shape != (len(held),) or not np.isfinite(target).all():
        raise InputError(f"{robot.name}: follow takes one pose (nq,) and {len(held)} finite held values, got q "
                         f"{q.shape} and target {target.shape}")
    start = q[held]
    delta = target - start
    if scale is None:
        scale = [math.radians(FOLLOW_STEP_DEG) if robot.is_revolute_variable[k] else 0.01 for k in held]
    scale = np.asarray(scale, dtype=float)
    steps = int(min(FOLLOW_STEPS, max(1, math.ceil(float(np.max(np.abs(delta) / scale, initial=0.0))))))
    x = q
    try:
        for s in range(1, steps + 1):
            x = assemble(robot, start + delta * (s / steps), x)
        return x, True
    except AssemblyError:
        return assemble(robot, target, q), False


def assembly_modes(robot: Robot, q, *, guesses: int = 24, seed: int = 34) -> list[np.ndarray]:
    """The distinct assembly modes at the held values of an assembled pose ``q`` (nq,),
    ``q`` first: the mechanism assembled from ``guesses`` seeded guesses of its passive
    joints (uniform within their limits, +-180 deg where wider), each wrapped by
    :func:`wrap_passive`; the others ordered by :func:`pose_distance` from ``q``. Poses
    the same up to whole turns (1e-6) are one mode. A search, not a proof: a mode no guess
    falls near is missed."""
    q, _, _ = _check(robot, q)
    if q.ndim != 1:
        raise InputError(f"{robot.name}: assembly_modes takes one pose (nq,), got {q.shape}")
    held = list(_independent(robot))
    passive = [k for k in range(robot.nq) if k not in set(held)]
    rng = np.random.default_rng(seed)
    found = [q.copy()]
    for _ in range(guesses):
        guess = q.copy()
        for k in passive:
            lo, hi = robot.limits[k]
            if robot.is_revolute_variable[k]:
                lo, hi = max(lo, -math.pi), min(hi, math.pi)
            guess[k] = rng.uniform(lo, hi)
        try:
            x = wrap_passive(robot, assemble(robot, q[held], guess, max_iter=40))
        except AssemblyError:
            continue
        if all(pose_distance(robot, x, other) > 1e-6 for other in found):
            found.append(x)
    return [found[0]] + sorted(found[1:], key=lambda x: pose_distance(robot, x, found[0]))


def _given(robot: Robot, name: str, value, batch: tuple[int, ...]) -> np.ndarray:
    """Independent rates or accelerations, checked: finite, shape (..., n_i) broadcast to the batch."""
    n = len(_independent(robot)) - (1 if robot.floating else 0)
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != n or not np.isfinite(arr).all():
        raise InputError(f"{robot.name}: {name} must be finite values of shape (..., {n}) (the independent "
                         f"coordinates' rates), got shape {arr.shape}")
    try:
        return np.broadcast_to(arr, batch + (n,))
    except ValueError:
        raise InputError(f"{robot.name}: {name} has shape {arr.shape}, q has the batch {batch}") from None


def _split(robot: Robot, Jc: np.ndarray):
    held = np.array([k - 1 if robot.floating and k >= 7 else k for k in _independent(robot)
                     if not (robot.floating and k < 7)], dtype=int)
    if robot.floating:
        held = np.concatenate([np.arange(6), held]).astype(int)
    passive = np.array([i for i in range(robot.nv) if i not in set(held.tolist())], dtype=int)
    return held, passive


def _complete(robot: Robot, Jc: np.ndarray, rhs: np.ndarray, given: np.ndarray) -> np.ndarray:
    """The full rate vector from the independent ones ``given``: the passive part solves
    ``J_p x_p = rhs - J_i given`` (least squares by SVD)."""
    held, passive = _split(robot, Jc)
    out = np.zeros(given.shape[:-1] + (robot.nv,))
    out[..., held] = given
    b = rhs - np.einsum("...ij,...j->...i", Jc[..., held], given)
    out[..., passive] = np.einsum("...ij,...j->...i", np.linalg.pinv(Jc[..., passive], rcond=RCOND), b)
    return out


def velocity_closure(robot: Robot, q, qd_actuated) -> np.ndarray:
    """The full rates ``qd`` (..., nv) with ``J_c qd = 0`` for given independent rates
    (..., n_a) (a floating base's six first) at an assembled ``q``."""
    q, _, _ = _check(robot, q)
    Jc = _jacobians(robot, q, _parts(robot, q), exact=False)
    given = _given(robot, "qd_actuated", qd_actuated, q.shape[:-1])
    return _complete(robot, Jc, np.zeros(Jc.shape[:-1]), given)


def acceleration_closure(robot: Robot, q, qd, qdd_actuated) -> np.ndarray:
    """The full accelerations (..., nv) with ``J_c qdd + Jdot_c qd = 0`` for given independent
    accelerations, at an assembled ``q`` with closed rates ``qd``."""
    q, qd, _ = _check(robot, q, qd)
    parts = _parts(robot, q)
    Jc = _jacobians(robot, q, parts, exact=False)
    return _complete(robot, Jc, -_bias(robot, q, qd, parts), _given(robot, "qdd_actuated", qdd_actuated, q.shape[:-1]))


def _rate_map(robot: Robot, Jc: np.ndarray) -> np.ndarray:
    """``S`` (..., nv, n_i): qd = S qd_independent on the closed mechanism."""
    held, passive = _split(robot, Jc)
    S = np.zeros(Jc.shape[:-2] + (robot.nv, len(held)))
    S[..., held, np.arange(len(held))] = 1.0
    S[..., passive, :] = -np.linalg.pinv(Jc[..., passive], rcond=RCOND) @ Jc[..., held]
    return S


def mechanism_jacobian(robot: Robot, q, frame=None) -> np.ndarray:
    """The Jacobian from the independent (actuated) rates to a frame's motion, (..., 6, n_a):
    ``J(frame) S`` with ``S`` the velocity closure's map (:func:`cbkit.jacobian`'s rows)."""
    q, _, _ = _check(robot, q)
    S = _rate_map(robot, _jacobians(robot, q, _parts(robot, q), exact=False))
    return jacobian(robot, q, frame=frame) @ S


# -- degrees of freedom ----------------------------------------------------------------------

@dataclass(frozen=True)
class DOF:
    """Degrees of freedom of a mechanism at one pose.

    grubler : int
        The count ``nv - m``: tree rates less closure equations (Grübler-Kutzbach on the
        spanning tree; below the mobility for an overconstrained mechanism).
    mobility : int
        ``nv - rank(J_c)``, the instantaneous degrees of freedom.
    rank : int
        Rank of ``J_c`` (singular values above :data:`RCOND` times the largest).
    redundant : tuple of str
        The closure equations that depend on the others (``m - rank`` of them), by name
        (:func:`equation_names`): each row that adds nothing to the rank of the rows
        before it, in file order.
    singular_values : tuple of float
        Of ``J_c`` (a measure of closeness to a singularity: the smallest over the largest).
    """

    grubler: int
    mobility: int
    rank: int
    redundant: tuple[str, ...]
    singular_values: tuple[float, ...]


def _rank(A: np.ndarray, scale: float) -> int:
    if A.size == 0:
        return 0
    s = np.linalg.svd(A, compute_uv=False)
    return int((s > RCOND * scale).sum())


def degrees_of_freedom(robot: Robot, q=None) -> DOF:
    """The mechanism's degrees of freedom at ``q`` (one assembled pose; home when None)."""
    q = robot.home if q is None else q
    q, _, _ = _check(robot, q)
    if q.ndim != 1:
        raise InputError("degrees_of_freedom takes one pose, shape (nq,)")
    Jc = _jacobians(robot, q, _parts(robot, q), exact=False)
    s = np.linalg.svd(Jc, compute_uv=False)
    scale = float(s.max()) if s.size else 1.0
    rank = int((s > RCOND * scale).sum())
    names = equation_names(robot)
    redundant, kept = [], []
    for i in range(len(names)):
        if _rank(Jc[kept + [i]], scale) == len(kept) + 1:
            kept.append(i)
        else:
            redundant.append(names[i])
    return DOF(robot.nv - len(names), robot.nv - rank, rank, tuple(redundant), tuple(float(v) for v in s))


@dataclass(frozen=True)
class Singularities:
    """How close a mechanism is to its two kinds of singularity (Gosselin and Angeles,
    1990), at one assembled pose.

    passive : tuple of float
        Singular values of the closure Jacobian's passive columns ``J_p`` (..., m, n_p),
        largest first. One near zero is a *direct-kinematic* (type II) singularity: with the
        actuated joints held, the passive ones can still move (the four-bar's toggle, where
        coupler and rocker align), and the actuated forces cannot hold every load.
    mechanism : tuple of float
        Singular values of :func:`mechanism_jacobian` at ``frame`` (6, n_a). One near zero
        is an *inverse-kinematic* (type I) singularity: the frame cannot move in some
        direction whatever the actuated rates (the slider-crank's dead centres).
    frame : str or None
        The frame of ``mechanism`` (None: :func:`cbkit.jacobian`'s default).
    """

    passive: tuple[float, ...]
    mechanism: tuple[float, ...]
    frame: str | None


def singularities(robot: Robot, q=None, frame=None) -> Singularities:
    """The singular values that measure a mechanism's distance to a direct-kinematic (type
    II: ``J_p``) and to an inverse-kinematic (type I: the mechanism Jacobian at ``frame``)
    singularity at ``q`` (one assembled pose (nq,); home when None). Units: J_p's columns
    are m/rad (a point closure's rows) or 1 (rotation rows); the mechanism Jacobian's are
    :func:`cbkit.jacobian`'s (m/s and rad/s per actuated rate)."""
    q = robot.home if q is None else q
    q, _, _ = _check(robot, q)
    if q.ndim != 1:
        raise InputError("singularities takes one pose, shape (nq,)")
    Jc = _jacobians(robot, q, _parts(robot, q), exact=False)
    _, passive = _split(robot, Jc)
    sp = np.linalg.svd(Jc[:, passive], compute_uv=False) if passive.size and Jc.shape[0] else np.zeros(0)
    sm = np.linalg.svd(mechanism_jacobian(robot, q, frame=frame), compute_uv=False)
    return Singularities(tuple(float(v) for v in sp), tuple(float(v) for v in sm),
                         None if frame is None else str(frame))


def mechanism_problems(robot: Robot, tol: float = 1e-9) -> list[str]:
    """What keeps the mechanism from working at its home pose, one line a problem naming the
    loop: the home pose does not assemble, or the closures remove every degree of freedom."""
    try:
        q = assemble(robot, robot.home[list(_independent(robot))], tol=tol)
    except AssemblyError as exc:
        return [str(exc)]
    dof = degrees_of_freedom(robot, q)
    if dof.mobility <= (6 if robot.floating else 0):
        last = robot.loops[-1].name
        return [f"{robot.name}: loop {last!r}: the closures remove every degree of freedom (rank of J_c {dof.rank} "
                f"of {robot.nv} rates)"]
    return []


# -- dynamics ---------------------------------------------------------------------------------

class ConstrainedDynamics(Result):
    """Constrained forward dynamics at a batch of states (a result: compares by identity)."""

    qdd: np.ndarray = field("Accelerations, shape (..., nv) [rad/s^2 or m/s^2].")
    forces: np.ndarray = field("Constraint forces f, shape (..., m): per loop the wrench its second frame exerts "
                               "on its first, in the first's frame [N, N m] (:func:`loop_forces` splits them).")


def _kkt(robot: Robot, q, qd, tau, baumgarte, gravity, payload):
    M = mass_matrix(robot, q, payload=payload)
    b = bias_forces(robot, q, qd, gravity=gravity, payload=payload)
    parts = _parts(robot, q)
    Jc = _jacobians(robot, q, parts, exact=False)
    gamma = _bias(robot, q, qd, parts)
    if baumgarte is not None:
        a, bb = baumgarte
        gamma = gamma + 2 * a * np.einsum("...ij,...j->...i", Jc, qd) + bb * bb * _residual(robot, q, parts)
    return M, b, Jc, gamma


def _solve(M, rhs_tau, Jc, gamma):
    """qdd and f of ``M qdd + J_c^T f = rhs_tau, J_c qdd = -gamma``: by the Schur complement
    ``J_c M^-1 J_c^T f = J_c M^-1 rhs_tau + gamma``, pseudo-inverted by SVD (cut-off
    :data:`RCOND`): qdd is the unique constrained acceleration, f the least-norm forces."""
    Minv_tau = np.linalg.solve(M, rhs_tau[..., None])[..., 0]
    Minv_JT = np.linalg.solve(M, np.swapaxes(Jc, -1, -2))
    A = Jc @ Minv_JT
    f = np.einsum("...ij,...j->...i", np.linalg.pinv(A, rcond=RCOND, hermitian=True),
                  np.einsum("...ij,...j->...i", Jc, Minv_tau) + gamma)
    return Minv_tau - np.einsum("...ij,...j->...i", Minv_JT, f), f


def constrained_forward_dynamics(robot: Robot, q, qd, tau, *, baumgarte: tuple[float, float] | None = None,
                                 gravity: float | None = None, payload: float | None = None) -> ConstrainedDynamics:
    """Accelerations and constraint forces of the closed mechanism under ``tau``.

    Solves the KKT system ``[[M, J_c^T], [J_c, 0]] [qdd; f] = [tau - C qd - g; -Jdot_c qd]``
    by its Schur complement with an SVD pseudo-inverse (:func:`_solve`), so a redundant
    closure (the planar four-bar's out-of-plane equations) gives the unique qdd and the
    least-norm forces. ``baumgarte = (alpha, beta)`` [1/s] adds drift control for
    simulation: ``J_c qdd + Jdot_c qd + 2 alpha J_c qd + beta^2 r = 0``.
    """
    q, qd, _ = _check(robot, q, qd)
    tau = _torque(robot, tau, qd.shape)
    M, b, Jc, gamma = _kkt(robot, q, qd, tau, baumgarte, gravity, payload)
    qdd, f = _solve(M, tau - b, Jc, gamma)
    return ConstrainedDynamics(qdd, f)


def loop_forces(robot: Robot, q, forces) -> dict[str, np.ndarray]:
    """Constraint forces per loop: name -> the wrench its second frame exerts on its first,
    in the first's frame, shape (..., 6) [N, N m] (force at the first frame's origin, then
    moment; a hinge's moment about z and a point's moments are 0; a distance's force lies
    along the rod); a coupling's (..., 1) generalized force [N m or N], the one on its follower
    is its negative."""
    q, _, _ = _check(robot, q)
    f = np.asarray(forces, dtype=float)
    out, k = {}, 0
    for loop in robot.loops:
        part = f[..., k:k + loop.equations]
        k += loop.equations
        if loop.type == "coupling":
            out[loop.name] = part
            continue
        w = np.zeros(f.shape[:-1] + (6,))
        if loop.type == "distance":
            HA, HB = (frame_pose(robot, q, fr) for fr in loop.frames)
            d = np.einsum("...ji,...j->...i", HA[..., :3, :3], HB[..., :3, 3] - HA[..., :3, 3])
            w[..., :3] = part * d / np.linalg.norm(d, axis=-1, keepdims=True)
        else:
            w[..., :loop.equations] = part
        out[loop.name] = w
    return out


def parallel_inverse_dynamics(robot: Robot, q, qd, qdd, *, gravity: float | None = None,
                              payload: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Actuated forces for a motion of the closed mechanism, and the constraint forces.

    ``q, qd, qdd`` satisfy the closure (from :func:`assemble`, :func:`velocity_closure`,
    :func:`acceleration_closure`). The passive joints' forces are zero: the actuated
    ``tau_a`` solve ``N^T S_a^T tau_a = N^T (M qdd + C qd + g)`` with ``N`` a basis of the
    null space of ``J_c`` (the motions the closure allows), in least norm when the
    actuation is redundant; then ``J_c^T f = S_a^T tau_a - (M qdd + C qd + g)`` in least
    squares.

    Returns
    -------
    tau : ndarray, shape (..., nv)
        Generalized forces, zero but at the actuated variables [N m or N].
    forces : ndarray, shape (..., m)
        Constraint forces, as :func:`constrained_forward_dynamics` gives them.
    """
    q, qd, qdd = _check(robot, q, qd, qdd)
    M = mass_matrix(robot, q, payload=payload)
    b = bias_forces(robot, q, qd, gravity=gravity, payload=payload)
    Jc = closure_jacobian(robot, q)
    need = np.einsum("...ij,...j->...i", M, qdd) + b
    act = np.array([k - 1 if robot.floating else k for k in robot.actuated_variables], dtype=int)
    _, s, Vt = np.linalg.svd(Jc)
    full = np.zeros(Jc.shape[:-2] + (robot.nv,))
    scale = s.max(-1, keepdims=True)
    rank = (s > RCOND * scale).sum(-1)
    tau = np.zeros_like(full)
    for idx in np.ndindex(Jc.shape[:-2]):
        N = Vt[idx][rank[idx]:].T  # (nv, d)
        tau_a = np.linalg.pinv(N[act].T, rcond=RCOND) @ (N.T @ need[idx])
        tau[idx + (act,)] = tau_a
    f = np.einsum("...ij,...j->...i", np.linalg.pinv(np.swapaxes(Jc, -1, -2), rcond=RCOND), tau - need)
    return tau, f


# -- simulation ------------------------------------------------------------------------------

class ClosedSimulation(Simulation):
    """A simulated motion of a closed mechanism: :class:`cbkit.Simulation`'s times, states
    and energies (``energy``, ``energy_drift``), and the closure's residuals (a result:
    compares by identity)."""

    residual: np.ndarray = field("Closure residual (max norm over the equations), shape (T, ...) [m or rad].")
    velocity_residual: np.ndarray = field("max |J_c qd|, shape (T, ...) [m/s or rad/s].")


def simulate_closed(robot: Robot, q0, qd0=None, tau=None, *, duration: float = 1.0, dt: float = 1e-2,
                    baumgarte: tuple[float, float] = (10.0, 10.0), rtol: float = 1e-10, atol: float = 1e-12,
                    gravity: float | None = None, payload: float | None = None) -> ClosedSimulation:
    """Integrate the closed mechanism from an assembled ``q0`` (and closed rates ``qd0``)
    under a constant ``tau`` (..., nv) or none, with :func:`cbkit.simulate`'s integrator
    (SciPy's DOP853, its step capped at ``dt``) on the constrained forward dynamics with
    Baumgarte drift control; reports the closure residual and the energy at each output
    step."""
    from scipy.integrate import solve_ivp

    from .simulate import configuration_rate, normalized, simulation_steps

    q0, qd0, _ = _check(robot, q0, qd0)
    steps = simulation_steps(duration, dt, rtol, atol)
    tau_c = np.zeros_like(qd0) if tau is None else _torque(robot, tau, qd0.shape)
    size = q0.size

    def rhs(t, y):
        q, qd = normalized(robot, y[:size].reshape(q0.shape)), y[size:].reshape(qd0.shape)
        M, b, Jc, gamma = _kkt(robot, q, qd, tau_c, baumgarte, gravity, payload)
        qdd, _ = _solve(M, tau_c - b, Jc, gamma)
        return np.concatenate([configuration_rate(robot, q, qd).ravel(), qdd.ravel()])

    grid = np.linspace(0.0, duration, steps + 1)
    sol = solve_ivp(rhs, (0.0, grid[-1]), np.concatenate([q0.ravel(), qd0.ravel()]), method="DOP853", t_eval=grid,
                    max_step=dt, rtol=rtol, atol=atol)
    if not sol.success:
        raise InputError(f"{robot.name}: the integration failed at t = {sol.t[-1] if len(sol.t) else 0:g} s: {sol.message}")
    T = len(sol.t)
    q = normalized(robot, sol.y[:size].T.reshape((T,) + q0.shape))
    qd = sol.y[size:].T.reshape((T,) + qd0.shape)
    res = np.abs(closure_residual(robot, q)).max(-1)
    vres = np.abs(np.einsum("...ij,...j->...i", closure_jacobian(robot, q), qd)).max(-1)
    return ClosedSimulation(sol.t, q, qd, kinetic_energy(robot, q, qd, payload=payload),
                            potential_energy(robot, q, gravity=gravity, payload=payload), res, vres)

