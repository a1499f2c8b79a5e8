"""Printable tables of a robot (the thesis' appendix-A layout)."""

from __future__ import annotations

import math

from .model import JointType, Robot, markdown_cell

__all__ = ["parameter_table", "PRINTED_TABLE_DEPARTURES"]

#: where a bundled robot's stored values depart from its printed appendix-A table without
#: a typo to blame, by robot name: (1-based joints, their limits as stored [deg], the
#: footnote). A table marks the joints' limits and prints the footnote while the robot
#: still holds those limits (a copy whose limits were edited is not marked).
PRINTED_TABLE_DEPARTURES = {
    "Space Shuttle RMS": (
        ((1, 2), ((-180.0, 180.0), (-2.0, 145.0)),
         "limits of joints 1 and 2 swapped from table A.5a, which prints -2/145 deg on row 1 and -180/180 deg "
         "on row 2: cbkit follows the curve table 2.6, which sweeps theta2 over -2/145, and the figures, which "
         "revolve the base over 0-180 deg (docs/thesis-notes.md)"),
    ),
}


def _g(x: float) -> str:
    return f"{x:.6g}" if abs(x) > 1e-12 else "0"


def parameter_table(robot: Robot) -> str:
    """The C-B parameters and mass properties as a Markdown table.

    Angles in degrees, lengths in metres; a variable is marked ``*`` at its reference
    value (a U joint's theta and alpha both); an S joint shows ``a`` in the h column. Limits that depart from the printed
    thesis table (:data:`PRINTED_TABLE_DEPARTURES`) are marked ``[1]`` and footnoted.
    """
    marked, notes = _departures(robot)
    tree = not robot.is_chain  # a parent column, the link each joint hangs from (0: the base)
    head = ("| # | type | name | " + ("parent | " if tree else "") +
            "theta [deg] | h [m] | r [m] | alpha [deg] | beta [deg] | limits | mass [kg] |")
    lines = [f"**{robot.name}**: {robot.source}", "", head, "|" + "---|" * (11 if tree else 10)]
    deg = math.degrees
    for i, (j, l) in enumerate(zip(robot.joints, robot.links), start=1):
        theta = _g(deg(j.theta)) + ("*" if j.type in (JointType.R, JointType.S, JointType.U) else "")
        alpha = _g(deg(j.alpha)) + ("*" if j.type is JointType.U else "")
        h = f"a = {_g(j.a)}" if j.type is JointType.S else _g(j.h) + ("*" if j.type is JointType.P else "")
        if j.type is JointType.F:
            limits = "fixed"
        elif j.type is JointType.P:
            limits = f"{_g(j.limits[0])} / {_g(j.limits[1])} m"
        else:
            limits = f"{_g(deg(j.limits[0]))} / {_g(deg(j.limits[1]))} deg"
        if j.type is JointType.U:  # theta's, then alpha's
            limits = (f"theta {_g(deg(j.limits[0]))} / {_g(deg(j.limits[1]))} deg, "
                      f"alpha {_g(deg(j.alpha_limits[0]))} / {_g(deg(j.alpha_limits[1]))} deg")
        if j.mimic is not None:
            m = j.mimic
            off = f"{_g(deg(m.offset))} deg" if j.type is JointType.R else f"{_g(m.offset)} m"
            limits = f"= {_g(m.multiplier)} x {robot.joint_names[m.leader]} + {off}"
        if i in marked:
            limits += f" [{marked[i]}]"
        p = robot.parents[i - 1]
        parent = f"{p + 1} ({robot.link_names[p]}) | " if tree and p >= 0 else ("0 (base) | " if tree else "")
        lines.append(f"| {i} | {j.type.value} | {j.name or ''} | {parent}{theta} | {h} | {_g(j.r)} | {alpha} | "
                     f"{_g(deg(j.beta))} | {limits} | {_g(l.mass)} |")
    lines += ([""] + [f"[{k}] {note}" for k, note in enumerate(notes, start=1)]) if notes else []
    if robot.loops:  # a closed chain: its closures and the actuated joints (docs/closed-chains.md)
        lines += ["", "| loop | type | joins | equations |", "|---|---|---|---|"]
        for loop in robot.loops:
            joins = " - ".join(markdown_cell(n) for n in (loop.joints if loop.type == "coupling" else loop.frames))
            extra = (f" ({_g(loop.length)} m)" if loop.type == "distance" else
                     f" (ratio {_g(loop.ratio)}, offset {_g(loop.offset)})" if loop.type == "coupling" else "")
            lines.append(f"| {markdown_cell(loop.name)} | {loop.type}{extra} | {joins} | {loop.equations} |")
        actuated = [robot.variable_names[k] for k in robot.actuated_variables]
        lines += ["", f"actuated: {', '.join(markdown_cell(a) for a in actuated)}"]
    return "\n".join(lines)


def _departures(robot: Robot) -> tuple[dict[int, int], list[str]]:
    """The joints (1-based) whose limits depart from the printed table, each with its
    note's number, and the notes."""
    marked: dict[int, int] = {}
    notes: list[str] = []
    for joints, stored, note in PRINTED_TABLE_DEPARTURES.get(robot.name, ()):
        if all(i <= robot.n and robot.joints[i - 1].type is not JointType.P and
               all(abs(math.degrees(x) - y) < 1e-9 for x, y in zip(robot.joints[i - 1].limits, lim))
               for i, lim in zip(joints, stored)):
            notes.append(note)
            marked.update({i: len(notes) for i in joints})
    return marked, notes
