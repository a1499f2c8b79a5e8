"""C-B trees (issue 19) against Pinocchio on seeded random URDF trees, a second algorithm,
round trips through ``to_urdf`` and bad input.

The random trees come from ``tests/urdf_writer.py``, which shares no code with cbkit: the
same URDF text goes to :func:`cbkit.converters.urdf.from_urdf` and to
``pinocchio.buildModelFromXML(text, mimic=True)``. Pinocchio's configuration differs from
cbkit's only in layout: a continuous joint is stored as (cos q, sin q) and a mimic joint
has no coordinate; the columns are matched by URDF joint name.

Errors are measured per state as ``max |cbkit - reference| / max(1, max |reference|)``
(``tests.helpers.scaled``, the validation suite's metric): relative to the quantity's size for
the large ones (tau, M reach tens of N m and kg m^2 on these trees), absolute below 1
(poses, Jacobians and accelerations of robots of about a metre).

Pinocchio's mass matrix of a model with a mimic joint is taken column by column from its
``rnea`` (no gravity, unit accelerations), not from its ``crba``: Pinocchio 4.1's crba is
wrong when a mimic joint hangs right below its leader and its subtree branches (seeds 0
and 28 here; ``validation/probes`` watches another case), while its rnea is right.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf, to_urdf
from tests.helpers import random_states, scaled
from tests.urdf_writer import KINDS, random_tree_urdf

#: seeds of the random URDF trees
TREE_SEEDS = tuple(range(32))
#: seeded states per tree, each computed in one batched cbkit call
N_STATES = 100
#: cbkit against Pinocchio (scaled error, see the module docstring)
TOL = 1e-9
#: cbkit's numpy reference against its compiled kernels
TOL_BACKENDS = 1e-12
#: through to_urdf and back into Pinocchio, against the original URDF in Pinocchio
TOL_ROUND_TRIP = 1e-12
BACKENDS = ("numpy", "compiled")
REFERENCES = {"local_world_aligned": pin.LOCAL_WORLD_ALIGNED, "world": pin.WORLD, "local": pin.LOCAL}


# --------------------------------------------------------------------------------------
# Pinocchio side
# --------------------------------------------------------------------------------------


class PinModel:
    """A Pinocchio model of a URDF text, with cbkit's coordinates mapped onto it by name."""

    def __init__(self, text: str, variable_names, gravity: float):
        self.model = pin.buildModelFromXML(text, mimic=True)
        self.model.gravity.linear = np.array([0.0, 0.0, -gravity])
        self.data = self.model.createData()
        self.joints = [self.model.joints[self.model.getJointId(n)] for n in variable_names]
        self.idx_v = np.array([j.idx_v for j in self.joints])
        self.mimic = any(j.shortname() == "JointModelMimic" for j in self.model.joints)

    def mass_matrix(self, Q: np.ndarray) -> np.ndarray:
        """M (nv, nv) at Pinocchio's configuration Q: its crba; with a mimic joint, the
        columns rnea(Q, 0, e_j) without gravity (see the module docstring)."""
        m, d = self.model, self.data
        if not self.mimic:
            M = pin.crba(m, d, Q).copy()
            return np.triu(M) + np.triu(M, 1).T
        gravity = m.gravity.linear.copy()
        m.gravity.linear = np.zeros(3)
        zero = np.zeros(m.nv)
        try:
            return np.column_stack([pin.rnea(m, d, Q, zero, e) for e in np.eye(m.nv)])
        finally:
            m.gravity.linear = gravity

    def q(self, q: np.ndarray) -> np.ndarray:
        """cbkit's q (dof,) as Pinocchio's configuration (nq,): (cos, sin) for a continuous joint."""
        Q = np.zeros(self.model.nq)
        for x, j in zip(q, self.joints):
            if j.nq == 2:
                Q[j.idx_q], Q[j.idx_q + 1] = np.cos(x), np.sin(x)
            else:
                Q[j.idx_q] = x
        return Q

    def v(self, v: np.ndarray) -> np.ndarray:
        V = np.zeros(self.model.nv)
        V[self.idx_v] = v
        return V

    def body(self, name: str) -> int:
        return self.model.getFrameId(name, pin.BODY)

    def dynamics(self, q, qd, qdd, tau, aba: bool) -> dict[str, np.ndarray]:
        """tau, M, bias, g and FD (aba, or M^-1 (tau - bias)) at a batch of states, in
        cbkit's column order."""
        m, d, iv = self.model, self.data, self.idx_v
        out: dict[str, list] = {k: [] for k in ("tau", "M", "bias", "g", "qdd")}
        for x, xd, xdd, t in zip(q, qd, qdd, tau):
            Q, V, A = self.q(x), self.v(xd), self.v(xdd)
            out["tau"].append(pin.rnea(m, d, Q, V, A)[iv])
            M = self.mass_matrix(Q)
            out["M"].append(M[np.ix_(iv, iv)])
            b = pin.nonLinearEffects(m, d, Q, V).copy()
            out["bias"].append(b[iv])
            out["g"].append(pin.computeGeneralizedGravity(m, d, Q)[iv])
            if aba:
                out["qdd"].append(pin.aba(m, d, Q, V, self.v(t))[iv])
            else:
                out["qdd"].append(np.linalg.solve(M, self.v(t) - b)[iv])
        return {k: np.array(v) for k, v in out.items()}

    def poses(self, q, names) -> dict[str, np.ndarray]:
        """The world pose (N, 4, 4) of each named URDF link (its BODY frame)."""
        ids = {n: self.body(n) for n in names}
        out: dict[str, list] = {n: [] for n in names}
        for x in q:
            pin.framesForwardKinematics(self.model, self.data, self.q(x))
            for n, f in ids.items():
                out[n].append(self.data.oMf[f].homogeneous.copy())
        return {n: np.array(v) for n, v in out.items()}

    def jacobians(self, q, names) -> dict[tuple[str, str], np.ndarray]:
        """The (N, 6, dof) Jacobian of each named link in each of the three references."""
        ids = {n: self.body(n) for n in names}
        out: dict[tuple[str, str], list] = {(n, r): [] for n in names for r in REFERENCES}
        for x in q:
            pin.computeJointJacobians(self.model, self.data, self.q(x))
            pin.updateFramePlacements(self.model, self.data)
            for n, f in ids.items():
                for r, ref in REFERENCES.items():
                    out[n, r].append(pin.getFrameJacobian(self.model, self.data, f, ref)[:, self.idx_v])
        return {k: np.array(v) for k, v in out.items()}


