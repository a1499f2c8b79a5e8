"""A sampled workspace: uniform joint samples, reachable volume, reach and Lee-Yang index.

Goes past the thesis' curve tables: forward kinematics (positions only) of many joint
configurations drawn uniformly within the limits, in chunks so memory stays bounded.
The reachable volume: :func:`workspace_volume` estimates it by Monte Carlo over a
bounding box, each point's reachability decided by batched position IK, with a stated
standard error that shrinks as ``1/sqrt(points)`` and the IK's miss rate measured (its
bias). The older voxel count of the joint samples is kept for comparison, but it does not
converge: it depends on how densely the samples fall (T3: 4.9, 29.3, 44.8 m^3 at 1e4,
1e5, 1e6 samples). The voxel estimate: the occupied voxels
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
from .model import JointType, Robot
from .result import Result, field
from .kinematics import forward_kinematics
from .state import check_budget, joint_state, positive_int, random_source

#: the most joint samples :func:`sample_workspace` takes (a 6-axis arm: about 40 s on one core)
MAX_SAMPLES = 10_000_000
#: the most Monte Carlo points :func:`workspace_volume` takes (each one a batched IK)
MAX_VOLUME_POINTS = 10_000_000

__all__ = ["MAX_SAMPLES", "MAX_VOLUME_POINTS", "end_effector_positions", "WorkspaceSample", "sample_workspace", "VolumeEstimate", "workspace_volume", "total_link_length", "maximum_reach"]


def end_effector_positions(robot: Robot, q, *, chunk: int = 100_000, backend: str = "auto") -> np.ndarray:
    """End-effector point for many configurations, positions only.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (N, dof)
        [rad or m].
    chunk : int
        States a chunk of the numpy path (bounds memory), >= 1.
    backend : {"auto", "numpy", "compiled"}
        See :func:`cbkit.forward_kinematics`.

    Returns
    -------
    ndarray, shape (N, 3)
        Base frame [m].
    """
    chunk = positive_int("chunk", chunk)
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

    points: np.ndarray = field("Up to ``keep`` of the sampled end-effector points, shape (K, 3), base frame [m] (for plots).")
    samples: int = field("Joint configurations sampled, int.")
    voxel: float = field("Edge of the voxels [m].")
    convergence: list[tuple[int, float]] = field("Volume estimate [m^3] after each sample count, list of (int, float).")
    volume: float = field("Volume estimate with every sample [m^3]: the mean of ``volume_bounds``.")
    volume_bounds: tuple[float, float] = field("Interior voxels only, and every occupied voxel, (float, float) [m^3].")
    hull_volume: float = field("Convex hull of every sample [m^3], an upper bound.")
    reach: float = field("Maximum distance from J_1 [m], refined by an optimiser.")
    reach_q: np.ndarray = field("The joint values of that reach, shape (dof,) [rad or m].")
    link_length: float = field(":func:`total_link_length` [m].")
    lee_yang: float = field("Lee and Yang's index, ``volume / link_length**3`` (dimensionless), of the voxel volume, or "
                     "of the Monte Carlo one when it was estimated.")
    estimate: VolumeEstimate | None = field("The Monte Carlo volume (VolumeEstimate) when ``volume_points`` was given, else None.", default=None)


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
    volume_points: int = 0,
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
    volume_points : int
        Also estimate the volume by :func:`workspace_volume` with this many points (the
        estimate that converges, with its error); 0: only the voxel count.
    """
    from scipy.spatial import ConvexHull

    samples = positive_int("samples", samples, minimum=10, maximum=MAX_SAMPLES, limit_name="MAX_SAMPLES")
    voxels_per_reach = positive_int("voxels_per_reach", voxels_per_reach, maximum=100_000)
    chunk = positive_int("chunk", chunk)
    keep = positive_int("keep", keep, minimum=0)
    check_budget("keep", min(keep, samples), 3)
    check_budget("chunk", min(chunk, samples), 16 * (robot.n + 1))
    volume_points = positive_int("volume_points", volume_points, minimum=0, maximum=MAX_VOLUME_POINTS,
                                 limit_name="MAX_VOLUME_POINTS")
    if volume_points:
        positive_int("volume_points", volume_points, minimum=10)
    rng = random_source(rng)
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
    estimate = workspace_volume(robot, volume_points, rng=rng) if volume_points else None
    return WorkspaceSample(
        points=np.vstack(kept), samples=samples, voxel=voxel, convergence=convergence, volume=volume, volume_bounds=(lo, hi),
        hull_volume=hull, reach=reach, reach_q=reach_q, link_length=L,
        lee_yang=(estimate.volume if estimate else volume) / L**3, estimate=estimate,
    )


class VolumeEstimate(Result):
    """Result of :func:`workspace_volume` (compares by identity)."""

    volume: float = field("Estimated reachable volume [m^3]: the box's volume times the fraction of its points reached.")
    error: float = field("Its standard error (one sigma, binomial: ``box_volume * sqrt(p (1 - p) / points)``) [m^3].")
    points: int = field("Points drawn uniformly in the box, int.")
    reached: int = field("Of them reached by position IK, int.")
    box: np.ndarray = field("The bounding box, shape (2, 3): lower and upper corner, base frame [m].")
    box_volume: float = field("Its volume [m^3].")
    tolerance: float = field("Position error below which a point counts as reached [m].")
    miss_rate: float = field("Fraction of known-reachable points (forward kinematics of uniform joint samples) that the "
                      "IK failed to reach: the measured bias, the estimate low by about this fraction at most.")
    convergence: list[tuple[int, float, float]] = field("(points, volume, error) after each of the nested point counts, list of tuples [-, m^3, m^3].")


