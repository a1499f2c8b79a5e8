"""Shared fixtures: the bundled robots, seeded random chains, seeded states."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
from cbkit.validation.suite import scaled_error

BUNDLED = cbkit.bundled_robots()
#: seeds of the random C-B chains used across the tests (mixed R, P, S)
RANDOM_SEEDS = tuple(range(50))


def random_states(robot: cbkit.Robot, n: int, seed: int, spread: float = 2.0):
    """Seeded states within the limits, rates and accelerations in [-spread, spread]."""
    rng = np.random.default_rng(seed)
    lim = robot.limits
    return (
        rng.uniform(lim[:, 0], lim[:, 1], (n, robot.dof)),
        rng.uniform(-spread, spread, (n, robot.dof)),
        rng.uniform(-spread, spread, (n, robot.dof)),
    )


def scaled(value, reference) -> float:
    """Largest per-state error relative to max(1, |reference|): the validation suite's
    own metric (:func:`cbkit.validation.suite.scaled_error`), not a copy of it."""
    return float(scaled_error(np.asarray(value, dtype=float), np.asarray(reference, dtype=float))[1].max())


@pytest.fixture(params=BUNDLED)
def bundled(request) -> cbkit.Robot:
    return cbkit.load_robot(request.param)


@pytest.fixture(params=RANDOM_SEEDS, ids=lambda s: f"seed{s}")
def random_chain(request) -> cbkit.Robot:
    return cbkit.random_robot(request.param)
