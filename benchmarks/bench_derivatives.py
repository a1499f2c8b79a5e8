"""Derivatives of the dynamics, cbkit's compiled kernels against Pinocchio's analytical ones
side by side, in one run.

``cbkit.rnea_derivatives`` and ``cbkit.forward_dynamics_derivatives`` (compiled,
``cbkit._deriv_kernels``: one pass a state) against ``pinocchio.computeRNEADerivatives``
and ``pinocchio.computeABADerivatives`` on the same URDF (cbkit's export read by
Pinocchio), and against central finite differences of cbkit's own compiled ``rnea``.
Per state, the best of ``--repeats`` runs; CPU time of the process (a batch on two
threads counts both):

* one state: cbkit's lean single state against one Pinocchio call (target <= 1x);
* a batch of N states (10^4 by default): cbkit's batch on 1 and on 2 threads against a
  Python loop over Pinocchio (target <= 0.5x; Pinocchio has no parallel derivatives,
  no ``*InParallel`` for them, so its loop is one thread);
* finite differences of cbkit's tau at the 12-joint chain (2 nv + 1 states a state in
  one batched compiled ``rnea`` call; dtau/dq only): the exact derivatives (both
  matrices) target >= 5x faster.

Run: ``python benchmarks/bench_derivatives.py [--states N] [--repeats R]``. Speed lives
here, never in the tests.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings

import numpy as np
import pinocchio as pin

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf, to_urdf
from cbkit.randomize import random_states


def best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def _robots():
    yield "cincinnati_t3 (6 R)", cbkit.load_robot("cincinnati_t3")
    yield "random chain (12 R/P)", cbkit.random_robot(4, n=12, types="RP")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield "solo12 (floating)", from_urdf(example_robot_urdf("solo_description/robots/solo12.urdf"), floating=True)


def _pinocchio(robot):
    text = to_urdf(robot)
    m = pin.buildModelFromXML(text, pin.JointModelFreeFlyer()) if robot.floating else pin.buildModelFromXML(text)
    m.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
    return m, m.createData()


def _cpu(fn, repeats: int) -> float:
    """Best process CPU time of ``fn()`` over ``repeats`` runs [s]."""
    times = []
    for _ in range(repeats):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return min(times)


def _verdict(ratio: float, target: float, below: bool = True) -> str:
    return "met" if (ratio <= target if below else ratio >= target) else "missed"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}, "
          f"numpy {np.__version__}, pinocchio {pin.__version__}, {args.states} states; CPU time a state [us]")
    print(f"| robot | what | cbkit | Pinocchio | ratio | target | |")
    print("|---|---|---|---|---|---|---|")
    row = lambda label, what, a, b, target, below=True: print(  # noqa: E731
        f"| {label} | {what} | {1e6 * a:.2f} | {1e6 * b:.2f} | {a / b:.2f} | {'<=' if below else '>='} {target} "
        f"| {_verdict(a / b if below else b / a, target, below)} |")
    for label, robot in _robots():
        m, d = _pinocchio(robot)
        if m.nq != robot.nq or m.nv != robot.nv:
            print(f"| {label} | skipped: Pinocchio's coordinates are not cbkit's here | | | | | |")
            continue
        N = args.states
        q, qd, qdd = random_states(robot, N, 0)
        tau = cbkit.rnea(robot, q, qd, qdd)
        q0, v0, a0, t0 = q[0].copy(), qd[0].copy(), qdd[0].copy(), tau[0].copy()
        cbkit.rnea_derivatives(robot, q0, v0, a0), cbkit.forward_dynamics_derivatives(robot, q0, v0, t0)  # compiled
        reps = 2000

        def many(f):
            return lambda: [f() for _ in range(reps)]

        for what, cb, pn, third in (("dtau/dq, dtau/dqd", cbkit.rnea_derivatives, pin.computeRNEADerivatives, qdd),
                                    ("dqdd/dq, dqdd/dqd, M^-1", cbkit.forward_dynamics_derivatives,
                                     pin.computeABADerivatives, tau)):
            x0 = third[0].copy()
            one_cb = _cpu(many(lambda: cb(robot, q0, v0, x0)), args.repeats) / reps
            one_pin = _cpu(many(lambda: pn(m, d, q0, v0, x0)), args.repeats) / reps
            row(label, f"{what}, one state", one_cb, one_pin, 1)

            def loop():
                for s in range(N):
                    pn(m, d, q[s], qd[s], third[s])

            loop_pin = _cpu(loop, 1) / N
            for threads in (1, 2):
                batch_cb = _cpu(lambda: cb(robot, q, qd, third, threads=threads), args.repeats) / N
                row(label, f"{what}, {N} states, {threads} thread{'s' if threads > 1 else ''} (Pinocchio: a loop, "
                           "1 thread)", batch_cb, loop_pin, 0.5)
        if robot.floating:
            continue
        # central differences of cbkit's own compiled tau: one batched rnea call of 2 nv N states
        n_fd = min(N, 2000)
        h = 1e-6
        E = np.eye(robot.nv) * h
        Q = np.concatenate([q[:n_fd, None] + E, q[:n_fd, None] - E], axis=1).reshape(-1, robot.nq)
        V = np.repeat(qd[:n_fd], 2 * robot.nv, axis=0)
        A = np.repeat(qdd[:n_fd], 2 * robot.nv, axis=0)

        def fd():
            t = cbkit.rnea(robot, Q, V, A, threads=1).reshape(n_fd, 2, robot.nv, robot.nv)
            return (t[:, 0] - t[:, 1]) / (2 * h)

        fd_t = _cpu(fd, args.repeats) / n_fd
        ex_t = _cpu(lambda: cbkit.rnea_derivatives(robot, q[:n_fd], qd[:n_fd], qdd[:n_fd], threads=1),
                    args.repeats) / n_fd
        print(f"| {label} | exact (dq and dqd) vs central FD of compiled rnea (dq only), 1 thread | {1e6 * ex_t:.2f} "
              f"| {1e6 * fd_t:.2f} (FD) | {fd_t / ex_t:.1f}x faster | >= 5x | {_verdict(fd_t / ex_t, 5, False)} |")


if __name__ == "__main__":
    main()
