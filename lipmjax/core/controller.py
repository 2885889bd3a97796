"""The stepping controller shared by every backend (point-mass LIPM and MJX rigid body).

One control tick, in the paper's order (CONTRIBUTING.md, "the shape of the code"):

  observe (eqs. 19-20) -> reference (d_x, d_y) -> desired ZMP (eqs. 6-8) -> saturate (eq. 5)
  -> pivot switching -> potential / phase (eq. 30 | eqs. 11-15) -> landing position (eq. 18)
  -> foot references (eqs. 31-35 | eqs. 16-17) -> foot tracking (eq. 36 | eq. 21)
  -> the legs' bounds (reach, speed, swing time: lipmjax.core.leg) -> floor contact.

The controller observes the COM and owns the feet's reference state: on the point-mass
backend those reference feet *are* the feet (the paper's simulation model); on the MJX
backend inverse kinematics makes the rigid legs track them.

The controller works on a :class:`Stance` (pivot and swing foot, one leaf per component:
docs/performance.md); :class:`Feet` is the same state as (left, right) arrays, for inverse
kinematics and traces.
"""

from __future__ import annotations

import jax.numpy as jnp

from lipmjax.core import dynamics, landing, leg, oscillator, support, vec
from lipmjax.core.params import Params
from lipmjax.core.stepping import (  # noqa: F401 - Method re-exported (the registry)
    Method,
    MethodLike,
    SteppingMethod,
    SwingInput,
    get,
)
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec2, Vec3


@pytree_dataclass
class Feet(Struct):
    """The controller's feet as (left, right) arrays.

    Attributes:
      foot_pos: (2, 3) [m] world, sole centres (left, right); z is the sole height, 0 on the
        floor.
      foot_vel: (2, 3) [m/s] world, sole velocities.
      pivot: () int32, the supporting foot (0 left, 1 right).
      air_ticks: () int32, ticks the swing foot has been in the air (0 while grounded;
        :func:`lipmjax.core.leg.may_land`).
    """

    foot_pos: jnp.ndarray
    foot_vel: jnp.ndarray
    pivot: jnp.ndarray
    air_ticks: jnp.ndarray


@pytree_dataclass
class Stance(Struct):
    """The controller's feet as it works with them: the pivot foot and the swing foot.

    The pivot foot is always grounded and at rest (it changes only in double support, to the
    landed foot), so only its sole position on the floor is state.

    Attributes:
      pivot: () int32, which foot supports (0 left, 1 right).
      pivot_xy: Vec2 [m] world, centre of the pivot sole (z = 0, velocity zero).
      swing_pos: Vec3 [m] world, centre of the swing sole; z is its height, 0 on the floor.
      swing_vel: Vec3 [m/s] world, velocity of the swing sole.
      air_ticks: () int32, ticks the swing sole has been in the air, counted from the start of
        the tick in which it lifted (0 while grounded): whether it may land yet
        (:func:`lipmjax.core.leg.may_land`).
    """

    pivot: jnp.ndarray
    pivot_xy: Vec2
    swing_pos: Vec3
    swing_vel: Vec3
    air_ticks: jnp.ndarray

    def feet(self) -> Feet:
        """The same feet as (left, right) arrays."""
        left_pivot = self.pivot == support.LEFT
        zero = jnp.zeros_like(self.swing_pos.z)
        pivot_pos = Vec3(self.pivot_xy.x, self.pivot_xy.y, zero).array()
        swing_pos, swing_vel = self.swing_pos.array(), self.swing_vel.array()
        rest = jnp.zeros_like(swing_vel)
        return Feet(
            foot_pos=jnp.stack([jnp.where(left_pivot, pivot_pos, swing_pos),
                                jnp.where(left_pivot, swing_pos, pivot_pos)]),
            foot_vel=jnp.stack([jnp.where(left_pivot, rest, swing_vel),
                                jnp.where(left_pivot, swing_vel, rest)]),
            pivot=self.pivot, air_ticks=self.air_ticks)

    @classmethod
    def of(cls, feet: Feet) -> Stance:
        """From (left, right) arrays (the pivot foot's height and velocity are zero there)."""
        left_pivot = feet.pivot == support.LEFT
        pos, vel = feet.foot_pos, feet.foot_vel
        return cls(pivot=feet.pivot,
                   pivot_xy=Vec2.of(jnp.where(left_pivot, pos[0, :2], pos[1, :2])),
                   swing_pos=Vec3.of(jnp.where(left_pivot, pos[1], pos[0])),
                   swing_vel=Vec3.of(jnp.where(left_pivot, vel[1], vel[0])),
                   air_ticks=feet.air_ticks)


