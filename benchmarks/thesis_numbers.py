"""Every number that docs/figures.md, docs/spaces.md and docs/thesis-notes.md state about
the thesis' figures, computed and printed: the docs take their numbers from this output.

    python benchmarks/thesis_numbers.py            # the sweeps, the spaces, the counts (~30 s)
    python benchmarks/thesis_numbers.py --volumes  # also the Monte Carlo workspace volumes (~2 min)

Each number is printed under its key, with both readings of the thesis' rates where the
rates matter ("unity": 1 on every joint, appendix C; "moving": only the moving joint,
section 3.3.3; see cbkit.sweep.READINGS). ``numbers()`` returns them as a dict for
tests/test_thesis_numbers.py, which checks them against independent computations and
that the docs print them.

Definitions used below:

* "smaller at joints 4-6" (fig. 3.4): the largest F_res of joints 4-6 over the sweep
  against the smallest F_res of joints 1-3 over the sweep.
* "linear" (figs. 3.6, 3.7): the largest distance of a quantity from its least-squares
  straight line in h3, in % of the quantity's range along the sweep; a quantity whose
  range is below 1e-9 of its magnitude (1e-9 N or N m at the least) is "constant".
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import cbkit  # noqa: E402
from cbkit.kinematics import forward_kinematics  # noqa: E402
from cbkit.spaces import kinematic_spaces  # noqa: E402
from cbkit.sweep import READINGS, dynamic_sweep  # noqa: E402

FORMULATIONS = ("thesis", "exact")


def _sweeps(name: str) -> dict:
    robot = cbkit.load_robot(name)
    return {(f, r): dynamic_sweep(robot, formulation=f, reading=r) for f in FORMULATIONS for r in READINGS}


def _res(x: np.ndarray) -> np.ndarray:
    return np.linalg.norm(x, axis=-1)


def linearity(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Largest distance of each column of ``y`` (shape (S, ...)) from its least-squares
    line in ``x``, in % of its range; NaN where the column is constant."""
    flat = y.reshape(len(x), -1)
    A = np.column_stack([x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(A, flat, rcond=None)
    dev = np.abs(flat - A @ coef).max(axis=0)
    span = np.ptp(flat, axis=0)
    constant = span <= 1e-9 * np.maximum(np.abs(flat).max(axis=0), 1.0)
    out = np.where(constant, np.nan, 100 * dev / np.where(constant, 1.0, span))
    return out.reshape(y.shape[1:])


def t3_numbers() -> dict:
    """Figures 3.4-3.5, Cincinnati T3: forces of joints 4-6 against 1-3; joint 3's moment."""
    out = {}
    for (f, r), s in _sweeps("cincinnati_t3").items():
        F, M = _res(s.dynamics.forces), _res(s.dynamics.moments)
        out[f"t3.{f}.{r}.Fres_max_4_6"] = float(F[:, 3:].max())
        out[f"t3.{f}.{r}.Fres_min_1_3"] = float(F[:, :3].min())
        out[f"t3.{f}.{r}.smaller_holds"] = bool(F[:, 3:].max() < F[:, :3].min())
        s3 = int(np.argmin(M[:, 2]))
        out[f"t3.{f}.{r}.Mres3_min"] = float(M[s3, 2])
        out[f"t3.{f}.{r}.Mres_4_6_there"] = float(M[s3, 3:].max())
        out[f"t3.{f}.{r}.Mres_1_2_largest"] = bool(np.all(M[:, :2].min(axis=1) >= M[:, 2:].max(axis=1)))
    return out


def bendix_numbers() -> dict:
    """Figures 3.6-3.7, Bendix AA/CNC: how linear the forces and moments are in h3, and
    how far eq. 3.9's sliding centre of mass moves the thesis formulation's moments."""
    out = {}
    robot = cbkit.load_robot("bendix_aa_cnc")
    for (f, r), s in _sweeps("bendix_aa_cnc").items():
        h = s.values
        for kind, data in (("F", s.dynamics.forces), ("M", s.dynamics.moments)):
            comps = np.concatenate([data, _res(data)[..., None]], axis=-1)  # (S, n, 4): x, y, z, res
            lin = linearity(h, comps)
            for part, rows in (("1_3", slice(0, 3)), ("4_6", slice(3, 6))):
                block = lin[rows]
                out[f"bendix.{f}.{r}.{kind}_{part}_constant"] = bool(np.isnan(block).all())
                for c, name in enumerate("xyzr"):
                    col = block[:, c]
                    out[f"bendix.{f}.{r}.{kind}{name}_{part}_max"] = float(np.nanmax(col)) if np.isfinite(col).any() else float("nan")
                    out[f"bendix.{f}.{r}.{kind}{name}_{part}_min"] = float(np.nanmin(col)) if np.isfinite(col).any() else float("nan")
        if f == "thesis":
            # eq. 3.9 against a centre of mass fixed in the sliding link 3: only link 3's
            # lever arm changes, so joints 1-3 move by (c_eq3.9 - c_fixed) x F_link3
            k = forward_kinematics(robot, s.q, s.qd, s.qdd)
            J, mu = k.positions, robot.links[2].mu
            shift = J[:, 2] + mu * (J[:, 3] - J[:, 2]) - k.com_positions[:, 2]
            load3 = s.dynamics.forces[:, 2] - s.dynamics.forces[:, 3]
            d = _res(np.cross(shift, load3)).max()
            largest = _res(s.dynamics.moments).max(axis=0)[:3]
            out[f"bendix.eq3_9.{r}.shift_Nm"] = float(d)
            out[f"bendix.eq3_9.{r}.shift_pct_min"] = float(100 * d / largest.max())
            out[f"bendix.eq3_9.{r}.shift_pct_max"] = float(100 * d / largest.min())
    return out


def unimate_numbers() -> dict:
    """Figures 3.8-3.9 and 2.20-2.25, Unimate 2000."""
    out = {}
    for (f, r), s in _sweeps("unimate_2000").items():
        M, F = _res(s.dynamics.moments), _res(s.dynamics.forces)
        out[f"unimate.{f}.{r}.M1_min"] = float(M[:, 0].min())
        out[f"unimate.{f}.{r}.M1_max"] = float(M[:, 0].max())
        out[f"unimate.{f}.{r}.M_2_5_span"] = float(np.ptp(M[:, 1:], axis=0).max())
        out[f"unimate.{f}.{r}.F_2_5_span"] = float(np.ptp(F[:, 1:], axis=0).max())
    spaces = kinematic_spaces(cbkit.load_robot("unimate_2000"), resolution=101, revolutions=2)
    z = np.concatenate([c.positions[:, 2] for c in spaces.curves])
    out["unimate.workspace.z_min"] = float(z.min())
    out["unimate.workspace.z_max"] = float(z.max())
    return out


def scara_numbers() -> dict:
    """Figure 3.10, IBM 7576: F_z of joint 1 against the weight it carries."""
    out = {}
    robot = cbkit.load_robot("ibm_7576_scara")
    weight = (sum(link.mass for link in robot.links) + robot.payload) * robot.gravity
    out["scara.weight_N"] = float(weight)
    for (f, r), s in _sweeps("ibm_7576_scara").items():
        Fz = s.dynamics.forces[:, 0, 2]
        out[f"scara.{f}.{r}.Fz1_max"] = float(np.abs(Fz).max())
        out[f"scara.{f}.{r}.Fz1_off_weight"] = float(np.abs(np.abs(Fz) - weight).max())
    return out


def rms_numbers() -> dict:
    """Figures 3.12-3.13 and table 2.6's curve 6, Space Shuttle RMS."""
    out = {}
    robot = cbkit.load_robot("space_shuttle_rms")
    for (f, r), s in _sweeps("space_shuttle_rms").items():
        out[f"rms.{f}.{r}.Fres_max"] = float(_res(s.dynamics.forces).max())
        out[f"rms.{f}.{r}.Mres_max"] = float(_res(s.dynamics.moments).max())
    out.update({f"rms.curve6.{k}": v for k, v in rms_curve_gaps(robot).items()})
    return out


def rms_curve_gaps(robot) -> dict:
    """The largest distance from an end of curves 1-6 to the nearest end of another, with
    curve 6 as stored (-120/0) and as printed (0/120) [m]."""
    def ends(rob):
        sp = kinematic_spaces(rob, resolution=2, revolutions=2)
        return [(c.positions[0], c.positions[-1]) for c in sp.curves[:6]]

    def worst(e):
        return max(min(np.linalg.norm(p - o) for j, pair in enumerate(e) if j != i for o in pair)
                   for i, pair in enumerate(e) for p in pair)

    spec = robot.settings.spaces
    curves = list(spec.curves)
    curves[5] = replace(curves[5], range=(0.0, math.radians(120.0)))
    printed = replace(robot, settings=replace(robot.settings, spaces=replace(spec, curves=tuple(curves))))
    return {"gap_stored_m": float(worst(ends(robot))), "gap_printed_m": float(worst(ends(printed)))}


def panel_numbers() -> dict:
    """How many panels the thesis prints among the figures cbkit computes, and the extra
    ones cbkit draws (from cbkit.gallery's list)."""
    from cbkit.gallery import CBKIT_ONLY_PANELS, thesis_panels

    return {"panels.thesis": len(thesis_panels()), "panels.cbkit_only": len(CBKIT_ONLY_PANELS)}


def volume_numbers(points: int = 4000) -> dict:
    """Monte Carlo workspace volumes (cbkit.workspace.workspace_volume), seed 0."""
    from cbkit.workspace import workspace_volume

    out = {}
    from cbkit.robotfile import bundled_robots

    for name in bundled_robots():
        v = workspace_volume(cbkit.load_robot(name), points, rng=0)
        out[f"volume.{name}.m3"] = v.volume
        out[f"volume.{name}.error_m3"] = v.error
        out[f"volume.{name}.miss_rate"] = v.miss_rate
    return out


def numbers(volumes: bool = False) -> dict:
    out = {}
    for part in (t3_numbers, bendix_numbers, unimate_numbers, scara_numbers, rms_numbers, panel_numbers):
        out.update(part())
    if volumes:
        out.update(volume_numbers())
    return out


#: how docs/figures.md (F), docs/thesis-notes.md (N) and docs/spaces.md (S) print each
#: number: tests/test_thesis_numbers.py checks that the docs hold every one of these texts
DOC = {
    "t3.thesis.unity.Fres_max_4_6": ("F", "{:.0f} N"), "t3.thesis.unity.Fres_min_1_3": ("F", "{:.0f} N"),
    "t3.exact.unity.Fres_max_4_6": ("F", "{:.0f} N"), "t3.exact.unity.Fres_min_1_3": ("F", "{:.0f} N"),
    "t3.thesis.moving.Fres_max_4_6": ("F", "{:.0f} N"), "t3.thesis.moving.Fres_min_1_3": ("F", "{:.0f} N"),
    "t3.exact.moving.Fres_max_4_6": ("F", "{:.0f} N"), "t3.exact.moving.Fres_min_1_3": ("F", "{:.0f} N"),
    "t3.thesis.unity.Mres3_min": ("F", "{:.1f} N m"), "t3.thesis.unity.Mres_4_6_there": ("F", "{:.1f} N m"),
    "t3.thesis.moving.Mres3_min": ("F", "{:.1f} N m"), "t3.thesis.moving.Mres_4_6_there": ("F", "{:.1f} N m"),
    "bendix.thesis.unity.Fr_1_3_min": ("F", "{:.2f}"), "bendix.thesis.unity.Fr_1_3_max": ("F", "{:.2f} %"),
    "bendix.thesis.unity.Mr_1_3_max": ("F", "{:.2f} %"), "bendix.thesis.unity.Mz_1_3_min": ("F", "{:.1f}"),
    "bendix.thesis.unity.Mz_1_3_max": ("F", "{:.1f} %"), "bendix.thesis.unity.My_1_3_max": ("F", "{:.2f} %"),
    "bendix.exact.unity.Fr_1_3_max": ("F", "{:.1f} %"), "bendix.exact.unity.My_1_3_max": ("F", "{:.1f} %"),
    "bendix.eq3_9.unity.shift_Nm": ("N", "{:.2f} N m"), "bendix.eq3_9.unity.shift_pct_min": ("N", "{:.1f}"),
    "bendix.eq3_9.unity.shift_pct_max": ("N", "{:.1f} %"),
    "unimate.thesis.unity.M1_min": ("F", "{:.0f}"), "unimate.thesis.unity.M1_max": ("F", "{:.0f} N m"),
    "unimate.exact.unity.M_2_5_span": ("F", "{:.0f} N m"), "unimate.exact.moving.M_2_5_span": ("F", "{:.0f} N m"),
    "unimate.workspace.z_min": ("F", "{:.2f}"), "unimate.workspace.z_max": ("F", "{:.2f} m"),
    "scara.thesis.unity.Fz1_max": ("F", "{:.1f} N"), "scara.weight_N": ("F", "{:.1f} N"),
    "scara.exact.unity.Fz1_off_weight": ("F", "{:.0f} N"),
    "rms.thesis.unity.Fres_max": ("F", "{:.1f} kN", 1e-3), "rms.exact.unity.Fres_max": ("F", "{:.1f} kN", 1e-3),
    "rms.thesis.unity.Mres_max": ("F", "{:.0f} kN m", 1e-3), "rms.exact.unity.Mres_max": ("F", "{:.0f} kN m", 1e-3),
    "rms.thesis.moving.Fres_max": ("F", "{:.1f} kN", 1e-3), "rms.exact.moving.Fres_max": ("F", "{:.1f} kN", 1e-3),
    "rms.thesis.moving.Mres_max": ("F", "{:.1f} kN m", 1e-3), "rms.exact.moving.Mres_max": ("F", "{:.0f} kN m", 1e-3),
    "rms.curve6.gap_stored_m": ("N", "{:.2f} m"), "rms.curve6.gap_printed_m": ("N", "{:.1f} m"),
    "panels.thesis": ("F", "{:d} panels"),
}
for _name in ("cincinnati_t3", "bendix_aa_cnc", "unimate_2000", "ibm_7576_scara", "space_shuttle_rms"):
    DOC[f"volume.{_name}"] = ("S", None)  # "V +/- E" ({:.4g} +/- {:.2g}), from the --volumes run
DOC_FILES = {"F": "docs/figures.md", "N": "docs/thesis-notes.md", "S": "docs/spaces.md"}


def doc_texts(values: dict) -> dict:
    """Each number of ``DOC`` as its doc prints it: ``{key: (doc file, text)}``."""
    out = {}
    for key, (doc, fmt, *scale) in DOC.items():
        if fmt is None:  # a volume: "V +/- E"
            if f"{key}.m3" in values:
                v, e = values[f"{key}.m3"], values[f"{key}.error_m3"]
                out[key] = (DOC_FILES[doc], f"{v:.4g} +/- {e:.2g}")
            continue
        if key not in values:
            continue
        v = values[key]
        v = v * scale[0] if scale else v
        out[key] = (DOC_FILES[doc], fmt.format(int(v) if fmt.startswith("{:d") else v))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--volumes", action="store_true", help="also the Monte Carlo workspace volumes (slow)")
    args = p.parse_args(argv)
    values = numbers(args.volumes)
    for key, value in values.items():
        print(f"{key:44s} {value:.6g}" if isinstance(value, float) else f"{key:44s} {value}")
    print("\nas the docs print them:")
    for key, (doc, text) in doc_texts(values).items():
        print(f"{key:44s} {text:16s} {doc}")
    if args.volumes:
        for name in sorted({k.split(".")[1] for k in values if k.startswith("volume.")}):
            print(f"{name:20s} {doc_texts(values)[f'volume.{name}'][1]} m^3 "
                  f"(IK misses {values[f'volume.{name}.miss_rate']:.1%})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
