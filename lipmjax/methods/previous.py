"""The previous method: ZMP-phase-driven stepping (eqs. 11-17) with PD foot tracking
(eq. 21). Sugihara's stepping on the COM-ZMP oscillator, as in pedi2 for mighty.

Everything is written for a *left* pivot, as the paper does; a right pivot is mirrored
(y -> -y), which maps p_Z to -p_Z and the pivot's inner edge to its mirror image.
"""

from __future__ import annotations

import jax.numpy as jnp

from lipmjax.core import fastmath, vec
from lipmjax.core.params import Leaf, real
from lipmjax.core.stepping import SteppingMethod, SwingInput
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec2, Vec3


@pytree_dataclass
class PreviousGains(Struct):
    """The previous method's gains (``params.previous``): ZMP-phase lift (eqs. 11-17) and PD foot tracking (eq. 21).

    Attributes:
      h: () [m] nominal lifting height (the paper: 0.025 m).
      kp: () [1/s^2] stiffness K_p of eq. (21), every axis (pedi2: 3000).
      kd: () [1/s] damping K_d of eq. (21), every axis (pedi2: 50).
    """

    h: Leaf = real(0.025, "m", low=0.0, low_open=True)
    kp: Leaf = real(3000.0, "1/s^2", low=0.0, low_open=True)
    kd: Leaf = real(50.0, "1/s", low=0.0)


def zmp_phase(zmp_y, com_vel_y, dy, zeta0, q_y):
    """eq. (11): p_Z = (y_Z - d_y) - i (q_y + 1) yd / (zeta sqrt(q_y)), as (re, im).

    The real part uses the saturated desired ZMP (pedi2).
    """
    return zmp_y - dy, -(q_y + 1.0) * com_vel_y / (zeta0 * jnp.sqrt(q_y))


def inner_edge(pivot_y, side, dy, sole_half_y):
    """y_Lin: the pivot sole's inner edge measured from d_y, mirrored to a left pivot.

    ``side`` = +1 when the pivot is the left foot of the pair (swing on its right), -1 else.
    """
    return side * (pivot_y - dy) - sole_half_y


def lift_phase(p_re, p_im, y_lin):
    """eqs. (12)-(15): theta_L in [0, 1], the phase of p_Z through the liftable arc.

    The estimates of eqs. (12)-(13) are read on the circle |p_Z| (docs/paper.md):
      p_Lin = y_Lin - i sqrt(|p_Z|^2 - y_Lin^2),  p_Lout = conj(p_Lin),
    and eq. (15) as theta_L = arg(p_Z / p_Lin) / arg(p_Lout / p_Lin), where
    arg(p_Lout / p_Lin) = 2 acos(y_Lin / |p_Z|); clamped to [0, 1] and 0 while
    |p_Z| <= |y_Lin| (pedi2). Arguments are already mirrored to a left pivot.

    The angle arg(p_Z / p_Lin) is measured counter-clockwise over the whole arc: for
    y_Lin < 0 the arc is longer than pi, and the part of it past pi (where atan2 wraps to
    negative angles) is unwrapped by 2 pi. Off the arc the angle is negative (before lift-off,
    theta_L = 0) or, for y_Lin > 0, between the arc and pi (after it, theta_L = 1), as pedi2.
    """
    mag2 = p_re**2 + p_im**2
    defined = mag2 > y_lin**2
    # the square root only where defined (finite gradients on the other branch too)
    w = jnp.sqrt(jnp.where(defined, mag2 - y_lin**2, 1.0))  # |Im p_Lin|
    # p_Z * conj(p_Lin), with p_Lin = y_Lin - i w
    re = p_re * y_lin - p_im * w
    im = p_re * w + p_im * y_lin
    # acos(y_Lin / |p_Z|) = atan2(w, y_Lin); fastmath.atan2 vectorises on XLA CPU
    arc = 2.0 * fastmath.atan2(jnp.where(defined, w, 1.0), jnp.where(defined, y_lin, 0.0))
    ang = fastmath.atan2(im, re)
    # on the arc past pi (only when the arc exceeds pi, y_Lin < 0): unwrap
    ang = jnp.where(ang <= arc - 2.0 * jnp.pi, ang + 2.0 * jnp.pi, ang)
    theta = ang / jnp.maximum(arc, 1e-12)
    return jnp.where(defined, jnp.clip(theta, 0.0, 1.0), 0.0)


