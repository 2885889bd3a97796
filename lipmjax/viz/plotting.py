"""Figures from DataFrames (never imports JAX: the one host boundary, CONTRIBUTING.md)."""

from __future__ import annotations

import textwrap
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from lipmjax.scenarios import mapinfo  # noqa: E402
from lipmjax.scenarios.slices import no_fall_grid, select  # noqa: E402, F401 (select: for users)

if TYPE_CHECKING:
    import pandas as pd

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

    ``frames`` maps a label (e.g. the method) to :func:`lipmjax.io.results.trace_frame` output.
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


def frontal_panel(ax, title: str, z0: float, sole_half_y: float, ylim):
    """An empty frontal view (lateral y - vertical z plane, floor at 0) of one rollout for an
    animation (lipmjax.figures.loci.write_animation): returns its artists, to be updated per
    frame: ``legs`` and ``feet`` (left, right), ``pend``, ``zmp``, ``com``, ``icp``, ``push``
    (an arrow annotation) and ``text``."""
    ax.set_xlim(*ylim)
    ax.set_ylim(-0.02, z0 + 0.04)
    ax.set_aspect("equal")
    ax.axhline(0, color="0.3", lw=1.0)
    ax.set_xlabel("lateral y [m]")
    ax.set_title(title, fontsize=10)
    artists = {
        "legs": [ax.plot([], [], color="0.45", lw=2.0)[0] for _ in range(2)],
        "feet": [ax.plot([], [], color=COLORS[f], lw=5, solid_capstyle="butt")[0]
                 for f in ("left", "right")],
        "pend": ax.plot([], [], color=COLORS["zmp"], lw=0.8, ls="--")[0],
        "zmp": ax.plot([], [], "o", color=COLORS["zmp"], ms=5)[0],
        "com": ax.plot([], [], "o", color=COLORS["com"], ms=11)[0],
        "icp": ax.plot([], [], "x", color=COLORS["icp"], ms=7, mew=2)[0],
        "push": ax.annotate("", xy=(0, 0), xytext=(0, 0),
                            arrowprops={"arrowstyle": "-|>", "color": "k", "lw": 2}),
        "text": ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9),
    }
    return artists


# ------------------------------------------------------------------------- sweep maps

AXIS_LABELS = dict(mapinfo.LABELS)


# maps with more cells than this are drawn as one image inside a PDF or SVG (at savefig's dpi;
# axes, text, contours and bounds stay vectors) instead of one vector patch per cell: the
# default sweep's two maps (492 and 1,968 cells) took 1.9 s more to write as vectors, the
# gpu_large maps (16,384 cells) 5.6 s
RASTER_CELLS = 256
BOUNDARY_LABEL = "50 % no-fall boundary (where the cells' fraction crosses 0.5)"
LIMIT_STYLE = {"color": "tab:blue", "lw": 2.2}
REFERENCE_COLOR = "0.1"  # the Koolen 2012 capture limits: a labelled reference
REFERENCE = "reference (closed form, impulsive push, alternating legs): "


def _edges(values: np.ndarray) -> np.ndarray:
    v = np.asarray(values, float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]) if v[0] == 0 else v[0] * np.array([0.9, 1.1])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


ONSET_AXES = ("onset_phase", "onset")


def _panel_bound(bound: dict | None, method: str | None) -> dict | None:
    """The bound drawn on one panel: the method's per-onset bound, or (the difference panel,
    ``method`` None, or no per-onset data) the most permissive over the methods."""
    if not bound:
        return None
    per = bound.get("per_method") or {}
    if method in per:
        return per[method]
    if per:
        return {"inf_max": max(b["inf_max"] for b in per.values()),
                "inf_min": min(b["inf_min"] for b in per.values()),
                "one_max": max(b["one_max"] for b in per.values()),
                "one_min": min(b["one_min"] for b in per.values())}
    lat = bound.get("lateral", bound)
    return {"inf_max": lat["impulse_inf"], "one_max": lat["impulse_1step"]}


