"""The host side of a huge sweep, measured on a CPU: every stage of ``lipmjax sweep`` but the
device's compute, with a program of zero ticks.

    python benchmarks/bench_host.py                      # sweeps/huge.toml, GPU-sized chunks
    python benchmarks/bench_host.py --chunk 1048576 --out benchmarks/results/host_cpu.json

Runs :func:`lipmjax.sweep.runner.run_sweep` on ``sweeps/huge.toml`` (1e8 scenarios per method,
cells mode; ``--config`` / ``--set`` change it) in a fresh child process per run, with the chunk
function's ticks set to 0 (``ChunkRunner.n_steps``): the grid decode, the rollout's init and
finish, the cell reduction, the copies, the part files, the references (unpushed cycles) and the
tables all run as in a real sweep; only the ticks do not. The devices' programs (decode,
zero-tick chunk, reduction) are timed apart: each call is waited for, its time counted as
``device`` (this removes the overlap of device compute with the host's work that a sweep has,
so the host figure is an upper bound) and the first call of each as ``compile``.

``host_ns_per_scenario`` = (wall of the run - device - compile - limits) / scenarios (all
methods): the time the main thread spends on the host's work (``limits``: the search for each
cell's ideal-controller limit, :func:`lipmjax.sweep.limits.cell_limits`, a device program of its
own, timed with its inputs' preparation and its results' copy); the part files are written by a thread of
their own while the main thread waits for the device (their serial sum is printed too).
Run 1 starts with an empty persistent cache (``JAX_COMPILATION_CACHE_DIR``: the exported
programs and the stored unpushed cycles), run 2 reuses it (a second run of the same study).
Prints per run one line ``host_ns_per_scenario: X`` and the per-stage split, and the child's
peak RSS (``ru_maxrss``); ``--out`` writes the JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lipmjax.sweep import limits, program, reference, store

# The GPU sweep's chunk on an H100: 4,194,304 scenarios (program.auto_chunk_size)
GPU_CHUNK = 4_194_304
WRITER = "part files (writer thread, overlapped)"
LIMITS = "limits (the cells' ideal-controller search, device)"


def child(args) -> dict:
    """One run in this process: the timed sweep (run_sweep) with zero ticks."""
    from lipmjax.runtime import xla_flags

    xla_flags.use_all_cpu_cores()
    import jax

    from lipmjax.scenarios.config import load_config
    from lipmjax.sweep import runner

    sets = {"sweep.chunk_size": args.chunk, **dict(s.split("=", 1) for s in args.set)}
    sets = {k: (json.loads(v) if isinstance(v, str) else v) for k, v in sets.items()}
    cfg = load_config(args.config, sets)
    stages: dict[str, float] = {}
    seen: set = set()

    def timed(stage, fn, device=False):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            res = fn(*a, **k)
            if device:
                jax.block_until_ready(res)
                key = (stage, id(a[0]))  # the first call of each program: its compilation
                name = "compile" if key not in seen else stage
                seen.add(key)
            else:
                name = stage
            stages[name] = stages.get(name, 0.0) + time.perf_counter() - t0
            return res
        return wrapper

    init = program.ChunkRunner.__init__

    def zero_ticks(self, cfg, method, n_steps, *a, **k):
        init(self, cfg, method, 0, *a, **k)

    program.ChunkRunner.__init__ = zero_ticks
    program.ChunkRunner.__call__ = timed("device", program.ChunkRunner.__call__, device=True)
    program.ChunkRunner.reduce = timed("device", program.ChunkRunner.reduce, device=True)
    program.GridDecoder.__call__ = timed("device", program.GridDecoder.__call__, device=True)
    program.GridDecoder.__init__ = timed("decoder setup (tables, base params)",
                                        program.GridDecoder.__init__)
    # the ideal-controller limit of every cell (lipmjax.sweep.limits, the cells table's limit
    # columns): a search that runs on the devices, as the chunks do (on a GPU, there)
    limits.cell_limits = timed(LIMITS, limits.cell_limits)
    # the functions are patched where the runner calls them (it imports them by name)
    runner.method_reference = timed("references (unpushed cycles)", reference.method_reference)
    runner.write_parquet_atomic = timed(WRITER, store.write_parquet_atomic)
    runner.merge_parts = timed("tables (merge, cells.parquet)", store.merge_parts)
    with tempfile.TemporaryDirectory(prefix="lipmjax-host-") as tmp:
        t0 = time.perf_counter()
        manifest = runner.run_sweep(cfg, Path(tmp) / "out", progress=False, log=lambda m: None)
        wall = time.perf_counter() - t0
    n = sum(t["scenarios"] for t in manifest["timing"].values())
    # the compiled chunk function's time: ChunkRunner.__call__ includes it on its first call
    compile_chunk = sum(t.get("compile_s", 0.0) for t in manifest["timing"].values())
    stages["compile"] = stages.get("compile", 0.0)
    # the part files are written by a thread of their own, beside the main thread's work
    accounted = sum(v for k, v in stages.items() if k != WRITER)
    stages["other (loop, copies, checks)"] = wall - accounted
    host = wall - stages["device"] - stages["compile"] - stages.get(LIMITS, 0.0)
    serial = host + stages.get(WRITER, 0.0)
    return {"wall_s": wall, "scenarios": n, "chunk_size": manifest["chunk_size"],
            "devices": len(manifest.get("devices") or []), "stages_s": stages,
            "compile_chunk_s": compile_chunk, "host_s": host,
            "host_ns_per_scenario": host / n * 1e9,
            "host_ns_per_scenario_serial": serial / n * 1e9,
            "traced_programs": manifest.get("traced_programs")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="sweeps/huge.toml")
    ap.add_argument("--chunk", type=int, default=GPU_CHUNK, help="sweep.chunk_size")
    ap.add_argument("--set", action="append", default=[], help="KEY=JSON, as lipmjax --set")
    ap.add_argument("--runs", type=int, default=2, help="runs sharing one cache (cold, warm)")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args)))
        return 0
    import jax

    result = {"date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "host": platform.node(), "cpu_count": os.cpu_count(),
              "python": platform.python_version(), "jax": jax.__version__,
              "command": " ".join(sys.argv), "runs": []}
    with tempfile.TemporaryDirectory(prefix="lipmjax-host-cache-") as cache:
        env = dict(os.environ, JAX_COMPILATION_CACHE_DIR=cache, JAX_PLATFORMS="cpu")
        cmd = [sys.executable, __file__, "--child", "--config", args.config,
               "--chunk", str(args.chunk)] + [x for s in args.set for x in ("--set", s)]
        for i in range(args.runs):
            proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE)
            out = proc.stdout.read().decode()
            _, status, usage = os.wait4(proc.pid, 0)
            if os.waitstatus_to_exitcode(status):
                print(out, file=sys.stderr)
                return 1
            rec = json.loads(out.strip().splitlines()[-1])
            rec["peak_rss_bytes"] = usage.ru_maxrss * 1024  # KiB on Linux
            rec["run"] = "cold cache" if i == 0 else "warm cache"
            result["runs"].append(rec)
            print(f"run {i + 1} ({rec['run']}): {rec['scenarios']:,} scenarios, chunk "
                  f"{rec['chunk_size']:,}, wall {rec['wall_s']:.1f} s, peak RSS "
                  f"{rec['peak_rss_bytes'] / 1e9:.2f} GB")
            for name, sec in sorted(rec["stages_s"].items(), key=lambda kv: -kv[1]):
                print(f"  {name:38s} {sec:8.2f} s  {sec / rec['scenarios'] * 1e9:7.1f} ns/scenario")
            print(f"  (serial sum of the host stages, the writer thread's included: "
                  f"{rec['host_ns_per_scenario_serial']:.1f} ns/scenario)")
            print(f"host_ns_per_scenario: {rec['host_ns_per_scenario']:.1f}")
    if args.out:
        args.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
