"""The ``cbkit`` command's entry point (the console script's and ``python -m cbkit``'s).

It is the smallest module the command can start from, and its first statements hold
Ctrl-C: from the moment this module has run, while the command line's modules import
(before :func:`cbkit.cli.main` installs its own handler, a second or more on a cold
disk), a Ctrl-C ends the command with one line, ``cbkit: interrupted``, and status 130,
never a traceback (nothing has been written yet; the process ends at once). A signal
landing at the very entry of a function is raised there, before any ``try`` in it runs,
so the handler is installed here, at import: this module is imported only to run the
command. Nothing heavy is imported here (the package's ``__init__`` loads no submodule).
"""

import os
import signal
import sys


def _interrupted(signum, frame) -> None:  # until main() holds Ctrl-C, and after it returns
    try:
        sys.stderr.write("cbkit: interrupted\n")
        sys.stderr.flush()
    finally:
        os._exit(130)


signal.signal(signal.SIGINT, _interrupted)


def console() -> None:
    """Run the ``cbkit`` command; its status is the process's."""
    try:
        from cbkit.cli import console as run

        run()
    except KeyboardInterrupt:  # a library's handler between ours and main()'s
        _interrupted(signal.SIGINT, None)


if __name__ == "__main__":
    console()
