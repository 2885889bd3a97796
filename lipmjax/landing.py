"""The landing position of the swing foot, eq. (18), shared by both methods."""

from __future__ import annotations

import jax.numpy as jnp


def reachable_box(pivot_xy, side, reach):
    """F_R (eq. 18) as an axis-aligned box relative to the pivot foot.

    ``side`` is +1 if the swing foot is on the pivot's left (+y), -1 on its right. Laterally
    the swing foot centre stays between ``width_min`` and ``width_max`` from the pivot on
    its own side (no excess step-out, no self-collision); fore-aft within +-``length``.
    Returns (lo, hi), each (2,) [m] world.
    """
    near = pivot_xy[1] + side * reach.width_min
    far = pivot_xy[1] + side * reach.width_max
    lo = jnp.stack([pivot_xy[0] - reach.length, jnp.minimum(near, far)])
    hi = jnp.stack([pivot_xy[0] + reach.length, jnp.maximum(near, far)])
    return lo, hi


def landing_position(icp_xy, pivot_xy, side, reach):
    """eq. (18): [d_x_F, d_y_F] = sat(ICP, F_R), the nearest point of F_R to the ICP."""
    lo, hi = reachable_box(pivot_xy, side, reach)
    return jnp.clip(icp_xy, lo, hi)
