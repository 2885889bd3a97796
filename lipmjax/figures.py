"""The paper's figures, regenerated from the package's code: ``lipmjax figures OUTDIR``.

Every curve is computed by the library's pure functions (eqs. (5)-(9) from
:mod:`lipmjax.oscillator`, eq. (29)-(30) from :mod:`lipmjax.dynamics`, eqs. (31)-(35) from
:mod:`lipmjax.proposed`, the rollouts of :mod:`lipmjax.rollout`, the sweeps of
:mod:`lipmjax.sweep`); nothing is hard-coded. The module has three layers:

* **data** (``eq9_trajectories``, ``potential_trajectories``, ``*_field``,
  ``contrast_push_scan``, ``loci_frames``, ``run_push_map``, ``rigid_traces``, ...): small JAX
  helpers around the library's pure functions, jitted and vmapped here because this is an entry
  point (the library itself never jits: CONTRIBUTING.md). They return NumPy arrays or DataFrames.
* **plots** (``plot_*``): matplotlib only, from arrays / DataFrames (no JAX: CONTRIBUTING.md).
* **figures** (``fig*``): data + plot + caption, each returning a :class:`Figure`;
  :func:`main` saves ``<name>.png`` and ``<name>.txt`` (title and parameters) for each.

| file | paper | what |
|---|---|---|
| ``fig2_phase_portrait`` | Fig. 2 | eq. (9) in (y - d_y, ydot / zeta), limit cycle, S1 / S3 |
| ``fig4_potential_phase_space`` | Fig. 4 | phi of eq. (29), the mode axes of eq. (26) |
| ``fig5_potential_trajectories`` | Fig. 5 | Phi of eq. (30) along LIPM trajectories |
| ``fig7_vertical_velocity`` | Fig. 7 | eq. (31) over (z_F - h, Phi) |
| ``fig8_horizontal_velocity`` | Fig. 8 | eq. (32) over (x_F - d_x_F, Phi), as read and as printed |
| ``fig10_11_loci`` / ``fig10_11_loci_longer`` | Figs. 10-11 | loci under a lateral push |
| ``push_maps`` / ``push_maps_onset`` | - | push-recovery maps of both methods (a sweep) |
| ``push_recovery.gif`` | Fig. 9 | frontal view of the pushed point-mass rollouts |
| ``rigid_body.gif`` | Fig. 9 | the same push on the MJX rigid body (needs an OpenGL context) |
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from lipmjax import plotting  # noqa: E402
from lipmjax.params import Params  # noqa: E402
from lipmjax.vec import Vec2  # noqa: E402

# ------------------------------------------------------------------------ parameters
# Fig. 2: eq. (9) integrated by RK4 (the continuous system the paper draws; the controller's
# 0.01 s zero-order hold makes a slightly larger cycle, docs/model.md).
FIG2_RHOS = (1.0, 0.6)  # rho = 1: harmonic cycle (our lateral default); 0.6: a smaller cycle
FIG2_DT = 1e-3  # [s] RK4 step
FIG2_T_END = 12.0  # [s]
# Starting states (y - d_y, ydot / zeta) [m]: inside and outside the cycle, two through S1 / S3
# that recover, two whose ICP lies beyond the support edge (they fall).
FIG2_STARTS = ((0.002, 0.0), (0.0, -0.004), (0.03, 0.0), (-0.024, 0.03), (0.0, 0.045),
               (0.0, -0.06), (0.0, 0.085), (-0.05, -0.035))
FIG2_WINDOW = 0.1  # [m] half width of the plotted phase plane

# Fig. 5: the paper's initial condition [x y z] = [0.1 0.1 0.2] m, |v| = 1.2 m/s; ZMP held at 0.
FIG5_COM0 = (0.1, 0.1)  # [m]
FIG5_Z0 = 0.2  # [m]
FIG5_SPEED = 1.2  # [m/s]
FIG5_DIRECTIONS = tuple(float(d) for d in range(0, 360, 30))  # [deg] from +x toward +y
FIG5_DT = 0.002  # [s]
FIG5_T_END = 0.3  # [s]

# Figs. 7-8: the parameter values of the paper's pictures (no units given in the paper).
PAPER_FIG7 = {"a": 0.1, "v_max": 1.0}
PAPER_FIG8 = {"b": 10.0, "c": 0.1, "k_p": 0.1}

# Figs. 10-11: a lateral push from the pivot toward the swing foot (the paper's experiment).
# The onset was chosen by scanning onsets over one cycle (2.0-2.84 s) at 1 N resolution: at
# 2.44 s the previous method recovers a 0.1 s push only with a small early step and falls when
# the push lasts 0.01 s longer, while the proposed one steps out and recovers both (the
# paper's Fig. 9 snapshots span 2.50-2.90 s). The magnitude is found by the scan below.
LOCI_ONSET = 2.44  # [s]
LOCI_DURATION = 0.10  # [s]
LOCI_LONGER = 0.01  # [s] "the perturbation applied 0.01 s longer" (Sec. IV)
LOCI_MAGNITUDES = tuple(float(m) for m in np.arange(18.0, 34.0, 1.0))  # [N] scanned
# [s] 800 ticks: the same compiled recorded rollout as the sweep's cycle reference (settle 2 s
# + 6 s), so the figures compile it once.
LOCI_HORIZON = 8.0
LOCI_WINDOW = (1.9, 4.6)  # [s] shown in the loci plots

# Push-recovery maps (a sweep through lipmjax.sweep).
MAP_FULL = {"impulse": {"start": 0.0, "stop": 5.0, "num": 41},
            "duration": [0.05, 0.1, 0.2, 0.3], "onset_phase": {"start": 0.0, "stop": 0.96875,
                                                               "num": 32}}
MAP_QUICK = {"impulse": [0.0, 1.5, 3.0, 4.5], "duration": [0.05, 0.1],
             "onset_phase": [0.0, 0.5]}
MAP_HORIZON = 5.0  # [s] (onsets 2.0 .. 2.9 s: at least 2 s of recovery afterwards)

# Animations.
ANIM_WINDOW = (2.2, 4.0)  # [s]
ANIM_WINDOW_QUICK = (2.4, 2.6)  # [s] quick mode: a few frames, to exercise the writer
ANIM_STRIDE = 2  # ticks per frame (0.02 s)
ANIM_FPS = 25  # frames per second of the GIF: half speed at a stride of 2 ticks
RIGID_WINDOW = (2.2, 3.6)  # [s] rigid-body clip (MJX rollout, rendered by MuJoCo)
RIGID_SIZE = (300, 260)  # [px] per method (width, height)

PNG_DPI = 110


@dataclasses.dataclass
class Figure:
    """A figure with its caption (the first line is the title) and the numbers it shows."""

    name: str
    fig: object
    caption: str
    data: dict = dataclasses.field(default_factory=dict)


def _zeta(params: Params) -> float:
    return math.sqrt(float(params.robot.g) / float(params.robot.z0))


def _y_range(params: Params) -> tuple[float, float]:
    """[y_Zmin, y_Zmax] of eq. (5) with both soles on the floor at their nominal places."""
    edge = float(params.robot.foot_y) + float(np.asarray(params.robot.sole_half)[1])
    dy = float(np.asarray(params.oscillator.com_ref)[1])
    return dy - edge, dy + edge


def _osc_y(params: Params, rho: float) -> dict:
    osc = params.oscillator
    return {"q": float(np.asarray(osc.q)[1]), "rho": float(rho), "k": float(osc.k),
            "r": float(osc.r), "dy": float(np.asarray(osc.com_ref)[1])}


# ======================================================================= data (JAX)


def eq9_trajectories(params: Params, rho: float, starts, t_end: float = FIG2_T_END,
                     dt: float = FIG2_DT) -> dict:
    """eq. (9): the lateral COM under the oscillator (eqs. 6-8) and the 1-D saturation of
    eq. (5) onto [y_Zmin, y_Zmax] (both soles down), integrated by RK4.

    ``starts``: (n, 2) initial (y - d_y, ydot / zeta) [m]. Returns NumPy arrays ``t`` (T,),
    ``dev`` and ``v_zeta`` (n, T) [m], ``zmp_des`` (n, T) [m] (unsaturated, eq. 6).
    """
    o = _osc_y(params, rho)
    zeta0 = _zeta(params)
    mass = float(params.robot.mass)
    y_min, y_max = _y_range(params)
    n = int(round(t_end / dt)) + 1
    states, zmp_des = _eq9_rk4(jnp.asarray(starts, jnp.float32), jnp.float32(rho), o["dy"],
                               zeta0, o["q"], o["k"], o["r"], mass, y_min, y_max, dt, n)
    states = np.asarray(states, np.float64)
    return {"t": np.arange(states.shape[1]) * dt, "dev": states[..., 0] - o["dy"],
            "v_zeta": states[..., 1] / zeta0, "zmp_des": np.asarray(zmp_des, np.float64)}


@functools.partial(jax.jit, static_argnums=(10, 11))
def _eq9_rk4(starts, rho, dy, zeta0, q, k, r, mass, y_min, y_max, dt, n):
    """RK4 of eq. (9) from each start, vmapped; ``rho`` and the gains are traced (one
    compilation serves every panel)."""
    from lipmjax import dynamics, oscillator

    def zmp_of(y, yd):
        zmp_des = oscillator.desired_zmp(y, yd, dy, zeta0, q, rho, k, r)
        return zmp_des, jnp.clip(zmp_des, y_min, y_max)  # eq. (5), exact in 1-D

    def deriv(s):
        _, zmp = zmp_of(s[0], s[1])
        return jnp.stack([s[1], dynamics.com_accel(s[0], zmp, 0.0, mass, zeta0)])

    def rk4(s, _):
        k1 = deriv(s)
        k2 = deriv(s + 0.5 * dt * k1)
        k3 = deriv(s + 0.5 * dt * k2)
        k4 = deriv(s + dt * k3)
        new = s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        # a trajectory far outside the plot has diverged (a fall): hold it there, finite
        return jnp.where(jnp.abs(new[0] - dy) > 1.0, s, new), s

    def one(start):
        s0 = jnp.stack([dy + start[0], start[1] * zeta0])
        _, states = jax.lax.scan(rk4, s0, None, length=n)
        zmp_des, _ = zmp_of(states[:, 0], states[:, 1])
        return states, zmp_des

    return jax.vmap(one)(starts)


def eq9_desired_zmp(params: Params, rho: float, dev, v_zeta) -> np.ndarray:
    """The desired ZMP of eq. (6) [m] on a grid of (y - d_y, ydot / zeta); eq. (5) is in case
    S1 where it exceeds y_Zmax, S3 where it is below y_Zmin, S2 between."""
    from lipmjax import oscillator

    o = _osc_y(params, rho)
    zeta0 = _zeta(params)
    zmp = oscillator.desired_zmp(o["dy"] + jnp.asarray(dev), jnp.asarray(v_zeta) * zeta0,
                                 o["dy"], zeta0, o["q"], o["rho"], o["k"], o["r"])
    return np.asarray(zmp, float)


def cycle_radius(params: Params, rho: float, traj: dict, index: int) -> dict:
    """gamma (eq. 8) of trajectory ``index`` over its last limit-cycle period: mean, min, max
    [m], against the analytic radius of :func:`lipmjax.oscillator.limit_cycle_radius`."""
    from lipmjax import oscillator

    o = _osc_y(params, rho)
    zeta0 = _zeta(params)
    period = oscillator.limit_cycle_period(zeta0, o["q"])
    last = traj["t"] >= traj["t"][-1] - period
    gam = np.sqrt(traj["dev"][index, last] ** 2 + traj["v_zeta"][index, last] ** 2 / o["q"])
    return {"measured_mean": float(gam.mean()), "measured_min": float(gam.min()),
            "measured_max": float(gam.max()),
            "analytic": oscillator.limit_cycle_radius(o["q"], o["rho"], o["k"], o["r"])}


def cycle_period(params: Params, traj: dict, index: int) -> dict:
    """Period [s] of trajectory ``index`` over its second half: the mean interval between
    upward zero crossings of y - d_y (linearly interpolated), against
    :func:`lipmjax.oscillator.limit_cycle_period` (on the cycle f = 0, so eq. (9) is the
    harmonic oscillator of period 2 pi / (zeta sqrt(q)) for every rho)."""
    from lipmjax import oscillator

    t, y = traj["t"], traj["dev"][index]
    half = t >= t[-1] / 2
    t, y = t[half], y[half]
    up = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    tc = t[up] + (t[up + 1] - t[up]) * (-y[up]) / (y[up + 1] - y[up])
    q = float(np.asarray(params.oscillator.q)[1])
    return {"measured": float(np.mean(np.diff(tc))),
            "analytic": oscillator.limit_cycle_period(_zeta(params), q)}


def lipm_modes(y_t, yd_t):
    """eq. (26): the normalised unstable and stable modes (w1, w2) of the dimensionless LIPM
    from (y~, dy~/dt~)."""
    s = 1.0 / math.sqrt(2.0)
    return s * (y_t + yd_t), s * (y_t - yd_t)


def potential_grid(zeta0: float, z0: float, y_t, yd_t) -> np.ndarray:
    """eq. (29) on a grid of the dimensionless state y~ = (y - y_Z-bar) / z0 and
    dy~/dt~ = ydot / (zeta z0), through :func:`lipmjax.dynamics.potential` (eq. 30 with
    x = x_Z-bar)."""
    from lipmjax import dynamics

    y_t, yd_t = np.broadcast_arrays(np.asarray(y_t, float), np.asarray(yd_t, float))
    zero = jnp.zeros(y_t.shape)
    pos = jnp.stack([zero, jnp.asarray(y_t) * z0], -1)
    vel = jnp.stack([zero, jnp.asarray(yd_t) * zeta0 * z0], -1)
    zmp = Vec2(jnp.zeros(()), jnp.zeros(()))
    return np.asarray(dynamics.potential(Vec2.of(pos), Vec2.of(vel), zmp, zeta0, z0))


def lipm_flow(zeta0: float, z0: float, y_t, yd_t) -> tuple[np.ndarray, np.ndarray]:
    """The dimensionless LIPM flow (dy~/dt~, d2y~/dt~2) of eq. (24) via eq. (2)."""
    from lipmjax import dynamics

    acc = np.asarray(dynamics.com_accel(np.asarray(y_t) * z0, 0.0, 0.0, 1.0, zeta0))
    return np.asarray(yd_t, float), acc / (zeta0**2 * z0)


def potential_trajectories(com0=FIG5_COM0, z0: float = FIG5_Z0, speed: float = FIG5_SPEED,
                           directions=FIG5_DIRECTIONS, t_end: float = FIG5_T_END,
                           dt: float = FIG5_DT, g: float = 9.8) -> dict:
    """Horizontal LIPM trajectories (eqs. 1-2, exact step, ZMP held at the origin) from
    ``com0`` with speed ``speed`` in each direction [deg], and Phi of eq. (30) along them.

    Returns ``t`` (T,), ``pos`` / ``vel`` (n, T, 2), ``phi`` (n, T), ``directions`` (n,).
    """
    from lipmjax import dynamics

    zeta0 = math.sqrt(g / z0)
    zmp = jnp.zeros(2)
    n = int(round(t_end / dt)) + 1

    def one(direction):
        rad = jnp.deg2rad(direction)
        vel0 = speed * jnp.stack([jnp.cos(rad), jnp.sin(rad)])

        def body(s, _):
            nxt = dynamics.lipm_step(s[0], s[1], zmp, jnp.zeros(2), 1.0, zeta0, dt)
            return nxt, s

        _, (pos, vel) = jax.lax.scan(body, (jnp.asarray(com0, jnp.float32), vel0), None, length=n)
        return pos, vel, dynamics.potential(Vec2.of(pos), Vec2.of(vel), Vec2.of(zmp), zeta0, z0)

    pos, vel, phi = jax.jit(jax.vmap(one))(jnp.asarray(directions, jnp.float32))
    return {"t": np.arange(n) * dt, "pos": np.asarray(pos, np.float64),
            "vel": np.asarray(vel, np.float64), "phi": np.asarray(phi, np.float64),
            "directions": np.asarray(directions, float), "zeta": zeta0, "z0": z0}


def vertical_velocity_field(z_minus_h, phi, a: float, v_max: float, h: float = 0.025):
    """eq. (31) d_v_z(z_F - h, Phi) on a grid, by :func:`lipmjax.proposed.vertical_velocity`."""
    from lipmjax import proposed

    return np.asarray(proposed.vertical_velocity(np.asarray(z_minus_h) + h, np.asarray(phi), h,
                                                 a, v_max))


def horizontal_velocity_field(x_minus_dest, phi, b: float, c: float, k_p: float,
                              printed: bool = False):
    """eq. (32) d_v_x(x_F - d_x_F, Phi) = gain(Phi) (d_x_F - x_F) on a grid.

    ``printed=False``: the gain as we read it, :func:`lipmjax.proposed.horizontal_gain`
    (alpha(-b Phi), docs/model.md). ``printed=True``: the gain as the paper prints it,
    alpha(+b Phi), i.e. the same function with the sign of b flipped back. Properties 6-7
    (not in the printed equation) are not part of this field.
    """
    from lipmjax import proposed

    gain = proposed.horizontal_gain(np.asarray(phi), -b if printed else b, c, k_p)
    return np.asarray(gain) * -np.asarray(x_minus_dest)


def _with_push(params: Params, magnitude, duration, onset):

    from lipmjax.params import as_arrays

    arrays = as_arrays(params)
    dtype = arrays.dt.dtype
    push = arrays.push.replace(magnitude=jnp.asarray(magnitude, dtype),
                               duration=jnp.asarray(duration, dtype),
                               onset=jnp.asarray(onset, dtype), toward_swing=jnp.array(True))
    return arrays.replace(push=push)


def contrast_push_scan(params: Params, magnitudes=LOCI_MAGNITUDES, onset: float = LOCI_ONSET,
                       duration: float = LOCI_DURATION, longer: float = LOCI_LONGER,
                       horizon: float = LOCI_HORIZON) -> pd.DataFrame:
    """Toward-swing pushes of each magnitude [N] at ``onset``, lasting ``duration`` and
    ``duration + longer``, on both methods: one vmapped rollout per method.

    Returns one row per (method, magnitude, duration): fell, steps, peak_width, regained.
    """
    from lipmjax.controller import Method
    from lipmjax.rollout import rollout

    n_steps = int(round(horizon / float(params.dt)))
    mags, durs = np.meshgrid(np.asarray(magnitudes, float), [duration, duration + longer],
                             indexing="ij")
    rows = []
    for method in (Method.PREVIOUS, Method.PROPOSED):
        def one(m, d, method=method):
            _, out, _ = rollout(_with_push(params, m, d, onset), method, n_steps)
            return out.fell, out.steps, out.peak_width, out.regained

        fell, steps, width, regained = jax.jit(jax.vmap(one))(jnp.asarray(mags.ravel()),
                                                              jnp.asarray(durs.ravel()))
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


def loci_frames(params: Params, magnitude: float, duration: float, onset: float = LOCI_ONSET,
                horizon: float = LOCI_HORIZON) -> dict[str, pd.DataFrame]:
    """Recorded rollouts of both methods under one toward-swing push, as trace frames
    (:func:`lipmjax.results.trace_frame`) with the swing foot's landing target added."""
    from lipmjax.controller import Method
    from lipmjax.results import trace_frame
    from lipmjax.rollout import rollout

    n_steps = int(round(horizon / float(params.dt)))
    run = jax.jit(rollout, static_argnums=(1, 2, 3))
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


