"""Shared fixtures: the bundled robots, seeded random chains, the compiled kernels, the
figures saved. Helpers that are not fixtures are in :mod:`tests.helpers`."""

from __future__ import annotations

import os

import numpy as np
import pytest

import cbkit

from .helpers import BUNDLED, FLOATING, RANDOM_SEEDS, PinocchioTwin, quiet_import

# The tests' own subprocesses (``python -m cbkit.cli ...``, ``python -c ...``) run from the
# checkout's root: without this, Python would put that folder first on their sys.path, and
# its bare cbkit/ folder (no cbkit.converters, no cbkit.validation: they live beside it)
# would shadow the installed package the suite is testing (a wheel, in CI).
os.environ["PYTHONSAFEPATH"] = "1"


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels_once():
    """Load (or, on a machine's first run, compile) the numba kernels once for the whole
    session, before the first test, so no test's time includes it."""
    from cbkit.backend import compiled_kernels

    kernels = compiled_kernels("auto")
    if kernels is not None:
        robot = cbkit.load_robot("unimate_2000")
        q = np.tile(robot.home, (2, 1))
        cbkit.inverse_dynamics(robot, q, q, q)
        cbkit.forward_dynamics(robot, q, q, q)
        cbkit.forward_kinematics(robot, q, q, q)
    return kernels


@pytest.fixture(params=BUNDLED)
def bundled(request) -> cbkit.Robot:
    return cbkit.load_robot(request.param)


@pytest.fixture(params=RANDOM_SEEDS, ids=lambda s: f"seed{s}")
def random_chain(request) -> cbkit.Robot:
    return cbkit.random_robot(request.param)


@pytest.fixture
def saved_figures(monkeypatch):
    """Every figure cbkit saves, by file name, as the Figure object it saved."""
    figures = {}
    import cbkit.drawing
    import cbkit.figures

    for module in (cbkit.figures, cbkit.drawing):
        real = module.save_figure_atomic

        def keep(fig, path, real=real):
            figures[path.name] = fig
            return real(fig, path)

        monkeypatch.setattr(module, "save_figure_atomic", keep)
    return figures


@pytest.fixture(scope="module", params=sorted(FLOATING))
def floating(request):
    """Each floating robot of :data:`tests.helpers.FLOATING`: its URDF path, cbkit's robot on a
    free root and the file in Pinocchio with a free-flyer root (a test parametrizing its own
    ``floating`` replaces this fixture)."""
    from cbkit.converters.example_robots import example_robot_urdf

    path = example_robot_urdf(FLOATING[request.param])
    robot = quiet_import(path, floating=True)
    return path, robot, PinocchioTwin(path, robot)
