"""`cbkit compare FILE... --jobs N`: the speed-up of the process pool on 20 files.

The files: the eight probe URDFs, the five thesis robots and seven seeded random chains
exported to URDF. Each is compared whole (every link, since the exported files branch at
the payload) at 100 states by every installed engine, with --jobs 1 and --jobs 2 (and more
with --max-jobs); prints the wall times and the speed-up.

    python benchmarks/compare_many.py [--states 100] [--max-jobs 2]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import cbkit
from cbkit.converters.urdf import to_urdf
from cbkit.validation.compare import compare_many
from cbkit.validation.probes import PROBES, probe_path


def files(folder: Path) -> list[Path]:
    out = []
    for p in PROBES:
        out.append(folder / f"probe_{p.name}.urdf")
        shutil.copy(probe_path(p.name), out[-1])
    for name in cbkit.bundled_robots():
        out.append(folder / f"{name}.urdf")
        out[-1].write_text(to_urdf(cbkit.load_robot(name)))
    for seed in range(20 - len(out)):
        out.append(folder / f"random_{seed}.urdf")
        out[-1].write_text(to_urdf(cbkit.random_robot(seed, types="RPSF")))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=100)
    ap.add_argument("--max-jobs", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sources = files(Path(tmp))
        times = {}
        for jobs in range(1, args.max_jobs + 1):
            t = time.perf_counter()
            rows = compare_many(sources, jobs=jobs, progress=False, states=args.states, whole=True)
            times[jobs] = time.perf_counter() - t
            print(f"--jobs {jobs}: {len(rows)} files in {times[jobs]:.1f} s ({sum(r['agree'] for r in rows)} agree)")
        for jobs in range(2, args.max_jobs + 1):
            print(f"speed-up --jobs {jobs} over --jobs 1: {times[1] / times[jobs]:.2f}x")


if __name__ == "__main__":
    main()
