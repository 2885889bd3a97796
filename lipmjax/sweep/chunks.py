"""The scenario grid by row range, without building it whole.

:func:`lipmjax.sweep.grid.scenario_grid` builds every row of a sweep at once: about 100 B per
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

import numpy as np
import pandas as pd

from lipmjax.sweep.config import Range, SweepConfig
from lipmjax.sweep.grid import push_columns

# normals drawn per call while advancing a jitter stream (memory of the skip, 8 MB)
_SKIP_BLOCK = 1 << 20


class _NormalStream:
    """``rng.normal(0, sd, n)`` of ``np.random.default_rng(seed)`` after ``offset`` earlier
    normals, read by range: :meth:`take` (a, b) returns the normals a..b-1 of the block.
    Reading forward continues the stream; reading backward restarts it."""

    def __init__(self, seed: int, offset: int, sd: float):
        self.seed, self.offset, self.sd = seed, offset, sd
        self.rng, self.pos = None, 0  # started on the first take (a dry run takes nothing)

    def _restart(self):
        self.rng = np.random.default_rng(self.seed)
        self.pos = -self.offset  # position relative to the block's first normal
        self._skip(0)

    def _skip(self, to: int):
        while self.pos < to:
            k = min(to - self.pos, _SKIP_BLOCK)
            self.rng.normal(0.0, self.sd, k)
            self.pos += k

    def take(self, a: int, b: int) -> np.ndarray:
        if self.rng is None or a < self.pos:
            self._restart()
        self._skip(a)
        self.pos = b
        return self.rng.normal(0.0, self.sd, b - a)


class LazyGrid:
    """The rows of :func:`~lipmjax.sweep.grid.scenario_grid` by range (:meth:`rows`), and the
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
        n, seed, jit = self.n_rows, cfg.sweep.seed, cfg.jitter
        self._jitter = None
        if self.replicas > 1:  # replica 0 is nominal; with one replica no row is jittered
            self._jitter = [_NormalStream(seed, 0, jit.com_pos) if jit.com_pos else None,
                            _NormalStream(seed, n, jit.com_pos) if jit.com_pos else None,
                            _NormalStream(seed, 2 * n, jit.onset) if jit.onset else None]

    def scenarios(self, start: int, stop: int) -> pd.DataFrame:
        """The scenarios ``start .. stop - 1`` (replica 0, no jitter columns): the axes, the
        sensitivity columns, ``direction``, ``magnitude`` and ``impulse``, ``scenario``."""
        s = np.arange(start, stop, dtype=np.int64)
        inner = s % self.n_product
        idx = np.unravel_index(inner, self.shape) if self.names else ()
        df = pd.DataFrame({n: col.to_numpy()[i] for n, col, i in zip(self.names, self.columns, idx)})
        if self.settings:
            from lipmjax.params import iter_leaves

            base = dict(iter_leaves(self.cfg.base_params()))
            which = s // self.n_product
            varied = np.array([v for v, _ in self.settings], dtype=object)
            df["varied"] = varied[which]
            for name in self.cfg.sensitivity.gains:
                vals = np.array([float(change.get(name, base[name])) for _, change in self.settings])
                df[name] = vals[which]
        push_columns(df)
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
        for name, stream in zip(("jitter_com_x", "jitter_com_y", "jitter_onset"),
                                self._jitter or (None, None, None)):
            df[name] = (np.where(jit, stream.take(start, stop), 0.0) if stream is not None
                        else np.zeros(len(df)))
        df.index = pd.RangeIndex(start, stop)
        return df


def chunk_leaves(grid: LazyGrid, start: int, stop: int, cycle_start: float,
                 period: float) -> dict[str, np.ndarray]:
    """The swept parameter leaves of rows ``start .. stop - 1`` (what
    ``swept_leaf_columns(resolve_onsets(grid.rows(start, stop), ...))`` gives, equal to the
    last bit) straight from the row indices: per-axis value tables gathered by
    ``np.unravel_index``, no DataFrame, nothing per row in Python. Raises ValueError where a
    jittered onset leaves [0, horizon), as :func:`~lipmjax.sweep.grid.resolve_onsets`."""
    from lipmjax.params import encode, field_meta

    cfg, reps = grid.cfg, grid.replicas
    r = np.arange(start, stop, dtype=np.int64)
    s = r // reps
    idx = dict(zip(grid.names, np.unravel_index(s % grid.n_product, grid.shape)
                   if grid.names else ()))

    def axis(name, kind="real"):
        col = grid.columns[grid.names.index(name)].to_numpy()
        if kind == "choice":
            table = np.asarray(encode(name, col))
        elif kind == "flag":
            table = col.astype(bool)
        else:
            table = col.astype(np.float64)
        return table[idx[name]]

    duration = axis("duration")
    magnitude = (axis("impulse") / duration if "impulse" in grid.names else axis("magnitude"))
    onset = (cycle_start + axis("onset_phase") * period if "onset_phase" in grid.names
             else axis("onset"))
    jit = (r % reps) > 0
    jitter = [np.where(jit, st.take(start, stop), 0.0) if st is not None else np.zeros(len(r))
              for st in (grid._jitter or (None, None, None))]
    onset = onset + jitter[2]
    if (onset < 0).any() or (onset >= cfg.sweep.horizon).any():
        raise ValueError("jittered onsets leave [0, horizon): reduce jitter.onset")
    if "direction" in grid.names:
        col = grid.columns[grid.names.index("direction")].to_numpy().astype(str)
        toward_t = col == "toward_swing"
        deg_t = np.array([90.0 if t else float(v) for v, t in zip(col, toward_t)])
        toward, deg = toward_t[idx["direction"]], deg_t[idx["direction"]]
    else:
        toward, deg = np.ones(len(r), bool), np.full(len(r), 90.0)
    com0 = np.asarray(cfg.base_params().initial.com_pos, np.float64)
    leaves = {
        "push.magnitude": magnitude, "push.duration": duration, "push.onset": onset,
        "push.direction": deg, "push.toward_swing": toward,
        "initial.com_pos": com0 + np.stack(jitter[:2], axis=-1),
    }
    if grid.settings:
        from lipmjax.params import iter_leaves

        base = dict(iter_leaves(cfg.base_params()))
        which = s // grid.n_product
    for name in cfg.param_axes():
        kind = field_meta(name)["kind"]
        if name in grid.names:
            leaves[name] = axis(name, kind)
        else:  # a sensitivity gain: its value in each setting
            vals = np.array([float(change.get(name, base[name])) for _, change in grid.settings])
            leaves[name] = vals[which]
    return leaves
