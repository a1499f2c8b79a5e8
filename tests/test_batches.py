"""The batched API's threads, the caller's memory (``out=``) and the forward kinematics'
``outputs=``: threads change nothing but the time (1 vs 2 threads equal to 1e-15), ``out=``
gives the same bits into the caller's own arrays, and a pass that writes less gives the
same numbers as the full one; an empty batch gives empty results. No timing here (benchmarks/bench.py measures)."""

from __future__ import annotations

import numba
import numpy as np
import pytest

import cbkit
from cbkit import _kernels
from cbkit.randomize import random_states
from cbkit.simulate import simulate

from tests.helpers import T3

TWO = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="numba has one thread on this machine")
N = 6000  # above the kernels' parallel threshold


def _floating() -> cbkit.Robot:
    J, L, T = cbkit.Joint, cbkit.Link, cbkit.JointType
    joints = (J(T.X), J(T.R, h=0.2, r=0.1, alpha=0.4), J(T.S, a=0.3, beta=0.2, phi_limits=(-2.0, 2.0)),
              J(T.P, theta=0.3, r=0.1, parent=0))
    links = tuple(L(mass=2.0 - 0.2 * i, inertia=(0.03, 0.02, 0.01, 0.001, 0.0, -0.002), name=f"b{i}") for i in range(4))
    return cbkit.Robot("floating-s", joints, links)


ROBOTS = {"t3": lambda: cbkit.load_robot("cincinnati_t3"), "unimate": lambda: cbkit.load_robot("unimate_2000"),
          "random-rpsf": lambda: cbkit.random_robot(11, n=9, types="RPSF"), "floating": _floating}


@pytest.fixture(params=list(ROBOTS), scope="module")
def case(request):
    robot = ROBOTS[request.param]()
    q, qd, qdd = random_states(robot, N, 5)
    tau = cbkit.rnea(robot, q, qd, qdd)
    return robot, q, qd, qdd, tau


def _calls(robot, q, qd, qdd, tau):
    """Every batched function, as name -> f(threads=..., out=...)."""
    return {
        "rnea": lambda **kw: cbkit.rnea(robot, q, qd, qdd, **kw),
        "inverse_dynamics": lambda **kw: cbkit.inverse_dynamics(robot, q, qd, qdd, **kw),
        "forward_dynamics": lambda **kw: cbkit.forward_dynamics(robot, q, qd, tau, **kw),
        "forward_dynamics crba": lambda **kw: cbkit.forward_dynamics(robot, q, qd, tau, algorithm="crba", **kw),
        "mass_matrix": lambda **kw: cbkit.mass_matrix(robot, q, **kw),
        "forward_kinematics": lambda **kw: cbkit.forward_kinematics(robot, q, qd, qdd, **kw),
        "forward_kinematics poses": lambda **kw: cbkit.forward_kinematics(robot, q, outputs=("frames",), **kw),
        "jacobian": lambda **kw: cbkit.jacobian(robot, q, **kw),  # the one-frame kernel: one pass a state
    }


def _threads_only(robot, q, qd, qdd, tau):
    """The batched functions that take threads= but no out=."""
    return {
        "gravity_torques": lambda **kw: cbkit.gravity_torques(robot, q, **kw),
        "bias_forces": lambda **kw: cbkit.bias_forces(robot, q, qd, **kw),
    }


def _arrays(result) -> list[np.ndarray]:
    if isinstance(result, np.ndarray):
        return [result]
    if isinstance(result, cbkit.Dynamics):
        return [result.tau, result.forces, result.moments]
    arrays = [result.frames]
    if not callable(result._rates):
        arrays += [result.velocities, result.accelerations]
    if result._buffers is not None and result._buffers[3] is not None:
        arrays += [result.link_frames, result.com_accelerations, result.angular_velocities]
    return arrays


