"""The proposed method: reference foot velocity from the LIPM potential (eqs. 31-35) and
velocity tracking (eq. 36). The potential itself, eq. (30), is
:func:`lipmjax.dynamics.potential`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lipmjax.vec import Vec2


def alpha(x):
    """eq. (34): the logistic function 1 / (1 + e^-x) (numerically stable form)."""
    return jax.nn.sigmoid(x)


def beta(x, y):
    """eq. (35): beta(x, y) = -(x - y) - |x + y|  (= 2 min(y, -x))."""
    return -(x - y) - jnp.abs(x + y)


def vertical_velocity(z_f, phi, h, a, v_max):
    """eq. (31): d_v_z = v_max (2 alpha(beta(a (z_F - h), Phi)) - 1)
    (= v_max tanh(min(Phi, a (h - z_F))), NOTES.md).

    Has the sign of Phi while z_F < h (properties 1) and is negative above h (property 2).
    """
    return v_max * (2.0 * alpha(beta(a * (z_f - h), phi)) - 1.0)


def horizontal_gain(phi, b, c, k_p):
    """eqs. (32)-(33) read as properties 4-5 intend: k_p (alpha(-b Phi) (1 - c) + c).

    The printed alpha(b Phi) would *raise* the gain for Phi > 0, against properties 4 and 5;
    we flip the sign of b (docs/model.md). Tends to c k_p for Phi >> 0, to k_p for Phi << 0.
    """
    return k_p * (alpha(-b * phi) * (1.0 - c) + c)


def horizontal_velocity(foot_xy: Vec2, foot_vel_xy: Vec2, dest_xy: Vec2, phi, params) -> Vec2:
    """eqs. (32)-(33) with properties 6 and 7, which the printed equations lack.

    Property 3: proportional to the error d_x_F - x_F. Property 6: on an axis where the
    foot moves away from its destination (it has passed it), the gain is multiplied by
    ``beyond_gain``. Property 7: the horizontal speed is bounded by ``v_xy_max``
    (the vector is scaled down, keeping its direction). Returns a Vec2 [m/s].
    """
    err = dest_xy - foot_xy
    gain = horizontal_gain(phi, params.b, params.c, params.k_p)

    def axis(e, v):
        return gain * jnp.where(v * e < 0.0, params.beyond_gain, 1.0) * e

    v = Vec2(axis(err.x, foot_vel_xy.x), axis(err.y, foot_vel_xy.y))
    speed = jnp.sqrt(v.norm_sq() + 1e-30)
    return v * jnp.minimum(1.0, params.v_xy_max / speed)


def track_velocity(foot_pos, foot_vel, v_ref, k_d, dt):
    """eq. (36): xdd_F = -K_D (xd_F - d_v_F), by backward Euler over ``dt``:
    v' = (v + dt K_D v_ref) / (1 + dt K_D),  x' = x + dt v'. Elementwise (Vec3 or arrays)."""
    vel = (foot_vel + dt * k_d * v_ref) / (1.0 + dt * k_d)
    return foot_pos + dt * vel, vel
