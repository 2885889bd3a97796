"""Support geometry: soles, grounded feet, the support region S (eq. 4), the nearest-point
saturation of the desired ZMP onto it (eq. 5 in 2-D) and pivot switching.

Both soles are the same axis-aligned rectangle (half extents ``sole_half``), so the convex
hull of the grounded soles is the Minkowski sum of that rectangle and the segment between
the grounded sole centres: S = R + [c_a, c_b] (c_a = c_b in single support). It is a
hexagon described exactly by six half-planes; its boundary lies in the two (filled) soles and
two corner-to-same-corner bridges between them. See docs/model.md.

Points are :class:`~lipmjax.core.vec.Vec2` [m] world.
"""

from __future__ import annotations

import jax.numpy as jnp

from lipmjax.core import vec
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec2

LEFT, RIGHT = 0, 1

# [m] slack of the closed sole-rectangle test (pivot switching, the unloading rule). Saturation
# puts the ZMP exactly on a sole's edge or corner c +- h, and |(c + h) - c| can exceed h by one
# ulp (about 1e-8 m in float32 at 0.1 m), so an exact test would decide the pivot by rounding.
# 1e-6 m is above float32 rounding and far below any physical length of the model.
EDGE_EPS = 1e-6


@pytree_dataclass
class SupportRegion(Struct):
    """Convex hull of the grounded soles.

    Attributes:
      c_a: Vec2 [m] world, centre of the pivot sole.
      c_b: Vec2 [m] world, centre of the other grounded sole (= c_a in single support).
      sole_half: Vec2 [m] half extents of the sole rectangle (fore-aft, lateral).
    """

    c_a: Vec2
    c_b: Vec2
    sole_half: Vec2


def grounded(z):
    """A foot is grounded when its sole height z_F [m] is <= 0 (the floor)."""
    return z <= 0.0


def support_region(pivot_xy: Vec2, other_xy: Vec2, other_grounded, sole_half: Vec2):
    """eq. (4): S = hull of the grounded soles. The pivot is always grounded."""
    c_b = vec.where(other_grounded, other_xy, pivot_xy)
    return SupportRegion(c_a=pivot_xy, c_b=c_b, sole_half=sole_half)


def in_sole(point: Vec2, centre: Vec2, sole_half: Vec2):
    """Whether ``point`` lies in the sole rectangle centred at ``centre`` (closed, up to
    ``EDGE_EPS``)."""
    return ((jnp.abs(point.x - centre.x) <= sole_half.x + EDGE_EPS)
            & (jnp.abs(point.y - centre.y) <= sole_half.y + EDGE_EPS))


def inside_margin(region: SupportRegion, point: Vec2):
    """Distance [m] from ``point`` to the nearest of the region's six half-plane boundaries:
    the bounding box of both soles and the band |n . (p - c_a)| <= |n_x| h_x + |n_y| h_y
    (n the unit normal of c_b - c_a). Non-negative exactly when the point is in the region."""
    a, b, h = region.c_a, region.c_b, region.sole_half
    d = b - a
    d2 = d.norm_sq()
    safe = d2 > 1e-18
    inv = 1.0 / jnp.sqrt(jnp.where(safe, d2, 1.0))  # no sqrt(0): its gradient is infinite
    nx, ny = jnp.where(safe, -d.y * inv, 1.0), jnp.where(safe, d.x * inv, 0.0)
    rel = point - a
    band = jnp.abs(nx) * h.x + jnp.abs(ny) * h.y - jnp.abs(nx * rel.x + ny * rel.y)
    box_x = jnp.minimum(point.x - (jnp.minimum(a.x, b.x) - h.x),
                        jnp.maximum(a.x, b.x) + h.x - point.x)
    box_y = jnp.minimum(point.y - (jnp.minimum(a.y, b.y) - h.y),
                        jnp.maximum(a.y, b.y) + h.y - point.y)
    return jnp.minimum(jnp.minimum(box_x, box_y), band)


def contains(region: SupportRegion, point: Vec2):
    """Whether ``point`` lies in the support region (closed), via its six half-planes."""
    return inside_margin(region, point) >= 0.0


def _nearest_in_sole(point: Vec2, centre: Vec2, sole_half: Vec2) -> Vec2:
    """Nearest point of the filled sole rectangle: a clamp per axis."""
    return Vec2(jnp.clip(point.x, centre.x - sole_half.x, centre.x + sole_half.x),
                jnp.clip(point.y, centre.y - sole_half.y, centre.y + sole_half.y))


def _nearest_on_boundary(region: SupportRegion, point: Vec2):
    """Nearest point to ``point`` over the two filled soles and the two boundary bridges, and
    its squared distance.

    The bridges on the boundary join the same corner of both soles: the corner farthest
    along the normal n = (-d_y, d_x) of d = c_b - c_a, i.e. (sign(n_x) h_x, sign(n_y) h_y),
    and its opposite. Every piece lies inside the (convex) region and together they cover its
    boundary, so for a point outside the region the minimum over them is its nearest point.
    A running minimum over scalar components (no argmin, no gather) keeps it one elementwise
    loop (docs/performance.md).
    """
    a, h = region.c_a, region.sole_half
    d = region.c_b - a
    inv_len2 = 1.0 / jnp.maximum(d.norm_sq(), 1e-12)
    rel_d = (point - a).dot(d)  # (p - c_a) . d; a bridge's start is c_a + corner
    cx, cy = jnp.sign(-d.y) * h.x, jnp.sign(d.x) * h.y
    candidates = [_nearest_in_sole(point, a, h), _nearest_in_sole(point, region.c_b, h)]
    for s in (1.0, -1.0):
        t = jnp.clip((rel_d - s * (cx * d.x + cy * d.y)) * inv_len2, 0.0, 1.0)
        candidates.append(Vec2(a.x + s * cx + t * d.x, a.y + s * cy + t * d.y))
    best, best_d2 = None, None
    for q in candidates:
        d2 = (point - q).norm_sq()
        if best is None:
            best, best_d2 = q, d2
        else:
            assert best_d2 is not None
            closer = d2 < best_d2
            best = vec.where(closer, q, best)
            best_d2 = jnp.minimum(d2, best_d2)
    return best, best_d2


def project(region: SupportRegion, point: Vec2) -> Vec2:
    """eq. (5) in 2-D: the nearest point of the support region to ``point`` (itself inside)."""
    nearest, _ = _nearest_on_boundary(region, point)
    inside = contains(region, point)
    return vec.where(inside, point, nearest)


def distance(region: SupportRegion, point: Vec2):
    """Distance [m] from ``point`` to the support region (0 inside)."""
    _, d2 = _nearest_on_boundary(region, point)
    return jnp.where(contains(region, point), 0.0, jnp.sqrt(d2 + 1e-30))


def switches_pivot(zmp: Vec2, swing_xy: Vec2, swing_grounded, sole_half: Vec2):
    """Pivot switching: the pivot becomes the other foot when that foot is grounded (so both
    are) and its sole holds the ZMP (the oscillator moves the ZMP into the landed sole)."""
    return swing_grounded & in_sole(zmp, swing_xy, sole_half)
