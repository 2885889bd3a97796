"""The proposed method: reference foot velocity from the LIPM potential (eqs. 31-35) and
velocity tracking (eq. 36). The potential itself, eq. (30), is
:func:`lipmjax.core.dynamics.potential`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lipmjax.core.params import Leaf, real
from lipmjax.core.stepping import SteppingMethod, SwingInput
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec2, Vec3


@pytree_dataclass
class ProposedGains(Struct):
    """The proposed method's gains (``params.proposed``): LIPM-potential reference foot velocity (eqs. 31-35), tracking (36).

    Values tuned for a clean in-place cycle on mighty (docs/tuning.md); the paper gives none.

    Attributes:
      h: () [m] upper bound of the lifting height (the paper: 0.025 m).
      v_max: () [m/s] the scale of eq. (31)'s vertical velocity, v_max tanh(min(Phi, ...)):
        with Phi of order 0.004 on the cycle it acts as a gain on Phi, not as a speed limit
        (docs/tuning.md).
      a: () [1/m] height gain of eq. (31): slows the rise within about 1/a * Phi of h.
      b: () [-] potential gain b of eqs. (32)-(33).
      c: () [-] lowest fraction c of the horizontal gain, eqs. (32)-(33); in [0, 1].
      k_p: () [1/s] horizontal gain k_px = k_py of eqs. (32)-(33).
      beyond_gain: () [-] factor on the horizontal gain once the foot has passed its
        destination on an axis (property 6); >= 1.
      v_xy_max: () [m/s] bound on the horizontal reference speed (property 7).
      k_d: () [1/s] velocity tracking gain K_D of eq. (36), every axis.
    """

    h: Leaf = real(0.025, "m", low=0.0, low_open=True)
    v_max: Leaf = real(100.0, "m/s", low=0.0, low_open=True)
    a: Leaf = real(0.2, "1/m", low=0.0, low_open=True)
    b: Leaf = real(100.0, low=0.0)
    c: Leaf = real(0.3, low=0.0, high=1.0)
    k_p: Leaf = real(120.0, "1/s", low=0.0, low_open=True)
    beyond_gain: Leaf = real(2.0, low=1.0)
    v_xy_max: Leaf = real(1.5, "m/s", low=0.0, low_open=True)
    k_d: Leaf = real(100.0, "1/s", low=0.0, low_open=True)


def alpha(x):
    """eq. (34): the logistic function 1 / (1 + e^-x) (numerically stable form)."""
    return jax.nn.sigmoid(x)


def beta(x, y):
    """eq. (35): beta(x, y) = -(x - y) - |x + y|  (= 2 min(y, -x))."""
    return -(x - y) - jnp.abs(x + y)


def vertical_velocity(z_f, phi, h, a, v_max):
    """eq. (31): d_v_z = v_max (2 alpha(beta(a (z_F - h), Phi)) - 1)
    (= v_max tanh(min(Phi, a (h - z_F))), docs/paper.md).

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


def swing(params, s: SwingInput):
    """The proposed method's swing stage: the reference velocity from the potential (eqs. 31-35,
    properties 6-7) tracked by eq. (36); returns (pos, vel, 0) (no phase variable)."""
    prop = params.proposed
    v_z = vertical_velocity(s.swing_pos.z, s.phi, prop.h, prop.a, prop.v_max)
    v_xy = horizontal_velocity(s.swing_pos.xy, s.swing_vel.xy, s.landing, s.phi, prop)
    pos, vel = track_velocity(s.swing_pos, s.swing_vel, Vec3(v_xy.x, v_xy.y, v_z), prop.k_d,
                              params.dt)
    return pos, vel, jnp.zeros_like(s.phi)



# --- Stability of the discrete foot-tracking loops (host-side) ---------------------------


def tracking_gain_limit(k_d: float, dt: float) -> float:
    """The largest loop gain g [1/s] of a position loop v_ref = -g (x - x_d) closed through the
    velocity tracking of eq. (36) by backward Euler (:func:`track_velocity`) that is stable.

    With a = 1 / (1 + dt K_D) the loop's characteristic polynomial is
    z^2 - (1 + a - dt^2 K_D a g) z + a; Jury's conditions give g < 2 (2 + dt K_D) / (dt^2 K_D)
    (600 s^-1 at K_D = 100 s^-1, dt = 0.01 s). Continuous time has no such limit."""
    return 2.0 * (2.0 + dt * k_d) / (dt**2 * k_d)


def stability_limits(params) -> dict[str, float]:
    """Where each gain of the proposed method crosses the discrete stability limit of its
    tracking loop, the other gains at their values in ``params`` (host floats).

    Horizontal (eqs. 32-33 into eq. 36): the largest loop gain is k_p * beyond_gain (Phi << 0,
    the foot past its target), so k_p < L / beyond_gain and K_D < 4 / (dt^2 g - 2 dt) with
    g = k_p * beyond_gain (no K_D limit if dt g <= 2). Vertical near h (eq. 31 linearised,
    v_max tanh(a (h - z)) ~ v_max a (h - z)): v_max a < L, so a < L / v_max and v_max < L / a.
    b and c only lower the gain (below k_p): no limit. The previous method's PD loop (eq. 21) is
    integrated by backward Euler, which is stable for every K_p, K_d > 0 (A-stable): no limit.
    """
    pp, dt = params.proposed, float(params.dt)
    k_p, beyond, k_d = float(pp.k_p), float(pp.beyond_gain), float(pp.k_d)
    v_max, a = float(pp.v_max), float(pp.a)
    lim = tracking_gain_limit(k_d, dt)
    g = k_p * beyond
    out = {"proposed.k_p": lim / beyond, "proposed.a": lim / v_max, "proposed.v_max": lim / a}
    if dt * g > 2.0:
        out["proposed.k_d"] = 4.0 / (dt**2 * g - 2.0 * dt)
    # the vertical loop bounds K_D too, where dt v_max a > 2
    if dt * v_max * a > 2.0:
        out["proposed.k_d"] = min(out.get("proposed.k_d", float("inf")),
                                  4.0 / (dt**2 * v_max * a - 2.0 * dt))
    return out


METHOD = SteppingMethod(
    name="proposed", summary="LIPM-potential stepping (eqs. 29-36), the paper's method",
    swing=swing, lift_height=lambda params: params.proposed.h, gains=ProposedGains,
    stability_limits=stability_limits)
