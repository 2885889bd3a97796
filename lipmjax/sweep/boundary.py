"""Boundary mode: for each (duration, onset, direction, swept parameters) cell, the largest
recoverable push magnitude, by vectorised bisection instead of a dense grid.

All cells bisect together: each iteration is one batched rollout of every cell at its current
midpoint. The result brackets the boundary to (magnitude_max / 2^iterations); where the fall
region is not monotonic in magnitude, bisection finds *a* boundary inside the first bracket
(compare with a dense grid, tests/test_sweep.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from lipmjax.sweep import axes as axes_table
from lipmjax.sweep.config import SweepConfig
from lipmjax.sweep.grid import resolve_onsets, scenario_grid
from lipmjax.sweep.runner import (
    batched_params,
    compile_chunk_fn,
    cycle_reference,
    plan_devices,
    swept_leaf_columns,
    write_parquet_atomic,
)


def boundary_cells(cfg: SweepConfig) -> pd.DataFrame:
    """One row per cell (replica 0, magnitude to be searched)."""
    grid = scenario_grid(cfg)
    grid = grid[grid["replica"] == 0]
    strength = axes_table.of_role(axes_table.STRENGTH)  # what bisection searches
    keys = [c for c in grid.columns if c not in ("scenario", *strength, "replica",
                                                  "jitter_com_x", "jitter_com_y", "jitter_onset")]
    cells = grid.drop_duplicates(keys)[keys + ["replica", "jitter_com_x", "jitter_com_y",
                                              "jitter_onset"]].reset_index(drop=True)
    return cells


def bisect_method(cfg: SweepConfig, method: str, cells: pd.DataFrame, device_ids=None,
                  dtype=None) -> pd.DataFrame:
    import jax
    import jax.numpy as jnp

    dtype = dtype or (jnp.float64 if cfg.sweep.x64 else jnp.float32)
    horizon = cfg.sweep.horizon
    n_steps = int(round(horizon / float(cfg.base_params().dt)))
    ref = (cycle_reference(cfg, method, dtype) if "onset_phase" in cfg.axes
           else {"cycle_start": 0.0, "period": 0.0})
    table = resolve_onsets(cells, ref["cycle_start"], ref["period"], horizon)
    plan = plan_devices(cfg.model_copy(update={"sweep": cfg.sweep.model_copy(
        update={"chunk_size": 0})}), device_ids, len(table))
    n = len(table)
    size = int(np.ceil(n / len(plan.devices)) * len(plan.devices))
    compiled = None

    def fell_at(mag: np.ndarray) -> np.ndarray:
        nonlocal compiled
        rows = table.assign(magnitude=mag)
        rows = pd.concat([rows, rows.iloc[[-1] * (size - n)]]) if size > n else rows
        params, in_axes = batched_params(cfg, swept_leaf_columns(rows, cfg), dtype)
        if compiled is None:  # as the sweep compiles it (engine auto may fall back to xla)
            fn, shard, _ = compile_chunk_fn(cfg, method, n_steps, in_axes, plan, params, {})
            compiled = (fn, shard)
        fn, shard = compiled
        out, _ = fn(jax.device_put(params, shard))
        return np.asarray(out.fell)[:n]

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


def run_boundary(cfg: SweepConfig, out: Path, device_ids=None) -> pd.DataFrame:
    cells = boundary_cells(cfg)
    df = pd.concat([bisect_method(cfg, m, cells, device_ids) for m in cfg.sweep.methods],
                   ignore_index=True)
    write_parquet_atomic(df, Path(out) / "boundary.parquet")
    return df
