"""What the tuner evaluates: push sets as batched parameters, the smooth objective of
:mod:`lipmjax.backends.margin` and its gradient in the gains, the hard no-fall fraction of many
candidates at once, and the constraints every candidate must meet (docs/tune.md).

Gains are a vector ``x`` (one entry per dotted name of ``names``); the functions here are pure
and un-jitted (the tuning run jits them once per shape).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from lipmjax.backends import acceptance, margin
from lipmjax.backends.point_mass import rollout
from lipmjax.core.params import Params, getattr_path, set_by_name
from lipmjax.methods import get
from lipmjax.scenarios.config import parse_config
from lipmjax.scenarios.grid import resolve_onsets, scenario_grid
from lipmjax.sweep.program import batched_params, swept_leaf_columns
from lipmjax.sweep.reference import cycle_reference


@dataclasses.dataclass(frozen=True)
class PushBatch:
    """A push set of one method as a batched parameter tree (host-side container).

    Attributes:
      params: Params with the push leaves (and the initial COM) batched on axis 0.
      in_axes: the matching in_axes tree (0 where batched, None elsewhere).
      table: one row per push (magnitude, duration, onset, onset_applied, impulse, ...).
      n_steps: ticks per rollout (static).
    """

    params: Any
    in_axes: Any
    table: pd.DataFrame
    n_steps: int

    def __len__(self) -> int:
        return len(self.table)

    def subset(self, rows: np.ndarray) -> PushBatch:
        """The pushes ``rows`` (host indexing of the batched leaves)."""
        leaves, treedef = jax.tree_util.tree_flatten(self.params)
        axes = treedef.flatten_up_to(self.in_axes)  # type: ignore[attr-defined]  # (not in jax's stubs)
        picked = [leaf[rows] if a == 0 else leaf for leaf, a in zip(leaves, axes)]
        return PushBatch(jax.tree_util.tree_unflatten(treedef, picked), self.in_axes,
                         self.table.iloc[rows].reset_index(drop=True), self.n_steps)


def push_batch(cfg, method: str, pushes: dict, dtype=jnp.float32) -> PushBatch:
    """The push set ``pushes`` (axes as in a ``[train]`` table) for ``method`` under the tuning
    config's base parameters, built by the sweep's own grid and onset machinery (onset phases
    on the method's unpushed cycle with its default gains)."""

    t = cfg.tune
    sweep = parse_config({
        "sweep": {"name": t.name, "methods": [method], "horizon": t.horizon, "output": "-",
                  "settle": t.settle},
        "axes": {**pushes, "direction": ["toward_swing"]},
        "params": {**cfg.params, "landing.target": t.landing}})
    grid = scenario_grid(sweep)
    ref = (cycle_reference(sweep, method, dtype) if "onset_phase" in pushes
           else {"cycle_start": 0.0, "period": 0.0})
    table = resolve_onsets(grid, ref["cycle_start"], ref["period"], t.horizon)
    params, in_axes = batched_params(sweep, swept_leaf_columns(table, sweep), dtype)
    return PushBatch(params, in_axes, table, int(round(t.horizon / float(params.dt))))


def with_gains(params: Params, names: tuple[str, ...], x) -> Params:
    """``params`` with the leaf of each dotted name set to the matching entry of ``x``."""
    for i, name in enumerate(names):
        params = set_by_name(params, name, x[i])
    return params


def margins(x, batch_params, in_axes, names, method, n_steps, checkpoint=True) -> margin.Margin:
    """The :class:`~lipmjax.backends.margin.Margin` of every push of a batch under gains ``x``."""
    p = with_gains(batch_params, names, x.astype(batch_params.dt.dtype))
    return jax.vmap(lambda q: margin.rollout_margin(q, method, n_steps, checkpoint=checkpoint),
                    in_axes=(in_axes,))(p)


def mean_margin(x, batch_params, in_axes, names, method, n_steps):
    """The mean smooth margin [m] over the batch (what ``jax.grad`` of docs/tune.md takes)."""
    return jnp.mean(margins(x, batch_params, in_axes, names, method, n_steps).margin)


def smooth_objective(x, batch_params, in_axes, names, method, n_steps):
    """(smooth no-fall fraction, (hard no-fall fraction, mean margin)) over the batch: the
    objective of the gradient optimiser, with the hard labels of the same rollouts as aux."""
    m = margins(x, batch_params, in_axes, names, method, n_steps)
    return jnp.mean(margin.soft_no_fall(m.margin)), (jnp.mean(~m.fell), jnp.mean(m.margin))


def hard_scores(xs, batch_params, in_axes, names, method, n_steps):
    """The hard no-fall fraction of each candidate (rows of ``xs``, (K, d)) over the batch."""

    def one(x):
        p = with_gains(batch_params, names, x.astype(batch_params.dt.dtype))
        fell = jax.vmap(lambda q: rollout(q, method, n_steps)[1].fell, in_axes=(in_axes,))(p)
        return jnp.mean(~fell)

    return jax.vmap(one)(xs)


def in_place(xs, base: Params, names, method, n_steps, settle) -> acceptance.Acceptance:
    """The in-place acceptance (docs/tuning.md) of each candidate of ``xs`` (K, d)."""
    return jax.vmap(lambda x: acceptance.in_place(
        with_gains(base, names, x.astype(jnp.asarray(base.dt).dtype)), get(method), n_steps, settle))(xs)


def stability_violation(x, names, base: Params, method: str) -> str:
    """Why the gains ``x`` break a discrete stability limit of the method's loops
    (``SteppingMethod.stability_limits``, e.g. :func:`lipmjax.methods.proposed.stability_limits`),
    or "" (host side). A method without limits (the previous method's PD loop, integrated by
    backward Euler, has none) never breaks one."""
    limits_of = get(method).stability_limits
    if limits_of is None:
        return ""
    params = with_gains(base, names, [float(v) for v in x])
    for name, limit in limits_of(params).items():
        value = float(getattr_path(params, name))
        if not value < limit:
            return f"{name} = {value:.4g} >= stability limit {limit:.4g}"
    return ""


# [-] relative distance below a stability limit that the gradient optimiser's projection keeps
STABILITY_BACKOFF = 1e-3


def project_stable(x, names, base: Params, method: str) -> np.ndarray:
    """``x`` with every tuned gain that breaks its stability limit
    (``SteppingMethod.stability_limits``) moved just below it (``STABILITY_BACKOFF``),
    the other gains kept: the projection that lets a gradient step slide along the limit
    instead of stopping at it (host side; the limits depend on each other, hence the loop)."""
    x = np.array(x, np.float64)
    limits_of = get(method).stability_limits
    if limits_of is None:
        return x
    for _ in range(3):
        limits = limits_of(with_gains(base, names, [float(v) for v in x]))
        moved = False
        for i, name in enumerate(names):
            if name in limits and not x[i] < limits[name]:
                x[i], moved = limits[name] * (1.0 - STABILITY_BACKOFF), True
        if not moved:
            break
    return x


def acceptance_violation(acc: acceptance.Acceptance, i: int, h: float, r: float) -> str:
    """Why candidate ``i`` fails the in-place acceptance, or "" (host side)."""
    if bool(acc.fell[i]):
        return "falls in place"
    if int(acc.steps[i]) < acceptance.MIN_STEPS:
        return f"{int(acc.steps[i])} steps < {acceptance.MIN_STEPS} in place"
    amp = float(acc.zmp_amplitude[i]) / r
    if not abs(amp - 1.0) < acceptance.ZMP_AMPLITUDE_TOL:
        return f"ZMP amplitude {amp:.3f} r"
    peak = float(acc.peak_height[i]) / h
    if not acceptance.PEAK_LOW <= peak <= acceptance.PEAK_HIGH:
        return f"peak foot height {peak:.3f} h"
    return ""
