"""cbkit against the engines on models cbkit did not write: example-robot-data arms,
URDFs from the independent writer of tests/outside_models.py (oblique axes, fixed
massive links, full inertia tensors in rotated inertial frames), and the thesis robots
with full, rotated inertia tensors written by that writer (so cbkit's model and
kernels meet the engines with none of cbkit's exporter in between)."""

from __future__ import annotations

import importlib.util
import re

import numpy as np
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.validation.compare import compare_urdf
from cbkit.validation.engines import ENGINE_NAMES, load_engine, read_urdf
from tests.helpers import BUNDLED, random_states, scaled
from tests.outside_models import full_inertia, random_urdf, urdf_of_robot

TOL = 1e-9


def _max_error(c) -> float:
    return max(e for row in c.errors.values() for e, _ in row.values())


@pytest.mark.parametrize("relative, tip", [
    ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    ("xarm_description/urdf/xarm7.urdf", "link_eef"),
    ("z1_description/urdf/z1.urdf", "gripperMover"),
    ("ur_description/urdf/ur10_robot.urdf", "tool0"),
])
def test_example_robot_data_arms_agree_with_every_engine(relative, tip):
    """Arms beside the UR5 and Panda of test_engines.py: cbkit's import and the three
    engines on the file as published, pairwise."""
    c = compare_urdf(example_robot_urdf(relative), tip_link=tip, states=20, seed=5)
    assert c.parties == ("cbkit",) + ENGINE_NAMES
    assert c.agree, c.disagreements
    assert _max_error(c) < 1e-10


@pytest.mark.skipif(importlib.util.find_spec("pybullet_data") is None, reason="pybullet_data is not installed")
@pytest.mark.parametrize("relative, tip", [("kuka_iiwa/model.urdf", "lbr_iiwa_link_7")])
def test_pybullet_data_arms_agree_with_every_engine(relative, tip):
    import pybullet_data

    c = compare_urdf(f"{pybullet_data.getDataPath()}/{relative}", tip_link=tip, states=20, seed=5)
    assert c.agree, c.disagreements


@pytest.mark.parametrize("seed", range(6))
def test_independently_written_urdfs_agree_with_every_engine(seed):
    text = random_urdf(seed)
    c = compare_urdf(text, tip_link="tip", states=20, seed=seed)
    assert c.parties == ("cbkit",) + ENGINE_NAMES
    assert c.agree, c.disagreements
    assert _max_error(c) < 1e-10
    # the writer's models are what they claim: oblique axes, every inertial rotated and
    # with products of inertia
    axes = np.array([[float(v) for v in a.split()] for a in re.findall(r'<axis xyz="([^"]+)"', text)])
    assert len(axes) >= 3 and np.abs(axes).max(axis=1).max() < 0.999
    rpy = np.array([[float(v) for v in a.split()] for a in re.findall(r'<inertial><origin xyz="[^"]+" rpy="([^"]+)"', text)])
    assert len(rpy) >= len(axes) and np.abs(rpy).min(axis=1).min() > 1e-6
    products = np.array([[float(v) for v in m] for m in re.findall(r'ixy="([^"]+)" iyz="([^"]+)" ixz="([^"]+)"', text)])
    assert np.abs(products).min() > 1e-8


def _engines(robot: cbkit.Robot, text: str):
    model = read_urdf(text, tip_link="tip")
    assert model.coordinates == robot.variable_names
    # the three engines this file was written for: PyBullet's calculateInverseDynamics fails
    # on the full-inertia RMS ("returned a result with an exception set", reported by its
    # adapter as an EngineError), an open investigation (docs/engines.md)
    return {name: load_engine(name, model, robot.gravity) for name in ENGINE_NAMES if name != "pybullet"}


@pytest.mark.parametrize("name", BUNDLED)
def test_thesis_robots_with_full_inertia_equal_every_engine(name):
    """cbkit's own model (never exported by cbkit) against the engines reading the
    independent writer's URDF: tau (exact formulation), M and the end-effector frame."""
    robot = full_inertia(cbkit.load_robot(name), seed=11)
    assert all(np.abs(l.inertia[3:]).min() > 1e-3 for l in robot.links)  # every link has products of inertia
    engines = _engines(robot, urdf_of_robot(robot, seed=3))
    q, qd, qdd = random_states(robot, 20, seed=12)
    tau = cbkit.inverse_dynamics(robot, q, qd, qdd).tau
    M = cbkit.mass_matrix(robot, q)
    tip = cbkit.forward_kinematics(robot, q).frames[:, -1]
    for engine_name, engine in engines.items():
        assert scaled(tau, engine.inverse_dynamics(q, qd, qdd)) < TOL, engine_name
        assert scaled(M, engine.mass_matrix(q)) < TOL, engine_name
        assert scaled(tip, engine.frames(q, ["tip"])[:, 0]) < 1e-12, engine_name
    if name == "ibm_7576_scara":
        return  # every axis vertical: tau only sees Izz (the products act about x and y)
    # the products matter here: the diagonal part alone is another robot to the engines
    diagonal = cbkit.Robot(name=robot.name, joints=robot.joints, source=robot.source, gravity=robot.gravity,
                           payload=robot.payload,
                           links=tuple(cbkit.Link(mass=l.mass, inertia=l.inertia[:3] + (0.0, 0.0, 0.0), mu=l.mu, com=l.com)
                                       for l in robot.links))
    assert scaled(cbkit.inverse_dynamics(diagonal, q, qd, qdd).tau, engines["pinocchio"].inverse_dynamics(q, qd, qdd)) > 1e-4


@pytest.mark.parametrize("seed", range(4))
def test_random_chains_equal_every_engine_on_the_independent_urdf(seed):
    """Random R/P/S/F chains (links by mu or com, full inertia): cbkit's model against the
    engines on the independent writer's file."""
    robot = cbkit.random_robot(900 + seed, types="RPSF")
    engines = _engines(robot, urdf_of_robot(robot, seed=seed))
    q, qd, qdd = random_states(robot, 10, seed=13)
    tau = cbkit.inverse_dynamics(robot, q, qd, qdd).tau
    M = cbkit.mass_matrix(robot, q)
    for engine_name, engine in engines.items():
        assert scaled(tau, engine.inverse_dynamics(q, qd, qdd)) < TOL, engine_name
        assert scaled(M, engine.mass_matrix(q)) < TOL, engine_name