def _bound_overlay(ax, x: str, y: str, panel: dict | None, xs, ys,
                   duration: float | None = None) -> None:
    """Draw the Koolen 2012 capture limits on a map, as a labelled reference: as curves over
    the onset on onset maps (impulse, or magnitude at a fixed ``duration``), as J = const lines
    or curves on the other maps (the most permissive onset, and the least permissive one where
    the onsets are known)."""
    if not panel:
        return
    ref = REFERENCE
    style = {"color": REFERENCE_COLOR, "lw": 1.3}
    onset_axis = next((a for a in (x, y) if a in ONSET_AXES), None)
    if onset_axis and panel.get("axis") == onset_axis:
        other = y if x == onset_axis else x
        scale = {"impulse": 1.0}
        if duration:
            scale["magnitude"] = 1.0 / duration
        if other in scale:
            t = np.asarray(panel[onset_axis], float)
            for key, label, ls in (("impulse_1step", "1-step capture limit of each onset", ":"),
                                   ("impulse_inf", "capture limit of each onset (any number "
                                    "of steps)", "--")):
                j = np.asarray(panel[key], float) * scale[other]
                args = (t, j) if x == onset_axis else (j, t)
                ax.plot(*args, ls=ls, label=ref + label, **style)
        return
    lines = [("one_max", "1-step capture limit, most permissive onset", ":"),
             ("inf_max", "capture limit (any steps), most permissive onset", "--"),
             ("inf_min", "capture limit (any steps), least permissive onset", "-.")]
    for key, label, ls in lines:
        if key not in panel:
            continue
        j = panel[key]
        if y == "impulse":
            ax.axhline(j, ls=ls, label=f"{ref}{label}: J = {j:.2f} N s", **style)
        elif x == "impulse":
            ax.axvline(j, ls=ls, label=f"{ref}{label}: J = {j:.2f} N s", **style)
        elif {x, y} == {"magnitude", "duration"}:
            d = np.linspace(max(min(ys if y == "duration" else xs), 1e-3),
                            max(ys if y == "duration" else xs), 200)
            m = j / d
            args = (m, d) if y == "duration" else (d, m)
            ax.plot(*args, ls=ls, label=f"{ref}{label}: J = {j:.2f} N s", **style)


def _limit_overlay(ax, line: dict | None) -> None:
    """The per-cell physical limit (:func:`lipmjax.scenarios.mapinfo.limit_lines`) as a line over
    the map (the mean where the cells at one value of the axis differ, their range shaded)."""
    if not line:
        return
    t, mean, lo, hi = (np.asarray(line[k], float) for k in ("t", "mean", "min", "max"))
    spread = bool(np.any(hi - lo > 1e-9 * np.maximum(np.abs(hi), 1.0)))
    label = mapinfo.LIMIT_LABEL + (" (mean; shaded: its range over the cells)" if spread else "")
    if line["along"] == "x":
        ax.plot(t, mean, label=label, **LIMIT_STYLE)
        if spread:
            ax.fill_between(t, lo, hi, color=LIMIT_STYLE["color"], alpha=0.2, lw=0)
    else:
        ax.plot(mean, t, label=label, **LIMIT_STYLE)
        if spread:
            ax.fill_betweenx(t, lo, hi, color=LIMIT_STYLE["color"], alpha=0.2, lw=0)


OFF_PLOT = " [off the plot"


def _merged_label(base: str, vals: list[str]) -> str:
    """One legend entry for a line drawn on several panels, from each panel's value: '' (on
    the plot, no value), 'a N s...' (its J value, Koolen limits) or ' [off the plot: a .. b]'
    (a line with no point on the panel): the value's range over the panels, 'off the plot'
    only where it is off every panel."""
    all_off = bool(vals) and all("[off the plot" in v for v in vals)
    if any(v.startswith(OFF_PLOT) for v in vals):  # no J value: the off-plot range
        if not all_off:
            return base
        nums = [float(x) for v in vals for x in v.split(":", 1)[1].rstrip("]").split("..")]
        lo, hi = min(nums), max(nums)
        return f"{base}{OFF_PLOT}: {lo:.3g}" + (f" .. {hi:.3g}]" if hi > lo else "]")
    nums = sorted({float(v.split()[0]) for v in vals if v})
    off = " [off the plot]" if all_off else ""
    if not nums:
        return base
    if len(nums) == 1:
        return f"{base}: J = {nums[0]:.2f} N s{off}"
    return f"{base}: J = {nums[0]:.2f} .. {nums[-1]:.2f} N s (by panel){off}"


