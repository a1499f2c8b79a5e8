"""Forward simulation: integrate the equation of motion ``M(q) qdd = tau - C(q, qd) qd - g(q)``.

The integrator is SciPy's ``solve_ivp`` with the explicit Runge-Kutta pair DOP853
(Dormand-Prince, order 8 with an order-5 error estimate), adaptive, its step capped at
``dt``. Why not a symplectic scheme: a robot's mass matrix depends on q, so its
Hamiltonian is not separable and every symplectic integrator that conserves it in the
long run (implicit midpoint, Gauss collocation) is implicit, a nonlinear solve of M per
step; for the seconds-long runs an analysis needs, a high-order explicit method with
tight tolerances keeps the energy drift far smaller (``docs/analysis.md`` gives the
T3's numbers) at one forward-dynamics evaluation per stage. The energy is reported
with every state, so the drift is always in view.

Batches of initial states integrate together as one system (one shared step size).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .errors import InputError
from .model import Robot
from .result import Result, field
from .rigid_body import forward_dynamics, kinetic_energy, potential_energy
from .notation import quaternion_matrix
from .state import check_budget, joint_state

__all__ = ["Simulation", "simulate", "simulation_steps", "MAX_SIMULATION_STEPS", "configuration_rate", "normalized"]


def configuration_rate(robot: Robot, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``dq/dt`` from the rates: ``qd`` itself on a fixed base; for a floating base the
    root's position moves with its linear velocity turned into the world, ``R v``, and
    its quaternion with ``dq/dt = q (x) (w, 0) / 2`` (body-frame angular velocity w,
    Hamilton product, (x, y, z, w) order).

    Parameters
    ----------
    robot : Robot
    q : ndarray, shape (..., nq)
    qd : ndarray, shape (..., nv)

    Returns
    -------
    ndarray, shape (..., nq)
    """
    if not robot.floating:
        return qd
    R = quaternion_matrix(q[..., 3:7])
    x, y, z, w = np.moveaxis(q[..., 3:7], -1, 0)
    a, b, c = np.moveaxis(qd[..., 3:6], -1, 0)
    dquat = 0.5 * np.stack([w * a + y * c - z * b, w * b + z * a - x * c, w * c + x * b - y * a,
                            -x * a - y * b - z * c], -1)
    return np.concatenate([np.einsum("...ij,...j->...i", R, qd[..., :3]), dquat, qd[..., 6:]], axis=-1)


def normalized(robot: Robot, q: np.ndarray) -> np.ndarray:
    """``q`` with a floating base's quaternion brought back to unit norm (the integrator
    moves it off by its tolerance); ``q`` itself on a fixed base."""
    if not robot.floating:
        return q
    out = np.array(q, dtype=float)
    out[..., 3:7] /= np.linalg.norm(out[..., 3:7], axis=-1, keepdims=True)
    return out


