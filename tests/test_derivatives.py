"""Derivatives of the dynamics (issue 36): ``cbkit.rnea_derivatives`` and
``cbkit.forward_dynamics_derivatives`` against Pinocchio's analytical
``computeRNEADerivatives`` / ``computeABADerivatives`` (on cbkit's export and on URDF
files cbkit did not write), and against central finite differences of cbkit's own
``rnea`` and ``forward_dynamics``."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf
from cbkit.derivatives import forward_dynamics_derivatives, integrate, rnea_derivatives
from cbkit.randomize import random_states

from tests.helpers import central_differences, scaled, tree_states
from tests.urdf_writer import random_tree_urdf

pin = pytest.importorskip("pinocchio", reason="the reference derivatives are Pinocchio's")

#: the floating robots of example-robot-data the derivatives are held to Pinocchio's on
FLOATING = ("solo_description/robots/solo12.urdf", "anymal_c_simple_description/urdf/anymal.urdf",
            "hyq_description/robots/hyq_no_sensors.urdf", "go1_description/urdf/go1.urdf")
TOL = 1e-9


def _quiet(call, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        return call(*args, **kwargs)


class PinocchioReference:
    """Pinocchio's analytical derivatives on a URDF, in cbkit's coordinates: the
    validation's Pinocchio adapter (mimic joints as own joints, coupled back by ``G``;
    a floating root as ``JointModelFreeFlyer``), its tree vectors reordered by name into
    cbkit's variables. ``text`` None: cbkit's own export (``robot_engines``)."""

    def __init__(self, robot: cbkit.Robot, text: str | None = None):
        from cbkit.validation.engines import load_engine, read_urdf
        from cbkit.validation.suite import robot_engines

        if text is None:
            self.engine = robot_engines(robot, ["pinocchio"])["pinocchio"]
        else:
            model = read_urdf(text, whole=True)
            self.engine = load_engine("pinocchio", model, robot.gravity, floating=robot.floating)
        e = self.engine
        k0 = 7 if robot.floating else 0
        names = list(e.model.coordinates)
        perm = [names.index(v) for v in robot.variable_names[k0:]]  # engine coordinate of each cbkit variable
        self.qperm = np.r_[np.arange(k0), k0 + np.array(perm, dtype=int)]
        self.vperm = np.r_[np.arange(6 if robot.floating else 0), (6 if robot.floating else 0)
                           + np.array(perm, dtype=int)]
        self.robot = robot

    def _engine_vector(self, x, perm):
        out = np.empty_like(x)
        out[perm] = x
        return out

    def _state(self, q, qd):
        e = self.engine
        qe, ve = self._engine_vector(q, self.qperm), self._engine_vector(qd, self.vperm)
        e._set(e._x(qe), e._Gv @ ve)
        return e._Gv, e._vsel

    def _back(self, D):
        G, sel = self.engine._Gv, self.engine._vsel
        Dx = G.T @ D[np.ix_(sel, sel)] @ G  # engine coordinates
        return Dx[np.ix_(self.vperm, self.vperm)]

    def rnea_derivatives(self, q, qd, qdd):
        out_q, out_v = [], []
        for s in range(len(q)):
            G, sel = self._state(q[s], qd[s])
            a = np.empty(self.engine.pm.nv)
            a[sel] = G @ self._engine_vector(qdd[s], self.vperm)
            dq, dv, _ = pin.computeRNEADerivatives(self.engine.pm, self.engine.pd, self.engine._q, self.engine._v, a)
            out_q.append(self._back(dq)), out_v.append(self._back(dv))
        return np.array(out_q), np.array(out_v)

    def aba_derivatives(self, q, qd, tau):
        """Pinocchio's computeABADerivatives where its tree is cbkit's coordinates (no
        mimic joint, no S mechanism); else from its RNEA derivatives and crba projected
        onto the coupled coordinates (its ABA would run the uncoupled tree)."""
        e = self.engine
        out = []
        for s in range(len(q)):
            G, sel = self._state(q[s], qd[s])
            if e.tree_is_coordinates:
                t = np.zeros(e.pm.nv)
                t[sel] = G @ self._engine_vector(tau[s], self.vperm)  # G: a permutation here
                dq, dv, dtau = pin.computeABADerivatives(e.pm, e.pd, e._q, e._v, t)
                dtau = np.triu(dtau) + np.triu(dtau, 1).T
                out.append([self._back(D) for D in (dq, dv, dtau)])
                continue
            M = pin.crba(e.pm, e.pd, e._q)
            M = np.triu(M) + np.triu(M, 1).T
            Mc = self._back(M)
            qdd_e = np.linalg.solve(Mc, tau[s] - self._back_vec(pin.nonLinearEffects(e.pm, e.pd, e._q, e._v)))
            a = np.empty(e.pm.nv)
            a[sel] = G @ self._engine_vector(qdd_e, self.vperm)
            dq, dv, _ = pin.computeRNEADerivatives(e.pm, e.pd, e._q, e._v, a)
            Minv = np.linalg.inv(Mc)
            out.append([-Minv @ self._back(dq), -Minv @ self._back(dv), Minv])
        return tuple(np.array([o[k] for o in out]) for k in range(3))

    def _back_vec(self, x):
        G, sel = self.engine._Gv, self.engine._vsel
        return (G.T @ x[sel])[self.vperm]


def _assert_close(name, value, reference, tol=TOL):
    err = scaled(value.reshape(len(value), -1), reference.reshape(len(reference), -1))
    assert err <= tol, f"{name}: scaled error {err:.3g} > {tol:g}"
    return err


def _check_pinocchio(robot, q, qd, qdd, text=None):
    ref = PinocchioReference(robot, text)
    dq, dv = rnea_derivatives(robot, q, qd, qdd)
    pq, pv = ref.rnea_derivatives(q, qd, qdd)
    _assert_close("dtau/dq", dq, pq)
    _assert_close("dtau/dqd", dv, pv)
    tau = cbkit.rnea(robot, q, qd, qdd) + np.random.default_rng(0).normal(size=qd.shape)
    fq, fv, ft = forward_dynamics_derivatives(robot, q, qd, tau)
    rq, rv, rt = ref.aba_derivatives(q, qd, tau)
    _assert_close("dqdd/dq", fq, rq)
    _assert_close("dqdd/dqd", fv, rv)
    _assert_close("dqdd/dtau", ft, rt)


# -- against Pinocchio ------------------------------------------------------------------


def test_thesis_robots_match_pinocchio(bundled):
    q, qd, qdd = random_states(bundled, 200, 36)
    _check_pinocchio(bundled, q, qd, qdd)


@pytest.mark.parametrize("seed", range(0, 50, 5))
def test_random_chains_match_pinocchio(seed):
    robot = cbkit.random_robot(seed, types="RPSF")
    q, qd, qdd = random_states(robot, 200, seed)
    _check_pinocchio(robot, q, qd, qdd)


@pytest.mark.parametrize("seed", range(10))
def test_random_urdf_trees_with_mimic_match_pinocchio_on_the_same_file(seed):
    """A random tree (revolute, prismatic, continuous, fixed, mimic joints) cbkit did not
    write: cbkit imports the text, Pinocchio parses the same text."""
    tree = random_tree_urdf(seed)
    robot = _quiet(from_urdf, tree.text)
    q, qd, qdd = tree_states(robot, 200, seed)
    _check_pinocchio(robot, q, qd, qdd, text=tree.text)


@pytest.mark.parametrize("seed", (1, 4, 7))
def test_random_urdf_trees_on_a_floating_base_match_pinocchio(seed):
    tree = random_tree_urdf(seed)
    robot = _quiet(from_urdf, tree.text, floating=True)
    q, qd, qdd = tree_states(robot, 200, seed)
    _check_pinocchio(robot, q, qd, qdd, text=tree.text)


def test_mimic_trees_are_among_the_random_trees():
    assert any(random_tree_urdf(seed).has_mimic for seed in range(10))


@pytest.mark.parametrize("relative", FLOATING, ids=lambda p: p.split("/")[-1])
def test_floating_example_robots_match_pinocchio_on_the_original_file(relative):
    path = example_robot_urdf(relative)
    robot = _quiet(from_urdf, path, floating=True)
    q, qd, qdd = random_states(robot, 200, 3)
    _check_pinocchio(robot, q, qd, qdd, text=path.read_text())


@pytest.mark.parametrize("relative", ["ur_description/urdf/ur5_robot.urdf", "panda_description/urdf/panda.urdf",
                                      "kinova_description/robots/kinova.urdf"], ids=lambda p: p.split("/")[-1])
def test_fixed_base_example_robots_match_pinocchio_on_the_original_file(relative):
    path = example_robot_urdf(relative)
    robot = _quiet(from_urdf, path)
    q, qd, qdd = tree_states(robot, 200, 4)
    _check_pinocchio(robot, q, qd, qdd, text=path.read_text())


def test_floating_robot_on_cbkits_export_matches_pinocchio():
    robot = _quiet(from_urdf, example_robot_urdf(FLOATING[0]), floating=True)
    q, qd, qdd = random_states(robot, 50, 8)
    _check_pinocchio(robot, q, qd, qdd)


# -- against finite differences of cbkit's own tau and qdd --------------------------------


_central = central_differences  # tests/helpers.py


def _fd_robots():
    yield cbkit.load_robot("unimate_2000")
    yield cbkit.random_robot(3, types="RPSF")
    yield _quiet(from_urdf, random_tree_urdf(2).text)
    yield _quiet(from_urdf, example_robot_urdf(FLOATING[0]), floating=True)


@pytest.mark.parametrize("robot", list(_fd_robots()), ids=lambda r: r.name)
def test_central_differences_of_cbkits_own_dynamics(robot):
    """Error within the step's bound: h = 1e-5 gives a truncation error ~ h^2 |f'''| and
    a rounding error ~ 1e-16 |f| / h, both below 1e-7 of the scale here; a wrong term of
    the derivative is of the order of the derivative itself."""
    q, qd, qdd = tree_states(robot, 5, 11)
    h = 1e-5
    tau = cbkit.rnea(robot, q, qd, qdd)
    dq, dv = rnea_derivatives(robot, q, qd, qdd)
    fq, fv, ft = forward_dynamics_derivatives(robot, q, qd, tau)
    for s in range(len(q)):
        a = qdd[s]
        nq = _central(lambda x, v: cbkit.rnea(robot, x, v, a), robot, q[s], qd[s], 0, h)
        nv = _central(lambda x, v: cbkit.rnea(robot, x, v, a), robot, q[s], qd[s], 1, h)
        _assert_close("dtau/dq vs FD", dq[s][None], nq[None], 1e-7)
        _assert_close("dtau/dqd vs FD", dv[s][None], nv[None], 1e-7)
        t = tau[s]
        mq = _central(lambda x, v: cbkit.forward_dynamics(robot, x, v, t), robot, q[s], qd[s], 0, h)
        mv = _central(lambda x, v: cbkit.forward_dynamics(robot, x, v, t), robot, q[s], qd[s], 1, h)
        mt = _central(lambda x, u: cbkit.forward_dynamics(robot, x, qd[s], u), robot, q[s], t, 1, h)
        _assert_close("dqdd/dq vs FD", fq[s][None], mq[None], 1e-7)
        _assert_close("dqdd/dqd vs FD", fv[s][None], mv[None], 1e-7)
        _assert_close("dqdd/dtau vs FD", ft[s][None], mt[None], 1e-7)


def test_qdd_derivative_is_the_mass_matrix_and_qd_derivative_vanishes_at_rest():
    """Two closed forms: tau is linear in qdd with slope M, and quadratic in qd (its
    qd-derivative is zero at qd = 0)."""
    robot = cbkit.random_robot(9, types="RPSF")
    q, _, qdd = random_states(robot, 20, 9)
    _, dv = rnea_derivatives(robot, q, np.zeros_like(qdd), qdd)
    assert np.abs(dv).max() == 0.0
    M = cbkit.mass_matrix(robot, q)
    _, _, Minv = forward_dynamics_derivatives(robot, q, np.zeros_like(qdd), qdd)
    np.testing.assert_allclose(Minv @ M, np.broadcast_to(np.eye(robot.nv), M.shape), atol=1e-9)


def test_integrate_matches_pinocchio_on_a_free_root():
    robot = _quiet(from_urdf, example_robot_urdf(FLOATING[0]), floating=True)
    ref = PinocchioReference(robot)
    q, _, _ = random_states(robot, 20, 4)
    dv = np.random.default_rng(4).normal(size=(20, robot.nv))
    dv[:3, 3:6] *= 1e-9  # the series branch of the exponential
    for s in range(20):
        mine, theirs = integrate(robot, q[s], dv[s]), pin.integrate(ref.engine.pm, q[s], dv[s])
        sign = np.sign(mine[3:7] @ theirs[3:7])  # q and -q are one rotation; Pinocchio may pick either
        np.testing.assert_allclose(mine[3:7] * sign, theirs[3:7], atol=1e-14)
        np.testing.assert_allclose(np.r_[mine[:3], mine[7:]], np.r_[theirs[:3], theirs[7:]], atol=1e-14)


# -- shapes and bad input ------------------------------------------------------------------


def test_batch_shapes_and_one_state():
    robot = cbkit.load_robot("cincinnati_t3")
    q, qd, qdd = random_states(robot, 6, 1)
    dq, dv = rnea_derivatives(robot, q.reshape(2, 3, -1), qd.reshape(2, 3, -1), qdd.reshape(2, 3, -1))
    assert dq.shape == dv.shape == (2, 3, robot.nv, robot.nv)
    one = rnea_derivatives(robot, q[4], qd[4], qdd[4])
    np.testing.assert_allclose(one[0], dq[1, 1], rtol=0, atol=1e-12)
    fq, fv, ft = forward_dynamics_derivatives(robot, q[0], qd[0], qdd[0])
    assert fq.shape == fv.shape == ft.shape == (robot.nv, robot.nv)


def test_top_level_names():
    assert cbkit.rnea_derivatives is rnea_derivatives
    assert cbkit.forward_dynamics_derivatives is forward_dynamics_derivatives


@pytest.mark.parametrize("bad, match", [
    (dict(q=np.full(6, np.nan)), "q has a non-finite value"),
    (dict(qd=np.zeros(5)), "qd must have shape"),
    (dict(qdd=[[0.0] * 6] * 2), "qdd has shape"),
    (dict(q="abc"), "q must be numeric"),
])
def test_bad_input_is_one_clear_error(bad, match):
    robot = cbkit.load_robot("cincinnati_t3")
    args = dict(q=robot.home, qd=np.zeros(6), qdd=np.zeros(6))
    args.update(bad)
    with pytest.raises(cbkit.InputError, match=match):
        rnea_derivatives(robot, args["q"], args["qd"], args["qdd"])
    with pytest.raises(cbkit.InputError, match=match.replace("qdd", "tau")):
        forward_dynamics_derivatives(robot, args["q"], args["qd"], args["qdd"])


# -- the discrete transition against MuJoCo's mjd_transitionFD ---------------------------------------


def _mujoco_with_motors(robot, h):
    """cbkit's MJCF export with a motor (gear 1) on every joint, semi-implicit Euler at
    step h, contacts off: ctrl is tau."""
    mujoco = pytest.importorskip("mujoco", reason="the reference transition is MuJoCo's")
    from cbkit.converters.mjcf import to_mjcf

    names = robot.variable_names
    motors = "<actuator>" + "".join(f'<motor joint="{n}" gear="1"/>' for n in names) + "</actuator>"
    m = mujoco.MjModel.from_xml_string(to_mjcf(robot).replace("</mujoco>", motors + "</mujoco>"))
    m.opt.timestep = h
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not m.dof_damping.any() and not m.dof_armature.any()
    qa = np.array([m.joint(n).qposadr[0] for n in names])
    va = np.array([m.joint(n).dofadr[0] for n in names])
    return mujoco, m, qa, va


@pytest.mark.parametrize("robot", [cbkit.load_robot("cincinnati_t3"), cbkit.load_robot("ibm_7576_scara"),
                                   cbkit.random_robot(21, types="RP")], ids=lambda r: r.name)
def test_transition_and_its_jacobians_match_mujoco(robot):
    """A and B within mjd_transitionFD's own error (centred, eps 1e-6: rounding ~1e-16 |x| /
    eps = 1e-10 |x|, truncation ~eps^2); the step itself to rounding."""
    from cbkit.derivatives import transition, transition_derivatives

    h = 2e-3
    mujoco, m, qa, va = _mujoco_with_motors(robot, h)
    d = mujoco.MjData(m)
    q, qd, _ = random_states(robot, 20, 12)
    tau = cbkit.gravity_torques(robot, q) + np.random.default_rng(12).normal(size=qd.shape) * 5
    A, B = transition_derivatives(robot, q, qd, tau, h)
    qn, vn = transition(robot, q, qd, tau, h)
    P = np.r_[va, m.nv + va]
    for s in range(len(q)):
        d.qpos[qa], d.qvel[va], d.ctrl[:] = q[s], qd[s], tau[s]
        mujoco.mj_forward(m, d)
        Am, Bm = np.zeros((2 * m.nv, 2 * m.nv)), np.zeros((2 * m.nv, m.nu))
        mujoco.mjd_transitionFD(m, d, 1e-6, True, Am, Bm, None, None)
        scale = max(1.0, np.abs(np.r_[q[s], qd[s]]).max())
        assert np.abs(A[s] - Am[np.ix_(P, P)]).max() <= 1e-8 * scale
        assert np.abs(B[s] - Bm[P]).max() <= 1e-8 * scale
        mujoco.mj_step(m, d)
        np.testing.assert_allclose(d.qpos[qa], qn[s], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(d.qvel[va], vn[s], rtol=0, atol=1e-12 * scale)


def test_transition_refuses_a_bad_step():
    from cbkit.derivatives import transition, transition_derivatives

    robot = cbkit.load_robot("cincinnati_t3")
    for dt in (0.0, -1e-3, float("nan"), "0.01", 2.0):
        with pytest.raises(cbkit.InputError, match="dt must be"):
            transition(robot, robot.home, np.zeros(6), np.zeros(6), dt)
        with pytest.raises(cbkit.InputError, match="dt must be"):
            transition_derivatives(robot, robot.home, np.zeros(6), np.zeros(6), dt)


def test_dintegrate_matches_pinocchio():
    from cbkit.derivatives import dintegrate

    robot = _quiet(from_urdf, example_robot_urdf(FLOATING[0]), floating=True)
    ref = PinocchioReference(robot)
    q, _, _ = random_states(robot, 12, 5)
    dv = np.random.default_rng(5).normal(size=(12, robot.nv))
    dv[:3, 3:6] *= 1e-6  # the series branch
    dv[3, 3:6] = 0.0
    D0, D1 = dintegrate(robot, q, dv)
    for s in range(12):
        for D, arg in ((D0, pin.ArgumentPosition.ARG0), (D1, pin.ArgumentPosition.ARG1)):
            np.testing.assert_allclose(D[s], pin.dIntegrate(ref.engine.pm, q[s], dv[s], arg), rtol=0, atol=1e-13)


@pytest.mark.parametrize("robot", [cbkit.load_robot("cincinnati_t3"), cbkit.load_robot("ibm_7576_scara"),
                                   cbkit.random_robot(21, types="RP")], ids=lambda r: r.name)
def test_rk4_transition_and_its_jacobians_match_mujocos_rk4(robot):
    """RK4 as MuJoCo's mjINT_RK4: the step equals ``mj_step`` to rounding; A and B equal
    centred differences (eps 1e-6) of MuJoCo's own RK4 ``mj_step`` within their error
    (mjd_transitionFD refuses RK4 in MuJoCo 4.2: "RK4 integrator is not supported")."""
    from cbkit.derivatives import transition, transition_derivatives

    h, eps = 2e-3, 1e-6
    mujoco, m, qa, va = _mujoco_with_motors(robot, h)
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    d = mujoco.MjData(m)
    q, qd, _ = random_states(robot, 6, 13)
    tau = cbkit.gravity_torques(robot, q) + np.random.default_rng(13).normal(size=qd.shape) * 5
    A, B = transition_derivatives(robot, q, qd, tau, h, integrator="rk4")
    qn, vn = transition(robot, q, qd, tau, h, integrator="rk4")
    nv = robot.nv

    def step(s, j, sign):
        d.qpos[qa], d.qvel[va], d.ctrl[:], d.time = q[s], qd[s], tau[s], 0.0
        if j is not None:
            (d.qpos, d.qvel, d.ctrl)[j // nv][(qa, va, np.arange(nv))[j // nv][j % nv]] += sign * eps
        mujoco.mj_step(m, d)
        return np.r_[d.qpos[qa], d.qvel[va]]

    for s in range(len(q)):
        scale = max(1.0, np.abs(np.r_[q[s], qd[s]]).max())
        np.testing.assert_allclose(step(s, None, 0), np.r_[qn[s], vn[s]], rtol=0, atol=1e-12 * scale)
        fd = np.array([(step(s, j, 1) - step(s, j, -1)) / (2 * eps) for j in range(3 * nv)]).T
        assert np.abs(A[s] - fd[:, :2 * nv]).max() <= 1e-8 * scale
        assert np.abs(B[s] - fd[:, 2 * nv:]).max() <= 1e-8 * scale
    # the exact RK4 Jacobians are not semi-implicit Euler's (the integrator is honoured)
    Ae, _ = transition_derivatives(robot, q, qd, tau, h)
    assert np.abs(A - Ae).max() > 1e-3 * h * h * np.abs(A).max()


def test_transition_refuses_an_unknown_integrator():
    from cbkit.derivatives import transition, transition_derivatives

    robot = cbkit.load_robot("cincinnati_t3")
    for bad in ("RK4", "implicit", None, 4):
        with pytest.raises(cbkit.InputError, match="integrator must be one of"):
            transition(robot, robot.home, np.zeros(6), np.zeros(6), 1e-3, integrator=bad)
        with pytest.raises(cbkit.InputError, match="integrator must be one of"):
            transition_derivatives(robot, robot.home, np.zeros(6), np.zeros(6), 1e-3, integrator=bad)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_floating_transition_jacobians_against_central_differences(integrator):
    """A floating quadruped: A and B against central differences of cbkit's transition in
    the tangent spaces (perturbations q (+) e, the results compared by Pinocchio's
    ``difference``), within the differences' error; the quaternion stays unit."""
    from functools import partial

    from cbkit.derivatives import transition as transition_any
    from cbkit.derivatives import transition_derivatives as derivatives_any

    transition = partial(transition_any, integrator=integrator)
    transition_derivatives = partial(derivatives_any, integrator=integrator)

    robot = _quiet(from_urdf, example_robot_urdf(FLOATING[0]), floating=True)
    ref = PinocchioReference(robot)
    assert (ref.qperm == np.arange(robot.nq)).all()  # Pinocchio's q is cbkit's here
    m, h, eps = ref.engine.pm, 5e-3, 1e-6
    q, qd, _ = random_states(robot, 3, 6)
    tau = np.random.default_rng(6).normal(size=qd.shape)
    A, B = transition_derivatives(robot, q, qd, tau, h)
    nv = robot.nv
    for s in range(len(q)):
        q1, v1 = transition(robot, q[s], qd[s], tau[s], h)
        assert abs(np.linalg.norm(q1[3:7]) - 1.0) < 1e-14
        cols = []
        for j in range(2 * nv + nv):
            e = np.zeros(nv)
            e[j % nv] = eps
            def at(sign):
                if j < nv:
                    return transition(robot, integrate(robot, q[s], sign * e), qd[s], tau[s], h)
                if j < 2 * nv:
                    return transition(robot, q[s], qd[s] + sign * e, tau[s], h)
                return transition(robot, q[s], qd[s], tau[s] + sign * e, h)
            (qp, vp), (qm, vm) = at(1), at(-1)
            dq = pin.difference(m, qm, qp) / (2 * eps)
            cols.append(np.r_[dq, (vp - vm) / (2 * eps)])
        J = np.array(cols).T
        scale = max(1.0, np.abs(J).max())
        np.testing.assert_allclose(A[s], J[:, :2 * nv], rtol=0, atol=1e-8 * scale)
        np.testing.assert_allclose(B[s], J[:, 2 * nv:], rtol=0, atol=1e-8 * scale)


