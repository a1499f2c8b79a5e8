"""A persistent worker process for engine calls that can end a process.

Some engines stop the whole process on input they do not accept: Drake's C++ checks
(``DRAKE_DEMAND``) call ``abort()``, which no Python ``try`` catches (a robot named ``""``,
a joint whose velocity limit is negative, lower > upper limits), and PyBullet's URDF importer
ends it with a segmentation fault (a joint named ``""``). :func:`run_isolated` runs
a function in a worker process, started once (a fresh interpreter: no state shared with
the caller's threads, nothing of the caller's script run again) and reused for every call; a worker that dies becomes
an :class:`~cbkit.errors.EngineError` naming the signal and the engine's last line of
output (``engine crashed: SIGABRT: Failure at ...``), and the next call starts a new one.

:func:`~cbkit.validation.engines.load_engine` uses it as a cheap pre-check: an engine of
:data:`PRECHECKED` first loads the model in the worker (parse and finalize, where the
aborts happen), and only when the worker survives loads it in this process, where its
queries run at full speed. The worker's own standard output and error go to a temporary
file (read for the crash message), never to the user's terminal; the file is removed as
soon as the worker holds it open, so none is left in the temporary folder, whatever ends
the run (a killed parent, a pool worker that skips ``atexit``). A worker whose parent is
gone ends itself (a watchdog on the parent's pid): a killed run leaves no worker behind.
"""

from __future__ import annotations

import atexit
import os
import signal
import tempfile
import threading

from cbkit.errors import CBKitError, EngineError

__all__ = ["run_isolated", "PRECHECKED", "WorkerUnavailable", "worker_pid", "stop_worker"]

#: the engines that load a model in the worker before they load it in this process
PRECHECKED = frozenset({"drake", "pybullet"})

class WorkerUnavailable(RuntimeError):
    """No worker process can be started here (no interpreter can be run: resources, a
    sandbox): the caller goes on without isolation."""


_lock = threading.Lock()
_worker: "_Worker | None" = None


def _forget_parents_worker() -> None:
    """In a forked child (a ``multiprocessing`` pool's worker, say): the parent's worker
    and its socket are the parent's. Sharing them would cross the two processes' replies
    (each would read answers meant for the other), so the child starts its own on its first
    call. The inherited object is dropped, never closed: its ``close`` would wait on a
    process that is not the child's and remove the parent's log."""
    global _lock, _worker
    _lock = threading.Lock()  # another thread may have held it at the fork
    if _worker is not None:
        try:
            os.close(_worker.fd)  # the child's copy of the parent's log descriptor
        except OSError:
            pass
    _worker = None


os.register_at_fork(after_in_child=_forget_parents_worker)


