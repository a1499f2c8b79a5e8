"""Any description of a serial arm into a C-B robot: a bundled name, a robot file, a URDF."""

from __future__ import annotations

from pathlib import Path

from cbkit.model import Robot
from cbkit.robotfile import load_robot

from .urdf_reader import from_urdf

__all__ = ["load_model", "is_urdf"]


def is_urdf(spec) -> bool:
    """True for URDF text, or a path whose name ends in ``.urdf`` (any case)."""
    text = str(spec)
    return "<robot" in text or Path(text).suffix.lower() == ".urdf"


def load_model(spec, base_link: str | None = None, tip_link: str | None = None, gravity: float = 9.81) -> Robot:
    """The robot a user names: a bundled name, a robot file (``.toml``) or a URDF.

    Parameters
    ----------
    spec : str or Path
    base_link, tip_link : str, optional
        For a URDF: the chain's ends (see :func:`cbkit.converters.urdf.from_urdf`).
    gravity : float
        For a URDF, which does not say [m/s^2 along -Z of the base link].

    Raises
    ------
    CBKitError
        The file cannot be read or is not a serial arm (the message names the file and
        the element); ``base_link``/``tip_link`` given for a robot file.
    """
    if is_urdf(spec):
        return from_urdf(spec, base_link, tip_link, gravity=gravity)
    if base_link is not None or tip_link is not None:
        from cbkit.errors import InputError

        raise InputError(f"{spec}: --base and --tip apply to a URDF only")
    return load_robot(spec)