def _off_plot_labels(ax) -> dict[str, str]:
    """{label: the label noted 'off the plot' with its values} for each labelled line of ``ax``
    with no point inside the axes' limits, so that no legend entry names a line the reader
    cannot find on the map."""
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    notes = {}
    for line in ax.get_lines():
        lab = line.get_label()
        if lab.startswith("_"):
            continue
        xd, yd = (np.asarray(v, float) for v in line.get_data())
        if _is_axline(ax, line, "h"):
            inside, values = y0 <= yd[0] <= y1, yd
        elif _is_axline(ax, line, "v"):
            inside, values = x0 <= xd[0] <= x1, xd
        else:
            xin, yin = (xd >= x0) & (xd <= x1), (yd >= y0) & (yd <= y1)
            inside, values = bool(np.any(xin & yin)), (yd if xin.any() else xd)
        values = values[np.isfinite(values)]
        if not inside and len(values):
            lo, hi = values.min(), values.max()
            notes[lab] = f"{lab}{OFF_PLOT}: {lo:.3g}" + (f" .. {hi:.3g}]" if hi > lo else "]")
    return notes


def _is_axline(ax, line, kind: str) -> bool:
    """Whether ``line`` is an axhline ("h") or axvline ("v") of ``ax``."""
    if line.get_transform() == ax.transData:
        return False
    xd, yd = line.get_data()
    if kind == "h":
        return list(xd) == [0, 1] and len(set(yd)) == 1
    return list(yd) == [0, 1] and len(set(xd)) == 1


def _map_colors(kind: str, count: int | None, methods: list[str] | None = None):
    """(cmap, norm, ticks, tick labels) of a no-fall map (``kind`` "fraction") or of a
    difference map ("difference"): one colour per possible value where every cell holds the
    same small number ``count`` of pushes (discrete data, discrete colour bar), else continuous."""
    from matplotlib.colors import BoundaryNorm, ListedColormap, Normalize

    base = plt.get_cmap("RdYlGn" if kind == "fraction" else "PuOr")
    if count is None:
        lo = 0.0 if kind == "fraction" else -1.0
        return base, Normalize(lo, 1.0), None, None
    lo = 0 if kind == "fraction" else -count
    levels = np.arange(lo, count + 1) / count
    cmap = ListedColormap(base(np.linspace(0.0, 1.0, len(levels))))
    bounds = np.concatenate([levels - 0.5 / count, [levels[-1] + 0.5 / count]])
    norm = BoundaryNorm(bounds, cmap.N)
    if count == 1 and kind == "fraction":
        labels = ["falls", "recovers"]
    elif count == 1:
        assert methods is not None  # (a difference map names its two methods)
        labels = [f"only {methods[0]}\nrecovers", "both or\nneither", f"only {methods[1]}\nrecovers"]
    else:
        labels = [f"{v:+.2g}" if kind == "difference" else f"{round(v * count)}/{count}"
                  for v in levels]
    return cmap, norm, levels, labels


def _draw_mesh(fig, ax, cax, xs, ys, values, kind, count, methods, cbar_label):
    cmap, norm, ticks, labels = _map_colors(kind, count, methods)
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), values, cmap=cmap, norm=norm, shading="flat",
                         rasterized=values.size > RASTER_CELLS)
    # one push per cell: the difference's tick labels say what each colour is, and the bar's
    # label would run off the figure's right edge past them
    named = count == 1 and kind == "difference"
    cbar = fig.colorbar(mesh, cax=cax, label="" if named else cbar_label, ticks=ticks)
    if labels is not None:
        cbar.ax.set_yticklabels(labels, fontsize=7 if count == 1 and kind != "fraction" else 8)
        cbar.ax.minorticks_off()
    return mesh


def _axes_limits(ax, x, y, xs, ys) -> None:
    ax.set_xlim(_edges(xs)[[0, -1]])
    ax.set_ylim(_edges(ys)[[0, -1]])
    ax.set_xlabel(AXIS_LABELS.get(x, x))
    ax.set_ylabel(AXIS_LABELS.get(y, y))


