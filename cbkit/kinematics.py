"""Forward kinematics by the thesis' derivative matrices (eq. 2.11-2.30).

The frame of every joint is the product of the single-variable matrices before it
(eq. 2.17). Its first and second time derivatives are eq. 2.21 and 2.30: sums, over
the variables, of products in which one (or two) factors are replaced by their
derivatives. :func:`forward_kinematics` evaluates those sums by the product rule
applied factor by factor along the chain,

    H' = H V,   H'_t = H_t V + H dV xd,   H'_tt = H_tt V + 2 H_t dV xd + H (ddV xd^2 + dV xdd),

which is the same mathematics at O(n) cost. :func:`derivative_sums` keeps the literal
sums of products, O(n^3), as an oracle for the tests.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import product

import numpy as np

from .model import JointType, Robot
from .notation import VariableMatrix, after_motion, body_matrices, com_in_body, free_pose, joint_matrix, skew, variable_matrices
from .backend import compiled_kernels
from .chain import _kept, chain_arrays
from .errors import InputError
from .state import flat_states, joint_state, out_array, split_by_joint, tree_state, unit_batch

__all__ = ["Kinematics", "forward_kinematics", "derivative_sums", "vee_rate", "jacobian", "jacobian_dot_qd",
           "frame_index", "frame_pose", "resolve_frame", "frame_pose_of", "frame_motion", "frame_acceleration"]


class Kinematics:
    """Positions, velocities and accelerations of a robot in one or many states.

    All vectors have base-frame components; ``...`` is the leading batch shape of ``q``.
    The link quantities are computed in the same pass as the frames unless
    ``forward_kinematics(..., links=False)`` asked otherwise (then on first use); the
    4x4 derivative matrices are formed on first use. A result: it holds arrays and
    compares by identity. Its arrays are writable, as :class:`cbkit.dynamics.Dynamics`'
    are (fresh for each call; freezing them would cost a one-state call a third of its
    time); the quantities formed on first use are computed from ``frames`` as stored, so
    change a copy (``np.array(k.frames)``), not the result.
    """

    __slots__ = ("_frames", "_rates", "_derived", "_cache", "_buffers")

    def __init__(self, frames: np.ndarray, rates, derived: Callable[[], dict[str, np.ndarray]], buffers=None):
        self._frames = frames
        # (..., n+1, 2, 3): origin velocity and acceleration, or a function computing them
        # on first use (``outputs`` without "rates")
        self._rates = rates
        self._derived = derived
        self._cache: dict[str, np.ndarray] | None = None
        self._buffers = buffers  # the compiled pass's arrays (for out=), or None

    def _rate_data(self) -> np.ndarray:
        if callable(self._rates):
            self._rates = self._rates()
        return self._rates

    def __repr__(self) -> str:
        return f"Kinematics(frames shape {self._frames.shape})"

    def _data(self) -> dict[str, np.ndarray]:
        """The derived quantities, computed on first use."""
        if self._cache is None:
            self._cache = self._derived()
        return self._cache

    def _get(self, name: str) -> np.ndarray:
        return self._data()[name]

    @property
    def frames(self) -> np.ndarray:
        """C-B frames 1..n+1 in the base frame (frame 1 is the identity), shape
        (..., n+1, 4, 4) [m in the last column]."""
        return self._frames

    @property
    def positions(self) -> np.ndarray:
        """Joint centres J_1..J_{n+1}, shape (..., n+1, 3), base frame [m]; J_{n+1} is the
        end-effector point."""
        return self._frames[..., :3, 3]

    @property
    def velocities(self) -> np.ndarray:
        """Velocities of J_1..J_{n+1}, shape (..., n+1, 3), base frame [m/s]."""
        return self._rate_data()[..., 0, :]

    @property
    def accelerations(self) -> np.ndarray:
        """Accelerations of J_1..J_{n+1}, shape (..., n+1, 3), base frame [m/s^2]."""
        return self._rate_data()[..., 1, :]

    @property
    def frame_angular_velocities(self) -> np.ndarray:
        """Angular velocity of C-B frames 1..n+1, shape (..., n+1, 3), base frame [rad/s]."""
        return self._get("frame_angular_velocities")

    @property
    def frame_angular_accelerations(self) -> np.ndarray:
        """Angular acceleration of C-B frames 1..n+1, shape (..., n+1, 3), base frame
        [rad/s^2]."""
        return self._get("frame_angular_accelerations")

    @property
    def frames_dot(self) -> np.ndarray:
        """First time derivative of ``frames`` (eq. 2.24), shape (..., n+1, 4, 4) [/s, m/s]."""
        data = self._data()
        if "frames_dot" not in data:
            data["frames_dot"] = _homogeneous(skew(self.frame_angular_velocities) @ self._frames[..., :3, :3],
                                                     self.velocities, 0.0)
        return data["frames_dot"]

    @property
    def frames_ddot(self) -> np.ndarray:
        """Second time derivative of ``frames`` (eq. 2.30), shape (..., n+1, 4, 4)
        [/s^2, m/s^2]."""
        data = self._data()
        if "frames_ddot" not in data:
            W = skew(self.frame_angular_velocities)
            data["frames_ddot"] = _homogeneous(
                (skew(self.frame_angular_accelerations) + W @ W) @ self._frames[..., :3, :3], self.accelerations, 0.0)
        return data["frames_ddot"]

    @property
    def link_frames(self) -> np.ndarray:
        """Body frame of each link (frame i moved by joint i's own motion), shape
        (..., n, 4, 4), base frame [m in the last column]."""
        return self._get("link_frames")

    @property
    def com_positions(self) -> np.ndarray:
        """Each link's centre of mass, shape (..., n, 3), base frame [m]."""
        return self._get("com_positions")

    @property
    def com_velocities(self) -> np.ndarray:
        """Velocity of each link's centre of mass, shape (..., n, 3), base frame [m/s]."""
        return self._get("com_velocities")

    @property
    def com_accelerations(self) -> np.ndarray:
        """Acceleration of each link's centre of mass, shape (..., n, 3), base frame
        [m/s^2]."""
        return self._get("com_accelerations")

    @property
    def angular_velocities(self) -> np.ndarray:
        """Each link's absolute angular velocity, shape (..., n, 3), base frame [rad/s]."""
        return self._get("angular_velocities")

    @property
    def angular_accelerations(self) -> np.ndarray:
        """Each link's absolute angular acceleration, shape (..., n, 3), base frame
        [rad/s^2]."""
        return self._get("angular_accelerations")


def _homogeneous(R: np.ndarray, p: np.ndarray, corner: float) -> np.ndarray:
    out = np.zeros(R.shape[:-2] + (4, 4))
    out[..., :3, :3] = R
    out[..., :3, 3] = p
    out[..., 3, 3] = corner
    return out


def _advance(H, Hd, Hdd, f: VariableMatrix, xd, xdd):
    """Product rule for one more factor: returns the state of H V."""
    w = xd[..., None, None]
    HdV = H @ f.dV
    return (
        H @ f.V,
        Hd @ f.V + HdV * w,
        Hdd @ f.V + 2.0 * (Hd @ f.dV) * w + (H @ f.ddV) * (w * w) + HdV * xdd[..., None, None],
    )


def vee_rate(R, Rd, Rdd) -> tuple[np.ndarray, np.ndarray]:
    """Angular velocity and acceleration from a rotation and its time derivatives.

    ``omega = vee(Rd R^T)``; ``alpha`` is the vee of the skew part of ``Rdd R^T``
    (the derivative of ``Rd R^T``, whose other term ``Rd Rd^T`` is symmetric).

    Parameters
    ----------
    R, Rd, Rdd : ndarray, shape (..., 3, 3)

    Returns
    -------
    omega, alpha : ndarray, shape (..., 3)
        In the components of the frame ``R`` is expressed in [rad/s, rad/s^2].
    """
    W = Rd @ np.swapaxes(R, -1, -2)
    A = Rdd @ np.swapaxes(R, -1, -2)

    def vee(M):
        return 0.5 * np.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0], M[..., 1, 0] - M[..., 0, 1]], -1)

    return vee(W), vee(A)


