"""The public API as the conventions write it (shared/design/conventions.md)."""

from __future__ import annotations

import numpy as np

import cbkit


def test_conventions_api_snippet():
    robot = cbkit.load_robot("cincinnati_t3")
    assert isinstance(robot.dof, int) and robot.home.shape == (robot.dof,)
    rng = np.random.default_rng(61)
    for q in (robot.home, rng.uniform(-1, 1, (4, robot.dof))):
        qd, qdd = np.ones_like(q), np.full_like(q, 0.5)
        k = cbkit.forward_kinematics(robot, q, qd=None, qdd=None)
        lead = q.shape[:-1]
        assert k.frames.shape == lead + (robot.n + 1, 4, 4)
        assert k.positions.shape == k.velocities.shape == k.accelerations.shape == lead + (robot.n + 1, 3)
        assert not k.velocities.any() and not k.accelerations.any()
        d = cbkit.inverse_dynamics(robot, q, qd, qdd, method="recursive", formulation="exact")
        assert d.tau.shape == lead + (robot.dof,)
        assert d.forces.shape == d.moments.shape == lead + (robot.n, 3)
        m = cbkit.inverse_dynamics(robot, q, qd, qdd, method="matrix", formulation="exact")
        np.testing.assert_allclose(m.tau, d.tau, atol=1e-10)
    from cbkit.converters import urdf

    assert urdf.to_urdf(robot).lstrip().startswith("<?xml")
    assert set(cbkit.__all__) <= set(dir(cbkit))
