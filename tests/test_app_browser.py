"""``cbkit app`` in a real browser: headless Chromium (Debian's ``chromium``) driven by
Playwright opens the served app, moves sliders, edits the table, saves and loads, and
reads the page. The readouts carry their values (full precision, JSON) in a data
attribute of ``#cbkit-readouts``; they are checked against ``cbkit.forward_kinematics``
and ``cbkit.inverse_dynamics`` called here directly. The slider-to-readout latency on
the T3 is measured in the page and printed (never asserted: speed is not a test)."""

from __future__ import annotations

import io
import json
import math
import shutil

import numpy as np
import pytest

import cbkit
from cbkit.app.ui import LATENCY_PROBE

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium installed (apt-get install chromium)")
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (the test extra)")
pytest.importorskip("viser", reason="the app extra (viser) is not installed")

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
WAIT = 30_000  # ms: a first load compiles nothing, but the machine is shared


@pytest.fixture(scope="module")
def served():
    from cbkit.app.model import AppModel
    from cbkit.app.ui import App

    app = App(AppModel("cincinnati_t3"), port=0)  # 127.0.0.1, any free port
    yield app
    app.stop()


@pytest.fixture(scope="module")
def page(served):
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        pg = browser.new_page(viewport={"width": 1500, "height": 950})
        pg.set_default_timeout(WAIT)
        pg.goto(served.url)
        pg.get_by_role("tab", name="Robot").wait_for()
        yield pg
        browser.close()


def field(page, label: str, nth: int = 0):
    """The text input of a labelled control (viser's labels name no input id): the
    nearest block around the label that holds an input."""
    return page.locator(f"xpath=//label[normalize-space()='{label}']/ancestor::div[.//input][1]//input").nth(nth)


def tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click()


def readouts(page) -> dict:
    tab(page, "Motion")
    page.locator("#cbkit-readouts").wait_for(state="attached")
    return json.loads(page.locator("#cbkit-readouts").get_attribute("data-values"))


def wait_update(page, after: int) -> dict:
    page.wait_for_function("u => { const e = document.querySelector('#cbkit-readouts');"
                           " return e && JSON.parse(e.dataset.values).update > u; }", arg=after)
    return readouts(page)


def load(page, spec: str, robot_name: str) -> dict:
    """Load through the page's Robot tab (a bundled name or a path) and wait for the
    readouts of the new robot."""
    previous = readouts(page)["update"]
    tab(page, "Robot")
    field(page, "Robot file or URDF").fill(spec)
    page.get_by_role("button", name="Load file").click()
    data = wait_update(page, previous)
    assert data["robot"] == robot_name
    return data


def check_against_cbkit(robot, data) -> None:
    q, qd, qdd = (np.array(data[k]) for k in ("q", "qd", "qdd"))
    k = cbkit.forward_kinematics(robot, q, qd, qdd)
    for frame, (p, v, a) in data["frames"].items():  # a chain's end effector; a tree's leaves with mass
        if frame == "end effector":
            expected = k.positions[-1], k.velocities[-1], k.accelerations[-1]
        else:
            from cbkit.kinematics import frame_acceleration, resolve_frame

            expected = (cbkit.frame_pose(robot, q, frame)[:3, 3], (cbkit.jacobian(robot, q, frame=frame) @ qd)[:3],
                        frame_acceleration(k, resolve_frame(robot, frame))[:3])
        for shown, ref in zip((p, v, a), expected):
            np.testing.assert_allclose(shown, ref, rtol=1e-11, atol=1e-11, err_msg=frame)
    assert data["position"] == next(iter(data["frames"].values()))[0]
    for f in ("exact", "thesis"):
        if data[f"tau_{f}"] is None:  # a floating base: the thesis formulation does not apply
            assert robot.floating and f == "thesis"
            continue
        d = cbkit.inverse_dynamics(robot, q, qd, qdd, formulation=f)
        np.testing.assert_allclose(data[f"tau_{f}"], d.tau, rtol=1e-11, atol=1e-9)


def press_slider(page, k: int, key: str) -> None:
    page.locator("[role=slider]").nth(k).focus()
    page.keyboard.press(key)


@pytest.mark.parametrize("name", cbkit.bundled_robots())
def test_each_thesis_robot_slider_moves_the_readouts(page, name):
    robot = cbkit.load_robot(name)
    before = load(page, name, robot.name)
    check_against_cbkit(robot, before)
    k = int(np.random.default_rng(len(name)).integers(robot.dof))
    thumb = page.locator("[role=slider]").nth(k)
    at_top = float(thumb.get_attribute("aria-valuenow")) >= float(thumb.get_attribute("aria-valuemax")) - 1e-9
    press_slider(page, k, "ArrowLeft" if at_top else "ArrowRight")
    after = wait_update(page, before["update"])
    step = math.radians(0.1) if robot.is_revolute_variable[k] else (robot.limits[k, 1] - robot.limits[k, 0]) / 1000
    moved = np.array(after["q"]) - np.array(before["q"])
    assert moved[k] == pytest.approx(-step if at_top else step, rel=1e-6)
    assert np.all(np.delete(moved, k) == 0)
    check_against_cbkit(robot, after)


