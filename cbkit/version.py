"""cbkit's version, from the installed package's metadata (the one place it is read)."""

from __future__ import annotations

from functools import lru_cache

__all__ = ["cbkit_version"]


@lru_cache(maxsize=1)
def cbkit_version() -> str:
    """The installed distribution's version, or ``0+unknown`` for a source tree that was
    never installed (50 ms of importlib.metadata, read once, on first use)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("cbkit")
    except PackageNotFoundError:
        return "0+unknown"
