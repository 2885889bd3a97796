"""From the desired COM and the controller's feet to servo inputs: the pelvis target
(:func:`torso_target`), the analytic leg IK (:func:`leg_ik`, :func:`joint_targets`) and the
servo inputs of a tick (:func:`servo_inputs`) (docs/mjx.md, "One control tick", steps 4-6)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from mujoco import mjx

from lipmjax.backends.mjx.model import Geometry, MjxParams


def torso_target(com_des, com_offset, z0):
    """The pelvis position (3,) [m] world that puts the COM at (com_des, z0).

    ``com_offset`` (3,) [m] is the COM minus the pelvis in the *desired* configuration of the
    previous tick (:func:`pose_com`): one warm-started fixed-point iteration per tick, exact to
    the change of the offset over one tick (at most 0.6 mm while stepping in place; what is
    left the observer absorbs like any other model error). The measured offset is not used: it
    would feed torso tilt and servo lag back into the IK.
    """
    com3 = jnp.concatenate([com_des, jnp.asarray(z0, com_des.dtype)[None]])
    return com3 - com_offset


def pose_qpos(torso, q):
    """qpos (17,) of the pelvis at ``torso`` (upright, no yaw) with leg joints ``q`` (10,)."""
    return jnp.concatenate([torso, jnp.array([1.0, 0.0, 0.0, 0.0], torso.dtype), q])


def pose_com(m: mjx.Model, d: mjx.Data, qpos):
    """COM (3,) [m] world of the configuration ``qpos`` (MJX forward kinematics only)."""
    xipos = mjx.kinematics(m, d.replace(qpos=qpos)).xipos
    return jnp.sum(m.body_mass[:, None] * xipos, 0) / jnp.sum(m.body_mass)


def leg_ik(ankle_rel, thigh, shank):
    """Analytic IK of one 5-hinge leg with the foot parallel to the pelvis.

    ``ankle_rel``: (3,) [m] ankle relative to the hip joint, pelvis frame. The chain is
    Rx(roll) Ry(hip) Ry(knee) Ry(ankle) Rx(ankle_roll); the foot stays parallel to the pelvis
    with ankle = -(hip + knee) and ankle_roll = -roll. The hip roll turns the leg plane through
    the ankle; in that plane the law of cosines gives the knee and the direction to the ankle
    the hip pitch. Targets out of reach are clamped to 99.9 % of the leg length, and too close
    to |thigh - shank| + 1 mm (no NaN for any input). Returns (5,) [rad] (hip roll, hip pitch,
    knee, ankle pitch, ankle roll); knee >= 0 is flexion.
    """
    dx, dy, dz = ankle_rel[0], ankle_rel[1], ankle_rel[2]
    roll = jnp.arctan2(dy, -dz)
    ell = jnp.sqrt(dy**2 + dz**2 + 1e-12)  # hip-to-ankle extent in the leg plane, downward
    dist = jnp.clip(jnp.sqrt(dx**2 + ell**2), abs(thigh - shank) + 1e-3, 0.999 * (thigh + shank))
    cos_knee = (dist**2 - thigh**2 - shank**2) / (2.0 * thigh * shank)
    knee = jnp.arccos(jnp.clip(cos_knee, -1.0, 1.0))
    phi = jnp.arctan2(-dx, ell)  # direction from the hip to the ankle in the leg plane
    beta = jnp.arctan2(shank * jnp.sin(knee), thigh + shank * jnp.cos(knee))
    hip = phi - beta
    return jnp.stack([roll, hip, knee, -(hip + knee), -roll])


def joint_targets(torso_des, foot_pos, geo: Geometry):
    """Joint references (10,) [rad] for the pelvis at ``torso_des`` (upright, no yaw) and the
    soles at ``foot_pos`` (2, 3) [m] world (flat), by :func:`leg_ik` on each leg."""
    hip = torso_des[None] + jnp.array([[0.0, geo.hip_y, 0.0], [0.0, -geo.hip_y, 0.0]])
    ankle = foot_pos + jnp.array([-geo.sole_dx, 0.0, geo.ankle_h])
    q = jax.vmap(leg_ik, in_axes=(0, None, None))(ankle - hip, geo.thigh, geo.shank)
    return q.reshape(-1)


def servo_inputs(ctrl_from, ctrl_to, mparams: MjxParams, dt):
    """Servo inputs (substeps, 10) over one tick.

    The joint references move linearly from ``ctrl_from`` to ``ctrl_to`` (reached at the end
    of the tick). A position servo's torque is kp (u - q) - kv q_dot; the input
    u = q_ref + servo_ff (kv / kp) q_ref_dot turns it into kp (q_ref - q) + kv (servo_ff
    q_ref_dot - q_dot), which removes (part of) the lag kv / kp of a plain position servo
    (37 ms at the default gains). Full feed-forward turns every tick's step in reference
    velocity into a torque step; 0.5 is the compromise (docs/mjx.md).
    """
    s = mparams.substeps
    frac = jnp.arange(1, s + 1, dtype=ctrl_to.dtype)[:, None] / s
    lead = mparams.servo_ff * jnp.tile(jnp.asarray(mparams.kv) / jnp.asarray(mparams.kp), 2)
    return ctrl_from + frac * (ctrl_to - ctrl_from) + lead * (ctrl_to - ctrl_from) / dt
