"""The compiled derivatives of the dynamics (issue 36, ``cbkit._deriv_kernels``): equal to
the numpy reference (``backend="numpy"``, forward-mode differentiation of the spatial
RNEA on another tree of joints) to 1e-12, to Pinocchio's analytical derivatives, and to
central differences of cbkit's own ``rnea`` where the reference does not take the joint
(U); one state equal to the batch to the bit, two threads to one, ``out=`` filled in
place, bad input one clear error."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf
from cbkit.derivatives import forward_dynamics_derivatives, rnea_derivatives
from cbkit.errors import CBKitError
from cbkit.randomize import random_states

from tests.helpers import BUNDLED, central_differences, scaled, tree_states
from tests.urdf_writer import random_tree_urdf

pytest.importorskip("numba", reason="the compiled kernels need numba")

TOL = 1e-12
N = 12


def _quiet(call, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        return call(*args, **kwargs)


def _close(name, value, reference, tol=TOL):
    err = scaled(value.reshape(len(value), -1), reference.reshape(len(reference), -1))
    assert err <= tol, f"{name}: scaled error {err:.3g} > {tol:g}"


def _both(robot, q, qd, qdd):
    """Compiled against numpy: the RNEA's and the forward dynamics' derivatives."""
    c = rnea_derivatives(robot, q, qd, qdd, backend="compiled")
    r = rnea_derivatives(robot, q, qd, qdd, backend="numpy")
    for name, a, b in zip(("dtau/dq", "dtau/dqd"), c, r):
        _close(name, a, b)
    tau = cbkit.rnea(robot, q, qd, qdd) + np.random.default_rng(1).normal(size=qd.shape)
    c = forward_dynamics_derivatives(robot, q, qd, tau, backend="compiled")
    r = forward_dynamics_derivatives(robot, q, qd, tau, backend="numpy")
    for name, a, b in zip(("dqdd/dq", "dqdd/dqd", "M^-1"), c, r):
        _close(name, a, b)


def _solo12():
    return _quiet(from_urdf, example_robot_urdf("solo_description/robots/solo12.urdf"), floating=True)


@pytest.mark.parametrize("name", BUNDLED)
def test_compiled_equals_numpy_on_the_thesis_robots(name):
    robot = cbkit.load_robot(name)
    _both(robot, *random_states(robot, N, 36))


@pytest.mark.parametrize("seed", range(0, 40, 5))
def test_compiled_equals_numpy_on_random_chains(seed):
    robot = cbkit.random_robot(seed, types="RPSF")
    _both(robot, *random_states(robot, N, seed))


@pytest.mark.parametrize("seed", range(6))
def test_compiled_equals_numpy_on_random_trees_with_mimic_joints(seed):
    tree = random_tree_urdf(seed)
    robot = _quiet(from_urdf, tree.text)
    _both(robot, *tree_states(robot, N, seed))
    floating = _quiet(from_urdf, tree.text, floating=True)
    _both(floating, *tree_states(floating, N, seed))


def test_mimic_joints_are_among_the_trees():
    assert any(_quiet(from_urdf, random_tree_urdf(seed).text).coupled for seed in range(6))


def test_compiled_equals_numpy_and_pinocchio_on_solo12():
    robot = _solo12()
    q, qd, qdd = tree_states(robot, N, 5)
    _both(robot, q, qd, qdd)
    pytest.importorskip("pinocchio", reason="the reference derivatives are Pinocchio's")
    from tests.test_derivatives import PinocchioReference

    ref = PinocchioReference(robot, example_robot_urdf("solo_description/robots/solo12.urdf").read_text())
    for a, b in zip(rnea_derivatives(robot, q, qd, qdd, backend="compiled"), ref.rnea_derivatives(q, qd, qdd)):
        _close("against Pinocchio's computeRNEADerivatives", a, b, 1e-9)
    tau = cbkit.rnea(robot, q, qd, qdd)
    for a, b in zip(forward_dynamics_derivatives(robot, q, qd, tau, backend="compiled"),
                    ref.aba_derivatives(q, qd, tau)):
        _close("against Pinocchio's computeABADerivatives", a, b, 1e-9)


@pytest.mark.parametrize("name", ["cincinnati_t3", "unimate_2000"])
def test_compiled_matches_pinocchio_on_the_thesis_robots(name):
    pytest.importorskip("pinocchio", reason="the reference derivatives are Pinocchio's")
    from tests.test_derivatives import PinocchioReference

    robot = cbkit.load_robot(name)
    q, qd, qdd = random_states(robot, N, 3)
    ref = PinocchioReference(robot)
    for a, b in zip(rnea_derivatives(robot, q, qd, qdd, backend="compiled"), ref.rnea_derivatives(q, qd, qdd)):
        _close("against Pinocchio", a, b, 1e-9)


def _u_robot(kind):
    from tests.test_universal_joint import _robot

    return _robot(kind)


_central = central_differences  # tests/helpers.py


@pytest.mark.parametrize("kind", ["chain", "tree", "floating"])
def test_universal_joints_against_central_differences_of_cbkits_rnea(kind):
    """Central differences (h = 1e-5: truncation and rounding both below 1e-7 of the scale;
    a wrong term is of the derivative's order): a check independent of the numpy reference."""
    robot = _u_robot(kind)
    q, qd, qdd = tree_states(robot, 3, 2)
    dq, dv = rnea_derivatives(robot, q, qd, qdd)
    tau = cbkit.rnea(robot, q, qd, qdd)
    fq, fv, ft = forward_dynamics_derivatives(robot, q, qd, tau)
    for s in range(len(q)):
        a, t = qdd[s], tau[s]
        _close("dtau/dq", dq[s][None], _central(lambda x, v: cbkit.rnea(robot, x, v, a), robot, q[s], qd[s], 0)[None],
               1e-7)
        _close("dtau/dqd", dv[s][None], _central(lambda x, v: cbkit.rnea(robot, x, v, a), robot, q[s], qd[s], 1)[None],
               1e-7)
        fd = lambda x, v: cbkit.forward_dynamics(robot, x, v, t)  # noqa: E731
        _close("dqdd/dq", fq[s][None], _central(fd, robot, q[s], qd[s], 0)[None], 1e-7)
        _close("dqdd/dqd", fv[s][None], _central(fd, robot, q[s], qd[s], 1)[None], 1e-7)
        np.testing.assert_allclose(ft[s] @ cbkit.mass_matrix(robot, q[s]), np.eye(robot.nv), atol=1e-10)


# -- one state, threads, out= ---------------------------------------------------------------


def _robots():
    yield cbkit.load_robot("unimate_2000")
    yield _quiet(from_urdf, random_tree_urdf(3).text)
    yield _solo12()
    yield _u_robot("tree")


@pytest.mark.parametrize("robot", list(_robots()), ids=lambda r: r.name)
def test_one_state_is_the_batch_to_the_bit_and_two_threads_equal_one(robot):
    q, qd, qdd = tree_states(robot, 9, 8)
    for f in (rnea_derivatives, forward_dynamics_derivatives):
        one_thread = f(robot, q, qd, qdd, threads=1)
        two = f(robot, q, qd, qdd, threads=2)
        for a, b in zip(one_thread, two):
            assert np.array_equal(a, b)
        for s in (0, 4, 8):
            for a, b in zip(f(robot, q[s], qd[s], qdd[s]), one_thread):
                assert np.array_equal(a, b[s])


def test_two_threads_run_the_parallel_kernel(monkeypatch):
    from cbkit import _deriv_kernels

    seen = []
    real = _deriv_kernels._deriv_parallel
    monkeypatch.setattr(_deriv_kernels, "_deriv_parallel", lambda chunks, *a: (seen.append(chunks), real(chunks, *a)))
    robot = cbkit.load_robot("cincinnati_t3")
    rnea_derivatives(robot, *random_states(robot, 8, 0), threads=2)
    assert seen == [2]


def test_out_is_filled_in_place():
    robot = cbkit.load_robot("cincinnati_t3")
    q, qd, qdd = random_states(robot, 6, 2)
    q, qd, qdd = (a.reshape(2, 3, -1) for a in (q, qd, qdd))
    out = tuple(np.full((2, 3, 6, 6), np.nan) for _ in range(2))
    got = rnea_derivatives(robot, q, qd, qdd, out=out)
    assert got[0] is out[0] and got[1] is out[1]
    for a, b in zip(out, rnea_derivatives(robot, q, qd, qdd)):
        assert np.array_equal(a, b)
    out3 = tuple(np.full((2, 3, 6, 6), np.nan) for _ in range(3))
    got = forward_dynamics_derivatives(robot, q, qd, qdd, out=out3)
    assert all(g is o for g, o in zip(got, out3))
    for a, b in zip(out3, forward_dynamics_derivatives(robot, q, qd, qdd, backend="numpy")):
        _close("out=", a.reshape(6, 6, 6), b.reshape(6, 6, 6))


# -- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize("bad, match", [
    (dict(q=np.full(6, np.nan)), "non-finite"),
    (dict(qd=np.array([0.0, 0.0, np.inf, 0.0, 0.0, 0.0])), "non-finite"),
    (dict(qd=np.zeros(5)), "qd must have shape"),
    (dict(third=np.zeros((2, 6))), "has shape"),
    (dict(q=np.zeros(7)), "q"),
    (dict(out="x"), "out must be a tuple"),
    (dict(out=(np.zeros((5, 5)),) * 3), "out"),
    (dict(backend="fortran"), "unknown backend"),
    (dict(threads=0), "threads"),
])
@pytest.mark.parametrize("fd", [False, True])
def test_bad_input_is_one_clear_error(bad, match, fd):
    robot = cbkit.load_robot("cincinnati_t3")
    args = dict(q=robot.home.copy(), qd=np.zeros(6), third=np.zeros(6))
    args.update(bad)
    f = forward_dynamics_derivatives if fd else rnea_derivatives
    kw = {k: v for k, v in args.items() if k in ("out", "backend", "threads")}
    if "out" in kw and not fd and isinstance(kw["out"], tuple):
        kw["out"] = kw["out"][:2]
    with pytest.raises(CBKitError, match=match):
        f(robot, args["q"], args["qd"], args["third"], **kw)


