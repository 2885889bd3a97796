"""The scenario grid by row range, without building it whole.

:func:`lipmjax.scenarios.grid.scenario_grid` builds every row of a sweep at once: about 100 B per
row on the host, 10 GB for 10^8 rows. :class:`LazyGrid` gives the same rows (same columns,
dtypes and values, the replica jitter included) for any range ``[start, stop)`` in O(stop -
start) memory: row r is scenario ``r // replicas`` (its axis values by ``np.unravel_index`` of
the axes' product, in ``itertools.product`` order) and replica ``r % replicas``. The jitter is
the same seeded NumPy stream as the whole grid's (three blocks of ``n`` normals, one per jittered
value); a range is read by advancing that stream (:class:`_NormalStream`), cheapest in row order.
Pure NumPy / pandas: no JAX.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from lipmjax.core.params import encode, field_meta, iter_leaves
from lipmjax.core.push import PUSH_FIT_TOL
from lipmjax.scenarios import axes as axes_table
from lipmjax.scenarios.config import Range, SweepConfig
from lipmjax.scenarios.grid import push_columns
from lipmjax.scenarios.jitter import (  # noqa: F401 - re-exported (the device's grid decode)
    JITTER_STREAMS,
    jitter_dtype,
    jitter_keys,
    jitter_values,
    standard_normal,
)


class LazyGrid:
    """The rows of :func:`~lipmjax.scenarios.grid.scenario_grid` by range (:meth:`rows`), and the
    grid's size (:attr:`n_rows`, :attr:`n_scenarios`) without building it."""

    def __init__(self, cfg: SweepConfig):
        self.cfg = cfg
        self.names = list(cfg.axes)
        # each axis' values as the whole grid's DataFrame(rows) constructor infers them (a
        # {start, stop, num} range: float64, built without a Python loop over its values)
        self.columns = [pd.Series(spec.array(), name=n) if isinstance(spec, Range) else
                        pd.DataFrame([(v,) for v in spec], columns=[n])[n]
                        for n, spec in cfg.axes.items()]
        self.shape = tuple(len(c) for c in self.columns)
        self.n_product = math.prod(self.shape)
        self.settings = cfg.settings() if cfg.sensitivity.gains else None
        self.n_scenarios = self.n_product * (len(self.settings) if self.settings else 1)
        self.replicas = cfg.sweep.replicas
        self.n_rows = self.n_scenarios * self.replicas
        jit = cfg.jitter
        # (stream, standard deviation) of each jittered value, None where it is not jittered;
        # replica 0 is nominal, and with one replica no row is jittered
        sds = (jit.com_pos, jit.com_pos, jit.onset) if self.replicas > 1 else (0.0, 0.0, 0.0)
        self.jitter = [(i, float(sd)) if sd else None for i, sd in enumerate(sds)]

    def scenarios(self, start: int, stop: int) -> pd.DataFrame:
        """The scenarios ``start .. stop - 1`` (replica 0, no jitter columns): the axes, the
        sensitivity columns, ``direction``, ``magnitude`` and ``impulse``, ``scenario``."""
        s = np.arange(start, stop, dtype=np.int64)
        inner = s % self.n_product
        idx = np.unravel_index(inner, self.shape) if self.names else ()
        # a gather of each axis' values (its array's own take: strings stay Arrow strings)
        df = pd.DataFrame({n: col.array.take(i) for n, col, i in zip(self.names, self.columns, idx)})
        if self.settings:

            base = dict(iter_leaves(self.cfg.base_params()))
            which = s // self.n_product
            varied = np.array([v for v, _ in self.settings], dtype=object)
            df["varied"] = varied[which]
            for name in self.cfg.sensitivity.gains:
                vals = np.array([float(change.get(name, base[name])) for _, change in self.settings])
                df[name] = vals[which]
        push_columns(df, self.cfg.base_params())
        df.insert(0, "scenario", s)
        return df

    def rows(self, start: int, stop: int) -> pd.DataFrame:
        """Rows ``start .. stop - 1`` of the grid, equal to ``scenario_grid(cfg).iloc[start:stop]``
        (with a fresh RangeIndex from ``start``)."""
        reps = self.replicas
        r = np.arange(start, stop, dtype=np.int64)
        s0, s1 = start // reps, (stop - 1) // reps + 1 if stop > start else start // reps
        df = self.scenarios(s0, s1)
        df = df.iloc[r // reps - s0].reset_index(drop=True)
        df["replica"] = r % reps
        jit = df["replica"].to_numpy() > 0
        for name, spec in zip(JITTER_STREAMS, self.jitter):
            df[name] = (np.where(jit, jitter_values(self.cfg, *spec, r), 0.0) if spec is not None
                        else np.zeros(len(df)))
        df.index = pd.RangeIndex(start, stop)
        return df


# [-] relative tolerance of the device's push-end check (onset + duration <= horizon, in the
# sweep's dtype): a few ulp of float32 rounding of the sum, so that a nominal push ending
# exactly at the horizon (checked exactly in float64 on the host) is not refused
END_RTOL = 4 * float(np.finfo(np.float32).eps)


@dataclass(frozen=True)
class GridTables:
    """A method's grid as small value tables, from which any row's swept leaves decode.

    A row ``r`` is scenario ``s = r // replicas`` and replica ``r % replicas``; ``s`` is a
    mixed-radix number of digits ``radices`` (the sensitivity setting first where the sweep has
    gains, then the axes in order, ``itertools.product`` order). Each swept leaf is a table over
    the digits it depends on (``leaves[name] = (table, digits)``: the table's flat index is the
    digits in that order, C-order), computed on the host in float64 exactly as the rows'
    columns are (``impulse / duration``, ``cycle_start + onset_phase * period``), so a gather
    gives the same value as the row table. ``jitter``: (stream, standard deviation) of the
    COM x / y and onset jitter, or None.

    Attributes:
        radices: (digits,) sizes of the scenario index's digits.
        replicas: rows per scenario.
        leaves: dotted leaf name -> (table (values, ...), digit positions).
        jitter: per value of :data:`JITTER_STREAMS`, (stream, sd [m | s]) or None.
        seed: ``sweep.seed``.
        horizon: [s] ``sweep.horizon``.
    """

    radices: tuple
    replicas: int
    leaves: dict
    jitter: tuple
    seed: int
    horizon: float

    @property
    def strides(self) -> tuple:
        out, acc = [], 1
        for n in reversed(self.radices):
            out.append(acc)
            acc *= n
        return tuple(reversed(out))


def grid_tables(grid: LazyGrid, cycle_start: float, period: float) -> GridTables:
    """The :class:`GridTables` of ``grid`` for a method with this cycle reference. Raises
    ValueError where a nominal push ends after the horizon (as
    :func:`~lipmjax.scenarios.grid.resolve_onsets`)."""

    cfg = grid.cfg
    first = 1 if grid.settings else 0
    pos = {n: first + i for i, n in enumerate(grid.names)}

    def values(name, kind="real"):
        col = grid.columns[grid.names.index(name)].to_numpy()
        if kind == "choice":
            return np.asarray(encode(name, col))
        if kind == "flag":
            return col.astype(bool)
        return col.astype(np.float64)

    # the push leaves from the push axes' rows (lipmjax.scenarios.axes), role by role: each
    # leaf a table over the grid positions of the axes it depends on (impulse: impulse and
    # duration, their outer product), the absent roles' defaults a table of one value
    ctx = axes_table.LeafContext(cfg.base_params(), cycle_start, period)
    leaves: dict[str, tuple[np.ndarray, tuple[int, ...]]] = {}
    for role in (axes_table.DURATION, axes_table.STRENGTH, axes_table.TIMING,
                 axes_table.DIRECTION):
        given = [n for n in axes_table.of_role(role) if n in grid.names]
        if not given:
            absent = next((a.absent for a in axes_table.AXES.values()
                           if a.role == role and a.absent is not None), {})
            leaves |= {leaf: (np.array([v]), ()) for leaf, v in absent.items()}
            continue
        axis = axes_table.AXES[given[0]]
        used = (axis.name, *axis.uses)
        cols = [grid.columns[grid.names.index(n)].to_numpy() for n in used]
        cols = [c if axes_table.AXES[n].role == axes_table.DIRECTION else c.astype(np.float64)
                for n, c in zip(used, cols)]
        mesh = np.meshgrid(*cols, indexing="ij") if len(cols) > 1 else cols
        for leaf, table in axis.leaves(ctx, *(m.ravel() for m in mesh)).items():
            leaves[leaf] = (np.asarray(table), tuple(pos[n] for n in used))
    onset, duration = leaves["push.onset"][0], leaves["push.duration"][0]
    end = onset[:, None] + duration[None, :]
    if (end > cfg.sweep.horizon + PUSH_FIT_TOL).any():
        raise ValueError(f"a push ends after sweep.horizon = {cfg.sweep.horizon:g} s: onset "
                         f"{onset.max():g} s + duration {duration.max():g} s; raise "
                         "sweep.horizon (or drop late onsets / long durations)")
    leaves["initial.com_pos"] = (np.asarray(cfg.base_params().initial.com_pos,
                                            np.float64)[None, :], ())
    settings = grid.settings or []
    if settings:
        base = dict(iter_leaves(cfg.base_params()))
    for name in cfg.param_axes():
        kind = field_meta(name)["kind"]
        if name in grid.names:
            leaves[name] = (values(name, kind), (pos[name],))
        else:  # a sensitivity gain: its value in each setting
            leaves[name] = (np.array([float(change.get(name, base[name]))
                                      for _, change in settings]), (0,))
    radices = ((len(grid.settings),) if grid.settings else ()) + tuple(grid.shape)
    return GridTables(radices, grid.replicas, leaves, tuple(grid.jitter), cfg.sweep.seed,
                      cfg.sweep.horizon)


def cast_tables(tables: GridTables, dtype, xp=np) -> dict:
    """Each leaf's table in the dtype the rollout receives it in (reals in ``dtype``, flags
    bool, choices int32: :func:`lipmjax.core.params.as_arrays`), as ``xp`` arrays."""

    out = {}
    for name, (table, _) in tables.leaves.items():
        kind = field_meta(name).get("kind", "real")
        out[name] = xp.asarray(table, {"real": dtype, "flag": bool, "choice": np.int32}[kind])
    return out


def decode_rows(tables: GridTables, cast: dict, r, xp=np, dtype=np.float32):
    """The swept leaves of global rows ``r`` (int32 for JAX; any int for NumPy) and the count
    of rows whose jittered push leaves [0, horizon): pure, for NumPy or JAX (``xp``), the
    device's grid. ``cast``: :func:`cast_tables` in the same ``xp`` and ``dtype``. The same
    bits as the row table's leaves (:func:`~lipmjax.sweep.program.swept_leaf_columns`)."""
    reps = tables.replicas
    s = r // reps
    digits = {}

    def digit(p):
        if p not in digits:
            d = s // tables.strides[p]
            digits[p] = d % tables.radices[p] if p else d
        return digits[p]

    leaves = {}
    for name, (_, dims) in tables.leaves.items():
        idx = 0
        for p in dims:
            idx = idx * tables.radices[p] + digit(p)
        table = cast[name]
        leaves[name] = (table[idx] if dims else
                        xp.broadcast_to(table[0], r.shape + table.shape[1:]))
    jittered = (r % reps) > 0
    rows = r.astype(xp.uint32)
    jit: list = []
    for spec in tables.jitter:
        if spec is None:
            jit.append(None)
            continue
        stream, sd = spec
        z = standard_normal(jitter_keys(tables.seed, stream), rows, xp, dtype)
        jit.append(xp.where(jittered, z * dtype(sd), dtype(0.0)))
    if jit[2] is not None:
        leaves["push.onset"] = leaves["push.onset"] + jit[2]
    if jit[0] is not None or jit[1] is not None:
        zero = xp.zeros(r.shape, dtype)
        dx = jit[0] if jit[0] is not None else zero
        dy = jit[1] if jit[1] is not None else zero
        leaves["initial.com_pos"] = leaves["initial.com_pos"] + xp.stack([dx, dy], axis=-1)
    onset, horizon = leaves["push.onset"], dtype(tables.horizon)
    end = onset + leaves["push.duration"]
    bad = (onset < 0) | (onset >= horizon) | (end > horizon + horizon * dtype(END_RTOL))
    return leaves, bad.sum()


def chunk_leaves(grid: LazyGrid, start: int, stop: int, cycle_start: float,
                 period: float) -> dict[str, np.ndarray]:
    """The swept parameter leaves of rows ``start .. stop - 1`` on the host (NumPy, in the
    sweep's dtype: what ``batched_params`` gives the rollout of
    ``swept_leaf_columns(resolve_onsets(grid.rows(start, stop), ...))``, equal to the last
    bit), by :func:`decode_rows` from the row indices: no DataFrame, nothing per row in
    Python. Raises ValueError where a jittered push leaves [0, horizon)."""
    dt = jitter_dtype(grid.cfg)
    tables = grid_tables(grid, cycle_start, period)
    leaves, bad = decode_rows(tables, cast_tables(tables, dt), np.arange(start, stop),
                              np, dt)
    if bad:
        raise ValueError("jittered onsets leave [0, horizon): reduce jitter.onset")
    return leaves
