"""Derivatives of the dynamics, cbkit against Pinocchio's analytical ones side by side.

``cbkit.rnea_derivatives`` (exact, numpy: forward-mode differentiation of the spatial
RNEA, vectorised over the batch) against ``pinocchio.computeRNEADerivatives`` on the
same URDF (cbkit's export, read by Pinocchio), and against central finite differences of
cbkit's own (compiled, batched) ``cbkit.rnea``. Per state, the best of ``--repeats`` runs:

* one state: cbkit against one Pinocchio call (the issue's target: <= 1x);
* a batch of N states (10^4 by default): cbkit's batch against a Python loop over
  Pinocchio (target <= 0.5x);
* finite differences of cbkit's tau at a 12-joint chain (2 nv + 1 batched rnea calls
  per state, one batch): the target was the derivatives >= 5x faster.

The targets are the issue's; the numpy path is the reference the compiled kernels will
be held to, so it is printed here without a claim of meeting them. Run:
``python benchmarks/bench_derivatives.py [--states N] [--repeats R]``. Speed lives here,
never in the tests.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, numpy {np.__version__}, "
          f"pinocchio {pin.__version__}, {args.states} states")
    print(f"{'robot':24s} {'what':34s} {'cbkit [us]':>12s} {'pinocchio [us]':>15s} {'ratio':>8s}")
    for label, robot in _robots():
        m, d = _pinocchio(robot)
        if m.nq != robot.nq or m.nv != robot.nv:
            print(f"{label:24s} skipped: Pinocchio's coordinates are not cbkit's here")
            continue
        q, qd, qdd = random_states(robot, args.states, 0)
        # one state
        one_cb = best(lambda: cbkit.rnea_derivatives(robot, q[0], qd[0], qdd[0]), args.repeats * 10)
        one_pin = best(lambda: pin.computeRNEADerivatives(m, d, q[0], qd[0], qdd[0]), args.repeats * 10)
        print(f"{label:24s} {'one state':34s} {1e6 * one_cb:12.1f} {1e6 * one_pin:15.1f} {one_cb / one_pin:8.2f}")
        # a batch against a loop
        N = args.states
        batch_cb = best(lambda: cbkit.rnea_derivatives(robot, q, qd, qdd), args.repeats) / N

        def loop():
            for s in range(N):
                pin.computeRNEADerivatives(m, d, q[s], qd[s], qdd[s])

        batch_pin = best(loop, 1) / N
        print(f"{label:24s} {f'batch of {N}, per state':34s} {1e6 * batch_cb:12.1f} {1e6 * batch_pin:15.1f} "
              f"{batch_cb / batch_pin:8.2f}")
        if robot.floating:
            continue
        # central differences of cbkit's own tau: one batched rnea call of (2 nv + 1) N states
        n_fd = min(N, 2000)
        h = 1e-6
        E = np.eye(robot.nv) * h

        def fd():
            Q = np.concatenate([q[:n_fd, None] + E, q[:n_fd, None] - E], axis=1).reshape(-1, robot.nq)
            V = np.repeat(qd[:n_fd], 2 * robot.nv, axis=0)
            A = np.repeat(qdd[:n_fd], 2 * robot.nv, axis=0)
            t = cbkit.rnea(robot, Q, V, A).reshape(n_fd, 2, robot.nv, robot.nv)
            return (t[:, 0] - t[:, 1]) / (2 * h)

        fd_t = best(fd, args.repeats) / n_fd
        ex_t = best(lambda: cbkit.rnea_derivatives(robot, q[:n_fd], qd[:n_fd], qdd[:n_fd]), args.repeats) / n_fd
        print(f"{label:24s} {'exact vs FD of cbkit.rnea (dq only)':34s} {1e6 * ex_t:12.1f} {1e6 * fd_t:15.1f} "
              f"{ex_t / fd_t:8.2f}   (FD column: cbkit's compiled rnea)")


if __name__ == "__main__":
    main()
