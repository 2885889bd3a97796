"""Figures and summaries of a finished sweep, from its saved results alone (no JAX).

Used by ``lipmjax sweep`` after running and by ``lipmjax plot RESULTS_DIR`` to redraw. Maps and
the summary read the cells table (``cells.parquet``, both table modes: counts per cell), so
their cost follows the cells, not the rows; the sensitivity table reads the rows where there
are (scenarios mode).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from lipmjax import backends
from lipmjax.core import capture, stepping
from lipmjax.core.params import iter_leaves
from lipmjax.io.cells import FALL_COUNTS
from lipmjax.io.jobs import Drawer, Figure
from lipmjax.io.saved import TableError, check_table, read_table, rebuild_hint
from lipmjax.scenarios import axes as axes_table
from lipmjax.scenarios import mapinfo
from lipmjax.scenarios.axes import default_maps
from lipmjax.scenarios.config import SweepConfig, parse_config, switches_text
from lipmjax.scenarios.slices import select


class ReportError(RuntimeError):
    """The report stage of a sweep failed after its tables were written; the message says how
    to redraw (``lipmjax plot DIR``)."""


def as_cells(df: pd.DataFrame) -> pd.DataFrame:
    """A cells table as is; result rows as one-scenario cells (``n`` 1, ``no_fall``), so that
    the map and summary code reads both."""
    if {"n", "no_fall"} <= set(df.columns):
        return df
    return df.assign(n=1, no_fall=(~df["fell"].astype(bool)).astype(np.int64))


def summary_table(df: pd.DataFrame, methods: list[str]) -> pd.DataFrame:
    """No-fall fraction per method (scope 'overall') and, per (duration, onset), the no-fall
    fraction, the largest recovered impulse and the smallest impulse that fell (scope 'cell');
    a smallest-fall below the largest-recovered marks a non-monotonic boundary.
    ``recovered_clipped``: the largest recovered impulse is the largest impulse of the grid (of
    the method, or of the cell's line), so the true limit lies beyond the grid. ``df``: a cells
    table or result rows (:func:`as_cells`)."""
    df = as_cells(df)
    onset = axes_table.axis_for(axes_table.TIMING, df.columns)
    has_limit = "limit_impulse" in df
    parts = []
    for m in methods:
        d = df[df["method"] == m]
        no_fall, n = d["no_fall"].to_numpy(np.int64), d["n"].to_numpy(np.int64)
        imp = d["impulse"].to_numpy(np.float64)
        d = pd.DataFrame({"duration": d["duration"].to_numpy(), onset: d[onset].to_numpy(),
                          "no_fall": no_fall, "n": n, "impulse": imp,
                          "recovered": np.where(no_fall > 0, imp, np.nan),
                          "fallen": np.where(n - no_fall > 0, imp, np.nan),
                          **({"limit": d["limit_impulse"].to_numpy(np.float64)}
                             if has_limit else {})})
        top = d["recovered"].max()
        cells = d.groupby(["duration", onset], sort=True).agg(
            no_fall=("no_fall", "sum"), n=("n", "sum"), largest_recovered_impulse=("recovered", "max"),
            smallest_fallen_impulse=("fallen", "min"), top=("impulse", "max"),
            **({"limit_impulse": ("limit", "max")} if has_limit else {})).reset_index()
        cells.insert(2, "no_fall_fraction", cells.pop("no_fall") / cells.pop("n"))
        cells["recovered_clipped"] = cells.pop("top") == cells["largest_recovered_impulse"]
        overall = {
            "scope": "overall", "method": m, "duration": np.nan, onset: np.nan,
            "no_fall_fraction": float(d["no_fall"].sum() / d["n"].sum()),
            "largest_recovered_impulse": top,
            "smallest_fallen_impulse": d["fallen"].min(),
            "recovered_clipped": bool(top == d["impulse"].max())}
        if has_limit:
            # each cell's largest recovered impulse over its limit (the cell's own limit: the
            # largest over its parameter settings); undefined where nothing was recovered
            lim = cells["limit_impulse"].to_numpy()
            cells["limit_share"] = np.where(lim > 0, cells["largest_recovered_impulse"]
                                            / np.where(lim > 0, lim, 1.0), np.nan)
            overall.update(limit_impulse=float(np.nanmax(lim)),
                           limit_share=float(cells["limit_share"].max()),
                           mean_limit_share=float(cells["limit_share"].mean()))
        parts.append(pd.DataFrame([overall]))
        cells.insert(0, "scope", "cell")
        cells.insert(1, "method", m)
        parts.append(cells)
    return pd.concat(parts, ignore_index=True)


def unpushed_falls(df: pd.DataFrame, methods: list[str]) -> dict[str, tuple[int, int]]:
    """{method: (falls, rollouts)} among the sweep's unpushed rollouts (impulse 0), for each
    method that has any and falls in some: a gait that falls without a push within the
    horizon, whose map measures the gait, not the pushes. ``df``: a cells table or result rows
    (:func:`as_cells`)."""
    df = as_cells(df)
    out = {}
    for m in methods:
        d = df[(df["method"] == m) & (df["impulse"] == 0.0)]
        n = int(d["n"].sum())
        fell = n - int(d["no_fall"].sum())
        if fell:
            out[m] = (fell, n)
    return out


def unpushed_text(falls: dict[str, tuple[int, int]]) -> str:
    """The warning of :func:`unpushed_falls` ('' where no unpushed rollout falls)."""
    return "; ".join(f"{m} falls unpushed in {f} of {n} rollouts (impulse 0): its gait falls "
                     "within the horizon without a push, so its map measures the gait, not "
                     "the pushes" for m, (f, n) in falls.items())


def overall_text(summary: pd.DataFrame, methods: list[str]) -> str:
    o = summary[summary["scope"] == "overall"].set_index("method")
    lines = ["method      no-fall   largest recovered impulse [N s]"]
    clipped = False
    for m in methods:
        flag = bool(o.loc[m].get("recovered_clipped", False))
        clipped |= flag
        top = o.loc[m, "largest_recovered_impulse"]
        lines.append(f"{m:<10} {o.loc[m, 'no_fall_fraction']:8.1%}   "
                     + (f"{top:.3f}" if np.isfinite(top) else "undefined (no push recovered)")
                     + (" (clipped: the grid's largest impulse)" if flag else ""))
    if "limit_share" in o:
        for m in methods:
            share, mean = o.loc[m, "limit_share"], o.loc[m, "mean_limit_share"]
            lines.append(f"{m:<10} recovers at most {share:.1%} of a cell's ideal-controller "
                         f"limit (mean over cells {mean:.1%})" if np.isfinite(share) else
                         f"{m:<10} share of the ideal-controller limit: undefined (no push "
                         "recovered)")
    if len(methods) == 2:
        a, b = (o.loc[m, "no_fall_fraction"] for m in methods)
        if a > 0:
            lines.append(f"ratio {methods[1]}/{methods[0]}: {b / a:.3f}")
        else:  # no number: 0 / 0, or any no-fall fraction over 0
            lines.append(f"ratio {methods[1]}/{methods[0]}: undefined ({methods[0]} recovered "
                         "no push: its no-fall fraction is 0)")
    if clipped:
        lines.append("clipped: every push of the grid up to its largest impulse was recovered "
                     "somewhere, so the true largest recoverable impulse lies beyond the grid; "
                     "extend the strength axis (impulse or magnitude) to find it")
    return "\n".join(lines)


def map_bounds(manifest: dict, df: pd.DataFrame) -> dict | None:
    """The capture bounds drawn on a sweep's maps (:func:`lipmjax.core.capture.capture_bounds`):
    the most permissive lateral bound and each method's bound per onset (the manifest's
    ``capture``). None unless every push is lateral toward the swing foot."""

    if set(df["direction"].unique()) != {"toward_swing"}:
        return None  # the lateral bound applies to lateral (toward-swing) pushes only
    cfg = parse_config(manifest["config"], "manifest.json")
    params = cfg.base_params()
    # the per-onset limits from the stored pre-push ICP offsets with today's closed forms, so
    # that a sweep saved before a change of formula (alternating legs) is drawn right
    by_onset = {m: {**entry, **{k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in
                                capture.impulse_bounds(params, entry["icp_offset"]).items()}}
                for m, entry in (manifest.get("capture") or {}).items()}
    return capture.capture_bounds(capture.lateral_bound(params), by_onset or None)


def map_columns(cfg: SweepConfig, maps: list[dict]) -> list[str] | None:
    """What the maps and the summary read of the cells table (None: all of it, for the
    sensitivity): the push axes, the limits, every axis of the sweep (a caption names the
    one-valued ones, e.g. a landing rule swept alone) and the maps' own keys."""
    if cfg.sensitivity.gains:
        return None
    return (["method", "n", "no_fall", "impulse", "magnitude", "duration", "onset",
             "onset_phase", "direction", "limit_impulse", "limit_impulse_1step"]
            + list(cfg.axes) + [k for m in maps for k in (m["x"], m["y"], *m["where"])])


