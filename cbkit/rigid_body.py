"""Joint-space rigid-body dynamics: mass matrix, bias and gravity forces, forward dynamics.

Every function here is built on the exact recursive inverse dynamics
(:func:`cbkit.dynamics.inverse_dynamics`, ``formulation="exact"``), which the validation
suite holds equal to the reference engines. The equation of motion in the robot's
generalized coordinates (an S joint contributes theta and phi) is

    tau = M(q) qdd + C(q, qd) qd + g(q)

with the robot's gravity (along -Z of the base frame) and its payload (a point mass at
the end-effector point), both overridable as in ``inverse_dynamics``.
"""

from __future__ import annotations

import numpy as np

from .backend import compiled_kernels
from .chain import _kept, dynamics_chain
from .dynamics import _recursive_exact, rnea
from .errors import InputError
from .kinematics import _jacobian, _kinematics, _outputs, forward_kinematics, frame_acceleration, frame_pose, \
    frame_pose_of, jacobian, jacobian_dot_qd, resolve_frame
from .model import Robot
from .result import Result, field
from .state import flat_states, gravity_payload, joint_state, out_array, tree_state, unit_batch, velocity_like

__all__ = ["mass_matrix", "bias_forces", "gravity_torques", "forward_dynamics", "kinetic_energy", "potential_energy",
           "all_terms", "Terms"]


def _id(robot: Robot, q, qd, qdd, gravity, payload, backend="auto", threads=None) -> np.ndarray:
    return rnea(robot, q, qd, qdd, gravity=gravity, payload=payload, backend=backend, threads=threads)


def mass_matrix(robot: Robot, q, *, payload: float | None = None, backend: str = "auto", threads: int | None = None,
                out: np.ndarray | None = None) -> np.ndarray:
    """The joint-space mass matrix M(q).

    Two algorithms, held equal to 1e-12 by the tests:

    * compiled (``backend="auto"`` with numba, or ``"compiled"``): a composite-rigid-body
      algorithm (CRBA) in the base frame, O(n^2) per state, with the C-B S joint's phi
      handled as what it is, a rotation of link i alone about its body y axis that only
      translates the links after it (eq. 2.10; ``cbkit._kernels._mass_matrix``); mimic
      joints' ``x = G q + b`` and ``G^T M_x G`` in the same compiled call, and one state
      one call (:func:`cbkit._body_kernels.mass_range`);
    * numpy (``backend="numpy"``): column j is the inverse dynamics of a unit
      acceleration of variable j with zero rates and no gravity, ``M[:, j] = ID(q, 0,
      e_j)``, symmetrized (``(M + M^T) / 2``, which removes rounding only).

    The kinetic energy of the links, ``qd . M qd / 2 = kinetic_energy(q, qd)``, checks
    both independently (tests), and the validation suite holds M equal to the engines'.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
        Joint values [rad or m].
    payload : float, optional
        Point mass at the end effector [kg]; the robot's when None.
    backend : {"auto", "numpy", "compiled"}
    threads : int, optional
        Threads of the compiled batch, as in :func:`cbkit.inverse_dynamics`.
    out : ndarray, shape (..., dof, dof), optional
        The caller's float64 C-contiguous array to write M into; it is returned.

    Returns
    -------
    ndarray, shape (..., dof, dof)
        Symmetric positive definite (for a robot whose links have mass) [kg m^2, kg m, kg].
    """
    if (type(q) is np.ndarray and q.ndim == 1 and payload is None and out is None and threads is None
            and (backend == "auto" or backend == "compiled")):  # the lean single state
        M = _one_mass_matrix(robot, q)
        if M is not None:
            return M
    if (payload is None or payload == robot.payload) and compiled_kernels(backend) is not None:
        return _body_mass_matrix(robot, q, threads, out)
    if robot.coupled:  # M = G^T M_x G
        G = robot.velocity_coupling
        tree, x, _, _ = tree_state(robot, q)
        return _copied(G.T @ mass_matrix(tree, x, payload=payload, backend=backend, threads=threads) @ G, out, q)
    given = q
    q, _, _ = joint_state(robot, q)
    return _mass_matrix(robot, q, gravity_payload(robot, None, payload)[1], backend, threads, out, given)


