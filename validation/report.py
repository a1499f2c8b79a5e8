"""The validation report: report.md, a self-contained report.html, summary.json, JUnit XML."""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import platform
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

from matplotlib.figure import Figure
import numpy as np

from cbkit.version import cbkit_version
from cbkit.drawing import save_drawing

from .engines import engine_versions
from cbkit.files import save_figure_atomic, write_bytes_atomic, write_text_atomic
from .results import MATRIX_QUANTITIES, RobotReport, matrix_cells, matrix_columns, tally
from .tolerances import TOLERANCES

__all__ = ["write_report", "write_junit", "environment"]


def robot_label(robot) -> str:
    """A robot as a report names it: its file (a URDF's name, not only its ``<robot>``
    name) and "floating" where the base floats."""
    source = robot.source or ""
    label = robot.name
    if source.startswith("imported from "):
        label = f"{Path(source[len('imported from '):].split(', ')[0]).name} ({robot.name})"
    return label + (", floating" if robot.floating else "")


def robots_phrase(reports) -> str:
    """"1 robot: solo12.urdf (solo), floating" / "6 robots": what a report's first line says."""
    if len(reports) == 1:
        return f"1 robot: {robot_label(reports[0].robot)}"
    shown = [robot_label(rep.robot) for rep in reports if rep.robot.source.startswith("imported from ")
             or rep.robot.floating]
    return f"{len(reports)} robots" + (f" ({'; '.join(shown)} among them)" if shown else "")


#: what cbkit's own checks leave out on a robot the thesis' fixed-base C-B mapping does not cover
OWN_CHECKS_LEFT_OUT = ("Pinocchio's velocities, accelerations and joint wrenches through the C-B mapping, "
                       "and the derivative sums of eq. 2.21 and 2.30 (a fixed base without mimic joints only)")


def own_checks_note(rep) -> str:
    """Why a floating (or coupled) robot has few of cbkit's own checks; "" for the others."""
    robot = rep.robot
    if not (robot.floating or robot.coupled):
        return ""
    own = sum(1 for r in rep.results if not r.quantity)
    why = "a floating base" if robot.floating else "mimic joints"
    return f"{robot_label(robot)}: {own} of cbkit's own checks ({why}: no {OWN_CHECKS_LEFT_OUT})"


