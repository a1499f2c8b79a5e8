"""Figures drawn with matplotlib's object API (``Figure``, never pyplot): importing cbkit
leaves the user's backend alone, and no display is needed."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from .files import save_figure_atomic
import numpy as np  # noqa: E402

__all__ = ["sweep_figures", "save_figure", "simulation_figures"]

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


def _rate_caption(sweep) -> str:
    """How the sweep moves: '1 rad/s and 1 rad/s^2 at every joint (m/s for h)', or the values."""
    qd, qdd = sweep.qd[0], sweep.qdd[0]
    if np.all(qd == 1.0) and np.all(qdd == 1.0):
        return "every rate 1 rad/s (m/s) and acceleration 1 rad/s^2 (m/s^2), the thesis' 'unity'"
    return f"rates {np.round(qd, 4).tolist()}, accelerations {np.round(qdd, 4).tolist()} (rad or m)"


def sweep_figures(sweeps: dict, out_dir: str | Path, stem: str, figures: tuple[str, str] = ("", ""),
                  formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """The figure set of thesis figures 3.4-3.13 for a sweep: joint force x, y, z and
    resultant (panels a-d of the force figure), moment x, y, z and resultant (of the moment
    figure) against the moving variable, one colour a joint.

    Parameters
    ----------
    sweeps : dict of str to Sweep
        By formulation: ``"thesis"`` is drawn solid, ``"exact"`` dashed (either alone, or
        both: the thesis computed its figures with its own formulation).
    figures : (str, str)
        The thesis' force and moment figure numbers (``("3.4", "3.5")``): file names
        ``fig3_4a_force_x`` ... and titles carry them; without, ``<stem>_force_x`` ...
    """
    out_dir = Path(out_dir)
    first = next(iter(sweeps.values()))
    x = np.rad2deg(first.values) if first.is_angle else first.values
    xlabel = f"{first.variable} [{'deg' if first.is_angle else 'm'}]"
    style = {"thesis": "-", "exact": "--"}
    written = []
    for kind, comp, ylabel in _QUANTITIES:
        panel = "abcd"["xyzr".index(comp[0])]
        number = figures[0] if kind == "force" else figures[1]
        fig = Figure(figsize=(7.5, 4.8), dpi=110)
        ax = fig.subplots()
        colors = [f"C{i % 10}" for i in range(first.robot.n)]
        for formulation, sweep in sweeps.items():
            data = sweep.dynamics.forces if kind == "force" else sweep.dynamics.moments
            y = np.linalg.norm(data, axis=-1) if comp == "res" else data[..., "xyz".index(comp)]
            for i in range(sweep.robot.n):
                ax.plot(x, y[:, i], style.get(formulation, "-"), color=colors[i], lw=1.3,
                        label=f"joint {i + 1}" if formulation == next(iter(sweeps)) else None)
        for formulation in sweeps:
            ax.plot([], [], style.get(formulation, "-"), color="k", label=f"{formulation} formulation")
        name = "resultant" if comp == "res" else f"{comp}-component"
        prefix = f"Fig. {number}{panel}: " if number else ""
        ax.set_title(f"{prefix}{first.robot.name}, joint {kind} {name} vs {first.variable}", fontsize=10)
        ax.set_xlabel(f"{xlabel}; {_rate_caption(first)}", fontsize=8)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        file_stem = f"fig{number.replace('.', '_')}{panel}_{kind}_{comp}" if number else f"{stem}_{kind}_{comp}"
        written += save_figure(fig, out_dir, file_stem, formats)
    return written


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