_ONE: dict = {}  # robot -> what the compiled mass matrix takes, kept while the robot lives


def _one_mass_matrix_build(robot: Robot):
    """What the compiled mass matrix takes (:func:`cbkit._body_kernels.mass_range`): the
    chain the dynamics are computed on (:func:`cbkit.chain.dynamics_chain`; a mimic
    robot's tree, its maps in the kernel), or None without numba."""
    if compiled_kernels("auto") is None:
        return None
    from ._body_kernels import mass_batch, mass_coupling, mass_one

    chain = dynamics_chain(robot.uncoupled)
    coupling = (robot.coupling, robot.velocity_coupling) if robot.coupled else (None, None)
    return (mass_one(), mass_batch, chain.ints, chain.links, float(robot.payload),
            mass_coupling(robot.nq, robot.nv, chain.dof, *coupling), robot.nv)


def _one_mass_matrix(robot: Robot, q: np.ndarray):
    """M of one state by one compiled call (:func:`cbkit._body_kernels.mass_one`: the batch's
    kernel on the state, the batch's numbers bit for bit), which checks q as the checked
    path does (float64 of length nq, finite; a free root's quaternion within the lean
    rule of ``cbkit._kernels._lean_q``); None where this path does not take the state (the
    checked path accepts or names it)."""
    hit = _ONE.get(id(robot))
    if hit is None or hit[0]() is not robot:
        _kept(_ONE, robot, _one_mass_matrix_build)
        hit = _ONE[id(robot)]
    if hit[1] is None:
        return None
    one, _, ints, links, mp, C, nv = hit[1]
    M = np.empty((nv, nv))
    try:
        if one(ints, links, mp, C, q, M):
            return M
    except TypeError:  # not a float64 C vector
        pass
    return None


def _body_mass_matrix(robot: Robot, q, threads, out) -> np.ndarray:
    """M of the states the checked path takes by :func:`cbkit._body_kernels.mass_range`
    (mimic joints mapped in it), into ``out`` when given."""
    _, batch_kernel, ints, links, mp, C, nv = _kept(_ONE, robot, _one_mass_matrix_build)
    given = q
    q, _, _ = joint_state(robot, q)
    batch, (Q,) = flat_states(q)
    N = Q.shape[0]
    M = (np.empty((N, nv, nv)) if out is None else
         out_array("out", out, batch + (nv, nv), (given, Q)).reshape(N, nv, nv))
    batch_kernel(ints, links, mp, C, Q, M, compiled_kernels("auto").thread_count(threads))
    return out if out is not None else M.reshape(batch + (nv, nv))


def _mass_matrix(robot: Robot, q: np.ndarray, mp: float, backend: str, threads: int | None = None, out=None,
                 given=None) -> np.ndarray:
    """:func:`mass_matrix` of checked values ``q`` and payload ``mp`` [kg], no mimic;
    ``given``: the caller's q (for out=)."""
    given = q if given is None else given
    dof = robot.dof
    kernels = compiled_kernels(backend)
    if kernels is not None:
        batch, (Q,) = flat_states(q)
        into = None if out is None else out_array("out", out, batch + (dof, dof), (given, Q)).reshape(-1, dof, dof)
        M = kernels.mass_matrix(dynamics_chain(robot), mp, Q, out=into, threads=threads)
        return out if out is not None else M.reshape(batch + (dof, dof))
    batch = q.shape[:-1]
    Q, E = unit_batch(q, robot.nv)
    cols = _id(robot, Q, np.zeros_like(E), E, 0.0, mp, "numpy").reshape(-1, dof, dof)  # [state, column j, row i]
    M = np.swapaxes(cols, -1, -2)
    M = 0.5 * (M + np.swapaxes(M, -1, -2))
    return _copied(M.reshape(batch + (dof, dof)), out, given)


