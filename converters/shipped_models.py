"""The MJCF and SDFormat models the installed packages ship: pybullet_data's ``mjcf/``,
Gymnasium's MuJoCo assets, the SDF files of example-robot-data, pybullet_data and Drake's
examples. The one list the tests (``tests/test_mjcf.py``, ``tests/test_sdf.py``) and the
zoo read; a package that is not installed contributes nothing."""

from __future__ import annotations

import importlib.util
from pathlib import Path

__all__ = ["mjcf_model_files", "sdf_model_files"]


def _package_folder(package: str) -> Path | None:
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    return None if spec is None or not spec.origin else Path(spec.origin).parent


def mjcf_model_files() -> list[tuple[str, Path]]:
    """``(source, path)`` of every shipped MJCF model, sorted: source ``pybullet_data`` or
    ``gymnasium``."""
    out = []
    for source, package, sub in (("pybullet_data", "pybullet_data", "mjcf"),
                                 ("gymnasium", "gymnasium", "envs/mujoco/assets")):
        root = _package_folder(package)
        if root is not None and (root / sub).is_dir():
            out += [(source, p) for p in sorted((root / sub).glob("*.xml")) if p.is_file()]
    return out


def sdf_model_files() -> list[tuple[str, Path, Path]]:
    """``(source, folder, path)`` of every shipped SDF file, sorted: source
    ``example-robot-data``, ``pybullet_data`` or ``drake`` (Drake's examples), ``folder``
    the one the path is named relative to."""
    folders = []
    from cbkit.errors import CBKitError

    from .example_robots import _robots_folder

    try:
        folders.append(("example-robot-data", _robots_folder()))
    except CBKitError:  # not installed: nothing from it
        pass
    for source, package, sub in (("pybullet_data", "pybullet_data", ""), ("drake", "pydrake", "share/drake/examples")):
        root = _package_folder(package)
        if root is not None and (root / sub).is_dir():
            folders.append((source, root / sub))
    return [(source, folder, p) for source, folder in folders for p in sorted(folder.rglob("*.sdf")) if p.is_file()]
