"""The rigid robot in the explorer's animation, from the physics state an MJX rollout records
every tick (``MjxTrace.qpos``, the state at the start of the tick):

- :func:`stick_frames`: the points of mighty's legs and trunk over time, by MuJoCo's forward
  kinematics on the host (``mj_kinematics`` and ``mj_comPos`` of the package's MJCF,
  :func:`lipmjax.backends.mjx.load_model`); needs no OpenGL, so the page always has it;
- :func:`rendered_frames`: MuJoCo's own pictures of the robot every :data:`RENDER_STRIDE` ticks
  (:func:`lipmjax.backends.mjx.render.render_states`, in a child process with EGL or OSMesa),
  where such a context exists; elsewhere a note that says why there are none.
"""

from __future__ import annotations

import base64
import functools
import time

import numpy as np

from lipmjax.backends.mjx import load_model, render

RENDER_STRIDE = 4  # ticks per rendered frame (0.04 s at dt = 0.01 s)
RENDER_SIZE = (320, 260)  # [px] per method (width, height)

# the stick figure's points: (name, body, what) with what "origin" (the body's frame origin,
# i.e. its joint), a geom name (that geom's centre), or "top" (the chest box's top centre)
POINTS = (
    ("head", "torso", "top"),  # the top of the chest box
    ("pelvis", "torso", "origin"),
    *((f"{side}_{name}", f"{s}_{body}", "origin")
      for side, s in (("left", "l"), ("right", "r"))
      for name, body in (("hip", "thigh"), ("knee", "shank"), ("ankle", "foot"))),
    *((f"{side}_{end}", f"{s}_foot", f"{s}_sole_{corner}")
      for side, s in (("left", "l"), ("right", "r"))
      for end, corner in (("toe", "fl"), ("toe2", "fr"), ("heel", "bl"), ("heel2", "br"))),
)
# the lines of the figure, point to point
LINKS = (("head", "pelvis"), ("pelvis", "left_hip"), ("pelvis", "right_hip"),
         *((f"{s}_hip", f"{s}_knee") for s in ("left", "right")),
         *((f"{s}_knee", f"{s}_ankle") for s in ("left", "right")),
         *((f"{s}_ankle", f"{s}_{end}") for s in ("left", "right") for end in ("toe", "heel")),
         *((f"{s}_{a}", f"{s}_{b}") for s in ("left", "right")
           for a, b in (("toe", "heel"), ("toe2", "heel2"), ("toe", "toe2"), ("heel", "heel2"))))


@functools.cache
def _model():
    import mujoco

    m = load_model()
    return m, mujoco.MjData(m)


def body_points(qpos) -> dict[str, np.ndarray]:
    """The stick figure's points (:data:`POINTS`) and the whole body's centre of mass
    (``com``) for each physics state of ``qpos`` (T, nq) [m, world]: {name: (T, 3)}. Raises
    ValueError for a ``qpos`` whose width is not the model's ``nq``."""
    import mujoco

    m, d = _model()
    qpos = np.asarray(qpos, np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != m.nq:
        raise ValueError(f"qpos of shape {qpos.shape}: expected (ticks, {m.nq}), the physics "
                         "states of an MJX rollout's trace (MjxTrace.qpos)")
    body = functools.partial(mujoco.mj_name2id, m, mujoco.mjtObj.mjOBJ_BODY)
    geom = functools.partial(mujoco.mj_name2id, m, mujoco.mjtObj.mjOBJ_GEOM)
    chest = geom("chest")
    top = np.array(m.geom_pos[chest]) + np.array([0.0, 0.0, m.geom_size[chest][2]])
    out = {name: np.empty((len(qpos), 3)) for name, _, _ in POINTS}
    out["com"] = np.empty((len(qpos), 3))
    torso = body("torso")
    for t, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        for name, b, what in POINTS:
            i = body(b)
            if what == "origin":
                out[name][t] = d.xpos[i]
            elif what == "top":
                out[name][t] = d.xpos[i] + d.xmat[i].reshape(3, 3) @ top
            else:
                out[name][t] = d.geom_xpos[geom(what)]
        out["com"][t] = d.subtree_com[torso]
    return out


def stick_frames(qpos) -> dict:
    """:func:`body_points` as the page's JSON: {"points": {name: [[x, y, z], ...]}, "links":
    [[a, b], ...]}."""
    pts = body_points(qpos)
    return {"points": {k: np.round(v, 6).tolist() for k, v in pts.items()},
            "links": [list(link) for link in LINKS]}


def rendered_frames(states: dict[str, np.ndarray], stride: int = RENDER_STRIDE,
                    size: tuple[int, int] = RENDER_SIZE) -> dict:
    """MuJoCo's pictures of each method's states ({method: qpos (T, nq)}) every ``stride``-th
    tick, as the page's JSON: {"stride", "size", "gl", "render_s", "frames": {method: [JPEG
    data URL, ...]}}; where no OpenGL backend exists or the renderer fails, {"note": why}."""
    t0 = time.perf_counter()
    try:
        frames = render.render_states({k: np.asarray(q)[::stride] for k, q in states.items()},
                                      size)
    except render.RenderError as err:
        return {"note": f"no rendered frames: {err}"}
    if frames is None:
        return {"note": "no rendered frames: MuJoCo's offscreen renderer found no OpenGL "
                        "context here (tried MUJOCO_GL=egl and osmesa); the stick figure "
                        "above shows the same states"}
    urls = {k: ["data:image/jpeg;base64," + base64.b64encode(render.jpeg(f)).decode("ascii")
                for f in v] for k, v in frames.items()}
    return {"stride": stride, "size": list(size), "gl": render.gl_backend(),
            "render_s": time.perf_counter() - t0, "frames": urls}