@pytree_dataclass
class Command(Struct):
    """What one control tick decided, for the plant, the outcome stage and the trace.

    Attributes:
      icp: Vec2 [m] world, eqs. (19)-(20).
      zmp_des: Vec2 [m] world, desired ZMP of eq. (6) before saturation.
      zmp: Vec2 [m] world, the saturated desired ZMP of eq. (5), to be realised this tick.
      phi: () [-] LIPM potential of eq. (30) with this ZMP held.
      theta: () [-] the method's phase variable: theta_L of eq. (15) for the previous method,
        0 for one without (the proposed method).
      landing: Vec2 [m] world, the swing foot's destination (eq. 18 or pedi2's rule).
      reference: Vec2 [m] world, the oscillator's referential COM (d_x, d_y) this tick.
      region: the support region used for saturation (grounded soles at the tick's start).
      touchdown: () bool, the swing foot touched the floor during this tick.
      swing_start: Vec2 [m] world, the swing sole (after pivot switching) at the tick's start.
      start_grounded: () bool, whether it was on the floor then.
      swing_end: Vec2 [m] world, the swing sole at the tick's end.
    """

    icp: Vec2
    zmp_des: Vec2
    zmp: Vec2
    phi: jnp.ndarray
    theta: jnp.ndarray
    landing: Vec2
    reference: Vec2
    region: support.SupportRegion
    touchdown: jnp.ndarray
    swing_start: Vec2
    start_grounded: jnp.ndarray
    swing_end: Vec2


def nominal_stance(params: Params, dtype) -> Stance:
    """Both soles on the floor at (0, +-foot_y); pivot on the side of the initial COM."""
    fy = jnp.asarray(params.robot.foot_y, dtype)
    zero = jnp.zeros_like(fy)
    com_y = Vec2.of(params.initial.com_pos).y
    left = com_y >= Vec2.of(params.oscillator.com_ref).y
    side = jnp.where(left, 1.0, -1.0).astype(dtype)  # +1: the pivot is the left foot
    return Stance(pivot=jnp.where(left, support.LEFT, support.RIGHT).astype(jnp.int32),
                  pivot_xy=Vec2(zero, side * fy), swing_pos=Vec3(zero, -side * fy, zero),
                  swing_vel=Vec3(zero, zero, zero), air_ticks=jnp.array(0, jnp.int32))


def nominal_feet(params: Params, dtype) -> Feet:
    """:func:`nominal_stance` as (left, right) arrays."""
    return nominal_stance(params, dtype).feet()


def floor_contact(old_pos: Vec3, new_pos: Vec3, new_vel: Vec3, was_grounded, may_lift,
                  may_land=True):
    """The floor: a foot at z <= 0 is grounded (z = 0, velocity zero, no sliding).

    A grounded foot leaves the floor only while the ZMP lies in the pivot sole (it carries
    no load then); otherwise it stays where it is. A foot that touches down stays where it
    touched. A foot that reaches the floor before it ``may_land`` (its swing time,
    :func:`lipmjax.core.leg.may_land`) skims it at ``leg.HOVER``, unloaded, vertical velocity zero.
    Returns (pos, vel).
    """
    below = new_pos.z <= 0.0
    stays = was_grounded & (below | ~may_lift)
    lands = (~was_grounded) & below & may_land
    skims = (~was_grounded) & below & ~may_land
    landed = Vec3(new_pos.x, new_pos.y, jnp.zeros_like(new_pos.z))
    skim = Vec3(new_pos.x, new_pos.y, jnp.full_like(new_pos.z, leg.HOVER))
    pos = vec.where(stays, old_pos, vec.where(lands, landed, vec.where(skims, skim, new_pos)))
    vel = vec.where(stays | lands, new_vel * 0.0, new_vel)
    vel = vel.replace(z=jnp.where(skims, 0.0, vel.z))
    return pos, vel


