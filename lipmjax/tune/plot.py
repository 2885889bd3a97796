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
    """Write the convergence plot of ``histories`` (label -> history) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    for label, h in histories.items():
        b = best_so_far(h)
        ok = np.isfinite(b["best"].to_numpy())
        ax.step(b["rollouts"][ok], 100.0 * b["best"][ok], where="post", label=label)
    ax.set_xlabel("training rollouts")
    ax.set_ylabel("best training no-fall fraction [%]")
    ax.set_title(title or "tuning convergence (feasible candidates)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
