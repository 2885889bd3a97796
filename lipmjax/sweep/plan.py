"""Before any work: what a sweep will cost (device and host memory, disk, time from one measured
probe chunk) and whether it is refused (:func:`check_resources`); ``--dry-run``."""

from __future__ import annotations

import math
import os
import shutil
import time
from pathlib import Path

import pandas as pd

from lipmjax import backends
from lipmjax.scenarios.config import ConfigError, SweepConfig
from lipmjax.sweep.chunks import LazyGrid
from lipmjax.sweep.program import (
    ChunkRunner,
    DevicePlan,
    batched_params,
    plan_devices,
    swept_leaf_columns,
)
from lipmjax.sweep.reference import method_reference, resolve_rows

# Host memory model of a sweep (the estimate of --dry-run and the check before work). Measured
# on this project's 2-core CPU machine with the default sweep (benchmarks/bench_e2e.py) and the
# huge grid (benchmarks/bench_host.py): the interpreter with JAX, pandas, pyarrow and
# matplotlib loaded and the rollouts compiled; in scenarios mode the chunk's host columns and
# outcome (about 2 KB per row in flight, with a margin); in cells mode nothing per row on an
# accelerator (the grid is decoded and reduced on the device), and on a CPU the device
# buffers of the chunks in flight, which are host memory (decoded leaves, outcome, cell
# reduction: about 200 B per row, with a margin); a cell's accumulators and table row (about
# 0.5 KB). Nothing is held per row of the whole grid (the done rows are ranges).
HOST_BASE_BYTES = 600 << 20


HOST_BYTES_PER_CHUNK_ROW = 2048


HOST_BYTES_PER_CHUNK_ROW_CPU_CELLS = 256


HOST_BYTES_PER_CELL = 512


# [B] on disk per result row (scenarios mode): the part plus its copy in results.parquet;
# the default sweep's table is about 9 B per row compressed, a margin for noisier metrics
DISK_BYTES_PER_ROW = 64


DISK_BYTES_PER_CELL = 128