def plot_fall_maps(df: pd.DataFrame, x: str, y: str, methods: list[str], title: str = "",
                   bound: dict | None = None, duration: float | None = None,
                   where: dict | None = None):
    """Per method, the no-fall fraction over (x, y) with its 0.5 boundary, plus the difference
    map (recovered by one method only), from result rows or a cells table (``df``), with what a
    cell averages over said under the title and, where ``df`` has ``limit_impulse``, the
    per-cell physical limit drawn. ``bound``: :func:`lipmjax.core.capture.capture_bounds` (or a
    bare :func:`lipmjax.core.capture.lateral_bound`), drawn per method as a reference;
    ``duration`` [s]: the push duration the map is sliced at, if any (to draw the bound in
    magnitude). Returns the Figure."""
    grids = {m: mapinfo.cell_grid(df[df["method"] == m], x, y) for m in methods}
    caption = mapinfo.averaged_text(df, x, y, where)
    return plot_fall_grids(grids, x, y, methods, title, bound, duration, caption=caption,
                           limit=mapinfo.limit_lines(df, x, y, methods))


def plot_fall_grids(grids: dict, x: str, y: str, methods: list[str], title: str = "",
                    bound: dict | None = None, duration: float | None = None,
                    caption: str = "", limit: dict | None = None):
    """:func:`plot_fall_maps` from each method's (x values, y values, no-fall fraction[, push
    count]) (:func:`lipmjax.scenarios.mapinfo.cell_grid`) and the limit lines
    (:func:`lipmjax.scenarios.mapinfo.limit_lines`): numpy arrays only, so that a drawing process
    (:mod:`lipmjax.viz.figure_pool`) needs no pandas. ``caption``: what a cell holds (under
    the title); the reference lines and any line that could not be drawn are said at the
    bottom."""
    n = len(methods) + (1 if len(methods) == 2 else 0)
    # fixed panel geometry (in inches, _frame places it): no tight_layout, which took a
    # quarter of a map's drawing time, and maps of any sweep line up
    fig = plt.figure(figsize=(PANEL_W * n, MAP_HEIGHT))
    axes = [fig.add_axes((0, 0, 1, 1)) for _ in range(n)]
    caxes = [fig.add_axes((0, 0, 1, 1)) for _ in range(n)]
    counts = [g[3] for g in (grids[m] for m in methods) if len(g) > 3]
    count = mapinfo.discrete_count(counts) if len(counts) == len(methods) else None
    limit = limit or {"lines": {}, "reason": ""}
    legend: dict[str, object] = {}
    boundary = False
    for ax, cax, method in zip(axes, caxes, methods):
        xs, ys, frac = grids[method][:3]
        _draw_mesh(fig, ax, cax, xs, ys, frac, "fraction", count, methods, "no-fall fraction"
                   + (" (per cell)" if count != 1 else ""))
        if frac.shape[0] > 1 and frac.shape[1] > 1 and np.nanmin(frac) < 0.5 < np.nanmax(frac):
            ax.contour(xs, ys, frac, levels=[0.5], colors="k", linewidths=1.5)
            boundary = True
        _bound_overlay(ax, x, y, _panel_bound(bound, method), xs, ys, duration)
        _limit_overlay(ax, limit["lines"].get(method))
        _axes_limits(ax, x, y, xs, ys)
        ax.set_title(f"{method}: recovers {np.nanmean(frac):.0%} of these pushes", fontsize=10)
    if len(methods) == 2:
        ax = axes[-1]
        (xs, ys, fa), (_, _, fb) = grids[methods[0]][:3], grids[methods[1]][:3]
        _draw_mesh(fig, ax, caxes[-1], xs, ys, fb - fa, "difference", count, methods,
                   f"no-fall fraction, {methods[1]} - {methods[0]}")
        _bound_overlay(ax, x, y, _panel_bound(bound, None), xs, ys, duration)
        _axes_limits(ax, x, y, xs, ys)
        ax.set_title(f"difference: {methods[1]} - {methods[0]}\n(+: only {methods[1]} "
                     "recovers)", fontsize=10)
    # the same line on several panels is one entry; where its value differs per method (the
    # Koolen limits of each method's cycle, the physical limit's range off the plot), the entry
    # gives the range over the panels
    values: dict[str, list[str]] = {}
    for ax in axes:
        notes = _off_plot_labels(ax)
        for h, lab in zip(*ax.get_legend_handles_labels()):
            base, _, value = notes.get(lab, lab).partition(": J = ")
            if not value:  # a line without a J value: only its off-plot note may differ
                base, off, rest = base.partition(OFF_PLOT)
                value = f"{OFF_PLOT}{rest}" if off else ""
            if base not in legend:
                legend[base] = h
            values.setdefault(base, []).append(value)
    labels = [_merged_label(base, vals) for base, vals in values.items()]
    handles = list(legend.values())
    if boundary:
        from matplotlib.lines import Line2D

        handles.insert(0, Line2D([], [], color="k", lw=1.5))
        labels.insert(0, BOUNDARY_LABEL)
    reference = any(lab.startswith(REFERENCE) for lab in labels)
    frame_notes = [limit.get("reason", ""), mapinfo.reference_text(bound) if reference else ""]
    if bound and not reference:
        frame_notes.append("Reference capture limits (closed form, impulsive push): not drawn, they need an impulse "
                     "axis, or a force axis at one duration")
    _frame(fig, list(zip(axes, caxes)), title, caption, handles, labels,
           [t for t in frame_notes if t])
    return fig