#: what :func:`forward_kinematics` can compute in its pass (``outputs=``)
OUTPUTS = ("frames", "rates", "links")


def _outputs(outputs, links: bool) -> frozenset:
    if outputs is None:
        return frozenset(OUTPUTS if links else OUTPUTS[:2])
    if isinstance(outputs, str):
        outputs = (outputs,)
    try:
        chosen = frozenset(outputs)
    except TypeError:
        raise InputError(f"outputs must be a tuple of names among {', '.join(OUTPUTS)}, got {outputs!r}") from None
    unknown = sorted(str(o) for o in chosen if o not in OUTPUTS)
    if unknown or not chosen:
        raise InputError(f"outputs: unknown {', '.join(map(repr, unknown))}; choose among {', '.join(OUTPUTS)}"
                         if unknown else f"outputs must name at least one of {', '.join(OUTPUTS)}")
    return chosen | {"frames"}


def forward_kinematics(robot: Robot, q, qd=None, qdd=None, *, links: bool = True, outputs=None, backend: str = "auto",
                       threads: int | None = None, out=None) -> Kinematics:
    """Frames, positions, velocities and accelerations of every joint and link.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
        Joint values [rad or m], C-B order (an S joint gives theta, then phi).
    qd : array_like, shape (..., dof), optional
        Joint rates [rad/s or m/s]; zeros when None.
    qdd : array_like, shape (..., dof), optional
        Joint accelerations [rad/s^2 or m/s^2]; zeros when None.
    backend : {"auto", "numpy", "compiled"}
        ``"numpy"``: the thesis' derivative matrices (the reference path);
        ``"compiled"``: the numba kernels (same results to 1e-12, far faster);
        ``"auto"``: compiled when numba is installed.
    links : bool
        Compiled path: compute the link quantities (body frames, centres of mass, link
        angular rates) in the same pass as the frames. False when only frames and joint
        centres will be read: the link quantities are then computed on first use, by a
        second pass. The numpy path computes everything at once either way.
    outputs : sequence of {"frames", "rates", "links"}, optional
        Compiled path: what the pass computes and writes, overriding ``links``:
        ``"frames"`` the C-B frames (always written: positions are their last column),
        ``"rates"`` the joint centres' velocities and accelerations, ``"links"`` the link
        quantities (which need the rates). ``("frames",)`` writes poses only and reads
        neither qd nor qdd; whatever was left out is computed on first use, by another
        pass. None: ``("frames", "rates", "links")``, or without ``"links"`` when
        ``links=False``.
    threads : int, optional
        Threads of the compiled batch (1 to numba's ``NUMBA_NUM_THREADS``); None: the
        environment variable ``CBKIT_THREADS`` when set, else all. The results do not
        depend on it.
    out : Kinematics or ndarray, optional
        Compiled path: the caller's memory to write into, a Kinematics from an earlier
        call with the same batch shape and ``outputs``, or, for ``outputs=("frames",)``,
        a float64 C-contiguous array (..., n+1, 4, 4) for the frames; the result's arrays
        are then those. Checked: a mismatch is an ``InputError`` naming it.

    Returns
    -------
    Kinematics
        Every field carries the leading shape of ``q``; see :class:`Kinematics`.
    """
    outs = _outputs(outputs, links)
    if robot.coupled:
        return forward_kinematics(*tree_state(robot, q, qd, qdd), outputs=outs, backend=backend, threads=threads,
                                  out=out)
    given = (q, qd, qdd)
    q, qd, qdd = joint_state(robot, q, qd, qdd)
    return _kinematics(robot, q, qd, qdd, outs, backend, threads, out, given)


