"""cbkit's pytest plugin (entry point ``pytest11``): on only when a test asks for it.

It adds the option ``--cbkit-update-baselines`` (rewrite every baseline a test checks,
on purpose) and the fixture ``cbkit_regression``, whose methods are
:func:`cbkit.validation.testing.assert_dynamics_unchanged` and
:func:`cbkit.validation.testing.assert_engines_agree`::

    def test_my_arm(cbkit_regression):
        cbkit_regression.assert_dynamics_unchanged("my_arm.urdf", "baselines/my_arm.json", tip_link="tool0")
        cbkit_regression.assert_engines_agree("my_arm.urdf", tip_link="tool0")

A relative model path is taken from the test file's folder when the file is there, else
from pytest's rootdir (where ``pytest.ini``/``pyproject.toml`` is), never from the working
folder: the same test passes run from the repository root or from ``tests/``. The
baseline path is taken from the same folder as the model (for a bundled name: the
rootdir). A failing assertion shows the user's test line and the table, not cbkit's
own frames.
"""

from __future__ import annotations

from pathlib import Path

import pytest


def pytest_addoption(parser):
    group = parser.getgroup("cbkit")
    group.addoption("--cbkit-update-baselines", action="store_true", default=False,
                    help="cbkit: rewrite the baselines that assert_dynamics_unchanged checks")


def _relative(path) -> bool:
    """A relative file name (not URDF text, not an absolute path)."""
    text = str(path)
    return "<" not in text and "\n" not in text and not Path(text).is_absolute()


class Regression:
    """The assertions of :mod:`cbkit.validation.testing`, updating baselines when pytest was given
    ``--cbkit-update-baselines``, with relative paths resolved from the test file's folder
    or the rootdir."""

    def __init__(self, update: bool, test_dir: Path | None = None, rootdir: Path | None = None):
        self.update = update
        self.test_dir = test_dir
        self.rootdir = rootdir

    def _folder(self, model) -> Path | None:
        """Where the test's relative paths start: the test file's folder if it holds the
        model, else the rootdir's; for a bundled robot's name, the rootdir too (its
        baseline is the test's file), the name itself staying a name."""
        folders = [f for f in (self.test_dir, self.rootdir) if f is not None]
        if _relative(model):
            for folder in folders:
                if (folder / model).exists():
                    return folder
        return folders[-1] if folders else None

    @staticmethod
    def _resolve(path, folder: Path | None, model: bool = False):
        if folder is None or not _relative(path):
            return path
        if model and not (folder / path).exists() and isinstance(path, str) and "/" not in path and "." not in path:
            return path  # a bare word found nowhere: a bundled robot's name
        return folder / path

    def assert_dynamics_unchanged(self, model, baseline, **kwargs):
        __tracebackhide__ = True
        from cbkit.validation.testing import assert_dynamics_unchanged

        folder = self._folder(model)
        kwargs.setdefault("update", self.update or None)
        return assert_dynamics_unchanged(self._resolve(model, folder, model=True), self._resolve(baseline, folder),
                                         **kwargs)

    def assert_engines_agree(self, model, **kwargs):
        __tracebackhide__ = True
        from cbkit.validation.testing import assert_engines_agree

        return assert_engines_agree(self._resolve(model, self._folder(model), model=True), **kwargs)


@pytest.fixture
def cbkit_regression(request) -> Regression:
    """cbkit's regression assertions (see the module docstring)."""
    _announce_compiles(request.config)
    return Regression(bool(request.config.getoption("--cbkit-update-baselines")), Path(request.path).parent,
                      Path(request.config.rootpath))


def _announce_compiles(config) -> None:
    """Say on the terminal, past pytest's output capture, when cbkit's kernels first
    compile in this run (the first run on a machine: a minute or more, silent before)."""
    from cbkit.backend import announce_compiles

    def say(line: str) -> None:
        capture = config.pluginmanager.getplugin("capturemanager")
        reporter = config.pluginmanager.getplugin("terminalreporter")
        if capture is None or reporter is None:
            print(line, flush=True)
            return
        with capture.global_and_fixture_disabled():
            reporter.write_line(line)

    announce_compiles(say)
