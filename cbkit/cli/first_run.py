"""The first run on a machine: say that the compiled kernels are being built, build only
those a command uses, with a progress bar, before the command starts.

numba compiles cbkit's kernels on first use and caches the machine code on disk
(``cache=True``: ``__pycache__`` next to the sources, or ``NUMBA_CACHE_DIR``); a cache
entry is keyed by the function's bytecode, its source file's time stamp and this
machine's CPU (numba's ``codegen.magic_tuple()``: target triple, CPU name and features),
so a cache built elsewhere is never used here. Importing cbkit compiles nothing.

:func:`prepare` looks at numba's own cache index of each kernel a command needs
(:func:`cached`): a kernel with no entry for this machine and this source is compiled
now, group by group ("inverse dynamics", ...) by a small call of the public function, so
that the command itself then only loads. The groups compile in parallel, one process a
core (numba compiles on one core; ``CBKIT_COMPILE_WORKERS=1`` keeps them in this
process). A kernel found cached costs nothing here. The estimate printed is the measured
CPU seconds of the groups, scheduled on those processes, times the share of a core each
worker gets on the loaded machine and the compile's own growth under load (:func:`_slowdown`). The ``cbkit`` command announces
the compile on stderr; :func:`cbkit.cli.main` called from Python with stderr captured
compiles without a word (:func:`_announce`).

The kernels of each group, and what each command uses, are listed in :data:`GROUPS` and
:data:`COMMANDS`; the seconds in :data:`GROUPS` are measured compile times (CPU seconds on
this project's 2-core machine, idle, numba 0.68, with a worker process's start), for the
estimate printed.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

__all__ = ["GROUPS", "COMMANDS", "cached", "missing", "missing_groups", "prepare", "cli_hook"]


def _fk():
    import cbkit

    r, q = _robot()
    cbkit.forward_kinematics(r, q, q, q)
    cbkit.forward_kinematics(r, q, q, q).link_frames  # noqa: B018 (the frames of the links, same kernel)
    cbkit.forward_kinematics(r, q, outputs=("frames",))  # poses alone: their own kernel
    cbkit.jacobian(r, q, frame=3)  # one frame's pose and Jacobian: the one-frame kernel
    cbkit.jacobian(r, q[0], frame=3)  # and its lean single state


def _id():
    import cbkit

    r, q = _robot()
    cbkit.inverse_dynamics(r, q, q, q)
    cbkit.rnea(r, q, q, q)  # tau alone: the joint-frame pass
    cbkit.inverse_dynamics(r, q[0], q[0], q[0])  # the lean single-state paths: with the wrenches
    cbkit.rnea(r, q[0], q[0], q[0])  # and tau alone
    import numpy as np

    u = cbkit.load_robot("unimate_2000")  # S joints: tau alone in the base frame
    x = np.tile(u.home, (2, 1))
    cbkit.rnea(u, x, x, x)


def _crba():
    import cbkit

    r, q = _robot()
    cbkit.mass_matrix(r, q)


def _fd():
    import numpy as np

    import cbkit

    r, q = _robot()
    cbkit.forward_dynamics(r, q, q, q)  # R, P, F joints on a fixed root: the joint-frame ABA
    cbkit.forward_dynamics(r, q, q, q, algorithm="crba")  # the CRBA and Cholesky (mimic joints, near-singular states)
    u = cbkit.load_robot("unimate_2000")  # S joints: the base-frame ABA
    x = np.tile(u.home, (2, 1))
    cbkit.forward_dynamics(u, x, x, x)


def _deriv():
    import cbkit

    r, q = _robot()
    cbkit.rnea_derivatives(r, q, q, q)  # the batch's kernel (the forward dynamics' too: one kernel)
    cbkit.rnea_derivatives(r, q[0], q[0], q[0])  # and its lean single state


def _ik():
    import cbkit

    r, q = _robot()  # one target: the serial kernel, as `cbkit ik` uses
    cbkit.inverse_kinematics(r, cbkit.forward_kinematics(r, q[:1], backend="numpy").frames[:, -1], seeds=1,
                             max_iterations=2)


def _robot():
    import numpy as np

    import cbkit

    r = cbkit.load_robot("cincinnati_t3")
    return r, np.tile(r.home, (2, 1))


def _kernel_functions(names: tuple[str, ...]):
    """The Python functions behind kernels named ``module:function``."""
    import importlib

    out = []
    for name in names:
        module, _, attr = name.partition(":")
        mod = importlib.import_module(module)
        obj = getattr(mod, attr)
        out.append(getattr(obj, "py_func", obj))  # a dispatcher's, or a lean entry's not compiled yet
    return out


#: group -> (what it is, the kernels it compiles, its warm-up call, CPU seconds to compile on
#: an idle machine, the worker's start and imports included: about 1.5 s)
GROUPS: dict[str, tuple[str, tuple[str, ...], Callable[[], None], float]] = {
    "fk": ("forward kinematics", ("cbkit._kernels:_fk_range", "cbkit._kernels:_poses_range",
                                  "cbkit._ik_kernels:frames_range", "cbkit._frame_kernels:frame_one_py"), _fk, 10.0),
    # (fk: 7 s idle before the one-frame kernels; those measured ~12 s alone at a load of 7, about
    # 3 s idle by _slowdown's model)
    "id": ("inverse dynamics", ("cbkit._kernels:_rnea_range", "cbkit._kernels:_rnea_local_one",
                                "cbkit._kernels:_rnea_local_range", "cbkit._kernels:rnea_one",
                                "cbkit._kernels:rnea_tau_one", "cbkit._kernels:_one_state", "cbkit._kernels:_rnea_tau_range"),
           _id, 10.0),
    "crba": ("mass matrix", ("cbkit._kernels:_crba_range",), _crba, 9.0),
    "fd": ("forward dynamics", ("cbkit._kernels:_aba_range", "cbkit._kernels:_aba_local_range",
                                "cbkit._kernels:_crba_fd_range"), _fd, 16.0),
    "ik": ("inverse kinematics", ("cbkit._ik_kernels:ik_range",), _ik, 10.0),
    "deriv": ("derivatives of the dynamics", ("cbkit._deriv_kernels:deriv_range", "cbkit._deriv_kernels:_deriv_one"),
              _deriv, 25.0),
}

_DYNAMICS = ("fk", "id", "crba", "fd")
#: command -> the groups it uses (a command not listed compiles nothing ahead)
COMMANDS: dict[str, tuple[str, ...]] = {
    "validate": _DYNAMICS, "compare": _DYNAMICS, "check": _DYNAMICS, "baseline": _DYNAMICS,
    "fk": ("fk",), "dynamics": ("fk", "id"), "simulate": ("fk", "fd", "crba"), "sweep": ("fk", "id"),
    "spaces": ("fk",), "ik": ("ik",), "figures": _DYNAMICS, "app": ("fk", "id", "ik"),
}


def cached(function) -> bool:
    """Whether numba's disk cache holds a compiled version of the kernel ``function``
    (its Python function) for this machine and its current source (numba's index: the
    key's CPU tuple and bytecode hash, the index's source stamp)."""
    from numba.core.caching import FunctionCache
    from numba.core.registry import cpu_target

    try:
        cache = FunctionCache(function)
    except RuntimeError:  # no place to cache (read-only install without NUMBA_CACHE_DIR)
        return False
    index = cache._cache_file._load_index()  # {} when absent, of another numba, or stale
    here = cache._index_key(None, cpu_target.target_context.codegen())[1:]
    return any(key[1:] == here for key in index)


def missing(command: str) -> list[str]:
    """The groups of ``command`` with a kernel not yet compiled on this machine."""
    try:
        import numba
    except ImportError:
        return []
    if numba.config.DISABLE_JIT:  # nothing is compiled: the kernels run as Python
        return []
    return missing_groups(COMMANDS.get(command, ()))


#: how much a compile's own CPU seconds grow per other runnable process (numba's compiler
#: is memory-bound Python: caches and memory bandwidth are shared too), fitted to two
#: measured first runs on this project's 2-core machine (docs/performance.md, "The first run")
CONTENTION = 0.3


def _slowdown(workers: int = 1) -> float:
    """How many times its idle CPU seconds a compile takes now, on ``workers`` processes:
    each runnable process gets an equal share of the cores, a worker ``cores / (others +
    workers)`` of one (``others``: the 1-minute load average less this process, which
    sleeps while the workers compile), and under that load the compile itself needs
    ``CONTENTION * others`` times its CPU seconds (each factor at least 1; numba compiles
    on one core)."""
    import os

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    try:
        others = max(0.0, os.getloadavg()[0] - 1.0)
    except OSError:  # no load average on this platform
        return 1.0
    return max(1.0, (others + workers) / cores) * max(1.0, CONTENTION * others)


def estimate(groups, workers: int) -> float:
    """The wall seconds compiling ``groups`` on ``workers`` processes is expected to take
    now: their CPU seconds (:data:`GROUPS`) scheduled as :func:`_compile_in_processes`
    runs them, times :func:`_slowdown` (the machine's load)."""
    return _schedule([GROUPS[g][3] for g in groups], workers) * _slowdown(workers)


def prepare(command: str, stream=None, progress: bool = True, notice: bool = True) -> float:
    """Compile, before ``command`` runs, the kernels it uses that this machine has not
    compiled yet, saying so on ``stream`` (stderr): one line with the estimate, then a
    progress bar over the groups, then the time taken (nothing said when ``notice`` is
    false). Returns the seconds spent (0 when all were cached)."""
    todo = missing(command)
    if not todo:
        return 0.0
    stream = sys.stderr if stream is None else stream
    progress = progress and notice
    workers = _workers(len(todo))
    expected = estimate(todo, workers)
    if notice:
            print(f"cbkit: compiling cbkit's kernels for this machine, once: about {expected:.0f} s "
              f"({', '.join(GROUPS[g][0] for g in todo)}; later runs load them from numba's cache)", file=stream,
              flush=True)
    from tqdm import tqdm

    start = time.perf_counter()
    bar = tqdm(total=len(todo), desc="compiling", unit="group", file=stream, disable=not progress, leave=False)
    if workers > 1:
        _compile_in_processes(todo, workers, bar)
    for group in missing_groups(todo) if workers > 1 else todo:  # what no worker left cached: here
        bar.set_postfix_str(GROUPS[group][0])
        GROUPS[group][2]()
        bar.update(1)
    bar.close()
    spent = time.perf_counter() - start
    if notice:
        print(f"cbkit: kernels compiled in {spent:.0f} s", file=stream, flush=True)
    return spent


def missing_groups(groups) -> list[str]:
    """Those of ``groups`` with a kernel not yet in numba's cache for this machine."""
    return [g for g in groups if not all(cached(f) for f in _kernel_functions(GROUPS[g][1]))]


def _workers(groups: int) -> int:
    """Processes to compile ``groups`` groups in: one a core (numba compiles on one), at
    most one a group; ``CBKIT_COMPILE_WORKERS`` overrides (1: all in this process)."""
    import os

    value = os.environ.get("CBKIT_COMPILE_WORKERS", "").strip()
    cores = int(value) if value.isdigit() and int(value) > 0 else (len(os.sched_getaffinity(0))
                                                                  if hasattr(os, "sched_getaffinity")
                                                                  else os.cpu_count() or 1)
    return max(1, min(cores, groups))


def _schedule(costs: list[float], workers: int) -> float:
    """The wall seconds of compiling groups of these CPU ``costs`` on ``workers`` processes,
    the largest first, each to the first free worker (what :func:`_compile_in_processes` does)."""
    free = [0.0] * workers
    for c in sorted(costs, reverse=True):
        k = free.index(min(free))
        free[k] += c
    return max(free)


def _compile_in_processes(todo: list[str], workers: int, bar) -> None:
    """Compile the groups in ``todo`` in up to ``workers`` fresh interpreters at once (numba
    compiles on one core; each process writes its kernels into numba's cache, whose files
    it writes by a rename, so processes never see each other's halves), the most expensive
    first. A worker that fails leaves its group to this process. Ctrl-C ends the workers."""
    import os
    import subprocess

    order = sorted(todo, key=lambda g: -GROUPS[g][3])
    running: list[tuple[str, subprocess.Popen]] = []
    env = dict(os.environ, CBKIT_COMPILE_WORKERS="1")
    try:
        while order or running:
            while order and len(running) < workers:
                group = order.pop(0)
                warm = GROUPS[group][2]  # a module-level function: the worker imports it by name
                code = f"import importlib; importlib.import_module({warm.__module__!r}).{warm.__name__}()"
                running.append((group, subprocess.Popen([sys.executable, "-c", code], env=env,
                                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)))
                bar.set_postfix_str(", ".join(GROUPS[g][0] for g, _ in running))
            time.sleep(0.2)
            for item in [r for r in running if r[1].poll() is not None]:
                running.remove(item)
                if item[1].returncode == 0:
                    bar.update(1)
                bar.set_postfix_str(", ".join(GROUPS[g][0] for g, _ in running))
    finally:
        for _, proc in running:  # interrupted: no worker outlives the command
            proc.kill()
            proc.wait()


def cli_hook(args) -> None:
    """The CLI's call, after parsing and before the command: :func:`prepare` for the
    command in ``args`` (nothing for a command that uses no kernels). The command line
    calls it once the command's ROBOT has loaded, so that a robot that does not load is
    the one-line error at once, not after a minute of compiling."""
    command = getattr(args, "command", None)
    if command in COMMANDS:
        prepare(command, progress=not getattr(args, "no_progress", False), notice=_announce())


def _announce() -> bool:
    """Whether the compile is announced on stderr: for the ``cbkit`` command itself (a
    terminal or a CI log) or a terminal; not when :func:`cbkit.cli.main` is called from
    Python with stderr captured (a test counting the lines a command printed, a script),
    whose output is then the command's alone whether or not this machine had compiled."""
    from .. import cli

    try:
        tty = sys.stderr.isatty()
    except (AttributeError, ValueError):  # a replaced or closed stream
        tty = False
    return cli.CONSOLE or tty
