"""One stored row of a sweep re-run through the sweep's own functions.

A finished sweep's folder holds the config as run (``manifest.json``), the cycle reference of
each method and the result table. :func:`replay_row` rebuilds one row's parameters exactly as
the sweep did: the scenario grid from the config and its seed
(:func:`lipmjax.scenarios.grid.scenario_grid`, which draws the replica jitter), the onsets from
the stored cycle reference (:func:`lipmjax.scenarios.grid.resolve_onsets`), the parameter
leaves from the runner's own :func:`~lipmjax.sweep.program.swept_leaf_columns` /
:func:`~lipmjax.sweep.program.batched_params`, and runs them through the runner's chunk
function (:func:`~lipmjax.sweep.program.compile_chunk_fn`) on the sweep's backend, dtype and
engine; :func:`compare` compares the outcome with the stored row: labels (fell, criterion,
steps, regained) must be equal; floats are compared bit for bit, and where the engine or
platform differs from the sweep's (a GPU sweep replayed on a CPU) a float difference is
reported as such. ``lipmjax replay`` (:mod:`lipmjax.app.replay`) and ``lipmjax explore`` call it."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from lipmjax import backends
from lipmjax.io.results import outcome_columns, trace_frame
from lipmjax.methods import Method
from lipmjax.runtime.usage import UsageError
from lipmjax.scenarios.grid import resolve_onsets, scenario_grid, swept_columns
from lipmjax.sweep import program

# the outcome columns a replay recomputes (lipmjax.io.results.outcome_columns), and which of them
# are labels (equal on any engine) rather than floats (equal bit for bit on the same engine)
LABELS = ("fell", "criterion", "steps", "regained")


FLOATS = ("fall_time", "zmp_sat_time", "peak_icp_out", "peak_width", "impulse_delivered")


# Relative tolerance of a --where number against the table's values (as plot slices)
WHERE_RTOL = 1e-9


SHOWN_VALUES = 12  # distinct values listed per column in a --where error


# Largest chunk replayed whole to reproduce float metrics bit for bit (replay_row); a larger
# one runs the row alone (labels equal, floats within a few ulp)
REPLAY_MAX_ROWS = 1 << 23


def _values_text(values) -> str:
    vals = sorted(pd.unique(values), key=lambda v: (str(type(v)), v))
    shown = ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in vals[:SHOWN_VALUES])
    more = f", ... ({len(vals)} values)" if len(vals) > SHOWN_VALUES else ""
    return shown + more


def _parse_where(df: pd.DataFrame, items: list[str]) -> dict:
    conds: dict[str, bool | float | str] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UsageError(f"--where {item!r}: expected COLUMN=VALUE, e.g. method=proposed")
        if key not in df.columns:
            import difflib

            close = difflib.get_close_matches(key, list(df.columns), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise UsageError(f"--where {item!r}: no column '{key}'{hint}; columns: "
                             f"{', '.join(df.columns)}")
        col = df[key]
        if col.dtype == bool:
            if text.lower() not in ("true", "false"):
                raise UsageError(f"--where {item!r}: {key} is true or false")
            conds[key] = text.lower() == "true"
        elif pd.api.types.is_numeric_dtype(col):
            try:
                conds[key] = float(text)
            except ValueError:
                raise UsageError(f"--where {item!r}: {key} is a number; it takes "
                                 f"{_values_text(col)}") from None
        else:
            conds[key] = text
    return conds


def _match(col: pd.Series, want) -> np.ndarray:
    if isinstance(want, bool):
        return (col.to_numpy() == want)
    if isinstance(want, float):
        return np.isclose(col.to_numpy(np.float64), want, rtol=WHERE_RTOL, atol=0.0)
    return (col.astype(str) == want).to_numpy()


def select_row(df: pd.DataFrame, row: int | None, where: list[str] | None) -> int:
    """The index of the one row of ``df`` named by ``--row`` or ``--where``; a
    :class:`UsageError` says how many rows matched and which values they take otherwise."""
    if row is not None:
        if row >= len(df):
            raise UsageError(f"--row {row}: results.parquet holds rows 0..{len(df) - 1}")
        return row
    conds = _parse_where(df, where or [])
    hit = np.ones(len(df), bool)
    for key, want in conds.items():
        alone = _match(df[key], want)
        if not alone.any():
            shown = f"{want:g}" if isinstance(want, float) else str(want)
            raise UsageError(f"--where {key}={shown}: no row holds it; {key} takes "
                             f"{_values_text(df[key])}")
        hit &= alone
    n = int(hit.sum())
    shown = " ".join(where or [])
    if n == 1:
        return int(np.flatnonzero(hit)[0])
    if n == 0:
        raise UsageError(f"--where {shown}: no row holds these values together")
    identity = [c for c in df.columns if c not in (*LABELS, *FLOATS, "backend", "onset_applied")]
    varying = [f"{c} takes {_values_text(df.loc[hit, c])}" for c in identity
               if df.loc[hit, c].nunique(dropna=False) > 1]
    raise UsageError(f"--where {shown}: {n} rows match, must be exactly one; among them "
                     + "; ".join(varying) + " (add --where terms for these columns)")


def scalar(v):
    """A NumPy / pandas value as a JSON-ready Python value (NaN -> None)."""
    if isinstance(v, (np.generic,)):
        v = v.item()
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


def _same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        a, b = float(np.nan if a is None else a), float(np.nan if b is None else b)
        return (math.isnan(a) and math.isnan(b)) or a == b
    return a == b


def replay_row(cfg, manifest: dict, stored: pd.Series, record: bool = False,
               cache: dict | None = None) -> dict:
    """Re-run the stored row ``stored`` of the sweep ``cfg`` (its ``manifest``); returns
    {"outcome": {column: value}, "engine": ..., "platform": ..., "onset_applied": ...,
    "frame": the trace DataFrame if ``record``, and "qpos": (ticks, nq) the physics state of
    each tick where the backend records one (MJX)}. Run after JAX's dtype is set for the sweep
    (x64). ``cache``: a dict kept by the caller across calls on the same sweep, holding the
    outcome columns of each chunk run (a later row of the same chunk reads them)."""

    import jax
    import jax.numpy as jnp

    method = str(stored["method"])
    ref = (manifest.get("cycles", {}).get(method) if "onset_phase" in cfg.axes
           else {"cycle_start": 0.0, "period": 0.0})
    if ref is None:
        raise UsageError(f"manifest.json holds no cycle reference for method {method}")
    try:
        table = resolve_onsets(scenario_grid(cfg), ref["cycle_start"], ref["period"],
                               cfg.sweep.horizon)
    except ValueError as err:
        raise UsageError(f"method {method}: {err}") from None
    hit = np.flatnonzero((table["scenario"] == stored["scenario"]).to_numpy()
                         & (table["replica"] == stored["replica"]).to_numpy())
    if len(hit) != 1:
        raise UsageError(f"scenario {stored['scenario']} replica {stored['replica']} is not in "
                         "the grid of the stored config (results from another version?)")
    pos = int(hit[0])
    for col in swept_columns(cfg):  # the rebuilt scenario is the stored one
        if col in table and col != "method" and not _same(scalar(table[col].iloc[pos]),
                                                          scalar(stored[col])):
            raise UsageError(f"the rebuilt scenario's {col} = {table[col].iloc[pos]!r} differs "
                             f"from the stored {stored[col]!r} (results from another version?)")
    dtype = jnp.float64 if cfg.sweep.x64 else jnp.float32
    n_steps = int(round(cfg.sweep.horizon / float(cfg.base_params().dt)))
    device = jax.local_devices()[0]
    swept_engine = (manifest.get("timing", {}).get(method, {}).get("engine")
                    or manifest.get("engine", "xla"))
    engine = "xla"
    if swept_engine == "triton":
        try:
            engine = program.resolve_engine(cfg.model_copy(update={"sweep": cfg.sweep.model_copy(
                update={"engine": "triton"})}), (device,))
        except Exception:  # noqa: BLE001 - no CUDA GPU here: xla, and floats may differ
            engine = "xla"
    # The rows the sweep ran this row with: XLA compiles a chunk for its width and its device
    # mesh, and a float metric is bit-identical only when the same program runs the same rows
    # again (a batch of one gives the same labels; fallen rows' peak_icp_out then differed by
    # a few ulp). So replay the row's whole chunk (of the runner's fixed chunk grid, padded as
    # the runner pads it) on as many devices as the sweep used; where fewer exist, the row's
    # per-device shard on one device; on another platform or engine, the row alone.
    chunk = int(manifest.get("chunk_size") or 1)
    n_dev = max(len(manifest.get("devices") or [None]), 1)
    local = jax.local_devices()
    same_place = engine == swept_engine and device.platform == manifest.get("platform")
    start = pos - pos % chunk
    rows = table.iloc[start:min(start + chunk, len(table))]
    pad = chunk - len(rows)
    rows = pd.concat([rows, rows.iloc[[-1] * pad]]) if pad else rows
    if same_place and len(local) >= n_dev and chunk <= REPLAY_MAX_ROWS:
        devices, at = tuple(local[:n_dev]), pos - start
    elif same_place and chunk // n_dev <= REPLAY_MAX_ROWS:
        shard = max(chunk // n_dev, 1)
        first = (pos - start) // shard * shard
        rows, at, chunk, devices = rows.iloc[first:first + shard], pos - start - first, shard, (device,)
    else:
        rows, at, chunk, devices = table.iloc[[pos]], 0, 1, (device,)
    plan = program.DevicePlan(devices, chunk, engine=engine)
    params, in_axes = program.batched_params(cfg, program.swept_leaf_columns(rows, cfg), dtype)
    # the rows run are a function of the row's chunk: a caller replaying many rows of one
    # sweep (lipmjax explore) keeps each chunk's outcome in ``cache`` and runs it once
    key = (method, int(rows.index[0]), len(rows), chunk, tuple(str(d) for d in devices), engine)
    if cache is not None and key in cache:
        cols = cache[key]
    else:
        # the sweep's own compilation path (the exported program it stored, if the cache is on)
        fn, shardings, _ = program.compile_chunk_fn(cfg, method, n_steps, in_axes, plan, params,
                                                   {})
        args: tuple = (jax.device_put(params, shardings),)
        if backends.get(cfg.sweep.backend).one_program:  # MJX: the method's index an argument
            args += (np.int32(list(cfg.sweep.methods).index(method)),)
        out, impulse = jax.device_get(fn(*args))
        cols = outcome_columns(out, impulse)
        if cache is not None:
            cache[key] = cols
    result = {"outcome": {k: scalar(np.asarray(v)[at]) for k, v in cols.items()},
              "engine": engine, "swept_engine": swept_engine, "platform": device.platform,
              "onset_applied": float(table["onset_applied"].iloc[pos]), "n_steps": n_steps,
              "batch": chunk, "devices": len(devices)}
    if record:

        one = program.one_row(params, in_axes, at)
        rollout = program.backend_rollout(cfg.sweep.backend)
        # the sweep's own robot: its switches (sweep.limits, sweep.push_estimate) as its chunks
        _, rec_out, trace = jax.jit(rollout, static_argnums=(1, 2, 3))(
            one, Method[method.upper()], n_steps, *program.rollout_extra(cfg, record=True))
        result["frame"] = trace_frame(trace)
        result["recorded_fell"] = bool(np.asarray(rec_out.fell))
        if hasattr(trace, "qpos"):  # the rigid body's physics state of each tick (MjxTrace)
            result["qpos"] = np.asarray(trace.qpos)
    return result


def compare(stored: pd.Series, replayed: dict) -> dict:
    """{column: (stored, replayed)} for every outcome column that differs."""
    diff = {}
    for col, value in replayed.items():
        if col in stored.index and not _same(scalar(stored[col]), value):
            diff[col] = (scalar(stored[col]), value)
    return diff

