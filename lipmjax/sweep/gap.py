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

from lipmjax.sweep import axes as axes_table

IDENTITY = ["method", "scenario", "replica"]
CATEGORIES = {0: "both fall", 1: "only rigid body recovers", 2: "only point mass recovers",
              3: "both recover"}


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
    if Path(point_mass_dir).resolve() == Path(rigid_dir).resolve():
        raise ValueError(f"POINT_MASS_DIR and RIGID_DIR are the same folder '{point_mass_dir}': "
                         "the gap compares a point-mass sweep with the same sweep run with "
                         "sweep.backend = mjx")
    if (pm, rb) == ("mjx", "point_mass"):
        raise ValueError(f"{which}: swapped; give the point-mass sweep first: lipmjax gap "
                         f"{rigid_dir} {point_mass_dir} --out ...")
    if (pm, rb) != ("point_mass", "mjx"):
        raise ValueError(f"{which}: the gap needs a point-mass sweep (sweep.backend = "
                         "point_mass) first and the same sweep with sweep.backend = mjx second")
    modes = [m.get("table", "scenarios") for m in (pm_manifest, rb_manifest)]
    if modes[0] != modes[1]:
        raise ValueError(f"POINT_MASS_DIR '{point_mass_dir}' holds table = '{modes[0]}', RIGID_DIR "
                         f"'{rigid_dir}' table = '{modes[1]}': compare two sweeps of the same "
                         "table mode (a cells table's label is 'any replica fell')")
    replicas = [m.get("config", {}).get("sweep", {}).get("replicas", 1)
                for m in (pm_manifest, rb_manifest)]
    if replicas[0] != replicas[1]:
        raise ValueError(f"POINT_MASS_DIR '{point_mass_dir}' has sweep.replicas = {replicas[0]}, "
                         f"RIGID_DIR '{rigid_dir}' {replicas[1]}: the sweeps must hold the same "
                         "pushes")


def group_axes(manifest: dict, table: pd.DataFrame) -> list[str]:
    """The swept axes the gap maps do not plot, in the config's order: ``direction`` and every
    parameter axis (e.g. ``landing.target``) and sensitivity setting (``varied`` and its gains)
    of the sweep whose manifest is ``manifest``, where ``table`` holds more than one value of
    it. The gap is reported per value (per combination) of these."""
    cfg = manifest.get("config", {})
    gains = list((cfg.get("sensitivity") or {}).get("gains") or {})
    names = ["direction", *(a for a in cfg.get("axes", {}) if a not in axes_table.PUSH_AXES),
             *(["varied", *gains] if gains else [])]
    return [c for c in dict.fromkeys(names)
            if c in table and table[c].nunique(dropna=False) > 1]


def gap_table(point_mass: pd.DataFrame, rigid: pd.DataFrame,
              groups: list[str] = ()) -> pd.DataFrame:
    """Join the two tables; ``agree`` and a 4-way ``category`` per scenario. The tables must
    hold the same pushes: every push column (magnitude, impulse, duration, onset, onset_phase,
    direction, toward_swing) and every column of ``groups`` (:func:`group_axes`) of one is a
    column of the other, with equal values row by row (within :data:`PUSH_RTOL`); else
    ValueError naming the first differing row. The ``groups`` columns are kept."""
    import numpy as np

    keep = [name for name in (*axes_table.PUSH_AXES, "toward_swing") if name in point_mass]
    keep += [c for c in groups if c not in keep]
    missing = [c for c in keep if c not in rigid]
    if missing:
        raise ValueError(f"the sweeps hold different pushes: the point-mass table has the push "
                         f"column(s) {', '.join(missing)}, the rigid-body table does not")
    a = point_mass[IDENTITY + keep + ["fell"]].rename(columns={"fell": "fell_point_mass"})
    b = rigid[IDENTITY + keep + ["fell", "criterion"]].rename(
        columns={"fell": "fell_rigid", "criterion": "criterion_rigid",
                 **{c: f"{c}__rigid" for c in keep}})
    df = a.merge(b, on=IDENTITY, how="inner", validate="one_to_one")
    if len(df) != len(point_mass) or len(df) != len(rigid):
        raise ValueError(f"the sweeps hold different scenarios ({len(point_mass)} point-mass rows, "
                         f"{len(rigid)} rigid-body rows, {len(df)} in common)")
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
                f"the sweeps hold different pushes: {c} = {x[i]!r} in the point-mass table and "
                f"{y[i]!r} in the rigid-body table at method {row['method']}, scenario "
                f"{row['scenario']}, replica {row['replica']} ({int((~same).sum())} of "
                f"{len(df)} rows differ); run the same sweep config with both backends")
    df = df.drop(columns=[f"{c}__rigid" for c in keep])
    df["agree"] = df["fell_point_mass"] == df["fell_rigid"]
    df["category"] = (~df["fell_point_mass"]).astype(int) * 2 + (~df["fell_rigid"]).astype(int)
    return df


