"""Shared fixtures: the bundled robots, seeded random chains, seeded states."""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass

import numpy as np
import pytest

import cbkit
from cbkit.validation.suite import scaled_error

BUNDLED = cbkit.bundled_robots()
#: seeds of the random C-B chains used across the tests (mixed R, P, S)
RANDOM_SEEDS = tuple(range(50))


def random_states(robot: cbkit.Robot, n: int, seed: int, spread: float = 2.0):
    """Seeded states within the limits, rates and accelerations in [-spread, spread]."""
    rng = np.random.default_rng(seed)
    lim = robot.limits
    return (
        rng.uniform(lim[:, 0], lim[:, 1], (n, robot.dof)),
        rng.uniform(-spread, spread, (n, robot.dof)),
        rng.uniform(-spread, spread, (n, robot.dof)),
    )


@dataclass(frozen=True)
class CLIResult:
    """What a ``cbkit`` command returned and printed."""

    returncode: int
    stdout: str
    stderr: str


def cli(args) -> CLIResult:
    """Run the ``cbkit`` command in this process (no interpreter start-up, the kernels
    compiled once): its exit status and what it printed."""
    from cbkit.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return CLIResult(code, out.getvalue(), err.getvalue())


def scaled(value, reference) -> float:
    """Largest per-state error relative to max(1, |reference|): the validation suite's
    own metric (:func:`cbkit.validation.suite.scaled_error`), not a copy of it."""
    return float(scaled_error(np.asarray(value, dtype=float), np.asarray(reference, dtype=float))[1].max())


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


def png_has_content(path, shape=None):
    """A decodable PNG (of the figure's pixel size (rows, columns), when given) with more
    than a background."""
    from matplotlib.image import imread

    img = imread(path)
    assert shape is None or img.shape[:2] == shape, img.shape
    rgb = img[..., :3]
    drawn = np.any(rgb != rgb[0, 0], axis=-1).mean()  # pixels off the corner's background colour
    assert 0.005 < drawn < 0.9 and rgb.std() > 0.02, (path, drawn)  # lines and text, not a blank canvas
