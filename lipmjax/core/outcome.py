"""Outcome stage: fall criteria and metrics, as data (failure is data: CONTRIBUTING.md).

A rollout never raises per scenario. It returns an :class:`Outcome` (fell or not, when, which
criterion fired, steps, peak ICP distance outside the support region, ZMP saturation time,
whether the stepping cycle was regained). Criteria and thresholds: docs/falls.md.
"""

from __future__ import annotations

import enum
from typing import TYPE_CHECKING

import jax.numpy as jnp

from lipmjax.core import support, vec
from lipmjax.core.oscillator import cycle_radius, gamma_sq
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec2, Vec3

if TYPE_CHECKING:
    from lipmjax.core.controller import Command

# A desired ZMP this far [m] from its saturated value counts as saturated. Well above the
# float32 rounding of positions of order 0.1 m (about 1e-8 m), far below any sole size.
SATURATION_EPS = 1e-6


class Criterion(enum.IntEnum):
    """Which fall criterion fired (0: none)."""

    NONE = 0
    COM_REACH = 1  # COM farther from every grounded sole than the legs reach
    FOOT_OVERLAP = 2  # both soles on the floor and overlapping: the legs collide
    # MJX rigid-body backend (docs/falls.md, "MJX backend")
    TORSO_LOW = 3  # the pelvis is below MjxParams.torso_min_z
    TILT = 4  # the torso is tilted beyond MjxParams.tilt_max
    BODY_CONTACT = 5  # a non-sole geom (torso, thigh, shank) touches the floor
    DIVERGED = 6  # the physics state is not finite (frozen at the last finite state)
    LEG_COLLISION = 7  # the two legs' geoms closer than MjxParams.leg_margin (off by default)


@pytree_dataclass
class Outcome(Struct):
    """Per-scenario result, accumulated during the rollout.

    Attributes:
      fell: () bool, a fall criterion fired.
      fall_time: () [s] time of the fall, -1 if none.
      criterion: () int32, the :class:`Criterion` that fired first.
      steps: () int32, steps: touchdowns of the swing foot after a lift above
        ``falls.step_lift`` or at least ``falls.step_shift`` from where it lifted.
      last_touchdown: () [s] time of the last step, -1 if none.
      swing_peak: () [m] highest swing-sole height since it last left the floor (0 while
        grounded); decides whether the next touchdown is a step.
      lift_xy: Vec2 [m] world, where the swing sole last left the floor; decides it too.
      touchdowns: () int32, every touchdown of the swing foot, steps or not.
      last_contact: () [s] time of the last touchdown of any kind, -1 if none.
      td_icp: Vec3 [m] the lateral ICP offset from the oscillator's reference d_y at the last
        three touchdowns (x the latest, z the oldest): the gait's Poincare section, which
        ``regained`` compares (:func:`set_regained`).
      zmp_sat_time: () [s] time during which the desired ZMP lay outside the support region.
      peak_icp_out: () [m] largest distance of the ICP outside the support region.
      peak_width: () [m] largest lateral distance between the sole centres in double support.
      impulse: Vec2 [N s] world, impulse delivered by the push so far.
      regained: () bool, at the end: not fallen and back on the stepping cycle (set by
        :func:`set_regained`, from a backend's ``finish``).
    """

    fell: jnp.ndarray
    fall_time: jnp.ndarray
    criterion: jnp.ndarray
    steps: jnp.ndarray
    last_touchdown: jnp.ndarray
    swing_peak: jnp.ndarray
    lift_xy: Vec2
    touchdowns: jnp.ndarray
    last_contact: jnp.ndarray
    td_icp: Vec3
    zmp_sat_time: jnp.ndarray
    peak_icp_out: jnp.ndarray
    peak_width: jnp.ndarray
    impulse: Vec2
    regained: jnp.ndarray


