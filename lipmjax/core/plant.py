"""What a rigid robot adds to the point mass: the optional plant terms of ``params.plant``
(:class:`lipmjax.core.params.Plant`; docs/model.md, "Plant terms"), each one pure stage of the
point-mass tick, in its order:

- :func:`observe`: the controller sees an observer's COM state, the COM-ZMP model's own
  prediction pulled toward the true state with time constant ``plant.obs_tau`` (the MJX
  backend's observer, ``lipmjax.backends.mjx.observer.observe_com``);
- :func:`realised_zmp`: the ZMP the plant realises: the commanded one plus the servos' tracking
  of the observer's model (``plant.track_omega``: the body is position-controlled to follow
  the model, so its ZMP moves to reject what the model does not know, a push), lagged by a
  first-order lag (``plant.zmp_tau``), always inside the support region;
- :func:`swing_shift`: the swing leg's reaction (``plant.swing_mass``, lagged by
  ``plant.swing_tau``): the ZMP the servos must add to pay for the swing sole's acceleration,
  which :func:`realised_zmp` adds before the support region's bound and takes off after it;
- :func:`push_lever`: a push applied ``plant.push_height`` above the COM to a body that does not
  rotate acts on the COM as the force scaled by 1 + h / z0;
- :func:`predict`: the observer's prediction of the next tick (eqs. 1-2 driven by the commanded
  ZMP, no push).

Every term is off at 0. Without the section (``params.plant`` None, the default) the backend
skips these stages altogether (a static choice), so the paper's model is unchanged bit for bit.
"""

from __future__ import annotations

import jax.numpy as jnp

from lipmjax.core import dynamics, support, vec
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec2


@pytree_dataclass
class PlantState(Struct):
    """The state of the plant terms between ticks.

    Attributes:
      zmp: Vec2 [m] world, the ZMP realised in the last tick (the lag's state; the initial COM
        before the first tick: standing, the ZMP is under the COM).
      pred_pos: Vec2 [m] world, the observer's prediction of the COM at this tick's start.
      pred_vel: Vec2 [m/s] world, the same for the COM velocity.
      swing_acc: Vec2 [m/s^2] world, the swing leg's acceleration of the last tick (the state
        of the ``swing_tau`` lag; 0 at the start: the feet at rest).
    """

    zmp: Vec2
    pred_pos: Vec2
    pred_vel: Vec2
    swing_acc: Vec2


def init(com_pos: Vec2, com_vel: Vec2) -> PlantState:
    """Standing still at the start: the ZMP under the COM, the observer on the true state, the
    feet at rest."""
    return PlantState(zmp=com_pos, pred_pos=com_pos, pred_vel=com_vel,
                      swing_acc=com_vel * 0.0)


def lag_gain(tau, dt):
    """The exact discrete gain of a first-order lag x' = (u - x) / tau over one tick with u
    held: 1 - exp(-dt / tau). ``tau`` = 0 gives 1 (no lag); the time constant is made safe
    before the division, so neither the value nor a gradient is NaN there."""
    on = tau > 0.0
    safe = jnp.where(on, tau, 1.0)
    return jnp.where(on, 1.0 - jnp.exp(-dt / safe), 1.0)


def observe(terms, dt, state: PlantState, com_pos: Vec2, com_vel: Vec2):
    """The COM state the controller sees: the observer's prediction pulled toward the true
    state with time constant ``obs_tau``, pred + (1 - exp(-dt / tau)) (true - pred);
    ``obs_tau`` = 0: the true state itself. Returns (com_pos, com_vel) observed."""
    k = lag_gain(terms.obs_tau, dt)
    on = terms.obs_tau > 0.0
    obs_pos = state.pred_pos + (com_pos - state.pred_pos) * k
    obs_vel = state.pred_vel + (com_vel - state.pred_vel) * k
    return vec.where(on, obs_pos, com_pos), vec.where(on, obs_vel, com_vel)


def tracking_gains(omega, zeta0):
    """(c_p, c_d) of the servos' ZMP correction c_p e + c_d de/dt for a COM error e that decays
    with a double pole at -omega: with the ZMP moved so, eqs. (1)-(2) give
    e'' = -zeta^2 (c_p - 1) e - zeta^2 c_d e', hence c_p = 1 + omega^2 / zeta^2 and
    c_d = 2 omega / zeta^2."""
    return 1.0 + omega**2 / zeta0**2, 2.0 * omega / zeta0**2