def push_map_config(quick: bool, out_name: str = "figures_push_maps") -> dict:
    """The sweep config (as a dict for :func:`lipmjax.sweep.config.parse_config`) of the
    push-recovery maps: toward-swing pushes in impulse x duration x onset phase."""
    return {
        "sweep": {"name": "figures_push_maps" + ("_quick" if quick else ""),
                  "methods": ["previous", "proposed"], "horizon": MAP_HORIZON,
                  "output": out_name, "seed": 0, "replicas": 1, "settle": 2.0},
        "axes": {**(MAP_QUICK if quick else MAP_FULL), "direction": ["toward_swing"]},
    }


def run_push_map(cfg_dict: dict, out_dir: Path) -> pd.DataFrame:
    """Run the sweep ``cfg_dict`` into ``out_dir`` (lipmjax.sweep) and return its table."""
    from lipmjax.sweep.config import parse_config
    from lipmjax.sweep.runner import run_sweep

    cfg = parse_config(cfg_dict, "figures")
    run_sweep(cfg, Path(out_dir), progress=False, log=lambda *_: None)
    return pd.read_parquet(Path(out_dir) / "results.parquet")


# ====================================================================== plots (matplotlib)


def plot_phase_portrait(panels: list[dict], title: str = ""):
    """Fig. 2 style: per panel (one rho), trajectories of eq. (9) in (y - d_y, ydot / zeta),
    the analytic cycle, the S1 / S3 regions of eq. (5) and the ICP-at-support-edge lines.

    Each panel dict: ``rho``, ``traj`` (from :func:`eq9_trajectories`), ``grid`` (dev, v,
    regions), ``cycle`` (x, y of the analytic cycle), ``radius`` (dict), ``edges``
    (y_Zmin - d_y, y_Zmax - d_y), ``window``, ``dy``.
    """
    fig, axes = plt.subplots(1, len(panels), figsize=(5.6 * len(panels), 5.4), squeeze=False)
    for ax, p in zip(axes[0], panels):
        w = p["window"]
        dev, v, zmp_des = p["grid"]
        lo, hi = p["edges"]
        big = 10.0 * float(np.max(np.abs(zmp_des))) + 1.0
        ax.contourf(dev, v, zmp_des - p["dy"], levels=[-big, lo, hi, big],
                    colors=["#cfe0f3", "white", "#f6d3c8"], zorder=0)
        ax.text(0.97 * w, 0.92 * w, "S1: desired ZMP\nbeyond $y_{Zmax}$", ha="right", va="top",
                fontsize=8, color="#a0401f")
        ax.text(-0.97 * w, -0.92 * w, "S3: desired ZMP\nbelow $y_{Zmin}$", ha="left",
                va="bottom", fontsize=8, color="#1f4f8f")
        xs = np.array([-w, w])
        for e, lab in ((hi, "ICP at the support edge"), (lo, None)):
            ax.plot(xs, e - xs, color="0.35", ls=":", lw=1.0, label=lab)
        traj = p["traj"]
        colors = plt.cm.viridis(np.linspace(0, 0.9, traj["dev"].shape[0]))
        for i, c in enumerate(colors):
            x, y = traj["dev"][i], traj["v_zeta"][i]
            inside = (np.abs(x) <= w) & (np.abs(y) <= w)
            stop = np.argmin(inside) if not inside.all() else len(x)
            ax.plot(x[:stop], y[:stop], color=c, lw=0.9)
            ax.plot(x[0], y[0], "o", color=c, ms=4)
            k = min(stop - 1, 60)
            if k > 1:
                ax.annotate("", xy=(x[k], y[k]), xytext=(x[k - 10], y[k - 10]),
                            arrowprops={"arrowstyle": "->", "color": c, "lw": 1.0})
        cx, cy = p["cycle"]
        rad = p["radius"]
        if rad["analytic"] > 0:
            ax.plot(cx, cy, "k--", lw=1.8,
                    label=f"analytic cycle, $\\gamma^*$ = {1e3 * rad['analytic']:.2f} mm")
            ax.plot([], [], color="0.5", lw=0.9,
                    label=f"simulated (last period): $\\gamma$ = {1e3 * rad['measured_mean']:.2f} mm")
        ax.set_xlim(-w, w)
        ax.set_ylim(-w, w)
        ax.set_aspect("equal")
        ax.set_xlabel("$y - {}^d y$ [m]")
        ax.set_ylabel(r"$\dot y / \zeta_0$ [m]")
        ax.set_title(f"$\\rho$ = {p['rho']:g}")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=7.5, framealpha=0.9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_potential_phase_space(y_t, yd_t, phi, flow, title: str = ""):
    """Fig. 4 style: contours of phi over (y~, dy~/dt~), the flow of eq. (24) and the mode
    axes of eq. (26)."""
    fig, ax = plt.subplots(figsize=(6.4, 5.8))
    lim = float(np.max(np.abs(phi)))
    levels = matplotlib.ticker.MaxNLocator(20, symmetric=True).tick_values(-lim, lim)
    cf = ax.contourf(y_t, yd_t, phi, levels=levels, cmap="RdBu_r")
    cs = ax.contour(y_t, yd_t, phi, levels=levels[::2], colors="k", linewidths=0.5)
    ax.clabel(cs, fmt="%.2f", fontsize=7)
    ax.streamplot(y_t[0], yd_t[:, 0], flow[0], flow[1], color="0.25", density=0.7,
                  linewidth=0.6, arrowsize=0.8)
    x = np.array([y_t.min(), y_t.max()])
    ax.plot(x, x, color="tab:red", lw=2.2,
            label=r"$\tilde w_2 = 0$: unstable mode only (DCM axis, diverges)")
    ax.plot(x, -x, color="tab:blue", lw=2.2,
            label=r"$\tilde w_1 = 0$: stable mode only (CCM axis, converges)")
    ax.set_xlim(x)
    ax.set_ylim(yd_t.min(), yd_t.max())
    ax.set_aspect("equal")
    ax.set_xlabel(r"$\tilde y = (y - \bar y_Z) / z_0$")
    ax.set_ylabel(r"$d\tilde y / d\tilde t = \dot y / (\zeta_0 z_0)$")
    for sx, sy, txt in ((-0.6, 0.6, r"$\phi > 0$"), (0.6, -0.6, r"$\phi > 0$"),
                        (0.6, 0.6, r"$\phi < 0$"), (-0.6, -0.6, r"$\phi < 0$")):
        ax.text(sx * x[1], sy * x[1], txt, ha="center", va="center", fontsize=11,
                bbox={"fc": "white", "ec": "none", "alpha": 0.7})
    fig.colorbar(cf, ax=ax, label=r"LIPM potential $\phi$ (eq. 29)", shrink=0.85)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=8, frameon=False)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_potential_trajectories(d: dict, title: str = ""):
    """Fig. 5 style: the horizontal trajectories (top view) and Phi along them against time,
    with the zero crossings (where the COM turns) marked."""
    fig, (ax_xy, ax_phi) = plt.subplots(1, 2, figsize=(11.5, 5.0),
                                        gridspec_kw={"width_ratios": [1, 1.3]})
    colors = plt.cm.hsv(np.linspace(0, 1, len(d["directions"]), endpoint=False))
    t, lim = d["t"], 0.45
    for i, c in enumerate(colors):
        pos, phi = d["pos"][i], d["phi"][i]
        lab = f"{d['directions'][i]:.0f}°"
        ax_xy.plot(pos[:, 0], pos[:, 1], color=c, lw=1.2)
        ax_phi.plot(t, phi, color=c, lw=1.2, label=lab)
        cross = np.nonzero((phi[:-1] > 0) & (phi[1:] <= 0))[0]
        for k in cross:
            ax_xy.plot(pos[k, 0], pos[k, 1], "o", mfc="white", mec=c, ms=6)
            ax_phi.plot(t[k], 0.0, "o", mfc="white", mec=c, ms=6)
    ax_xy.plot(*d["pos"][0, 0], "ks", ms=6, label="start [0.1, 0.1] m")
    ax_xy.plot(0, 0, "r*", ms=12, label="ZMP (held)")
    ax_xy.plot([], [], "o", mfc="white", mec="k", label=r"$\Phi = 0$: the COM turns")
    ax_xy.set_xlim(-lim, lim)
    ax_xy.set_ylim(-lim, lim)
    ax_xy.set_aspect("equal")
    ax_xy.set_xlabel("x [m]")
    ax_xy.set_ylabel("y [m]")
    ax_xy.grid(alpha=0.3)
    ax_xy.legend(fontsize=7.5, loc="lower left")
    ax_xy.set_title("horizontal COM trajectories (top view)", fontsize=10)
    ax_phi.axhline(0, color="k", lw=0.8)
    ax_phi.set_ylim(-3.0, 1.5)
    ax_phi.set_xlim(t[0], t[-1])
    ax_phi.set_xlabel("time [s]")
    ax_phi.set_ylabel(r"LIPM potential $\Phi$ (eq. 30)")
    ax_phi.grid(alpha=0.3)
    ax_phi.legend(title="direction of the initial velocity", fontsize=7, ncol=3,
                  loc="lower left", title_fontsize=8)
    ax_phi.set_title(r"$\Phi$ along each trajectory: strictly decreasing", fontsize=10)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def _field_panel(ax, x, y, v, xlabel, ylabel, title, vlim=None, path=None):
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


