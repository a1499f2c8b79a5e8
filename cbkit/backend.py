"""Which computational path runs: the numpy reference or the compiled kernels."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from types import ModuleType

from .errors import InputError

__all__ = ["BACKENDS", "compiled_kernels", "compiled_available", "announce_compiles"]

BACKENDS = ("auto", "numpy", "compiled")


def compiled_available() -> bool:
    """True when numba is installed (the compiled kernels can run)."""
    return importlib.util.find_spec("numba") is not None


def compiled_kernels(backend: str) -> ModuleType | None:
    """The kernels module for ``backend``, or None for the numpy path.

    ``"auto"`` picks the kernels when numba is installed; ``"compiled"`` requires them.
    """
    if backend == "numpy":
        return None
    loaded = sys.modules.get("cbkit._kernels")
    if loaded is not None and backend in BACKENDS:
        return loaded
    if backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if backend == "auto" and not compiled_available():
        return None
    try:
        return importlib.import_module("cbkit._kernels")
    except ImportError as exc:
        raise InputError(f"the compiled backend needs numba: {exc}") from None


_ANNOUNCED: list = []  # the listener registered by announce_compiles (one per process)


def announce_compiles(say) -> bool:
    """Call ``say(line)`` once in this process, when numba first starts compiling one of
    cbkit's kernels (numba's ``numba:compile`` event; a kernel loaded from the disk cache
    is no compile and says nothing): the pytest plugin's word that the first run on a
    machine compiles for a minute or more (the ``cbkit`` command says more:
    :mod:`cbkit.cli.first_run`). Returns False when numba is not installed or the
    announcement is already registered; nothing is imported when numba is absent."""
    if _ANNOUNCED or not compiled_available():
        return False
    from numba.core import event

    class _First(event.Listener):
        said = False

        def on_start(self, ev):
            dispatcher = (ev.data or {}).get("dispatcher")
            module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
            if not self.said and module.startswith("cbkit."):
                self.said = True
                try:
                    say("cbkit: compiling cbkit's kernels for this machine, once (a minute or more; "
                        "later runs load them from numba's cache)")
                except (OSError, ValueError):  # a stream closed or gone: the notice is dropped, never the compile
                    pass

        def on_end(self, ev):
            pass

    listener = _First()
    event.register("numba:compile", listener)
    _ANNOUNCED.append(listener)
    return True