def init_outcome(dtype) -> Outcome:
    zero = jnp.zeros((), dtype)
    return Outcome(
        fell=jnp.array(False),
        fall_time=-jnp.ones((), dtype),
        criterion=jnp.array(Criterion.NONE, jnp.int32),
        steps=jnp.array(0, jnp.int32),
        last_touchdown=-jnp.ones((), dtype),
        swing_peak=zero,
        lift_xy=Vec2(zero, zero),
        touchdowns=jnp.array(0, jnp.int32),
        last_contact=-jnp.ones((), dtype),
        td_icp=Vec3(zero, zero, zero),
        zmp_sat_time=zero,
        peak_icp_out=zero,
        peak_width=zero,
        impulse=Vec2(zero, zero),
        regained=jnp.array(False),
    )


def fall_check(com_pos: Vec2, pivot_xy: Vec2, swing_pos: Vec3, robot):
    """The fall criteria on the state after a tick (point-mass backend); returns the
    :class:`Criterion` code.

    COM_REACH: the COM is farther than ``robot.com_reach`` from every grounded sole centre
    (the pivot is always grounded). FOOT_OVERLAP: the swing sole is on the floor (z <= 0)
    and its rectangle overlaps the pivot's: the legs collide. A swing foot passing above the
    other sole is no collision of this model (the soles have no thickness; docs/falls.md).
    """
    reach2 = robot.com_reach**2
    reach_ok = ((pivot_xy - com_pos).norm_sq() <= reach2) | (
        support.grounded(swing_pos.z) & ((swing_pos.xy - com_pos).norm_sq() <= reach2))
    sole_half = Vec2.of(robot.sole_half)
    overlap = (support.grounded(swing_pos.z)
               & (jnp.abs(pivot_xy.x - swing_pos.x) < 2.0 * sole_half.x)
               & (jnp.abs(pivot_xy.y - swing_pos.y) < 2.0 * sole_half.y))
    return jnp.where(
        ~reach_ok, Criterion.COM_REACH, jnp.where(overlap, Criterion.FOOT_OVERLAP, Criterion.NONE)
    ).astype(jnp.int32)


def update(out: Outcome, *, t_next, code, touchdown, swing_z, lift_xy, land_xy, step_lift,
           step_shift, saturated, icp_out, width, impulse, dt, icp_offset=0.0):
    """Accumulate one tick's metrics; ``t_next`` is the time at the end of the tick,
    ``swing_z`` [m] the swing sole's height then, ``touchdown`` whether it landed in the tick,
    ``lift_xy`` where the swing sole left the floor and ``land_xy`` where it is at the tick's
    end (Vec2 [m] world). A touchdown is a step if the sole rose above ``step_lift`` since it
    left the floor, or lands at least ``step_shift`` from where it left it. ``icp_offset`` [m]:
    the lateral ICP offset from d_y, recorded at every touchdown."""
    falls_now = (~out.fell) & (code != Criterion.NONE)
    shift2 = (land_xy - lift_xy).norm_sq()
    step = touchdown & ((out.swing_peak >= step_lift) | (shift2 >= step_shift**2))
    return out.replace(
        fell=out.fell | falls_now,
        fall_time=jnp.where(falls_now, t_next, out.fall_time),
        criterion=jnp.where(falls_now, code, out.criterion),
        steps=out.steps + step.astype(jnp.int32),
        last_touchdown=jnp.where(step, t_next, out.last_touchdown),
        swing_peak=jnp.where(touchdown, 0.0, jnp.maximum(out.swing_peak, swing_z)),
        lift_xy=lift_xy,
        touchdowns=out.touchdowns + touchdown.astype(jnp.int32),
        last_contact=jnp.where(touchdown, t_next, out.last_contact),
        td_icp=vec.where(touchdown, Vec3(jnp.asarray(icp_offset, out.td_icp.x.dtype), out.td_icp.x,
                                         out.td_icp.y), out.td_icp),
        zmp_sat_time=out.zmp_sat_time + jnp.where(saturated, dt, 0.0),
        peak_icp_out=jnp.maximum(out.peak_icp_out, icp_out),
        peak_width=jnp.maximum(out.peak_width, width),
        impulse=out.impulse + impulse,
    )


