"""Figures drawn with matplotlib's object API (``Figure``, never pyplot): importing cbkit
leaves the user's backend alone, and no display is needed."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure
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
        path = Path(out) / f"{stem}.{fmt}"
        fig.savefig(path)
        paths.append(path)
    return paths


def sweep_figures(sweep, out_dir: str | Path, stem: str, formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """The figure set of thesis figures 3.4-3.13 for a sweep: joint force x, y, z and
    resultant, moment x, y, z and resultant against the moving variable, one curve a
    joint. Returns the files written."""
    out_dir = Path(out_dir)
    x = np.rad2deg(sweep.values) if sweep.is_angle else sweep.values
    xlabel = f"{sweep.variable} [{'deg' if sweep.is_angle else 'm'}]"
    d = sweep.dynamics
    written = []
    for kind, comp, ylabel in _QUANTITIES:
        data = d.forces if kind == "force" else d.moments
        y = np.linalg.norm(data, axis=-1) if comp == "res" else data[..., "xyz".index(comp)]
        fig = Figure(figsize=(7, 4.5), dpi=110)
        ax = fig.subplots()
        for i in range(sweep.robot.n):
            ax.plot(x, y[:, i], label=f"joint {i + 1}")
        name = "resultant" if comp == "res" else f"{comp}-component"
        ax.set_title(f"{sweep.robot.name}: joint {kind} {name} vs {sweep.variable}")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
        fig.tight_layout()
        written += save_figure(fig, out_dir, f"{stem}_{kind}_{comp}", formats)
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
