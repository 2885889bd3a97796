"""The one host boundary (CONTRIBUTING.md, "Code conventions"): device arrays become tidy pandas DataFrames here.

Plotting takes these DataFrames and never imports JAX.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from lipmjax.core.outcome import Criterion
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.io.cells import COUNTS, SUMS


def trace_frame(trace) -> pd.DataFrame:
    """One row per control tick of a recorded rollout: a ``lipmjax.backends.point_mass.Trace``, or the
    ``base`` Trace of an MJX backend's ``MjxTrace`` (the columns both backends record)."""
    a = lambda x: np.asarray(x)  # noqa: E731
    trace = getattr(trace, "base", trace)
    cmd = trace.command
    fp = a(trace.foot_pos)
    cols = {"t": a(trace.t)}
    for name, v in [("com", trace.com_pos), ("com_v", trace.com_vel), ("icp", cmd.icp),
                    ("zmp_des", cmd.zmp_des), ("zmp", cmd.zmp)]:
        sep = "" if name.endswith("_v") else "_"
        cols[f"{name}{sep}x"], cols[f"{name}{sep}y"] = a(v.x), a(v.y)
    cols.update({
        "left_x": fp[:, 0, 0], "left_y": fp[:, 0, 1], "left_z": fp[:, 0, 2],
        "right_x": fp[:, 1, 0], "right_y": fp[:, 1, 1], "right_z": fp[:, 1, 2],
        "pivot": a(trace.pivot), "phi": a(cmd.phi), "theta": a(cmd.theta),
        "force_x": a(trace.force.x), "force_y": a(trace.force.y),
        "fell": a(trace.fell),
    })
    return pd.DataFrame(cols)


@pytree_dataclass
class TableOutcome(Struct):
    """The fields of an :class:`~lipmjax.core.outcome.Outcome` that the result and cells tables
    read (:func:`outcome_columns`, :func:`lipmjax.io.cells.reduce_cells`): what a sweep's chunk
    program returns. The rest of the outcome (the time of the last step, the impulse summed
    tick by tick) then has no reader in the program, so its loop does not compute it
    (docs/performance.md); ``steps`` and ``regained`` still need the touchdown bookkeeping.

    Attributes:
      fell, fall_time, criterion, steps, zmp_sat_time, peak_icp_out, peak_width, regained:
        batched, as in :class:`~lipmjax.core.outcome.Outcome`.
    """

    fell: np.ndarray
    fall_time: np.ndarray
    criterion: np.ndarray
    steps: np.ndarray
    zmp_sat_time: np.ndarray
    peak_icp_out: np.ndarray
    peak_width: np.ndarray
    regained: np.ndarray

    @classmethod
    def of(cls, out) -> TableOutcome:
        """The table's fields of ``out`` (an Outcome, or anything with those attributes)."""
        return cls(**{f.name: getattr(out, f.name) for f in dataclasses.fields(cls)})


def outcome_record(out, impulse) -> dict:
    """A scalar (unbatched) outcome as a plain dict of Python values (JSON-ready)."""
    fell = bool(np.asarray(out.fell))
    return {
        "fell": fell,
        "fall_time": float(np.asarray(out.fall_time)) if fell else None,
        "criterion": Criterion(int(np.asarray(out.criterion))).name.lower(),
        "steps": int(np.asarray(out.steps)),
        "zmp_sat_time": float(np.asarray(out.zmp_sat_time)),
        "peak_icp_out": float(np.asarray(out.peak_icp_out)),
        "peak_width": float(np.asarray(out.peak_width)),
        "regained": bool(np.asarray(out.regained)),
        "impulse": float(impulse),
    }


