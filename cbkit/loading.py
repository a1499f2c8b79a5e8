"""``cbkit.load_robot``: a robot by name or path, whatever its format.

It sits above the robot files (:mod:`cbkit.robotfile`, TOML) and the URDF reader, in the
converters' layer (:func:`cbkit.converters.models.load_model` is the one loader), so that
neither lower module imports the other.
"""

from __future__ import annotations

from pathlib import Path

from cbkit.converters.models import load_model

from .model import Robot

__all__ = ["load_robot"]


def load_robot(name_or_path: str | Path, *, base_link: str | None = None, tip_link: str | None = None,
               floating: bool = False, gravity: float = 9.81) -> Robot:
    """A bundled robot by name (``"cincinnati_t3"``), a robot file (``.toml``), or a URDF.

    Parameters
    ----------
    name_or_path : str or Path
    base_link, tip_link : str, optional
        URDF only: the link the robot is fixed on (default: the root) and, to cut one
        serial chain, its last link (default: none, the whole tree).
    floating : bool
        URDF only: free the base link (a free root joint in Pinocchio's free-flyer layout,
        ``q[:7]`` its position and unit quaternion).
    gravity : float
        URDF only, which does not say [m/s^2 along -Z of the base link].

    Returns
    -------
    Robot
        A URDF: the whole tree below the base in C-B notation, the URDF joint and link
        names kept (:func:`cbkit.converters.urdf_reader.from_urdf`).

    Raises
    ------
    RobotNotFoundError, RobotFileError, URDFImportError
        Naming the file and the culprit.
    InputError
        ``base_link``, ``tip_link`` or ``floating`` given for a robot file.
    """
    return load_model(name_or_path, base_link, tip_link, gravity=gravity, floating=floating)