def swing_shift(terms, dt, last_acc: Vec2, vel_old: Vec2, vel_new: Vec2, zeta0):
    """The swing leg's reaction on the ZMP (``swing_mass`` = mu, ``swing_tau``).

    The sole's commanded acceleration over the tick, (vel_new - vel_old) / dt (horizontal;
    the landing foot's stop and the lift of the other are in it: a grounded sole is at rest),
    reaches the leg through a first-order lag, a_k = a_(k-1) + (1 - exp(-dt / tau))
    (commanded - a_(k-1)), which keeps its integral. With a mass fraction mu moving with the
    sole near the floor and the rest at z0, the moment balance about the ZMP p gives
    p = x - xdd / zeta^2 + mu a / zeta^2 (docs/model.md, "Plant terms"): the servos, which keep
    the whole body's COM on its model, must realise mu a / zeta^2 more than the COM-ZMP model
    asks; the part the support region cannot give is felt by the COM.

    Returns (a, shift): the leg's acceleration (the lag's next state) and mu a / zeta^2 [m],
    both Vec2 (0 with ``swing_mass`` = 0).
    """
    k = lag_gain(terms.swing_tau, dt)
    acc = last_acc + ((vel_new - vel_old) * (1.0 / dt) - last_acc) * k
    return acc, acc * (terms.swing_mass / zeta0**2)


def realised_zmp(terms, dt, last: Vec2, zmp_cmd: Vec2, region: support.SupportRegion,
                 err_pos: Vec2, err_vel: Vec2, zeta0, shift: Vec2 | None = None) -> Vec2:
    """The ZMP that drives the COM this tick (the COM-ZMP model's, eqs. 1-2).

    1. Tracking (``track_omega`` > 0): wanted = zmp_cmd + c_p e + c_d e' (:func:`tracking_gains`),
       e = err_pos, e' = err_vel the true COM state minus the observed one (the model the
       servos follow).
    2. Lag (``zmp_tau`` > 0): z_k = z_(k-1) + (1 - exp(-dt / tau)) (wanted_k - z_(k-1)), the
       continuous first-order lag sampled at the tick's end with its input held: a step of the
       command is realised as 1 - exp(-(k + 1) dt / tau) after k ticks.
    3. The swing leg (``shift`` of :func:`swing_shift`, ``swing_mass`` > 0): the ground's ZMP
       is the lagged one plus ``shift``, the nearest point of the support region of the tick
       (eq. 5: the ground can only push inside it), and the COM's is that less ``shift``:
       the lagged ZMP itself wherever the region can pay for the leg.

    With every term at 0: the commanded ZMP itself (the paper's model). ``last`` is the last
    tick's result (the lag's state).
    """
    c_p, c_d = tracking_gains(terms.track_omega, zeta0)
    track = terms.track_omega > 0.0
    wanted = vec.where(track, zmp_cmd + err_pos * c_p + err_vel * c_d, zmp_cmd)
    k = lag_gain(terms.zmp_tau, dt)
    lagged = last + (wanted - last) * k
    on = track | (terms.zmp_tau > 0.0)
    if shift is None:
        return vec.where(on, support.project(region, lagged), zmp_cmd)
    on = on | (terms.swing_mass > 0.0)
    return vec.where(on, support.project(region, lagged + shift) - shift, zmp_cmd)


def push_lever(terms, force: Vec2, z0) -> Vec2:
    """The push's effect on the COM when it acts ``push_height`` = h above the COM of a body
    that does not rotate: the moment h F about the COM is carried by the ground reaction, so
    the COM accelerates as m xdd = m zeta^2 (x - x_Z) + F (1 + h / z0) (docs/model.md, "Plant
    terms"). h = 0: the force itself."""
    return vec.where(terms.push_height != 0.0, force * (1.0 + terms.push_height / z0), force)


def predict(obs_pos: Vec2, obs_vel: Vec2, zmp_cmd: Vec2, zmp: Vec2, swing_acc: Vec2, mass,
            zeta0, dt) -> PlantState:
    """The plant state of the next tick: the realised ``zmp``, the swing leg's acceleration,
    and the observer's prediction, eqs. (1)-(2) from the observed state with the commanded ZMP
    held and no push (the controller knows neither the push nor the servos' correction)."""
    pos, vel = dynamics.lipm_step(obs_pos, obs_vel, zmp_cmd, zmp_cmd * 0.0, mass, zeta0, dt)
    return PlantState(zmp=zmp, pred_pos=pos, pred_vel=vel, swing_acc=swing_acc)
