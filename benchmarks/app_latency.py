"""Slider-to-readout latency of ``cbkit app``, measured in a real browser.

Serves the app on 127.0.0.1 (any free port), opens it in headless Chromium (Debian's
``chromium``, driven by Playwright), focuses a joint slider and presses the arrow keys
back and forth. In the page, a MutationObserver takes the time from each keydown to the
new readouts in the page; on the server, the slider's callback (readouts, bars, drawing,
engines' check) is timed. Prints both: mean, RMS, median, max.

    .venv/bin/python benchmarks/app_latency.py [--robot cincinnati_t3] [--moves 50] [--viewport 1500x950]
"""

from __future__ import annotations

import argparse
import shutil
import threading
import time

import numpy as np

from cbkit.app.ui import LATENCY_PROBE

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def stats(x) -> str:
    x = np.asarray(x, dtype=float)
    return (f"mean {x.mean():.1f} ms, RMS {np.sqrt((x ** 2).mean()):.1f} ms, median {np.median(x):.1f} ms, "
            f"max {x.max():.1f} ms ({len(x)} moves)")


def main() -> None:
    from playwright.sync_api import sync_playwright

    from cbkit.app.model import AppModel
    from cbkit.app.ui import App

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="cincinnati_t3")
    p.add_argument("--moves", type=int, default=50)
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
            browser = pw.chromium.launch(executable_path=chromium, args=ARGS)
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(app.url)
            page.get_by_role("tab", name="Motion").click()
            page.locator("#cbkit-readouts").wait_for(state="attached")
            time.sleep(8)  # the engines load (the check runs at every move, as in use)
            page.evaluate(LATENCY_PROBE)
            server_ms.clear()
            for i in range(args.moves):
                before = page.evaluate("window.__lat.length")
                page.locator("[role=slider]").nth(args.slider).focus()
                page.keyboard.press("ArrowRight" if i % 2 == 0 else "ArrowLeft")
                page.wait_for_function("n => window.__lat.length > n", arg=before, timeout=30_000)
            lat = page.evaluate("window.__lat")
            browser.close()
    finally:
        app.stop()
    print(f"{args.robot}, viewport {args.viewport}, headless Chromium")
    print(f"  keydown to new readouts in the page: {stats(lat)}")
    print(f"  server callback (readouts, bars, drawing, engines' check): {stats(server_ms)}")


if __name__ == "__main__":
    main()
