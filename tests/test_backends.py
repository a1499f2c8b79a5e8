"""The compiled kernels and the numpy reference path give the same results (1e-12)."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
from cbkit.dynamics import inverse_dynamics
from tests.helpers import BUNDLED, random_states, scaled

FIELDS = ("frames", "velocities", "accelerations", "frames_dot", "frames_ddot", "frame_angular_velocities",
          "frame_angular_accelerations", "link_frames", "com_positions", "com_velocities", "com_accelerations",
          "angular_velocities", "angular_accelerations")


def _robots():
    return [cbkit.load_robot(n) for n in BUNDLED] + [cbkit.random_robot(800 + s, types="RPSF") for s in range(25)]


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: r.name)
@pytest.mark.parametrize("n_states", [1, 5000])  # serial and two-thread kernels
def test_compiled_equals_reference(robot, n_states):
    q, qd, qdd = random_states(robot, n_states, 51)
    ref = cbkit.forward_kinematics(robot, q, qd, qdd, backend="numpy")
    fast = cbkit.forward_kinematics(robot, q, qd, qdd, backend="compiled")
    for name in FIELDS:
        a, b = getattr(fast, name), getattr(ref, name)
        scale = max(1.0, np.abs(b).max())
        assert np.abs(a - b).max() <= 1e-12 * scale, name
    d_ref = inverse_dynamics(robot, q, qd, qdd, backend="numpy")
    d_fast = inverse_dynamics(robot, q, qd, qdd, backend="compiled")
    for name in ("tau", "forces", "moments"):
        a, b = getattr(d_fast, name), getattr(d_ref, name)
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max()), name


def test_batch_shapes_on_the_compiled_path():
    robot = cbkit.load_robot("unimate_2000")
    q = np.tile(robot.home, (2, 3, 1))
    k = cbkit.forward_kinematics(robot, q, q, q, backend="compiled")
    assert k.frames.shape == (2, 3, 6, 4, 4) and k.link_frames.shape == (2, 3, 5, 4, 4)
    d = inverse_dynamics(robot, q, q, q, backend="compiled", gravity=3.0, payload=1.0)
    assert d.tau.shape == (2, 3, 6) and d.moments.shape == (2, 3, 5, 3)
    ref = inverse_dynamics(robot, q, q, q, backend="numpy", gravity=3.0, payload=1.0)
    np.testing.assert_allclose(d.tau, ref.tau, rtol=0, atol=1e-10)


def test_unknown_backend_is_a_clear_error():
    robot = cbkit.load_robot("cincinnati_t3")
    with pytest.raises(cbkit.InputError, match="unknown backend"):
        cbkit.forward_kinematics(robot, robot.home, backend="gpu")


@pytest.mark.parametrize("robot", _robots()[:12], ids=lambda r: r.name)
def test_end_effector_positions_both_paths(robot):
    from cbkit.workspace import end_effector_positions

    q, _, _ = random_states(robot, 5000, 52)
    a = end_effector_positions(robot, q, backend="compiled")
    b = end_effector_positions(robot, q, backend="numpy")
    assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max())


def test_kernel_layout_is_the_chain_layout():
    """cbkit.chain states the layout once; the kernels index the buffers by the same
    names, which must hold the same values (checked by name, not spelled again here).
    The fields tile a link's block: every row and column belongs to at most one field,
    and every row to one."""
    from cbkit import _kernels, chain
    from cbkit.chain import FIELDS, LAYOUT_CONSTANTS, LINK_ROWS, chain_arrays

    assert {name: getattr(_kernels, name) for name in LAYOUT_CONSTANTS} == \
           {name: getattr(chain, name) for name in LAYOUT_CONSTANTS}
    assert _kernels.MA + 1 == chain.WORK_ROWS  # the kernels' last scratch row
    owner = np.full((LINK_ROWS, 3), "", dtype=object)
    for name, (index, _) in FIELDS.items():
        assert (np.atleast_1d(owner[index]) == "").all(), name  # no two fields share a cell
        owner[index] = name
    assert all((owner[r] != "").any() for r in range(LINK_ROWS))  # no row unused
    assert sorted(chain.JOINT_CODES.values()) == list(range(len(cbkit.JointType)))
    robot = cbkit.load_robot("unimate_2000")
    packed = chain_arrays(robot)
    np.testing.assert_array_equal(packed.field("mass"), [link.mass for link in robot.links])
    np.testing.assert_array_equal(packed.field("inertia"), [link.inertia_matrix for link in robot.links])
    assert chain_arrays(robot) is packed  # built once per robot


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: r.name)
def test_mass_matrix_and_forward_dynamics_both_paths(robot):
    """The compiled CRBA (with the S joint's phi) against M's columns by inverse dynamics,
    and the compiled forward dynamics against numpy's LU solve, with a payload."""
    import dataclasses

    robot = dataclasses.replace(robot, payload=1.5)
    q, qd, tau = random_states(robot, 40, 53)
    M_fast, M_ref = (cbkit.mass_matrix(robot, q, backend=b) for b in ("compiled", "numpy"))
    assert scaled(M_fast, M_ref) <= 1e-12
    a_fast, a_ref = (cbkit.forward_dynamics(robot, q, qd, tau, backend=b) for b in ("compiled", "numpy"))
    # two solves of the same system differ by up to cond(M) times the rounding of M and b
    assert scaled(a_fast, a_ref) <= max(1e-12, 1e-14 * np.linalg.cond(M_ref).max())
    # and forward dynamics inverts inverse dynamics: a backward error, on the scale of M qdd
    residual = np.abs(cbkit.inverse_dynamics(robot, q, qd, a_fast).tau - tau).max()
    assert residual <= 1e-13 * robot.dof * max(1.0, np.abs(M_ref).max() * np.abs(a_fast).max())


@pytest.mark.parametrize("robot", _robots()[:12], ids=lambda r: r.name)
def test_single_state_lean_path_equals_the_batch(robot):
    q, qd, qdd = random_states(robot, 3, 54)
    batch = inverse_dynamics(robot, q, qd, qdd, backend="numpy")
    for s in range(3):
        one = inverse_dynamics(robot, q[s], qd[s], qdd[s])
        for name in ("tau", "forces", "moments"):
            assert scaled(getattr(one, name)[None], getattr(batch, name)[s:s + 1]) <= 1e-12, name
        assert scaled(cbkit.rnea(robot, q[s], qd[s], qdd[s])[None], batch.tau[s:s + 1]) <= 1e-12
    assert scaled(cbkit.rnea(robot, q, qd, qdd), batch.tau) <= 1e-12
    M = cbkit.mass_matrix(robot, q)  # the lean single-state M: the batch's kernel, the same bits
    for s in range(3):
        np.testing.assert_array_equal(cbkit.mass_matrix(robot, q[s]), M[s])
    assert scaled(M, cbkit.mass_matrix(robot, q, backend="numpy")) <= 1e-12
    heavier = cbkit.mass_matrix(robot, q[0], payload=robot.payload + 2.0)  # the override is not dropped
    np.testing.assert_allclose(heavier, cbkit.mass_matrix(robot, q[:1], payload=robot.payload + 2.0)[0], atol=1e-12)
    assert np.abs(heavier - M[0]).max() > 1e-3
    for bad in (np.full(robot.dof, np.nan), np.zeros(robot.dof + 1)):
        with pytest.raises(cbkit.InputError):
            cbkit.mass_matrix(robot, bad)


def test_lean_path_falls_back_to_the_checks():
    """What the lean path does not take (lists, ints, views, wrong lengths, NaN, overrides)
    goes through the checked path: same numbers or the same clear error."""
    robot = cbkit.load_robot("cincinnati_t3")
    q, qd, qdd = (np.linspace(0.1, 0.6, 6) * k for k in (1.0, 2.0, 3.0))
    ref = inverse_dynamics(robot, q, qd, qdd, backend="numpy").tau
    wide = np.zeros((6, 2))
    wide[:, 0] = q  # a strided view
    for args in ((q.tolist(), qd.tolist(), qdd.tolist()), (wide[:, 0], qd, qdd), (q, qd.astype(np.float32), qdd)):
        np.testing.assert_allclose(cbkit.rnea(robot, *args), inverse_dynamics(robot, *args, backend="numpy").tau,
                                   rtol=0, atol=1e-12)
    np.testing.assert_allclose(cbkit.rnea(robot, wide[:, 0], qd, qdd), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cbkit.rnea(robot, np.arange(6), qd, qdd),
                               inverse_dynamics(robot, np.arange(6.0), qd, qdd, backend="numpy").tau, rtol=0, atol=1e-12)
    with pytest.raises(cbkit.InputError, match=r"qd has a non-finite value at index \(2,\)"):
        cbkit.rnea(robot, q, np.array([0, 0, np.nan, 0, 0, 0.0]), qdd)
    with pytest.raises(cbkit.InputError, match=r"qdd must have shape \(dof,\) or \(N, dof\) with dof = 6 .* got shape \(5,\)"):
        inverse_dynamics(robot, q, qd, qdd[:5])
    heavier = inverse_dynamics(robot, q, qd, qdd, payload=2.0).tau
    assert np.abs(heavier - ref).max() > 1.0  # the override is not dropped by the lean path
    np.testing.assert_allclose(heavier, inverse_dynamics(robot, q, qd, qdd, payload=2.0, backend="numpy").tau,
                               rtol=0, atol=1e-12)


def test_links_in_the_same_pass_or_later_agree():
    robot = cbkit.load_robot("unimate_2000")
    q, qd, qdd = random_states(robot, 7, 55)
    now = cbkit.forward_kinematics(robot, q, qd, qdd, links=True)
    later = cbkit.forward_kinematics(robot, q, qd, qdd, links=False)
    q[:] = 0.0  # the deferred pass must not see the caller's later change
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(later, name), getattr(now, name), err_msg=name)


