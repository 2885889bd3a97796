"""The sweep runner: chunked, sharded over local devices, resumable, deterministic.

Scenarios are the rows of :func:`lipmjax.scenarios.grid.scenario_grid`, per method, built a chunk
at a time (:class:`lipmjax.sweep.chunks.LazyGrid`: host memory follows the chunk, not the
grid). They run in fixed-size chunks (the last one padded, so one compilation serves every
chunk), each chunk a ``jit(vmap(rollout))`` whose scenario axis is sharded over a 1-D mesh of
the chosen local devices (``NamedSharding``). Every finished chunk is written at once as its own
Parquet part (named by its row range, written atomically): its rows (``table = "scenarios"``)
or its per-cell sums reduced on the device (``table = "cells"``, :mod:`lipmjax.io.cells`).
An interrupted sweep loses at most the chunk in flight and a re-run computes only the missing
chunks (a part that does not read back is recomputed). In a multi-process run
(``jax.distributed``) each process takes every ``process_count``-th chunk and writes its own
parts; process 0 streams them into the tables.

Stages (``manifest.json`` ``stage``): ``running`` (chunks), ``rows`` (tables written),
``boundary`` (bisection running), ``report`` (figures and summary being drawn; a sweep whose
report failed stays there, and ``lipmjax plot`` redraws it), ``finished``. The output folder is locked for the run
(:mod:`lipmjax.io.lock`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from lipmjax import backends
from lipmjax.runtime import export_cache
from lipmjax.scenarios import axes as axes_table
from lipmjax.scenarios.config import ConfigError, SweepConfig
from lipmjax.scenarios.grid import resolve_onsets, swept_columns
from lipmjax.sweep.chunks import LazyGrid, jitter_dtype

PARTS = "parts"
STAMP = "sweep.json"


@dataclass(frozen=True)
class DevicePlan:
    """Where and in what chunks a sweep runs."""

    devices: tuple
    chunk_size: int
    process_index: int = 0
    process_count: int = 1
    engine: str = "xla"  # the resolved sweep.engine: "xla" or "triton"


# ---------------------------------------------------------------------------- devices

def plan_devices(cfg: SweepConfig, device_ids: list[int] | None, n_rows: int) -> DevicePlan:
    """Pick the local devices and a chunk size that fits their memory."""
    import jax

    local = jax.local_devices()
    if device_ids:
        bad = [i for i in device_ids if i < 0 or i >= len(local)]
        if bad:
            raise ConfigError(f"--devices {bad}: only local devices 0..{len(local) - 1} exist "
                              f"({local[0].platform})")
        devices = tuple(local[i] for i in device_ids)
    else:
        devices = tuple(local)
    n_dev = len(devices)
    if cfg.sweep.chunk_size:
        chunk = cfg.sweep.chunk_size
    else:
        chunk = auto_chunk_size(devices[0], cfg.sweep.backend) * n_dev
    per_proc = math.ceil(n_rows / max(jax.process_count(), 1))
    chunk = min(chunk, max(per_proc, 1))
    chunk = int(math.ceil(chunk / n_dev) * n_dev)  # a multiple of the device count
    return DevicePlan(devices, chunk, jax.process_index(), jax.process_count(),
                      resolve_engine(cfg, devices))


def resolve_engine(cfg: SweepConfig, devices) -> str:
    """``sweep.engine`` for these devices: ``auto`` is triton on CUDA GPUs (point-mass backend,
    float32), xla otherwise; ``triton`` anywhere but on CUDA GPUs is an error (before any
    work)."""
    cuda = all(d.platform in ("gpu", "cuda")
               and "rocm" not in str(getattr(d.client, "platform_version", "")).lower()
               for d in devices)
    engine = cfg.sweep.engine
    if engine == "auto":
        kernel_ok = "triton" in backends.get(cfg.sweep.backend).engines and not cfg.sweep.x64
        return "triton" if cuda and kernel_ok else "xla"
    if engine == "triton" and not cuda:
        raise ConfigError(f"sweep.engine = 'triton': runs on CUDA GPUs only, and this run's "
                          f"devices are {devices[0].platform} ({devices[0].device_kind}); use "
                          "'auto' or 'xla'")
    return engine


def auto_chunk_size(device, backend: str = "point_mass") -> int:
    """Scenarios per device per chunk: a quarter of the device memory on accelerators (at the
    backend's ``bytes_per_scenario``), the backend's ``cpu_chunk_size`` on CPU
    (:mod:`lipmjax.backends`)."""
    spec = backends.get(backend)
    if device.platform == "cpu":
        return spec.cpu_chunk_size
    try:
        limit = device.memory_stats()["bytes_limit"]
    except Exception:  # noqa: BLE001 - a backend without memory stats
        limit = 8 << 30
    per = spec.bytes_per_scenario
    return int(2 ** math.floor(math.log2(max(limit // 4 // per, 1024))))


# ------------------------------------------------------------------------- batching

def swept_leaf_columns(df: pd.DataFrame, cfg: SweepConfig) -> dict[str, np.ndarray]:
    """The swept parameter leaves of the scenario rows ``df`` (a chunk of the scenario table
    with resolved onsets), by dotted parameter name (numpy, float64 / bool): the push, the
    jittered initial COM and every parameter axis of ``cfg``. Feed to :func:`batched_params`."""
    base = cfg.base_params()
    # the jitter is added in the sweep's dtype, as the device's grid adds it
    # (lipmjax.sweep.chunks.decode_rows); without jitter these are the nominal values
    dt = jitter_dtype(cfg)
    com0 = np.asarray(base.initial.com_pos, dt)
    onset = (df["onset"].to_numpy(dt) + df["jitter_onset"].to_numpy(dt) if "jitter_onset" in df
             else df["onset_applied"].to_numpy(dt))
    direction = df["direction"].to_numpy()
    toward = direction == "toward_swing"
    # degrees per distinct direction (a handful), not per row
    codes, uniques = pd.factorize(direction)
    degrees = np.array([90.0 if u == "toward_swing" else float(u) for u in uniques], np.float64)
    cols = {
        "push.magnitude": df["magnitude"].to_numpy(np.float64),
        "push.duration": df["duration"].to_numpy(np.float64),
        "push.onset": onset.astype(np.float64),
        "push.direction": degrees[codes],
        "push.toward_swing": toward,
        "initial.com_pos": (com0 + df[["jitter_com_x", "jitter_com_y"]].to_numpy(dt)
                            ).astype(np.float64),
    }
    return cols | _param_leaves(cfg, df)


def batched_params(cfg: SweepConfig, leaves: dict[str, np.ndarray], dtype):
    """(params, in_axes): the base params with the swept leaves batched on axis 0."""
    import jax

    from lipmjax.core.params import as_arrays, iter_leaves, set_by_name

    params = cfg.base_params()
    for name, value in leaves.items():
        params = set_by_name(params, name, value)
    params = as_arrays(params, dtype)
    axes = [0 if name in leaves else None for name, _ in iter_leaves(params)]
    return params, jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(params), axes)


def backend_rollout(backend: str) -> Callable:
    """The backend's ``rollout`` (:func:`lipmjax.backends.get`; imported on first use)."""
    return backends.get(backend).rollout


def row_sharding(devices):
    """The scenario axis split over ``devices`` (a 1-D mesh named ``scenarios``)."""
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    return NamedSharding(Mesh(np.array(devices), ("scenarios",)), PartitionSpec("scenarios"))


def make_chunk_fn(cfg: SweepConfig, method_name: str, n_steps: int, in_axes, plan: DevicePlan):
    """jit(vmap(rollout)) over one chunk, the scenario axis sharded over the plan's devices.

    Returns (fn, shardings) where fn(params) -> dict of outcome arrays; for a backend with
    ``one_program`` fn(params, index) runs method ``cfg.sweep.methods[index]`` (a traced
    scalar: one program for every method, :func:`lipmjax.core.stepping.switch`; unbatched, so each
    chunk runs one method's branch only) and ``method_name`` is not used.
    """
    import jax
    from jax.sharding import NamedSharding, PartitionSpec

    from lipmjax.core import push as push_lib
    from lipmjax.core import stepping
    from lipmjax.methods import Method

    spec = backends.get(cfg.sweep.backend)
    rollout = spec.rollout

    def impulse(params):
        return push_lib.delivered_impulse(params.push, n_steps * params.dt)

    extra = ()
    if cfg.sweep.limits:  # backend mjx (checked by the config): the robot's limits on
        from lipmjax.backends.mjx import MjxParams
        from lipmjax.core.params import as_arrays

        extra = (False, as_arrays(MjxParams().with_limits()))

    def one(params, index=None):
        method = (Method[method_name.upper()] if index is None
                  else stepping.switch(tuple(cfg.sweep.methods), index))
        _, out, _ = rollout(params, method, n_steps, *extra)
        return out, impulse(params)

    batched = row_sharding(plan.devices)
    mesh = batched.mesh
    replicated = NamedSharding(mesh, PartitionSpec())
    shardings = jax.tree_util.tree_map(lambda a: replicated if a is None else batched, in_axes,
                                       is_leaf=lambda x: x is None)
    if spec.one_program:
        fn = jax.vmap(one, in_axes=(in_axes, None))
        return jax.jit(fn, in_shardings=(shardings, replicated), out_shardings=batched), shardings
    if not spec.batched:
        fn = jax.vmap(one, in_axes=(in_axes,))
    else:
        batched_rollout = spec.batched_rollout
        block = spec.load().default_block(plan.engine, plan.devices[0].platform)

        def local_chunk(params):
            # each device runs its shard of the chunk: one kernel (triton) or a lax.map over
            # cache-sized blocks (xla on CPU; one vmap on GPUs)
            _, out = batched_rollout(params, in_axes, Method[method_name.upper()], n_steps,
                                     plan.engine, block=block, final_state=False)
            return out, jax.vmap(impulse, in_axes=(in_axes,))(params)

        specs = jax.tree_util.tree_map(lambda s: s.spec, shardings)
        fn = jax.shard_map(local_chunk, mesh=mesh, in_specs=(specs,),
                           out_specs=PartitionSpec("scenarios"), check_vma=False)
    fn = jax.jit(fn, in_shardings=(shardings,), out_shardings=batched)
    return fn, shardings


# --------------------------------------------------------------------------- cycles

_CYCLE_ROLLOUT: dict = {}  # compiled unpushed-cycle rollouts, per (method, ticks, dtype, device)


def unpushed_cycle(cfg: SweepConfig, method_name: str, dtype) -> dict:
    """The unpushed rollout of a method with the sweep's base parameters, as NumPy arrays per
    tick (start of the tick): ``t``, lateral COM offset from d_y ``com_y``, ICP ``icp_y``,
    pivot and swing sole ``pivot_y`` / ``swing_y`` (labelled by the tick's pivot, as the push
    direction rule sees them). Long enough for ``settle`` + 6 s and the whole horizon."""
    import jax

    from lipmjax.backends.point_mass import rollout
    from lipmjax.core.params import as_arrays
    from lipmjax.methods import Method

    params = as_arrays(cfg.base_params(), dtype)
    dt = float(params.dt)
    n = int(round(max(cfg.sweep.settle + 6.0, cfg.sweep.horizon) / dt))
    device = jax.devices()[0]
    key = (method_name, n, str(np.dtype(dtype)), device)
    stored = _cycle_file(params, key)
    if stored is not None:
        with contextlib.suppress(Exception):  # a missing or unreadable file is a miss
            with np.load(stored) as f:
                cycle = {k: f[k] for k in f.files}
            cycle["dt"] = float(cycle["dt"])
            return cycle
    if key not in _CYCLE_ROLLOUT:  # compiled once per process (and stored: lipmjax.runtime.export_cache)
        method = Method[method_name.upper()]
        fn = jax.jit(lambda p: rollout(p, method, n, True))
        _CYCLE_ROLLOUT[key] = export_cache.compile(fn, (params,), name="cycle",
                                                   static=key[:3], devices=(device,))
    _, _, trace = _CYCLE_ROLLOUT[key](params)
    feet = np.asarray(trace.foot_pos, np.float64)
    pivot = np.asarray(trace.pivot)
    rows = np.arange(len(pivot))
    cycle = {"dt": dt, "t": np.asarray(trace.t, np.float64),
             "com_y": np.asarray(trace.com_pos.y, np.float64)
             - float(np.asarray(params.oscillator.com_ref)[1]),
             "icp_y": np.asarray(trace.command.icp.y, np.float64),
             "pivot_y": feet[rows, pivot, 1], "swing_y": feet[rows, 1 - pivot, 1],
             # what the ideal-controller limit reads (lipmjax.sweep.limits.trace_arrays)
             "feet": feet, "pivot": pivot,
             "icp": np.stack([np.asarray(trace.command.icp.x, np.float64),
                              np.asarray(trace.command.icp.y, np.float64)], axis=-1)}
    if stored is not None:
        tmp = stored.with_name(f"{stored.name}.{os.getpid()}.tmp.npz")
        with contextlib.suppress(OSError):  # a cache that cannot be written is no error
            stored.parent.mkdir(parents=True, exist_ok=True)
            np.savez(tmp, **cycle)
            os.replace(tmp, stored)
    return cycle


CYCLES = "lipmjax-cycles"  # folder of stored unpushed cycles, beside lipmjax-exported/


def _cycle_file(params, key: tuple) -> Path | None:
    """Where the unpushed cycle of these base ``params`` (as arrays) and ``key`` (method,
    ticks, dtype, device) is stored while the persistent cache is on
    (:func:`lipmjax.runtime.export_cache.directory`); None when it is off. The name hashes the
    parameters' values with everything :func:`lipmjax.runtime.export_cache.key` holds (lipmjax's own
    files, the versions, the platform and device), so an edit of the code or the config
    computes it afresh."""
    import hashlib

    import jax

    folder = export_cache.directory()
    if folder is None:
        return None
    h = hashlib.sha256()
    for leaf in jax.tree_util.tree_leaves(params):
        a = np.asarray(leaf)
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(a.tobytes())
    name = export_cache.key("cycle-values", (key[:3], h.hexdigest()), (params,), (key[3],))
    return folder.parent / CYCLES / f"{name}.npz"


def cycle_reference(cfg: SweepConfig, method_name: str, dtype, cycle: dict | None = None) -> dict:
    """Start and period of the unpushed stepping cycle (for ``onset_phase``).

    Phase 0 is the first upward crossing of d_y by the lateral COM at or after ``settle``
    (the middle of double support before the left-pivot step); the period is the mean of the
    following crossing intervals. One phase is a full cycle: two steps. ``cycle``: the
    :func:`unpushed_cycle` if already computed.
    """
    cycle = cycle or unpushed_cycle(cfg, method_name, dtype)
    t, y = cycle["t"], cycle["com_y"]
    up = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    # linear interpolation of the crossing time inside the tick
    tc = t[up] + (t[up + 1] - t[up]) * (-y[up]) / (y[up + 1] - y[up])
    tc = tc[tc >= cfg.sweep.settle]
    if len(tc) < 3:
        raise ConfigError(f"method {method_name}: no steady stepping cycle after sweep.settle = "
                          f"{cfg.sweep.settle:g} s, so onset_phase is undefined")
    return {"cycle_start": float(tc[0]), "period": float(np.mean(np.diff(tc)))}


def onset_tick(onset, dt: float) -> np.ndarray:
    """The tick that holds each onset [s], snapped as :func:`lipmjax.core.push.in_ticks` does."""
    from lipmjax.core.push import SNAP_TICKS

    k = np.asarray(onset, np.float64) / dt
    nearest = np.floor(k + 0.5)
    return np.floor(np.where(np.abs(k - nearest) < SNAP_TICKS, nearest, k)).astype(np.int64)


def capture_by_onset(cfg: SweepConfig, cycle: dict, onsets: np.ndarray) -> dict:
    """The capturability limits of each onset [s] of a toward-swing push, from the pre-push ICP
    of the unpushed ``cycle`` (:func:`lipmjax.core.capture.onset_offsets`,
    :func:`lipmjax.core.capture.impulse_bounds`): JSON-ready lists, one entry per onset."""
    from lipmjax.core import capture

    k = np.clip(onset_tick(onsets, cycle["dt"]), 0, len(cycle["t"]) - 1)
    offset = capture.onset_offsets(cycle["icp_y"][k], cycle["pivot_y"][k], cycle["swing_y"][k])
    b = capture.impulse_bounds(cfg.base_params(), offset)
    return {key: (v.tolist() if isinstance(v, np.ndarray) else v) for key, v in b.items()} | {
        "onset": np.asarray(onsets, np.float64).tolist()}


# ------------------------------------------------------------------------ the sweep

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


def _part_name(method: str, start: int, stop: int) -> str:
    return f"{method}_{start:09d}_{stop:09d}.parquet"


def _part_range(f: Path) -> tuple[int, int]:
    _, a, b = f.stem.rsplit("_", 2)
    return int(a), int(b)


def _part_rows(cfg: SweepConfig, start: int, stop: int) -> int:
    """Rows a part of the chunk [start, stop) holds: its scenarios, or in cells mode its cells."""
    if cfg.sweep.table == "cells":
        reps = cfg.sweep.replicas
        return (stop - 1) // reps - start // reps + 1
    return stop - start


def _done_rows(cfg: SweepConfig, parts: Path, method: str, n: int, chunk: int,
               log=print) -> list[tuple[int, int]]:
    """Rows of ``method`` whose part is saved and reads back, as sorted disjoint ranges
    ``[a, b)`` (O(parts) memory, not a mask per row); a part that does not (a file
    truncated by a crash or a full disk) is deleted, so that its chunk runs again. In cells
    mode a part of another chunk grid (a resumed run with another chunk size) is deleted too:
    its sums cannot be split by rows."""
    import pyarrow.parquet as pq

    done = []
    for f in sorted(parts.glob(f"{method}_*.parquet")):
        a, b = _part_range(f)
        why = None
        try:
            rows = pq.read_metadata(f).num_rows
            if rows != _part_rows(cfg, a, b):
                why = f"holds {rows} rows, not {_part_rows(cfg, a, b)}"
        except Exception as err:  # noqa: BLE001 - any unreadable file
            why = f"does not read back ({type(err).__name__})"
        if why is None and cfg.sweep.table == "cells" and (a % chunk or b != min(a + chunk, n)):
            why = f"belongs to another chunk size than this run's {chunk}"
        if why:
            log(f"lipmjax: part {f.name} {why}: deleted, its chunk runs again")
            f.unlink()
            continue
        done.append((a, min(b, n)))
    merged: list[tuple[int, int]] = []
    for a, b in sorted(done):
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], b))
        else:
            merged.append((a, b))
    return merged