def _kinematics(robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, outs: frozenset, backend: str,
                threads: int | None = None, out=None, given: tuple | None = None) -> Kinematics:
    """:func:`forward_kinematics` of checked states (:func:`cbkit.state.joint_state`), no
    mimic; ``outs`` as :func:`_outputs` gives it; ``given``: the caller's arrays (for out=)."""
    kernels = compiled_kernels(backend)
    if kernels is None:
        if out is not None:
            raise InputError("out: the numpy path computes every quantity in its own arrays; out= is for the "
                             "compiled path (backend 'auto' with numba, or 'compiled')")
        return _forward_kinematics_matrices(robot, q, qd, qdd)
    return _forward_kinematics_compiled(robot, kernels, q, qd, qdd, outs, threads, out, (q, qd, qdd) if given is None
                                        else given)


def _fk_out(robot: Robot, out, batch, outs, given):
    """The six kernel arrays (H, X, Wf, Hb, Bw, C; None where not written) of an ``out=``."""
    n, N = robot.n, int(np.prod(batch, dtype=int))
    if isinstance(out, np.ndarray):
        if outs != {"frames"}:
            raise InputError("out: an array holds the frames only; give outputs=('frames',), or a Kinematics from an "
                             "earlier call with the same outputs")
        return (out_array("out", out, batch + (n + 1, 4, 4), given).reshape(N, n + 1, 4, 4),) + (None,) * 5
    if not isinstance(out, Kinematics) or out._buffers is None:
        raise InputError(f"out must be a Kinematics from an earlier compiled call (or, for outputs=('frames',), an array "
                         f"of shape {batch + (n + 1, 4, 4)}), got {type(out).__name__}")
    bufs = out._buffers
    want = ((N, n + 1, 4, 4), (N, n + 1, 2, 3) if "rates" in outs else None) + (
        ((N, n + 1, 2, 3), (N, n, 4, 4), (N, n, 2, 3), (N, n, 3, 3)) if "links" in outs else (None,) * 4)
    names = ("frames", "rates", "frame angular rates", "link frames", "link angular rates", "centres of mass")
    result = []
    for name, shape, b in zip(names, want, bufs):
        if shape is None:
            result.append(None)
            continue
        if b is None or b.shape != shape:
            raise InputError(f"out: its {name} are {'not computed' if b is None else f'of shape {b.shape}'}; this call "
                             f"writes {shape} (give a Kinematics of the same batch shape and outputs)")
        result.append(out_array(f"out ({name})", b, shape, given))
    return tuple(result)