def plot_vertical_fields(panels: list[dict], title: str = ""):
    """Fig. 7 style: d_v_z(z_F - h, Phi) of eq. (31), one panel per parameter set.
    Each panel: ``e``, ``phi``, ``v`` grids, ``title``, ``units`` (x, v), optional ``path``."""
    fig, axes = plt.subplots(1, len(panels), figsize=(6.0 * len(panels), 5.0), squeeze=False)
    for ax, p in zip(axes[0], panels):
        cf = _field_panel(ax, p["e"], p["phi"], p["v"], f"$z_F - h$ {p['units'][0]}",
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
            cf = _field_panel(axes[r, c], p["err"], p["phi"], p["v"],
                              f"$x_F - {{}}^d x_F$ {p['units'][0]}", r"$\Phi$", p["title"],
                              path=p.get("path"))
            fig.colorbar(cf, ax=axes[r, c], label=f"$^d v_x$ {p['units'][1]}")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def _frontal_panel(ax, title: str, z0: float, sole_half_y: float, ylim):
    ax.set_xlim(*ylim)
    ax.set_ylim(-0.02, z0 + 0.04)
    ax.set_aspect("equal")
    ax.axhline(0, color="0.3", lw=1.0)
    ax.set_xlabel("lateral y [m]")
    ax.set_title(title, fontsize=10)
    artists = {
        "legs": [ax.plot([], [], color="0.45", lw=2.0)[0] for _ in range(2)],
        "feet": [ax.plot([], [], color=plotting.COLORS[f], lw=5, solid_capstyle="butt")[0]
                 for f in ("left", "right")],
        "pend": ax.plot([], [], color=plotting.COLORS["zmp"], lw=0.8, ls="--")[0],
        "zmp": ax.plot([], [], "o", color=plotting.COLORS["zmp"], ms=5)[0],
        "com": ax.plot([], [], "o", color=plotting.COLORS["com"], ms=11)[0],
        "icp": ax.plot([], [], "x", color=plotting.COLORS["icp"], ms=7, mew=2)[0],
        "push": ax.annotate("", xy=(0, 0), xytext=(0, 0),
                            arrowprops={"arrowstyle": "-|>", "color": "k", "lw": 2}),
        "text": ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9),
    }
    return artists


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
    panels = {k: _frontal_panel(ax, k, z0, sole_half_y, ylim) for k, ax in zip(dfs, axes[0])}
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


