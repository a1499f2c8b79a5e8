"""Inverse kinematics: joint values that put a C-B frame at a target point or pose.

Damped least squares with an adaptive (Levenberg-Marquardt) damping, from several seeds,
batched over targets and seeds at once. Each iteration takes the step
``dq = J^T (J J^T + lambda I)^-1 e`` (J from :func:`cbkit.kinematics.jacobian`, base
frame, rows linear then angular), clips the result into the joint limits, and keeps it
only if the error falls (then lambda shrinks by 3, else it grows by 4 and the step is
tried again smaller). A seed whose damping passes 1e6, or whose squared error has not
halved in 10 iterations, has stalled (in a local minimum, or crawling along a limit) and
restarts from a new random point, its best pose kept. The error ``e`` is the position difference [m] and the rotation
vector of ``R_target R^T`` [rad], both in the base frame. A problem stops when both
norms are within the tolerances, or after ``max_iterations``; every problem is
bounded, so an unreachable target returns ``converged = False`` with the closest pose
found, never an exception or a hang. The first seed is ``q0`` (the reference pose by
default), the others are seeded uniform draws within the limits; they run together, the
first to converge stops its target's others, and per target the best pose wins.

With numba (``backend="auto"``, the default) the same iteration runs compiled, a target
at a time and targets in parallel over numba's threads (``cbkit._ik_kernels``): a
target's seeds then run one after the other, the first to converge ending the target, and
the random points come from a generator keyed by ``rng`` and the target's index, so the
answer does not depend on the thread count. ``backend="numpy"`` is the reference path
above; from ``q0`` with one seed and no restart the two take the same steps.
"""

from __future__ import annotations


import numpy as np

from .backend import compiled_kernels
from .chain import chain_arrays
from .errors import InputError
from .kinematics import frame_pose, jacobian, resolve_frame
from .model import Robot
from .result import Result, field
from .state import check_budget, check_magnitude, joint_state, positive_int, random_source

__all__ = ["IKResult", "inverse_kinematics"]


class IKResult(Result):
    """Inverse-kinematics solutions for a batch of targets (a result: compares by identity)."""

    q = field("Best joint values found per target, shape (..., nq) [rad or m], within the limits.")
    converged = field("Whether each target was reached, bool, shape (...): position error <= the position "
                      "tolerance and (for pose targets) orientation error <= the orientation tolerance.")
    position_error = field("``|p_target - p(q)|``, shape (...), base frame [m].")
    orientation_error = field("Angle of ``R_target R(q)^T``, shape (...) [rad]; zero for point targets.")
    iterations = field("Iterations the winning seed took, int, shape (...).")

    @property
    def residual(self) -> np.ndarray:
        """``max(position_error [m], orientation_error [rad])``, shape (...)."""
        return np.maximum(self.position_error, self.orientation_error)

    def __repr__(self) -> str:
        """One line of values: how many converged, the worst residual, the iterations."""
        conv = np.asarray(self.converged)
        worst = float(np.max(self.residual)) if np.size(self.residual) else 0.0
        return (f"IKResult({int(conv.sum())}/{conv.size} converged, largest residual {worst:.3g} (m or rad), "
                f"at most {int(np.max(self.iterations)) if np.size(self.iterations) else 0} iterations)")


def _rotation_vectors(R: np.ndarray) -> np.ndarray:
    """Rotation vectors of a stack of rotation matrices (..., 3, 3) -> (..., 3)."""
    from scipy.spatial.transform import Rotation

    flat = R.reshape(-1, 3, 3)
    return Rotation.from_matrix(flat).as_rotvec().reshape(R.shape[:-2] + (3,))


def _targets(target) -> tuple[np.ndarray, np.ndarray | None]:
    try:
        t = np.asarray(target, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"target must be numeric: {exc}") from None
    if not np.isfinite(t).all():
        raise InputError("target has a non-finite value")
    if t.shape[-1:] == (3,) and t.ndim >= 1 and t.shape[-2:] != (4, 4):
        return t, None
    if t.shape[-2:] != (4, 4):
        raise InputError(f"target must be a point, shape (..., 3), or a pose, shape (..., 4, 4); got shape {t.shape}")
    R = t[..., :3, :3]
    if not np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-6) or not np.all(np.linalg.det(R) > 0):
        raise InputError("target pose: the rotation part is not a rotation matrix (orthonormal, determinant +1)")
    if not np.allclose(t[..., 3, :], [0.0, 0.0, 0.0, 1.0]):
        raise InputError("target pose: the last row must be [0, 0, 0, 1]")
    return t[..., :3, 3], R


