"""Elementary functions that XLA CPU would otherwise call one element at a time.

XLA CPU emits ``atan2`` (and ``acos``, which JAX writes with ``atan2``) as a call to the C
library per element: about 30 ns per element on this project's CPU, against 0.5 ns for a
vectorised ``exp`` (docs/performance.md, "libm calls"). The previous method needs two
per tick (eq. 15), which made them 40 % of its tick. The functions here use only arithmetic,
one division and selects, so the loops around them vectorise, on every backend alike (the
GPU runs the same arithmetic, so CPU and GPU maps come from the same formulae).
"""

from __future__ import annotations

import jax.numpy as jnp

# Cephes (S. L. Moshier) atan: atan(u) = u + u^3 P(u^2) / Q(u^2) for |u| <= 0.66, peak
# relative error 2.6e-18 in exact arithmetic; so the result is limited by the dtype's own
# rounding (float32 or float64) alone.
_ATAN_P = (-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
           -1.228866684490136173410e2, -6.485021904942025371773e1)
_ATAN_Q = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
           4.853903996359136964868e2, 1.945506571482613964425e2)
_ATAN_SMALL = 0.66  # above it, atan(t) = pi/4 + atan((t - 1) / (t + 1)), |(t - 1)/(t + 1)| <= 0.21


def _atan_unit(t):
    """atan(t) for 0 <= t <= 1."""
    mid = t > _ATAN_SMALL
    u = jnp.where(mid, (t - 1.0) / (t + 1.0), t)
    z = u * u
    p = jnp.full_like(z, _ATAN_P[0])
    for c in _ATAN_P[1:]:
        p = p * z + c
    q = z + _ATAN_Q[0]
    for c in _ATAN_Q[1:]:
        q = q * z + c
    return jnp.where(mid, jnp.pi / 4, 0.0) + (u + u * z * (p / q))


def atan2(y, x):
    """``atan2(y, x)`` in [-pi, pi], as ``jnp.arctan2`` (same values at signed zeros), from
    atan of min(|x|, |y|) / max(|x|, |y|) folded back into the quadrant by selects.
    Finite arguments only (the controller never passes others)."""
    ax, ay = jnp.abs(x), jnp.abs(y)
    swap = ay > ax
    big, small = jnp.where(swap, ay, ax), jnp.where(swap, ax, ay)
    a = _atan_unit(small / jnp.where(big == 0.0, 1.0, big))
    a = jnp.where(swap, jnp.pi / 2 - a, a)
    a = jnp.where(jnp.signbit(x), jnp.pi - a, a)
    return jnp.copysign(a, y)
