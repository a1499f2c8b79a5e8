"""What a validation run hands its report: one robot's checks, sweep data and the
thesis-to-exact gap. The run (``run.py``) produces these, the report (``report.py``)
reads them; neither imports the other."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbkit.model import Robot

from .engines import ENGINE_NAMES, EngineInfo
from .suite import CheckResult

__all__ = ["ThesisGap", "RobotReport", "Tally", "tally", "MATRIX_QUANTITIES", "matrix_columns", "matrix_cells"]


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


@dataclass(frozen=True)
class Tally:
    """The counts of a validation run, the one source of every count the command line,
    the report (Markdown, HTML), summary.json and the JUnit file print."""

    checks: int
    checks_failed: int
    probes: int
    probes_failed: int

    @property
    def failed(self) -> int:
        return self.checks_failed + self.probes_failed

    @property
    def text(self) -> str:
        """``"1492 checks and 8 probes: 0 failed"``."""
        return f"{self.checks} checks and {self.probes} probes: {self.failed} failed"


def tally(reports: list[RobotReport], probes=()) -> Tally:
    """Count the checks of ``reports`` and the ``probes`` (ProbeResult), passed and failed."""
    return Tally(sum(len(rep.results) for rep in reports), sum(not r.passed for rep in reports for r in rep.results),
                 len(probes), sum(not p.passed for p in probes))


#: the quantities of the engine matrix (the report's first screen, the command's summary)
MATRIX_QUANTITIES = ("FK", "tau", "M", "g")


def matrix_columns(reports: list[RobotReport]) -> list[str]:
    """The matrix's column groups: each engine present, then the engines among themselves."""
    present = {r.engine for rep in reports for r in rep.results if r.quantity}
    cols = [e for e in ENGINE_NAMES if e in present]
    if any(" vs " in e for e in present):
        cols.append("engines pairwise")
    return cols


def matrix_cells(rep: RobotReport, columns: list[str]) -> list[tuple[float, float, str] | None]:
    """Per column group and quantity: (worst error, its tolerance, the check and scenario)
    of the worst check; None where no check of it ran."""
    cells = []
    for col in columns:
        for qty in MATRIX_QUANTITIES:
            rows = [r for r in rep.results if r.quantity == qty
                    and (r.engine == col or (col == "engines pairwise" and " vs " in r.engine))]
            worst = max(rows, key=lambda r: r.max_rel / r.tolerance, default=None)
            cells.append(None if worst is None else (worst.max_rel, worst.tolerance, f"{worst.check} / {worst.scenario}"))
    return cells
