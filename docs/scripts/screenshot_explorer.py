"""Screenshot of ``lipmjax explore`` after a click on a cell (docs/explorer.png):

    PYTHONPATH=. python docs/scripts/screenshot_explorer.py results/a results/b \
        --click 0.5,0.75 --out docs/explorer.png

Starts ``python -m lipmjax explore FOLDERS --port 0 --no-browser`` (the command a user runs: its
XLA flags are the sweep's, so that a rigid-body replay is bit-identical), opens the page in a
headless Chromium (Playwright, the system's ``chromium``), clicks the first map of the first folder at
the fraction (x, y) of its plot area from the top left, waits for the replay, pauses the
animation at ``--tick`` and writes a full-page PNG. Prints the replay's status line and any page
error (and exits 1 on one).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+")
    parser.add_argument("--click", default="0.5,0.5", help="x,y fractions of the plot area")
    parser.add_argument("--tick", type=int, default=150, help="animation tick to show")
    parser.add_argument("--width", type=int, default=1600)
    parser.add_argument("--out", default="explorer.png")
    args = parser.parse_args()

    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        sys.exit("no chromium on PATH (apt-get install chromium)")
    server = subprocess.Popen([sys.executable, "-m", "lipmjax", "explore", *args.folders,
                               "--port", "0", "--no-browser"], stdout=subprocess.PIPE, text=True)
    line = server.stdout.readline()  # "lipmjax explore: serving ... at URL (Ctrl-C stops)"
    if " at " not in line:
        server.kill()
        sys.exit(f"lipmjax explore did not start: {line.strip()}")
    url = line.split(" at ")[1].split()[0]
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
        server.terminate()
        server.wait(timeout=30)
    for e in errors:
        print("page error:", e)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
