"""Named frames, the mass matrix and the whole-body quantities of whole robots, cbkit
against Pinocchio side by side in one run (issue 32.4).

Talos reduced and Solo12 on a floating base, the Panda (with its fingers) fixed, from
their example-robot-data URDFs. Each row is one quantity at one named frame:

* one state: ``cbkit.frame_pose`` against ``forwardKinematics`` + ``updateFramePlacement``,
  ``cbkit.jacobian(frame=...)`` against ``computeFrameJacobian`` (LOCAL_WORLD_ALIGNED),
  ``mass_matrix`` against ``crba``, ``center_of_mass`` against ``centerOfMass``,
  ``com_jacobian`` against ``jacobianCenterOfMass``, ``centroidal_momentum_matrix``
  against ``ccrba``; target within 2x;
* a batch of N states (10^4 by default) against a Python loop of the same Pinocchio
  call; target <= 0.5x. A row whose batch takes more than 100 us a state is timed on
  100 states (the per-state cost of a batch does not depend on N; marked).

Times are per state, the best of ``--repeats`` runs, cbkit's and Pinocchio's taken one
after the other in the same process, in CPU time, not wall time: on this shared 2-core
machine the wall clock of a 3 us call read 100-700 us while others' work ran. One state:
the calling thread's CPU time (``time.thread_time``); a batch: the process's
(``time.process_time``, every thread's: cbkit's two-thread batches pay for both). Read
the ratios. Run:
``python benchmarks/bench_frames.py [--states N] [--repeats R]``. Speed targets live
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

ROBOTS = {  # label: (file, floating, the named frame)
    "talos reduced (floating)": ("talos_data/robots/talos_reduced.urdf", True, "gripper_left_base_link"),
    "solo12 (floating)": ("solo_description/robots/solo12.urdf", True, "FL_FOOT"),
    "panda (fingers, fixed)": ("panda_description/urdf/panda.urdf", False, "panda_hand"),
}
TARGETS = {"one": 2.0, "batch": 0.5}


def best(fn, repeats: int, clock=time.thread_time) -> float:
    fn()  # warm-up: compiles (or loads) on first use
    times = []
    for _ in range(repeats):
        t = clock()
        fn()
        times.append(clock() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", default="", help="comma-separated quantities (e.g. com_jacobian,mass_matrix); all when empty")
    ap.add_argument("--robots", default="", help="comma-separated words of the robots' labels (talos,solo12,panda)")
    args = ap.parse_args()
    only = {w for w in args.only.split(",") if w}
    robots = [w for w in args.robots.split(",") if w]
    N, R = args.states, args.repeats
    print(f"# named frames and whole-body quantities: cbkit {cbkit.__version__} vs Pinocchio {pin.__version__}, "
          f"{os.cpu_count()} cores ({platform.processor() or platform.machine()}), N = {N}, best of {R}")
    print("\n| robot | nv | quantity | cbkit [us/state] | Pinocchio [us/state] | ratio | target | |")
    print("|---|---|---|---|---|---|---|---|")
    met = total = 0
    for label, (rel, floating, frame) in ROBOTS.items():
        if robots and not any(w in label for w in robots):
            continue
        path = str(example_robot_urdf(rel))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            robot = from_urdf(path, floating=floating)
        model = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer()) if floating else pin.buildModelFromUrdf(path)
        data = model.createData()
        fid = model.getFrameId(frame)
        q = random_states(robot, N, 0)[0]
        Q = np.array([pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq)) if not floating else
                      pin.randomConfiguration(model) for _ in range(min(N, 2000))])
        if floating:
            Q[:, :3] = 0.0
        zero = np.zeros(model.nv)
        LWA = pin.LOCAL_WORLD_ALIGNED

        def pose(x):
            pin.forwardKinematics(model, data, x)
            pin.updateFramePlacement(model, data, fid)

        rows = {  # quantity: (cbkit at states, Pinocchio at one state)
            "frame_pose": (lambda s: cbkit.frame_pose(robot, s, frame), pose),
            "jacobian(frame=)": (lambda s: cbkit.jacobian(robot, s, frame=frame),
                                 lambda x: pin.computeFrameJacobian(model, data, x, fid, LWA)),
            "mass_matrix": (lambda s: cbkit.mass_matrix(robot, s), lambda x: pin.crba(model, data, x)),
            "center_of_mass": (lambda s: cbkit.center_of_mass(robot, s), lambda x: pin.centerOfMass(model, data, x)),
            "com_jacobian": (lambda s: cbkit.com_jacobian(robot, s), lambda x: pin.jacobianCenterOfMass(model, data, x)),
            "centroidal_momentum_matrix": (lambda s: cbkit.centroidal_momentum_matrix(robot, s),
                                           lambda x: pin.ccrba(model, data, x, zero)),
        }
        q1, Q1 = q[0].copy(), Q[0].copy()
        for name, (mine, theirs) in rows.items():
            if only and name not in only:
                continue
            reps = 300
            a1 = best(lambda: [mine(q1) for _ in range(reps)], R) / reps * 1e6
            b1 = best(lambda: [theirs(Q1) for _ in range(reps)], R) / reps * 1e6
            loops = len(Q)
            b = best(lambda: [theirs(Q[s]) for s in range(loops)], R, time.process_time) / loops * 1e6
            n = 100 if a1 > 100 else N  # a slow row: its batch timed on 100 states
            a = best(lambda: mine(q[:n]), R, time.process_time) / n * 1e6
            for kind, x, y in (("one state", a1, b1), ("batch" + ("" if n == N else f" (N={n})"), a, b)):
                target = TARGETS["one" if kind == "one state" else "batch"]
                ok = x / y <= target
                met, total = met + ok, total + 1
                print(f"| {label} | {robot.nv} | {name}, {kind} | {x:.2f} | {y:.2f} | {x / y:.2f} | <= {target} | "
                      f"{'met' if ok else 'missed'} |")
    print(f"\n{met} of {total} targets met")


if __name__ == "__main__":
    main()
