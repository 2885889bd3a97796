"""The MJX backend's outcome stage: its fall criteria (:func:`fall_check`, docs/falls.md,
"MJX backend") and the signed distance to a support region (:func:`support_margin`). The
metrics are recorded by the shared :func:`lipmjax.core.outcome.record_tick`."""

from __future__ import annotations

import jax.numpy as jnp

from lipmjax.backends.mjx.model import MjxParams
from lipmjax.backends.mjx.state import Measured
from lipmjax.core import support
from lipmjax.core.outcome import Criterion
from lipmjax.core.vec import Vec2


def support_margin(region: support.SupportRegion, point: Vec2):
    """Signed distance [m] of ``point`` to the boundary of the support region: positive
    inside (the distance to the nearest of the hexagon's six sides,
    :func:`lipmjax.core.support.inside_margin`), negative outside (minus the distance to the
    region)."""
    inside = support.inside_margin(region, point)
    return jnp.where(inside >= 0.0, inside, -support.distance(region, point))


def fall_check(meas: Measured, finite, mparams: MjxParams):
    """The MJX fall criteria on the state after a tick; the first that holds, in this order.

    DIVERGED: the physics state is not finite. TORSO_LOW: pelvis below ``torso_min_z``.
    TILT: torso tilt beyond ``tilt_max``. BODY_CONTACT: a non-sole geom below
    ``body_margin`` (touching the floor). LEG_COLLISION: the legs closer than ``leg_margin``
    (``Measured.leg_gap``; off at the default -inf). docs/falls.md, "MJX backend".
    """
    checks = [
        (~finite, Criterion.DIVERGED),
        (meas.torso_pos[2] < mparams.torso_min_z, Criterion.TORSO_LOW),
        (meas.tilt > jnp.deg2rad(mparams.tilt_max), Criterion.TILT),
        (meas.body_low < mparams.body_margin, Criterion.BODY_CONTACT),
        (meas.leg_gap < mparams.leg_margin, Criterion.LEG_COLLISION),
    ]
    code = jnp.array(Criterion.NONE, jnp.int32)
    for cond, crit in reversed(checks):
        code = jnp.where(cond, jnp.int32(crit), code)
    return code