def _reached(robot: Robot, targets: np.ndarray, tree, seed_q: np.ndarray, tolerance: float, rng, max_iterations: int,
             radius: float, chunk: int = 2000) -> np.ndarray:
    """Which target points the end effector reaches within ``tolerance`` [m]: batched
    position IK (:func:`cbkit.ik.inverse_kinematics`) started from the joint values of the
    nearest seed samples; points farther than ``radius`` from the origin are not."""
    from .ik import inverse_kinematics

    out = np.zeros(len(targets), dtype=bool)
    inside = np.flatnonzero(np.linalg.norm(targets, axis=1) <= radius)
    for start in range(0, len(inside), chunk):
        idx = inside[start : start + chunk]
        _, near = tree.query(targets[idx])
        res = inverse_kinematics(robot, targets[idx], q0=seed_q[near], position_only=True, seeds=2, rng=rng,
                                 max_iterations=max_iterations, position_tolerance=tolerance)
        out[idx] = np.asarray(res.position_error) <= tolerance
    return out


def workspace_volume(
    robot: Robot,
    points: int = 4000,
    *,
    rng: np.random.Generator | int = 0,
    seeds: int = 20_000,
    tolerance: float | None = None,
    margin: float = 0.05,
    max_iterations: int = 60,
    check_points: int = 400,
) -> VolumeEstimate:
    """The reachable volume by Monte Carlo over a bounding box, each point's reachability
    decided by position IK: an estimate with a stated error that converges as
    ``1/sqrt(points)`` (unlike counting voxels of joint samples, which depends on how
    densely the samples fall in each region).

    ``seeds`` uniform joint samples give the box (their extent, widened by ``margin``
    times its size on each side) and, through a k-d tree, the start of each point's IK
    (the joint values of its nearest sample). A point beyond 1.01 times the maximum
    reach is not reached. The IK is checked on ``check_points`` points known to be
    reachable; the fraction it misses is ``miss_rate``, the estimate's measured bias.

    Parameters
    ----------
    robot : Robot
    points : int
        Monte Carlo points in the box.
    rng : numpy Generator or int
        The random source or its seed.
    seeds : int
        Joint samples for the box and the IK starts.
    tolerance : float, optional
        [m]; ``1e-6`` times the total link length by default.
    margin : float
        Widening of the box on each side, a fraction of its size.
    max_iterations : int
        IK iterations per start.
    check_points : int
        Known-reachable points the miss rate is measured on (0: not measured).

    Returns
    -------
    VolumeEstimate
    """
    from scipy.spatial import cKDTree

    points = positive_int("points", points, minimum=10, maximum=MAX_VOLUME_POINTS, limit_name="MAX_VOLUME_POINTS")
    seeds = positive_int("seeds", seeds, minimum=10, maximum=MAX_SAMPLES, limit_name="MAX_SAMPLES")
    max_iterations = positive_int("max_iterations", max_iterations, maximum=1_000_000)
    check_points = positive_int("check_points", check_points, minimum=0, maximum=MAX_VOLUME_POINTS,
                                limit_name="MAX_VOLUME_POINTS")
    check_budget("seeds", seeds, robot.dof + 3)
    rng = random_source(rng)
    lim = robot.limits
    L = total_link_length(robot)
    tol = 1e-6 * L if tolerance is None else float(tolerance)
    seed_q = rng.uniform(lim[:, 0], lim[:, 1], (seeds, robot.dof))
    seed_p = end_effector_positions(robot, seed_q)
    tree = cKDTree(seed_p)
    lo, hi = seed_p.min(axis=0), seed_p.max(axis=0)
    pad = margin * np.maximum(hi - lo, 1e-3 * L)
    box = np.stack([lo - pad, hi + pad])
    box_volume = float(np.prod(box[1] - box[0]))
    reach, _ = maximum_reach(robot, seed_q[int(np.argmax(np.linalg.norm(seed_p, axis=1)))])
    radius = 1.01 * reach
    x = rng.uniform(box[0], box[1], (points, 3))
    hit = _reached(robot, x, tree, seed_q, tol, rng, max_iterations, radius)
    convergence = []
    counts = sorted({points >> k for k in range(0, 12) if points >> k >= 100} | {points})
    for m in counts:
        p = hit[:m].mean()
        convergence.append((m, float(box_volume * p), float(box_volume * np.sqrt(p * (1 - p) / m))))
    miss = 0.0
    if check_points:
        known = end_effector_positions(robot, rng.uniform(lim[:, 0], lim[:, 1], (check_points, robot.dof)))
        miss = 1.0 - float(_reached(robot, known, tree, seed_q, tol, rng, max_iterations, radius).mean())
    _, volume, error = convergence[-1]
    return VolumeEstimate(volume=volume, error=error, points=points, reached=int(hit.sum()), box=box,
                          box_volume=box_volume, tolerance=tol, miss_rate=miss, convergence=convergence)
