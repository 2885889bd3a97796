"""The COM-ZMP model (eqs. 1-3), its exact zero-order-hold step, the ICP (eqs. 19-20) and
the LIPM potential (eqs. 29-30).

Horizontal vectors are :class:`~lipmjax.core.vec.Vec2` (x, y) [m] world; every function but
:func:`potential` is elementwise, so it also takes one axis' scalars or plain arrays.
"""

from __future__ import annotations

import jax.numpy as jnp


def zeta(g, z0):
    """eq. (3): zeta_0 = sqrt(g / z0) [1/s]."""
    return jnp.sqrt(g / z0)


def com_accel(com_pos, zmp, force, mass, zeta0):
    """eqs. (1)-(2) with an external horizontal force: xdd = zeta^2 (x - x_Z) + F / m."""
    return zeta0**2 * (com_pos - zmp) + force / mass


def lipm_step(com_pos, com_vel, zmp, force, mass, zeta0, dt):
    """Exact step of eqs. (1)-(2) over ``dt`` with the ZMP and the force held constant.

    With u = x_Z - F / (m zeta^2) the solution is the cosh/sinh arc about u:
      x(t)  = u + (x0 - u) cosh(zeta t) + xd0 / zeta sinh(zeta t)
      xd(t) = (x0 - u) zeta sinh(zeta t) + xd0 cosh(zeta t)
    Returns (com_pos, com_vel) after ``dt``.
    """
    u = zmp - force / (mass * zeta0**2)
    ch, sh = jnp.cosh(zeta0 * dt), jnp.sinh(zeta0 * dt)
    dev = com_pos - u
    return u + dev * ch + com_vel / zeta0 * sh, dev * zeta0 * sh + com_vel * ch


def icp(com_pos, com_vel, zeta0):
    """eqs. (19)-(20): instantaneous capture point x + xd / zeta [m]."""
    return com_pos + com_vel / zeta0


def potential(com_pos, com_vel, zmp, zeta0, z0):
    """eq. (30): the LIPM potential Phi = -((x - x_Z) xd + (y - y_Z) yd) / (zeta z0^2).

    ``zmp`` is the ZMP held fixed (x_Z-bar). Dimensionless; positive while the convergent
    mode dominates (lift), negative once the divergent mode does (land). Its one-axis form
    is eq. (29).
    """
    return -(com_pos - zmp).dot(com_vel) / (zeta0 * z0**2)