def _available_memory() -> int | None:
    """[B] host memory available to a new process (MemAvailable), or None if unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def estimate(cfg: SweepConfig, plan: DevicePlan, grid: LazyGrid) -> dict:
    """What a sweep will take, from its config and device plan alone: scenarios and chunks per
    method, device memory per device, host memory and output size (the constants above)."""
    rows, methods = grid.n_rows, len(cfg.sweep.methods)
    cells = grid.n_scenarios
    chunk = plan.chunk_size
    n_chunks = math.ceil(rows / chunk)
    spec = backends.get(cfg.sweep.backend)
    cells_mode = cfg.sweep.table == "cells"
    per_row = (HOST_BYTES_PER_CHUNK_ROW if not cells_mode else
               HOST_BYTES_PER_CHUNK_ROW_CPU_CELLS if plan.devices[0].platform == "cpu" else 0)
    host = HOST_BASE_BYTES + chunk * per_row + methods * cells * HOST_BYTES_PER_CELL
    disk = methods * cells * DISK_BYTES_PER_CELL * (2 if cells_mode else 1) + (
        0 if cells_mode else 2 * methods * rows * DISK_BYTES_PER_ROW)
    return {"scenarios_per_method": rows, "cells_per_method": cells, "methods": methods,
            "chunk_size": chunk, "chunks_per_method": n_chunks,
            "devices": len(plan.devices), "engine": plan.engine,
            "device_bytes_per_device": chunk // len(plan.devices) * spec.bytes_per_scenario,
            "host_bytes": int(host), "disk_bytes": int(disk), "table": cfg.sweep.table}


def _gb(b: float) -> str:
    if b < 1e6:
        return f"{b / 1e3:.0f} kB"
    return f"{b / 1e9:.2f} GB" if b >= 1e8 else f"{b / 1e6:.0f} MB"


# a sweep of at least this many rows (all methods) says what it is about to do before it starts
LARGE_SWEEP_ROWS = 1_000_000


def plan_text(est: dict) -> str:
    """One line of :func:`estimate`: scenarios, chunks, memory, output."""
    return (f"{est['scenarios_per_method']:,} scenarios per method x {est['methods']} methods in "
            f"{est['chunks_per_method']:,} chunks of {est['chunk_size']:,} per method "
            f"(table = '{est['table']}'); estimated host memory {_gb(est['host_bytes'])}, "
            f"output {_gb(est['disk_bytes'])}")


def check_resources(cfg: SweepConfig, est: dict, out: Path) -> None:
    """Refuse, before any work, a sweep whose estimated host memory or output size exceeds
    what this machine has, naming the config keys that would fix it (``[sweep] memory_check =
    false`` skips the check)."""
    if not cfg.sweep.memory_check:
        return
    fixes = ("set [sweep] table = \"cells\" (per-cell counts reduced on the device: memory and "
             "output follow the cells, not the replicas), or lower [sweep] chunk_size, "
             "sweep.replicas or the number of axis values" if cfg.sweep.table == "scenarios"
             else "lower [sweep] chunk_size or the number of axis values (cells)")
    avail = _available_memory()
    if avail is not None and est["host_bytes"] > avail:
        raise ConfigError(
            f"this sweep needs about {_gb(est['host_bytes'])} of host memory "
            f"({est['scenarios_per_method']:,} scenarios x {est['methods']} methods, "
            f"table = '{cfg.sweep.table}', chunk_size {est['chunk_size']:,}) and this machine "
            f"has {_gb(avail)} available: {fixes}; or [sweep] memory_check = false to run "
            "anyway (lipmjax sweep CONFIG --dry-run shows the estimate)")
    probe = out if out.exists() else next((p for p in out.parents if p.exists()), Path("."))
    free = shutil.disk_usage(probe).free
    if est["disk_bytes"] > free:
        raise ConfigError(
            f"this sweep writes about {_gb(est['disk_bytes'])} into '{out}' "
            f"(table = '{cfg.sweep.table}') and its filesystem has {_gb(free)} free: {fixes}; "
            "or [sweep] memory_check = false to run anyway")


# scenarios per device of the dry run's measured chunk: a CPU runs near its steady rate from
# a few thousand per device (BENCHMARKS.md); a GPU needs about 10^5 to leave its fixed cost
PROBE_ROWS_CPU = 4096


PROBE_ROWS_ACCELERATOR = 1 << 17


def dry_run(cfg: SweepConfig, out: Path, device_ids: list[int] | None = None) -> str:
    """``lipmjax sweep CONFIG --dry-run``: scenarios and chunks per method, the estimated device
    and host memory and output size (:func:`estimate`), whether the sweep would be refused
    (:func:`check_resources`), and the time estimated from one short measured chunk of the first
    method (its compile, and its run rate; a small chunk runs no faster than a large one, so
    the estimate is an upper bound). Writes nothing."""
    import dataclasses

    import jax
    import jax.numpy as jnp

    dtype = jnp.float64 if cfg.sweep.x64 else jnp.float32
    grid = LazyGrid(cfg)
    plan = plan_devices(cfg, device_ids, grid.n_rows)
    est = estimate(cfg, plan, grid)
    try:
        check_resources(cfg, est, out)
        verdict = "fits this machine"
    except ConfigError as err:
        verdict = f"REFUSED before work: {err}"
    n_dev = len(plan.devices)
    per_dev = PROBE_ROWS_CPU if plan.devices[0].platform == "cpu" else PROBE_ROWS_ACCELERATOR
    k = int(min(plan.chunk_size, per_dev * n_dev, math.ceil(grid.n_rows / n_dev) * n_dev))
    method = cfg.sweep.methods[0]
    n_steps = int(round(cfg.sweep.horizon / float(cfg.base_params().dt)))
    t0 = time.perf_counter()
    ref, _ = method_reference(cfg, method, dtype)
    cycle_s = time.perf_counter() - t0
    info: dict = {}
    runner = ChunkRunner(cfg, method, n_steps, dataclasses.replace(plan, chunk_size=k), info)
    # the probe's rows without jitter: the jitter changes no timing
    nominal = LazyGrid(cfg.model_copy(update={"jitter": type(cfg.jitter)()}))
    rows = resolve_rows(nominal.rows(0, min(k, grid.n_rows)), ref, cfg, method)
    pad = k - len(rows)
    rows = pd.concat([rows, rows.iloc[[-1] * pad]]) if pad else rows
    params, in_axes = batched_params(cfg, swept_leaf_columns(rows, cfg), dtype)
    jax.block_until_ready(runner(params, in_axes))  # compiles
    t0 = time.perf_counter()
    jax.block_until_ready(runner(params, in_axes))
    run_s = time.perf_counter() - t0
    rate = k / run_s
    methods = len(cfg.sweep.methods)
    compute_s = methods * grid.n_rows / rate
    compiles = 1 if backends.get(cfg.sweep.backend).one_program else methods  # one program
    total_s = compiles * info["compile_s"] + methods * cycle_s + compute_s
    avail = _available_memory()
    lines = [
        f"dry run of sweep '{cfg.sweep.name}' into '{out}' (nothing written)",
        f"  scenarios per method: {grid.n_rows:,} ({grid.n_scenarios:,} cells x "
        f"{cfg.sweep.replicas} replica{'s' if cfg.sweep.replicas > 1 else ''}), methods: "
        f"{', '.join(cfg.sweep.methods)}",
        f"  table: {cfg.sweep.table}; devices: {n_dev} x {plan.devices[0].device_kind} "
        f"({plan.devices[0].platform}), engine {plan.engine}",
        f"  chunks per method: {est['chunks_per_method']:,} of {plan.chunk_size:,} scenarios "
        f"(ceil({grid.n_rows:,} / {plan.chunk_size:,}))",
        f"  estimated device memory: {_gb(est['device_bytes_per_device'])} per device "
        f"(chunk / devices x {backends.get(cfg.sweep.backend).bytes_per_scenario:,} B per "
        "scenario, a wide margin)",
        f"  estimated host memory: {_gb(est['host_bytes'])} (available: "
        f"{_gb(avail) if avail else 'unknown'}); output: about {_gb(est['disk_bytes'])}",
        f"  measured: {k:,}-scenario chunk of '{method}': compile {info['compile_s']:.1f} s, "
        f"run {run_s:.3f} s ({rate * n_steps:.3g} scenario-steps/s); unpushed cycle "
        f"{cycle_s:.1f} s",
        f"  estimated time: {total_s:.0f} s ({compiles} x compile, {methods} x cycle, "
        f"{compute_s:.0f} s of rollouts at the measured rate), plus host work",
        f"  verdict: {verdict}",
    ]
    return "\n".join(lines)

