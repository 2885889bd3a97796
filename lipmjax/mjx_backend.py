"""The rigid-body backend: ``init`` / ``step`` / ``rollout`` of the biped in MuJoCo MJX.

The same controller as the point-mass backend (:func:`lipmjax.controller.control`, unchanged,
at the control period ``params.dt``) drives a rigid-body model of mighty
(``lipmjax/assets/mighty.xml``: a free torso and two 5-hinge legs on position servos). One
control tick, in order (docs/mjx.md):

  observe   the measured COM (``subtree_com`` of the torso, velocity from ``cvel``) and the
            COM-ZMP reference model pulled toward it (:func:`observe_com`)
  control   desired ZMP, saturation, pivot, potential / phase, foot references (the shared
            controller, on the observed COM)
  desired COM  the reference model integrated over the tick with the saturated desired ZMP
            (:func:`desired_com`, the paper's "conversion with a disturbance observer")
  IK        pelvis target (:func:`torso_target`) and analytic leg IK (:func:`leg_ik`) to the
            controller's foot references -> servo references
  push      ``xfrc_applied`` on the torso, the profile of :mod:`lipmjax.push`
  physics   ``substeps`` MJX steps, servo references interpolated over the tick; the measured
            ZMP (centre of pressure of the sole contact forces) accumulated (:func:`physics`)
  outcome   measure -> MJX fall criteria -> the same :class:`~lipmjax.outcome.Outcome`.

:func:`plan` is everything before the physics and :func:`complete_tick` everything after, so that
:func:`rollout_c` can run the identical controller closed-loop on MuJoCo C physics (the
reference the tests compare MJX against).

Statics: ``method``, ``n_steps``, ``record`` and ``MjxParams.substeps``. Everything numeric
(Params, servo gains, friction, contact stiffness, observer time constants, fall thresholds) is
traced, so ``jax.vmap`` over a batched :class:`~lipmjax.params.Params` and/or
:class:`MjxParams` works. Pure and un-jitted: callers jit (CONTRIBUTING.md, "Code conventions").
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.resources
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from lipmjax import dynamics, oscillator, push, support
from lipmjax import outcome as outcome_lib
from lipmjax.controller import Command, Feet, Method, control, nominal_feet
from lipmjax.outcome import Criterion, Outcome
from lipmjax.params import Params
from lipmjax.rollout import Trace
from lipmjax.struct import pytree_dataclass, static_field
from lipmjax.vec import Vec2

__all__ = ["Geometry", "Measured", "MjxParams", "MjxState", "MjxTrace", "Plan", "complete_tick",
           "finish", "init", "leg_ik", "load_model", "measure", "plan", "rollout", "rollout_c",
           "step"]

MODEL_FILE = "mighty.xml"

# [N] Contacts carrying less normal force than this in total over a tick leave the measured ZMP
# undefined; it is then reported at the COM's ground projection. Far below the robot's weight
# (54 N), far above the solver's residual on separated contacts (exactly 0).
MIN_NORMAL_FORCE = 1e-3

# Fixed-point corrections of the initial pelvis position (the COM error shrinks about 3x per
# correction in x, 5x in z; 8 leave < 1e-6 m of an initial 2 cm).
_INIT_ITERS = 8

# [s] Step of the finite difference that maps an initial COM velocity to joint velocities:
# 1 mm of pelvis motion per m/s, small against the IK's curvature (the joint angles are smooth
# over centimetres) and large against float32 rounding of the joint angles (1e-7 rad).
_INIT_VEL_EPS = 1e-3


def _vec(*values: float):
    return dataclasses.field(default_factory=lambda: np.asarray(values, dtype=np.float64))


@pytree_dataclass
class MjxParams:
    """Parameters of the rigid-body model that the point-mass model does not have.

    Defaults and the reasons for them: docs/mjx.md ("Settings").

    Attributes:
      kp: (5,) [N m/rad] position-servo stiffness per leg joint (hip roll, hip pitch, knee,
        ankle pitch, ankle roll), the same on both legs.
      kv: (5,) [N m s/rad] servo velocity gain per leg joint (integrated implicitly).
      servo_ff: () [-] fraction of the reference velocity fed forward to the servos
        (:func:`physics`): 1 removes the lag kv / kp of a plain position servo, 0 is a plain
        position servo.
      obs_input: () [-] what the controller observes: 1 the observer's COM state
        (:func:`observe_com`), 0 the raw measured COM; in between a blend.
      obs_tau_pos: () [s] time constant with which the COM-ZMP reference model's position is
        pulled toward the measured COM (:func:`observe_com`).
      obs_tau_vel: () [s] the same for its velocity.
      friction: () [-] sole-floor Coulomb friction coefficient.
      contact_solref: (2,) [s, -] MuJoCo solref (time constant, damping ratio) of the sole-floor
        contacts. MuJoCo raises a time constant below two timesteps to two timesteps.
      torso_min_z: () [m] TORSO_LOW: the pelvis below this height is a fall.
      tilt_max: () [deg] TILT: the torso's z axis farther than this from the vertical.
      body_margin: () [m] BODY_CONTACT: a non-sole geom whose lowest point is below this
        height touches the floor.
      substeps: static int, physics steps per control tick (timestep = dt / substeps).
    """

    kp: Any = _vec(800.0, 800.0, 800.0, 800.0, 800.0)
    kv: Any = _vec(30.0, 30.0, 30.0, 30.0, 30.0)
    servo_ff: Any = 0.5
    obs_input: Any = 1.0
    obs_tau_pos: Any = 0.2
    obs_tau_vel: Any = 0.2
    friction: Any = 1.0
    contact_solref: Any = _vec(0.005, 1.0)
    torso_min_z: Any = 0.15
    tilt_max: Any = 30.0
    body_margin: Any = 0.0
    substeps: int = static_field(default=4)


@pytree_dataclass
class Measured:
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
    """

    com_pos: jnp.ndarray
    com_vel: jnp.ndarray
    torso_pos: jnp.ndarray
    tilt: jnp.ndarray
    sole_pos: jnp.ndarray
    sole_low: jnp.ndarray
    body_low: jnp.ndarray


