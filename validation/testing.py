"""Assertions for a user's own tests: did my robot's kinematics or dynamics change, and
do the engines still agree on it?

For pytest the plugin (:mod:`cbkit.validation.pytest_plugin`, registered through the ``pytest11``
entry point) adds ``--cbkit-update-baselines`` and the fixture ``cbkit_regression``; these
functions serve any other test runner. A failure raises ``AssertionError`` with the table
``cbkit check`` prints (quantity, joint or link, worst state, old and new value).

It belongs to the validation layer: it uses the baselines and the engines the way
``cbkit check`` and ``cbkit compare`` do.
"""

from __future__ import annotations

import os
import shlex
from pathlib import Path

from cbkit.converters.models import is_urdf, load_model

from .regression import (
    BaselineError,
    baseline_record,
    check_baseline_file,
    moved_table,
    write_baseline_file,
)

__all__ = ["assert_dynamics_unchanged", "assert_engines_agree", "baseline_command", "UPDATE_ENV"]

#: set to 1 (the pytest plugin does, for ``--cbkit-update-baselines``) to rewrite baselines
UPDATE_ENV = "CBKIT_UPDATE_BASELINES"


def _updating(update: bool | None) -> bool:
    return bool(update) if update is not None else os.environ.get(UPDATE_ENV, "") not in ("", "0")


def _is_file(model) -> bool:
    """True for a path to an existing file (False for a bundled name or URDF text)."""
    try:
        return Path(model).is_file()
    except (OSError, ValueError):  # URDF text: too long or not a path
        return False


def _shown(path: Path) -> str:
    """A path as a command typed in the working folder can use it."""
    try:
        return os.path.relpath(path)
    except ValueError:  # another drive
        return str(path)


def _named(model) -> str:
    """A model as a message names it: its path or name, ``URDF text`` for text."""
    text = str(model)
    return "URDF text" if "<robot" in text or "\n" in text else text


def baseline_command(model, baseline, base_link: str | None = None, tip_link: str | None = None,
                     floating: bool = False, gravity: float = 9.81, states: int = 20, seed: int = 0) -> str:
    """The ``cbkit baseline`` command that writes the baseline these arguments check, with
    every option that changes it (``--base``, ``--tip``, ``--floating``, ``--gravity``,
    ``--states``, ``--seed``), quoted for a POSIX shell."""
    words = ["cbkit", "baseline", _shown(Path(model)) if _is_file(model) else str(model), "-o", _shown(Path(baseline))]
    for flag, value, default in (("--base", base_link, None), ("--tip", tip_link, None), ("--gravity", gravity, 9.81),
                                 ("--states", states, 20), ("--seed", seed, 0)):
        if value != default:
            words += [flag, f"{value:g}" if isinstance(value, float) else str(value)]
    if floating:
        words.append("--floating")
    return shlex.join(words)


def assert_dynamics_unchanged(model, baseline, base_link: str | None = None, tip_link: str | None = None,
                              update: bool | None = None, states: int = 20, seed: int = 0, *,
                              floating: bool = False, gravity: float = 9.81) -> None:
    """Assert that ``model`` computes what ``baseline`` stores (see ``cbkit check``).

    Parameters
    ----------
    model : str or Path
        Bundled name, robot file or URDF.
    baseline : str or Path
        The baseline file (JSON).
    base_link, tip_link : str, optional
        For a URDF.
    update : bool, optional
        Rewrite the baseline instead of checking it; by default when the environment
        variable ``CBKIT_UPDATE_BASELINES`` is set (``pytest --cbkit-update-baselines``).
    states, seed : int
        The states of a baseline written here.
    floating : bool
        For a URDF: free its base link (``--floating``).
    gravity : float
        For a URDF: gravity along -Z [m/s^2] (``--gravity``).

    Relative paths are taken from the working folder; the pytest fixture resolves them
    from the test file's folder or pytest's rootdir first.

    Raises
    ------
    AssertionError
        A quantity moved (the table names it), or there is no baseline yet (the message
        gives the ``cbkit baseline`` command that writes it).
    """
    __tracebackhide__ = True  # a failure points at the user's test, not at this function
    from cbkit.errors import CBKitError

    try:
        robot = load_model(model, base_link, tip_link, gravity=gravity, floating=floating)
    except CBKitError as exc:  # a model cbkit cannot load is no "unchanged": one line, no cbkit frames
        raise AssertionError(f"cbkit check: not checked: {exc.one_line()}") from None
    path = Path(baseline)
    if _updating(update):
        spec = str(model)
        if _is_file(model):  # a file: stored relative to the baseline's folder, as cbkit check reads it
            spec = os.path.relpath(Path(model).resolve(), path.resolve().parent)
        write_baseline_file(path, baseline_record(robot, states, seed, model={
            "spec": spec, "base": base_link, "tip": tip_link, "gravity": gravity, "floating": floating}))
        return
    try:
        report = check_baseline_file(path, robot)
    except BaselineError as exc:
        command = baseline_command(model, path, base_link, tip_link, floating, gravity, states, seed)
        raise AssertionError(f"{exc.one_line()} (write it with pytest --cbkit-update-baselines, or {command})") from None
    if not report.passed:
        from .regression import check_text

        raise AssertionError(f"{path}: {model} ({'; '.join(report.notes)})\n{check_text(report, str(model))}")


