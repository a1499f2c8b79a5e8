"""Inverse kinematics: cbkit against the Robotics Toolbox's Levenberg-Marquardt solver
(``ETS.ik_LM``, the C++ core behind ``ikine_LM``), side by side.

The same 1000 seeded reachable targets per arm (the end-effector pose at joint values
drawn uniformly within the limits), for the T3, the UR5 (to ``tool0``), the Panda (to
``panda_link8``) and a held-out arm the solver was not tuned on (example-robot-data's
Kinova Jaco j2s6s200, 6 dof, to ``j2s6s200_end_effector``). The Robotics Toolbox gets the *same* kinematics: each C-B link becomes
the elementary transforms ``Rz(theta) tz(h) tx(r) Rx(alpha) Ry(beta)`` of an ``ETS``
(whose FK this script first checks against cbkit's). A target counts as solved when the
position error is below 1e-8 m and the orientation error below 1e-8 rad, both measured
by cbkit's FK of the returned joint values, for both solvers alike.

cbkit solves the whole batch in one call, compiled, targets spread over numba's threads
(``NUMBA_NUM_THREADS``; printed): its time per target is the batch's wall time divided by
the targets (a mean); then the median of one ``inverse_kinematics`` call per target
(which adds the checks of the inputs, about 0.1 ms), and the median of the kernel called
one target at a time through its own wrapper (``cbkit._ik_kernels.solve``), the statistic
of ``ik_LM``'s column: ``ik_LM`` is called once per target (its median), from Python too. The target
of issue 21: cbkit's time per target <= ``ik_LM``'s median and success >= 99.9 %, printed
met or missed. The machine is shared: timings are noisy.

Run: ``python benchmarks/ik_bench.py [--targets N]`` (needs the test extra's
roboticstoolbox-python). Speed lives here, never in the tests.
"""

from __future__ import annotations

import argparse
import platform
import time

import numba

import numpy as np
import roboticstoolbox as rtb
from roboticstoolbox import ET
from scipy.spatial.transform import Rotation

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf
from cbkit._ik_kernels import solve
from cbkit.chain import chain_arrays
from cbkit.ik import inverse_kinematics
from cbkit.kinematics import resolve_frame
from cbkit.model import JointType


def ets_of(robot: cbkit.Robot):
    """The robot's C-B chain as a Robotics Toolbox ETS (R and P joints and fixed links),
    with the joint limits."""
    ets = ET.tz(0.0)
    k = 0
    for j in robot.joints:
        lim = list(j.variable_limits[0]) if j.type.nvars else None
        if j.type is JointType.R:
            ets *= ET.Rz(jindex=k, qlim=lim) * ET.tz(j.h) * ET.tx(j.r)
        elif j.type is JointType.P:
            ets *= ET.Rz(j.theta) * ET.tz(jindex=k, qlim=lim) * ET.tx(j.r)
        elif j.type is JointType.F:
            ets *= ET.Rz(j.theta) * ET.tz(j.h) * ET.tx(j.r)
        else:
            raise ValueError("S joints have no ETS counterpart here")
        k += j.type.nvars
        ets *= ET.Rx(j.alpha) * ET.Ry(j.beta)
    return ets