def _copied(value: np.ndarray, out, *inputs) -> np.ndarray:
    """``value``, or copied into the caller's ``out`` (checked) and that returned: the
    paths that do not write in place."""
    if out is None:
        return value
    np.copyto(out_array("out", out, value.shape, inputs), value)
    return out


def gravity_torques(robot: Robot, q, *, gravity: float | None = None, payload: float | None = None,
                    backend: str = "auto", threads: int | None = None) -> np.ndarray:
    """Generalized gravity forces g(q): the torques that hold the robot still at ``q``.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
        Joint values [rad or m].
    gravity : float, optional
        Magnitude along -Z of the base frame [m/s^2]; the robot's when None.
    payload : float, optional
        [kg]; the robot's when None.
    backend : {"auto", "numpy", "compiled"}
        As in :func:`cbkit.inverse_dynamics`.
    threads : int, optional
        Threads of the compiled batch, as in :func:`cbkit.inverse_dynamics`.

    Returns
    -------
    ndarray, shape (..., dof)
        [N m for angles, N for h]; ``inverse_dynamics(q, 0, 0).tau``.
    """
    q, qd, qdd = joint_state(robot, q)
    return _id(robot, q, qd, qdd, gravity, payload, backend, threads)


def bias_forces(robot: Robot, q, qd, *, gravity: float | None = None, payload: float | None = None,
                backend: str = "auto", threads: int | None = None) -> np.ndarray:
    """Bias forces ``C(q, qd) qd + g(q)`` (Pinocchio's ``nonLinearEffects``).

    Parameters
    ----------
    robot : Robot
    q, qd : array_like, shapes (..., nq) and (..., dof)
        Joint values [rad or m] and rates [rad/s or m/s].
    gravity, payload : float, optional
        As in :func:`gravity_torques`.
    backend : {"auto", "numpy", "compiled"}
        As in :func:`cbkit.inverse_dynamics`.
    threads : int, optional
        Threads of the compiled batch, as in :func:`cbkit.inverse_dynamics`.

    Returns
    -------
    ndarray, shape (..., dof)
        ``inverse_dynamics(q, qd, 0).tau`` [N m or N]: Coriolis, centrifugal and gravity
        terms; subtract :func:`gravity_torques` for ``C(q, qd) qd`` alone.
    """
    q, qd, qdd = joint_state(robot, q, qd)
    return _id(robot, q, qd, qdd, gravity, payload, backend, threads)


def forward_dynamics(robot: Robot, q, qd, tau, *, gravity: float | None = None, payload: float | None = None,
                     backend: str = "auto", algorithm: str = "auto", threads: int | None = None,
                     out: np.ndarray | None = None) -> np.ndarray:
    """Joint accelerations under applied generalized forces: ``qdd = M^-1 (tau - b)``.

    Compiled, on trees of R, P, S and fixed joints on a fixed or free root (``algorithm=
    "auto"`` or ``"aba"``): the articulated-body algorithm, O(n) a state
    (``cbkit._kernels._aba_range``; derivation, the C-B S joint's included, in
    ``docs/analysis.md``). With a mimic joint, or ``algorithm="crba"``: as follows.

    Compiled: one pass along the chain per state gives the bias forces b (the exact
    recursion at ``qdd = 0``) and the mass matrix (CRBA, see :func:`mass_matrix`), then
    a Cholesky solve, M being symmetric positive definite. numpy: :func:`mass_matrix`
    and :func:`bias_forces`, then a batched LU solve. The tests hold the two equal and
    check ``inverse_dynamics(q, qd, forward_dynamics(q, qd, tau)).tau == tau``.

    Parameters
    ----------
    robot : Robot
    q, qd : array_like, shapes (..., nq) and (..., dof)
        Joint values [rad or m] and rates [rad/s or m/s].
    tau : array_like, shape (..., dof)
        Applied generalized forces [N m or N].
    gravity, payload : float, optional
        As in :func:`gravity_torques`.
    backend : {"auto", "numpy", "compiled"}
    algorithm : {"auto", "aba", "crba"}
        Compiled path: the articulated-body algorithm where it applies (``"auto"``), or
        the composite-rigid-body mass matrix and a Cholesky solve.
    threads : int, optional
        Threads of the compiled batch, as in :func:`cbkit.inverse_dynamics`.
    out : ndarray, shape (..., dof), optional
        The caller's float64 C-contiguous array to write qdd into; it is returned.

    Returns
    -------
    ndarray, shape (..., dof)
        [rad/s^2 or m/s^2].

    Raises
    ------
    InputError
        Bad shapes or non-finite values, or a singular mass matrix (a chain whose moving
        links carry no mass or inertia about some joint axis).
    """
    given = (q, qd, tau)
    q, qd, tau = joint_state(robot, q, qd, tau)
    if algorithm not in ("auto", "aba", "crba"):
        raise InputError(f"unknown algorithm {algorithm!r}; choose one of auto, aba, crba")
    return _forward_dynamics(robot, q, qd, tau, *gravity_payload(robot, gravity, payload), backend, algorithm, threads,
                             out, given)