def test_results_compare_by_identity_and_robots_hash():
    """Result objects hold arrays: == is identity (never numpy's ambiguous truth value);
    robots are values: equal robots hash equal and key a dict."""
    robot = cbkit.load_robot("unimate_2000")
    q = np.tile(robot.home, (3, 1))
    results = [cbkit.forward_kinematics(robot, q), cbkit.inverse_dynamics(robot, q, q, q),
               cbkit.kinematic_spaces(robot, resolution=3, revolutions=2), cbkit.dynamic_sweep(robot, steps=3)]
    for r in results:
        assert r == r and r != type(r).__new__(type(r))  # identity, no ValueError
    again = cbkit.load_robot("unimate_2000")
    assert again is not robot and again == robot and hash(again) == hash(robot)
    assert {robot: 1}[again] == 1 and len({robot, again, cbkit.load_robot("cincinnati_t3")}) == 2
    k = results[0]
    for name in FIELDS:  # every field is a documented property: shape, frame, unit
        doc = getattr(type(k), name).__doc__
        assert doc and "shape" in doc and "[" in doc, name


def test_result_objects_are_immutable_with_documented_fields():
    from cbkit.ik import IKResult
    from cbkit.result import Result
    from cbkit.simulate import Simulation
    from cbkit.spaces import Curve, KinematicSpaces
    from cbkit.sweep import Sweep
    from cbkit.workspace import WorkspaceSample

    d = cbkit.Dynamics(np.zeros(2), forces=np.ones((1, 3)), moments=np.full((1, 3), 2.0))
    assert d.forces[0, 0] == 1.0 and d.moments[0, 0] == 2.0 and d.tau.shape == (2,)
    with pytest.raises(AttributeError, match="immutable"):
        d.tau = np.ones(2)
    with pytest.raises(TypeError):
        cbkit.Dynamics(np.zeros(2), np.zeros(2))  # a field missing
    for cls in (cbkit.Dynamics, IKResult, Simulation, Sweep, Curve, KinematicSpaces, WorkspaceSample):
        assert issubclass(cls, Result)
        for name in cls._fields:
            prop = getattr(cls, name)
            assert isinstance(prop, property) and prop.__doc__, (cls.__name__, name)
    spaces = cbkit.kinematic_spaces(cbkit.load_robot("unimate_2000"), resolution=3, revolutions=2)
    assert dict(spaces.figures) == {"workspace": "2.20", "velocity": "2.21", "acceleration": "2.22"}


