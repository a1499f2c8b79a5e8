"""Floating-base layouts: one state in cbkit's free-flyer layout, mapped into each engine's
own (validation/engines/layouts.py), gives the same tau, M and link poses in every pair of
engines, on whole trees of example-robot-data. No cbkit core involved."""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pytest
from lxml import etree

from cbkit.converters.example_robots import example_robot_urdf
from cbkit.validation.engines import load_engine, read_urdf
from cbkit.validation.engines.layouts import (FLOATING_LAYOUTS, BaseMap, base_positions, cbkit_base_positions,
                                              engine_base_state, quaternion_matrix)
from cbkit.validation.tolerances import tolerance

from tests.helpers import scaled

FLOATING = ("pinocchio", "mujoco", "drake", "pybullet")
TREES = {
    "solo12": "solo_description/robots/solo12.urdf",
    "anymal_c": "anymal_c_simple_description/urdf/anymal.urdf",
    "talos_reduced": "talos_data/robots/talos_reduced.urdf",  # <transmission> elements name its joints too
    "so101": "so_arm_description/urdf/so101.urdf",
    "g1": "g1_description/urdf/g1_29dof_rev_1_0.urdf",  # links without <inertial>
    "panda": "panda_description/urdf/panda.urdf",  # with its fingers (one mimics the other)
}


def physical(text: str) -> str:
    """The URDF with every inertia that is not a physical body (ANYmal C's ``hatch``: a
    rank-one tensor, which MuJoCo and Drake each replace their own way) replaced by its
    diagonal, so that the engines model the same bodies and the maps alone are tested."""
    root = etree.fromstring(text.encode())
    for el in root.iter("inertia"):
        g = lambda k: float(el.get(k, 0.0))  # noqa: E731
        I = np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")], [g("ixz"), g("iyz"), g("izz")]])
        m = np.linalg.eigvalsh(I)
        if m.min() <= 1e-9 * max(m.max(), 1e-300) or 2 * m.max() > m.sum():
            for k in ("ixy", "ixz", "iyz"):
                el.set(k, "0")
    return etree.tostring(root, encoding="unicode")


def states(nq: int, nv: int, n: int, seed: int):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.0, 1.0, (n, nq))
    q[:, :3] *= 2.0
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    q[0, 3:7] = (0.0, 0.0, 0.0, 1.0)  # the identity (PyBullet once lost it in its Euler angles: G1's g off by 0.26)
    q[1, 3:7] = (0.0, 0.0, np.sin(5e-4), np.cos(5e-4))  # near it
    return q, rng.uniform(-2, 2, (n, nv)), rng.uniform(-2, 2, (n, nv))


#: trees an engine cannot float, with the reason it gives
REFUSED = {("anymal_c", "pybullet"): "PyBullet makes a base of mass 0 a fixed base"}


@pytest.fixture(scope="module", params=list(TREES))
def tree(request):
    text = physical(example_robot_urdf(TREES[request.param]).read_text())
    model = read_urdf(text, whole=True)
    engines = {}
    for n in FLOATING:
        if (request.param, n) in REFUSED:
            from cbkit.errors import EngineError

            with pytest.raises(EngineError, match=REFUSED[(request.param, n)]):
                load_engine(n, model, 9.81, floating=True)
        else:
            engines[n] = load_engine(n, model, 9.81, floating=True)
    q, qd, qdd = states(engines["pinocchio"].nq, engines["pinocchio"].nv, 20, seed=7)
    links = list(model.chain_links)
    values = {n: dict(frames=e.frames(q, links), tau=e.inverse_dynamics(q, qd, qdd), M=e.mass_matrix(q),
                      J=e.jacobian(q, model.tip), Jdot_qd=e.jacobian_dot_qd(q, qd, model.tip))
              for n, e in engines.items()}
    return request.param, model, engines, values


@pytest.mark.parametrize("pair", list(combinations(FLOATING, 2)), ids=lambda p: "-".join(p))
def test_one_state_gives_the_same_tau_M_and_link_poses_in_both_engines(tree, pair):
    name, model, engines, values = tree
    a, b = pair
    if (name, a) in REFUSED or (name, b) in REFUSED:
        pytest.skip(f"{name}: {REFUSED.get((name, a)) or REFUSED.get((name, b))} (asserted in the fixture)")
    assert engines[a].nq == 7 + model.dof and engines[a].nv == 6 + model.dof
    for quantity in ("frames", "tau", "M", "J", "Jdot_qd"):
        err = scaled(values[a][quantity], values[b][quantity])
        assert err < tolerance("layout_maps"), (name, a, b, quantity, err)


