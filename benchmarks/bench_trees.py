"""Whole robots, cbkit against Pinocchio side by side in one run: the speed targets of
trees on a floating base.

A quadruped (Solo12) and a humanoid (Talos reduced), both floating, read from their
example-robot-data URDFs by cbkit (``from_urdf(..., floating=True)``) and by Pinocchio
(``buildModelFromUrdf(path, JointModelFreeFlyer())``). Per state, the best of
``--repeats`` runs:

* batched exact inverse dynamics (``cbkit.rnea``), forward kinematics (frames only,
  ``links=False``) and the mass matrix at N states (10^5 by default) against a Python
  loop over ``pinocchio.rnea``, ``forwardKinematics`` and ``crba``; targets <= 0.25x
  (ID), <= 0.5x (M); FK is printed without a target;
* one state of ``cbkit.rnea`` against one ``pinocchio.rnea``; target <= 3x.

Run: ``python benchmarks/bench_trees.py [--states N] [--repeats R]``. Speed targets live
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
from cbkit.converters.urdf import from_urdf
from cbkit.randomize import random_states

ROBOTS = {"solo12 (floating)": "solo_description/robots/solo12.urdf",
          "talos reduced (floating)": "talos_data/robots/talos_reduced.urdf"}
TARGETS = {"ID": 0.25, "M": 0.5, "one state": 3.0}


def best(fn, repeats: int) -> float:
    fn()  # warm-up: compiles on first use
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def to_pinocchio(model, robot, q, v):
    """cbkit's states in Pinocchio's vectors (by joint name; the same free-flyer layout)."""
    joints = [model.joints[model.getJointId(n)] for n in robot.variable_names[7:]]
    Q = np.zeros((len(q), model.nq))
    V = np.zeros((len(q), model.nv))
    Q[:, :7], V[:, :6] = q[:, :7], v[:, :6]
    for j, k in zip(joints, range(7, robot.nq)):
        Q[:, j.idx_q] = q[:, k]
        V[:, j.idx_v] = v[:, k - 1]
    return Q, V


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    N, R = args.states, args.repeats
    print(f"# trees on a floating base: cbkit {cbkit.__version__} vs Pinocchio {pin.__version__}, "
          f"{os.cpu_count()} cores ({platform.processor() or platform.machine()}), N = {N}, best of {R}")
    print("\n| robot | nv | quantity | cbkit [us/state] | Pinocchio loop [us/state] | ratio | target | |")
    print("|---|---|---|---|---|---|---|---|")
    for label, rel in ROBOTS.items():
        path = example_robot_urdf(rel)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            robot = from_urdf(path, floating=True)
        model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        data = model.createData()
        q, qd, qdd = random_states(robot, N, 0)
        Q, V = to_pinocchio(model, robot, q, qd)
        _, A = to_pinocchio(model, robot, q, qdd)
        loops = min(N, 20_000)  # the Python loop's per-state cost does not depend on N
        rows = {
            "ID": (lambda: cbkit.rnea(robot, q, qd, qdd),
                   lambda: [pin.rnea(model, data, Q[s], V[s], A[s]) for s in range(loops)]),
            "FK": (lambda: cbkit.forward_kinematics(robot, q, links=False).frames,
                   lambda: [pin.forwardKinematics(model, data, Q[s]) for s in range(loops)]),
            "M": (lambda: cbkit.mass_matrix(robot, q),
                  lambda: [pin.crba(model, data, Q[s]) for s in range(loops)]),
        }
        for name, (mine, theirs) in rows.items():
            a, b = best(mine, R) / N * 1e6, best(theirs, R) / loops * 1e6
            target = TARGETS.get(name)
            verdict = "" if target is None else ("met" if a / b <= target else "missed")
            print(f"| {label} | {robot.nv} | batch {name} | {a:.3f} | {b:.3f} | {a / b:.2f} | "
                  f"{'' if target is None else f'<= {target}'} | {verdict} |")
        q1, qd1, qdd1 = q[0].copy(), qd[0].copy(), qdd[0].copy()
        Q1, V1, A1 = Q[0].copy(), V[0].copy(), A[0].copy()
        reps = 2000
        a = best(lambda: [cbkit.rnea(robot, q1, qd1, qdd1) for _ in range(reps)], R) / reps * 1e6
        b = best(lambda: [pin.rnea(model, data, Q1, V1, A1) for _ in range(reps)], R) / reps * 1e6
        print(f"| {label} | {robot.nv} | one state tau | {a:.2f} | {b:.2f} | {a / b:.2f} | <= 3 | "
              f"{'met' if a / b <= TARGETS['one state'] else 'missed'} |")


if __name__ == "__main__":
    main()