@dataclass(frozen=True)
class Case:
    """A random tree, its cbkit import, seeded states and Pinocchio's answers at them."""

    tree: object
    robot: cbkit.Robot
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    pin: PinModel
    dynamics: dict
    poses: dict
    jacobians: dict


@functools.lru_cache(maxsize=None)
def case(seed: int) -> Case:
    tree = random_tree_urdf(seed)
    robot = from_urdf(tree.text)
    q, qd, qdd = random_states(robot, N_STATES, seed)
    tau = np.random.default_rng(seed + 1000).uniform(-5.0, 5.0, q.shape)
    p = PinModel(tree.text, robot.variable_names, robot.gravity)
    return Case(tree, robot, q, qd, qdd, tau, p, p.dynamics(q, qd, qdd, tau, aba=not tree.has_mimic),
                p.poses(q, tree.links), p.jacobians(q, tree.leaves))


# --------------------------------------------------------------------------------------
# 1. random trees against Pinocchio
# --------------------------------------------------------------------------------------


def test_random_trees_cover_the_cases():
    """The seeds draw what the comparisons are meant to cover: every joint kind, trees
    (not chains) with branches both shallow and deep, mimic leaders on another branch
    and of the other type, and oblique axes."""
    trees = [random_tree_urdf(s) for s in TREE_SEEDS]
    robots = [from_urdf(t.text) for t in trees]
    kinds = {k for t in trees for k in t.kinds}
    assert kinds == set(KINDS)
    assert sum(not r.is_chain for r in robots) >= 0.8 * len(robots)
    assert {t.depth for t in trees} >= set(range(3, 9))
    assert sum(t.has_mimic for t in trees) >= 10
    off_branch = cross_type = 0
    for r in robots:
        for i, j in enumerate(r.joints):
            if j.mimic is not None:
                off_branch += j.mimic.leader not in r.ancestors[i]
                cross_type += r.joints[j.mimic.leader].type is not j.type
    assert off_branch >= 5 and cross_type >= 3
    assert sum(len(set(t.massless) - {"base"}) for t in trees) >= 10
    axes = np.array([[float(v) for v in a.split()] for t in trees for a in re.findall(r'<axis xyz="([^"]+)"', t.text)])
    oblique = (np.abs(axes) > 1e-3).sum(axis=1) == 3
    assert np.allclose(np.linalg.norm(axes, axis=1), 1.0) and 0.5 * len(axes) < oblique.sum() < len(axes)


