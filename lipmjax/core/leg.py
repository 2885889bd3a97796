"""What the legs allow the swing foot, whatever the controller asks: the stage between foot
tracking and the floor (docs/model.md, step 7b; docs/paper.md, "Limits no controller can beat").

Each controller computes where it wants the swing sole; the legs then bound it:

- **reach** (``reach``): the swing sole stays on its own side of the pivot sole, between
  ``reach.width_min`` and ``reach.width_max`` laterally and within ``reach.length`` fore-aft
  (the legs cannot cross, collide or over-extend), under every landing rule and whatever the
  tracking overshoot;
- **speed** (``swing.v_max``): the sole moves at most ``v_max * dt`` horizontally per tick;
- **swing time** (``swing.t_min``): a foot lifted less than ``t_min`` ago cannot land; it
  skims the floor (``HOVER`` above it, unloaded) until it may.

The ideal-controller limit (:mod:`lipmjax.core.limit`) assumes exactly these bounds, so no rollout can
beat it for want of a constraint.
"""

from __future__ import annotations

import jax.numpy as jnp

from lipmjax.core import support, vec
from lipmjax.core.push import SNAP_TICKS
from lipmjax.core.vec import Vec2, Vec3

# [m] the height of a sole that reached the floor before it may land: above 0 so that it
# carries no load (support.grounded is z <= 0), far below any lift of the model (0.1 mm).
HOVER = 1e-4


def own_side(pivot):
    """+1 when the swing foot is the left foot (the pivot is the right one), -1 else: the
    side of the pivot sole on which the swing sole must stay."""
    return jnp.where(pivot == support.RIGHT, 1.0, -1.0)


def reach_box(pivot_xy: Vec2, pivot, reach) -> tuple[Vec2, Vec2]:
    """The legs' reach for the swing sole centre: lateral offset from the pivot sole of
    ``reach.width_min`` .. ``reach.width_max`` on the swing leg's own side, fore-aft within
    ``reach.length``. Returns (lo, hi), each a Vec2 [m] world."""
    side = own_side(pivot)
    near, far = pivot_xy.y + side * reach.width_min, pivot_xy.y + side * reach.width_max
    return (Vec2(pivot_xy.x - reach.length, jnp.minimum(near, far)),
            Vec2(pivot_xy.x + reach.length, jnp.maximum(near, far)))


def bound_swing(old_pos: Vec3, new_pos: Vec3, new_vel: Vec3, pivot, pivot_xy: Vec2, reach,
                swing, dt) -> tuple[Vec3, Vec3]:
    """The swing sole's horizontal motion over one tick bounded by the legs' speed
    (``swing.v_max``) and reach (:func:`reach_box`). ``old_pos`` is the sole at the tick's
    start (inside the reach), ``new_pos`` / ``new_vel`` where the controller puts it. Where a
    bound acts, the horizontal velocity becomes the bounded displacement over ``dt``
    (consistent with the backward-Euler tracking of eqs. 21 and 36). Returns (pos, vel)."""
    step = new_pos.xy - old_pos.xy
    limit = swing.v_max * dt
    length2 = step.norm_sq()
    fast = length2 > limit**2
    scale = jnp.where(fast, limit / jnp.sqrt(jnp.where(fast, length2, 1.0)), 1.0)
    lo, hi = reach_box(pivot_xy, pivot, reach)
    moved = old_pos.xy + step * scale
    xy = Vec2(jnp.clip(moved.x, lo.x, hi.x), jnp.clip(moved.y, lo.y, hi.y))
    bounded = fast | (xy.x != moved.x) | (xy.y != moved.y)
    vel_xy = vec.where(bounded, (xy - old_pos.xy) / dt, new_vel.xy)
    return Vec3(xy.x, xy.y, new_pos.z), Vec3(vel_xy.x, vel_xy.y, new_vel.z)


def may_land(air_ticks, swing, dt):
    """Whether a foot airborne for ``air_ticks`` ticks at the start of this tick (counted from
    the start of the tick in which it lifted) may touch down by the tick's end:
    (air_ticks + 1) dt >= ``swing.t_min`` (up to the push module's tick snapping)."""
    return (air_ticks + 1).astype(jnp.result_type(dt)) >= swing.t_min / dt - SNAP_TICKS