def _forward_kinematics_compiled(robot: Robot, kernels, q, qd, qdd, outs, threads, out, given) -> Kinematics:
    batch = q.shape[:-1]
    chain = chain_arrays(robot)
    links, rates = "links" in outs, "rates" in outs or "links" in outs
    lazy = not links or not rates  # something is computed later: keep the states as they are now
    # copies, not views, when a later pass may run: it must not see a caller's later change
    # to q, qd or qdd (a rate left None is our own zeros: nothing to copy)
    Q, QD, QDD = (np.array(a.reshape(-1, a.shape[-1]), dtype=float, order="C",
                           copy=True if lazy and g is not None else None) for a, g in zip((q, qd, qdd), given))
    shaped = lambda v: v.reshape(batch + v.shape[1:])  # noqa: E731
    into = None if out is None else _fk_out(robot, out, batch, {"frames"} | ({"rates"} if rates else set())
                                            | ({"links"} if links else set()), given)

    def bodies(Wf, Hb, Bw, C) -> dict[str, np.ndarray]:
        out = {"link_frames": Hb, "com_positions": C[:, :, 0], "com_velocities": C[:, :, 1],
               "com_accelerations": C[:, :, 2], "angular_velocities": Bw[:, :, 0], "angular_accelerations": Bw[:, :, 1],
               "frame_angular_velocities": Wf[:, :, 0], "frame_angular_accelerations": Wf[:, :, 1]}
        return {key: shaped(v) for key, v in out.items()}

    def later() -> dict[str, np.ndarray]:
        return bodies(*kernels.fk_frames(chain, Q, QD, QDD, True, threads=threads)[2:])

    if links:  # one pass for frames and links
        H, X, *rest = kernels.fk_frames(chain, Q, QD, QDD, True, out=into, threads=threads)
        derived = bodies(*rest)
        return Kinematics(shaped(H), shaped(X), lambda: derived, (H, X, *rest))
    if rates:
        H, X = kernels.fk_frames(chain, Q, QD, QDD, False, out=into, threads=threads)
        return Kinematics(shaped(H), shaped(X), later, (H, X) + (None,) * 4)
    H, _ = kernels.fk_frames(chain, Q, Q, Q, False, rates=False, out=into, threads=threads)
    return Kinematics(shaped(H), lambda: shaped(kernels.fk_frames(chain, Q, QD, QDD, False, threads=threads)[1]), later,
                      (H,) + (None,) * 5)


def _forward_kinematics_matrices(robot: Robot, q, qd, qdd) -> Kinematics:
    """The reference path: derivative matrices by the product rule (module docstring)."""
    batch = q.shape[:-1]
    H = np.broadcast_to(np.eye(4), batch + (4, 4))
    Hd = np.zeros(batch + (4, 4))
    Hdd = np.zeros(batch + (4, 4))
    frames, frames_d, frames_dd = [H], [Hd], [Hdd]
    bodies, bodies_d, bodies_dd = [], [], []
    for joint, p, x, xd, xdd in zip(robot.joints, robot.parents, *(split_by_joint(robot, a) for a in (q, qd, qdd))):
        H, Hd, Hdd = frames[p + 1], frames_d[p + 1], frames_dd[p + 1]  # the parent link's tip frame
        B = (H, Hd, Hdd)
        if joint.type is JointType.X:  # a free root: its pose, and its rates given in its own frame
            H = free_pose(x)
            R = H[..., :3, :3]
            v, w = np.einsum("...ij,...j->...i", R, xd[..., :3]), np.einsum("...ij,...j->...i", R, xd[..., 3:])
            al = np.einsum("...ij,...j->...i", R, xdd[..., 3:])
            a = np.einsum("...ij,...j->...i", R, xdd[..., :3] + np.cross(xd[..., 3:], xd[..., :3]))
            W = skew(w)
            B = (H, _homogeneous(W @ R, v, 0.0), _homogeneous((skew(al) + W @ W) @ R, a, 0.0))
            T = after_motion(joint)
            bodies.append(B[0]), bodies_d.append(B[1]), bodies_dd.append(B[2])
            H, Hd, Hdd = B[0] @ T, B[1] @ T, B[2] @ T
            frames.append(H), frames_d.append(Hd), frames_dd.append(Hdd)
            continue
        for k, f in enumerate(body_matrices(joint, x)):
            B = _advance(*B, f, xd[..., k], xdd[..., k])
        bodies.append(B[0]), bodies_d.append(B[1]), bodies_dd.append(B[2])
        for k, f in enumerate(variable_matrices(joint, x)):
            H, Hd, Hdd = _advance(H, Hd, Hdd, f, xd[..., k], xdd[..., k])
        if joint.type is JointType.F:  # a constant factor
            T = joint_matrix(joint, x)
            H, Hd, Hdd = H @ T, Hd @ T, Hdd @ T
        frames.append(H), frames_d.append(Hd), frames_dd.append(Hdd)
    stack = lambda seq: np.stack(seq, axis=-3)  # noqa: E731
    B, Bd, Bdd = stack(bodies), stack(bodies_d), stack(bodies_dd)
    F, Fd, Fdd = stack(frames), stack(frames_d), stack(frames_dd)
    c = np.append(com_in_body(robot), np.ones((robot.n, 1)), axis=1)  # (n, 4)
    apply = lambda M: np.einsum("...nij,nj->...ni", M, c)[..., :3]  # noqa: E731
    omega, alpha = vee_rate(B[..., :3, :3], Bd[..., :3, :3], Bdd[..., :3, :3])
    w_frames, al_frames = vee_rate(F[..., :3, :3], Fd[..., :3, :3], Fdd[..., :3, :3])
    derived = {"frames_dot": Fd, "frames_ddot": Fdd, "link_frames": B, "com_positions": apply(B),
               "com_velocities": apply(Bd), "com_accelerations": apply(Bdd), "angular_velocities": omega,
               "angular_accelerations": alpha, "frame_angular_velocities": w_frames,
               "frame_angular_accelerations": al_frames}
    rates = np.stack([Fd[..., :3, 3], Fdd[..., :3, 3]], axis=-2)
    return Kinematics(F, rates, lambda: derived)