def test_a_quaternion_off_the_unit_sphere_is_refused_by_one_state_and_the_batch():
    robot = _solo12()
    q, qd, qdd = tree_states(robot, 1, 1)
    q[0, 3:7] *= 1.1
    with pytest.raises(CBKitError, match="quaternion"):
        rnea_derivatives(robot, q[0], qd[0], qdd[0])
    with pytest.raises(CBKitError, match="quaternion"):
        forward_dynamics_derivatives(robot, q, qd, qdd)


def test_a_singular_mass_matrix_is_refused():
    robot = cbkit.random_robot(2, n=3, types="R")
    import dataclasses

    massless = dataclasses.replace(robot, links=tuple(dataclasses.replace(l, mass=0.0, inertia=(0.0,) * 6)
                                                      for l in robot.links), payload=0.0)
    q, qd, qdd = random_states(massless, 2, 0)
    with pytest.raises(CBKitError, match="singular"):
        forward_dynamics_derivatives(massless, q, qd, qdd)
    with pytest.raises(CBKitError, match="singular"):
        forward_dynamics_derivatives(massless, q[0], qd[0], qdd[0])


@pytest.mark.parametrize("kind", ["chain", "tree", "floating"])
def test_the_numpy_reference_takes_a_universal_joint(kind):
    """The spatial tree's U joint (theta about z, alpha about x at (0, 0, h)): the numpy
    reference equals the compiled kernels (held to central differences above), and the
    regressor and dJ/dt built on the same tree are right on it: Y pi = rnea, and
    dJ/dt qd = jacobian_dot_qd (computed by the kinematics, another way)."""
    from cbkit.derivatives import jacobian_time_derivative
    from cbkit.regressor import inertial_parameters, joint_torque_regressor

    robot = _u_robot(kind)
    q, qd, qdd = tree_states(robot, 3, 4)
    _both(robot, q, qd, qdd)
    Y = joint_torque_regressor(robot, q, qd, qdd)
    np.testing.assert_allclose(Y @ inertial_parameters(robot), cbkit.rnea(robot, q, qd, qdd), rtol=0, atol=1e-11)
    J, Jd = jacobian_time_derivative(robot, q, qd)
    np.testing.assert_allclose(J, cbkit.jacobian(robot, q, reference="local_world_aligned"), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", Jd, qd)[:, :3], cbkit.jacobian_dot_qd(robot, q, qd)[:, :3],
                               rtol=0, atol=1e-11)
