"""Figs. 10-11: loci of the COM, the ZMP and the feet under the paper's lateral push, and the
frontal-view animation of the same rollouts (``push_recovery.gif``, the paper's Fig. 9 view).

Data (``contrast_push_scan`` and ``choose_contrast_push``: the push magnitude that shows the
paper's contrast; ``loci_frames``, ``landing_targets``: the recorded rollouts), the animation
(``write_animation``, on :func:`lipmjax.viz.plotting.frontal_panel`), figures and captions
(``figs10_11``, ``push_recovery_animation``). The loci are drawn by
:func:`lipmjax.viz.plotting.plot_loci`.
"""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from lipmjax.backends.point_mass import rollout
from lipmjax.core.controller import Method
from lipmjax.core.params import Params, as_arrays
from lipmjax.figures.common import (
    ANIM_FPS,
    ANIM_STRIDE,
    ANIM_WINDOW,
    ANIM_WINDOW_QUICK,
    LOCI_DURATION,
    LOCI_HORIZON,
    LOCI_LONGER,
    LOCI_MAGNITUDES,
    LOCI_ONSET,
    LOCI_WINDOW,
    Figure,
    _with_push,
)
from lipmjax.io.results import trace_frame
from lipmjax.runtime import export_cache
from lipmjax.viz import plotting

# ======================================================================= data (JAX)


def _scan_pushes(params, magnitudes, durations, onset, method, n_steps):
    """(fell, steps, peak_width, regained) of a toward-swing push per (magnitude, duration)."""

    def one(m, d):
        _, out, _ = rollout(_with_push(params, m, d, onset), method, n_steps)
        return out.fell, out.steps, out.peak_width, out.regained

    return jax.vmap(one)(magnitudes, durations)


@functools.cache
def _push_scan():
    """:func:`_scan_pushes` jitted once per process (its trace kept across runs:
    :mod:`lipmjax.runtime.export_cache`)."""

    return export_cache.jit(_scan_pushes, static_argnums=(4, 5))


def contrast_push_scan(params: Params, magnitudes=LOCI_MAGNITUDES, onset: float = LOCI_ONSET,
                       duration: float = LOCI_DURATION, longer: float = LOCI_LONGER,
                       horizon: float = LOCI_HORIZON) -> pd.DataFrame:
    """Toward-swing pushes of each magnitude [N] at ``onset``, lasting ``duration`` and
    ``duration + longer``, on both methods: one vmapped rollout per method.

    Returns one row per (method, magnitude, duration): fell, steps, peak_width, regained.
    """

    n_steps = int(round(horizon / float(params.dt)))
    mags, durs = np.meshgrid(np.asarray(magnitudes, float), [duration, duration + longer],
                             indexing="ij")
    arrays = as_arrays(params)
    dtype = jnp.asarray(arrays.dt).dtype
    rows = []
    for method in (Method.PREVIOUS, Method.PROPOSED):
        fell, steps, width, regained = _push_scan()(
            arrays, jnp.asarray(mags.ravel(), dtype), jnp.asarray(durs.ravel(), dtype),
            jnp.asarray(onset, dtype), method, n_steps)
        rows.append(pd.DataFrame({
            "method": method.name.lower(), "magnitude": mags.ravel(), "duration": durs.ravel(),
            "onset": onset, "fell": np.asarray(fell), "steps": np.asarray(steps),
            "peak_width": np.asarray(width, float), "regained": np.asarray(regained)}))
    return pd.concat(rows, ignore_index=True)


