"""Shared fixtures: the bundled robots, seeded random chains, seeded states."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit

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
    """Largest per-state error relative to max(1, |reference|) (as the validation suite)."""
    value, reference = np.asarray(value), np.asarray(reference)
    N = value.shape[0]
    diff = np.abs(value - reference).reshape(N, -1).max(1)
    return float((diff / np.maximum(1.0, np.abs(reference).reshape(N, -1).max(1))).max())


@pytest.fixture(params=BUNDLED)
def bundled(request) -> cbkit.Robot:
    return cbkit.load_robot(request.param)


@pytest.fixture(params=RANDOM_SEEDS, ids=lambda s: f"seed{s}")
def random_chain(request) -> cbkit.Robot:
    return cbkit.random_robot(request.param)
