"""Scaling of sweep throughput with the number of devices the scenario axis is sharded over.

Each point runs `lipmjax sweep CONFIG` in a fresh process with N devices: on a CPU host the
devices are forced (`XLA_FLAGS=--xla_force_host_platform_device_count=N`, which splits the
same cores, so this measures the sharding machinery and its overhead rather than more
hardware); on a multi-GPU host pass `--gpu` to use the first N GPUs (`--devices 0,..,N-1`).
Reads scenario-steps/s and run time from each manifest and checks that every table equals
the 1-device one.

    python benchmarks/bench_devices.py sweeps/default.toml --counts 1 2 4 --out scaling.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--counts", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument(
        "--gpu", action="store_true", help="use the first N GPUs instead of forced CPU devices"
    )
    ap.add_argument("--set", action="append", default=[], help="passed on to lipmjax sweep")
    ap.add_argument("--out")
    args = ap.parse_args()
    rows, first = [], None
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.counts:
            out = Path(tmp) / f"n{n}"
            env = dict(os.environ)
            cmd = [
                sys.executable,
                "-m",
                "lipmjax",
                "sweep",
                args.config,
                "--out",
                str(out),
                "--no-progress",
            ] + [x for s in args.set for x in ("--set", s)]
            if args.gpu:
                cmd += ["--devices", ",".join(str(i) for i in range(n))]
            else:
                env["JAX_PLATFORMS"] = "cpu"
                env["XLA_FLAGS"] = (
                    env.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={n}"
                ).strip()
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            wall = time.perf_counter() - t0
            m = json.loads((out / "manifest.json").read_text())
            table = pd.read_parquet(out / "results.parquet")
            if first is None:
                first = table
            same = table.equals(first)
            labels = all(
                (table[c].to_numpy() == first[c].to_numpy()).all()
                for c in ("fell", "criterion", "steps")
            )
            metric_diff = float(
                max((table[c] - first[c]).abs().max() for c in ("peak_icp_out", "peak_width"))
            )
            rows.append(
                {
                    "devices": n,
                    "device_kind": m["device_kind"],
                    "chunk_size": m["chunk_size"],
                    "run_s": m["run_s"],
                    "compile_s": m["compile_s"],
                    "wall_s": wall,
                    "scenario_steps_per_s": m["scenario_steps_per_s"],
                    "table_equal_to_1": same,
                    "labels_equal_to_1": labels,
                    "max_metric_diff_m": metric_diff,
                }
            )
            print(json.dumps(rows[-1]), flush=True)
    base = rows[0]["scenario_steps_per_s"]
    print(
        "\n| devices | kind | chunk | run [s] | scenario-steps/s | speed-up | efficiency | "
        "table == 1-device | labels == 1-device | max metric diff [m] |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        s = r["scenario_steps_per_s"] / base
        print(
            f"| {r['devices']} | {r['device_kind']} | {r['chunk_size']:,} | {r['run_s']:.2f} | "
            f"{r['scenario_steps_per_s']:.3g} | {s:.2f} | {s / (r['devices'] / rows[0]['devices']):.0%} | "
            f"{r['table_equal_to_1']} | {r['labels_equal_to_1']} | {r['max_metric_diff_m']:.1e} |"
        )
    if args.out:
        Path(args.out).write_text(
            json.dumps(
                {
                    "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
                    "command": " ".join(sys.argv),
                    "rows": rows,
                },
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
