"""``cbkit app`` on a mechanism in a real browser (headless Chromium, as
tests/test_app_browser.py): the four-bar's one slider assembles it (the readouts' q
against ``cbkit.assemble`` called here), and a Stewart leg out of reach shows the
refusal in the page, the last good pose kept."""

from __future__ import annotations

import os

import numpy as np
import pytest

import cbkit
from cbkit.loops import assemble, closure_residual
from tests.test_app_browser import ARGS, CHROMIUM, WAIT, click_slider, load, readouts, sync_api, wait_update

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium installed (apt-get install chromium)")


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def _served(browser, name: str):
    """A page on an app serving the mechanism ``name`` (and the app)."""
    from cbkit.app.model import AppModel
    from cbkit.app.ui import App

    app = App(AppModel(name), port=0)
    pg = browser.new_page(viewport={"width": 1500, "height": 950})
    pg.set_default_timeout(WAIT)
    pg.goto(app.url)
    pg.get_by_role("tab", name="Robot").wait_for()
    return app, pg


@pytest.fixture
def page(browser):
    app, pg = _served(browser, "four_bar")
    yield pg
    pg.close()
    app.stop()


def test_the_four_bars_slider_assembles_it_in_the_page(page):
    robot = cbkit.load_robot("four_bar")
    before = readouts(page)
    assert before["robot"] == robot.name and before["closure"]["mobility"] == 1
    assert page.locator("[role=slider]").count() == 1  # the crank's only: the coupler and rocker follow
    click_slider(page, 0, 0.3)
    data = wait_update(page, before["update"])
    q = np.array(data["q"])
    assert q[0] != before["q"][0] and data["closure"]["problem"] is None
    assert data["closure"]["residual"] <= 1e-12 and np.abs(closure_residual(robot, q)).max() <= 1e-12
    ref = assemble(robot, q[:1], np.array(before["q"]))  # the same pose, up to whole turns of an angle
    np.testing.assert_allclose(np.angle(np.exp(1j * (q - ref))), 0.0, atol=1e-9)
    for name, value in data["closure"]["passive"].items():  # shown read-only, the assembled values
        assert value == q[robot.variable_names.index(name)]
        assert page.get_by_text(f"passive {name} [deg]").count() == 1
    shot = os.environ.get("CBKIT_APP_SHOT")  # a screenshot to look at (not asserted)
    if shot:
        page.screenshot(path=shot)


def test_a_pose_out_of_reach_is_said_in_the_page(page, tmp_path):
    """A four-bar whose crank cannot turn fully (0.3 m: Grashof's condition fails, the crank
    tip out of the coupler's and rocker's reach near 180 deg), loaded by its path."""
    from importlib import resources

    text = (resources.files("cbkit.robots") / "mechanisms" / "four_bar.toml").read_text(encoding="utf-8")
    assert text.count("r = 0.1\n") == 1  # the crank's length
    path = tmp_path / "long_crank.toml"
    path.write_text(text.replace("r = 0.1\n", "r = 0.3\n").replace('name = "Planar four-bar"', 'name = "Long crank"'))
    data = load(page, str(path), "Long crank")
    click_slider(page, 0, 0.75)  # the crank at about 180 deg
    problem = page.locator("#cbkit-assembly-problem")
    problem.wait_for()
    text = problem.inner_text()
    assert "cannot be assembled" in text and "loop 'coupler'" in text and "residual" in text
    after = readouts(page)
    assert after["q"] == data["q"] and after["closure"]["residual"] <= 1e-12  # the last good pose kept
    slider = page.locator("[role=slider]").nth(0)  # and the slider back at it, not at the value refused
    page.wait_for_function("s => Math.abs(Number(s.getAttribute('aria-valuenow')) - 60) < 1e-6",
                           arg=slider.element_handle(), timeout=WAIT)
    shot = os.environ.get("CBKIT_APP_SHOT")
    if shot:
        page.screenshot(path=shot.replace(".png", "_refused.png"))
