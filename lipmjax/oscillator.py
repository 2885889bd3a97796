"""The COM-ZMP oscillator by non-linear feedback (eqs. 5-10), per horizontal axis.

Lateral (y): rho = 1 gives the harmonic limit cycle that drives stepping in place.
Sagittal (x): rho = 0 gives the stability-maximised regulator (closed-loop poles -zeta and
-q zeta). Saturation onto the support region (eq. 5) is :func:`lipmjax.support.project`.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np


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


# --- Closed forms used by tests and figures (host-side, NumPy) -------------------------


def limit_cycle_radius(q: float, rho: float, k: float, r: float) -> float:
    """Radius gamma* of the limit cycle f(gamma*) = 0 of eq. (9, S2) [m]; 0 if none.

    gamma* = r / (q + 1) sqrt(1 + ln(rho) / k) for e^-k < rho (NOTES.md: the printed
    eq. (10) differs for rho != 1; this is the f(gamma) = 0 derivation).
    """
    if rho <= np.exp(-k):
        return 0.0
    return r / (q + 1.0) * float(np.sqrt(1.0 + np.log(rho) / k))


def limit_cycle_period(zeta0: float, q: float) -> float:
    """Period 2 pi / (zeta sqrt(q)) [s] of the harmonic oscillation on the limit cycle."""
    return 2.0 * np.pi / (zeta0 * np.sqrt(q))
