"""In-place acceptance of a parameter setting (docs/tuning.md): does the robot still step in
place cleanly, unpushed, with these gains?

A setting passes when, over ``HORIZON`` s of unpushed stepping: it does not fall, it takes at
least ``MIN_STEPS`` steps, the lateral ZMP swings within ``ZMP_AMPLITUDE_TOL`` (relative) of
r about the reference after ``SETTLE`` s, and the swing foot's peak height after ``SETTLE`` s
lies in [``PEAK_LOW``, ``PEAK_HIGH``] times the method's nominal lift h. Pure and traced
(``vmap`` over settings; the maxima are accumulated inside the scan, no trace is kept).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lipmjax.backends.point_mass import init, step
from lipmjax.core.params import Params
from lipmjax.core.stepping import SteppingMethod
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.methods import get

HORIZON = 20.0  # [s] unpushed stepping
SETTLE = 10.0  # [s] measured after this (the cycle settles from the 5 mm initial offset)
MIN_STEPS = 40  # 20 s at the 0.836 s cycle is about 48 steps
ZMP_AMPLITUDE_TOL = 0.02  # the 0.01 s ZMP hold alone puts the amplitude 1.5 % above r
PEAK_LOW, PEAK_HIGH = 0.8, 1.05  # the lift reaches about h (docs/tuning.md)


@pytree_dataclass
class Acceptance(Struct):
    """The in-place checks of one setting.

    Attributes:
      fell: () bool, fell while stepping unpushed.
      steps: () int32, steps taken.
      zmp_amplitude: () [m] largest |y_Z - d_y| after ``SETTLE``.
      peak_height: () [m] highest swing-sole height after ``SETTLE``.
      passed: () bool, every check holds.
    """

    fell: jnp.ndarray
    steps: jnp.ndarray
    zmp_amplitude: jnp.ndarray
    peak_height: jnp.ndarray
    passed: jnp.ndarray


def ticks(dt: float) -> tuple[int, int]:
    """(ticks of the whole ``HORIZON``, ticks before ``SETTLE``) for a control period ``dt``."""
    return int(round(HORIZON / dt)), int(round(SETTLE / dt))


def in_place(params: Params, method: SteppingMethod, n_steps: int, settle: int) -> Acceptance:
    """The in-place acceptance of ``params`` (its push is ignored) for ``method``; ``n_steps``
    and ``settle`` are static tick counts (:func:`ticks`). Pure and un-jitted."""
    params = params.replace(push=params.push.replace(magnitude=params.push.magnitude * 0.0))

    def body(carry, _):
        state, amp, peak = carry
        new, trace = step(params, state, method, record=True)
        late = state.tick >= settle
        cmd = trace.command
        amp = jnp.where(late, jnp.maximum(amp, jnp.abs(cmd.zmp.y - cmd.reference.y)), amp)
        peak = jnp.where(late, jnp.maximum(peak, new.stance.swing_pos.z), peak)
        return (new, amp, peak), None

    state0 = init(params)
    zero = jnp.zeros_like(state0.com_pos.x)
    (state, amp, peak), _ = jax.lax.scan(body, (state0, zero, zero), None, length=n_steps)
    out = state.outcome
    h = get(method).lift_height(params)
    passed = ((~out.fell) & (out.steps >= MIN_STEPS)
              & (jnp.abs(amp / params.oscillator.r - 1.0) < ZMP_AMPLITUDE_TOL)
              & (peak >= PEAK_LOW * h) & (peak <= PEAK_HIGH * h))
    return Acceptance(fell=out.fell, steps=out.steps, zmp_amplitude=amp, peak_height=peak,
                      passed=passed)
