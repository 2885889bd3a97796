"""The ideal-controller limit of every cell of a sweep (:mod:`lipmjax.core.limit`), from each
method's own unpushed gait at the cell's onset (docs/paper.md, "Limits no controller can beat").

A cell's limit depends on its push's duration, onset and direction, on the robot's state at the
onset (the method's unpushed rollout with the cell's parameter setting: every distinct setting
of the sweep's parameter axes runs its own) and on the plant's bounds; not on the magnitude.
:func:`limits_frame` returns one row per distinct (method, setting, duration, onset, direction)
of a table, and :func:`attach` joins its columns onto that table (``limit_impulse``,
``limit_impulse_1step``, ``limit_steps``, ``limit_share``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from lipmjax.backends.point_mass import rollout
from lipmjax.core import limit
from lipmjax.core.params import as_arrays, set_by_name
from lipmjax.core.push import SNAP_TICKS
from lipmjax.core.vec import Vec2
from lipmjax.methods import Method
from lipmjax.runtime import export_cache

LIMIT_COLUMNS = ("limit_impulse", "limit_impulse_1step", "limit_steps")
# a seed for the limit's random search (recorded in the manifest); the search is converged
# well enough that another seed moves a limit by less than tests/test_limit.py's tolerance
SEED = 0

_COMPILED: dict = {}


def snapped_ticks(t, dt: float) -> np.ndarray:
    """Time ``t`` [s] in ticks, snapped onto a tick boundary as :func:`lipmjax.core.push.in_ticks`."""
    k = np.asarray(t, np.float64) / dt
    nearest = np.floor(k + 0.5)
    return np.where(np.abs(k - nearest) < SNAP_TICKS, nearest, k)


def push_rates(onset, duration, dt: float, n_ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """(first tick, rates): the tick holding each onset and the force per unit impulse [1/s] of
    the ``n_ticks`` ticks from it on, as :func:`lipmjax.core.push.overlap_fraction` spreads it."""
    start, end = snapped_ticks(onset, dt), snapped_ticks(np.asarray(onset) + duration, dt)
    k0 = np.floor(start).astype(np.int64)
    ticks = k0[:, None] + np.arange(n_ticks)[None, :]
    overlap = np.clip(np.minimum(ticks + 1.0, end[:, None]) - np.maximum(ticks, start[:, None]),
                      0.0, 1.0)
    return k0, overlap / np.asarray(duration, np.float64)[:, None]


def onset_arrays(trace: dict, k0: np.ndarray, dt: float) -> dict:
    """The robot at the start of each tick ``k0`` of a recorded unpushed rollout: ICP, feet,
    which are grounded, the airborne foot's time in the air (from the start of its lift tick)
    and the lateral direction from the pivot toward the swing foot (the push rule's)."""
    feet, pivot = trace["feet"], trace["pivot"]
    k = np.clip(k0, 0, len(pivot) - 1)
    z = feet[:, :, 2]
    grounded = z <= 0.0
    # the last tick at or before each tick at which each foot was on the floor
    idx = np.where(grounded, np.arange(len(z))[:, None], -1)
    last_ground = np.maximum.accumulate(idx, axis=0)
    air = (k[:, None] - last_ground[k]) * dt  # 0 for a grounded foot
    rows = np.arange(len(k))
    piv = pivot[k]
    swing_y, pivot_y = feet[k, 1 - piv, 1], feet[k, piv, 1]
    return {"icp": trace["icp"][k], "left": feet[k, 0, :2], "right": feet[k, 1, :2],
            "left_grounded": grounded[k, 0], "right_grounded": grounded[k, 1],
            "air_time": np.where(grounded[k, 0], air[rows, 1], air[rows, 0]) * 1.0,
            "lateral": np.where(swing_y >= pivot_y, 1.0, -1.0)}


# cells and push ticks are padded to these multiples, so that sweeps of similar size share one
# compiled program (and the persistent compilation cache serves the next run)
CELL_BLOCK = 128
TICK_BLOCK = 16
# at most this many cells per call of the limit search (a multiple of CELL_BLOCK): its device
# memory grows with the cells of a call (one call over the huge sweep's 16,384 cells took the
# process to 2.3 GB; in blocks of 512 its peak stays at the chunks', 1.4 GB: BENCHMARKS.md), so
# a grid's cells are searched in blocks, each cell with its key of the whole grid's split
LIMIT_CELLS_PER_CALL = 512


def _padded(n: int, block: int) -> int:
    return max(block, -(-n // block) * block)


def _in_blocks(fn, args, n: int, block: int | None = None) -> dict:
    """``fn(*args)`` (leaves with a leading cell axis of ``n``) over blocks of ``block`` cells
    (the last padded by repeating its last cell), results concatenated and cut to ``n``: the
    search's device memory is bounded by the block, not by the grid. ``n <= block``: one call,
    the shapes as given. A host loop rather than ``point_mass.map_blocks`` (a ``lax.map``
    inside one program): every grid above a block runs the one program of the block's shape,
    which the persistent cache keeps across grids."""
    import jax

    block = block or LIMIT_CELLS_PER_CALL
    if n <= block:
        return fn(*args)
    parts = []
    for start in range(0, n, block):
        def cut(a, start=start):
            a = np.asarray(a)[start:start + block]
            return np.concatenate([a, np.repeat(a[-1:], block - len(a), axis=0)])
        parts.append(fn(*jax.tree_util.tree_map(cut, args)))
    return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs)[:n], *parts)


def cell_limits(params, trace: dict, onset, duration, direction, n_ticks: int | None = None,
                seed: int = SEED, search: tuple[int, int, int] | None = None) -> dict:
    """The limit of each (onset [s], duration [s], direction: "toward_swing" or degrees) for
    one parameter set and its unpushed ``trace`` (:func:`recorded_cycle`). Host arrays in, host
    arrays out ({column: (n,)}). ``search``: :func:`lipmjax.core.limit.cell_limit`'s (static)."""
    import jax
    import jax.numpy as jnp

    dt = float(params.dt)
    onset = np.asarray(onset, np.float64)
    duration = np.asarray(duration, np.float64)
    n = len(onset)
    n_ticks = _padded(n_ticks or int(math.ceil(float(duration.max()) / dt)) + 2, TICK_BLOCK)
    k0, rates = push_rates(onset, duration, dt, n_ticks)
    o = onset_arrays(trace, k0, dt)
    toward = np.asarray([str(d) == "toward_swing" for d in direction])
    deg = np.asarray([0.0 if t else float(d) for d, t in zip(direction, toward)])
    dx = np.where(toward, 0.0, np.cos(np.deg2rad(deg)))
    dy = np.where(toward, o["lateral"], np.sin(np.deg2rad(deg)))
    f = np.float32
    pad = _padded(n, CELL_BLOCK) - n  # repeat the last cell

    def col(a, dtype=f):
        a = np.asarray(a)
        return jnp.asarray(np.concatenate([a, np.repeat(a[-1:], pad, axis=0)]), dtype)

    def v2(a):
        return Vec2(col(a[:, 0]), col(a[:, 1]))

    onsets = limit.OnsetState(icp=v2(o["icp"]), left=v2(o["left"]), right=v2(o["right"]),
                              left_grounded=col(o["left_grounded"], bool),
                              right_grounded=col(o["right_grounded"], bool),
                              air_time=col(o["air_time"]))
    profiles = limit.PushProfile(direction=Vec2(col(dx), col(dy)), rate=col(rates),
                                 dt=col(np.full(n, dt)))
    bounds = jax.tree_util.tree_map(lambda a: jnp.asarray(a, f), limit.Bounds.of(params))
    if "limits" not in _COMPILED:
        _COMPILED["limits"] = export_cache.jit(limit.limits_of_keys, static_argnums=(4,))
    searched = tuple(search or (limit.N_RANDOM, limit.N_ROUNDS, limit.N_OFFSPRING))
    keys = np.asarray(jax.random.split(jax.random.PRNGKey(seed), n + pad))
    res = _in_blocks(lambda o, p, k: jax.device_get(_COMPILED["limits"](o, p, bounds, k,
                                                                       searched)),
                     (onsets, profiles, keys), n + pad)
    return {"limit_impulse": np.asarray(res["impulse"], np.float64)[:n],
            "limit_impulse_1step": np.asarray(res["impulse_1step"], np.float64)[:n],
            "limit_steps": np.asarray(res["steps"], np.int64)[:n]}


def recorded_cycle(params, method: str, n_ticks: int) -> dict:
    """The unpushed rollout of ``method`` with ``params`` as host arrays per tick (start of the
    tick): ``feet`` (T, 2, 3) [m] (left, right), ``pivot`` (T,), ``icp`` (T, 2) [m]."""
    import jax

    key = ("cycle", method, n_ticks)
    if key not in _COMPILED:
        _COMPILED[key] = export_cache.jit(
            lambda q, m, n: rollout(q, m, n, True)[2], static_argnums=(1, 2))
    tr = jax.device_get(_COMPILED[key](as_arrays(params), Method[method.upper()], n_ticks))
    return trace_arrays(tr)


def trace_arrays(tr) -> dict:
    """What the limit reads of a recorded rollout (:class:`lipmjax.backends.point_mass.Trace`): ``feet``
    (T, 2, 3), ``pivot`` (T,), ``icp`` (T, 2), host float64."""
    return {"feet": np.asarray(tr.foot_pos, np.float64), "pivot": np.asarray(tr.pivot),
            "icp": np.stack([np.asarray(tr.command.icp.x, np.float64),
                             np.asarray(tr.command.icp.y, np.float64)], axis=-1)}


def limits_frame(cfg, table: pd.DataFrame, cycles: dict | None = None) -> pd.DataFrame:
    """One row per distinct (method, parameter setting, duration, onset, direction) of
    ``table`` (a sweep's cells or result rows: columns ``method``, ``duration``, ``onset``,
    ``direction`` and the sweep's parameter axes) with the limit's columns
    (:data:`LIMIT_COLUMNS`). Each setting's gait is its own unpushed rollout; ``cycles``
    ({method: :func:`trace_arrays` of the base setting's unpushed rollout}, e.g. the sweep
    runner's) saves rerunning the base one."""

    params_cols = [c for c in cfg.param_axes() if c in table]
    keys = key_columns(cfg, table.columns)
    cells = table[keys].drop_duplicates().reset_index(drop=True)
    base = cfg.base_params()
    dt = float(base.dt)
    n = int(round(max(cfg.sweep.horizon, float(cells["onset"].max()) + 1.0) / dt))
    n_ticks = int(math.ceil(float(cells["duration"].max()) / dt)) + 2
    parts = []
    groups = cells.groupby(["method", *params_cols], sort=False, dropna=False)
    for group, rows in groups:
        group = group if isinstance(group, tuple) else (group,)
        method, values = group[0], dict(zip(params_cols, group[1:]))
        params = base
        for name, value in values.items():
            params = set_by_name(params, name, value)
        if not values and cycles and method in cycles and len(
                cycles[method]["pivot"]) * dt >= float(rows["onset"].max()):
            trace = cycles[method]
        else:
            trace = recorded_cycle(params, method, n)
        lim = cell_limits(params, trace, rows["onset"].to_numpy(), rows["duration"].to_numpy(),
                          rows["direction"].to_numpy(), n_ticks)
        parts.append(rows.assign(**lim))
    return pd.concat(parts, ignore_index=True)


def attach(table: pd.DataFrame, lim: pd.DataFrame) -> pd.DataFrame:
    """``table`` with the limit's columns joined on (method, settings, duration, onset,
    direction); ``limit_share`` = the row's or cell's impulse over its limit where the table
    has an ``impulse`` column (NaN where the limit is 0)."""
    keys = [c for c in lim.columns if c not in LIMIT_COLUMNS]
    out = table.drop(columns=[c for c in (*LIMIT_COLUMNS, "limit_share") if c in table])
    out = out.merge(lim, on=keys, how="left", validate="many_to_one")
    if "impulse" in out:
        lim_j = out["limit_impulse"].to_numpy()
        out["limit_share"] = np.where(lim_j > 0, out["impulse"].to_numpy() / np.where(
            lim_j > 0, lim_j, 1.0), np.nan)
    return out


def key_columns(cfg, columns) -> list[str]:
    """The columns of a table (``columns``: its names) that :func:`limits_frame` reads."""
    return ["method", *[c for c in cfg.param_axes() if c in columns], "duration", "onset",
            "direction"]


def attach_parquet(path: Path, lim: pd.DataFrame, batch_rows: int = 1 << 17) -> None:
    """:func:`attach` on the parquet table ``path`` in place, streamed in batches of
    ``batch_rows`` rows (host memory bounded by the batch, not by the table: a cells table of
    10^6-10^7 cells), through a temporary file and an atomic rename."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    src = pq.ParquetFile(path)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    if src.metadata.num_rows == 0:  # no batch to stream: the (empty) table as a whole
        attach(pd.read_parquet(path), lim).to_parquet(tmp, index=False)
        os.replace(tmp, path)
        return
    writer = None
    try:
        for batch in src.iter_batches(batch_size=batch_rows):
            t = pa.Table.from_pandas(attach(batch.to_pandas(), lim), preserve_index=False)
            if writer is None:
                writer = pq.ParquetWriter(tmp, t.schema)
            writer.write_table(t.cast(writer.schema))
        assert writer is not None
        writer.close()
        writer = None
        os.replace(tmp, path)
    finally:
        if writer is not None:
            writer.close()
        tmp.unlink(missing_ok=True)


def assumptions(params) -> dict:
    """The plant bounds a sweep's limits assume (for the manifest)."""

    return {"t_min": float(params.swing.t_min), "v_max": float(params.swing.v_max),
            "width_min": float(params.reach.width_min),
            "width_max": float(params.reach.width_max), "length": float(params.reach.length),
            "sole_half": [float(v) for v in np.asarray(params.robot.sole_half)],
            "mass": float(params.robot.mass), "z0": float(params.robot.z0),
            "steps_max": limit.N_STEPS, "seed": SEED,
            "search": {"random": limit.N_RANDOM, "rounds": limit.N_ROUNDS,
                       "offspring": limit.N_OFFSPRING}}
