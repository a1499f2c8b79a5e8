"""What legged and humanoid users reach for: the whole robot's centre of mass, its
Jacobian, and the centroidal momentum matrix.

All three are sums over the links (and the payload, a point at the tip of link n) of the
link quantities :func:`cbkit.forward_kinematics` gives. Two paths, held equal to 1e-12
and to Pinocchio's ``centerOfMass``, ``jacobianCenterOfMass`` and ``ccrba`` in the tests:

* compiled (``backend="auto"`` with numba, or ``"compiled"``): one compiled pass a
  state (:mod:`cbkit._body_kernels`): its frames, then each subtree's mass, first moment
  and inertia about the centre of mass, multiplied by each velocity's motion subspace;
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


_BODY: dict = {}  # robot -> what the compiled kernels take, kept while the robot lives


def _body_build(robot: Robot):
    from ._body_kernels import body_arrays, body_batch, body_one

    total = _masses(robot)[1]  # refuses a massless robot before anything compiles
    coupling = (robot.coupling, robot.velocity_coupling) if robot.coupled else (None, None)
    ints, L = body_arrays(chain_arrays(robot.uncoupled), robot.nq, robot.nv, float(robot.payload), total, *coupling)
    # the kernels kept too (an import statement a call costs ~1 us); com: the scratch of
    # the quantities that do not return it (written, never read)
    return body_one(), body_batch, ints, L, robot.nv, np.empty(3)


_EMPTY = np.empty((0, 0))  # the columns' array of the centre of mass alone (unread)


def _lean(robot: Robot, q, rows: int):
    """The lean single state (``backend="auto"``, a 1-D ndarray q, no ``threads``): the
    centre of mass (rows 0) or the columns (rows 3, 6) by one call of
    :func:`cbkit._body_kernels.body_one`, which checks q (length, finite, a free root's
    quaternion within the kernels' lean rule); None for anything it does not take (the
    checked path converts it or names what is wrong)."""
    hit = _BODY.get(id(robot))
    if hit is None or hit[0]() is not robot:
        if compiled_kernels("auto") is None:
            return None
        _kept(_BODY, robot, _body_build)
        hit = _BODY[id(robot)]
    one, _, ints, L, nv, scratch = hit[1]
    if rows:
        out = np.empty((rows, nv))
        com = scratch
    else:
        out, com = _EMPTY, np.empty(3)
    try:
        if one(ints, L, rows, q, com, out):
            return out if rows else com
    except TypeError:  # not a float64 C vector
        pass
    return None


def _compiled(robot: Robot, kernels, q, rows: int, threads=None):
    """Compiled centre of mass (..., 3) and, with ``rows`` 3 or 6, the centre of mass'
    Jacobian or the centroidal momentum matrix (..., rows, nv) of states the checked path
    takes: one compiled pass a state (:mod:`cbkit._body_kernels`), on ``threads``."""
    _, batch_kernel, ints, L, nv, _ = _kept(_BODY, robot, _body_build)
    q = joint_state(robot, q)[0]
    batch = q.shape[:-1]
    Q = np.ascontiguousarray(q.reshape(-1, q.shape[-1]))
    N = Q.shape[0]
    com = np.empty((N, 3))
    A = np.empty((N, rows, nv))
    batch_kernel(ints, L, rows, Q, com, A, kernels.thread_count(threads))
    return com.reshape(batch + (3,)), A.reshape(batch + (rows, nv))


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
    if ((backend == "auto" or backend == "compiled") and qd is None and qdd is None and type(q) is np.ndarray
            and q.ndim == 1 and threads is None):
        c = _lean(robot, q, 0)
        if c is not None:
            return c, np.zeros(3), np.zeros(3)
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
    if (backend == "auto" or backend == "compiled") and type(q) is np.ndarray and q.ndim == 1 and threads is None:
        A = _lean(robot, q, 3)
        if A is not None:
            return A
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
    if (backend == "auto" or backend == "compiled") and type(q) is np.ndarray and q.ndim == 1 and threads is None:
        A = _lean(robot, q, 6)
        if A is not None:
            return A
    kernels = compiled_kernels(backend)
    if kernels is not None:
        return _compiled(robot, kernels, q, 6, threads)[1]
    return _columns(robot, q, backend, lambda tree, k: _momentum(tree, k, _com(tree, k, "com_positions", "positions")))