def frame_index(robot: Robot, frame: int | None) -> int:
    """0-based index into ``Kinematics.frames`` of C-B frame ``frame`` (1..n+1; None: n+1)."""
    if frame is None:
        return robot.n
    if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or not 1 <= frame <= robot.n + 1:
        raise InputError(f"frame must be a C-B frame number 1..{robot.n + 1} for {robot.name!r}, got {frame!r}")
    return int(frame) - 1


def resolve_frame(robot: Robot, frame) -> tuple[int | None, int, np.ndarray]:
    """Where a ``frame=`` argument points: ``(cb, link, pose)``.

    ``cb`` is the 0-based index into ``Kinematics.frames`` for a C-B frame number (1..n+1,
    None: n+1), else None; then the frame is fixed on link ``link`` (0-based; -1 the base)
    at ``pose`` (4, 4) in that link's body frame. A name is looked up among the robot's
    named frames (``Robot.frames``: an imported robot's URDF links), then its link names
    (the body frame).

    Raises
    ------
    InputError
        An unknown name (with the closest names) or a frame number out of range.
    """
    if frame is None or not isinstance(frame, str):
        return frame_index(robot, frame), -1, np.eye(4)
    for f in robot.frames:
        if f.name == frame:
            return None, f.link, f.matrix
    if frame in robot.link_names:
        return None, robot.link_names.index(frame), np.eye(4)
    import difflib

    known = [f.name for f in robot.frames] + [n for n in robot.link_names if n not in {f.name for f in robot.frames}]
    close = difflib.get_close_matches(frame, known, n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(map(repr, close))}?" if close else f" (frames: {', '.join(known[:20])})"
    raise InputError(f"{robot.name}: no frame or link named {frame!r}{hint}")


_RESOLVED: dict = {}  # robot -> {(type, frame): resolve_frame's answer}, kept while the robot lives


def _resolved(robot: Robot, frame) -> tuple[int | None, int, np.ndarray]:
    """:func:`resolve_frame`, remembered per robot and frame (keyed by the frame's type
    too: ``True`` is not frame 1); its pose read-only, shared by every call."""
    table = _kept(_RESOLVED, robot, lambda _: {})
    try:
        key = (type(frame), frame)
        hit = table.get(key)
    except TypeError:  # unhashable: not a frame, resolve_frame names it
        return resolve_frame(robot, frame)
    if hit is None:
        cb, link, pose = resolve_frame(robot, frame)
        pose = np.array(pose, dtype=float, order="C")
        pose.setflags(write=False)
        hit = table[key] = (cb, link, pose)
    return hit


_LEAN: dict = {}  # robot -> {(type, frame): what the lean single state of a frame takes}


def _lean_frame(robot: Robot, frame, jacobian: bool):
    """``(kernel, I, F, nv)`` for :func:`cbkit._frame_kernels.frame_one` at a frame of a
    robot (mimic joints: on a fixed base; the pose alone, or with ``jacobian`` its
    Jacobian too), kept per robot and frame; None where the lean path does not apply (no
    numba, mimic joints on a free root) or the frame is not hashable."""
    kept = _LEAN.get(id(robot))
    table = kept[1] if kept is not None and kept[0]() is robot else _kept(_LEAN, robot, lambda _: {})
    try:
        key = (type(frame), frame, jacobian)
        hit = table.get(key, False)
    except TypeError:
        return None
    if hit is False:
        hit = None
        if not (robot.coupled and robot.floating) and compiled_kernels("auto") is not None:
            from ._frame_kernels import frame_arrays, frame_one
            from ._ik_kernels import frame_path

            cb, link, pose = _resolved(robot, frame)
            chain = chain_arrays(robot.uncoupled)
            I, F = frame_arrays(chain, robot.nq, cb, link, pose, frame_path(chain, cb, link), jacobian,
                                robot.coupling if robot.coupled else None)
            hit = (frame_one(), I, F, robot.nv)
        table[key] = hit
    return hit


def _frame_kernel(robot: Robot, q: np.ndarray, where: tuple, jacobian: bool, threads: int | None):
    """Pose (..., 4, 4) and, with ``jacobian``, the local-world-aligned Jacobian (..., 6, nv)
    of a resolved frame at checked states of a robot (mimic joints: on a fixed base), by
    the compiled frame kernel (the IK's pose and columns; :func:`cbkit._ik_kernels.frames`)."""
    from ._ik_kernels import frames

    batch, (Q,) = flat_states(q)
    H, J = frames(chain_arrays(robot.uncoupled), where[0], where[1], where[2], Q, jacobian, threads,
                              robot.coupling if robot.coupled else None)
    return H.reshape(batch + (4, 4)), (J.reshape(batch + (6, robot.nv)) if jacobian else None)