@pytest.mark.parametrize("floating", [False, True], ids=["fixed", "floating"])
@pytest.mark.parametrize("seed", range(25))
def test_the_joint_frame_tau_equals_the_base_frame_pass_and_the_reference(seed, floating):
    """Tau alone, on trees of R, P and F joints on a fixed or a free root, runs in the
    bodies' own frames (:func:`cbkit._kernels._rnea_local_range`); it is held to the
    base-frame pass (:func:`cbkit._kernels._rnea_range`, the one the wrenches come from)
    and to the numpy path (the thesis' derivative matrices), at 1e-12, on seeded chains and
    trees (the tests' own URDF writer every third seed), with a payload on odd seeds,
    serial (1 state) and on two threads (5000); floating, each on a free root."""
    import dataclasses
    import re

    from cbkit import _kernels
    from cbkit.chain import dynamics_chain
    from cbkit.randomize import random_states as with_free_roots
    from tests.urdf_writer import random_tree_urdf

    robot = cbkit.random_robot(seed, 3 + seed % 10, types="RPF")
    if seed % 3 == 2:
        robot = cbkit.from_urdf(re.sub(r"<mimic[^>]*/>", "", random_tree_urdf(seed).text), floating=floating)
    elif floating:  # the chain on a free body of its own
        free = cbkit.Link(mass=2.0, inertia=(0.1, 0.2, 0.3, 0.01, 0.0, 0.02), com=(0.1, 0.0, 0.05), mu=None)
        robot = cbkit.Robot(robot.name, (cbkit.Joint(cbkit.JointType.X),) + robot.joints, (free,) + robot.links)
    if seed % 2:
        robot = dataclasses.replace(robot, payload=1.7)
    assert robot.floating == floating
    chain = dynamics_chain(robot)
    assert chain.body_frame_tau and chain.joint_frames != floating
    q, qd, qdd = with_free_roots(robot, 5000, seed)  # a free root's unit quaternion too
    ref = cbkit.rnea(robot, q, qd, qdd, backend="numpy")
    scale = max(1.0, np.abs(ref).max())
    for states in (slice(0, 1), slice(None)):
        fast = cbkit.rnea(robot, q[states], qd[states], qdd[states], backend="compiled")
        assert np.abs(fast - ref[states]).max() <= 1e-12 * scale
    # the lean single-state path (one state as a vector) runs the same kernel: the same bits
    np.testing.assert_array_equal(cbkit.rnea(robot, q[7], qd[7], qdd[7]), fast[7])
    local, base = np.empty_like(ref), np.empty_like(ref)
    args = (chain.ints, chain.links, robot.gravity, robot.payload, q, qd, qdd)
    _kernels._rnea_local_one(0, len(q), *args, local)
    _kernels._rnea_tau_range(0, len(q), *args, base)
    assert np.abs(local - base).max() <= 1e-12 * scale