@pytest.mark.parametrize("seed", TREE_SEEDS, ids=lambda s: f"seed{s}")
def test_tree_coordinates_match_pinocchio(seed):
    """cbkit's q has exactly Pinocchio's coordinates (every movable joint that mimics no
    other, once), its links and frames every URDF link."""
    c = case(seed)
    m = c.pin.model
    movable = {n for n, j in zip(m.names[1:], m.joints[1:]) if j.nv > 0}
    assert sorted(c.robot.variable_names) == sorted(movable)
    assert c.robot.dof == m.nv
    assert {f.name for f in c.robot.frames} >= set(c.tree.links)
    assert c.robot.coupled == c.tree.has_mimic


@pytest.mark.parametrize("seed", TREE_SEEDS, ids=lambda s: f"seed{s}")
def test_link_poses_match_pinocchio(seed):
    """The world pose of every URDF link (cbkit.frame_pose by the link's name against
    Pinocchio's BODY frame), both backends, 100 states, to 1e-9."""
    c = case(seed)
    for backend in BACKENDS:
        for name in c.tree.links:
            H = cbkit.frame_pose(c.robot, c.q, name, backend=backend)
            assert scaled(H, c.poses[name]) < TOL, (backend, name)


@pytest.mark.parametrize("seed", TREE_SEEDS, ids=lambda s: f"seed{s}")
def test_dynamics_match_pinocchio(seed):
    """tau (rnea and inverse_dynamics, both backends), M (both), bias, g and forward
    dynamics (both; Pinocchio's aba, or M^-1 (tau - bias) from its crba and
    nonLinearEffects when a joint mimics another) at 100 states, to 1e-9 scaled."""
    c = case(seed)
    ref = c.dynamics
    for backend in BACKENDS:
        assert scaled(cbkit.rnea(c.robot, c.q, c.qd, c.qdd, backend=backend), ref["tau"]) < TOL, backend
        d = cbkit.inverse_dynamics(c.robot, c.q, c.qd, c.qdd, backend=backend)
        assert scaled(d.tau, ref["tau"]) < TOL, backend
        assert scaled(cbkit.mass_matrix(c.robot, c.q, backend=backend), ref["M"]) < TOL, backend
        assert scaled(cbkit.forward_dynamics(c.robot, c.q, c.qd, c.tau, backend=backend), ref["qdd"]) < TOL, backend
    assert scaled(cbkit.bias_forces(c.robot, c.q, c.qd), ref["bias"]) < TOL
    assert scaled(cbkit.gravity_torques(c.robot, c.q), ref["g"]) < TOL


@pytest.mark.parametrize("seed", TREE_SEEDS, ids=lambda s: f"seed{s}")
def test_leaf_jacobians_match_pinocchio(seed):
    """The Jacobian of every leaf link in the three references (Pinocchio's
    LOCAL_WORLD_ALIGNED, WORLD, LOCAL; mimic columns folded onto the leader), 100
    states, to 1e-9; the compiled kernels here, the numpy path held equal to them in
    :func:`test_numpy_and_compiled_agree_on_trees` (the change of reference is one
    numpy function for both)."""
    c = case(seed)
    for name in c.tree.leaves:
        for ref in REFERENCES:
            J = cbkit.jacobian(c.robot, c.q, frame=name, reference=ref, backend="compiled")
            assert scaled(J, c.jacobians[name, ref]) < TOL, (name, ref)


