"""Files cbkit writes: complete or absent, never half-written."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

__all__ = ["file_kind", "write_text_atomic", "write_bytes_atomic", "save_figure_atomic", "read_regular_file", "carries_mark",
           "MAX_MODEL_BYTES"]

#: the largest robot file, URDF or DH table cbkit reads (32 MiB; the largest URDF of
#: example-robot-data is 0.2 MB): a bigger one is refused before it is read
MAX_MODEL_BYTES = 32 * 2**20


def file_kind(mode: int) -> str:
    """What a path that is not a regular file is, in words ('a folder', 'a pipe (FIFO)', ...),
    from its ``st_mode``: the messages that refuse it name it."""
    import stat

    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a pipe (FIFO)"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def read_regular_file(path, what: str = "file", limit: int = MAX_MODEL_BYTES) -> bytes:
    """The bytes of a file a user gave (a robot file, a URDF, a DH table, a baseline).

    Only a regular file (through links) is read: a pipe would hang, ``/dev/zero`` would
    never end, a device or /proc entry is no model. A file larger than ``limit`` bytes
    is refused before it is read (and one that grows past it while read).

    Raises
    ------
    InputError
        Naming the file: not a regular file (what it is), larger than the limit
        (:data:`MAX_MODEL_BYTES` by default), or unreadable.
    """
    import stat

    from .errors import InputError

    label = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))  # a FIFO: no wait for a writer
    except OSError as exc:
        raise InputError(f"{label}: cannot read: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{label}: {file_kind(st.st_mode)}, not a regular file; cbkit reads a {what} from a "
                             "regular file only")
        if os.path.realpath(path).startswith(_SPECIAL_ROOTS):
            raise InputError(f"{label}: a file of the kernel's (/proc, /sys), not a {what}")
        if st.st_size > limit:
            raise InputError(f"{label}: {st.st_size:,} bytes; a {what} is at most {limit:,} bytes (MAX_MODEL_BYTES)")
        chunks, size = [], 0
        while chunk := os.read(fd, 1 << 20):
            chunks.append(chunk)
            size += len(chunk)
            if size > limit:
                raise InputError(f"{label}: more than {limit:,} bytes; a {what} is at most {limit:,} bytes "
                                 "(MAX_MODEL_BYTES)")
        return b"".join(chunks)
    except OSError as exc:
        raise InputError(f"{label}: cannot read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def _mode(path: Path) -> int:
    """The permissions a plain ``open(path, "w")`` would leave: the file's own when it
    exists, else 0o666 less the umask."""
    try:
        return path.stat().st_mode & 0o777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to a temporary file beside ``path``, then rename it over
    ``path``: an interrupted or failed write leaves the old file, or none. A symbolic link
    at ``path`` is kept and the file it points to written so; a device or a pipe is
    written directly, never replaced (see :func:`write_bytes_atomic`)."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def save_figure_atomic(fig, path) -> Path:
    """``fig.savefig`` (format from the suffix), complete or not at all."""
    import io

    import warnings

    path = Path(path)
    buf = io.BytesIO()
    with warnings.catch_warnings():  # a robot named in a script the font lacks: boxes, not warnings
        warnings.filterwarnings("ignore", message="Glyph .* missing from font")
        fig.savefig(buf, format=path.suffix.lstrip(".").lower() or "png")
    return write_bytes_atomic(path, buf.getvalue())


def _through_proc(path: str) -> tuple[bool, int | None]:
    """Whether following ``path``'s symbolic links passes through /proc (``/dev/stdout``,
    ``/dev/fd/1``, ``/proc/self/fd/1``: a file a shell opened for a process), and the
    number of this process's open file it names, if it does."""
    import re

    p = os.path.abspath(path)
    mine = (f"/proc/self/fd/", f"/proc/{os.getpid()}/fd/", f"/proc/thread-self/fd/")
    for _ in range(40):
        folder = os.path.realpath(os.path.dirname(p))
        if folder.startswith(_SPECIAL_ROOTS):
            number = re.fullmatch(r"(\d+)", os.path.basename(p))
            own = folder + "/" in mine or re.fullmatch(rf"/proc/{os.getpid()}/task/\d+/fd", folder)
            return True, int(number.group(1)) if number and own else None
        if not os.path.islink(p):
            return False, None
        p = os.path.normpath(os.path.join(os.path.dirname(p), os.readlink(p)))
    return False, None


def _write_fd(fd: int, data: bytes) -> None:
    """Write all of ``data`` to an open file of this process (after what Python holds for
    it), at its own offset: ``-o /dev/stdout`` after ``>`` or ``>>`` or in a pipeline."""
    import sys

    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None and stream.fileno() == fd:
                stream.flush()
        except (OSError, ValueError, AttributeError):  # a stream without a file (a test's StringIO)
            pass
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


