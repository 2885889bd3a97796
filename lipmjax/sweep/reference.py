"""What every run of a sweep config shares: each method's unpushed stepping cycle (stored by
config hash, :data:`CYCLES`), the onset each push phase resolves to, the capturability limits
by onset, and the in-place acceptance of each parameter setting."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np
import pandas as pd

from lipmjax.backends import acceptance
from lipmjax.backends.point_mass import rollout
from lipmjax.core import capture
from lipmjax.core.params import as_arrays
from lipmjax.core.push import SNAP_TICKS
from lipmjax.methods import Method
from lipmjax.runtime import export_cache
from lipmjax.scenarios import axes as axes_table
from lipmjax.scenarios.config import ConfigError, SweepConfig
from lipmjax.scenarios.grid import resolve_onsets
from lipmjax.sweep.chunks import LazyGrid
from lipmjax.sweep.program import batched_params, param_leaves

_CYCLE_ROLLOUT: dict = {}  # compiled unpushed-cycle rollouts, per (method, ticks, dtype, device, tree)


def unpushed_cycle(cfg: SweepConfig, method_name: str, dtype) -> dict:
    """The unpushed rollout of a method with the sweep's base parameters, as NumPy arrays per
    tick (start of the tick): ``t``, lateral COM offset from d_y ``com_y``, ICP ``icp_y``,
    pivot and swing sole ``pivot_y`` / ``swing_y`` (labelled by the tick's pivot, as the push
    direction rule sees them). Long enough for ``settle`` + 6 s and the whole horizon."""
    import jax

    params = as_arrays(cfg.base_params(), dtype)
    dt = float(params.dt)
    n = int(round(max(cfg.sweep.settle + 6.0, cfg.sweep.horizon) / dt))
    device = jax.devices()[0]
    key = (method_name, n, str(np.dtype(dtype)), device)
    stored = _cycle_file(params, key)
    # the compiled rollout also depends on the params' tree (a registered method adds a section)
    compiled_key = (*key, str(jax.tree_util.tree_structure(params)))
    if stored is not None:
        with contextlib.suppress(Exception):  # a missing or unreadable file is a miss
            with np.load(stored) as f:
                cycle = {k: f[k] for k in f.files}
            cycle["dt"] = float(cycle["dt"])
            return cycle
    if compiled_key not in _CYCLE_ROLLOUT:  # once per process (and stored: export_cache)
        method = Method[method_name.upper()]
        fn = jax.jit(lambda p: rollout(p, method, n, True))
        _CYCLE_ROLLOUT[compiled_key] = export_cache.compile(fn, (params,), name="cycle",
                                                            static=key[:3], devices=(device,))
    _, _, trace = _CYCLE_ROLLOUT[compiled_key](params)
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

    k = np.asarray(onset, np.float64) / dt
    nearest = np.floor(k + 0.5)
    return np.floor(np.where(np.abs(k - nearest) < SNAP_TICKS, nearest, k)).astype(np.int64)


def capture_by_onset(cfg: SweepConfig, cycle: dict, onsets: np.ndarray) -> dict:
    """The capturability limits of each onset [s] of a toward-swing push, from the pre-push ICP
    of the unpushed ``cycle`` (:func:`lipmjax.core.capture.onset_offsets`,
    :func:`lipmjax.core.capture.impulse_bounds`): JSON-ready lists, one entry per onset."""

    k = np.clip(onset_tick(onsets, cycle["dt"]), 0, len(cycle["t"]) - 1)
    offset = capture.onset_offsets(cycle["icp_y"][k], cycle["pivot_y"][k], cycle["swing_y"][k])
    b = capture.impulse_bounds(cfg.base_params(), offset)
    return {key: (v.tolist() if isinstance(v, np.ndarray) else v) for key, v in b.items()} | {
        "onset": np.asarray(onsets, np.float64).tolist()}


def is_lateral(cfg: SweepConfig) -> bool:
    """Whether any push of the sweep is toward the swing foot."""
    return "direction" not in cfg.axes or "toward_swing" in map(str, cfg.axis_values("direction"))


def method_reference(cfg: SweepConfig, method: str, dtype) -> tuple[dict, dict | None]:
    """(cycle reference {cycle_start, period}, unpushed cycle or None) of a method: what its
    onsets and capture bounds need (the unpushed rollout runs only if they need it)."""
    cycle = (unpushed_cycle(cfg, method, dtype)
             if is_lateral(cfg) or "onset_phase" in cfg.axes else None)
    if "onset_phase" in cfg.axes:
        return cycle_reference(cfg, method, dtype, cycle), cycle
    return {"cycle_start": 0.0, "period": 0.0}, cycle


def resolve_rows(rows: pd.DataFrame, ref: dict, cfg: SweepConfig, method: str) -> pd.DataFrame:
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


def acceptance_table(cfg: SweepConfig, dtype) -> pd.DataFrame:
    """The in-place acceptance (:mod:`lipmjax.backends.acceptance`) of every parameter setting of the
    sweep (each distinct combination of its parameter axes and sensitivity gains), per
    method: one row per (method, setting)."""
    import jax

    keys = (["varied"] if cfg.sensitivity.gains else []) + cfg.param_axes()
    settings = reduced_grid(cfg)[keys].drop_duplicates().reset_index(drop=True)
    params, in_axes = batched_params(cfg, param_leaves(cfg, settings), dtype)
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


def capture_table(cfg: SweepConfig, cycle: dict | None, ref: dict) -> dict:
    """:func:`capture_by_onset` at the grid's nominal onsets (no jitter), keyed by the onset
    axis' values (``onset_phase`` or ``onset``)."""
    assert cycle is not None  # (a lateral sweep runs its unpushed cycle: method_reference)
    key = axes_table.axis_for(axes_table.TIMING, cfg.axes)
    values = np.unique(np.asarray(cfg.axis_values(key), np.float64))
    axis = axes_table.AXES[key]
    onsets = (axis.leaves(axes_table.LeafContext(cfg.base_params(), ref["cycle_start"],
                                                 ref["period"]), values)["push.onset"]
              if axis.per_method else values)
    return {"axis": key, key: values.tolist(), **capture_by_onset(cfg, cycle, onsets)}

