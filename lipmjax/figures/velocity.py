"""Figs. 7-8: the reference velocities of the lifting foot. Fig. 7: the vertical velocity of
eq. (31) over (z_F - h, Phi); Fig. 8: the horizontal velocity of eq. (32) over
(x_F - d_x_F, Phi), as we read it and as printed; both with the swing foot's path from a
rollout (``swing_paths``, ``air_segment`` on the frames of :mod:`lipmjax.figures.loci`).

Data (``*_velocity_field``, ``swing_paths``, ``air_segment``), plots (``plot_*_fields``, on
:func:`lipmjax.viz.plotting.field_panel`), figures and captions (``fig7``, ``fig8``).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from lipmjax.core.params import Params
from lipmjax.figures.common import PAPER_FIG7, PAPER_FIG8, Figure
from lipmjax.methods import proposed
from lipmjax.viz import plotting

# ======================================================================= data


def vertical_velocity_field(z_minus_h, phi, a: float, v_max: float, h: float = 0.025):
    """eq. (31) d_v_z(z_F - h, Phi) on a grid, by :func:`lipmjax.methods.proposed.vertical_velocity`."""

    return np.asarray(proposed.vertical_velocity(np.asarray(z_minus_h) + h, np.asarray(phi), h,
                                                 a, v_max))


def horizontal_velocity_field(x_minus_dest, phi, b: float, c: float, k_p: float,
                              printed: bool = False):
    """eq. (32) d_v_x(x_F - d_x_F, Phi) = gain(Phi) (d_x_F - x_F) on a grid.

    ``printed=False``: the gain as we read it, :func:`lipmjax.methods.proposed.horizontal_gain`
    (alpha(-b Phi), docs/model.md). ``printed=True``: the gain as the paper prints it,
    alpha(+b Phi), i.e. the same function with the sign of b flipped back. Properties 6-7
    (not in the printed equation) are not part of this field.
    """

    gain = proposed.horizontal_gain(np.asarray(phi), -b if printed else b, c, k_p)
    return np.asarray(gain) * -np.asarray(x_minus_dest)


def swing_paths(df: pd.DataFrame, h: float) -> pd.DataFrame:
    """Per tick, the swing foot's (z_F - h), lateral error (y_F - d_y_F) and Phi, for the
    ticks in which it is in the air (the arguments of eqs. (31) and (33)). Host-side."""
    swing_left = df["pivot"].to_numpy() == 1
    z = np.where(swing_left, df["left_z"], df["right_z"])
    y = np.where(swing_left, df["left_y"], df["right_y"])
    out = pd.DataFrame({"t": df["t"], "z_minus_h": z - h, "y_err": y - df["land_y"],
                        "phi": df["phi"], "air": z > 0})
    return out[out["air"]]


def air_segment(paths: pd.DataFrame, t_from: float, whole: bool = True,
                dt: float = 0.01) -> pd.DataFrame:
    """One step of one foot from :func:`swing_paths`: the first contiguous run of in-the-air
    ticks that starts at or after ``t_from`` (``whole``), or the one in the air at ``t_from``
    (else the next one)."""
    seg = paths["t"].diff().fillna(np.inf).gt(1.5 * dt).cumsum()
    start = paths.groupby(seg)["t"].transform("min")
    end = paths.groupby(seg)["t"].transform("max")
    ok = start >= t_from - 1e-9 if whole else end >= t_from - 1e-9
    if not ok.any():
        return paths.iloc[:0]
    return paths[seg == seg[ok].iloc[0]]


# ====================================================================== plots (matplotlib)


def plot_vertical_fields(panels: list[dict], title: str = ""):
    """Fig. 7 style: d_v_z(z_F - h, Phi) of eq. (31), one panel per parameter set.
    Each panel: ``e``, ``phi``, ``v`` grids, ``title``, ``units`` (x, v), optional ``path``."""
    fig, axes = plt.subplots(1, len(panels), figsize=(6.0 * len(panels), 5.0), squeeze=False)
    for ax, p in zip(axes[0], panels):
        cf = plotting.field_panel(ax, p["e"], p["phi"], p["v"], f"$z_F - h$ {p['units'][0]}",
                          r"$\Phi$", p["title"], path=p.get("path"))
        fig.colorbar(cf, ax=ax, label=f"$^d v_z$ {p['units'][1]}")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def plot_horizontal_fields(panels: list[list[dict]], title: str = ""):
    """Fig. 8 style: d_v_x(x_F - d_x_F, Phi) of eq. (32); rows (as read, as printed) x
    columns (parameter sets). Each panel like :func:`plot_vertical_fields`' with ``err``."""
    nr, nc = len(panels), len(panels[0])
    fig, axes = plt.subplots(nr, nc, figsize=(6.0 * nc, 4.6 * nr), squeeze=False)
    for r, row in enumerate(panels):
        for c, p in enumerate(row):
            cf = plotting.field_panel(axes[r, c], p["err"], p["phi"], p["v"],
                              f"$x_F - {{}}^d x_F$ {p['units'][0]}", r"$\Phi$", p["title"],
                              path=p.get("path"))
            fig.colorbar(cf, ax=axes[r, c], label=f"$^d v_x$ {p['units'][1]}")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


# ====================================================================== figures