def test_a_batch_runs_in_chunks_with_the_same_numbers(monkeypatch):
    import cbkit.derivatives as der

    robot = cbkit.random_robot(2, types="RPSF")
    q, qd, qdd = random_states(robot, 40, 2)
    whole = rnea_derivatives(robot, q, qd, qdd, backend="numpy")  # the reference chunks; the kernels do not
    monkeypatch.setattr(der, "WORK_VALUES", 1)  # one state a chunk
    assert len(der.chunks(robot, 40)) == 40
    parts = rnea_derivatives(robot, q, qd, qdd, backend="numpy")
    for a, b in zip(whole, parts):
        np.testing.assert_array_equal(a, b)


def test_a_batch_too_large_is_refused_before_it_runs():
    robot = cbkit.load_robot("cincinnati_t3")
    shape = (5 * 10**6, robot.nq)  # 5.4e8 values of results, past MAX_BATCH_VALUES (2.7e8)
    q, zero = np.broadcast_to(robot.home, shape), np.broadcast_to(np.zeros(robot.nq), shape)  # views: no memory
    with pytest.raises(cbkit.InputError, match="MAX_BATCH_VALUES"):
        rnea_derivatives(robot, q, zero, zero)
    with pytest.raises(cbkit.InputError, match="MAX_BATCH_VALUES"):
        cbkit.joint_torque_regressor(robot, q, zero, zero)


