"""Hypothesis strategies that draw C-B chains joint by joint and link by link.

A failing example shrinks to fewer joints, simpler joint types (R first), round
parameters and point-like links, instead of to another random seed's robot.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

import cbkit
from cbkit.model import Joint, JointType, Link, Robot, inertia_products

angle = st.floats(-math.pi, math.pi, allow_nan=False)
length = st.floats(-1.0, 1.0, allow_nan=False)
positive = st.floats(0.05, 1.0, allow_nan=False)


@st.composite
def joints(draw, types: str = "RPSF") -> Joint:
    jtype = JointType(draw(st.sampled_from(sorted(types, key="RPSF".index))))
    common = dict(theta=draw(angle), alpha=draw(angle), beta=draw(angle))
    if jtype is JointType.S:  # its reference theta within its limits, as a robot file requires
        common["theta"] = draw(st.floats(-2.6, 2.6))
        return Joint(jtype, a=draw(positive), phi=draw(st.floats(-0.5, 0.5)), limits=(-2.6, 2.6),
                     phi_limits=(-1.4, 1.4), **common)
    if jtype is JointType.P:
        return Joint(jtype, h=draw(positive), r=draw(length), limits=(0.0, 1.0), **common)
    return Joint(jtype, h=draw(length), r=draw(length), **common)


@st.composite
def links(draw) -> Link:
    """A physical body: principal moments obeying the triangle inequality, turned by
    Rz Ry Rx of drawn angles, centre of mass by mu or given."""
    d = [draw(positive) for _ in range(3)]
    moments = [(d[1] + d[2]) / 2, (d[0] + d[2]) / 2, (d[0] + d[1]) / 2]
    R = cbkit.shape_matrix(draw(angle), 0.0, 0.0, draw(angle), draw(angle))[:3, :3]
    inertia = inertia_products(R @ np.diag(moments) @ R.T)
    if draw(st.booleans()):
        return Link(mass=draw(st.floats(0.1, 10.0)), inertia=inertia, mu=draw(st.floats(0.0, 1.0)))
    com = tuple(draw(st.floats(-0.3, 0.3)) for _ in range(3))
    return Link(mass=draw(st.floats(0.1, 10.0)), inertia=inertia, mu=None, com=com)


@st.composite
def chains(draw, max_joints: int = 7, types: str = "RPSF") -> Robot:
    js = draw(st.lists(joints(types), min_size=1, max_size=max_joints).filter(lambda j: any(x.type.nvars for x in j)))
    ls = [draw(links()) for _ in js]
    return Robot(name=f"drawn-{len(js)}", source="tests/strategies.py", joints=tuple(js), links=tuple(ls),
                 gravity=draw(st.floats(0.0, 20.0)), payload=draw(st.floats(0.0, 5.0)))
