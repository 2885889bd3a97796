"""The fair comparison's tables (docs/results.md, "Both methods tuned") from the sweeps of the
default and tuned gains, and the optimisers' convergence figure.

    PYTHONPATH=. python docs/scripts/tune_compare.py RESULTS_DIR TUNE_DIR OUT_DIR

RESULTS_DIR holds the sweeps ``{paper,default}_{icp,regulator_zmp}_{before,after}`` (sweeps
tune_compare.toml and default.toml, docs/results.md gives the commands); TUNE_DIR the tuning
runs ``icp_cmaes``, ``reg_cmaes``, ``icp_gradient``, ``icp_random`` (sweeps/tune_icp.toml,
tune_regulator.toml). Writes OUT_DIR/compare.json and OUT_DIR/convergence_icp.png and prints
the markdown tables. No JAX.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd


def recoverable_impulse(df: pd.DataFrame) -> pd.DataFrame:
    """Per (method, duration, onset_phase) cell: the largest impulse of the grid below which
    every impulse was recovered (results.md's definition)."""
    rows = []
    for (method, dur, phase), cell in df.groupby(["method", "duration", "onset_phase"]):
        cell = cell.sort_values("impulse")
        fell = cell["fell"].to_numpy()
        imp = cell["impulse"].to_numpy()
        first = np.argmax(fell) if fell.any() else len(fell)
        rows.append({"method": method, "duration": dur, "onset_phase": phase,
                     "recoverable": float(imp[first - 1]) if first > 0 else 0.0})
    return pd.DataFrame(rows)


def summarize(path: Path) -> dict:
    df = pd.read_parquet(path / "results.parquet")
    manifest = json.loads((path / "manifest.json").read_text())
    out = {}
    rec = recoverable_impulse(df)
    for method, part in df.groupby("method"):
        r = rec[rec["method"] == method]
        cap = manifest["capture"][method]
        phases = np.asarray(cap["onset_phase"])
        one = dict(zip(phases.round(6), cap["impulse_1step"]))
        inf = dict(zip(phases.round(6), cap["impulse_inf"]))
        per_onset = r.groupby("onset_phase")["recoverable"].mean()
        ratio1 = [v / one[round(p, 6)] for p, v in per_onset.items() if one[round(p, 6)] > 0]
        ratio_inf = [v / inf[round(p, 6)] for p, v in per_onset.items()]
        out[method] = {"no_fall": float((~part["fell"]).mean()), "scenarios": len(part),
                       "mean_recoverable_impulse": float(r["recoverable"].mean()),
                       "of_one_step_limit": float(np.mean(ratio1)),
                       "of_any_step_limit": float(np.mean(ratio_inf)),
                       "per_onset": {f"{p:.4f}": float(v) for p, v in per_onset.items()},
                       "one_step_limit": cap["impulse_1step"], "any_step_limit": cap["impulse_inf"]}
    return out


def onset_figure(table: dict, path: Path) -> None:
    """Mean largest recoverable impulse per onset (paper grid), before and after tuning, with
    each method's one-step and any-step capture limits of that onset."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, landing in zip(axes, ("icp", "regulator_zmp")):
        for i, method in enumerate(("previous", "proposed")):
            for when, style in (("before", ":"), ("after", "-")):
                res = table.get(f"paper/{landing}/{when}", {}).get(method)
                if not res:
                    continue
                phases = [float(p) for p in res["per_onset"]]
                ax.plot(phases, list(res["per_onset"].values()), style, color=f"C{i}",
                        marker="o" if when == "after" else None, ms=3,
                        label=f"{method}, {'tuned' if when == 'after' else 'default'}")
            res = table.get(f"paper/{landing}/after", {}).get(method)
            if res:
                phases = sorted(float(p) for p in res["per_onset"])
                ax.plot(phases, res["one_step_limit"], "--", color=f"C{i}", lw=0.8,
                        label=f"{method}: one-step limit")
        ax.set_title(f"landing {landing} (paper grid, 6 s)", fontsize=10)
        ax.set_xlabel("push onset [phase of the step cycle]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("mean largest recoverable impulse [N s]")
    axes[1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(results: str, tune: str, out: str) -> int:
    results, tune, out = Path(results), Path(tune), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = {}
    for grid in ("paper", "default"):
        for landing in ("icp", "regulator_zmp"):
            for when in ("before", "after"):
                d = results / f"{grid}_{landing}_{when}"
                if (d / "results.parquet").is_file():
                    table[f"{grid}/{landing}/{when}"] = summarize(d)
    runs = {}
    for name in ("icp_cmaes", "reg_cmaes", "icp_gradient", "icp_random"):
        for method in ("previous", "proposed"):
            f = tune / name / method / "tuned.json"
            if f.is_file():
                res = json.loads(f.read_text())
                res.pop("config", None)
                runs[f"{name}/{method}"] = res
    (out / "compare.json").write_text(json.dumps({"maps": table, "tuning": runs}, indent=1) + "\n")

    print("| landing | method | gains (tuned) | held-out before -> after | paper grid before -> after "
          "| default grid before -> after | mean recoverable impulse (paper grid) before -> after "
          "| of the one-step / any-step limit, before -> after |")
    print("|---|---|---|---|---|---|---|---|")
    for landing, tag in (("icp", "icp_cmaes"), ("regulator_zmp", "reg_cmaes")):
        for method in ("previous", "proposed"):
            res = runs.get(f"{tag}/{method}")
            pb, pa = (table.get(f"paper/{landing}/{w}", {}).get(method) for w in ("before", "after"))
            db, da = (table.get(f"default/{landing}/{w}", {}).get(method) for w in ("before", "after"))
            gains = ", ".join(f"{k.split('.')[1]} {v:.4g}" for k, v in res["gains"].items()) if res else "-"
            held = f"{100 * res['heldout_before']:.1f} -> {100 * res['heldout_after']:.1f} %" if res else "-"

            def frac(a, b):
                return f"{100 * a['no_fall']:.1f} -> {100 * b['no_fall']:.1f} %" if a and b else "-"

            imp = (f"{pb['mean_recoverable_impulse']:.2f} -> {pa['mean_recoverable_impulse']:.2f} N s"
                   if pb and pa else "-")
            lim = (f"{100 * pb['of_one_step_limit']:.0f} -> {100 * pa['of_one_step_limit']:.0f} % / "
                   f"{100 * pb['of_any_step_limit']:.0f} -> {100 * pa['of_any_step_limit']:.0f} %"
                   if pb and pa else "-")
            print(f"| {landing} | {method} | {gains} | {held} | {frac(pb, pa)} | {frac(db, da)} "
                  f"| {imp} | {lim} |")

    onset_figure(table, out / "recoverable_by_onset.png")
    hist = {}
    for name, label in (("icp_gradient", "gradient"), ("icp_cmaes", "cmaes"),
                        ("icp_random", "random")):
        for method in ("previous", "proposed"):
            f = tune / name / method / "history.parquet"
            if f.is_file():
                hist[f"{method}, {label}"] = pd.read_parquet(f)
    if hist:
        from lipmjax.viz.tune_plot import convergence

        convergence(hist, out / "convergence_icp.png",
                    title="tune_icp.toml: best training no-fall fraction at equal rollouts")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
