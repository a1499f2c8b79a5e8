"""Which computational path runs: the numpy reference or the compiled kernels."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from types import ModuleType

from .errors import InputError

__all__ = ["BACKENDS", "compiled_kernels", "compiled_available"]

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
