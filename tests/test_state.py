"""cbkit.state's size checks (``positive_int``, ``check_budget``, ``random_source``) and
every public function that takes a count, a chunk, a seed or a duration: a value no
computation can hold is refused by its argument's name, before any work."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
from cbkit.errors import InputError
from cbkit.simulate import simulate

from tests.helpers import T3


@pytest.mark.parametrize("call, match", [
    (lambda r: cbkit.workspace.sample_workspace(r, 5), "samples must be an integer >= 10"),
    (lambda r: cbkit.workspace.sample_workspace(r, 20, chunk=0), "chunk must be an integer >= 1"),
    (lambda r: cbkit.workspace.sample_workspace(r, 20, keep=-1), "keep must be an integer >= 0"),
    (lambda r: cbkit.workspace.sample_workspace(r, 20, volume_points=3), "volume_points must be an integer >= 10"),
    (lambda r: cbkit.workspace.sample_workspace(r, 10**12), "exceeds the limit of 10,000,000 \\(MAX_SAMPLES\\)"),
    (lambda r: cbkit.workspace.sample_workspace(r, 20, rng=-1), "seed >= 0"),
    (lambda r: cbkit.workspace.workspace_volume(r, 0), "points must be an integer >= 10"),
    (lambda r: cbkit.workspace.workspace_volume(r, 100, seeds=2.5), "seeds must be an integer >= 10"),
    (lambda r: cbkit.workspace.workspace_volume(r, 100, check_points=-1), "check_points must be an integer >= 0"),
    (lambda r: cbkit.inverse_kinematics(r, [1.0, 0.0, 1.0], seeds=0), "seeds must be an integer >= 1"),
    (lambda r: cbkit.inverse_kinematics(r, [1.0, 0.0, 1.0], max_iterations=-4), "max_iterations must be an integer"),
    (lambda r: cbkit.inverse_kinematics(r, [1.0, 0.0, 1.0], rng=-1), "seed >= 0"),
    (lambda r: cbkit.inverse_kinematics(r, [1.0, 0.0, 1.0], seeds=10**8), "MAX_BATCH_VALUES"),
    (lambda r: cbkit.kinematic_spaces(r, resolution=2.5), "resolution must be an integer >= 2"),
    (lambda r: cbkit.kinematic_spaces(r, revolutions=-3), "revolutions must be an integer >= 2"),
    (lambda r: cbkit.dynamic_sweep(r, steps=2.7), "steps must be an integer >= 2"),
    (lambda r: cbkit.dynamic_sweep(r, steps=10**6), "MAX_SWEEP_STEPS"),
    (lambda r: simulate(r, r.home, duration=np.inf), "duration must be a positive finite number"),
    (lambda r: simulate(r, r.home, duration=1e300, dt=1e-10), "MAX_SIMULATION_STEPS"),
    (lambda r: cbkit.randomize.random_states(r, -1), "n must be an integer >= 0"),
    (lambda r: cbkit.random_robot(0, n=0), "n must be an integer >= 1"),
    (lambda r: cbkit.random_robot(-2), "seed >= 0"),
])
def test_size_arguments_are_refused_by_name(call, match):
    import cbkit.randomize  # noqa: F401
    import cbkit.workspace  # noqa: F401

    robot = cbkit.load_robot(T3)
    with pytest.raises(InputError, match=match):
        call(robot)


def test_the_size_helpers():
    from cbkit.state import MAX_BATCH_VALUES, check_budget, positive_int, random_source

    assert positive_int("n", np.int64(3)) == 3 and type(positive_int("n", np.int64(3))) is int
    assert positive_int("n", 0, minimum=0) == 0
    with pytest.raises(InputError, match=r"n = 11 exceeds the limit of 10 \(TEN\)"):
        positive_int("n", 11, maximum=10, limit_name="TEN")
    for bad in (1.0, np.float64(2), True, "1", None, np.nan):
        with pytest.raises(InputError, match="n must be an integer"):
            positive_int("n", bad)
    check_budget("--states", MAX_BATCH_VALUES // 36, 36)  # at the limit: allowed
    with pytest.raises(InputError, match=r"--states = 7,456,541 needs .* at most 268,435,456 \(MAX_BATCH_VALUES"):
        check_budget("--states", MAX_BATCH_VALUES // 36 + 1, 36)
    g = np.random.default_rng(3)
    assert random_source(g) is g
    assert random_source(4).uniform() == np.random.default_rng(4).uniform()
    for bad in (-1, 1.5, "x", True):
        with pytest.raises(InputError, match="--seed"):
            random_source(bad, "--seed")
