"""Support geometry: soles, grounded feet, the support region S (eq. 4), the nearest-point
saturation of the desired ZMP onto it (eq. 5 in 2-D) and pivot switching.

Both soles are the same axis-aligned rectangle (half extents ``sole_half``), so the convex
hull of the grounded soles is the Minkowski sum of that rectangle and the segment between
the grounded sole centres: S = R + [c_a, c_b] (c_a = c_b in single support). It is a
hexagon described exactly by six half-planes, and its boundary lies on twelve segments
(the four edges of each sole and the four corner-to-corner bridges). See docs/model.md.
"""

from __future__ import annotations

import jax.numpy as jnp

from lipmjax.struct import pytree_dataclass

LEFT, RIGHT = 0, 1

# Corner signs of a rectangle, counter-clockwise.
_CORNERS = jnp.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])


@pytree_dataclass
class SupportRegion:
    """Convex hull of the grounded soles.

    Attributes:
      c_a: (2,) [m] world, centre of one grounded sole.
      c_b: (2,) [m] world, centre of the other grounded sole (= c_a in single support).
      sole_half: (2,) [m] half extents of the sole rectangle (fore-aft, lateral).
    """

    c_a: jnp.ndarray
    c_b: jnp.ndarray
    sole_half: jnp.ndarray


def grounded(foot_pos):
    """A foot is grounded when its sole height z_F <= 0 (the floor). foot_pos: (2, 3)."""
    return foot_pos[:, 2] <= 0.0


def support_region(foot_pos, is_grounded, pivot, sole_half):
    """eq. (4): S = hull of the grounded soles. The pivot is always grounded."""
    xy = foot_pos[:, :2]
    c_a = xy[pivot]
    other = xy[1 - pivot]
    c_b = jnp.where(is_grounded[1 - pivot], other, c_a)
    return SupportRegion(c_a=c_a, c_b=c_b, sole_half=sole_half)


def in_sole(point, centre, sole_half):
    """Whether ``point`` (2,) lies in the sole rectangle centred at ``centre`` (closed)."""
    return jnp.all(jnp.abs(point - centre) <= sole_half)


def contains(region: SupportRegion, point):
    """Whether ``point`` (2,) lies in the support region (closed), via its six half-planes."""
    lo = jnp.minimum(region.c_a, region.c_b) - region.sole_half
    hi = jnp.maximum(region.c_a, region.c_b) + region.sole_half
    in_box = jnp.all((point >= lo) & (point <= hi))
    d = region.c_b - region.c_a
    norm = jnp.sqrt(jnp.sum(d**2))
    safe = norm > 1e-9
    n = jnp.where(safe, jnp.array([-d[1], d[0]]) / jnp.where(safe, norm, 1.0), jnp.array([1.0, 0.0]))
    in_band = jnp.abs(jnp.dot(n, point - region.c_a)) <= jnp.dot(jnp.abs(n), region.sole_half)
    return in_box & in_band


def _boundary_segments(region: SupportRegion):
    """(12, 2) start and end points of segments that cover the region's boundary."""
    ca = region.c_a + _CORNERS * region.sole_half
    cb = region.c_b + _CORNERS * region.sole_half
    starts = jnp.concatenate([ca, cb, ca])
    ends = jnp.concatenate([jnp.roll(ca, -1, axis=0), jnp.roll(cb, -1, axis=0), cb])
    return starts, ends


def project(region: SupportRegion, point):
    """eq. (5) in 2-D: the nearest point of the support region to ``point``.

    Inside: the point itself. Outside: the nearest point of the boundary, which lies on one
    of the twelve covering segments (all of which lie inside the convex region, so the
    minimum over them is the distance to the region).
    """
    starts, ends = _boundary_segments(region)
    d = ends - starts
    t = jnp.clip(jnp.sum((point - starts) * d, -1) / jnp.maximum(jnp.sum(d * d, -1), 1e-12), 0.0, 1.0)
    nearest = starts + t[:, None] * d
    dist2 = jnp.sum((point - nearest) ** 2, -1)
    best = nearest[jnp.argmin(dist2)]
    return jnp.where(contains(region, point), point, best)


def distance(region: SupportRegion, point):
    """Distance [m] from ``point`` to the support region (0 inside)."""
    gap = point - project(region, point)
    return jnp.sqrt(jnp.sum(gap**2) + 1e-30) * jnp.where(contains(region, point), 0.0, 1.0)


def switch_pivot(pivot, zmp, foot_pos, is_grounded, sole_half):
    """The pivot is the grounded foot whose sole holds the ZMP; it may change only while
    both feet are grounded (the oscillator moves the ZMP into the landed sole)."""
    swing = 1 - pivot
    both = is_grounded[LEFT] & is_grounded[RIGHT]
    into_swing = in_sole(zmp, foot_pos[swing, :2], sole_half)
    return jnp.where(both & into_swing, swing, pivot)