def inverse_kinematics(
    robot: Robot,
    target,
    q0=None,
    *,
    frame: int | None = None,
    position_only: bool = False,
    seeds: int = 8,
    rng: np.random.Generator | int = 0,
    max_iterations: int = 500,
    position_tolerance: float = 1e-10,
    orientation_tolerance: float = 1e-10,
    backend: str = "auto",
    threads: int | None = None,
) -> IKResult:
    """Joint values that bring C-B frame ``frame`` to ``target``.

    Parameters
    ----------
    robot : Robot
    target : array_like, shape (..., 4, 4) or (..., 3)
        Pose of the frame in the base frame [m], or a point for its origin [m].
    q0 : array_like, shape (nq,) or (..., nq), optional
        First seed [rad or m]; the robot's reference pose when None.
    frame : str or int, optional
        A named frame or link name (an imported robot's URDF links), or a C-B frame
        1..n+1; None: n+1, the end effector.
    position_only : bool
        Ignore the orientation of a pose target.
    seeds : int
        Starting points per target (``q0`` and ``seeds - 1`` seeded random ones).
    rng : numpy Generator or int
        The random source of the seeds, or its seed.
    max_iterations : int
        Iterations per seed, restarts included.
    position_tolerance, orientation_tolerance : float
        [m], [rad].
    backend : {"auto", "numpy", "compiled"}
        The compiled solver (numba, parallel over targets) or the numpy reference; as in
        :func:`cbkit.kinematics.forward_kinematics`.
    threads : int, optional
        Threads of the compiled solver (1 to numba's ``NUMBA_NUM_THREADS``); None: the
        environment variable ``CBKIT_THREADS`` when set, else all. The answers do not depend
        on it (each target's restarts are seeded by its index).

    Returns
    -------
    IKResult
        Leading shape that of the targets.

    Raises
    ------
    InputError
        A target of the wrong shape, non-finite, or whose rotation is not a rotation;
        a bad frame, ``q0`` or option.
    """
    if robot.floating:
        raise InputError(f"{robot.name}: inverse kinematics takes a robot on a fixed base; load the robot without "
                         "floating (the base where it stands) to solve for its joints")
    where = resolve_frame(robot, frame)  # a bad frame is named before any work
    kernels = compiled_kernels(backend)
    p_t, R_t = _targets(target)
    check_magnitude("target [m]", p_t)
    if position_only:
        R_t = None
    seeds, max_iterations = positive_int("seeds", seeds), positive_int("max_iterations", max_iterations)
    batch, dof = p_t.shape[:-1], robot.dof
    N = int(np.prod(batch, dtype=int))
    check_budget("seeds x targets", N * seeds, 16 * (robot.n + 1) + 24 * dof)  # frames, Jacobians, steps
    lim = robot.limits
    rng = random_source(rng, "rng (the seed)")
    first = robot.home if q0 is None else joint_state(robot, q0)[0]
    first = np.broadcast_to(first, batch + (dof,)).reshape(N, 1, dof)
    if kernels is not None:
        from ._ik_kernels import solve

        G, b = robot.coupling if robot.coupled else (np.empty((0, 0)), np.empty(0))
        R_flat = None if R_t is None else R_t.reshape(N, 3, 3)
        q, conv, e_pos, e_rot, its = solve(chain_arrays(robot), G, b, robot.coupled, where, p_t.reshape(N, 3), R_flat,
                                           lim, first.reshape(N, dof), seeds, max_iterations, position_tolerance,
                                           orientation_tolerance, int(rng.integers(2**63)), threads=threads)
        shape = lambda a: a.reshape(batch + a.shape[1:])  # noqa: E731
        return IKResult(shape(q), shape(conv), shape(e_pos), shape(e_rot), shape(its))
    starts = np.concatenate([first, rng.uniform(lim[:, 0], lim[:, 1], (N, seeds - 1, dof))], axis=1)
    q = np.clip(starts.reshape(N * seeds, dof), lim[:, 0], lim[:, 1])
    P = np.repeat(p_t.reshape(N, 3), seeds, axis=0)
    R = None if R_t is None else np.repeat(R_t.reshape(N, 3, 3), seeds, axis=0)
    rows = 3 if R is None else 6

    def error(x, idx=slice(None)):
        """Position and orientation error [m, rad] of problems ``idx`` at joint values x."""
        H = frame_pose(robot, x, frame, backend="numpy")  # the reference: none of the compiled IK's code
        e = P[idx] - H[:, :3, 3]
        if R is None:
            return e
        return np.concatenate([e, _rotation_vectors(R[idx] @ np.swapaxes(H[:, :3, :3], -1, -2))], axis=-1)

    def done(e):
        ok = np.linalg.norm(e[:, :3], axis=-1) <= position_tolerance
        if rows == 6:
            ok &= np.linalg.norm(e[:, 3:], axis=-1) <= orientation_tolerance
        return ok

    e = error(q)
    cost = np.einsum("ij,ij->i", e, e)
    lam = np.full(len(q), 1e-3)
    iterations = np.zeros(len(q), dtype=int)
    best_q, best_e, best_cost = q.copy(), e.copy(), cost.copy()
    active = ~done(e)
    eye = np.eye(rows)
    window = 10
    cost_before = cost.copy()  # a seed's cost ``window`` iterations ago
    for it in range(max_iterations):
        if not active.any():
            break
        idx = np.flatnonzero(active)
        J = jacobian(robot, q[idx], frame=frame, backend="numpy")[:, :rows]
        JJ = J @ np.swapaxes(J, -1, -2) + lam[idx, None, None] * eye
        step = np.einsum("kji,kj->ki", J, np.linalg.solve(JJ, e[idx][..., None])[..., 0])
        trial = np.clip(q[idx] + step, lim[:, 0], lim[:, 1])
        e_trial = error(trial, idx)
        c_trial = np.einsum("ij,ij->i", e_trial, e_trial)
        better = c_trial < cost[idx]
        good = idx[better]
        q[good], e[good], cost[good] = trial[better], e_trial[better], c_trial[better]
        lam[good] = np.maximum(lam[good] / 3.0, 1e-12)
        lam[idx[~better]] *= 4.0
        iterations[idx] += 1
        improved = cost < best_cost
        best_q[improved], best_e[improved], best_cost[improved] = q[improved], e[improved], cost[improved]
        # a seed whose damping passes 1e6 has stalled (in a local minimum or against a
        # limit): it restarts from a new random point, its best so far kept
        stalled = active & (lam > 1e6) & ~done(e)
        if it % window == window - 1:
            # or crawls: less than halved its squared error in ``window`` iterations
            stalled |= active & (cost > 0.5 * cost_before) & ~done(e)
            cost_before = cost.copy()
        if stalled.any():
            k = np.flatnonzero(stalled)
            q[k] = rng.uniform(lim[:, 0], lim[:, 1], (len(k), dof))
            e[k] = error(q[k], k)
            cost[k] = np.einsum("ij,ij->i", e[k], e[k])
            lam[k] = 1e-3
            cost_before[k] = cost[k]
        # a target stops once one of its seeds has converged
        conv = done(best_e)
        active &= ~np.repeat(conv.reshape(N, seeds).any(axis=1), seeds)
    q, e = best_q, best_e
    e_pos = np.linalg.norm(e[:, :3], axis=-1).reshape(N, seeds)
    e_rot = (np.linalg.norm(e[:, 3:], axis=-1) if rows == 6 else np.zeros(len(q))).reshape(N, seeds)
    conv = done(e).reshape(N, seeds)
    score = np.where(conv, 0.0, 1.0) + np.maximum(e_pos, e_rot) / (1.0 + np.maximum(e_pos, e_rot))
    best = np.argmin(score, axis=1)
    pick = lambda a: a.reshape((N, seeds) + a.shape[1:])[np.arange(N), best]  # noqa: E731
    shape = lambda a: a.reshape(batch + a.shape[1:])  # noqa: E731
    return IKResult(shape(pick(q)), shape(conv[np.arange(N), best]), shape(e_pos[np.arange(N), best]),
                    shape(e_rot[np.arange(N), best]), shape(pick(iterations)))