def _forward_dynamics(robot: Robot, q, qd, tau, g: float, mp: float, backend: str, algorithm: str,
                      threads: int | None = None, out=None, given=None) -> np.ndarray:
    """:func:`forward_dynamics` of checked states, gravity ``g`` [m/s^2] and payload ``mp``
    [kg]; ``given``: the caller's arrays (for out=)."""
    given = (q, qd, tau) if given is None else given
    singular = InputError(f"{robot.name}: the mass matrix is singular (a joint moves no mass or inertia)")
    kernels = compiled_kernels(backend)
    aba_fits = not robot.coupled
    if algorithm == "aba" and (kernels is None or not aba_fits):
        raise InputError(f"{robot.name}: the articulated-body algorithm runs compiled, on trees of R, P, S and fixed "
                         "joints on a fixed or free root (no mimic joint); use algorithm='crba'")
    if kernels is not None and not robot.coupled:
        batch, flat = flat_states(q, qd, tau)
        into = None if out is None else out_array("out", out, batch + (robot.nv,), given + tuple(flat)).reshape(
            -1, robot.nv)
    if kernels is not None and aba_fits and algorithm != "crba":
        qdd, ok = kernels.articulated_body(dynamics_chain(robot), g, mp, *flat, out=into, threads=threads)
        if not ok.all():
            # an articulated inertia at the edge of singular (a massless link's joint): those
            # states by the CRBA and Cholesky, which decide on the whole M
            bad = np.flatnonzero(~ok)
            redo, ok2 = kernels.forward_dynamics(dynamics_chain(robot), g, mp, *(np.ascontiguousarray(a[bad]) for a in flat))
            if algorithm == "aba" or not ok2.all():
                raise singular
            qdd[bad] = redo
        return out if out is not None else qdd.reshape(batch + (robot.nv,))
    if kernels is not None and not robot.coupled:
        qdd, ok = kernels.forward_dynamics(dynamics_chain(robot), g, mp, *flat, out=into, threads=threads)
        if not ok.all():
            raise singular
        return out if out is not None else qdd.reshape(batch + (robot.dof,))
    path = "numpy" if kernels is None else "auto"  # a coupled robot: M and b of the tree, projected
    M = mass_matrix(robot, q, payload=mp, backend=path, threads=threads)
    b = _id(robot, q, qd, np.zeros_like(qd), g, mp, path)
    try:
        return _copied(np.linalg.solve(M, (tau - b)[..., None])[..., 0], out, *given)
    except np.linalg.LinAlgError:
        raise singular from None


