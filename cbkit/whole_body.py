"""What legged and humanoid users reach for: the whole robot's centre of mass, its
Jacobian, and the centroidal momentum matrix.

All three are sums over the links (and the payload, a point at the tip of link n) of the
link quantities :func:`cbkit.forward_kinematics` gives. Two paths, held equal to 1e-12
and to Pinocchio's ``centerOfMass``, ``jacobianCenterOfMass`` and ``ccrba`` in the tests:

* compiled (``backend="auto"`` with numba, or ``"compiled"``): one forward-kinematics
  pass (:func:`cbkit._kernels.fk_frames`), then a post-pass
  (:mod:`cbkit._body_kernels`) that sums each subtree's mass, first moment and inertia
  about the centre of mass and multiplies them by each velocity's motion subspace; a
  batch runs in chunks of :data:`CHUNK` states (the kinematics' arrays reused);
* numpy (``backend="numpy"``, the reference): numpy sums over the links, the two
  matrices' columns from the kinematics at a unit rate of each velocity, as
  :func:`cbkit.jacobian`'s are.
"""

from __future__ import annotations

import numpy as np

from .backend import compiled_kernels
from .chain import _kept, chain_arrays
from .errors import InputError
from .kinematics import Kinematics, forward_kinematics
from .model import Robot
from .state import joint_state, tree_state, unit_batch

__all__ = ["center_of_mass", "com_jacobian", "centroidal_momentum_matrix", "centroidal_momentum"]


def _masses(robot: Robot) -> tuple[np.ndarray, float]:
    m = np.array([l.mass for l in robot.links])
    total = float(m.sum() + robot.payload)
    if total <= 0:
        raise InputError(f"{robot.name}: no link has mass, so there is no centre of mass")
    return m, total


def _com(robot: Robot, k: Kinematics, field: str, tip: str) -> np.ndarray:
    m, total = _masses(robot)
    return (np.einsum("n,...ni->...i", m, getattr(k, field)) + robot.payload * getattr(k, tip)[..., -1, :]) / total


CHUNK = 8192  # states per forward-kinematics pass of a compiled batch (its frames' array reused; few parallel launches)

_BODY: dict = {}  # robot -> what the compiled post-pass takes, kept while the robot lives


def _body_build(robot: Robot):
    from ._body_kernels import NO_G, body_constants, com_rows, com_rows_range, tree_coordinates

    total = _masses(robot)[1]  # refuses a massless robot before anything compiles
    chain = chain_arrays(robot.uncoupled)
    G, b = (np.array(a, dtype=float, order="C") for a in robot.coupling) if robot.coupled else (None, None)
    Gv = np.array(robot.velocity_coupling, dtype=float, order="C") if robot.coupled else NO_G
    for a in (G, b, Gv):
        if a is not None:
            a.setflags(write=False)
    return (chain, body_constants(chain), float(robot.payload), total, G, b, Gv, robot.nq, robot.nv, robot.floating,
            (com_rows, com_rows_range, tree_coordinates))  # the kernels too: an import statement a call costs ~1 us


def _unit(quaternion: list, lean: float) -> bool:
    """Whether a free root's quaternion (x, y, z, w as Python floats: a quarter of numpy's
    cost for four numbers) is within the kernels' lean rule of unit norm (NaN: no)."""
    x, y, z, w = quaternion
    return abs(x * x + y * y + z * z + w * w - 1.0) <= lean


def _compiled(robot: Robot, kernels, q, rows: int, threads=None):
    """Compiled centre of mass (..., 3) and, with ``rows`` 3 or 6, the centre of mass'
    Jacobian or the centroidal momentum matrix (..., rows, nv), from the frames of one
    pose-only forward pass (:func:`cbkit._kernels.fk_frames`) per chunk of :data:`CHUNK`
    states and the post-pass :func:`cbkit._body_kernels.com_rows`. One state that is a
    float64 vector of length nq, finite, a free root's quaternion within the kernels'
    lean rule, runs on one thread without the checked path's conversions (anything else
    goes to the checked path, which converts it or names what is wrong)."""
    chain, L, mp, total, G, b, Gv, nq, nv, floating, (com_rows, com_rows_range, tree_coordinates) = \
        _kept(_BODY, robot, _body_build)
    n = chain.n
    if (type(q) is np.ndarray and q.ndim == 1 and threads is None and q.dtype == np.float64 and q.shape[0] == nq
            and (not floating or _unit(q[3:7].tolist(), kernels.QUATERNION_LEAN))):
        Q = q.reshape(1, -1)
        if not Q.flags.c_contiguous:
            Q = Q.copy()
        if G is not None:  # the batch's loop, so that one state has the batch's digits
            X = np.empty((1, G.shape[0]))
            tree_coordinates(G, b, Q, X)
            Q = X
        H, _ = kernels.fk_frames(chain, Q, Q, Q, False, rates=False, threads=1)
        com, A = np.empty((1, 3)), np.empty((1, rows, nv))
        if com_rows_range(0, 1, chain.ints, Q, L, mp, total, H, Gv, rows, A, com):  # False: not finite
            return com[0], A[0]
    q = joint_state(robot, q)[0]
    batch = q.shape[:-1]
    Q = np.ascontiguousarray(q.reshape(-1, q.shape[-1]))
    if G is not None:
        X = np.empty((Q.shape[0], G.shape[0]))
        tree_coordinates(G, b, Q, X)
        Q = X
    N = Q.shape[0]
    t = kernels.thread_count(threads)
    com = np.empty((N, 3))
    A = np.empty((N, rows, robot.nv))
    B = max(1, min(N, CHUNK))
    frames = np.empty((B, n + 1, 4, 4))
    for c0 in range(0, N, B):
        c1 = min(N, c0 + B)
        Qc = Q[c0:c1]
        H, _ = kernels.fk_frames(chain, Qc, Qc, Qc, False, rates=False, out=(frames[:c1 - c0],), threads=t)
        com_rows(chain.ints, Qc, L, mp, total, H, Gv, rows, A[c0:c1], com[c0:c1], t)
    return com.reshape(batch + (3,)), A.reshape(batch + (rows, robot.nv))


