"""Where example-robot-data keeps its URDF files (it ships files only, under its cmeel
prefix in site-packages)."""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

from cbkit.errors import CBKitError

__all__ = ["example_robot_urdf"]

_PREFIX = "cmeel.prefix/share/example-robot-data/robots/"


def example_robot_urdf(relative: str) -> Path:
    """Absolute path of an example-robot-data file, e.g.
    ``example_robot_urdf("ur_description/urdf/ur5_robot.urdf")``."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise CBKitError("example-robot-data is not installed") from None
    path = Path(str(dist.locate_file(_PREFIX + relative)))
    if not path.is_file():
        raise CBKitError(f"example-robot-data has no file {relative!r} (looked at {path})")
    return path