@pytest.mark.parametrize("seed", TREE_SEEDS, ids=lambda s: f"seed{s}")
def test_numpy_and_compiled_agree_on_trees(seed):
    """cbkit's numpy reference and its compiled kernels on the same tree and states, to
    1e-12 scaled: the pose of every link, tau, joint wrenches, M, FD, and of every leaf
    link the Jacobian and d/dt(J) qd."""
    c = case(seed)
    r, q, qd, qdd = c.robot, c.q, c.qd, c.qdd

    def both(f):
        return [f(b) for b in BACKENDS]

    for name in c.tree.links:
        assert scaled(*both(lambda b: cbkit.frame_pose(r, q, name, backend=b))) < TOL_BACKENDS, name
    assert scaled(*both(lambda b: cbkit.rnea(r, q, qd, qdd, backend=b))) < TOL_BACKENDS
    dn, dc = both(lambda b: cbkit.inverse_dynamics(r, q, qd, qdd, backend=b))
    for key in ("tau", "forces", "moments"):
        assert scaled(getattr(dn, key), getattr(dc, key)) < TOL_BACKENDS, key
    assert scaled(*both(lambda b: cbkit.mass_matrix(r, q, backend=b))) < TOL_BACKENDS
    assert scaled(*both(lambda b: cbkit.forward_dynamics(r, q, qd, c.tau, backend=b))) < TOL_BACKENDS
    for name in c.tree.leaves:
        assert scaled(*both(lambda b: cbkit.jacobian(r, q, frame=name, backend=b))) < TOL_BACKENDS, name
        assert scaled(*both(lambda b: cbkit.jacobian_dot_qd(r, q, qd, frame=name, backend=b))) < TOL_BACKENDS


# --------------------------------------------------------------------------------------
# 2. the matrix method and the thesis formulation on trees
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", TREE_SEEDS, ids=lambda s: f"seed{s}")
def test_matrix_method_equals_recursive_on_trees(seed):
    """The thesis' [A] x = [b] solved by LU gives the recursion's joint forces, moments
    and tau on a tree, exact and thesis formulations (1e-10 scaled: an LU solve of a
    6n system); the thesis formulation's values are finite."""
    c = case(seed)
    q, qd, qdd = c.q[:20], c.qd[:20], c.qdd[:20]  # the LU of a 6n system per state: 20 states suffice
    for formulation in ("exact", "thesis"):
        rec = cbkit.inverse_dynamics(c.robot, q, qd, qdd, method="recursive", formulation=formulation)
        mat = cbkit.inverse_dynamics(c.robot, q, qd, qdd, method="matrix", formulation=formulation)
        for key in ("tau", "forces", "moments"):
            assert np.isfinite(getattr(mat, key)).all()
            assert scaled(getattr(mat, key), getattr(rec, key)) < 1e-10, (formulation, key)


@pytest.mark.parametrize("seed", range(8), ids=lambda s: f"seed{s}")
def test_chain_with_explicit_parents_equals_the_chain(seed):
    """A C-B chain written as a tree (every joint's parent given, i - 1) is the chain:
    every algorithm gives bit for bit what it gives with parents=None."""
    chain = cbkit.random_robot(seed)
    tree = replace(chain, joints=tuple(replace(j, parent=i - 1) for i, j in enumerate(chain.joints)))
    assert tree.is_chain and tree.parents == chain.parents and tree != chain
    q, qd, qdd = random_states(chain, 20, seed)
    for method in ("recursive", "matrix"):
        for formulation in ("exact", "thesis"):
            for backend in BACKENDS:
                a = cbkit.inverse_dynamics(chain, q, qd, qdd, method=method, formulation=formulation, backend=backend)
                b = cbkit.inverse_dynamics(tree, q, qd, qdd, method=method, formulation=formulation, backend=backend)
                for key in ("tau", "forces", "moments"):
                    assert np.array_equal(getattr(a, key), getattr(b, key)), (method, formulation, backend, key)
    for backend in BACKENDS:
        assert np.array_equal(cbkit.mass_matrix(chain, q, backend=backend), cbkit.mass_matrix(tree, q, backend=backend))
        assert np.array_equal(cbkit.forward_dynamics(chain, q, qd, qdd, backend=backend),
                              cbkit.forward_dynamics(tree, q, qd, qdd, backend=backend))
        assert np.array_equal(cbkit.jacobian(chain, q, backend=backend), cbkit.jacobian(tree, q, backend=backend))
        ka = cbkit.forward_kinematics(chain, q, qd, qdd, backend=backend)
        kb = cbkit.forward_kinematics(tree, q, qd, qdd, backend=backend)
        assert np.array_equal(ka.frames, kb.frames)


# --------------------------------------------------------------------------------------
# 3. URDF -> C-B -> URDF
# --------------------------------------------------------------------------------------


