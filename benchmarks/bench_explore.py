"""Click-to-replay time of ``lipmjax explore``: the server's answer to one click on a map cell
(both methods replayed through ``lipmjax.sweep.replay.replay_row`` with a recorded trace, checked
against the stored rows; for a rigid-body sweep also MuJoCo's rendered frames, timed apart as
``render_s``).

Starts ``python -m lipmjax explore DIR --port 0 --no-browser`` (the CLI, as a user would), waits
for its URL, then posts ``--clicks`` replays of different scenarios, one after the other, and
times each answer on the client (wall) and on the server (``replay_s``). The first click loads
(or compiles) the sweep's chunk program; the later ones run it. Prints JSON:

    python benchmarks/bench_explore.py results/default --clicks 6 \
        --out benchmarks/results/explore_cpu.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pandas as pd


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results_dir")
    parser.add_argument("--clicks", type=int, default=6)
    parser.add_argument("--out")
    parser.add_argument("--timeout", type=float, default=600.0)
    args = parser.parse_args()
    folder = Path(args.results_dir)
    cells = pd.read_parquet(folder / "cells.parquet", columns=["scenario"])
    scenarios = cells["scenario"].drop_duplicates().to_numpy()
    picks = [int(scenarios[int(i * (len(scenarios) - 1) / max(args.clicks - 1, 1))])
             for i in range(args.clicks)]
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "lipmjax", "explore", str(folder), "--port",
                             "0", "--no-browser"], stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        url = line.split(" at ")[1].split()[0]
        started = time.perf_counter() - t0
        clicks = []
        for scenario in picks:
            body = json.dumps({"sweep": 0, "scenario": scenario}).encode()
            req = urllib.request.Request(url + "api/replay", body,
                                         {"Content-Type": "application/json"})
            t = time.perf_counter()
            with urllib.request.urlopen(req, timeout=args.timeout) as r:
                res = json.loads(r.read())
            rendered = res.get("rendered") or {}
            clicks.append({"scenario": scenario, "wall_s": time.perf_counter() - t,
                           "server_replay_s": res["replay_s"], "equal": res["equal"],
                           # the rigid robot's MuJoCo frames (MJX sweeps): their time and count
                           "render_s": rendered.get("render_s"),
                           "rendered_frames": {k: len(v) for k, v in
                                               rendered.get("frames", {}).items()} or None,
                           "rendered_note": rendered.get("note")})
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    import jax

    record = {"results_dir": str(folder), "server_start_s": started, "clicks": clicks,
              "first_click_s": clicks[0]["wall_s"],
              "later_clicks_median_s": float(pd.Series([c["wall_s"] for c in clicks[1:]]).median())
              if len(clicks) > 1 else None,
              "machine": platform.processor() or platform.machine(), "cores": os.cpu_count(),
              "python": platform.python_version(), "jax": jax.__version__,
              "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    text = json.dumps(record, indent=1)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
