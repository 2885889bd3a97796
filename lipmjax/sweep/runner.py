"""The sweep runner: chunked, sharded over local devices, resumable, deterministic.

Scenarios are the rows of :func:`lipmjax.sweep.grid.scenario_grid`, per method. They run in
fixed-size chunks (the last one padded, so one compilation serves every chunk), each chunk a
``jit(vmap(rollout))`` whose scenario axis is sharded over a 1-D mesh of the chosen local
devices (``NamedSharding``). Every finished chunk is written at once as its own Parquet part
(named by its row range, written atomically), so an interrupted sweep loses at most the chunk in
flight and a re-run computes only the missing rows. In a multi-process run (``jax.distributed``)
each process takes every ``process_count``-th chunk and writes its own parts; process 0 merges.
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from lipmjax import backends
from lipmjax.sweep import axes as axes_table
from lipmjax.sweep.config import ConfigError, SweepConfig
from lipmjax.sweep.grid import resolve_onsets, scenario_grid, swept_columns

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
    com0 = np.asarray(base.initial.com_pos, np.float64)
    direction = df["direction"].to_numpy()
    toward = direction == "toward_swing"
    cols = {
        "push.magnitude": df["magnitude"].to_numpy(np.float64),
        "push.duration": df["duration"].to_numpy(np.float64),
        "push.onset": df["onset_applied"].to_numpy(np.float64),
        "push.direction": np.where(toward, 90.0, pd.to_numeric(np.where(toward, "0", direction))),
        "push.toward_swing": toward,
        "initial.com_pos": com0 + df[["jitter_com_x", "jitter_com_y"]].to_numpy(np.float64),
    }
    return cols | _param_leaves(cfg, df)


def batched_params(cfg: SweepConfig, leaves: dict[str, np.ndarray], dtype):
    """(params, in_axes): the base params with the swept leaves batched on axis 0."""
    import jax

    from lipmjax.params import as_arrays, iter_leaves, set_by_name

    params = cfg.base_params()
    for name, value in leaves.items():
        params = set_by_name(params, name, value)
    params = as_arrays(params, dtype)
    axes = [0 if name in leaves else None for name, _ in iter_leaves(params)]
    return params, jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(params), axes)


def backend_rollout(backend: str) -> Callable:
    """The backend's ``rollout`` (:func:`lipmjax.backends.get`; imported on first use)."""
    return backends.get(backend).rollout


def make_chunk_fn(cfg: SweepConfig, method_name: str, n_steps: int, in_axes, plan: DevicePlan):
    """jit(vmap(rollout)) over one chunk, the scenario axis sharded over the plan's devices.

    Returns (fn, shardings) where fn(params) -> dict of outcome arrays.
    """
    import jax
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    from lipmjax import push as push_lib
    from lipmjax.methods import Method

    method = Method[method_name.upper()]
    spec = backends.get(cfg.sweep.backend)
    rollout = spec.rollout

    def impulse(params):
        return push_lib.delivered_impulse(params.push, n_steps * params.dt)

    def one(params):
        _, out, _ = rollout(params, method, n_steps)
        return out, impulse(params)

    mesh = Mesh(np.array(plan.devices), ("scenarios",))
    batched = NamedSharding(mesh, PartitionSpec("scenarios"))
    replicated = NamedSharding(mesh, PartitionSpec())
    shardings = jax.tree_util.tree_map(lambda a: replicated if a is None else batched, in_axes,
                                       is_leaf=lambda x: x is None)
    if not spec.batched:
        fn = jax.vmap(one, in_axes=(in_axes,))
    else:
        batched_rollout = spec.batched_rollout
        block = spec.load().default_block(plan.engine, plan.devices[0].platform)

        def local_chunk(params):
            # each device runs its shard of the chunk: one kernel (triton) or a lax.map over
            # cache-sized blocks (xla on CPU; one vmap on GPUs)
            _, out = batched_rollout(params, in_axes, method, n_steps, plan.engine, block=block)
            return out, jax.vmap(impulse, in_axes=(in_axes,))(params)

        specs = jax.tree_util.tree_map(lambda s: s.spec, shardings)
        fn = jax.shard_map(local_chunk, mesh=mesh, in_specs=(specs,),
                           out_specs=PartitionSpec("scenarios"), check_vma=False)
    fn = jax.jit(fn, in_shardings=(shardings,), out_shardings=batched)
    return fn, shardings