def kinetic_energy(robot: Robot, q, qd, *, payload: float | None = None, backend: str = "auto",
                   threads: int | None = None) -> np.ndarray:
    """Kinetic energy summed over the links (and the payload point).

    ``sum_i m_i |v_ci|^2 / 2 + w_i . I_i w_i / 2 + m_p |v_{n+1}|^2 / 2``, from the link
    velocities of :func:`cbkit.forward_kinematics`; it equals ``qd . M(q) qd / 2``.

    Parameters
    ----------
    robot : Robot
    q, qd : array_like, shapes (..., nq) and (..., dof)
        Joint values [rad or m] and rates [rad/s or m/s].
    payload : float, optional
        [kg]; the robot's when None.
    backend : {"auto", "numpy", "compiled"}
        The link velocities' path, as in :func:`cbkit.forward_kinematics`.
    threads : int, optional
        Threads of the compiled batch, as in :func:`cbkit.forward_kinematics`.

    Returns
    -------
    ndarray, shape (...)
        [J].
    """
    q, qd, _ = joint_state(robot, q, qd)
    _, mp = gravity_payload(robot, None, payload)
    k = forward_kinematics(robot, q, qd, backend=backend, threads=threads)
    mass = np.array([l.mass for l in robot.links])
    R = k.link_frames[..., :3, :3]
    I_world = R @ np.array([l.inertia_matrix for l in robot.links]) @ np.swapaxes(R, -1, -2)
    w = k.angular_velocities
    rot = np.einsum("...ni,...nij,...nj->...", w, I_world, w)
    trans = np.einsum("n,...ni,...ni->...", mass, k.com_velocities, k.com_velocities)
    tip = mp * np.sum(k.velocities[..., -1, :] ** 2, axis=-1)
    return 0.5 * (rot + trans + tip)


def potential_energy(robot: Robot, q, *, gravity: float | None = None, payload: float | None = None,
                     backend: str = "auto", threads: int | None = None) -> np.ndarray:
    """Gravitational potential energy, zero at z = 0 of the base frame.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
        Joint values [rad or m].
    gravity, payload : float, optional
        As in :func:`gravity_torques`.
    backend : {"auto", "numpy", "compiled"}
        The link positions' path, as in :func:`cbkit.forward_kinematics`.
    threads : int, optional
        Threads of the compiled batch, as in :func:`cbkit.forward_kinematics`.

    Returns
    -------
    ndarray, shape (...)
        ``g (sum_i m_i z_ci + m_p z_{n+1})`` [J]; its gradient in q is
        :func:`gravity_torques`.
    """
    q, _, _ = joint_state(robot, q)
    g, mp = gravity_payload(robot, gravity, payload)
    k = forward_kinematics(robot, q, backend=backend, threads=threads)
    mass = np.array([l.mass for l in robot.links])
    return g * (k.com_positions[..., 2] @ mass + mp * k.positions[..., -1, 2])


class Terms(Result):
    """Every term of the equation of motion of a batch of states (:func:`all_terms`).

    ``...`` is the leading batch shape of ``q``; vectors in base-frame components.
    """

    frames = field("ndarray, shape (..., F, 4, 4): poses of the frames asked for, base frame [m]")
    tau = field("ndarray, shape (..., dof): inverse dynamics at (q, qd, qdd) [N m or N]")
    mass_matrix = field("ndarray, shape (..., dof, dof): M(q) [kg m^2, kg m, kg]")
    gravity = field("ndarray, shape (..., dof): g(q) [N m or N]")
    bias = field("ndarray, shape (..., dof): C(q, qd) qd + g(q) [N m or N]")
    jacobian = field("ndarray, shape (..., 6, dof): the Jacobian frame's origin, local-world-aligned "
                     "(linear rows first) [m/s, rad/s per unit rate]")
    jacobian_dot_qd = field("ndarray, shape (..., 6): dJ/dt qd of that frame [m/s^2, rad/s^2]")
    forward_dynamics = field("ndarray, shape (..., dof): qdd under the applied tau [rad/s^2 or m/s^2]; NaN in a "
                             "state whose mass matrix is singular")