def fig2(params: Params) -> Figure:
    """Fig. 2: phase portrait of eq. (9)."""
    from lipmjax import oscillator

    w = FIG2_WINDOW
    g = np.linspace(-w, w, 241)
    dev, v = np.meshgrid(g, g)
    lo, hi = _y_range(params)
    dy = float(np.asarray(params.oscillator.com_ref)[1])
    panels, radii = [], {}
    for rho in FIG2_RHOS:
        traj = eq9_trajectories(params, rho, FIG2_STARTS)
        o = _osc_y(params, rho)
        # the radius from the trajectory started inside the cycle (it converges outward)
        rad = cycle_radius(params, rho, traj, 0)
        rad_out = cycle_radius(params, rho, traj, 2)
        radii[rho] = {"from_inside": rad, "from_outside": rad_out,
                      "period": cycle_period(params, traj, 0)}
        s = np.linspace(0, 2 * np.pi, 361)
        gam = oscillator.limit_cycle_radius(o["q"], o["rho"], o["k"], o["r"])
        panels.append({"rho": rho, "traj": traj, "grid": (dev, v, eq9_desired_zmp(params, rho, dev, v)),
                       "cycle": (gam * np.cos(s), gam * math.sqrt(o["q"]) * np.sin(s)),
                       "radius": rad, "edges": (lo - dy, hi - dy), "window": w, "dy": dy})
    o = _osc_y(params, 1.0)
    title = "Fig. 2: phase portrait of eq. (9), the COM-ZMP oscillator with saturation"
    fig = plot_phase_portrait(panels, title)
    lines = [title, "",
             f"Lateral COM-ZMP oscillator, eqs. (5)-(9), integrated by RK4 (dt = {FIG2_DT:g} s, "
             f"{FIG2_T_END:g} s) as the continuous system of eq. (9); the ZMP is the desired ZMP of "
             "eq. (6) saturated by eq. (5) onto [y_Zmin, y_Zmax] = "
             f"[{lo:+.3f}, {hi:+.3f}] m (both soles down: d_y +- (foot_y + sole half width)).",
             f"Parameters: z0 = {float(params.robot.z0):g} m, zeta0 = {_zeta(params):.4f} 1/s, "
             f"q_y = {o['q']:g}, k = {o['k']:g}, r = {o['r']:g} m, d_y = {o['dy']:g} m; "
             f"rho = {', '.join(f'{r:g}' for r in FIG2_RHOS)} (one panel each).",
             "Axes (y - d_y, ydot / zeta0): the cycle gamma = gamma* (eq. 8) is an ellipse with "
             "semi-axes gamma* and gamma* sqrt(q_y). Shaded: S1 (desired ZMP beyond y_Zmax) and "
             "S3 (below y_Zmin). Dotted: ICP = y_Zmax / y_Zmin; a trajectory whose ICP leaves "
             "them diverges (falls).",
             f"Starts (y - d_y, ydot / zeta0) [m]: {', '.join(str(s) for s in FIG2_STARTS)}.",
             "Cycle radius, analytic (oscillator.limit_cycle_radius, f(gamma*) = 0) vs measured "
             "on the last period of the trajectory started at (0.002, 0) / at (0.03, 0):"]
    for rho, r in radii.items():
        a, b = r["from_inside"], r["from_outside"]
        lines.append(f"  rho = {rho:g}: analytic {1e3 * a['analytic']:.4f} mm; measured "
                     f"{1e3 * a['measured_mean']:.4f} mm (range {1e3 * a['measured_min']:.4f}-"
                     f"{1e3 * a['measured_max']:.4f}) / {1e3 * b['measured_mean']:.4f} mm; period "
                     f"analytic {r['period']['analytic']:.5f} s, measured {r['period']['measured']:.5f} s.")
    return Figure("fig2_phase_portrait", fig, "\n".join(lines), {"radii": radii, "panels": panels})


