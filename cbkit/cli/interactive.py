"""``cbkit app``: RaMIP's interactive program in the browser."""

from __future__ import annotations

import argparse
import os
import sys

from .. import cli
from .common import add_chain_args


def _host(text: str) -> str:
    """An argparse ``type`` for ``--host``: an IP address this machine can serve on (or
    ``localhost``), checked at once by binding a socket to it (a name that is not an
    address used to be looked up by the server again and again, silent for minutes)."""
    from ..app import check_host
    from ..errors import InputError

    try:
        return check_host(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--host ")) from None  # argparse names it


def register(sub) -> None:
    """Add this group's commands to the ``cbkit`` parser's subcommands."""
    p = sub.add_parser("app", help="the interactive program in the browser: edit the table, move the joints, analyse")
    p.add_argument("robot", nargs="?", metavar="ROBOT", help="bundled name, robot .toml file or URDF (default cincinnati_t3)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; the next free one if taken; 0: any)")
    p.add_argument("--host", default="127.0.0.1", type=_host,
                   help="IP address to serve on (default 127.0.0.1, this machine only; 0.0.0.0 or :: every "
                        "interface: a warning, and the file fields are kept inside --root)")
    p.add_argument("--root", metavar="DIR",
                   help="the folder the file fields may read and write in (default: anywhere on 127.0.0.1; the "
                        "working folder on any other host)")
    add_chain_args(p, "a URDF ROBOT")
    p.add_argument("--floating", action="store_true",
                   help="a URDF ROBOT: free its base link (q starts with x y z qx qy qz qw, qd with vx vy vz wx wy wz)")
    p.add_argument("--token", metavar="TOKEN",
                   help="the access token every request must carry (default: a random one, in the printed URL)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser; print the address")
    p.set_defaults(func=_cmd_app)


def _cmd_app(args) -> int:
    from ..app import run

    try:
        return run(args.robot, host=args.host, port=args.port, open_browser=not args.no_browser, root=args.root,
                   base_link=args.base, tip_link=args.tip, floating=args.floating, token=args.token)
    except KeyboardInterrupt:
        if not cli.CONSOLE:  # main() called from Python: the caller's interpreter goes on
            raise
        # the server has stopped; its threads (websockets, asyncio) may still be inside
        # C++ code, and Python's shutdown can abort the process under them ("FATAL:
        # exception not rethrown", 1 in 6 runs): leave now, with the interrupt's status
        print("cbkit: interrupted", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(130)
