"""Closed chains (cbkit.loops, the Loop model, [[loops]] in robot files): assembly of the
bundled mechanisms against their closed forms, the velocity and acceleration closure
against finite differences, the DOF counts, and the KKT dynamics against a second
algorithm (the reduced equations in the independent coordinates)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import cbkit
from cbkit import loops as L
from cbkit.errors import CBKitError, InputError, ModelError, RobotFileError
from cbkit.model import Loop
from cbkit.robotfile import bundled_mechanisms, robot_from_toml, robot_to_toml

MECHANISMS = ("four_bar", "slider_crank", "five_bar", "delta", "stewart", "cassie_knee")
N = 200


def spatial(kind: str) -> cbkit.Robot:
    """A spatial mechanism closed by a ``kind`` loop (weld, hinge, distance): two R chains
    from the base, long enough that the closure leaves one degree of freedom (the distance
    two), the loop's second frame placed where the first is at home."""
    from cbkit.model import BASE, Frame, Joint, JointType, Link

    deg = math.radians
    lim = (-2 * math.pi, 2 * math.pi)
    a = [Joint(JointType.R, theta=0.3, h=0.2, r=0.3, alpha=deg(90), name="a1", parent=BASE, limits=lim),
         Joint(JointType.R, theta=0.5, r=0.4, alpha=deg(-60), name="a2", limits=lim)]
    rows = [(0.1, 0.3, 90), (0.0, 0.35, -90), (0.05, 0.3, 70), (0.0, 0.25, -80), (0.02, 0.2, 90)]
    nb = {"weld": 5, "hinge": 4, "distance": 1}[kind]
    b = [Joint(JointType.F, r=0.5, name="offset", parent=BASE)] + [
        Joint(JointType.R, theta=0.2 * k - 0.4, h=h, r=r, alpha=deg(al), name=f"b{k + 1}", limits=lim)
        for k, (h, r, al) in enumerate(rows[:nb])]
    links = [Link(mass=1.0 + 0.1 * k, inertia=(0.02, 0.025, 0.015 + 0.001 * k, 0.001, 0.0, 0.002), mu=0.5,
                  name=f"l{k + 1}") for k in range(len(a) + len(b))]
    links[len(a)] = Link(name="offset_link")
    tree = cbkit.Robot(name=f"spatial {kind}", joints=tuple(a + b), links=tuple(links))
    pose = np.eye(4)
    pose[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    pose[:3, 3] = (0.1, 0.05, -0.02)
    HA = cbkit.frame_pose(tree, tree.home, "l2") @ pose
    HB = cbkit.frame_pose(tree, tree.home, tree.link_names[-1])
    second = np.linalg.solve(HB, HA)
    if kind == "distance":
        second[:3, 3] += (0.3, 0.0, 0.1)  # a rod between the two points
    frames = (Frame("a_end", 1, pose), Frame("b_end", tree.n - 1, second))
    length = float(np.linalg.norm((HB @ second)[:3, 3] - HA[:3, 3])) if kind == "distance" else None
    return replace(tree, frames=frames, loops=(Loop("closure", kind, ("a_end", "b_end"), length=length),),
                   actuated={"weld": ("b3",), "hinge": ("a1",), "distance": ("a1", "a2")}[kind])  # away from singular


SPATIAL = ("weld", "hinge", "distance")


def load(name):
    return spatial(name) if name in SPATIAL else cbkit.load_robot(name)


def full(r, qa):
    """Independent coordinates of a mechanism from its actuated values: a floating base's
    seven (at home) first."""
    qa = np.asarray(qa, dtype=float)
    if not r.floating:
        return qa
    return np.concatenate([np.broadcast_to(r.home[:7], qa.shape[:-1] + (7,)), qa], -1)


def full_rates(r, va, base=None):
    """Independent rates from actuated ones: a floating base's six (``base`` or zero) first."""
    va = np.asarray(va, dtype=float)
    if not r.floating:
        return va
    b = np.zeros(va.shape[:-1] + (6,)) if base is None else base
    return np.concatenate([b, va], -1)


# -- the model and the robot files -------------------------------------------------------------

def test_the_mechanisms_are_bundled_apart_from_the_thesis_robots():
    assert bundled_mechanisms() == tuple(sorted(MECHANISMS))
    assert not set(MECHANISMS) & set(cbkit.bundled_robots())
    assert len(cbkit.bundled_robots()) == 5


@pytest.mark.parametrize("name", MECHANISMS)
def test_a_mechanism_file_round_trips(name):
    r = load(name)
    back = robot_from_toml(robot_to_toml(r), name)
    assert back == r and hash(back) == hash(r)
    assert back.loops == r.loops and back.actuated == r.actuated and r.loops


def test_loops_and_actuated_are_part_of_the_identity():
    r = load("four_bar")
    other = replace(r, loops=(Loop("coupler", "hinge", ("coupler_tip", "rocker_tip")),))
    assert other != r and hash(other) != hash(r)
    assert replace(r, actuated=None) != r
    assert replace(r, actuated=None).actuated_variables == (0, 1, 2)
    assert r.actuated_variables == (0,)


def test_a_coupling_round_trips_with_its_offset_in_degrees():
    r = replace(load("five_bar"), loops=load("five_bar").loops + (
        Loop("gear", "coupling", joints=("crank1", "crank2"), ratio=-1.5, offset=math.radians(12.5)),))
    text = robot_to_toml(r)
    assert "offset = 12.5" in text
    assert robot_from_toml(text) == r


@pytest.mark.parametrize("kwargs, key", [
    (dict(type="ball", frames=("a", "b")), "type"),
    (dict(type="point", frames=("a", "a")), "frames"),
    (dict(type="point", frames=("a",)), "frames"),
    (dict(type="distance", frames=("a", "b")), "length"),
    (dict(type="distance", frames=("a", "b"), length=-1.0), "length"),
    (dict(type="distance", frames=("a", "b"), length=float("nan")), "length"),
    (dict(type="point", frames=("a", "b"), length=1.0), "length"),
    (dict(type="coupling", joints=("a", "b"), ratio=0.0), "ratio"),
    (dict(type="coupling", joints=("a", "b"), ratio=float("inf")), "ratio"),
    (dict(type="coupling", frames=("a", "b")), "joints"),
    (dict(type="point", frames=("a", "b"), ratio=2.0), "ratio"),
])
def test_a_bad_loop_is_refused_naming_it_and_the_key(kwargs, key):
    with pytest.raises(ModelError) as exc:
        Loop("bad_loop", **kwargs)
    assert "loop 'bad_loop'" in str(exc.value)
    assert key in {k for k, _ in exc.value.problems}


def test_every_problem_of_a_loop_is_collected():
    with pytest.raises(ModelError) as exc:
        Loop("x", "distance", frames=("a", "a"), length=0.0, ratio=3.0)
    assert {k for k, _ in exc.value.problems} == {"frames", "length", "ratio"}


@pytest.mark.parametrize("loop, words", [
    (Loop("c", "point", ("coupler_tip", "nowhere")), ["loop 'c'", "'nowhere'", "neither a named frame nor a link"]),
    (Loop("c", "point", ("coupler_tip", "coupler_link")), ["loop 'c'", "both on link 'coupler_link'"]),
    (Loop("c", "coupling", joints=("crank", "theta9")), ["loop 'c'", "'theta9'"]),
])
def test_a_loop_the_robot_cannot_hold_is_refused(loop, words):
    with pytest.raises(ModelError) as exc:
        replace(load("four_bar"), loops=(loop,))
    for w in words:
        assert w in str(exc.value)


def test_two_loops_of_one_name_and_a_bad_actuated_joint_are_refused():
    r = load("four_bar")
    with pytest.raises(ModelError, match="two loops are named 'coupler'"):
        replace(r, loops=r.loops * 2)
    with pytest.raises(ModelError, match="'ground' is not a movable joint"):
        replace(r, actuated=("ground",))
    with pytest.raises(ModelError, match="names a joint twice"):
        replace(r, actuated=("crank", "crank"))


def test_a_robot_file_with_a_bad_loop_names_the_file_the_loop_and_the_key():
    text = robot_to_toml(load("four_bar")).replace('"rocker_tip",\n]', '"rocker_tipp",\n]')
    with pytest.raises(RobotFileError) as exc:
        robot_from_toml(text, "bad.toml")
    assert "bad.toml" in str(exc.value) and "loop 'coupler'" in str(exc.value) and "'rocker_tipp'" in str(exc.value)
    text = robot_to_toml(load("four_bar")).replace('type = "point"', 'type = "ball"\nlenght = 2')
    with pytest.raises(RobotFileError) as exc:
        robot_from_toml(text, "bad.toml")
    assert len(exc.value.problems) == 2 and all("loop 'coupler'" in p for p in exc.value.problems)
    for bad in ('[actuated]\njoints = "crank"\n', '[actuated]\nmotors = ["crank"]\n', 'loops = 3\n'):
        body = robot_to_toml(load("four_bar")).split("[[loops]]")[0] if "loops" in bad else robot_to_toml(
            load("four_bar")).split("[actuated]")[0]
        with pytest.raises(RobotFileError):
            robot_from_toml(bad + body if bad.startswith("loops") else body + bad, "bad.toml")


# -- assembly against the closed forms -----------------------------------------------------------

def freudenstein(a, b, c, d, t2):
    """The rocker angle t4 of the open four-bar, both branches of Freudenstein's equation
    K1 cos t4 - K2 cos t2 + K3 = cos(t2 - t4) (Freudenstein 1955)."""
    K1, K2, K3 = d / a, d / c, (a * a - b * b + c * c + d * d) / (2 * a * c)
    A = np.cos(t2) - K1 - K2 * np.cos(t2) + K3
    B = -2 * np.sin(t2)
    C = K1 - (K2 + 1) * np.cos(t2) + K3
    disc = np.sqrt(B * B - 4 * A * C)
    return 2 * np.arctan2(-B - disc, 2 * A), 2 * np.arctan2(-B + disc, 2 * A)


def wrapped(x):
    return np.angle(np.exp(1j * x))


def test_four_bar_assembles_to_freudensteins_angle():
    r = load("four_bar")
    t2 = np.random.default_rng(1).uniform(-np.pi, np.pi, (N, 1))
    q, res = L.assemble(r, t2, return_residual=True)
    assert res.max() <= 1e-12 and np.abs(L.closure_residual(r, q)).max() <= 1e-12
    a, b, c, d = 0.1, 0.35, 0.3, 0.4
    t4 = q[:, 2]
    K1, K2, K3 = d / a, d / c, (a * a - b * b + c * c + d * d) / (2 * a * c)
    assert np.abs(K1 * np.cos(t4) - K2 * np.cos(t2[:, 0]) + K3 - np.cos(t2[:, 0] - t4)).max() < 1e-10
    branches = np.stack(freudenstein(a, b, c, d, t2[:, 0]), -1)
    assert np.abs(wrapped(t4[:, None] - branches)).min(-1).max() < 1e-10  # one of the two modes, from home
    # each assembly mode, reached from a guess near it (the closed form's pose, 0.05 rad off)
    for mode in (0, 1):
        t4m = branches[:, mode]
        B = a * np.stack([np.cos(t2[:, 0]), np.sin(t2[:, 0])], -1)
        C = np.stack([d + c * np.cos(t4m), c * np.sin(t4m)], -1)
        t3 = np.arctan2(C[:, 1] - B[:, 1], C[:, 0] - B[:, 0])
        guess = np.stack([t2[:, 0], t3 - t2[:, 0] + 0.05, t4m - 0.05], -1)
        qm = L.assemble(r, t2, guess=guess)
        assert np.abs(wrapped(qm[:, 2] - t4m)).max() < 1e-10
        assert np.abs(wrapped(qm[:, 1] - (t3 - t2[:, 0]))).max() < 1e-10


def test_follow_keeps_the_assembly_mode_and_assembly_modes_finds_both_of_freudensteins():
    """loops.follow from the home pose through a whole crank turn in jumps of 170 deg stays
    on the home's branch of Freudenstein's equation (closed form, 1e-10), where a Newton
    solve from the previous pose need not; assembly_modes finds both branches, the current
    pose first, and nothing else."""
    r = load("four_bar")
    a, b, c, d = 0.1, 0.35, 0.3, 0.4
    q = r.home.copy()
    home = int(np.argmin([abs(wrapped(q[2] - t)) for t in freudenstein(a, b, c, d, q[0])]))
    for t in q[0] + np.radians(170.0) * np.arange(1, 5):
        q, followed = L.follow(r, q, [t])
        assert followed and abs(wrapped(q[0] - t)) < 1e-12
        assert abs(wrapped(q[2] - freudenstein(a, b, c, d, t)[home])) < 1e-10
    modes = L.assembly_modes(r, q)
    assert len(modes) == 2 and L.pose_distance(r, modes[0], q) == 0.0
    t4 = sorted(wrapped(m[2]) for m in modes)
    assert np.allclose(t4, sorted(wrapped(np.array(freudenstein(a, b, c, d, q[0])))), atol=1e-10)
    assert L.held_variables(r) == (0,) and L.held_rates(r) == (0,)


def test_slider_crank_assembles_to_its_closed_form():
    r = load("slider_crank")
    t = np.random.default_rng(2).uniform(-np.pi, np.pi, (N, 1))
    q, res = L.assemble(r, t, return_residual=True)
    assert res.max() <= 1e-12
    a, b = 0.1, 0.3
    root = np.sqrt(b * b - (a * np.sin(t[:, 0])) ** 2)
    x = a * np.cos(t) + np.stack([root, -root], -1)  # the two assembly modes
    assert np.abs(q[:, 2:3] - x).min(-1).max() < 1e-10
    rod = np.arctan2(-a * np.sin(t[:, 0]), x[:, 0] - a * np.cos(t[:, 0])) - t[:, 0]
    q = L.assemble(r, t, guess=np.stack([t[:, 0], rod + 0.02, x[:, 0] - 0.01], -1))  # the slider on the right
    assert np.abs(q[:, 2] - x[:, 0]).max() < 1e-10


def test_five_bar_assembles_to_the_circle_intersection():
    r = load("five_bar")
    l1, l2, d = 0.15, 0.25, 0.1
    rng = np.random.default_rng(3)
    t = r.home[[0, 3]] + rng.uniform(-0.4, 0.4, (N, 2))
    q, res = L.assemble(r, t, return_residual=True)
    assert res.max() <= 1e-12
    A1 = l1 * np.stack([np.cos(t[:, 0]), np.sin(t[:, 0])], -1)
    A2 = np.array([d, 0]) + l1 * np.stack([np.cos(t[:, 1]), np.sin(t[:, 1])], -1)
    m, half = (A1 + A2) / 2, np.linalg.norm(A2 - A1, axis=-1) / 2
    e = (A2 - A1) / (2 * half[:, None])
    P = m + np.sqrt(l2 ** 2 - half ** 2)[:, None] * np.stack([-e[:, 1], e[:, 0]], -1)  # the home's (upper) mode
    tip = cbkit.frame_pose(r, q, "tip")[:, :2, 3]
    assert np.abs(tip - P).max() < 1e-10


def test_four_bar_direct_kinematic_singularity_measure_is_the_transmission_angles_sine():
    """Type II: J_p's singular values multiply to b c |sin mu|, mu the transmission angle
    between coupler and rocker, by the cosine rule from the crank angle alone (closed
    form); zero at the toggle, where they align."""
    r = load("four_bar")
    a, b, c, d = 0.1, 0.35, 0.3, 0.4
    for t in np.random.default_rng(11).uniform(-np.pi, np.pi, 20):
        q = L.assemble(r, [t])
        f2 = a * a + d * d - 2 * a * d * np.cos(t)
        mu = np.arccos((b * b + c * c - f2) / (2 * b * c))
        s = L.singularities(r, q)
        assert len(s.passive) == 2 and abs(np.prod(s.passive) - b * c * abs(np.sin(mu))) < 1e-12


def test_slider_crank_inverse_kinematic_singularity_measure_is_the_slider_speed():
    """Type I: the mechanism Jacobian at the slider is its speed per crank rate: with
    x = a cos t + m sqrt(b^2 - a^2 sin^2 t) in the assembly mode m = +-1,
    |dx/dt| = a |sin t| |1 + m a cos t / sqrt(b^2 - a^2 sin^2 t)| (closed form), zero at
    the dead centres t = 0, pi."""
    r = load("slider_crank")
    a, b = 0.1, 0.3
    for t in [0.0, np.pi, *np.random.default_rng(12).uniform(-np.pi, np.pi, 20)]:
        q = L.assemble(r, [t])
        root = np.sqrt(b * b - (a * np.sin(t)) ** 2)
        m = np.sign(q[2] - a * np.cos(t))  # the mode the assembly reached
        s = L.singularities(r, q, frame="slider_link")
        speed = a * abs(np.sin(t)) * abs(1 + m * a * np.cos(t) / root)
        assert s.frame == "slider_link" and len(s.mechanism) == 1 and abs(s.mechanism[0] - speed) < 1e-12


def test_singularities_follow_and_modes_take_one_pose_and_finite_values():
    r = load("four_bar")
    with pytest.raises(InputError, match="one pose"):
        L.singularities(r, np.stack([r.home, r.home]))
    with pytest.raises(InputError, match="one pose"):
        L.assembly_modes(r, np.stack([r.home, r.home]))
    for target in ([1.0, 2.0], [np.nan], [[1.0]]):
        with pytest.raises(InputError, match="finite held values"):
            L.follow(r, r.home, target)
    with pytest.raises(InputError):
        L.follow(r, [np.inf, 0.0, 0.0], [1.0])


def delta_ik(p):
    """Clavel's Delta: arm angles for platform points p (..., 3), closed form: per arm
    A cos t + B sin t = C in the arm's vertical plane, the elbow-out root."""
    RB, RP, LA, LB = 0.2, 0.05, 0.2, 0.45
    out = []
    for k in range(3):
        az = math.radians(120.0 * k)
        u = np.array([math.cos(az), math.sin(az), 0.0])
        D = p + (RP - RB) * u
        A, B = D @ u, D[..., 2]
        C = (LA ** 2 + np.sum(D * D, -1) - LB ** 2) / (2 * LA)
        out.append(np.arctan2(B, A) - np.arccos(C / np.hypot(A, B)))
    return np.stack(out, -1)


def test_delta_assembles_to_clavels_inverse_kinematics():
    r = load("delta")
    rng = np.random.default_rng(4)
    p = np.array([0.0, 0.0, -0.35]) + rng.uniform(-1, 1, (N, 3)) * [0.12, 0.12, 0.08]
    theta = delta_ik(p)
    assert np.isfinite(theta).all()
    q, res = L.assemble(r, theta, return_residual=True)
    assert res.max() <= 1e-12
    assert np.abs(cbkit.frame_pose(r, q, "platform")[:, :3, 3] - p).max() < 1e-10
    assert np.abs(delta_ik(q[:, [1, 2, 0]]) - q[:, list(r.actuated_variables)]).max() < 1e-10


def stewart_points(r, q):
    """Base points b_i (the legs' universal-joint centres) and platform points in the base frame."""
    b = np.stack([cbkit.frame_pose(r, q, f"cross{i}")[..., :3, 3] for i in range(1, 7)], -2)
    p = np.stack([cbkit.frame_pose(r, q, f"top{i}")[..., :3, 3] for i in range(1, 7)], -2)
    return b, p


def test_stewart_assembles_to_the_leg_lengths():
    from scipy.spatial.transform import Rotation

    r = load("stewart")
    rng = np.random.default_rng(5)
    b0, p0 = stewart_points(r, r.home)
    c0 = np.array([0.0, 0.0, 0.6])
    Rt = Rotation.from_rotvec(rng.uniform(-0.15, 0.15, (N, 3))).as_matrix()
    t = rng.uniform(-0.08, 0.08, (N, 3))
    target = c0 + t[:, None, :] + np.einsum("nij,kj->nki", Rt, p0 - c0)  # the platform points at the pose
    lengths = np.linalg.norm(target - b0, axis=-1)  # the closed-form inverse kinematics
    q, res = L.assemble(r, lengths, return_residual=True)
    assert res.max() <= 1e-12
    b, p = stewart_points(r, q)
    assert np.abs(np.linalg.norm(p - b, axis=-1) - lengths).max() < 1e-10
    assert np.abs(p - target).max() < 1e-9  # forward kinematics: the pose near home


def test_an_input_out_of_reach_names_the_loop_and_its_residual():
    r = load("stewart")
    lengths = r.home[list(r.actuated_variables)].copy()
    lengths[3] = 3.0  # one leg far longer than the others reach
    with pytest.raises(L.AssemblyError, match=r"loop 'leg\d': residual [0-9.e-]+ \(m or rad\)") as exc:
        L.assemble(r, lengths)
    assert isinstance(exc.value, CBKitError)
    r = load("five_bar")
    with pytest.raises(InputError, match="q_actuated must be finite values of shape"):
        L.assemble(r, [0.0, np.nan])
    with pytest.raises(InputError):
        L.assemble(r, [0.0])


def test_a_mechanism_with_no_freedom_left_is_named():
    r = load("five_bar")
    assert L.mechanism_problems(r) == []
    locked = replace(r, loops=r.loops + (Loop("lock", "coupling", joints=("crank1", "crank2"), ratio=1.0,
                                                offset=float(r.home[2] - r.home[0])),
                                           Loop("lock2", "coupling", joints=("crank1", "distal1"), ratio=1.0,
                                                offset=float(r.home[1] - r.home[0]))), actuated=("crank1",))
    problems = L.mechanism_problems(locked)
    assert len(problems) == 1 and "loop 'lock2'" in problems[0] and "every degree of freedom" in problems[0]


# -- degrees of freedom ------------------------------------------------------------------------------

@pytest.mark.parametrize("name, grubler, mobility, redundant", [
    ("four_bar", 0, 1, ("coupler.z",)), ("slider_crank", 0, 1, ("wrist_pin.z",)), ("five_bar", 1, 2, ("tip.z",)),
    ("delta", 3, 3, ()), ("stewart", 6, 6, ()), ("weld", 1, 1, ()), ("hinge", 1, 1, ()), ("distance", 2, 2, ())])
def test_dof_by_grubler_and_by_rank(name, grubler, mobility, redundant):
    dof = L.degrees_of_freedom(load(name))
    assert (dof.grubler, dof.mobility, dof.redundant) == (grubler, mobility, redundant)


def test_the_planar_four_bar_with_a_hinge_is_overconstrained_in_space():
    r = load("four_bar")
    hinge = replace(r, loops=(Loop("coupler", "hinge", ("coupler_tip", "rocker_tip")),))
    dof = L.degrees_of_freedom(hinge)
    assert (dof.grubler, dof.mobility, dof.rank) == (-2, 1, 2)
    assert dof.redundant == ("coupler.z", "coupler.rx", "coupler.ry")
    q = L.assemble(hinge, [0.3])
    assert np.abs(L.closure_residual(hinge, q)).max() < 1e-12


# -- velocity and acceleration closure by finite differences --------------------------------------

@pytest.mark.parametrize("name", MECHANISMS + SPATIAL)
def test_velocity_and_acceleration_closure_by_finite_differences(name):
    r = load(name)
    rng = np.random.default_rng(6)
    act = list(r.actuated_variables)
    qa = r.home[act] + rng.uniform(-0.02, 0.02, (5, len(act)))
    qda = rng.uniform(-1, 1, qa.shape)
    q = L.assemble(r, full(r, qa))
    qd = L.velocity_closure(r, q, full_rates(r, qda))
    assert np.abs(np.einsum("nij,nj->ni", L.closure_jacobian(r, q), qd)).max() < 1e-12
    h = 1e-6
    qp, qm = L.assemble(r, full(r, qa + h * qda), guess=q), L.assemble(r, full(r, qa - h * qda), guess=q)
    dq = (qp - qm) / (2 * h)
    assert np.abs(dq[:, 7:] - qd[:, 6:] if r.floating else dq - qd).max() < 1e-6 * max(1.0, np.abs(qd).max())
    # acceleration: d/dt qd along the path with qdd_a = 0 (the path qa + t qda)
    qdd = L.acceleration_closure(r, q, qd, full_rates(r, np.zeros_like(qda)))
    vp, vm = L.velocity_closure(r, qp, full_rates(r, qda)), L.velocity_closure(r, qm, full_rates(r, qda))
    assert np.abs((vp - vm) / (2 * h) - qdd).max() < 1e-5 * max(1.0, np.abs(qdd).max())
    # the residual's derivative along qd is J_c qd on the closed mechanism
    dr = (L.closure_residual(r, qp) - L.closure_residual(r, qm)) / (2 * h)
    assert np.abs(dr).max() < 1e-8


@pytest.mark.parametrize("name", MECHANISMS)
def test_mechanism_jacobian_by_finite_differences(name):
    r = load(name)
    act = list(r.actuated_variables)
    q = r.home
    Jm = L.mechanism_jacobian(r, q, frame=r.link_names[-1])
    assert Jm.shape == (6, len(act) + (6 if r.floating else 0))
    h = 1e-6
    for k in range(len(act)):
        e = np.zeros(len(act))
        e[k] = h
        qp, qm = L.assemble(r, full(r, q[act] + e), guess=q), L.assemble(r, full(r, q[act] - e), guess=q)
        Hp, Hm = cbkit.frame_pose(r, qp, r.link_names[-1]), cbkit.frame_pose(r, qm, r.link_names[-1])
        assert np.abs((Hp[:3, 3] - Hm[:3, 3]) / (2 * h) - Jm[:3, k + (6 if r.floating else 0)]).max() < 1e-6


# -- dynamics --------------------------------------------------------------------------------------

def states(r, n, seed, spread=0.02):
    rng = np.random.default_rng(seed)
    act = list(r.actuated_variables)
    qa = r.home[act] + rng.uniform(-spread, spread, (n, len(act)))
    q = L.assemble(r, full(r, qa))
    qd = L.velocity_closure(r, q, full_rates(r, rng.uniform(-1, 1, qa.shape), rng.uniform(-1, 1, (n, 6))))
    tau = rng.uniform(-1, 1, (n, r.nv))
    return q, qd, tau


def reduced_dynamics(r, q, qd, tau):
    """A second algorithm: the equations of motion in the independent coordinates,
    qdd = S qdd_a + s0 with (S^T M S) qdd_a = S^T (tau - b - M s0)."""
    out = []
    for i in range(len(q)):
        Jc = L.closure_jacobian(r, q[i])
        S = L._rate_map(r, Jc)
        s0 = L.acceleration_closure(r, q[i], qd[i], np.zeros(S.shape[1]))
        M = cbkit.mass_matrix(r, q[i])
        b = cbkit.bias_forces(r, q[i], qd[i])
        qdd_a = np.linalg.solve(S.T @ M @ S, S.T @ (tau[i] - b - M @ s0))
        out.append(S @ qdd_a + s0)
    return np.array(out)


@pytest.mark.parametrize("name", MECHANISMS + SPATIAL)
def test_constrained_forward_dynamics_against_the_reduced_equations(name):
    r = load(name)
    q, qd, tau = states(r, 20, 7)
    d = L.constrained_forward_dynamics(r, q, qd, tau)
    ref = reduced_dynamics(r, q, qd, tau)
    assert np.abs(d.qdd - ref).max() < 1e-9 * max(1.0, np.abs(ref).max())
    Jc = L.closure_jacobian(r, q)
    M, b = cbkit.mass_matrix(r, q), cbkit.bias_forces(r, q, qd)
    lhs = np.einsum("nij,nj->ni", M, d.qdd) + b + np.einsum("nji,nj->ni", Jc, d.forces)
    assert np.abs(lhs - tau).max() < 1e-9 * max(1.0, np.abs(tau).max())
    assert np.abs(np.einsum("nij,nj->ni", Jc, d.qdd) + L.closure_bias(r, q, qd)).max() < 1e-9
    red = [i for i, nm in enumerate(L.equation_names(r)) if nm in L.degrees_of_freedom(r).redundant]
    assert np.abs(d.forces[:, red]).max(initial=0.0) < 1e-9  # least norm: nothing along a redundant equation


@pytest.mark.parametrize("name", ["four_bar", "weld", "hinge", "distance"])
def test_loop_forces_are_the_wrench_on_the_first_frame_in_its_axes(name):
    """The wrench (F, M) a loop reports, on its first frame A at A's origin in A's axes, and
    its opposite on B at B's origin, do the virtual work of the constraint force -J_c^T f."""
    r = load(name)
    q, qd, tau = states(r, 5, 8)
    d = L.constrained_forward_dynamics(r, q, qd, tau)
    loop = r.loops[0]
    w = L.loop_forces(r, q, d.forces)[loop.name]
    assert w.shape == (5, 6) and np.abs(w).max() > 1e-3
    RA = cbkit.frame_pose(r, q, loop.frames[0])[:, :3, :3]
    F, M = np.einsum("nij,nj->ni", RA, w[:, :3]), np.einsum("nij,nj->ni", RA, w[:, 3:])
    JA, JB = (cbkit.jacobian(r, q, frame=f) for f in loop.frames)
    gen = (np.einsum("nji,nj->ni", JA[:, :3], F) + np.einsum("nji,nj->ni", JA[:, 3:], M)
           - np.einsum("nji,nj->ni", JB[:, :3], F) - np.einsum("nji,nj->ni", JB[:, 3:], M))
    assert np.abs(gen + np.einsum("nji,nj->ni", L.closure_jacobian(r, q), d.forces)).max() < 1e-10
    if loop.type == "hinge":
        assert not w[:, 5].any()  # no moment about the hinge's axis
    if loop.type == "point":
        assert not w[:, 3:].any()


@pytest.mark.parametrize("name", ["four_bar", "five_bar", "delta", "stewart", "weld", "distance"])
def test_parallel_inverse_dynamics_reproduces_the_motion_and_the_power(name):
    r = load(name)
    rng = np.random.default_rng(9)
    act = list(r.actuated_variables)
    qa0, qda, qdda = r.home[act], rng.uniform(-1, 1, len(act)), rng.uniform(-1, 1, len(act))
    q = L.assemble(r, qa0)
    qd = L.velocity_closure(r, q, qda)
    qdd = L.acceleration_closure(r, q, qd, qdda)
    tau, f = L.parallel_inverse_dynamics(r, q, qd, qdd)
    passive = [i for i in range(r.nv) if i not in act]
    assert not tau[passive].any()
    d = L.constrained_forward_dynamics(r, q, qd, tau)
    assert np.abs(d.qdd - qdd).max() < 1e-9 * max(1.0, np.abs(qdd).max())
    assert np.abs(d.forces - f).max() < 1e-9 * max(1.0, np.abs(f).max())
    # power balance: the actuated power tau_a . qd_a is dE/dt, computed exactly and apart from the
    # bias forces parallel_inverse_dynamics uses: dKE/dt = qd^T M qdd + 1/2 qd^T Mdot qd, with
    # Mdot qd = d(M(q) qd)/dq qd from the derivatives of the RNEA at rest without gravity
    # (tau = M(q) a at a = qd), and dPE/dt = g m (J_com qd)_z from the centre-of-mass Jacobian
    power, dE = tau[act] @ qd[act], _energy_rate(r, q, qd, qdd)
    assert abs(dE - power) <= 1e-9 * max(1.0, abs(power)), (dE, power)
    assert abs(power) > 1e-4  # a motion that does work (the four-bar 2.8e-4 W)


def _energy_rate(r, q, qd, qdd) -> float:
    """dE/dt of the tree at (q, qd, qdd), exact (no finite difference)."""
    from cbkit.derivatives import rnea_derivatives

    assert not getattr(r, "payload", 0.0)
    M = cbkit.mass_matrix(r, q)
    dtau_dq, _ = rnea_derivatives(replace(r, gravity=0.0), q, np.zeros_like(qd), qd)
    Mdot_qd = dtau_dq @ qd
    com_rate = cbkit.com_jacobian(r, q) @ qd
    return float(qd @ M @ qdd + 0.5 * qd @ Mdot_qd + r.gravity * r.total_mass * com_rate[2])


def test_the_exact_energy_rate_is_a_finite_difference_of_the_energy_along_a_path():
    """The test's dE/dt against the energy along q(t) = q0 + qd t + qdd t^2/2 (a tree path:
    the formula holds for any motion), Richardson-extrapolated central differences."""
    r = load("stewart")
    rng = np.random.default_rng(11)
    q0, qd, qdd = r.home + rng.uniform(-0.05, 0.05, r.nq), rng.uniform(-1, 1, r.nv), rng.uniform(-1, 1, r.nv)

    def energy(t):
        qt, vt = q0 + qd * t + qdd * t * t / 2, qd + qdd * t
        return float(cbkit.kinetic_energy(r, qt, vt) + cbkit.potential_energy(r, qt))

    def central(h):
        return (energy(h) - energy(-h)) / (2 * h)

    h = 1e-3
    richardson = (4 * central(h / 2) - central(h)) / 3
    exact = _energy_rate(r, q0, qd, qdd)
    assert abs(exact - richardson) <= 1e-9 * max(1.0, abs(exact)), (exact, richardson)
    assert abs(exact - central(h)) > 10 * abs(exact - richardson)  # the extrapolation is what reaches 1e-9


def test_simulate_closed_holds_the_loop_and_the_energy():
    r = load("four_bar")
    q0 = L.assemble(r, [0.3])
    qd0 = L.velocity_closure(r, q0, [2.0])
    sim = L.simulate_closed(r, q0, qd0, duration=1.0, dt=0.01)
    assert sim.residual.max() < 1e-8 and sim.velocity_residual.max() < 1e-7
    assert sim.energy_drift < 1e-6 * max(1.0, abs(sim.energy[0]))
    assert np.ptp(sim.q[:, 0]) > 0.5  # it moved


def test_a_tree_has_no_loops_to_assemble():
    with pytest.raises(InputError, match="has no loops"):
        L.closure_residual(cbkit.load_robot("cincinnati_t3"), cbkit.load_robot("cincinnati_t3").home)


# -- the command line ---------------------------------------------------------------------------

def test_cbkit_table_lists_the_loops_and_the_actuated_joints():
    from tests.helpers import cli

    res = cli(["table", "four_bar"])
    assert res.returncode == 0
    assert "| coupler | point | coupler_tip - rocker_tip | 3 |" in res.stdout and "actuated: crank" in res.stdout


@pytest.mark.parametrize("edit, words", [
    (('"rocker_tip"', '"rocker_tipp"'), ["loop 'coupler'", "'rocker_tipp' is neither a named frame nor a link"]),
    (('"rocker_tip"', '"coupler_link"'), ["loop 'coupler'", "both on link 'coupler_link'"]),
    (('type = "point"', 'type = "ball"'), ["loop 'coupler'", "key 'type'"]),
])
def test_cbkit_table_on_a_bad_loop_says_one_line_naming_it(tmp_path, edit, words):
    from tests.helpers import cli

    text = robot_to_toml(load("four_bar"))
    head, tail = text.split("[[loops]]")
    path = tmp_path / "four_bar-with-a-bad-loop.toml"
    path.write_text(head + "[[loops]]" + tail.replace(*edit), encoding="utf-8")
    res = cli(["table", path])
    assert res.returncode == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr and str(path) in lines[0]
    for w in words:
        assert w in lines[0]


def test_bad_rates_forces_and_settings_are_input_errors():
    r = load("four_bar")
    q = r.home
    for call in (lambda: L.velocity_closure(r, q, [1.0, 2.0]), lambda: L.velocity_closure(r, q, [np.inf]),
                 lambda: L.acceleration_closure(r, q, np.zeros(3), [[1.0], [2.0]]),
                 lambda: L.constrained_forward_dynamics(r, q, np.zeros(3), [1.0, 2.0]),
                 lambda: L.constrained_forward_dynamics(r, q, np.zeros(3), [np.nan] * 3),
                 lambda: L.parallel_inverse_dynamics(r, q, np.zeros(3), np.zeros(4)),
                 lambda: L.assemble(r, [0.1], tol=0.0), lambda: L.assemble(r, [0.1], tol=float("nan")),
                 lambda: L.assemble(r, [0.1], max_iter=0), lambda: L.assemble(r, [0.1], guess=[0.0, np.nan, 0.0]),
                 lambda: L.degrees_of_freedom(r, np.tile(q, (2, 1)))):
        with pytest.raises(InputError):
            call()


def test_redundant_actuation_takes_the_least_norm_forces():
    """The five-bar (2 DOF) with all four joints actuated: the forces reproduce the motion,
    and adding any combination that does no work on the allowed motions makes them larger."""
    r = replace(load("five_bar"), actuated=None)
    rng = np.random.default_rng(10)
    base = load("five_bar")
    q = L.assemble(base, base.home[list(base.actuated_variables)])
    qd = L.velocity_closure(base, q, rng.uniform(-1, 1, 2))
    qdd = L.acceleration_closure(base, q, qd, rng.uniform(-1, 1, 2))
    tau, _ = L.parallel_inverse_dynamics(r, q, qd, qdd)
    d = L.constrained_forward_dynamics(r, q, qd, tau)
    assert np.abs(d.qdd - qdd).max() < 1e-9 * max(1.0, np.abs(qdd).max())
    Jc = L.closure_jacobian(r, q)
    # the forces that do no work on J_c's null space are J_c^T y: tau is orthogonal to them
    others = Jc.T @ rng.normal(size=(Jc.shape[0], 20))
    assert np.abs(others.T @ tau).max() < 1e-9 * np.linalg.norm(tau) * np.abs(others).max()
    assert all(np.linalg.norm(tau + o) > np.linalg.norm(tau) for o in others.T)


def test_the_tree_simulation_refuses_a_mechanism_and_names_its_loops():
    r = load("four_bar")
    with pytest.raises(InputError, match=r"has loop closures \(coupler\).*simulate_closed"):
        cbkit.simulate(r, r.home, duration=0.1, dt=0.01)
    from tests.helpers import cli

    res = cli(["simulate", "four_bar", "--duration", "0.1"])
    assert res.returncode == 2 and "coupler" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize("what", ["locked", "unassemblable"])
def test_cbkit_table_on_a_mechanism_that_cannot_work_names_the_loop(tmp_path, what):
    from tests.helpers import cli

    r = load("five_bar")
    if what == "locked":
        r = replace(r, loops=r.loops + (Loop("lock", "coupling", joints=("crank1", "crank2"), ratio=1.0,
                                              offset=float(r.home[2] - r.home[0])),
                                        Loop("lock2", "coupling", joints=("crank1", "distal1"), ratio=1.0,
                                             offset=float(r.home[1] - r.home[0]))), actuated=("crank1",))
        words = ["loop 'lock2'", "every degree of freedom"]
    else:  # the distal links too short to meet at home
        r = replace(r, frames=tuple(replace(f, pose=tuple(np.diag([1.0, 1, 1, 1]).ravel()))
                                    if f.name == "tip2" else f for f in r.frames))
        words = ["cannot assemble loop 'tip'", "residual"]
    path = tmp_path / "mechanism.toml"
    path.write_text(robot_to_toml(r), encoding="utf-8")
    res = cli(["table", path])
    assert res.returncode == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0], res.stderr
    for w in words:
        assert w in lines[0]


