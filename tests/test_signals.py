"""The command line's Ctrl-C (cbkit.cli's SIGINT handler, ``_Interrupts``): an interrupted
command stops with one line and status 130 at any moment (starting, importing, computing,
writing a baseline), never half-way through a write, an import, a numba compile, a
protected package's code or a finalizer, and whatever a library turns the interrupt into.

The interrupts are real signals, sent to a subprocess (the test run itself never gets one).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

import cbkit

from tests.helpers import cli, T3


#: the victim of test_interrupting_a_baseline_update...: `cbkit validate --update-baseline`
#: in a process of its own, a real SIGINT from a timer at seeded moments, each outcome
#: written as JSON on stdout (the test's own process never receives a signal)
_BASELINE_VICTIM = r"""
import json, os, signal, sys
import numpy as np
from cbkit.cli import main
from cbkit.validation.regression import read_baseline_file

folder, runs = sys.argv[1], int(sys.argv[2])
names = ["ibm_7576_scara", "cincinnati_t3"]
argv = ["validate", *names, "--update-baseline", "--baseline-dir", folder, "--states", "1",
        "--engines", "pinocchio", "--no-progress", "--report", os.path.join(folder, "r")]
assert main(argv) == 0  # the old baselines (and, on a cold cache, the kernels compiled)
print("--- the interrupted runs ---", file=sys.stderr, flush=True)
old = {n: open(os.path.join(folder, n + ".json")).read() for n in names}
rng = np.random.default_rng(7)
signal.signal(signal.SIGALRM, lambda *a: os.kill(os.getpid(), signal.SIGINT))
late = []  # a timer that fired after main() returned (before the cancel): the harness's, not the command's
signal.signal(signal.SIGINT, lambda *a: late.append(1))  # this script's own; main() installs its own
statuses, problems = [], []
for _ in range(runs):
    # the first moments fall inside the baseline writes, the later ones anywhere
    signal.setitimer(signal.ITIMER_REAL, float(rng.uniform(0.0005, 0.25)))
    try:
        statuses.append(main(argv))
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    for n in names:
        path = os.path.join(folder, n + ".json")
        text = open(path).read()
        try:
            read_baseline_file(path)  # valid, never truncated
        except Exception as exc:
            problems.append(f"{n}: {exc}")
        if not (text == old[n] or '"format": "cbkit-baseline/1"' in text):
            problems.append(f"{n}: neither the old file nor a baseline")
    if [f for f in os.listdir(folder) if f.startswith(".") and f.endswith(".tmp")]:
        problems.append("a temporary file was left behind")
print(json.dumps({"statuses": statuses, "problems": problems}))
"""


@pytest.mark.slow
def test_interrupting_a_baseline_update_leaves_every_baseline_old_or_new(tmp_path):
    """Ctrl-C at 100 seeded moments of `cbkit validate --update-baseline` (a real SIGINT
    from a timer, in a subprocess so that no interrupt can reach the test run): every
    baseline is afterwards either the old file or the new one, and valid; the command
    exits 130 with one line; the process itself ends normally (no abort in LLVM)."""
    import json
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _BASELINE_VICTIM, str(tmp_path), "100"], capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-1500:])
    result = json.loads(proc.stdout.splitlines()[-1])
    statuses = result["statuses"]
    assert result["problems"] == []
    assert statuses.count(130) >= 50 and set(statuses) <= {0, 130}, statuses
    err = proc.stderr.split("--- the interrupted runs ---\n", 1)[1]
    other = [line for line in err.splitlines() if line and line != "cbkit: interrupted"]
    assert not other, "\n".join(other)[-3000:]


#: a package the CLI's SIGINT handler holds interrupts in (added to cbkit.cli._HELD_IN by
#: the test): a Ctrl-C during work() waits for it to end
_HELD_PACKAGE = """
import signal, time

def work(path):
    signal.raise_signal(signal.SIGINT)  # the handler runs at the loop's next turn: in this frame
    t = time.perf_counter()
    while time.perf_counter() - t < 0.3:
        pass
    open(path, "w").write("done")
