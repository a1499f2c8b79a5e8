"""Interleaved A/B of cbkit._kernels against an older copy of the file (loaded as
cbkit._kernels_ab), in one process: the same packed chains and states, old and new called
alternately (old, new, new, old, R times), CPU time (time.process_time, so that other
processes taking the cores do not count), one thread, best of the calls; per state [us].

Usage, from the repository root (docs/performance.md, "A/B of the universal joint's kernels")::

    git show 5814e71:cbkit/_kernels.py > /tmp/old_kernels.py
    python benchmarks/ab_kernels.py /tmp/old_kernels.py [N=10000] [R=5]

``AB_ROBOTS=cincinnati_t3,solo12`` and ``AB_OPS="M,FD aba"`` time a part. The old file must
index the chain's layout as today's does (it reads the packed arrays of cbkit.chain).
"""
import importlib.util, sys, time, warnings, os
import numpy as np
import cbkit
from cbkit import _kernels as new
from cbkit.chain import chain_arrays, dynamics_chain
from cbkit.randomize import random_states

old_path = sys.argv[1]
N = int(sys.argv[2]) if len(sys.argv) > 2 else 10_000
R = int(sys.argv[3]) if len(sys.argv) > 3 else 5
spec = importlib.util.spec_from_file_location("cbkit._kernels_ab", old_path)
old = importlib.util.module_from_spec(spec)
sys.modules["cbkit._kernels_ab"] = old
spec.loader.exec_module(old)

def robots():
    out = {n: cbkit.load_robot(n) for n in ("cincinnati_t3", "bendix_aa_cnc", "unimate_2000", "ibm_7576_scara", "space_shuttle_rms")}
    for n in (6, 12, 48):
        out[f"chain{n}"] = cbkit.random_robot(1000 + n, n=n, types="RP")
    from cbkit.converters.example_robots import example_robot_urdf
    from cbkit.converters.urdf import from_urdf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out["solo12"] = from_urdf(example_robot_urdf("solo_description/robots/solo12.urdf"), floating=True)
    return out

def ops(K, chain, dchain, q, qd, qdd, robot):
    g, mp = robot.gravity, robot.payload
    return {
        "rnea tau": lambda: K.rnea(dchain, g, mp, q, qd, qdd, wrenches=False, threads=1),
        "rnea wrenches": lambda: K.rnea(dchain, g, mp, q, qd, qdd, wrenches=True, threads=1),
        "fk rates": lambda: K.fk_frames(chain, q, qd, qdd, False, threads=1),
        "fk links": lambda: K.fk_frames(chain, q, qd, qdd, True, threads=1),
        "poses": lambda: K.fk_frames(chain, q, qd, qdd, False, rates=False, threads=1),
        "M": lambda: K.mass_matrix(dchain, mp, q, threads=1),
        "FD crba": lambda: K.forward_dynamics(dchain, g, mp, q, qd, qdd, threads=1),
        "FD aba": lambda: K.articulated_body(dchain, g, mp, q, qd, qdd, threads=1),
    }

print(f"# A/B {old_path} (before) vs the working tree (after); N={N}, best of {R}, CPU time, 1 thread; load {os.getloadavg()}")
print("| robot | operation | before [us a state] | after | after / before |")
print("|---|---|---|---|---|")
ratios = []
ONLY_R = [x for x in os.environ.get("AB_ROBOTS", "").split(",") if x]
ONLY_O = [x for x in os.environ.get("AB_OPS", "").split(",") if x]
for name, robot in robots().items():
    if robot.coupled or (ONLY_R and name not in ONLY_R):
        continue
    chain, dchain = chain_arrays(robot), dynamics_chain(robot)
    n = N if robot.n < 40 else N // 4
    q, qd, qdd = (np.ascontiguousarray(a) for a in random_states(robot, n, 0))
    A, B = ops(old, chain, dchain, q, qd, qdd, robot), ops(new, chain, dchain, q, qd, qdd, robot)
    for op in A:
        if ONLY_O and op not in ONLY_O:
            continue
        a_fn, b_fn = A[op], B[op]
        a_fn(); b_fn()  # warm (compiles)
        ta, tb = [], []
        for _ in range(R):
            for fn, acc in ((a_fn, ta), (b_fn, tb), (b_fn, tb), (a_fn, ta)):
                t = time.process_time(); fn(); acc.append(time.process_time() - t)
        a, b = min(ta) / n * 1e6, min(tb) / n * 1e6
        ratios.append(b / a)
        print(f"| {name} | {op} | {a:.4g} | {b:.4g} | {b / a:.3f} |", flush=True)
r = np.array(ratios)
print(f"\n{len(r)} rows: geometric mean {np.exp(np.log(r).mean()):.3f}, median {np.median(r):.3f}, "
      f"min {r.min():.3f}, max {r.max():.3f}, rows above 1.03: {(r > 1.03).sum()}; load {os.getloadavg()}")
