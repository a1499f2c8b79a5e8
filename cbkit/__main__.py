"""The ``cbkit`` command's entry point (the console script's and ``python -m cbkit``'s).

It is the smallest module the command can start from: its first statement is a ``try``
around everything else, so that a Ctrl-C at any moment once this file runs, while the
command line's modules import (before :func:`cbkit.cli.main` installs its own handler,
a second or more on a cold disk), ends as one line, ``cbkit: interrupted``, and status
130, never a traceback. Nothing heavy is imported here (the package's ``__init__`` loads
no submodule).
"""

import sys


def console() -> None:
    """Run the ``cbkit`` command; its status is the process's."""
    try:
        from cbkit.cli import console as run

        run()
    except KeyboardInterrupt:  # before cbkit.cli.main held Ctrl-C (main turns its own into 130)
        try:
            print("cbkit: interrupted", file=sys.stderr, flush=True)
        finally:
            sys.exit(130)


if __name__ == "__main__":
    console()
