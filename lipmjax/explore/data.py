"""A sweep folder as the data of the interactive maps (no JAX, no matplotlib).

:func:`sweep_payload` reads a finished sweep's cells table (the table the PNG maps read,
:func:`lipmjax.sweep.report.write_report`) and returns what the page needs to draw any map of
it: every swept axis with its values (each one may be a map's x, y or a slider), one entry per
cell and method (the axis values as indices, the counts, the scenario it replays, the
physical limit where the table has it) and the texts the PNG maps show (labels, title, the
Koolen reference). The page aggregates the cells over the axes a map does not show, as
:func:`lipmjax.scenarios.mapinfo.cell_grid` does.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from lipmjax.io.saved import TableError, check_saved_tables, read_table
from lipmjax.runtime.usage import UsageError
from lipmjax.scenarios import axes as push_axes
from lipmjax.scenarios import mapinfo
from lipmjax.scenarios.config import ConfigError, SweepConfig, parse_config
from lipmjax.sweep import gap
from lipmjax.sweep.report import as_cells, map_bounds, map_title


def _number(v):
    v = v.item() if isinstance(v, np.generic) else v
    return None if isinstance(v, float) and not math.isfinite(v) else v


def _jsonable(obj):
    """``obj`` with NumPy arrays and scalars as lists and numbers (NaN / inf -> None)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_jsonable(v) for v in obj.tolist()]
    return _number(obj)


def load_sweep(folder: Path) -> tuple[dict, SweepConfig, pd.DataFrame]:
    """(manifest, config, cells table) of the finished sweep in ``folder``; a
    :class:`~lipmjax.app.common.UsageError` (one line) for a folder that holds none."""

    folder = Path(folder)
    if folder.is_dir() and not (folder / "manifest.json").exists():
        raise UsageError(f"'{folder}' is not a sweep folder (no manifest.json): give the output "
                         "folder of a `lipmjax sweep` run")
    manifest = check_saved_tables(folder)
    try:
        cfg = parse_config(manifest["config"], str(folder / "manifest.json"))
    except (ConfigError, KeyError) as err:
        raise UsageError(f"{folder / 'manifest.json'}: not a sweep manifest this version "
                         f"reads ({err})") from None
    if manifest.get("stage", "finished") == "running":
        raise UsageError(f"'{folder}' holds an unfinished sweep (stage 'running'); run the "
                         "same sweep command again to finish it")
    try:
        if (folder / "cells.parquet").exists():
            cells = read_table(folder, "cells.parquet", manifest)
        else:  # a sweep written before the cells table
            cells = as_cells(read_table(folder, "results.parquet", manifest))
    except TableError as err:
        raise UsageError(str(err)) from None
    return manifest, cfg, cells


def map_axes(cfg, cells: pd.DataFrame) -> list[str]:
    """The axes a map of this sweep may put on x, y or a slider: the swept ones, in the
    config's order (the strength as it was swept: impulse or force)."""
    return [a for a in cfg.axes if a in cells.columns]


def sweep_payload(folder: Path, label: str | None = None) -> dict:
    """The interactive maps' data of the sweep in ``folder`` (JSON-ready)."""

    folder = Path(folder)
    manifest, cfg, cells = load_sweep(folder)
    methods = list(cfg.sweep.methods)
    names = map_axes(cfg, cells)
    axes, index = [], {}
    for name in names:
        values = cells[name]
        if pd.api.types.is_numeric_dtype(values):
            uniq = np.unique(values.to_numpy(float))
            idx = np.searchsorted(uniq, values.to_numpy(float))
            shown = [float(v) for v in uniq]
        else:
            names_sorted = sorted(values.astype(str).unique())
            idx = pd.Categorical(values.astype(str), categories=names_sorted).codes
            shown = list(names_sorted)
        index[name] = idx.astype(int)
        axes.append({"name": name, "label": mapinfo.one_line(name),
                     "short": mapinfo.SHORT.get(name, name),
                     "unit": mapinfo.UNITS.get(name, ""), "values": shown})
    method_idx = pd.Categorical(cells["method"].astype(str), categories=methods).codes
    keep = method_idx >= 0
    columns = {"method": method_idx[keep].tolist(),
               "scenario": cells["scenario"].to_numpy()[keep].tolist(),
               "n": cells["n"].to_numpy()[keep].tolist(),
               "no_fall": cells["no_fall"].to_numpy()[keep].tolist(),
               "axes": {name: index[name][keep].tolist() for name in names}}
    for extra in ("impulse", "magnitude", "duration", "onset", "limit_impulse"):
        if extra in cells.columns:
            columns[extra] = _jsonable(cells[extra].to_numpy(float)[keep])
    maps = [m.model_dump() for m in cfg.plot.maps] or push_axes.default_maps(cfg)
    maps = [m for m in maps if m["x"] in names and m["y"] in names] or (
        [{"x": names[0], "y": names[1], "where": {}}] if len(names) > 1 else [])
    bound = map_bounds(manifest, cells)
    return {
        "label": label or folder.name, "folder": str(folder), "name": cfg.sweep.name,
        "backend": cfg.sweep.backend, "title": map_title(cfg), "methods": methods,
        "table": manifest.get("table", "scenarios"),
        "replicas": int(cfg.sweep.replicas),
        "axes": axes, "cells": columns, "maps": _jsonable(maps),
        "limit": "limit_impulse" in cells.columns,
        "limit_label": mapinfo.LIMIT_LABEL,
        "reference": _jsonable((bound or {}).get("per_method") or {}),
        "reference_text": mapinfo.reference_text(bound),
        "replay": True,
    }


