"""Where example-robot-data keeps its URDF files (it ships files only, under its cmeel
prefix in site-packages)."""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

from cbkit.errors import CBKitError

__all__ = ["example_robot_urdf", "example_robot_files"]

_PREFIX = "cmeel.prefix/share/example-robot-data/robots/"


def _robots_folder() -> Path:
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise CBKitError("example-robot-data is not installed (pip install example-robot-data)") from None
    return Path(str(dist.locate_file(_PREFIX)))


def example_robot_files(suffix: str = ".urdf") -> list[Path]:
    """Every file of example-robot-data whose name ends with ``suffix``, sorted."""
    return sorted(p for p in _robots_folder().rglob("*" + suffix) if p.is_file())


def example_robot_urdf(name: str) -> Path:
    """Absolute path of an example-robot-data file: a path inside its ``robots/`` folder
    (``"ur_description/urdf/ur5_robot.urdf"``) or a bare file name, with or without
    ``.urdf`` (``"ur5_robot"``, ``"solo12.urdf"``) when exactly one file has it."""
    root = _robots_folder()
    path = root / name
    if path.is_file():
        return path
    if "/" not in name:
        file = name if "." in name else name + ".urdf"
        found = sorted(p for p in root.rglob(file) if p.is_file())
        if len(found) == 1:
            return found[0]
        if found:
            raise CBKitError(f"example-robot-data has {len(found)} files named {file!r}: "
                             + ", ".join(str(p.relative_to(root)) for p in found) + "; give the path")
    raise CBKitError(f"example-robot-data has no file {name!r} (looked in {root}; "
                     "python -m cbkit.converters.example_robots lists them)")


if __name__ == "__main__":  # python -m cbkit.converters.example_robots [NAME]: a path, or every URDF
    import sys

    try:
        print("\n".join(str(p) for p in ([example_robot_urdf(a) for a in sys.argv[1:]] or example_robot_files())))
    except CBKitError as e:
        sys.exit(f"cbkit: {e}")
