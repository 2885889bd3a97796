"""The smooth fall margin: a differentiable surrogate of the fall label of one rollout
(docs/tune.md, "The margin").

The point-mass fall criterion that fires in practice is ``com_reach`` (docs/falls.md): the COM
farther than ``robot.com_reach`` from every grounded sole centre. Its distance per tick is

    d_k = com_reach - min_{grounded soles s} |c_k - s_k|        [m]

(the pivot is always grounded; the swing sole counts while it is on the floor). The margin is

    survived:  m = softmin_tau(d_1 .. d_N) = -tau log sum_k exp(-d_k / tau)
    fell:      m = -FALL_RATE (T - t*)

where t* is the fall time interpolated linearly inside the tick where d crosses 0
(t* = t_k + dt d_{k-1} / (d_{k-1} - d_k)), T the horizon. Both branches are differentiable in
the gains; the branch is chosen by the hard label, so the sign of m is the label's wherever the
soft minimum's downward bias (at most tau log N) does not pull a survivor's small positive
minimum below 0 (measured: docs/tune.md). Only the outcome is smoothed: the controller's own
switches (pivot changes, touchdowns, ZMP saturation, the grounded gate of the swing sole) stay
as they are, so the gradient is the exact derivative of a piecewise smooth rollout.

Why a fall-time branch: after a fall the state is frozen (failure is data), so the distance of a
fallen scenario is only the overshoot of its last tick, a few mm whatever the gains; its
derivative says nothing. The interpolated fall time moves smoothly with the gains, and a later
fall is a push that the robot almost absorbed.

Pure and un-jitted (callers jit); the tick body is wrapped in ``jax.checkpoint`` so that reverse
mode stores only the carried state per tick, not each tick's intermediates.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lipmjax.backends.point_mass import init, step
from lipmjax.core import support
from lipmjax.core.params import Params
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.methods import get

# [m] temperature of the soft minimum over ticks. Survivors' minima that matter (near the
# boundary) are a few mm to cm; the soft minimum sits at most tau ln N below the true one
# (6 mm for 400 ticks at the bound, reached only if every tick sat at the minimum; only ticks
# within a few tau of the minimum count, and the minimum is a sharp dip during the push).
TAU = 1e-3
# [m/s] slope of the fallen branch: a fall 1 s before the end of the horizon is -0.1 m, the
# scale of a survivor's margin (the stepping COM stays about 0.13 m inside its reach)
FALL_RATE = 0.1
# [m] the scale of the smooth no-fall fraction sigmoid(m / SCORE_SCALE): of the order of the
# margins themselves (survivors about +0.1 m, falls -0.05 .. -0.2 m: docs/tune.md); a scale of a
# few mm saturates every scenario and leaves gradients of 1e-6 (measured)
SCORE_SCALE = 0.05


@pytree_dataclass
class Margin(Struct):
    """The smooth margin of one rollout and the hard label it stands for.

    Attributes:
      margin: () [m] the smooth margin m (positive: stood).
      fell: () bool, the hard fall label of the same rollout.
      soft_min: () [m] the soft minimum of d over the ticks (before any fall; frozen after).
      fall_time: () [s] interpolated fall time t* (the horizon if no fall).
    """

    margin: jnp.ndarray
    fell: jnp.ndarray
    soft_min: jnp.ndarray
    fall_time: jnp.ndarray


def reach_distance(com_pos, stance, com_reach):
    """d_k [m]: how far the COM is inside ``com_reach`` of its nearest grounded sole centre
    (negative once the ``com_reach`` criterion fires; docs/falls.md)."""
    pivot_sq = (stance.pivot_xy - com_pos).norm_sq()
    swing_sq = (stance.swing_pos.xy - com_pos).norm_sq()
    nearest_sq = jnp.where(support.grounded(stance.swing_pos.z),
                           jnp.minimum(pivot_sq, swing_sq), pivot_sq)
    return com_reach - jnp.sqrt(nearest_sq + 1e-12)


def soft_min_update(acc, d, tau):
    """One tick of the soft minimum -tau log sum exp(-d / tau), carried as its value."""
    return -tau * jnp.logaddexp(-acc / tau, -d / tau)


def rollout_margin(params: Params, method, n_steps: int, tau: float = TAU,
                   fall_rate: float = FALL_RATE, checkpoint: bool = True) -> Margin:
    """Run ``n_steps`` ticks (:func:`lipmjax.backends.point_mass.step`, the hard rollout itself) and return
    the :class:`Margin`. ``method``, ``n_steps``, ``tau``, ``fall_rate``, ``checkpoint`` are
    static."""
    method = get(method)
    dt, reach = params.dt, params.robot.com_reach

    def body(carry, _):
        state, acc, d_prev, t_fall = carry
        new, _ = step(params, state, method)
        d = reach_distance(new.com_pos, new.stance, reach)
        falls_now = new.outcome.fell & ~state.outcome.fell
        # the crossing of d = 0 inside the tick (com_reach); another criterion: the tick's end
        crossed = (d < 0.0) & (d_prev >= 0.0)
        frac = jnp.where(crossed, d_prev / jnp.where(crossed, d_prev - d, 1.0), 1.0)
        t_star = (state.tick.astype(d.dtype) + frac) * dt
        t_fall = jnp.where(falls_now, t_star, t_fall)
        acc = jnp.where(state.outcome.fell, acc, soft_min_update(acc, d, tau))
        return (new, acc, d, t_fall), None

    if checkpoint:
        body = jax.checkpoint(body)
    state0 = init(params)
    d0 = reach_distance(state0.com_pos, state0.stance, reach)
    horizon = n_steps * dt
    t0 = jnp.zeros_like(d0) + horizon
    (state, acc, _, t_fall), _ = jax.lax.scan(body, (state0, d0, d0, t0), None, length=n_steps)
    fell = state.outcome.fell
    margin = jnp.where(fell, -fall_rate * (horizon - t_fall), acc)
    return Margin(margin=margin, fell=fell, soft_min=acc, fall_time=t_fall)


def soft_no_fall(margin, scale: float = SCORE_SCALE):
    """The smooth no-fall fraction of one scenario: sigmoid(m / scale), in (0, 1)."""
    return jax.nn.sigmoid(margin / scale)
