"""Closed chains against MuJoCo's soft equality constraints (validation/loops_check.py):
the errors stay within the softness stated from solimp's impedance and shrink in
proportion to it as the constraints are stiffened."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import cbkit
from cbkit.errors import EngineError
from cbkit.model import Loop
from cbkit.validation import loops_check as C

pytest.importorskip("mujoco", reason="MuJoCo is the soft-constraint engine compared here")

IMPEDANCES = (0.9, 0.99, 0.999, 0.9999)


@pytest.mark.parametrize("name", ["four_bar", "slider_crank", "five_bar", "delta", "stewart", "floating four_bar",
                                  "cassie_knee"])
def test_mujoco_agrees_within_its_softness_and_the_error_shrinks_as_it_is_stiffened(name):
    robot = C.floating_variant(cbkit.load_robot(name.split()[-1])) if name.startswith("floating") else cbkit.load_robot(name)
    checks = [C.check_against_mujoco(robot, d, n=10, seed=21) for d in IMPEDANCES]
    for c in checks:
        assert c.within_softness(), c
        assert c.qdd > 0 and c.constraint_force > 0  # soft: never exactly the rigid answer
        assert c.qdd > c.qdd_bound / 100 and c.constraint_force > c.force_bound / 100  # the bound says something
    for soft, stiff in zip(checks, checks[1:]):  # (1-d)/d falls tenfold a step: so do the errors
        assert stiff.qdd < 0.2 * soft.qdd and stiff.constraint_force < 0.2 * soft.constraint_force
    assert checks[-1].qdd < 2e-3  # the Delta 1.03e-3, the others <= 6.5e-4


def test_what_mujoco_cannot_hold_is_refused_by_name():
    r = cbkit.load_robot("four_bar")
    hinge = replace(r, loops=(Loop("coupler", "hinge", ("coupler_tip", "rocker_tip")),))
    with pytest.raises(EngineError, match="loop 'coupler': no MuJoCo equality for a hinge"):
        C.check_against_mujoco(hinge, n=1)
    with pytest.raises(EngineError, match="mujoco: Planar four-bar: the exported tree does not compile"):
        C.check_against_mujoco(replace(r, links=tuple(replace(k, mass=0.0, inertia=(0.0,) * 6) for k in r.links)), n=1)


def test_the_delta_s_joints_back_bodies_get_the_minimal_mass_and_follow_their_leader():
    """MuJoCo refuses a moving body without mass: the S joint's back body gets the URDF
    export's 1e-12 kg, and its joint is set to -phi (its coupling equality then holds)."""
    import mujoco

    robot = cbkit.load_robot("delta")
    _, m, iq, iv, back = C._mujoco_model(robot)
    assert len(back) == 3 and m.nv == robot.nv + 3
    assert sorted(m.body_mass)[:4] == [0.0, 1e-12, 1e-12, 1e-12]  # the world, then the three back bodies
    q, qd, _ = C.loop_states(robot, 1, seed=3)
    d = mujoco.MjData(m)
    d.qpos[iq] = q[0]
    for jq, jv, lq, lv in back:
        d.qpos[jq] = -q[0][lq]
    mujoco.mj_forward(m, d)
    assert np.abs(d.efc_pos[: 3]).max() < 1e-12  # the three joint couplings (first in <equality>) hold
