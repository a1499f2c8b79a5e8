"""Any description of a robot into C-B: a bundled name, a robot file, a URDF (the one
loader behind ``cbkit.load_robot`` and every command that takes a ROBOT or MODEL)."""

from __future__ import annotations

from pathlib import Path

from cbkit.model import Robot
from cbkit.robotfile import read_robot_file

from .urdf_reader import from_urdf

__all__ = ["load_model", "is_urdf"]


def is_urdf(spec) -> bool:
    """True for URDF text, or a path whose name ends in ``.urdf`` (any case)."""
    text = str(spec)
    return "<robot" in text or Path(text).suffix.lower() == ".urdf"


def load_model(spec, base_link: str | None = None, tip_link: str | None = None, gravity: float = 9.81,
               floating: bool = False) -> Robot:
    """The robot a user names: a bundled name, a robot file (``.toml``), a URDF, an MJCF
    model (``.xml``: :func:`cbkit.converters.mjcf.from_mjcf`) or an SDFormat one (``.sdf``:
    :func:`cbkit.converters.sdf.from_sdf`).

    Parameters
    ----------
    spec : str or Path
    base_link, tip_link : str, optional
        For a URDF: the base link (default its root) and, to cut one serial chain, the
        tip (default none: the whole tree; see :func:`cbkit.converters.urdf.from_urdf`).
    gravity : float
        For a URDF, which does not say [m/s^2 along -Z of the base link].
    floating : bool
        For a URDF: free the base link (a floating base).

    Raises
    ------
    CBKitError
        The file cannot be read or is not a serial arm (the message names the file and
        the element); ``base_link``/``tip_link`` given for a robot file.
    """
    if is_urdf(spec):
        return from_urdf(Path(spec) if "<robot" not in str(spec) else spec, base_link, tip_link, gravity=gravity,
                         floating=floating)
    if base_link is not None or tip_link is not None or floating:
        from cbkit.errors import InputError

        from .mjcf import is_mjcf
        from .sdf import is_sdf

        raise InputError(f"{spec}: --base, --tip and --floating apply to a URDF, not to a robot file"
                         + (" (an MJCF or SDFormat model floats where the file gives a free body)"
                            if is_mjcf(spec) or is_sdf(spec) else ""))
    from .mjcf import from_mjcf, is_mjcf
    from .sdf import from_sdf, is_sdf

    if is_mjcf(spec):  # MJCF, compiled by MuJoCo; gravity is the file's
        return from_mjcf(spec)
    if is_sdf(spec):  # SDFormat, read by Drake's parser; gravity is Drake's
        return from_sdf(spec)
    return read_robot_file(spec)
