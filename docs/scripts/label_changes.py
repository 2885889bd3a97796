"""Which labels change between two sweeps of the same pushes, by method and landing rule: e.g.
the rigid body with its limits off and on (sweeps/mjx_paper.toml, sweeps/mjx_paper_limits.toml),
or default and tuned gains (mjx_paper's rows of a rule against sweeps/mjx_tuned.toml). Rows are
matched on (method, landing.target, impulse or magnitude, duration, onset_phase or onset); the
AFTER sweep may hold a subset of BEFORE's rules (a one-rule run). Prints a markdown table and
writes JSON (counts, the criteria of the falls in AFTER, how far the matched pushes' absolute
onsets differ, and the changed rows) to --out. Either side may also be a labels table (a
``.parquet`` file with those columns, e.g. docs/maps/mjx_paper/rigid_labels.parquet, the
committed labels of sweeps/mjx_paper.toml), so that a committed run compares without rerunning it.

    PYTHONPATH=. python docs/scripts/label_changes.py results/mjx_paper results/mjx_paper_limits \
        --out docs/maps/mjx_paper_limits/label_changes.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd


def load(folder: Path) -> tuple[pd.DataFrame, dict | None]:
    if folder.is_file():  # a labels table: one replica, no manifest
        df = pd.read_parquet(folder)
        for c in ("method", "landing.target"):
            df[c] = df[c].astype(str)
        return df.assign(replica=df["replica"] if "replica" in df else 0), None
    df = pd.read_parquet(folder / "results.parquet")
    if "landing.target" not in df:  # a sweep without the axis ran the default rule
        cfg = json.loads((folder / "manifest.json").read_text())["config"]
        df["landing.target"] = cfg["params"].get("landing.target", "icp")
    return df, json.loads((folder / "manifest.json").read_text())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    (a, ma), (b, mb) = load(args.before), load(args.after)
    ma = ma or mb
    if ma is None:
        sys.exit("label_changes: one of the two must be a sweep's folder (its manifest names the axes)")
    strength = "impulse" if "impulse" in ma["config"]["axes"] else "magnitude"
    timing = "onset_phase" if "onset_phase" in ma["config"]["axes"] else "onset"
    key = ["method", "landing.target", strength, "duration", timing, "replica"]
    onset = "onset_applied" if "onset_applied" in a else "onset"
    cols = key + ["fell", "criterion", onset] + (["steps"] if "steps" in a and "steps" in b else [])
    a = a[a["landing.target"].isin(b["landing.target"].unique())]
    df = a[cols].merge(b[cols], on=key, suffixes=("_before", "_after"), validate="one_to_one")
    if len(df) != len(b):
        sys.exit(f"{args.after}: {len(b)} rows, {len(df)} matched in {args.before} on {key}: "
                 "give sweeps of the same pushes")
    shift = (df[f"{onset}_after"] - df[f"{onset}_before"]).abs()
    out = {"before": str(args.before), "after": str(args.after), "rows": len(df),
           "max_onset_shift_s": float(shift.max()), "groups": []}
    print(f"{args.before} -> {args.after}: {len(df)} matched rows "
          f"(absolute onsets differ by at most {shift.max():.4f} s)\n")
    print("| method | landing rule | pushes | no-fall before | after | stand -> fall | "
          "fall -> stand | criteria of the falls after |\n|---|---|---|---|---|---|---|---|")
    for (method, rule), g in df.groupby(["method", "landing.target"]):
        ok_b, ok_a = ~g["fell_before"], ~g["fell_after"]
        crit = g.loc[g["fell_after"], "criterion_after"].value_counts().to_dict()
        both = ok_b & ok_a
        row = {"method": method, "landing.target": rule, "n": len(g),
               "no_fall_before": int(ok_b.sum()), "no_fall_after": int(ok_a.sum()),
               "stand_to_fall": int((ok_b & ~ok_a).sum()),
               "fall_to_stand": int((~ok_b & ok_a).sum()),
               "criteria_after": {str(k): int(v) for k, v in crit.items()},
               "criterion_changed_in_common_falls": int(
                   (g["fell_before"] & g["fell_after"]
                    & (g["criterion_before"] != g["criterion_after"])).sum()),
               "steps_changed_in_common_recoveries": (
                   int((both & (g["steps_before"] != g["steps_after"])).sum())
                   if "steps_before" in g else None)}
        out["groups"].append(row)
        print(f"| {method} | {rule} | {len(g)} | {ok_b.sum()} ({100 * ok_b.mean():.1f} %) | "
              f"{ok_a.sum()} ({100 * ok_a.mean():.1f} %) | {row['stand_to_fall']} | "
              f"{row['fall_to_stand']} | "
              f"{', '.join(f'{k} {v}' for k, v in sorted(row['criteria_after'].items()))} |")
    changed = df[df["fell_before"] != df["fell_after"]]
    out["changed"] = json.loads(changed.to_json(orient="records"))
    by = changed.groupby(["method", "landing.target", "duration"]).size()
    print("\nchanged labels by duration:", {"/".join(map(str, k)): int(v) for k, v in by.items()})
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(out, indent=1, default=lambda v: np.asarray(v).tolist()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
