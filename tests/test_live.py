"""The live cross-check (cbkit.validation.live): the engines beside cbkit at one state."""

from __future__ import annotations

import numpy as np
import pytest

from cbkit import load_robot
from cbkit.validation.live import CrossCheck, LiveCheck
from cbkit.validation.tolerances import tolerance


def _state(robot, seed):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-1, 1, robot.dof) for _ in range(3))


def test_pinocchio_beside_cbkit_agrees_within_the_suites_tolerance():
    pytest.importorskip("pinocchio", reason="Pinocchio is the reference engine of the live check")
    robot = load_robot("cincinnati_t3")
    check = LiveCheck(("pinocchio",))
    c = check.check(robot, *_state(robot, 3))
    assert set(c.errors) == {"pinocchio"} and c.refused == {}
    assert c.errors["pinocchio"]["tau"] <= tolerance("tau") and c.errors["pinocchio"]["mass_matrix"] <= tolerance("mass_matrix")
    assert np.allclose(c.tau["pinocchio"], c.tau["cbkit"], rtol=0, atol=1e-9)
    assert c.agree and c.badge.startswith("agree (pinocchio")
    assert check._load(robot) is check._load(robot)  # the engines load once per robot


def test_a_non_finite_state_is_refused_by_name():
    from cbkit import CBKitError

    robot = load_robot("cincinnati_t3")
    q, qd, qdd = _state(robot, 4)
    qd[1] = np.nan
    with pytest.raises(CBKitError, match="qd"):
        LiveCheck(("pinocchio",)).check(robot, q, qd, qdd)


def test_no_engine_is_no_agreement_and_a_floating_base_says_why():
    assert not CrossCheck({}, {}, {}, {"drake": "not installed"}).agree
    from cbkit import CBKitError
    from cbkit.converters.example_robots import example_robot_urdf

    try:
        solo = example_robot_urdf("solo12")
    except CBKitError as exc:
        pytest.skip(f"example-robot-data's solo12 is not on this machine: {exc}")
    robot = load_robot(solo, floating=True)
    c = LiveCheck(("pinocchio",)).check(robot, *(np.zeros(robot.dof) for _ in range(3)))
    assert not c.agree and "fixed bases" in c.badge and c.errors == {}
