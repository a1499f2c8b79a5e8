"""Loading a robot by name or path, whatever its format: the one entry point of
``cbkit.load_robot`` and of every command that takes a ROBOT.

It sits above the robot files (:mod:`cbkit.robotfile`, TOML) and the URDF reader
(:mod:`cbkit.converters.urdf_reader`) and dispatches on the file's suffix, so that
neither lower module imports the other.
"""

from __future__ import annotations

from pathlib import Path

from .errors import InputError
from .model import Robot
from .robotfile import load_robot as load_robot_file

__all__ = ["load_robot", "URDF_SUFFIXES"]

#: the suffixes read as URDF (any case)
URDF_SUFFIXES = (".urdf",)


def load_robot(name_or_path: str | Path, *, base_link: str | None = None, tip_link: str | None = None,
               floating: bool = False) -> Robot:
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
        ``base_link`` or ``tip_link`` given for a robot file, which has no link names to cut at.
    """
    if Path(str(name_or_path)).suffix.lower() in URDF_SUFFIXES:
        from cbkit.converters.urdf_reader import from_urdf

        return from_urdf(Path(name_or_path), base_link, tip_link, floating=floating)
    if base_link is not None or tip_link is not None or floating:
        raise InputError(f"{name_or_path}: --base, --tip and --floating apply to a URDF, not to a robot file")
    return load_robot_file(name_or_path)