def center_of_mass(robot: Robot, q, qd=None, qdd=None, *, backend: str = "auto",
                   threads: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The whole robot's centre of mass, its velocity and acceleration.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
    qd, qdd : array_like, shape (..., nv), optional
        Zeros when None.
    backend : {"auto", "numpy", "compiled"}
    threads : int, optional
        Threads of the compiled batch, as in :func:`cbkit.forward_kinematics` (the results
        do not depend on it).

    Returns
    -------
    c, c_dot, c_ddot : ndarray, shape (..., 3)
        Base frame [m, m/s, m/s^2]; links and the payload, weighted by mass
        (Pinocchio's ``centerOfMass(model, data, q, v, a)``: ``data.com[0]``, ``vcom[0]``,
        ``acom[0]``).
    """
    kernels = compiled_kernels(backend)
    if kernels is not None and qd is None and qdd is None:  # at rest: the position alone, from the frames
        c = _compiled(robot, kernels, q, 0, threads)[0]
        return c, np.zeros_like(c), np.zeros_like(c)
    k = forward_kinematics(robot, q, qd, qdd, backend=backend, threads=threads)
    return (_com(robot, k, "com_positions", "positions"), _com(robot, k, "com_velocities", "velocities"),
            _com(robot, k, "com_accelerations", "accelerations"))


def _columns(robot: Robot, q, backend: str, quantity) -> np.ndarray:
    """A quantity linear in the rates, as a matrix: ``quantity(tree, k)`` of the kinematics
    at each unit rate (shape (N*nv, rows)) arranged as (..., rows, nv); a mimic joint's
    column added to its leader's by G."""
    if robot.coupled:
        tree, x, _, _ = tree_state(robot, q)
        G = robot.velocity_coupling
    else:
        tree, (x, _, _), G = robot, joint_state(robot, q), None
    batch, nv = x.shape[:-1], tree.nv
    Q, E = unit_batch(x, nv)
    cols = quantity(tree, forward_kinematics(tree, Q, E, backend=backend))
    out = np.swapaxes(cols.reshape(-1, nv, cols.shape[-1]), -1, -2).reshape(batch + (cols.shape[-1], nv))
    return out if G is None else out @ G


def com_jacobian(robot: Robot, q, *, backend: str = "auto", threads: int | None = None) -> np.ndarray:
    """The Jacobian of the centre of mass: ``c_dot = J_c qd``.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
    backend : {"auto", "numpy", "compiled"}
    threads : int, optional
        As in :func:`center_of_mass`.

    Returns
    -------
    ndarray, shape (..., 3, nv)
        Base frame [m/s per unit rate] (Pinocchio's ``jacobianCenterOfMass``).
    """
    kernels = compiled_kernels(backend)
    if kernels is not None:
        return _compiled(robot, kernels, q, 3, threads)[1]
    return _columns(robot, q, backend, lambda tree, k: _com(tree, k, "com_velocities", "velocities"))


def _momentum(robot: Robot, k: Kinematics, c: np.ndarray) -> np.ndarray:
    """Linear momentum and angular momentum about ``c`` (..., 3), stacked (..., 6)."""
    m, _ = _masses(robot)
    lin = np.einsum("n,...ni->...i", m, k.com_velocities) + robot.payload * k.velocities[..., -1, :]
    R = k.link_frames[..., :3, :3]
    I = R @ np.array([l.inertia_matrix for l in robot.links]) @ np.swapaxes(R, -1, -2)
    spin = np.einsum("...nij,...nj->...i", I, k.angular_velocities)
    r = k.com_positions - c[..., None, :]
    orbital = np.einsum("n,...ni->...i", m, np.cross(r, k.com_velocities))
    orbital += robot.payload * np.cross(k.positions[..., -1, :] - c, k.velocities[..., -1, :])
    return np.concatenate([lin, spin + orbital], axis=-1)


def centroidal_momentum(robot: Robot, q, qd, *, backend: str = "auto") -> np.ndarray:
    """The centroidal momentum ``h_G``: linear momentum, then angular momentum about the
    centre of mass, base-frame axes, shape (..., 6) [kg m/s, kg m^2/s] (Pinocchio's
    ``computeCentroidalMomentum``)."""
    k = forward_kinematics(robot, q, qd, backend=backend)
    return _momentum(robot, k, _com(robot, k, "com_positions", "positions"))


def centroidal_momentum_matrix(robot: Robot, q, *, backend: str = "auto", threads: int | None = None) -> np.ndarray:
    """The centroidal momentum matrix ``A_G``: ``h_G = A_G qd``.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
    backend : {"auto", "numpy", "compiled"}
    threads : int, optional
        As in :func:`center_of_mass`.

    Returns
    -------
    ndarray, shape (..., 6, nv)
        Rows 0-2 linear momentum, rows 3-5 angular momentum about the centre of mass,
        base-frame axes [kg m/s, kg m^2/s per unit rate] (Pinocchio's ``ccrba``,
        ``data.Ag``).
    """
    kernels = compiled_kernels(backend)
    if kernels is not None:
        return _compiled(robot, kernels, q, 6, threads)[1]
    return _columns(robot, q, backend, lambda tree, k: _momentum(tree, k, _com(tree, k, "com_positions", "positions")))