class _Worker:
    """One worker process (a fresh interpreter: ``python -c``, so that nothing of the
    caller's script runs again in it, as ``multiprocessing``'s spawn would re-import the
    caller's main module) and a socket pair carrying pickled ``(fn, args)`` and replies."""

    def __init__(self):
        import socket
        import subprocess
        import sys
        from multiprocessing.connection import Connection

        fd, path = tempfile.mkstemp(prefix="cbkit-engine-worker-", suffix=".log")
        self.fd = fd  # the log, read through this descriptor: its name is removed at once
        ours, theirs = socket.socketpair()
        try:
            code = (f"import sys; sys.path[:0] = {[p for p in sys.path if p]!r}; "
                    f"from cbkit.validation.engines.isolated import _serve; _serve({theirs.fileno()}, {os.getpid()})")
            self.process = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL, stdout=fd, stderr=fd,
                                            pass_fds=(theirs.fileno(),), start_new_session=True, close_fds=True)
        except BaseException:
            ours.close()
            os.close(fd)
            raise
        finally:
            theirs.close()
            os.unlink(path)
        self.conn = Connection(ours.detach())

    @property
    def alive(self) -> bool:
        return self.process.poll() is None

    def call(self, fn, args: tuple, what: str):
        try:
            self.conn.send((fn, args))
            status, value = self.conn.recv()
        except (EOFError, OSError):
            raise EngineError(f"{what}: engine crashed: {self.crash()}") from None
        if status == "ok":
            return value
        raise EngineError(value)

    def crash(self) -> str:
        """Why the worker ended: the signal (or exit status) and its last line of output."""
        import subprocess

        try:
            code = self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            code = None
        if code is None:
            why = "the worker stopped answering"
        elif code < 0:
            try:
                why = f"{signal.Signals(-code).name} (signal {-code})"
            except ValueError:
                why = f"signal {-code}"
        else:
            why = f"the worker exited with status {code}"
        last = self.last_line()
        self.close()
        return why + (f": {last}" if last else "")

    def last_line(self) -> str:
        try:
            size = os.fstat(self.fd).st_size
            tail = os.pread(self.fd, 4096, max(0, size - 4096))
        except OSError:
            return ""
        lines = [ln.strip() for ln in tail.decode("utf-8", "replace").splitlines() if ln.strip()]
        return " ".join(lines[-1].split())[:300] if lines else ""

    def close(self) -> None:
        import subprocess

        try:
            self.conn.close()  # the worker reads the end of the pipe and returns
        except OSError:
            pass
        try:
            self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=5)
        try:
            os.close(self.fd)
        except OSError:
            pass


def _watch_parent(parent: int, every: float = 0.5) -> None:
    """End this process when ``parent`` is gone (this process re-parented): a thread, so
    that a worker busy in an engine's call when its caller is killed does not live on.
    (``PR_SET_PDEATHSIG`` would fire when the *thread* that started the worker ends.)"""
    import time

    def watch():
        while os.getppid() == parent:
            time.sleep(every)
        os._exit(1)

    threading.Thread(target=watch, name="cbkit-parent-watch", daemon=True).start()


def _serve(fd: int, parent: int | None = None) -> None:
    """The worker's loop: ``(fn, args)`` in, ``("ok", fn(*args))`` or ``("error",
    one line)`` out, until the pipe closes or ``parent`` ends. Its standard output and
    error are the log."""
    from multiprocessing.connection import Connection

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the caller's to handle; the pipe closing ends us
    if parent is not None:
        _watch_parent(parent)
    conn = Connection(fd)
    while True:
        try:
            fn, args = conn.recv()
        except (EOFError, OSError):
            return
        try:
            reply = ("ok", fn(*args))
        except CBKitError as exc:
            reply = ("error", exc.one_line())
        except Exception as exc:  # noqa: BLE001 - an engine's own exception type, reported as its failure
            reply = ("error", f"{type(exc).__name__}: {' '.join(str(exc).split())}")
        try:
            conn.send(reply)
        except (OSError, ValueError):
            return


def run_isolated(fn, *args, what: str = "engine"):
    """``fn(*args)`` in the worker process (module-level ``fn``, picklable arguments and
    result).

    Raises
    ------
    EngineError
        ``fn`` raised (its message), or the worker died (``{what}: engine crashed:
        SIGABRT (signal 6): <its last line of output>``); a new worker starts on the
        next call.
    """
    global _worker
    with _lock:
        if _worker is None:
            try:
                _worker = _Worker()
            except OSError as exc:  # no interpreter can be started (resources, a sandbox)
                raise WorkerUnavailable(str(exc)) from None
        worker = _worker
        try:
            return worker.call(fn, args, what)
        except EngineError:
            if not worker.alive:
                _worker = None
            raise
        except BaseException:  # interrupted mid-call: its answer would reach the next caller; start afresh
            worker.close()
            _worker = None
            raise


def worker_pid() -> int | None:
    """The worker's process id, or None when none runs."""
    with _lock:
        return None if _worker is None or not _worker.alive else _worker.process.pid


@atexit.register
def stop_worker() -> None:
    """End the worker (its temporary file with it); the next call starts a new one."""
    global _worker
    with _lock:
        if _worker is not None:
            _worker.close()
            _worker = None
