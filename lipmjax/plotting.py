"""Figures from DataFrames (never imports JAX; STYLE.md rule 6)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

COLORS = {"com": "tab:blue", "zmp": "tab:red", "left": "tab:green", "right": "tab:purple",
          "icp": "tab:orange"}


def _shade_push(ax, df: pd.DataFrame) -> None:
    f = np.hypot(df["force_x"], df["force_y"]).to_numpy()
    on = f > 0
    if on.any():
        t = df["t"].to_numpy()
        dt = t[1] - t[0] if len(t) > 1 else 0.01
        ax.axvspan(t[on][0], t[on][-1] + dt, color="0.85", zorder=0, label="push")


def plot_loci(frames: dict[str, pd.DataFrame], title: str = "", sole_half_y: float | None = None):
    """Loci of the COM, the ZMP and both feet against time, lateral and sagittal, with the
    foot heights (like the paper's Figs. 10-11); one column per method.

    ``frames`` maps a label (e.g. the method) to :func:`lipmjax.results.trace_frame` output.
    Returns the matplotlib Figure.
    """
    n = len(frames)
    fig, axes = plt.subplots(3, n, figsize=(6.5 * n, 8.5), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [2.2, 1.4, 1.0]})
    for col, (label, df) in enumerate(frames.items()):
        t = df["t"].to_numpy()
        ax_y, ax_x, ax_z = axes[:, col]
        for ax, axis in ((ax_y, "y"), (ax_x, "x")):
            _shade_push(ax, df)
            ax.plot(t, df[f"left_{axis}"], color=COLORS["left"], lw=1.2, label="left foot")
            ax.plot(t, df[f"right_{axis}"], color=COLORS["right"], lw=1.2, label="right foot")
            if axis == "y" and sole_half_y is not None:
                for foot in ("left", "right"):
                    ax.fill_between(t, df[f"{foot}_y"] - sole_half_y, df[f"{foot}_y"] + sole_half_y,
                                    color=COLORS[foot], alpha=0.12, lw=0)
            ax.plot(t, df[f"zmp_{axis}"], color=COLORS["zmp"], lw=0.9, label="ZMP")
            ax.plot(t, df[f"com_{axis}"], color=COLORS["com"], lw=1.6, label="COM")
            ax.set_ylabel(f"{'lateral y' if axis == 'y' else 'sagittal x'} [m]")
            ax.grid(alpha=0.3)
        _shade_push(ax_z, df)
        ax_z.plot(t, df["left_z"], color=COLORS["left"], label="left foot")
        ax_z.plot(t, df["right_z"], color=COLORS["right"], label="right foot")
        ax_z.set_ylabel("foot height z [m]")
        ax_z.set_xlabel("time [s]")
        ax_z.grid(alpha=0.3)
        fell = bool(df["fell"].any())
        status = f"FELL at {df['t'][df['fell'].to_numpy().argmax()]:.2f} s" if fell else "no fall"
        ax_y.set_title(f"{label}: {status}")
        if col == 0:
            ax_y.legend(loc="upper right", fontsize=8, ncol=3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
