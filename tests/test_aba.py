"""The articulated-body algorithm (O(n) forward dynamics) against the composite-rigid-body
mass matrix and a Cholesky solve (a second algorithm), and against Pinocchio's ``aba`` on
files cbkit did not write (the floating robots of tests/test_whole_robots.py and the
random trees of tests/test_trees.py run the default path, which is this one)."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
from cbkit.randomize import random_states

from tests.helpers import BUNDLED


def _bound(robot, q, qd, tau) -> float:
    """What the comparison of two exact solvers may differ by: cond(M) x 1e-14, at least
    1e-12 (relative to the largest acceleration)."""
    return max(1e-12, 1e-14 * float(np.linalg.cond(cbkit.mass_matrix(robot, q)).max()))


def _agree(robot, n=200, seed=0):
    q, qd, _ = random_states(robot, n, seed)
    tau = np.random.default_rng(seed + 1).uniform(-5, 5, qd.shape)
    a = cbkit.forward_dynamics(robot, q, qd, tau, algorithm="aba")
    b = cbkit.forward_dynamics(robot, q, qd, tau, algorithm="crba")
    err = np.abs(a - b).max(axis=-1) / np.maximum(1.0, np.abs(b).max(axis=-1))
    assert err.max() <= _bound(robot, q, qd, tau), (robot.name, err.max())
    # and it is forward dynamics: inverse dynamics of the result gives tau back
    np.testing.assert_allclose(cbkit.rnea(robot, q, qd, a), tau, atol=1e-9 * max(1.0, robot.total_mass))


@pytest.mark.parametrize("name", [n for n in BUNDLED if n != "unimate_2000"])
def test_aba_equals_crba_on_the_thesis_robots(name):
    _agree(cbkit.load_robot(name))


@pytest.mark.parametrize("seed", range(50))
def test_aba_equals_crba_on_random_chains(seed):
    _agree(cbkit.random_robot(seed, n=2 + seed % 9, types="RPF"), n=200, seed=seed)


def test_aba_is_refused_where_it_does_not_apply_and_auto_falls_back():
    """The Unimate's S joint (phi turns link i alone and only translates the links after it,
    which no joint of a rigid-body tree does): algorithm='aba' is refused with the reason,
    'auto' takes the CRBA."""
    robot = cbkit.load_robot("unimate_2000")
    q, qd, _ = random_states(robot, 5, 2)
    tau = np.ones_like(qd)
    with pytest.raises(cbkit.InputError, match="no S joint"):
        cbkit.forward_dynamics(robot, q, qd, tau, algorithm="aba")
    np.testing.assert_array_equal(cbkit.forward_dynamics(robot, q, qd, tau),
                                  cbkit.forward_dynamics(robot, q, qd, tau, algorithm="crba"))