@pytest.mark.parametrize("robot", [cbkit.load_robot("cincinnati_t3"), cbkit.load_robot("ibm_7576_scara"),
                                   cbkit.random_robot(21, types="RP")], ids=lambda r: r.name)
def test_inverse_dynamics_derivatives_against_mujocos_mjd_inverse_fd(robot):
    """mjd_inverseFD differences forward (eps 1e-6), so its error is a forward difference's:
    truncation eps/2 |d2tau| (the second derivative estimated here by a central second
    difference of cbkit's tau, step 1e-4) plus rounding. The exact derivatives must sit
    within that of MuJoCo's, entry by entry; and MuJoCo's equal cbkit's own forward
    differences to rounding."""
    mujoco, m, qa, va = _mujoco_with_motors(robot, 1e-3)
    d = mujoco.MjData(m)
    q, qd, qdd = random_states(robot, 10, 13)
    dq, dv = rnea_derivatives(robot, q, qd, qdd)
    eps, h2 = 1e-6, 1e-4
    P = np.ix_(va, va)
    for s in range(len(q)):
        d.qpos[qa], d.qvel[va], d.qacc[va] = q[s], qd[s], qdd[s]
        mujoco.mj_inverse(m, d)
        DfDq, DfDv, DfDa = (np.zeros((m.nv, m.nv)) for _ in range(3))
        mujoco.mjd_inverseFD(m, d, eps, 0, DfDq, DfDv, DfDa, None, None, None, None)
        tau0 = cbkit.rnea(robot, q[s], qd[s], qdd[s])
        Q, V, A = (np.tile(x[s], (robot.nv, 1)) for x in (q, qd, qdd))
        E = np.eye(robot.nv)
        # two tau (MuJoCo's, cbkit's) that agree to ~1e-14 of their size, differenced over eps
        rounding = 1e-14 * max(1.0, np.abs(tau0).max()) / eps
        for k, (exact, mj) in enumerate(((dq[s], DfDq.T[P]), (dv[s], DfDv.T[P]))):  # MuJoCo's are transposed
            at = (lambda dx: cbkit.rnea(robot, Q + dx, V, A)) if k == 0 else (lambda dx: cbkit.rnea(robot, Q, V + dx, A))
            fwd = ((at(eps * E) - tau0) / eps).T
            second = ((at(h2 * E) - 2 * tau0 + at(-h2 * E)) / h2**2).T
            assert np.abs(mj - fwd).max() <= rounding
            assert (np.abs(mj - exact) <= 0.5 * eps * np.abs(second) * 1.5 + rounding + 1e-9).all()
        assert np.abs(DfDa.T[P] - cbkit.mass_matrix(robot, q[s])).max() <= 1e-7 * max(1.0, np.abs(DfDa).max())


