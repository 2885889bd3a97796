"""Outcome stage: fall criteria and metrics, as data (STYLE.md rule 5).

A rollout never raises per scenario. It returns an :class:`Outcome` (fell or not, when, which
criterion fired, steps, peak ICP distance outside the support region, ZMP saturation time,
whether the stepping cycle was regained). Criteria and thresholds: docs/falls.md.
"""

from __future__ import annotations

import enum

import jax.numpy as jnp

from lipmjax import support
from lipmjax.oscillator import gamma_sq
from lipmjax.struct import pytree_dataclass
from lipmjax.vec import Vec2, Vec3

# A desired ZMP this far [m] from its saturated value counts as saturated. Well above the
# float32 rounding of positions of order 0.1 m (about 1e-8 m), far below any sole size.
SATURATION_EPS = 1e-6


class Criterion(enum.IntEnum):
    """Which fall criterion fired (0: none)."""

    NONE = 0
    COM_REACH = 1  # COM farther from every grounded sole than the legs reach
    FOOT_OVERLAP = 2  # the soles overlap: the legs would collide
    # MJX rigid-body backend (docs/falls.md, "MJX backend")
    TORSO_LOW = 3  # the pelvis is below MjxParams.torso_min_z
    TILT = 4  # the torso is tilted beyond MjxParams.tilt_max
    BODY_CONTACT = 5  # a non-sole geom (torso, thigh, shank) touches the floor
    DIVERGED = 6  # the physics state is not finite (frozen at the last finite state)


@pytree_dataclass
class Outcome:
    """Per-scenario result, accumulated during the rollout.

    Attributes:
      fell: () bool, a fall criterion fired.
      fall_time: () [s] time of the fall, -1 if none.
      criterion: () int32, the :class:`Criterion` that fired first.
      steps: () int32, touchdowns of the swing foot.
      last_touchdown: () [s] time of the last touchdown, -1 if none.
      zmp_sat_time: () [s] time during which the desired ZMP lay outside the support region.
      peak_icp_out: () [m] largest distance of the ICP outside the support region.
      peak_width: () [m] largest lateral distance between the sole centres in double support.
      impulse: Vec2 [N s] world, impulse delivered by the push so far.
      regained: () bool, at the end: not fallen and back on the stepping cycle (set by
        :func:`finalize`).
    """

    fell: jnp.ndarray
    fall_time: jnp.ndarray
    criterion: jnp.ndarray
    steps: jnp.ndarray
    last_touchdown: jnp.ndarray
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
    (the pivot is always grounded). FOOT_OVERLAP: the two sole rectangles overlap.
    """
    reach2 = robot.com_reach**2
    reach_ok = ((pivot_xy - com_pos).norm_sq() <= reach2) | (
        support.grounded(swing_pos.z) & ((swing_pos.xy - com_pos).norm_sq() <= reach2))
    sole_half = Vec2.of(robot.sole_half)
    overlap = ((jnp.abs(pivot_xy.x - swing_pos.x) < 2.0 * sole_half.x)
               & (jnp.abs(pivot_xy.y - swing_pos.y) < 2.0 * sole_half.y))
    return jnp.where(
        ~reach_ok, Criterion.COM_REACH, jnp.where(overlap, Criterion.FOOT_OVERLAP, Criterion.NONE)
    ).astype(jnp.int32)


def update(out: Outcome, *, t_next, code, touchdown, saturated, icp_out, width, impulse, dt):
    """Accumulate one tick's metrics; ``t_next`` is the time at the end of the tick."""
    falls_now = (~out.fell) & (code != Criterion.NONE)
    return out.replace(
        fell=out.fell | falls_now,
        fall_time=jnp.where(falls_now, t_next, out.fall_time),
        criterion=jnp.where(falls_now, code, out.criterion),
        steps=out.steps + touchdown.astype(jnp.int32),
        last_touchdown=jnp.where(touchdown, t_next, out.last_touchdown),
        zmp_sat_time=out.zmp_sat_time + jnp.where(saturated, dt, 0.0),
        peak_icp_out=jnp.maximum(out.peak_icp_out, icp_out),
        peak_width=jnp.maximum(out.peak_width, width),
        impulse=out.impulse + impulse,
    )


def finalize(out: Outcome, com_pos: Vec2, com_vel: Vec2, t_end, params, zeta0) -> Outcome:
    """Set ``regained``: not fallen, the lateral state back within ``regained_tol`` of the
    limit cycle radius r / (q + 1) (rho = 1), and a touchdown within the last period."""
    osc = params.oscillator
    q_y = Vec2.of(osc.q).y
    gam = jnp.sqrt(gamma_sq(com_pos.y - Vec2.of(osc.com_ref).y, com_vel.y, zeta0, q_y) + 1e-30)
    on_cycle = jnp.abs(gam * (q_y + 1.0) / osc.r - 1.0) < params.falls.regained_tol
    period = 2.0 * jnp.pi / (zeta0 * jnp.sqrt(q_y))
    recent = (out.last_touchdown >= 0.0) & (t_end - out.last_touchdown < period)
    return out.replace(regained=(~out.fell) & on_cycle & recent)