def click_slider(page, k: int, fraction: float) -> None:
    """Click slider k's track at ``fraction`` of its length, as a person moves it (the
    arrow keys on a slider also drive viser's keyboard camera, which redraws the view)."""
    page.locator("[role=slider]").nth(k).wait_for(state="visible")  # the sliders of a robot just loaded
    track = page.locator(".mantine-Slider-root").nth(k)
    track.scroll_into_view_if_needed()
    box = track.bounding_box()
    page.mouse.click(box["x"] + box["width"] * fraction, box["y"] + box["height"] / 2)


def test_slider_to_readout_latency_on_the_t3(page):
    """A click on a slider's track to the new readouts in the page, and to the frame with
    them and the new view, measured in the page (``LATENCY_PROBE``), 30 moves; printed,
    not asserted. The readouts after the last move are cbkit's."""
    data = load(page, "cincinnati_t3", "Cincinnati Milacron T3")
    page.evaluate(LATENCY_PROBE)
    robot = cbkit.load_robot("cincinnati_t3")
    seen = []
    for i in range(30):
        click_slider(page, 1, 0.3 if i % 2 == 0 else 0.7)  # theta2, back and forth (off the thumb)
        data = wait_update(page, data["update"])
        seen.append(data["q"][1])
    assert len(set(np.round(seen[2:], 9))) == 2 and seen[2] < seen[3]  # the two clicked values, in turn
    check_against_cbkit(robot, data)
    page.wait_for_function("() => window.__paint.length >= 30")
    lat, paint = np.array(page.evaluate("window.__lat")), np.array(page.evaluate("window.__paint"))
    assert len(lat) == 30 and np.all(lat > 0) and np.all(paint >= lat)  # every move measured
    import os

    print(f"\nslider latency, T3, {len(lat)} moves, load average {os.getloadavg()[0]:.1f}: to the readouts median "
          f"{np.median(lat):.1f} ms, p90 {np.percentile(lat, 90):.1f} ms; to the frame with the view median "
          f"{np.median(paint):.1f} ms, p90 {np.percentile(paint, 90):.1f} ms")


def _canvas(page) -> np.ndarray:
    from PIL import Image

    png = page.screenshot()
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)
    return img[150:, : int(img.shape[1] * 0.72)]  # the 3-D view, not the control panel over it, nor the toasts


def test_editing_a_c_b_parameter_changes_the_drawing(page):
    import dataclasses

    before = load(page, "cincinnati_t3", "Cincinnati Milacron T3")
    tab(page, "Robot")
    page.wait_for_timeout(1000)  # the view settles (camera, first frames)
    shot = _canvas(page)
    page.wait_for_timeout(500)
    still = int((np.abs(_canvas(page) - shot).max(axis=2) > 40).sum())  # nothing edited: the control
    field(page, "h [m]").fill("2.0")  # joint 1's h: 1.5 -> 2.0 m
    after = wait_update(page, before["update"])
    tab(page, "Robot")
    page.wait_for_timeout(500)
    changed = int((np.abs(_canvas(page) - shot).max(axis=2) > 40).sum())
    assert changed > 500 and changed > 10 * still, (changed, still)
    t3 = cbkit.load_robot("cincinnati_t3")
    hand = dataclasses.replace(t3, joints=(dataclasses.replace(t3.joints[0], h=2.0),) + t3.joints[1:])
    check_against_cbkit(hand, after)
    assert after["position"][2] == pytest.approx(before["position"][2] + 0.5, abs=1e-12)  # h_1 is along the base Z


def test_an_invalid_mass_shows_its_error_beside_the_field_and_the_server_lives_on(page):
    before = load(page, "cincinnati_t3", "Cincinnati Milacron T3")
    tab(page, "Robot")
    field(page, "mass [kg]").fill("-2")
    message = page.get_by_text("must be >= 0, got -2.0")
    message.wait_for()
    assert message.is_visible()
    field(page, "mass [kg]").fill("lots")
    page.get_by_text("must be a number, got str 'lots'").wait_for()
    tab(page, "Motion")
    press_slider(page, 0, "ArrowRight")  # the server still answers, with the last valid robot
    after = wait_update(page, before["update"])
    check_against_cbkit(cbkit.load_robot("cincinnati_t3"), after)
    tab(page, "Robot")
    field(page, "mass [kg]").fill("1.4")
    page.get_by_text("must be a number").wait_for(state="hidden")