def fig4(params: Params) -> Figure:
    """Fig. 4: the LIPM potential in phase space."""
    zeta0, z0 = _zeta(params), float(params.robot.z0)
    g = np.linspace(-1.0, 1.0, 201)
    y_t, yd_t = np.meshgrid(g, g)
    phi = potential_grid(zeta0, z0, y_t, yd_t)
    flow = lipm_flow(zeta0, z0, y_t, yd_t)
    w1, w2 = lipm_modes(y_t, yd_t)
    eq28 = -0.5 * (w1**2 - w2**2)
    title = "Fig. 4: the LIPM potential phi (eq. 29) in phase space"
    fig = plot_potential_phase_space(y_t, yd_t, phi, flow, title)
    err = float(np.max(np.abs(phi - eq28)))
    caption = "\n".join([
        title, "",
        "phi(y, ydot, y_Z-bar) = -(y - y_Z-bar) ydot / (zeta0 z0^2) (eq. 29), evaluated by "
        "lipmjax.dynamics.potential on the dimensionless state y~ = (y - y_Z-bar) / z0, "
        "dy~/dt~ = ydot / (zeta0 z0) (eqs. 22-23), in [-1, 1]^2. In these units phi = -y~ dy~/dt~ "
        "is independent of z0 and zeta0 (here z0 = "
        f"{z0:g} m, zeta0 = {zeta0:.3f} 1/s).",
        "Streamlines: the LIPM flow of eq. (24), d2y~/dt~2 = y~ (lipmjax.dynamics.com_accel). "
        "Thick lines: the mode axes of eq. (26), w2~ = 0 (y~ = dy~/dt~: only the unstable mode / "
        "DCM, along which the COM diverges) and w1~ = 0 (y~ = -dy~/dt~: only the stable mode / "
        "CCM, along which it converges to the ZMP). phi = -(w1~^2 - w2~^2) / 2 (eq. 28): "
        "positive where the stable mode dominates, negative where the unstable one does; the flow "
        "is its negative gradient in (w1~, w2~) (eq. 27).",
        f"Check: max |phi(eq. 29) - phi(eq. 28)| on the grid = {err:.2e}.",
    ])
    return Figure("fig4_potential_phase_space", fig, caption, {"eq28_vs_eq29": err})


