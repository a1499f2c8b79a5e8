"""cbkit against Pinocchio, measured side by side in one run: the speed targets.

For the five thesis robots and random chains of 2, 6, 12, 24 and 48 joints (R and P,
seeded), each on the URDF cbkit exports, loaded by Pinocchio:

* one state: ``cbkit.inverse_dynamics`` (tau and the joint wrenches) and ``cbkit.rnea``
  (tau only) against ``pinocchio.rnea``; targets <= 3x and <= 2x (tau: from 6 joints up);
* a batch of N states (N = 10^5 unless memory says less; the row says N): exact inverse
  dynamics, forward kinematics, the mass matrix and forward dynamics, against a Python
  loop over ``pinocchio.rnea``, ``forwardKinematics`` + ``updateFramePlacements``,
  ``crba`` and ``aba``; target <= 0.25x per state; forward kinematics also with poses
  only (``outputs=("frames",)``) against a loop of ``forwardKinematics(q)`` +
  ``updateFramePlacements``, target <= 0.25x;
* Pinocchio's own parallel batches (``pin.rneaInParallel``, ``pin.abaInParallel``: a
  ``ModelPool``, states as columns, OpenMP threads) at 1 thread and at all threads, against
  ``cbkit.rnea`` and ``cbkit.forward_dynamics`` at the same thread count (``threads=``),
  each both fresh (results into new arrays, as a first call) and reused (``out=``, and
  Pinocchio's overload with a result argument); target <= 0.5x;
* 1 against all threads for ID, FD and FK (the scaling), and the forward dynamics' growth
  with the joints (an exponent fitted on the chains of 6-48 joints: 1 is linear).

Times are per state, the best of ``--repeats`` runs (the least disturbed by the other
work of a shared machine); the spread (worst / best) is printed too. ``--plot PATH``
draws per-state time against the number of joints. Speed targets live here, never in
the tests. ``--memory`` measures the peak resident memory of 10^6 and 10^7 states (in
subprocesses). Run: ``python benchmarks/bench.py [--quick] [--plot docs/scaling.png]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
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


def thread_counts() -> list[int]:
    import numba

    return sorted({1, numba.config.NUMBA_NUM_THREADS})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="N = 10^4 and 2 repeats (a smoke run)")
    ap.add_argument("--states", type=int, help="N, the states of a batch (default 10^5; 10^4 with --quick): a reduced "
                    "run that keeps --repeats, for an A/B on a loaded machine")
    ap.add_argument("--plot", help="write the scaling plot (per-state time against joints) here")
    ap.add_argument("--others-only", action="store_true", help="only the T3's other rows (numpy paths, workspace, memory)")
    ap.add_argument("--memory", action="store_true", help="only the peak resident memory of 10^6 and 10^7 states")
    ap.add_argument("--memory-child", nargs=2, metavar=("MODE", "N"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.memory_child:
        memory_child(args.memory_child[0], int(args.memory_child[1]))
        return
    if args.memory:
        memory()
        return
    if args.others_only:
        others(2 if args.quick else args.repeats)
        return
    N_max = args.states or (10_000 if args.quick else 100_000)
    R = 2 if args.quick else args.repeats
    T = thread_counts()
    rows, scaling, threads_rows = [], [], []
    warm = cbkit.load_robot("cincinnati_t3")  # the allocator, the threads and the caches, before any number
    for _ in range(3):
        wq = states(warm, N_max)
        cbkit.inverse_dynamics(warm, *wq)
        cbkit.forward_kinematics(warm, *wq)
        cbkit.forward_dynamics(warm, *wq)

    def row(op, name, n, ours, theirs, target):
        ratio = ours[0] / theirs[0]
        rows.append((op, name, n, ours[0] * 1e6, theirs[0] * 1e6, ratio, f"<= {target:g}x" if target else "reported",
                     ("met" if ratio <= target else "MISSED") if target else "", ours[1] / ours[0]))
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
        row("one state: rnea (tau only) / pin.rnea", name, 1, t_tau1, t_pin1, 2 if robot.n >= 6 else None)
        # batches
        per_state = 8 * max(robot.dof ** 2, (robot.n + 1) * 16 + robot.n * 27)
        N = int(min(N_max, OUTPUT_BUDGET // per_state))
        q, qd, qdd = states(robot, N)
        Q, V, A = to_pin(q), to_pin(qd), to_pin(qdd)
        Tq = np.ascontiguousarray(cbkit.rnea(robot, q, qd, qdd))  # torques that give qdd, for forward dynamics
        Tp = to_pin(Tq)
        t_p = [t / N for t in timed(loop(lambda a, b, c: pin.rnea(model, data, a, b, c), Q, V, A), R)]
        t_c = [t / N for t in timed(lambda: cbkit.inverse_dynamics(robot, q, qd, qdd), R)]
        t_t = [t / N for t in timed(lambda: cbkit.rnea(robot, q, qd, qdd), R)]
        row("batch: inverse dynamics (tau, wrenches) / pin.rnea loop", name, N, t_c, t_p, 0.25)
        row("batch: rnea (tau only) / pin.rnea loop", name, N, t_t, t_p, 0.25)

        def pin_fk(a, b, c):
            pin.forwardKinematics(model, data, a, b, c)
            pin.updateFramePlacements(model, data)

        def pin_poses(a):
            pin.forwardKinematics(model, data, a)
            pin.updateFramePlacements(model, data)

        t_pf = [t / N for t in timed(loop(pin_fk, Q, V, A), R)]
        t_cf = [t / N for t in timed(lambda: cbkit.forward_kinematics(robot, q, qd, qdd), R)]
        t_cf0 = [t / N for t in timed(lambda: cbkit.forward_kinematics(robot, q, qd, qdd, links=False), R)]
        row("batch: forward kinematics, frames and links / FK + frames loop", name, N, t_cf, t_pf, 0.25)
        row("batch: forward kinematics, frames only (links=False) / same", name, N, t_cf0, t_pf, 0.25)
        t_pp = [t / N for t in timed(loop(pin_poses, Q), R)]
        poses = cbkit.forward_kinematics(robot, q, outputs=("frames",)).frames
        t_cp = [t / N for t in timed(lambda: cbkit.forward_kinematics(robot, q, outputs=("frames",)), R)]
        t_cpr = [t / N for t in timed(lambda: cbkit.forward_kinematics(robot, q, outputs=("frames",), out=poses), R)]
        row("batch: forward kinematics, poses only / pin FK(q) + frames loop", name, N, t_cp, t_pp, 0.25)
        row("batch: forward kinematics, poses only, reused (out=) / same", name, N, t_cpr, t_pp, 0.25)
        # the floor of those two rows: writing an array of the poses' size, nothing computed
        # (fresh: new pages, which the OS zeroes before the first write; reused: the same array)
        t_wf = [t / N for t in timed(lambda: np.empty_like(poses).fill(1.0), R)]
        t_wr = [t / N for t in timed(lambda: poses.fill(1.0), R)]
        row("batch: the poses' output written alone, fresh (np.empty + fill) / pin FK(q) + frames loop", name, N, t_wf,
            t_pp, None)
        row("batch: the poses' output written alone, reused (fill) / same", name, N, t_wr, t_pp, None)
        t_pm = [t / N for t in timed(loop(lambda a: pin.crba(model, data, a), Q), R)]
        t_cm = [t / N for t in timed(lambda: cbkit.mass_matrix(robot, q), R)]
        row("batch: mass matrix / pin.crba loop", name, N, t_cm, t_pm, 0.25)
        aba_ok = True
        try:
            pin.aba(model, data, Q[0], V[0], Tp[0])
            t_pa = [t / N for t in timed(loop(lambda a, b, c: pin.aba(model, data, a, b, c), Q, V, Tp), R)]
        except Exception as exc:  # noqa: BLE001  (Pinocchio's aba refuses mimic joints: the S joint)
            aba_ok = False
            print(f"{name}: pin.aba: {type(exc).__name__}: {str(exc)[:80]}; compared with crba + rnea + solve instead")

            def crba_solve(a, b, c):
                M = pin.crba(model, data, a)
                np.linalg.solve(np.triu(M) + np.triu(M, 1).T, c - pin.rnea(model, data, a, b, 0 * b))

            t_pa = [t / N for t in timed(loop(crba_solve, Q, V, Tp), R)]
        t_ca = [t / N for t in timed(lambda: cbkit.forward_dynamics(robot, q, qd, Tq), R)]
        row("batch: forward dynamics / pin.aba loop", name, N, t_ca, t_pa, 0.25)
        # Pinocchio's own parallel batches, states as columns (views of the same memory)
        pool = pin.ModelPool(model, max(T))
        Qc, Vc, Ac, Tc = Q.T, V.T, A.T, Tp.T
        tau_c, qdd_c = np.empty((model.nv, N), order="F"), np.empty((model.nv, N), order="F")
        tau_o, qdd_o = np.empty((N, robot.dof)), np.empty((N, robot.dof))
        par = {}
        for t in T:
            ptf = [x / N for x in timed(lambda: pin.rneaInParallel(t, pool, Qc, Vc, Ac), R)]
            ptr = [x / N for x in timed(lambda: pin.rneaInParallel(t, pool, Qc, Vc, Ac, tau_c), R)]
            ctf = [x / N for x in timed(lambda: cbkit.rnea(robot, q, qd, qdd, threads=t), R)]
            ctr = [x / N for x in timed(lambda: cbkit.rnea(robot, q, qd, qdd, threads=t, out=tau_o), R)]
            row(f"batch, {t} thread{'s' if t > 1 else ''}: rnea (tau only), fresh / pin.rneaInParallel", name, N, ctf, ptf, 0.5)
            row(f"batch, {t} thread{'s' if t > 1 else ''}: rnea (tau only), reused (out=) / same into tau", name, N, ctr, ptr,
                0.5)
            caf = [x / N for x in timed(lambda: cbkit.forward_dynamics(robot, q, qd, Tq, threads=t), R)]
            car = [x / N for x in timed(lambda: cbkit.forward_dynamics(robot, q, qd, Tq, threads=t, out=qdd_o), R)]
            if aba_ok:
                paf = [x / N for x in timed(lambda: pin.abaInParallel(t, pool, Qc, Vc, Tc), R)]
                par_ = [x / N for x in timed(lambda: pin.abaInParallel(t, pool, Qc, Vc, Tc, qdd_c), R)]
                row(f"batch, {t} thread{'s' if t > 1 else ''}: forward dynamics, fresh / pin.abaInParallel", name, N, caf,
                    paf, 0.5)
                row(f"batch, {t} thread{'s' if t > 1 else ''}: forward dynamics, reused (out=) / same into a", name, N,
                    car, par_, 0.5)
            else:
                paf = par_ = (float("nan"),) * 2
                print(f"{name}: pin.abaInParallel: refused like aba (mimic joints); no parallel row")
            cff = [x / N for x in timed(lambda: cbkit.forward_kinematics(robot, q, outputs=("frames",), threads=t), R)]
            par[t] = (ctf, ctr, caf, car, cff, ptf, paf)
        if len(T) > 1:
            lo, hi = par[T[0]], par[T[-1]]
            threads_rows.append((name, N, *(lo[k][0] / hi[k][0] for k in range(5)), lo[5][0] / hi[5][0],
                                 lo[6][0] / hi[6][0] if aba_ok else float("nan")))
        scaling.append((name, robot.n, t_c[0], t_t[0], t_p[0], t_cm[0], t_pm[0], t_ca[0], t_pa[0], t_id1[0], t_pin1[0],
                        par[T[-1]][2][0], par[T[-1]][6][0]))

    head = ("operation", "robot", "N", "cbkit [us]", "Pinocchio [us]", "ratio", "target", "", "spread")
    fmt = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)  # noqa: E731
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for r in rows:
        print("| " + " | ".join(fmt(v) for v in r) + " |")
    judged = [r for r in rows if r[7]]
    met = sum(r[7] == "met" for r in judged)
    print(f"\n{met} of {len(judged)} targets met\n")
    print(summary(rows, T))
    if threads_rows:
        print(f"\n| robot | N | speed-up {T[0]} -> {T[-1]} threads: rnea fresh | rnea reused | FD fresh | FD reused | "
              f"FK poses | pin.rneaInParallel | pin.abaInParallel |\n|---|---|---|---|---|---|---|---|---|")
        for r in threads_rows:
            print("| " + " | ".join(fmt(v) for v in r) + " |")
    print()
    print(targets(rows, scaling, T))
    import numba

    print(f"\nmachine: {platform.machine()}, {os.cpu_count()} cores (shared with other developers' work), "
          f"{platform.platform()}; python {platform.python_version()}; cbkit {cbkit.__version__}, numpy {np.__version__}, "
          f"numba {numba.__version__}, pinocchio {pin.__version__}; numba threads {numba.get_num_threads()} "
          f"(threads compared: {', '.join(map(str, T))}); best of {R} runs, spread = worst/best; load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())} at the end")
    if args.plot:
        plot(scaling, args.plot)
    others(R)


def fd_exponent(scaling) -> tuple[float, float]:
    """The exponents p of ``time ~ n^p`` of cbkit's batched forward dynamics and of
    Pinocchio's abaInParallel over the chains of 6-48 joints (least squares, log-log)."""
    chains = [s for s in scaling if s[0].startswith("random chain") and s[1] >= 6]
    n = np.log([s[1] for s in chains])
    ours = np.polyfit(n, np.log([s[11] for s in chains]), 1)[0]
    theirs = np.polyfit(n, np.log([s[12] for s in chains]), 1)[0]
    return float(ours), float(theirs)


