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
import dataclasses
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lipmjax.io import cells, lock
from lipmjax.io.jobs import Drawer
from lipmjax.io.results import outcome_columns
from lipmjax.runtime import export_cache
from lipmjax.scenarios.config import ConfigError, SweepConfig
from lipmjax.scenarios.grid import swept_columns
from lipmjax.sweep import limits
from lipmjax.sweep.boundary import run_boundary
from lipmjax.sweep.chunks import LazyGrid
from lipmjax.sweep.plan import LARGE_SWEEP_ROWS, check_resources, estimate, plan_text
from lipmjax.sweep.program import ChunkRunner, DevicePlan, GridDecoder, plan_devices
from lipmjax.sweep.reference import (
    acceptance_table,
    capture_table,
    is_lateral,
    method_reference,
    resolve_rows,
)
from lipmjax.sweep.report import ReportError, write_report
from lipmjax.sweep.store import (
    PARTS,
    STAMP,
    build_manifest,
    covered,
    done_rows,
    manifest_stage,
    merge_parts,
    n_done,
    part_name,
    part_rows,
    write_json_atomic,
    write_parquet_atomic,
)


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


@dataclasses.dataclass
class SweepRun:
    """One run of a sweep, as its stages share it.

    Attributes:
      cfg: the validated config.
      out: the output folder.
      grid: the scenario grid by row range.
      plan: the devices and chunk size.
      estimate: the resources estimated before any work (:func:`lipmjax.sweep.plan.estimate`).
      dtype: the float dtype of the rollouts (float32, or float64 with ``sweep.x64``).
      parts: the folder of finished chunks (``out/parts``).
      bar: the progress bar.
      log: where report lines go.
      draw: the drawer of the report's figures, or None (:mod:`lipmjax.io.jobs`).
    """

    cfg: SweepConfig
    out: Path
    grid: LazyGrid
    plan: DevicePlan
    estimate: dict
    dtype: Any
    parts: Path
    bar: Progress
    log: Callable[[str], None]
    draw: Drawer | None


def run_sweep(cfg: SweepConfig, out: Path, device_ids: list[int] | None = None,
              progress: bool = True, log: Callable[[str], None] = print,
              report: bool = False, draw: Drawer | None = None) -> dict:
    """Run (or resume) a sweep into ``out``: the rows stage, the tables, boundary mode (if
    enabled) and, with ``report``, the summary and the figures, drawn by ``draw``
    (:func:`lipmjax.sweep.report.write_report`; its result under the returned dict's
    ``"report"``). Returns the manifest dict ({} on a process other than 0 of a multi-process
    run)."""
    import jax.numpy as jnp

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
            bar = Progress(grid.n_rows * len(cfg.sweep.methods), cfg.sweep.name, progress)
            try:
                return _run_locked(SweepRun(cfg, out, grid, plan, est, dtype, out / PARTS, bar,
                                            log, draw), report)
            finally:
                bar.close()
    except lock.FolderInUse as err:
        raise ConfigError(str(err)) from None


def _run_locked(run: SweepRun, report: bool) -> dict:
    cfg, out, grid, plan, est, dtype, bar = (run.cfg, run.out, run.grid, run.plan, run.estimate,
                                             run.dtype, run.bar)
    out.mkdir(parents=True, exist_ok=True)
    parts = run.parts
    parts.mkdir(exist_ok=True)
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    if plan.process_index == 0:
        write_json_atomic({"name": cfg.sweep.name, "hash": cfg.hash(), "config": cfg.as_dict()},
                          out / STAMP)
        # the manifest says from the start that the sweep is not finished
        manifest_stage(out, {"name": cfg.sweep.name, "config": cfg.as_dict(),
                              "config_hash": cfg.hash(), "started": started, "estimate": est},
                        "running")

    horizon = cfg.sweep.horizon
    dt = float(cfg.base_params().dt)
    n_steps = int(round(horizon / dt))
    cycles: dict = {}
    refs: dict = {}
    timing: dict = {}
    capture: dict = {}
    runners: dict = {}
    traces: dict = {}
    done_before = 0
    traced0 = export_cache.Stats(**vars(export_cache.STATS))  # this sweep's programs only
    lateral = is_lateral(cfg)
    for method in cfg.sweep.methods:
        bar.stage(f"cycle {method}")
        ref, cycle = method_reference(cfg, method, dtype)
        refs[method] = ref
        if cycle is not None:
            traces[method] = cycle
        if "onset_phase" in cfg.axes:
            cycles[method] = ref
        if lateral:
            capture[method] = capture_table(cfg, cycle, ref)
        done = done_rows(cfg, parts, method, grid.n_rows, plan.chunk_size,
                          log=lambda m: bar.bar.write(m, file=sys.stderr))
        done_before += n_done(done)
        bar.update(n_done(done))
        timing[method] = {}
        runners[method] = ChunkRunner(cfg, method, n_steps, plan, timing[method], bar)
        _run_method(run, method, ref, done, runners[method], timing[method])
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
    manifest = manifest_stage(out, manifest, "rows")
    if cfg.boundary.enabled:
        bar.stage("boundary")
        manifest = manifest_stage(out, manifest, "boundary")

        t0 = time.perf_counter()
        run_boundary(cfg, out, plan=plan, runners=runners, refs=refs)
        manifest["boundary_s"] = time.perf_counter() - t0
    if report:  # the manifest stays at stage 'report' if drawing fails
        bar.stage("report")
        manifest = manifest_stage(out, manifest, "report")

        t0 = time.perf_counter()
        lines: list[str] = []
        try:
            res = write_report(out, log=lines.append, draw=run.draw)
        except (KeyboardInterrupt, ReportError):
            raise
        except Exception as err:  # a figure that cannot be drawn: the tables are written
            raise ReportError(f"the report stage failed ({type(err).__name__}: {err}); the "
                              f"tables are written and '{out}/manifest.json' says stage "
                              f"'report'; redraw with `lipmjax plot {out}`") from err
        manifest["report_s"] = time.perf_counter() - t0
        manifest = dict(manifest, report=dict(res, text="\n".join(lines)))
    manifest = manifest_stage(out, {k: v for k, v in manifest.items() if k != "report"},
                              "finished") | ({"report": manifest["report"]}
                                             if "report" in manifest else {})
    return manifest