def fig5() -> Figure:
    """Fig. 5: Phi along horizontal trajectories from the paper's initial condition."""
    d = potential_trajectories()
    title = ("Fig. 5: the LIPM potential Phi (eq. 30) along horizontal trajectories, "
             "[x y z] = [0.1 0.1 0.2] m, |v| = 1.2 m/s")
    fig = plot_potential_trajectories(d, title)
    dphi = np.diff(d["phi"], axis=1)
    turns = []
    for i, ang in enumerate(d["directions"]):
        k = np.nonzero((d["phi"][i, :-1] > 0) & (d["phi"][i, 1:] <= 0))[0]
        turns.append(f"{ang:.0f} deg: " + (f"{d['t'][k[0]]:.3f} s" if len(k) else
                                            "none (Phi < 0 from the start: moving away)"))
    caption = "\n".join([
        title, "",
        f"The LIPM of eqs. (1)-(2) with COM height z0 = {FIG5_Z0:g} m (zeta0 = {d['zeta']:.3f} 1/s), "
        "the ZMP held at the origin, integrated exactly (lipmjax.dynamics.lipm_step, "
        f"dt = {FIG5_DT:g} s, {FIG5_T_END:g} s) from (x, y) = {FIG5_COM0} m with speed "
        f"{FIG5_SPEED:g} m/s in directions {', '.join(f'{a:.0f}' for a in d['directions'])} deg "
        "(from +x toward +y). Phi = -((x - x_Z) xdot + (y - y_Z) ydot) / (zeta0 z0^2) by "
        "lipmjax.dynamics.potential.",
        "Phi decreases strictly along every trajectory (dPhi/dt = -(|v|^2 + zeta0^2 |x - x_Z|^2) / "
        f"(zeta0 z0^2) < 0); largest step-to-step change max(diff Phi) = {dphi.max():.3e} < 0. "
        "It crosses zero where the COM turns (its distance to the ZMP is smallest): open circles.",
        "Zero crossings: " + "; ".join(turns) + ".",
    ])
    return Figure("fig5_potential_trajectories", fig, caption, {"traj": d})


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
        "eqs. 34-35), by lipmjax.proposed.vertical_velocity; it equals "
        "v_max tanh(min(Phi, a (h - z_F))). Thick line: d_v_z = 0.",
        f"Left: the paper's picture parameters a = {PAPER_FIG7['a']:g}, v_max = "
        f"{PAPER_FIG7['v_max']:g} over z_F - h in [-20, 20] and Phi in [-2, 2] (the paper gives "
        "no units or ranges; these ranges make both arguments of the min span [-2, 2]).",
        f"Right: our tuned defaults (lipmjax.params.Proposed: a = {a:g} 1/m, v_max = {v_max:g} m/s, "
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
        "lipmjax.proposed.horizontal_gain. Top row: as we read eq. (32) (the sign of b flipped, "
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