def test_cassie_knee_assembles_to_the_circle_intersection_of_its_rod():
    """The achilles rod holds the heel on a circle about its pivot on the thigh, and the
    tarsus holds it on a circle about the tarsus joint: the heel is their intersection
    (the home's branch), in the leg's plane, for any pelvis pose."""
    from scipy.spatial.transform import Rotation

    r = load("cassie_knee")
    rng = np.random.default_rng(15)
    act = list(r.actuated_variables)
    qa = r.home[act] + rng.uniform(-0.3, 0.3, (N, 2))
    base = np.concatenate([rng.uniform(-1, 1, (N, 3)), Rotation.random(N, random_state=15).as_quat()], -1)
    q, res = L.assemble(r, np.concatenate([base, qa], -1), return_residual=True)
    assert res.max() <= 1e-12
    P = cbkit.frame_pose(r, q, "pelvis_link")
    local = lambda name: np.einsum("nji,nj->ni", P[:, :3, :3], cbkit.frame_pose(r, q, name)[:, :3, 3] - P[:, :3, 3])[:, :2]
    pivot, joint, heel = local("achilles_rod"), local("tarsus_link"), local("heel")
    h0 = cbkit.frame_pose(r, r.home, "heel")[:3, 3]
    e = np.linalg.norm(np.array(cbkit.frame_pose(r, r.home, "tarsus_link")[:3, 3]) - h0)
    lr = 0.42
    dvec = joint - pivot
    dist = np.linalg.norm(dvec, axis=-1)
    along = (lr ** 2 - e ** 2 + dist ** 2) / (2 * dist)
    off = np.sqrt(lr ** 2 - along ** 2)
    u = dvec / dist[:, None]
    nrm = np.stack([-u[:, 1], u[:, 0]], -1)
    sides = [pivot + along[:, None] * u + s * off[:, None] * nrm for s in (1, -1)]
    w = heel - pivot
    side = np.sign(dvec[:, 0] * w[:, 1] - dvec[:, 1] * w[:, 0])  # +1: the heel on the +nrm side of pivot -> joint
    assert (side == side[0]).all()  # one assembly mode throughout (the home's)
    closed = sides[0] if side[0] > 0 else sides[1]
    assert np.abs(heel - closed).max() < 1e-10
