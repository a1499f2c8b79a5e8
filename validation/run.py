"""``cbkit validate``: run the suite over robots, print a summary, write the report."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cbkit.dynamics import inverse_dynamics
from cbkit.model import Robot
from cbkit.robotfile import read_robot_file
from cbkit.sweep import sweep_states

from .engines import ENGINE_NAMES

from .results import MATRIX_QUANTITIES, RobotReport, ThesisGap, matrix_columns, matrix_cells, tally
from .suite import CheckResult, engine_failure, pinocchio_reference, robot_engines, run_checks
from .tolerances import tolerance

__all__ = ["RobotReport", "ThesisGap", "validate_robot", "run_validation"]


def _gap(robot: Robot, q, qd, qdd, variable: str) -> ThesisGap | None:
    """The thesis formulation's gap to the exact one along the sweep; None for a floating
    robot, which the thesis formulation does not describe."""
    if robot.floating:
        return None
    exact = inverse_dynamics(robot, q, qd, qdd, formulation="exact")
    thesis = inverse_dynamics(robot, q, qd, qdd, formulation="thesis")

    def diff(a, b, axis=None):
        d = np.abs(a - b) if axis is None else np.linalg.norm(a - b, axis=axis)
        m = np.abs(b) if axis is None else np.linalg.norm(b, axis=axis)
        big = d.max(axis=0)
        return big, big / np.maximum(m.max(axis=0), 1e-300)

    fa, fr = diff(thesis.forces, exact.forces, -1)
    ma, mr = diff(thesis.moments, exact.moments, -1)
    ta, tr = diff(thesis.tau, exact.tau)
    return ThesisGap(variable, fa, fr, ma, mr, ta, tr)


def validate_robot(key: str, robot: Robot, states: int, seed: int, progress=None, extra: list | None = None,
                   engines: tuple[str, ...] = ENGINE_NAMES) -> RobotReport:
    """Run the suite on one robot and gather the sweep data the report plots; ``extra``
    results (baseline, original-URDF checks) are added to its table."""
    loaded = robot_engines(robot, engines)  # an engine that cannot load the robot: one failed row
    results = (extra or []) + [engine_failure(robot, n, why) for n, why in getattr(loaded, "refused", {}).items()]
    results += run_checks(robot, states, seed, progress, loaded)
    variable, k, q, qd, qdd = sweep_states(robot)
    tau = inverse_dynamics(robot, q, qd, qdd).tau
    ref = pinocchio_reference(robot, loaded)
    tau_pin = ref.rnea(q, qd, qdd) if ref is not None else None
    return RobotReport(key, robot, results, variable, q[:, k], tau, tau_pin, _gap(robot, q, qd, qdd, variable),
                       tuple(e.describe() for e in loaded.values()))


def _print_summary(reports: list[RobotReport], probes=(), watched=(), out=None, verbose: bool = False,
                   states: int | None = None, seed: int = 0) -> None:
    """What ``cbkit validate`` prints: by default the engine matrix (each robot against
    each engine: the worst error of FK, tau, M and g), one line for cbkit's own checks
    and one for the probes, the failures, and the counts (:func:`~.results.tally`, as the
    report's); ``verbose``: every check, then the same."""
    from .report import own_checks_note, robots_phrase

    out = sys.stdout if out is None else out
    if verbose:
        _print_every_check(reports, probes, watched, out)
    columns = matrix_columns(reports)
    if states is not None:
        engines = [c for c in columns if c != "engines pairwise"]
        print(f"cbkit validate: {robots_phrase(reports)}; {len(engines)} engines ({', '.join(engines) or 'none'}), "
              f"{states} random states each (seed {seed})", file=out)
    if columns:
        tol = {q: next((r.tolerance for rep in reports for r in rep.results if r.quantity == q), float("nan"))
               for q in MATRIX_QUANTITIES}
        print("\nworst error, cbkit against each engine ('engines pairwise': the engines among themselves); "
              "tolerance " + ", ".join(f"{q} {t:.0e}" for q, t in tol.items()), file=out)
        width = max(len(rep.robot.name) for rep in reports)
        ewidth = max(len(c) for c in columns)
        print(f"{'robot'.ljust(width)}  {'engine'.ljust(ewidth)}  " + "  ".join(q.rjust(7) for q in MATRIX_QUANTITIES),
              file=out)
        n = len(MATRIX_QUANTITIES)
        for rep in reports:
            cells = matrix_cells(rep, columns)
            for c, col in enumerate(columns):
                group = cells[c * n:(c + 1) * n]
                if all(x is None for x in group):
                    continue
                text = ["-" if x is None else "FAIL" if not x[0] <= x[1] else f"{x[0]:.0e}" for x in group]
                name = rep.robot.name if c == 0 else ""
                print(f"{name.ljust(width)}  {col.ljust(ewidth)}  " + "  ".join(t.rjust(7) for t in text), file=out)
    own = [r for rep in reports for r in rep.results if not r.quantity]
    if own:
        bad = sum(not r.passed for r in own)
        print(f"\ncbkit's own checks (numpy and compiled paths, matrix and recursive methods, velocities, accelerations, "
              f"wrenches, derivative sums, URDF round trips, baselines): {len(own)}, "
              + ("all pass" if not bad else f"{bad} FAILED"), file=out)
        for note in filter(None, (own_checks_note(rep) for rep in reports)):
            print(f"  {note}", file=out)
    if probes:
        bad = [p.probe.name for p in probes if not p.passed]
        skipped = [p.probe.name for p in probes if p.skipped]
        print(f"probes (validation/probes, one URDF per known way engines part ways): {len(probes) - len(bad)} of "
              f"{len(probes)} pass" + (f", skipped {', '.join(skipped)}" if skipped else "")
              + (f"; FAILED {', '.join(bad)}" if bad else ""), file=out)
    for w in watched:
        state = "still reproduces" if w.reproduces else "no longer reproduces"
        print(f"watched: {w.name}: {state} (error {w.error:.2e})", file=out)
    failed = [r for rep in reports for r in rep.results if not r.passed]
    print(file=out)
    for r in failed:
        print(f"FAILED: {r.robot} / {r.check} / {r.scenario}: error {r.max_rel:.3e} > {r.tolerance:.0e} "
              f"(worst state #{r.worst_state})", file=out)
    for p in probes:
        if not p.passed:
            print(f"FAILED: probe {p.probe.name}: {'; '.join(_probe_failures(p))}", file=out)
    print(tally(reports, probes).text + ("" if verbose else " (-v lists every check)"), file=out)


def _print_every_check(reports: list[RobotReport], probes, watched, out) -> None:
    """``cbkit validate -v``: each robot's checks (one line a check over its scenarios), the probes."""
    for rep in reports:
        status = "PASS" if rep.passed else "FAIL"
        print(f"\n{rep.robot.name} ({rep.key}): {status}", file=out)
        by_check: dict[str, list[CheckResult]] = {}
        for r in rep.results:
            by_check.setdefault(r.check, []).append(r)
        width = max(len(c) for c in by_check)
        for check, rows in by_check.items():
            worst = max(rows, key=lambda r: r.max_rel / r.tolerance)
            states = sum(r.states for r in rows)
            mark = "ok  " if all(r.passed for r in rows) else "FAIL"
            print(f"  {mark} {check.ljust(width)}  worst {worst.max_rel:8.1e} (tol {worst.tolerance:.0e}) "
                  f"in '{worst.scenario}', {states} states ({len(rows)} checks)", file=out)
    if probes:
        print("\nProbes (validation/probes: one URDF per known way engines part ways)", file=out)
        width = max(len(p.probe.name) for p in probes)
        for p in probes:
            worst = max(p.worst(q) / tol for q, tol in _probe_tolerances())
            if p.skipped:
                print(f"  skip {p.probe.name.ljust(width)}  only {', '.join(p.comparison.parties) or 'nobody'} can read it",
                      file=out)
                continue
            note = "" if p.passed else "  " + "; ".join(_probe_failures(p))
            print(f"  {'ok  ' if p.passed else 'FAIL'} {p.probe.name.ljust(width)}  worst {worst:8.1e} of tolerance, "
                  f"parties {', '.join(p.comparison.parties)}{note}", file=out)
    for w in watched:
        state = "still reproduces" if w.reproduces else "no longer reproduces"
        print(f"  watch {w.name}: {state} (error {w.error:.2e}): {w.what}", file=out)
    print(file=out)


def _probe_tolerances():
    from .suite import ENGINE_QUANTITIES
    from .tolerances import tolerance

    return [(label, tolerance(key)) for _, label, key in ENGINE_QUANTITIES]


def _probe_failures(p) -> list[str]:
    """Why a probe failed: its disagreements, the engines that refused it, what the
    diagnosis missed."""
    c = p.comparison
    out = [f"{d.a} vs {d.b} {d.quantity} {d.error:.1e}" for d in c.disagreements]
    out += [f"{n} refused it: {why}" for n, why in c.refused.items()  # cbkit too, unless the probe expects it
            if n != "cbkit" or "cbkit_import" not in p.probe.expect]
    out += [f"diagnosis did not name {m!r}" for m in p.missing]
    return out


def _branches(urdf, base_link) -> bool:
    """True when the URDF's movable joints branch below the base (no single arm)."""
    from cbkit.converters.urdf_reader import urdf_chain
    from cbkit.errors import URDFImportError

    try:
        urdf_chain(urdf, base_link, None)
    except URDFImportError as exc:
        if "branches" in str(exc):
            return True
        raise
    return False


def _urdf_tree(urdf, base_link, floating: bool, states: int, seed: int, engines,
               frames=None) -> tuple[Robot, list[CheckResult]]:
    """A whole URDF robot and its checks on the original file: the comparison of C-B with
    every engine reading the file itself (cbkit compare, whole), one check a quantity and
    pair, failing where the comparison disagrees."""
    import warnings

    from cbkit.converters.urdf_reader import from_urdf
    from cbkit.errors import CBKitWarning

    from .compare import compare_urdf

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)
        robot = from_urdf(urdf, base_link, floating=floating)
    c = compare_urdf(urdf, base_link, None, list(engines), states=min(states, 200), seed=seed, whole=True,
                     floating=floating, **({"frame": frames} if frames else {}))
    out = []
    for (a, b), quantities in c.errors.items():
        if "cbkit" not in (a, b):
            continue
        other = b if a == "cbkit" else a
        for label, (rel, worst) in quantities.items():
            miss = [d for d in c.disagreements if {d.a, d.b} == {a, b} and d.quantity == label]
            tol = miss[0].tolerance if miss else tolerance(_TOLERANCE_KEY.get(label, "tau"))
            out.append(CheckResult(robot.name, f"original URDF, whole: {label} [{other}]", "random and edges", c.states,
                                   float("nan"), rel, tol, not miss, worst, engine=other, quantity=label))
    return robot, out