@TWO
def test_two_threads_equal_one_thread(case, monkeypatch):
    """Every batched function on 1 and on 2 threads: equal to 1e-15 (relative to the largest
    entry); and the 2-thread call really ran the parallel kernel in two chunks."""
    chunks = []
    for name in ("_fk_parallel", "_poses_parallel", "_rnea_parallel", "_rnea_tau_parallel", "_rnea_local_parallel",
                 "_crba_parallel", "_crba_fd_parallel", "_aba_parallel", "_aba_local_parallel"):
        real = getattr(_kernels, name)
        monkeypatch.setattr(_kernels, name, lambda c, *a, _real=real: (chunks.append(c), _real(c, *a))[1])
    from cbkit import _ik_kernels  # the one-frame kernel (frame_pose, jacobian(frame=))

    real = _ik_kernels.frames_batch
    monkeypatch.setattr(_ik_kernels, "frames_batch", lambda c, *a, _real=real: (chunks.append(c), _real(c, *a))[1])
    from cbkit import _body_kernels  # the mass matrix's and the whole-body quantities' kernels

    def spied(range_kernel, parallel_kernel, N, threads, *a, _real=_body_kernels._batch):
        return _real(range_kernel, lambda c, *b: (chunks.append(c), parallel_kernel(c, *b))[1], N, threads, *a)

    monkeypatch.setattr(_body_kernels, "_batch", spied)
    for name, call in {**_calls(*case), **_threads_only(*case)}.items():
        chunks.clear()
        one = _arrays(call(threads=1))
        assert chunks == [], name
        two = _arrays(call(threads=2))
        assert chunks and set(chunks) == {2}, (name, chunks)
        for a, b in zip(one, two):
            scale = max(1.0, float(np.abs(a).max()))
            assert np.abs(a - b).max() <= 1e-15 * scale, (name, np.abs(a - b).max())


def test_the_thread_count_is_restored_and_checked(monkeypatch):
    robot = cbkit.load_robot("cincinnati_t3")
    q, qd, qdd = random_states(robot, N, 1)
    before = numba.get_num_threads()
    cbkit.rnea(robot, q, qd, qdd, threads=1)
    assert numba.get_num_threads() == before
    for bad in (0, -1, 2.0, "2", True, numba.config.NUMBA_NUM_THREADS + 1):
        with pytest.raises(cbkit.InputError, match="threads must be a whole number from 1 to") as err:
            cbkit.rnea(robot, q, qd, qdd, threads=bad)
        assert repr(bad) in str(err.value)
    monkeypatch.setenv("CBKIT_THREADS", "1")
    assert _kernels.thread_count() == 1 and _kernels.thread_count(2 if numba.config.NUMBA_NUM_THREADS > 1 else 1) >= 1
    monkeypatch.setenv("CBKIT_THREADS", "many")
    with pytest.raises(cbkit.InputError, match="CBKIT_THREADS") as err:
        cbkit.forward_dynamics(robot, q, qd, qdd)
    assert "'many'" in str(err.value)
    monkeypatch.setenv("CBKIT_THREADS", "")
    assert _kernels.thread_count() == numba.get_num_threads()


def test_the_environment_variable_sets_the_threads(monkeypatch):
    """CBKIT_THREADS=1: the serial loop; unset: numba's count (two chunks on two threads)."""
    robot = cbkit.load_robot("cincinnati_t3")
    q, qd, qdd = random_states(robot, N, 2)
    chunks = []
    real = _kernels._rnea_local_parallel  # the T3's tau (R joints, fixed root): the joint-frame pass
    monkeypatch.setattr(_kernels, "_rnea_local_parallel", lambda c, *a: (chunks.append(c), real(c, *a))[1])
    monkeypatch.setenv("CBKIT_THREADS", "1")
    one = cbkit.rnea(robot, q, qd, qdd)
    assert chunks == []
    monkeypatch.delenv("CBKIT_THREADS")
    all_ = cbkit.rnea(robot, q, qd, qdd)
    assert chunks == ([numba.get_num_threads()] if numba.get_num_threads() > 1 else [])
    np.testing.assert_allclose(all_, one, rtol=0, atol=1e-15 * np.abs(one).max())