# -- against Drake's automatic differentiation ----------------------------------------------------


def _drake_autodiff_derivatives(robot, q, qd, qdd):
    """dtau/dq, dtau/dqd by Drake's AutoDiffXd plant (``ToAutoDiffXd``) on cbkit's export,
    read by the validation's Drake adapter (mimic joints as own joints, coupled back by G;
    gravity as the adapter applies it: ``CalcInverseDynamics - CalcGravityGeneralizedForces``)."""
    pytest.importorskip("pydrake", reason="the autodiff reference is Drake's")
    from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff
    from pydrake.multibody.tree import MultibodyForces_

    from cbkit.validation.suite import robot_engines

    e = robot_engines(robot, ["drake"])["drake"]
    plant = e.plant.ToAutoDiffXd()
    ctx = plant.CreateDefaultContext()
    G = e._Gv
    out_q, out_v = [], []
    for s in range(len(q)):
        x, v, a = e._x(q[s]), G @ qd[s], G @ qdd[s]
        nt = len(x)
        z = InitializeAutoDiff(np.r_[x, v]).ravel()
        const = lambda value: AutoDiffXd(float(value), np.zeros(2 * nt))  # noqa: E731
        qad = np.array([const(0.0) for _ in range(plant.num_positions())], dtype=object)
        vad = np.array([const(0.0) for _ in range(plant.num_velocities())], dtype=object)
        vdot = np.array([const(0.0) for _ in range(plant.num_velocities())], dtype=object)
        for k in range(nt):
            qad[e._qadr[k]], vad[e._vsel[k]], vdot[e._vsel[k]] = z[k], z[nt + k], const(a[k])
        plant.SetPositions(ctx, qad)
        plant.SetVelocities(ctx, vad)
        tau = plant.CalcInverseDynamics(ctx, vdot, MultibodyForces_[AutoDiffXd](plant)) \
            - plant.CalcGravityGeneralizedForces(ctx)
        D = ExtractGradient(tau)[e._vsel]
        out_q.append(G.T @ D[:, :nt] @ G), out_v.append(G.T @ D[:, nt:] @ G)
    return np.array(out_q), np.array(out_v)