def test_save_a_robot_file_and_load_it_back(page, tmp_path):
    import dataclasses

    load(page, "cincinnati_t3", "Cincinnati Milacron T3")
    tab(page, "Robot")
    field(page, "r [m]").fill("0.25")  # joint 1's r: 0 -> 0.25 m
    target = tmp_path / "t3_edited.toml"
    tab(page, "Output")
    field(page, "Robot file to write (.toml)").fill(str(target))
    page.get_by_role("button", name="Save robot file").click()
    page.get_by_text("Wrote the robot file").wait_for()
    t3 = cbkit.load_robot("cincinnati_t3")
    hand = dataclasses.replace(t3, joints=(dataclasses.replace(t3.joints[0], r=0.25),) + t3.joints[1:])
    assert cbkit.load_robot(target) == hand
    # a file cbkit did not write: the page asks, and Cancel leaves it alone
    theirs = tmp_path / "theirs.toml"
    theirs.write_text("# not cbkit's\n")
    field(page, "Robot file to write (.toml)").fill(str(theirs))
    page.get_by_role("button", name="Save robot file").click()
    page.get_by_text("Replace a file cbkit did not write?").wait_for()
    page.get_by_role("button", name="Cancel").click()
    page.get_by_text("Not written (cancelled).").wait_for()
    assert theirs.read_text() == "# not cbkit's\n"
    # back to the bundled T3, then the saved file
    original = load(page, "cincinnati_t3", "Cincinnati Milacron T3")
    check_against_cbkit(t3, original)
    back = load(page, str(target), hand.name)
    check_against_cbkit(hand, back)
    assert back["position"] != original["position"]


def test_an_uploaded_file_goes_through_the_strict_parser(page, tmp_path):
    before = load(page, "cincinnati_t3", "Cincinnati Milacron T3")
    bad = tmp_path / "bad.toml"
    bad.write_text(cbkit.robot_to_toml(cbkit.load_robot("unimate_2000")).replace("mass = ", "mass = -", 1))
    tab(page, "Robot")
    page.locator("input[type=file]").set_input_files(str(bad))
    message = page.locator("p", has_text="Not loaded:")
    message.wait_for()
    assert "bad.toml: joint 1, key 'mass': must be &gt;= 0" not in message.inner_text()  # shown, not escaped twice
    assert "bad.toml: joint 1, key 'mass': must be >= 0" in message.inner_text()
    good = tmp_path / "scara.toml"
    good.write_text(cbkit.robot_to_toml(cbkit.load_robot("ibm_7576_scara")))
    page.locator("input[type=file]").set_input_files(str(good))
    after = wait_update(page, before["update"])
    assert after["robot"] == cbkit.load_robot("ibm_7576_scara").name
    check_against_cbkit(cbkit.load_robot("ibm_7576_scara"), after)


def _example_urdf(*parts):
    import sysconfig
    from pathlib import Path

    path = Path(sysconfig.get_paths()["purelib"], "cmeel.prefix", "share", "example-robot-data", "robots", *parts)
    if not path.exists():
        pytest.skip(f"example-robot-data is not installed ({path} is absent)")
    return path


def test_a_urdf_tree_loads_whole_shows_its_columns_and_its_slider_moves_it(page):
    """The Panda (a tree: the hand's two fingers, the second mimicking the first) through
    the page: the table names every joint's parent and the mimic coupling, a slider of the
    finger moves the readouts as cbkit computes them."""
    panda = _example_urdf("panda_description", "urdf", "panda.urdf")
    robot = cbkit.load_robot(panda)
    before = load(page, str(panda), robot.name)
    check_against_cbkit(robot, before)
    tab(page, "Robot")
    page.get_by_text("a tree, mimic joints").first.wait_for()
    finger2 = robot.joint_names.index("panda_finger_joint2") + 1
    folder = page.get_by_text(f"Joint {finger2} (P) panda_finger_joint2 on ", exact=False)
    folder.first.wait_for()
    assert "(mimic)" in folder.first.inner_text()
    k = robot.variable_names.index("panda_finger_joint1")
    tab(page, "Motion")
    press_slider(page, k, "ArrowRight")
    after = wait_update(page, before["update"])
    moved = np.array(after["q"]) - np.array(before["q"])
    assert moved[k] == pytest.approx((robot.limits[k, 1] - robot.limits[k, 0]) / 1000, rel=1e-6)
    check_against_cbkit(robot, after)
    load(page, "cincinnati_t3", "Cincinnati Milacron T3")
