"""MuJoCo's offscreen rendering of recorded rigid-body states (``MjxTrace.qpos``), shared by the
paper's ``rigid_body.gif`` (:mod:`lipmjax.figures.rigid`) and the explorer's rendered frames
(:mod:`lipmjax.explore.rigid`).

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when ``mujoco`` is first imported, and a
process that has already imported it (every lipmjax process: the model is loaded at import of
the rigid backend) cannot switch. So the rendering runs in a child process whose environment
names a backend that works here (:func:`gl_backend`, probed once per process):
:func:`render_states` writes the states to a temporary ``.npz``, runs this module as a script
in the child, and reads the frames back. On a headless machine with neither EGL nor OSMesa
there is no backend; callers say so and go on without frames.
"""

from __future__ import annotations

import functools
import io
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from lipmjax.backends.mjx.model import load_model

# the camera: in front of the robot (azimuth 180: it looks along -x at the robot's front, so the
# robot's left, +y, is on the right of the picture), slightly from above, at the hips' height
FRONT = {"azimuth": 180.0, "elevation": -6.0, "distance": 0.95, "lookat": (0.0, 0.0, 0.26)}


@functools.cache
def gl_backend() -> str | None:
    """The first MUJOCO_GL backend (egl, osmesa) that can create a rendering context here,
    probed in a subprocess (MUJOCO_GL is read when mujoco is imported); None if none can.
    Probed once per process."""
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


def render_frames(qpos, size: tuple[int, int], camera: dict = FRONT) -> np.ndarray:
    """MuJoCo's picture of each physics state of ``qpos`` (T, nq) of the package's model,
    ``size`` = (width, height) pixels: (T, height, width, 3) uint8. Runs only in a process
    whose MUJOCO_GL names a working backend (the child of :func:`render_states`)."""
    import mujoco

    m = load_model()
    qpos = np.asarray(qpos, np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != m.nq:
        raise ValueError(f"qpos of shape {qpos.shape}: expected (states, {m.nq})")
    d = mujoco.MjData(m)
    w, h = size
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.azimuth, cam.elevation, cam.distance = (camera["azimuth"], camera["elevation"],
                                                camera["distance"])
    out = np.empty((len(qpos), h, w, 3), np.uint8)
    with mujoco.Renderer(m, h, w) as renderer:
        for i, q in enumerate(qpos):
            d.qpos[:] = q
            mujoco.mj_forward(m, d)
            cam.lookat[:] = camera["lookat"]
            renderer.update_scene(d, camera=cam)
            out[i] = renderer.render()
    return out


class RenderError(RuntimeError):
    """MuJoCo's renderer failed in its child process (the message: its last error line)."""


def render_states(states: dict[str, np.ndarray], size: tuple[int, int],
                  timeout: float = 600.0) -> dict[str, np.ndarray] | None:
    """:func:`render_frames` of each entry of ``states`` ({key: qpos (T, nq)}) in one child
    process with a working MUJOCO_GL: {key: (T, height, width, 3) uint8}; None where no OpenGL
    backend exists (:func:`gl_backend`). Raises :class:`RenderError` if the renderer fails."""
    backend = gl_backend()
    if backend is None:
        return None
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend,
           "JAX_PLATFORMS": "cpu"}  # the child needs no accelerator
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "states.npz", Path(tmp) / "frames.npz"
        arrays: dict[str, Any] = {k: np.asarray(v, np.float64) for k, v in states.items()}
        np.savez(src, **arrays)
        res = subprocess.run([sys.executable, "-m", "lipmjax.backends.mjx.render", str(src),
                              str(dst), str(size[0]), str(size[1])], env=env,
                             capture_output=True, text=True, timeout=timeout)
        if res.returncode != 0:
            last = (res.stderr.strip().splitlines() or ["no message"])[-1][:300]
            raise RenderError(f"MuJoCo's renderer (MUJOCO_GL={backend}) failed: {last}")
        with np.load(dst) as frames:
            return {k: frames[k] for k in frames.files}


def jpeg(frame: np.ndarray, quality: int = 80) -> bytes:
    """One frame (height, width, 3) uint8 as JPEG bytes (Pillow)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(frame).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def _main(argv: list[str]) -> None:
    src, dst, width, height = argv
    with np.load(src) as states:
        frames: dict[str, Any] = {k: render_frames(states[k], (int(width), int(height)))
                                  for k in states.files}
    np.savez(dst, **frames)


if __name__ == "__main__":
    _main(sys.argv[1:])