def environment() -> dict[str, str]:
    """Versions of cbkit, the engines, numpy and Python, and the git commit of cbkit."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True, text=True, timeout=5
        ).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return {
        "cbkit": cbkit_version(),
        **engine_versions(),
        "numpy": np.__version__,
        "python": platform.python_version(),
        "commit": commit,
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
    }


def _tau_figure(rep: RobotReport, path: Path) -> None:
    angle = rep.robot.is_revolute_variable
    k = rep.robot.variable_names.index(rep.sweep_variable)
    x = np.rad2deg(rep.sweep_values) if angle[k] else rep.sweep_values
    fig = Figure(figsize=(7, 4), dpi=100)
    ax = fig.subplots()
    for j, name in enumerate(rep.robot.velocity_names):
        line, = ax.plot(x, rep.sweep_tau[:, j], label=f"{name} cbkit")
        if rep.sweep_tau_pinocchio is not None:
            ax.plot(x[::3], rep.sweep_tau_pinocchio[::3, j], "o", mfc="none", color=line.get_color(), ms=5)
    if rep.sweep_tau_pinocchio is not None:
        ax.plot([], [], "ko", mfc="none", label="Pinocchio (every 3rd point)")
    ax.set_xlabel(f"{rep.sweep_variable} [{'deg' if angle[k] else 'm'}]")
    ax.set_ylabel("tau [N m or N]")
    ax.set_title(f"{rep.robot.name}: tau along the sweep of {rep.sweep_variable}")
    ax.grid(True, alpha=0.3)
    if rep.robot.nv <= 12:
        ax.legend(fontsize=7, ncol=2)
    else:  # a whole robot's many joints: the legend beside the axes
        fig.set_size_inches(11, 5)
        ax.legend(fontsize=5, ncol=2, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    save_figure_atomic(fig, path)


def _error_groups(rep: RobotReport) -> dict[str, np.ndarray]:
    """The random-state errors pooled by what is compared (one group an engine pair, the
    Pinocchio-reference checks, cbkit's internal ones), in the order first met."""
    groups: dict[str, list[np.ndarray]] = {}
    for r in rep.results:
        if r.scenario != "random" or not len(r.rel_errors):
            continue
        if r.quantity:  # an engine-agreement check: cbkit vs an engine, or two engines
            name = f"cbkit vs {r.engine}" if " vs " not in r.engine else r.engine
        elif r.engine:
            name = f"cbkit vs {r.engine} (reference)"
        else:
            name = "cbkit internal"
        groups.setdefault(name, []).append(np.ravel(r.rel_errors))
    return {k: np.concatenate(v) for k, v in groups.items()}


def _error_plot(rep: RobotReport) -> Figure:
    """Histogram of log10 errors over the random states, one line a comparison group
    (every check of the group pooled; the per-check worst are in the report's table):
    solid cbkit against an engine, dashed two engines, dotted cbkit's reference and
    internal checks, each its own colour; the legend outside the axes to their right."""
    groups = _error_groups(rep)
    checks = sum(1 for r in rep.results if r.scenario == "random" and len(r.rel_errors))
    fig = Figure(figsize=(9, 4), dpi=100, layout="constrained")
    ax = fig.subplots()
    bins = np.linspace(-18, -8, 41)
    from matplotlib import colormaps

    colours = colormaps["tab20"].colors  # 20 distinct colours: 12 groups at most (4 engines)
    for i, (name, errors) in enumerate(groups.items()):
        style = (":" if "(reference)" in name or not name.startswith(("cbkit vs", "pinocchio", "mujoco", "drake", "pybullet"))
                 else "-" if name.startswith("cbkit vs") else "--")
        ax.hist(np.log10(np.maximum(errors, 1e-18)), bins=bins, histtype="step", lw=1.3, ls=style,
                color=colours[(2 * i) % 20 + (2 * i) // 20 % 2], label=name)
    ax.axvline(np.log10(1e-10), color="k", ls="--", lw=0.8, label="tolerance 1e-10")
    ax.axvline(np.log10(1e-9), color="k", ls=":", lw=0.8, label="tolerance 1e-9")
    ax.set_xlabel("log10 error (relative to magnitude), per state")
    ax.set_ylabel("count")
    ax.set_title(f"{rep.robot.name}: errors over random states, {checks} checks in {len(groups)} groups", fontsize=10)
    fig.legend(loc="outside right upper", fontsize=8, title="compared", title_fontsize=8)
    return fig


def _error_figure(rep: RobotReport, path: Path) -> None:
    save_figure_atomic(_error_plot(rep), path)


_PROBE_QUANTITIES = ("FK", "tau", "M", "g", "bias")
_PROBE_HEADER = ["probe", "what it tests", "parties"] + [f"worst {q}" for q in _PROBE_QUANTITIES] + ["result"]


def _probe_rows(probes) -> list[list[str]]:
    return [[p.probe.name, p.probe.what, ", ".join(p.comparison.parties)]
            + [f"{p.worst(q):.1e}" for q in _PROBE_QUANTITIES]
            + ["skipped (one party)" if p.skipped else "pass" if p.passed else "FAIL"] for p in probes]


_PROBE_INTRO = (
    "Each probe is a small URDF (validation/probes) built around one element engines are known to read "
    "differently. It passes when every engine, and C-B where it can express the file, agree pairwise within "
    "tolerance and the diagnosis of 'cbkit compare' names the element. Worst: the largest pairwise error."
)


_CLOSURE_HEADER = ["mechanism", "engine", "quantity", "states", "error", "bound", "judged by", "result"]

_CLOSURE_INTRO = (
    "Each bundled closed-chain mechanism (robots/mechanisms, docs/closed-chains.md) and every robot named with "
    "loops: cbkit's constrained dynamics (the KKT system in M and J_c) at seeded closed states (actuated values "
    "near home, assembled; closed rates; random forces) against Pinocchio's rigid constraintDynamics, exactly "
    "(closure_rigid: 200 states; the forces by their least-norm representative), and against MuJoCo's soft "
    "equalities (solimp d = 0.9999, 50 states) and Drake's SAP constraints (dt = 1 ms, one step from rest, 20 "
    "states) within the softness each states: the error is judged by a bound computed from its regularisation "
    "and the rigid solution (closure_soft: error / bound at most 1), not by a round-off tolerance. Drake's tree "
    "with the loops cut is stepped at the states' rates against cbkit's forward dynamics (forward_dynamics). "
    "The mechanisms' spanning trees are checked as any robot's when named (cbkit validate four_bar)."
)


def _closure_rows(closures) -> list[list[str]]:
    rows = []
    for r in closures:
        if r.status == "skipped":
            continue
        if r.status == "not compared":
            rows.append([r.robot, r.engine, "", "", "", "", r.why, "FAIL (not compared)"])
            continue
        judged = {"closure_soft": "the engine's softness", "closure_rigid": "closure_rigid",
                  "forward_dynamics": "forward_dynamics"}.get(r.basis, r.basis)
        rows.append([r.robot, r.engine, r.quantity, str(r.states), f"{r.error:.2e}", f"{r.bound:.2e}", judged,
                     "pass" if r.status == "pass" else "FAIL"])
    return rows


def closure_lines(closures) -> list[str]:
    """The closed chains' summary (terminal and report): one line of counts, one line per
    skipped engine, one per failed or refused check."""
    mech = list(dict.fromkeys(r.robot for r in closures))
    run = [r for r in closures if r.status != "skipped"]
    failed = [r for r in run if r.status == "FAIL"]
    refused = [r for r in run if r.status == "not compared"]
    lines = [f"closed chains: {len(mech)} mechanism{'s' if len(mech) != 1 else ''}, {len(run)} closure checks, "
             f"{len(failed)} failed, {len(refused)} not compared (Pinocchio exact, MuJoCo and Drake within their softness)"]
    for engine in dict.fromkeys(r.engine for r in closures if r.status == "skipped"):
        why = next(r.why for r in closures if r.status == "skipped" and r.engine == engine)
        lines.append(f"closed chains: {engine} skipped: {why}")
    lines += [f"closed chains: FAIL {r.robot} / {r.engine} / {r.quantity}: {r.error:.3e} > {r.bound:.3e}" for r in failed]
    lines += [f"closed chains: not compared {r.robot} / {r.engine}: {r.why}" for r in refused]
    return lines


def _summary(reports: list[RobotReport], env: dict, states: int, seed: int, probes=(), watched=()) -> dict:
    from .compare import comparison_data

    counts = tally(reports, probes)
    return {
        "passed": all(r.passed for r in reports) and all(p.passed for p in probes),
        "counts": {"checks": counts.checks, "checks_failed": counts.checks_failed, "probes": counts.probes,
                   "probes_failed": counts.probes_failed, "text": counts.text},
        "probes": {p.probe.name: {"passed": p.passed, "missing": list(p.missing), **comparison_data(p.comparison)}
                   for p in probes},
        "watched": [{"name": w.name, "what": w.what, "error": w.error, "reproduces": w.reproduces} for w in watched],
        "environment": env,
        "states": states,
        "seed": seed,
        "tolerances": {k: {"tolerance": v[0], "reason": v[1]} for k, v in TOLERANCES.items()},
        "robots": {
            rep.key: {
                "name": rep.robot.name,
                "passed": rep.passed,
                "checks": [r.as_dict() for r in rep.results],
                "engines": [{"name": e.name, "version": e.version, "settings": list(e.settings)} for e in rep.engines],
                "thesis_formulation": None if rep.gap is None else {
                    "sweep": rep.gap.variable,
                    "force_abs": rep.gap.force_abs.tolist(),
                    "force_rel": rep.gap.force_rel.tolist(),
                    "moment_abs": rep.gap.moment_abs.tolist(),
                    "moment_rel": rep.gap.moment_rel.tolist(),
                    "tau_abs": rep.gap.tau_abs.tolist(),
                    "tau_rel": rep.gap.tau_rel.tolist(),
                },
            }
            for rep in reports
        },
    }


def _check_rows(rep: RobotReport) -> list[list[str]]:
    return [
        [r.check, r.scenario, str(r.states), f"{r.max_abs:.2e}", f"{r.max_rel:.2e}", f"{r.tolerance:.0e}", "pass" if r.passed else "FAIL"]
        for r in rep.results
    ]


_CHECK_HEADER = ["check", "scenario", "states", "max abs error", "max rel error", "tolerance", "result"]


def _gap_rows(rep: RobotReport) -> list[list[str]]:
    g = rep.gap
    return [
        [f"joint {i + 1}", f"{g.force_abs[i]:.3g}", f"{100 * g.force_rel[i]:.1f} %", f"{g.moment_abs[i]:.3g}", f"{100 * g.moment_rel[i]:.1f} %"]
        for i in range(rep.robot.n)
    ]


_GAP_HEADER = ["joint", "max norm dF [N]", "rel", "max norm dM [N m]", "rel"]


_OVERVIEW_HEADER = ["robot", "checks", "failed", "worst error / tolerance", "result"]


def _overview_rows(reports: list[RobotReport]) -> list[list[str]]:
    rows = []
    for rep in reports:
        failed = sum(not r.passed for r in rep.results)
        worst = max(r.max_rel / r.tolerance for r in rep.results)
        rows.append([rep.robot.name, str(len(rep.results)), str(failed), f"{worst:.1e}", "pass" if rep.passed else "FAIL"])
    return rows


def _cell_text(cell) -> str:
    return "-" if cell is None else f"{cell[0]:.0e} / {cell[1]:.0e}"


def _cell_class(cell) -> str:
    if cell is None:
        return "na"
    ratio = cell[0] / cell[1]
    return "good" if ratio <= 1e-3 else "near" if ratio <= 1 else "bad"


_MATRIX_INTRO = (
    "Each cell: the worst error of that quantity over every scenario and state (green: at most a thousandth of the tolerance; amber: within it; red: beyond it; hover for the check). FK: the C-B frames; "
    "tau: inverse dynamics; M: mass matrix; g: gravity torques. An engine column compares the engine with "
    "cbkit; 'engines pairwise' is the worst disagreement between any two engines, with no cbkit involved."
)


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


_INTRO = (
    "Each check compares cbkit with a reference engine on the URDF cbkit exports ([engine] in the check's name; "
    "unmarked frames, velocities, accelerations, tau, forces and moments are Pinocchio's, for both computational "
    "paths), two engines with each other ([a vs b]), or two cbkit results ('matrix vs recursive', "
    "'derivative sums', 'URDF round trip', 'baseline'). The error of a state is max |cbkit - reference| divided by "
    "max(floor, max |reference|) over that state's array, the floor being the quantity's characteristic magnitude "
    "for the robot (1 for frames, its length L for velocities and accelerations, M (g + L) for forces, times L for "
    "moments, min(F, F L) for tau, min(M, M L^2) for the mass matrix; T = 1 s); the largest over the scenario's "
    "states is shown and must not exceed the tolerance."
)
_GAP_INTRO = (
    "How far the thesis' quasi-static formulation (relative centre-of-mass accelerations, eq. 3.10; link angular "
    "rates of the own joint only, eq. 3.15-3.20) lies from exact rigid-body dynamics along each robot's thesis "
    "sweep: the largest difference of each joint's force and moment vectors, and that relative to the joint's "
    "largest exact value along the sweep. A measured finding, not a failure."
)


def _unique_stems(keys: list[str]) -> dict[str, str]:
    """A file stem per robot key: its file's stem, with -2, -3 ... where two robots of a
    run share one (two files called arm.toml in different folders)."""
    out, used = {}, {}
    for key in keys:
        stem = Path(key).stem
        used[stem] = used.get(stem, 0) + 1
        out[key] = stem if used[stem] == 1 else f"{stem}-{used[stem]}"
    return out


def write_report(reports: list[RobotReport], out: Path, states: int, seed: int, probes=(), watched=(),
                 notes=(), closures=()) -> list[Path]:
    """Write report.md, report.html (images embedded), summary.json and the PNGs;
    ``closures``: the closed chains' :class:`~cbkit.validation.loops_check.ClosureRow` s."""
    out.mkdir(parents=True, exist_ok=True)
    env = environment()
    figures: dict[str, list[Path]] = {}
    stems = _unique_stems([rep.key for rep in reports])
    for rep in reports:
        stem = stems[rep.key]
        tau_png, err_png = out / f"tau_sweep_{stem}.png", out / f"errors_{stem}.png"
        _tau_figure(rep, tau_png)
        _error_figure(rep, err_png)
        pose_png = save_drawing(rep.robot, out / f"pose_{stem}.png")
        figures[rep.key] = [tau_png, err_png, pose_png]
    summary = _summary(reports, env, states, seed, probes, watched)
    notes = list(notes) + [n for n in (own_checks_note(rep) for rep in reports) if n]
    summary["notes"] = notes
    if closures:
        summary["passed"] = summary["passed"] and all(r.passed for r in closures)
        summary["closed_chains"] = {"passed": all(r.passed for r in closures), "lines": closure_lines(closures),
                                    "checks": [r.as_dict() for r in closures]}
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2))

    verdict = "PASS" if summary["passed"] else "FAIL"
    failed = [r for rep in reports for r in rep.results if not r.passed]
    watch_lines = [f"{w.name}: {'still reproduces' if w.reproduces else 'no longer reproduces'} "
                   f"(error {w.error:.2e}): {w.what}" for w in watched]
    columns = matrix_columns(reports)
    mheader = ["robot"] + [f"{c}: {q}" for c in columns for q in MATRIX_QUANTITIES]
    mrows = [[rep.robot.name] + [_cell_text(c) for c in matrix_cells(rep, columns)] for rep in reports]
    md = [f"# cbkit validation report: {verdict}", "",
          ", ".join(f"{k} {v}" for k, v in env.items()), "",
          f"{robots_phrase(reports)}; {states} random states each (seed {seed}); {tally(reports, probes).text}"
          + (f"; {closure_lines(closures)[0]}" if closures else "") + ".", ""]
    md += [f"- note: {n}" for n in notes] + ([""] if notes else [])
    if columns:
        md += ["## Engines at a glance", "", _MATRIX_INTRO, "", _md_table(mheader, mrows), ""]
    if probes:
        md += ["## Probes", "", _PROBE_INTRO, "", _md_table(_PROBE_HEADER, _probe_rows(probes)), ""]
        md += [f"- watched: {line}" for line in watch_lines] + [""]
    if closures:
        md += ["## Closed chains", "", _CLOSURE_INTRO, ""] + [f"- {line}" for line in closure_lines(closures)] + [""]
        md += [_md_table(_CLOSURE_HEADER, _closure_rows(closures)), ""]
    md += [_INTRO, "", _md_table(_OVERVIEW_HEADER, _overview_rows(reports)), ""]
    if failed:
        md += ["## Failures", ""] + [f"- **{r.robot}** / {r.check} / {r.scenario}: {r.max_rel:.3e} > {r.tolerance:.0e}" for r in failed] + [""]
    for rep in reports:
        md += [f"## {rep.robot.name}: {'pass' if rep.passed else 'FAIL'}", "", _md_table(_CHECK_HEADER, _check_rows(rep)), ""]
        md += [f"![tau along the sweep]({figures[rep.key][0].name})", "", f"![error distribution]({figures[rep.key][1].name})", "",
               f"![{rep.robot.name} at its reference pose]({figures[rep.key][2].name})", ""]
    md += ["## Thesis formulation against exact dynamics", "", _GAP_INTRO, ""]
    for rep in reports:
        if rep.gap is None:
            md += [f"### {rep.robot.name}", "", "A floating base: the thesis formulation describes robots on a fixed base.", ""]
            continue
        md += [f"### {rep.robot.name} (sweep of {rep.gap.variable})", "", _md_table(_GAP_HEADER, _gap_rows(rep)), ""]
    md += ["## How each engine was told to read the URDF", ""] + [
        f"- **{rep.robot.name}**, {e.name} {e.version}: " + "; ".join(e.settings) for rep in reports for e in rep.engines] + [""]
    md += ["## Tolerances", "", _md_table(["quantity", "tolerance", "reason"], [[k, f"{v[0]:.0e}", v[1]] for k, v in TOLERANCES.items()]), ""]
    write_text_atomic(out / "report.md", "\n".join(md))

    def table(header, rows):
        head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
        body = "".join(
            "<tr" + (' class="fail"' if r[-1].startswith("FAIL") else "") + ">" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
            for r in rows
        )
        return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"

    def img(path: Path) -> str:
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}">'

    def matrix() -> str:
        if not columns:
            return ""
        top = "<th rowspan='2'>robot</th>" + "".join(f"<th colspan='{len(MATRIX_QUANTITIES)}'>{html.escape(c)}</th>" for c in columns)
        tol = {q: next((r.tolerance for rep in reports for r in rep.results if r.quantity == q), float("nan"))
               for q in MATRIX_QUANTITIES}
        sub = "".join(f"<th>{q}</th>" for _ in columns for q in MATRIX_QUANTITIES)
        tolerances = "Tolerances: " + ", ".join(f"{q} {t:.0e}" for q, t in tol.items()) + ". "
        body = ""
        for rep in reports:
            cells = "".join(
                f"<td class='{_cell_class(c)}' title='{html.escape(_cell_text(c) + ': ' + c[2]) if c else ''}'>"
                f"{'-' if c is None else f'{c[0]:.0e}'}</td>" for c in matrix_cells(rep, columns))
            body += f"<tr><td><a href='#{html.escape(stems[rep.key])}'>{html.escape(rep.robot.name)}</a></td>{cells}</tr>"
        return (f"<div class='wide'><table class='matrix'><thead><tr>{top}</tr><tr>{sub}</tr></thead><tbody>{body}</tbody></table></div>"
                f"<p class='note'>{html.escape(tolerances + _MATRIX_INTRO)}</p>")

    parts = [f"<h1>cbkit validation report: <span class='{verdict.lower()}'>{verdict}</span></h1>",
             f"<p class='env'>{html.escape(', '.join(f'{k} {v}' for k, v in env.items()))}</p>",
             f"<p>{html.escape(robots_phrase(reports))}; {states} random states each (seed {seed}); "
             f"{html.escape(tally(reports, probes).text)}"
             f"{html.escape('; ' + closure_lines(closures)[0]) if closures else ''}.</p>",
             "".join(f"<p class='note'>Note: {html.escape(n)}</p>" for n in notes),
             matrix(),
             (f"<h2>Probes</h2>{table(_PROBE_HEADER, _probe_rows(probes))}<p class='note'>{html.escape(_PROBE_INTRO)}</p>"
              + "".join(f"<p class='note'>Watched: {html.escape(line)}</p>" for line in watch_lines)) if probes else "",
             (f"<h2>Closed chains</h2><p class='note'>{html.escape(_CLOSURE_INTRO)}</p>"
              + "".join(f"<p class='note'>{html.escape(line)}</p>" for line in closure_lines(closures))
              + table(_CLOSURE_HEADER, _closure_rows(closures))) if closures else "",
             f"<h2>Robots</h2><p class='note'>{html.escape(_INTRO)}</p>",
             table(_OVERVIEW_HEADER, _overview_rows(reports))]
    if failed:
        parts.append("<h2>Failures</h2><ul>" + "".join(
            f"<li><b>{html.escape(r.robot)}</b> / {html.escape(r.check)} / {html.escape(r.scenario)}: {r.max_rel:.3e} &gt; {r.tolerance:.0e}</li>"
            for r in failed) + "</ul>")
    for rep in reports:
        anchor = html.escape(stems[rep.key])
        parts.append(f"<details id='{anchor}'{'' if rep.passed else ' open'}><summary><h2>{html.escape(rep.robot.name)}: "
                     f"{'pass' if rep.passed else 'FAIL'} ({len(rep.results)} checks)</h2></summary>")
        parts.append(table(_CHECK_HEADER, _check_rows(rep)))
        parts.append("<div class='figs'>" + "".join(img(p) for p in figures[rep.key]) + "</div>")
        if rep.engines:
            parts.append("<h3>How each engine was told to read the URDF</h3><ul>" + "".join(
                f"<li><b>{html.escape(e.name)} {html.escape(e.version)}</b>: {html.escape('; '.join(e.settings))}</li>"
                for e in rep.engines) + "</ul>")
        parts.append("</details>")
    parts.append(f"<h2>Thesis formulation against exact dynamics</h2><p>{html.escape(_GAP_INTRO)}</p>")
    for rep in reports:
        if rep.gap is None:
            parts.append(f"<h3>{html.escape(rep.robot.name)}</h3><p>A floating base: the thesis formulation describes "
                         "robots on a fixed base.</p>")
            continue
        parts.append(f"<h3>{html.escape(rep.robot.name)} (sweep of {html.escape(rep.gap.variable)})</h3>")
        parts.append(table(_GAP_HEADER, _gap_rows(rep)))
    parts.append("<h2>Tolerances</h2>" + table(["quantity", "tolerance", "reason"], [[k, f"{v[0]:.0e}", v[1]] for k, v in TOLERANCES.items()]))
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}table{border-collapse:collapse;margin:1em 0;font-size:13px}"
             "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right;white-space:nowrap}td:nth-child(2),td:nth-child(3){white-space:normal}th{background:#eee}td:first-child,td:nth-child(2){text-align:left}"
             "tr.fail td{background:#fdd}.pass{color:#080}.fail{color:#c00}.env{color:#666;font-size:13px}.figs img{max-width:540px;margin:4px}"
             ".wide{overflow-x:auto}table.matrix td,table.matrix th{padding:2px 4px}table.matrix td{font-family:monospace;font-size:11px;white-space:nowrap}.tol{font-weight:normal;color:#666;font-size:11px;white-space:nowrap}td.good{background:#d8f0d8}td.near{background:#fbecc0}"
             "td.bad{background:#f6c6c6;font-weight:bold}td.na{color:#999}.note{color:#555;font-size:13px}"
             "summary h2{display:inline}details{margin:1em 0}")
    page = f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>cbkit validation report</title><style>{style}</style></head><body>{''.join(parts)}</body></html>"
    write_text_atomic(out / "report.html", page)
    return [out / "report.md", out / "report.html", out / "summary.json"]


