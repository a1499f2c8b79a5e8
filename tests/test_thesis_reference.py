"""The thesis formulation against an independent implementation of the thesis' equations
(tests/thesis_reference.py) and against hand values derived below.

The reference shares no code with ``cbkit.dynamics`` or ``cbkit.kinematics``: its own
shape matrix, its accelerations from finite differences of positions, its own Euler
equation and balance, its generalized forces by virtual work."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
from cbkit.model import Robot
from tests.helpers import BUNDLED, scaled
from tests.outside_models import full_inertia
from tests.thesis_reference import thesis_dynamics

#: the reference's finite differences are good to ~1e-10 of the magnitudes here
TOL = 1e-8


def moving_states(robot: Robot, n: int, seed: int):
    """Seeded poses within the limits; every rate and acceleration non-zero, |x| in
    [0.5, 2] with a random sign."""
    rng = np.random.default_rng(seed)
    lim = robot.limits
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, robot.dof))
    qd, qdd = (rng.choice([-1.0, 1.0], (n, robot.dof)) * rng.uniform(0.5, 2.0, (n, robot.dof)) for _ in range(2))
    return q, qd, qdd


def _compare(robot, q, qd, qdd, **kw):
    ref = thesis_dynamics(robot, q, qd, qdd, **kw)
    for method in ("recursive", "matrix"):
        d = cbkit.inverse_dynamics(robot, q, qd, qdd, method=method, formulation="thesis", **kw)
        assert scaled(d.tau, ref.tau) < TOL, (method, scaled(d.tau, ref.tau))
        assert scaled(d.forces, ref.forces) < TOL, method
        assert scaled(d.moments, ref.moments) < TOL, method
    return ref


@pytest.mark.parametrize("name", BUNDLED)
def test_thesis_robots_match_the_reference(name):
    robot = cbkit.load_robot(name)
    assert robot.payload > 0
    ref = _compare(robot, *moving_states(robot, 12, seed=101))
    # the states move every link: the reference's loads are not those of a static pose
    static = thesis_dynamics(robot, moving_states(robot, 12, seed=101)[0], np.zeros((12, robot.dof)),
                             np.zeros((12, robot.dof)))
    assert scaled(static.tau, ref.tau) > 1e-3


@pytest.mark.parametrize("name", BUNDLED)
def test_thesis_robots_with_full_inertia_match_the_reference(name):
    robot = full_inertia(cbkit.load_robot(name), seed=7)
    _compare(robot, *moving_states(robot, 8, seed=102), gravity=9.81, payload=12.0)


@pytest.mark.parametrize("seed", range(8), ids=lambda s: f"seed{s}")
def test_random_chains_match_the_reference(seed):
    """Random R/P/S/F chains, links given by mu or by com, full inertia tensors."""
    robot = cbkit.random_robot(seed, types="RPSF")
    _compare(robot, *moving_states(robot, 6, seed=103 + seed), payload=3.0)


# -- hand values ----------------------------------------------------------------------

def _one_moving(robot: Robot, variable: str, rate: float, acc: float, seed: int, n: int = 5):
    """Seeded random poses with one variable moving, every other at rest."""
    q, _, _ = moving_states(robot, n, seed)
    qd, qdd = np.zeros_like(q), np.zeros_like(q)
    j = robot.variable_names.index(variable)
    qd[:, j], qdd[:, j] = rate, acc
    return q, qd, qdd


def _thesis(robot, q, qd, qdd, **kw):
    return [cbkit.inverse_dynamics(robot, q, qd, qdd, method=m, formulation="thesis", **kw) for m in ("recursive", "matrix")]


@pytest.mark.parametrize("name", BUNDLED)
def test_hand_values_at_rest_carry_the_weight(name):
    """At rest every relative acceleration and every own-joint rate is zero (eq. 3.10,
    3.15-3.20), so eq. 3.21 summed over the links leaves the weights alone: the base
    joint's force is F_1 = (0, 0, (sum m_i + m_payload) g) at any pose. The RMS has no
    gravity: it is given g = 9.81 here."""
    robot = cbkit.load_robot(name)
    q, _, _ = moving_states(robot, 5, seed=104)
    zero = np.zeros_like(q)
    W = (sum(l.mass for l in robot.links) + robot.payload) * 9.81
    for d in _thesis(robot, q, zero, zero, gravity=9.81):
        np.testing.assert_allclose(d.forces[:, 0], np.tile([0.0, 0.0, W], (5, 1)), rtol=1e-13, atol=1e-10)


@pytest.mark.parametrize("name", BUNDLED)
def test_hand_values_last_joint_alone(name):
    """Zero gravity, the last (revolute) joint n alone moving with rate w and
    acceleration a, any pose. Links 1..n-1 are at rest and their two joint centres move
    alike (J_n is fixed), so their loads vanish. With d = J_{n+1} - J_n, whose part
    normal to z_n has length r_n (T_n = Rz Tz(h) Tx(r) ...), link n's C.G. accelerates
    relative to J_n by mu (a z x d - w^2 d_perp) (eq. 3.10) and the payload, at J_{n+1},
    by a z x d - w^2 d_perp; link n turns at w z_n (eq. 3.15-3.16), with diagonal inertia
    N_n = Izz a z. Hence, z . (d x (z x d)) = r_n^2 and z . (d x d_perp) = 0:

        tau_n = (Izz_n + (m_n mu^2 + m_p) r_n^2) a,
        |F_1| = (m_n mu + m_p) r_n sqrt(a^2 + w^4),

    and every other joint carries the same force F_1.
    """
    robot = cbkit.load_robot(name)
    j, link = robot.joints[-1], robot.links[-1]
    assert j.type.value == "R" and link.inertia[3:] == (0.0, 0.0, 0.0)
    w, a = 1.3, -0.7
    q, qd, qdd = _one_moving(robot, robot.variable_names[-1], w, a, seed=105)
    mp, mu, r = robot.payload, link.mu, j.r
    for d in _thesis(robot, q, qd, qdd, gravity=0.0):
        np.testing.assert_allclose(d.tau[:, -1], (link.inertia[2] + (link.mass * mu**2 + mp) * r**2) * a,
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(d.forces[:, 0], axis=-1),
                                   (link.mass * mu + mp) * r * np.hypot(a, w**2), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d.forces, np.repeat(d.forces[:, :1], robot.n, 1), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["cincinnati_t3", "bendix_aa_cnc", "ibm_7576_scara", "unimate_2000"])
def test_hand_values_payload_on_a_zero_length_last_link(name):
    """These four robots' last link has zero length (h_n = r_n = 0: J_{n+1} = J_n at every
    pose), so the payload's relative acceleration A_{n+1} - A_n is zero whatever the
    motion: in the thesis formulation the payload adds its weight alone. Every joint
    force changes by exactly (0, 0, m_p g) against the same robot without payload, at
    random states with every variable moving. (Exact dynamics adds m_p (A_{n+1} - g).)"""
    robot = cbkit.load_robot(name)
    assert robot.joints[-1].h == 0.0 and robot.joints[-1].r == 0.0 and robot.payload == 25.0
    q, qd, qdd = moving_states(robot, 6, seed=106)
    for with_load, without in zip(_thesis(robot, q, qd, qdd), _thesis(robot, q, qd, qdd, payload=0.0)):
        np.testing.assert_allclose(with_load.forces - without.forces,
                                   np.broadcast_to([0.0, 0.0, 25.0 * 9.81], with_load.forces.shape), rtol=0, atol=1e-10)
    exact = cbkit.inverse_dynamics(robot, q, qd, qdd).forces - cbkit.inverse_dynamics(robot, q, qd, qdd, payload=0.0).forces
    assert np.abs(exact[..., 0, :] - [0.0, 0.0, 25.0 * 9.81]).max() > 1.0


@pytest.mark.parametrize("name, variable", [("bendix_aa_cnc", "h3"), ("ibm_7576_scara", "h3")])
def test_hand_values_prismatic_joint_alone(name, variable):
    """Zero gravity, prismatic joint i alone moving (any h', h''). Links before it are at
    rest; links after it translate rigidly, so their relative accelerations, and the
    payload's, are zero (eq. 3.10) and they turn at no rate of their own; link i has no
    rotation (eq. 3.17-3.18) and its C.G. accelerates relative to J_i by mu h'' z_i
    (eq. 3.9-3.10: J_{i+1} - J_i = h z_i for theta = r = 0). So F_i = m_i mu h'' z_i, with
    a zero moment about J_i (the force lies on z_i through J_i), tau_h = m_i mu h'', and
    the joints after i carry nothing. (Exact dynamics: the links after i and the payload
    add their masses times h''.)"""
    robot = cbkit.load_robot(name)
    i = [k for k, j in enumerate(robot.joints) if j.type.value == "P"][0]
    assert robot.joints[i].theta == robot.joints[i].r == 0.0
    hd, hdd = 0.8, 1.7
    q, qd, qdd = _one_moving(robot, variable, hd, hdd, seed=107)
    m, mu = robot.links[i].mass, robot.links[i].mu
    k = cbkit.forward_kinematics(robot, q)
    z = k.frames[:, i, :3, 2]
    for d in _thesis(robot, q, qd, qdd, gravity=0.0):
        np.testing.assert_allclose(d.tau[:, robot.variable_names.index(variable)], m * mu * hdd, rtol=1e-12)
        np.testing.assert_allclose(d.forces[:, i], m * mu * hdd * z, rtol=0, atol=1e-12)
        np.testing.assert_allclose(d.moments[:, i], 0.0, atol=1e-12)
        np.testing.assert_allclose(d.forces[:, i + 1:], 0.0, atol=1e-12)
        np.testing.assert_allclose(d.moments[:, i + 1:], 0.0, atol=1e-12)


def test_hand_values_spherical_phi_alone():
    """Unimate, zero gravity, phi_1 alone moving (rate p, acceleration b), any theta_1.
    Link 1 turns about its body y axis y_b through J_1 (eq. 3.19-3.20: omega = p y_b,
    alpha = b y_b); d = J_2 - J_1 = a (sin phi x' + cos phi z) is normal to y_b with
    |d| = a = 1 m; the links after it translate (frame 2 does not turn with phi, eq.
    2.10), so they and the payload carry nothing. Link 1's C.G., at mu d, accelerates
    relative to J_1 by mu (b y_b x d - p^2 d) and, with the unit isotropic inertia,
    N_1 = b y_b. About J_1: M_1 = N_1 + mu d x m mu (b y_b x d) = (1 + m mu^2 a^2) b y_b.

        tau_phi1 = (M_1 - M_2) . y_b = (1 + 25 * 0.25) b = 7.25 b,   tau_theta1 = M_1 . z_1 = 0,
        |F_1| = m mu a sqrt(b^2 + p^4) = 12.5 sqrt(b^2 + p^4).
    """
    robot = cbkit.load_robot("unimate_2000")
    assert robot.joints[0].a == 1.0 and robot.links[0].mass == 25.0 and robot.links[0].inertia == (1, 1, 1, 0, 0, 0)
    p, b = -0.9, 1.6
    q, qd, qdd = _one_moving(robot, "phi1", p, b, seed=108)
    for d in _thesis(robot, q, qd, qdd, gravity=0.0):
        np.testing.assert_allclose(d.tau[:, 1], 7.25 * b, rtol=1e-12)
        np.testing.assert_allclose(d.tau[:, 0], 0.0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(d.forces[:, 0], axis=-1), 12.5 * np.hypot(b, p**2), rtol=1e-12)
        np.testing.assert_allclose(d.forces[:, 1:], 0.0, atol=1e-12)
        np.testing.assert_allclose(d.moments[:, 1:], 0.0, atol=1e-12)


def test_reference_reproduces_the_hand_values():
    """The reference itself meets the hand values (its finite differences included)."""
    robot = cbkit.load_robot("unimate_2000")
    q, qd, qdd = _one_moving(robot, "phi1", -0.9, 1.6, seed=108)
    ref = thesis_dynamics(robot, q, qd, qdd, gravity=0.0)
    np.testing.assert_allclose(ref.tau[:, 1], 7.25 * 1.6, rtol=1e-9)
    np.testing.assert_allclose(ref.tau[:, 0], 0.0, atol=1e-9)
    bendix = cbkit.load_robot("bendix_aa_cnc")
    q, qd, qdd = _one_moving(bendix, "h3", 0.8, 1.7, seed=107)
    np.testing.assert_allclose(thesis_dynamics(bendix, q, qd, qdd, gravity=0.0).tau[:, 2], 9.0 * 0.5 * 1.7, rtol=1e-9)
