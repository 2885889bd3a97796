"""The COM-ZMP oscillator by non-linear feedback (eqs. 5-10), per horizontal axis.

Lateral (y): rho = 1 gives the harmonic limit cycle that drives stepping in place.
Sagittal (x): rho = 0 gives the stability-maximised regulator (closed-loop poles -zeta and
-q zeta). Saturation onto the support region (eq. 5) is :func:`lipmjax.core.support.project`.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from lipmjax.core.vec import Vec2


def gamma_sq(dev, vel, zeta0, q):
    """eq. (8) squared: gamma^2 = dev^2 + vel^2 / (zeta^2 q), dev = x - d_x [m^2].

    Eq. (7) uses gamma only squared; working with gamma^2 avoids a square root at the
    origin, whose gradient is infinite.
    """
    return dev**2 + vel**2 / (zeta0**2 * q)


def gamma(dev, vel, zeta0, q):
    """eq. (8): gamma = sqrt(dev^2 + vel^2 / (zeta^2 q)) [m]."""
    return jnp.sqrt(gamma_sq(dev, vel, zeta0, q))


def f_gamma(gam_sq, q, rho, k, r):
    """eq. (7): f(gamma) = 1 - rho exp(k (1 - (q + 1)^2 gamma^2 / r^2)), from gamma^2."""
    return 1.0 - rho * jnp.exp(k * (1.0 - (q + 1.0) ** 2 * gam_sq / r**2))


def desired_zmp(com_pos, com_vel, com_ref, zeta0, q, rho, k, r):
    """eq. (6) on each axis: x_Z-bar = d_x + (q + 1)(x - d_x + f(gamma) xd / zeta).

    Elementwise: one axis' scalars (``vec.per_axis`` applies it to Vec2s, with per-axis q and
    rho) or arrays broadcasting over the axis. Returns the unsaturated desired ZMP [m] world.
    """
    dev = com_pos - com_ref
    f = f_gamma(gamma_sq(dev, com_vel, zeta0, q), q, rho, k, r)
    return com_ref + (q + 1.0) * (dev + f * com_vel / zeta0)


def regulator_zmp(com_pos, com_vel, com_ref, zeta0, q):
    """eq. (6) with rho = 0 (f = 1), the stability-maximised regulator's desired ZMP:
    d_x + (q + 1)(x - d_x + xd / zeta). Elementwise, like :func:`desired_zmp`. pedi2 lands the
    swing foot here (``landing.target = "regulator_zmp"``)."""
    return com_ref + (q + 1.0) * (com_pos - com_ref + com_vel / zeta0)


def reference(com_ref: Vec2, recenter, com_pos: Vec2, feet_mid_y) -> Vec2:
    """The referential COM (d_x, d_y) of eq. (6) this tick: ``com_ref``, or with ``recenter``
    (pedi2's reference update, docs/paper.md) d_x = the COM's x and d_y = ``feet_mid_y``, the
    midpoint of the two soles' lateral positions."""
    return Vec2(jnp.where(recenter, com_pos.x, com_ref.x),
                jnp.where(recenter, feet_mid_y, com_ref.y))


def cycle_radius(q, rho, k, r):
    """The limit-cycle radius gamma* of eq. (9), f(gamma*) = 0, traced (any rho, k):
    r / (q + 1) sqrt(1 + ln(rho) / k) for rho > e^-k, 0 (no cycle: a regulator) otherwise.
    The host-side twin is :func:`limit_cycle_radius`."""
    has_cycle = rho > jnp.exp(-k)
    arg = 1.0 + jnp.log(jnp.where(has_cycle, rho, 1.0)) / k
    return jnp.where(has_cycle, r / (q + 1.0) * jnp.sqrt(jnp.maximum(arg, 0.0)), 0.0)


# --- Closed forms used by tests and figures (host-side, NumPy) -------------------------


def limit_cycle_radius(q: float, rho: float, k: float, r: float) -> float:
    """Radius gamma* of the limit cycle f(gamma*) = 0 of eq. (9, S2) [m]; 0 if none.

    gamma* = r / (q + 1) sqrt(1 + ln(rho) / k) for e^-k < rho (docs/paper.md: the
    printed eq. (10) differs for rho != 1; this is the f(gamma) = 0 derivation).
    """
    if rho <= np.exp(-k):
        return 0.0
    return r / (q + 1.0) * float(np.sqrt(1.0 + np.log(rho) / k))


def limit_cycle_period(zeta0: float, q: float) -> float:
    """Period 2 pi / (zeta sqrt(q)) [s] of the harmonic oscillation on the limit cycle."""
    return 2.0 * np.pi / (zeta0 * np.sqrt(q))
