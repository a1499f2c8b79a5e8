"""Packages found, not listed: every package under each folder of pyproject.toml's
``[tool.setuptools.package-dir]`` (``converters/`` installs as ``cbkit.converters``, ...),
so that a new subpackage (``cbkit.cli`` once it became one) is in the wheel without
anyone remembering to list it. Everything else is in pyproject.toml."""

import tomllib
from pathlib import Path

from setuptools import find_packages, setup

HERE = Path(__file__).resolve().parent
FOLDERS = tomllib.loads((HERE / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]["package-dir"]

# each folder is a package (it has __init__.py); its subpackages are found inside it. Data
# folders without __init__.py (validation/baselines) stay data of their package, declared
# in [tool.setuptools.package-data].
PACKAGES = sorted({package for package in FOLDERS}
                  | {f"{package}.{sub}" for package, folder in FOLDERS.items()
                     for sub in find_packages(str(HERE / folder), exclude=["*__pycache__*"])})

setup(packages=PACKAGES)