"""


def _interrupted_command(body: str, *args: str) -> subprocess.CompletedProcess:
    """``cbkit robots`` in a fresh interpreter, its command replaced by ``body`` (Python
    code run with ``args`` in ``sys.argv[1:]``, in a function of ``args`` returning 0)."""
    import subprocess
    import sys
    import textwrap

    code = ("import sys\nfrom cbkit.cli import main, models\n"
            "def command(args):\n" + textwrap.indent(textwrap.dedent(body), "    ") + "\n    return 0\n"
            "models._cmd_robots = command\nsys.exit(main(['robots']))\n")
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)


def test_a_ctrl_c_inside_a_held_package_waits_for_its_code_to_return(tmp_path):
    """The handler holds a KeyboardInterrupt while any frame runs code of the packages it
    protects (numba, llvmlite, the engines; here a stand-in): the work ends, then the
    command stops with one line and 130."""
    (tmp_path / "heldpkg").mkdir()
    (tmp_path / "heldpkg" / "__init__.py").write_text(_HELD_PACKAGE)
    done = tmp_path / "done"
    r = _interrupted_command(f"""
        sys.path.insert(0, {str(tmp_path)!r})
        import heldpkg
        import cbkit.cli
        cbkit.cli._HELD_IN += ("heldpkg",)
        heldpkg.work({str(done)!r})
        import time
        time.sleep(600)  # the held interrupt lands here, waking the sleep (the run's timeout is 300 s)
        print("not interrupted")
    """)
    assert done.read_text() == "done", r.stderr
    assert (r.returncode, r.stdout, r.stderr) == (130, "", "cbkit: interrupted\n")


def test_a_ctrl_c_during_a_numba_compile_lets_the_compile_finish(tmp_path):
    """A real SIGINT at the start of a numba compile (from numba's own compile event):
    LLVM finishes the function (an interrupt half-way can abort the interpreter in
    llvmlite's ffi.close), then the command stops: one line, 130."""
    pytest.importorskip("numba", reason="numba is a core dependency; this interpreter lacks it")
    r = _interrupted_command("""
        import signal
        import numba
        from numba.core import event

        class Interrupt(event.Listener):
            def on_start(self, ev):
                signal.raise_signal(signal.SIGINT)

            def on_end(self, ev):
                print("compiled", flush=True)

        event.register("numba:compile", Interrupt())

        @numba.njit(cache=False)
        def f(x):
            return x * 2.0 + 1.0

        print(f(1.0), flush=True)
        import time
        time.sleep(600)
        print("not interrupted")
    """)
    # the compile ended; the held interrupt landed once it had (printing 3.0 or not yet)
    assert r.stdout.startswith("compiled\n") and "not interrupted" not in r.stdout, r.stdout
    assert (r.returncode, r.stderr) == (130, "cbkit: interrupted\n")


#: the module whose import, reported by ``python -X importtime`` on stderr as it ends,
#: marks each moment of `cbkit validate`
INTERRUPT_MARKERS = {
    "starting": "cbkit.__main__",                         # the entry module: the command line's modules import next
    "importing the kernels": "cbkit.model",               # main() holds Ctrl-C, then imports its modules
    "importing the engines": "cbkit.validation.engines",
    "computing": "numba",                                 # imported at the first compiled call of the checks
}


def _console_script() -> str:
    """The text of the script pip writes for the ``cbkit`` entry point of pyproject.toml."""
    import tomllib

    module, function = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
                                      )["project"]["scripts"]["cbkit"].split(":")
    return f"import re\nimport sys\nfrom {module} import {function}\nsys.exit({function}())"


def _imported(line: str) -> str:
    """The module an ``-X importtime`` line names ("" for other lines)."""
    return line.rsplit("|", 1)[-1].strip() if line.startswith("import time:") else ""


@pytest.mark.parametrize("moment", sorted(INTERRUPT_MARKERS))
def test_ctrl_c_while_the_command_starts_or_runs_is_one_line_and_130(tmp_path, moment):
    """A subprocess smoke test: SIGINT once the command shows it has reached a moment
    (its stderr names the module it just imported, not a delay), whatever the machine's
    speed. The command is this installation's: the interpreter running the tests, running
    the console script's text (the script pip writes for the entry point in pyproject.toml,
    not whatever ``cbkit`` is first on PATH)."""
    import signal
    import subprocess
    import sys
    import threading

    marker = INTERRUPT_MARKERS[moment]
    p = subprocess.Popen([sys.executable, "-X", "importtime", "-c", _console_script(),
                          "validate", "ibm_7576_scara", "--states", "50", "--engines", "pinocchio",
                          "--no-progress", "--report", str(tmp_path / "r")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    chunks: list[bytes] = []
    seen = threading.Event()

    def read():
        pending = b""
        while data := os.read(p.stderr.fileno(), 65536):
            chunks.append(data)
            *done, pending = (pending + data).split(b"\n")
            if any(_imported(line.decode(errors="replace")) == marker for line in done):
                seen.set()
        seen.set()  # the end of the stream: nothing more to wait for

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert seen.wait(120), "the command never reached the moment"
    p.send_signal(signal.SIGINT)
    p.stdout.read()
    p.wait(timeout=120)
    reader.join(timeout=10)
    err = b"".join(chunks).decode(errors="replace")
    imported = [_imported(line) for line in err.splitlines()]
    assert marker in imported, err[-500:]
    assert p.returncode == 130, (p.returncode, err[-500:])
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("import time:")]
    assert "Traceback" not in err and lines[-1] == "cbkit: interrupted", lines[-5:]


_FINALIZER_VICTIM = r"""
import os, signal, sys, time
from cbkit.cli import _Interrupts

interrupts = _Interrupts()
signal.signal(signal.SIGINT, interrupts)
sys.unraisablehook = interrupts.unraisable

class Dies:
    def __del__(self):  # the Ctrl-C lands inside a finalizer, where Python can only drop it
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)

try:
    Dies()
    time.sleep(5)  # the interrupt, delivered again, lands here
    print("finished as if nothing happened")
except KeyboardInterrupt:
    print("interrupted")
finally:
    interrupts.close()
"""


def test_a_ctrl_c_inside_a_finalizer_is_delivered_again_not_printed_and_dropped():
    """A SIGINT that lands in a ``__del__`` (or a weakref callback) would be printed as
    'Exception ignored in ...' with a traceback and lost; the CLI's handler holds it and
    delivers it again outside: the command still stops, and nothing is printed."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _FINALIZER_VICTIM], capture_output=True, text=True, timeout=120)
    assert (proc.returncode, proc.stdout.strip(), proc.stderr) == (0, "interrupted", ""), proc.stderr[-1500:]


_LEFT_BEHIND = """
import sys, threading, time
import cbkit.cli as cli

def noisy():  # a library's thread that prints as the interpreter joins it at exit
    time.sleep(0.3)
    print("a library's thread printed at exit", file=sys.stderr)

threading._register_atexit(lambda: threading.Thread(target=noisy).start())
cli.main = lambda argv=None: (print("cbkit: interrupted", file=sys.stderr), cli.EXIT_INTERRUPTED)[1]
cli.console()
"""


def test_an_interrupted_command_ends_without_the_interpreters_exit_hooks():
    """After its one line, an interrupted command ends at once: threads that libraries
    left (a process pool's manager and queue feeders, its workers just killed) are not
    joined, so nothing of theirs is printed (Ctrl-C into ``compare --jobs 2`` printed
    'Bad file descriptor' tracebacks 1 run in 10). A finished command exits as usual."""
    import sys

    proc = subprocess.run([sys.executable, "-c", _LEFT_BEHIND], capture_output=True, text=True, timeout=120)
    assert (proc.returncode, proc.stderr) == (130, "cbkit: interrupted\n"), proc.stderr[-1500:]
    finished = _LEFT_BEHIND.replace("cli.EXIT_INTERRUPTED)[1]", "cli.EXIT_OK)[1]")
    proc = subprocess.run([sys.executable, "-c", finished], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "printed at exit" in proc.stderr, proc.stderr[-1500:]


_IMPORT_VICTIM = """
import os, signal, sys, time
sys.path.insert(0, sys.argv[1])
from cbkit.cli import _Interrupts
interrupts = _Interrupts()
signal.signal(signal.SIGINT, interrupts)
try:
    import slow_extension  # its body sends SIGINT, then goes on for a while
    where = "after the import: none raised"
except KeyboardInterrupt:
    where = "finished" if "slow_extension" in sys.modules and sys.modules["slow_extension"].DONE else "half-way"
try:
    time.sleep(2)  # the held interrupt, delivered again once the import returned
except KeyboardInterrupt:
    where += ", then raised"
interrupts.close()
print(where)
"""


def test_a_ctrl_c_during_an_import_waits_for_the_import_to_finish(tmp_path):
    """A SIGINT that lands while a module imports is held until the import returns (a
    KeyboardInterrupt half-way through a C extension's initialisation aborted the app's
    start in nanobind, 'Critical nanobind error', 1 soak run in 10), then delivered."""
    import sys

    (tmp_path / "slow_extension.py").write_text(
        "import os, signal, time\nos.kill(os.getpid(), signal.SIGINT)\n"
        "for _ in range(20):\n    time.sleep(0.01)\nDONE = True\n")
    proc = subprocess.run([sys.executable, "-c", _IMPORT_VICTIM, str(tmp_path)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "after the import: none raised, then raised", (
        proc.stdout, proc.stderr[-1500:])


@pytest.mark.parametrize("turned_into", ["ImportError", "EngineError", "RuntimeError"])
def test_a_ctrl_c_a_library_turns_into_another_error_is_still_an_interrupt(monkeypatch, turned_into):
    """numpy's import turns a Ctrl-C into an ImportError, an engine's import wrapper into
    'drake: not installed': the command says it was interrupted, status 130."""
    import signal
    import time

    import cbkit.cli.analysis as analysis

    def interrupted_import(args):
        try:
            signal.raise_signal(signal.SIGINT)
            time.sleep(1)
        except KeyboardInterrupt:
            if turned_into == "ImportError":
                raise ImportError("numpy: the C extensions failed to import") from None
            if turned_into == "EngineError":
                raise cbkit.EngineError("drake: not installed") from None
            raise RuntimeError("swallowed") from None
        return 0

    monkeypatch.setattr(analysis, "_cmd_fk", interrupted_import)
    r = cli(["fk", T3])
    assert r.returncode == 130 and r.stderr == "cbkit: interrupted\n", r.stderr