#: trees of the kernel's own files: nothing cbkit writes belongs there
_SPECIAL_ROOTS = ("/proc/", "/sys/")


def _write_directly(path: Path, data: bytes) -> None:
    """Write to a character device or a pipe (what the user named, not a file to replace):
    a pipe without a reader is an error, not a wait."""
    import errno

    try:
        fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        if exc.errno == errno.ENXIO:  # a FIFO nobody reads
            raise OSError(errno.ENXIO, "a pipe with no reader; cbkit does not wait for one", str(path)) from None
        raise
    try:
        os.set_blocking(fd, True)
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
    finally:
        os.close(fd)


def write_bytes_atomic(path, data: bytes) -> Path:
    """As :func:`write_text_atomic`, for bytes.

    Where ``path`` leads decides how it is written:

    * a regular file, or nothing: a temporary file beside it is renamed over it (complete
      or absent);
    * a symbolic link to a regular file (or to nothing yet): the link itself is replaced
      by the new file, so; the file it pointed to keeps its bytes (a link placed in a
      report folder never makes cbkit write over a file elsewhere);
    * a character device or a pipe (``/dev/null``, a terminal, ``/dev/stdout`` of a
      pipeline, a FIFO with a reader), directly or through links: written directly, not
      atomically (nothing there can be half a file), never renamed over; a FIFO with no
      reader is an error, not a wait;
    * a link to one of this process's open files (``/dev/stdout``, ``/dev/fd/N``,
      ``/proc/self/fd/N``; ``cbkit ... -o /dev/stdout > out.json``): written to that
      open file at its own offset (after what Python buffered for it), into the file the
      shell opened (its ``>`` or ``>>``); the link is never replaced;
    * a folder, a block device, a socket, or a file under /proc or /sys: refused.

    Raises
    ------
    OSError
        ``path`` is refused (above), or cannot be written (``/dev/full``: no space).
    """
    import errno
    import stat

    path = Path(path)
    try:
        st = os.stat(path)  # what the links lead to
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    through_proc, own_fd = _through_proc(str(path)) if st is not None else (False, None)
    if own_fd is not None:  # this process's stdout (or another of its files): written at its offset
        _write_fd(own_fd, data)
        return path
    if st is not None and (stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode)):
        _write_directly(path, data)
        return path
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise OSError(errno.EINVAL, "not a regular file; cbkit writes files only", str(path))
    resolved = os.path.realpath(path)
    if resolved.startswith(_SPECIAL_ROOTS) or resolved in ("/proc", "/sys"):
        raise OSError(errno.EINVAL, "a file of the kernel's (/proc, /sys); cbkit does not write there", str(path))
    if through_proc:  # another process's open file
        _write_directly(path, data)
        return path
    # a regular file, nothing, or a link to either: the name itself is replaced (a link
    # included, never written through); its folder's links are followed
    target = Path(os.path.realpath(path.parent)) / path.name
    with _interrupts_deferred():
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.chmod(tmp, _mode(target))  # mkstemp makes it private; give it what a plain write would
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    return path


@contextmanager
def _interrupts_deferred():
    """Hold Ctrl-C and SIGTERM back while a file is created, written and renamed: a
    signal between ``mkstemp`` and the ``try`` that removes its file, or inside that
    clean-up, would leave the temporary file behind. The Python handlers are swapped for
    one that only records the signal (masking the signal in this thread would not do:
    the process's other threads, numba's among them, can receive it); the first signal
    recorded goes to the previous handler as soon as the file is in place. Main thread
    only (signal handlers live there); elsewhere a no-op."""
    import os
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[tuple[int, object]] = []
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s in previous:
        signal.signal(s, lambda signum, frame: caught.append((signum, frame)))
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if caught:
            signum, frame = caught[0]
            handler = previous[signum]
            if callable(handler):
                handler(signum, frame)
            elif handler == signal.SIG_DFL:
                if signum == signal.SIGINT:
                    raise KeyboardInterrupt
                os.kill(os.getpid(), signum)


def carries_mark(path, mark: str) -> bool:
    """Whether the file at ``path`` carries ``mark`` in its first 2000 characters: the
    comment cbkit writes at the top of its files, so that it replaces only a file it wrote
    (False for a file it cannot read, and at once for a FIFO or a device, which are never
    cbkit's: reading one would wait for a writer, or never end)."""
    import stat

    try:  # as read_regular_file opens: a FIFO (a writer never comes) or a device is no file of cbkit's
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return False
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return False
        return mark in os.read(fd, 8000).decode("utf-8", errors="replace")[:2000]
    except OSError:
        return False
    finally:
        os.close(fd)
