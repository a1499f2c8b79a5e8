"""The ``cbkit`` command line: one parser, its commands registered by their groups.

Units on the command line are the robot files' units: joint values in degrees (or
metres for a prismatic h), rates in deg/s (m/s), accelerations in deg/s^2 (m/s^2);
``--radians`` switches every angle to radians. Results are printed in SI units.
A bad file or argument prints one line on stderr and exits with status 2.

The groups: :mod:`cbkit.cli.models` (robots, table, draw, export-urdf, import-urdf,
import-dh), :mod:`cbkit.cli.analysis` (fk, dynamics, ik, sweep, spaces, simulate,
figures), :mod:`cbkit.cli.identify` (identify), :mod:`cbkit.cli.interactive` (app) and
:mod:`cbkit.validation.cli` (validate, compare, baseline, check, diff). Each has a ``register(sub)``; this module imports them
only inside :func:`build_parser`, which :func:`main` calls once it holds Ctrl-C, so that
an interrupt while numpy and the solver load also ends in one line and status 130.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from ..errors import CBKitError
from .exits import EXIT_FAIL, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE

__all__ = ["main", "build_parser", "console", "EXIT_OK", "EXIT_FAIL", "EXIT_USAGE"]

#: True when the process is the ``cbkit`` command itself (:func:`console`), not a caller of main()
CONSOLE = False


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        words = self.prog.split()
        command = "cbkit --help" if len(words) == 1 else f"cbkit {words[-1]} --help"
        self.exit(EXIT_USAGE, f"cbkit: error: {message} (see '{command}')\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``cbkit`` parser with every group's commands (imports numpy and the solver)."""
    import cbkit  # the version comes from the package metadata, read here, after main() holds Ctrl-C
    from cbkit.validation import cli as validation_commands

    from . import analysis, identify, interactive, models

    parser = _Parser(prog="cbkit", description="Kinematics and dynamics of robots in C-B notation (Donoso 1992).")
    parser.add_argument("--version", action="version", version=f"cbkit {cbkit.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for group in (models, analysis, identify, validation_commands, interactive):
        group.register(sub)
    return parser


def _library(filename: str) -> str:
    """The package a warning comes from ("matplotlib", "trimesh"), from its file's path."""
    parts = os.path.normpath(str(filename)).split(os.sep)
    for marker in ("site-packages", "dist-packages"):
        if marker in parts and parts.index(marker) + 1 < len(parts):
            return parts[parts.index(marker) + 1].removesuffix(".py")
    return os.path.basename(str(filename)).removesuffix(".py") or "python"


class _Once:
    """Prints each distinct line once on stderr (a library repeating itself says it once)."""

    def __init__(self):
        self.seen: set[str] = set()

    def __call__(self, line: str) -> None:
        if line not in self.seen:
            self.seen.add(line)
            print(line, file=sys.stderr)


def _show_warning(message, category, filename, lineno, file=None, line=None, *, say=None) -> None:
    """Every warning as one line on stderr: cbkit's own as they are, a library's named by
    its package and category (``cbkit: warning: matplotlib: UserWarning: ...``)."""
    from ..errors import CBKitWarning

    text = " ".join(str(message).split())[:500]
    say = say or (lambda s: print(s, file=sys.stderr))
    if issubclass(category, CBKitWarning):
        say(f"cbkit: warning: {text}")
    else:
        say(f"cbkit: warning: {_library(filename)}: {category.__name__}: {text}")


class _OneLineLog:
    """A logging handler for the libraries cbkit calls (yourdfpy, trimesh, matplotlib,
    urllib3...): a record of WARNING or above becomes one line, ``cbkit: warning:
    <logger>: <message>``, instead of Python's last-resort print of the raw text; lower
    levels stay quiet."""

    def __init__(self, say):
        import logging

        class Handler(logging.Handler):
            def emit(self, record):
                try:
                    text = record.getMessage()
                except Exception:  # a library's bad format string: its raw message
                    text = str(record.msg)
                say(f"cbkit: warning: {record.name.split('.')[0]}: {' '.join(text.split())[:500]}")

        self.handler = Handler(logging.WARNING)
        self.logging = logging

    def __enter__(self):
        self.logging.getLogger().addHandler(self.handler)
        return self

    def __exit__(self, *exc):
        self.logging.getLogger().removeHandler(self.handler)



#: the packages inside whose Python code a KeyboardInterrupt is not raised (it waits for
#: the code to return): numba and llvmlite compile and load machine code through LLVM, whose
#: objects an exception half-way leaves for ``ffi.close`` to abort the interpreter on
#: ("Fatal Python error: Aborted"); the engines' own Python layers hold C++ state alike
_HELD_IN = ("numba", "llvmlite", "pinocchio", "pydrake", "mujoco", "pybullet")


def _held_folders() -> tuple[str, ...]:
    """The source folders of those of :data:`_HELD_IN` imported so far (a package being
    imported counts: its module is in ``sys.modules`` with its ``__file__`` first)."""
    out = []
    for name in _HELD_IN:
        module = sys.modules.get(name)
        where = getattr(module, "__file__", None) if module is not None else None
        if where:
            out.append(os.path.dirname(os.path.abspath(where)) + os.sep)
    return tuple(out)


#: the import machinery's frames: an import in progress is held code too (a KeyboardInterrupt
#: half-way through a C extension's initialisation aborted the interpreter in nanobind's
#: "Critical nanobind error", and left rtree's library finder printing "unexpected error")
_IMPORTING = "<frozen importlib._bootstrap"


def _inside_held_code(frame) -> bool:
    """Whether ``frame`` or a frame that called it runs code of a :data:`_HELD_IN` package,
    or imports a module."""
    folders = _held_folders() + (_IMPORTING,)
    while frame is not None:
        if frame.f_code.co_filename.startswith(folders):
            return True
        frame = frame.f_back
    return False


class _Interrupts:
    """cbkit's SIGINT handler, while :func:`main` runs.

    A Ctrl-C raises KeyboardInterrupt where Python is, unless that is inside numba's or
    llvmlite's code (a kernel compiling or loading from the cache, an LLVM object being
    freed), an engine's (:data:`_HELD_IN`) or an import: then it is held, and delivered again every
    :attr:`RETRY` seconds (a SIGINT to the main thread, which runs this handler there)
    until it lands in code that may stop: the compile or the call finishes first,
    so no interrupt can leave LLVM half-done. It also remembers the interrupt even when a
    library swallows the KeyboardInterrupt it raises (then the command still exits 130
    instead of finishing as if nothing happened). One that lands in a finalizer (a
    ``__del__``, a weakref callback, the garbage collector), where Python can only print
    it as "Exception ignored" and drop it, is caught by :meth:`unraisable` (the
    ``sys.unraisablehook`` while :func:`main` runs) and delivered again, as a held one."""

    RETRY = 0.05

    def __init__(self):
        self.seen = False
        self.held = False
        self.closed = False
        self.retry = None
        self.previous_hook = sys.unraisablehook

    def __call__(self, signum, frame):
        self.seen = True
        if self.closed:  # main() is returning: its status already says interrupted
            return
        if _inside_held_code(frame):
            self.held = True
            self._again()
            return
        self.held = False
        raise KeyboardInterrupt

    def unraisable(self, info) -> None:
        """``sys.unraisablehook``: this handler's KeyboardInterrupt raised inside a
        finalizer is held and delivered again (nothing printed); anything else goes to
        the hook that was there before."""
        if isinstance(info.exc_value, KeyboardInterrupt) and not self.closed:
            self.held = True
            self._again()
            return
        self.previous_hook(info)

    def _again(self) -> None:
        """Start (once) the thread that delivers a held interrupt again until it lands."""
        import threading

        if self.retry is None:
            self.retry = threading.Thread(target=self._deliver, name="cbkit-held-interrupt", daemon=True)
            self.retry.start()

    def _deliver(self) -> None:
        import signal
        import threading
        import time

        main = threading.main_thread().ident
        while not self.closed:
            time.sleep(self.RETRY)
            if self.held and not self.closed:
                # a real signal (not _thread.interrupt_main): it also wakes a main thread
                # blocked in a system call (a sleep, a socket, a wait) once the held code returned
                signal.pthread_kill(main, signal.SIGINT)

    def close(self) -> None:
        """No more KeyboardInterrupt from this handler: a held one still on its way is let
        through this handler (which says nothing now), not the one restored after it."""
        self.closed = True
        if self.retry is not None:
            self.retry.join()
            (lambda: None)()  # a Python call: a signal the thread tripped runs this handler here


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cbkit`` command; returns the exit status.

    0 success, 1 a check or comparison failed, 2 bad input (one line on stderr naming the
    file, joint and key), 130 interrupted (files being written are left old or new).
    """
    import signal
    import threading
    import warnings

    interrupts = _Interrupts()
    previous = None
    try:  # from before the handler is ours: a Ctrl-C at main()'s first line is the same one line
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGINT, interrupts)
            sys.unraisablehook = interrupts.unraisable
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version, or a usage error (printed as one line)
            return exc.code if isinstance(exc.code, int) else EXIT_USAGE
        from . import first_run
        from .common import check_extras, robot_loads

        check_extras(getattr(args, "command", ""))  # a missing extra is said before anything compiles
        # the kernels this command needs, compiled now if this machine has none yet (and
        # its ROBOT loads: read a second time only then)
        if first_run.missing(getattr(args, "command", "")) and robot_loads(args):
            first_run.cli_hook(args)
        say = _Once()
        with warnings.catch_warnings(), _OneLineLog(say):
            warnings.showwarning = lambda *a, **k: _show_warning(*a, **k, say=say)
            status = args.func(args)
        if interrupts.seen:
            raise KeyboardInterrupt
        return status
    except KeyboardInterrupt:
        print("cbkit: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BaseException as exc:
        if interrupts.seen and not isinstance(exc, SystemExit):
            # a Ctrl-C that a library turned into another error (numpy's import: an
            # ImportError; an engine's import: "not installed"): it is the interrupt
            print("cbkit: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        return _failure(exc)
    finally:
        if previous is not None:
            interrupts.close()
            signal.signal(signal.SIGINT, previous)
            sys.unraisablehook = interrupts.previous_hook


def _failure(exc: BaseException) -> int:
    """The one line and the status of a command that failed (not interrupted)."""
    try:
        raise exc
    except CBKitError as exc:
        print(f"cbkit: error: {exc.one_line()}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # `cbkit ... | head`: the reader left; nothing more to say
        sys.stderr.close()
        return EXIT_USAGE
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"cbkit: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # a bug, not bad input: still one line, and the way to see more
        if os.environ.get("CBKIT_DEBUG"):
            raise
        print(f"cbkit: internal error: {type(exc).__name__}: {' '.join(str(exc).split())[:300]} "
              "(set CBKIT_DEBUG=1 for the traceback, and please report it)", file=sys.stderr)
        return EXIT_USAGE


def console() -> None:
    """The ``cbkit`` command's entry point: :func:`main`, its status the process's.

    An interrupted command has said so in its one line and left its files old or new;
    the process then ends at once (``os._exit``), as a terminal's Ctrl-C is expected to:
    the interpreter's orderly exit would join the threads that libraries leave behind (a
    process pool's manager and queue feeders, whose workers were just killed), and those
    print tracebacks of pipes closed under them (1 run in 10 of Ctrl-C into
    ``compare --jobs 2``).
    """
    global CONSOLE
    CONSOLE = True
    status = main()
    if status == EXIT_INTERRUPTED:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a reader gone, a stream closed: nothing more to say
                pass
        os._exit(status)
    sys.exit(status)


if __name__ == "__main__":  # pragma: no cover
    console()