def _round_trip_errors(text: str, links, n: int, seed: int) -> dict[str, float]:
    """Scaled errors of tau, M and the poses of ``links`` between Pinocchio on the
    original URDF and Pinocchio on ``to_urdf(from_urdf(text))``, at n seeded states."""
    robot = from_urdf(text)
    exported = to_urdf(robot)
    a = PinModel(text, robot.variable_names, robot.gravity)
    b = PinModel(exported, robot.variable_names, robot.gravity)
    assert b.model.nv == a.model.nv == robot.dof
    q, qd, qdd = random_states(robot, n, seed)
    da, db = a.dynamics(q, qd, qdd, qdd, aba=False), b.dynamics(q, qd, qdd, qdd, aba=False)
    pa, pb = a.poses(q, links), b.poses(q, links)
    return {"tau": scaled(db["tau"], da["tau"]), "M": scaled(db["M"], da["M"]),
            "poses": max(scaled(pb[n_], pa[n_]) for n_ in links)}


@pytest.mark.parametrize("seed", TREE_SEEDS[::4], ids=lambda s: f"seed{s}")
def test_round_trip_random_trees(seed):
    """to_urdf of an imported random tree loads in Pinocchio alike the original: tau, M
    and the pose of every original link, to 1e-12 scaled."""
    tree = random_tree_urdf(seed)
    errors = _round_trip_errors(tree.text, tree.links, 30, seed)
    assert max(errors.values()) < TOL_ROUND_TRIP, errors


@pytest.mark.parametrize("relative", ["panda_description/urdf/panda.urdf", "talos_data/robots/talos_reduced.urdf"])
def test_round_trip_example_robots(relative):
    """The same for example-robot-data's Panda (its fingers, one mimicking the other)
    and Talos reduced (a humanoid tree, on a fixed base here)."""
    path = example_robot_urdf(relative)
    text = path.read_text()
    links = [f.name for f in from_urdf(text).frames]
    errors = _round_trip_errors(text, links, 10, 0)
    assert max(errors.values()) < TOL_ROUND_TRIP, errors


# --------------------------------------------------------------------------------------
# 4. bad input
# --------------------------------------------------------------------------------------


def _urdf(body: str) -> str:
    return f'<?xml version="1.0"?><robot name="bad">{body}</robot>'


def _link(name: str) -> str:
    return (f'<link name="{name}"><inertial><mass value="1"/>'
            '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name: str, parent: str, child: str, extra: str = "") -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>{extra}</joint>')


def test_urdf_cycle_is_an_error_naming_the_links():
    """Links joined in a loop below the root: an import error naming them."""
    text = _urdf(_link("root") + _link("arm") + _link("loop_a") + _link("loop_b")
                 + _joint("j1", "root", "arm") + _joint("j2", "loop_a", "loop_b") + _joint("j3", "loop_b", "loop_a"))
    with pytest.raises(cbkit.URDFImportError, match="cycle") as err:
        from_urdf(text)
    assert "loop_a" in str(err.value) and "loop_b" in str(err.value)


def test_urdf_cycle_without_a_root_is_an_error_naming_the_links():
    """Every link a child of another (no root at all): the error names the links of the
    loop, not only that there is none."""
    text = _urdf(_link("loop_a") + _link("loop_b") + _joint("j1", "loop_a", "loop_b") + _joint("j2", "loop_b", "loop_a"))
    with pytest.raises(cbkit.URDFImportError, match="cycle") as err:
        from_urdf(text)
    assert "loop_a" in str(err.value) and "loop_b" in str(err.value)


def test_urdf_link_with_two_parents_is_an_error_naming_it():
    text = _urdf(_link("root") + _link("a") + _link("b") + _link("twice")
                 + _joint("j1", "root", "a") + _joint("j2", "root", "b")
                 + _joint("j3", "a", "twice") + _joint("j4", "b", "twice"))
    with pytest.raises(cbkit.URDFImportError, match="twice") as err:
        from_urdf(text)
    assert "two parent" in str(err.value) and "j3" in str(err.value) and "j4" in str(err.value)


def test_urdf_mimic_of_a_missing_joint_is_an_error_naming_both():
    text = _urdf(_link("root") + _link("a") + _link("b") + _joint("j1", "root", "a")
                 + _joint("follower", "a", "b", '<mimic joint="no_such_joint" multiplier="2"/>'))
    with pytest.raises(cbkit.URDFImportError, match="follower") as err:
        from_urdf(text)
    assert "no_such_joint" in str(err.value)


def _revolute(**kw) -> cbkit.Joint:
    return cbkit.Joint(cbkit.JointType.R, h=0.1, r=0.2, **kw)


def _links(n: int) -> tuple:
    return tuple(cbkit.Link(mass=1.0, inertia=(0.01, 0.01, 0.01, 0, 0, 0), name=f"body{i}") for i in range(n))


