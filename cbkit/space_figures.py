"""Figures of the kinematic spaces (thesis figures 2.5-2.38) and the sampled workspace."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure
import numpy as np  # noqa: E402
from matplotlib import cm, colors  # noqa: E402

from .files import write_text_atomic
from .figures import rates_caption
from .figures import save_figure as _save  # noqa: E402
from .spaces import KinematicSpaces, View  # noqa: E402
from .workspace import WorkspaceSample  # noqa: E402

__all__ = ["spaces_rates_caption", "projection_figures", "view_figures", "workspace_figures", "volume_convergence_figure", "workspace_viewer", "SPACE_UNITS"]

SPACE_UNITS = {"workspace": ("", "m"), "velocity": ("V", "m/s"), "acceleration": ("A", "m/s^2")}
_AXES = {"x": 0, "y": 1, "z": 2}


def _data(spaces_or_curve, space: str) -> np.ndarray:
    return {"workspace": spaces_or_curve.positions, "velocity": spaces_or_curve.velocities,
            "acceleration": spaces_or_curve.accelerations}[space]


def projection_figures(spaces: KinematicSpaces, out: Path, stem: str, formats=("png", "svg")) -> list[Path]:
    """2-D projections of the workspace, velocity and acceleration space, numbered curves."""
    written = []
    for space, (prefix, unit) in SPACE_UNITS.items():
        for plane in spaces.projections:
            a, b = _AXES[plane[0]], _AXES[plane[1]]
            fig = Figure(figsize=(6, 5.5), dpi=110)
            ax = fig.subplots()
            for c in spaces.curves:
                d = _data(c, space)
                line, = ax.plot(d[:, a], d[:, b], lw=1.4)
                mid = d[len(d) // 2]
                ax.annotate(str(c.number), (mid[a], mid[b]), color=line.get_color(), fontsize=9, fontweight="bold",
                            xytext=(3, 3), textcoords="offset points")
            label = lambda axis: f"{prefix}{axis} [{unit}]" if prefix else f"{axis} [{unit}]"  # noqa: E731
            rates = "" if space == "workspace" else f"\n{spaces_rates_caption(spaces)}"
            ax.set_xlabel(label(plane[0].upper()) + rates, fontsize=10 if not rates else 8)
            ax.set_ylabel(label(plane[1].upper()))
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, alpha=0.3)
            name = {"workspace": "workspace", "velocity": "velocity space", "acceleration": "acceleration space"}[space]
            number = spaces.figures.get(space, "")
            panel = "abc"[spaces.projections.index(plane)]
            ax.set_title((f"Fig. {number}{panel}: " if number else "") + f"{spaces.robot.name}: {plane.upper()} {name} projection",
                         fontsize=10)
            fig.tight_layout()
            tag = f"_fig{number.replace('.', '_')}{panel}" if number else ""
            written += _save(fig, out, f"{stem}{tag}_{space}_{plane}", formats)
    return written


def spaces_rates_caption(spaces: KinematicSpaces) -> str:
    """The rates of a velocity or acceleration space, as its caption states them."""
    qd = spaces.rates[0] if spaces.rates is not None else np.ones(spaces.robot.dof)
    qdd = spaces.accelerations_used[0] if spaces.accelerations_used is not None else np.ones(spaces.robot.dof)
    return rates_caption(qd, qdd, spaces.reading, "each curve's variable")


def _angles(viewpoint) -> tuple[float, float]:
    x, y, z = viewpoint
    return float(np.degrees(np.arctan2(z, np.hypot(x, y)))), float(np.degrees(np.arctan2(y, x)))


def _shade_values(spaces: KinematicSpaces, shade: str, mask) -> tuple[np.ndarray, str]:
    if shade in ("velocity", "acceleration"):
        data = spaces.revolved_velocities if shade == "velocity" else spaces.revolved_accelerations
        return np.linalg.norm(data[:, mask], axis=-1), f"|{'V' if shade == 'velocity' else 'A'}| [{'m/s' if shade == 'velocity' else 'm/s^2'}]"
    data = spaces.revolved_velocities if shade[0] == "v" else spaces.revolved_accelerations
    unit = "m/s" if shade[0] == "v" else "m/s^2"
    return data[:, mask][..., _AXES[shade[1]]], f"{shade[0].upper()}{shade[1]} [{unit}]"


def view_figures(spaces: KinematicSpaces, out: Path, stem: str, formats=("png",), views: tuple[View, ...] | None = None) -> list[Path]:
    """The thesis' 3-D sectional views: surfaces swept by each curve revolving about the
    base axis, from the thesis' viewpoints, optionally shaded with a colour scale."""
    written = []
    for view in views if views is not None else spaces.views:
        mask = (spaces.angles >= view.section[0] - 1e-12) & (spaces.angles <= view.section[1] + 1e-12)
        if mask.sum() < 2:
            mask = np.ones_like(spaces.angles, dtype=bool)
        coords = {"workspace": spaces.revolved_positions, "velocity": spaces.revolved_velocities,
                  "acceleration": spaces.revolved_accelerations}[view.space][:, mask]
        fig = Figure(figsize=(7, 6), dpi=110)
        ax = fig.add_subplot(projection="3d")
        scalar = label = None
        if view.shade:
            scalar, label = _shade_values(spaces, view.shade, mask)
            norm = colors.Normalize(scalar.min(), scalar.max())
        for c in range(coords.shape[0]):
            X, Y, Z = coords[c, ..., 0], coords[c, ..., 1], coords[c, ..., 2]
            if scalar is None:
                ax.plot_surface(X, Y, Z, color=cm.tab10(c % 10), alpha=0.55, linewidth=0.2, edgecolor="k", shade=True)
            else:
                ax.plot_surface(X, Y, Z, facecolors=cm.viridis(norm(scalar[c])), linewidth=0, shade=False)
        if scalar is not None:
            fig.colorbar(cm.ScalarMappable(norm=norm, cmap="viridis"), ax=ax, shrink=0.6, label=label)
        elev, azim = _angles(view.viewpoint)
        ax.view_init(elev=elev, azim=azim)
        prefix, unit = SPACE_UNITS[view.space]
        for setter, axis in ((ax.set_xlabel, "X"), (ax.set_ylabel, "Y"), (ax.set_zlabel, "Z")):
            setter(f"{prefix}{axis} [{unit}]")
        sec = np.degrees(view.section)
        what = {"workspace": "workspace", "velocity": "velocity space", "acceleration": "acceleration space"}[view.space]
        shade = f", shaded by {label}" if label else ""
        rates = "" if view.space == "workspace" and not view.shade else f"\n{spaces_rates_caption(spaces)}"
        ax.set_title(f"{spaces.robot.name} {what} (fig. {view.figure}){shade}\nviewpoint {view.viewpoint}, "
                     f"section {sec[0]:.0f}-{sec[1]:.0f} deg{rates}", fontsize=9)
        fig.tight_layout()
        tag = f"_{view.shade}" if view.shade else ""
        written += _save(fig, out, f"{stem}_fig{view.figure.replace('.', '_')}_{view.space}{tag}", formats)
    return written


