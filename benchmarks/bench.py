"""cbkit against a Python loop over Pinocchio, measured side by side.

Prints a table: operation, robot, N, cbkit time per state, Pinocchio time per state,
their ratio and the target; medians of several repeats; then the machine and versions.
Run: ``python benchmarks/bench.py [--repeats R] [--quick]``. Speed targets live here,
never in the tests.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
import tracemalloc

import numpy as np
import pinocchio as pin

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf
from cbkit.dynamics import inverse_dynamics
from cbkit.validation.pinocchio_ref import PinocchioReference
from cbkit.workspace import end_effector_positions, sample_workspace


def median_time(fn, repeats: int) -> float:
    fn()  # warm-up (compiles on the very first run)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def states(robot, n, seed=0):
    rng = np.random.default_rng(seed)
    lim = robot.limits
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, robot.dof))
    return q, rng.uniform(-1, 1, q.shape), rng.uniform(-1, 1, q.shape)


def pin_loop(model, data, fn, Q, V, A):
    def run():
        for s in range(len(Q)):
            fn(model, data, Q[s], V[s], A[s])
    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--quick", action="store_true", help="N = 10^4 instead of 10^5 (a smoke run)")
    args = ap.parse_args()
    N = 10_000 if args.quick else 100_000
    R = args.repeats
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import cbkit"], check=True)
    import_time = time.perf_counter() - t

    robots = {name: cbkit.load_robot(name) for name in ("cincinnati_t3", "bendix_aa_cnc", "unimate_2000", "space_shuttle_rms")}
    ur5_path = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    robots["ur5 (imported)"] = from_urdf(ur5_path, tip_link="tool0")
    rows = []
    warm = robots["cincinnati_t3"]  # warm the allocator and the threads before measuring
    for _ in range(3):
        wq = states(warm, N)
        inverse_dynamics(warm, *wq)
        cbkit.forward_kinematics(warm, *wq)

    def row(op, name, n, ours, theirs, target):
        ratio = ours / theirs if theirs else float("nan")
        if target.startswith("ratio"):
            ok = ratio <= float(target.split("<=")[1])
        elif target.startswith("us"):
            ok = ours * 1e6 <= float(target.split("<=")[1])
        else:
            ok = None
        rows.append((op, name, n, ours * 1e6, theirs * 1e6 if theirs else float("nan"), ratio, target,
                     "" if ok is None else ("ok" if ok else "MISSED")))

    for name, robot in robots.items():
        if name.startswith("ur5"):
            model = pin.buildModelFromUrdf(str(ur5_path))
            to_pin = lambda x: x  # noqa: E731  (the imported q is the URDF's)
        else:
            ref = PinocchioReference(robot)
            model, to_pin = ref.model, ref.to_pin
        data = model.createData()
        q, qd, qdd = states(robot, N)
        Q, V, A = to_pin(q), to_pin(qd), to_pin(qdd)
        t_pin_rnea = median_time(pin_loop(model, data, pin.rnea, Q, V, A), R) / N
        t_pin_fk = median_time(pin_loop(model, data, pin.forwardKinematics, Q, V, A), R) / N
        t_id = median_time(lambda: inverse_dynamics(robot, q, qd, qdd), R) / N
        t_fk = median_time(lambda: cbkit.forward_kinematics(robot, q, qd, qdd), R) / N
        row("inverse dynamics, batch", name, N, t_id, t_pin_rnea, "ratio<=0.5")
        row("forward kinematics (q, qd, qdd), batch", name, N, t_fk, t_pin_fk, "ratio<=0.5")
        if name == "cincinnati_t3":
            small = N // 10
            t_np_id = median_time(lambda: inverse_dynamics(robot, q[:small], qd[:small], qdd[:small], backend="numpy"), R) / small
            t_np_fk = median_time(lambda: cbkit.forward_kinematics(robot, q[:small], qd[:small], qdd[:small], backend="numpy"), R) / small
            t_mat = median_time(lambda: inverse_dynamics(robot, q[:small], qd[:small], qdd[:small], method="matrix"), R) / small
            row("inverse dynamics, batch, numpy reference", name, small, t_np_id, t_pin_rnea, "")
            row("forward kinematics, batch, numpy reference", name, small, t_np_fk, t_pin_fk, "")
            row("matrix method [A]x=[b], batch (numpy LU)", name, small, t_mat, t_pin_rnea, "")
            q1, qd1, qdd1 = q[0].copy(), qd[0].copy(), qdd[0].copy()
            reps = 20_000

            def many(fn):
                def run():
                    for _ in range(reps):
                        fn()
                return run

            t1_id = median_time(many(lambda: inverse_dynamics(robot, q1, qd1, qdd1)), R) / reps
            t1_fk = median_time(many(lambda: cbkit.forward_kinematics(robot, q1, qd1, qdd1)), R) / reps
            Q1, V1, A1 = Q[0].copy(), V[0].copy(), A[0].copy()
            t1_pin = median_time(many(lambda: pin.rnea(model, data, Q1, V1, A1)), R) / reps
            t1_pinfk = median_time(many(lambda: pin.forwardKinematics(model, data, Q1, V1, A1)), R) / reps
            row("inverse dynamics, one state (one call)", name, 1, t1_id, t1_pin, "us<=10")
            row("forward kinematics, one state (one call)", name, 1, t1_fk, t1_pinfk, "us<=10")
            big = 1_000_000
            qb = states(robot, big, 3)[0]
            t_ws = median_time(lambda: end_effector_positions(robot, qb), max(1, R // 2))
            row("workspace sampling, positions, 10^6 states (total, s)", name, big, t_ws / 1e6, float("nan"), "us<=1000000")
            t_sw = median_time(lambda: sample_workspace(robot, big, rng=0), 1)
            row("sample_workspace 10^6 (+ voxels, hull, reach; total, s)", name, big, t_sw / 1e6, float("nan"), "")
            # 10^6 states of inverse dynamics in chunks of 10^5: peak traced memory
            tracemalloc.start()
            t = time.perf_counter()
            chunk = 100_000
            for start in range(0, big, chunk):
                qq, vv, aa = states(robot, chunk, start)
                inverse_dynamics(robot, qq, vv, aa)
            t_big = time.perf_counter() - t
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            row(f"inverse dynamics, 10^6 states in chunks (peak {peak / 2**20:.0f} MiB)", name, big, t_big / big,
                float("nan"), "")
            rows.append(("peak memory of 10^6 inverse-dynamics states [MiB]", name, big, peak / 2**20, float("nan"),
                         float("nan"), "<=2048", "ok" if peak < 2 * 2**30 else "MISSED"))

    head = ("operation", "robot", "N", "cbkit [us/state]", "Pinocchio [us/state]", "ratio", "target", "")
    widths = [max(len(str(h)), *(len(f"{r[i]:.3g}" if isinstance(r[i], float) else str(r[i])) for r in rows)) for i, h in enumerate(head)]
    fmt = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)  # noqa: E731
    print("| " + " | ".join(h.ljust(w) for h, w in zip(head, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print("| " + " | ".join(fmt(v).ljust(w) for v, w in zip(r, widths)) + " |")
    import numba

    print()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}; python {platform.python_version()}; "
          f"cbkit {cbkit.__version__}, numpy {np.__version__}, numba {numba.__version__}, pinocchio {pin.__version__}; "
          f"numba threads {numba.get_num_threads()}; medians of {R} repeats")
    print(f"import time of cbkit (a fresh process, 'import cbkit'): {import_time:.2f} s")


if __name__ == "__main__":
    main()