# --------------------------------------------------------------------------- cycles

def unpushed_cycle(cfg: SweepConfig, method_name: str, dtype) -> dict:
    """The unpushed rollout of a method with the sweep's base parameters, as NumPy arrays per
    tick (start of the tick): ``t``, lateral COM offset from d_y ``com_y``, ICP ``icp_y``,
    pivot and swing sole ``pivot_y`` / ``swing_y`` (labelled by the tick's pivot, as the push
    direction rule sees them). Long enough for ``settle`` + 6 s and the whole horizon."""
    import jax

    from lipmjax.methods import Method
    from lipmjax.params import as_arrays
    from lipmjax.rollout import rollout

    params = as_arrays(cfg.base_params(), dtype)
    dt = float(params.dt)
    n = int(round(max(cfg.sweep.settle + 6.0, cfg.sweep.horizon) / dt))
    _, _, trace = jax.jit(rollout, static_argnums=(1, 2, 3))(params, Method[method_name.upper()],
                                                             n, True)
    feet = np.asarray(trace.foot_pos, np.float64)
    pivot = np.asarray(trace.pivot)
    rows = np.arange(len(pivot))
    return {"dt": dt, "t": np.asarray(trace.t, np.float64),
            "com_y": np.asarray(trace.com_pos.y, np.float64)
            - float(np.asarray(params.oscillator.com_ref)[1]),
            "icp_y": np.asarray(trace.command.icp.y, np.float64),
            "pivot_y": feet[rows, pivot, 1], "swing_y": feet[rows, 1 - pivot, 1]}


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
    """The tick that holds each onset [s], snapped as :func:`lipmjax.push.in_ticks` does."""
    from lipmjax.push import SNAP_TICKS

    k = np.asarray(onset, np.float64) / dt
    nearest = np.floor(k + 0.5)
    return np.floor(np.where(np.abs(k - nearest) < SNAP_TICKS, nearest, k)).astype(np.int64)


def capture_by_onset(cfg: SweepConfig, cycle: dict, onsets: np.ndarray) -> dict:
    """The capturability limits of each onset [s] of a toward-swing push, from the pre-push ICP
    of the unpushed ``cycle`` (:func:`lipmjax.capture.onset_offsets`,
    :func:`lipmjax.capture.impulse_bounds`): JSON-ready lists, one entry per onset."""
    from lipmjax import capture

    k = np.clip(onset_tick(onsets, cycle["dt"]), 0, len(cycle["t"]) - 1)
    offset = capture.onset_offsets(cycle["icp_y"][k], cycle["pivot_y"][k], cycle["swing_y"][k])
    b = capture.impulse_bounds(cfg.base_params(), offset)
    return {key: (v.tolist() if isinstance(v, np.ndarray) else v) for key, v in b.items()} | {
        "onset": np.asarray(onsets, np.float64).tolist()}


# ------------------------------------------------------------------------ the sweep

def _part_name(method: str, start: int, stop: int) -> str:
    return f"{method}_{start:09d}_{stop:09d}.parquet"


def _done_rows(parts: Path, method: str, n: int) -> np.ndarray:
    done = np.zeros(n, bool)
    for f in parts.glob(f"{method}_*.parquet"):
        _, a, b = f.stem.rsplit("_", 2)
        done[int(a):int(b)] = True
    return done


def write_parquet_atomic(df: pd.DataFrame, path: Path) -> None:
    """Write ``df`` to the parquet file ``path`` (no index) through a temporary file and an
    atomic rename, so that an interrupted sweep never leaves a truncated part or table."""
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def check_output(out: Path, cfg: SweepConfig) -> None:
    """Refuse an output folder that holds a different sweep's results."""
    stamp = out / STAMP
    if stamp.exists():
        old = json.loads(stamp.read_text())
        if old.get("hash") != cfg.hash():
            raise ConfigError(
                f"output folder '{out}' holds results of a different sweep "
                f"('{old.get('name')}', config hash {old.get('hash')}; this one {cfg.hash()}): "
                "choose another --out or delete the folder")
    elif out.exists() and any(p.name not in (PARTS, STAMP) for p in out.iterdir()):
        # (a folder holding only parts/ is another process of the same run starting up)
        raise ConfigError(f"output folder '{out}' is not empty and holds no lipmjax sweep: "
                          "choose another --out")


