"""``cbkit app``: RaMIP's interactive program in the browser."""

from __future__ import annotations

import os
import sys

from .. import cli


def register(sub) -> None:
    """Add this group's commands to the ``cbkit`` parser's subcommands."""
    p = sub.add_parser("app", help="the interactive program in the browser: edit the table, move the joints, analyse")
    p.add_argument("robot", nargs="?", metavar="ROBOT", help="bundled name, robot .toml file or URDF (default cincinnati_t3)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; the next free one if taken; 0: any)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1, this machine only)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser; print the address")
    p.set_defaults(func=_cmd_app)


def _cmd_app(args) -> int:
    from ..app import run

    try:
        return run(args.robot, host=args.host, port=args.port, open_browser=not args.no_browser)
    except KeyboardInterrupt:
        if not cli.CONSOLE:  # main() called from Python: the caller's interpreter goes on
            raise
        # the server has stopped; its threads (websockets, asyncio) may still be inside
        # C++ code, and Python's shutdown can abort the process under them ("FATAL:
        # exception not rethrown", 1 in 6 runs): leave now, with the interrupt's status
        print("cbkit: interrupted", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(130)
