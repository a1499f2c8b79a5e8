"""Closed chains against Drake's discrete SAP constraints (validation/loops_check.py): the
ball constraints Drake reads from cbkit's URDF export, the accelerations of one step from
rest within the near-rigid softness stated, the tree stepped the same way to round-off."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
from cbkit.validation import loops_check as C

pytest.importorskip("pydrake", reason="Drake is the SAP-constraint engine compared here")


@pytest.mark.parametrize("name", ["four_bar", "slider_crank", "five_bar", "delta", "stewart"])
def test_drake_agrees_within_its_near_rigid_softness_at_every_time_step(name):
    robot = cbkit.load_robot(name)
    checks = [C.check_against_drake(robot, dt, n=8, seed=31) for dt in (1e-2, 1e-3, 1e-4)]
    for c in checks:
        assert c.tree_qdd < 1e-9, c  # the tree, stepped the same way: the integrator is not the difference
        assert c.within_softness(), c
        assert c.qdd > c.qdd_bound / 100, c  # compliant: never the rigid answer; the bound says something
    # SAP's near-rigid regularisation scales with dt as the Delassus operator does: the error stays
    for a, b in zip(checks, checks[1:]):
        assert 0.5 < b.qdd / a.qdd < 2, (a, b)


def test_without_the_ball_constraints_drake_is_far_from_the_closed_mechanism():
    """The constraints act: the tree alone (loops cut) stepped from rest is 100x further."""
    robot = cbkit.load_robot("four_bar")
    q, qd, tau = C.loop_states(robot, 4, seed=32)
    ours = cbkit.constrained_forward_dynamics(robot, q, np.zeros_like(qd), tau).qdd
    tree = C._DrakeMechanism(robot, 1e-3, loops=False)
    acc = np.array([tree.qdd(q[i], 0 * qd[i], tau[i]) for i in range(4)])
    err = C.scaled_error(acc, ours)[1].max()
    assert err > 100 * C.check_against_drake(robot, 1e-3, n=4, seed=32).qdd


def test_the_check_fails_when_cbkit_is_wrong(monkeypatch):
    from cbkit import loops as L

    real = L.constrained_forward_dynamics

    def off(*args, **kwargs):
        d = real(*args, **kwargs)
        return L.ConstrainedDynamics(d.qdd * 1.05, d.forces)

    monkeypatch.setattr(L, "constrained_forward_dynamics", off)
    assert not C.check_against_drake(cbkit.load_robot("five_bar"), 1e-3, n=4).within_softness()


def test_a_hinge_is_refused_by_name():
    from dataclasses import replace

    from cbkit.errors import EngineError
    from cbkit.model import Loop

    r = cbkit.load_robot("four_bar")
    hinge = replace(r, loops=(Loop("coupler", "hinge", ("coupler_tip", "rocker_tip")),))
    with pytest.raises(EngineError, match="loop 'coupler': Drake has no hinge constraint"):
        C.check_against_drake(hinge, n=1)


def test_the_near_rigid_threshold_is_contacts_and_leaves_the_constraints_error_unchanged():
    """The plant's sap_near_rigid_threshold (set before Finalize) governs SAP's contact
    constraints only; the ball constraint's beta is Drake's constant kBeta = 0.1
    (sap_ball_constraint.cc), which the bound is computed from."""
    robot = cbkit.load_robot("four_bar")
    errs = [C.check_against_drake(robot, 1e-3, n=4, seed=33, near_rigid_threshold=t).qdd for t in (1.0, 0.01, 0.0)]
    assert errs[0] > 1e-4
    assert max(errs) - min(errs) <= 1e-9 * errs[0], errs
    assert C.DRAKE_CONSTRAINT_BETA == 0.1


def test_the_error_shrinks_as_drakes_distance_constraint_is_stiffened():
    """The one Drake constraint whose stiffness Drake exposes (AddDistanceConstraint): the
    error of one step from rest falls as the rod is stiffened, towards the near-rigid
    regime (stiffness inf, Drake's default), where it is within the stated bound."""
    from tests.test_loops import spatial

    robot = spatial("distance")
    checks = [C.check_against_drake(robot, 1e-3, n=4, seed=34, distance_stiffness=k) for k in (1e6, 1e7, 1e8, 1e9)]
    rigid = C.check_against_drake(robot, 1e-3, n=4, seed=34)
    errors = [c.qdd for c in checks] + [rigid.qdd]
    assert all(b < 0.5 * a for a, b in zip(errors, errors[1:])), errors  # each step at least halves it
    assert checks[-1].qdd < 0.2 * checks[-2].qdd  # 1/k once the spring dominates
    assert rigid.within_softness() and rigid.qdd > rigid.qdd_bound / 100, rigid


def _geared_five_bar():
    """The five-bar with its second crank geared to the first (a coupling loop: crank2 =
    -1.5 crank1 + offset, the offset that holds at home), driven by crank1 alone."""
    import math
    from dataclasses import replace

    from cbkit.model import Loop

    r = cbkit.load_robot("five_bar")
    i1, i2 = r.variable_names.index("crank1"), r.variable_names.index("crank2")
    offset = float(r.home[i2] + 1.5 * r.home[i1])
    assert math.isfinite(offset)
    return replace(r, loops=r.loops + (Loop("gear", "coupling", joints=("crank1", "crank2"), ratio=-1.5,
                                            offset=offset),), actuated=("crank1",))


def _spatial_weld():
    from tests.test_loops import spatial

    return spatial("weld")


@pytest.mark.parametrize("build", [_spatial_weld, _geared_five_bar], ids=["weld", "coupling"])
def test_drakes_weld_and_coupler_constraints_hold_within_their_softness(build):
    """AddWeldConstraint (a spatial weld loop) and AddCouplerConstraint (a gear), added in
    code: one step from rest within the near-rigid softness stated, the tree alike to
    round-off. The bound is loose here (the constraint matrix has a small eigenvalue), so
    also: the constraint acts, the error 10x below the tree's with the loops cut (measured:
    66x for the weld, whose soft direction is weakly held, and 5500x for the gear). The
    coupler once imposed q_a = ratio q_b + offset, Drake's joint order read backwards:
    error 3.2e3 against the bound 3.2."""
    robot = build()
    c = C.check_against_drake(robot, 1e-3, n=6, seed=33)
    assert c.tree_qdd < 1e-9, c
    assert c.within_softness(), c
    q, qd, tau = C.loop_states(robot, 6, seed=33)
    ours = cbkit.constrained_forward_dynamics(robot, q, np.zeros_like(qd), tau).qdd
    tree = C._DrakeMechanism(robot, 1e-3, loops=False)
    cut = np.array([tree.qdd(q[i], 0 * qd[i], tau[i]) for i in range(6)])
    assert c.qdd < C.scaled_error(cut, ours)[1].max() / 10, c
