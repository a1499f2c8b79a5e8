"""``cbkit app``: RaMIP's interactive program (thesis chapter 4) in the browser.

:mod:`cbkit.app.model` is the application's state and what it computes (through
cbkit's public functions, testable without a browser); :mod:`cbkit.app.ui` is the viser
interface over it. Needs the ``app`` extra (``pip install 'cbkit[app]'``). Guide:
``docs/app.md``.
"""

from __future__ import annotations

from cbkit.errors import InputError

__all__ = ["run"]


def run(robot: str | None = None, *, host: str = "127.0.0.1", port: int = 8080, open_browser: bool = True) -> int:
    """Serve the app at ``host:port`` (the next free port if that one is taken; 0: any)
    until Ctrl-C, which stops the server (the command then exits 130, as every cbkit
    command interrupted). A robot that cannot be loaded is an error before anything is
    served."""
    if not 0 <= port <= 65535:
        raise InputError(f"--port must be from 0 to 65535, got {port}")
    try:
        import plotly  # noqa: F401
        import viser  # noqa: F401
    except ImportError as exc:
        raise InputError(f"cbkit app needs the 'app' extra ({exc.name} is not installed): "
                         "pip install 'cbkit[app]'") from None
    from .ui import serve

    serve(robot, host=host, port=port, open_browser=open_browser)
    return 0
