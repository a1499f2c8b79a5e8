"""Inverse dynamics: Newton-Euler joint wrenches and generalized forces (thesis ch. 3).

Two methods solve the same equations:

* ``"matrix"``: the thesis' general matrix notation (section 3.3.2, eq. 3.21-3.24). The
  6 equations of each link (force balance, moment balance about its centre of mass)
  are assembled into ``[A] x = [b]`` with ``x = [F_1, M_1, ..., F_n, M_n]`` and solved.
* ``"recursive"``: the same balances swept from the end effector to the base, O(n).

Two formulations give the per-link inertial loads in ``[b]``:

* ``"exact"``: rigid-body Newton-Euler with each link's absolute centre-of-mass
  acceleration and absolute angular velocity and acceleration, the inertia rotated into
  the base frame. This is what Pinocchio's RNEA computes.
* ``"thesis"``: the equations as the thesis writes them, a quasi-static balance with
  relative quantities. See :func:`link_loads` for every point where it departs from
  rigid-body dynamics, and ``docs/thesis-notes.md`` for the decisions taken where the
  thesis is ambiguous.

Joint wrench i is the force F_i and moment M_i (about J_i) exerted on link i by link i-1,
base-frame components (``docs/conventions.md``, "Dynamics outputs").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .errors import InputError
from .backend import compiled_kernels
from .chain import _kept, dynamics_chain, near_origin, placement_statics, workspace
from .kinematics import Kinematics, forward_kinematics
from .model import JointType, Robot
from .notation import skew
from .result import Result, field
from .state import flat_states, gravity_payload, joint_state, out_array, split_by_joint, tree_state

__all__ = ["Dynamics", "LinkLoads", "inverse_dynamics", "rnea", "assemble_matrix_system", "link_loads", "generalized_forces"]

Method = Literal["recursive", "matrix"]
Formulation = Literal["exact", "thesis"]
_METHODS = ("recursive", "matrix")
_FORMULATIONS = ("exact", "thesis")


class Dynamics(Result):
    """Joint wrenches and generalized forces for one or many states (a result: compares
    by identity).

    Unlike the other results its arrays are writable: they are made fresh by each call
    and shared with nothing in cbkit, and freezing them would cost a third of a
    one-state call (see :mod:`cbkit.result`).
    """

    _writable_arrays = True

    tau: np.ndarray = field("Generalized forces, shape (..., dof) [N m for an angle, N for h].")
    forces: np.ndarray = field("F_i on link i from link i-1 (the base for i = 1), shape (..., n, 3), base frame [N].")
    moments: np.ndarray = field("M_i on link i from link i-1, about J_i (a floating root's: about its body origin), shape "
                    "(..., n, 3), base frame [N m].")


@dataclass(frozen=True, eq=False)
class LinkLoads:
    """What each link's Newton-Euler equations need, base-frame components.

    Attributes
    ----------
    force : ndarray, shape (..., n, 3)
        m_i (a_cg - g): the force the joints must supply to link i [N].
    moment : ndarray, shape (..., n, 3)
        I alpha + omega x I omega about the centre of mass [N m].
    com : ndarray, shape (..., n, 3)
        Centre of mass [m].
    joints : ndarray, shape (..., n+1, 3)
        J_1..J_{n+1} [m].
    load_force : ndarray, shape (..., 3)
        Force link n exerts on the payload at J_{n+1} [N] (the end-effector load).
    free_origin : ndarray, shape (..., 3), or None
        A floating root's body origin [m]: its joint wrench is taken about it (its
        joint's frame is the world's, whose origin may lie far away).
    """

    force: np.ndarray
    moment: np.ndarray
    com: np.ndarray
    joints: np.ndarray
    load_force: np.ndarray
    free_origin: np.ndarray | None = None

    def reference(self, i: int, parents: tuple[int, ...]) -> np.ndarray:
        """The point link i's joint moment is taken about, (..., 3) [m]: J_i, or the body
        origin of a floating root."""
        if i == 0 and self.free_origin is not None:
            return self.free_origin
        return self.joints[..., parents[i] + 1, :]


def _check_choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise InputError(f"unknown {name} {value!r}; choose one of {', '.join(allowed)}")


def _relative_rates(robot: Robot, k: Kinematics, qd: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The thesis' link angular velocity and acceleration: the link's own joint rates only.

    R: theta' z_i (eq. 3.15-3.16); P: zero (eq. 3.17-3.18); S: theta' z_i + phi' y_b,
    with y_b the body y axis about which phi turns (eq. 3.19-3.20); U: theta' z_i +
    alpha' x_b, with x_b the body x axis about which alpha turns.
    """
    omega = np.zeros(k.com_positions.shape)
    alpha = np.zeros(k.com_positions.shape)
    for i, (joint, xd, xdd) in enumerate(zip(robot.joints, split_by_joint(robot, qd), split_by_joint(robot, qdd))):
        if joint.type in (JointType.P, JointType.F):
            continue
        z = k.frames[..., robot.parents[i] + 1, :3, 2]
        omega[..., i, :] = z * xd[..., :1]
        alpha[..., i, :] = z * xdd[..., :1]
        if joint.type in (JointType.S, JointType.U):
            y = k.link_frames[..., i, :3, 1 if joint.type is JointType.S else 0]
            omega[..., i, :] += y * xd[..., 1:2]
            alpha[..., i, :] += y * xdd[..., 1:2]
            if joint.type is JointType.U:  # x_b turns with theta: d/dt (theta' z) x x_b
                alpha[..., i, :] += np.cross(z * xd[..., :1], y) * xd[..., 1:2]
    return omega, alpha