def push_maps(params: Params, quick: bool, work: Path) -> tuple[list[Figure], pd.DataFrame]:
    """Push-recovery maps of both methods from a small sweep (lipmjax.sweep)."""
    from lipmjax.sweep import report

    cfg = push_map_config(quick)
    t0 = time.perf_counter()
    df = run_push_map(cfg, work / "push_map_sweep")
    elapsed = time.perf_counter() - t0
    manifest = json.loads((work / "push_map_sweep" / "manifest.json").read_text())
    bound = report.map_bounds(manifest, df)
    methods = cfg["sweep"]["methods"]
    axes = cfg["axes"]
    n = manifest["scenarios_per_method"]

    def axis_text():
        parts = []
        for k, v in axes.items():
            if isinstance(v, dict):
                parts.append(f"{k} {v['start']:g}..{v['stop']:g} ({v['num']} values)")
            else:
                parts.append(f"{k} {v}")
        return "; ".join(parts)

    lat, per = bound["lateral"], bound["per_method"].values()
    one = (min(b["one_min"] for b in per), max(b["one_max"] for b in per))
    inf = (min(b["inf_min"] for b in per), max(b["inf_max"] for b in per))
    common = [
        f"Sweep '{cfg['sweep']['name']}' (lipmjax.sweep, point-mass backend, float32): {n} "
        f"toward-swing pushes per method ({axis_text()}), horizon {MAP_HORIZON:g} s; "
        "onset phase 0 = the first upward crossing of d_y by the lateral COM after 2 s of "
        "unpushed stepping, one phase = one cycle (two steps) "
        "(cycles: " + ", ".join(f"{m} {c['period']:.3f} s from {c['cycle_start']:.2f} s"
                                for m, c in manifest["cycles"].items()) + ").",
        "Colour: no-fall fraction of the scenarios in each cell; black: its 0.5 contour; right: "
        "the difference proposed - previous. Capture limits (docs/paper.md, Koolen et al. "
        f"2012): r_max = {lat['r_max']:.3f} m, l_max = {lat['l_max']:.3f} m, t_min = "
        f"{lat['t_min']:g} s, from the pre-push ICP of the unpushed cycle at each onset: "
        f"1-step {one[0]:.2f}..{one[1]:.2f} N s and any-step {inf[0]:.2f}..{inf[1]:.2f} N s over "
        "the onsets (curves on the onset map; most / least permissive lines on the other).",
        f"Sweep time {elapsed:.1f} s (including compilation).",
    ]
    figs = []
    title = "Push-recovery maps: no-fall fraction over impulse x duration (all onset phases)"
    fig = plotting.plot_fall_maps(df, "impulse", "duration", methods, title, bound)
    figs.append(Figure("push_maps", fig, "\n".join([title, "", *common])))
    dur = 0.1
    sub = plotting.select(df, {"duration": dur})
    title = f"Push-recovery maps: no-fall over onset phase x impulse at duration {dur:g} s"
    fig = plotting.plot_fall_maps(sub, "onset_phase", "impulse", methods, title, bound,
                                  duration=dur)
    figs.append(Figure("push_maps_onset", fig, "\n".join([title, "", *common])))
    return figs, df