@pytree_dataclass
class MjxState:
    """Rigid-body biped state between control ticks.

    Attributes:
      data: the ``mjx.Data`` (qpos, qvel, warm start, ...) at the end of the last tick.
      meas: :class:`Measured` of ``data``.
      com_des: (2,) [m] world, state of the COM-ZMP reference model (the desired COM).
      vel_des: (2,) [m/s] world, its velocity.
      ctrl: (10,) [rad] joint references at the end of the last tick.
      com_offset: (3,) [m] COM minus pelvis in the desired configuration of the last tick.
      feet: the controller's :class:`~lipmjax.controller.Feet` (the foot references).
      zmp: (2,) [m] world, measured ZMP over the last tick (force-weighted over substeps).
      push_dir: (2,) [-] world, unit direction of the push (fixed at its onset).
      tick: () int32, number of ticks done; time is tick * dt.
      outcome: the :class:`~lipmjax.outcome.Outcome` accumulated so far.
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


@pytree_dataclass
class Plan:
    """Everything one tick decides before the physics (:func:`plan`).

    Attributes:
      feet: the controller's feet at the end of the tick (the foot references).
      command: the controller's :class:`~lipmjax.controller.Command`.
      com_des, vel_des: (2,) [m], [m/s] the reference model at the end of the tick.
      com_offset: (3,) [m] COM minus pelvis of the desired configuration.
      ctrl: (10,) [rad] joint references at the end of the tick.
      ctrl_seq: (substeps, 10) [rad] servo inputs of each physics step of the tick.
      push_dir: (2,) [-] push direction; force: (2,) [N] world, the push of the tick.
    """

    feet: Feet
    command: Command
    com_des: jnp.ndarray
    vel_des: jnp.ndarray
    com_offset: jnp.ndarray
    ctrl: jnp.ndarray
    ctrl_seq: jnp.ndarray
    push_dir: jnp.ndarray
    force: jnp.ndarray


@pytree_dataclass
class MjxTrace:
    """Per-tick record (``record=True``); leading axis time. The point-mass backend's
    :class:`lipmjax.rollout.Trace` of the tick (``base``; its COM is the measured COM, its feet
    the controller's foot references) plus what only the rigid model has.

    Attributes:
      base: the :class:`~lipmjax.rollout.Trace` fields (t, com_pos, com_vel, foot_pos,
        command, pivot, force, fell) as the point-mass backend records them.
      zmp_meas: Vec2 [m] world, measured ZMP over the tick (centre of pressure).
      foot_force: (2,) [N] normal force on each sole (left, right), averaged over the tick.
      com_des: Vec2 [m] world, desired COM at the end of the tick (reference model).
      com_z: () [m] measured COM height at the start of the tick.
      sole_pos: (2, 3) [m] world, real sole centres at the start of the tick.
      sole_low: (2,) [m] lowest sole corner of each foot at the start of the tick.
      tilt: () [rad] torso tilt at the start of the tick.
      ctrl: (substeps, 10) [rad] servo inputs of each physics step of the tick.
      qpos: (17,), qvel: (16,) physics state at the start of the tick (for replay in C).
    """

    base: Trace
    zmp_meas: Vec2
    foot_force: jnp.ndarray
    com_des: Vec2
    com_z: jnp.ndarray
    sole_pos: jnp.ndarray
    sole_low: jnp.ndarray
    tilt: jnp.ndarray
    ctrl: jnp.ndarray
    qpos: jnp.ndarray
    qvel: jnp.ndarray


# ---------------------------------------------------------------------------------------
# The model and its geometry (host side, cached; numbers read from the MJCF, not repeated)


class Geometry:
    """Static numbers of the model, read once from the MJCF (host-side floats and ids).

    Attributes:
      hip_y: [m] lateral offset of each hip joint from the pelvis point (left +, right -).
      thigh, shank: [m] hip-to-knee and knee-to-ankle lengths.
      ankle_h: [m] ankle height above the sole plane.
      sole_dx: [m] sole centre ahead of the ankle.
      sole_half: (2,) [m] half extents of the sole rectangle (spanned by the corner spheres).
      torso, feet: body ids of the torso and of the (left, right) feet.
      sole_geoms: (2, 4) geom ids of the corner spheres; sole_radius [m] their radius.
      body_geoms: ids of the non-sole geoms checked by BODY_CONTACT, with their types / sizes.
    """

    def __init__(self, m: mujoco.MjModel):
        bid = functools.partial(mujoco.mj_name2id, m, mujoco.mjtObj.mjOBJ_BODY)
        gid = functools.partial(mujoco.mj_name2id, m, mujoco.mjtObj.mjOBJ_GEOM)
        self.torso = bid("torso")
        self.feet = (bid("l_foot"), bid("r_foot"))
        self.hip_y = float(m.body_pos[bid("l_thigh")][1])
        self.thigh = float(-m.body_pos[bid("l_shank")][2])
        self.shank = float(-m.body_pos[bid("l_foot")][2])
        corners = ("fl", "fr", "bl", "br")
        self.sole_geoms = np.array([[gid(f"{s}_sole_{c}") for c in corners] for s in "lr"])
        self.sole_radius = float(m.geom_size[self.sole_geoms[0, 0], 0])
        pos = m.geom_pos[self.sole_geoms[0]]
        self.sole_dx = float(pos[:, 0].mean())
        self.ankle_h = float(self.sole_radius - pos[0, 2])
        self.sole_half = np.array([np.ptp(pos[:, 0]) / 2, np.ptp(pos[:, 1]) / 2])
        names = ("pelvis", "chest", "l_thigh", "l_shank", "r_thigh", "r_shank")
        self.body_geoms = np.array([gid(n) for n in names])
        self.body_geom_is_box = np.asarray(
            m.geom_type[self.body_geoms] == mujoco.mjtGeom.mjGEOM_BOX)
        self.body_geom_size = np.asarray(m.geom_size[self.body_geoms])
        self.nu = m.nu


def _model_xml() -> str:
    return importlib.resources.files("lipmjax").joinpath("assets", MODEL_FILE).read_text()


@functools.cache
def load_model() -> mujoco.MjModel:
    """The MuJoCo C model of mighty shipped with the package (cached; do not modify it)."""
    return mujoco.MjModel.from_xml_string(_model_xml())


@functools.cache
def geometry() -> Geometry:
    return Geometry(load_model())


@functools.cache
def _mjx_model() -> mjx.Model:
    # Concrete arrays even when first called inside a trace (a cached tracer would leak).
    with jax.ensure_compile_time_eval():
        return mjx.put_model(load_model(), impl="jax")


def model_for(params: Params, mparams: MjxParams) -> mjx.Model:
    """The MJX model with the traced numbers of ``params`` / ``mparams`` written in: servo
    gains, sole friction and contact solref, and the timestep dt / substeps."""
    m = _mjx_model()
    kp = jnp.tile(jnp.asarray(mparams.kp), 2)
    kv = jnp.tile(jnp.asarray(mparams.kv), 2)
    gain = m.actuator_gainprm.at[:, 0].set(kp)
    bias = m.actuator_biasprm.at[:, 1].set(-kp).at[:, 2].set(-kv)
    mu = jnp.asarray(mparams.friction)
    friction = m.pair_friction.at[:, 0].set(mu).at[:, 1].set(mu)
    solref = jnp.broadcast_to(jnp.asarray(mparams.contact_solref), m.pair_solref.shape)
    opt = m.opt.replace(timestep=jnp.asarray(params.dt) / mparams.substeps)
    return m.replace(actuator_gainprm=gain, actuator_biasprm=bias, pair_friction=friction,
                     pair_solref=solref, opt=opt)


def c_model_for(params: Params, mparams: MjxParams) -> mujoco.MjModel:
    """A fresh MuJoCo C model with the numbers of :func:`model_for` (unbatched params)."""
    m = mujoco.MjModel.from_xml_string(_model_xml())
    kp = np.tile(np.asarray(mparams.kp, float), 2)
    m.actuator_gainprm[:, 0] = kp
    m.actuator_biasprm[:, 1] = -kp
    m.actuator_biasprm[:, 2] = -np.tile(np.asarray(mparams.kv, float), 2)
    m.pair_friction[:, :2] = float(mparams.friction)
    m.pair_solref[:] = np.asarray(mparams.contact_solref, float)
    m.opt.timestep = float(params.dt) / mparams.substeps
    return m


# ---------------------------------------------------------------------------------------
# Observe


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
                    sole_pos=sole_pos, sole_low=sole_low, body_low=body_low)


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


# ---------------------------------------------------------------------------------------
# Desired COM, torso target, inverse kinematics


def desired_com(com_obs, vel_obs, zmp, params: Params):
    """The desired COM at the end of the tick from the saturated desired ZMP ``zmp``.

    The COM-ZMP reference model (eqs. 1-2, exact step :func:`lipmjax.dynamics.lipm_step`, the
    ZMP held over the tick) integrated from its observed state (:func:`observe_com`). The
    paper converts the desired ZMP "to the equivalent COM position with a disturbance
    observer"; the correction of :func:`observe_com` plays that role: a persistent difference
    between the model and the robot (a push, servo sag, contact compliance) is absorbed into
    the reference within about tau, while within a tick the reference is the LIPM's own
    motion, which the servos can only realise by putting the real ZMP at ``zmp``. Restarting
    the model from the measured COM every tick (tau -> 0) asks the servos for the motion the
    robot already has and does not move the ZMP at all (docs/mjx.md).
    """
    robot = params.robot
    zeta0 = dynamics.zeta(robot.g, robot.z0)
    return dynamics.lipm_step(com_obs, vel_obs, zmp, jnp.zeros_like(zmp), robot.mass, zeta0,
                              params.dt)  # elementwise: (2,) arrays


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


# ---------------------------------------------------------------------------------------
# Physics and the measured ZMP


def sole_contact(m: mjx.Model, d: mjx.Data):
    """Normal force per sole and the sum of force times contact point, from the solver.

    Pyramidal cone, condim 3: a contact's normal force is the sum of its 4 pyramid-edge forces
    ``efc_force[adr:adr + 4]`` (MuJoCo's ``mju_decodePyramid``, MJX's
    ``support.contact_force``). Separated contacts carry zero force. The floor is the plane
    z = 0 and every contact point lies on it (to within the penetration), so the centre of
    pressure sum(f_n p) / sum(f_n) is the ZMP. Returns (f_n (2,) [N], sum f_n p_xy (2, 2)).
    """
    con = d._impl.contact
    rows = np.asarray(con.efc_address)[:, None] + np.arange(4)[None]
    f_n = d._impl.efc_force[rows].sum(-1)
    left = jnp.isin(con.geom, jnp.asarray(geometry().sole_geoms[0])).any(-1)
    f = jnp.where(jnp.stack([left, ~left]), f_n[None], 0.0)  # (2, ncon)
    return f.sum(-1), f @ con.pos[:, :2]


def physics(m: mjx.Model, d: mjx.Data, ctrl_seq, force):
    """One control tick of MJX physics: one ``mjx.step`` per row of ``ctrl_seq``.

    The push ``force`` (2,) [N] acts on the torso's COM (``xfrc_applied``) over the whole tick.
    Returns (data, f_n (2,) summed over the substeps, sum f_n p_xy (2, 2) summed likewise).
    """
    torso = geometry().torso
    d = d.replace(xfrc_applied=d.xfrc_applied.at[torso, :2].set(force))

    def substep(carry, ctrl):
        d, f_sum, m_sum = carry
        d = mjx.step(m, d.replace(ctrl=ctrl))
        f_n, moment = sole_contact(m, d)
        return (d, f_sum + f_n, m_sum + moment), None

    zeros = (jnp.zeros(2, force.dtype), jnp.zeros((2, 2), force.dtype))
    (d, f_sum, m_sum), _ = jax.lax.scan(substep, (d, *zeros), ctrl_seq)
    return d, f_sum, m_sum


def physics_c(m: mujoco.MjModel, d: mujoco.MjData, ctrl_seq, force):
    """:func:`physics` in MuJoCo C (``mj_step``; ``mj_contactForce``). Modifies ``d``."""
    geo = geometry()
    left = set(int(g) for g in geo.sole_geoms[0])
    d.xfrc_applied[:] = 0.0
    d.xfrc_applied[geo.torso, :2] = force
    f_sum, m_sum, wrench = np.zeros(2), np.zeros((2, 2)), np.zeros(6)
    for ctrl in np.asarray(ctrl_seq, np.float64):
        d.ctrl[:] = ctrl
        mujoco.mj_step(m, d)
        for i in range(d.ncon):
            mujoco.mj_contactForce(m, d, i, wrench)
            geom1, geom2 = (int(g) for g in d.contact.geom[i])
            foot = 0 if (geom1 in left or geom2 in left) else 1
            f_sum[foot] += wrench[0]
            m_sum[foot] += wrench[0] * d.contact.pos[i, :2]
    return f_sum, m_sum


def measured_zmp(f_sum, m_sum, fallback):
    """Centre of pressure of both soles over the tick; ``fallback`` if nothing touches."""
    total = f_sum[0] + f_sum[1]
    ok = total > MIN_NORMAL_FORCE
    return jnp.where(ok, (m_sum[0] + m_sum[1]) / jnp.where(ok, total, 1.0), fallback)


def support_margin(region: support.SupportRegion, point: Vec2):
    """Signed distance [m] of ``point`` to the boundary of the support region: positive
    inside (the distance to the nearest of the hexagon's six sides,
    :func:`lipmjax.support.inside_margin`), negative outside (minus the distance to the
    region)."""
    inside = support.inside_margin(region, point)
    return jnp.where(inside >= 0.0, inside, -support.distance(region, point))


# ---------------------------------------------------------------------------------------
# Outcome


def fall_check(meas: Measured, finite, mparams: MjxParams):
    """The MJX fall criteria on the state after a tick; the first that holds, in this order.

    DIVERGED: the physics state is not finite. TORSO_LOW: pelvis below ``torso_min_z``.
    TILT: torso tilt beyond ``tilt_max``. BODY_CONTACT: a non-sole geom below
    ``body_margin`` (touching the floor). docs/falls.md, "MJX backend".
    """
    checks = [
        (~finite, Criterion.DIVERGED),
        (meas.torso_pos[2] < mparams.torso_min_z, Criterion.TORSO_LOW),
        (meas.tilt > jnp.deg2rad(mparams.tilt_max), Criterion.TILT),
        (meas.body_low < mparams.body_margin, Criterion.BODY_CONTACT),
    ]
    code = jnp.array(Criterion.NONE, jnp.int32)
    for cond, crit in reversed(checks):
        code = jnp.where(cond, jnp.int32(crit), code)
    return code


# ---------------------------------------------------------------------------------------
# init / plan / finish / step / rollout


def init(params: Params, mparams: MjxParams = MjxParams()) -> MjxState:
    """Both soles flat at their nominal positions (0, +-foot_y) on the floor, the pelvis
    upright, the COM at (``initial.com_pos``, z0) (fixed-point corrections of the pelvis
    through MJX kinematics), the initial COM velocity given to the pelvis with the feet held
    still (joint velocities by finite-difference IK); servo references = the joint angles."""
    m = model_for(params, mparams)
    geo = geometry()
    com_xy = jnp.asarray(params.initial.com_pos)
    dtype = com_xy.dtype
    feet = nominal_feet(params, dtype)
    com3 = jnp.concatenate([com_xy, jnp.asarray(params.robot.z0, dtype)[None]])
    d = mjx.make_data(m)

    def pose(torso):
        q = joint_targets(torso, feet.foot_pos, geo)
        return q, pose_qpos(torso, q)

    torso = com3 + jnp.array([0.0, 0.0, 0.02], dtype)
    for _ in range(_INIT_ITERS):
        torso = torso + (com3 - pose_com(m, d, pose(torso)[1]))
    q, qpos = pose(torso)
    vel = jnp.concatenate([jnp.asarray(params.initial.com_vel, dtype), jnp.zeros(1, dtype)])
    q_dot = (pose(torso + vel * _INIT_VEL_EPS)[0] - q) / _INIT_VEL_EPS
    qvel = jnp.concatenate([vel, jnp.zeros(3, dtype), q_dot])
    d, meas = measure(m, d.replace(qpos=qpos, qvel=qvel, ctrl=q))
    return MjxState(
        data=d, meas=meas, com_des=meas.com_pos[:2], vel_des=meas.com_vel[:2], ctrl=q,
        com_offset=meas.com_pos - torso, feet=feet, zmp=meas.com_pos[:2],
        push_dir=push.fixed_direction(params.push).array().astype(dtype),
        tick=jnp.array(0, jnp.int32),
        outcome=outcome_lib.init_outcome(dtype))


def _controller_input(params: Params, state: MjxState, mparams: MjxParams):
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


def plan(params: Params, state: MjxState, method: Method, mparams: MjxParams = MjxParams()) -> Plan:
    """Everything a tick decides before the physics: observe -> controller -> desired COM ->
    pelvis target -> IK -> servo inputs; and the push. Uses only ``state.meas`` of the
    physics state (``state.data`` serves as scratch space for the kinematics of the desired
    pose)."""
    m = model_for(params, mparams)
    robot, dt = params.robot, params.dt

    # observe; the controller (on the observed COM); the desired COM
    com_obs, vel_obs, com_in, vel_in = _controller_input(params, state, mparams)
    feet, cmd = control(params, method, Vec2.of(com_in), Vec2.of(vel_in), state.feet)
    com_des, vel_des = desired_com(com_obs, vel_obs, cmd.zmp.array(), params)

    # pelvis target, leg IK to the controller's feet, servo inputs
    torso = torso_target(com_des, state.com_offset, robot.z0)
    ctrl = joint_targets(torso, feet.foot_pos, geometry())
    com_offset = pose_com(m, state.data, pose_qpos(torso, ctrl)) - torso
    ctrl_seq = servo_inputs(state.ctrl, ctrl, mparams, dt)

    # the push: the point-mass backend's profile and direction rule
    tick = state.tick.astype(jnp.result_type(dt))
    left_pivot = feet.pivot == support.LEFT
    old = state.feet.foot_pos
    push_dir = push.direction_at(params.push, Vec2.of(state.push_dir),
                                 Vec2.of(jnp.where(left_pivot, old[0, :2], old[1, :2])),
                                 Vec2.of(jnp.where(left_pivot, old[1, :2], old[0, :2])), tick, dt)
    force = push.force(params.push, push_dir, tick, dt)
    push_dir, force = push_dir.array(), force.array()
    return Plan(feet=feet, command=cmd, com_des=com_des, vel_des=vel_des, com_offset=com_offset,
                ctrl=ctrl, ctrl_seq=ctrl_seq, push_dir=push_dir, force=force)


def complete_tick(params: Params, state: MjxState, pl: Plan, data, meas: Measured, f_sum,
                  m_sum, finite, mparams: MjxParams = MjxParams()) -> tuple[MjxState, MjxTrace]:
    """The second half of a tick, everything after the physics: measured ZMP, outcome, freezing after a fall, trace.

    ``data`` / ``meas`` are the physics state and its :class:`Measured` at the end of the
    tick, ``f_sum`` / ``m_sum`` the contact sums of :func:`physics`, ``finite`` whether the
    physics state is finite. After a fall, and on a non-finite physics state, the whole state
    is frozen at its last value (the outcome of the falling tick is kept: it records the fall).
    """
    dt = params.dt
    feet, cmd = pl.feet, pl.command
    zmp_meas = measured_zmp(f_sum, m_sum, state.meas.com_pos[:2])
    grounded = support.grounded(feet.foot_pos[:, 2])
    out = outcome_lib.record_tick(
        state.outcome, cmd,
        t_next=(state.tick + 1) * dt,
        code=fall_check(meas, finite, mparams),
        swing_z=jnp.maximum(feet.foot_pos[0, 2], feet.foot_pos[1, 2]),  # the pivot's is 0
        width=jnp.where(grounded[0] & grounded[1],
                        jnp.abs(feet.foot_pos[0, 1] - feet.foot_pos[1, 1]), 0.0),
        impulse=Vec2.of(pl.force * dt),
        params=params,
    )
    new = MjxState(data=data, meas=meas, com_des=pl.com_des, vel_des=pl.vel_des, ctrl=pl.ctrl,
                   com_offset=pl.com_offset, feet=feet, zmp=zmp_meas, push_dir=pl.push_dir,
                   tick=state.tick + 1, outcome=out)
    keep = state.outcome.fell | ~finite
    frozen = jax.tree_util.tree_map(lambda old, nw: jnp.where(keep, old, nw), state, new)
    outcome = jax.tree_util.tree_map(lambda old, nw: jnp.where(state.outcome.fell, old, nw),
                                     state.outcome, out)
    new = frozen.replace(tick=state.tick + 1, outcome=outcome)
    base = Trace(t=state.tick * dt, com_pos=Vec2.of(state.meas.com_pos[:2]),
                 com_vel=Vec2.of(state.meas.com_vel[:2]), foot_pos=state.feet.foot_pos,
                 command=cmd, pivot=feet.pivot, force=Vec2.of(pl.force), fell=new.outcome.fell)
    trace = MjxTrace(
        base=base, zmp_meas=Vec2.of(zmp_meas), foot_force=f_sum / mparams.substeps,
        com_des=Vec2.of(pl.com_des), com_z=state.meas.com_pos[2], sole_pos=state.meas.sole_pos,
        sole_low=state.meas.sole_low, tilt=state.meas.tilt, ctrl=pl.ctrl_seq,
        qpos=state.data.qpos, qvel=state.data.qvel)
    return new, trace


def _finite(*arrays, xp=jnp):
    """Whether the physics state is finite: positions, velocities and the accelerations that
    the next step warm-starts from (a blow-up can leave qacc infinite with qpos still finite)."""
    ok = xp.all(xp.isfinite(arrays[0]))
    for a in arrays[1:]:
        ok = ok & xp.all(xp.isfinite(a))
    return ok


def step(params: Params, state: MjxState, method: Method, record: bool = False,
         mparams: MjxParams = MjxParams()) -> tuple[MjxState, MjxTrace | None]:
    """One control tick: :func:`plan` -> :func:`physics` -> :func:`measure` ->
    :func:`complete_tick`. Same signature as :func:`lipmjax.rollout.step` (plus ``mparams``):
    returns (MjxState, MjxTrace or None); the trace only with ``record`` (static)."""
    m = model_for(params, mparams)
    pl = plan(params, state, method, mparams)
    data, f_sum, m_sum = physics(m, state.data, pl.ctrl_seq, pl.force)
    data, meas = measure(m, data)
    finite = _finite(data.qpos, data.qvel, data.qacc, data.qacc_warmstart)
    new, trace = complete_tick(params, state, pl, data, meas, f_sum, m_sum, finite, mparams)
    return new, (trace if record else None)


def rollout(params: Params, method: Method, n_steps: int, record: bool = False,
            mparams: MjxParams = MjxParams()):
    """Run ``n_steps`` control ticks from :func:`init` with one ``lax.scan``.

    Same signature and returns as :func:`lipmjax.rollout.rollout` (plus the optional
    ``mparams``): (final MjxState, Outcome with ``regained`` set, MjxTrace or None).
    ``method``, ``n_steps``, ``record`` and ``mparams.substeps`` are static.
    """

    def body(state, _):
        return step(params, state, method, record, mparams)

    state, trace = jax.lax.scan(body, init(params, mparams), None, length=n_steps)
    state, out = finish(params, state, mparams)
    return state, out, trace


def finish(params: Params, state: MjxState,
           mparams: MjxParams = MjxParams()) -> tuple[MjxState, Outcome]:
    """The end of a rollout (:func:`lipmjax.rollout.finish` plus ``mparams``): the outcome's
    ``regained``, evaluated on the COM state the controller observes (the state its oscillator
    is on; the measured COM's lateral amplitude is 5-10 % below the reference's, docs/mjx.md).
    Returns (MjxState with that outcome, Outcome)."""
    zeta0 = dynamics.zeta(params.robot.g, params.robot.z0)
    _, _, com, vel = _controller_input(params, state, mparams)
    ref = oscillator.reference(Vec2.of(params.oscillator.com_ref), params.reference.recenter,
                               Vec2.of(com), 0.5 * (state.feet.foot_pos[0, 1]
                                                    + state.feet.foot_pos[1, 1]))
    out = outcome_lib.set_regained(state.outcome, Vec2.of(com), Vec2.of(vel), ref.y,
                                   state.tick * params.dt, params, zeta0)
    return state.replace(outcome=out), out


# ---------------------------------------------------------------------------------------
# The same controller closed-loop on MuJoCo C physics (host loop; the tests' reference)


@functools.cache
def _jitted(method: Method):
    return (jax.jit(init), jax.jit(functools.partial(plan, method=method)),
            jax.jit(complete_tick))


def rollout_c(params: Params, method: Method, n_steps: int, mparams: MjxParams = MjxParams()):
    """:func:`rollout` (``record=True``) with MuJoCo C (``mj_step``, float64) as the physics.

    The identical :func:`init`, :func:`plan` and :func:`complete_tick` (jitted, in the default JAX
    dtype) run on the host every tick; only :func:`physics` / :func:`measure` are replaced by
    :func:`physics_c` / :func:`measure_c`. ``params`` / ``mparams`` unbatched. Slow (a Python
    loop over ticks): a reference for tests, not for sweeps. Returns (final MjxState, Outcome,
    MjxTrace stacked on the host).
    """
    j_init, j_plan, j_complete = _jitted(method)
    state = j_init(params, mparams)
    mc = c_model_for(params, mparams)
    dc = mujoco.MjData(mc)
    dc.qpos[:] = np.asarray(state.data.qpos, np.float64)
    dc.qvel[:] = np.asarray(state.data.qvel, np.float64)
    dc.ctrl[:] = np.asarray(state.data.ctrl, np.float64)
    dtype = state.meas.com_pos.dtype
    traces = []
    for _ in range(n_steps):
        pl = j_plan(params, state, mparams=mparams)
        if bool(state.outcome.fell):  # frozen in MJX; keep the C physics frozen as well
            f_sum, m_sum = np.zeros(2), np.zeros((2, 2))
        else:
            f_sum, m_sum = physics_c(mc, dc, pl.ctrl_seq, np.asarray(pl.force, np.float64))
        meas = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), measure_c(mc, dc))
        finite = bool(_finite(dc.qpos, dc.qvel, dc.qacc, dc.qacc_warmstart, xp=np))
        data = state.data.replace(qpos=jnp.asarray(dc.qpos, dtype),
                                  qvel=jnp.asarray(dc.qvel, dtype))
        state, trace = j_complete(params, state, pl, data, meas, jnp.asarray(f_sum, dtype),
                                jnp.asarray(m_sum, dtype), jnp.asarray(finite), mparams)
        traces.append(trace)
    trace = jax.tree_util.tree_map(lambda *x: np.stack([np.asarray(v) for v in x]), *traces)
    state, out = finish(params, state, mparams)
    return state, out, trace