def link_loads(
    robot: Robot,
    k: Kinematics,
    qd: np.ndarray,
    qdd: np.ndarray,
    *,
    formulation: Formulation = "exact",
    gravity: float | None = None,
    payload: float | None = None,
) -> LinkLoads:
    """Per-link inertial and gravity loads: the right-hand side of the link equations.

    ``"exact"``: absolute centre-of-mass acceleration and absolute angular velocity and
    acceleration of each link (from the derivative matrices); the payload's absolute
    acceleration.

    ``"thesis"`` departs from rigid-body dynamics in three places:

    1. the centre of mass is at ``J_i + mu (J_{i+1} - J_i)`` in the current pose (eq.
       3.9; for a P link it slides with h, where the exact formulation fixes it at the
       reference h), and its acceleration is taken relative to joint i,
       ``a_icg = mu (A_{i+1} - A_i)`` (eq. 3.10, 3.13); a link given by ``com`` keeps
       its body-fixed point and uses its acceleration relative to J_i, ``a_cg - A_i``;
    2. each link's angular velocity and acceleration are its own joint's rates only
       (eq. 3.15-3.20), dropping the motion of the links before it and the
       gyroscopic cross term of an S joint;
    3. the payload is the end-effector load of link n with its acceleration relative to
       J_n, ``A_{n+1} - A_n`` (as a point with mu = 1 on link n).

    Gravity enters both alike (eq. 3.21). Euler's equation is eq. 3.12 with the inertia
    tensor of eq. 3.14 (products of inertia), rotated into the base frame.

    Parameters
    ----------
    robot : Robot
    k : Kinematics
        ``forward_kinematics(robot, q, qd, qdd)``.
    qd, qdd : ndarray, shape (..., dof)
        Joint rates [rad/s or m/s] and accelerations [rad/s^2 or m/s^2].
    formulation : {"exact", "thesis"}
    gravity : float, optional
        Magnitude along -Z [m/s^2]; the robot's when None.
    payload : float, optional
        [kg]; the robot's when None.
    """
    _check_choice("formulation", formulation, _FORMULATIONS)
    if formulation == "thesis" and robot.floating:
        raise InputError(f"{robot.name}: the thesis formulation (relative accelerations and own-joint rates, "
                         "eq. 3.10-3.20) has no free joint: it describes robots on a fixed base")
    g, mp = gravity_payload(robot, gravity, payload)
    g_vec = np.array([0.0, 0.0, -g])
    mass = np.array([l.mass for l in robot.links])
    J, A = k.positions, k.accelerations
    origin = np.array(robot.parents) + 1  # index of each joint's frame: J_i = J[..., origin[i]]
    com = k.com_positions
    if formulation == "exact":
        a_cg, omega, alpha = k.com_accelerations, k.angular_velocities, k.angular_accelerations
        a_load = A[..., -1, :]
    else:
        a_cg = k.com_accelerations - A[..., origin, :]
        mu_links = [i for i, l in enumerate(robot.links) if l.com is None]
        mu = np.array([robot.links[i].mu for i in mu_links])[:, None]
        a_cg[..., mu_links, :] = mu * (A[..., 1:, :] - A[..., origin, :])[..., mu_links, :]
        # eq. 3.9: the centre of mass at mu (R_{i+1} - R_i) from J_i in the current pose. For
        # R and S links that is the point fixed in the body; for a P link it moves along
        # the link as h changes, which eq. 3.10 differentiates into mu (A_{i+1} - A_i).
        com = com.copy()
        com[..., mu_links, :] = (J[..., origin, :][..., mu_links, :]
                                 + mu * (J[..., 1:, :] - J[..., origin, :])[..., mu_links, :])
        omega, alpha = _relative_rates(robot, k, qd, qdd)
        a_load = A[..., -1, :] - A[..., origin[-1], :]
    R = k.link_frames[..., :3, :3]
    I_body = np.array([l.inertia_matrix for l in robot.links])
    I_world = R @ I_body @ np.swapaxes(R, -1, -2)
    Iw = np.einsum("...ij,...j->...i", I_world, omega)
    moment = np.einsum("...ij,...j->...i", I_world, alpha) + np.cross(omega, Iw)
    return LinkLoads(
        force=mass[:, None] * (a_cg - g_vec),
        moment=moment,
        com=com,
        joints=J,
        load_force=mp * (a_load - g_vec),
        free_origin=k.link_frames[..., 0, :3, 3] if robot.floating else None,
    )


