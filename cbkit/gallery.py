"""``cbkit figures``: every figure of the thesis' chapters 2 and 3 that cbkit computes.

For each bundled robot: the kinematic-space projections and 3-D views of section 2.4
(figures 2.5-2.38, from the robot file's curve table), the dynamic sweep of section 3.3.3
in both formulations (figures 3.4-3.13: the thesis formulation solid, as the thesis
computed them, exact dashed), and a stick drawing at the reference pose. File names
carry the thesis figure and panel (``cincinnati_t3_fig2_5a_workspace_xz.png``,
``fig3_4a_force_x.png``); ``docs/figures.md`` lists each with its thesis caption and how
it compares with what the thesis says of it.
"""

from __future__ import annotations

import re
from pathlib import Path

from .drawing import save_drawing
from .figures import sweep_figures
from .robotfile import bundled_robots, read_robot_file
from .space_figures import projection_figures, view_figures
from .spaces import kinematic_spaces
from .sweep import dynamic_sweep, sweep_figure_numbers

__all__ = ["write_gallery", "figure_number", "thesis_panels", "drawn_panels", "CBKIT_ONLY_PANELS", "panel_key"]

#: panels cbkit draws that the thesis does not print: the SCARA's XY projections of the
#: velocity and acceleration spaces (the thesis' figures 2.27 and 2.28 have a, b only)
CBKIT_ONLY_PANELS = ("2.27c", "2.28c")


def panel_key(number: str) -> tuple:
    """Sort key of a figure or panel number: "2.5a" < "2.10" < "3.4a"."""
    head = number.rstrip("abcd")
    return tuple(int(x) for x in head.split(".")) + (number[len(head):],)


def drawn_panels(robots=None) -> list[str]:
    """Every figure or panel number the gallery draws, from the robot files' ``[spaces]``
    and ``[sweep]`` tables (no figure computed), in order."""
    out = set()
    for spec in robots or bundled_robots():
        settings = read_robot_file(spec).settings
        if settings.spaces is not None:
            for _, number in settings.spaces.figures:
                out.update(f"{number}{'abc'[i]}" for i in range(len(settings.spaces.projections)))
            out.update(v.figure for v in settings.spaces.views if v.figure)
        if settings.sweep is not None:
            for number in settings.sweep.figures:
                if number:
                    out.update(f"{number}{p}" for p in "abcd")
    return sorted(out, key=panel_key)


def thesis_panels(robots=None) -> list[str]:
    """The thesis' figures and panels among those the gallery draws (every drawn one but
    ``CBKIT_ONLY_PANELS``): for the five robots, 90. docs/figures.md has a row for each."""
    return [p for p in drawn_panels(robots) if p not in CBKIT_ONLY_PANELS]

_NUMBER = re.compile(r"fig(\d+)_(\d+)([a-d]?)")


def figure_number(path: Path) -> str | None:
    """The thesis figure a gallery file shows ("2.5a", "3.12d"), from its name; None for
    the drawings."""
    m = _NUMBER.search(Path(path).name)
    return f"{m.group(1)}.{m.group(2)}{m.group(3)}" if m else None


def write_gallery(out, robots=None, resolution: int = 41, revolutions: int = 25, progress=None, *,
                  reading: str | None = None) -> list[Path]:
    """Regenerate the gallery into the folder ``out``; returns the files (PNG and SVG).

    Parameters
    ----------
    out : str or Path
    robots : sequence of str, optional
        Bundled names or robot files; the thesis' five by default.
    resolution, revolutions : int
        Points along each curve and base rotations of the 3-D views (as ``cbkit spaces``).
    progress : callable, optional
        Called with each robot's name when it is done.
    reading : {"unity", "moving"}, optional
        The reading of the thesis' rates (:data:`cbkit.sweep.READINGS`), for the
        velocity and acceleration spaces and the sweeps; "unity" by default.

    Raises
    ------
    InputError
        A robot with neither a ``[sweep]`` nor a ``[spaces]`` table (before anything
        is computed or written).
    """
    from .errors import InputError

    specs = list(robots or bundled_robots())
    loaded = [read_robot_file(spec) for spec in specs]  # every robot checked before any work
    for spec, robot in zip(specs, loaded):
        if robot.settings.spaces is None and robot.settings.sweep is None:
            raise InputError(f"{spec}: the robot file has neither a [sweep] nor a [spaces] table: no thesis figure to "
                             "compute (give one, or draw the robot with 'cbkit draw')")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for spec, robot in zip(specs, loaded):
        stem = Path(str(spec)).stem
        if robot.settings.spaces is not None:
            spaces = kinematic_spaces(robot, resolution=resolution, revolutions=revolutions, reading=reading)
            written += projection_figures(spaces, out, stem)
            written += view_figures(spaces, out, stem)
        if robot.settings.sweep is not None:
            sweeps = {f: dynamic_sweep(robot, formulation=f, reading=reading) for f in ("thesis", "exact")}
            written += sweep_figures(sweeps, out, stem, sweep_figure_numbers(robot, sweeps["thesis"]))
        written.append(save_drawing(robot, out / f"{stem}_pose.png"))
        if progress is not None:
            progress(robot.name)
    return written