# the geometry of a map panel [in]: the map, its colour bar; the row of panels is MAP_HEIGHT
# tall (tick labels and the two-line axis label below the map, the panel title above)
PANEL_W, AX_LEFT, AX_W, CB_GAP, CB_W = 5.3, 0.85, 3.3, 0.12, 0.16
AX_BOTTOM, AX_H, MAP_HEIGHT = 0.78, 3.12, 4.4
TOP = 0.55  # [in] the title and the caption under it
LEGEND_ROW = 0.17  # [in] one legend row at fontsize 7.5
LEGEND_LINE = 0.12  # [in] each further line of a wrapped legend label
LEGEND_CHARS, LEGEND_HANDLE = 16, 0.8  # characters per inch at fontsize 7.5; [in] the handle
NOTE_LINE = 0.13  # [in] one line of the notes at fontsize 7


def _fill_unbroken(text: str, width: int) -> str:
    """``textwrap.fill`` that keeps a value with its unit and 'J = value' on one line."""
    keep = text.replace(" N s", "\u00a0N\u00a0s").replace("J = ", "J\u00a0=\u00a0")
    return textwrap.fill(keep, width).replace("\u00a0", " ")


def _frame(fig, panels, title: str, caption: str, handles, labels, notes: list[str]) -> None:
    """Place the panels (map, colour bar) and draw the title, the caption (what a cell holds)
    under it, the legend of every line and the notes (reference details, what could not be
    drawn and why) at the bottom; the figure grows to fit them, the maps keep their size."""
    width = fig.get_figwidth()
    chars = int(width * 16)  # characters per line at fontsize 7 (DejaVu Sans: 17-19 per inch)
    text = "\n".join(textwrap.fill(t, chars) for t in notes)
    ncol = 2 if len(labels) > 3 and width > 8 else 1
    # a label wider than its column is wrapped (the legend would run off the figure); the
    # legend fills its columns first, so it is as tall as its tallest column
    labels = [_fill_unbroken(t, int((width / ncol - LEGEND_HANDLE) * LEGEND_CHARS))
              for t in labels]
    per_col = -(-len(labels) // ncol)
    legend_h = max((sum(LEGEND_ROW + LEGEND_LINE * t.count("\n")
                        for t in labels[c * per_col:(c + 1) * per_col]) for c in range(ncol)),
                   default=0.0) + (0.08 if labels else 0)
    text_h = NOTE_LINE * (text.count("\n") + 1) + 0.06 if text else 0.0
    bottom = legend_h + text_h
    height = MAP_HEIGHT + TOP + bottom
    fig.set_figheight(height)
    for i, (ax, cax) in enumerate(panels):
        left, low = i * PANEL_W + AX_LEFT, bottom + AX_BOTTOM
        ax.set_position((left / width, low / height, AX_W / width, AX_H / height))
        cax.set_position(((left + AX_W + CB_GAP) / width, low / height, CB_W / width,
                          AX_H / height))
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=7.5, frameon=False,
                   bbox_to_anchor=(0.5, text_h / height))
    if text:
        fig.text(0.5, 0.04 / height, text, ha="center", va="bottom", fontsize=7, color="0.3")
    fig.suptitle(title, fontsize=12, y=1 - 0.06 / height, va="top")
    if caption:
        fig.text(0.5, 1 - 0.34 / height, textwrap.fill(caption, int(width * 15)), ha="center",
                 va="top", fontsize=8.5, color="0.2")