# ---------------------------------------------------------------------- rigid body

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
    """MJX rollouts (``lipmjax.mjx``) of both methods under one toward-swing push:
    per method the physics state ``qpos`` (T, nq), time, fell, and the outcome."""
    from lipmjax import mjx as mb
    from lipmjax.controller import Method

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
    import imageio.v2 as imageio
    import mujoco
    from PIL import Image, ImageDraw

    from lipmjax import mjx as mb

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
    del imageio


def rigid_animation(params: Params, magnitude: float, duration: float, outdir: Path,
                    log=print) -> Figure | None:
    """``rigid_body.gif``: the MJX rigid body under the Figs. 10-11 push, rendered by MuJoCo,
    if ``lipmjax.mjx`` imports and an OpenGL context (EGL / OSMesa) exists; otherwise
    a clear skip message and None."""
    backend = gl_backend()
    if backend is None:
        log("rigid_body.gif: SKIPPED - no OpenGL context for MuJoCo's renderer "
            "(tried MUJOCO_GL=egl and osmesa)")
        return None
    try:
        from lipmjax import mjx  # noqa: F401
    except Exception as err:  # noqa: BLE001 - any import failure of the other backend
        log(f"rigid_body.gif: SKIPPED - lipmjax.mjx does not import: {err!r}")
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
            log(f"rigid_body.gif: SKIPPED - rendering failed: {res.stderr.strip()[-500:]}")
            return None
    title = "Rigid body (MJX backend) under the Figs. 10-11 push, rendered by MuJoCo"
    from lipmjax.outcome import Criterion

    def status(tr):
        if not tr["fell_final"]:
            return f"no fall by {RIGID_WINDOW[1]:g} s"
        return (f"FELL at {tr['fall_time']:.2f} s ({Criterion(tr['criterion']).name.lower()})"
                + (", before the push" if tr["fall_time"] <= LOCI_ONSET else ""))

    outcome = "; ".join(f"{k}: {status(tr)}, {tr['steps']} steps" for k, tr in traces.items())
    caption = "\n".join([
        title, "",
        f"lipmjax.mjx.rollout (default MjxParams) of both methods, {magnitude:g} N x "
        f"{duration:g} s toward the swing foot at {LOCI_ONSET:g} s; frames {RIGID_WINDOW[0]:g}-"
        f"{RIGID_WINDOW[1]:g} s every {ANIM_STRIDE} ticks at {ANIM_FPS} fps (half speed), "
        f"rendered with MUJOCO_GL={backend}, front view (looking along +x).",
        f"Outcomes: {outcome}. Simulation {elapsed:.0f} s (mostly compilation).",
    ])
    return Figure("rigid_body", None, caption, {"gif": str(gif)})


# ---------------------------------------------------------------------- entry point


def _save(figure: Figure, outdir: Path, written: list[str]) -> None:
    if figure.fig is not None:
        figure.fig.savefig(outdir / f"{figure.name}.png", dpi=PNG_DPI)
        plt.close(figure.fig)
        written.append(f"{figure.name}.png")
    (outdir / f"{figure.name}.txt").write_text(textwrap.dedent(figure.caption).strip() + "\n")
    written.append(f"{figure.name}.txt")


def expected_files(quick: bool) -> list[str]:
    """What :func:`main` always writes (``rigid_body.*`` only where it can render)."""
    names = ["fig2_phase_portrait", "fig4_potential_phase_space", "fig5_potential_trajectories",
             "fig7_vertical_velocity", "fig8_horizontal_velocity", "fig10_11_loci",
             "fig10_11_loci_longer", "push_maps", "push_maps_onset"]
    files = [f"{n}.{e}" for n in names for e in ("png", "txt")]
    files += ["push_recovery.gif", "push_recovery.txt"]
    return files


def main(outdir: str, quick: bool = False) -> int:
    """Regenerate every figure into ``outdir``; ``quick``: a tiny push-map sweep and no
    rigid-body rendering (for tests). Returns the exit code."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    params = Params()
    written: list[str] = []
    t_start = time.perf_counter()

    def log(msg):
        print(f"[figures {time.perf_counter() - t_start:6.1f} s] {msg}", flush=True)

    for build in (lambda: fig2(params), lambda: fig4(params), fig5):
        f = build()
        _save(f, out, written)
        log(f"wrote {f.name}")

    scan = contrast_push_scan(params)
    choice = choose_contrast_push(scan)
    loci, frames = figs10_11(params, scan, choice)
    mag = choice["magnitude"]
    for f in loci:
        _save(f, out, written)
        log(f"wrote {f.name}")
    log(f"Figs. 10-11 push: {mag:g} N at {LOCI_ONSET:g} s for {LOCI_DURATION:g} / "
        f"{LOCI_DURATION + LOCI_LONGER:g} s (paper's contrast found: {choice['exact']})")

    h, dt = float(params.proposed.h), float(params.dt)
    unpushed = loci_frames(params, 0.0, 0.0, LOCI_ONSET)["proposed"]
    _save(fig7(params, air_segment(swing_paths(unpushed, h), 3.0, dt=dt)), out, written)
    log("wrote fig7_vertical_velocity")
    pushed = swing_paths(frames[LOCI_DURATION]["proposed"], h)
    _save(fig8(params, air_segment(pushed, LOCI_ONSET, whole=False, dt=dt)), out, written)
    log("wrote fig8_horizontal_velocity")

    with tempfile.TemporaryDirectory() as tmp:
        maps, _ = push_maps(params, quick, Path(tmp))
    for f in maps:
        _save(f, out, written)
        log(f"wrote {f.name}")

    longer = frames[LOCI_DURATION + LOCI_LONGER]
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
    written += ["push_recovery.gif", "push_recovery.txt"]
    log(f"wrote push_recovery.gif ({info['bytes'] / 1024:.0f} KB)")

    if quick:
        log("rigid_body.gif: skipped in quick mode (MJX compilation takes minutes on a CPU)")
    else:
        f = rigid_animation(params, mag, LOCI_DURATION + LOCI_LONGER, out, log)
        if f is not None:
            _save(f, out, written)
            written.append("rigid_body.gif")
            log("wrote rigid_body.gif")
    log(f"done: {len(written)} files in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], quick="--quick" in sys.argv[2:]))
