"""The dynamics linear in the inertial parameters: ``tau = Y(q, qd, qdd) pi``.

Ten parameters a link, in Pinocchio's order (``Inertia.toDynamicParameters``)::

    m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz

with ``c`` the centre of mass and ``I`` the inertia **tensor** about the origin of the
link's C-B body frame (``docs/conventions.md``, "Frames"), in that frame: its entries,
so ``I_xy`` is the tensor's (0, 1) entry, minus the thesis' product of inertia. The
payload (a point mass at the end-effector point, on link n) is part of link n's
parameters. ``docs/derivatives.md`` states the frames against Pinocchio's joint frames.

The regressor comes from the spatial recursion of :mod:`cbkit.derivatives` (the same
tree of spatial joints, velocities and accelerations): each link's wrench
``f = I a + v x* I v`` is linear in its ten parameters, ``f = Y_link(v, a) pi``, in the
link's frame; joint i's generalized force sums the wrenches of the links after it
projected on its axis. The base parameters (the identifiable combinations) come from a
QR decomposition with column pivoting of the regressor stacked at random states.
:func:`identify` estimates them from a log by weighted least squares and, beside that,
constrained to physical consistency (:func:`physical_fit`: the log-Cholesky
parametrisation of Rucker & Wensing 2022).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .derivatives import _mv, cross, spatial_kinematics, spatial_tree
from .errors import InputError
from .model import Robot
from .state import joint_state, positive_int, random_source

__all__ = ["PARAMETER_NAMES", "inertial_parameters", "parameters_of", "link_of_parameters", "joint_torque_regressor",
           "static_regressor", "energy_regressors", "BaseParameters", "base_parameters", "parameter_names",
           "BASE_TOLERANCE", "physical_problems",
           "Identification", "identify", "ALPHA", "PhysicalFit", "physical_fit", "log_cholesky_parameters",
           "parameters_from_log_cholesky", "REALIZABLE_CHI2", "PHYSICAL_REGULARISATION"]

#: the ten inertial parameters of a link, in Pinocchio's order
PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: tensor entries (row, column) of the six inertia parameters
_ENTRIES = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))


def parameters_of(mass: float, first_moment, inertia_origin) -> np.ndarray:
    """The ten parameters from a mass [kg], first moment ``m c`` [kg m] and the inertia
    tensor about the frame's origin [kg m^2]."""
    I = np.asarray(inertia_origin, dtype=float)
    return np.array([mass, *np.asarray(first_moment, dtype=float), *(I[r, c] for r, c in _ENTRIES)])


def _tensor(p6: np.ndarray) -> np.ndarray:
    xx, xy, yy, xz, yz, zz = np.moveaxis(np.asarray(p6, dtype=float), -1, 0)
    return np.stack([np.stack([xx, xy, xz], -1), np.stack([xy, yy, yz], -1), np.stack([xz, yz, zz], -1)], -2)


def link_of_parameters(pi) -> tuple[float, np.ndarray, np.ndarray]:
    """``(mass, com, inertia about the centre of mass)`` of ten parameters (com and the
    inertia about it NaN for a mass <= 0, where they are not defined)."""
    pi = np.asarray(pi, dtype=float)
    m, h, Io = float(pi[0]), pi[1:4], _tensor(pi[4:])
    if not m > 0:
        return m, np.full(3, np.nan), np.full((3, 3), np.nan)
    c = h / m
    return m, c, Io - m * (float(c @ c) * np.eye(3) - np.outer(c, c))


def physical_problems(pi) -> list[str]:
    """What makes ten parameters no rigid body: a mass <= 0, an inertia about the centre
    of mass that is not positive definite or whose principal moments break the triangle
    inequality. Empty when they are physically consistent."""
    m, _, Ic = link_of_parameters(pi)
    if not m > 0:
        return [f"mass {m:.6g} kg is not positive"]
    eig = np.linalg.eigvalsh(0.5 * (Ic + Ic.T))
    out = []
    if eig[0] <= 0:
        out.append(f"inertia about the centre of mass is not positive definite (principal moments "
                   f"{np.round(eig, 9).tolist()})")
    elif 2 * eig.max() > eig.sum() * (1 + 1e-9):
        out.append(f"principal moments {np.round(eig, 9).tolist()} break the triangle inequality")
    return out