def targets(rows, scaling, T) -> str:
    """Issue 21's targets, each met or missed (item 7), from the rows of this run."""
    top = T[-1]
    lines = ["| target (issue 21) | met in | missed in | verdict |", "|---|---|---|---|"]

    def verdict(label, picked):
        met = [f"{r[1]} ({r[5]:.2f})" for r in picked if r[7] == "met"]
        missed = [f"{r[1]} ({r[5]:.2f})" for r in picked if r[7] == "MISSED"]
        lines.append(f"| {label} | {len(met)} | {', '.join(missed) or '-'} | "
                     f"{'met' if picked and not missed else 'MISSED'} |")

    for t in T:
        for what in ("rnea (tau only), fresh", "rnea (tau only), reused", "forward dynamics, fresh",
                     "forward dynamics, reused"):
            picked = [r for r in rows if r[0].startswith(f"batch, {t} thread") and what in r[0]
                      and not r[1].endswith(" 2 joints")]
            verdict(f"{what.replace('rnea (tau only)', 'ID (tau)')} <= 0.5x Pinocchio's parallel batch, {t} thread(s), "
                    "thesis robots and chains 6-48", picked)
    p_ours, p_theirs = fd_exponent(scaling)
    lines.append(f"| FD grows linearly in joints (fitted exponent on chains 6-48; abaInParallel's {p_theirs:.2f}) | "
                 f"exponent {p_ours:.2f} | | {'met' if p_ours <= 1.15 else 'MISSED'} |")
    verdict(f"FD <= 0.5x abaInParallel at 48 joints, {top} thread(s)",
            [r for r in rows if r[1] == "random chain, 48 joints" and r[0].startswith(f"batch, {top} thread")
             and "forward dynamics" in r[0]])
    verdict("FK poses only <= 0.25x a Pinocchio loop (fresh)",
            [r for r in rows if r[0].startswith("batch: forward kinematics, poses only /")])
    verdict("FK poses only <= 0.25x a Pinocchio loop (reused, out=)",
            [r for r in rows if r[0].startswith("batch: forward kinematics, poses only, reused")])
    for how in ("fresh", "reused"):  # what no FK returning these arrays can beat on this machine
        picked = [r for r in rows if r[0].startswith(f"batch: the poses' output written alone, {how}")]
        above = [f"{r[1]} ({r[5]:.2f})" for r in picked if r[5] > 0.25]
        lines.append(f"| FK poses, {how}: the floor, writing the output alone (no FK), against the same loop | "
                     f"{len(picked) - len(above)} below 0.25x | {', '.join(above) or '-'} | reported |")
    verdict("one state: tau <= 2x pin.rnea from 6 joints up",
            [r for r in rows if r[0].startswith("one state: rnea") and r[7]])
    floor = [r for r in rows if r[0].startswith("one state: rnea")]
    lines.append("| one state: the floor (cbkit's smallest time a call, any robot) | "
                 f"{min(r[3] for r in floor):.2f} us | | reported |")
    return "\n".join(lines)


