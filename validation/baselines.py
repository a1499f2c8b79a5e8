"""The bundled robots' regression baselines, on the same mechanism as any model's.

Each bundled robot has a baseline (``validation/baselines/<robot>.json``), a record of
:mod:`cbkit.validation.regression` at the robot's thesis sweep (see
:func:`cbkit.sweep.sweep_states`): C-B frames, tau, joint forces and moments, the
end-effector Jacobian and the mass matrix, with the versions of cbkit and the engines
that wrote it. ``cbkit validate --check-baseline`` compares a run with it at the
``baseline`` tolerance of :mod:`cbkit.validation.tolerances` (1e-9 relative to
magnitude: loose enough for another numpy or BLAS, tight enough to catch any change of
the physics); ``--update-baseline`` rewrites it on purpose, into ``--baseline-dir`` or
``./cbkit-baselines``, never into the installed package.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from cbkit.model import Robot

from .engines import engine_versions
from .regression import (BaselineError, baseline_deltas, baseline_record, model_changes, read_baseline_file,
                         write_baseline_file)
from .suite import CheckResult, Scenario, check_result

__all__ = ["default_baseline_dir", "update_baseline_dir", "write_baseline", "check_baseline", "baseline_notes",
           "baseline_name"]


#: the error metric's kind of each stored quantity (its floor, see suite.metric_floors)
_KINDS = {"frames": "frames", "tau": "tau", "forces": "forces", "moments": "moments", "jacobian": "jacobian",
          "mass_matrix": "mass_matrix"}


def default_baseline_dir() -> Path:
    """Where the bundled baselines are read from: ``validation/baselines`` of the package."""
    return Path(str(resources.files("cbkit.validation") / "baselines"))


def update_baseline_dir() -> Path:
    """Where ``--update-baseline`` writes without ``--baseline-dir``: ``./cbkit-baselines``."""
    return Path("cbkit-baselines")


def baseline_name(key: str) -> str:
    """The baseline file's name for a robot named by ``key``: ``<name>.json`` for a
    bundled robot; for a robot file ``<stem>-<8 hex digits>.json``, the digits a hash of
    the file's absolute path, so that two files called ``arm.toml`` in different folders
    never share (or overwrite) a baseline, while one file keeps its baseline as it changes."""
    import hashlib

    from cbkit.robotfile import bundled_robots

    if key in bundled_robots():
        return f"{key}.json"
    where = hashlib.sha256(str(Path(key).resolve()).encode()).hexdigest()[:8]
    return f"{Path(key).stem}-{where}.json"


def _path(directory: Path, key: str) -> Path:
    return Path(directory) / baseline_name(key)


def write_baseline(key: str, robot: Robot, directory: Path | None = None) -> Path:
    """(Re)write the baseline of one robot at its thesis sweep; returns its path."""
    path = _path(Path(directory or update_baseline_dir()), key)
    return write_baseline_file(path, baseline_record(robot, "sweep", model={"spec": key}))


def check_baseline(key: str, robot: Robot, directory: Path | None = None) -> list[CheckResult]:
    """Compare the robot's sweep with its stored baseline, one result a quantity.

    A missing, corrupt or mismatched baseline is one failed ``baseline`` check that says so;
    a model whose names or couplings differ from the baseline's (a renamed variable, a
    changed mimic multiplier) is one more failed check naming each change.
    """
    path = _path(Path(directory or default_baseline_dir()), key)
    try:
        data, pairs, q = baseline_deltas(path, robot)
    except BaselineError as exc:
        why = exc.one_line().split(": ", 1)[-1]
        scen = Scenario(f"baseline {path.name}", np.zeros((1, robot.dof)), np.zeros((1, robot.dof)), np.zeros((1, robot.dof)))
        return [check_result(robot, f"baseline: {why}", scen, np.full((1, 1), np.inf), np.zeros((1, 1)), "baseline")]
    scen = Scenario(f"{(data.get('states') or {}).get('kind', 'stored')} (baseline {path.name})", q, q, q)
    out = []
    changes = model_changes(data, robot)  # names and couplings, which no stored number shows
    if changes:
        out.append(check_result(robot, f"baseline: the model is not the baseline's: {'; '.join(changes)}", scen,
                                np.full((1, 1), np.inf), np.zeros((1, 1)), "baseline"))
    for name, (new, old) in pairs.items():
        if new.shape != old.shape:
            out.append(check_result(robot, f"baseline: {name} (shape changed)", scen, np.full((1, 1), np.inf), np.zeros((1, 1)),
                               "baseline"))
        else:
            out.append(check_result(robot, f"baseline: {name}", scen, new, old, "baseline", kind=_KINDS[name]))
    return out


def baseline_notes(key: str, directory: Path | None = None) -> list[str]:
    """One line per engine whose installed version differs from the one recorded in the
    robot's baseline (the baseline's numbers are cbkit's; the engines validated them)."""
    path = _path(Path(directory or default_baseline_dir()), key)
    try:
        stored = read_baseline_file(path).get("engines") or {}
    except BaselineError:
        return []
    return [f"baseline {path.name} was written with {name} {stored.get(name, 'unknown')}, installed {version}"
            for name, version in engine_versions().items() if stored.get(name) != version]
