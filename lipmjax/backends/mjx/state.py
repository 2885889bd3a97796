"""The rigid-body backend's state between control ticks: what the robot's sensors give
(:class:`Measured`) and everything a tick carries (:class:`MjxState`)."""

from __future__ import annotations

import jax.numpy as jnp
from mujoco import mjx

from lipmjax.core.controller import Feet
from lipmjax.core.outcome import Outcome
from lipmjax.core.struct import Struct, pytree_dataclass


@pytree_dataclass
class Measured(Struct):
    """What is measured from a physics state (positions and velocities only).

    Attributes:
      com_pos: (3,) [m] world, COM of the whole robot (``subtree_com`` of the torso).
      com_vel: (3,) [m/s] world, its velocity: the mass-weighted body COM velocities from
        ``cvel`` (exact at the instant; no finite difference).
      torso_pos: (3,) [m] world, the pelvis point (torso body frame origin).
      tilt: () [rad] angle between the torso's z axis and the vertical.
      sole_pos: (2, 3) [m] world, the real sole centres (left, right), on the sole plane.
      sole_low: (2,) [m] height of the lowest sole corner of each foot (sphere bottoms).
      body_low: () [m] lowest point of every non-sole geom (pelvis, chest, thighs, shanks).
      leg_gap: () [m] smallest signed gap between the two legs' geoms, negative where they
        interpenetrate (:func:`lipmjax.backends.mjx.legs.leg_gap`).
    """

    com_pos: jnp.ndarray
    com_vel: jnp.ndarray
    torso_pos: jnp.ndarray
    tilt: jnp.ndarray
    sole_pos: jnp.ndarray
    sole_low: jnp.ndarray
    body_low: jnp.ndarray
    leg_gap: jnp.ndarray


@pytree_dataclass
class MjxState(Struct):
    """Rigid-body biped state between control ticks.

    Attributes:
      data: the ``mjx.Data`` (qpos, qvel, warm start, ...) at the end of the last tick.
      meas: :class:`Measured` of ``data``.
      com_des: (2,) [m] world, state of the COM-ZMP reference model (the desired COM).
      vel_des: (2,) [m/s] world, its velocity.
      ctrl: (10,) [rad] joint references at the end of the last tick.
      com_offset: (3,) [m] COM minus pelvis in the desired configuration of the last tick.
      feet: the controller's :class:`~lipmjax.core.controller.Feet` (the foot references).
      zmp: (2,) [m] world, measured ZMP over the last tick (force-weighted over substeps).
      push_dir: (2,) [-] world, unit direction of the push (fixed at its onset).
      tick: () int32, number of ticks done; time is tick * dt.
      outcome: the :class:`~lipmjax.core.outcome.Outcome` accumulated so far.
      force_est: (2,) [N] world, the estimated external horizontal force over the last tick
        (``MjxParams.push_estimate``; zeros without it).
    """

    data: mjx.Data
    meas: Measured
    com_des: jnp.ndarray
    vel_des: jnp.ndarray
    ctrl: jnp.ndarray
    com_offset: jnp.ndarray
    feet: Feet
    zmp: jnp.ndarray
    push_dir: jnp.ndarray
    tick: jnp.ndarray
    outcome: Outcome
    force_est: jnp.ndarray
