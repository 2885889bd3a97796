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

# [m] slack of the closed sole-rectangle test (pivot switching, the unloading rule). Saturation
# puts the ZMP exactly on a sole's edge or corner c +- h, and |(c + h) - c| can exceed h by one
# ulp (about 1e-8 m in float32 at 0.1 m), so an exact test would decide the pivot by rounding.
# 1e-6 m is above float32 rounding and far below any physical length of the model.
EDGE_EPS = 1e-6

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
    left, right = foot_pos[LEFT, :2], foot_pos[RIGHT, :2]
    c_a = jnp.where(pivot == LEFT, left, right)
    other = jnp.where(pivot == LEFT, right, left)
    other_grounded = jnp.where(pivot == LEFT, is_grounded[RIGHT], is_grounded[LEFT])
    c_b = jnp.where(other_grounded, other, c_a)
    return SupportRegion(c_a=c_a, c_b=c_b, sole_half=sole_half)


def in_sole(point, centre, sole_half):
    """Whether ``point`` (2,) lies in the sole rectangle centred at ``centre`` (closed, up to
    ``EDGE_EPS``)."""
    gap = jnp.abs(point - centre) <= sole_half + EDGE_EPS
    return gap[0] & gap[1]  # components, not jnp.all: tiny reductions are slow on XLA CPU


def contains(region: SupportRegion, point):
    """Whether ``point`` (2,) lies in the support region (closed), via its six half-planes."""
    lo = jnp.minimum(region.c_a, region.c_b) - region.sole_half
    hi = jnp.maximum(region.c_a, region.c_b) + region.sole_half
    box = (point >= lo) & (point <= hi)
    d = region.c_b - region.c_a
    d2 = d[0] ** 2 + d[1] ** 2
    safe = d2 > 1e-18
    norm = jnp.sqrt(jnp.where(safe, d2, 1.0))  # no sqrt(0): its gradient is infinite
    inv = 1.0 / jnp.where(safe, norm, 1.0)
    nx, ny = jnp.where(safe, -d[1] * inv, 1.0), jnp.where(safe, d[0] * inv, 0.0)
    rel = point - region.c_a
    band = jnp.abs(nx * rel[0] + ny * rel[1]) <= jnp.abs(nx) * region.sole_half[0] + jnp.abs(ny) * region.sole_half[1]
    return box[0] & box[1] & band


def _boundary_segments(region: SupportRegion):
    """Twelve segments (start, end), each (2,), that cover the region's boundary: the four
    edges of each sole and the four corner-to-same-corner bridges between the soles."""
    corners = [(sx * region.sole_half[0], sy * region.sole_half[1])
               for sx, sy in ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))]
    ca = [(region.c_a[0] + cx, region.c_a[1] + cy) for cx, cy in corners]
    cb = [(region.c_b[0] + cx, region.c_b[1] + cy) for cx, cy in corners]
    segments = []
    for poly in (ca, cb):
        segments += [(poly[i], poly[(i + 1) % 4]) for i in range(4)]
    segments += [(ca[i], cb[i]) for i in range(4)]
    return segments


def _nearest_on_boundary(region: SupportRegion, point):
    """Nearest point to ``point`` over the covering segments, and its squared distance.

    Unrolled running minimum over scalar components: no argmin and no gather, so XLA fuses it
    into one elementwise loop over the batch (docs/performance.md: 10x faster on CPU than
    the (12, 2) argmin form).
    """
    px, py = point[0], point[1]
    best_x = best_y = best_d2 = None
    for (ax, ay), (bx, by) in _boundary_segments(region):
        dx, dy = bx - ax, by - ay
        t = jnp.clip(((px - ax) * dx + (py - ay) * dy) / jnp.maximum(dx * dx + dy * dy, 1e-12),
                     0.0, 1.0)
        qx, qy = ax + t * dx, ay + t * dy
        d2 = (px - qx) ** 2 + (py - qy) ** 2
        if best_d2 is None:
            best_x, best_y, best_d2 = qx, qy, d2
        else:
            closer = d2 < best_d2
            best_x = jnp.where(closer, qx, best_x)
            best_y = jnp.where(closer, qy, best_y)
            best_d2 = jnp.minimum(d2, best_d2)
    return jnp.stack([best_x, best_y]), best_d2


def project(region: SupportRegion, point):
    """eq. (5) in 2-D: the nearest point of the support region to ``point``.

    Inside: the point itself. Outside: the nearest point of the boundary, which lies on one
    of the twelve covering segments (all of which lie inside the convex region, so the
    minimum over them is the distance to the region).
    """
    nearest, _ = _nearest_on_boundary(region, point)
    return jnp.where(contains(region, point), point, nearest)


def distance(region: SupportRegion, point):
    """Distance [m] from ``point`` to the support region (0 inside)."""
    _, d2 = _nearest_on_boundary(region, point)
    return jnp.where(contains(region, point), 0.0, jnp.sqrt(d2 + 1e-30))


def switch_pivot(pivot, zmp, foot_pos, is_grounded, sole_half):
    """The pivot is the grounded foot whose sole holds the ZMP; it may change only while
    both feet are grounded (the oscillator moves the ZMP into the landed sole)."""
    swing = 1 - pivot
    both = is_grounded[LEFT] & is_grounded[RIGHT]
    swing_xy = jnp.where(swing == LEFT, foot_pos[LEFT, :2], foot_pos[RIGHT, :2])
    into_swing = in_sole(zmp, swing_xy, sole_half)
    return jnp.where(both & into_swing, swing, pivot)