def write_junit(reports: list[RobotReport], path: Path, probes=(), closures=()) -> None:
    """JUnit XML: a test suite a robot, a test case a check and scenario (its class names
    the engine, or the engine pair, it compares with)."""
    root = ET.Element("testsuites", name="cbkit validate")
    for rep in reports:
        failures = sum(not r.passed for r in rep.results)
        suite = ET.SubElement(root, "testsuite", name=rep.robot.name, tests=str(len(rep.results)), failures=str(failures))
        for r in rep.results:
            classname = f"{rep.key}.{r.engine.replace(' ', '_')}" if r.engine else rep.key
            case = ET.SubElement(suite, "testcase", classname=classname, name=f"{r.check} [{r.scenario}]")
            if not r.passed:
                ET.SubElement(case, "failure", message=f"error {r.max_rel:.3e} > tolerance {r.tolerance:.0e} (state #{r.worst_state})")
    if probes:
        suite = ET.SubElement(root, "testsuite", name="probes", tests=str(len(probes)),
                              failures=str(sum(not p.passed for p in probes)))
        for p in probes:
            case = ET.SubElement(suite, "testcase", classname="probes", name=p.probe.name)
            if not p.passed:
                reasons = [f"{d.a} vs {d.b} {d.quantity} {d.error:.1e}" for d in p.comparison.disagreements]
                reasons += [f"diagnosis did not name {m!r}" for m in p.missing]
                ET.SubElement(case, "failure", message="; ".join(reasons) or "an engine refused the probe")
    run = [r for r in closures if r.status != "skipped"]
    if run:
        suite = ET.SubElement(root, "testsuite", name="closed chains", tests=str(len(run)),
                              failures=str(sum(not r.passed for r in run)))
        for r in run:
            case = ET.SubElement(suite, "testcase", classname=f"closed_chains.{r.engine}",
                                 name=f"{r.robot}: {r.quantity or 'load'}")
            if not r.passed:
                ET.SubElement(case, "failure", message=r.why if r.status == "not compared"
                              else f"error {r.error:.3e} > bound {r.bound:.3e}")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, ET.tostring(root, encoding="utf-8", xml_declaration=True))
