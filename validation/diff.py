"""``cbkit diff A B``: two descriptions of a robot, link by link, and what the change does.

The parameter level compares the two C-B descriptions joint by joint: type, name, the
five C-B parameters (the variable's reference value included), limits, mass, centre of
mass and inertia, in the robot files' units; a changed cell shows ``old -> new``. The
effect is measured over seeded states within A's limits (when both have the same
variables): the largest change of the end-effector position and of each variable's tau.

Every threshold is relative to the robots' own magnitudes, as the validation metric
(:func:`cbkit.validation.suite.scaled_error`) is: a length counts as changed beyond
``1e-9`` of the larger of its two values and the robots' characteristic length L (the
sum of their link lengths, the smaller robot's), a mass against the total mass M, an
inertia against M L^2; the effect against the floors of
:func:`cbkit.validation.suite.robot_floors`. A robot of micrometres and nanograms whose
link mass doubles is as changed as one of metres and kilograms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbkit.dynamics import inverse_dynamics
from cbkit.randomize import random_states
from cbkit.kinematics import forward_kinematics, resolve_frame
from cbkit.notation import com_in_body
from cbkit.errors import CBKitError
from cbkit.model import JointType, Robot

from .suite import robot_floors, scaled_error
from .tolerances import tolerance

__all__ = ["RobotDiff", "diff_robots", "diff_markdown", "write_diff_report", "loop_records", "loop_changes"]

_REL = 1e-9  # parameters equal to this relative precision (printed URDFs round) count as the same


@dataclass(frozen=True, eq=False)
class RobotDiff:
    """Differences between robots A and B.

    Attributes
    ----------
    loops : tuple of str
        One line per changed loop closure definition (``loop 'name': field: A -> B``, a loop
        added or removed) and a changed actuated set; each counts in ``changed``.
    loop_names : tuple of str
        The loops of A and B (empty: neither has loops).
    header : tuple of str
        Column names of ``rows``.
    rows : tuple of tuple
        Per joint: (index, cells...), each cell ``(text, changed)``.
    changed : int
        Number of changed parameter cells (names not counted).
    ee_change : float or None
        Largest end-effector position change over the states [m] (None: not comparable).
    tau_change : ndarray or None
        Largest |tau_B - tau_A| per variable [N m or N].
    variables : tuple of str
    states : int
    note : str
    renamed : int
        Joints whose name differs (a label: shown, but not a change of the robot).
    """

    header: tuple
    rows: tuple
    changed: int
    ee_change: float | None
    tau_change: np.ndarray | None
    variables: tuple
    states: int
    note: str
    renamed: int = 0
    ee_relative: float | None = None
    tau_relative: float | None = None
    loops: tuple = ()
    loop_names: tuple = ()

    @property
    def identical(self) -> bool:
        """No parameter changed, and the effect within the validation tolerances relative to
        the robot's own scale (the end effector's position against its length, tau against
        its floor): a change no parameter cell shows (a rounding) still counts if it moves."""
        moved = ((self.ee_relative is not None and not self.ee_relative <= tolerance("frames"))
                 or (self.tau_relative is not None and not self.tau_relative <= tolerance("tau")))
        return self.changed == 0 and not moved


def _same(a, b, unit: float = 1.0) -> bool:
    """Equal to ``_REL`` relative to the larger magnitude, or to ``unit`` (the robots' scale
    of the quantity) where both are smaller."""
    a, b = np.atleast_1d(np.asarray(a, float)), np.atleast_1d(np.asarray(b, float))
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= _REL * np.maximum(unit, np.maximum(abs(a), abs(b)))))


def _units(a: Robot, b: Robot) -> dict[str, float]:
    """The scale of each kind of parameter cell: the smaller robot's length L and mass M
    (of :func:`robot_floors`' definitions), M L^2 for inertia; degrees against 1."""
    def lm(r: Robot) -> tuple[float, float]:
        return max(sum(abs(j.h) + abs(j.r) + abs(j.a) for j in r.joints), 1e-300), max(r.total_mass, 1e-300)

    (la, ma), (lb, mb) = lm(a), lm(b)
    L, M = min(la, lb), min(ma, mb)
    return {"h or a [m]": L, "r [m]": L, "com [m]": L, "mass [kg]": M, "inertia [kg m^2]": M * L * L,
            "length": L, "mass": M}


def _fmt(x, unit: float = 1.0) -> str:
    """Six significant digits; zero below 1e-12 of ``unit`` (the robots' scale of the
    quantity, so a micrometre robot's lengths are not shown as 0)."""
    x = np.atleast_1d(np.asarray(x, float))
    s = ", ".join(f"{v:.6g}" if abs(v) > 1e-12 * unit else "0" for v in x)
    return s if x.size == 1 else f"[{s}]"


def _show(v) -> str:
    return "-" if v is None else v if isinstance(v, str) else _fmt(v)


def _cells(robot: Robot, i: int, com: np.ndarray) -> list[tuple[str, object]]:
    j, l = robot.joints[i], robot.links[i]
    deg = math.degrees
    lim = j.variable_limits
    limits = None if not lim else [deg(v) if j.type is not JointType.P else v for v in lim[0]]
    return [
        ("type", j.type.value),
        ("name", j.name or ""),
        ("link", l.name or ""),
        ("parent", "base" if robot.parents[i] < 0 else robot.link_names[robot.parents[i]]),
        ("theta [deg]", deg(j.theta)),
        ("h or a [m]", j.a if j.type is JointType.S else j.h),
        ("r [m]", j.r),
        ("alpha [deg]", deg(j.alpha)),
        ("beta [deg]", deg(j.beta)),
        ("limits", limits),
        ("mass [kg]", l.mass),
        ("com [m]", com[i]),
        ("inertia [kg m^2]", l.inertia),
    ]


_GEOMETRY = ("theta [deg]", "h or a [m]", "r [m]", "alpha [deg]", "beta [deg]")


def _same_geometry(ja, jb, length: float = 1.0) -> bool:
    """The two joints move their links alike: same type and the same C-B transform at
    every value of the variable (at the reference and at +-1 from it, a prismatic one by
    +-``length``), whatever the parameters that spell it (near a Bryant gimbal, or with
    r = 0, several do). Rotations to ``_REL``, translations to ``_REL`` of ``length``
    (the robots' scale) or of their own size."""
    from cbkit.notation import joint_matrix

    if ja.type is not jb.type:
        return False
    ref = np.asarray(ja.reference, dtype=float)
    step = length if ja.type is JointType.P else 1.0
    for dx in (0.0, step, -step):
        x = ref + dx
        A, B = joint_matrix(ja, x), joint_matrix(jb, x)
        if not np.allclose(A[:3, :3], B[:3, :3], rtol=0, atol=_REL):
            return False
        if not _same(A[:3, 3], B[:3, 3], length):
            return False
    return True


def _renamed_parent(a: Robot, b: Robot, i: int) -> bool:
    """Joint i hangs from the same link (by position) in both, only named otherwise."""
    return i < a.n and i < b.n and a.parents[i] == b.parents[i]


def loop_records(robot: Robot) -> dict:
    """A robot's loop closures as JSON-ready data (``cbkit diff`` compares them, a baseline
    stores them): per loop its name, type, frames (each its name, the link it sits on, its
    position and rotation there), length, coupled joints, ratio and offset; then the
    actuated variables' names."""
    loops = []
    for loop in robot.loops:
        frames = []
        for f in loop.frames:
            _, link, pose = resolve_frame(robot, f)
            pose = np.asarray(pose, float)
            frames.append({"name": f, "link": "base" if link < 0 else robot.link_names[link],
                           "xyz": [float(v) for v in pose[:3, 3]], "rotation": [float(v) for v in pose[:3, :3].ravel()]})
        loops.append({"name": loop.name, "type": loop.type, "frames": frames,
                      "length": None if loop.length is None else float(loop.length), "joints": list(loop.joints),
                      "ratio": float(loop.ratio), "offset": float(loop.offset)})
    actuated = [robot.variable_names[k] for k in robot.actuated_variables]
    return {"loops": loops, "actuated": actuated}


def loop_changes(old: dict, new: dict, length: float = 1.0, sides: tuple[str, str] = ("A", "B")) -> list[str]:
    """What differs between two :func:`loop_records`, one line each, loops matched by name:
    a loop added or removed; its type, frames (names, links, positions against ``length``,
    the robots' scale, and rotations), length, joints, ratio, offset; the actuated set."""
    out = []
    la, lb = {l["name"]: l for l in old["loops"]}, {l["name"]: l for l in new["loops"]}
    for name in list(la) + [n for n in lb if n not in la]:
        x, y = la.get(name), lb.get(name)
        if x is None or y is None:
            loop = x or y
            ends = ", ".join([f["name"] for f in loop["frames"]] or loop["joints"])
            out.append(f"loop {name!r}: {f'removed (in {sides[0]} only' if y is None else f'added (in {sides[1]} only'}: "
                       f"{loop['type']} between {ends})")
            continue
        fa, fb = [f["name"] for f in x["frames"]], [f["name"] for f in y["frames"]]
        for label, va, vb, unit in (("type", x["type"], y["type"], None), ("frames", fa, fb, None),
                                    ("joints", x["joints"], y["joints"], None),
                                    ("length [m]", x["length"], y["length"], length),
                                    ("ratio", x["ratio"], y["ratio"], 1.0), ("offset", x["offset"], y["offset"], 1.0)):
            same = va == vb if unit is None or va is None or vb is None else _same(va, vb, unit)
            if not same:
                show = lambda v: ", ".join(v) if isinstance(v, list) else _show(v)  # noqa: E731
                out.append(f"loop {name!r}: {label}: {show(va)} -> {show(vb)}")
        if fa == fb:  # the same frame names: where they sit
            for f, g in zip(x["frames"], y["frames"]):
                if f["link"] != g["link"]:
                    out.append(f"loop {name!r}: frame {f['name']!r}: on link {f['link']} -> {g['link']}")
                elif not (_same(f["xyz"], g["xyz"], length) and _same(f["rotation"], g["rotation"])):
                    out.append(f"loop {name!r}: frame {f['name']!r} moved on {f['link']}: xyz "
                               f"{_fmt(f['xyz'], length)} -> {_fmt(g['xyz'], length)}"
                               + ("" if _same(f["rotation"], g["rotation"]) else " (and turned)"))
    if old["actuated"] != new["actuated"] and (old["loops"] or new["loops"]):
        out.append(f"actuated: {', '.join(old['actuated']) or '(none)'} -> {', '.join(new['actuated']) or '(none)'}")
    return out


def diff_robots(a: Robot, b: Robot, states: int = 200, seed: int = 0) -> RobotDiff:
    """Compare two robots parameter by parameter, and by effect over seeded states.

    The five C-B parameters of a joint count as unchanged when the two joints' transforms
    are equal (:func:`_same_geometry`), even if spelled differently."""
    if isinstance(states, bool) or not isinstance(states, (int, np.integer)) or states < 1:
        raise CBKitError(f"states must be a positive integer, got {states!r}")
    ca, cb = com_in_body(a), com_in_body(b)
    units = _units(a, b)
    header = ("joint",) + tuple(name for name, _ in _cells(a, 0, ca))
    rows, changed, renamed = [], 0, 0
    for i in range(max(a.n, b.n)):
        left = _cells(a, i, ca) if i < a.n else None
        right = _cells(b, i, cb) if i < b.n else None
        same_geometry = left is not None and right is not None and _same_geometry(a.joints[i], b.joints[i],
                                                                                   units["length"])
        cells = []
        for k in range(len(header) - 1):
            va = None if left is None else left[k][1]
            vb = None if right is None else right[k][1]
            if same_geometry and header[k + 1] in _GEOMETRY:
                cells.append((_fmt(va, units.get(header[k + 1], 1.0)), False))
                continue
            if isinstance(va, str) or isinstance(vb, str) or va is None or vb is None:
                same = (isinstance(va, str) and va == vb) or (va is None and vb is None)
                text = _show(va) if same else f"{_show(va)} -> {_show(vb)}"
            else:
                unit = units.get(header[k + 1], 1.0)
                if header[k + 1] == "limits" and a.joints[i].type is JointType.P:
                    unit = units["length"]
                same = _same(va, vb, unit)
                text = _fmt(va, unit) if same else f"{_fmt(va, unit)} -> {_fmt(vb, unit)}"
            if header[k + 1] in ("name", "link") or (header[k + 1] == "parent" and _renamed_parent(a, b, i)):
                renamed += not same  # a label, not a parameter: shown, not counted
            else:
                changed += not same
            cells.append((str(text), not same))
        rows.append((i + 1, *cells))
    ee = tau = ee_rel = tau_rel = None
    note = ""
    if (a.nq, a.nv, a.floating) == (b.nq, b.nv, b.floating):
        q, qd, qdd = random_states(a, states, seed)
        pa, pb = forward_kinematics(a, q).positions[:, -1], forward_kinematics(b, q).positions[:, -1]
        ta, tb = inverse_dynamics(a, q, qd, qdd).tau, inverse_dynamics(b, q, qd, qdd).tau
        ee = float(np.linalg.norm(pb - pa, axis=-1).max())
        tau = np.abs(tb - ta).max(axis=0)
        # the validation metric, against the smaller robot's floors: its own magnitudes
        fa, fb = robot_floors(a), robot_floors(b)
        ee_rel = float(scaled_error(pb, pa, units["length"])[1].max())
        tau_rel = float(scaled_error(tb, ta, min(fa["tau"], fb["tau"]))[1].max())
    else:
        note = (f"A has {a.nq} variables and B {b.nq}" + (" (one floats, the other does not)" if a.floating != b.floating
                                                            else "") + ": their motions cannot be compared state by state")
    for label, x, y in (("gravity [m/s^2]", a.gravity, b.gravity), ("payload [kg]", a.payload, b.payload)):
        if not _same(x, y, units["length"] if label.startswith("gravity") else units["mass"]):
            changed += 1
            note += f"{'; ' if note else ''}{label}: {x:g} -> {y:g}"
    joint_of = [i for i, j in enumerate(a.joints) if j.mimic is None for _ in range(j.type.nvel)]
    labels = tuple(f"{v} (joint {a.joint_names[i]})" for v, i in zip(a.velocity_names, joint_of))
    loop_lines = loop_changes(loop_records(a), loop_records(b), units["length"])
    changed += len(loop_lines)
    names = tuple(dict.fromkeys([l.name for l in a.loops] + [l.name for l in b.loops]))
    return RobotDiff(header, tuple(rows), changed, ee, tau, labels, states, note, renamed, ee_rel, tau_rel,
                     tuple(loop_lines), names)


def diff_markdown(d: RobotDiff, name_a: str, name_b: str) -> str:
    """The diff as Markdown: verdict, the side-by-side table (changed cells in bold), the effect."""
    verdict = "identical" if d.identical else (f"{d.changed} parameter(s) differ" if d.changed else
                                               "no parameter differs visibly, but the motion or tau does")
    if d.renamed:
        verdict += f" ({d.renamed} joint name(s) differ)"
    lines = [f"# {name_a} vs {name_b}: {verdict}", "", "| " + " | ".join(d.header) + " |", "|" + "---|" * len(d.header)]
    for row in d.rows:
        cells = [f"**{t}**" if ch else t for t, ch in row[1:]]
        lines.append(f"| {row[0]} | " + " | ".join(cells) + " |")
    lines.append("")
    if d.loop_names:
        lines += ["Loop closures (type, frames and where they sit, length, joints, ratio, offset; the actuated set): "
                  + ("the same: " + ", ".join(d.loop_names) if not d.loops else f"{len(d.loops)} change(s):"), ""]
        lines += [f"- **{line}**" for line in d.loops] + ([""] if d.loops else [])
        lines += ["The effect below is the spanning trees' (the loops cut open).", ""]
    if d.note:
        lines += [f"Note: {d.note}", ""]
    if d.ee_change is not None:
        lines += [f"Effect over {d.states} seeded states within A's limits: end-effector position moves by up to "
                  f"{d.ee_change:.3g} m; largest |tau_B - tau_A| per variable:", "",
                  "| variable | max change |", "|---|---|"]
        lines += [f"| {v} | {t:.4g} |" for v, t in zip(d.variables, d.tau_change)]
        lines += ["", f"Relative to the robot's own scale (the validation metric): end effector {d.ee_relative:.2e} "
                      f"(tolerance {tolerance('frames'):.0e}), tau {d.tau_relative:.2e} (tolerance {tolerance('tau'):.0e})."]
    return "\n".join(lines) + "\n"


def write_diff_report(a: Robot, b: Robot, d: RobotDiff, markdown: str, out) -> list:
    """``diff.md`` and a self-contained ``diff.html`` with tau along a sweep of A's sweep
    variable (the robot file's ``[sweep]``, else the first) for A (solid) and B (dashed)."""
    import base64
    import html
    import io
    from pathlib import Path

    from matplotlib.figure import Figure

    from cbkit.files import write_text_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [write_text_atomic(out / "diff.md", markdown)]
    img = ""
    if a.dof == b.dof:
        name = a.settings.sweep.variable if a.settings.sweep is not None else None
        k = a.variable_names.index(name) if name in a.variable_names else 0
        q = np.tile(a.home, (121, 1))
        q[:, k] = np.linspace(*a.limits[k], 121)
        ones = np.ones_like(q)
        fig = Figure(figsize=(7, 4.5), dpi=100)
        ax = fig.subplots()
        x = np.rad2deg(q[:, k]) if a.is_revolute_variable[k] else q[:, k]
        ta, tb = inverse_dynamics(a, q, ones, ones).tau, inverse_dynamics(b, q, ones, ones).tau
        for j, v in enumerate(a.variable_names):
            line, = ax.plot(x, ta[:, j], label=f"{v} A")
            ax.plot(x, tb[:, j], "--", color=line.get_color(), label=f"{v} B")
        ax.set_xlabel(f"{a.variable_names[k]} [{'deg' if a.is_revolute_variable[k] else 'm'}], others at A's reference, "
                      "every rate and acceleration 1")
        ax.set_ylabel("tau [N m or N]")
        ax.set_title("tau along a sweep: A solid, B dashed")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        img = f"<img alt='tau along a sweep' src='data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}'>"
    rows = "".join("<tr><td>" + str(r[0]) + "</td>" + "".join(
        f"<td class='{'ch' if ch else ''}'>{html.escape(t)}</td>" for t, ch in r[1:]) + "</tr>" for r in d.rows)
    head = "".join(f"<th>{html.escape(h)}</th>" for h in d.header)
    effect = ""
    if d.tau_change is not None:
        effect = (f"<p>End-effector position moves by up to {d.ee_change:.3g} m over {d.states} seeded states.</p><table>"
                  "<tr><th>variable</th><th>max |tau_B - tau_A|</th></tr>"
                  + "".join(f"<tr><td>{v}</td><td>{t:.4g}</td></tr>" for v, t in zip(d.variables, d.tau_change)) + "</table>")
    page = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>cbkit diff</title><style>"
            "body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;font-size:13px;margin:1em 0}"
            "td,th{border:1px solid #ccc;padding:3px 6px}td.ch{background:#fbecc0;font-weight:bold}</style></head><body>"
            f"<h1>{html.escape(markdown.splitlines()[0].lstrip('# '))}</h1>"
            f"<table><tr>{head}</tr>{rows}</table>{html.escape(d.note)}{effect}{img}</body></html>")
    paths.append(write_text_atomic(out / "diff.html", page))
    return paths
