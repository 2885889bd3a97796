"""Fig. 2: the phase portrait of eq. (9), the lateral COM-ZMP oscillator (eqs. 5-9) with the
ZMP saturated onto the support, its limit cycle (radius eq. 8, period) and the S1 / S3 cases
of eq. (5).

Data (``eq9_trajectories``, ``eq9_desired_zmp``, ``cycle_radius``, ``cycle_period``: JAX),
plot (``plot_phase_portrait``: matplotlib), figure and caption (``fig2``).
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

from lipmjax.core import dynamics, oscillator
from lipmjax.core.params import Params
from lipmjax.figures.common import (
    FIG2_DT,
    FIG2_RHOS,
    FIG2_STARTS,
    FIG2_T_END,
    FIG2_WINDOW,
    Figure,
    _zeta,
)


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

    o = _osc_y(params, rho)
    zeta0 = _zeta(params)
    zmp = oscillator.desired_zmp(o["dy"] + jnp.asarray(dev), jnp.asarray(v_zeta) * zeta0,
                                 o["dy"], zeta0, o["q"], o["rho"], o["k"], o["r"])
    return np.asarray(zmp, float)


def cycle_radius(params: Params, rho: float, traj: dict, index: int) -> dict:
    """gamma (eq. 8) of trajectory ``index`` over its last limit-cycle period: mean, min, max
    [m], against the analytic radius of :func:`lipmjax.core.oscillator.limit_cycle_radius`."""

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
    :func:`lipmjax.core.oscillator.limit_cycle_period` (on the cycle f = 0, so eq. (9) is the
    harmonic oscillator of period 2 pi / (zeta sqrt(q)) for every rho)."""

    t, y = traj["t"], traj["dev"][index]
    half = t >= t[-1] / 2
    t, y = t[half], y[half]
    up = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    tc = t[up] + (t[up + 1] - t[up]) * (-y[up]) / (y[up + 1] - y[up])
    q = float(np.asarray(params.oscillator.q)[1])
    return {"measured": float(np.mean(np.diff(tc))),
            "analytic": oscillator.limit_cycle_period(_zeta(params), q)}


# ====================================================================== plot (matplotlib)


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


# ====================================================================== figure


def fig2(params: Params) -> Figure:
    """Fig. 2: phase portrait of eq. (9)."""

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
