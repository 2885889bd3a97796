"""The push: a horizontal force on the COM with a magnitude, duration, onset and direction.

Push times are measured in control ticks. A push rarely starts or ends on a tick: the force of
tick k is the *average* force over [k dt, (k + 1) dt], i.e. magnitude times the overlap of
that tick with [onset, onset + duration] (in ticks), so the ticks' impulses add up to exactly
magnitude * duration (for a push that ends inside the horizon), and the profile is resolved to
one control period. Onset and end times within ``SNAP_TICKS`` of a tick boundary are snapped
onto it, so that float32 and float64 put an onset of, say, 2.3 s in the same tick (2.3 / 0.01
is 229.99999999999997 in float64 and 230.00002 in float32).
"""

from __future__ import annotations

import jax.numpy as jnp

from lipmjax.core import vec
from lipmjax.core.vec import Vec2

# [s] a push may end this far after the horizon and still count as inside it: far above the
# float64 rounding of onset + duration (1e-15 s), far below a control period (0.01 s)
PUSH_FIT_TOL = 1e-9

# [ticks] times this close to a tick boundary are on it: above the float32 rounding of
# t / dt for t up to ~100 s (1e-7 relative), far below any physical push timing (1e-5 s).
SNAP_TICKS = 1e-3


def in_ticks(t, dt):
    """Time ``t`` [s] in ticks, snapped onto a tick boundary within ``SNAP_TICKS``."""
    k = t / dt
    # floor(k + 1/2) rather than round (Triton has no round; docs/performance.md): they differ
    # only at half-way k, which is 0.5 ticks from either boundary and so never snapped
    nearest = jnp.floor(k + 0.5)
    return jnp.where(jnp.abs(k - nearest) < SNAP_TICKS, nearest, k)


def overlap_fraction(push, tick, dt):
    """Fraction of tick ``tick`` ([tick dt, (tick + 1) dt]) during which the push acts."""
    start = jnp.maximum(tick, in_ticks(push.onset, dt))
    end = jnp.minimum(tick + 1.0, in_ticks(push.onset + push.duration, dt))
    return jnp.clip(end - start, 0.0, 1.0)


def fixed_direction(push) -> Vec2:
    """Unit vector of a push given in degrees from +x toward +y."""
    rad = jnp.deg2rad(push.direction)
    return Vec2(jnp.cos(rad), jnp.sin(rad))


def direction_at(push, held_dir: Vec2, pivot_xy: Vec2, swing_xy: Vec2, tick, dt) -> Vec2:
    """The push direction for tick ``tick``.

    ``toward_swing`` pushes are lateral, from the pivot foot toward the swing foot as they
    are in the tick that holds the onset; that direction is then held (``held_dir``).
    """
    at_onset = tick == jnp.floor(in_ticks(push.onset, dt))
    lateral = jnp.where(swing_xy.y >= pivot_xy.y, 1.0, -1.0)
    fixed = fixed_direction(push)
    new = vec.where(push.toward_swing, Vec2(jnp.zeros_like(lateral), lateral), fixed)
    return vec.where(at_onset, new, held_dir)


def tick_push(push, held_dir: Vec2, pivot_is_left, left_xy: Vec2, right_xy: Vec2, tick,
              dt) -> tuple[Vec2, Vec2]:
    """The push of tick ``tick`` in every backend: its direction (:func:`direction_at`, with the
    soles as they are at the tick's start, ``left_xy`` / ``right_xy``, labelled pivot and swing
    by this tick's pivot, ``pivot_is_left``) and its average force (:func:`force`)."""
    pivot_xy = vec.where(pivot_is_left, left_xy, right_xy)
    swing_xy = vec.where(pivot_is_left, right_xy, left_xy)
    direction = direction_at(push, held_dir, pivot_xy, swing_xy, tick, dt)
    return direction, force(push, direction, tick, dt)


def force(push, direction: Vec2, tick, dt) -> Vec2:
    """Average force [N] world of tick ``tick``."""
    return push.magnitude * overlap_fraction(push, tick, dt) * direction


def delivered_impulse(push, horizon):
    """Impulse magnitude [N s] delivered within [0, horizon]: magnitude * the overlap."""
    end = jnp.minimum(push.onset + push.duration, horizon)
    return push.magnitude * jnp.maximum(end - push.onset, 0.0)
