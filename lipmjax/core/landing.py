"""The landing position of the swing foot, shared by both methods: eq. (18) of the paper, or
pedi2's regulator-ZMP rule (``landing.target``, docs/model.md step 6)."""

from __future__ import annotations

import jax.numpy as jnp

from lipmjax.core import vec
from lipmjax.core.params import LandingTarget
from lipmjax.core.vec import Vec2


def reachable_box(pivot_xy: Vec2, side, nominal_y, reach):
    """F_R (eq. 18) as an axis-aligned box, relative to the pivot foot.

    ``side`` is +1 if the swing foot is on the pivot's left (+y), -1 on its right;
    ``nominal_y`` is the swing foot's nominal lateral position (d_y +- foot_y). Measured
    outward (u = side * y), the swing foot centre stays between
      inner = max(pivot + width_min, nominal)   (no self-collision; F_R's inner edge at the
                                                 nominal foot position, docs/paper.md)
      outer = max(pivot + width_max, inner)     (no excess step-out)
    and fore-aft within +-``length`` of the pivot. In place both inner terms coincide; after
    a step-out the nominal term brings the feet back about d_y, so that the oscillator's ZMP
    (amplitude r about d_y) can still reach each sole (docs/model.md, step 6).
    Returns (lo, hi), each a Vec2 [m] world.
    """
    u_pivot = side * pivot_xy.y
    inner = jnp.maximum(u_pivot + reach.width_min, side * nominal_y)
    outer = jnp.maximum(u_pivot + reach.width_max, inner)
    lo = Vec2(pivot_xy.x - reach.length, jnp.minimum(side * inner, side * outer))
    hi = Vec2(pivot_xy.x + reach.length, jnp.maximum(side * inner, side * outer))
    return lo, hi


def icp_target(icp: Vec2, pivot_xy: Vec2, side, nominal_y, reach) -> Vec2:
    """eq. (18): [d_x_F, d_y_F] = sat(ICP, F_R), the nearest point of F_R to the ICP."""
    lo, hi = reachable_box(pivot_xy, side, nominal_y, reach)
    return Vec2(jnp.clip(icp.x, lo.x, hi.x), jnp.clip(icp.y, lo.y, hi.y))


def regulator_target(icp: Vec2, reg_zmp: Vec2, side, nominal_y) -> Vec2:
    """pedi2's landing rule (docs/paper.md, "Cross-check with pedi2's C code"). Laterally the
    lateral regulator's desired ZMP ``reg_zmp`` (eq. 6 with rho = 0, f = 1, our lateral poles
    (1, 1.5), :func:`lipmjax.core.oscillator.regulator_zmp`), but at least the nominal foot
    position d_y +- foot_y. Fore-aft pedi2 uses mighty's sagittal poles (1, 0), i.e. q = 0, and
    a reference x_d that follows the COM: x_d + (q + 1)(x - x_d + xd / zeta) = x + xd / zeta,
    the capture point itself (``icp.x``) whatever the sagittal q of our oscillator."""
    return Vec2(icp.x, side * jnp.maximum(side * reg_zmp.y, side * nominal_y))


def landing_position(target, icp: Vec2, reg_zmp: Vec2, pivot_xy: Vec2, side, nominal_y,
                     reach) -> Vec2:
    """The swing foot's destination this tick under the rule ``target``
    (:class:`~lipmjax.core.params.LandingTarget`, traced: a sweep axis), inside F_R
    (:func:`reachable_box`) under either rule: pedi2 has no explicit reachable range, but the
    legs do (the same box bounds the foot itself, :mod:`lipmjax.core.leg`)."""
    wanted = vec.where(target == LandingTarget.REGULATOR_ZMP,
                       regulator_target(icp, reg_zmp, side, nominal_y), icp)
    lo, hi = reachable_box(pivot_xy, side, nominal_y, reach)
    return Vec2(jnp.clip(wanted.x, lo.x, hi.x), jnp.clip(wanted.y, lo.y, hi.y))
