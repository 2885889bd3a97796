"""The convergence figure of tuning runs: best feasible training score against rollouts, one
line per run (optimiser). Takes history DataFrames (``history.parquet``); no JAX."""

from __future__ import annotations

import numpy as np
import pandas as pd


def best_so_far(history: pd.DataFrame) -> pd.DataFrame:
    """(rollouts, best feasible hard training no-fall fraction so far), one row per record."""
    h = history.sort_values("rollouts", kind="stable")
    score = np.where(h["feasible"].to_numpy(), h["score"].to_numpy(np.float64), -np.inf)
    best = np.maximum.accumulate(score)
    return pd.DataFrame({"rollouts": h["rollouts"].to_numpy(), "best": best})


def convergence(histories: dict[str, pd.DataFrame], path, title: str = "") -> None:
    """Write the convergence plot of ``histories`` (label -> history) to ``path``. Labels
    "PANEL, LINE" (e.g. "proposed, cmaes") get one panel per PANEL, one colour per LINE."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    split = {k: (k.split(", ", 1) if ", " in k else ("", k)) for k in histories}
    panels = list(dict.fromkeys(p for p, _ in split.values()))
    lines = list(dict.fromkeys(line for _, line in split.values()))
    colours = {line: f"C{i}" for i, line in enumerate(lines)}
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels) + 1.0, 3.8),
                             squeeze=False)
    for ax, panel in zip(axes[0], panels):
        for label, h in histories.items():
            p, line = split[label]
            if p != panel:
                continue
            b = best_so_far(h)
            ok = np.isfinite(b["best"].to_numpy())
            ax.step(b["rollouts"][ok], 100.0 * b["best"][ok], where="post", label=line,
                    color=colours[line])
        ax.set_xlabel("training rollouts")
        ax.set_title(panel, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    axes[0][0].set_ylabel("best training no-fall fraction [%]")
    fig.suptitle(title or "tuning convergence (feasible candidates)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