def map_title(cfg: SweepConfig) -> str:
    """A map's short plain title (the details are in its caption and notes)."""
    backend = backends.get(cfg.sweep.backend).label or cfg.sweep.backend
    return (f"Which pushes does each controller survive? (sweep '{cfg.sweep.name}', "
            + ", ".join([backend, *switches_text(cfg.sweep)]) + ")")


def _fixed_duration(where: dict, sub: pd.DataFrame) -> float | None:
    """The single push duration of a map slice, if it has one."""
    values = sub["duration"].unique()
    return float(values[0]) if len(values) == 1 else None


def recoverable_impulse(df: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """Per group of ``keys`` (a map cell: method, setting, duration, onset, replica), the
    largest impulse of the grid below which every impulse was recovered (0 if the smallest
    fell) and whether it is clipped by the grid's largest impulse."""
    fell = df["fell"].to_numpy(bool)
    d = df[keys].copy()
    d["impulse"] = df["impulse"].to_numpy(float)
    d["fallen"] = d["impulse"].where(fell)
    first = d.groupby(keys, sort=False, dropna=False)["fallen"].transform("min").fillna(np.inf)
    d["ok"] = d["impulse"].where(~fell & (d["impulse"] < first))
    g = d.groupby(keys, sort=True, dropna=False).agg(recoverable=("ok", "max"),
                                                     first_fall=("fallen", "min"))
    g["recoverable"] = g["recoverable"].fillna(0.0)
    g["clipped"] = g["first_fall"].isna()
    return g.reset_index()


def sensitivity_table(df: pd.DataFrame, cfg: SweepConfig,
                      accept: pd.DataFrame | None) -> pd.DataFrame:
    """One row per (method, other parameter axes, varied gain, value): the no-fall fraction,
    the mean recoverable impulse over the map cells (:func:`recoverable_impulse`), how many
    cells are clipped by the grid, and the setting's in-place acceptance."""
    gains = list(cfg.sensitivity.gains)
    others = [a for a in cfg.axes if a in cfg.param_axes()]
    onset = axes_table.axis_for(axes_table.TIMING, df.columns)
    setting = ["method", *others, "varied", *gains]
    cells = recoverable_impulse(df, setting + ["duration", onset, "replica"])
    rec = cells.groupby(setting, sort=False, dropna=False).agg(
        mean_recoverable_impulse=("recoverable", "mean"), clipped_cells=("clipped", "sum"),
        cells=("clipped", "size")).reset_index()
    nf = (~df["fell"].astype(bool)).groupby([df[k] for k in setting], sort=False,
                                             dropna=False).mean().rename("no_fall_fraction")
    table = rec.merge(nf.reset_index(), on=setting)
    if accept is not None:
        table = table.merge(accept.drop(columns=[c for c in ("fell", "steps") if c in accept]),
                            on=setting, how="left")
    table.insert(table.columns.get_loc("varied") + 1, "value",
                 [row[v] if v != "base" else np.nan for v, (_, row) in
                  zip(table["varied"], table.iterrows())])
    return table


def write_report(out: Path, log=print, formats: list[str] | None = None,
                 draw: Drawer | None = None) -> dict:
    """Redraw every figure and the summary of the sweep saved in ``out``, in ``formats``
    (default: the config's ``[plot] formats``; none: the tables only). The figures are
    :class:`~lipmjax.io.jobs.Figure` jobs handed to ``draw`` (the command line passes
    :func:`lipmjax.viz.figure_pool.draw`); without a drawer they are not drawn, and the result's
    ``"figures"`` lists them for the caller to draw."""
    out = Path(out)
    manifest_path = out / "manifest.json"
    if not manifest_path.exists():
        raise FileNotFoundError(f"'{out}' holds no finished sweep (no manifest.json)")
    try:
        manifest = json.loads(manifest_path.read_text())
    except ValueError as err:
        raise TableError(f"'{manifest_path}' is unreadable ({err}): "
                         f"{rebuild_hint(out, None)}") from None
    stage = manifest.get("stage", "finished")  # manifests before stages: finished
    cfg = parse_config(manifest["config"], str(manifest_path))
    if stage == "running":
        raise TableError(f"'{out}' holds an unfinished sweep (stage 'running': its chunks are "
                         "not all done, no table yet); run the same sweep command again to "
                         "finish it")
    if stage not in ("finished", "report"):  # 'report': the tables are all written
        log(f"note: the sweep in '{out}' is unfinished (stage '{stage}'): drawing its tables; "
            + ("the boundary stage has not finished, so boundary figures are missing or old"
               if cfg.boundary.enabled else "") + "; run the same sweep command to finish it")
    formats = list(cfg.plot.formats if formats is None else formats)
    maps = [m.model_dump() for m in cfg.plot.maps] or default_maps(cfg)
    needed = map_columns(cfg, maps)
    if cfg.sweep.table == "scenarios" and (out / "cells.parquet").exists():
        check_table(out, "results.parquet", manifest)  # the users' table: say if it is broken
    if (out / "cells.parquet").exists() or cfg.sweep.table == "cells":
        df = read_table(out, "cells.parquet", manifest, needed)
    else:  # a sweep written before the cells table
        df = as_cells(read_table(out, "results.parquet", manifest))
    methods = cfg.sweep.methods
    bound = map_bounds(manifest, df)
    unpushed = unpushed_text(unpushed_falls(df, methods))  # said on every map and at the end
    written, figures = [], []  # figures: drawn at the end, beside this process if it can
    for spec in maps if formats else []:
        sub = select(df, spec["where"])
        if sub.empty:
            log(f"map {spec}: no rows match 'where'; skipped")
            continue
        x, y = spec["x"], spec["y"]
        # each method's no-fall fraction and push count on the map's grid, what a cell
        # averages over and the physical limit's lines: small arrays and text to send
        grids = {m: mapinfo.cell_grid(sub[sub["method"] == m], x, y) for m in methods}
        limit = mapinfo.limit_lines(sub, x, y, methods)
        if limit["reason"]:
            log(f"map {x} x {y}: {limit['reason']}")
        stem = f"map_{x}_{y}" + "".join(f"_{k}{v}" for k, v in spec["where"].items())
        figures.append(Figure(
            "plot_fall_grids", (grids, x, y, methods, map_title(cfg), bound),
            {"duration": _fixed_duration(spec["where"], sub),
             "caption": mapinfo.averaged_text(sub, x, y, spec["where"], list(cfg.axes))
             + (f". WARNING: {unpushed}" if unpushed else ""),
             "limit": limit}, stem))
    summary = summary_table(df, methods)
    summary.to_csv(out / "summary.csv", index=False)
    written.append("summary.csv")
    if formats and "limit_share" in summary:
        onset = axes_table.axis_for(axes_table.TIMING, summary.columns)
        cell_rows = summary[summary["scope"] == "cell"]
        if cell_rows["limit_share"].notna().any():
            figures.append(Figure(
                "plot_limit_share", (cell_rows, onset, methods,
                                     f"{cfg.sweep.name}: share of each cell's ideal-controller "
                                     "limit recovered (largest recovered impulse / limit)"), {},
                f"map_limit_share_duration_{onset}"))
        else:
            log("map of the limit's share: not drawn (no push of the sweep was recovered)")
    if cfg.sensitivity.gains:
        accept = (pd.read_parquet(out / "acceptance.parquet")
                  if (out / "acceptance.parquet").exists() else None)
        rows = (read_table(out, "results.parquet", manifest) if cfg.sweep.table == "scenarios"
                else cells_as_rows(df))
        sens = sensitivity_table(rows, cfg, accept)
        sens.to_csv(out / "sensitivity.csv", index=False)
        written.append("sensitivity.csv")
        limits = stepping.stability_limits(methods, cfg.base_params())
        base = {name: float(np.asarray(value)) for name, value in
                ((n, dict(iter_leaves(cfg.base_params()))[n]) for n in cfg.sensitivity.gains)}
        for metric in ("no_fall_fraction", "mean_recoverable_impulse") if formats else ():
            figures.append(Figure(
                "plot_sensitivity", (sens, metric, methods, base, limits,
                                     f"{cfg.sweep.name}: {metric.replace('_', ' ')}"), {},
                f"sensitivity_{metric}"))
    if formats and (out / "boundary.parquet").exists():
        bdf = read_table(out, "boundary.parquet", manifest)
        x = axes_table.axis_for(axes_table.TIMING, bdf.columns)
        figures.append(Figure(
            "plot_boundary", (bdf, x, methods, f"{cfg.sweep.name}: boundary mode"), {},
            f"boundary_{x}"))
    if draw is not None and figures:
        written += draw(figures, out, formats)
    elif figures:
        log(f"{len(figures)} figures not drawn: no drawer passed (the command line passes "
            "lipmjax.viz.figure_pool.draw); the result's 'figures' lists them")
    log(overall_text(summary, methods) + (f"\nwarning: {unpushed}" if unpushed else ""))
    return {"written": written, "summary": summary, "stage": stage, "unpushed": unpushed,
            "figures": [] if draw is not None else figures}


def cells_as_rows(cells: pd.DataFrame) -> pd.DataFrame:
    """A cells table as one row per cell for the row-based tables (sensitivity, model gap):
    ``replica`` 0 and ``fell`` where any replica of the cell fell (with one replica: the
    scenario's own label)."""

    # a table written before a criterion was added (LEG_COLLISION) lacks its count: none fell by it
    counts = cells.reindex(columns=list(FALL_COUNTS), fill_value=0).to_numpy()
    names = np.array([k.removeprefix("fell_") for k in FALL_COUNTS], dtype=object)
    fell = (cells["no_fall"] < cells["n"]).to_numpy()
    # the cell's most frequent fall criterion ("none" where no replica fell)
    criterion = np.where(fell, names[counts.argmax(axis=1)], "none")
    return cells.assign(replica=0, fell=fell, criterion=criterion)
