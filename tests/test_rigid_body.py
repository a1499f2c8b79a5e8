"""cbkit.rigid_body: every dynamics function takes ``backend=`` and ``threads=``, and the
compiled path equals the numpy reference (the thesis' derivative matrices) to 1e-12."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
from cbkit import CBKitError, load_robot
from cbkit.rigid_body import bias_forces, gravity_torques, kinetic_energy, mass_matrix, potential_energy

FUNCTIONS = {
    "gravity_torques": lambda r, q, qd, **kw: gravity_torques(r, q, **kw),
    "bias_forces": lambda r, q, qd, **kw: bias_forces(r, q, qd, **kw),
    "kinetic_energy": lambda r, q, qd, **kw: kinetic_energy(r, q, qd, **kw),
    "potential_energy": lambda r, q, qd, **kw: potential_energy(r, q, **kw),
    "mass_matrix": lambda r, q, qd, **kw: mass_matrix(r, q, **kw),
}


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
@pytest.mark.parametrize("robot_name", ["cincinnati_t3", "unimate_2000"])
def test_the_compiled_path_equals_the_numpy_path(name, robot_name):
    robot = load_robot(robot_name)
    rng = np.random.default_rng(11)
    q, qd = rng.uniform(-2, 2, (2, 5, robot.dof))
    f = FUNCTIONS[name]
    ref = f(robot, q, qd, backend="numpy")
    for threads in (1, 2):
        got = f(robot, q, qd, backend="auto", threads=threads)
        scale = max(1.0, float(np.max(np.abs(ref))))
        assert got.shape == ref.shape and np.max(np.abs(got - ref)) <= 1e-12 * scale, (name, threads)


def test_the_energies_are_consistent_with_the_mass_matrix_and_gravity():
    """Two independent relations: T = qd.M.qd/2, and dV/dq = g(q) by central differences."""
    robot = load_robot("cincinnati_t3")
    rng = np.random.default_rng(12)
    q, qd = rng.uniform(-1, 1, (2, robot.dof))
    T = kinetic_energy(robot, q, qd, backend="auto")
    assert abs(T - 0.5 * qd @ mass_matrix(robot, q) @ qd) <= 1e-12 * max(1.0, abs(T))
    h = 1e-6
    grad = np.array([(potential_energy(robot, q + h * e) - potential_energy(robot, q - h * e)) / (2 * h)
                     for e in np.eye(robot.dof)])
    g = gravity_torques(robot, q, backend="numpy")
    assert np.max(np.abs(grad - g)) <= 1e-6 * max(1.0, float(np.max(np.abs(g))))


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_an_unknown_backend_is_one_clear_error(name):
    robot = load_robot("cincinnati_t3")
    z = np.zeros(robot.dof)
    with pytest.raises(CBKitError, match="backend"):
        FUNCTIONS[name](robot, z, z, backend="gpu")


def test_the_public_names_are_these_functions():
    assert cbkit.gravity_torques is gravity_torques and cbkit.kinetic_energy is kinetic_energy