def test_out_gives_the_same_bits_into_the_callers_arrays(case):
    for name, call in _calls(*case).items():
        fresh = call()
        if isinstance(fresh, np.ndarray):
            mine = np.full(fresh.shape, np.nan)
            got = call(out=mine)
            assert got is mine, name
        elif isinstance(fresh, cbkit.Dynamics):
            mine = cbkit.Dynamics(*(np.full(a.shape, np.nan) for a in _arrays(fresh)))
            got = call(out=mine)
            assert got.tau is mine.tau and got.forces is mine.forces and got.moments is mine.moments, name
        else:
            mine = call()  # a Kinematics to write into again
            mine_arrays = [a.copy() for a in _arrays(mine)]
            for a in _arrays(mine):
                a[...] = np.nan
            got = call(out=mine)
            assert all(np.shares_memory(g, m) for g, m in zip(_arrays(got), _arrays(mine))), name
            for g, m in zip(_arrays(got), mine_arrays):
                np.testing.assert_array_equal(g, m, err_msg=name)
        for g, f in zip(_arrays(got), _arrays(fresh)):
            np.testing.assert_array_equal(g, f, err_msg=name)


def test_out_of_one_state_and_of_a_batch_shape():
    robot = cbkit.load_robot("cincinnati_t3")
    q, qd, qdd = random_states(robot, 12, 3)
    tau = np.empty(robot.dof)
    assert cbkit.rnea(robot, q[0], qd[0], qdd[0], out=tau) is tau
    np.testing.assert_array_equal(tau, cbkit.rnea(robot, q[0], qd[0], qdd[0]))
    d = cbkit.Dynamics(np.empty(robot.dof), np.empty((robot.n, 3)), np.empty((robot.n, 3)))
    got = cbkit.inverse_dynamics(robot, q[0], qd[0], qdd[0], out=d)
    assert got.tau is d.tau
    np.testing.assert_array_equal(got.moments, cbkit.inverse_dynamics(robot, q[0], qd[0], qdd[0]).moments)
    shaped = [a.reshape(3, 4, -1) for a in (q, qd, qdd)]
    out = np.empty((3, 4, robot.dof))
    assert cbkit.rnea(robot, *shaped, out=out) is out
    np.testing.assert_array_equal(out, cbkit.rnea(robot, q, qd, qdd).reshape(3, 4, -1))
    # the numpy path copies into out
    tau = out.reshape(12, -1)
    qdd_out = np.empty((12, robot.dof))
    assert cbkit.forward_dynamics(robot, q, qd, tau, backend="numpy", out=qdd_out) is qdd_out
    np.testing.assert_allclose(qdd_out, qdd, rtol=0, atol=1e-9)
    M = np.empty((12, robot.dof, robot.dof))
    assert cbkit.mass_matrix(robot, q, backend="numpy", out=M) is M
    np.testing.assert_allclose(M, cbkit.mass_matrix(robot, q), rtol=0, atol=1e-12)