def _point_motion(k: Kinematics, link: int, pose: np.ndarray):
    """Pose, origin velocity and acceleration, angular velocity and acceleration of a
    frame fixed on a link (or the base), base frame, from the link's centre of mass:
    ``v_P = v_c + w x (P - c)``, ``a_P = a_c + al x (P - c) + w x (w x (P - c))``."""
    if link < 0:
        batch = k.frames.shape[:-3]
        H = np.broadcast_to(pose, batch + (4, 4))
        zero = np.zeros(batch + (3,))
        return H, zero, zero, zero, zero
    H = k.link_frames[..., link, :, :] @ pose
    r = H[..., :3, 3] - k.com_positions[..., link, :]
    w, al = k.angular_velocities[..., link, :], k.angular_accelerations[..., link, :]
    v = k.com_velocities[..., link, :] + np.cross(w, r)
    a = k.com_accelerations[..., link, :] + np.cross(al, r) + np.cross(w, np.cross(w, r))
    return H, v, a, w, al


def frame_pose(robot: Robot, q, frame, *, backend: str = "auto", threads: int | None = None) -> np.ndarray:
    """The pose of a frame in the base (world) frame.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
        Joint values [rad or m].
    frame : str or int or None
        A named frame or link name (an imported robot's URDF link names), or a C-B frame
        number 1..n+1 (None: n+1, the end effector).
    backend : {"auto", "numpy", "compiled"}

    Returns
    -------
    ndarray, shape (..., 4, 4)
        Homogeneous transform, base frame [m in the last column].
    """
    if type(q) is np.ndarray and q.ndim == 1 and (backend == "auto" or backend == "compiled"):
        lean = _lean_frame(robot, frame, False)  # the lean single state: one compiled call that checks q itself
        if lean is not None:
            one, I, F, _ = lean
            H = np.empty((4, 4))
            try:
                if one(I, F, q, H, H):
                    return H
            except TypeError:  # not a float64 C vector: the checked path converts or names it
                pass
    where = _resolved(robot, frame)
    if robot.coupled and (robot.floating or compiled_kernels(backend) is None):
        tree, x, _, _ = tree_state(robot, q)
        return frame_pose(tree, x, frame, backend=backend, threads=threads)
    if compiled_kernels(backend) is not None:
        q, _, _ = joint_state(robot, q)
        return _frame_kernel(robot, q, where, False, threads)[0]
    k = forward_kinematics(robot, q, outputs=("frames",) if where[0] is not None else None, backend=backend,
                           threads=threads)
    return frame_pose_of(k, where)


_REFERENCES = ("local_world_aligned", "world", "local")


def _reference(J: np.ndarray, H: np.ndarray, reference: str) -> np.ndarray:
    """A (..., 6, m) Jacobian of a frame's origin (LOCAL_WORLD_ALIGNED) in another
    reference: ``"world"``, the spatial velocity at the world origin (linear part
    ``v - w x p``); ``"local"``, both parts in the frame's own axes."""
    if reference == "local_world_aligned":
        return J
    if reference == "world":
        out = J.copy()
        out[..., :3, :] += np.cross(H[..., None, :3, 3], np.swapaxes(J[..., 3:, :], -1, -2)).swapaxes(-1, -2)  # + p x w
        return out
    if reference == "local":
        Rt = np.swapaxes(H[..., :3, :3], -1, -2)
        return np.concatenate([Rt @ J[..., :3, :], Rt @ J[..., 3:, :]], axis=-2)
    raise InputError(f"unknown reference {reference!r}; choose one of {', '.join(_REFERENCES)}")