def choose_contrast_push(scan: pd.DataFrame, duration: float = LOCI_DURATION) -> dict:
    """The paper's contrast (Sec. IV): the smallest magnitude at which the previous method
    recovers the push but falls when it lasts longer, while the proposed method recovers both
    and regains its cycle. If none qualifies, the smallest magnitude at which only the
    previous method falls on the longer push (``exact`` False)."""
    t = scan.pivot_table(index="magnitude", columns=["method", "duration"], values="fell")
    reg = scan.pivot_table(index="magnitude", columns=["method", "duration"], values="regained")
    durs = sorted(scan["duration"].unique())
    short, long_ = durs[0], durs[-1]
    prev_ok = ~t[("previous", short)].astype(bool)
    prev_falls_longer = t[("previous", long_)].astype(bool)
    prop_ok = ~(t[("proposed", short)].astype(bool) | t[("proposed", long_)].astype(bool))
    prop_reg = reg[("proposed", short)].astype(bool) & reg[("proposed", long_)].astype(bool)
    exact = prev_ok & prev_falls_longer & prop_ok & prop_reg
    if exact.any():
        return {"magnitude": float(exact.index[exact.to_numpy()][0]), "exact": True}
    loose = prev_falls_longer & ~t[("proposed", long_)].astype(bool)
    pick = loose.index[loose.to_numpy()][0] if loose.any() else t.index[len(t) // 2]
    return {"magnitude": float(pick), "exact": False}


@functools.cache
def _recorded_rollout():
    """The jitted point-mass rollout of the loci figures (one per process; its trace kept
    across runs by :mod:`lipmjax.runtime.export_cache`)."""

    return export_cache.jit(rollout, static_argnums=(1, 2, 3))


def loci_frames(params: Params, magnitude: float, duration: float, onset: float = LOCI_ONSET,
                horizon: float = LOCI_HORIZON) -> dict[str, pd.DataFrame]:
    """Recorded rollouts of both methods under one toward-swing push, as trace frames
    (:func:`lipmjax.io.results.trace_frame`) with the swing foot's landing target added."""

    n_steps = int(round(horizon / float(params.dt)))
    run = _recorded_rollout()
    arrays = _with_push(params, magnitude, duration, onset)
    frames = {}
    for method in (Method.PROPOSED, Method.PREVIOUS):
        _, _, trace = run(arrays, method, n_steps, True)
        df = trace_frame(trace)
        land = landing_targets(trace)
        df["land_x"], df["land_y"] = land[:, 0], land[:, 1]
        frames[method.name.lower()] = df
    return frames


def landing_targets(trace) -> np.ndarray:
    """The swing foot's landing position (T, 2) [m] per tick of a recorded trace (eq. 18, or
    pedi2's rule under ``landing.target``), as the controller computed it."""
    land = trace.command.landing
    return np.stack([np.asarray(land.x, float), np.asarray(land.y, float)], -1)


# ====================================================================== animation (matplotlib)


def write_animation(frames: dict[str, pd.DataFrame], path: Path, z0: float, sole_half_y: float,
                    window=ANIM_WINDOW, stride: int = ANIM_STRIDE, fps: int = ANIM_FPS,
                    title: str = "") -> dict:
    """A frontal-view GIF (y-z plane) of point-mass rollouts, one panel per frame: COM at
    height z0, legs to the sole centres, soles, ZMP with the pendulum line, ICP, push arrow.
    Returns {"frames": n, "bytes": size}."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    dfs = {k: v[(v["t"] >= window[0]) & (v["t"] <= window[1])].iloc[::stride].reset_index(drop=True)
           for k, v in frames.items()}
    ys = np.concatenate([np.r_[d["left_y"], d["right_y"], d["com_y"]] for d in dfs.values()])
    ylim = (min(ys.min() - 0.05, -0.12), max(ys.max() + 0.05, 0.12))
    fig, axes = plt.subplots(1, len(dfs), figsize=(4.0 * len(dfs), 2.9), squeeze=False)
    panels = {k: plotting.frontal_panel(ax, k, z0, sole_half_y, ylim) for k, ax in zip(dfs, axes[0])}
    if title:
        fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    n = min(len(d) for d in dfs.values())

    def draw(i):
        out = []
        for k, d in dfs.items():
            a, r = panels[k], d.iloc[i]
            for j, foot in enumerate(("left", "right")):
                fy, fz = r[f"{foot}_y"], r[f"{foot}_z"]
                a["feet"][j].set_data([fy - sole_half_y, fy + sole_half_y], [fz, fz])
                a["legs"][j].set_data([r["com_y"], fy], [z0, fz])
            a["pend"].set_data([r["zmp_y"], r["com_y"]], [0.0, z0])
            a["zmp"].set_data([r["zmp_y"]], [0.0])
            a["com"].set_data([r["com_y"]], [z0])
            a["icp"].set_data([r["icp_y"]], [0.0])
            f = r["force_y"]
            a["push"].xy = (r["com_y"], z0)
            a["push"].set_position((r["com_y"] - 0.0015 * f, z0))
            a["push"].set_visible(abs(f) > 0)
            state = "FELL" if r["fell"] else ""
            a["text"].set_text(f"t = {r['t']:.2f} s  {state}")
            out += [*a["feet"], *a["legs"], a["pend"], a["zmp"], a["com"], a["icp"], a["push"],
                    a["text"]]
        return out

    anim = FuncAnimation(fig, draw, frames=n, blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=80)
    plt.close(fig)
    return {"frames": n, "bytes": Path(path).stat().st_size}


# ====================================================================== figures


def _loci_caption(title, mag, dur, onset, frames, params, scan_text) -> str:
    lines = [title, ""]
    lines.append(f"Lateral push from the supporting (pivot) foot toward the swing foot on the COM: "
                 f"{mag:g} N for {dur:g} s ({mag * dur:.3f} N s) from t = {onset:g} s, "
                 "during stepping in place (point-mass LIPM backend, the paper's simulation "
                 f"model, dt = {float(params.dt):g} s; z0 = {float(params.robot.z0):g} m, "
                 f"h = {float(params.proposed.h):g} m, all other parameters the defaults).")
    for k, df in frames.items():
        fell = bool(df["fell"].any())
        after = df[df["t"] >= onset]
        swing_y = np.abs(np.r_[after["left_y"], after["right_y"]]).max()
        status = (f"FELL at {df['t'][df['fell'].to_numpy().argmax()]:.2f} s" if fell
                  else "no fall")
        lines.append(f"  {k}: {status}; largest lateral foot position after the push "
                     f"|y_F| = {swing_y:.4f} m (nominal {float(params.robot.foot_y):g} m).")
    lines.append(scan_text)
    lines.append(f"Shown: {LOCI_WINDOW[0]:g}-{LOCI_WINDOW[1]:g} s of a {LOCI_HORIZON:g} s rollout; "
                 "grey band: the push; shaded bands: the soles' lateral extent. After a fall the "
                 "state is frozen.")
    return "\n".join(lines)


def figs10_11(params: Params, scan: pd.DataFrame, choice: dict) -> tuple[list[Figure], dict]:
    """Figs. 10-11: loci under the chosen push and under the same push 0.01 s longer."""
    mag = choice["magnitude"]
    out, frames_all = [], {}
    scan_text = ("Magnitude chosen by scanning " + ", ".join(f"{m:g}" for m in LOCI_MAGNITUDES)
                 + f" N at {LOCI_DURATION:g} s and {LOCI_DURATION + LOCI_LONGER:g} s (both methods, "
                 "vmapped rollouts): " + ("the smallest at which the previous method recovers the "
                 "shorter push and falls under the longer one while the proposed method recovers "
                 "both and regains its cycle." if choice["exact"] else
                 "NO magnitude gave the paper's contrast exactly; the smallest at which only the "
                 "previous method falls under the longer push."))
    hy = float(np.asarray(params.robot.sole_half)[1])
    for name, dur in (("fig10_11_loci", LOCI_DURATION),
                      ("fig10_11_loci_longer", LOCI_DURATION + LOCI_LONGER)):
        frames = loci_frames(params, mag, dur, LOCI_ONSET)
        frames_all[dur] = frames
        shown = {k: v[(v["t"] >= LOCI_WINDOW[0]) & (v["t"] <= LOCI_WINDOW[1])].reset_index(drop=True)
                 for k, v in frames.items()}
        which = "Figs. 10-11" if dur == LOCI_DURATION else "Figs. 10-11, push 0.01 s longer"
        title = (f"{which}: loci of the COM, ZMP and feet, proposed (Fig. 10) vs previous (Fig. 11); "
                 f"{mag:g} N x {dur:g} s toward the swing foot at {LOCI_ONSET:g} s")
        fig = plotting.plot_loci(shown, title, sole_half_y=hy)
        out.append(Figure(name, fig, _loci_caption(title, mag, dur, LOCI_ONSET, frames, params,
                                                   scan_text)))
    return out, frames_all


def push_recovery_animation(params: Params, longer: dict[str, pd.DataFrame], mag: float,
                            out: Path, quick: bool) -> dict:
    """``push_recovery.gif`` and its caption ``push_recovery.txt`` in ``out``: the rollouts
    ``longer`` (:func:`loci_frames`) of both methods under the Figs. 10-11 push of ``mag`` N
    lasting 0.01 s longer, front view (``quick``: a few frames, to exercise the writer).
    Returns :func:`write_animation`'s {"frames", "bytes"}."""
    title = (f"{mag:g} N x {LOCI_DURATION + LOCI_LONGER:g} s toward the swing foot at "
             f"{LOCI_ONSET:g} s (front view, half speed)")
    window = ANIM_WINDOW_QUICK if quick else ANIM_WINDOW
    info = write_animation(longer, out / "push_recovery.gif", float(params.robot.z0),
                           float(np.asarray(params.robot.sole_half)[1]), window=window,
                           title=title)
    cap = "\n".join([
        "Animation: the pushed point-mass rollouts of both methods side by side (front view)", "",
        f"The Figs. 10-11 push lasting 0.01 s longer: {mag:g} N x {LOCI_DURATION + LOCI_LONGER:g} s "
        f"toward the swing foot at {LOCI_ONSET:g} s. Frames {window[0]:g}-{window[1]:g} s "
        f"every {ANIM_STRIDE} ticks at {ANIM_FPS} fps (half speed), {info['frames']} frames, "
        f"{info['bytes'] / 1024:.0f} KB.",
        "Lateral (y) - vertical (z) plane: the COM (blue) at its constant height z0, lines to the "
        "sole centres (legs), the soles (green left, purple right) at their heights, the ZMP (red) "
        "with the LIPM pendulum line, the ICP (orange x), the push (black arrow, length ~ force).",
    ])
    (out / "push_recovery.txt").write_text(cap + "\n")
    return info
