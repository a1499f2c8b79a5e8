"""Slider-to-readout latency of ``cbkit app``, measured in a real browser.

Serves the app on 127.0.0.1 (any free port), opens it in headless Chromium (Debian's
``chromium``, driven by Playwright) and moves a joint slider back and forth: clicks on its
track (default), or the arrow keys on it (``--input keys``). In the page (``cbkit.app.ui.LATENCY_PROBE``), a MutationObserver takes the
time from each keydown to the new readouts in the page, and to the next animation frame
(the frame that applied the readouts and the new 3-D view has been handed to the
screen); on the server, the slider's callback (readouts, bars, drawing) is timed. Prints
median, p90, mean, max of each, and the machine's load average.

    .venv/bin/python benchmarks/app_latency.py [--robot cincinnati_t3] [--moves 30] [--viewport 1500x950]
        [--gl swiftshader|llvmpipe] [--input mouse|keys] [--pause 0.5]

``--gl``: the browser's software WebGL: SwiftShader with software compositing
(``--disable-gpu``, the browser test's setting, default) or Mesa's llvmpipe through ANGLE
(``--use-angle=gl-egl``, where Mesa's EGL is installed).
"""

from __future__ import annotations

import argparse
import os
import shutil
import threading
import time

import numpy as np

from cbkit.app.ui import LATENCY_PROBE

ARGS = ["--headless", "--no-sandbox", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


GL = {"swiftshader": ["--disable-gpu"],
      "llvmpipe": ["--use-gl=angle", "--use-angle=gl-egl", "--ignore-gpu-blocklist"]}


def stats(x) -> str:
    x = np.asarray(x, dtype=float)
    return (f"median {np.median(x):.1f} ms, p90 {np.percentile(x, 90):.1f} ms, mean {x.mean():.1f} ms, "
            f"max {x.max():.1f} ms ({len(x)} moves)")


def main() -> None:
    from playwright.sync_api import sync_playwright

    from cbkit.app.model import AppModel
    from cbkit.app.ui import App

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="cincinnati_t3")
    p.add_argument("--moves", type=int, default=30)
    p.add_argument("--gl", choices=sorted(GL), default="swiftshader")
    p.add_argument("--input", choices=("mouse", "keys"), default="mouse",
                   help="mouse: click the slider's track at 45%% and 55%% in turn (as a person moves it; "
                        "default); keys: the arrow keys on the focused slider, which viser's keyboard camera "
                        "controls also take (they orbit the view and redraw it at every press)")
    p.add_argument("--pause", type=float, default=0.0,
                   help="seconds between a move's new readouts and the next key (default 0: at once; 0.5: "
                        "past the 250 ms viser keeps drawing after a change, as a person pressing a key)")
    p.add_argument("--viewport", default="1500x950")
    p.add_argument("--slider", type=int, default=1, help="0-based index of the slider moved (default theta2)")
    args = p.parse_args()
    width, height = (int(v) for v in args.viewport.split("x"))
    chromium = shutil.which("chromium")
    if chromium is None:
        raise SystemExit("no chromium installed (apt-get install chromium)")

    app = App(AppModel(args.robot), port=0)
    server_ms = []
    move = app._move

    def timed(k, value):
        t = time.perf_counter()
        move(k, value)
        server_ms.append(1e3 * (time.perf_counter() - t))

    app._move = timed
    app._build_motion()  # the sliders call the timed callback
    threading.Thread(target=app.load_engines, daemon=True).start()
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, args=ARGS + GL[args.gl])
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(app.url)
            page.get_by_role("tab", name="Motion").click()
            page.locator("#cbkit-readouts").wait_for(state="attached")
            time.sleep(8)  # the engines load (the check runs at every move, as in use)
            page.evaluate(LATENCY_PROBE)
            server_ms.clear()
            for i in range(args.moves):
                before = page.evaluate("window.__lat.length")
                if args.input == "mouse":
                    track = page.locator(".mantine-Slider-root").nth(args.slider)
                    track.scroll_into_view_if_needed()
                    box = track.bounding_box()
                    page.mouse.click(box["x"] + box["width"] * (0.45 if i % 2 == 0 else 0.55),
                                     box["y"] + box["height"] / 2)
                else:
                    page.locator("[role=slider]").nth(args.slider).focus()
                    page.keyboard.press("ArrowRight" if i % 2 == 0 else "ArrowLeft")
                page.wait_for_function("n => window.__lat.length > n", arg=before, timeout=30_000)
                if args.pause:
                    time.sleep(args.pause)
            page.wait_for_function("n => window.__paint.length >= n", arg=args.moves)
            lat, paint = page.evaluate("window.__lat"), page.evaluate("window.__paint")
            browser.close()
    finally:
        app.stop()
    load = os.getloadavg()
    print(f"{args.robot}, viewport {args.viewport}, headless Chromium, {args.gl}, {args.input}; load average "
          f"{load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores")
    print(f"  input to new readouts in the page: {stats(lat)}")
    print(f"  input to the frame with them (and the view) done: {stats(paint)}")
    print(f"  server callback (readouts, bars, drawing): {stats(server_ms)}")


if __name__ == "__main__":
    main()
