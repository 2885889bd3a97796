"""The point-mass backend: ``init`` / ``step`` / ``rollout`` of the biped on the LIPM.

The paper's own simulation model: all mass at the COM, the real ZMP equal to the saturated
desired ZMP, held over each control period, the feet where the controller puts them. A tick
is the controller (:func:`lipmjax.controller.control`: observe -> desired ZMP -> saturate
-> potential/phase -> foot references -> foot tracking) followed by the push, the exact
integration of eqs. (1)-(2) and the outcome stage.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lipmjax import dynamics, push, support
from lipmjax import outcome as outcome_lib
from lipmjax.controller import Command, Feet, Method, control, nominal_feet
from lipmjax.outcome import Outcome
from lipmjax.params import Params
from lipmjax.struct import pytree_dataclass

__all__ = ["Command", "Feet", "Method", "State", "Trace", "init", "rollout", "step"]


@pytree_dataclass
class State:
    """Point-mass biped state between control ticks.

    Attributes:
      com_pos: (2,) [m] world, COM (x, y).
      com_vel: (2,) [m/s] world, COM velocity.
      zmp: (2,) [m] world, the ZMP applied during the last tick.
      feet: the :class:`~lipmjax.controller.Feet` (sole positions, velocities, pivot).
      push_dir: (2,) [-] world, unit direction of the push (fixed at its onset).
      tick: () int32, number of ticks done; time is tick * dt (no float accumulation).
      outcome: the :class:`~lipmjax.outcome.Outcome` accumulated so far.
    """

    com_pos: jnp.ndarray
    com_vel: jnp.ndarray
    zmp: jnp.ndarray
    feet: Feet
    push_dir: jnp.ndarray
    tick: jnp.ndarray
    outcome: Outcome


@pytree_dataclass
class Trace:
    """Per-tick record of a rollout (``record=True``); the leading axis is time.

    Attributes:
      t: () [s] time at the start of the tick.
      com_pos, com_vel: (2,) [m], [m/s] world, at the start of the tick.
      foot_pos: (2, 3) [m] world, feet at the start of the tick.
      command: the controller's :class:`~lipmjax.controller.Command` of the tick (ICP,
        desired and applied ZMP, Phi, theta_L, support region, touchdown).
      pivot: () int32, pivot foot during the tick.
      force: (2,) [N] world, push force during the tick.
      fell: () bool, fallen by the end of the tick.
    """

    t: jnp.ndarray
    com_pos: jnp.ndarray
    com_vel: jnp.ndarray
    foot_pos: jnp.ndarray
    command: Command
    pivot: jnp.ndarray
    force: jnp.ndarray
    fell: jnp.ndarray


def init(params: Params) -> State:
    """Feet grounded at their nominal positions, COM at ``params.initial``."""
    com_pos = jnp.asarray(params.initial.com_pos)
    dtype = com_pos.dtype
    return State(
        com_pos=com_pos,
        com_vel=jnp.asarray(params.initial.com_vel, dtype),
        zmp=com_pos,
        feet=nominal_feet(params, dtype),
        push_dir=push.fixed_direction(params.push).astype(dtype),
        tick=jnp.array(0, jnp.int32),
        outcome=outcome_lib.init_outcome(dtype),
    )


def step(params: Params, state: State, method: Method) -> tuple[State, Trace]:
    """One control tick: controller -> push -> exact LIPM step -> outcome."""
    robot, dt = params.robot, params.dt
    zeta0 = dynamics.zeta(robot.g, robot.z0)
    tick = state.tick.astype(jnp.result_type(dt))
    t0 = state.tick * dt

    feet, cmd = control(params, method, state.com_pos, state.com_vel, state.feet)

    # push, then the exact integration of eqs. (1)-(2) with the ZMP and force held
    left_pivot = feet.pivot == support.LEFT
    old = state.feet.foot_pos
    push_dir = push.direction_at(params.push, state.push_dir,
                                 jnp.where(left_pivot, old[0], old[1]),
                                 jnp.where(left_pivot, old[1], old[0]), tick, dt)
    f = push.force(params.push, push_dir, tick, dt)
    com_pos, com_vel = dynamics.lipm_step(state.com_pos, state.com_vel, cmd.zmp, f, robot.mass,
                                          zeta0, dt)

    # outcome
    t1 = (state.tick + 1) * dt
    grounded = support.grounded(feet.foot_pos)
    both = grounded[0] & grounded[1]
    sat = cmd.zmp_des - cmd.zmp
    out = outcome_lib.update(
        state.outcome,
        t_next=t1,
        code=outcome_lib.fall_check(com_pos, feet.foot_pos, robot),
        touchdown=cmd.touchdown,
        saturated=sat[0] ** 2 + sat[1] ** 2 > outcome_lib.SATURATION_EPS**2,
        icp_out=support.distance(cmd.region, cmd.icp),
        width=jnp.where(both, jnp.abs(feet.foot_pos[0, 1] - feet.foot_pos[1, 1]), 0.0),
        impulse=f * dt,
        dt=dt,
    )
    new = State(com_pos=com_pos, com_vel=com_vel, zmp=cmd.zmp, feet=feet, push_dir=push_dir,
                tick=state.tick + 1, outcome=out)
    # after a fall the state is frozen (failure is data; no NaN from a diverging COM)
    new = jax.tree_util.tree_map(lambda old, nw: jnp.where(state.outcome.fell, old, nw), state, new)
    new = new.replace(tick=state.tick + 1)
    trace = Trace(t=t0, com_pos=state.com_pos, com_vel=state.com_vel,
                  foot_pos=state.feet.foot_pos, command=cmd, pivot=feet.pivot, force=f,
                  fell=new.outcome.fell)
    return new, trace


def rollout(params: Params, method: Method, n_steps: int, record: bool = False,
            unroll: int = 1):
    """Run ``n_steps`` control ticks from :func:`init` with one ``lax.scan``.

    ``method``, ``n_steps``, ``record`` and ``unroll`` (ticks per loop iteration, a speed knob
    of ``lax.scan``: BENCHMARKS.md) are static. Returns (final State, Outcome with ``regained``
    set, Trace or None). Pure and un-jitted: callers jit (STYLE.md rule 4).
    """

    def body(state, _):
        new, trace = step(params, state, method)
        return new, (trace if record else None)

    state, trace = jax.lax.scan(body, init(params), None, length=n_steps, unroll=unroll)
    zeta0 = dynamics.zeta(params.robot.g, params.robot.z0)
    out = outcome_lib.finalize(state.outcome, state.com_pos, state.com_vel,
                               state.tick * params.dt, params, zeta0)
    return state.replace(outcome=out), out, trace
