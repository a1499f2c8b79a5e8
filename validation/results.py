"""What a validation run hands its report: one robot's checks, sweep data and the
thesis-to-exact gap. The run (``run.py``) produces these, the report (``report.py``)
reads them; neither imports the other."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbkit.model import Robot

from .engines import EngineInfo
from .suite import CheckResult

__all__ = ["ThesisGap", "RobotReport"]


@dataclass(frozen=True, eq=False)
class ThesisGap:
    """How far the thesis formulation lies from the exact one along a robot's sweep.

    Per joint i (arrays of shape (n,)): the largest |F_thesis - F_exact| and
    |M_thesis - M_exact| over the sweep [N, N m], and those divided by the largest
    |F_exact|, |M_exact| of that joint along the sweep. Per variable (shape (dof,)):
    the same for tau.
    """

    variable: str
    force_abs: np.ndarray
    force_rel: np.ndarray
    moment_abs: np.ndarray
    moment_rel: np.ndarray
    tau_abs: np.ndarray
    tau_rel: np.ndarray


@dataclass(frozen=True, eq=False)
class RobotReport:
    """Everything the report shows of one robot."""

    key: str
    robot: Robot
    results: list[CheckResult]
    sweep_variable: str
    sweep_values: np.ndarray
    sweep_tau: np.ndarray
    sweep_tau_pinocchio: np.ndarray | None
    gap: ThesisGap
    engines: tuple[EngineInfo, ...] = ()

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.results)