def outcome_columns(out, impulse) -> dict[str, np.ndarray]:
    """A batched outcome as columns (fall_time NaN where no fall; criterion as names)."""
    fell = np.asarray(out.fell)
    names = np.array([c.name.lower() for c in Criterion])
    return {
        "fell": fell,
        "fall_time": np.where(fell, np.asarray(out.fall_time, np.float64), np.nan),
        "criterion": names[np.asarray(out.criterion)],
        "steps": np.asarray(out.steps),
        "zmp_sat_time": np.asarray(out.zmp_sat_time, np.float64),
        "peak_icp_out": np.asarray(out.peak_icp_out, np.float64),
        "peak_width": np.asarray(out.peak_width, np.float64),
        "regained": np.asarray(out.regained),
        "impulse_delivered": np.asarray(impulse, np.float64),
    }


def cell_sums_from_rows(cols: dict, cell: np.ndarray, n_cells: int):
    """The counts and sums of :func:`lipmjax.io.cells.reduce_cells` from result rows on the
    host (a scenarios-mode table's columns ``cols``; ``cell`` the row's cell index in
    0..n_cells-1): (counts (n_cells, len(COUNTS)) int64, sums (n_cells, len(SUMS)) float64)."""

    fell = np.asarray(cols["fell"], bool)
    crit = np.asarray(cols["criterion"])
    flags = {"n": np.ones(len(fell), bool), "no_fall": ~fell,
             "regained": np.asarray(cols["regained"], bool)}
    for c in Criterion:
        if c != Criterion.NONE:
            flags[f"fell_{c.name.lower()}"] = fell & (crit == c.name.lower())
    counts = np.stack([np.bincount(cell, flags[k], n_cells) for k in COUNTS], -1)
    values = {"fall_time": np.where(fell, np.asarray(cols["fall_time"], np.float64), 0.0),
              **{k: np.asarray(cols[k], np.float64) for k in SUMS if k != "fall_time"}}
    sums = np.stack([np.bincount(cell, values[k], n_cells) for k in SUMS], -1)
    return np.rint(counts).astype(np.int64), sums


def cell_columns(identity: pd.DataFrame, counts: np.ndarray, sums: np.ndarray) -> dict:
    """The per-cell columns of :func:`cells_frame` after the identity columns, as NumPy."""

    cols = {k: counts[:, i] for i, k in enumerate(COUNTS)}
    n = counts[:, 0].astype(np.float64)
    fallen = n - counts[:, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        for i, k in enumerate(SUMS):
            cols[f"mean_{k}"] = sums[:, i] / (fallen if k == "fall_time" else n)
        cols["no_fall_fraction"] = counts[:, 1] / n
    rec, fell = counts[:, 1] > 0, fallen > 0
    for what in ("magnitude", "impulse"):
        v = identity[what].to_numpy(np.float64)
        cols[f"largest_recovered_{what}"] = np.where(rec, v, np.nan)
        cols[f"smallest_fallen_{what}"] = np.where(fell, v, np.nan)
    return cols


def cells_frame(identity: pd.DataFrame, counts: np.ndarray, sums: np.ndarray) -> pd.DataFrame:
    """The cells table (``cells.parquet``): per cell its identity columns (method, axes,
    resolved onset...), the counts of :data:`lipmjax.io.cells.COUNTS`, the means of
    :data:`~lipmjax.io.cells.SUMS` (``mean_fall_time`` over the fallen scenarios, NaN if
    none), the no-fall fraction, and the largest recovered / smallest fallen magnitude and
    impulse of the cell (NaN where none)."""
    cols = cell_columns(identity, counts, sums)
    return pd.concat([identity.reset_index(drop=True), pd.DataFrame(cols)], axis=1)


def cells_arrow(identity: pd.DataFrame, counts: np.ndarray, sums: np.ndarray):
    """:func:`cells_frame` as a ``pyarrow.Table`` for writing, built without a DataFrame of
    the whole table (the NumPy columns are appended as they are; a ``pd.read_parquet`` of it
    gives the same frame)."""
    import pyarrow as pa

    t = pa.Table.from_pandas(identity.reset_index(drop=True), preserve_index=False)
    for name, v in cell_columns(identity, counts, sums).items():
        t = t.append_column(name, pa.array(v))
    return t
