"""Screenshot of ``lipmjax explore`` after a click on a cell (docs/explorer.png):

    PYTHONPATH=. python docs/scripts/screenshot_explorer.py results/a results/b \
        --click 0.5,0.75 --out docs/explorer.png

Serves the folders in-process (the explorer's own ``create_app``), opens the page in a headless
Chromium (Playwright, the system's ``chromium``), clicks the first map of the first folder at
the fraction (x, y) of its plot area from the top left, waits for the replay, pauses the
animation at ``--tick`` and writes a full-page PNG. Prints the replay's status line and any page
error (and exits 1 on one).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import threading
import time
from pathlib import Path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+")
    parser.add_argument("--click", default="0.5,0.5", help="x,y fractions of the plot area")
    parser.add_argument("--tick", type=int, default=150, help="animation tick to show")
    parser.add_argument("--width", type=int, default=1600)
    parser.add_argument("--out", default="explorer.png")
    args = parser.parse_args()

    from playwright.sync_api import sync_playwright

    from lipmjax.explore.server import bind, create_app, serve

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        sys.exit("no chromium on PATH (apt-get install chromium)")
    sock = bind("127.0.0.1", 0)
    server = serve(create_app([Path(f) for f in args.folders]), sock)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    url = f"http://127.0.0.1:{sock.getsockname()[1]}/"
    fx, fy = (float(v) for v in args.click.split(","))
    errors: list[str] = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": args.width, "height": 1000})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.set_default_timeout(1_800_000)
            page.goto(url)
            page.wait_for_selector("body[data-ready=true]")
            loc = page.locator("#sweep-0 .map-0 .nsewdrag").first
            box = loc.bounding_box()
            page.mouse.click(box["x"] + box["width"] * fx, box["y"] + box["height"] * fy)
            page.wait_for_selector("#replay-status[data-state=done]")
            page.click("#anim-play")  # pause
            page.locator("#anim-time").fill(str(args.tick))
            time.sleep(1.0)
            print(page.inner_text("#replay-status"))
            page.screenshot(path=args.out, full_page=True)
            browser.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)
    for e in errors:
        print("page error:", e)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