def _assemble(loads: LinkLoads, parents: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """[A] and [b] of eq. 3.24 from the link loads.

    Row block i (6 rows) is link i's balance, moments about its centre of mass c_i, with
    J_i the origin of joint i's frame (the tip of its parent link) and the sums over the
    joints c that hang from link i (c = i+1 alone in a chain, the thesis' case):
        F_i - sum_c F_c = f_i
        M_i - sum_c M_c + (J_i - c_i) x F_i - sum_c (J_c - c_i) x F_c = N_i
    The end-effector load (F_{n+1} on the payload, no moment) moves to [b].
    """
    n = loads.force.shape[-2]
    batch = loads.force.shape[:-2]
    A = np.zeros(batch + (6 * n, 6 * n))
    b = np.zeros(batch + (6 * n,))
    eye = np.eye(3)
    J, c = loads.joints, loads.com
    for i in range(n):
        r, s = 6 * i, 6 * i + 3
        A[..., r:r + 3, r:r + 3] = eye
        A[..., s:s + 3, r:r + 3] = skew(loads.reference(i, parents) - c[..., i, :])
        A[..., s:s + 3, s:s + 3] = eye
        for ch in (k for k in range(i + 1, n) if parents[k] == i):
            rc, sc = 6 * ch, 6 * ch + 3
            A[..., r:r + 3, rc:rc + 3] = -eye
            A[..., s:s + 3, rc:rc + 3] = -skew(J[..., i + 1, :] - c[..., i, :])
            A[..., s:s + 3, sc:sc + 3] = -eye
        b[..., r:r + 3] = loads.force[..., i, :]
        b[..., s:s + 3] = loads.moment[..., i, :]
    # end-effector load terms (the thesis' F_L, M_L): the payload hangs on link n at J_{n+1}
    b[..., 6 * n - 6:6 * n - 3] += loads.load_force
    b[..., 6 * n - 3:] += np.cross(J[..., n, :] - c[..., n - 1, :], loads.load_force)
    return A, b


def _recursive(loads: LinkLoads, parents: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Backward sweep from the leaves and the payload to the base: F_i, M_i about J_i.

    The wrench on link i from the joints below it (and the payload on link n) acts at its
    tip, J_{i+1}, the origin of every joint that hangs from it; children come after their
    parents, so one pass from the last link gathers every subtree."""
    n = loads.force.shape[-2]
    J, c = loads.joints, loads.com
    forces = np.zeros(loads.force.shape)
    moments = np.zeros(loads.force.shape)
    F_next = np.zeros(loads.force.shape)  # sums of the child wrenches at each link's tip
    M_next = np.zeros(loads.force.shape)
    F_next[..., n - 1, :] = loads.load_force
    for i in range(n - 1, -1, -1):
        o = parents[i] + 1
        Ji = loads.reference(i, parents)
        f = loads.force[..., i, :]
        F = F_next[..., i, :] + f
        M = (
            M_next[..., i, :]
            + np.cross(J[..., i + 1, :] - Ji, F_next[..., i, :])
            + np.cross(c[..., i, :] - Ji, f)
            + loads.moment[..., i, :]
        )
        forces[..., i, :], moments[..., i, :] = F, M
        if o > 0:
            F_next[..., o - 1, :] += F
            M_next[..., o - 1, :] += M
    return forces, moments


#: memory one batch of the matrix method's [A] may take; larger batches run in chunks
_MATRIX_BYTES = 256 * 2**20


def _matrix_method(loads: LinkLoads, parents: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Solve ``[A] x = [b]`` state by state, in chunks of states whose (6n x 6n) matrices
    fit in :data:`_MATRIX_BYTES` (a 200-joint chain's 1e3 states would ask for 10 GiB)."""
    n = len(parents)
    batch = loads.force.shape[:-2]
    fields = [loads.force, loads.moment, loads.com, loads.joints, loads.load_force]
    if loads.free_origin is not None:
        fields.append(loads.free_origin)
    flat = LinkLoads(*(a.reshape((-1,) + a.shape[len(batch):]) for a in fields))
    N = flat.force.shape[0]
    chunk = max(1, _MATRIX_BYTES // (8 * (6 * n) ** 2))
    x = np.empty((N, n, 2, 3))
    for start in range(0, N, chunk):
        part = LinkLoads(*(a[start:start + chunk] for a in (flat.force, flat.moment, flat.com, flat.joints,
                                                             flat.load_force)),
                         free_origin=None if flat.free_origin is None else flat.free_origin[start:start + chunk])
        A, b = _assemble(part, parents)
        # LU solve, not A^-1 b: one factorisation instead of an inverse and a product,
        # and backward-stable where forming the inverse would amplify rounding.
        x[start:start + chunk] = np.linalg.solve(A, b[..., None])[..., 0].reshape(-1, n, 2, 3)
    x = x.reshape(batch + (n, 2, 3))
    return x[..., 0, :], x[..., 1, :]


def generalized_forces(robot: Robot, k: Kinematics, forces: np.ndarray, moments: np.ndarray) -> np.ndarray:
    """tau from the joint wrenches by virtual work (``docs/conventions.md``, "Dynamics outputs").

    R: M_i . z_i; P: F_i . z_i; S: theta: M_i . z_i, phi: (M_i - M_{i+1}) . y_b, since phi
    turns link i alone about its body y axis through J_i while the links after it only
    translate (frame i+1 keeps its orientation, eq. 2.10); in a tree M_{i+1} is the sum
    of the moments of the joints that hang from link i; U: theta: M_i . z_i, alpha: the
    moment about the body origin C_i = J_i + h z_i, where the two axes cross, on the body
    x axis, (M_i - (C_i - J_i) x F_i) . x_b. A fixed link has no variable.
    z_i is the z axis of joint i's frame (its parent's tip frame).

    Parameters
    ----------
    robot : Robot
    k : Kinematics
    forces, moments : ndarray, shape (..., n, 3)
        Joint wrenches, base frame [N, N m about J_i].

    Returns
    -------
    ndarray, shape (..., dof)
    """
    tau = np.zeros(forces.shape[:-2] + (robot.nv,))
    for i, (joint, off) in enumerate(zip(robot.joints, robot.velocity_offsets)):
        z = k.frames[..., robot.parents[i] + 1, :3, 2]
        if joint.type is JointType.F:
            continue
        if joint.type is JointType.X:  # force and moment about the root's origin, in its frame
            Rt = np.swapaxes(k.link_frames[..., i, :3, :3], -1, -2)
            F, M = forces[..., i, :], moments[..., i, :]
            tau[..., off:off + 3] = np.einsum("...ij,...j->...i", Rt, F)
            tau[..., off + 3:off + 6] = np.einsum("...ij,...j->...i", Rt, M)
            continue
        if joint.type is JointType.P:
            tau[..., off] = np.sum(forces[..., i, :] * z, -1)
            continue
        tau[..., off] = np.sum(moments[..., i, :] * z, -1)
        if joint.type is JointType.U:  # alpha turns about the body x axis through the body origin J_i + h z_i
            d = k.link_frames[..., i, :3, 3] - k.frames[..., robot.parents[i] + 1, :3, 3]
            about = moments[..., i, :] - np.cross(d, forces[..., i, :])
            tau[..., off + 1] = np.sum(about * k.link_frames[..., i, :3, 0], -1)
        if joint.type is JointType.S:
            after = sum((moments[..., c, :] for c in robot.children[i]), np.zeros(moments.shape[:-2] + (3,)))
            tau[..., off + 1] = np.sum((moments[..., i, :] - after) * k.link_frames[..., i, :3, 1], -1)
    return tau


def assemble_matrix_system(
    robot: Robot,
    q,
    qd,
    qdd,
    *,
    formulation: Formulation = "exact",
    gravity: float | None = None,
    payload: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The thesis' matrix system ``[A] x = [b]`` (eq. 3.21-3.24) for inspection.

    Parameters
    ----------
    robot : Robot
    q, qd, qdd : array_like, shapes (..., nq), (..., dof), (..., dof)
        Joint values [rad or m], rates [/s] and accelerations [/s^2].
    formulation : {"exact", "thesis"}
    gravity, payload : float, optional
        Overrides of the robot's gravity [m/s^2] and payload [kg].

    Returns
    -------
    A : ndarray, shape (..., 6n, 6n)
        Displacement-coefficient matrix; row block i is link i's force balance and
        moment balance about its centre of mass.
    b : ndarray, shape (..., 6n)
        Newton-Euler loads with the end-effector load terms. ``x = solve(A, b)`` is
        ``[F_1, M_1, ..., F_n, M_n]`` [N, N m about J_i], base frame.
    """
    q, qd, qdd = joint_state(robot, q, qd, qdd)
    k = forward_kinematics(robot, q, qd, qdd)
    return _assemble(link_loads(robot, k, qd, qdd, formulation=formulation, gravity=gravity, payload=payload),
                     robot.parents)


def inverse_dynamics(
    robot: Robot,
    q,
    qd,
    qdd,
    *,
    method: Method = "recursive",
    formulation: Formulation = "exact",
    gravity: float | None = None,
    payload: float | None = None,
    backend: str = "auto",
    external=None,
    threads: int | None = None,
    out=None,
) -> Dynamics:
    """Joint forces and moments and generalized forces for given motion.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
        Joint values [rad or m].
    qd : array_like, shape (..., dof)
        Joint rates [rad/s or m/s].
    qdd : array_like, shape (..., dof)
        Joint accelerations [rad/s^2 or m/s^2].
    method : {"recursive", "matrix"}
        Backward O(n) sweep, or the thesis' ``[A] x = [b]`` solved by LU.
    formulation : {"exact", "thesis"}
        Rigid-body dynamics, or the thesis' quasi-static equations (see
        :func:`link_loads`).
    gravity : float, optional
        Magnitude of gravity along -Z [m/s^2]; the robot's when None.
    payload : float, optional
        Point mass at the end effector [kg]; the robot's when None.
    backend : {"auto", "numpy", "compiled"}
        For the exact recursive case: the numba kernel (``"auto"`` when numba is
        installed) or the numpy reference; every other case runs in numpy.
    external : mapping, optional
        External wrenches on the robot (Pinocchio's ``fext``): frame (a named frame,
        link name or C-B frame number) -> array (..., 6), the force [N] then the moment
        [N m] about the frame's origin, base-frame axes, acting on the link that carries
        the frame. They enter each link's balance (its loads less the external wrench),
        so tau and the joint wrenches are those that, with them, produce the motion.
        Computed in numpy.
    threads : int, optional
        Threads of the compiled batch (1 to numba's ``NUMBA_NUM_THREADS``); None: the
        environment variable ``CBKIT_THREADS`` when set, else all. The results do not
        depend on it.
    out : Dynamics or (tau, forces, moments), optional
        The caller's arrays to write the result into (a previous result, or float64
        C-contiguous arrays of shapes (..., dof), (..., n, 3), (..., n, 3)); the returned
        Dynamics holds them. A loop over batches of one shape then writes into the same
        memory each call. Checked: a wrong shape or dtype is an ``InputError`` naming it.

    Returns
    -------
    Dynamics
        ``tau`` (..., dof), ``forces`` and ``moments`` (..., n, 3), base frame.

    Notes
    -----
    One state given as float64 arrays of shape (dof,) takes a lean path: one compiled
    call that checks the values are finite and writes the result, nothing else
    allocated (``benchmarks/bench.py`` measures it against ``pinocchio.rnea``).
    """
    if (type(q) is np.ndarray and q.ndim == 1 and method == "recursive" and formulation == "exact"
            and gravity is None and payload is None and out is None and not external
            and (backend == "auto" or backend == "compiled")):
        d = _one_state(robot, q, qd, qdd)
        if d is not None:
            return d
    outs = _dynamics_out(out)
    if robot.coupled:  # the tree's coordinates, then tau projected: tau = G^T tau_x
        d = inverse_dynamics(*tree_state(robot, q, qd, qdd), method=method, formulation=formulation, gravity=gravity,
                             payload=payload, backend=backend, external=external, threads=threads)
        return _into(outs, (d.tau @ robot.velocity_coupling, d.forces, d.moments), (q, qd, qdd))
    if method == "recursive" and formulation == "exact" and not external:
        return _placed(robot, _recursive_exact(robot, q, qd, qdd, gravity, payload, backend, True, threads, outs))
    _check_choice("method", method, _METHODS)
    _check_choice("formulation", formulation, _FORMULATIONS)
    q, qd, qdd = joint_state(robot, q, qd, qdd)
    k = forward_kinematics(near_origin(robot), _at_origin(robot, q), qd, qdd, backend=backend)
    loads = link_loads(robot, k, qd, qdd, formulation=formulation, gravity=gravity, payload=payload)
    if external:
        loads = _with_external(robot, k, loads, external)
    if method == "recursive":
        forces, moments = _recursive(loads, robot.parents)
    else:
        forces, moments = _matrix_method(loads, robot.parents)
    return _placed(robot, _into(outs, (generalized_forces(robot, k, forces, moments), forces, moments), (q, qd, qdd)))


def _placed(robot: Robot, d: Dynamics) -> Dynamics:
    """``d``, computed on :func:`cbkit.chain.near_origin`'s twin, with the moments on the
    placement links put back about their own joint centres (in place; nothing else differs:
    the joint forces, and the moments on every moving link, do not depend on where the
    placement puts the robot).

    A placement link i is fixed to the base, so its own load is the force
    ``F_i - sum_c F_c`` (c its children, whose joint centres are its tip T_i) acting at its
    centre of mass c_i, and about its joint centre J_i in the robot as placed
    ``M_i = (c_i - J_i) x (F_i - sum_c F_c) + sum_c M_c + (T_i - J_i) x sum_c F_c``, from
    its children up (:func:`cbkit.chain.placement_statics`).
    """
    fix = placement_statics(robot)
    if fix is None:
        return d
    F, M = d.forces, d.moments
    for i, com_arm, tip_arm, children in fix:
        kids = list(children)
        carried = F[..., kids, :].sum(axis=-2)
        M[..., i, :] = np.cross(com_arm, F[..., i, :] - carried) + M[..., kids, :].sum(axis=-2) + np.cross(tip_arm, carried)
    return d


def _dynamics_out(out):
    """An ``out=`` of :func:`inverse_dynamics` as three arrays (or None)."""
    if out is None:
        return None
    if isinstance(out, Dynamics):
        return out.tau, out.forces, out.moments
    if isinstance(out, (tuple, list)) and len(out) == 3:
        return tuple(out)
    raise InputError(f"out must be a Dynamics or a (tau, forces, moments) tuple of arrays, got {type(out).__name__}")


def _into(outs, values, inputs) -> Dynamics:
    """A Dynamics of ``values`` (tau, forces, moments), copied into the caller's arrays when
    ``outs`` holds them (the paths that do not write in place)."""
    if outs is None:
        return Dynamics(*values)
    names = ("out tau", "out forces", "out moments")
    for name, o, v in zip(names, outs, values):
        np.copyto(out_array(name, o, v.shape, inputs), v)
    return Dynamics(*outs)


def _at_origin(robot: Robot, q: np.ndarray) -> np.ndarray:
    """``q`` with a floating root moved to the world origin: no joint wrench and no tau
    depends on where the robot stands (gravity is uniform), and positions near the origin
    keep every digit of a robot far from it. ``q`` itself on a fixed base (whose fixed
    placement :func:`cbkit.chain.near_origin` takes off instead)."""
    if not robot.floating:
        return q
    out = np.array(q, dtype=float)
    out[..., :3] = 0.0
    return out


def _with_external(robot: Robot, k: Kinematics, loads: LinkLoads, external) -> LinkLoads:
    """The link loads less the external wrenches: for a wrench (F, M about P) on link i,
    ``f_i - F`` and, about the centre of mass c_i, ``N_i - M - (P - c_i) x F``."""
    from .kinematics import frame_pose_of, resolve_frame

    force, moment = loads.force.copy(), loads.moment.copy()
    batch = force.shape[:-2]
    for frame, wrench in external.items():
        cb, link, pose = resolve_frame(robot, frame)
        try:
            w = np.broadcast_to(np.asarray(wrench, dtype=float), batch + (6,))
        except ValueError:
            raise InputError(f"external wrench at {frame!r}: must have shape (..., 6) (force, moment), got "
                             f"{np.shape(wrench)}") from None
        if not np.isfinite(w).all():
            raise InputError(f"external wrench at {frame!r}: has a non-finite value")
        if cb is not None:  # a C-B frame: the tip of link cb - 1 (frame 1 is the base)
            link, P = cb - 1, k.frames[..., cb, :3, 3]
        else:
            P = frame_pose_of(k, (None, link, pose))[..., :3, 3] if link >= 0 else None
        if link < 0:
            continue  # on the fixed base: it moves nothing
        F, M = w[..., :3], w[..., 3:]
        force[..., link, :] -= F
        moment[..., link, :] -= M + np.cross(P - loads.com[..., link, :], F)
    return LinkLoads(force=force, moment=moment, com=loads.com, joints=loads.joints, load_force=loads.load_force,
                     free_origin=loads.free_origin)


def rnea(robot: Robot, q, qd, qdd, *, gravity: float | None = None, payload: float | None = None,
         backend: str = "auto", external=None, threads: int | None = None, out: np.ndarray | None = None) -> np.ndarray:
    """Generalized forces of exact inverse dynamics, without the joint wrenches.

    ``inverse_dynamics(robot, q, qd, qdd).tau``, computed by the same recursion with the
    wrenches left out (Pinocchio's ``rnea``).

    Parameters
    ----------
    robot : Robot
    q, qd, qdd : array_like, shapes (..., nq), (..., dof), (..., dof)
        Joint values [rad or m], rates [/s] and accelerations [/s^2].
    gravity, payload : float, optional
        Overrides of the robot's gravity along -Z [m/s^2] and payload [kg].
    backend : {"auto", "numpy", "compiled"}
    external : mapping, optional
        External wrenches, as in :func:`inverse_dynamics` (then computed in numpy).
    threads : int, optional
        As in :func:`inverse_dynamics`.
    out : ndarray, shape (..., dof), optional
        The caller's float64 C-contiguous array to write tau into; it is returned.

    Returns
    -------
    ndarray, shape (..., dof)
        [N m for an angle, N for h].
    """
    if (type(q) is np.ndarray and q.ndim == 1 and gravity is None and payload is None and out is None and not external
            and (backend == "auto" or backend == "compiled")):  # the lean path (see _one_state), inline: it is the hot one
        hit = _ONE.get(id(robot))
        found = hit[1] if hit is not None and hit[0]() is robot else _one_state_arguments(robot)
        if found is not None:
            kernels, ints, links, work, g, mp, nv = found[:7]
            tau = np.empty(nv)
            try:
                if kernels.rnea_tau_one(ints, links, work, g, mp, q, qd, qdd, tau):
                    return tau
            except TypeError:  # not float64 vectors: the checked path converts or names them
                pass
    if external or robot.coupled:
        if external:
            tau = inverse_dynamics(robot, q, qd, qdd, gravity=gravity, payload=payload, backend=backend,
                                   external=external, threads=threads).tau
        else:
            tau = rnea(*tree_state(robot, q, qd, qdd), gravity=gravity, payload=payload, backend=backend,
                       threads=threads) @ robot.velocity_coupling
        if out is None:
            return tau
        np.copyto(out_array("out", out, tau.shape, (q, qd, qdd)), tau)
        return out
    return _recursive_exact(robot, q, qd, qdd, gravity, payload, backend, False, threads, None if out is None else (out,))


_ONE: dict = {}


def _one_state_arguments(robot: Robot):
    """What the lean single-state kernels take besides the state, kept while the robot
    lives: (kernels module, ints, links, work, gravity, payload, nv, n, whether the
    placement's moments need putting back); None without the compiled backend or for a
    robot with mimic joints (its tau is projected, not the lean path's)."""
    return _kept(_ONE, robot, _one_state_build)


def _one_state_build(robot: Robot):
    kernels = compiled_kernels("auto")
    if kernels is None or robot.coupled:
        return None
    chain = dynamics_chain(robot)
    return (kernels, chain.ints, chain.links, workspace(chain), robot.gravity, robot.payload, chain.nv, chain.n,
            placement_statics(robot) is not None)


def _one_state(robot: Robot, q, qd, qdd):
    """The lean path of one state (q a float64 vector; the robot's own gravity and payload,
    no external wrench, results into new arrays): one compiled call that checks the
    lengths and finiteness itself and writes tau and the wrenches, nothing else allocated;
    None, nothing to trust written, when the state is not float64 vectors of the right
    length with finite entries (the checked path then names the problem). :func:`rnea`
    has the same path for tau alone, written inline."""
    found = _one_state_arguments(robot)
    if found is None:
        return None
    kernels, ints, links, work, g, mp, nv, n, placed = found
    tau = np.empty(nv)
    try:
        F, M = np.empty((n, 3)), np.empty((n, 3))
        if kernels.rnea_one(ints, links, work, g, mp, q, qd, qdd, tau, F, M):
            return _placed(robot, Dynamics(tau, F, M)) if placed else Dynamics(tau, F, M)
    except TypeError:  # not float64 vectors
        pass
    return None


def _recursive_exact(robot, q, qd, qdd, gravity, payload, backend, wrenches, threads=None, outs=None, checked=False):
    """Exact recursive inverse dynamics: Dynamics with ``wrenches``, else tau alone; into
    the caller's arrays ``outs`` ((tau, forces, moments), or (tau,)) when given;
    ``checked``: the states are :func:`cbkit.state.joint_state`'s already."""
    kernels = compiled_kernels(backend)
    given = (q, qd, qdd)
    if not checked:
        q, qd, qdd = joint_state(robot, q, qd, qdd)
    if kernels is None:
        k = forward_kinematics(near_origin(robot), _at_origin(robot, q), qd, qdd, backend="numpy")
        forces, moments = _recursive(link_loads(robot, k, qd, qdd, gravity=gravity, payload=payload), robot.parents)
        tau = generalized_forces(robot, k, forces, moments)
        if not wrenches:
            if outs is None:
                return tau
            np.copyto(out_array("out", outs[0], tau.shape, given), tau)
            return outs[0]
        return _into(outs, (tau, forces, moments), given)
    g, mp = gravity_payload(robot, gravity, payload)
    batch, flat = flat_states(q, qd, qdd)
    into = None
    if outs is not None:  # the caller's arrays, as (N, ...) views
        shapes = [batch + (robot.nv,), batch + (robot.n, 3), batch + (robot.n, 3)]
        names = ("out tau", "out forces", "out moments") if wrenches else ("out",)
        into = [out_array(name, o, shape, given + tuple(flat)).reshape((-1,) + shape[len(batch):])
                for name, o, shape in zip(names, outs, shapes)]
    tau, forces, moments = kernels.rnea(dynamics_chain(robot), g, mp, *flat, wrenches=wrenches, out=into, threads=threads)
    if outs is not None:  # the caller's own arrays, as given
        return Dynamics(*outs) if wrenches else outs[0]
    tau = tau.reshape(batch + (robot.nv,))
    if not wrenches:
        return tau
    return Dynamics(tau, forces.reshape(batch + forces.shape[1:]), moments.reshape(batch + moments.shape[1:]))