def errors(robot, q, T):
    H = cbkit.forward_kinematics(robot, q).frames[:, -1]
    pos = np.linalg.norm(H[:, :3, 3] - T[:, :3, 3], axis=-1)
    rot = np.linalg.norm(Rotation.from_matrix(T[:, :3, :3] @ np.swapaxes(H[:, :3, :3], -1, -2)).as_rotvec(), axis=-1)
    return pos, rot


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=1000)
    parser.add_argument("--one-by-one", type=int, default=100, help="targets timed one call each (median)")
    args = parser.parse_args()
    arms = {
        "T3": cbkit.load_robot("cincinnati_t3"),
        "UR5": from_urdf(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), tip_link="tool0"),
        "Panda": from_urdf(example_robot_urdf("panda_description/urdf/panda.urdf"), tip_link="panda_link8"),
        "Kinova Jaco (held out)": from_urdf(example_robot_urdf("kinova_description/robots/kinova.urdf"),
                                            tip_link="j2s6s200_end_effector"),
    }
    rng = np.random.default_rng(2026)
    print(f"{args.targets} seeded reachable targets per arm; solved: position < 1e-8 m and orientation < 1e-8 rad; "
          f"cbkit on {numba.get_num_threads()} numba threads\n")
    print("| arm | solver | solved | time per target [ms] | total [s] | target |")
    print("|---|---|---|---|---|---|")
    for name, robot in arms.items():
        q = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (args.targets, robot.dof))
        T = cbkit.forward_kinematics(robot, q).frames[:, -1]
        bot = ets_of(robot)
        assert np.allclose(np.asarray(bot.fkine(q[0])), T[0], atol=1e-12), "ETS and C-B FK disagree"

        qs, times = np.empty_like(q), []
        for k in range(len(T)):
            t = time.perf_counter()
            sol = bot.ik_LM(T[k], q0=robot.home, ilimit=100, slimit=100, tol=1e-18, joint_limits=True)
            times.append(time.perf_counter() - t)
            qs[k] = sol.q
        pos, rot = errors(robot, qs, T)
        rtb_ok = ((pos < 1e-8) & (rot < 1e-8)).mean()
        rtb_ms = 1e3 * np.median(times)

        inverse_kinematics(robot, T[:4])  # warm-up (loads or compiles the kernels)
        inverse_kinematics(robot, T[:1])
        t = time.perf_counter()
        res = inverse_kinematics(robot, T, rng=1)
        total = time.perf_counter() - t
        pos, rot = errors(robot, res.q, T)
        ok = ((pos < 1e-8) & (rot < 1e-8)).mean()
        per = 1e3 * total / len(T)
        verdict = "met" if per <= rtb_ms and ok >= 0.999 else "missed"
        print(f"| {name} | cbkit, compiled, one batch | {100 * ok:.1f} % | {per:.3f} (mean) | {total:.2f} | "
              f"{verdict} (<= {rtb_ms:.3f} ms, >= 99.9 %) |")
        one = []
        for k in range(min(args.one_by_one, len(T))):
            t = time.perf_counter()
            inverse_kinematics(robot, T[k], rng=1)
            one.append(time.perf_counter() - t)
        print(f"| {name} | cbkit, compiled, one call per target | | {1e3 * np.median(one):.3f} (median of "
              f"{len(one)}) | | |")
        # the kernel one target a call, through its own wrapper (no input checks): the
        # statistic ik_LM's column is, a median over targets of one call each
        chain, frame, lim = chain_arrays(robot), resolve_frame(robot, None), robot.limits
        P, R, q0 = T[:, :3, 3].copy(), T[:, :3, :3].copy(), np.tile(robot.home, (len(T), 1))
        kernel, solved = [], 0
        for k in range(len(T)):
            t = time.perf_counter()
            out = solve(chain, np.empty((0, 0)), np.empty(0), False, frame, P[k:k + 1], R[k:k + 1], lim, q0[k:k + 1],
                        8, 500, 1e-10, 1e-10, 1 + k)
            kernel.append(time.perf_counter() - t)
            solved += bool(out[1][0])
        med = 1e3 * np.median(kernel)
        verdict = "met" if med <= rtb_ms and solved / len(T) >= 0.999 else "missed"
        print(f"| {name} | cbkit kernel, one target a call | {100 * solved / len(T):.1f} % | {med:.3f} (median) | "
              f"{sum(kernel):.2f} | {verdict} (<= {rtb_ms:.3f} ms, >= 99.9 %) |")
        print(f"| {name} | rtb ETS.ik_LM (C++, one by one) | {100 * rtb_ok:.1f} % | {rtb_ms:.3f} (median) | "
              f"{sum(times):.2f} | |")
    print(f"\nroboticstoolbox-python {rtb.__version__}, cbkit {cbkit.__version__}, numba {numba.__version__}, "
          f"numpy {np.__version__}, Python {platform.python_version()}, {platform.machine()}")


if __name__ == "__main__":
    main()
