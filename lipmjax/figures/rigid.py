"""``rigid_body.gif``: the Figs. 10-11 push on the MJX rigid body (:mod:`lipmjax.backends.mjx`),
rendered by MuJoCo in a subprocess whose MUJOCO_GL names a working OpenGL backend; skipped,
with a message, where none exists.
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import numpy as np

from lipmjax.backends import mjx as mb
from lipmjax.backends.mjx import render
from lipmjax.core.controller import Method
from lipmjax.core.outcome import Criterion
from lipmjax.core.params import Params
from lipmjax.figures.common import (
    ANIM_FPS,
    ANIM_STRIDE,
    LOCI_ONSET,
    RIGID_SIZE,
    RIGID_WINDOW,
    Figure,
    _with_push,
)

# re-exported: the figures' entry point probes it before the minutes of MJX compilation
gl_backend = render.gl_backend


def rigid_traces(params: Params, magnitude: float, duration: float, onset: float,
                 horizon: float) -> dict:
    """MJX rollouts (``lipmjax.backends.mjx``) of both methods under one toward-swing push:
    per method the physics state ``qpos`` (T, nq), time, fell, and the outcome."""

    n_steps = int(round(horizon / float(params.dt)))
    run = jax.jit(mb.rollout, static_argnums=(1, 2, 3))
    arrays = _with_push(params, magnitude, duration, onset)
    out = {}
    for method in (Method.PROPOSED, Method.PREVIOUS):
        _, o, trace = run(arrays, method, n_steps, True)
        out[method.name.lower()] = {
            "qpos": np.asarray(trace.qpos, np.float64),
            "t": np.asarray(trace.base.t, np.float64), "fell": np.asarray(trace.base.fell),
            "force_y": np.asarray(trace.base.force.y, np.float64),
            "fell_final": bool(o.fell), "steps": int(o.steps),
            "fall_time": float(np.asarray(o.fall_time)) if bool(o.fell) else None,
            "criterion": int(np.asarray(o.criterion))}
    return out


def tile_gif(frames: dict[str, np.ndarray], traces: dict[str, dict], gif_path: Path) -> None:
    """The rendered frames of each method ({method: (T, h, w, 3)}), side by side with each
    method's time, push and fall written on its tile, as a GIF at :data:`ANIM_FPS`."""
    from PIL import Image, ImageDraw  # Pillow (a declared dependency) writes the GIF

    tiles_of = []
    for i in range(min(len(f) for f in frames.values())):
        tiles = []
        for k, f in frames.items():
            tr = traces[k]
            img = Image.fromarray(f[i])
            draw = ImageDraw.Draw(img)
            fell = " FELL" if tr["fell"][i] else ""
            push = " push" if abs(tr["force_y"][i]) > 0 else ""
            draw.text((4, 4), f"{k} t={tr['t'][i]:.2f}s{push}{fell}", fill=(255, 255, 255))
            tiles.append(np.asarray(img))
        tiles_of.append(np.concatenate(tiles, axis=1))
    pal = [Image.fromarray(f).quantize(colors=64, method=Image.Quantize.MEDIANCUT)
           for f in tiles_of]
    pal[0].save(gif_path, save_all=True, append_images=pal[1:], duration=int(1000 / ANIM_FPS),
                loop=0, optimize=True)


def rigid_animation(params: Params, magnitude: float, duration: float, outdir: Path,
                    log=print) -> Figure | None:
    """``rigid_body.gif``: the MJX rigid body under the Figs. 10-11 push, rendered by MuJoCo,
    if an OpenGL context (EGL / OSMesa) exists; otherwise a one-line skip message and None
    (checked first, before the minutes of MJX compilation). A rendering that fails raises
    RuntimeError with the renderer's last error line."""
    backend = render.gl_backend()
    if backend is None:
        log("rigid_body.gif: SKIPPED - no OpenGL context for MuJoCo's renderer "
            "(tried MUJOCO_GL=egl and osmesa)")
        return None
    t0 = time.perf_counter()
    traces = rigid_traces(params, magnitude, duration, LOCI_ONSET, RIGID_WINDOW[1])
    elapsed = time.perf_counter() - t0
    clips = {}
    for k, tr in traces.items():
        keep = np.flatnonzero(tr["t"] >= RIGID_WINDOW[0])[::ANIM_STRIDE]
        clips[k] = {c: tr[c][keep] for c in ("qpos", "t", "fell", "force_y")}
    try:
        frames = render.render_states({k: c["qpos"] for k, c in clips.items()}, RIGID_SIZE)
    except render.RenderError as err:
        raise RuntimeError(str(err)) from None
    if frames is None:  # the context went away between the probe and the rendering
        log("rigid_body.gif: SKIPPED - no OpenGL context for MuJoCo's renderer")
        return None
    gif = outdir / "rigid_body.gif"
    tile_gif(frames, clips, gif)
    title = "Rigid body (MJX backend) under the Figs. 10-11 push, rendered by MuJoCo"

    def status(tr):
        if not tr["fell_final"]:
            return f"no fall by {RIGID_WINDOW[1]:g} s"
        return (f"FELL at {tr['fall_time']:.2f} s ({Criterion(tr['criterion']).name.lower()})"
                + (", before the push" if tr["fall_time"] <= LOCI_ONSET else ""))

    outcome = "; ".join(f"{k}: {status(tr)}, {tr['steps']} steps" for k, tr in traces.items())
    caption = "\n".join([
        title, "",
        f"lipmjax.backends.mjx.rollout (default MjxParams) of both methods, {magnitude:g} N x "
        f"{duration:g} s toward the swing foot at {LOCI_ONSET:g} s; frames {RIGID_WINDOW[0]:g}-"
        f"{RIGID_WINDOW[1]:g} s every {ANIM_STRIDE} ticks at {ANIM_FPS} fps (half speed), "
        f"rendered with MUJOCO_GL={backend}, front view (looking along -x: the robot's left on the right).",
        f"Outcomes: {outcome}. Simulation {elapsed:.0f} s (mostly compilation).",
    ])
    return Figure("rigid_body", None, caption, {"gif": str(gif)})
