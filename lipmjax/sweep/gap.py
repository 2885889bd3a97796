"""The model gap: point-mass vs rigid-body (MJX) labels on identical pushes.

Both sweeps must hold the same scenarios (same axes, seed and replicas; only
``sweep.backend`` differs; onset phases are resolved on the point-mass cycle in both, so the
pushes are identical in absolute time). Rows are matched on (method, scenario, replica); a
sweep run with ``table = "cells"`` gives one row per cell (fell where any replica fell), so
compare two sweeps of the same table mode.

The maps plot duration and the timing axis against the strength axis; every other axis the
sweeps vary (a parameter axis such as ``landing.target``, a sensitivity setting, several push
directions) gets maps, an agreement figure and a summary of its own per value
(:func:`group_axes`), never an average over them.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from lipmjax import backends
from lipmjax.io.jobs import Drawer, Figure
from lipmjax.io.saved import read_table
from lipmjax.scenarios import axes as axes_table
from lipmjax.scenarios.config import switches_text
from lipmjax.sweep.report import cells_as_rows

IDENTITY = ["method", "scenario", "replica"]


def categories(first: str, second: str) -> dict[int, str]:
    """The names of :func:`gap_table`'s four ``category`` values, for a first sweep (the
    point mass in ``lipmjax gap``) and a second one (the rigid body) named ``first`` and
    ``second``."""
    return {0: "both fall", 1: f"only {second} recovers", 2: f"only {first} recovers",
            3: "both recover"}


CATEGORIES = categories("point mass", "rigid body")


# relative tolerance on a push column of the two sweeps: both grids are built by the same
# host code from the same config values, so equal pushes are equal to the last bits; this only
# absorbs a float64 round trip through Parquet (none expected)
PUSH_RTOL = 1e-12


def check_pair(point_mass_dir: Path, pm_manifest: dict, rigid_dir: Path,
               rb_manifest: dict) -> None:
    """Refuse, before reading any table, two sweep folders that ``gap`` cannot compare: the
    same folder twice, backends that are not (point_mass, mjx) in that order (a swapped pair
    says so), or different table modes (a scenarios table against a cells table). Raises
    ValueError naming each folder and its backend."""
    def backend(m: dict) -> str:
        return m.get("config", {}).get("sweep", {}).get("backend", "point_mass")

    pm, rb = backend(pm_manifest), backend(rb_manifest)
    which = (f"POINT_MASS_DIR '{point_mass_dir}' holds backend '{pm}', RIGID_DIR "
             f"'{rigid_dir}' holds backend '{rb}'")
    # the cheaper model first, the more faithful one second (the backends' fidelity)
    by_fidelity = sorted(backends.names(), key=lambda n: backends.get(n).fidelity)
    cheap, faithful = by_fidelity[0], by_fidelity[-1]
    if Path(point_mass_dir).resolve() == Path(rigid_dir).resolve():
        raise ValueError(f"POINT_MASS_DIR and RIGID_DIR are the same folder '{point_mass_dir}': "
                         f"the gap compares a {backends.get(cheap).label} sweep with the same "
                         f"sweep run with sweep.backend = {faithful}")
    known = all(b in backends.names() for b in (pm, rb))
    if known and backends.get(pm).fidelity > backends.get(rb).fidelity:
        first = backends.get(rb).label.split(" model")[0]  # "point-mass"
        raise ValueError(f"{which}: swapped; give the {first} sweep first: "
                         f"lipmjax gap {rigid_dir} {point_mass_dir} --out ...")
    if not known or backends.get(pm).fidelity == backends.get(rb).fidelity:
        raise ValueError(f"{which}: the gap needs a sweep of a cheaper model first (e.g. "
                         f"sweep.backend = {cheap}) and the same sweep of a more faithful one "
                         f"second (e.g. sweep.backend = {faithful})")
    check_same_pushes(point_mass_dir, pm_manifest, rigid_dir, rb_manifest)


def check_same_pushes(first_dir: Path, first: dict, second_dir: Path, second: dict,
                      names: tuple[str, str] = ("POINT_MASS_DIR", "RIGID_DIR")) -> None:
    """Refuse two sweep folders (their manifests ``first`` and ``second``) whose labels the
    gap cannot pair: different table modes or replica counts. ValueError naming each folder
    (as ``names``) and its value."""
    a, b = names
    modes = [m.get("table", "scenarios") for m in (first, second)]
    if modes[0] != modes[1]:
        raise ValueError(f"{a} '{first_dir}' holds table = '{modes[0]}', {b} "
                         f"'{second_dir}' table = '{modes[1]}': compare two sweeps of the same "
                         "table mode (a cells table's label is 'any replica fell')")
    replicas = [m.get("config", {}).get("sweep", {}).get("replicas", 1) for m in (first, second)]
    if replicas[0] != replicas[1]:
        raise ValueError(f"{a} '{first_dir}' has sweep.replicas = {replicas[0]}, "
                         f"{b} '{second_dir}' {replicas[1]}: the sweeps must hold the same "
                         "pushes")


def group_axes(manifest: dict, table: pd.DataFrame) -> list[str]:
    """The swept axes the gap maps do not plot, in the config's order: ``direction`` and every
    parameter axis (e.g. ``landing.target``) and sensitivity setting (``varied`` and its gains)
    of the sweep whose manifest is ``manifest``, where ``table`` holds more than one value of
    it. The gap is reported per value (per combination) of these."""
    cfg = manifest.get("config", {})
    gains = list((cfg.get("sensitivity") or {}).get("gains") or {})
    names = ["direction", *(a for a in cfg.get("axes", {}) if a not in axes_table.names()),
             *(["varied", *gains] if gains else [])]
    return [c for c in dict.fromkeys(names)
            if c in table and table[c].nunique(dropna=False) > 1]


def gap_table(point_mass: pd.DataFrame, rigid: pd.DataFrame, groups: list[str] | tuple = (),
              names: tuple[str, str] = ("point-mass", "rigid-body")) -> pd.DataFrame:
    """Join the two tables; ``agree`` and a 4-way ``category`` per scenario (:func:`categories`;
    the first table's label is ``fell_point_mass``, the second's ``fell_rigid``). The tables must
    hold the same pushes: every push column (magnitude, impulse, duration, onset, onset_phase,
    direction, toward_swing) and every column of ``groups`` (:func:`group_axes`) of one is a
    column of the other, with equal values row by row (within :data:`PUSH_RTOL`); else
    ValueError naming the first differing row (the tables named ``names``). The ``groups``
    columns are kept."""
    import numpy as np

    na, nb = names

    keep = [name for name in (*axes_table.names(), "toward_swing") if name in point_mass]
    keep += [c for c in groups if c not in keep]
    missing = [c for c in keep if c not in rigid]
    if missing:
        raise ValueError(f"the sweeps hold different pushes: the {na} table has the push "
                         f"column(s) {', '.join(missing)}, the {nb} table does not")
    a = point_mass[IDENTITY + keep + ["fell"]].rename(columns={"fell": "fell_point_mass"})
    b = rigid[IDENTITY + keep + ["fell", "criterion"]].rename(
        columns={"fell": "fell_rigid", "criterion": "criterion_rigid",
                 **{c: f"{c}__rigid" for c in keep}})
    df = a.merge(b, on=IDENTITY, how="inner", validate="one_to_one")
    if len(df) != len(point_mass) or len(df) != len(rigid):
        raise ValueError(f"the sweeps hold different scenarios ({len(point_mass)} {na} rows, "
                         f"{len(rigid)} {nb} rows, {len(df)} in common)")
    for c in keep:
        x, y = df[c].to_numpy(), df[f"{c}__rigid"].to_numpy()
        if x.dtype.kind in "fiu" and y.dtype.kind in "fiu":
            same = np.isclose(x.astype(float), y.astype(float), rtol=PUSH_RTOL, atol=0.0,
                              equal_nan=True)  # a sensitivity gain column is NaN off its setting
        else:
            same = x.astype(str) == y.astype(str)
        if not same.all():
            i = int(np.argmax(~same))
            row = df.iloc[i]
            raise ValueError(
                f"the sweeps hold different pushes: {c} = {x[i]!r} in the {na} table and "
                f"{y[i]!r} in the {nb} table at method {row['method']}, scenario "
                f"{row['scenario']}, replica {row['replica']} ({int((~same).sum())} of "
                f"{len(df)} rows differ); run the same sweep config with both backends")
    df = df.drop(columns=[f"{c}__rigid" for c in keep])
    df["agree"] = df["fell_point_mass"] == df["fell_rigid"]
    df["category"] = (~df["fell_point_mass"]).astype(int) * 2 + (~df["fell_rigid"]).astype(int)
    return df


def load_labels(folder: Path) -> pd.DataFrame:
    """A sweep's labels for the gap: its result rows (scenarios mode) or, in cells mode, one
    row per cell (:func:`lipmjax.sweep.report.cells_as_rows`: fell where any replica fell)."""

    folder = Path(folder)
    if (folder / "results.parquet").exists() or not (folder / "cells.parquet").exists():
        return read_table(folder, "results.parquet")
    return cells_as_rows(read_table(folder, "cells.parquet"))


def gap_summary(df: pd.DataFrame, names: dict[int, str] = CATEGORIES) -> dict:
    """``gap_summary.json`` of a :func:`gap_table`: per method the share of its rows whose
    labels agree, their count and the count of each category (named by ``names``); and
    "all": the share over every row."""
    summary = {m: {"agree": float(g["agree"].mean()), "n": int(len(g)),
                   **{names[k]: int((g["category"] == k).sum()) for k in names}}
               for m, g in df.groupby("method")}
    summary["all"] = {"agree": float(df["agree"].mean()), "n": int(len(df))}
    return summary


def _plain(value):
    """A table value as JSON and text take it (NumPy scalars as Python ones)."""
    return value.item() if hasattr(value, "item") else value


def split_groups(df: pd.DataFrame, groups: list[str]) -> list[tuple[dict, pd.DataFrame]]:
    """``[(where, rows)]``: one entry per combination of the ``groups`` columns' values present
    in ``df`` (NaN values, a sensitivity gain off its setting, are left out of ``where``); one
    entry ``({}, df)`` without groups."""
    if not groups:
        return [({}, df)]
    out = []
    for key, rows in df.groupby(groups, sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        where = {c: _plain(v) for c, v in zip(groups, key) if not pd.isna(v)}
        out.append((where, rows))
    return out


def where_text(where: dict) -> str:
    """``landing.target=icp, direction=toward_swing``; "" for no group."""
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in where.items())


def write_gap(point_mass_dir: Path, rigid_dir: Path, out: Path, log=print,
              draw: Drawer | None = None) -> dict:
    """``gap.parquet``, ``gap_summary.json``, the gap maps and the agreement figure of two
    sweep folders of the same config on two backends. Without group axes (:func:`group_axes`)
    the summary is per method and "all"; with them it also holds ``groups``, one entry per
    value of the group axes (its ``where`` and the same per-method numbers), and each map is
    drawn per value (file stems ``gap_{x}_{strength}_{axis}{value}``, as ``lipmjax sweep`` names
    its ``where`` maps); one agreement figure, ``agreement``, draws a line per method and value.
    The figures are :class:`~lipmjax.io.jobs.Figure` jobs drawn by ``draw`` (PNG and PDF; the
    command line passes :func:`lipmjax.viz.figure_pool.draw`; without a drawer they are not
    drawn). Returns the summary."""

    pm = load_labels(point_mass_dir)
    rb = load_labels(rigid_dir)
    manifest_file = Path(point_mass_dir) / "manifest.json"
    manifest = json.loads(manifest_file.read_text()) if manifest_file.exists() else {}
    groups = group_axes(manifest, pm)
    rigid_file = Path(rigid_dir) / "manifest.json"
    rigid_sweep = (json.loads(rigid_file.read_text()).get("config", {}).get("sweep", {})
                   if rigid_file.exists() else {})
    switches = switches_text(rigid_sweep)
    rigid_note = "rigid body: " + ", ".join(switches) if switches else ""
    df = gap_table(pm, rb, groups)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    df.to_parquet(out / "gap.parquet", index=False)
    summary = gap_summary(df)
    parts = split_groups(df, groups)
    if groups:
        summary["groups"] = [{"where": where, **gap_summary(rows)} for where, rows in parts]
    (out / "gap_summary.json").write_text(json.dumps(summary, indent=1))
    strength = "impulse" if pm["impulse"].nunique() <= pm["magnitude"].nunique() else "magnitude"
    onset = axes_table.axis_for(axes_table.TIMING, df.columns)
    methods = sorted(df["method"].unique())
    # a map over each timing axis the sweeps vary; where they vary neither, the map over the
    # one duration (a single column), so that every gap has a map; each skip says why
    xs = [x for x in ("duration", onset) if df[x].nunique() > 1]
    for x in ("duration", onset):
        if x not in xs:
            log(f"gap map {x} x {strength}: not drawn, the sweeps have one {x} "
                f"({df[x].iloc[0]:g} {axes_table.AXES[x].unit})"
                + ("" if xs else "; drawn over duration as one column instead"))
    if groups:
        log(f"gap maps per value of {', '.join(groups)} ({len(parts)} groups)")
    jobs = []
    for where, rows in parts:
        tag = "".join(f"_{k}{v}" for k, v in where.items())
        for x in xs or ["duration"]:
            jobs.append(Figure("plot_gap", (rows, x, strength, methods, CATEGORIES),
                               {"where": "; ".join(t for t in (where_text(where), rigid_note) if t)},
                               f"gap_{x}_{strength}{tag}"))
    agree_xs = [x for x in ("duration", onset, strength) if df[x].nunique() > 1]
    if agree_xs:  # one figure: a line per method and group value, to compare them
        label = "gap_group" if groups else None
        labelled = (pd.concat([rows.assign(gap_group=where_text(w)) for w, rows in parts])
                    if groups else df)
        jobs.append(Figure("plot_agreement", (labelled, agree_xs, methods, label), {},
                           "agreement"))
    if draw is not None:
        draw(jobs, out, ["png", "pdf"])
    else:
        log(f"{len(jobs)} gap figures not drawn: no drawer passed (the command line passes "
            "lipmjax.viz.figure_pool.draw)")
    log(f"point mass: {point_mass_dir}; rigid body: {rigid_dir}")
    for m, s in summary.items():
        if m != "groups":
            log(f"{m:>9}: point-mass and rigid-body labels agree on {s['agree']:.1%} of {s['n']}")
    for entry in summary.get("groups", []):
        for m, s in entry.items():
            if m != "where":
                log(f"{where_text(entry['where'])}: {m:>9}: labels agree on {s['agree']:.1%} of "
                    f"{s['n']}")
    return summary
