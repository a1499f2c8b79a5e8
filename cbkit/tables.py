"""Printable tables of a robot (the thesis' appendix-A layout)."""

from __future__ import annotations

import math

from .model import JointType, Robot

__all__ = ["parameter_table"]


def _g(x: float) -> str:
    return f"{x:.6g}" if abs(x) > 1e-12 else "0"


def parameter_table(robot: Robot) -> str:
    """The C-B parameters and mass properties as a Markdown table.

    Angles in degrees, lengths in metres; a variable is marked ``*`` at its reference
    value; an S joint shows ``a`` in the h column.
    """
    tree = not robot.is_chain  # a parent column, the link each joint hangs from (0: the base)
    head = ("| # | type | name | " + ("parent | " if tree else "") +
            "theta [deg] | h [m] | r [m] | alpha [deg] | beta [deg] | limits | mass [kg] |")
    lines = [f"**{robot.name}**: {robot.source}", "", head, "|" + "---|" * (11 if tree else 10)]
    deg = math.degrees
    for i, (j, l) in enumerate(zip(robot.joints, robot.links), start=1):
        theta = _g(deg(j.theta)) + ("*" if j.type in (JointType.R, JointType.S) else "")
        h = f"a = {_g(j.a)}" if j.type is JointType.S else _g(j.h) + ("*" if j.type is JointType.P else "")
        if j.type is JointType.F:
            limits = "fixed"
        elif j.type is JointType.P:
            limits = f"{_g(j.limits[0])} / {_g(j.limits[1])} m"
        else:
            limits = f"{_g(deg(j.limits[0]))} / {_g(deg(j.limits[1]))} deg"
        if j.mimic is not None:
            m = j.mimic
            off = f"{_g(deg(m.offset))} deg" if j.type is JointType.R else f"{_g(m.offset)} m"
            limits = f"= {_g(m.multiplier)} x {robot.joint_names[m.leader]} + {off}"
        p = robot.parents[i - 1]
        parent = f"{p + 1} ({robot.link_names[p]}) | " if tree and p >= 0 else ("0 (base) | " if tree else "")
        lines.append(f"| {i} | {j.type.value} | {j.name or ''} | {parent}{theta} | {h} | {_g(j.r)} | {_g(deg(j.alpha))} | "
                     f"{_g(deg(j.beta))} | {limits} | {_g(l.mass)} |")
    return "\n".join(lines)