def control_stance(params: Params, method: MethodLike, com_pos: Vec2, com_vel: Vec2,
                   stance: Stance) -> tuple[Stance, Command]:
    """One control tick: from the observed COM state and the stance to the ZMP to realise and
    the stance at the end of the tick."""
    robot, osc = params.robot, params.oscillator
    zeta0 = dynamics.zeta(robot.g, robot.z0)
    sole_half = Vec2.of(robot.sole_half)

    # observe (eqs. 19-20)
    swing_grounded = support.grounded(stance.swing_pos.z)
    cap = dynamics.icp(com_pos, com_vel, zeta0)
    region = support.support_region(stance.pivot_xy, stance.swing_pos.xy, swing_grounded,
                                    sole_half)

    # the oscillator's reference: fixed, or re-centred on the feet (pedi2)
    ref = oscillator.reference(Vec2.of(osc.com_ref), params.reference.recenter, com_pos,
                               0.5 * (stance.pivot_xy.y + stance.swing_pos.y))

    # desired ZMP (eqs. 6-8), saturation onto the support region (eq. 5), pivot switching
    q = Vec2.of(osc.q)
    zmp_des = vec.per_axis(oscillator.desired_zmp, com_pos, com_vel, ref, zeta0, q,
                           Vec2.of(osc.rho), osc.k, osc.r)
    zmp = vec.materialize(support.project(region, zmp_des))  # read by most of the tick
    switch = support.switches_pivot(zmp, stance.swing_pos.xy, swing_grounded, sole_half)
    # after a switch the landed foot supports and the old pivot (grounded, at rest) swings
    pivot = jnp.where(switch, 1 - stance.pivot, stance.pivot)
    pivot_xy = vec.where(switch, stance.swing_pos.xy, stance.pivot_xy)
    old_pivot = Vec3(stance.pivot_xy.x, stance.pivot_xy.y, jnp.zeros_like(stance.swing_pos.z))
    swing_pos = vec.where(switch, old_pivot, stance.swing_pos)
    swing_vel = vec.where(switch, stance.swing_vel * 0.0, stance.swing_vel)
    air_ticks = jnp.where(switch, 0, stance.air_ticks)
    swing_grounded = switch | swing_grounded
    side = jnp.where(swing_pos.y >= pivot_xy.y, 1.0, -1.0)  # +1: swing on the pivot's left

    # potential (eq. 30) with the ZMP held; landing position (eq. 18, or pedi2's rule)
    phi = dynamics.potential(com_pos, com_vel, zmp, zeta0, robot.z0)
    nominal_y = ref.y + side * robot.foot_y
    reg_zmp = vec.per_axis(oscillator.regulator_zmp, com_pos, com_vel, ref, zeta0, q)
    land_xy = landing.landing_position(params.landing.target, cap, reg_zmp, pivot_xy, side,
                                       nominal_y, params.reach)

    # foot references and tracking of the swing foot (the method's own stage); the floor
    new_pos, new_vel, theta = get(method).swing(params, SwingInput(
        zeta0=zeta0, zmp=zmp, com_pos=com_pos, com_vel=com_vel, phi=phi, reference=ref,
        pivot_xy=pivot_xy, swing_pos=swing_pos, swing_vel=swing_vel, landing=land_xy, side=side))
    # what the legs allow (reach, speed, swing time), then the floor
    new_pos, new_vel = leg.bound_swing(swing_pos, new_pos, new_vel, pivot, pivot_xy,
                                       params.reach, params.swing, params.dt)
    may_lift = support.in_sole(zmp, pivot_xy, sole_half)
    new_pos, new_vel = floor_contact(swing_pos, new_pos, new_vel, swing_grounded, may_lift,
                                     leg.may_land(air_ticks, params.swing, params.dt))
    # the new stance, computed once; the swing time, the touchdown and the swing sole's end read
    # it, not the expressions it came from, which XLA CPU would recompute inside each of
    # their loops (the method's whole swing stage: docs/performance.md)
    pivot_xy, new_pos, new_vel = vec.materialize((pivot_xy, new_pos, new_vel))
    air_ticks = jnp.where(new_pos.z > 0.0, air_ticks + 1, 0).astype(jnp.int32)

    new = Stance(pivot=pivot, pivot_xy=pivot_xy, swing_pos=new_pos, swing_vel=new_vel,
                 air_ticks=air_ticks)
    cmd = Command(icp=cap, zmp_des=zmp_des, zmp=zmp, phi=phi, theta=theta, landing=land_xy,
                  reference=ref, region=region, touchdown=(~swing_grounded) & (new_pos.z <= 0.0),
                  swing_start=swing_pos.xy, start_grounded=swing_grounded, swing_end=new_pos.xy)
    return new, cmd


def control(params: Params, method: MethodLike, com_pos: Vec2, com_vel: Vec2,
            feet: Feet) -> tuple[Feet, Command]:
    """:func:`control_stance` on (left, right) feet (the MJX backend's inverse kinematics
    needs them so)."""
    stance, cmd = control_stance(params, method, com_pos, com_vel, Stance.of(feet))
    return stance.feet(), cmd
