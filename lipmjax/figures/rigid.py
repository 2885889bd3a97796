"""``rigid_body.gif``: the Figs. 10-11 push on the MJX rigid body (:mod:`lipmjax.backends.mjx`),
rendered by MuJoCo in a subprocess whose MUJOCO_GL names a working OpenGL backend; skipped,
with a message, where none exists.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

from lipmjax.backends import mjx as mb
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

# the renderer's subprocess imports the function from the package (lipmjax.figures re-exports it)
RIGID_RENDER_SCRIPT = """
import sys, numpy as np
from lipmjax.figures import render_rigid_gif
render_rigid_gif(sys.argv[1], sys.argv[2])
"""


def gl_backend() -> str | None:
    """The first MUJOCO_GL backend (egl, osmesa) that can create a rendering context here,
    probed in a subprocess (MUJOCO_GL is read when mujoco is imported); None if none can."""
    probe = ("import mujoco\n"
             "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\".1\"/>"
             "</worldbody></mujoco>')\n"
             "r = mujoco.Renderer(m, 16, 16); d = mujoco.MjData(m); mujoco.mj_forward(m, d)\n"
             "r.update_scene(d); assert r.render().shape == (16, 16, 3)\n")
    for backend in ("egl", "osmesa"):
        env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
        try:
            res = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                                 timeout=60)
        except subprocess.TimeoutExpired:
            continue
        if res.returncode == 0:
            return backend
    return None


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


def render_rigid_gif(npz_path: str, gif_path: str) -> None:
    """Render the rigid-body qpos traces in ``npz_path`` (keys ``<method>_qpos``, ``_t``,
    ``_fell``, ``_force``) with MuJoCo's renderer, side by side, into a GIF. Run in a process
    whose MUJOCO_GL names a working backend (see :func:`gl_backend`)."""
    import mujoco
    from PIL import Image, ImageDraw  # Pillow (a declared dependency) writes the GIF

    data = np.load(npz_path)
    methods = [k[:-5] for k in data.files if k.endswith("_qpos")]
    m = mb.load_model()
    d = mujoco.MjData(m)
    w, h = RIGID_SIZE
    renderer = mujoco.Renderer(m, h, w)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.azimuth, cam.elevation, cam.distance = 180.0, -6.0, 0.95
    frames = []
    n = min(len(data[f"{k}_t"]) for k in methods)
    for i in range(0, n, ANIM_STRIDE):
        tiles = []
        for k in methods:
            d.qpos[:] = data[f"{k}_qpos"][i]
            mujoco.mj_forward(m, d)
            cam.lookat[:] = [0.0, 0.0, 0.26]
            renderer.update_scene(d, camera=cam)
            img = Image.fromarray(renderer.render())
            draw = ImageDraw.Draw(img)
            fell = " FELL" if data[f"{k}_fell"][i] else ""
            push = " push" if abs(data[f"{k}_force"][i]) > 0 else ""
            draw.text((4, 4), f"{k} t={data[f'{k}_t'][i]:.2f}s{push}{fell}", fill=(255, 255, 255))
            tiles.append(np.asarray(img))
        frames.append(np.concatenate(tiles, axis=1))
    pal = [Image.fromarray(f).quantize(colors=64, method=Image.Quantize.MEDIANCUT) for f in frames]
    pal[0].save(gif_path, save_all=True, append_images=pal[1:], duration=int(1000 / ANIM_FPS),
                loop=0, optimize=True)


def rigid_animation(params: Params, magnitude: float, duration: float, outdir: Path,
                    log=print) -> Figure | None:
    """``rigid_body.gif``: the MJX rigid body under the Figs. 10-11 push, rendered by MuJoCo,
    if an OpenGL context (EGL / OSMesa) exists; otherwise a one-line skip message and None
    (checked first, before the minutes of MJX compilation). A rendering that fails raises
    RuntimeError with the renderer's last error line."""
    backend = gl_backend()
    if backend is None:
        log("rigid_body.gif: SKIPPED - no OpenGL context for MuJoCo's renderer "
            "(tried MUJOCO_GL=egl and osmesa)")
        return None
    t0 = time.perf_counter()
    traces = rigid_traces(params, magnitude, duration, LOCI_ONSET, RIGID_WINDOW[1])
    elapsed = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        npz = Path(tmp) / "rigid.npz"
        arrays = {}
        for k, tr in traces.items():
            keep = tr["t"] >= RIGID_WINDOW[0]
            arrays.update({f"{k}_qpos": tr["qpos"][keep], f"{k}_t": tr["t"][keep],
                           f"{k}_fell": tr["fell"][keep], f"{k}_force": tr["force_y"][keep]})
        np.savez(npz, **arrays)
        env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
        gif = outdir / "rigid_body.gif"
        res = subprocess.run([sys.executable, "-c", RIGID_RENDER_SCRIPT, str(npz), str(gif)],
                             env=env, capture_output=True, text=True, timeout=600)
        if res.returncode != 0:
            last = (res.stderr.strip().splitlines() or ["no message"])[-1][:300]
            raise RuntimeError(f"MuJoCo's renderer (MUJOCO_GL={backend}) failed: {last}")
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
        f"rendered with MUJOCO_GL={backend}, front view (looking along +x).",
        f"Outcomes: {outcome}. Simulation {elapsed:.0f} s (mostly compilation).",
    ])
    return Figure("rigid_body", None, caption, {"gif": str(gif)})