def test_a_bad_out_is_named_with_the_shape_it_needs():
    robot = cbkit.load_robot("cincinnati_t3")
    q, qd, qdd = random_states(robot, 10, 4)
    dof = robot.dof
    cases = [
        (lambda o: cbkit.rnea(robot, q, qd, qdd, out=o), np.empty((10, dof + 1)), rf"out must be a float64 array of shape \(10, {dof}\)"),
        (lambda o: cbkit.rnea(robot, q, qd, qdd, out=o), np.empty((10, dof), np.float32), "float32"),
        (lambda o: cbkit.forward_dynamics(robot, q, qd, qdd, out=o), np.empty((dof, 10)).T, "C-contiguous"),
        (lambda o: cbkit.forward_dynamics(robot, q, qd, qdd, out=o), qdd, "shares memory with an input"),
        (lambda o: cbkit.mass_matrix(robot, q, out=o), np.empty((10, dof)), rf"shape \(10, {dof}, {dof}\)"),
        (lambda o: cbkit.inverse_dynamics(robot, q, qd, qdd, out=o), np.empty((10, dof)), "Dynamics or a"),
        (lambda o: cbkit.inverse_dynamics(robot, q, qd, qdd, out=o), (np.empty((10, dof)), np.empty((10, 3, 3)),
                                                                      np.empty((10, robot.n, 3))), "out forces"),
        (lambda o: cbkit.forward_kinematics(robot, q, out=o), np.empty((10, robot.n + 1, 4, 4)), "outputs=\\('frames',\\)"),
        (lambda o: cbkit.forward_kinematics(robot, q, outputs=("frames",), out=o), np.empty((10, robot.n, 4, 4)),
         rf"shape \(10, {robot.n + 1}, 4, 4\)"),
        (lambda o: cbkit.forward_kinematics(robot, q[:5], out=o), cbkit.forward_kinematics(robot, q), "of shape"),
        (lambda o: cbkit.jacobian(robot, q, out=o), np.empty((10, 6)), rf"shape \(10, 6, {dof}\)"),
    ]
    ro = np.empty((10, dof))
    ro.setflags(write=False)
    cases.append((lambda o: cbkit.rnea(robot, q, qd, qdd, out=o), ro, "writeable"))
    for call, bad, message in cases:
        with pytest.raises(cbkit.InputError, match=message):
            call(bad)


#: poses alone against the full pass: the poses kernel's own sines and cosines (within 1 ulp
#: of libm's, test_the_vectorized_sincos_is_within_one_ulp_of_libm) and its order of the
#: same products move the frames by rounding only: a few ulps of the largest entry
POSES_RTOL = 4e-15


def _close(a, b, rtol=POSES_RTOL):
    scale = max(1.0, float(np.abs(b).max()))
    assert np.abs(a - b).max() <= rtol * scale, np.abs(a - b).max() / scale


@pytest.mark.parametrize("name", ["t3", "unimate", "random-rpsf", "floating"])
def test_poses_only_equal_the_full_pass(name):
    robot = ROBOTS[name]()
    q, qd, qdd = random_states(robot, 300, 6)
    full = cbkit.forward_kinematics(robot, q, qd, qdd)
    poses = cbkit.forward_kinematics(robot, q, outputs=("frames",))
    _close(poses.frames, full.frames)
    _close(poses.positions, full.positions)
    assert poses._buffers[1] is None  # the pass wrote no rates
    # what was left out comes on first use, from a second pass (qd = qdd = 0 here)
    still = cbkit.forward_kinematics(robot, q)
    np.testing.assert_array_equal(poses.velocities, still.velocities)
    np.testing.assert_array_equal(poses.com_positions, full.com_positions)
    # with the rates, from the states as they were at the call
    rates = cbkit.forward_kinematics(robot, q, qd, qdd, outputs=("frames", "rates"))
    qd[:] = 0.0
    np.testing.assert_array_equal(rates.velocities, full.velocities)
    np.testing.assert_array_equal(rates.accelerations, full.accelerations)
    np.testing.assert_array_equal(rates.angular_accelerations, full.angular_accelerations)
    # and against the numpy reference (the thesis' derivative matrices)
    np.testing.assert_allclose(poses.frames, cbkit.forward_kinematics(robot, q, backend="numpy").frames, rtol=0,
                               atol=1e-12)


