"""What a stepping method is: the protocol of the foot-reference stage that distinguishes one
method from another (controller steps 7-8 of docs/model.md).

Everything else of a control tick (observe, desired ZMP, saturation, pivot switching, potential,
landing position, the floor) is shared by every method. A method is a :class:`SteppingMethod`:
its name, its swing stage (foot references and tracking for one tick, from a
:class:`SwingInput`), its nominal lift height (for the in-place acceptance) and the dotted name
of its parameter section in :class:`lipmjax.params.Params`. The registry is
:mod:`lipmjax.methods`; CONTRIBUTING.md ("How to add a stepping method") walks through a new one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax.numpy as jnp

from lipmjax.struct import pytree_dataclass
from lipmjax.vec import Vec2, Vec3


@pytree_dataclass
class SwingInput:
    """What the swing stage of a method sees in one tick (after pivot switching).

    Attributes:
      zeta0: () [1/s] eq. (3).
      zmp: Vec2 [m] world, the saturated desired ZMP of eq. (5), held over the tick.
      com_pos, com_vel: Vec2 [m], [m/s] world, the COM state the controller observes.
      phi: () [-] the LIPM potential of eq. (30) with ``zmp`` held.
      reference: Vec2 [m] world, the oscillator's referential COM (d_x, d_y) this tick.
      pivot_xy: Vec2 [m] world, the pivot sole's centre.
      swing_pos, swing_vel: Vec3 [m], [m/s] world, the swing sole (z: height above the floor).
      landing: Vec2 [m] world, the destination of the swing foot (eq. 18 or pedi2's rule).
      side: () [-] +1 if the swing foot is on the pivot's left (+y), -1 on its right.
    """

    zeta0: jnp.ndarray
    zmp: Vec2
    com_pos: Vec2
    com_vel: Vec2
    phi: jnp.ndarray
    reference: Vec2
    pivot_xy: Vec2
    swing_pos: Vec3
    swing_vel: Vec3
    landing: Vec2
    side: jnp.ndarray


@dataclasses.dataclass(frozen=True)
class SteppingMethod:
    """One stepping method (static: hashable, it selects code, not values).

    Attributes:
      name: the name configs, the CLI and result tables use (lower case).
      summary: one line for ``--help`` and docs.
      swing: ``swing(params, s: SwingInput) -> (pos: Vec3, vel: Vec3, phase)``: the swing sole's
        position and velocity at the end of the tick before the floor (the controller applies
        the floor), and the method's phase variable for traces (theta_L of eq. 15 for the
        previous method; 0 where a method has none).
      lift_height: ``lift_height(params) -> h`` [m], the nominal lift (in-place acceptance).
      params_section: the dotted :class:`~lipmjax.params.Params` section holding its gains
        (e.g. "previous"), or None.
    """

    name: str
    summary: str
    swing: Callable[[Any, SwingInput], tuple[Vec3, Vec3, Any]]
    lift_height: Callable[[Any], Any]
    params_section: str | None = None

    def __repr__(self) -> str:
        return f"SteppingMethod({self.name!r})"


def switch(methods, index) -> SteppingMethod:
    """One stepping method that runs ``methods[index]``, with ``index`` a traced integer: several
    methods in one compiled program (a rigid-body rollout compiles for about a minute on a CPU,
    :func:`lipmjax.mjx.rollout_methods`). ``methods``: registered names or SteppingMethods.

    Under ``vmap`` with a batched ``index`` every method's swing stage runs on every row and the
    row's own result is selected (``lax.switch`` becomes a select), so each row gets its own
    method's tick (equal to that method's own rollout up to float rounding of the different
    program: tests/test_methods.py); the stages are cheap next to the physics. The phase variable is cast
    to a common dtype. Not registered (it is built inside a traced function, around a tracer).
    """
    import jax

    from lipmjax.methods import get  # (lipmjax.methods imports this module)

    chosen = tuple(get(m) for m in methods)

    def swing(params, s: SwingInput):
        branches = [lambda p, s, m=m: _common_phase(m.swing(p, s), s.phi) for m in chosen]
        return jax.lax.switch(index, branches, params, s)

    def lift_height(params):
        return jax.lax.switch(index, [lambda p, m=m: jnp.asarray(m.lift_height(p))
                                      for m in chosen], params)

    return SteppingMethod(name="switch_" + "_".join(m.name for m in chosen),
                          summary="one of " + ", ".join(m.name for m in chosen) + " by a traced index",
                          swing=swing, lift_height=lift_height)


def over_methods(run, params, methods):
    """One program of several methods on one batch: ``run(rows, index)`` on ``len(methods)``
    copies of the batch ``params`` stacked along the row axis (one vmap level: a nested vmap
    of the MJX physics traced 1.6 times as long), ``index`` the method index of each row (an
    int array, for :func:`switch`). The outputs get leading axes (method, row). The batch
    half of ``rollout_methods`` in both backends."""
    import jax

    k = len(methods)
    n = jax.tree_util.tree_leaves(params)[0].shape[0]
    rows = jax.tree_util.tree_map(lambda x: jnp.concatenate([x] * k), params)
    out = run(rows, jnp.repeat(jnp.arange(k), n))
    return jax.tree_util.tree_map(lambda x: x.reshape(k, n, *x.shape[1:]), out)


def _common_phase(out, like):
    pos, vel, phase = out
    return pos, vel, jnp.asarray(phase, like.dtype) * jnp.ones_like(like)