def test_the_floating_joint_block_of_M_is_the_fixed_base_M():
    """Freeing the root adds rows and columns and leaves the joints' block alone."""
    model = read_urdf(example_robot_urdf(TREES["solo12"]), whole=True)
    q, _, _ = states(7 + model.dof, 6 + model.dof, 5, seed=3)
    for n in FLOATING:
        free = load_engine(n, model, 9.81, floating=True).mass_matrix(q)
        fixed = load_engine(n, model, 9.81).mass_matrix(q[:, 7:])
        assert scaled(free[:, 6:, 6:], fixed) < 1e-13, n


def test_the_root_pose_is_the_root_link_frame_in_the_world():
    model = read_urdf(example_robot_urdf(TREES["solo12"]), whole=True)
    q, _, _ = states(7 + model.dof, 6 + model.dof, 3, seed=5)
    for n in FLOATING:
        T = load_engine(n, model, 9.81, floating=True).frames(q, [model.root])[:, 0]
        np.testing.assert_allclose(T[:, :3, 3], q[:, :3], atol=1e-14)
        np.testing.assert_allclose(T[:, :3, :3], np.array([quaternion_matrix(x) for x in q[:, 3:7]]), atol=1e-14)


def test_the_maps_by_hand():
    """MuJoCo's qpos (w first), Drake's (quaternion first, then position); velocities into
    the world frame; the maps and their inverses."""
    q7 = np.array([1.0, 2.0, 3.0, 0.0, 0.0, np.sin(0.25), np.cos(0.25)])  # 0.5 rad about z
    np.testing.assert_array_equal(base_positions("mujoco", q7), [1, 2, 3, np.cos(0.25), 0, 0, np.sin(0.25)])
    np.testing.assert_array_equal(base_positions("drake", q7), [np.cos(0.25), 0, 0, np.sin(0.25), 1, 2, 3])
    for engine in FLOATING:
        np.testing.assert_array_equal(cbkit_base_positions(engine, base_positions(engine, q7)), q7)
    v6 = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 2.0])  # forward 1 m/s in the root frame, turning at 2 rad/s
    _, v_mj, a_mj = engine_base_state("mujoco", q7, v6, np.zeros(6))
    np.testing.assert_allclose(v_mj, [np.cos(0.5), np.sin(0.5), 0, 0, 0, 2], atol=1e-15)
    # the root frame's origin turns: its world acceleration is w x v (centripetal), 2 m/s^2 sideways
    np.testing.assert_allclose(a_mj[:3], 2.0 * np.array([-np.sin(0.5), np.cos(0.5), 0]), atol=1e-15)
    _, v_dr, _ = engine_base_state("drake", q7, v6)
    np.testing.assert_allclose(v_dr, [0, 0, 2, np.cos(0.5), np.sin(0.5), 0], atol=1e-15)
    m = BaseMap("drake", q7, v6)
    a = np.arange(6.0)
    np.testing.assert_allclose(m.acceleration_back(m.acceleration(a)), a, atol=1e-14)
    np.testing.assert_allclose(m.force(m.force_to_engine(a)), a, atol=1e-14)
    assert set(FLOATING_LAYOUTS) >= {"cbkit", *FLOATING, "pybullet"}


def test_drake_reports_the_layout_the_map_assumes():
    """The adapter reads Drake's floating coordinates by name and refuses any other order."""
    model = read_urdf(example_robot_urdf(TREES["solo12"]), whole=True)
    e = load_engine("drake", model, 9.81, floating=True)
    names = e.plant.GetPositionNames(add_model_instance_prefix=False)[e._free[0]:e._free[0] + 7]
    assert [n.rsplit("_", 1)[-1] for n in names] == ["qw", "qx", "qy", "qz", "x", "y", "z"]


def test_floating_needs_the_root_and_a_unit_quaternion():
    from cbkit.errors import EngineError

    model = read_urdf(example_robot_urdf(TREES["solo12"]), whole=True)
    e = load_engine("pinocchio", model, 9.81, floating=True)
    q = np.zeros((1, e.nq))
    q[0, 3:7] = [0, 0, 0, 0.5]
    with pytest.raises(EngineError, match="norm 0.5"):
        e.mass_matrix(q)
    leg = read_urdf(example_robot_urdf(TREES["solo12"]), base_link="FL_UPPER_LEG", tip_link="FL_FOOT")
    with pytest.raises(EngineError, match="root link"):
        load_engine("mujoco", leg, 9.81, floating=True)


