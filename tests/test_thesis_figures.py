"""Figures and numbers of the thesis reading (issue 24, items 2, 8-12): the content of
each figure (axes, lines, legend placement, data ranges), not its pixels."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from cbkit.robotfile import load_robot


def _boxes(fig):
    FigureCanvasAgg(fig).draw()
    r = fig.canvas.get_renderer()
    return r


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_error_figure_groups_the_checks_and_keeps_its_legend_off_the_axes():
    from validation.report import _error_groups, _error_plot
    from validation.run import validate_robot

    robot = load_robot("ibm_7576_scara")
    rep = validate_robot("ibm_7576_scara", robot, 12, 0, engines=("pinocchio",))
    groups = _error_groups(rep)
    random_checks = [r for r in rep.results if r.scenario == "random" and len(r.rel_errors)]
    # every random-state error lands in exactly one group
    assert sum(len(v) for v in groups.values()) == sum(np.size(r.rel_errors) for r in random_checks)
    assert len(groups) < len(random_checks) / 3
    fig = _error_plot(rep)
    renderer = _boxes(fig)
    (ax,) = fig.axes
    (legend,) = fig.legends
    assert len(legend.get_texts()) == len(groups) + 2  # the groups and the two tolerance lines
    lb, ab = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
    assert not _overlap(lb, ab), (lb, ab)
    title = ax.title.get_window_extent(renderer)
    assert not _overlap(lb, title) and title.x0 >= 0 and title.x1 <= fig.bbox.x1
