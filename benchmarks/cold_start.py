"""Cold start against warm: the first ``cbkit validate`` with an empty numba cache, then
the same command again, in one session, on this machine.

The cold run points ``NUMBA_CACHE_DIR`` at a new empty folder (nothing compiled on this
machine: what a fresh clone sees), the warm run at the same folder after it. Prints each
run's wall time, the CPU seconds of the command and its children, what the cold run wrote
on stderr before the progress bar (the compile notice), and the issue-21 target (cold
within 30 s of warm), met or missed. The machine is shared: timings are noisy; the CPU
seconds are the steadier number.

Run: ``python benchmarks/cold_start.py [-- extra validate arguments]``.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run(args, cache: Path, report: Path) -> tuple[float, float, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "cbkit.cli", "validate", "--report", str(report), *args], env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode not in (0, 1):
        sys.exit(f"cbkit validate failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return wall, cpu, proc.stderr


def main() -> None:
    extra = sys.argv[1:]
    with tempfile.TemporaryDirectory(prefix="cbkit-cold-") as tmp:
        cache, report = Path(tmp) / "numba-cache", Path(tmp) / "report"
        cold = run(extra, cache, report)
        warm = run(extra, cache, report)
    notice = [line for line in cold[2].replace("\r", "\n").splitlines() if line.startswith("cbkit:")]
    print("cold run's notice:\n  " + "\n  ".join(notice or ["(none)"]))
    print("\n| run | wall [s] | CPU [s] |\n|---|---|---|")
    print(f"| cold (empty numba cache) | {cold[0]:.1f} | {cold[1]:.1f} |")
    print(f"| warm (same cache) | {warm[0]:.1f} | {warm[1]:.1f} |")
    diff = cold[0] - warm[0]
    print(f"\ncold - warm: {diff:.1f} s wall, {cold[1] - warm[1]:.1f} s CPU; target <= 30 s: "
          f"{'met' if diff <= 30 else 'missed'}")


if __name__ == "__main__":
    main()
