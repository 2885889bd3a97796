"""The stepping controller shared by every backend (point-mass LIPM and MJX rigid body).

One control tick, in the paper's order (STYLE.md rule 1):

  observe (eqs. 19-20) -> desired ZMP (eqs. 6-8) -> saturate (eq. 5) -> pivot switching
  -> potential / phase (eq. 30 | eqs. 11-15) -> landing position (eq. 18)
  -> foot references (eqs. 31-35 | eqs. 16-17) -> foot tracking (eq. 36 | eq. 21)
  -> floor contact.

The controller observes the COM and owns the feet's reference state: on the point-mass
backend those reference feet *are* the feet (the paper's simulation model); on the MJX
backend inverse kinematics makes the rigid legs track them.
"""

from __future__ import annotations

import enum

import jax.numpy as jnp

from lipmjax import dynamics, landing, oscillator, previous, proposed, support
from lipmjax.params import Params
from lipmjax.struct import pytree_dataclass


class Method(enum.IntEnum):
    """Stepping method (static: it selects code, not values)."""

    PREVIOUS = 0  # ZMP-phase lift, eqs. (11)-(21)
    PROPOSED = 1  # LIPM-potential foot velocity, eqs. (29)-(36)


@pytree_dataclass
class Feet:
    """The controller's feet.

    Attributes:
      foot_pos: (2, 3) [m] world, sole centres (left, right); z is the sole height, 0 on the
        floor.
      foot_vel: (2, 3) [m/s] world, sole velocities.
      pivot: () int32, the supporting foot (0 left, 1 right).
    """

    foot_pos: jnp.ndarray
    foot_vel: jnp.ndarray
    pivot: jnp.ndarray


@pytree_dataclass
class Command:
    """What one control tick decided, for the plant, the outcome stage and the trace.

    Attributes:
      icp: (2,) [m] world, eqs. (19)-(20).
      zmp_des: (2,) [m] world, desired ZMP of eq. (6) before saturation.
      zmp: (2,) [m] world, the saturated desired ZMP of eq. (5), to be realised this tick.
      phi: () [-] LIPM potential of eq. (30) with this ZMP held.
      theta: () [-] ZMP phase theta_L of eq. (15) (previous method; 0 for proposed).
      region: the support region used for saturation (grounded soles at the tick's start).
      touchdown: () bool, the swing foot touched the floor during this tick.
    """

    icp: jnp.ndarray
    zmp_des: jnp.ndarray
    zmp: jnp.ndarray
    phi: jnp.ndarray
    theta: jnp.ndarray
    region: support.SupportRegion
    touchdown: jnp.ndarray


def nominal_feet(params: Params, dtype) -> Feet:
    """Both soles on the floor at (0, +-foot_y); pivot on the side of the initial COM."""
    fy = jnp.asarray(params.robot.foot_y, dtype)
    zero = jnp.zeros_like(fy)
    foot_pos = jnp.stack([jnp.stack([zero, fy, zero]), jnp.stack([zero, -fy, zero])])
    com_y = jnp.asarray(params.initial.com_pos, dtype)[1]
    pivot = jnp.where(com_y >= params.oscillator.com_ref[1], support.LEFT, support.RIGHT)
    return Feet(foot_pos=foot_pos, foot_vel=jnp.zeros((2, 3), dtype), pivot=pivot.astype(jnp.int32))


def _swing_tracking(method, params, zeta0, zmp, com_vel, phi, pivot_pos, swing_pos, swing_vel,
                    land_xy, side):
    """Foot references and tracking of one method; returns (pos, vel, theta)."""
    dt = params.dt
    if method == Method.PREVIOUS:
        osc, prev = params.oscillator, params.previous
        p_re, p_im = previous.zmp_phase(zmp[1], com_vel[1], osc.com_ref[1], zeta0, osc.q[1])
        s = -side  # +1 when the pivot is the left foot of the pair: mirror a right pivot
        y_lin = previous.inner_edge(pivot_pos[1], s, osc.com_ref[1], params.robot.sole_half[1])
        theta = previous.lift_phase(s * p_re, s * p_im, y_lin)
        lift = previous.lift_height(jnp.sqrt(p_re**2 + p_im**2), theta, prev.h, osc.r, osc.rho[1])
        target, scale = previous.foot_reference(swing_pos, land_xy, theta, lift)
        pos, vel = previous.pd_track(swing_pos, swing_vel, target, prev.kp * scale, prev.kd, dt)
        return pos, vel, theta
    prop = params.proposed
    v_z = proposed.vertical_velocity(swing_pos[2], phi, prop.h, prop.a, prop.v_max)
    v_xy = proposed.horizontal_velocity(swing_pos[:2], swing_vel[:2], land_xy, phi, prop)
    v_ref = jnp.concatenate([v_xy, v_z[None]])
    pos, vel = proposed.track_velocity(swing_pos, swing_vel, v_ref, prop.k_d, dt)
    return pos, vel, jnp.zeros_like(phi)