@pytest.mark.parametrize("seed", range(12))
def test_the_poses_kernel_equals_the_chain_on_trees_and_far_angles(seed):
    """The poses kernel (``cbkit._kernels._poses_range``) on seeded trees of every joint
    type (the tests' own URDF writer, S joints from the C-B generator, a free root every
    third seed), held to the general pass (``_fk_range``) and to the numpy reference; the
    angles include multiples of pi/2 (the quadrant boundaries of its reduction), angles
    beyond ``TRIG_LIMIT`` (libm's sin and cos there) and a block boundary (``TRIG_BLOCK``
    states do not divide the batch)."""
    import re

    from cbkit.chain import chain_arrays
    from tests.urdf_writer import random_tree_urdf

    if seed % 2:
        robot = cbkit.from_urdf(re.sub(r"<mimic[^>]*/>", "", random_tree_urdf(seed).text), floating=seed % 3 == 0)
    else:
        robot = cbkit.random_robot(seed, 3 + seed % 7, types="RPSF")
    n_states = _kernels.TRIG_BLOCK * 2 + 7
    q, qd, qdd = random_states(robot, n_states, seed)
    angles = robot.is_revolute_variable  # a free root's seven are not angles
    q[:20, angles] = np.arange(20)[:, None] * (np.pi / 2) * (1 + np.arange(angles.sum()))  # k pi/2, exactly as float
    q[20:23, angles] = [[3.0e6], [-1.0e6], [1.0e6 - 1e-3]]  # libm beyond the limit, the fast path just below
    chain = chain_arrays(robot)
    H, _ = _kernels.fk_frames(chain, q, qd, qdd, False, rates=False, threads=1)
    full, _ = _kernels.fk_frames(chain, q, qd, qdd, False, threads=1)
    _close(H, full)
    _close(H[23:], cbkit.forward_kinematics(robot, q[23:], backend="numpy").frames, 1e-12)


def test_the_vectorized_sincos_is_within_one_ulp_of_libm():
    """``cbkit._kernels._sincos`` (fdlibm's reduction and polynomials, branch-free)
    against numpy's sin and cos (libm), from tiny angles to ``TRIG_LIMIT``, and at the
    multiples of pi/2 where the quadrant changes: at most 1 ulp apart."""
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-s, s, 20000) for s in (1e-8, 0.7, 3.2, 100.0, 1e4, _kernels.TRIG_LIMIT)]
                       + [np.arange(-2000, 2000) * (np.pi / 2), [0.0, -0.0, np.pi / 4, -np.pi / 4]])
    got = np.array([_kernels._sincos(v) for v in x[::7]] + [_kernels._sincos(v) for v in x[-4004:]])
    ref = np.concatenate([x[::7], x[-4004:]])
    for k, f in enumerate((np.sin, np.cos)):
        ulps = np.abs(got[:, k] - f(ref)) / np.spacing(np.abs(f(ref)))
        assert ulps.max() <= 1.0, (f.__name__, ulps.max(), ref[np.argmax(ulps)])


def test_unknown_outputs_are_named():
    robot = cbkit.load_robot("cincinnati_t3")
    with pytest.raises(cbkit.InputError, match="unknown 'poses'; choose among frames, rates, links"):
        cbkit.forward_kinematics(robot, np.zeros(robot.dof), outputs=("poses",))
    with pytest.raises(cbkit.InputError, match="at least one"):
        cbkit.forward_kinematics(robot, np.zeros(robot.dof), outputs=())


def test_empty_batches_give_empty_results():
    robot = cbkit.load_robot(T3)
    sim = simulate(robot, np.zeros((0, robot.dof)), duration=0.1, dt=0.05)
    assert sim.q.shape == (3, 0, robot.dof) and sim.energy.shape == (3, 0)
    np.testing.assert_allclose(sim.t, [0.0, 0.05, 0.1], rtol=0, atol=1e-15)
    res = cbkit.inverse_kinematics(robot, np.zeros((0, 3)))
    assert res.q.shape == (0, robot.dof) and np.shape(res.converged) == (0,)
    from cbkit.workspace import end_effector_positions

    assert end_effector_positions(robot, np.zeros((0, robot.dof)), backend="numpy").shape == (0, 3)
