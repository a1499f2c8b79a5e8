"""The ``cbkit`` command's exit statuses, in one place.

A module of its own (nothing but these numbers), so that every command group, the
validation's among them (:mod:`cbkit.validation.cli`), names them without importing the
parser's package body that imports those groups (a circle through lazy imports).
"""

from __future__ import annotations

__all__ = ["EXIT_OK", "EXIT_FAIL", "EXIT_USAGE", "EXIT_INTERRUPTED"]

#: 0 agree / success, 1 a check or comparison failed, 2 bad input or not compared
EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2
#: interrupted (Ctrl-C): 128 + SIGINT, as a shell reports a process the signal ended
EXIT_INTERRUPTED = 130
