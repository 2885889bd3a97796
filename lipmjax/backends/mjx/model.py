"""The MJX backend's model: :class:`MjxParams` (what only the rigid body has), the MJCF of
mighty (``lipmjax/assets/mighty.xml``), its :class:`Geometry`, and the MJX / MuJoCo C models
with the traced numbers written in (:func:`model_for`, :func:`c_model_for`)."""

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

from lipmjax.core.params import Params
from lipmjax.core.struct import Struct, pytree_dataclass, static_field

MODEL_FILE = "mighty.xml"


def _vec(*values: float):
    return dataclasses.field(default_factory=lambda: np.asarray(values, dtype=np.float64))


@pytree_dataclass
class MjxParams(Struct):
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
      leg_margin: () [m] LEG_COLLISION: the two legs closer than this (``Measured.leg_gap``,
        negative: interpenetrating) collide; -inf turns the criterion off (the model has no
        leg-leg contacts, docs/falls.md).
      torque_max: (5,) [N m] actuator effort limit per leg joint (the servo's torque is clipped
        to +-torque_max, both legs); inf (the default) is no limit. :data:`MIGHTY_TORQUE_MAX`
        is the assumed servo class of mighty (docs/mjx.md, "The robot's limits").
      joint_limits: static bool, the joint position limits of the MJCF (``range`` of every
        hinge) are enforced: one more constraint row per hinge in every physics step.
      substeps: static int, physics steps per control tick (timestep = dt / substeps).
      push_at_com: static bool, the push acts at the whole-body COM (as on the point mass)
        instead of the torso's COM, about 0.1 m higher (the torso also gets the force's torque
        about its own COM): the rigid side of the push-point mechanism (docs/results.md, "What
        decides the gap"). Off by default.
      solver_iterations: static int or None, the Newton solver's iterations per physics step
        in both MJX and MuJoCo C (``opt.iterations``); None keeps the MJCF's 4.
      ls_iterations: static int or None, its line-search iterations (``opt.ls_iterations``);
        None keeps the MJCF's 8.
      leg_mass_scale: static float in (0, 1] or None, the fraction of its mass (and inertia)
        that each leg body keeps; the rest moves into the torso at the legs' COM
        (:func:`_scale_leg_mass`), so the whole body's mass and standing COM stay and only the
        legs' own inertia as they swing changes: the rigid side of the swing-leg mechanism
        (docs/results.md, "What decides the gap"). None: the MJCF's masses.
      push_estimate: static bool, the controller estimates the external horizontal force from
        its sensors (:func:`~lipmjax.backends.mjx.observer.estimate_push`) and its COM-ZMP
        reference model integrates it, so that the reference and the observer follow a push
        as it acts instead of within ``obs_tau``. Off by default (the paper's reference model).
      push_est_tau: () [s] time constant of the first-order filter of that estimate.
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
    leg_margin: Any = -np.inf
    torque_max: Any = _vec(*[np.inf] * 5)
    joint_limits: bool = static_field(default=False)
    substeps: int = static_field(default=4)
    push_at_com: bool = static_field(default=False)
    solver_iterations: int | None = static_field(default=None)
    ls_iterations: int | None = static_field(default=None)
    leg_mass_scale: float | None = static_field(default=None)
    push_estimate: bool = static_field(default=False)
    push_est_tau: Any = 0.01

    def with_limits(self) -> MjxParams:
        """These parameters with mighty's limits on (docs/mjx.md, "The robot's limits"): the
        joint ranges of the MJCF, the effort limit :data:`MIGHTY_TORQUE_MAX` on every joint,
        and LEG_COLLISION at contact (``leg_margin`` = 0)."""
        return self.replace(joint_limits=True, leg_margin=0.0,
                            torque_max=np.asarray(MIGHTY_TORQUE_MAX, np.float64))


# [N m] Assumed effort limit of every leg joint of mighty, (hip roll, hip pitch, knee, ankle
# pitch, ankle roll). No public source gives mighty's actuators; 6 N m is the stall torque of the
# servo class that small humanoids of this mass use (e.g. Robotis Dynamixel MX-64 at 12 V:
# 6.0 N m; MX-106: 8.4 N m). The static knee torque of single support with the knees bent 66
# degrees is about 3 N m, so this leaves the 2x margin that a servo humanoid needs (docs/mjx.md).
MIGHTY_TORQUE_MAX = (6.0, 6.0, 6.0, 6.0, 6.0)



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
      leg_capsules: (2, 2) geom ids of the (thigh, shank) capsules of the (left, right) legs;
        leg_capsule_size: (2, 2, 2) their (radius, half length).
      sole_plates: (2,) geom ids of the (left, right) sole plate boxes; sole_plate_half: (3,)
        [m] their half extents (the foot's volume for LEG_COLLISION).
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
        self.leg_capsules = np.array([[gid(f"{s}_thigh"), gid(f"{s}_shank")] for s in "lr"])
        self.leg_capsule_size = np.asarray(m.geom_size[self.leg_capsules][..., :2])
        self.sole_plates = np.array([gid("l_sole_plate"), gid("r_sole_plate")])
        self.sole_plate_half = np.asarray(m.geom_size[self.sole_plates[0]])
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


def _configured(m: mujoco.MjModel, joint_limits: bool, iterations: int | None = None,
                ls_iterations: int | None = None) -> mujoco.MjModel:
    """``m`` with its hinges' ``range`` enforced (``joint_limits``) or not: the MJCF writes
    the ranges with ``limited="false"``, so the default model has no limit rows; and the
    solver's iterations where given (None: the MJCF's)."""
    m.jnt_limited[1:] = bool(joint_limits)  # joint 0 is the free joint (no limits)
    for name, value in (("solver_iterations", iterations), ("ls_iterations", ls_iterations)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                  or value < 1):
            raise ValueError(f"MjxParams.{name} = {value!r}: must be an integer >= 1, or None "
                             "for the MJCF's")
    if iterations is not None:
        m.opt.iterations = int(iterations)
    if ls_iterations is not None:
        m.opt.ls_iterations = int(ls_iterations)
    return m


LEG_BODIES = ("l_thigh", "l_shank", "l_foot", "r_thigh", "r_shank", "r_foot")


def _parallel_axis(mass, r):
    """The diagonal of a point mass's inertia [kg m^2] about a point at offset ``r`` from it."""
    r = np.asarray(r, np.float64)
    return np.asarray(mass, np.float64)[..., None] * (np.sum(r ** 2, -1, keepdims=True) - r ** 2)


def _scale_leg_mass(m: mujoco.MjModel, keep: float) -> mujoco.MjModel:
    """Each leg body keeps ``keep`` of its mass and inertia; the rest moves into the torso as
    point masses at the leg bodies' COMs of the MJCF's zero posture (legs straight), in the
    torso's frame. The whole body's mass stays, and so does its COM in that posture; what
    changes is only how much mass the legs carry as they swing. The torso's new inertia is
    about its new COM along its own axes; the products of inertia that the moved masses add
    are dropped (they cancel between the legs but for the feet's 7 mm forward offset)."""
    if not 0.0 < keep <= 1.0:
        raise ValueError(f"MjxParams.leg_mass_scale = {keep}: must be in (0, 1] (a massless "
                         "leg body makes the mass matrix singular)")
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso")
    legs = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in LEG_BODIES]
    if not np.allclose(m.body_iquat[[torso, *legs]], [1.0, 0.0, 0.0, 0.0]):
        raise ValueError("leg_mass_scale assumes inertial frames aligned with the bodies")
    moved = (1.0 - keep) * m.body_mass[legs]
    at = (d.xipos[legs] - d.xpos[torso]) @ d.xmat[torso].reshape(3, 3)  # in the torso frame
    m_t, c_t = float(m.body_mass[torso]), m.body_ipos[torso].copy()
    c_new = (m_t * c_t + moved @ at) / (m_t + moved.sum())
    inertia = (m.body_inertia[torso] + _parallel_axis(m_t, c_t - c_new)
               + _parallel_axis(moved, at - c_new).sum(0))
    m.body_mass[torso] = m_t + moved.sum()
    m.body_ipos[torso] = c_new
    m.body_inertia[torso] = inertia
    m.body_mass[legs] *= keep
    m.body_inertia[legs] *= keep
    mujoco.mj_setConst(m, d)  # the derived constants (subtree masses, invweights)
    return m


def _static_model_args(mparams: MjxParams) -> tuple:
    """What of ``mparams`` changes the model's structure, its masses or its solver's loop
    counts (static: one model each)."""
    return (mparams.joint_limits, mparams.solver_iterations, mparams.ls_iterations,
            mparams.leg_mass_scale)


def _build(joint_limits: bool, iterations: int | None, ls_iterations: int | None,
           leg_mass_scale: float | None) -> mujoco.MjModel:
    m = _configured(mujoco.MjModel.from_xml_string(_model_xml()), joint_limits, iterations,
                    ls_iterations)
    return m if leg_mass_scale is None else _scale_leg_mass(m, float(leg_mass_scale))


@functools.cache
def _mjx_model(joint_limits: bool = False, iterations: int | None = None,
               ls_iterations: int | None = None,
               leg_mass_scale: float | None = None) -> mjx.Model:
    # Concrete arrays even when first called inside a trace (a cached tracer would leak).
    c = _build(joint_limits, iterations, ls_iterations, leg_mass_scale)
    with jax.ensure_compile_time_eval():
        return mjx.put_model(c, impl="jax")


def model_for(params: Params, mparams: MjxParams) -> mjx.Model:
    """The MJX model with the traced numbers of ``params`` / ``mparams`` written in: servo
    gains and effort limits, sole friction and contact solref, and the timestep dt / substeps;
    with the joint limits enforced where ``mparams.joint_limits`` (static)."""
    m = _mjx_model(*_static_model_args(mparams))
    kp = jnp.tile(jnp.asarray(mparams.kp), 2)
    kv = jnp.tile(jnp.asarray(mparams.kv), 2)
    gain = m.actuator_gainprm.at[:, 0].set(kp)
    bias = m.actuator_biasprm.at[:, 1].set(-kp).at[:, 2].set(-kv)
    tau = jnp.tile(jnp.asarray(mparams.torque_max, gain.dtype), 2)
    forcerange = jnp.stack([-tau, tau], -1)  # every actuator is forcelimited in the MJCF
    mu = jnp.asarray(mparams.friction)
    friction = m.pair_friction.at[:, 0].set(mu).at[:, 1].set(mu)
    solref = jnp.broadcast_to(jnp.asarray(mparams.contact_solref), m.pair_solref.shape)
    opt = m.opt.replace(timestep=jnp.asarray(params.dt) / mparams.substeps)
    return m.replace(actuator_gainprm=gain, actuator_biasprm=bias,
                     actuator_forcerange=forcerange, pair_friction=friction, pair_solref=solref,
                     opt=opt)


def c_model_for(params: Params, mparams: MjxParams) -> mujoco.MjModel:
    """A fresh MuJoCo C model with the numbers of :func:`model_for` (unbatched params)."""
    m = _build(*_static_model_args(mparams))
    kp = np.tile(np.asarray(mparams.kp, float), 2)
    m.actuator_gainprm[:, 0] = kp
    m.actuator_biasprm[:, 1] = -kp
    m.actuator_biasprm[:, 2] = -np.tile(np.asarray(mparams.kv, float), 2)
    tau = np.tile(np.asarray(mparams.torque_max, float), 2)
    m.actuator_forcerange[:] = np.stack([-tau, tau], -1)
    m.pair_friction[:, :2] = float(mparams.friction)
    m.pair_solref[:] = np.asarray(mparams.contact_solref, float)
    m.opt.timestep = float(params.dt) / mparams.substeps
    return m