def _carried(seed: int, types: str) -> cbkit.Robot:
    """A random chain (a tree when it has F links, a payload) behind two prismatic joints
    with +-999999 m of travel: the shape of a mobile base (rtb-data's Ridgeback)."""
    from dataclasses import replace

    arm = cbkit.random_robot(seed, 6, types)
    far = (-999999.0, 999999.0)
    base = (cbkit.Joint(cbkit.JointType.P, alpha=np.pi / 2, beta=0.4, limits=far),
            cbkit.Joint(cbkit.JointType.P, alpha=np.pi / 2, limits=far))
    links = (cbkit.Link(mass=40.0, inertia=(2.0, 3.0, 1.5, 0.1, 0.0, 0.2)), cbkit.Link(mass=5.0, inertia=(0.2, 0.1, 0.3, 0, 0, 0)))
    return replace(arm, name=f"carried_{seed}", joints=base + arm.joints, links=links + arm.links, payload=1.5)


@pytest.mark.parametrize("seed,types", [(0, "R"), (1, "RPSF"), (2, "RS"), (3, "RPF")])
def test_mass_matrix_does_not_depend_on_how_far_a_prismatic_joint_carried_the_robot(seed, types):
    """M and tau of the same arm with its base carried 0 m, 100 m, 10 km
    and 999999 m away by two prismatic joints (which move it without turning it: the
    physics is the same): equal to 1e-12 of their scale to those at the origin, on the
    compiled path and in a batch as one state (issue 31.6: M lost digits as distance
    squared, 6.3e-5 at 1000 km, while rnea kept them)."""
    robot = _carried(seed, types)
    q, qd, qdd = random_states(robot, 4, 60 + seed)
    q[:, :2] = 0.0
    M0 = cbkit.mass_matrix(robot, q)
    tau0 = cbkit.rnea(robot, q, qd, qdd)
    for distance in (100.0, 1e4, 999999.0):
        far = q.copy()
        far[:, 0], far[:, 1] = distance, -distance
        M = cbkit.mass_matrix(robot, far)
        assert scaled(M, M0) < 1e-12, distance
        assert scaled(np.array([cbkit.mass_matrix(robot, x) for x in far]), M0) < 1e-12, distance
        # tau: the joint-frame pass keeps every digit; with an S joint the base-frame pass
        # takes lever arms from positions, and loses them linearly (1.6e-11 at 999999 m)
        tol = 1e-10 if "S" in types else 1e-12
        assert scaled(cbkit.rnea(robot, far, qd, qdd), tau0) < tol, distance
    np.testing.assert_allclose(M0, cbkit.mass_matrix(robot, q, backend="numpy"), atol=1e-12 * np.abs(M0).max())
