"""Figs. 4-5: the LIPM potential. Fig. 4: phi of eq. (29) in the dimensionless phase space
with the LIPM flow (eq. 24) and the mode axes (eq. 26); Fig. 5: Phi of eq. (30) along
horizontal LIPM trajectories from the paper's initial condition.

Data (``lipm_modes``, ``potential_grid``, ``lipm_flow``, ``potential_trajectories``), plots
(``plot_potential_phase_space``, ``plot_potential_trajectories``), figures and captions
(``fig4``, ``fig5``).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

from lipmjax.core import dynamics
from lipmjax.core.params import Params
from lipmjax.core.vec import Vec2
from lipmjax.figures.common import (
    FIG5_COM0,
    FIG5_DIRECTIONS,
    FIG5_DT,
    FIG5_SPEED,
    FIG5_T_END,
    FIG5_Z0,
    Figure,
    _zeta,
)

# ======================================================================= data (JAX)


def lipm_modes(y_t, yd_t):
    """eq. (26): the normalised unstable and stable modes (w1, w2) of the dimensionless LIPM
    from (y~, dy~/dt~)."""
    s = 1.0 / math.sqrt(2.0)
    return s * (y_t + yd_t), s * (y_t - yd_t)


def potential_grid(zeta0: float, z0: float, y_t, yd_t) -> np.ndarray:
    """eq. (29) on a grid of the dimensionless state y~ = (y - y_Z-bar) / z0 and
    dy~/dt~ = ydot / (zeta z0), through :func:`lipmjax.core.dynamics.potential` (eq. 30 with
    x = x_Z-bar)."""

    y_t, yd_t = np.broadcast_arrays(np.asarray(y_t, float), np.asarray(yd_t, float))
    zero = jnp.zeros(y_t.shape)
    pos = jnp.stack([zero, jnp.asarray(y_t) * z0], -1)
    vel = jnp.stack([zero, jnp.asarray(yd_t) * zeta0 * z0], -1)
    zmp = Vec2(jnp.zeros(()), jnp.zeros(()))
    return np.asarray(dynamics.potential(Vec2.of(pos), Vec2.of(vel), zmp, zeta0, z0))


def lipm_flow(zeta0: float, z0: float, y_t, yd_t) -> tuple[np.ndarray, np.ndarray]:
    """The dimensionless LIPM flow (dy~/dt~, d2y~/dt~2) of eq. (24) via eq. (2)."""

    acc = np.asarray(dynamics.com_accel(np.asarray(y_t) * z0, 0.0, 0.0, 1.0, zeta0))
    return np.asarray(yd_t, float), acc / (zeta0**2 * z0)


def potential_trajectories(com0=FIG5_COM0, z0: float = FIG5_Z0, speed: float = FIG5_SPEED,
                           directions=FIG5_DIRECTIONS, t_end: float = FIG5_T_END,
                           dt: float = FIG5_DT, g: float = 9.8) -> dict:
    """Horizontal LIPM trajectories (eqs. 1-2, exact step, ZMP held at the origin) from
    ``com0`` with speed ``speed`` in each direction [deg], and Phi of eq. (30) along them.

    Returns ``t`` (T,), ``pos`` / ``vel`` (n, T, 2), ``phi`` (n, T), ``directions`` (n,).
    """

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


# ====================================================================== plots (matplotlib)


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
    ax.set_xlim(float(x[0]), float(x[-1]))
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


# ====================================================================== figures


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
        "lipmjax.core.dynamics.potential on the dimensionless state y~ = (y - y_Z-bar) / z0, "
        "dy~/dt~ = ydot / (zeta0 z0) (eqs. 22-23), in [-1, 1]^2. In these units phi = -y~ dy~/dt~ "
        "is independent of z0 and zeta0 (here z0 = "
        f"{z0:g} m, zeta0 = {zeta0:.3f} 1/s).",
        "Streamlines: the LIPM flow of eq. (24), d2y~/dt~2 = y~ (lipmjax.core.dynamics.com_accel). "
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
        "the ZMP held at the origin, integrated exactly (lipmjax.core.dynamics.lipm_step, "
        f"dt = {FIG5_DT:g} s, {FIG5_T_END:g} s) from (x, y) = {FIG5_COM0} m with speed "
        f"{FIG5_SPEED:g} m/s in directions {', '.join(f'{a:.0f}' for a in d['directions'])} deg "
        "(from +x toward +y). Phi = -((x - x_Z) xdot + (y - y_Z) ydot) / (zeta0 z0^2) by "
        "lipmjax.core.dynamics.potential.",
        "Phi decreases strictly along every trajectory (dPhi/dt = -(|v|^2 + zeta0^2 |x - x_Z|^2) / "
        f"(zeta0 z0^2) < 0); largest step-to-step change max(diff Phi) = {dphi.max():.3e} < 0. "
        "It crosses zero where the COM turns (its distance to the ZMP is smallest): open circles.",
        "Zero crossings: " + "; ".join(turns) + ".",
    ])
    return Figure("fig5_potential_trajectories", fig, caption, {"traj": d})