def test_joint_on_a_missing_parent_is_a_model_error_naming_it():
    with pytest.raises(cbkit.ModelError, match="does not exist") as err:
        cbkit.Robot("bad", (_revolute(), _revolute(parent=5, name="elbow")), _links(2))
    assert "elbow" in str(err.value) and "parent" in str(err.value)


def test_parents_in_a_cycle_are_a_model_error_naming_the_links():
    joints = (_revolute(), _revolute(parent=2), _revolute(parent=1))
    with pytest.raises(cbkit.ModelError, match="cycle") as err:
        cbkit.Robot("bad", joints, _links(3))
    assert "body1" in str(err.value) and "body2" in str(err.value)


def test_mimic_of_a_missing_joint_is_a_model_error_naming_it():
    with pytest.raises(cbkit.ModelError, match="does not exist") as err:
        cbkit.Robot("bad", (_revolute(), _revolute(name="finger", mimic=cbkit.Mimic(7, 1.0, 0.0))), _links(2))
    assert "finger" in str(err.value) and "mimic" in str(err.value)


# --------------------------------------------------------------------------------------
# 5. random trees through every engine, fixed and floating (cbkit compare, whole)
# --------------------------------------------------------------------------------------

ENGINE_TREE_SEEDS = tuple(range(30))


@pytest.mark.parametrize("floating", [False, True], ids=["fixed", "floating"])
@pytest.mark.parametrize("seed", ENGINE_TREE_SEEDS, ids=lambda s: f"seed{s}")
def test_random_trees_agree_pairwise_in_every_engine(seed, floating):
    """cbkit and the three reference engines (Pinocchio, MuJoCo, Drake) on the writer's
    URDF, the whole tree, fixed and on a free root: every pair agrees to the
    comparison's tolerances (1e-9 relative for tau, M, g, bias; FD within what cond(M)
    allows; link poses and Jacobians 1e-10) on the pose of every link, tau, M, g, bias, J,
    d/dt(J) qd and FD, at 12 seeded states plus the zero pose and every coordinate at its
    limits. (PyBullet: the next test.)"""
    from cbkit.validation.compare import compare_urdf

    tree = random_tree_urdf(seed)
    c = compare_urdf(tree.text, engines=["pinocchio", "mujoco", "drake"], states=12, seed=seed, whole=True,
                     floating=floating)
    assert not c.refused, c.refused
    assert c.parties == ("cbkit", "pinocchio", "mujoco", "drake")
    # forward dynamics where M is singular (a joint that moves no mass: every party says
    # so, the diagnosis names it); everything else agrees
    bad = [(d.a, d.b, d.quantity, d.error) for d in c.disagreements if not (d.quantity == "FD" and d.causes)]
    assert not bad, bad


@pytest.mark.parametrize("floating", [False, True], ids=["fixed", "floating"])
def test_random_trees_agree_with_pybullet_too(floating):
    """The same trees through PyBullet and Pinocchio: every pair agrees (PyBullet refuses
    only a floating root without mass, which it would make a fixed base). The writer puts
    a tree on one line; PyBullet's reader cuts lines at 8191 characters, and on seed 15
    (8237) the cut fell inside link_12's inertia, which PyBullet then set to zero: tau off
    by 6e-4 relative, M by 3e-3, until the adapter wrote its file one element a line."""
    from cbkit.validation.compare import compare_urdf
    from cbkit.validation.engines.pybullet_engine import PYBULLET_LINE

    assert max(len(random_tree_urdf(s).text) for s in ENGINE_TREE_SEEDS) > PYBULLET_LINE  # the case is exercised
    for seed in ENGINE_TREE_SEEDS:
        c = compare_urdf(random_tree_urdf(seed).text, engines=["pinocchio", "pybullet"], states=12, seed=seed,
                         whole=True, floating=floating)
        if c.refused:
            assert floating and "it has no mass" in c.refused["pybullet"], (seed, c.refused)
            continue
        bad = [(d.a, d.b, d.quantity, d.error) for d in c.disagreements if not (d.quantity == "FD" and d.causes)]
        assert not bad, (seed, bad)
    if not floating:  # as loaded (the file's own lines), PyBullet meets the cut, and the message says so
        c = compare_urdf(random_tree_urdf(15).text, engines=["pybullet"], states=2, seed=15, whole=True, as_loaded=True)
        assert "reader cuts it in two" in c.refused["pybullet"]