def record_tick(out: Outcome, cmd: Command, *, t_next, code, swing_z, width, impulse,
                params) -> Outcome:
    """The outcome stage of one tick, shared by every backend: :func:`update` with what the
    controller's :class:`~lipmjax.core.controller.Command` says (touchdown; the desired ZMP
    saturated by more than ``SATURATION_EPS``; the ICP's distance outside the support
    region; where the swing sole left the floor) and the backend's own measurements: ``t_next`` [s] the time at the end of the
    tick, ``code`` its :class:`Criterion` (the backend's fall check), ``swing_z`` [m] the swing
    sole's height, ``width`` [m] the lateral sole distance in double support (0 otherwise),
    ``impulse`` Vec2 [N s] the push impulse of the tick."""
    # where the swing sole left the floor: its position at the tick's start while grounded
    lift_xy = vec.where(cmd.start_grounded, cmd.swing_start, out.lift_xy)
    return update(
        out,
        t_next=t_next,
        code=code,
        touchdown=cmd.touchdown,
        swing_z=swing_z,
        lift_xy=lift_xy,
        land_xy=cmd.swing_end,
        step_lift=params.falls.step_lift,
        step_shift=params.falls.step_shift,
        saturated=(cmd.zmp_des - cmd.zmp).norm_sq() > SATURATION_EPS**2,
        icp_out=support.distance(cmd.region, cmd.icp),
        width=width,
        impulse=impulse,
        dt=params.dt,
        icp_offset=cmd.icp.y - cmd.reference.y,
    )


def set_regained(out: Outcome, com_pos: Vec2, com_vel: Vec2, ref_y, t_end, params,
                 zeta0) -> Outcome:
    """Set ``regained``: not fallen and back in a steady gait of the lateral oscillator
    (docs/falls.md).

    While the robot steps (three touchdowns or more, the last one within the cycle period
    2 pi / (zeta sqrt(q)) before the end): the gait is periodic, i.e. the lateral ICP offset
    from d_y at the last touchdown equals that of the touchdown two before (the same foot's,
    the same phase of the cycle) within ``regained_tol * r``. This holds on the steady gait of
    every rho and k, including those where the ZMP saturates on the soles and the cycle is not
    the ideal circle of eq. (9). Without steps: the oscillation's radius gamma of eq. (8) about
    ``ref_y`` [m] within ``regained_tol`` (relative) of the cycle radius gamma* of eq. (9)
    (:func:`lipmjax.core.oscillator.cycle_radius`), which it is when the feet never lift; where rho
    gives no cycle (rho <= e^-k: a regulator, no stepping), at rest: gamma (q + 1) / r below
    ``regained_tol``."""
    osc = params.oscillator
    q_y, rho_y = Vec2.of(osc.q).y, Vec2.of(osc.rho).y
    gam = jnp.sqrt(gamma_sq(com_pos.y - ref_y, com_vel.y, zeta0, q_y) + 1e-30)
    radius = cycle_radius(q_y, rho_y, osc.k, osc.r)
    tol = params.falls.regained_tol
    has_cycle = radius > 0.0
    on_cycle = jnp.abs(gam / jnp.where(has_cycle, radius, 1.0) - 1.0) < tol
    period = 2.0 * jnp.pi / (zeta0 * jnp.sqrt(q_y))
    stepping = ((out.touchdowns >= 3) & (out.last_contact >= 0.0)
                & (t_end - out.last_contact < period))
    periodic = jnp.abs(out.td_icp.x - out.td_icp.z) <= tol * osc.r
    at_rest = gam * (q_y + 1.0) / osc.r < tol
    back = jnp.where(has_cycle, jnp.where(stepping, periodic, on_cycle), at_rest)
    return out.replace(regained=(~out.fell) & back)