def all_terms(robot: Robot, q, qd, qdd, tau=None, *, frames=None, frame=None, backend: str = "auto") -> Terms:
    """Every term of ``tau = M(q) qdd + C(q, qd) qd + g(q)`` for a batch of states, in one
    pass whose states are checked once (as Pinocchio's ``computeAllTerms``): what the
    validation compares with the engines.

    One forward-kinematics pass at ``(q, qd, 0)`` gives the frames' poses and ``dJ/dt qd``;
    one inverse-dynamics call on the three stacked batches ``(q, qd, qdd)``, ``(q, qd, 0)``,
    ``(q, 0, 0)`` gives tau, the bias and gravity; the mass matrix (CRBA), the Jacobian
    (the kinematics at unit rates) and forward dynamics (the articulated-body algorithm
    where it applies) each once. Each term equals the function of its name (tests).

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
        Joint values [rad or m].
    qd, qdd : array_like, shape (..., dof)
        Rates [rad/s or m/s] and accelerations [rad/s^2 or m/s^2].
    tau : array_like, shape (..., dof), optional
        The generalized forces forward dynamics is computed under [N m or N]; None: the
        inverse dynamics ``tau`` itself (then forward dynamics should return ``qdd``).
    frames : sequence of (int or str), optional
        The frames whose poses to return: C-B frame numbers 1..n+1, named frames or link
        names (as :func:`cbkit.frame_pose` takes them); None: every C-B frame 1..n+1.
    frame : int or str, optional
        The Jacobians' frame; None: n+1, the end effector.
    backend : {"auto", "numpy", "compiled"}

    Returns
    -------
    Terms
    """
    frames = list(range(1, robot.n + 2)) if frames is None else list(frames)
    if robot.coupled:  # mimic joints: the projections each function makes (docstrings of each)
        exact = rnea(robot, q, qd, qdd, backend=backend)
        applied = exact if tau is None else tau
        return Terms(np.stack([frame_pose(robot, q, f, backend=backend) for f in frames], axis=-3), exact,
                     mass_matrix(robot, q, backend=backend), gravity_torques(robot, q), bias_forces(robot, q, qd),
                     jacobian(robot, q, frame=frame, backend=backend), jacobian_dot_qd(robot, q, qd, frame=frame, backend=backend),
                     _forward_dynamics_or_nan(robot, *joint_state(robot, q, qd, applied), backend))
    q, qd, qdd = joint_state(robot, q, qd, qdd)
    applied = None if tau is None else velocity_like(robot, "tau", tau, q)
    wheres = [resolve_frame(robot, f) for f in frames]
    at = resolve_frame(robot, frame)
    k = _kinematics(robot, q, qd, np.zeros_like(qd), _outputs(None, any(w[0] is None for w in wheres + [at])), backend)
    zero = np.zeros_like(qd)
    stacked = _recursive_exact(robot, np.stack([q, q, q]), np.stack([qd, qd, zero]), np.stack([qdd, zero, zero]),
                               None, None, backend, False, checked=True)
    taus = stacked[0]
    return Terms(
        frames=np.stack([frame_pose_of(k, w) for w in wheres], axis=-3),
        tau=taus,
        mass_matrix=_mass_matrix(robot, q, robot.payload, backend),
        gravity=stacked[2],
        bias=stacked[1],
        jacobian=_jacobian(robot, q, at, "local_world_aligned", backend),
        jacobian_dot_qd=frame_acceleration(k, at),
        forward_dynamics=_forward_dynamics_or_nan(robot, q, qd, taus if applied is None else applied, backend),
    )


def _forward_dynamics_or_nan(robot: Robot, q, qd, tau, backend: str) -> np.ndarray:
    """Forward dynamics of checked states, NaN in the states whose mass matrix is singular
    (as the engines return it, so a comparison names it alike: a joint that moves no mass)."""
    g, mp = robot.gravity, robot.payload
    try:
        return _forward_dynamics(robot, q, qd, tau, g, mp, backend, "auto")
    except InputError:
        if q.ndim == 1:
            return np.full(tau.shape, np.nan)
        out = np.full(tau.shape, np.nan)
        for s in np.ndindex(q.shape[:-1]):
            try:
                out[s] = _forward_dynamics(robot, q[s], qd[s], tau[s], g, mp, backend, "auto")
            except InputError:
                pass  # singular at this state
        return out