def _n_done(done: list[tuple[int, int]]) -> int:
    return sum(b - a for a, b in done)


def _covered(done: list[tuple[int, int]], a: int, b: int) -> bool:
    """Whether the rows ``[a, b)`` all lie in the disjoint sorted ranges ``done``."""
    import bisect

    k = bisect.bisect_right(done, (a, math.inf)) - 1
    return k >= 0 and done[k][0] <= a and done[k][1] >= b


def write_parquet_atomic(df, path: Path) -> None:
    """Write ``df`` (a DataFrame or a ``pyarrow.Table``) to the parquet file ``path`` (no index) through a temporary file and an
    atomic rename, so that an interrupted sweep never leaves a truncated part or table."""
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    if isinstance(df, pd.DataFrame):
        df.to_parquet(tmp, index=False)
    else:  # a pyarrow.Table
        import pyarrow.parquet as pq

        pq.write_table(df, tmp)
    os.replace(tmp, path)


def write_json_atomic(obj, path: Path) -> None:
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(obj, indent=1, default=str))
    os.replace(tmp, path)


def check_output(out: Path, cfg: SweepConfig) -> None:
    """Refuse an output folder that holds a different sweep's results, results of the other
    table mode, or that a running sweep holds (its lock, :mod:`lipmjax.io.lock`)."""
    from lipmjax.io import lock

    stamp = out / STAMP
    if stamp.exists():
        old = json.loads(stamp.read_text())
        if old.get("hash") != cfg.hash():
            raise ConfigError(
                f"output folder '{out}' holds results of a different sweep "
                f"('{old.get('name')}', config hash {old.get('hash')}; this one {cfg.hash()}): "
                "choose another --out or delete the folder")
        table = old.get("config", {}).get("sweep", {}).get("table", "scenarios")
        if table != cfg.sweep.table:
            raise ConfigError(
                f"output folder '{out}' holds a sweep run with [sweep] table = '{table}', and "
                f"this one has table = '{cfg.sweep.table}': choose another --out, or the same "
                "table mode to resume it")
    elif out.exists() and any(p.name not in (PARTS, STAMP, lock.LOCK, lock.SIDECAR)
                              for p in out.iterdir()):
        # (a folder holding only parts/ is another process of the same run starting up)
        raise ConfigError(f"output folder '{out}' is not empty and holds no lipmjax sweep: "
                          "choose another --out")
    if not _distributed_env():  # other processes of a distributed run share the folder
        try:
            lock.check_free(out)
        except lock.FolderInUse as err:
            raise ConfigError(str(err)) from None


