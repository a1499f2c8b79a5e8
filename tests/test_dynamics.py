"""Inverse dynamics: Pinocchio's RNEA, the second method, static hand calculations,
Newton-Euler from finite-differenced kinematics, and the thesis formulation by hand."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import cbkit
from cbkit.dynamics import assemble_matrix_system, inverse_dynamics, link_loads
from cbkit.model import Joint, JointType, Link, Robot
from cbkit.sweep import sweep_states
from cbkit.validation.pinocchio_ref import PinocchioReference, reference_dynamics
from tests.helpers import random_states, scaled, tree_states
from tests.outside_models import tensor_of

TOL = 1e-9


def _against_pinocchio(robot, q, qd, qdd):
    p = reference_dynamics(PinocchioReference(robot), q, qd, qdd)
    for method in ("recursive", "matrix"):
        d = inverse_dynamics(robot, q, qd, qdd, method=method)
        assert scaled(d.tau, p.tau) < TOL, method
        assert scaled(d.forces[:, p.joints], p.forces) < TOL, method
        assert scaled(d.moments[:, p.joints], p.moments) < TOL, method


def test_bundled_random_states_equal_pinocchio(bundled):
    _against_pinocchio(bundled, *random_states(bundled, 200, 21))


def test_bundled_sweeps_equal_pinocchio(bundled):
    _, _, q, qd, qdd = sweep_states(bundled)
    _against_pinocchio(bundled, q, qd, qdd)


def test_random_chains_equal_pinocchio(random_chain):
    assert any(l.com is not None for l in random_chain.links) or any(l.mu is not None for l in random_chain.links)
    _against_pinocchio(random_chain, *random_states(random_chain, 20, 22))


def test_matrix_and_recursive_agree(random_chain):
    q, qd, qdd = random_states(random_chain, 20, 23)
    for formulation in ("exact", "thesis"):
        a = inverse_dynamics(random_chain, q, qd, qdd, method="matrix", formulation=formulation)
        b = inverse_dynamics(random_chain, q, qd, qdd, method="recursive", formulation=formulation)
        assert scaled(a.forces, b.forces) < 1e-11 and scaled(a.moments, b.moments) < 1e-11
        assert scaled(a.tau, b.tau) < 1e-11


def test_static_tau_is_generalized_gravity(bundled):
    q, _, _ = random_states(bundled, 50, 24)
    zero = np.zeros_like(q)
    ref = PinocchioReference(bundled)
    g = np.array([ref.from_pin(pin.computeGeneralizedGravity(ref.model, ref.data, ref.to_pin(x))) for x in q])
    for method in ("recursive", "matrix"):
        assert scaled(inverse_dynamics(bundled, q, zero, zero, method=method).tau, g) < TOL


def test_scara_first_joint_carries_the_whole_weight():
    """All SCARA axes are vertical: at rest joint 1 holds (21 + 18 + 2 + 2 + 25) kg * 9.81
    = 667.08 N straight up, and no horizontal force, in any pose."""
    robot = cbkit.load_robot("ibm_7576_scara")
    q, _, _ = random_states(robot, 10, 25)
    d = inverse_dynamics(robot, q, np.zeros_like(q), np.zeros_like(q))
    np.testing.assert_allclose(d.forces[:, 0], np.tile([0.0, 0.0, 68 * 9.81], (10, 1)), atol=1e-10)
    # and tau of the vertical prismatic joint 3 is the weight below it: (2 + 2 + 25) kg g
    np.testing.assert_allclose(d.tau[:, 2], 29 * 9.81, rtol=1e-14)


def test_newton_euler_from_finite_differences():
    """An independent check: centre-of-mass accelerations and link angular rates by
    central differences of positions and rotations along q(t), then the Newton-Euler
    sums written out here (no recursion, no derivative matrices, no Pinocchio)."""
    g = np.array([0.0, 0.0, -9.81])
    h = 1e-4
    for seed in range(6):
        robot = cbkit.random_robot(300 + seed)
        q, qd, qdd = (x[0] for x in random_states(robot, 1, seed, spread=1.0))
        traj = [cbkit.forward_kinematics(robot, q + qd * t + 0.5 * qdd * t * t) for t in (-2 * h, -h, 0.0, h, 2 * h)]
        c = np.array([k.com_positions for k in traj])
        R = np.array([k.link_frames[:, :3, :3] for k in traj])
        a_c = (c[3] - 2 * c[2] + c[1]) / h**2

        def omega(i):
            W = ((R[i + 1] - R[i - 1]) / (2 * h)) @ np.swapaxes(R[i], -1, -2)
            return np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], -1)

        w = omega(2)
        alpha = (omega(3) - omega(1)) / (2 * h)
        J = traj[2].positions
        a_ee = (traj[3].positions[-1] - 2 * J[-1] + traj[1].positions[-1]) / h**2
        d = inverse_dynamics(robot, q, qd, qdd)
        for i in range(robot.n):
            F = robot.payload * (a_ee - g)
            M = np.cross(J[-1] - J[i], robot.payload * (a_ee - g))
            for j in range(i, robot.n):
                f = robot.links[j].mass * (a_c[j] - g)
                I = R[2, j] @ tensor_of(robot.links[j].inertia) @ R[2, j].T  # the tests' own tensor (eq. 3.14)
                F = F + f
                M = M + np.cross(c[2, j] - J[i], f) + I @ alpha[j] + np.cross(w[j], I @ w[j])
            np.testing.assert_allclose(d.forces[i], F, atol=2e-5 * max(1, np.abs(F).max()))
            np.testing.assert_allclose(d.moments[i], M, atol=2e-5 * max(1, np.abs(M).max()))


def _two_link() -> Robot:
    link = lambda m, izz: Link(mass=m, inertia=(0.1, 0.1, izz, 0, 0, 0), mu=0.5)  # noqa: E731
    return Robot(
        name="planar 2R",
        joints=(Joint(JointType.R, r=1.0), Joint(JointType.R, r=1.0)),
        links=(link(2.0, 0.3), link(1.0, 0.2)),
        gravity=10.0,
        payload=0.0,
    )


def test_thesis_formulation_by_hand():
    """Planar 2R arm, r1 = r2 = 1 m, mu = 0.5, m = (2, 1) kg, Izz = (0.3, 0.2) kg m^2,
    g = 10 m/s^2, at theta = (0, 0) with rates (1, 1) and accelerations (1, 1).

    Joint accelerations: A1 = 0; A2 = alpha1 z x (1,0,0) - w1^2 (1,0,0) = (-1, 1, 0);
    link 2 turns at 2 rad/s, 2 rad/s^2: A3 = A2 + (0, 2, 0) - 4 (1, 0, 0) = (-5, 3, 0).
    Eq. 3.10: a_1cg = 0.5 (A2 - A1) = (-0.5, 0.5, 0), a_2cg = 0.5 (A3 - A2) = (-2, 1, 0).
    Eq. 3.15-3.16: each link turns at its own joint's rate: N1 = (0, 0, 0.3 * 1),
    N2 = (0, 0, 0.2 * 1).
    Eq. 3.21 link 2: F2 = m2 (a_2cg - g) = (-2, 1, 10);
    eq. 3.22 about J2: M2 = (0.5, 0, 0) x (-2, 1, 10) + N2 = (0, -5, 0.5) + (0, 0, 0.2) = (0, -5, 0.7).
    Link 1: f1 = 2 (-0.5, 0.5, 10) = (-1, 1, 20); F1 = F2 + f1 = (-3, 2, 30);
    M1 = M2 + (1,0,0) x F2 + (0.5,0,0) x f1 + N1
       = (0, -5, 0.7) + (0, -10, 1) + (0, -10, 0.5) + (0, 0, 0.3) = (0, -25, 2.5).
    tau = (M1_z, M2_z) = (2.5, 0.7). (Exact dynamics: link 2's C.G. accelerates at
    (-3, 2, 0) and turns at 2 rad/s^2, so tau_2 = 0.2 * 2 + 0.5 * 1 * 2 = 1.4.)
    """
    robot = _two_link()
    q, qd, qdd = np.zeros(2), np.ones(2), np.ones(2)
    k = cbkit.forward_kinematics(robot, q, qd, qdd)
    np.testing.assert_allclose(k.accelerations[:, :], [[0, 0, 0], [-1, 1, 0], [-5, 3, 0]], atol=1e-14)
    loads = link_loads(robot, k, qd, qdd, formulation="thesis")
    np.testing.assert_allclose(loads.force, [[-1, 1, 20], [-2, 1, 10]], atol=1e-14)  # eq. 3.10, 3.13, 3.21
    np.testing.assert_allclose(loads.moment, [[0, 0, 0.3], [0, 0, 0.2]], atol=1e-14)  # eq. 3.16
    for method in ("recursive", "matrix"):
        d = inverse_dynamics(robot, q, qd, qdd, method=method, formulation="thesis")
        np.testing.assert_allclose(d.forces, [[-3, 2, 30], [-2, 1, 10]], atol=1e-13)
        np.testing.assert_allclose(d.moments, [[0, -25, 2.5], [0, -5, 0.7]], atol=1e-13)
        np.testing.assert_allclose(d.tau, [2.5, 0.7], atol=1e-13)
    exact = inverse_dynamics(robot, q, qd, qdd)
    np.testing.assert_allclose(exact.tau[1], 1.4, atol=1e-13)


def test_matrix_system_has_the_thesis_structure():
    robot = cbkit.load_robot("cincinnati_t3")
    A, b = assemble_matrix_system(robot, robot.home, np.ones(6), np.ones(6))
    assert A.shape == (36, 36) and b.shape == (36,)
    np.testing.assert_allclose(np.linalg.det(A), 1.0, rtol=1e-12)  # block-triangular, unit blocks
    x = np.linalg.solve(A, b).reshape(6, 2, 3)
    d = inverse_dynamics(robot, robot.home, np.ones(6), np.ones(6))
    np.testing.assert_allclose(x[:, 0], d.forces, atol=1e-10)
    np.testing.assert_allclose(x[:, 1], d.moments, atol=1e-10)


def test_overrides_and_batches():
    robot = cbkit.load_robot("space_shuttle_rms")
    q, qd, qdd = random_states(robot, 6, 26)
    d = inverse_dynamics(robot, q.reshape(2, 3, 6), qd.reshape(2, 3, 6), qdd.reshape(2, 3, 6))
    assert d.tau.shape == (2, 3, 6) and d.forces.shape == (2, 3, 6, 3)
    flat = inverse_dynamics(robot, q, qd, qdd)
    np.testing.assert_allclose(d.tau.reshape(6, 6), flat.tau, atol=0)
    heavier = inverse_dynamics(robot, q, 0 * qd, 0 * qdd, gravity=9.81, payload=0.0)
    assert np.abs(heavier.forces[:, 0, 2] - 9.81 * (robot.total_mass - 100.0)).max() < 1e-9


@pytest.mark.parametrize(
    "kwargs, message",
    [({"method": "lagrange"}, "unknown method"), ({"formulation": "magic"}, "unknown formulation")],
)
def test_bad_choice_is_a_clear_error(kwargs, message):
    robot = cbkit.load_robot("cincinnati_t3")
    with pytest.raises(cbkit.InputError, match=message):
        inverse_dynamics(robot, robot.home, np.zeros(6), np.zeros(6), **kwargs)


def test_bad_state_is_a_clear_error():
    robot = cbkit.load_robot("cincinnati_t3")
    with pytest.raises(cbkit.InputError, match="shape"):
        inverse_dynamics(robot, robot.home, np.zeros(5), np.zeros(6))
    with pytest.raises(cbkit.InputError, match="non-finite"):
        inverse_dynamics(robot, robot.home, np.zeros(6), [0, 0, np.inf, 0, 0, 0])


@pytest.mark.parametrize("seed", range(15))
def test_chains_with_fixed_links_equal_pinocchio(seed):
    robot = cbkit.random_robot(600 + seed, n=7, types="RPSF")
    _against_pinocchio(robot, *random_states(robot, 20, seed))
    q, qd, qdd = random_states(robot, 10, seed)
    a = inverse_dynamics(robot, q, qd, qdd, method="matrix")
    b = inverse_dynamics(robot, q, qd, qdd)
    assert scaled(a.moments, b.moments) < 1e-11


def test_thesis_formulation_prismatic_com_follows_eq_3_9():
    """Bendix AA/CNC at h3 = 0 (its lower limit), at rest.

    Eq. 3.9 puts link 3's centre of mass at J3 + mu (J4 - J3) in the current pose; the exact
    formulation keeps it where it is at the reference h3 = 0.305 m, fixed in the sliding
    link. A P link goes h along z3, then r along x', so J4 - J3 = h z3 + r x' and

        c_thesis - c_exact = mu (h z3 + r x') - [(h - h_ref) z3 + mu (h_ref z3 + r x')]
                           = -(1 - mu)(h - h_ref) z3 = -0.5 (0 - 0.305) z3 = 0.1525 z3 [m].

    At rest both formulations are statics (every a_cg and omega zero): the forces are the
    weights carried, equal in both; the moments of joints 1-3 differ by
    (c_thesis - c_exact) x (m3 g e_z), joints 4-6 not at all. And the thesis' moment at
    J3 is the sum of the lever arms: sum_{j>=3} (c_j - J3) x (m_j g e_z) + (J7 - J3) x (m_p g e_z).
    """
    robot = cbkit.load_robot("bendix_aa_cnc")
    k3 = robot.variable_names.index("h3")
    q = robot.home.copy()
    q[k3] = 0.0
    zero = np.zeros(robot.dof)
    thesis = cbkit.inverse_dynamics(robot, q, zero, zero, formulation="thesis")
    exact = cbkit.inverse_dynamics(robot, q, zero, zero, formulation="exact")
    np.testing.assert_allclose(thesis.forces, exact.forces, rtol=0, atol=1e-12)
    kin = cbkit.forward_kinematics(robot, q)
    z3 = kin.frames[2, :3, 2]
    m3, g = robot.links[2].mass, robot.gravity
    assert robot.joints[2].h == pytest.approx(0.305) and robot.links[2].mu == 0.5
    shift = 0.1525 * z3
    delta = np.cross(shift, [0.0, 0.0, m3 * g])
    for i in range(3):
        np.testing.assert_allclose(thesis.moments[i] - exact.moments[i], delta, rtol=0, atol=1e-10)
    np.testing.assert_allclose(thesis.moments[3:], exact.moments[3:], rtol=0, atol=1e-10)
    J = kin.positions
    c = kin.com_positions.copy()
    c[2] = J[2] + 0.5 * (J[3] - J[2])
    weight = lambda m: np.array([0.0, 0.0, m * g])  # noqa: E731
    M3 = sum(np.cross(c[j] - J[2], weight(robot.links[j].mass)) for j in range(2, robot.n))
    M3 = M3 + np.cross(J[-1] - J[2], weight(robot.payload))
    np.testing.assert_allclose(thesis.moments[2], M3, rtol=1e-12, atol=1e-10)


# --------------------------------------------------------------------------------------
# one state and a batch take the same inputs (issue 31.7)
# --------------------------------------------------------------------------------------


def _solo12():
    import warnings

    from cbkit.converters.example_robots import example_robot_urdf
    from cbkit.converters.urdf import from_urdf

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        return from_urdf(example_robot_urdf("solo_description/robots/solo12.urdf"), floating=True)


def _verdict(call):
    """The result of a call, or "refused" when it raises an InputError."""
    try:
        return call()
    except cbkit.InputError:
        return "refused"


def test_one_state_and_a_batch_accept_the_same_quaternions():
    """Quaternions whose norm sits on both sides of the tolerance (1e-6), among them the
    issue's (0, 0, 0, 0.999999): the lean single state, a batch of one, the numpy backend
    and the mass matrix each accept or each refuse, and where they accept they agree."""
    from cbkit.state import QUATERNION_TOLERANCE

    robot = _solo12()
    rng = np.random.default_rng(31)
    x, qd, qdd = cbkit.randomize.random_states(robot, 1, 31)  # a free root's states too
    seen = set()
    for w in [0.999999, 1.000001, 1 - 0.9e-6, 1 + 0.9e-6, 1 - 0.99e-6, 1 - 1.01e-6, 1 + 1.01e-6, 1 - 2e-6, 1.0]:
        for direction in (np.array([0.0, 0.0, 0.0, 1.0]), rng.normal(size=4)):
            q = x[0].copy()
            q[3:7] = w * direction / np.linalg.norm(direction)
            accepted = abs(np.linalg.norm(q[3:7]) - 1.0) <= QUATERNION_TOLERANCE
            seen.add(accepted)
            one = _verdict(lambda: cbkit.rnea(robot, q, qd[0], qdd[0]))
            paths = {"a batch of one": _verdict(lambda: cbkit.rnea(robot, q[None], qd[:1], qdd[:1])[0]),
                     "numpy": _verdict(lambda: cbkit.rnea(robot, q, qd[0], qdd[0], backend="numpy")),
                     "inverse_dynamics": _verdict(lambda: cbkit.inverse_dynamics(robot, q, qd[0], qdd[0]).tau)}
            M = _verdict(lambda: cbkit.mass_matrix(robot, q))
            if not accepted:
                assert isinstance(one, str), (w, "the lean single state took a quaternion the batch refuses")
                for name, v in paths.items():
                    assert isinstance(v, str), (w, name)
                assert isinstance(M, str), w
                continue
            assert not isinstance(one, str) and not isinstance(M, str), w
            for name, v in paths.items():
                assert not isinstance(v, str), (w, name)
                np.testing.assert_allclose(v, one, atol=1e-10 * max(1.0, np.abs(one).max()), err_msg=name)
    assert seen == {True, False}


# --------------------------------------------------------------------------------------
# external wrenches land on the frame they name (issue 31: the wrong-C-B-frame class)
# --------------------------------------------------------------------------------------


def _every_frame(robot):
    """Every frame a user can name: each C-B frame number, each link name, and None is not one."""
    return list(range(1, robot.n + 2)) + [n for n in robot.link_names]


@pytest.mark.parametrize("name", ["cincinnati_t3", "unimate_2000", "tree"])
def test_an_external_wrench_is_the_transpose_of_its_frames_jacobian(name):
    """tau with a wrench w (force, moment about the frame's origin, base axes) on a frame
    is tau without it less J^T w, J the frame origin's Jacobian (local-world-aligned):
    the power of the wrench, F . v_P + M . w. Every C-B frame number and every link name
    of a chain of every joint type and of a tree, one frame at a time, then all at once."""
    if name == "tree":
        from cbkit.converters.urdf import from_urdf
        from tests.urdf_writer import random_tree_urdf

        robot = from_urdf(random_tree_urdf(3).text)
    else:
        robot = cbkit.load_robot(name)
    q, qd, qdd = random_states(robot, 3, 41)
    rng = np.random.default_rng(42)
    base = cbkit.rnea(robot, q, qd, qdd)
    frames = _every_frame(robot)

    def carrier(frame):
        """J of the frame's origin, its angular rows those of the link that carries it (C-B
        frame k: link k - 1; an S joint's tip frame does not turn with phi, its link does)."""
        J = cbkit.jacobian(robot, q, frame=frame, backend="numpy")
        if isinstance(frame, int):
            J[..., 3:, :] = 0.0 if frame == 1 else cbkit.jacobian(robot, q, frame=robot.link_names[frame - 2],
                                                                  backend="numpy")[..., 3:, :]
        return J

    total = {}
    moved = 0
    for frame in frames:
        w = rng.normal(scale=20.0, size=(len(q), 6))
        J = carrier(frame)
        expect = base - np.einsum("sij,si->sj", J, w)
        tau = cbkit.rnea(robot, q, qd, qdd, external={frame: w})
        np.testing.assert_allclose(tau, expect, atol=1e-10 * max(1.0, np.abs(expect).max()), err_msg=str(frame))
        moved += np.abs(tau - base).max() > 1e-6
        total[frame] = w
    assert moved >= len(frames) // 2  # the base and links fixed to it move nothing; most frames do
    J_all = {f: carrier(f) for f in total}
    expect = base - sum(np.einsum("sij,si->sj", J_all[f], w) for f, w in total.items())
    tau = cbkit.rnea(robot, q, qd, qdd, external=total)
    np.testing.assert_allclose(tau, expect, atol=1e-10 * max(1.0, np.abs(expect).max()))


def test_gravity_as_a_vector_is_refused_with_the_reason():
    robot = cbkit.load_robot("cincinnati_t3")
    for call in (lambda: cbkit.gravity_torques(robot, robot.home, gravity=[0, 0, -9.81]),
                 lambda: cbkit.rnea(robot, robot.home, np.zeros(6), np.zeros(6), gravity=np.array([0.0, 9.81, 0.0]))):
        with pytest.raises(cbkit.InputError, match=r"gravity must be one number, a magnitude along -Z .* got \(3,\)"):
            call()
    # a number still works, and 0 is 0
    assert np.abs(cbkit.gravity_torques(robot, robot.home, gravity=0.0)).max() == 0.0


def test_matrix_method_runs_in_chunks_and_equals_the_recursion(monkeypatch):
    import cbkit.dynamics

    monkeypatch.setattr(cbkit.dynamics, "_MATRIX_BYTES", 8 * (6 * 7) ** 2 * 3)  # three states a chunk
    robot = cbkit.random_robot(5, n=7)
    rng = np.random.default_rng(1)
    q = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (2, 5, robot.dof))
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    m = cbkit.inverse_dynamics(robot, q, qd, qdd, method="matrix")
    r = cbkit.inverse_dynamics(robot, q, qd, qdd)
    assert m.forces.shape == (2, 5, robot.n, 3)
    np.testing.assert_allclose(m.moments, r.moments, rtol=0, atol=1e-10 * max(1, np.abs(r.moments).max()))


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
@pytest.mark.parametrize("name", ["cincinnati_t3", "unimate_2000"])
def test_fixed_base_dynamics_do_not_depend_on_where_the_robot_is_mounted(name, backend):
    """A thesis robot mounted by a leading fixed C-B link at 1 m, 1 km and 100 km from the
    base origin (and turned 0.4 rad): tau, the joint forces, the moving links' moments, M
    and FD equal to 1e-12 relative to the robot mounted at 1 m (they used to lose digits
    with the square of the distance: M off by 3e-9, FD by 8e-7 at 100 km); the mount's own
    moment, about the base origin, is the statics of what it carries; frames stay where
    they are."""
    import dataclasses

    base = cbkit.load_robot(name)
    q, qd, qdd = tree_states(base, 30, 8)
    applied = np.random.default_rng(2).normal(size=qd.shape)

    def mounted(d):
        mount = cbkit.Joint(cbkit.JointType.F, theta=0.4, h=0.64 * d, r=0.77 * d)
        return dataclasses.replace(base, joints=(mount,) + base.joints, links=(cbkit.Link(),) + base.links,
                                   settings=cbkit.settings.Settings())  # its [sweep] names variables by number

    def values(robot):
        d = cbkit.inverse_dynamics(robot, q, qd, qdd, backend=backend)
        return (d.tau, d.forces, d.moments[:, 1:], cbkit.mass_matrix(robot, q, backend=backend),
                cbkit.forward_dynamics(robot, q, qd, applied, backend=backend))

    ref = values(mounted(1.0))
    for d in (1e3, 1e5):
        robot = mounted(d)
        for a, b in zip(values(robot), ref):
            assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
        k = cbkit.forward_kinematics(robot, q, backend=backend)
        assert np.abs(k.positions[:, -1, 2] - 0.64 * d).max() < 10.0  # the kinematics keep the placement
        # the mount itself (massless, fixed): its moment about its joint centre, the base
        # origin, is the statics of what it carries, M_0 = M_1 + (J_1 - J_0) x F_1
        w = cbkit.inverse_dynamics(robot, q, qd, qdd, backend=backend)
        statics = w.moments[:, 1] + np.cross(k.positions[:, 1] - k.positions[:, 0], w.forces[:, 1])
        assert np.abs(w.moments[:, 0] - statics).max() <= 1e-12 * np.abs(statics).max()
        one = cbkit.inverse_dynamics(robot, q[3], qd[3], qdd[3], backend=backend)  # one state: the lean path
        for a, b in zip((one.tau, one.forces, one.moments), (w.tau[3], w.forces[3], w.moments[3])):
            assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