def sigma(rho):
    """eq. (17): sigma(rho), the lift scale that fades out as the oscillator turns regulator."""
    e1 = jnp.exp(-1.0)
    return jnp.clip((rho - e1) / (1.0 - e1), 0.0, 1.0)


def lift_height(p_abs, theta, h, r, rho):
    """eq. (16): d_z_F = 1/2 h |p_Z| / r sigma(rho) (1 - cos 2 pi theta_L)
    (= h |p_Z| / r sigma(rho) sin^2(pi theta_L), as pedi2 writes it)."""
    return 0.5 * h * p_abs / r * sigma(rho) * (1.0 - jnp.cos(2.0 * jnp.pi * theta))


def pd_track(foot_pos, foot_vel, target, kp, kd, dt):
    """eq. (21): xdd_F = -K_p (x_F - d_x_F) - K_d xd_F, by backward Euler over ``dt`` (pedi2).

    Elementwise: Vec3 arguments (``kp`` may be a per-axis Vec3) or arrays. Backward Euler of the linear lag is solved exactly:
      v' = (v - dt K_p (x - x_d)) / (1 + dt K_d + dt^2 K_p),  x' = x + dt v'.
    """
    vel = (foot_vel - dt * kp * (foot_pos - target)) / (1.0 + dt * kd + dt**2 * kp)
    return foot_pos + dt * vel, vel


def foot_reference(landing_xy: Vec2, theta, lift):
    """The swing foot's PD target and per-axis stiffness scale.

    Vertically the target is d_z_F of eq. (16). Horizontally the landing position of
    eq. (18) is blended in as p + theta_L^2 (p_d - p) (pedi2), so the foot starts gently;
    with p the current foot position this is the full target with the stiffness scaled by
    theta_L^2. Returns (target, kp_scale), each a Vec3.
    """
    blend = theta**2
    return Vec3(landing_xy.x, landing_xy.y, lift), Vec3(blend, blend, jnp.ones_like(theta))


def swing(params, s: SwingInput):
    """The previous method's swing stage: ZMP phase (eqs. 11-15), lift (eqs. 16-17), the PD
    tracking of eq. (21) toward the landing position; returns (pos, vel, theta_L)."""
    osc, prev = params.oscillator, params.previous
    # the lateral (y) components of the reference and the oscillator's parameter vectors
    ref_y, q_y, rho_y = s.reference.y, Vec2.of(osc.q).y, Vec2.of(osc.rho).y
    p_re, p_im = zmp_phase(s.zmp.y, s.com_vel.y, ref_y, s.zeta0, q_y)
    mirror = -s.side  # +1 when the pivot is the left foot of the pair: mirror a right pivot
    y_lin = inner_edge(s.pivot_xy.y, mirror, ref_y, Vec2.of(params.robot.sole_half).y)
    theta = lift_phase(mirror * p_re, mirror * p_im, y_lin)
    lift = vec.materialize(  # its cosine would be recomputed in every consumer on CPU
        lift_height(jnp.sqrt(p_re**2 + p_im**2), theta, prev.h, osc.r, rho_y))
    target, scale = foot_reference(s.landing, theta, lift)
    pos, vel = pd_track(s.swing_pos, s.swing_vel, target, prev.kp * scale, prev.kd, params.dt)
    return pos, vel, theta


METHOD = SteppingMethod(
    name="previous", summary="ZMP-phase stepping (eqs. 11-21), the method the paper improves on",
    swing=swing, lift_height=lambda params: params.previous.h, gains=PreviousGains)