def same_axes(a: dict, b: dict) -> bool:
    """Whether two payloads have the same methods and the same axes with the same values:
    then one set of controls drives both folders' maps, cell for cell."""
    return (a["methods"] == b["methods"]
            and [x["name"] for x in a["axes"]] == [x["name"] for x in b["axes"]]
            and all(x["values"] == y["values"] for x, y in zip(a["axes"], b["axes"])))


def gap_data(folders: list[Path], payloads: list[dict]) -> dict:
    """The gap map of two folders, as ``lipmjax gap`` defines it (:mod:`lipmjax.sweep.gap`):
    their labels joined on (method, scenario, replica) by :func:`~lipmjax.sweep.gap.gap_table`
    (which refuses different pushes), each pair one of four categories (both fall, only the
    second recovers, only the first recovers, both recover; agree: both fall or both recover).
    Returns {"ok": True, "counts": per cell of the first folder's payload the four category
    counts of its rows, "categories", "summary": :func:`~lipmjax.sweep.gap.gap_summary`}, or
    {"ok": False, "reason": why there is none}."""

    if len(payloads) != 2:
        return {"ok": False, "reason": f"no gap map: it compares two folders, {len(payloads)} "
                                       "were given (lipmjax explore A B)"}
    a, b = payloads
    names = (a["label"], b["label"])
    try:
        gap.check_same_pushes(folders[0], check_saved_tables(folders[0]), folders[1],
                              check_saved_tables(folders[1]),
                              names=("the first folder", "the second folder"))
        df = gap.gap_table(gap.load_labels(folders[0]), gap.load_labels(folders[1]),
                           names=(f"'{names[0]}'", f"'{names[1]}'"))
    except (ValueError, TableError) as err:
        return {"ok": False, "reason": f"no gap map: {err}"}
    counts = (df.groupby(["method", "scenario", "category"]).size()
              .unstack("category", fill_value=0).reindex(columns=range(4), fill_value=0))
    keys = pd.MultiIndex.from_arrays([[a["methods"][m] for m in a["cells"]["method"]],
                                      a["cells"]["scenario"]], names=["method", "scenario"])
    per_cell = counts.reindex(keys, fill_value=0).to_numpy(int)
    categories = gap.categories(*names)
    return {"ok": True, "reason": "", "counts": per_cell.tolist(),
            "categories": [categories[k] for k in range(4)],
            "summary": _jsonable(gap.gap_summary(df, categories)),
            "labels": list(names)}


def page_data(folders: list[Path], replay: bool) -> dict:
    """Every folder's payload; with more than one folder, whether they share their axes
    (``linked``: one set of controls for all) and the gap map of the first two."""
    payloads = []
    labels = [Path(f).name or str(f) for f in folders]
    for i, folder in enumerate(folders):
        label = labels[i] if labels.count(labels[i]) == 1 else str(folder)
        payloads.append(sweep_payload(folder, label))
    for p in payloads:
        p["replay"] = replay
    linked = len(payloads) > 1 and all(same_axes(payloads[0], p) for p in payloads[1:])
    gap = gap_data([Path(f) for f in folders], payloads) if len(payloads) > 1 else None
    return {"sweeps": payloads, "linked": linked, "gap": gap, "replay": replay}


def to_json(data: dict) -> str:
    """JSON for a ``<script>`` element (no ``</`` inside)."""
    return json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
