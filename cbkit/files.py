"""Files cbkit writes: complete or absent, never half-written."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

__all__ = ["write_text_atomic", "write_bytes_atomic", "save_figure_atomic"]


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
    at ``path`` is replaced, never written through."""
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


def write_bytes_atomic(path, data: bytes) -> Path:
    """As :func:`write_text_atomic`, for bytes.

    Raises
    ------
    OSError
        ``path`` is a device, a pipe or a folder (renaming over ``/dev/full`` would
        replace the device), or the folder cannot be written.
    """
    import errno

    path = Path(path)
    if path.exists() and not path.is_symlink() and not path.is_file():
        raise OSError(errno.EINVAL, "not a regular file; cbkit writes files only", str(path))
    with _interrupts_deferred():
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.chmod(tmp, _mode(path))  # mkstemp makes it private; give it what a plain write would
            os.replace(tmp, path)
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