def workspace_figures(sample: WorkspaceSample, robot_name: str, out: Path, stem: str, formats=("png",)) -> list[Path]:
    """The sampled point cloud and the convergence of the volume estimate."""
    written = []
    pts = sample.points[:: max(1, len(sample.points) // 30000)]
    fig = Figure(figsize=(7, 6), dpi=110)
    ax = fig.add_subplot(projection="3d")
    ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=0.3, c=np.linalg.norm(pts, axis=1), cmap="viridis", alpha=0.5)
    ax.set_xlabel("X [m]"), ax.set_ylabel("Y [m]"), ax.set_zlabel("Z [m]")
    vol = (f"volume {sample.estimate.volume:.4g} +/- {sample.estimate.error:.2g} m^3" if sample.estimate is not None
           else f"voxel volume {sample.volume:.4g} m^3")
    ax.set_title(f"{robot_name}: {sample.samples:,} uniform joint samples ({len(pts):,} drawn)\n"
                 f"{vol}, hull {sample.hull_volume:.4g} m^3, reach {sample.reach:.4g} m", fontsize=9)
    fig.tight_layout()
    written += _save(fig, out, f"{stem}_workspace_cloud", formats)
    written += _save(volume_convergence_figure(sample, robot_name), out, f"{stem}_volume_convergence", formats)
    return written


def volume_convergence_figure(sample: WorkspaceSample, robot_name: str) -> Figure:
    """The volume estimates against their sample counts: the voxel count of the joint
    samples (which does not converge) and, when estimated, the Monte Carlo volume with
    its two-sigma band (which does); the convex hull as the upper bound."""
    fig = Figure(figsize=(8, 4.4), dpi=110, layout="constrained")
    ax = fig.subplots()
    n, v = zip(*sample.convergence)
    ax.semilogx(n, v, "o-", color="C0", label=f"voxel count (voxel {sample.voxel:.3g} m), by joint samples")
    ax.axhline(sample.hull_volume, color="k", ls="--", label="convex hull (upper bound)")
    est = sample.estimate
    if est is not None:
        m, mv, me = (np.array(x) for x in zip(*est.convergence))
        ax.errorbar(m, mv, yerr=2 * me, fmt="s-", color="C3", capsize=3,
                    label=f"Monte Carlo + IK, by box points (2 sigma; IK misses {est.miss_rate:.1%})")
        ax.axhspan(est.volume - 2 * est.error, est.volume + 2 * est.error, color="C3", alpha=0.12)
    ax.set_xlabel("samples (voxel count) or points (Monte Carlo)")
    ax.set_ylabel("volume [m^3]")
    ax.set_title(f"{robot_name}: workspace volume estimates", fontsize=10)
    ax.grid(True, alpha=0.3)
    fig.legend(loc="outside lower center", fontsize=8, ncol=1)
    return fig


_VIEWER = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>%(title)s</title>
<style>body{margin:0;font-family:sans-serif;background:#111;color:#ddd}#info{position:absolute;left:10px;top:8px;font-size:13px}
canvas{display:block}</style></head>
<body><div id="info">%(title)s<br>drag to turn, wheel to zoom</div><canvas id="c"></canvas>
<script>
const P = %(points)s;  // [x, y, z, ...] in metres
const cv = document.getElementById('c'), g = cv.getContext('2d');
let az = %(azim)f, el = %(elev)f, zoom = 1.0, drag = null;
let cx = 0, cy = 0, cz = 0, r = 0;
for (let i = 0; i < P.length; i += 3) { cx += P[i]; cy += P[i + 1]; cz += P[i + 2]; }
const n = P.length / 3; cx /= n; cy /= n; cz /= n;
for (let i = 0; i < P.length; i += 3) r = Math.max(r, Math.hypot(P[i] - cx, P[i + 1] - cy, P[i + 2] - cz));
function draw() {
  cv.width = innerWidth; cv.height = innerHeight;
  g.fillStyle = '#111'; g.fillRect(0, 0, cv.width, cv.height);
  const s = zoom * 0.45 * Math.min(cv.width, cv.height) / r, ca = Math.cos(az), sa = Math.sin(az), ce = Math.cos(el), se = Math.sin(el);
  const pts = [];
  for (let i = 0; i < P.length; i += 3) {
    const x = P[i] - cx, y = P[i + 1] - cy, z = P[i + 2] - cz;
    const u = -sa * x + ca * y, d = ca * x + sa * y, v = ce * z - se * d, depth = ce * d + se * z;
    pts.push([cv.width / 2 + s * u, cv.height / 2 - s * v, depth, P[i + 2]]);
  }
  pts.sort((a, b) => a[2] - b[2]);
  const zmin = %(zmin)f, zmax = %(zmax)f;
  for (const p of pts) {
    const t = (p[3] - zmin) / Math.max(zmax - zmin, 1e-9);
    g.fillStyle = `hsl(${240 - 240 * t}, 80%%, ${35 + 30 * (p[2] / r + 1) / 2}%%)`;
    g.fillRect(p[0], p[1], 1.6, 1.6);
  }
}
cv.onmousedown = e => drag = [e.clientX, e.clientY];
onmouseup = () => drag = null;
onmousemove = e => { if (!drag) return; az -= (e.clientX - drag[0]) * 0.01; el += (e.clientY - drag[1]) * 0.01;
  el = Math.max(-1.5, Math.min(1.5, el)); drag = [e.clientX, e.clientY]; draw(); };
cv.onwheel = e => { zoom *= e.deltaY < 0 ? 1.1 : 1 / 1.1; draw(); e.preventDefault(); };
onresize = draw; draw();
</script></body></html>
"""


def workspace_viewer(sample: WorkspaceSample, robot_name: str, out: Path, stem: str, points: int = 20_000) -> Path:
    """A self-contained interactive 3-D view (HTML, no external files) of the sampled
    point cloud, coloured by height; drag to turn, wheel to zoom."""
    pts = sample.points[:: max(1, len(sample.points) // points)]
    flat = ",".join(f"{v:.4g}" for v in pts.ravel())
    html = _VIEWER % {
        "title": f"{robot_name}: {len(pts):,} of {sample.samples:,} sampled end-effector points",
        "points": f"[{flat}]", "azim": -0.6, "elev": 0.35,
        "zmin": float(pts[:, 2].min()), "zmax": float(pts[:, 2].max()),
    }
    path = Path(out) / f"{stem}_workspace.html"
    write_text_atomic(path, html)
    return path
