"""A sampled workspace: uniform joint samples, reachable volume, reach and Lee-Yang index.

Goes past the thesis' curve tables: forward kinematics (positions only) of many joint
configurations drawn uniformly within the limits, in chunks so memory stays bounded.
The reachable volume is estimated by counting occupied voxels: the occupied voxels
over-count the boundary, those whose six face neighbours are all occupied under-count it,
and the estimate is their mean (the grid has a random offset, so the boundary layer is
half full on average), with both as its bounds (its convergence as the sample
count grows is reported). The convex hull's volume is an upper bound of the true volume. Lee and
Yang's index (thesis section 1.2) is the workspace volume over the cube of the total
link length.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .backend import compiled_kernels
from .chain import chain_arrays
from .errors import InputError
from .model import JointType, Robot
from .result import Result, field
from .kinematics import forward_kinematics
from .state import joint_state

__all__ = ["end_effector_positions", "WorkspaceSample", "sample_workspace", "total_link_length", "maximum_reach"]


def end_effector_positions(robot: Robot, q, *, chunk: int = 100_000, backend: str = "auto") -> np.ndarray:
    """End-effector point for many configurations, positions only.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (N, dof)
        [rad or m].
    chunk : int
        States a chunk of the numpy path (bounds memory).
    backend : {"auto", "numpy", "compiled"}
        See :func:`cbkit.forward_kinematics`.

    Returns
    -------
    ndarray, shape (N, 3)
        Base frame [m].
    """
    q, _, _ = joint_state(robot, q)
    q = q.reshape(-1, robot.dof)
    kernels = compiled_kernels(backend)
    if kernels is not None:
        return kernels.end_effector_positions(chain_arrays(robot), np.ascontiguousarray(q))
    out = np.empty((len(q), 3))
    for start in range(0, len(q), chunk):
        part = q[start : start + chunk]
        out[start : start + chunk] = forward_kinematics(robot, part, backend="numpy").positions[:, -1]
    return out


def total_link_length(robot: Robot) -> float:
    """Sum of the longest J_i-to-J_{i+1} distance of each link [m] (a P joint at its
    longest stroke, an S joint's a)."""
    total = 0.0
    for j in robot.joints:
        if j.type is JointType.S:
            total += abs(j.a)
        elif j.type is JointType.P:
            total += float(np.hypot(max(abs(j.limits[0]), abs(j.limits[1])), j.r))
        else:
            total += float(np.hypot(j.h, j.r))
    return total


def maximum_reach(robot: Robot, q_start: np.ndarray) -> tuple[float, np.ndarray]:
    """Largest distance of the end effector from J_1, refined from a start configuration
    by a bounded optimiser (L-BFGS-B). Returns the reach [m] and its configuration."""
    from scipy.optimize import minimize

    def neg(q):
        return -float(np.linalg.norm(end_effector_positions(robot, q[None])[0]))

    lim = robot.limits
    res = minimize(neg, q_start, method="L-BFGS-B", bounds=list(map(tuple, lim)))
    best = res.x if -res.fun >= -neg(q_start) else q_start
    return -neg(best), best


class WorkspaceSample(Result):
    """Result of :func:`sample_workspace` (compares by identity)."""

    points = field("Up to ``keep`` of the sampled end-effector points, shape (K, 3), base frame [m] (for plots).")
    samples = field("Joint configurations sampled, int.")
    voxel = field("Edge of the voxels [m].")
    convergence = field("Volume estimate [m^3] after each sample count, list of (int, float).")
    volume = field("Volume estimate with every sample [m^3]: the mean of ``volume_bounds``.")
    volume_bounds = field("Interior voxels only, and every occupied voxel, (float, float) [m^3].")
    hull_volume = field("Convex hull of every sample [m^3], an upper bound.")
    reach = field("Maximum distance from J_1 [m], refined by an optimiser.")
    reach_q = field("The joint values of that reach, shape (dof,) [rad or m].")
    link_length = field(":func:`total_link_length` [m].")
    lee_yang = field("Lee and Yang's index, ``volume / link_length**3`` (dimensionless).")


_SHIFT = (1 << 42, 1 << 21, 1)  # packing of non-negative voxel indices into one int64


def _volume(occupied: set[int], voxel: float) -> tuple[float, float, float]:
    """(estimate, interior-only, all-occupied) volume of a voxel set [m^3]."""
    keys = np.fromiter(occupied, dtype=np.int64, count=len(occupied))
    interior = np.ones(len(keys), dtype=bool)
    for step in _SHIFT:
        interior &= np.isin(keys + step, keys, assume_unique=True) & np.isin(keys - step, keys, assume_unique=True)
    lo, hi = interior.sum() * voxel**3, len(keys) * voxel**3
    return (lo + hi) / 2, float(lo), float(hi)


def sample_workspace(
    robot: Robot,
    samples: int = 1_000_000,
    *,
    rng: np.random.Generator | int = 0,
    voxels_per_reach: int = 40,
    chunk: int = 100_000,
    keep: int = 200_000,
    progress: Callable[[int], None] | None = None,
) -> WorkspaceSample:
    """Sample the workspace uniformly in joint space and measure it.

    Parameters
    ----------
    robot : Robot
    samples : int
        Joint configurations, uniform within the limits.
    rng : numpy Generator or int
        The random source, or a seed for ``numpy.random.default_rng`` (the same
        argument as every random function of cbkit).
    voxels_per_reach : int
        The voxel edge is the total link length over this number.
    chunk : int
        Configurations a chunk.
    keep : int
        Points kept for plotting.
    progress : callable, optional
        Called with the number of configurations done after each chunk.
    """
    from scipy.spatial import ConvexHull

    if samples < 10:
        raise InputError(f"samples must be at least 10, got {samples}")
    rng = np.random.default_rng(rng)
    lim = robot.limits
    L = total_link_length(robot)
    voxel = L / voxels_per_reach
    occupied: set[int] = set()
    checkpoints = sorted({n for n in (10**k for k in range(4, 12)) if n < samples} | {samples})
    convergence = []
    hull_points = np.zeros((0, 3))
    kept = []
    best_d, best_q = -1.0, robot.home
    done = 0
    offset = 2**20  # voxel indices shifted to non-negative before packing
    shift = rng.uniform(0.0, voxel, 3)  # a random grid offset: boundary voxels half full on average
    while done < samples:
        n = min(chunk, samples - done, next(c for c in checkpoints if c > done) - done)
        q = rng.uniform(lim[:, 0], lim[:, 1], (n, robot.dof))
        p = end_effector_positions(robot, q, chunk=chunk)
        idx = np.floor((p - shift) / voxel).astype(np.int64) + offset
        occupied.update(np.unique(idx @ np.array(_SHIFT, dtype=np.int64)).tolist())
        d = np.linalg.norm(p, axis=1)
        if d.max() > best_d:
            best_d, best_q = float(d.max()), q[int(np.argmax(d))]
        hull_points = np.vstack([hull_points, p])
        if len(hull_points) > 50_000:
            hull_points = hull_points[ConvexHull(hull_points).vertices]
        if sum(len(k) for k in kept) < keep:
            kept.append(p[: keep - sum(len(k) for k in kept)])
        done += n
        if done in checkpoints:
            convergence.append((done, float(_volume(occupied, voxel)[0])))
        if progress is not None:
            progress(done)
    volume, lo, hi = _volume(occupied, voxel)
    try:
        hull = float(ConvexHull(hull_points).volume)
    except Exception:  # a planar or degenerate workspace has no 3-D hull
        hull = 0.0
    reach, reach_q = maximum_reach(robot, best_q)
    return WorkspaceSample(
        points=np.vstack(kept), samples=samples, voxel=voxel, convergence=convergence, volume=volume, volume_bounds=(lo, hi),
        hull_volume=hull, reach=reach, reach_q=reach_q, link_length=L, lee_yang=volume / L**3,
    )
