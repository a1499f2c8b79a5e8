"""cbkit against Pinocchio, measured side by side in one run: the speed targets.

For the five thesis robots and random chains of 2, 6, 12, 24 and 48 joints (R and P,
seeded), each on the URDF cbkit exports, loaded by Pinocchio:

* one state: ``cbkit.inverse_dynamics`` (tau and the joint wrenches) and ``cbkit.rnea``
  (tau only) against ``pinocchio.rnea``; targets <= 3x and <= 2x;
* a batch of N states (N = 10^5 unless memory says less; the row says N): exact inverse
  dynamics, forward kinematics with velocities and accelerations, the mass matrix and
  forward dynamics, against a Python loop over ``pinocchio.rnea``,
  ``forwardKinematics`` + ``updateFramePlacements``, ``crba`` and ``aba``; target <=
  0.25x per state.

Times are per state, the best of ``--repeats`` runs (the least disturbed by the other
work of a shared machine); the spread (worst / best) is printed too. ``--plot PATH``
draws per-state time against the number of joints. Speed targets live here, never in
the tests. Run: ``python benchmarks/bench.py [--quick] [--plot docs/scaling.png]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import pinocchio as pin

import cbkit
from cbkit.validation.pinocchio_ref import PinocchioReference

THESIS = ("cincinnati_t3", "bendix_aa_cnc", "unimate_2000", "ibm_7576_scara", "space_shuttle_rms")
CHAIN_JOINTS = (2, 6, 12, 24, 48)
#: bytes the largest batch output may take; larger robots get fewer states
OUTPUT_BUDGET = 1.5 * 2**30


def timed(fn, repeats: int) -> tuple[float, float]:
    """Best and worst wall time of ``repeats`` runs, after one warm-up (which compiles)."""
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times), max(times)


def robots() -> dict[str, cbkit.Robot]:
    out = {name: cbkit.load_robot(name) for name in THESIS}
    for n in CHAIN_JOINTS:
        out[f"random chain, {n} joints"] = cbkit.random_robot(1000 + n, n=n, types="RP")
    return out


def states(robot, n, seed=0):
    rng = np.random.default_rng(seed)
    lim = robot.limits
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, robot.dof))
    return q, rng.uniform(-1, 1, q.shape), rng.uniform(-1, 1, q.shape)


def loop(fn, *arrays):
    """A Python loop over a Pinocchio function, one state a call."""
    def run():
        for row in zip(*arrays):
            fn(*row)
    return run


def calls(fn, reps):
    def run():
        for _ in range(reps):
            fn()
    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="N = 10^4 and 2 repeats (a smoke run)")
    ap.add_argument("--plot", help="write the scaling plot (per-state time against joints) here")
    ap.add_argument("--others-only", action="store_true", help="only the T3's other rows (numpy paths, workspace, memory)")
    args = ap.parse_args()
    if args.others_only:
        others(2 if args.quick else args.repeats)
        return
    N_max = 10_000 if args.quick else 100_000
    R = 2 if args.quick else args.repeats
    rows, scaling = [], []
    warm = cbkit.load_robot("cincinnati_t3")  # the allocator, the threads and the caches, before any number
    for _ in range(3):
        wq = states(warm, N_max)
        cbkit.inverse_dynamics(warm, *wq)
        cbkit.forward_kinematics(warm, *wq)
        cbkit.forward_dynamics(warm, *wq)

    def row(op, name, n, ours, theirs, target):
        ratio = ours[0] / theirs[0]
        rows.append((op, name, n, ours[0] * 1e6, theirs[0] * 1e6, ratio, f"<= {target:g}x",
                     "met" if ratio <= target else "MISSED", ours[1] / ours[0]))
        return ratio

    for name, robot in robots().items():
        ref = PinocchioReference(robot)
        model, data, to_pin = ref.model, ref.model.createData(), ref.to_pin
        # one state
        q, qd, qdd = (a[0].copy() for a in states(robot, 1, 1))
        Q1, V1, A1 = to_pin(q), to_pin(qd), to_pin(qdd)
        reps = 20_000 if not args.quick else 2_000
        t_pin1 = [t / reps for t in timed(calls(lambda: pin.rnea(model, data, Q1, V1, A1), reps), R)]
        t_id1 = [t / reps for t in timed(calls(lambda: cbkit.inverse_dynamics(robot, q, qd, qdd), reps), R)]
        t_tau1 = [t / reps for t in timed(calls(lambda: cbkit.rnea(robot, q, qd, qdd), reps), R)]
        row("one state: inverse dynamics (tau, wrenches) / pin.rnea", name, 1, t_id1, t_pin1, 3)
        row("one state: rnea (tau only) / pin.rnea", name, 1, t_tau1, t_pin1, 2)
        # batches
        per_state = 8 * max(robot.dof ** 2, (robot.n + 1) * 16 + robot.n * 27)
        N = int(min(N_max, OUTPUT_BUDGET // per_state))
        q, qd, qdd = states(robot, N)
        Q, V, A = to_pin(q), to_pin(qd), to_pin(qdd)
        T = np.ascontiguousarray(cbkit.rnea(robot, q, qd, qdd))  # torques that give qdd, for forward dynamics
        Tp = to_pin(T)
        t_p = [t / N for t in timed(loop(lambda a, b, c: pin.rnea(model, data, a, b, c), Q, V, A), R)]
        t_c = [t / N for t in timed(lambda: cbkit.inverse_dynamics(robot, q, qd, qdd), R)]
        t_t = [t / N for t in timed(lambda: cbkit.rnea(robot, q, qd, qdd), R)]
        row("batch: inverse dynamics (tau, wrenches) / pin.rnea loop", name, N, t_c, t_p, 0.25)
        row("batch: rnea (tau only) / pin.rnea loop", name, N, t_t, t_p, 0.25)

        def pin_fk(a, b, c):
            pin.forwardKinematics(model, data, a, b, c)
            pin.updateFramePlacements(model, data)

        t_pf = [t / N for t in timed(loop(pin_fk, Q, V, A), R)]
        t_cf = [t / N for t in timed(lambda: cbkit.forward_kinematics(robot, q, qd, qdd), R)]
        t_cf0 = [t / N for t in timed(lambda: cbkit.forward_kinematics(robot, q, qd, qdd, links=False), R)]
        row("batch: forward kinematics, frames and links / FK + frames loop", name, N, t_cf, t_pf, 0.25)
        row("batch: forward kinematics, frames only (links=False) / same", name, N, t_cf0, t_pf, 0.25)
        t_pm = [t / N for t in timed(loop(lambda a: pin.crba(model, data, a), Q), R)]
        t_cm = [t / N for t in timed(lambda: cbkit.mass_matrix(robot, q), R)]
        row("batch: mass matrix / pin.crba loop", name, N, t_cm, t_pm, 0.25)
        try:
            pin.aba(model, data, Q[0], V[0], Tp[0])
            t_pa = [t / N for t in timed(loop(lambda a, b, c: pin.aba(model, data, a, b, c), Q, V, Tp), R)]
        except Exception as exc:  # noqa: BLE001  (Pinocchio's aba refuses mimic joints: the S joint)
            print(f"{name}: pin.aba: {type(exc).__name__}: {str(exc)[:80]}; compared with crba + rnea + solve instead")

            def crba_solve(a, b, c):
                M = pin.crba(model, data, a)
                np.linalg.solve(np.triu(M) + np.triu(M, 1).T, c - pin.rnea(model, data, a, b, 0 * b))

            t_pa = [t / N for t in timed(loop(crba_solve, Q, V, Tp), R)]
        t_ca = [t / N for t in timed(lambda: cbkit.forward_dynamics(robot, q, qd, T), R)]
        row("batch: forward dynamics / pin.aba loop", name, N, t_ca, t_pa, 0.25)
        scaling.append((name, robot.n, t_c[0], t_t[0], t_p[0], t_cm[0], t_pm[0], t_ca[0], t_pa[0], t_id1[0], t_pin1[0]))

    head = ("operation", "robot", "N", "cbkit [us]", "Pinocchio [us]", "ratio", "target", "", "spread")
    fmt = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)  # noqa: E731
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for r in rows:
        print("| " + " | ".join(fmt(v) for v in r) + " |")
    met = sum(r[7] == "met" for r in rows)
    print(f"\n{met} of {len(rows)} targets met\n")
    print(summary(rows))
    import numba

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}; python "
          f"{platform.python_version()}; cbkit {cbkit.__version__}, numpy {np.__version__}, numba {numba.__version__}, "
          f"pinocchio {pin.__version__}; numba threads {numba.get_num_threads()}; best of {R} runs, spread = worst/best")
    if args.plot:
        plot(scaling, args.plot)
    others(R)


def others(R: int) -> None:
    """The T3's numpy reference paths, the workspace sampler and the memory of 10^6
    states of inverse dynamics in chunks (targets of earlier issues: positions of 10^6
    states <= 1 s, peak memory < 2 GiB)."""
    import tracemalloc

    from cbkit.workspace import end_effector_positions, sample_workspace

    robot = cbkit.load_robot("cincinnati_t3")
    q, qd, qdd = states(robot, 10_000)
    print("\n| the T3, other rows | N | time | target |\n|---|---|---|---|")
    for label, fn in (("inverse dynamics, numpy reference", lambda: cbkit.inverse_dynamics(robot, q, qd, qdd, backend="numpy")),
                      ("forward kinematics, numpy reference", lambda: cbkit.forward_kinematics(robot, q, qd, qdd, backend="numpy")),
                      ("matrix method [A]x=[b] (numpy LU)", lambda: cbkit.inverse_dynamics(robot, q, qd, qdd, method="matrix")),
                      ("mass matrix, numpy reference", lambda: cbkit.mass_matrix(robot, q, backend="numpy"))):
        print(f"| {label} | 10^4 | {timed(fn, R)[0] / len(q) * 1e6:.3g} us a state | reported |")
    big = states(robot, 1_000_000, 3)[0]
    t = timed(lambda: end_effector_positions(robot, big), R)[0]
    print(f"| workspace positions | 10^6 | {t:.3g} s in all | <= 1 s: {'met' if t <= 1 else 'MISSED'} |")
    t = timed(lambda: sample_workspace(robot, 1_000_000, rng=0), 1)[0]
    print(f"| sample_workspace (voxels, hull, reach) | 10^6 | {t:.3g} s in all | reported |")
    tracemalloc.start()
    start = time.perf_counter()
    for k in range(10):
        cbkit.inverse_dynamics(robot, *states(robot, 100_000, k))
    t = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    print(f"| inverse dynamics in chunks of 10^5 | 10^6 | {t / 1e6 * 1e6:.3g} us a state, peak {peak:.0f} MiB traced | "
          f"< 2048 MiB: {'met' if peak < 2048 else 'MISSED'} |")


#: the compact table's columns: operation prefix -> heading
_COLUMNS = {
    "one state: inverse dynamics": "1 state ID (<= 3x)",
    "one state: rnea": "1 state tau (<= 2x)",
    "batch: inverse dynamics": "batch ID",
    "batch: rnea": "batch tau",
    "batch: forward kinematics, frames and": "batch FK",
    "batch: forward kinematics, frames only": "batch FK, links=False",
    "batch: mass matrix": "batch M",
    "batch: forward dynamics": "batch FD",
}


def summary(rows) -> str:
    """One line a robot: each operation's ratio to Pinocchio, a * where the target is
    missed (batch targets <= 0.25x)."""
    robots = list(dict.fromkeys(r[1] for r in rows))
    lines = ["| robot | " + " | ".join(_COLUMNS.values()) + " |", "|---|" + "---|" * len(_COLUMNS)]
    for name in robots:
        cells = []
        for prefix in _COLUMNS:
            r = next(r for r in rows if r[1] == name and r[0].startswith(prefix))
            cells.append(f"{r[5]:.2f}" + ("" if r[7] == "met" else " *"))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(scaling, path) -> None:
    """Per-state time against the number of joints, random chains (lines) and the
    thesis robots (markers), cbkit and Pinocchio, log-log."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    from cbkit.files import save_figure_atomic

    fig = Figure(figsize=(9, 4.2))
    ax1, ax2 = fig.subplots(1, 2)
    chains = [s for s in scaling if s[0].startswith("random chain")]
    thesis = [s for s in scaling if not s[0].startswith("random chain")]
    n = [s[1] for s in chains]
    for ax, series, title in (
        (ax1, ((2, "cbkit inverse dynamics (batch)", "C0"), (3, "cbkit rnea, tau only (batch)", "C2"),
               (4, "Pinocchio rnea (Python loop)", "C3"), (9, "cbkit inverse dynamics (one call)", "C0"),
               (10, "Pinocchio rnea (one call)", "C3")), "inverse dynamics"),
        (ax2, ((5, "cbkit mass matrix (batch)", "C0"), (6, "Pinocchio crba (Python loop)", "C3"),
               (7, "cbkit forward dynamics (batch)", "C2"), (8, "Pinocchio aba (Python loop)", "C1")),
         "mass matrix, forward dynamics"),
    ):
        for k, label, colour in series:
            style = "--" if "one call" in label else "-"
            ax.plot(n, [s[k] * 1e6 for s in chains], style, color=colour, marker="o", ms=3, label=label)
            ax.plot([s[1] for s in thesis], [s[k] * 1e6 for s in thesis], "x", color=colour, ms=5)
        ax.plot(n, [0.02 * x for x in n], ":", color="0.6", label="linear in joints (reference slope)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(CHAIN_JOINTS)
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("joints n")
        ax.set_ylabel("time per state [us]")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6.5)
    fig.suptitle("cbkit against Pinocchio, per state (lines: random R/P chains; x: the thesis robots; the Unimate's\n"
                 "Pinocchio FD is crba + rnea + solve, its aba refusing the S joint's mimic joints)", fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, path)
    print(f"plot: {path}")


if __name__ == "__main__":
    main()