def assert_engines_agree(model, engines=None, base_link: str | None = None, tip_link: str | None = None,
                         states: int = 50, seed: int = 0, *, floating: bool = False, frames=None,
                         gravity: float = 9.81) -> None:
    """Assert that cbkit and the engines agree on ``model`` (see ``cbkit compare``).

    A URDF goes through :func:`cbkit.validation.compare.compare_urdf` as it is: the chain
    to ``tip_link`` when one is given, else the whole tree (a serial arm, a branching
    hand, a legged robot); a bundled robot or robot file through its exported URDF, the
    same way.

    Parameters
    ----------
    model : str or Path
        Bundled name, robot file, URDF file or URDF text.
    engines : sequence of str, optional
        The engines beside cbkit (default: every installed one of
        :data:`~cbkit.validation.engines.ENGINE_NAMES`, the others named in the report;
        one named here that cannot load the file fails the test).
    base_link, tip_link : str, optional
        A URDF's chain (no ``tip_link``: the whole tree below ``base_link``).
    states, seed : int
        The compared states.
    floating : bool
        Free the root (every engine's floating base, mapped to cbkit's layout): the
        whole tree.
    frames : sequence of str, optional
        Whole tree: the links whose Jacobian and d/dt(J) qd are compared, one
        comparison each (every link's frame is compared anyway; default: the tree's
        last link).
    gravity : float
        A URDF's gravity along -Z [m/s^2].

    Raises
    ------
    AssertionError
        Any pair beyond tolerance (a non-finite error is always beyond it), or a party
        that cannot load the file, cbkit among them (not compared is not agreement); the
        message is ``cbkit compare``'s verdict line and report with the diagnosis, or the
        one line of the error for a model that cannot be read. The traceback is the
        caller's test, not cbkit's functions.
    """
    __tracebackhide__ = True  # a failure points at the user's test, not at this function
    message = _engines_disagree(model, engines, base_link, tip_link, states, seed, floating, frames, gravity)
    if message is not None:
        raise AssertionError(message) from None


def _engines_disagree(model, engines, base_link, tip_link, states, seed, floating, frames, gravity) -> str | None:
    """The failure message of :func:`assert_engines_agree`, or None when every comparison agrees."""
    from cbkit.converters.urdf import frame_link_name, to_urdf
    from cbkit.errors import CBKitError

    from .compare import compare_urdf, comparison_markdown, verdict_line

    if floating and tip_link is not None:
        return f"{_named(model)}: floating=True compares the whole tree; give no tip_link"
    if frames is not None and (isinstance(frames, str) or not all(isinstance(f, str) for f in frames)):
        return f"{_named(model)}: frames must be a list of link names, got {frames!r}"
    try:
        if is_urdf(model):
            source, gravity_, whole = model, gravity, tip_link is None
        else:
            robot = load_model(model, floating=floating)
            whole = not robot.is_chain or robot.floating or floating
            source, gravity_ = to_urdf(robot), robot.gravity
            floating = floating or robot.floating
            if not whole and tip_link is None:
                tip_link = frame_link_name(robot.n + 1)
        if isinstance(engines, str):  # "pinocchio,mujoco", as --engines takes it
            engines = [e.strip() for e in engines.split(",") if e.strip()]
        out = []
        for frame in (frames or [None]):
            c = compare_urdf(source, base_link, tip_link, engines=None if engines is None else list(engines),
                             states=states, seed=seed, gravity=gravity_, whole=whole, floating=floating, frame=frame)
            if not c.agree:
                out.append(f"cbkit compare: {c.label}: {verdict_line(c)}"
                           + (f" (Jacobians of {frame})" if frame else "") + "\n\n" + comparison_markdown(c))
    except CBKitError as exc:  # a file that cannot be read or compared: one line, no cbkit frames
        return f"cbkit compare: {_named(model)}: not compared: {exc.one_line()}"
    return "\n".join(out) or None