def plot_boundary(bdf: pd.DataFrame, x: str, methods: list[str], title: str = ""):
    """Boundary mode: the largest recoverable impulse against ``x``, one panel per push
    duration, both methods, with the bisection bracket as error bars (usually invisible)."""
    durations = sorted(bdf["duration"].unique())
    n = len(durations)
    cols = min(n, 3)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), squeeze=False,
                             sharex=True)
    for ax, dur in zip(axes.flat, durations):
        for method in methods:
            d = bdf[(bdf["method"] == method) & (bdf["duration"] == dur)]
            d = d.groupby(x).agg(lo=("magnitude_lo", "mean"), hi=("magnitude_hi", "mean"),
                                 mid=("magnitude_boundary", "mean"))
            hi = np.where(np.isfinite(d["hi"]), d["hi"], d["mid"])
            ax.errorbar(d.index, d["mid"] * dur, yerr=[(d["mid"] - d["lo"]) * dur, (hi - d["mid"]) * dur],
                        capsize=2, marker="o", ms=3, label=method)
        ax.set_title(f"duration {dur:g} s", fontsize=10)
        ax.set_ylabel("largest recoverable impulse [N s]")
        ax.set_xlabel(AXIS_LABELS.get(x, x))
        ax.grid(alpha=0.3)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    axes.flat[0].legend()
    fig.suptitle(title)
    fig.tight_layout()
    return fig


GAP_TITLE = "model gap: point mass vs rigid body (MJX) on identical pushes"