#: the tolerance key of each quantity label of a comparison
_TOLERANCE_KEY = {"FK": "frames", "tau": "tau", "M": "mass_matrix", "g": "gravity", "bias": "bias", "J": "jacobian",
                  "Jdot qd": "jacobian", "FD": "forward_dynamics"}


def run_validation(
    robots: list[str],
    states: int = 1000,
    seed: int = 0,
    report_dir: str | Path | None = "report",
    junit: str | Path | None = None,
    progress: bool = True,
    urdf: str | None = None,
    base_link: str | None = None,
    tip_link: str | None = None,
    random_robots: int = 0,
    check_baseline: bool = False,
    update_baseline: bool = False,
    baseline_dir: str | Path | None = None,
    engines: tuple[str, ...] = ENGINE_NAMES,
    probes: bool = True,
    floating: bool = False,
    verbose: bool = False,
    frames=None,
    mechanisms=(),
) -> int:
    """Validate robots; returns the exit status (0 all checks pass, 1 any fails).

    Parameters
    ----------
    robots : list of str
        Bundled names or robot files.
    urdf, base_link, tip_link : str, optional
        Also import this URDF and check it against the engines on the original file: a
        serial arm (or the chain to ``tip_link``) joint by joint against Pinocchio; a tree
        that branches (or ``floating``) whole, through :func:`cbkit.validation.compare.
        compare_urdf` with C-B as a party.
    floating : bool
        With ``urdf``: free its root link.
    frames : sequence of str, optional
        With a whole ``urdf``: the links whose Jacobians are compared (``--frame``;
        default: every leaf with mass a joint moves, :func:`~.compare.jacobian_frames`).
    random_robots : int
        Also run the suite on this many seeded random C-B chains (seeds ``seed``,
        ``seed + 1``, ...; mixed R, P, S and fixed links).
    check_baseline, update_baseline : bool
        Compare each named robot's sweep with its stored baseline, or rewrite it.
    engines : tuple of str
        The reference engines to run (every one by default).
    probes : bool
        Also run the probe models (:mod:`cbkit.validation.probes`) through every engine.
    verbose : bool
        Print every check (``cbkit validate -v``), not only the engine matrix and the failures.
    mechanisms : sequence of str
        Closed-chain mechanisms (bundled names or robot files) whose closures are checked
        against the engines (:func:`cbkit.validation.loops_check.closure_checks`; the report's
        "Closed chains" section), with every named robot that has loops.

    Robot-file and URDF problems raise :class:`~cbkit.errors.CBKitError` before any
    work starts.
    """
    from cbkit.randomize import random_robot

    from .baselines import check_baseline as _check_baseline
    from .baselines import write_baseline

    loaded = [(str(spec), read_robot_file(spec), []) for spec in robots]
    urdf_ref = None
    urdf_tree = None
    if urdf is not None:
        from .suite import urdf_checks
        from .urdf_ref import UrdfReference

        if floating or (tip_link is None and _branches(urdf, base_link)):
            urdf_tree = _urdf_tree(urdf, base_link, floating, states, seed, engines, frames)
        else:
            urdf_ref = UrdfReference(urdf, base_link, tip_link)
            if frames and list(frames) != [urdf_ref.chain.tip]:
                from cbkit.errors import InputError

                raise InputError(f"--frame {', '.join(frames)}: {urdf} is checked as one chain, whose Jacobian is its "
                                 f"tip's ({urdf_ref.chain.tip}); give the frame as --tip, or no --tip")
    if update_baseline and check_baseline:
        from cbkit.errors import InputError

        raise InputError("--check-baseline and --update-baseline together would check what was just written; choose one")
    if update_baseline:
        for key, robot, _ in loaded:
            print(f"baseline written: {write_baseline(key, robot, baseline_dir)}")
    notes: list[str] = []
    if check_baseline:
        from .baselines import baseline_notes

        for key, robot, extra in loaded:
            extra.extend(_check_baseline(key, robot, baseline_dir))
            notes += baseline_notes(key, baseline_dir)
    if urdf_ref is not None:
        loaded.append((str(urdf), urdf_ref.robot, urdf_checks(urdf_ref, states, seed)))
    if urdf_tree is not None:
        loaded.append((str(urdf), *urdf_tree))
    for i in range(random_robots):
        loaded.append((f"random-{seed + i}", random_robot(seed + i, types="RPSF"), []))
    reports = []
    with tqdm(total=3 * len(loaded), desc="validate", unit="scenario", disable=not progress, file=sys.stderr) as bar:
        for key, robot, extra in loaded:
            bar.set_postfix_str(robot.name)
            reports.append(validate_robot(key, robot, states, seed, progress=lambda: bar.update(1), extra=extra,
                                          engines=engines))
    closures = []
    closed = [read_robot_file(spec) for spec in mechanisms] + [robot for _, robot, _ in loaded if robot.loops]
    if closed:
        from .loops_check import closure_checks

        for robot in closed:
            closures += closure_checks(robot, engines, seed)
    probe_results, watched = [], []
    if probes and len(engines) >= 1:
        from .probes import run_probes, watch_pinocchio_mimic, watch_pybullet_long_lines

        probe_results = run_probes(engines, seed=seed)
        if "pinocchio" in engines:
            watched.append(watch_pinocchio_mimic(seed=seed))
        if "pybullet" in engines:
            watched.append(watch_pybullet_long_lines())
    _print_summary(reports, probe_results, watched, verbose=verbose, states=states, seed=seed)
    if closures:
        from .report import closure_lines

        print("\n".join(closure_lines(closures)))
    for note in notes:
        print(f"note: {note}")
    if report_dir is not None:
        from .report import write_report

        paths = write_report(reports, Path(report_dir), states=states, seed=seed, probes=probe_results, watched=watched,
                             notes=notes, closures=closures)
        print(f"report: {', '.join(str(p) for p in paths)}")
    if junit is not None:
        from .report import write_junit

        write_junit(reports, Path(junit), probes=probe_results, closures=closures)
        print(f"junit: {junit}")
    passed = all(rep.passed for rep in reports) and all(p.passed for p in probe_results)
    return 0 if passed and all(r.passed for r in closures) else 1
