"""Observe: what is measured from a physics state (:func:`measure`, :func:`measure_c`), the
COM-ZMP reference model pulled toward it (:func:`observe_com`), the COM state the controller
sees (:func:`controller_input`) and the desired COM of a tick (:func:`desired_com`)
(docs/mjx.md, "One control tick", steps 1-3)."""

from __future__ import annotations

import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from lipmjax.backends.mjx.legs import leg_gap
from lipmjax.backends.mjx.model import Geometry, MjxParams, geometry
from lipmjax.backends.mjx.state import Measured, MjxState
from lipmjax.core import dynamics
from lipmjax.core.params import Params


def _lowest_point(geo: Geometry, xpos, xmat, xp=jnp):
    """Height of the lowest point of each non-sole geom (boxes and capsules), exact."""
    rz = xp.abs(xmat[:, 2, :])  # |R[2, j]|: vertical extent per unit of local axis j
    size = geo.body_geom_size
    box = xpos[:, 2] - (rz * size).sum(-1)
    capsule = xpos[:, 2] - rz[:, 2] * size[:, 1] - size[:, 0]
    return xp.where(geo.body_geom_is_box, box, capsule)


def _measured(geo: Geometry, c, com_vel, xpos, xmat, geom_xpos, geom_xmat, xp=jnp):
    feet = np.asarray(geo.feet)
    offset = xp.asarray([geo.sole_dx, 0.0, -geo.ankle_h])
    sole_pos = xpos[feet] + xp.einsum("fij,j->fi", xmat[feet], offset)
    sole_low = geom_xpos[geo.sole_geoms, 2].min(-1) - geo.sole_radius
    body_low = _lowest_point(geo, geom_xpos[geo.body_geoms], geom_xmat[geo.body_geoms], xp).min()
    tilt = xp.arccos(xp.clip(xmat[geo.torso, 2, 2], -1.0, 1.0))
    return Measured(com_pos=c, com_vel=com_vel, torso_pos=xpos[geo.torso], tilt=tilt,
                    sole_pos=sole_pos, sole_low=sole_low, body_low=body_low,
                    leg_gap=leg_gap(geo, geom_xpos, geom_xmat, xp))


def _com_velocity(cvel, xipos, c, mass, xp=jnp):
    """COM velocity from ``cvel`` (each body's [angular; linear] velocity at the root's
    subtree COM c): body b's COM moves at lin_b + ang_b x (xipos_b - c); mass-weighted mean
    (what ``mj_subtreeVel`` computes for the root)."""
    body_vel = cvel[:, 3:] + xp.cross(cvel[:, :3], xipos - c)
    return (mass[:, None] * body_vel).sum(0) / mass.sum()


def measure(m: mjx.Model, d: mjx.Data) -> tuple[mjx.Data, Measured]:
    """:class:`Measured` of the current qpos / qvel (``kinematics``, ``com_pos``, ``com_vel``)."""
    geo = geometry()
    d = mjx.com_vel(m, mjx.com_pos(m, mjx.kinematics(m, d)))
    c = d.subtree_com[geo.torso]
    com_vel = _com_velocity(d.cvel, d.xipos, c, m.body_mass)
    return d, _measured(geo, c, com_vel, d.xpos, d.xmat, d.geom_xpos, d.geom_xmat)


def measure_c(m: mujoco.MjModel, d: mujoco.MjData) -> Measured:
    """:func:`measure` for MuJoCo C (NumPy float64; updates ``d``'s position-dependent fields)."""
    geo = geometry()
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    mujoco.mj_comVel(m, d)
    c = d.subtree_com[geo.torso].copy()
    com_vel = _com_velocity(d.cvel, d.xipos, c, m.body_mass, np)
    xmat = d.xmat.reshape(-1, 3, 3)
    geom_xmat = d.geom_xmat.reshape(-1, 3, 3)
    return _measured(geo, c, com_vel, d.xpos.copy(), xmat, d.geom_xpos.copy(), geom_xmat, np)