def plot_gap(df: pd.DataFrame, x: str, y: str, methods: list[str], categories: dict,
             title: str = GAP_TITLE, where: str = ""):
    """Model-gap map: per method and (x, y) cell, the most frequent of the four label
    combinations (point mass vs rigid body), and the agreement fraction in the title; ``where``:
    the group of rows drawn (``landing.target=icp``), added to the title."""
    from matplotlib.colors import ListedColormap

    colors = ["#b2182b", "#ef8a62", "#67a9cf", "#1a9850"]  # both fall, rigid only, pm only, both
    fig, axes = plt.subplots(1, len(methods), figsize=(5.4 * len(methods), 4.6), squeeze=False)
    for ax, method in zip(axes[0], methods):
        d = df[df["method"] == method]
        mode = d.groupby([y, x])["category"].agg(lambda s: s.value_counts().idxmax()).unstack(x)
        xs, ys = mode.columns.to_numpy(float), mode.index.to_numpy(float)
        ax.pcolormesh(_edges(xs), _edges(ys), mode.to_numpy(float), cmap=ListedColormap(colors),
                      vmin=-0.5, vmax=3.5, shading="flat", rasterized=mode.size > RASTER_CELLS)
        ax.set_title(f"{method}: labels agree on {d['agree'].mean():.1%}")
        ax.set_xlabel(AXIS_LABELS.get(x, x))
        ax.set_ylabel(AXIS_LABELS.get(y, y))
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colors]
    fig.legend(handles, [categories[k] for k in range(4)], loc="lower center", ncol=4, fontsize=8,
               frameon=False)
    fig.suptitle(title + (f"; {where}" if where else ""), fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return fig


def plot_agreement(df: pd.DataFrame, xs: list[str], methods: list[str], group: str | None,
                   title: str = GAP_TITLE):
    """Model-gap agreement: one panel per axis of ``xs``, the fraction of pushes on which the
    point-mass and rigid-body labels agree at each value of that axis (over every other axis),
    one colour per method and, where ``group`` names a column (e.g. "landing.target" or the
    gap's joined group label), one line style per value of it."""
    groups = sorted(df[group].unique(), key=str) if group else [None]
    colors = {m: c for m, c in zip(methods, ("tab:blue", "tab:orange", "tab:green", "tab:red"))}
    styles = ("-", "--", ":", "-.")
    fig, axes = plt.subplots(1, len(xs), figsize=(4.8 * len(xs), 3.8), squeeze=False)
    for ax, x in zip(axes[0], xs):
        for method in methods:
            for i, value in enumerate(groups):
                d = df[df["method"] == method]
                if value is not None:
                    d = d[d[group] == value]
                agree = d.groupby(x)["agree"].mean()
                label = method + ("" if value is None else f", {value}")
                ax.plot(agree.index.to_numpy(float), agree.to_numpy(float), marker=".",
                        color=colors.get(method), ls=styles[i % len(styles)], lw=1.3, label=label)
        ax.set_xlabel(AXIS_LABELS.get(x, x))
        ax.set_ylabel("labels agree (fraction of pushes)")
        ax.set_ylim(0.0, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_sensitivity(sens: pd.DataFrame, metric: str, methods: list[str], base: dict,
                     limits: dict, title: str = ""):
    """One-at-a-time gain sensitivity (:func:`lipmjax.sweep.report.sensitivity_table`): one
    panel per gain, ``metric`` against the gain's value for the method that owns it (one line
    per landing rule, if swept), the other method's base value as a horizontal reference;
    filled markers pass the in-place acceptance, crosses fail it; the base value (dotted) and
    the discrete stability limit of the foot-tracking loop (red, ``limits``) where it applies.
    """
    import pandas as pd

    gains = list(base)
    cols = 3
    rows = int(np.ceil(len(gains) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.8 * cols, 3.5 * rows), squeeze=False)
    rules = (sorted(sens["landing.target"].unique()) if "landing.target" in sens else [None])
    styles = {m: c for m, c in zip(methods, ("tab:blue", "tab:orange", "tab:green"))}
    dashes = {r: ls for r, ls in zip(rules, ("-", "--", ":"))}
    ylabel = {"no_fall_fraction": "no-fall fraction",
              "mean_recoverable_impulse": "mean recoverable impulse [N s]"}.get(metric, metric)
    for ax, gain in zip(axes.flat, gains):
        owner = gain.split(".")[0]
        for method in methods:
            for rule in rules:
                d = sens[sens["method"] == method]
                if rule is not None:
                    d = d[d["landing.target"] == rule]
                b = d[d["varied"] == "base"]
                label = method + (f", landing {rule}" if rule is not None else "")
                if method != owner:  # the other method does not depend on this gain
                    if len(b):
                        ax.axhline(float(b[metric].iloc[0]), color=styles[method],
                                   ls=dashes[rule], lw=0.8, alpha=0.6, label=label + " (base)")
                    continue
                d = pd.concat([d[d["varied"] == gain],
                               b.assign(value=base[gain])]).sort_values("value")
                ax.plot(d["value"], d[metric], color=styles[method], ls=dashes[rule], lw=1.3,
                        label=label)
                ok = d["passed"].fillna(True).astype(bool) if "passed" in d else np.ones(len(d), bool)
                ax.scatter(d["value"][ok], d[metric][ok], color=styles[method], s=18, zorder=3)
                ax.scatter(d["value"][~ok], d[metric][~ok], color="k", marker="x", s=30,
                           zorder=4, label="fails the in-place acceptance" if (~ok).any() else None)
        ax.axvline(base[gain], color="0.5", ls=":", lw=1.0)
        values = np.append(np.asarray(sens.loc[sens["varied"] == gain, "value"], float),
                           base[gain])
        if values.min() > 0 and values.max() / values.min() > 20:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        if gain in limits:
            lim = limits[gain]
            if values.min() / 2 <= lim <= values.max() * 2:  # near the scanned range: draw it
                ax.axvline(lim, color="tab:red", lw=1.2)
            ax.text(0.98, 0.04, f"stability limit {lim:.3g}"
                    + ("" if values.min() / 2 <= lim <= values.max() * 2 else " (off scale)"),
                    transform=ax.transAxes, ha="right", fontsize=7, color="tab:red")
        ax.set_title(gain, fontsize=10)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(gains):]:
        ax.set_visible(False)
    handles, labels = {}, {}
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels and not lab.startswith("discrete"):
                handles[lab], labels[lab] = h, lab
    fig.legend(list(handles.values()), list(labels), loc="lower center", ncol=3, fontsize=8,
               frameon=False)
    fig.suptitle(title + "\n(dotted vertical: the base value; red: the discrete stability limit "
                 "of the foot-tracking loop, eq. 36 by backward Euler; the previous method's PD "
                 "loop, eq. 21, is A-stable: no limit)", fontsize=10)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


# ------------------------------------------------------------ fields over two arguments


def field_panel(ax, x, y, v, xlabel, ylabel, title, vlim=None, path=None):
    """One panel of a signed field ``v`` over the grid (``x``, ``y``): filled contours
    symmetric about 0 (up to ``vlim``, else max |v|), labelled contour lines, the zero
    contour thick, dashed axes, and an optional ``path`` (x, y, label) drawn over it (the
    reference foot velocities of Figs. 7-8, lipmjax.figures.velocity). Returns the contourf."""
    vlim = vlim or float(np.max(np.abs(v)))
    levels = matplotlib.ticker.MaxNLocator(20, symmetric=True).tick_values(-vlim, vlim)
    cf = ax.contourf(x, y, v, levels=levels, cmap="PuOr_r", extend="both")
    cs = ax.contour(x, y, v, levels=levels[::2], colors="k", linewidths=0.4)
    ax.clabel(cs, fmt="%.3g", fontsize=6.5)
    ax.contour(x, y, v, levels=[0.0], colors="k", linewidths=1.6)
    ax.axhline(0, color="0.4", lw=0.7, ls="--")
    ax.axvline(0, color="0.4", lw=0.7, ls="--")
    if path is not None:
        ax.plot(path[0], path[1], color="tab:green", lw=1.4, marker=".", ms=3, label=path[2])
        ax.legend(loc="lower left", fontsize=7, framealpha=0.9)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9.5)
    return cf