def jacobian(robot: Robot, q, *, frame=None, reference: str = "local_world_aligned", backend: str = "auto",
             threads: int | None = None, out: np.ndarray | None = None) -> np.ndarray:
    """Geometric Jacobian of a frame, by default its origin's in base-frame components.

    Column j is the motion of the frame for a unit rate of variable j: the thesis'
    derivative matrices with V_j replaced by dV_j/dq_j (eq. 2.21), i.e. the kinematics at
    ``qd = e_j``. So an S joint gives two columns, theta (rotation about z_i through J_i)
    and phi (which turns link i about its body y axis and only translates the frames
    after it, eq. 2.10); a fixed link gives none; a mimic joint adds its column, times
    its multiplier, to its leader's (``J = J_x G``); a joint off the frame's branch of the
    tree gives a zero column.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
        Joint values [rad or m].
    frame : str or int, optional
        A named frame or link name, or a C-B frame 1..n+1 (its origin is J_frame); None:
        n+1, the end effector.
    reference : {"local_world_aligned", "world", "local"}
        Pinocchio's three: the frame origin's velocity and the angular velocity in base
        axes (the default); the spatial velocity at the base origin in base axes; both in
        the frame's own axes.
    backend : {"auto", "numpy", "compiled"}
        As in :func:`forward_kinematics`.
    threads : int, optional
        As in :func:`forward_kinematics`.
    out : ndarray, shape (..., 6, dof), optional
        The caller's float64 C-contiguous array the Jacobians are copied into; it is
        returned (the columns are computed in the kinematics' own arrays first).

    Returns
    -------
    ndarray, shape (..., 6, dof)
        Rows 0-2: linear velocity [m/s per rad/s or per m/s]; rows 3-5: angular velocity
        [rad/s per unit rate]. ``J @ qd`` is ``forward_kinematics(q, qd)``'s velocity and
        frame angular velocity (for the default reference).
    """
    if (type(q) is np.ndarray and q.ndim == 1 and out is None and reference == "local_world_aligned"
            and (backend == "auto" or backend == "compiled")):
        lean = _lean_frame(robot, frame, True)  # the lean single state, as frame_pose's
        if lean is not None:
            one, I, F, nv = lean
            H, J = np.empty((4, 4)), np.empty((6, nv))
            try:
                if one(I, F, q, H, J):
                    return J
            except TypeError:
                pass
    if reference not in _REFERENCES:
        raise InputError(f"unknown reference {reference!r}; choose one of {', '.join(_REFERENCES)}")
    if robot.coupled and (robot.floating or compiled_kernels(backend) is None):
        tree, x, _, _ = tree_state(robot, q)
        J = jacobian(tree, x, frame=frame, reference=reference, backend=backend, threads=threads) @ robot.velocity_coupling
        return _copied(J, out, q)
    given = q
    q, _, _ = joint_state(robot, q)
    return _jacobian(robot, q, _resolved(robot, frame), reference, backend, threads, out, given)


def _jacobian(robot: Robot, q: np.ndarray, where: tuple, reference: str, backend: str, threads: int | None = None,
              out=None, given=None) -> np.ndarray:
    """:func:`jacobian` of checked values ``q`` at a resolved frame ``where`` (:func:`resolve_frame`),
    no mimic; ``given``: the caller's q (for out=)."""
    given = q if given is None else given
    cb, link, pose = where
    dof, batch = robot.dof, q.shape[:-1]
    if out is not None:
        out_array("out", out, batch + (6, dof), (given,))
    if compiled_kernels(backend) is not None:
        H, J = _frame_kernel(robot, q, where, True, threads)
        return _copied(_reference(J, H, reference), out, given)
    Q, E = unit_batch(q, robot.nv)
    k = _kinematics(robot, Q, E, np.zeros_like(E), _outputs(None, cb is None), backend, threads)
    if cb is not None:
        H = k.frames[:, cb]
        cols = np.concatenate([k.velocities[:, cb], k.frame_angular_velocities[:, cb]], axis=-1)  # (N*dof, 6)
    else:
        H, v, _, w, _ = _point_motion(k, link, pose)
        cols = np.concatenate([v, w], axis=-1)
    J = np.swapaxes(cols.reshape(-1, dof, 6), -1, -2).reshape(batch + (6, dof))
    return _copied(_reference(J, H.reshape(-1, dof, 4, 4)[:, 0].reshape(batch + (4, 4)), reference), out, given)


def _copied(value: np.ndarray, out, *inputs) -> np.ndarray:
    """``value``, or copied into the caller's ``out`` (checked) and that returned."""
    if out is None:
        return value
    np.copyto(out_array("out", out, value.shape, inputs), value)
    return out


def jacobian_dot_qd(robot: Robot, q, qd, *, frame=None, backend: str = "auto", threads: int | None = None) -> np.ndarray:
    """``d/dt(J) qd`` of a frame's origin: its acceleration at ``qdd = 0``.

    Parameters
    ----------
    robot : Robot
    q, qd : array_like, shapes (..., nq) and (..., dof)
        Joint values [rad or m] and rates [rad/s or m/s].
    frame : str or int, optional
        A named frame or link name, or a C-B frame 1..n+1; None: n+1, the end effector.
    backend : {"auto", "numpy", "compiled"}
    threads : int, optional
        As in :func:`forward_kinematics`.

    Returns
    -------
    ndarray, shape (..., 6)
        Rows 0-2: classical linear acceleration of the origin [m/s^2]; rows 3-5: angular
        acceleration of the frame [rad/s^2]; base frame; so that the frame's acceleration
        is ``J qdd + jacobian_dot_qd``.
    """
    q, qd, _ = joint_state(robot, q, qd)
    cb, link, pose = resolve_frame(robot, frame)
    k = forward_kinematics(robot, q, qd, links=cb is None, backend=backend, threads=threads)
    return frame_acceleration(k, (cb, link, pose))