def run_sweep(cfg: SweepConfig, out: Path, device_ids: list[int] | None = None,
              progress: bool = True, log: Callable[[str], None] = print) -> dict:
    """Run (or resume) a sweep into ``out``; returns the manifest dict."""
    import jax
    import jax.numpy as jnp

    dtype = jnp.float64 if cfg.sweep.x64 else jnp.float32
    grid = scenario_grid(cfg)
    plan = plan_devices(cfg, device_ids, len(grid))  # validates --devices before any output
    out.mkdir(parents=True, exist_ok=True)
    parts = out / PARTS
    parts.mkdir(exist_ok=True)
    if jax.process_index() == 0:
        (out / STAMP).write_text(json.dumps({"name": cfg.sweep.name, "hash": cfg.hash(),
                                             "config": cfg.as_dict()}, indent=1))

    horizon = cfg.sweep.horizon
    dt = float(cfg.base_params().dt)
    n_steps = int(round(horizon / dt))
    cycles, timing, capture = {}, {}, {}
    total_rows = len(grid) * len(cfg.sweep.methods)
    done_before = 0
    from tqdm.auto import tqdm

    bar = tqdm(total=total_rows, unit="scen", disable=not progress, smoothing=0.1,
               desc=cfg.sweep.name)
    try:
        for method in cfg.sweep.methods:
            lateral = bool((grid["direction"] == "toward_swing").any())
            cycle = (unpushed_cycle(cfg, method, dtype)
                     if lateral or "onset_phase" in cfg.axes else None)
            if "onset_phase" in cfg.axes:
                cycles[method] = cycle_reference(cfg, method, dtype, cycle)
                ref = cycles[method]
            else:
                ref = {"cycle_start": 0.0, "period": 0.0}
            try:
                table = resolve_onsets(grid, ref["cycle_start"], ref["period"], horizon)
            except ValueError as err:
                raise ConfigError(f"method {method}: {err}") from None
            if lateral:
                capture[method] = _capture_table(cfg, cycle, ref)
            done = _done_rows(parts, method, len(table))
            done_before += int(done.sum())
            bar.update(int(done.sum()))
            todo = np.nonzero(~done)[0]
            timing[method] = _run_method(cfg, method, table, todo, n_steps, dtype, plan, parts, bar)
    finally:
        bar.close()

    if plan.process_count > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices("lipmjax-sweep-parts-written")
        if plan.process_index != 0:
            return {}
    if cfg.param_axes():
        write_parquet_atomic(acceptance_table(cfg, grid, dtype), out / "acceptance.parquet")
    results = merge_parts(cfg, out)
    manifest = build_manifest(cfg, plan, timing, cycles, len(grid), done_before, results)
    manifest["capture"] = capture
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1, default=str))
    return manifest


def _param_leaves(cfg: SweepConfig, df: pd.DataFrame) -> dict[str, np.ndarray]:
    """The swept parameter leaves of rows of the grid, by dotted name (choices as codes)."""
    from lipmjax.params import encode, field_meta

    cols = {}
    for name in cfg.param_axes():
        kind = field_meta(name)["kind"]
        values = df[name].to_numpy()
        cols[name] = (encode(name, values) if kind == "choice"
                      else values.astype(bool if kind == "flag" else np.float64))
    return cols