DRAKE_ROBOTS = [*(cbkit.load_robot(n) for n in cbkit.bundled_robots()),
                *(cbkit.random_robot(seed, types="RPSF") for seed in (1, 6, 11, 16, 26))]


@pytest.mark.parametrize("robot", DRAKE_ROBOTS, ids=lambda r: r.name)
def test_against_drakes_automatic_differentiation(robot):
    q, qd, qdd = random_states(robot, 20, 37)
    dq, dv = rnea_derivatives(robot, q, qd, qdd)
    Dq, Dv = _drake_autodiff_derivatives(robot, q, qd, qdd)
    _assert_close("dtau/dq vs Drake autodiff", dq, Dq)
    _assert_close("dtau/dqd vs Drake autodiff", dv, Dv)


# -- the Jacobian's time derivative ---------------------------------------------------------------


@pytest.mark.parametrize("robot, frame, link", [
    (cbkit.load_robot("unimate_2000"), None, None),
    (cbkit.load_robot("cincinnati_t3"), 3, None),
    (cbkit.random_robot(3, types="RPSF"), None, None),
    (_quiet(from_urdf, example_robot_urdf(FLOATING[0]), floating=True), "FL_FOOT", "FL_FOOT"),
], ids=lambda x: getattr(x, "name", str(x)))
def test_jacobian_time_derivative_matches_pinocchio_and_cbkits_jacobian_dot_qd(robot, frame, link):
    from cbkit.converters.urdf import frame_link_name
    from cbkit.derivatives import jacobian_time_derivative

    q, qd, _ = random_states(robot, 30, 14)
    J, Jd = jacobian_time_derivative(robot, q, qd, frame=frame)
    assert scaled(J.reshape(30, -1), cbkit.jacobian(robot, q, frame=frame).reshape(30, -1)) <= 1e-12
    assert scaled(np.einsum("nij,nj->ni", Jd, qd), cbkit.jacobian_dot_qd(robot, q, qd, frame=frame)) <= 1e-12
    ref = PinocchioReference(robot)
    e = ref.engine
    fid = e.pm.getFrameId(link or frame_link_name(robot.n + 1 if frame is None else frame))
    pins = []
    for s in range(len(q)):
        G, sel = ref._state(q[s], qd[s])
        pin.computeJointJacobiansTimeVariation(e.pm, e.pd, e._q, e._v)
        pin.updateFramePlacements(e.pm, e.pd)
        Jp = pin.getFrameJacobianTimeVariation(e.pm, e.pd, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        pins.append((Jp[:, sel] @ G)[:, ref.vperm])
    assert scaled(Jd.reshape(30, -1), np.array(pins).reshape(30, -1)) <= 1e-12
    # and central differences of cbkit's own Jacobian along qd
    h = 1e-6
    for s in range(3):
        fd = (cbkit.jacobian(robot, integrate(robot, q[s], h * qd[s]), frame=frame)
              - cbkit.jacobian(robot, integrate(robot, q[s], -h * qd[s]), frame=frame)) / (2 * h)
        np.testing.assert_allclose(Jd[s], fd, rtol=0, atol=1e-7 * max(1.0, np.abs(fd).max()))


# -- the derivatives of a frame's velocity and acceleration (issue 36, build 2) ----------------

_REFS = {"local_world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED, "local": pin.ReferenceFrame.LOCAL,
         "world": pin.ReferenceFrame.WORLD}


def _pinocchio_frame_derivatives(robot, q, qd, qdd, link, reference, text=None):
    """Pinocchio's getFrameVelocityDerivatives / getFrameAccelerationDerivatives after
    computeForwardKinematicsDerivatives, in cbkit's coordinates (``G``, the permutation)."""
    ref = PinocchioReference(robot, text)
    e = ref.engine
    fid = e.pm.getFrameId(link)
    assert fid < len(e.pm.frames), link
    out = []
    for s in range(len(q)):
        G, sel = ref._state(q[s], qd[s])
        a = np.zeros(e.pm.nv)
        a[sel] = G @ ref._engine_vector(qdd[s], ref.vperm)
        pin.computeForwardKinematicsDerivatives(e.pm, e.pd, e._q, e._v, a)
        pin.updateFramePlacements(e.pm, e.pd)
        vq, vv = pin.getFrameVelocityDerivatives(e.pm, e.pd, fid, _REFS[reference])
        _, aq, av, aa = pin.getFrameAccelerationDerivatives(e.pm, e.pd, fid, _REFS[reference])
        out.append([(D[:, sel] @ G)[:, ref.vperm] for D in (vq, vv, aq, av, aa)])
    return [np.array([o[k] for o in out]) for k in range(5)]


def _tree_case(seed, floating=False):
    tree = random_tree_urdf(seed)
    return _quiet(from_urdf, tree.text, floating=floating), tree.leaves[-1], tree.text


FRAME_ROBOTS = [
    (cbkit.load_robot("unimate_2000"), None, None),  # the S joint
    (cbkit.load_robot("cincinnati_t3"), 3, None),
    *((cbkit.random_robot(seed, types="RPSF"), None, None) for seed in (31, 32, 33)),
    *(_tree_case(seed) for seed in (3, 4, 5)),  # random trees with mimic joints, on the file Pinocchio parses
    _tree_case(7, floating=True),
    (_quiet(from_urdf, example_robot_urdf(FLOATING[0]), floating=True), "FL_FOOT", None),
]


@pytest.mark.parametrize("robot, frame, text", FRAME_ROBOTS, ids=lambda x: getattr(x, "name", "") or str(x)[:12])
@pytest.mark.parametrize("reference", list(_REFS))
def test_frame_velocity_and_acceleration_derivatives_match_pinocchio(robot, frame, text, reference):
    from cbkit.converters.urdf import frame_link_name
    from cbkit.derivatives import frame_acceleration_derivatives, frame_velocity_derivatives

    link = frame if isinstance(frame, str) else frame_link_name(robot.n + 1 if frame is None else frame)
    q, qd, qdd = (tree_states(robot, 12, 15) if text else random_states(robot, 12, 15))
    vq, vv = frame_velocity_derivatives(robot, q, qd, frame=frame, reference=reference)
    aq, av, aa = frame_acceleration_derivatives(robot, q, qd, qdd, frame=frame, reference=reference)
    pvq, pvv, paq, pav, paa = _pinocchio_frame_derivatives(robot, q, qd, qdd, link, reference, text)
    if reference == "local_world_aligned":
        # Pinocchio's LOCAL_WORLD_ALIGNED dv/dq and da/dq are the WORLD ones moved to the
        # frame's origin p held still; the derivative of the LWA vector itself (cbkit's)
        # adds the origin's own motion: w x dp/dq, alpha x dp/dq, with dp/dq = J_lin
        from cbkit.derivatives import jacobian_time_derivative

        J, Jd = jacobian_time_derivative(robot, q, qd, frame=frame)
        w = np.einsum("nij,nj->ni", J[:, 3:], qd)
        alpha = np.einsum("nij,nj->ni", J[:, 3:], qdd) + np.einsum("nij,nj->ni", Jd[:, 3:], qd)
        pvq[:, :3] += np.cross(w[:, :, None], J[:, :3], axis=1)
        paq[:, :3] += np.cross(alpha[:, :, None], J[:, :3], axis=1)
    for name, mine, theirs in (("dv/dq", vq, pvq), ("dv/dqd", vv, pvv), ("da/dq", aq, paq), ("da/dqd", av, pav),
                               ("da/dqdd", aa, paa)):
        _assert_close(name, mine, theirs, tol=1e-10)
    J = cbkit.jacobian(robot, q, frame=frame, reference=reference)
    assert scaled(vv.reshape(12, -1), J.reshape(12, -1)) <= 1e-12
    assert scaled(aa.reshape(12, -1), J.reshape(12, -1)) <= 1e-12


def test_frame_derivatives_against_central_differences():
    """dv/dq against central differences of ``J(q) qd`` along ``q (+) h e_j`` (a floating
    root too); da/dq, da/dqd against those of the spatial acceleration ``J qdd + dJ/dt qd``
    (``jacobian_time_derivative``), within the step's error."""
    from cbkit.derivatives import frame_acceleration_derivatives, frame_velocity_derivatives, jacobian_time_derivative

    for robot, frame in ((cbkit.random_robot(41, types="RPSF"), None),
                         (_quiet(from_urdf, example_robot_urdf(FLOATING[0]), floating=True), "FL_FOOT")):
        q, qd, qdd = random_states(robot, 3, 16)
        vq, _ = frame_velocity_derivatives(robot, q, qd, frame=frame)
        aq, av, _ = frame_acceleration_derivatives(robot, q, qd, qdd, frame=frame)

        def vel(qs, vs):
            return cbkit.jacobian(robot, qs, frame=frame) @ vs

        def acc(qs, vs):  # the spatial acceleration: the classical one less w x v
            J, Jd = jacobian_time_derivative(robot, qs, vs, frame=frame)
            out, v = J @ qdd[s] + Jd @ vs, J @ vs
            out[:3] -= np.cross(v[3:], v[:3])
            return out

        h = 1e-6
        for s in range(3):
            for j in range(robot.nv):
                e = np.zeros(robot.nv)
                e[j] = h
                qp, qm = integrate(robot, q[s], e), integrate(robot, q[s], -e)
                for mine, f in ((vq, vel), (aq, acc)):
                    fd = (f(qp, qd[s]) - f(qm, qd[s])) / (2 * h)
                    np.testing.assert_allclose(mine[s][:, j], fd, rtol=0, atol=1e-7 * max(1.0, np.abs(fd).max()))
                fd = (acc(q[s], qd[s] + e) - acc(q[s], qd[s] - e)) / (2 * h)
                np.testing.assert_allclose(av[s][:, j], fd, rtol=0, atol=1e-7 * max(1.0, np.abs(fd).max()))


def test_frame_derivatives_refuse_bad_input():
    from cbkit.derivatives import frame_acceleration_derivatives, frame_velocity_derivatives

    robot = cbkit.load_robot("cincinnati_t3")
    z = np.zeros(6)
    with pytest.raises(cbkit.InputError, match="unknown reference"):
        frame_velocity_derivatives(robot, robot.home, z, reference="body")
    with pytest.raises(cbkit.InputError, match="no frame or link named"):
        frame_acceleration_derivatives(robot, robot.home, z, z, frame="nowhere")
    with pytest.raises(cbkit.InputError):
        frame_velocity_derivatives(robot, robot.home, np.full(6, np.nan))
    # the base frame is at rest: zero derivatives
    vq, vv = frame_velocity_derivatives(robot, robot.home, np.ones(6), frame=1)
    assert not vq.any() and not vv.any()


# -- closed chains: the derivatives of the constrained forward dynamics (issue 36) -------------

MECHANISMS = ("four_bar", "slider_crank")


def _mechanism(name):
    from pathlib import Path

    return cbkit.load_robot(str(Path(__file__).parents[1] / "robots" / "mechanisms" / f"{name}.toml"))


def _closed_central(robot, q, qd, tau, which, h=1e-6):
    """Central differences of cbkit's constrained qdd along each coordinate of q, qd or tau
    (every direction: the loop opened by the step too)."""
    from cbkit.loops import constrained_forward_dynamics

    cols = []
    for j in range(robot.nv):
        e = np.zeros(robot.nv)
        e[j] = h
        plus, minus = [q, qd, tau], [q, qd, tau]
        if which == 0:  # q (+) e: the tangent of a floating root
            plus[0], minus[0] = integrate(robot, q, e), integrate(robot, q, -e)
        else:
            plus[which], minus[which] = plus[which] + e, minus[which] - e
        cols.append((constrained_forward_dynamics(robot, *plus).qdd - constrained_forward_dynamics(robot, *minus).qdd)
                    / (2 * h))
    return np.array(cols).T


@pytest.mark.parametrize("name", MECHANISMS + ("floating slider_crank",))
def test_closed_forward_dynamics_derivatives_against_central_differences(name):
    from cbkit.derivatives import closed_forward_dynamics_derivatives
    from validation.loops_check import floating_variant, loop_states

    robot = _mechanism(name.split()[-1])
    if name.startswith("floating"):  # on a free-floating body: the tangent convention through the loop
        robot = floating_variant(robot)
    q, qd, tau = loop_states(robot, 4, 0, spread=0.3)
    D = closed_forward_dynamics_derivatives(robot, q, qd, tau)
    for s in range(len(q)):
        for which in range(3):
            fd = _closed_central(robot, q[s], qd[s], tau[s], which)  # rounding ~1e-16 |qdd| / h and the pinv
            np.testing.assert_allclose(D[which][s], fd, rtol=0, atol=1e-6 * max(1.0, np.abs(fd).max()))


@pytest.mark.parametrize("name", MECHANISMS)
def test_closed_forward_dynamics_derivatives_against_pinocchio(name):
    """Against Pinocchio 4.1's rigid constraint models (validation/loops_check.py's
    builder): ``computeConstraintDynamicsDerivatives``' ddq_dtau to 1e-10 and its ddq_dv
    along the velocities the closure admits (null J_c; off it the two formulations'
    drift terms differ) to 1e-10. Its ddq_dq is not the derivative of its own
    ``constraintDynamics`` for these two-body constraints (it misses its own central
    differences by tens of rad/s^2 a rad): along the closed manifold's tangent (dq in
    null J_c, dqd keeping J_c qd = 0) cbkit's dq and dqd derivatives are held to central
    differences of Pinocchio's ``constraintDynamics`` instead, within 1e-6 of the scale."""
    from cbkit.derivatives import closed_forward_dynamics_derivatives
    from cbkit.loops import closure_jacobian
    from validation.loops_check import _PinMechanism, loop_states

    robot = _mechanism(name)
    q, qd, tau = loop_states(robot, 4, 1, spread=0.3)
    Dq, Dv, Dt = closed_forward_dynamics_derivatives(robot, q, qd, tau)
    pm = _PinMechanism(robot)
    h = 1e-6
    for s in range(len(q)):
        pm.dynamics(q[s], qd[s], tau[s])
        pin.computeConstraintDynamicsDerivatives(pm.m, pm.d, pm.models, pm.datas, pm.prox)
        iv = pm.iv
        Pv, Pt = (np.array(X)[np.ix_(iv, iv)] for X in (pm.d.ddq_dv, pm.d.ddq_dtau))
        assert np.abs(Dt[s] - Pt).max() <= 1e-10 * np.abs(Pt).max()
        Jc = closure_jacobian(robot, q[s])
        _, sv, Vt = np.linalg.svd(Jc)
        N = Vt[int(np.sum(sv > 1e-10 * sv[0])):].T
        assert N.shape[1] >= 1
        assert np.abs((Dv[s] - Pv) @ N).max() <= 1e-10 * max(1.0, np.abs(Pv).max())
        for k in range(N.shape[1]):
            dq = N[:, k]
            dJ = (closure_jacobian(robot, q[s] + h * dq) - closure_jacobian(robot, q[s] - h * dq)) / (2 * h)
            dqd = -np.linalg.pinv(Jc) @ (dJ @ qd[s])
            fd = (pm.dynamics(q[s] + h * dq, qd[s] + h * dqd, tau[s])[0]
                  - pm.dynamics(q[s] - h * dq, qd[s] - h * dqd, tau[s])[0]) / (2 * h)
            mine = Dq[s] @ dq + Dv[s] @ dqd
            np.testing.assert_allclose(mine, fd, rtol=0, atol=1e-6 * max(1.0, np.abs(fd).max()))


def test_closed_forward_dynamics_derivatives_refuse_what_they_cannot_differentiate():
    import dataclasses

    from cbkit.derivatives import closed_forward_dynamics_derivatives

    robot = _mechanism("four_bar")
    z = np.zeros(robot.nv)
    with pytest.raises(cbkit.InputError, match="has no loops"):
        closed_forward_dynamics_derivatives(cbkit.load_robot("cincinnati_t3"), np.zeros(6), np.zeros(6), np.zeros(6))
    distance = dataclasses.replace(robot.loops[0], type="distance", length=0.1)
    with pytest.raises(cbkit.InputError, match="not 'distance'"):
        closed_forward_dynamics_derivatives(dataclasses.replace(robot, loops=(distance,)), robot.home, z, z)
    with pytest.raises(cbkit.InputError):
        closed_forward_dynamics_derivatives(robot, robot.home, np.full(robot.nv, np.inf), z)


def test_frame_derivatives_of_a_batch_in_chunks_equal_one_pass(monkeypatch):
    import cbkit.derivatives as der

    robot = cbkit.random_robot(42, types="RPSF")
    q, qd, qdd = random_states(robot, 7, 17)
    whole = der.frame_acceleration_derivatives(robot, q, qd, qdd)
    monkeypatch.setattr(der, "WORK_VALUES", 1)  # one state a chunk
    for a, b in zip(whole, der.frame_acceleration_derivatives(robot, q, qd, qdd)):
        np.testing.assert_array_equal(a, b)
    one = der.frame_velocity_derivatives(robot, q[3], qd[3])
    for a, b in zip(one, der.frame_velocity_derivatives(robot, q, qd)):
        assert a.shape == (6, robot.nv)
        np.testing.assert_allclose(a, b[3], rtol=0, atol=1e-14)


@pytest.mark.parametrize("kind", ["hinge", "weld", "point+coupling"])
def test_closed_derivatives_of_every_loop_type_on_a_spatial_chain(kind):
    """A random nine-joint R/P/S chain with a loop from link 1 to link 9 (hinge, weld, or
    point plus a gear coupling), at random states that do not close it (qdd is defined
    there too): J_c has full row rank, and the derivatives equal central differences of
    cbkit's constrained dynamics within 1e-6 of the scale."""
    import dataclasses

    from cbkit.derivatives import closed_forward_dynamics_derivatives
    from cbkit.model import Loop

    base = cbkit.random_robot(51, n=9, types="RPS")
    loops = (Loop(name="x", type=kind.split("+")[0], frames=(base.link_names[0], base.link_names[-1])),)
    if "coupling" in kind:
        loops += (Loop(name="gear", type="coupling", joints=(base.variable_names[0], base.variable_names[2]),
                       ratio=-0.4, offset=0.2),)
    robot = dataclasses.replace(base, loops=loops)
    q, qd, _ = random_states(robot, 2, 4)
    tau = np.random.default_rng(4).normal(size=qd.shape)
    D = closed_forward_dynamics_derivatives(robot, q, qd, tau)
    from cbkit.loops import closure_jacobian

    for s in range(len(q)):
        assert np.linalg.matrix_rank(closure_jacobian(robot, q[s])) == robot.closure_equations
        for which in range(3):
            fd = _closed_central(robot, q[s], qd[s], tau[s], which)
            np.testing.assert_allclose(D[which][s], fd, rtol=0, atol=1e-6 * max(1.0, np.abs(fd).max()))