def write_limits(cfg: SweepConfig, out: Path, traces: dict | None = None) -> dict:
    """The ideal-controller limit of every cell (:mod:`lipmjax.sweep.limits`): its columns
    joined onto ``cells.parquet`` and the distinct pushes' limits in ``limits.parquet``.
    ``traces``: the base setting's unpushed rollouts already run ({method: cycle}).
    Returns the manifest's ``limit`` entry (assumptions, seconds, range per method)."""

    import pyarrow.parquet as pq

    t0 = time.perf_counter()
    path = out / "cells.parquet"
    # only the limit's keys are read whole; the cells table is rewritten in streamed batches
    keys = limits.key_columns(cfg, pq.read_schema(path).names)
    lim = limits.limits_frame(cfg, pd.read_parquet(path, columns=keys), traces)
    write_parquet_atomic(lim, out / "limits.parquet")
    limits.attach_parquet(path, lim)
    per_method = {m: {"impulse_min": float(g["limit_impulse"].min()),
                      "impulse_max": float(g["limit_impulse"].max()),
                      "impulse_1step_min": float(g["limit_impulse_1step"].min()),
                      "impulse_1step_max": float(g["limit_impulse_1step"].max())}
                  for m, g in lim.groupby("method", sort=False)}
    return {"assumptions": limits.assumptions(cfg.base_params()), "cells": len(lim),
            "seconds": time.perf_counter() - t0, "per_method": per_method}


def _run_method(run: SweepRun, method: str, ref: dict, done: list[tuple[int, int]],
                runner: ChunkRunner, info: dict) -> dict:
    """Run the chunks of ``method`` that hold a row not done (``done``: the rows' ranges
    that have a part, :func:`done_rows`) and belong to this process, with its reference
    ``ref`` (:func:`method_reference`) and compiled ``runner``; write each one's part as it
    finishes. ``info``: the method's timing entry, filled in."""
    cfg, grid, dtype, plan, parts, bar = (run.cfg, run.grid, run.dtype, run.plan, run.parts,
                                          run.bar)

    chunk, n = plan.chunk_size, grid.n_rows
    reps = cfg.sweep.replicas
    cells_mode = cfg.sweep.table == "cells"
    # a fixed grid of chunks (independent of what is done, so every process of a multi-process
    # run agrees on it); a chunk is skipped when its rows are all done, else run whole
    chunks = [(a, min(a + chunk, n)) for a in range(0, n, chunk)]
    chunks = [(a, b) for a, b in chunks if not covered(done, a, b)]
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
            k = part_rows(cfg, start, stop)
            cols = {"cell": np.arange(start // reps, start // reps + k, dtype=np.int64)}
            cols |= {n: counts[:k, i].astype(np.int64) for i, n in enumerate(cells.COUNTS)}
            cols |= {f"sum_{n}": sums[:k, i].astype(np.float64)
                     for i, n in enumerate(cells.SUMS)}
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
        written = writer.submit(write_parquet_atomic, part, parts / part_name(method, start,
                                                                              stop))
        bar.update(stop - start)

    # dispatch a chunk, then finish the one before: the devices compute chunk i while the
    # host copies and writes chunk i - 1 (JAX dispatches asynchronously)
    t0, pending = time.perf_counter(), None
    with writer:
        for start, stop in mine:
            params, bad = decoder(start, stop)
            out, impulse = runner(params, decoder.in_axes)
            result = runner.reduce(out, impulse, start, stop) if cells_mode else (out, impulse)
            # scenarios mode: the identity columns of the table (and the exact float64 check
            # of the pushes), built while the devices run the chunk (about 2 us per row on
            # this project's 2-core CPU; the leaves come from the devices either way)
            rows = None if cells_mode else resolve_rows(grid.rows(start, stop), ref, cfg, method)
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

