"""Boundary mode: for each (duration, onset, direction, swept parameters) cell, the largest
recoverable push magnitude, by vectorised bisection instead of a dense grid.

All cells bisect together: each iteration is one batched rollout of every cell at its current
midpoint, through the sweep's own compiled chunk function where the cells fill at least half a
chunk (or on an accelerator), else through one compiled for the cells (once per method). The result brackets the boundary to (magnitude_max / 2^iterations); where the fall
region is not monotonic in magnitude, bisection finds *a* boundary inside the first bracket
(compare with a dense grid, tests/test_sweep.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from lipmjax.scenarios import axes as axes_table
from lipmjax.scenarios.config import SweepConfig
from lipmjax.scenarios.grid import resolve_onsets
from lipmjax.sweep.program import ChunkRunner, batched_params, plan_devices, swept_leaf_columns
from lipmjax.sweep.reference import method_reference, reduced_grid
from lipmjax.sweep.store import write_parquet_atomic


def boundary_cells(cfg: SweepConfig) -> pd.DataFrame:
    """One row per cell (replica 0, magnitude to be searched)."""
    grid = reduced_grid(cfg, (axes_table.STRENGTH,))  # the strength axis at one value
    strength = axes_table.of_role(axes_table.STRENGTH)  # what bisection searches
    keys = [c for c in grid.columns if c not in ("scenario", *strength, "replica",
                                                  "jitter_com_x", "jitter_com_y", "jitter_onset")]
    cells = grid.drop_duplicates(keys)[keys + ["replica", "jitter_com_x", "jitter_com_y",
                                              "jitter_onset"]].reset_index(drop=True)
    return cells


def bisect_method(cfg: SweepConfig, method: str, cells: pd.DataFrame, device_ids=None,
                  dtype=None, plan=None, runner: ChunkRunner | None = None,
                  ref: dict | None = None) -> pd.DataFrame:
    """Bisect every cell of ``method``. ``plan``, ``runner``, ``ref``: the sweep's device plan,
    compiled chunk function and cycle reference (:func:`lipmjax.sweep.runner.run_sweep`), reused
    when given."""
    import jax.numpy as jnp

    dtype = dtype or (jnp.float64 if cfg.sweep.x64 else jnp.float32)
    horizon = cfg.sweep.horizon
    n_steps = int(round(horizon / float(cfg.base_params().dt)))
    ref = ref or method_reference(cfg, method, dtype)[0]
    table = resolve_onsets(cells, ref["cycle_start"], ref["period"], horizon)
    n = len(table)
    if plan is None:
        plan, runner = plan_devices(cfg, device_ids, n), None
    if runner is None or (plan.devices[0].platform == "cpu" and n < plan.chunk_size // 2):
        # cells far fewer than a CPU chunk: a chunk function of the cells' size (one call for
        # all of them, as before) costs less than padding every iteration to the sweep's chunk
        plan = _resized(plan, n)
        runner = ChunkRunner(cfg, method, n_steps, plan, {})
    size = plan.chunk_size

    def fell_at(mag: np.ndarray) -> np.ndarray:
        rows = table.assign(magnitude=mag)
        fell = []
        for a in range(0, n, size):  # chunks of the compiled size, the last one padded
            part = rows.iloc[a:a + size]
            pad = size - len(part)
            part = pd.concat([part, part.iloc[[-1] * pad]]) if pad else part
            params, in_axes = batched_params(cfg, swept_leaf_columns(part, cfg), dtype)
            out, _ = runner(params, in_axes)
            fell.append(np.asarray(out.fell)[:size - pad])
        return np.concatenate(fell)

    lo = np.zeros(n)
    hi = np.full(n, cfg.boundary.magnitude_max)
    fell_lo, fell_hi = fell_at(lo), fell_at(hi)
    for _ in range(cfg.boundary.iterations):
        mid = 0.5 * (lo + hi)
        f = fell_at(mid)
        hi = np.where(f, mid, hi)
        lo = np.where(f, lo, mid)
    res = table.drop(columns=["magnitude"], errors="ignore").copy()
    res.insert(0, "method", method)
    res["magnitude_lo"] = np.where(fell_lo, 0.0, lo)
    res["magnitude_hi"] = np.where(fell_hi, hi, np.inf)
    res["magnitude_boundary"] = np.where(fell_lo, 0.0, np.where(fell_hi, 0.5 * (lo + hi), lo))
    res["bracket"] = np.where(fell_hi & ~fell_lo, hi - lo, np.nan)
    res["fell_at_zero"] = fell_lo
    res["recovered_at_max"] = ~fell_hi
    res["impulse_boundary"] = res["magnitude_boundary"] * res["duration"]
    return res


def _resized(plan, n: int):
    """``plan`` with a chunk of ``n`` rows rounded up to a multiple of its devices."""
    import dataclasses

    k = len(plan.devices)
    return dataclasses.replace(plan, chunk_size=int(np.ceil(n / k) * k))


def run_boundary(cfg: SweepConfig, out: Path, device_ids=None, plan=None, runners=None,
                 refs=None) -> pd.DataFrame:
    """Boundary mode of every method into ``out/boundary.parquet``; ``plan``, ``runners``,
    ``refs``: the sweep's (:func:`bisect_method`)."""
    cells = boundary_cells(cfg)
    runners, refs = runners or {}, refs or {}
    df = pd.concat([bisect_method(cfg, m, cells, device_ids, plan=plan, runner=runners.get(m),
                                  ref=refs.get(m)) for m in cfg.sweep.methods],
                   ignore_index=True)
    write_parquet_atomic(df, Path(out) / "boundary.parquet")
    return df
