"""The landing position of the swing foot, shared by both methods: eq. (18) of the paper, or
pedi2's regulator-ZMP rule (``landing.target``, docs/model.md step 6)."""

from __future__ import annotations

import jax.numpy as jnp

from lipmjax import vec
from lipmjax.params import LandingTarget
from lipmjax.vec import Vec2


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


def regulator_target(reg_zmp: Vec2, side, nominal_y) -> Vec2:
    """pedi2's landing rule: the rho = 0 regulator's desired ZMP ``reg_zmp``
    (:func:`lipmjax.oscillator.regulator_zmp`); laterally the nominal foot position
    d_y +- foot_y unless the regulator ZMP lies further out. No reachable range: how far the
    legs reach is left to the ``com_reach`` fall criterion (docs/paper.md)."""
    return Vec2(reg_zmp.x, side * jnp.maximum(side * reg_zmp.y, side * nominal_y))


def landing_position(target, icp: Vec2, reg_zmp: Vec2, pivot_xy: Vec2, side, nominal_y,
                     reach) -> Vec2:
    """The swing foot's destination this tick under the rule ``target``
    (:class:`~lipmjax.params.LandingTarget`, traced: a sweep axis)."""
    by_icp = icp_target(icp, pivot_xy, side, nominal_y, reach)
    by_regulator = regulator_target(reg_zmp, side, nominal_y)
    return vec.where(target == LandingTarget.REGULATOR_ZMP, by_regulator, by_icp)