def plot_limit_share(cells: pd.DataFrame, x: str, methods: list[str], title: str = ""):
    """Each method's recovered share of the ideal-controller limit per (duration, onset) cell:
    the cell's largest recovered impulse over its limit (``summary.csv``'s cell rows,
    ``limit_share``), one panel per method, duration against onset ``x``. Cells where nothing
    was recovered are left blank (undefined, not 0)."""
    fig, axs = plt.subplots(1, len(methods), figsize=(5.2 * len(methods), 4.2), squeeze=False,
                            constrained_layout=True)
    mesh = None
    for ax, m in zip(axs[0], methods):
        d = cells[cells["method"] == m]
        xs, ys = np.unique(d[x].to_numpy(float)), np.unique(d["duration"].to_numpy(float))
        grid = np.full((len(ys), len(xs)), np.nan)
        ix, iy = np.searchsorted(xs, d[x].to_numpy(float)), np.searchsorted(ys, d["duration"])
        grid[iy, ix] = d["limit_share"].to_numpy(float)
        mesh = ax.pcolormesh(_edges(xs), np.arange(len(ys) + 1) - 0.5, np.ma.masked_invalid(grid),
                             vmin=0.0, vmax=1.0, cmap="magma", rasterized=True)
        ax.set_yticks(np.arange(len(ys)), [f"{v:g}" for v in ys])
        ax.set_xlabel(AXIS_LABELS.get(x, x))
        ax.set_ylabel("push duration [s]")
        finite = np.isfinite(grid)
        ax.set_title(f"{m}: mean {np.nanmean(grid):.0%}, max {np.nanmax(grid):.0%}"
                     if finite.any() else f"{m}: no push recovered")
    if mesh is not None:
        fig.colorbar(mesh, ax=axs[0].tolist(), label="largest recovered impulse / "
                     "ideal-controller limit of the cell")
    fig.suptitle(title or "share of the physical limit each method recovers")
    return fig
