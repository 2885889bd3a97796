"""What a push map shows, in words and arrays, from a result or cells table (no JAX, no
matplotlib): the PNG maps (:mod:`lipmjax.viz.plotting`), the HTML export and the explorer
(:mod:`lipmjax.explore`) read the same grid, the same labels and the same limit lines.

A map cell is one (x, y) value pair; it holds every scenario of the table at those values, so
it averages over every other axis of the sweep (and the replicas) unless the map is sliced
(``where``). :func:`averaged_text` says what was averaged, on the figure.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lipmjax.scenarios import axes as push_axes

if TYPE_CHECKING:
    import pandas as pd

# map axis labels that define themselves (a newcomer reads the map without the docs); a swept
# parameter keeps its dotted name (lipmjax/core/params.py gives its unit)
LABELS = {
    "magnitude": "push force [N] (constant while the push lasts)",
    "impulse": "push impulse = force x duration [N s]",
    "duration": "push duration [s]",
    "onset": "push onset: time from the start of the rollout [s]",
    "onset_phase": "push onset: fraction of the two-step cycle\n"
                   "(0 = mid double support before the left-pivot step)",
    "direction": "push direction [deg from +x; toward_swing: lateral, toward the swing foot]",
}
SHORT = {"magnitude": "force", "impulse": "impulse", "duration": "duration",
         "onset": "onset", "onset_phase": "onset phase", "direction": "direction"}
UNITS = {name: spec.unit for name, spec in push_axes.AXES.items()}
STRENGTHS = ("impulse", "magnitude")
LIMIT_LABEL = "physical limit (ideal controller)"
# a cell count up to this is drawn with one colour per possible fraction (0/n .. n/n): the
# data are discrete; above it, a continuous colour bar
MAX_DISCRETE_COUNT = 8


def label(name: str) -> str:
    """The self-defining label of a map axis (its name for a swept parameter)."""
    return LABELS.get(name, name)


def one_line(name: str) -> str:
    return label(name).replace("\n", " ")


def cell_grid(df: pd.DataFrame, x: str, y: str):
    """(x values, y values, no-fall fraction, scenario count) over the (x, y) grid, summed over
    every other axis and replica: from result rows (``fell``) or a cells table (``no_fall`` of
    ``n``). Cells without scenarios hold NaN and count 0."""
    if "fell" not in df and {"no_fall", "n"} <= set(df.columns):
        g = df.groupby([y, x])[["no_fall", "n"]].sum()
    else:
        ok = (~df["fell"].astype(bool)).astype(np.int64)
        g = ok.groupby([df[y], df[x]]).agg(["sum", "size"]).rename(
            columns={"sum": "no_fall", "size": "n"})
    n = g["n"].unstack(x)
    frac = (g["no_fall"] / g["n"]).unstack(x)
    return (frac.columns.to_numpy(float), frac.index.to_numpy(float), frac.to_numpy(float),
            n.fillna(0).to_numpy(np.int64))


def discrete_count(counts) -> int | None:
    """The scenarios per cell when every cell of every grid holds the same small number of
    them (the fractions then take the values 0/k .. k/k only), else None."""
    values = {int(v) for c in counts for v in np.unique(np.asarray(c)) if v > 0}
    if len(values) == 1 and next(iter(values)) <= MAX_DISCRETE_COUNT:
        return next(iter(values))
    return None


def _values_text(name: str, values) -> str:
    vals = sorted(values, key=lambda v: (isinstance(v, str), v))
    unit = UNITS.get(name, "")
    unit = "" if unit in ("-", "") else f" {unit}"
    if name == "direction" and vals == ["toward_swing"]:
        return "direction: lateral, toward the swing foot"
    shown = [f"{v:.4g}" if not isinstance(v, str) else v for v in vals]
    if len(vals) > 3 and not any(isinstance(v, str) for v in vals):
        return f"{len(vals)} {SHORT.get(name, name)}s ({shown[0]} .. {shown[-1]}{unit})"
    return f"{SHORT.get(name, name)} " + ", ".join(shown) + unit


def averaged_text(df: pd.DataFrame, x: str, y: str, where: dict | None = None,
                  axes: list[str] | None = None) -> str:
    """What one cell of the (x, y) map of ``df`` holds, in words: the axes it averages over
    (their values), the replicas, and the slice (``where``)."""
    axes = [a for a in (axes or [a for a in push_axes.names() if a in df.columns])
            if a in df.columns and a not in (x, y)]
    # impulse and magnitude are one axis seen two ways: only the swept one is averaged
    if "impulse" in (x, y) or "magnitude" in (x, y):
        axes = [a for a in axes if a not in STRENGTHS]
    elif "impulse" in axes and "magnitude" in axes:
        swept = push_axes.axis_for(push_axes.STRENGTH, df.columns)
        axes = [a for a in axes if a not in STRENGTHS or a == swept]
    if "onset_phase" in axes and "onset" in axes:
        axes.remove("onset")
    where = where or {}
    parts, fixed = [], []
    for a in axes:
        vals = list(df[a].unique())
        if a in where or len(vals) == 1:
            fixed.append(_values_text(a, vals))
        else:
            parts.append(_values_text(a, vals))
    reps = None  # result rows: one per replica; a cells table: n replicas per cell
    if "replica" in df.columns:
        reps = int(df["replica"].nunique())
    elif "n" in df.columns and len(df):
        reps = int(df["n"].max())
    text = "each cell: the share of its pushes that did not fall"
    if parts:
        text += ", averaged over " + " x ".join(parts)
    if reps and reps > 1:
        text += f"{' x ' if parts else ', over '}{reps} jittered replicas"
    if not parts and not (reps and reps > 1):
        text += " (one push per cell: 0 or 1)"
    if fixed:
        text += "; at " + ", ".join(fixed)
    return text


def limit_lines(df: pd.DataFrame, x: str, y: str, methods: list[str]) -> dict:
    """The per-cell physical limit (column ``limit_impulse`` [N s]: the largest impulse any
    controller recovers for the cell's duration, onset and direction) as a line over the map:
    {"lines": {method: {"along": "x" or "y" (the map axis it is a function of), "t": values of
    that axis, "mean", "min", "max": the limit in the map's strength unit over the cells at
    each value}}, "reason": why nothing is drawn, or ""}."""
    if "limit_impulse" not in df.columns:
        return {"lines": {}, "reason": f"{LIMIT_LABEL}: not drawn, the table has no "
                                       "limit_impulse column"}
    strength = next((a for a in (y, x) if a in STRENGTHS), None)
    if strength is None:
        return {"lines": {}, "reason": f"{LIMIT_LABEL}: not drawn, neither map axis is a push "
                                       "strength (impulse or force)"}
    import pandas as pd

    other = x if strength == y else y
    lines = {}
    for m in methods:
        d = df[df["method"] == m]
        value = d["limit_impulse"].to_numpy(float)
        if strength == "magnitude":
            value = value / d["duration"].to_numpy(float)
        g = pd.Series(value, index=d[other].to_numpy()).groupby(level=0).agg(
            ["mean", "min", "max"])
        if len(g):
            lines[m] = {"along": "x" if other == x else "y", "t": g.index.to_numpy(float),
                        "mean": g["mean"].to_numpy(float), "min": g["min"].to_numpy(float),
                        "max": g["max"].to_numpy(float)}
    return {"lines": lines, "reason": ""}


def reference_text(bound: dict | None) -> str:
    """The closed-form reference lines' assumptions, for the notes under a map."""
    if not bound:
        return ""
    lat = bound.get("lateral", bound)
    text = (f"Reference lines: closed-form capture limits (Koolen et al. 2012 with alternating legs: impulsive push, ideal "
            f"instantaneous steps): max. step r_max = {lat['r_max']:.3f} m, "
            f"l_max = {lat['l_max']:.3f} m, min. step time t_min = {lat['t_min']:.2f} s")
    offsets = [np.asarray(b["icp_offset"], float) for b in (bound.get("per_method") or {}).values()]
    if offsets:
        lo, hi = min(o.min() for o in offsets), max(o.max() for o in offsets)
        text += (f"; pre-push ICP {lo:+.3f}..{hi:+.3f} m from the stance ankle toward the push "
                 "(unpushed cycle at each onset)")
    else:
        text += f"; pre-push ICP {lat['icp_offset']:+.3f} m from the stance ankle toward the push"
    return text + "."