def memory_child(mode: str, n: int) -> None:
    """In a fresh process: the T3's tau of ``n`` states, ``mode`` "stream" (chunks of 10^5
    drawn one after the other, into one ``out=`` array) or "whole" (one call on all of
    them); prints the peak resident set [MiB] and the bytes of inputs and results."""
    import resource

    robot = cbkit.load_robot("cincinnati_t3")
    chunk = 100_000
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    start = time.perf_counter()
    if mode == "stream":
        tau = np.empty((chunk, robot.dof))
        for k in range(0, n, chunk):
            cbkit.rnea(robot, *states(robot, min(chunk, n - k), k), out=tau[:min(chunk, n - k)] if n - k < chunk else tau)
        data = 4 * chunk * robot.dof * 8
    else:
        q, qd, qdd = states(robot, n, 0)
        cbkit.rnea(robot, q, qd, qdd)
        data = 4 * n * robot.dof * 8
    t = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{peak:.0f} {base:.0f} {data / 2**20:.0f} {t:.2f}")


def memory() -> None:
    """Peak resident memory of the T3's tau over 10^6 and 10^7 states, streamed in chunks
    of 10^5 into one out= array, and in one call, each in a fresh process."""
    print("| T3, tau of N states | N | peak RSS [MiB] | after import and load [MiB] | inputs + results [MiB] | time [s] |\n"
          "|---|---|---|---|---|---|")
    for mode in ("stream", "whole"):
        for n in (1_000_000, 10_000_000):
            out = subprocess.run([sys.executable, __file__, "--memory-child", mode, str(n)], capture_output=True, text=True,
                                 check=True).stdout.split()
            label = "streamed in chunks of 10^5, out=" if mode == "stream" else "one call"
            print(f"| {label} | {n:.0e} | {out[0]} | {out[1]} | {out[2]} | {out[3]} |")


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