def fig7(params: Params, cycle: pd.DataFrame | None = None) -> Figure:
    """Fig. 7: eq. (31) with the paper's picture parameters and with our tuned defaults."""
    prop = params.proposed
    h = float(prop.h)
    e1, p1 = np.meshgrid(np.linspace(-20, 20, 201), np.linspace(-2, 2, 201))
    e2, p2 = np.meshgrid(np.linspace(-h, 0.01, 201), np.linspace(-0.01, 0.01, 201))
    a, v_max = float(prop.a), float(prop.v_max)
    path = None
    if cycle is not None:
        path = (cycle["z_minus_h"].to_numpy(), cycle["phi"].to_numpy(),
                "swing foot, one unpushed step (proposed)")
    panels = [
        {"e": e1, "phi": p1, "v": vertical_velocity_field(e1, p1, **PAPER_FIG7, h=h),
         "units": ("[-]", "[-]"),
         "title": f"paper's picture parameters: a = {PAPER_FIG7['a']:g}, "
                  f"v_max = {PAPER_FIG7['v_max']:g} (no units given)"},
        {"e": e2, "phi": p2, "v": vertical_velocity_field(e2, p2, a, v_max, h),
         "units": ("[m]", "[m/s]"), "path": path,
         "title": f"our tuned defaults: a = {a:g} 1/m, v_max = {v_max:g} m/s, h = {h:g} m"},
    ]
    title = "Fig. 7: reference vertical velocity of the lifting foot, eq. (31)"
    fig = plot_vertical_fields(panels, title)
    caption = "\n".join([
        title, "",
        "d_v_z(z_F - h, Phi) = v_max (2 alpha(beta(a (z_F - h), Phi)) - 1) (eq. 31; alpha, beta of "
        "eqs. 34-35), by lipmjax.methods.proposed.vertical_velocity; it equals "
        "v_max tanh(min(Phi, a (h - z_F))). Thick line: d_v_z = 0.",
        f"Left: the paper's picture parameters a = {PAPER_FIG7['a']:g}, v_max = "
        f"{PAPER_FIG7['v_max']:g} over z_F - h in [-20, 20] and Phi in [-2, 2] (the paper gives "
        "no units or ranges; these ranges make both arguments of the min span [-2, 2]).",
        f"Right: our tuned defaults (lipmjax.methods.proposed.ProposedGains: a = {a:g} 1/m, v_max = {v_max:g} m/s, "
        f"h = {h:g} m) over the physical range z_F in [0, h + 0.01] m and Phi in [-0.01, 0.01] "
        "(the range Phi spans on the in-place cycle); "
        "green: (z_F - h, Phi) of the swing foot during one step of the unpushed proposed "
        "rollout (ticks in the air).",
        "Properties 1-2 (Sec. III-B): positive exactly where Phi > 0 and z_F < h; negative "
        "wherever Phi < 0 or z_F > h.",
    ])
    return Figure("fig7_vertical_velocity", fig, caption)


def fig8(params: Params, pushed: pd.DataFrame | None = None) -> Figure:
    """Fig. 8: eq. (32) as we read it and as printed, paper parameters and tuned defaults."""
    prop = params.proposed
    b, c, k_p = float(prop.b), float(prop.c), float(prop.k_p)
    e1, p1 = np.meshgrid(np.linspace(-1, 1, 201), np.linspace(-1, 1, 201))
    e2, p2 = np.meshgrid(np.linspace(-0.1, 0.1, 201), np.linspace(-0.05, 0.05, 201))
    path = None
    if pushed is not None:
        path = (pushed["y_err"].to_numpy(), pushed["phi"].to_numpy(),
                "swing foot, lateral (eq. 33), Figs. 10-11 push")
    pp = PAPER_FIG8
    rows = []
    for printed in (False, True):
        how = "as printed: alpha(+b Phi)" if printed else "as we read it: alpha(-b Phi)"
        rows.append([
            {"err": e1, "phi": p1, "units": ("[-]", "[-]"),
             "v": horizontal_velocity_field(e1, p1, pp["b"], pp["c"], pp["k_p"], printed),
             "title": f"{how}\npaper's parameters b = {pp['b']:g}, c = {pp['c']:g}, "
                      f"k_px = {pp['k_p']:g}"},
            {"err": e2, "phi": p2, "units": ("[m]", "[m/s]"),
             "v": horizontal_velocity_field(e2, p2, b, c, k_p, printed),
             "path": None if printed else path,
             "title": f"{how}\ntuned defaults b = {b:g}, c = {c:g}, k_p = {k_p:g} 1/s"},
        ])
    title = "Fig. 8: reference horizontal velocity of the lifting foot, eq. (32)"
    fig = plot_horizontal_fields(rows, title)
    caption = "\n".join([
        title, "",
        "d_v_x(x_F - d_x_F, Phi) = k_px (alpha(+-b Phi)(1 - c) + c)(d_x_F - x_F), from "
        "lipmjax.methods.proposed.horizontal_gain. Top row: as we read eq. (32) (the sign of b flipped, "
        "docs/model.md: the printed alpha(b Phi) raises the gain for Phi > 0, against "
        "properties 4-5); bottom row: as printed, for comparison. The field is eq. (32) only: "
        "properties 6 (higher gain past the destination) and 7 (speed bound v_xy_max), which "
        "our controller adds, are not drawn.",
        f"Left: the paper's picture parameters b = {pp['b']:g}, c = {pp['c']:g}, k_px = "
        f"{pp['k_p']:g} over x_F - d_x_F and Phi in [-1, 1] (no units given). Right: our tuned "
        f"defaults b = {b:g}, c = {c:g}, k_p = {k_p:g} 1/s over +-0.1 m and Phi in [-0.05, 0.05]; "
        "green (top right): the lateral error y_F - d_y_F and Phi of the swing foot in the air "
        "during the Figs. 10-11 push with the proposed method (eq. 33 has the same form).",
        "As read: for Phi > 0 the gain falls to c k_p (mild motion while the landing urgency is "
        "low); for Phi < 0 it rises to k_p (catch up with the landing position).",
    ])
    return Figure("fig8_horizontal_velocity", fig, caption)