#: a tree with two branches; a mimic joint on one branch follows a joint on the other, a
#: second mimic follows the first (a chain of couplings), a prismatic finger mimics with an
#: offset; rotated inertials with products of inertia
MIMIC_TREE = """<robot name="mimic_tree">
  <link name="base"><inertial><origin xyz="0 0 0.05"/><mass value="3"/><inertia ixx="0.03" iyy="0.04" izz="0.05" ixy="0.001" ixz="0" iyz="0"/></inertial></link>
  <link name="a1"><inertial><origin xyz="0.1 0 0" rpy="0.2 0.1 0"/><mass value="1"/><inertia ixx="0.002" iyy="0.01" izz="0.011" ixy="0.0002" ixz="0" iyz="0.0001"/></inertial></link>
  <link name="a2"><inertial><origin xyz="0.08 0.01 0"/><mass value="0.6"/><inertia ixx="0.001" iyy="0.004" izz="0.0045" ixy="0" ixz="0.0001" iyz="0"/></inertial></link>
  <link name="b1"><inertial><origin xyz="0 0.1 0"/><mass value="0.9"/><inertia ixx="0.008" iyy="0.002" izz="0.009" ixy="0" ixz="0" iyz="0.0003"/></inertial></link>
  <link name="b2"><inertial><origin xyz="0 0.07 0.01"/><mass value="0.4"/><inertia ixx="0.003" iyy="0.001" izz="0.0033" ixy="0.0001" ixz="0" iyz="0"/></inertial></link>
  <link name="finger"><inertial><origin xyz="0 0 0.02"/><mass value="0.1"/><inertia ixx="0.0001" iyy="0.0001" izz="0.00005" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="ja1" type="revolute"><parent link="base"/><child link="a1"/><origin xyz="0.1 0 0.2"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="ja2" type="continuous"><parent link="a1"/><child link="a2"/><origin xyz="0.2 0 0" rpy="0.3 0 0"/><axis xyz="0 0.6 0.8"/></joint>
  <joint name="jb1" type="revolute"><parent link="base"/><child link="b1"/><origin xyz="-0.1 0 0.2" rpy="0 0 1.2"/><axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/>
    <mimic joint="ja1" multiplier="-0.7" offset="0.2"/></joint>
  <joint name="jb2" type="revolute"><parent link="b1"/><child link="b2"/><origin xyz="0 0.2 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/>
    <mimic joint="jb1" multiplier="1.5" offset="-0.1"/></joint>
  <joint name="jf" type="prismatic"><parent link="a2"/><child link="finger"/><origin xyz="0.15 0 0"/><axis xyz="0 0 1"/><limit lower="-0.05" upper="0.05" effort="1" velocity="1"/>
    <mimic joint="ja2" multiplier="0.01" offset="0.005"/></joint>
</robot>"""


def test_mimic_joints_anywhere_in_a_tree_couple_alike_in_every_engine():
    """Whole tree, fixed and floating: the coupling G by hand, and all four engines agree
    pairwise on every link's pose, tau, M, g, bias, J, d/dt(J) qd and FD."""
    model = read_urdf(MIMIC_TREE, whole=True)
    assert model.coordinates == ("ja1", "ja2")
    G, c = model.coupling(["jb2", "jf", "ja1", "jb1", "ja2"])
    np.testing.assert_allclose(G, [[1.5 * -0.7, 0], [0, 0.01], [1, 0], [-0.7, 0], [0, 1]])
    np.testing.assert_allclose(c, [1.5 * 0.2 - 0.1, 0.005, 0, 0.2, 0])
    for floating in (False, True):
        engines = {n: load_engine(n, model, 9.81, floating=floating) for n in ("pinocchio", "mujoco", "drake", "pybullet")}
        e0 = engines["pinocchio"]
        rng = np.random.default_rng(11)
        q = rng.uniform(-1, 1, (30, e0.nq))
        if floating:
            q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
        qd, qdd = rng.uniform(-2, 2, (2, 30, e0.nv))
        links = list(model.chain_links)
        values = {}
        for n, e in engines.items():
            tau = e.inverse_dynamics(q, qd, qdd)
            values[n] = dict(frames=e.frames(q, links), tau=tau, M=e.mass_matrix(q), g=e.gravity(q), bias=e.bias(q, qd),
                             J=e.jacobian(q, "b2"), Jd=e.jacobian_dot_qd(q, qd, "finger"))
            values[n]["FD"] = e.forward_dynamics(q, qd, values["pinocchio"]["tau"] if "pinocchio" in values else tau)
        for a, b in combinations(engines, 2):
            for k in values[a]:
                assert scaled(values[a][k], values[b][k]) < 1e-9, (floating, a, b, k, scaled(values[a][k], values[b][k]))