def floor_contact(old_pos, new_pos, new_vel, was_grounded, may_lift):
    """The floor: a foot at z <= 0 is grounded (z = 0, velocity zero, no sliding).

    A grounded foot leaves the floor only while the ZMP lies in the pivot sole (it carries
    no load then); otherwise it stays where it is. A foot that touches down stays where it
    touched. Returns (pos, vel).
    """
    stays = was_grounded & ((new_pos[2] <= 0.0) | ~may_lift)
    lands = (~was_grounded) & (new_pos[2] <= 0.0)
    on_floor = jnp.array([1.0, 1.0, 0.0])  # touchdown: z = 0 (a mask, not a scatter)
    pos = jnp.where(stays, old_pos, jnp.where(lands, new_pos * on_floor, new_pos))
    vel = jnp.where(stays | lands, jnp.zeros_like(new_vel), new_vel)
    return pos, vel


def control(params: Params, method: Method, com_pos, com_vel, feet: Feet) -> tuple[Feet, Command]:
    """One control tick: from the observed COM state and the feet to the ZMP to realise and
    the feet at the end of the tick."""
    robot, osc = params.robot, params.oscillator
    zeta0 = dynamics.zeta(robot.g, robot.z0)

    # observe (eqs. 19-20)
    is_grounded = support.grounded(feet.foot_pos)
    cap = dynamics.icp(com_pos, com_vel, zeta0)
    region = support.support_region(feet.foot_pos, is_grounded, feet.pivot, robot.sole_half)

    # desired ZMP (eqs. 6-8), saturation onto the support region (eq. 5), pivot switching
    zmp_des = oscillator.desired_zmp(com_pos, com_vel, osc.com_ref, zeta0, osc.q, osc.rho, osc.k,
                                     osc.r)
    zmp = support.project(region, zmp_des)
    pivot = support.switch_pivot(feet.pivot, zmp, feet.foot_pos, is_grounded, robot.sole_half)

    left_pivot = pivot == support.LEFT
    is_swing_ = (jnp.arange(2) == (1 - pivot))[:, None]
    # selection by masked sums: the reductions keep XLA CPU from fusing (and recomputing) the
    # saturation chain into every consumer of the feet (docs/performance.md)
    pivot_pos = jnp.where(is_swing_, 0.0, feet.foot_pos).sum(0)
    swing_pos = jnp.where(is_swing_, feet.foot_pos, 0.0).sum(0)
    swing_vel = jnp.where(is_swing_, feet.foot_vel, 0.0).sum(0)
    side = jnp.where(swing_pos[1] >= pivot_pos[1], 1.0, -1.0)  # +1: swing on the pivot's left

    # potential (eq. 30) with the ZMP held; landing position (eq. 18)
    phi = dynamics.potential(com_pos, com_vel, zmp, zeta0, robot.z0)
    nominal_y = osc.com_ref[1] + side * robot.foot_y
    land_xy = landing.landing_position(cap, pivot_pos[:2], side, nominal_y, params.reach)

    # foot references and tracking of the swing foot; the floor
    new_pos, new_vel, theta = _swing_tracking(method, params, zeta0, zmp, com_vel, phi, pivot_pos,
                                              swing_pos, swing_vel, land_xy, side)
    swing_grounded = jnp.where(left_pivot, is_grounded[1], is_grounded[0])
    may_lift = support.in_sole(zmp, pivot_pos[:2], robot.sole_half)
    new_pos, new_vel = floor_contact(swing_pos, new_pos, new_vel, swing_grounded, may_lift)

    is_swing = jnp.stack([~left_pivot, left_pivot])[:, None]
    new_feet = Feet(foot_pos=jnp.where(is_swing, new_pos, feet.foot_pos),
                    foot_vel=jnp.where(is_swing, new_vel, feet.foot_vel), pivot=pivot)
    cmd = Command(icp=cap, zmp_des=zmp_des, zmp=zmp, phi=phi, theta=theta, region=region,
                  touchdown=(~swing_grounded) & (new_pos[2] <= 0.0))
    return new_feet, cmd