def _columns(T) -> dict[str, str]:
    """The compact table's columns: operation prefix -> heading."""
    cols = {
        "one state: inverse dynamics": "1 state ID (<= 3x)",
        "one state: rnea": "1 state tau (<= 2x)",
        "batch: rnea": "tau / loop",
        "batch: forward kinematics, poses only /": "FK poses / loop (<= 0.25x)",
        "batch: forward kinematics, frames and": "FK all / loop",
        "batch: mass matrix": "M / crba loop",
        "batch: forward dynamics": "FD / aba loop",
    }
    for t in T:
        cols[f"batch, {t} thread{'s' if t > 1 else ''}: rnea (tau only), fresh"] = f"tau / rneaInParallel, {t}T fresh"
        cols[f"batch, {t} thread{'s' if t > 1 else ''}: rnea (tau only), reused"] = f"tau, {t}T reused"
        cols[f"batch, {t} thread{'s' if t > 1 else ''}: forward dynamics, fresh"] = f"FD / abaInParallel, {t}T fresh"
        cols[f"batch, {t} thread{'s' if t > 1 else ''}: forward dynamics, reused"] = f"FD, {t}T reused"
    return cols


def summary(rows, T) -> str:
    """One line a robot: each operation's ratio to Pinocchio, a * where the target is
    missed (batch targets: 0.25x against a loop, 0.5x against the parallel batches)."""
    robots = list(dict.fromkeys(r[1] for r in rows))
    cols = _columns(T)
    lines = ["| robot | " + " | ".join(cols.values()) + " |", "|---|" + "---|" * len(cols)]
    for name in robots:
        cells = []
        for prefix in cols:
            r = next((r for r in rows if r[1] == name and r[0].startswith(prefix)), None)
            cells.append("n/a" if r is None else f"{r[5]:.2f}" + (" *" if r[7] == "MISSED" else ""))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(scaling, path) -> None:
    """Per-state time against the number of joints, random chains (lines) and the
    thesis robots (markers), cbkit and Pinocchio, log-log."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    from cbkit.files import save_figure_atomic

    fig = Figure(figsize=(13, 4.4))
    ax1, ax2, ax3 = fig.subplots(1, 3)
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
        (ax3, ((11, "cbkit forward dynamics (ABA, batch, all threads)", "C2"),
               (12, "Pinocchio abaInParallel (all threads)", "C1")), "forward dynamics growth"),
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
                 "Pinocchio FD is crba + rnea + solve, its aba refusing the S joint's mimic joints; right: both at all "
                 "threads, the Unimate absent from Pinocchio's)", fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, path)
    print(f"plot: {path}")


if __name__ == "__main__":
    main()
