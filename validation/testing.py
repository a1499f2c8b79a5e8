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
from pathlib import Path

from cbkit.converters.models import is_urdf, load_model

from .engines import ENGINE_NAMES
from .regression import (
    BaselineError,
    baseline_record,
    check_baseline_file,
    moved_table,
    write_baseline_file,
)

__all__ = ["assert_dynamics_unchanged", "assert_engines_agree", "UPDATE_ENV"]

#: set to 1 (the pytest plugin does, for ``--cbkit-update-baselines``) to rewrite baselines
UPDATE_ENV = "CBKIT_UPDATE_BASELINES"


def _updating(update: bool | None) -> bool:
    return bool(update) if update is not None else os.environ.get(UPDATE_ENV, "") not in ("", "0")


def assert_dynamics_unchanged(model, baseline, base_link: str | None = None, tip_link: str | None = None,
                              update: bool | None = None, states: int = 20, seed: int = 0) -> None:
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

    Raises
    ------
    AssertionError
        A quantity moved (the table names it), or there is no baseline yet.
    """
    robot = load_model(model, base_link, tip_link)
    path = Path(baseline)
    if _updating(update):
        write_baseline_file(path, baseline_record(robot, states, seed,
                                                  model={"spec": str(model), "base": base_link, "tip": tip_link}))
        return
    try:
        report = check_baseline_file(path, robot)
    except BaselineError as exc:
        raise AssertionError(f"{exc.one_line()} (write it with pytest --cbkit-update-baselines, or "
                             f"cbkit baseline {model} -o {path})") from None
    if not report.passed:
        raise AssertionError(f"{path}: {len(report.moved)} quantities moved for {model} "
                             f"({'; '.join(report.notes)})\n{moved_table(report)}")


def assert_engines_agree(model, engines=ENGINE_NAMES, base_link: str | None = None, tip_link: str | None = None,
                         states: int = 50, seed: int = 0) -> None:
    """Assert that cbkit and the engines agree on ``model`` (see ``cbkit compare``).

    A URDF goes through :func:`cbkit.validation.compare.compare_urdf` as it is; a
    bundled robot or robot file through its exported URDF.

    Raises
    ------
    AssertionError
        Any pair beyond tolerance, or an engine that cannot load the file; the message
        is ``cbkit compare``'s report with the diagnosis.
    """
    from cbkit.converters.urdf import frame_link_name, to_urdf
    from .compare import compare_urdf, comparison_markdown

    if is_urdf(model):
        c = compare_urdf(model, base_link, tip_link, engines=engines, states=states, seed=seed)
    else:
        robot = load_model(model)
        c = compare_urdf(to_urdf(robot), tip_link=frame_link_name(robot.n + 1), engines=engines, states=states,
                         seed=seed, gravity=robot.gravity)
    if not c.agree:
        raise AssertionError(comparison_markdown(c))