def frame_pose_of(k: Kinematics, where: tuple) -> np.ndarray:
    """The pose (..., 4, 4) [m], base frame, of a resolved frame ``where`` (:func:`resolve_frame`)
    in computed kinematics ``k`` (whose link quantities it needs unless a C-B frame)."""
    cb, link, pose = where
    return k.frames[..., cb, :, :] if cb is not None else _point_motion(k, link, pose)[0]


def frame_motion(k: Kinematics, where: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose (..., 4, 4) [m], origin velocity (..., 3) [m/s] and classical origin
    acceleration (..., 3) [m/s^2], base frame, of a resolved frame ``where``
    (:func:`resolve_frame`) in computed kinematics ``k`` (with its rates; and its link
    quantities unless a C-B frame)."""
    cb, link, pose = where
    if cb is not None:
        return k.frames[..., cb, :, :], k.velocities[..., cb, :], k.accelerations[..., cb, :]
    H, v, a, _, _ = _point_motion(k, link, pose)
    return H, v, a


def frame_acceleration(k: Kinematics, where: tuple) -> np.ndarray:
    """Classical linear acceleration of a resolved frame's origin [m/s^2] and its angular
    acceleration [rad/s^2], base frame, shape (..., 6), in computed kinematics ``k``."""
    cb, link, pose = where
    if cb is None:
        _, _, a, _, al = _point_motion(k, link, pose)
        return np.concatenate([a, al], axis=-1)
    return np.concatenate([k.accelerations[..., cb, :], k.frame_angular_accelerations[..., cb, :]], axis=-1)


def derivative_sums(robot: Robot, q, qd=None, qdd=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames and their time derivatives by the literal sums of eq. 2.21 and 2.30.

    For frame k, with the single-variable matrices V_1..V_m before it,
    ``Hd = sum_i K_i xd_i`` where K_i is the product with V_i replaced by dV_i (eq.
    2.21-2.24), and ``Hdd = sum_i sum_j N_ij xd_i xd_j + sum_i K_i xdd_i`` where N_ij is
    the product with V_i and V_j replaced by their derivatives, by ddV_i when i = j
    (eq. 2.28-2.30). O(m^3) matrix products: an oracle, not a solver.

    Parameters
    ----------
    robot : Robot
    q, qd, qdd : array_like, shapes (..., nq), (..., dof), (..., dof)
        As in :func:`forward_kinematics`.

    Returns
    -------
    H, Hd, Hdd : ndarray, shape (..., n+1, 4, 4)
        Frames 1..n+1 and their first and second time derivatives.
    """
    if robot.coupled:
        return derivative_sums(*tree_state(robot, q, qd, qdd))
    q, qd, qdd = joint_state(robot, q, qd, qdd)
    if robot.floating:
        raise InputError(f"{robot.name}: the literal sums of eq. 2.21 and 2.30 are an oracle for C-B chains and "
                         "trees on a fixed base; a free joint has no derivative matrices")
    batch = q.shape[:-1]
    # each joint's factors: the V_j of every variable, or a fixed link's constant T
    own: list[list[tuple[int | None, np.ndarray, VariableMatrix | None]]] = []
    var = 0
    for joint, x in zip(robot.joints, split_by_joint(robot, q)):
        items: list[tuple[int | None, np.ndarray, VariableMatrix | None]] = []
        if joint.type is JointType.F:
            items.append((None, joint_matrix(joint, x), None))
        for f in variable_matrices(joint, x):
            items.append((var, f.V, f))
            var += 1
        own.append(items)
    eye = np.broadcast_to(np.eye(4), batch + (4, 4))
    # frame 1 is the base; frame i+2 ends the product along the path from the base to link i
    paths = [[]] + [[item for link in robot.ancestors[i] for item in own[link]] for i in range(robot.n)]

    H, Hd, Hdd = [], [], []
    for chain in paths:
        def prod(replace: dict[int, np.ndarray]) -> np.ndarray:
            out = eye
            for k, (_, V, _) in enumerate(chain):
                out = out @ replace.get(k, V)
            return out

        pos = [k for k, (v, _, _) in enumerate(chain) if v is not None]
        factors = [chain[k][2] for k in pos]
        rate = [chain[k][0] for k in pos]  # the variable of each factor
        m = len(pos)
        H.append(prod({}))
        Hd.append(sum((prod({pos[i]: factors[i].dV}) * qd[..., rate[i], None, None] for i in range(m)),
                      np.zeros(batch + (4, 4))))
        acc = np.zeros(batch + (4, 4))
        for i, j in product(range(m), repeat=2):
            N = prod({pos[i]: factors[i].ddV}) if i == j else prod({pos[i]: factors[i].dV, pos[j]: factors[j].dV})
            acc = acc + N * (qd[..., rate[i]] * qd[..., rate[j]])[..., None, None]
        for i in range(m):
            acc = acc + prod({pos[i]: factors[i].dV}) * qdd[..., rate[i], None, None]
        Hdd.append(acc)
    return np.stack(H, -3), np.stack(Hd, -3), np.stack(Hdd, -3)