def _distributed_env() -> bool:
    return bool(os.environ.get("LIPMJAX_COORDINATOR")
                or os.environ.get("LIPMJAX_DISTRIBUTED") == "1")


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


class Progress:
    """The progress bar: scenarios done per chunk, an ETA, and the stage in its postfix
    (``compiling``, ``running``, ``boundary``, ``report``)."""

    def __init__(self, total: int, name: str, enabled: bool):
        from tqdm.auto import tqdm

        self.bar = tqdm(total=total, unit="scen", disable=not enabled, smoothing=0.3,
                        desc=name, unit_scale=True, dynamic_ncols=True)

    def stage(self, text: str) -> None:
        self.bar.set_postfix_str(text, refresh=True)

    def update(self, n: int) -> None:
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()


def _manifest_stage(out: Path, manifest: dict, stage: str) -> dict:
    manifest = dict(manifest, stage=stage)
    if stage == "finished":
        manifest["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    write_json_atomic(manifest, out / "manifest.json")
    return manifest


# Compiled one-program chunk functions (backends with ``one_program``), shared by the
# ChunkRunners of every method: the key holds all that the program depends on
_ONE_PROGRAM: dict = {}


class ChunkRunner:
    """The compiled chunk function of one method (:func:`compile_chunk_fn`), compiled on first
    use and shared by the rows stage and boundary mode; and the jitted cell reduction. For a
    backend with ``one_program`` the compiled function is shared by every method's runner
    (the method its traced index): the first method compiles it, the others find it."""

    def __init__(self, cfg, method, n_steps, plan, info, progress=None):
        self.cfg, self.method, self.n_steps, self.plan = cfg, method, n_steps, plan
        self.info, self.progress = info, progress
        self.compiled = self.shardings = None
        self._reduce = None

    def __call__(self, params, in_axes):
        """(outcome, delivered impulse) of one chunk's params, on the devices."""
        import jax

        one_program = backends.get(self.cfg.sweep.backend).one_program
        if self.compiled is None:
            key = (self.cfg.sweep.backend, tuple(self.cfg.sweep.methods), self.cfg.sweep.limits,
                   self.n_steps, repr(in_axes), self.plan.engine, tuple(d.id for d in self.plan.devices),
                   export_cache.avals(jax.tree_util.tree_leaves(params)),
                   str(jax.tree_util.tree_structure(params)))
            if one_program and key in _ONE_PROGRAM:
                self.compiled, self.shardings, self.info["engine"] = _ONE_PROGRAM[key]
            else:
                if self.progress:
                    self.progress.stage(f"compiling {self.method}")
                t0 = time.perf_counter()
                self.compiled, self.shardings, self.info["engine"] = compile_chunk_fn(
                    self.cfg, self.method, self.n_steps, in_axes, self.plan, params, self.info)
                self.info["compile_s"] = (self.info.get("compile_s", 0.0)
                                          + time.perf_counter() - t0)
                if one_program:
                    _ONE_PROGRAM[key] = (self.compiled, self.shardings, self.info["engine"])
            if self.progress:
                self.progress.stage(f"running {self.method}")
        params = jax.device_put(params, self.shardings)
        if one_program:
            return self.compiled(params, np.int32(self.cfg.sweep.methods.index(self.method)))
        return self.compiled(params)

    def reduce(self, out, impulse, start: int, stop: int):
        """Per-cell (counts, sums) of the chunk of rows ``[start, stop)`` (padded to the
        chunk size) on the devices (:func:`lipmjax.io.cells.reduce_cells`; the chunk-local
        cell index and the padding mask made there from the range): device arrays, not yet
        copied to the host."""
        import jax
        import jax.numpy as jnp
        from jax.sharding import NamedSharding, PartitionSpec

        from lipmjax.io import cells

        if self._reduce is None:
            chunk, reps = self.plan.chunk_size, self.cfg.sweep.replicas
            k = cells.local_cells(chunk, reps)
            row = row_sharding(self.plan.devices)

            def reduce(o, i, a, b):
                r = a + jnp.arange(chunk, dtype=jnp.int32)
                r = jax.lax.with_sharding_constraint(r, row)
                return cells.reduce_cells(o, i, r // reps - a // reps, r < b, k)

            self._reduce = jax.jit(reduce, out_shardings=NamedSharding(row.mesh, PartitionSpec()))
        return self._reduce(out, impulse, np.int32(start), np.int32(stop))


class GridDecoder:
    """A method's chunks decoded on the devices from their row range (``[sweep] table`` both
    modes): the grid's value tables (:func:`lipmjax.sweep.chunks.grid_tables`) and the base
    parameters are converted and put on the devices once; each call runs one small program
    that decodes rows ``start .. start + chunk - 1`` (the padding repeats row ``stop - 1``,
    as the host's padding did) into the swept leaves, sharded as the chunk function takes
    them. Returns (params, count of rows whose jittered push leaves [0, horizon)); the host
    builds nothing per row. ``in_axes``: the batch axes, as :func:`batched_params`'."""

    def __init__(self, cfg: SweepConfig, grid: LazyGrid, ref: dict, dtype, plan: DevicePlan):
        import jax
        import jax.numpy as jnp
        from jax.sharding import NamedSharding, PartitionSpec

        from lipmjax.core.params import as_arrays, iter_leaves
        from lipmjax.sweep import chunks

        if grid.n_rows >= 2 ** 31:
            raise ConfigError(f"{grid.n_rows} scenarios per method: at most 2^31 - 1 (row "
                              "indices are int32 on the devices); split the sweep")
        tables = chunks.grid_tables(grid, ref["cycle_start"], ref["period"])
        base = as_arrays(cfg.base_params(), dtype)
        names = [name for name, _ in iter_leaves(base)]
        leaves, self.treedef = jax.tree_util.tree_flatten(base)
        batched = set(tables.leaves)
        self.in_axes = jax.tree_util.tree_unflatten(
            self.treedef, [0 if n in batched else None for n in names])
        row = row_sharding(plan.devices)
        replicated = NamedSharding(row.mesh, PartitionSpec())
        self.names = names
        self.fixed = [None if n in batched else jax.device_put(v, replicated)
                      for n, v in zip(names, leaves)]
        np_dtype = np.dtype(dtype).type
        self.cast = jax.device_put(chunks.cast_tables(tables, np_dtype), replicated)
        chunk = plan.chunk_size

        def decode(start, stop, cast):
            r = jnp.minimum(start + jnp.arange(chunk, dtype=jnp.int32), stop - 1)
            r = jax.lax.with_sharding_constraint(r, row)
            return chunks.decode_rows(tables, cast, r, jnp, np_dtype)

        self._decode = jax.jit(decode, out_shardings=({n: row for n in tables.leaves},
                                                      replicated))

    def __call__(self, start: int, stop: int):
        import jax

        leaves, bad = self._decode(np.int32(start), np.int32(stop), self.cast)
        full = [leaves[n] if f is None else f for n, f in zip(self.names, self.fixed)]
        return jax.tree_util.tree_unflatten(self.treedef, full), bad


def run_sweep(cfg: SweepConfig, out: Path, device_ids: list[int] | None = None,
              progress: bool = True, log: Callable[[str], None] = print,
              report: bool = False) -> dict:
    """Run (or resume) a sweep into ``out``: the rows stage, the tables, boundary mode (if
    enabled) and, with ``report``, the figures and summary (:func:`lipmjax.sweep.report.write_report`;
    its result under the returned dict's ``"report"``). Returns the manifest dict ({} on a
    process other than 0 of a multi-process run)."""
    import jax.numpy as jnp

    from lipmjax.io import lock

    dtype = jnp.float64 if cfg.sweep.x64 else jnp.float32
    grid = LazyGrid(cfg)
    plan = plan_devices(cfg, device_ids, grid.n_rows)  # validates --devices before any output
    est = estimate(cfg, plan, grid)
    check_resources(cfg, est, out)
    if plan.process_index == 0 and grid.n_rows * len(cfg.sweep.methods) >= LARGE_SWEEP_ROWS:
        print(f"lipmjax: sweep '{cfg.sweep.name}': {plan_text(est)}; `--dry-run` estimates its "
              "time", file=sys.stderr)
    holder = lock.FolderLock(out) if plan.process_index == 0 else contextlib.nullcontext()
    try:
        with holder:
            return _run_locked(cfg, out, grid, plan, est, dtype, progress, log, report)
    except lock.FolderInUse as err:
        raise ConfigError(str(err)) from None


def _run_locked(cfg, out, grid, plan, est, dtype, progress, log, report) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    parts = out / PARTS
    parts.mkdir(exist_ok=True)
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    if plan.process_index == 0:
        write_json_atomic({"name": cfg.sweep.name, "hash": cfg.hash(), "config": cfg.as_dict()},
                          out / STAMP)
        # the manifest says from the start that the sweep is not finished
        _manifest_stage(out, {"name": cfg.sweep.name, "config": cfg.as_dict(),
                              "config_hash": cfg.hash(), "started": started, "estimate": est},
                        "running")

    horizon = cfg.sweep.horizon
    dt = float(cfg.base_params().dt)
    n_steps = int(round(horizon / dt))
    cycles, refs, timing, capture, runners, traces = {}, {}, {}, {}, {}, {}
    total_rows = grid.n_rows * len(cfg.sweep.methods)
    done_before = 0
    bar = Progress(total_rows, cfg.sweep.name, progress)
    traced0 = export_cache.Stats(**vars(export_cache.STATS))  # this sweep's programs only
    try:
        lateral = _lateral(cfg)
        for method in cfg.sweep.methods:
            bar.stage(f"cycle {method}")
            ref, cycle = method_reference(cfg, method, dtype)
            refs[method] = ref
            if cycle is not None:
                traces[method] = cycle
            if "onset_phase" in cfg.axes:
                cycles[method] = ref
            if lateral:
                capture[method] = _capture_table(cfg, cycle, ref)
            done = _done_rows(cfg, parts, method, grid.n_rows, plan.chunk_size,
                              log=lambda m: bar.bar.write(m, file=sys.stderr))
            done_before += _n_done(done)
            bar.update(_n_done(done))
            timing[method] = {}
            runners[method] = ChunkRunner(cfg, method, n_steps, plan, timing[method], bar)
            _run_method(cfg, method, grid, ref, done, dtype, plan, parts, bar,
                        runners[method], timing[method])
        if plan.process_count > 1:
            from jax.experimental import multihost_utils

            multihost_utils.sync_global_devices("lipmjax-sweep-parts-written")
            if plan.process_index != 0:
                return {}
        bar.stage("tables")
        if cfg.param_axes():
            write_parquet_atomic(acceptance_table(cfg, dtype), out / "acceptance.parquet")
        n_rows = merge_parts(cfg, out, grid, refs)
        bar.stage("limits")
        limit_info = write_limits(cfg, out, traces)
        manifest = build_manifest(cfg, plan, timing, cycles, grid.n_rows, done_before, n_rows)
        manifest.update(capture=capture, limit=limit_info, started=started, estimate=est,
                        traced_programs=export_cache.STATS.since(traced0))
        manifest = _manifest_stage(out, manifest, "rows")
        if cfg.boundary.enabled:
            bar.stage("boundary")
            manifest = _manifest_stage(out, manifest, "boundary")
            from lipmjax.sweep.boundary import run_boundary

            t0 = time.perf_counter()
            run_boundary(cfg, out, plan=plan, runners=runners, refs=refs)
            manifest["boundary_s"] = time.perf_counter() - t0
        if report:  # the manifest stays at stage 'report' if drawing fails
            bar.stage("report")
            manifest = _manifest_stage(out, manifest, "report")
            from lipmjax.sweep.report import ReportError, write_report

            t0 = time.perf_counter()
            lines = []
            try:
                res = write_report(out, log=lines.append)
            except (KeyboardInterrupt, ReportError):
                raise
            except Exception as err:  # a figure that cannot be drawn: the tables are written
                raise ReportError(f"the report stage failed ({type(err).__name__}: {err}); the "
                                  f"tables are written and '{out}/manifest.json' says stage "
                                  f"'report'; redraw with `lipmjax plot {out}`") from err
            manifest["report_s"] = time.perf_counter() - t0
            manifest = dict(manifest, report=dict(res, text="\n".join(lines)))
        manifest = _manifest_stage(out, {k: v for k, v in manifest.items() if k != "report"},
                                   "finished") | ({"report": manifest["report"]}
                                                  if "report" in manifest else {})
    finally:
        bar.close()
    return manifest


def write_limits(cfg: SweepConfig, out: Path, traces: dict | None = None) -> dict:
    """The ideal-controller limit of every cell (:mod:`lipmjax.sweep.limits`): its columns
    joined onto ``cells.parquet`` and the distinct pushes' limits in ``limits.parquet``.
    ``traces``: the base setting's unpushed rollouts already run ({method: cycle}).
    Returns the manifest's ``limit`` entry (assumptions, seconds, range per method)."""
    from lipmjax.sweep import limits

    t0 = time.perf_counter()
    cells = pd.read_parquet(out / "cells.parquet")
    lim = limits.limits_frame(cfg, cells, traces)
    write_parquet_atomic(lim, out / "limits.parquet")
    write_parquet_atomic(limits.attach(cells, lim), out / "cells.parquet")
    per_method = {m: {"impulse_min": float(g["limit_impulse"].min()),
                      "impulse_max": float(g["limit_impulse"].max()),
                      "impulse_1step_min": float(g["limit_impulse_1step"].min()),
                      "impulse_1step_max": float(g["limit_impulse_1step"].max())}
                  for m, g in lim.groupby("method", sort=False)}
    return {"assumptions": limits.assumptions(cfg.base_params()), "cells": len(lim),
            "seconds": time.perf_counter() - t0, "per_method": per_method}


def _lateral(cfg: SweepConfig) -> bool:
    """Whether any push of the sweep is toward the swing foot."""
    return "direction" not in cfg.axes or "toward_swing" in map(str, cfg.axis_values("direction"))


def method_reference(cfg: SweepConfig, method: str, dtype) -> tuple[dict, dict | None]:
    """(cycle reference {cycle_start, period}, unpushed cycle or None) of a method: what its
    onsets and capture bounds need (the unpushed rollout runs only if they need it)."""
    cycle = (unpushed_cycle(cfg, method, dtype)
             if _lateral(cfg) or "onset_phase" in cfg.axes else None)
    if "onset_phase" in cfg.axes:
        return cycle_reference(cfg, method, dtype, cycle), cycle
    return {"cycle_start": 0.0, "period": 0.0}, cycle


def _resolve(rows: pd.DataFrame, ref: dict, cfg: SweepConfig, method: str) -> pd.DataFrame:
    try:
        return resolve_onsets(rows, ref["cycle_start"], ref["period"], cfg.sweep.horizon)
    except ValueError as err:
        raise ConfigError(f"method {method}: {err}") from None


def reduced_grid(cfg: SweepConfig, drop_roles: tuple = ()) -> pd.DataFrame:
    """The grid of ``cfg`` with one replica and the push axes of ``drop_roles`` (all push
    axes if None) at their first value: its distinct parameter settings or boundary cells, in
    the whole grid's order of first occurrence, without building the whole grid."""
    axes = {}
    for name, spec in cfg.axes.items():
        role = axes_table.AXES[name].role if name in axes_table.AXES else None
        drop = role is not None and (drop_roles is None or role in drop_roles)
        axes[name] = [cfg.axis_values(name)[0]] if drop else spec
    small = cfg.model_copy(update={"axes": axes, "sweep": cfg.sweep.model_copy(
        update={"replicas": 1})})
    return LazyGrid(small).rows(0, LazyGrid(small).n_rows)


def _param_leaves(cfg: SweepConfig, df: pd.DataFrame) -> dict[str, np.ndarray]:
    """The swept parameter leaves of rows of the grid, by dotted name (choices as codes)."""
    from lipmjax.core.params import encode, field_meta

    cols = {}
    for name in cfg.param_axes():
        kind = field_meta(name)["kind"]
        values = df[name].to_numpy()
        cols[name] = (encode(name, values) if kind == "choice"
                      else values.astype(bool if kind == "flag" else np.float64))
    return cols


def acceptance_table(cfg: SweepConfig, dtype) -> pd.DataFrame:
    """The in-place acceptance (:mod:`lipmjax.backends.acceptance`) of every parameter setting of the
    sweep (each distinct combination of its parameter axes and sensitivity gains), per
    method: one row per (method, setting)."""
    import jax

    from lipmjax.backends import acceptance
    from lipmjax.methods import Method

    keys = (["varied"] if cfg.sensitivity.gains else []) + cfg.param_axes()
    settings = reduced_grid(cfg, None)[keys].drop_duplicates().reset_index(drop=True)
    params, in_axes = batched_params(cfg, _param_leaves(cfg, settings), dtype)
    n_steps, settle = acceptance.ticks(float(cfg.base_params().dt))
    parts = []
    for method in cfg.sweep.methods:
        fn = jax.jit(jax.vmap(lambda p, m=Method[method.upper()]: acceptance.in_place(
            p, m, n_steps, settle), in_axes=(in_axes,)))
        acc = jax.device_get(fn(params))
        part = settings.copy()
        part.insert(0, "method", method)
        for name in ("fell", "steps", "zmp_amplitude", "peak_height", "passed"):
            part[name] = np.asarray(getattr(acc, name))
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def _capture_table(cfg: SweepConfig, cycle: dict, ref: dict) -> dict:
    """:func:`capture_by_onset` at the grid's nominal onsets (no jitter), keyed by the onset
    axis' values (``onset_phase`` or ``onset``)."""
    key = axes_table.axis_for(axes_table.TIMING, cfg.axes)
    values = np.unique(np.asarray(cfg.axis_values(key), np.float64))
    onsets = ref["cycle_start"] + values * ref["period"] if key == "onset_phase" else values
    return {"axis": key, key: values.tolist(), **capture_by_onset(cfg, cycle, onsets)}


def compile_chunk_fn(cfg, method, n_steps, in_axes, plan, params, info):
    """Compile the chunk function of :func:`make_chunk_fn` for the batched ``params`` (and their
    ``in_axes``) of ``method`` over ``n_steps`` ticks on ``plan``'s devices; returns (compiled,
    shardings, engine). With ``engine = "auto"`` a kernel engine that fails to compile (a GPU or
    jaxlib whose Triton cannot build it) falls back to xla, with a warning on stderr and the
    reason in ``info["engine_fallback"]`` (the manifest's timing)."""
    def compiled(plan):
        fn, shardings = make_chunk_fn(cfg, method, n_steps, in_axes, plan)
        if backends.get(cfg.sweep.backend).one_program:  # every method, its index an argument
            from jax.sharding import NamedSharding, PartitionSpec

            static = (cfg.sweep.backend, tuple(cfg.sweep.methods), cfg.sweep.limits, n_steps,
                      plan.engine, repr(in_axes))
            index = NamedSharding(row_sharding(plan.devices).mesh, PartitionSpec())
            return export_cache.compile(fn, (params, np.int32(0)), name="chunk", static=static,
                                        devices=plan.devices, in_shardings=(shardings, index),
                                        out_shardings=row_sharding(plan.devices),
                                        storable=plan.engine == "xla"), shardings
        static = (cfg.sweep.backend, method, n_steps, plan.engine, repr(in_axes))
        return export_cache.compile(fn, (params,), name="chunk", static=static,
                                    devices=plan.devices, in_shardings=(shardings,),
                                    out_shardings=row_sharding(plan.devices),
                                    storable=plan.engine == "xla"), shardings

    try:
        return (*compiled(plan), plan.engine)
    except Exception as err:  # noqa: BLE001 - any compiler failure; re-raised unless auto
        if not (plan.engine == "triton" and cfg.sweep.engine == "auto"):
            raise
        reason = f"{type(err).__name__}: {str(err).strip().splitlines()[0][:300]}"
        print(f"lipmjax: warning: method {method}: the triton engine did not compile "
              f"({reason}); running the xla engine", file=sys.stderr)
        info["engine_fallback"] = reason
    import dataclasses

    return (*compiled(dataclasses.replace(plan, engine="xla")), "xla")


def _run_method(cfg, method, grid, ref, done, dtype, plan, parts, bar, runner, info) -> dict:
    """Run the chunks of ``method`` that hold a row not done (``done``: the rows' ranges
    that have a part, :func:`_done_rows`) and belong to this process; write each one's part
    as it finishes."""
    from lipmjax.io.results import outcome_columns

    chunk, n = plan.chunk_size, grid.n_rows
    reps = cfg.sweep.replicas
    cells_mode = cfg.sweep.table == "cells"
    # a fixed grid of chunks (independent of what is done, so every process of a multi-process
    # run agrees on it); a chunk is skipped when its rows are all done, else run whole
    chunks = [(a, min(a + chunk, n)) for a in range(0, n, chunk)]
    chunks = [(a, b) for a, b in chunks if not _covered(done, a, b)]
    mine = chunks[plan.process_index::plan.process_count]
    info.update({"chunks": len(mine), "chunk_size": chunk, "compile_s": 0.0, "run_s": 0.0,
                 "scenarios": int(sum(b - a for a, b in mine))})
    if not mine:
        return info
    import jax

    keep = [c for c in swept_columns(cfg) if c != "method"]
    try:
        decoder = GridDecoder(cfg, grid, ref, dtype, plan)
    except ValueError as err:
        raise ConfigError(f"method {method}: {err}") from None

    writer = ThreadPoolExecutor(1, thread_name_prefix="lipmjax-parts")
    written = None  # the part being written (at most one: host memory stays one part)

    def finish(start, stop, rows, result, bad):
        """Copy a dispatched chunk's results to the host and hand its part to the writer
        thread (while the next chunk computes)."""
        nonlocal written
        result, bad = jax.device_get((result, bad))
        if int(bad):
            raise ConfigError(f"method {method}: jittered onsets leave [0, horizon): reduce "
                              "jitter.onset")
        if cells_mode:  # the part as an Arrow table (no DataFrame: it is read by column)
            import pyarrow as pa

            counts, sums = result
            k = _part_rows(cfg, start, stop)
            cols = {"cell": np.arange(start // reps, start // reps + k, dtype=np.int64)}
            cols |= {n: counts[:k, i].astype(np.int64) for i, n in enumerate(_cells().COUNTS)}
            cols |= {f"sum_{n}": sums[:k, i].astype(np.float64)
                     for i, n in enumerate(_cells().SUMS)}
            part = pa.table(cols)
        else:
            cols = outcome_columns(*result)
            part = rows[[c for c in keep if c in rows]].copy()
            part.insert(0, "method", method)
            part.insert(1, "backend", cfg.sweep.backend)
            part["onset_applied"] = rows["onset_applied"].to_numpy()
            for k, v in cols.items():
                part[k] = v[: len(rows)]
        if written is not None:
            written.result()  # raises the write's error, if any
        written = writer.submit(write_parquet_atomic, part, parts / _part_name(method, start,
                                                                              stop))
        bar.update(stop - start)

    # dispatch a chunk, then finish the one before: the devices compute chunk i while the
    # host copies and writes chunk i - 1 (JAX dispatches asynchronously)
    t0, pending = time.perf_counter(), None
    with writer:
        for start, stop in mine:
            # scenarios mode: the identity columns of the table (and the exact float64 check
            # of the pushes); the leaves come from the devices either way
            rows = None if cells_mode else _resolve(grid.rows(start, stop), ref, cfg, method)
            params, bad = decoder(start, stop)
            out, impulse = runner(params, decoder.in_axes)
            result = runner.reduce(out, impulse, start, stop) if cells_mode else (out, impulse)
            if pending is not None:
                finish(*pending)
            pending = (start, stop, rows, result, bad)
        if pending is not None:
            finish(*pending)
        if written is not None:
            written.result()
    info["run_s"] = time.perf_counter() - t0 - info["compile_s"]
    info["scenarios_per_s"] = info["scenarios"] / info["run_s"] if info["run_s"] else None
    info["scenario_steps_per_s"] = (info["scenarios_per_s"] or 0) * runner.n_steps
    return info


def _cells():
    from lipmjax.io import cells

    return cells


def cell_identity(cfg: SweepConfig, grid: LazyGrid, method: str, ref: dict) -> pd.DataFrame:
    """The identity columns of ``method``'s cells (one per scenario of the axes' product):
    method, backend and the swept values (onsets resolved, no jitter)."""
    df = grid.scenarios(0, grid.n_scenarios)
    if "onset_phase" in df:  # as resolve_onsets resolves them (checked by the rows stage)
        df["onset"] = ref["cycle_start"] + df["onset_phase"] * ref["period"]
    keep = [c for c in swept_columns(cfg) if c in df and c not in ("method", "replica")]
    n = len(df)
    return pd.DataFrame({"method": pd.Series([method]).repeat(n).reset_index(drop=True),
                         "backend": pd.Series([cfg.sweep.backend]).repeat(n)
                         .reset_index(drop=True), **{c: df[c] for c in keep}})


def _pieces(files: list[Path], n: int) -> list[tuple[int, int, Path, int]]:
    """(start, stop, part, offset in the part) of each row range, the later-starting part
    winning where parts overlap (a chunk re-run over a partly finished range), in row order;
    raises if a row is in no part. Works on the parts' boundaries, not per row (O(parts))."""
    spans = sorted((*_part_range(f), f) for f in files)
    points = np.unique(np.array([0, n] + [x for a, b, _ in spans for x in (a, b)], np.int64))
    points = points[(points >= 0) & (points <= n)]
    owner = np.full(len(points) - 1, -1, np.int64)  # per segment [points[k], points[k + 1])
    for i, (a, b, _) in enumerate(spans):
        owner[np.searchsorted(points, a):np.searchsorted(points, min(b, n))] = i
    if (owner < 0).any():
        missing = int(np.diff(points)[owner < 0].sum())
        raise ConfigError(f"{missing} rows have no part in parts/: run the same sweep command "
                          "again to compute them")
    keep = np.concatenate([[True], owner[1:] != owner[:-1]])
    starts = points[:-1][keep]
    stops = np.concatenate([starts[1:], [n]])
    return [(int(a), int(b), spans[owner[k]][2], int(a - spans[owner[k]][0]))
            for a, b, k in zip(starts, stops, np.flatnonzero(keep))]


def merge_parts(cfg: SweepConfig, out: Path, grid: LazyGrid, refs: dict) -> int:
    """Stream the parts into the tables, one part at a time (host memory O(part + cells)):
    ``results.parquet`` (scenarios mode: every row, sorted by method, scenario and replica, so
    resumed == uninterrupted; one row group per piece) and ``cells.parquet`` (both modes: the
    per-cell counts and means, :func:`lipmjax.io.results.cells_frame`). Returns the table's rows."""
    import pyarrow.parquet as pq

    from lipmjax.io.results import cell_sums_from_rows, cells_arrow

    cells = _cells()
    reps, n = cfg.sweep.replicas, grid.n_rows
    cells_mode = cfg.sweep.table == "cells"
    writer = cells_writer = schema = None
    rows_out = n_cells = 0
    tmp = out / f"results.parquet.tmp{os.getpid()}"
    cells_tmp = out / f"cells.parquet.tmp{os.getpid()}"
    try:
        for method in cfg.sweep.methods:
            counts = np.zeros((grid.n_scenarios, len(cells.COUNTS)), np.int64)
            sums = np.zeros((grid.n_scenarios, len(cells.SUMS)), np.float64)
            files = sorted((out / PARTS).glob(f"{method}_*.parquet"))
            for a, b, f, off in _pieces(files, n):
                t = pq.read_table(f)
                if cells_mode:  # a part's cells are consecutive: slices, not a gather
                    c = t.column("cell").to_numpy()
                    at = (slice(int(c[0]), int(c[-1]) + 1)
                          if len(c) and c[-1] - c[0] + 1 == len(c) else c)
                    counts[at] += np.stack([t.column(k).to_numpy() for k in cells.COUNTS], -1)
                    sums[at] += np.stack([t.column(f"sum_{k}").to_numpy()
                                          for k in cells.SUMS], -1)
                    continue
                t = t.slice(off, b - a)
                if writer is None:
                    schema = t.schema
                    writer = pq.ParquetWriter(tmp, schema)
                writer.write_table(t.cast(schema).replace_schema_metadata(schema.metadata))
                rows_out += t.num_rows
                cols = {k: t.column(k).to_numpy(zero_copy_only=False)
                        for k in ("fell", "criterion", "regained", *cells.SUMS)}
                c0, c1 = a // reps, (b - 1) // reps + 1
                scen = t.column("scenario").to_numpy()
                pc, ps = cell_sums_from_rows(cols, scen - c0, c1 - c0)
                counts[c0:c1] += pc
                sums[c0:c1] += ps
            # one method's cells at a time, one row group each
            t = cells_arrow(cell_identity(cfg, grid, method, refs[method]), counts, sums)
            del counts, sums
            if cells_writer is None:
                cells_writer = pq.ParquetWriter(cells_tmp, t.schema)
            cells_writer.write_table(t.cast(cells_writer.schema))
            n_cells += t.num_rows
            del t
        for w, path, final in ((writer, tmp, "results.parquet"),
                               (cells_writer, cells_tmp, "cells.parquet")):
            if w is not None:
                w.close()
                os.replace(path, out / final)
        writer = cells_writer = None
    finally:
        for w in (writer, cells_writer):
            if w is not None:
                w.close()
        tmp.unlink(missing_ok=True)
        cells_tmp.unlink(missing_ok=True)
    return rows_out if not cells_mode else n_cells


def _git_commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, timeout=5).stdout.strip() or None
    except Exception:  # noqa: BLE001
        return None


def versions() -> dict:
    import jax

    import lipmjax

    v = {"lipmjax": lipmjax.__version__, "jax": jax.__version__, "python": platform.python_version(),
         "numpy": np.__version__, "pandas": pd.__version__}
    try:
        import jaxlib

        v["jaxlib"] = jaxlib.__version__
    except ImportError:
        pass
    from importlib.metadata import PackageNotFoundError, version

    for key, dist in (("mujoco", "mujoco"), ("mujoco_mjx", "mujoco-mjx")):
        try:  # the installed distribution's version, without importing MuJoCo (0.3 s)
            v[key] = version(dist)
        except PackageNotFoundError:
            v[key] = None
    return v


def build_manifest(cfg, plan, timing, cycles, n_grid, done_before, n_rows) -> dict:

    run_s = sum(t.get("run_s", 0.0) for t in timing.values())
    computed = sum(t.get("scenarios", 0) for t in timing.values())
    n_steps = int(round(cfg.sweep.horizon / float(cfg.base_params().dt)))
    return {
        "name": cfg.sweep.name,
        "config": cfg.as_dict(),
        "config_hash": cfg.hash(),
        "versions": versions(),
        "git_commit": _git_commit(),
        "devices": [str(d) for d in plan.devices],
        "device_kind": plan.devices[0].device_kind,
        "platform": plan.devices[0].platform,
        "process_count": plan.process_count,
        "host": platform.node(),
        "argv": sys.argv,
        "seed": cfg.sweep.seed,
        "dtype": "float64" if cfg.sweep.x64 else "float32",
        "n_steps": n_steps,
        "scenarios_per_method": n_grid,
        "table": cfg.sweep.table,
        "rows": n_rows,  # rows of results.parquet (scenarios), of cells.parquet (cells)
        "rows_resumed": done_before,
        "rows_computed": computed,
        "chunk_size": plan.chunk_size,
        # the engine that ran (per method in timing; "auto" may have fallen back to xla)
        "engine": "+".join(sorted({t.get("engine", plan.engine) for t in timing.values()}
                                  or {plan.engine})),
        "compile_s": {m: t.get("compile_s") for m, t in timing.items()},
        "run_s": run_s,
        "scenarios_per_s": computed / run_s if run_s else None,
        "scenario_steps_per_s": computed * n_steps / run_s if run_s else None,
        "timing": timing,
        "cycles": cycles,
    }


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
    info = {}
    runner = ChunkRunner(cfg, method, n_steps, dataclasses.replace(plan, chunk_size=k), info)
    # the probe's rows without jitter: the jitter changes no timing
    nominal = LazyGrid(cfg.model_copy(update={"jitter": type(cfg.jitter)()}))
    rows = _resolve(nominal.rows(0, min(k, grid.n_rows)), ref, cfg, method)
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
