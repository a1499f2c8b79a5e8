"""``cbkit app``: RaMIP's interactive program (thesis chapter 4) in the browser.

:mod:`cbkit.app.model` is the application's state and what it computes (through
cbkit's public functions, testable without a browser); :mod:`cbkit.app.ui` is the viser
interface over it. Needs the ``app`` extra (``pip install '.[app]'`` from a checkout).
Guide: ``docs/app.md``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from cbkit.errors import InputError

__all__ = ["run", "check_host", "is_loopback", "new_token", "check_token"]


def check_host(text: str) -> str:
    """The address ``--host`` names, checked at once: an IP address (or ``localhost``)
    that a socket can be bound to on this machine. A name that is not an address is
    refused, not looked up (the server used to look it up again for each of 1000 ports,
    silent for minutes); an address of another machine, or IPv6 where it is off, is
    refused with the system's reason.

    Raises
    ------
    InputError
        One line naming the address and why.
    """
    import ipaddress
    import socket

    text = str(text)
    shown = text if len(text) <= 60 else text[:60] + "..."
    if text.strip().lower() == "localhost":
        text = "127.0.0.1"
    try:
        addr = ipaddress.ip_address(text.strip().strip("[]"))
    except ValueError:
        raise InputError(f"--host {shown!r} is not an IP address (127.0.0.1 this machine only, 0.0.0.0 or :: every "
                         "interface, or one of this machine's addresses)") from None
    family = socket.AF_INET6 if addr.version == 6 else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.bind((str(addr), 0))
    except OSError as exc:
        raise InputError(f"--host {addr}: cannot serve on it here: {exc.strerror or exc}") from None
    return str(addr)


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address :func:`check_host` accepted) reaches this machine only."""
    import ipaddress

    return ipaddress.ip_address(host).is_loopback


#: the characters of an access token (they go into a URL as they are)
_TOKEN_CHARS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_.~")


def new_token() -> str:
    """A random access token (32 URL-safe characters, 192 bits)."""
    import secrets

    return secrets.token_urlsafe(24)


def check_token(token: str) -> str:
    """A token the user chose: at least 16 URL-safe characters (letters, digits, ``-_.~``)."""
    if len(token) < 16 or len(token) > 256 or not set(token) <= _TOKEN_CHARS:
        raise InputError("--token must be 16 to 256 characters, letters, digits and - _ . ~ only")
    return token


def _root(root: str | Path | None, host: str) -> Path | None:
    """The folder the file fields are kept in: ``root`` when given (an existing folder),
    else the working folder beyond loopback, else None (anywhere)."""
    if root is None:
        return None if is_loopback(host) else Path.cwd().resolve()
    path = Path(root).expanduser()
    if not path.is_dir():
        raise InputError(f"--root {root}: not a folder")
    return path.resolve()


def run(robot: str | None = None, *, host: str = "127.0.0.1", port: int = 8080, open_browser: bool = True,
        root: str | Path | None = None, base_link: str | None = None, tip_link: str | None = None,
        floating: bool = False, token: str | None = None) -> int:
    """Serve the app at ``host:port`` (the next free port if that one is taken; 0: any)
    until Ctrl-C, which stops the server (the command then exits 130, as every cbkit
    command interrupted). A robot that cannot be loaded is an error before anything is
    served.

    Every request must carry the access token (``token``, default a random one): the
    printed URL holds it (``?token=...``), and the page it opens keeps it in a cookie.
    Beyond loopback (``host`` 0.0.0.0, ::, or an interface's address) a warning is
    printed on stderr, and the file fields read and write inside ``root`` only (default
    the working folder); on loopback they are kept inside ``root`` when it is given.
    """
    if not 0 <= port <= 65535:
        raise InputError(f"--port must be from 0 to 65535, got {port}")
    host = check_host(host)
    token = new_token() if token is None else check_token(token)
    folder = _root(root, host)
    try:
        import plotly  # noqa: F401
        import viser  # noqa: F401
    except ImportError as exc:
        raise InputError(f"cbkit app needs the 'app' extra ({exc.name} is not installed): "
                         "pip install '.[app]' from a checkout of cbkit") from None
    from .ui import serve

    if not is_loopback(host):
        print(f"cbkit: warning: serving on {host}, beyond this machine: whoever reaches the port and has the URL's "
              f"token can use the app; its file fields read and write inside {folder} only", file=sys.stderr,
              flush=True)
    with _remembered_interrupt() as interrupted:
        serve(robot, host=host, port=port, open_browser=open_browser, root=folder, token=token, base_link=base_link,
              tip_link=tip_link, floating=floating, interrupted=interrupted)
    return 0


class _remembered_interrupt:
    """Remember a Ctrl-C while the app starts: a library that swallows the
    KeyboardInterrupt raised into it (one does, while the server and the first views are
    made) no longer leaves the app serving as if nothing happened; the serving loop sees
    the event and stops (exit 130). The previous handler still runs. Main thread only."""

    def __enter__(self):
        import signal
        import threading

        self.event = threading.Event()
        self.previous = None
        if threading.current_thread() is threading.main_thread():
            self.previous = previous = signal.getsignal(signal.SIGINT)

            def handler(signum, frame):
                self.event.set()
                if callable(previous):
                    previous(signum, frame)
                elif previous != signal.SIG_IGN:
                    raise KeyboardInterrupt

            signal.signal(signal.SIGINT, handler)
        return self.event

    def __exit__(self, *exc):
        import signal

        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)
        return False
