"""Closed chains against Pinocchio's rigid constraint models (validation/loops_check.py):
constrained forward dynamics and constraint forces at 200 seeded closed states of each
bundled mechanism, on a fixed base and on a floating one."""

from __future__ import annotations

from dataclasses import replace

import pytest

import cbkit
from cbkit.errors import EngineError
from cbkit.model import Loop
from cbkit.validation import loops_check as C

pytest.importorskip("pinocchio", reason="Pinocchio is the reference of the constraint dynamics")


@pytest.mark.parametrize("name", ["four_bar", "slider_crank", "five_bar", "delta", "stewart"])
def test_constrained_dynamics_agree_with_pinocchio(name):
    check = C.check_against_pinocchio(cbkit.load_robot(name), n=200, seed=11)
    assert check.states == 200
    assert check.qdd < 1e-9 and check.forces < 1e-9, check


@pytest.mark.parametrize("name", ["four_bar", "delta", "cassie_knee"])
def test_constrained_dynamics_agree_with_pinocchio_on_a_floating_base(name):
    robot = cbkit.load_robot(name)
    robot = robot if robot.floating else C.floating_variant(robot)  # the Cassie knee floats already
    assert robot.floating and robot.loops
    check = C.check_against_pinocchio(robot, n=200, seed=12)
    assert check.qdd < 1e-9 and check.forces < 1e-9, check


def test_a_loop_pinocchio_cannot_hold_is_refused_by_name():
    r = cbkit.load_robot("four_bar")
    hinge = replace(r, loops=(Loop("coupler", "hinge", ("coupler_tip", "rocker_tip")),))
    with pytest.raises(EngineError, match="loop 'coupler': Pinocchio has no rigid hinge"):
        C.check_against_pinocchio(hinge, n=2)


def test_the_check_fails_when_the_forces_are_wrong(monkeypatch):
    """The comparison can fail: cbkit's forces with the sign turned are caught."""
    from cbkit import loops as L

    real = L.constrained_forward_dynamics

    def flipped(*args, **kwargs):
        d = real(*args, **kwargs)
        return L.ConstrainedDynamics(d.qdd, -d.forces)

    monkeypatch.setattr(L, "constrained_forward_dynamics", flipped)
    check = C.check_against_pinocchio(cbkit.load_robot("five_bar"), n=5)
    assert check.forces > 0.1 and not check.agree()


def test_a_weld_agrees_with_pinocchios_6d_constraint():
    from tests.test_loops import spatial

    for robot, seed in ((spatial("weld"), 13), (C.floating_variant(spatial("weld")), 14)):
        check = C.check_against_pinocchio(robot, n=200, seed=seed)
        assert check.qdd < 1e-9 and check.forces < 1e-9, check
