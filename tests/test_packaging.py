"""Packaging: the wheel built from the source tree holds every module and data file of it
(the packages are found by setup.py, not listed), its console script is the entry module,
and, in a run against an installed wheel (the README's test command, which CI runs), cbkit
is imported from that install, not from the checkout's folders."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

import cbkit

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]
#: the files besides the packages that the build reads
BUILD_FILES = ("pyproject.toml", "setup.py", "README.md")


def _source_copy(target: Path) -> Path:
    """The package folders of pyproject's package-dir and the build files, copied (no
    __pycache__, no numba cache), so the build leaves nothing in the checkout."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc", "*.egg-info")
    for folder in set(SETUPTOOLS["package-dir"].values()):
        shutil.copytree(ROOT / folder, target / folder, ignore=ignore)
    for name in BUILD_FILES:
        shutil.copy2(ROOT / name, target / name)
    return target


def _expected_files(tree: Path) -> set[str]:
    """The files a wheel of ``tree`` must hold, from the tree itself: every ``.py`` under
    each package folder (as the installed package's path) and every file a package-data
    pattern of pyproject.toml matches (a glob relative to its package's folder)."""
    folders = SETUPTOOLS["package-dir"]
    out = set()
    for package, folder in folders.items():
        base = tree / folder
        for path in base.rglob("*.py"):
            rel = path.relative_to(base)
            if "__pycache__" not in rel.parts:
                out.add("/".join([*package.split("."), *rel.parts]))
    for package, patterns in SETUPTOOLS["package-data"].items():
        owner = max((p for p in folders if package == p or package.startswith(p + ".")), key=len)
        base = tree / folders[owner] / Path(*package.split(".")[len(owner.split(".")):])
        for pattern in patterns:
            out.update("/".join([*package.split("."), *path.relative_to(base).parts])
                       for path in base.glob(pattern) if path.is_file())
    return out


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> tuple[Path, Path]:
    """(the wheel built from a copy of the source tree, that copy)."""
    tree = _source_copy(tmp_path_factory.mktemp("source"))
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(tree)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (built,) = out.glob("cbkit-*.whl")
    return built, tree


@pytest.mark.slow
def test_the_wheel_holds_every_module_and_data_file_of_the_source_tree(wheel):
    built, tree = wheel
    with zipfile.ZipFile(built) as z:
        names = {n for n in z.namelist() if ".dist-info/" not in n}
    expected = _expected_files(tree)
    assert "cbkit/cli/__init__.py" in expected and "cbkit/validation/baselines/cincinnati_t3.json" in expected
    assert sorted(expected - names) == [], "in the source tree, not in the wheel"
    assert sorted(names - expected) == [], "in the wheel, not in the source tree"


@pytest.mark.slow
def test_the_wheel_names_the_entry_points_and_the_extras(wheel):
    built, _ = wheel
    with zipfile.ZipFile(built) as z:
        info = next(n for n in z.namelist() if n.endswith(".dist-info/entry_points.txt"))
        entry = z.read(info).decode()
        meta = z.read(info.replace("entry_points.txt", "METADATA")).decode()
        names = set(z.namelist())
    script = PYPROJECT["project"]["scripts"]["cbkit"]
    assert f"cbkit = {script}" in entry and "cbkit = cbkit.validation.pytest_plugin" in entry
    module = script.split(":")[0]
    assert module.replace(".", "/") + ".py" in names
    for extra in PYPROJECT["project"]["optional-dependencies"]:
        assert f"Provides-Extra: {extra}" in meta


def test_the_entry_module_imports_nothing_heavy():
    """The console script's module and the package it imports load no submodule: a
    Ctrl-C from the command's first milliseconds is the entry's one line (cbkit.__main__)."""
    code = ("import sys; import cbkit.__main__; "
            "print(sorted(m for m in sys.modules if m.startswith('cbkit') or m in ('numpy', 'typing', 'argparse')))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.stdout.strip() == "['cbkit', 'cbkit.__main__']", proc.stdout + proc.stderr


def test_version_is_the_installed_distributions():
    from importlib.metadata import version

    proc = subprocess.run([sys.executable, "-m", "cbkit", "--version"], capture_output=True, text=True, timeout=120)
    assert (proc.returncode, proc.stdout.strip()) == (0, f"cbkit {version('cbkit')}"), proc.stderr
    assert cbkit.__version__ == version("cbkit") == PYPROJECT["project"]["version"]


def _editable() -> bool:
    """Whether the installed cbkit is an editable install of a checkout (pip's
    ``direct_url.json``, PEP 610)."""
    import json
    from importlib.metadata import distribution

    text = distribution("cbkit").read_text("direct_url.json")
    return bool(text and json.loads(text).get("dir_info", {}).get("editable"))


def test_a_non_editable_install_is_what_the_suite_imports():
    """Against an installed wheel (the README's test command, which CI runs), every cbkit
    package comes from site-packages, not the checkout's folders (the checkout's cbkit/
    folder alone lacks cbkit.converters and cbkit.validation); an editable install maps
    them to the checkout, as it should."""
    import cbkit.cli
    import cbkit.converters
    import cbkit.validation

    sources = [ROOT / folder for folder in ("cbkit", "converters", "validation", "robots")]
    for module in (cbkit, cbkit.cli, cbkit.converters, cbkit.validation):
        where = Path(module.__file__).resolve()
        from_checkout = any(folder in where.parents for folder in sources)
        if _editable():
            assert from_checkout, where
        else:  # a venv inside the checkout (.venv) is fine: its site-packages is not the source folders
            assert "site-packages" in where.parts and not from_checkout, where


def test_the_package_declares_its_types():
    from importlib import resources

    assert resources.files("cbkit").joinpath("py.typed").is_file()
