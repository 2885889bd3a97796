"""The robot's push-recovery boundary against the calibrated point mass's, averaged over onset
phase: one panel per method and landing rule, the robot's no-fall fraction per impulse x
duration cell (averaged over the 32 onset phases) as the colour, and the 50 % boundaries of the
robot (black) and of the point mass (dashed). The point mass's labels are a sweep's result
rows (``lipmjax sweep sweeps/mjx_paper.toml --set sweep.backend=point_mass --params FILE``);
the robot's, the committed labels of ``sweeps/mjx_paper.toml``.

    PYTHONPATH=. python docs/scripts/stand_in_boundaries.py results/pm_averaged \\
        --out docs/maps/mjx_paper/calibration_averaged/boundaries.png

It prints, per method and rule, the share of the robot's pushes whose label the point mass's
cell (fall share >= 0.5: falls) predicts, on every push and on the held-out (odd) onset phases.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
LABELS = ROOT / "docs/maps/mjx_paper/rigid_labels.parquet"
CELL = ["method", "landing.target", "impulse", "duration"]
RULES = {"icp": "paper's rule (icp)", "regulator_zmp": "pedi2's rule (regulator_zmp)"}


def cell_fall_shares(rows: pd.DataFrame) -> pd.DataFrame:
    """Each impulse x duration cell's share of falls over its onset phases, per method and rule
    (the map's no-fall fraction is one minus it)."""
    d = rows.assign(**{k: rows[k].astype(str) for k in ("method", "landing.target")})
    d = d.assign(impulse=d["impulse"].round(6), duration=d["duration"].round(6))
    return d.groupby(CELL)["fell"].mean().rename("fall_share").reset_index()


def stand_in_agreement(rigid: pd.DataFrame, pm_cells: pd.DataFrame) -> pd.DataFrame:
    """Per method and rule: the share of the robot's pushes whose label the point mass's cell
    predicts (falls where its fall share is >= 0.5), over all pushes and over the odd onset
    phases (the calibration's held-out ones)."""
    cells = cell_fall_shares(rigid.assign(fell=rigid["fell"])).rename(
        columns={"fall_share": "rigid_share"})
    r = rigid.assign(**{k: rigid[k].astype(str) for k in ("method", "landing.target")})
    r = r.assign(impulse=r["impulse"].round(6), duration=r["duration"].round(6),
                 onset_phase=r["onset_phase"].round(6))
    both = r.merge(pm_cells, on=CELL, validate="many_to_one").merge(cells, on=CELL)
    phases = np.sort(both["onset_phase"].unique())
    both["held"] = both["onset_phase"].isin(phases[1::2])
    both["right"] = (both["fall_share"] >= 0.5) == both["fell"].astype(bool)
    return both.groupby(["method", "landing.target"]).apply(
        lambda g: pd.Series({"all": g["right"].mean(), "held_out": g.loc[g["held"], "right"].mean()}),
        include_groups=False).reset_index()


def _grid(cells: pd.DataFrame, method: str, rule: str) -> pd.DataFrame:
    """One method and rule's fall shares as an impulse x duration table."""
    one = cells[(cells["method"] == method) & (cells["landing.target"] == rule)]
    return one.pivot(index="impulse", columns="duration", values="fall_share")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("point_mass", type=Path, nargs="+",
                    help="the point mass sweep's output folder (several: their rows together, "
                    "e.g. one sweep per method and rule)")
    ap.add_argument("--labels", type=Path, default=LABELS)
    ap.add_argument("--out", type=Path, required=True, help="the figure (PNG, PDF or SVG)")
    args = ap.parse_args(argv)
    for folder in args.point_mass:
        if not (folder / "results.parquet").exists():
            ap.error(f"point_mass {str(folder)!r}: no results.parquet there (a finished "
                     "'lipmjax sweep ... --set sweep.backend=point_mass' output folder)")
    if not args.labels.exists():
        ap.error(f"--labels {str(args.labels)!r}: no such file")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rigid = pd.read_parquet(args.labels)
    pm = cell_fall_shares(pd.concat([pd.read_parquet(folder / "results.parquet")
                                     for folder in args.point_mass], ignore_index=True))
    robot = cell_fall_shares(rigid)
    table = stand_in_agreement(rigid, pm)
    groups = list(table[["method", "landing.target"]].itertuples(index=False, name=None))
    fig, axes = plt.subplots(1, len(groups), figsize=(4.2 * len(groups), 4.4), squeeze=False)
    for ax, (method, rule), row in zip(axes[0], groups, table.itertuples()):
        r = _grid(robot, method, rule)
        p = _grid(pm, method, rule).loc[r.index, r.columns]
        x, y = np.arange(len(r.columns)), r.index.to_numpy()
        mesh = ax.pcolormesh(x, y, 1.0 - r.to_numpy(), cmap="RdYlGn", vmin=0, vmax=1,
                             shading="nearest")
        ax.contour(x, y, 1.0 - r.to_numpy(), levels=[0.5], colors="k", linewidths=1.8)
        ax.contour(x, y, 1.0 - p.to_numpy(), levels=[0.5], colors="tab:blue", linewidths=1.8,
                   linestyles="--")
        ax.set_xticks(x, [f"{v:g}" for v in r.columns])
        ax.set_xlabel("push duration [s]")
        ax.set_ylabel("push impulse [N s]")
        ax.set_title(f"{method}, {RULES.get(rule, rule)}\npredicts {row.all:.1%} of the robot's labels "
                     f"({row.held_out:.1%} held out)", fontsize=9)
    fig.subplots_adjust(bottom=0.22, top=0.74, left=0.05, right=0.9, wspace=0.35)
    fig.colorbar(mesh, cax=fig.add_axes((0.92, 0.22, 0.01, 0.52)),
                 label="robot's no-fall fraction\n(over onset phases)")
    from matplotlib.lines import Line2D

    fig.legend([Line2D([], [], color="k", lw=1.8), Line2D([], [], color="tab:blue", lw=1.8, ls="--")],
               ["robot (MJX): 50 % no-fall boundary", "calibrated point mass: 50 % boundary"],
               loc="lower center", ncol=2, frameon=False, fontsize=9)
    labels = args.labels.resolve()
    shown = labels.relative_to(ROOT) if labels.is_relative_to(ROOT) else labels
    fig.suptitle("The robot's boundary and the calibrated point mass's, averaged over onset "
                 f"phase\n(robot: {shown}; point mass: "
                 f"{', '.join(p.name for p in args.point_mass)})", fontsize=10)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(table.to_string(index=False, float_format=lambda v: f"{100 * v:.1f} %"))
    print(f"pooled (the groups have equal pushes): {100 * table['all'].mean():.2f} % of all, "
          f"{100 * table['held_out'].mean():.2f} % of the held-out")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