def load_labels(folder: Path) -> pd.DataFrame:
    """A sweep's labels for the gap: its result rows (scenarios mode) or, in cells mode, one
    row per cell (:func:`lipmjax.sweep.report.cells_as_rows`: fell where any replica fell)."""
    from lipmjax.sweep.report import cells_as_rows, read_table

    folder = Path(folder)
    if (folder / "results.parquet").exists() or not (folder / "cells.parquet").exists():
        return read_table(folder, "results.parquet")
    return cells_as_rows(read_table(folder, "cells.parquet"))


def _stats(df: pd.DataFrame) -> dict:
    """Per method (and "all"): agreement, rows and the four label combinations."""
    out = {m: {"agree": float(g["agree"].mean()), "n": int(len(g)),
               **{CATEGORIES[k]: int((g["category"] == k).sum()) for k in CATEGORIES}}
           for m, g in df.groupby("method")}
    out["all"] = {"agree": float(df["agree"].mean()), "n": int(len(df))}
    return out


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


def write_gap(point_mass_dir: Path, rigid_dir: Path, out: Path, log=print) -> dict:
    """``gap.parquet``, ``gap_summary.json``, the gap maps and the agreement figure of two
    sweep folders. Without group axes (:func:`group_axes`) the summary is per method and
    "all"; with them it also holds ``groups``, one entry per value of the group axes (its
    ``where`` and the same per-method numbers), and each map and the agreement figure are drawn
    per value (file stems ``gap_{x}_{strength}_{axis}{value}``, as ``lipmjax sweep`` names its
    ``where`` maps); one agreement figure, ``agreement``, draws a line per method and value."""
    from lipmjax import plotting

    pm = load_labels(point_mass_dir)
    rb = load_labels(rigid_dir)
    manifest_file = Path(point_mass_dir) / "manifest.json"
    manifest = json.loads(manifest_file.read_text()) if manifest_file.exists() else {}
    groups = group_axes(manifest, pm)
    df = gap_table(pm, rb, groups)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    df.to_parquet(out / "gap.parquet", index=False)
    summary = _stats(df)
    parts = split_groups(df, groups)
    if groups:
        summary["groups"] = [{"where": where, **_stats(rows)} for where, rows in parts]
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

    def save(fig, stem):
        for ext in ("png", "pdf"):
            fig.savefig(out / f"{stem}.{ext}", dpi=130)
        plotting.plt.close(fig)

    for where, rows in parts:
        tag = "".join(f"_{k}{v}" for k, v in where.items())
        title = plotting.GAP_TITLE + (f"; {where_text(where)}" if where else "")
        for x in xs or ["duration"]:
            save(plotting.plot_gap(rows, x, strength, methods, CATEGORIES, title),
                 f"gap_{x}_{strength}{tag}")
    agree_xs = [x for x in ("duration", onset, strength) if df[x].nunique() > 1]
    if agree_xs:  # one figure: a line per method and group value, to compare them
        label = "gap_group" if groups else None
        labelled = (pd.concat([rows.assign(gap_group=where_text(w)) for w, rows in parts])
                    if groups else df)
        save(plotting.plot_agreement(labelled, agree_xs, methods, label), "agreement")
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
