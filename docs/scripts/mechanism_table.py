"""The table "agreement before / after each isolated mechanism" of docs/results.md ("What
decides the gap"): label agreement between the point mass and the rigid body on the pushes of
``benchmarks/mjx_mechanisms.py`` (one landing rule, every n-th onset phase), with one mechanism
switched on the point mass's side (the labels ``docs/scripts/calibrate_point_mass.py
--labels-out`` wrote) or switched off on the rigid side (the variants of
``benchmarks/mjx_mechanisms.py``).

    PYTHONPATH=. python docs/scripts/mechanism_table.py --rigid results/mjx_mech \
        --point-mass results/pm_labels --out docs/maps/mjx_paper/mechanisms.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

KEYS = ["method", "landing.target", "impulse", "duration", "onset_phase"]


def agree(a: pd.DataFrame, b: pd.DataFrame) -> dict:
    both = a[KEYS + ["fell"]].merge(b[KEYS + ["fell"]], on=KEYS, suffixes=("_a", "_b"),
                                    validate="one_to_one")
    same = both["fell_a"].astype(bool) == both["fell_b"].astype(bool)
    out = {"pushes": len(both), "agreement": float(same.mean()),
           "pm_stands_rigid_falls": int((~both["fell_a"].astype(bool) & both["fell_b"]).sum()),
           "pm_falls_rigid_stands": int((both["fell_a"].astype(bool) & ~both["fell_b"]).sum())}
    for method, g in both.groupby("method"):
        out[method] = float((g["fell_a"].astype(bool) == g["fell_b"].astype(bool)).mean())
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rigid", type=Path, required=True, help="benchmarks/mjx_mechanisms.py --out")
    ap.add_argument("--point-mass", type=Path, required=True,
                    help="calibrate_point_mass.py --labels-out")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)

    if (args.rigid / "base.parquet").exists():  # the default rigid body, rerun with the variants
        base = pd.read_parquet(args.rigid / "base.parquet")
    else:  # the labels the sweep stored for the same pushes
        base = pd.read_parquet(next(iter(sorted(args.rigid.glob("*.parquet")))))
        base["fell"] = base["stored_fell"]
    base["method"] = base["method"].astype(str)
    base["landing.target"] = base["landing.target"].astype(str)
    pm = {}
    for f in sorted(args.point_mass.glob("*.parquet")):
        t = pd.read_parquet(f)
        t["method"] = t["method"].astype(str)
        t["landing.target"] = t["landing.target"].astype(str)
        pm[f.stem] = t.merge(base[KEYS], on=KEYS)  # the variants' pushes only
    rows = {}
    default = pm["default_point_mass"]
    rows["point mass: default | rigid: default"] = agree(default, base)
    for name, t in pm.items():
        if name != "default_point_mass":
            rows[f"point mass: {name.replace('_', ' ')} | rigid: default"] = agree(t, base)
    for f in sorted(args.rigid.glob("*.parquet")):
        if f.stem != "base":
            t = pd.read_parquet(f)
            t["method"] = t["method"].astype(str)
            t["landing.target"] = t["landing.target"].astype(str)
            rows[f"point mass: default | rigid: {f.stem}"] = agree(default, t)
    print("| point mass | rigid body | pushes | agreement | previous | proposed | "
          "PM stands, rigid falls | PM falls, rigid stands |")
    print("|---|---|---|---|---|---|---|---|")
    for name, r in rows.items():
        a, b = (s.split(": ", 1)[1] for s in name.split(" | "))
        print(f"| {a} | {b} | {r['pushes']} | {100 * r['agreement']:.1f} % | "
              f"{100 * r['previous']:.1f} % | {100 * r['proposed']:.1f} % | "
              f"{r['pm_stands_rigid_falls']} | {r['pm_falls_rigid_stands']} |")
    if args.out:
        args.out.write_text(json.dumps({"argv": sys.argv, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
