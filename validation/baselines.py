"""Regression baselines: each robot's sweep results, stored and compared.

A baseline (``validation/baselines/<robot>.json``) holds the robot's thesis sweep (see
:func:`cbkit.sweep.sweep_states`): the joint values, the positions, velocities and
accelerations of every C-B frame origin, and tau, joint forces and moments (exact,
recursive), with the cbkit version that wrote it and the versions of the engines installed then
(:func:`baseline_notes` says when they differ from the installed ones). ``cbkit validate --check-baseline``
compares a run with it at the ``baseline`` tolerance of
:mod:`cbkit.validation.tolerances` (1e-9 relative to magnitude: loose enough for another
numpy or BLAS, tight enough to catch any change of the physics);
``--update-baseline`` rewrites it on purpose.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np

import cbkit
from cbkit.dynamics import inverse_dynamics
from cbkit.kinematics import forward_kinematics
from cbkit.model import Robot
from cbkit.sweep import sweep_states

from .engines import engine_versions
from cbkit.files import write_text_atomic
from .suite import CheckResult, Scenario, _result

__all__ = ["default_baseline_dir", "sweep_record", "write_baseline", "check_baseline", "baseline_notes", "QUANTITIES"]

QUANTITIES = ("positions", "velocities", "accelerations", "tau", "forces", "moments")


def default_baseline_dir() -> Path:
    """``validation/baselines`` of the installed (or editable) package."""
    return Path(str(resources.files("cbkit.validation") / "baselines"))


def sweep_record(robot: Robot) -> dict:
    """The robot's sweep results as plain data (SI units)."""
    variable, _, q, qd, qdd = sweep_states(robot)
    k = forward_kinematics(robot, q, qd, qdd)
    d = inverse_dynamics(robot, q, qd, qdd)
    values = {"positions": k.positions, "velocities": k.velocities, "accelerations": k.accelerations,
              "tau": d.tau, "forces": d.forces, "moments": d.moments}
    return {"cbkit": cbkit.__version__, "engines": engine_versions(), "robot": robot.name, "variable": variable, "q": q.tolist(),
            "qd": qd.tolist(), "qdd": qdd.tolist(), **{k_: v.tolist() for k_, v in values.items()}}


def _path(directory: Path, key: str) -> Path:
    return Path(directory) / f"{Path(key).stem}.json"


def write_baseline(key: str, robot: Robot, directory: Path | None = None) -> Path:
    """(Re)write the baseline of one robot; returns its path."""
    directory = Path(directory or default_baseline_dir())
    directory.mkdir(parents=True, exist_ok=True)
    path = _path(directory, key)
    return write_text_atomic(path, json.dumps(sweep_record(robot), indent=1))


def baseline_notes(key: str, directory: Path | None = None) -> list[str]:
    """One line per engine whose installed version differs from the one recorded in the
    robot's baseline (the baseline's numbers are cbkit's; the engines validated them)."""
    path = _path(Path(directory or default_baseline_dir()), key)
    try:
        stored = json.loads(path.read_text(encoding="utf-8")).get("engines")
    except (OSError, ValueError, AttributeError):
        return []
    if stored is None:
        return [f"baseline {path.name} records no engine versions (written before cbkit recorded them)"]
    now = engine_versions()
    return [f"baseline {path.name} was written with {name} {stored.get(name, 'unknown')}, installed {version}"
            for name, version in now.items() if stored.get(name) != version]


def check_baseline(key: str, robot: Robot, directory: Path | None = None) -> list[CheckResult]:
    """Compare the robot's sweep with its stored baseline, one result a quantity.

    A missing baseline, or one of other joint values, is a failed ``baseline`` check.
    """
    path = _path(Path(directory or default_baseline_dir()), key)
    now = sweep_record(robot)
    scen = Scenario(f"sweep {now['variable']} (baseline {path.name})", np.array(now["q"]), np.array(now["qd"]), np.array(now["qdd"]))
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        stored = None
    if stored is None or np.shape(stored.get("q")) != np.shape(now["q"]) or not np.allclose(stored["q"], now["q"], rtol=0, atol=1e-12):
        why = "missing" if stored is None else "other states"
        nan = np.full((1, 1), np.inf)
        return [_result(robot, f"baseline: {why}", scen, nan, np.zeros((1, 1)), "baseline")]
    return [_result(robot, f"baseline: {name}", scen, np.array(now[name]), np.array(stored[name]), "baseline") for name in QUANTITIES]
