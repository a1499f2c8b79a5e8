"""cbkit's pytest plugin (entry point ``pytest11``): on only when a test asks for it.

It adds the option ``--cbkit-update-baselines`` (rewrite every baseline a test checks,
on purpose) and the fixture ``cbkit_regression``, whose methods are
:func:`cbkit.validation.testing.assert_dynamics_unchanged` and
:func:`cbkit.validation.testing.assert_engines_agree`::

    def test_my_arm(cbkit_regression):
        cbkit_regression.assert_dynamics_unchanged("my_arm.urdf", "baselines/my_arm.json", tip_link="tool0")
        cbkit_regression.assert_engines_agree("my_arm.urdf", tip_link="tool0")
"""

from __future__ import annotations

import pytest


def pytest_addoption(parser):
    group = parser.getgroup("cbkit")
    group.addoption("--cbkit-update-baselines", action="store_true", default=False,
                    help="cbkit: rewrite the baselines that assert_dynamics_unchanged checks")


class Regression:
    """The assertions of :mod:`cbkit.validation.testing`, updating baselines when pytest was given
    ``--cbkit-update-baselines``."""

    def __init__(self, update: bool):
        self.update = update

    def assert_dynamics_unchanged(self, model, baseline, **kwargs):
        from cbkit.validation.testing import assert_dynamics_unchanged

        kwargs.setdefault("update", self.update or None)
        return assert_dynamics_unchanged(model, baseline, **kwargs)

    def assert_engines_agree(self, model, **kwargs):
        from cbkit.validation.testing import assert_engines_agree

        return assert_engines_agree(model, **kwargs)


@pytest.fixture
def cbkit_regression(request) -> Regression:
    """cbkit's regression assertions (see the module docstring)."""
    return Regression(bool(request.config.getoption("--cbkit-update-baselines")))
