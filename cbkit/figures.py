"""Figures drawn with matplotlib's object API (``Figure``, never pyplot): importing cbkit
leaves the user's backend alone, and no display is needed."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .files import save_figure_atomic
import numpy as np  # noqa: E402

__all__ = ["sweep_figures", "save_figure", "simulation_figures", "rates_caption", "SEPARATE_PANELS_RATIO", "sweep_figure"]

_QUANTITIES = [
    ("force", "x", "F_x [N]"), ("force", "y", "F_y [N]"), ("force", "z", "F_z [N]"), ("force", "res", "F_res [N]"),
    ("moment", "x", "M_x [N m]"), ("moment", "y", "M_y [N m]"), ("moment", "z", "M_z [N m]"), ("moment", "res", "M_res [N m]"),
]


def save_figure(fig, out: Path, stem: str, formats: tuple[str, ...]) -> list[Path]:
    """Save ``fig`` as ``out/stem.<fmt>`` for every format, close it, return the paths."""
    paths = []
    for fmt in formats:
        paths.append(save_figure_atomic(fig, Path(out) / f"{stem}.{fmt}"))
    return paths


def rates_caption(qd, qdd, reading: str, moving: str | None = None) -> str:
    """The rates of a sweep or a curve set, as every caption states them: the reading
    ("unity", "moving"; see :data:`cbkit.sweep.READINGS`) or the values given (rad or m)."""
    from .sweep import READINGS

    if reading == "moving" and moving:
        return f"rates: only {moving} moves (1 /s, 1 /s^2; section 3.3.3's reading)"
    if reading in READINGS:
        return f"rates: {READINGS[reading]}"
    return f"rates {np.round(qd, 4).tolist()}, accelerations {np.round(qdd, 4).tolist()} (rad or m)"


def _rate_caption(sweep) -> str:
    return rates_caption(sweep.qd[0], sweep.qdd[0], getattr(sweep, "reading", "given"), sweep.variable)


#: the formulations are drawn in panels of their own when their largest values differ
#: by more than this factor (the RMS: the exact loads about five times the thesis')
SEPARATE_PANELS_RATIO = 2.0


def _component(sweep, kind: str, comp: str) -> np.ndarray:
    data = sweep.dynamics.forces if kind == "force" else sweep.dynamics.moments
    return np.linalg.norm(data, axis=-1) if comp == "res" else data[..., "xyz".index(comp)]


def sweep_figures(sweeps: dict, out_dir: str | Path, stem: str, figures: tuple[str, str] = ("", ""),
                  formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """The figure set of thesis figures 3.4-3.13 for a sweep: joint force x, y, z and
    resultant (panels a-d of the force figure), moment x, y, z and resultant (of the moment
    figure) against the moving variable, one colour a joint; the legend outside the axes.

    Parameters
    ----------
    sweeps : dict of str to Sweep
        By formulation: ``"thesis"`` is drawn solid, ``"exact"`` dashed (either alone, or
        both: the thesis computed its figures with its own formulation). Both share one
        axis unless their largest values differ by more than ``SEPARATE_PANELS_RATIO``:
        then each has its own panel (thesis above, exact below) and its own scale.
    figures : (str, str)
        The thesis' force and moment figure numbers (``("3.4", "3.5")``): file names
        ``fig3_4a_force_x`` ... and titles carry them; without, ``<stem>_force_x`` ...
        Give them only for the thesis' sweep (:func:`cbkit.sweep.sweep_figure_numbers`).
    """
    out_dir = Path(out_dir)
    written = []
    for kind, comp, _ in _QUANTITIES:
        panel = "abcd"["xyzr".index(comp[0])]
        number = figures[0] if kind == "force" else figures[1]
        fig = sweep_figure(sweeps, kind, comp, number)
        file_stem = f"fig{number.replace('.', '_')}{panel}_{kind}_{comp}" if number else f"{stem}_{kind}_{comp}"
        written += save_figure(fig, out_dir, file_stem, formats)
    return written


def sweep_figure(sweeps: dict, kind: str, comp: str, number: str = "") -> Figure:
    """One panel of :func:`sweep_figures`: ``kind`` "force" or "moment", ``comp`` "x",
    "y", "z" or "res"; ``number`` the thesis figure ("3.4") or empty."""
    first = next(iter(sweeps.values()))
    x = np.rad2deg(first.values) if first.is_angle else first.values
    xlabel = f"{first.variable} [{'deg' if first.is_angle else 'm'}]"
    style = {"thesis": "-", "exact": "--"}
    colors = [f"C{i % 10}" for i in range(first.robot.n)]
    ylabel = next(label for k, c, label in _QUANTITIES if (k, c) == (kind, comp))
    panel = "abcd"["xyzr".index(comp[0])]
    data = {f: _component(s, kind, comp) for f, s in sweeps.items()}
    peaks = [float(np.abs(y).max()) for y in data.values()]
    separate = len(data) > 1 and max(peaks) > SEPARATE_PANELS_RATIO * max(min(peaks), 1e-300)
    fig = Figure(figsize=(8.5, 6.4 if separate else 4.8), dpi=110, layout="constrained")
    axes = list(np.atleast_1d(fig.subplots(len(data), 1, sharex=True))) if separate else [fig.subplots()]
    for j, (formulation, y) in enumerate(data.items()):
        ax = axes[j] if separate else axes[0]
        for i in range(first.robot.n):
            ax.plot(x, y[:, i], style.get(formulation, "-"), color=colors[i], lw=1.3)
        if separate:
            ax.set_title(f"{formulation} formulation", fontsize=9, loc="left")
    for ax in axes:
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel(f"{xlabel}; {_rate_caption(first)}", fontsize=8)
    handles = [Line2D([], [], ls="-", color=colors[i]) for i in range(first.robot.n)]
    labels = [f"joint {i + 1}" for i in range(first.robot.n)]
    for formulation in data:
        handles.append(Line2D([], [], ls=style.get(formulation, "-"), color="k"))
        labels.append(f"{formulation} formulation")
    fig.legend(handles, labels, loc="outside right upper", fontsize=8)
    name = "resultant" if comp == "res" else f"{comp}-component"
    prefix = f"Fig. {number}{panel}: " if number else ""
    fig.suptitle(f"{prefix}{first.robot.name}, joint {kind} {name} vs {first.variable}", fontsize=10)
    return fig


def simulation_figures(sim, robot, out_dir: str | Path, stem: str, formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """Joint values against time (degrees for angles, metres for h) and the kinetic,
    potential and total energy with the total's drift, for one simulated motion
    (``sim.q`` of shape (T, dof)). Returns the files written."""
    out_dir = Path(out_dir)
    written = []
    fig = Figure(figsize=(7, 4.5), dpi=110)
    ax = fig.subplots()
    for j, (name, angle) in enumerate(zip(robot.variable_names, robot.is_revolute_variable)):
        ax.plot(sim.t, np.rad2deg(sim.q[:, j]) if angle else sim.q[:, j], label=f"{name} [{'deg' if angle else 'm'}]")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint value [deg or m]")
    ax.set_title(f"{robot.name}: joint values")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    written += save_figure(fig, out_dir, f"{stem}_q", formats)

    fig = Figure(figsize=(7, 6), dpi=110)
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(sim.t, sim.kinetic, label="kinetic")
    top.plot(sim.t, sim.potential, label="potential")
    top.plot(sim.t, sim.energy, "k", lw=1.5, label="total")
    top.set_ylabel("energy [J]")
    top.set_title(f"{robot.name}: energy")
    top.grid(True, alpha=0.3)
    top.legend(fontsize=8)
    bottom.plot(sim.t, sim.energy - sim.energy[0], "k")
    bottom.set_xlabel("t [s]")
    bottom.set_ylabel("E(t) - E(0) [J]")
    bottom.grid(True, alpha=0.3)
    fig.tight_layout()
    written += save_figure(fig, out_dir, f"{stem}_energy", formats)
    return written
