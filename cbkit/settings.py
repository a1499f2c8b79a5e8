"""A robot's analysis tables, typed and in SI: the robot file's ``[sweep]`` and ``[spaces]``.

The file gives them in its units (degrees, metres); :mod:`cbkit.robotfile` checks them
against the robot's variables and converts them once into these frozen, hashable
objects, which :attr:`cbkit.Robot.settings` holds and :mod:`cbkit.sweep` and
:mod:`cbkit.spaces` read. Every angle here is in radians and every length in metres: a
value of a revolute variable (``theta``, ``phi``) is in rad, of a prismatic one (``h``) in
m. A table of variable values (``SweepSettings.values``, ``SpacesSettings.fixed``,
``CurveSettings.values``) is a tuple of ``(variable name, value)`` pairs, in the file's
order; a mapping given in code is turned into one. Writing the robot gives the file's
tables back (``robotfile.robot_to_toml``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Iterator

from .errors import ModelError

__all__ = ["MAX_SWEEP_STEPS", "SPACES", "PROJECTIONS", "SHADES", "SweepSettings", "View", "CurveSettings",
           "SpacesSettings", "Settings"]

#: more points than any figure can show; past it a sweep asks for gigabytes
MAX_SWEEP_STEPS = 100_000
#: the three kinematic spaces of thesis section 2.4
SPACES = ("workspace", "velocity", "acceleration")
#: the planar projections a curve table can ask for (the thesis' panels a, b, c)
PROJECTIONS = ("xz", "yz", "xy")
#: how a 3-D view may be shaded: a magnitude or one component
SHADES = ("velocity", "acceleration", "vx", "vy", "vz", "ax", "ay", "az")

Assignments = tuple[tuple[str, float], ...]


def _assignments(value: Any, key: str) -> Assignments:
    """``(name, value)`` pairs from a mapping or a sequence of pairs."""
    items = value.items() if isinstance(value, Mapping) else value
    try:
        out = tuple((str(k), float(v)) for k, v in items)
    except (TypeError, ValueError):
        raise ModelError(f"{key}: must map variable names to numbers, got {value!r}",
                         [(key, f"must map variable names to numbers, got {value!r}")]) from None
    return out


def _pair(value: Any, key: str, optional: bool = False, ordered: bool = True) -> tuple[float, float] | None:
    if value is None and optional:
        return None
    try:
        lo, hi = (float(x) for x in value)
    except (TypeError, ValueError):
        raise ModelError(f"{key}: must be two numbers, got {value!r}", [(key, f"must be two numbers, got {value!r}")]) from None
    if ordered and lo > hi:
        raise ModelError(f"{key}: lo > hi in {value!r}", [(key, f"lo > hi in {value!r}")])
    return lo, hi


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def _refuse(problems: list[tuple[str, str]], what: str) -> None:
    if problems:
        raise ModelError(f"{what}: " + "; ".join(f"{k}: {m}" for k, m in problems), problems)


@dataclass(frozen=True)
class SweepSettings:
    """The ``[sweep]`` table: the thesis' dynamic example of the robot (section 3.3.3).

    Attributes
    ----------
    variable : str
        The moving variable (a name of ``Robot.variable_names``: ``theta3``, ``h3``, ...).
    steps : int
        Points from its lower to its upper limit, 2 to :data:`MAX_SWEEP_STEPS` (61 unless
        the file says).
    values : tuple of (str, float)
        The pose the other variables keep [rad or m]; the reference values for the rest.
    figures : (str, str)
        The thesis' force and moment figure numbers (``("3.4", "3.5")``); empty strings
        for none.
    """

    variable: str
    steps: int = 61
    values: Assignments = ()
    figures: tuple[str, str] = ("", "")

    def __post_init__(self) -> None:
        _set(self, "values", _assignments(self.values, "values"))
        _set(self, "figures", tuple(str(f) for f in self.figures))
        problems = []
        if not isinstance(self.variable, str):
            problems.append(("variable", f"must be a variable name, got {self.variable!r}"))
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or not 2 <= self.steps <= MAX_SWEEP_STEPS:
            problems.append(("steps", f"must be an integer from 2 to {MAX_SWEEP_STEPS}, got {self.steps!r}"))
        if len(self.figures) != 2:
            problems.append(("figures", f"must be two strings (force, moment figure), got {self.figures!r}"))
        _refuse(problems, "sweep")

    def variables(self) -> Iterator[tuple[str, str]]:
        """Every variable the table names: ``(key, name)``."""
        yield "variable", self.variable
        for name, _ in self.values:
            yield f"values.{name}", name


@dataclass(frozen=True)
class View:
    """A 3-D view of the thesis (figures 2.8-2.11 and the like).

    Attributes
    ----------
    space : {"workspace", "velocity", "acceleration"}
        The space drawn.
    viewpoint : (float, float, float)
        The thesis' viewpoint vector (gives matplotlib's elevation and azimuth), unitless.
    figure : str
        The thesis' figure number, "" for none.
    shade : str or None
        A magnitude (``velocity``, ``acceleration``) or component (``vx`` .. ``az``) shown as
        colour, or None.
    section : (float, float) or None
        The range of the base variable drawn [rad, or m for a prismatic base]; None in a
        robot's settings means the curve table's section (a ``KinematicSpaces`` view
        always carries the one used).
    """

    space: str
    viewpoint: tuple[float, float, float]
    figure: str = ""
    shade: str | None = None
    section: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        problems = []
        try:
            _set(self, "viewpoint", tuple(float(x) for x in self.viewpoint))
        except (TypeError, ValueError):
            problems.append(("viewpoint", f"must be three numbers, got {self.viewpoint!r}"))
        else:
            if len(self.viewpoint) != 3:
                problems.append(("viewpoint", f"must be three numbers, got {self.viewpoint!r}"))
        _set(self, "figure", str(self.figure))
        _set(self, "section", _pair(self.section, "section", optional=True))
        if self.space not in SPACES:
            problems.append(("space", f"must be one of {', '.join(SPACES)}, got {self.space!r}"))
        if self.shade is not None and self.shade not in SHADES:
            problems.append(("shade", f"must be one of {', '.join(SHADES)}, got {self.shade!r}"))
        _refuse(problems, "view")


@dataclass(frozen=True)
class CurveSettings:
    """One numbered curve of the thesis' curve table (tables 2.2-2.6).

    Attributes
    ----------
    sweep : str
        The variable that runs along the curve.
    range : (float, float)
        Where the variable starts and ends [rad or m] (either way round).
    values : tuple of (str, float)
        The values other variables take on this curve [rad or m].
    """

    sweep: str
    range: tuple[float, float]
    values: Assignments = ()

    def __post_init__(self) -> None:
        _set(self, "range", _pair(self.range, "range", ordered=False))
        _set(self, "values", _assignments(self.values, "values"))
        _refuse([] if isinstance(self.sweep, str) else [("sweep", f"must be a variable name, got {self.sweep!r}")],
                "curve")


@dataclass(frozen=True)
class SpacesSettings:
    """The ``[spaces]`` table: the thesis' curve table of the kinematic spaces (section 2.4).

    Attributes
    ----------
    base : str
        The base variable, revolved for the 3-D spaces.
    base_value : float
        Its value for the curves ("base rotation theta1 = 30") [rad or m].
    curves : tuple of CurveSettings
        The numbered curves, in order (at least one).
    section : (float, float) or None
        The range of the base variable for the 3-D spaces [rad or m]; None: ``base_value``
        alone.
    fixed : tuple of (str, float)
        Values of the variables that stay fixed on every curve [rad or m].
    projections : tuple of str
        The planar projections drawn (``xz``, ``yz``, ``xy``).
    views : tuple of View
        The thesis' 3-D views.
    figures : tuple of (str, str)
        ``(space, figure number)`` of each space's projection figure (``("workspace",
        "2.5")``).
    source : str
        Where the table comes from.
    """

    base: str
    base_value: float
    curves: tuple[CurveSettings, ...]
    section: tuple[float, float] | None = None
    fixed: Assignments = ()
    projections: tuple[str, ...] = ("xz", "yz")
    views: tuple[View, ...] = ()
    figures: tuple[tuple[str, str], ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        _set(self, "base_value", float(self.base_value))
        _set(self, "curves", tuple(self.curves))
        _set(self, "section", _pair(self.section, "section", optional=True))
        _set(self, "fixed", _assignments(self.fixed, "fixed"))
        _set(self, "projections", tuple(self.projections))
        _set(self, "views", tuple(self.views))
        figures = self.figures.items() if isinstance(self.figures, Mapping) else self.figures
        _set(self, "figures", tuple((str(k), str(v)) for k, v in figures))
        problems = []
        if not isinstance(self.base, str):
            problems.append(("base", f"must be a variable name, got {self.base!r}"))
        if not self.curves or not all(isinstance(c, CurveSettings) for c in self.curves):
            problems.append(("curves", "must be one or more CurveSettings"))
        if not all(isinstance(v, View) for v in self.views):
            problems.append(("views", "must be View objects"))
        if not all(p in PROJECTIONS for p in self.projections):
            problems.append(("projections", f"must be among {', '.join(PROJECTIONS)}, got {self.projections!r}"))
        if not all(k in SPACES for k, _ in self.figures):
            problems.append(("figures", f"must name the spaces {', '.join(SPACES)}, got {self.figures!r}"))
        _refuse(problems, "spaces")

    def variables(self) -> Iterator[tuple[str, str]]:
        """Every variable the table names: ``(key, name)``."""
        yield "base", self.base
        for name, _ in self.fixed:
            yield f"fixed.{name}", name
        for k, c in enumerate(self.curves, start=1):
            yield f"curve {k} sweep", c.sweep
            for name, _ in c.values:
                yield f"curve {k} values.{name}", name


@dataclass(frozen=True)
class Settings:
    """A robot's optional analysis tables, each None when the robot has none.

    Attributes
    ----------
    sweep : SweepSettings or None
        The ``[sweep]`` table.
    spaces : SpacesSettings or None
        The ``[spaces]`` table.

    A mapping ``{"sweep": SweepSettings, "spaces": SpacesSettings}`` (either key may be
    left out) is accepted where a robot takes its settings (:meth:`coerce`).
    """

    sweep: SweepSettings | None = None
    spaces: SpacesSettings | None = None

    def __post_init__(self) -> None:
        problems = []
        if self.sweep is not None and not isinstance(self.sweep, SweepSettings):
            problems.append(("sweep", f"must be a SweepSettings (robot files are parsed by cbkit.robotfile), "
                                      f"got {type(self.sweep).__name__}"))
        if self.spaces is not None and not isinstance(self.spaces, SpacesSettings):
            problems.append(("spaces", f"must be a SpacesSettings (robot files are parsed by cbkit.robotfile), "
                                       f"got {type(self.spaces).__name__}"))
        _refuse(problems, "settings")

    @classmethod
    def coerce(cls, value: Settings | Mapping[str, Any] | None) -> Settings:
        """A Settings from itself, None, or a mapping of ``sweep`` and ``spaces``."""
        if value is None:
            return cls()
        if isinstance(value, Settings):
            return value
        if isinstance(value, Mapping):
            extra = set(value) - {"sweep", "spaces"}
            if extra:
                raise ModelError(f"settings: unknown tables {sorted(extra)} (sweep, spaces)",
                                 [("settings", f"unknown tables {sorted(extra)} (sweep, spaces)")])
            return cls(sweep=value.get("sweep"), spaces=value.get("spaces"))
        raise ModelError(f"settings: must be a Settings, got {type(value).__name__}",
                         [("settings", f"must be a Settings, got {type(value).__name__}")])

    def variables(self) -> Iterator[tuple[str, str]]:
        """Every variable the tables name: ``(table: key, name)``."""
        for table, value in (("sweep", self.sweep), ("spaces", self.spaces)):
            if value is not None:
                for key, name in value.variables():
                    yield f"{table}: {key}", name
