"""Figures and summaries of a finished sweep, from its saved results alone (no JAX).

Used by ``lipmjax sweep`` after running and by ``lipmjax plot RESULTS_DIR`` to redraw.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from lipmjax.params import iter_leaves
from lipmjax.sweep import axes as axes_table
from lipmjax.sweep.config import SweepConfig, parse_config


def default_maps(cfg: SweepConfig) -> list[dict]:
    strength = axes_table.axis_for(axes_table.STRENGTH, cfg.axes)
    onset = axes_table.axis_for(axes_table.TIMING, cfg.axes)
    maps = [{"x": strength, "y": "duration", "where": {}}]
    if len(cfg.axis_values(onset)) > 1:
        maps.append({"x": onset, "y": strength, "where": {}})
    return maps


def summary_table(df: pd.DataFrame, methods: list[str]) -> pd.DataFrame:
    """No-fall fraction per method (scope 'overall') and, per (duration, onset), the no-fall
    fraction, the largest recovered impulse and the smallest impulse that fell (scope 'cell');
    a smallest-fall below the largest-recovered marks a non-monotonic boundary."""
    onset = axes_table.axis_for(axes_table.TIMING, df.columns)
    parts = []
    for m in methods:
        d = df[df["method"] == m]
        fell = d["fell"].to_numpy(bool)
        d = pd.DataFrame({"duration": d["duration"].to_numpy(), onset: d[onset].to_numpy(),
                          "no_fall": ~fell, "recovered": d["impulse"].where(~fell).to_numpy(),
                          "fallen": d["impulse"].where(fell).to_numpy()})
        parts.append(pd.DataFrame([{
            "scope": "overall", "method": m, "duration": np.nan, onset: np.nan,
            "no_fall_fraction": float(d["no_fall"].mean()),
            "largest_recovered_impulse": d["recovered"].max(),
            "smallest_fallen_impulse": d["fallen"].min()}]))
        cells = d.groupby(["duration", onset], sort=True).agg(
            no_fall_fraction=("no_fall", "mean"), largest_recovered_impulse=("recovered", "max"),
            smallest_fallen_impulse=("fallen", "min")).reset_index()
        cells.insert(0, "scope", "cell")
        cells.insert(1, "method", m)
        parts.append(cells)
    return pd.concat(parts, ignore_index=True)


def overall_text(summary: pd.DataFrame, methods: list[str]) -> str:
    o = summary[summary["scope"] == "overall"].set_index("method")
    lines = ["method      no-fall   largest recovered impulse [N s]"]
    for m in methods:
        lines.append(f"{m:<10} {o.loc[m, 'no_fall_fraction']:8.1%}   "
                     f"{o.loc[m, 'largest_recovered_impulse']:.3f}")
    if len(methods) == 2:
        a, b = (o.loc[m, "no_fall_fraction"] for m in methods)
        ratio = b / a if a > 0 else float("inf")
        lines.append(f"ratio {methods[1]}/{methods[0]}: {ratio:.3f}")
    return "\n".join(lines)


def map_bounds(manifest: dict, df: pd.DataFrame) -> dict | None:
    """The capture bounds drawn on a sweep's maps (:func:`lipmjax.plotting.capture_bounds`):
    the most permissive lateral bound and each method's bound per onset (the manifest's
    ``capture``). None unless every push is lateral toward the swing foot."""
    from lipmjax import capture, plotting

    if set(df["direction"].unique()) != {"toward_swing"}:
        return None  # the lateral bound applies to lateral (toward-swing) pushes only
    cfg = parse_config(manifest["config"], "manifest.json")
    return plotting.capture_bounds(capture.lateral_bound(cfg.base_params()),
                                   manifest.get("capture"))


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


def write_report(out: Path, log=print) -> dict:
    """Redraw every figure and the summary of the sweep saved in ``out``."""
    from lipmjax import plotting

    out = Path(out)
    manifest_path = out / "manifest.json"
    if not manifest_path.exists():
        raise FileNotFoundError(f"'{out}' holds no finished sweep (no manifest.json)")
    manifest = json.loads(manifest_path.read_text())
    cfg = parse_config(manifest["config"], str(manifest_path))
    df = pd.read_parquet(out / "results.parquet")
    methods = cfg.sweep.methods
    bound = map_bounds(manifest, df)
    written = []
    maps = [m.model_dump() for m in cfg.plot.maps] or default_maps(cfg)
    for spec in maps:
        sub = plotting.select(df, spec["where"])
        if sub.empty:
            log(f"map {spec}: no rows match 'where'; skipped")
            continue
        title = f"{cfg.sweep.name} ({cfg.sweep.backend}): fall / no-fall over {spec['x']} x {spec['y']}"
        if spec["where"]:
            title += " at " + ", ".join(f"{k} = {v}" for k, v in spec["where"].items())
        fig = plotting.plot_fall_maps(sub, spec["x"], spec["y"], methods, title, bound,
                                      duration=_fixed_duration(spec["where"], sub))
        stem = f"map_{spec['x']}_{spec['y']}" + "".join(f"_{k}{v}" for k, v in spec["where"].items())
        for ext in ("png", "pdf"):
            fig.savefig(out / f"{stem}.{ext}", dpi=130)
            written.append(f"{stem}.{ext}")
        plotting.plt.close(fig)
    summary = summary_table(df, methods)
    summary.to_csv(out / "summary.csv", index=False)
    written.append("summary.csv")
    if cfg.sensitivity.gains:
        accept = (pd.read_parquet(out / "acceptance.parquet")
                  if (out / "acceptance.parquet").exists() else None)
        sens = sensitivity_table(df, cfg, accept)
        sens.to_csv(out / "sensitivity.csv", index=False)
        written.append("sensitivity.csv")
        from lipmjax.proposed import stability_limits

        limits = stability_limits(cfg.base_params())
        base = {name: float(np.asarray(value)) for name, value in
                ((n, dict(iter_leaves(cfg.base_params()))[n]) for n in cfg.sensitivity.gains)}
        for metric in ("no_fall_fraction", "mean_recoverable_impulse"):
            fig = plotting.plot_sensitivity(sens, metric, methods, base, limits,
                                            f"{cfg.sweep.name}: {metric.replace('_', ' ')}")
            for ext in ("png", "pdf"):
                fig.savefig(out / f"sensitivity_{metric}.{ext}", dpi=130)
                written.append(f"sensitivity_{metric}.{ext}")
            plotting.plt.close(fig)
    if (out / "boundary.parquet").exists():
        bdf = pd.read_parquet(out / "boundary.parquet")
        x = axes_table.axis_for(axes_table.TIMING, bdf.columns)
        fig = plotting.plot_boundary(bdf, x, methods, f"{cfg.sweep.name}: boundary mode")
        for ext in ("png", "pdf"):
            fig.savefig(out / f"boundary_{x}.{ext}", dpi=130)
            written.append(f"boundary_{x}.{ext}")
        plotting.plt.close(fig)
    log(overall_text(summary, methods))
    return {"written": written, "summary": summary}