def inertial_parameters(robot: Robot) -> np.ndarray:
    """The robot's own parameters, shape (10 n,): link after link, the payload folded into
    link n (``tau = joint_torque_regressor(...) @ inertial_parameters(robot)``)."""
    st = spatial_tree(robot)
    out = np.zeros(10 * robot.n)
    for b, link in enumerate(st.link):
        if link >= 0:
            out[10 * link:10 * link + 10] = parameters_of(st.mass[b], st.first_moment[b], st.inertia_origin[b])
    return out


def parameter_names(robot: Robot) -> tuple[str, ...]:
    """``"<link>.<parameter>"`` for each of the 10 n parameters."""
    return tuple(f"{name}.{p}" for name in robot.link_names for p in PARAMETER_NAMES)


def _unit_tensors() -> np.ndarray:
    U = np.zeros((6, 3, 3))
    for k, (r, c) in enumerate(_ENTRIES):
        U[k, r, c] = U[k, c, r] = 1.0
    return U


_U = _unit_tensors()
_EYE3 = np.eye(3)


def _body_wrench_regressor(v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(N, 6, 10): the body-frame wrench ``I a + v x* I v`` of a body with body-frame twist
    v and acceleration a (N, 6), column by parameter."""
    vv, w, av, aw = v[:, :3], v[:, 3:], a[:, :3], a[:, 3:]
    N = v.shape[0]
    Y = np.zeros((N, 6, 10))
    Y[:, :3, 0] = av + cross(w, vv)
    e = _EYE3[None]  # (1, 3 units, 3)
    # first moments: f_lin = a_w x e + w x (w x e); f_ang = e x a_v + w x (e x v) + v x (w x e)
    we = cross(w[:, None], e)
    Y[:, :3, 1:4] = np.swapaxes(cross(aw[:, None], e) + cross(w[:, None], we), 1, 2)
    Y[:, 3:, 1:4] = np.swapaxes(cross(e, av[:, None]) + cross(w[:, None], cross(e, vv[:, None]))
                                + cross(vv[:, None], we), 1, 2)
    # inertia entries: f_ang = U a_w + w x (U w)
    Uw = np.einsum("kij,nj->nki", _U, w)
    Y[:, 3:, 4:] = np.swapaxes(np.einsum("kij,nj->nki", _U, aw) + cross(w[:, None], Uw), 1, 2)
    return Y


def _to_body(H: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A world twist at the origin (N, 6) in the frame of pose H, at its origin."""
    R, p = H[:, :3, :3], H[:, :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    return np.concatenate([_mv(Rt, x[:, :3] + cross(x[:, 3:], p)), _mv(Rt, x[:, 3:])], axis=-1)


def _regressor(robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """(N, nv, 10 n) for checked flat states."""
    st = spatial_tree(robot)
    H, axes, v, a = spatial_kinematics(robot, q, qd, qdd)
    N = q.shape[0]
    Ys = np.zeros((N, st.ns, 10 * robot.n))
    for b, link in enumerate(st.link):
        if link < 0:
            continue
        Yb = _body_wrench_regressor(_to_body(H[b], v[b]), _to_body(H[b], a[b]))  # (N, 6, 10)
        R, p = H[b][:, :3, :3], H[b][:, :3, 3]
        lin = R @ Yb[:, :3]
        ang = R @ Yb[:, 3:] + np.swapaxes(cross(p[:, None, :], np.swapaxes(lin, 1, 2)), 1, 2)
        W = np.concatenate([lin, ang], axis=1)  # world wrenches at the origin, (N, 6, 10)
        cols = st.ancestors[b]
        Ys[:, cols, 10 * link:10 * link + 10] += np.einsum("nkc,ncp->nkp", axes[:, cols], W)
    return np.einsum("sv,nsp->nvp", st.E, Ys)


def joint_torque_regressor(robot: Robot, q, qd, qdd) -> np.ndarray:
    """The joint-torque regressor: ``tau = Y @ pi`` with ``pi = inertial_parameters(robot)``.

    Parameters
    ----------
    robot : Robot
    q : array_like, shape (..., nq)
    qd, qdd : array_like, shape (..., nv)

    Returns
    -------
    ndarray, shape (..., nv, 10 n)
        Column ``10 i + k`` multiplies parameter k (:data:`PARAMETER_NAMES`) of link i;
        gravity is the robot's (Pinocchio's ``computeJointTorqueRegressor``, its columns
        mapped to cbkit's link frames: ``docs/derivatives.md``).
    """
    from .derivatives import chunks
    from .state import check_budget

    q, qd, qdd = joint_state(robot, q, qd, qdd)
    batch = q.shape[:-1]
    N = int(np.prod(batch, dtype=np.int64))
    check_budget("the batch of states", N, robot.nv * 10 * robot.n)
    Q, V, A = q.reshape(-1, robot.nq), qd.reshape(-1, robot.nv), qdd.reshape(-1, robot.nv)
    Y = np.empty((N, robot.nv, 10 * robot.n))
    st = spatial_tree(robot)
    for c in chunks(robot, N, per_state=st.ns * 10 * robot.n + 4 * st.nb * 6 + 1):
        Y[c] = _regressor(robot, Q[c], V[c], A[c])
    return Y.reshape(batch + Y.shape[1:])


def static_regressor(robot: Robot, q) -> np.ndarray:
    """The gravity torques linear in the parameters: ``g(q) = Y_s(q) pi``, the
    joint-torque regressor at rest, shape (..., nv, 10 n) (only the mass and first-moment
    columns are non-zero). Not Pinocchio's ``computeStaticRegressor``, which regresses
    the centre of mass."""
    q, qd, _ = joint_state(robot, q)
    return joint_torque_regressor(robot, q, qd, qd)


def energy_regressors(robot: Robot, q, qd) -> tuple[np.ndarray, np.ndarray]:
    """Kinetic and potential energy linear in the parameters: ``T = e_T @ pi``,
    ``V = e_V @ pi`` (V zero at z = 0 of the base frame, as :func:`cbkit.potential_energy`).

    Returns
    -------
    e_T, e_V : ndarray, shape (..., 10 n)
        (Pinocchio's ``computeKineticEnergyRegressor`` and
        ``computePotentialEnergyRegressor``, columns mapped as the joint-torque one's.)
    """
    q, qd, _ = joint_state(robot, q, qd)
    batch = q.shape[:-1]
    Q, V = q.reshape(-1, robot.nq), qd.reshape(-1, robot.nv)
    st = spatial_tree(robot)
    H, _, v, _ = spatial_kinematics(robot, Q, V, np.zeros_like(V))
    N = Q.shape[0]
    eT, eV = np.zeros((N, 10 * robot.n)), np.zeros((N, 10 * robot.n))
    for b, link in enumerate(st.link):
        if link < 0:
            continue
        t = _to_body(H[b], v[b])
        vv, w = t[:, :3], t[:, 3:]
        k = slice(10 * link, 10 * link + 10)
        block = np.zeros((N, 10))
        block[:, 0] = 0.5 * np.einsum("ni,ni->n", vv, vv)
        block[:, 1:4] = cross(vv, w)  # v . (w x e_k) = e_k . (v x w)
        block[:, 4:] = 0.5 * np.einsum("ni,kij,nj->nk", w, _U, w)
        eT[:, k] = block
        pot = np.zeros((N, 10))
        pot[:, 0] = robot.gravity * H[b][:, 2, 3]
        pot[:, 1:4] = robot.gravity * H[b][:, 2, :3]
        eV[:, k] = pot
    return eT.reshape(batch + (10 * robot.n,)), eV.reshape(batch + (10 * robot.n,))


#: a column of the stacked regressor is independent of the ones before it (in the
#: pivoted QR) when its |R_kk| exceeds this times the largest |R_00|
BASE_TOLERANCE = 1e-8


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """The identifiable combinations of the inertial parameters.

    Attributes
    ----------
    independent : ndarray of int, shape (r,)
        The columns of the regressor kept: ``Y_b = Y[..., independent]``.
    K : ndarray, shape (r, 10 n)
        ``beta = K @ pi``: each base parameter, a kept parameter plus the combination of
        the dropped ones that the data cannot tell from it; ``Y @ pi = Y_b @ (K @ pi)``
        for every pi.
    names : tuple of str
        The kept parameters' names (``"<link>.<parameter>"``).
    tolerance : float
        The relative rank tolerance used (:data:`BASE_TOLERANCE`).
    """

    independent: np.ndarray
    K: np.ndarray
    names: tuple
    tolerance: float

    @property
    def rank(self) -> int:
        return len(self.independent)

    def regressor(self, Y: np.ndarray) -> np.ndarray:
        """The base regressor ``Y_b`` of a full one (..., nv, 10 n)."""
        return Y[..., self.independent]


def base_parameters(robot: Robot, *, states: int = 200, rng=0, tolerance: float = BASE_TOLERANCE) -> BaseParameters:
    """The base parameters, from the regressor stacked at ``states`` random states
    (joints uniform within their limits, rates and accelerations uniform in [-2, 2]) by
    a QR decomposition with column pivoting: rank r where ``|R_kk| > tolerance |R_00|``;
    ``Y P = Q [R1 R2]``, ``beta = pi_1 + R1^-1 R2 pi_2``.

    Raises
    ------
    InputError
        Bad ``states`` or ``tolerance``.
    """
    from scipy.linalg import qr, solve_triangular

    from .randomize import random_states

    states = positive_int("states", states, maximum=100_000)
    if not (isinstance(tolerance, (int, float)) and 0 < tolerance < 1):
        raise InputError(f"tolerance must be a number in (0, 1), got {tolerance!r}")
    q, qd, qdd = random_states(robot, states, random_source(rng))
    Y = joint_torque_regressor(robot, q, qd, qdd).reshape(-1, 10 * robot.n)
    scale = np.abs(Y).max(axis=0)
    scale[scale == 0] = 1.0
    _, R, P = qr(Y / scale, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    r = int(np.sum(d > tolerance * d[0])) if d.size and d[0] > 0 else 0
    kept, dropped = P[:r], P[r:]
    K = np.zeros((r, 10 * robot.n))
    K[np.arange(r), kept] = 1.0
    if dropped.size:
        # Y_1 = Q R1 D1^-1 scaled back: pi_2's columns are Y_1 R1^-1 R2 in scaled units
        B = solve_triangular(R[:r, :r], R[:r, r:])
        K[:, dropped] = B * scale[dropped][None, :] / scale[kept][:, None]
    order = np.argsort(kept)
    names = parameter_names(robot)
    return BaseParameters(kept[order], K[order], tuple(names[k] for k in kept[order]), float(tolerance))


# ----------------------------------------------------------------------------------------
# identification from a log
# ----------------------------------------------------------------------------------------

#: default significance level of the identification's tests
ALPHA = 1e-3


@dataclass(frozen=True, eq=False)
class Identification:
    """What :func:`identify` found.

    Attributes
    ----------
    base : BaseParameters
    estimate, model, standard_error : ndarray, shape (r,)
        The base parameters estimated from the log, the model's (``base.K @ pi``) and the
        estimate's standard errors.
    sigma : ndarray, shape (nv,)
        Each joint's torque noise estimated from the residual [N m or N].
    chi2 : float
        ``d^T C^-1 d`` of the difference d = estimate - model (C the covariance).
    p_value : float
        Of ``chi2`` under "the robot is the model" (chi-square with r degrees of freedom).
    differs : bool
        ``p_value < alpha``.
    links : tuple of str
        The links whose parameters differ from the model's (the fewest that explain the
        log, chosen greedily), in the order found.
    link_estimates : dict
        Each named link's ten estimated parameters (the model's plus the smallest change
        that explains the log).
    physical : dict
        Each named link's physical-consistency problems (:func:`physical_problems`);
        empty lists when consistent.
    alpha : float
    samples : int
    consistent : PhysicalFit or None
        The estimate constrained to physical consistency (:func:`physical_fit`), beside the
        least squares; None when ``identify(..., physical=False)``.
    """

    base: BaseParameters
    estimate: np.ndarray
    model: np.ndarray
    standard_error: np.ndarray
    sigma: np.ndarray
    chi2: float
    p_value: float
    differs: bool
    links: tuple
    link_estimates: dict
    physical: dict
    alpha: float
    samples: int
    consistent: "PhysicalFit | None" = None

    @property
    def z(self) -> np.ndarray:
        """(estimate - model) / standard error, each base parameter."""
        return (self.estimate - self.model) / self.standard_error


def _weighted_fit(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float, int]:
    """Least squares of scaled columns: (x, residual sum of squares, rank)."""
    scale = np.abs(A).max(axis=0)
    scale[scale == 0] = 1.0
    x, _, rank, _ = np.linalg.lstsq(A / scale, b, rcond=None)
    x = x / scale
    r = b - A @ x
    return x, float(r @ r), int(rank)


def identify(robot: Robot, q, qd, qdd, tau, *, alpha: float = ALPHA, base: BaseParameters | None = None,
             physical: bool = True) -> Identification:
    """Estimate the base parameters from measured states and torques, and name the links
    whose parameters differ from the model's.

    Method (``docs/derivatives.md``, "Identification"): the base regressor stacked over
    the samples; ordinary least squares gives each joint's noise ``sigma_j`` from its
    residual (``|r_j|^2 / (N - r / nv)``), refined by two weighted fits; weighted least
    squares (rows divided by ``sigma_j``) gives the estimate, its covariance ``(Y^T W Y)^-1`` and standard errors.
    The model is rejected when ``chi2 = d^T C^-1 d`` has a p-value below ``alpha``. Then
    links are freed one at a time (the one that lowers the weighted residual most) until
    the model with only those links changed is no longer rejected (an F test against the
    full fit): those are the links named. Physical consistency is checked a posteriori on
    each named link's estimate (mass > 0, inertia about the centre of mass positive
    definite, the triangle inequality).

    Parameters
    ----------
    robot : Robot
    q, qd, qdd, tau : array_like, shapes (N, nq), (N, nv), (N, nv), (N, nv)
        SI units.
    alpha : float
        Significance level of the tests, in (0, 0.5).
    base : BaseParameters, optional
        Precomputed :func:`base_parameters`.
    physical : bool
        Also fit the estimate constrained to physical consistency (:func:`physical_fit`,
        ``Identification.consistent``).

    Raises
    ------
    InputError
        Bad shapes or values, or fewer equations than base parameters.
    """
    from scipy.stats import chi2 as chi2_dist
    from scipy.stats import f as f_dist

    from .state import check_budget, check_magnitude, velocity_like

    if not (isinstance(alpha, (int, float)) and 0 < alpha < 0.5):
        raise InputError(f"alpha must be a number in (0, 0.5), got {alpha!r}")
    q, qd, qdd = joint_state(robot, q, qd, qdd)
    tau = velocity_like(robot, "tau", tau, q)
    if q.ndim != 2:
        raise InputError(f"the log must be a table of samples, shape (N, {robot.nq}) for q, got {q.shape}")
    for name, arr in (("q", q), ("qd", qd), ("qdd", qdd), ("tau", tau)):
        check_magnitude(name, arr)
    N, nv, n10 = q.shape[0], robot.nv, 10 * robot.n
    check_budget("samples", N, nv * n10)
    base = base_parameters(robot) if base is None else base
    r = base.rank
    if N * nv <= r + nv:
        raise InputError(f"{N} samples give {N * nv} equations; identifying {r} base parameters needs more than "
                         f"{r + nv}")
    Y = joint_torque_regressor(robot, q, qd, qdd)  # (N, nv, 10 n)
    Yb = base.regressor(Y)
    pi = inertial_parameters(robot)
    beta_model = base.K @ pi
    # each joint's noise from the residual of an ordinary, then of a weighted fit (the
    # large joints' noise leaks into the small ones' residuals of the first)
    dof = max(1.0, N - r / nv)
    floor = 1e-12 * max(1.0, float(np.abs(tau).max()))
    w = np.ones(nv)
    for _ in range(3):
        A = (Yb * w[None, :, None]).reshape(-1, r)
        b = (tau * w).reshape(-1)
        beta, rss_full, rank = _weighted_fit(A, b)
        resid = tau - Yb @ beta
        sigma = np.maximum(np.sqrt(np.sum(resid**2, axis=0) / dof), floor)
        w = 1.0 / sigma
    A = (Yb * w[None, :, None]).reshape(-1, r)
    b = (tau * w).reshape(-1)
    beta, rss_full, rank = _weighted_fit(A, b)
    if rank < r:
        raise InputError(f"the log does not excite every base parameter (rank {rank} of {r}): the samples need "
                         "more varied positions, rates and accelerations")
    scale = np.abs(A).max(axis=0)
    As = A / scale
    cov = np.linalg.inv(As.T @ As) / np.outer(scale, scale)
    se = np.sqrt(np.diag(cov))
    d = beta - beta_model
    chi2 = float((d / se) @ np.linalg.solve(cov / np.outer(se, se), d / se))
    p_value = float(chi2_dist.sf(chi2, r))
    differs = p_value < alpha
    # the links: greedily freed until the rest agrees with the model
    M = A.shape[0]
    e = b - A @ beta_model  # the model's weighted residual
    Yw = (Y * w[None, :, None]).reshape(-1, n10)
    chosen: list[int] = []
    estimates: dict = {}
    rss_now, rank_now = float(e @ e), 0
    denom = rss_full / max(1, M - r)

    def rejected(rss: float, k: int) -> bool:
        extra = r - k
        if extra <= 0 or denom <= 0:
            return False
        F = max(0.0, (rss - rss_full) / extra) / denom
        return f_dist.sf(F, extra, max(1, M - r)) < alpha

    movable = [i for i in range(robot.n) if np.abs(Yw[:, 10 * i:10 * i + 10]).max() > 0]
    while differs and rejected(rss_now, rank_now) and len(chosen) < len(movable):
        best = None
        for i in movable:
            if i in chosen:
                continue
            cols = np.concatenate([np.arange(10 * k, 10 * k + 10) for k in chosen + [i]])
            dx, rss, k = _weighted_fit(Yw[:, cols], e)
            if best is None or rss < best[1]:
                best = (i, rss, k, dx, cols)
        i, rss_now, rank_now, dx, cols = best
        chosen.append(i)
        estimates = {}
        for j, k in enumerate(chosen):
            estimates[robot.link_names[k]] = pi[10 * k:10 * k + 10] + dx[10 * j:10 * j + 10]
    names = tuple(robot.link_names[i] for i in chosen)
    physical_links = {name: physical_problems(p) for name, p in estimates.items()}
    consistent = physical_fit(robot, base, beta, cov, Yw) if physical else None
    return Identification(base, beta, beta_model, se, sigma, chi2, p_value, differs, names, estimates, physical_links,
                          float(alpha), N, consistent)


# ----------------------------------------------------------------------------------------
# the estimate constrained to physical consistency: the log-Cholesky parametrisation
# ----------------------------------------------------------------------------------------

#: weight of the pull toward the model's parameters in :func:`physical_fit` (per
#: parameter, in units of the link's own scale; the data's pull is ~1/se^2, 1e4 and more)
PHYSICAL_REGULARISATION = 1e-2
#: the least squares is physically realizable when the physical fit's chi2 rises by at most this
REALIZABLE_CHI2 = 1e-6


def _pseudo_inertia(pi10: np.ndarray) -> np.ndarray:
    """The 4x4 pseudo-inertia ``[[Sigma, h], [h^T, m]]``, ``Sigma = tr(I)/2 1 - I`` (I about
    the frame's origin): positive definite exactly when the ten parameters are a rigid
    body's with positive mass (Wensing, Kim & Slotine 2017)."""
    m, h, Io = pi10[0], pi10[1:4], _tensor(pi10[4:])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(Io) * np.eye(3) - Io
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def _pi_of_pseudo(J: np.ndarray) -> np.ndarray:
    """The ten parameters of a pseudo-inertia (..., 4, 4) (linear)."""
    S = J[..., :3, :3]
    tr = np.trace(S, axis1=-2, axis2=-1)[..., None, None]
    Io = tr * np.eye(3) - S
    return np.concatenate([J[..., 3:4, 3], J[..., :3, 3], np.stack([Io[..., r, c] for r, c in _ENTRIES], -1)], -1)


def _cholesky_factor(theta: np.ndarray) -> np.ndarray:
    a, d1, d2, d3, s12, s23, s13, t1, t2, t3 = theta
    return np.exp(a) * np.array([[np.exp(d1), s12, s13, t1], [0.0, np.exp(d2), s23, t2], [0.0, 0.0, np.exp(d3), t3],
                                 [0.0, 0.0, 0.0, 1.0]])


def parameters_from_log_cholesky(theta) -> tuple[np.ndarray, np.ndarray]:
    """The ten parameters of a link from its log-Cholesky coordinates
    ``theta = (alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3)`` (Rucker & Wensing 2022):
    ``U = e^alpha [[e^d1, s12, s13, t1], [0, e^d2, s23, t2], [0, 0, e^d3, t3], [0, 0, 0, 1]]``,
    the pseudo-inertia ``J = U U^T``: every theta is a physically consistent body (positive
    mass, positive-definite inertia, the strict triangle inequality) and every such body
    has one theta. Returns ``(pi, d pi / d theta)``, shapes (10,), (10, 10)."""
    theta = np.asarray(theta, dtype=float)
    U = _cholesky_factor(theta)
    ea = np.exp(theta[0])
    dU = np.zeros((10, 4, 4))
    dU[0] = U
    for k in range(3):
        dU[1 + k, k, k] = ea * np.exp(theta[1 + k])
    for k, (r, c) in enumerate(((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))):
        dU[4 + k, r, c] = ea
    dJ = dU @ U.T + U @ np.swapaxes(dU, -1, -2)
    return _pi_of_pseudo(U @ U.T), _pi_of_pseudo(dJ).T


def log_cholesky_parameters(pi10) -> np.ndarray | None:
    """The log-Cholesky coordinates of ten parameters, or None when they are not
    physically consistent (the pseudo-inertia not positive definite)."""
    J = _pseudo_inertia(np.asarray(pi10, dtype=float))
    flip = np.eye(4)[::-1]
    try:
        L = np.linalg.cholesky(flip @ J @ flip)  # J = U U^T with U = flip L flip upper triangular
    except np.linalg.LinAlgError:
        return None
    U = flip @ L @ flip
    e = U[3, 3]
    return np.array([np.log(e), *np.log(np.diag(U)[:3] / e), U[0, 1] / e, U[1, 2] / e, U[0, 2] / e,
                     U[0, 3] / e, U[1, 3] / e, U[2, 3] / e])


@dataclass(frozen=True, eq=False)
class PhysicalFit:
    """The base parameters' estimate constrained to physical consistency.

    Attributes
    ----------
    parameters : ndarray, shape (10 n,)
        Every link's ten parameters, each a rigid body (links the fit cannot move, those
        with no mass in the model or that no sample excites, keep the model's).
    estimate : ndarray, shape (r,)
        Their base parameters, ``base.K @ parameters``.
    chi2_increase : float
        ``(estimate - ls)^T C^-1 (estimate - ls)``: how much the weighted residual (in
        units of the noise) rises over the least squares' ``ls``; 0 when the least-squares
        estimate is physically realizable.
    max_z : float
        ``max |estimate - ls| / standard error``.
    least_squares_physical : bool
        Whether the least-squares estimate is physically realizable: the fit reached it,
        ``chi2_increase <= REALIZABLE_CHI2``. Found by an optimiser, not proven: a log
        whose closest physical estimate lies on the boundary (a thin link) leaves a small
        increase even when the estimate is realizable in the limit.
    fitted : tuple of str
        The links the fit moved.
    success : bool
        The optimiser's own verdict (scipy ``least_squares``).
    """

    parameters: np.ndarray
    estimate: np.ndarray
    chi2_increase: float
    max_z: float
    least_squares_physical: bool
    fitted: tuple
    success: bool

    fitted_indices: tuple = ()

    @property
    def physical(self) -> bool:
        """Every fitted link's parameters a rigid body's (checked again, not assumed; the
        others are the model's, massless links among them)."""
        return all(not physical_problems(self.parameters[10 * i:10 * i + 10]) for i in self.fitted_indices)


def _link_scale(pi10: np.ndarray) -> np.ndarray:
    """Each of a link's ten parameters' own unit: m, m l, m l^2 with l its radius of gyration."""
    m = max(float(pi10[0]), 1e-6)
    length = max(np.sqrt(max(float(pi10[4] + pi10[6] + pi10[9]), 0.0) / (2 * m)), 1e-2)
    return np.array([m] + [m * length] * 3 + [m * length**2] * 6)


def physical_fit(robot: Robot, base: BaseParameters, estimate, cov, Yw: np.ndarray | None = None) -> PhysicalFit:
    """The physically consistent parameters closest to a least-squares estimate.

    Minimises ``(K pi - beta)^T C^-1 (K pi - beta)`` (the weighted residual's rise over
    the least squares' ``beta``, covariance ``C``) over every link's ten parameters in
    log-Cholesky coordinates (:func:`parameters_from_log_cholesky`; Rucker & Wensing
    2022), so each link stays a rigid body without constraints; a weak pull toward the
    model's parameters (:data:`PHYSICAL_REGULARISATION` in each link's own units) fixes
    the combinations no data sees. Solved by ``scipy.optimize.least_squares`` (trust
    region, the exact Jacobian) from the model's parameters. Links with no mass in the
    model (or not excited: all-zero columns of ``Yw``) keep the model's parameters.
    """
    from scipy.linalg import cholesky
    from scipy.optimize import least_squares

    beta = np.asarray(estimate, dtype=float)
    pi_m = inertial_parameters(robot)
    K = base.K
    se = np.sqrt(np.diag(cov))
    # C^-1 = L L^T: the residual L^T (K pi - beta), in standard errors (conditioned)
    Cn = cov / np.outer(se, se)
    Linv = cholesky(np.linalg.inv(0.5 * (Cn + Cn.T)), lower=True)  # (Cn)^-1 = Linv Linv^T
    scales = [_link_scale(pi_m[10 * i:10 * i + 10]) for i in range(robot.n)]
    fitted, thetas = [], []
    for i in range(robot.n):
        th = log_cholesky_parameters(pi_m[10 * i:10 * i + 10])
        excited = Yw is None or np.abs(Yw[:, 10 * i:10 * i + 10]).max() > 0
        if th is not None and excited:
            fitted.append(i)
            thetas.append(th)

    def parameters(x):
        pi, dpi = pi_m.copy(), np.zeros((10 * robot.n, 10 * len(fitted)))
        for k, i in enumerate(fitted):
            p, dp = parameters_from_log_cholesky(x[10 * k:10 * k + 10])
            pi[10 * i:10 * i + 10] = p
            dpi[10 * i:10 * i + 10, 10 * k:10 * k + 10] = dp
        return pi, dpi

    reg = np.concatenate([PHYSICAL_REGULARISATION / scales[i] for i in fitted]) if fitted else np.zeros(0)
    rows = np.concatenate([np.arange(10 * i, 10 * i + 10) for i in fitted]) if fitted else np.zeros(0, int)

    def fun(x):  # an overflowing exp (a step far out) is a huge residual, never a NaN
        with np.errstate(over="ignore", invalid="ignore"):
            pi, _ = parameters(x)
            out = np.concatenate([Linv.T @ ((K @ pi - beta) / se), reg * (pi[rows] - pi_m[rows])])
        return np.nan_to_num(out, nan=1e150, posinf=1e150, neginf=-1e150)

    def jac(x):
        with np.errstate(over="ignore", invalid="ignore"):
            _, dpi = parameters(x)
            out = np.concatenate([Linv.T @ ((K @ dpi) / se[:, None]), reg[:, None] * dpi[rows]])
        return np.nan_to_num(out, nan=0.0, posinf=1e150, neginf=-1e150)

    success = True
    pi = pi_m
    if fitted:
        sol = least_squares(fun, np.concatenate(thetas), jac=jac, method="lm", x_scale="jac", ftol=1e-12,
                            xtol=1e-12, gtol=1e-12, max_nfev=400)
        pi, success = parameters(sol.x)[0], bool(sol.success)
        if not np.isfinite(pi).all() or fun(sol.x)[:len(beta)] @ fun(sol.x)[:len(beta)] > \
                fun(np.concatenate(thetas))[:len(beta)] @ fun(np.concatenate(thetas))[:len(beta)]:
            pi, success = pi_m.copy(), False  # never worse than the model itself, never non-finite
    est = K @ pi
    dz = Linv.T @ ((est - beta) / se)
    increase = float(dz @ dz)
    return PhysicalFit(pi, est, increase, float(np.abs((est - beta) / se).max()), increase <= REALIZABLE_CHI2,
                       tuple(robot.link_names[i] for i in fitted), success, tuple(fitted))
