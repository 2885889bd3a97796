"""Distance between the two legs (:func:`leg_gap`), for the LEG_COLLISION fall criterion.

The model has no leg-leg contacts (an explicit ``<pair>`` per pair of leg geoms would be
evaluated by MJX every physics step, touching or not, and box-box is its most expensive
collision), so the legs could pass through each other. Instead the measured state of every
tick carries the signed gap between the legs' geoms, and a gap below
``MjxParams.leg_margin`` is a fall (docs/falls.md, "MJX backend"). Each function takes the
array module ``xp`` (``jax.numpy`` in MJX, ``numpy`` for MuJoCo C), like the rest of the
measurement (:mod:`lipmjax.backends.mjx.observer`).

Pairs: every capsule of one leg (thigh, shank) against every capsule of the other (exact
segment-segment distance minus the radii); the two sole plates (boxes) against each other
(separating-axis test); each sole plate against the other leg's capsules (spheres along the
capsule's segment against the box, exact per sphere). The corner spheres of the soles lie
inside the plates' outline except for a 5 mm rim at the corners, which is not checked.
"""

from __future__ import annotations

import numpy as np

# Spheres along a capsule's segment in the capsule-box check (its ends included). With a
# spacing s between centres the union of spheres of radius r misses at most
# r - sqrt(r^2 - s^2 / 4) of the capsule's surface: 2.3 mm for the shank (r 18 mm, half length
# 35 mm), 3.9 mm for the thigh (r 22 mm, half length 50.5 mm); tests/test_mjx.py
# (test_leg_gap_against_mujoco) compares with MuJoCo's own distances.
CAPSULE_SPHERES = 5

# [-] Cross-product axes shorter than this (parallel edges) are skipped by the separating-axis
# test: their face axes already decide.
_AXIS_EPS = 1e-6


def segment_distance(p1, q1, p2, q2, xp=np):
    """Distance between the segments p1-q1 and p2-q2 (each (..., 3)): the clamped closest
    points of Ericson, "Real-Time Collision Detection", sec. 5.1.9 (parallel segments
    included; both segments have non-zero length here)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = (d1 * d1).sum(-1), (d2 * d2).sum(-1)
    b, c, f = (d1 * d2).sum(-1), (d1 * r).sum(-1), (d2 * r).sum(-1)
    denom = a * e - b * b
    parallel = denom <= 1e-12 * a * e
    s = xp.where(parallel, 0.0, xp.clip((b * f - c * e) / xp.where(parallel, 1.0, denom), 0, 1))
    t = (b * s + f) / e
    s = xp.where(t < 0, xp.clip(-c / a, 0, 1), xp.where(t > 1, xp.clip((b - c) / a, 0, 1), s))
    t = xp.clip(t, 0, 1)
    diff = (p1 + s[..., None] * d1) - (p2 + t[..., None] * d2)
    return xp.sqrt((diff * diff).sum(-1))


def box_gap(ca, ra, ha, cb, rb, hb, xp=np):
    """Signed gap between two boxes (centres (3,), rotations (3, 3) with the box axes as
    columns, half extents (3,)) by the separating-axis test over the 15 axes: the largest
    separation along an axis. Negative exactly when the boxes overlap (then minus the smallest
    overlap, the penetration depth); where positive, a lower bound of their distance (exact
    when a face axis separates them)."""
    axes = [ra[:, i] for i in range(3)] + [rb[:, j] for j in range(3)]
    axes += [xp.cross(ra[:, i], rb[:, j]) for i in range(3) for j in range(3)]
    gaps = []
    for k, axis in enumerate(axes):
        norm = xp.sqrt((axis * axis).sum())
        ok = norm > _AXIS_EPS
        u = axis / xp.where(ok, norm, 1.0)
        extent = (ha * xp.abs(ra.T @ u)).sum() + (hb * xp.abs(rb.T @ u)).sum()
        gap = xp.abs((cb - ca) @ u) - extent
        gaps.append(gap if k < 6 else xp.where(ok, gap, -np.inf))
    return xp.max(xp.stack(gaps))


def sphere_box_distance(p, c, rot, half, xp=np):
    """Signed distance of the points ``p`` (..., 3) to a box (centre, rotation, half extents):
    positive outside (to the nearest surface point), negative inside (minus the depth)."""
    local = (p - c) @ rot  # the box frame: rot's columns are its axes
    outside = xp.sqrt((xp.maximum(xp.abs(local) - half, 0.0) ** 2).sum(-1))
    depth = xp.min(half - xp.abs(local), axis=-1)
    return xp.where(depth > 0, -depth, outside)


def _segment(xpos, xmat, half_len):
    axis = xmat[..., :, 2]  # a capsule's segment lies along its local z
    return xpos - half_len[..., None] * axis, xpos + half_len[..., None] * axis


def leg_gap(geo, geom_xpos, geom_xmat, xp=np):
    """The smallest signed gap [m] between a geom of the left leg and one of the right leg
    (negative: they interpenetrate), over the pairs of the module's docstring. ``geo``: the
    model's :class:`~lipmjax.backends.mjx.model.Geometry`; ``geom_xpos`` (ngeom, 3), ``geom_xmat``
    (ngeom, 3, 3) world."""
    caps = geo.leg_capsules  # (leg, thigh / shank)
    radius, half_len = geo.leg_capsule_size[..., 0], geo.leg_capsule_size[..., 1]
    p, q = _segment(geom_xpos[caps], geom_xmat[caps], xp.asarray(half_len))
    gaps = []
    for i in range(2):  # left thigh / shank against right thigh / shank
        for j in range(2):
            d = segment_distance(p[0, i], q[0, i], p[1, j], q[1, j], xp)
            gaps.append(d - radius[0, i] - radius[1, j])
    plates, half = geo.sole_plates, xp.asarray(geo.sole_plate_half)
    gaps.append(box_gap(geom_xpos[plates[0]], geom_xmat[plates[0]], half,
                        geom_xpos[plates[1]], geom_xmat[plates[1]], half, xp))
    frac = np.linspace(0.0, 1.0, CAPSULE_SPHERES)[:, None]
    for foot in range(2):  # each sole plate against the other leg's thigh and shank
        other = 1 - foot
        for k in range(2):
            centres = p[other, k] + frac * (q[other, k] - p[other, k])
            d = sphere_box_distance(centres, geom_xpos[plates[foot]], geom_xmat[plates[foot]],
                                    half, xp)
            gaps.append(xp.min(d) - radius[other, k])
    return xp.min(xp.stack(gaps))
