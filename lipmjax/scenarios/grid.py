"""The scenario grid of a sweep: the product of its axes, times replicas, as a DataFrame.

One row per (scenario, replica) for each method, with the swept values as columns
(``magnitude``, ``duration``, ``onset``, ``direction``, ``impulse``, ``replica`` and any
swept parameter by its dotted name) and the replica jitter from ``sweep.seed`` (counter-based:
:func:`lipmjax.scenarios.jitter.standard_normal`, the same draw the device's grid makes).
"""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd

from lipmjax.core.params import iter_leaves
from lipmjax.core.push import PUSH_FIT_TOL
from lipmjax.scenarios import axes as axes_table
from lipmjax.scenarios.config import SweepConfig
from lipmjax.scenarios.jitter import JITTER_STREAMS, jitter_values


def scenario_grid(cfg: SweepConfig) -> pd.DataFrame:
    """The method-independent grid (onsets as given; phases resolved later per method).

    With ``[sensitivity]`` the axes' product repeats for every setting of
    :meth:`SweepConfig.settings`, with the column ``varied`` and one column per gain."""
    names = list(cfg.axes)
    values = [cfg.axis_values(n) for n in names]
    rows = list(itertools.product(*values))
    df = pd.DataFrame(rows, columns=names)
    if cfg.sensitivity.gains:

        base = dict(iter_leaves(cfg.base_params()))
        parts = []
        for varied, change in cfg.settings():
            part = df.copy()
            part["varied"] = varied
            for name in cfg.sensitivity.gains:
                part[name] = float(change.get(name, base[name]))
            parts.append(part)
        df = pd.concat(parts, ignore_index=True)
    push_columns(df, cfg.base_params())
    df.insert(0, "scenario", np.arange(len(df), dtype=np.int64))
    reps = cfg.sweep.replicas
    df = df.loc[df.index.repeat(reps)].reset_index(drop=True)
    df["replica"] = np.tile(np.arange(reps, dtype=np.int64), len(df) // reps)
    # replica 0 is the nominal scenario; the others carry the seeded, counter-based jitter
    # (lipmjax.scenarios.jitter.standard_normal: a pure function of seed, value and row)

    jit = df["replica"].to_numpy() > 0
    row_index = np.arange(len(df), dtype=np.int64)
    sds = (cfg.jitter.com_pos, cfg.jitter.com_pos, cfg.jitter.onset)
    for stream, (name, sd) in enumerate(zip(JITTER_STREAMS, sds)):
        df[name] = (np.where(jit, jitter_values(cfg, stream, sd, row_index), 0.0) if sd and reps > 1
                    else np.zeros(len(df)))
    return df


def resolve_onsets(df: pd.DataFrame, cycle_start: float, period: float, horizon: float) -> pd.DataFrame:
    """Absolute onsets [s]: ``onset`` as given, or cycle_start + phase * period; plus jitter.

    Raises ValueError if any jittered onset leaves [0, horizon), or any push (onset with its
    jitter + duration) ends after the horizon: only part of it would be applied, and the row
    would count the whole impulse as recovered (the config checks nominal absolute onsets
    before any work; phases and jitter are known only here).
    """

    df = df.copy()
    # a timing axis resolved per method (onset_phase): its row gives the absolute onset
    for name in [n for n in axes_table.of_role(axes_table.TIMING)
                 if n in df and axes_table.AXES[n].per_method][:1]:
        axis = axes_table.AXES[name]
        df["onset"] = axis.leaves(axes_table.LeafContext(None, cycle_start, period), df[name],
                                  *(df[u] for u in axis.uses))["push.onset"]
    onset = df["onset"].to_numpy() + df["jitter_onset"].to_numpy()
    if (onset < 0).any() or (onset >= horizon).any():
        raise ValueError("jittered onsets leave [0, horizon): reduce jitter.onset")
    end = onset + df["duration"].to_numpy(np.float64)
    if (end > horizon + PUSH_FIT_TOL).any():
        i = int(np.argmax(end))
        row = df.iloc[i]
        given = (f"onset_phase {row['onset_phase']:g} -> onset {row['onset']:g} s (cycle_start "
                 f"{cycle_start:g} s, period {period:g} s)" if "onset_phase" in df
                 else f"onset {row['onset']:g} s")
        jit = f" + jitter {row['jitter_onset']:+.3g} s" if row["jitter_onset"] else ""
        raise ValueError(f"a push ends after sweep.horizon = {horizon:g} s: {given}{jit} + "
                         f"duration {row['duration']:g} s = {end[i]:g} s; raise sweep.horizon "
                         "(or drop late onsets / long durations)")
    df["onset_applied"] = onset
    return df


def swept_columns(cfg: SweepConfig) -> list[str]:
    """Columns of the result table that identify a scenario: the built-in push columns (every
    table has them), any other registered push axis the sweep has (its row in
    :mod:`lipmjax.scenarios.axes`), then the sensitivity and parameter columns."""
    extra = (["varied"] if cfg.sensitivity.gains else []) + cfg.param_axes()
    phase = ["onset_phase"] if "onset_phase" in cfg.axes else []
    plugged = [n for n in cfg.axes if n in axes_table.AXES and n not in axes_table.PUSH_AXES]
    return ["method", "scenario", "replica", "magnitude", "duration", "onset", *phase,
            "direction", "impulse", *plugged, *extra]


def push_columns(df: pd.DataFrame, base) -> None:
    """Complete a grid's push columns in place: ``direction`` as text (``toward_swing`` where
    the grid has no direction axis), ``magnitude`` [N] from the strength axis's row (itself,
    or derived: impulse / duration, or a registered axis's rule, with the base parameters
    ``base``), and ``impulse`` [N s] = magnitude * duration where it is not the axis."""
    if "direction" not in df:
        df["direction"] = "toward_swing"
    df["direction"] = df["direction"].astype(str)
    strength = axes_table.AXES[axes_table.axis_for(axes_table.STRENGTH, df.columns)]
    if strength.name != "magnitude":
        leaves = strength.leaves(axes_table.LeafContext(base), df[strength.name],
                                 *(df[u] for u in strength.uses))
        df["magnitude"] = leaves["push.magnitude"]
    if "impulse" not in df:
        df["impulse"] = df["magnitude"] * df["duration"]