def observe_com(com_des, vel_des, com_meas, vel_meas, params: Params, mparams: MjxParams):
    """The COM-ZMP reference model's state at the start of the tick, pulled toward the
    measured COM with first-order time constants ``obs_tau_pos`` / ``obs_tau_vel``.

    A complementary filter of the model's own prediction (the LIPM driven by the commanded
    ZMP, eqs. 1-2) and the measurement. The controller observes this state (``obs_input`` =
    1): the raw whole-body COM velocity contains the swing leg's own motion, which feeds back
    through the ICP-based landing position (eq. 18) and makes the swing foot oscillate at about
    10 Hz (docs/mjx.md, "Why the controller observes the observer"). Returns (com (2,) [m],
    vel (2,) [m/s]) world.
    """
    dt = params.dt
    k_pos = 1.0 - jnp.exp(-dt / mparams.obs_tau_pos)
    k_vel = 1.0 - jnp.exp(-dt / mparams.obs_tau_vel)
    return com_des + k_pos * (com_meas - com_des), vel_des + k_vel * (vel_meas - vel_des)


def controller_input(params: Params, state: MjxState, mparams: MjxParams):
    """The observer's COM estimate and the COM state the controller sees: the measured COM
    blended toward the estimate by ``obs_input`` (1: the estimate). Returns
    (com_obs, vel_obs, com_in, vel_in), each (2,)."""
    meas = state.meas
    com_obs, vel_obs = observe_com(state.com_des, state.vel_des, meas.com_pos[:2],
                                   meas.com_vel[:2], params, mparams)
    w = mparams.obs_input
    com_in = meas.com_pos[:2] + w * (com_obs - meas.com_pos[:2])
    vel_in = meas.com_vel[:2] + w * (vel_obs - meas.com_vel[:2])
    return com_obs, vel_obs, com_in, vel_in


def estimate_push(force_est, meas0: Measured, meas1: Measured, zmp_meas, params: Params,
                  mparams: MjxParams):
    """The external horizontal force [N] (2,) over a tick, from the sensors: the whole body's
    momentum rate, m (v1 - v0) / dt from the measured COM velocities at the tick's start and
    end, less what the ground gave, m zeta^2 (x - p) with the measured COM x (the tick's
    mean) and the measured ZMP p (the LIPM's ground force, eqs. 1-2), through a first-order
    filter of time constant ``push_est_tau`` from the last estimate ``force_est``. What the
    LIPM's ground force misses (the swing leg's angular momentum, the COM's height changes)
    enters the estimate as noise; the filter takes the fast part out."""
    robot, dt = params.robot, params.dt
    zeta0 = dynamics.zeta(robot.g, robot.z0)
    acc = (meas1.com_vel[:2] - meas0.com_vel[:2]) / dt
    x = 0.5 * (meas0.com_pos[:2] + meas1.com_pos[:2])
    raw = robot.mass * (acc - zeta0 ** 2 * (x - zmp_meas))
    k = 1.0 - jnp.exp(-dt / mparams.push_est_tau)
    return force_est + k * (raw - force_est)


def desired_com(com_obs, vel_obs, zmp, params: Params, force=None):
    """The desired COM at the end of the tick from the saturated desired ZMP ``zmp``.

    The COM-ZMP reference model (eqs. 1-2, exact step :func:`lipmjax.core.dynamics.lipm_step`, the
    ZMP held over the tick) integrated from its observed state (:func:`observe_com`). The
    paper converts the desired ZMP "to the equivalent COM position with a disturbance
    observer"; the correction of :func:`observe_com` plays that role: a persistent difference
    between the model and the robot (a push, servo sag, contact compliance) is absorbed into
    the reference within about tau, while within a tick the reference is the LIPM's own
    motion, which the servos can only realise by putting the real ZMP at ``zmp``. ``force``
    (2,) [N]: an estimated external force the model integrates too (``MjxParams.push_estimate``,
    :func:`estimate_push`); None: no force, the paper's model. Restarting
    the model from the measured COM every tick (tau -> 0) asks the servos for the motion the
    robot already has and does not move the ZMP at all (docs/mjx.md).
    """
    robot = params.robot
    zeta0 = dynamics.zeta(robot.g, robot.z0)
    force = jnp.zeros_like(zmp) if force is None else force
    return dynamics.lipm_step(com_obs, vel_obs, zmp, force, robot.mass, zeta0,
                              params.dt)  # elementwise: (2,) arrays
