"""The push: a horizontal force on the COM with a magnitude, duration, onset and direction.

A push rarely starts or ends on a control tick. The force of tick k is the *average* force
over [t_k, t_k + dt]: magnitude * |[t_k, t_k + dt] & [onset, onset + duration]| / dt. The
ticks' impulses therefore add up to exactly magnitude * duration (for a push that ends
inside the horizon), and the force profile is resolved to one control period.
"""

from __future__ import annotations

import jax.numpy as jnp


def overlap_fraction(push, t0, dt):
    """Fraction of the tick [t0, t0 + dt] during which the push acts, in [0, 1]."""
    start = jnp.maximum(t0, push.onset)
    end = jnp.minimum(t0 + dt, push.onset + push.duration)
    return jnp.maximum(end - start, 0.0) / dt


def fixed_direction(push):
    """Unit vector (2,) of a push given in degrees from +x toward +y."""
    rad = jnp.deg2rad(push.direction)
    return jnp.stack([jnp.cos(rad), jnp.sin(rad)])


def direction_at(push, held_dir, pivot_xy, swing_xy, t0, dt):
    """The push direction for the tick starting at ``t0``.

    ``toward_swing`` pushes are lateral, from the pivot foot toward the swing foot as they
    are in the tick that holds the onset; that direction is then held (``held_dir``).
    """
    at_onset = (t0 <= push.onset) & (push.onset < t0 + dt)
    lateral = jnp.where(swing_xy[1] >= pivot_xy[1], 1.0, -1.0)
    toward = jnp.stack([jnp.zeros_like(lateral), lateral])
    new = jnp.where(push.toward_swing, toward, fixed_direction(push))
    return jnp.where(at_onset, new, held_dir)


def force(push, direction, t0, dt):
    """Average force (2,) [N] of the tick [t0, t0 + dt]."""
    return push.magnitude * overlap_fraction(push, t0, dt) * direction


def delivered_impulse(push, horizon):
    """Impulse magnitude [N s] delivered within [0, horizon]: magnitude * the overlap."""
    end = jnp.minimum(push.onset + push.duration, horizon)
    return push.magnitude * jnp.maximum(end - push.onset, 0.0)
