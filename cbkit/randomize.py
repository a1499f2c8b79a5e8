"""Seeded random C-B robots, for cross-checks and property tests."""

from __future__ import annotations

import numpy as np

from .model import Joint, JointType, Link, Robot, inertia_products
from .state import positive_int, random_source

__all__ = ["random_robot", "random_states"]


def _random_inertia(rng: np.random.Generator) -> tuple[float, ...]:
    """Products-convention inertia of a random physical body (principal moments obeying
    the triangle inequality, rotated by a random rotation)."""
    d = rng.uniform(0.05, 1.0, 3)
    p = np.array([d[1] + d[2], d[0] + d[2], d[0] + d[1]]) / 2  # principal moments of a box-like body
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return inertia_products(Q @ np.diag(p) @ Q.T)


def random_robot(
    rng: np.random.Generator | int,
    n: int | None = None,
    types: str = "RPS",
    gravity: float = 9.81,
) -> Robot:
    """A random open chain of C-B joints with random mass properties.

    Parameters
    ----------
    rng : numpy Generator or int
        The random source, or a seed for ``numpy.random.default_rng``.
    n : int, optional
        Number of joints; random in 2..7 when None.
    types : str
        Joint types to draw from, e.g. ``"RPS"``, ``"RP"`` or ``"RPSF"`` (F: fixed links;
        at least one joint is movable).
    gravity : float
        [m/s^2] along -Z.

    Returns
    -------
    Robot
        Arbitrary alpha and beta, lengths in 0.1..1 m, masses 0.5..10 kg, products of
        inertia, a centre of mass given either by ``mu`` or by an explicit ``com``.
    """
    rng = random_source(rng)
    n = int(rng.integers(2, 8)) if n is None else positive_int("n", n, maximum=100_000)
    deg = np.deg2rad
    joints, links = [], []
    for _ in range(n):
        jtype = JointType(types[int(rng.integers(len(types)))])
        common = dict(alpha=float(rng.uniform(-np.pi, np.pi)), beta=float(rng.uniform(-np.pi, np.pi)))
        if jtype is JointType.F and not any(j.type.nvars for j in joints) and len(joints) == n - 1:
            jtype = JointType.R  # keep one movable joint
        if jtype is JointType.F:
            j = Joint(jtype, theta=float(rng.uniform(-np.pi, np.pi)), h=float(rng.uniform(-0.5, 0.5)),
                      r=float(rng.uniform(0.0, 0.5)), **common)
        elif jtype is JointType.S:
            j = Joint(
                jtype,
                theta=float(rng.uniform(-1, 1)),
                a=float(rng.uniform(0.1, 1.0)),
                phi=float(rng.uniform(-0.5, 0.5)),
                limits=(float(deg(-150)), float(deg(150))),
                phi_limits=(float(deg(-80)), float(deg(80))),
                **common,
            )
        elif jtype is JointType.P:
            h = float(rng.uniform(0.1, 0.8))
            j = Joint(jtype, theta=float(rng.uniform(-np.pi, np.pi)), h=h, r=float(rng.uniform(0.0, 1.0)), limits=(0.0, 1.0), **common)
        else:
            j = Joint(
                jtype,
                theta=float(rng.uniform(-1, 1)),
                h=float(rng.uniform(-0.5, 1.0)),
                r=float(rng.uniform(0.0, 1.0)),
                limits=(float(deg(-170)), float(deg(170))),
                **common,
            )
        if rng.random() < 0.5:
            mass_point = dict(mu=float(rng.uniform(0, 1)), com=None)
        else:
            mass_point = dict(mu=None, com=tuple(float(v) for v in rng.uniform(-0.3, 0.3, 3)))
        links.append(Link(mass=float(rng.uniform(0.5, 10.0)), inertia=_random_inertia(rng), **mass_point))
        joints.append(j)
    return Robot(
        name=f"random-{n}",
        source="cbkit.random_robot",
        joints=tuple(joints),
        links=tuple(links),
        gravity=gravity,
        payload=float(rng.uniform(0.0, 5.0)),
    )


def random_states(robot: Robot, n: int, rng: np.random.Generator | int = 0, spread: float = 2.0
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seeded states of a robot: joint values uniform within their limits, rates and
    accelerations uniform in [-spread, spread]; a floating base's position uniform in
    [-1, 1] m per axis and its quaternion uniform on the unit sphere.

    Parameters
    ----------
    robot : Robot
    n : int
        Number of states.
    rng : numpy Generator or int
    spread : float
        Half-range of the rates [rad/s or m/s] and accelerations [rad/s^2 or m/s^2].

    Returns
    -------
    q : ndarray, shape (n, nq)
    qd, qdd : ndarray, shape (n, nv)
    """
    n = positive_int("n", n, minimum=0)
    rng = random_source(rng)
    lim = robot.limits
    if robot.floating:
        lim = lim.copy()
        lim[:3] = (-1.0, 1.0)
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, robot.nq))
    qd, qdd = rng.uniform(-spread, spread, (n, robot.nv)), rng.uniform(-spread, spread, (n, robot.nv))
    if robot.floating:
        quat = rng.normal(size=(n, 4))
        q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    return q, qd, qdd