def _torque(robot: Robot, tau, shape) -> np.ndarray:
    """A constant applied force, checked: shape (..., nv) broadcast to ``shape``."""
    arr = np.asarray(tau, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != robot.nv or not np.isfinite(arr).all():
        raise InputError(f"tau must be finite values of shape (..., {robot.nv}), got shape {arr.shape}")
    try:
        return np.broadcast_to(arr, shape)
    except ValueError:
        raise InputError(f"tau has shape {arr.shape}, the rates have shape {shape}") from None


class Simulation(Result):
    """A simulated motion (a result: compares by identity)."""

    t: np.ndarray = field("Times, shape (T,) [s], 0 to the duration in even steps of at most ``dt``.")
    q: np.ndarray = field("Joint values at those times, shape (T, ..., dof) [rad or m].")
    qd: np.ndarray = field("Joint rates at those times, shape (T, ..., dof) [rad/s or m/s].")
    kinetic: np.ndarray = field("Kinetic energy, shape (T, ...) [J].")
    potential: np.ndarray = field("Gravitational potential energy, shape (T, ...) [J], zero at z = 0 of the base frame.")

    @property
    def energy(self) -> np.ndarray:
        """Total mechanical energy, shape (T, ...) [J]."""
        return self.kinetic + self.potential

    @property
    def energy_drift(self) -> np.ndarray:
        """Largest ``|E(t) - E(0)|`` over the run, shape (...) [J]."""
        return np.abs(self.energy - self.energy[0]).max(axis=0)


#: the most output steps (``duration / dt``) one simulation takes
MAX_SIMULATION_STEPS = 10_000_000

TorqueInput = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def simulation_steps(duration: float, dt: float, rtol: float = 1e-10, atol: float = 1e-12) -> int:
    """The output steps of :func:`simulate` for ``duration`` and ``dt`` [s], checked: each
    of them (and the tolerances) finite and > 0, ``dt <= duration``, and at most
    :data:`MAX_SIMULATION_STEPS` steps.

    Raises
    ------
    InputError
        Naming the argument at fault.
    """
    for name, value in (("duration", duration), ("dt", dt), ("rtol", rtol), ("atol", atol)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not np.isfinite(value) or value <= 0:
            raise InputError(f"{name} must be a positive finite number, got {value!r}")
    if dt > duration:
        raise InputError(f"dt ({dt} s) must not exceed the duration ({duration} s)")
    # the output grid ends at the duration exactly, its spacing dt or (where dt does not
    # divide the duration) the next smaller even spacing: never past the duration
    ratio = duration / dt * (1 - 1e-12)
    if not ratio <= MAX_SIMULATION_STEPS:  # also an overflow to inf (1e300 s in steps of 1e-10 s)
        raise InputError(f"duration / dt = {duration:g} s / {dt:g} s = {ratio:.3g} output steps; at most "
                         f"{MAX_SIMULATION_STEPS:,} (MAX_SIMULATION_STEPS)")
    return int(np.ceil(ratio))


def simulate(
    robot: Robot,
    q0,
    qd0=None,
    tau: TorqueInput | np.ndarray | None = None,
    *,
    duration: float = 1.0,
    dt: float = 1e-3,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    gravity: float | None = None,
    payload: float | None = None,
    progress: Callable[[float], None] | None = None,
) -> Simulation:
    """Integrate the robot's motion from ``q0, qd0`` under ``tau``.

    Parameters
    ----------
    robot : Robot
    q0 : array_like, shape (..., nq)
        Initial joint values [rad or m] (a floating base: position and unit quaternion
        first, integrated with :func:`configuration_rate` and renormalised).
    qd0 : array_like, shape (..., nv), optional
        Initial rates [rad/s or m/s]; zero when None.
    tau : callable, array_like or None
        Applied generalized forces [N m or N]: ``tau(t, q, qd)`` returning shape
        (..., dof), a constant array, or None for none (free motion).
    duration : float
        [s], > 0.
    dt : float
        Output spacing and largest integration step [s], > 0; where it does not divide
        the duration, the spacing is the next smaller one that does (the run ends at the
        duration exactly).
    rtol, atol : float
        Tolerances of the adaptive step (relative; absolute in rad, m, rad/s, m/s).
    gravity, payload : float, optional
        As in :func:`cbkit.inverse_dynamics`.
    progress : callable, optional
        Called with the simulated time [s] as the integration advances.

    Returns
    -------
    Simulation

    Raises
    ------
    InputError
        Bad shapes or non-finite values, a non-positive duration or step, a torque
        function that returns the wrong shape, or an integration that fails (the
        message says when).
    """
    from scipy.integrate import solve_ivp

    if robot.loops:  # the tree's free motion would break the loops open: never silently
        raise InputError(f"{robot.name}: has loop closures ({', '.join(l.name for l in robot.loops)}); simulate "
                         "integrates an open tree: use cbkit.loops.simulate_closed (docs/closed-chains.md)")
    q0, qd0, _ = joint_state(robot, q0, qd0)
    steps = simulation_steps(duration, dt, rtol, atol)
    batch = q0.shape[:-1]
    check_budget("duration / dt", steps + 1, 2 * q0.size + 2 * qd0.size + 1)  # the output's q, qd and the solver's copy
    size = int(np.prod(batch, dtype=int)) * robot.nq

    if tau is None:
        def applied(t, q, qd):
            return np.zeros_like(qd)
    elif callable(tau):
        def applied(t, q, qd):
            out = np.asarray(tau(t, q, qd), dtype=float)
            if out.shape != qd.shape or not np.isfinite(out).all():
                raise InputError(f"tau(t, q, qd) must return finite values of shape {qd.shape}, got {out.shape} at t = {t:g} s")
            return out
    else:
        constant = _torque(robot, tau, qd0.shape)

        def applied(t, q, qd):
            return constant

    def rhs(t, y):
        q, qd = normalized(robot, y[:size].reshape(q0.shape)), y[size:].reshape(qd0.shape)
        qdd = forward_dynamics(robot, q, qd, applied(t, q, qd), gravity=gravity, payload=payload)
        if progress is not None:
            progress(t)
        return np.concatenate([configuration_rate(robot, q, qd).ravel(), qdd.ravel()])

    grid = np.linspace(0.0, duration, steps + 1)
    sol = solve_ivp(rhs, (0.0, grid[-1]), np.concatenate([q0.ravel(), qd0.ravel()]), method="DOP853",
                    t_eval=grid, max_step=dt, rtol=rtol, atol=atol)
    if not sol.success:
        raise InputError(f"{robot.name}: the integration failed at t = {sol.t[-1] if len(sol.t) else 0:g} s: {sol.message}")
    T = len(sol.t)
    q = normalized(robot, sol.y[:size].T.reshape((T,) + q0.shape))
    qd = sol.y[size:].T.reshape((T,) + qd0.shape)
    return Simulation(sol.t, q, qd, kinetic_energy(robot, q, qd, payload=payload),
                      potential_energy(robot, q, gravity=gravity, payload=payload))