def acceptance_table(cfg: SweepConfig, grid: pd.DataFrame, dtype) -> pd.DataFrame:
    """The in-place acceptance (:mod:`lipmjax.acceptance`) of every parameter setting of the
    sweep (each distinct combination of its parameter axes and sensitivity gains), per
    method: one row per (method, setting)."""
    import jax

    from lipmjax import acceptance
    from lipmjax.methods import Method

    keys = (["varied"] if cfg.sensitivity.gains else []) + cfg.param_axes()
    settings = grid[keys].drop_duplicates().reset_index(drop=True)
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
    fn, shardings = make_chunk_fn(cfg, method, n_steps, in_axes, plan)
    try:
        return fn.lower(params).compile(), shardings, plan.engine
    except Exception as err:  # noqa: BLE001 - any compiler failure; re-raised unless auto
        if not (plan.engine == "triton" and cfg.sweep.engine == "auto"):
            raise
        reason = f"{type(err).__name__}: {str(err).strip().splitlines()[0][:300]}"
        print(f"lipmjax: warning: method {method}: the triton engine did not compile "
              f"({reason}); running the xla engine", file=sys.stderr)
        info["engine_fallback"] = reason
    import dataclasses

    fn, shardings = make_chunk_fn(cfg, method, n_steps, in_axes,
                                  dataclasses.replace(plan, engine="xla"))
    return fn.lower(params).compile(), shardings, "xla"


def _run_method(cfg, method, table, todo, n_steps, dtype, plan, parts, bar) -> dict:
    import jax

    from lipmjax.results import outcome_columns

    chunk = plan.chunk_size
    # a fixed grid of chunks (independent of what is done, so every process of a multi-process
    # run agrees on it); a chunk is skipped when its rows are all done, else run whole
    need = np.zeros(len(table), bool)
    need[todo] = True
    grid = [(a, min(a + chunk, len(table))) for a in range(0, len(table), chunk)]
    grid = [(a, b) for a, b in grid if need[a:b].any()]
    mine = grid[plan.process_index::plan.process_count]
    info = {"chunks": len(mine), "chunk_size": chunk, "compile_s": 0.0, "run_s": 0.0,
            "scenarios": int(sum(b - a for a, b in mine))}
    if not mine:
        return info
    compiled = None
    for start, stop in mine:
        rows = table.iloc[start:stop]
        pad = chunk - len(rows)
        padded = pd.concat([rows, rows.iloc[[-1] * pad]]) if pad else rows
        params, in_axes = batched_params(cfg, swept_leaf_columns(padded, cfg), dtype)
        if compiled is None:
            t0 = time.perf_counter()
            compiled, shardings, info["engine"] = compile_chunk_fn(cfg, method, n_steps, in_axes,
                                                                   plan, params, info)
            info["compile_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        params = jax.device_put(params, shardings)
        out, impulse = compiled(params)
        out = jax.device_get((out, impulse))
        info["run_s"] += time.perf_counter() - t0
        cols = outcome_columns(out[0], out[1])
        res = rows[[c for c in swept_columns(cfg) if c in rows and c != "method"]].copy()
        res.insert(0, "method", method)
        res.insert(1, "backend", cfg.sweep.backend)
        res["onset_applied"] = rows["onset_applied"].to_numpy()
        for k, v in cols.items():
            res[k] = v[: len(rows)]
        write_parquet_atomic(res, parts / _part_name(method, start, stop))
        bar.update(len(rows))
    info["scenarios_per_s"] = info["scenarios"] / info["run_s"] if info["run_s"] else None
    info["scenario_steps_per_s"] = (info["scenarios_per_s"] or 0) * n_steps
    return info


def merge_parts(cfg: SweepConfig, out: Path) -> pd.DataFrame:
    """Concatenate the parts into ``results.parquet`` (sorted, so resumed == uninterrupted)."""
    files = sorted((out / PARTS).glob("*.parquet"))
    df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    # a chunk re-run over a partly finished range repeats rows: keep one of each
    df = df.drop_duplicates(["method", "scenario", "replica"], keep="last")
    order = {m: i for i, m in enumerate(cfg.sweep.methods)}
    df = df.sort_values(["method", "scenario", "replica"], key=lambda s: s.map(order)
                        if s.name == "method" else s, kind="stable").reset_index(drop=True)
    write_parquet_atomic(df, out / "results.parquet")
    return df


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
    try:
        import mujoco

        v["mujoco"] = mujoco.__version__
    except ImportError:
        v["mujoco"] = None
    try:
        from importlib.metadata import version

        v["mujoco_mjx"] = version("mujoco-mjx")
    except Exception:  # noqa: BLE001
        v["mujoco_mjx"] = None
    return v


def build_manifest(cfg, plan, timing, cycles, n_grid, done_before, results) -> dict:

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
        "rows": len(results),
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
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
