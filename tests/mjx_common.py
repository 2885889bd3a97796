"""Shared set-up of the MJX rigid-body tests (tests/test_mjx.py: the previous method, the model,
the IK and the initial pose; tests/test_mjx_proposed.py: the proposed method, pushes, falls and
diverging physics).

An MJX rollout takes about a minute to compile on a CPU, far longer than it runs, so every test
reads one batched rollout of both methods (:func:`lipmjax.backends.mjx.rollout_methods`: one program,
compiled once, its physics shared by the methods): the rows of :data:`ROWS` are the unpushed
stepping in place, a small and a large push, and standing still. Results are kept per batch
(:func:`run`), and both test files run on one pytest worker (tests/conftest.py, ``JOIN``), so
they share one compilation and one run; notebook 03 calls the same function with the same
batch size and horizon, after them on that worker, and the persistent compilation cache
(tests/conftest.py) serves it.

Batches here are 2 x 4 scenarios: vmapped MJX on JAX 0.10.2 CPU can deadlock at large batch
(docs/mjx.md), which the XLA flag set in tests/conftest.py avoids; every test has a timeout.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lipmjax.core import support
from lipmjax.core.outcome import Criterion
from lipmjax.core.params import Params, as_arrays, stack
from lipmjax.core.vec import Vec2
from lipmjax.runtime import export_cache

mb = pytest.importorskip("lipmjax.backends.mjx")

N_TICKS = 350  # 3.5 s at dt = 0.01 s (notebook 03's quick horizon: one compilation for both)

# Rows of the batch: (name, Params). Pushes: lateral, toward the swing foot, 0.1 s at 0.5 s.
ONSET, DURATION = 0.5, 0.1  # [s]
SMALL, LARGE = 10.0, 80.0  # [N] recovered / a fall with an MJX criterion
_P = Params()
ROWS = (
    ("unpushed", _P),
    ("small push", _P.replace(push=_P.push.replace(magnitude=SMALL, duration=DURATION,
                                                   onset=ONSET, toward_swing=True))),
    ("large push", _P.replace(push=_P.push.replace(magnitude=LARGE, duration=DURATION,
                                                   onset=ONSET, toward_swing=True))),
    # the oscillator as the regulator on both axes: the robot stands still, no stepping
    ("standing", _P.replace(oscillator=_P.oscillator.replace(rho=np.zeros(2)))),
)
UNPUSHED, SMALL_PUSH, LARGE_PUSH, STANDING = range(len(ROWS))

# --- tolerances (each with where its error comes from) ---
# [m] IK round trip through MuJoCo C kinematics: float32 trigonometry on lengths ~0.3 m.
IK_TOL = 2e-5
# [m] COM height after init vs z0: eight fixed-point corrections (lipmjax.backends.mjx.rollout._INIT_ITERS),
# each shrinking the error about 5x in z from an initial guess 2 cm off.
INIT_COM_TOL = 1e-4
# [m] Measured ZMP outside the hull of the soles that carry load: the corner spheres
# (radius 5 mm) roll by r sin(foot tilt) (< 0.3 mm at the foot tilts seen), and the sole
# positions are sampled at the tick start while the ZMP is averaged over the tick.
ZMP_PHYS_TOL = 1e-3
# [m] Measured ZMP outside the controller's support region (its grounded reference soles):
# as above, plus the real soles' drift from the references (< 1 mm over 2 s).
ZMP_REGION_TOL = 2e-3
# [-] Fraction of ticks on which the measured ZMP must lie in the controller's support region
# (within ZMP_REGION_TOL). The rest: the previous method lifts the new swing foot in the tick
# the *desired* ZMP enters the pivot sole, while the real ZMP is still on its way and the
# lifting foot still carries load for a tick or two (docs/mjx.md, "Known gaps").
ZMP_REGION_FRACTION = 0.97
# [m] Swing clearance: from the second step on, the lowest sole corner of the swing foot must
# rise at least this high (references rise to about h = 0.025 m; the servo lag takes off
# 1-3 mm; the first step of the previous method is lower by eq. (16)'s |p_Z| / r).
MIN_CLEARANCE = 0.015
# [m] Every step's real peak sole height is within this of the reference's (servo lag).
CLEARANCE_LAG = 4e-3
# [rad] Torso tilt while stepping in place (observed < 0.01 rad).
MAX_TILT = np.deg2rad(2.0)
# [m] Open-loop replay of MJX's servo inputs in MuJoCo C, standing: float32 vs float64 physics
# (docs/mjx.md: about 1 mm over 2 s for a standing probe robot; here 0.5 um).
REPLAY_TOL = 1e-3
# [m] Same controller closed-loop on MJX and on MuJoCo C, stepping: float32 vs float64; the
# feedback keeps the difference from growing (observed < 0.3 mm over 2 s).
CLOSED_LOOP_TOL = 2e-3
# [ticks] Touchdown times of the two closed loops (observed to differ by at most 1 tick).
TOUCHDOWN_TICKS = 2

MPARAMS = as_arrays(mb.MjxParams())
METHODS = ("previous", "proposed")  # the methods of the one program (its leading axis)
# jitted with its trace kept (lipmjax.runtime.export_cache): notebook 03 loads it instead of tracing
rollout_methods = export_cache.jit(mb.rollout_methods, static_argnums=(1, 2, 3))
_RESULTS: dict = {}  # (id of mparams, id of rows) -> (mparams, rows, both methods' result)


def batch(rows=ROWS) -> Params:
    """The rows' Params stacked into one batch (float32, as the sweeps run)."""
    return stack([p for _, p in rows])


def run(method, mparams=MPARAMS, rows=ROWS):
    """(Outcome, MjxTrace) of every row with ``method``, as host arrays. Both methods run in
    one call, kept for the next ``run`` of the same ``mparams`` and ``rows`` objects."""
    key = (id(mparams), id(rows))
    if key not in _RESULTS:
        both = rollout_methods(batch(rows), METHODS, N_TICKS, True, mparams)
        _RESULTS[key] = (mparams, rows, jax.tree_util.tree_map(np.asarray, both))
    k = METHODS.index(getattr(method, "name", method))
    return jax.tree_util.tree_map(lambda x: x[k], _RESULTS[key][2])


def row(result, i):
    """Row ``i`` of a batched (Outcome, MjxTrace)."""
    return jax.tree_util.tree_map(lambda x: x[i], result)


def all_finite(tree) -> bool:
    floats = [x for x in jax.tree_util.tree_leaves(tree) if jnp.issubdtype(x.dtype, jnp.floating)]
    return all(bool(jnp.all(jnp.isfinite(x))) for x in floats)


# ---------------------------------------------------------------- tests of either method
# Each test file imports these with its own module-scoped ``method`` and ``result`` fixtures.


@pytest.mark.timeout(600)  # the first test of a file also pays for the batch's compilation
def test_stands_and_steps_in_place(result):
    """No push: no fall, the robot steps (as often as the point-mass model, about 8 in 3.5 s),
    the torso stays upright."""
    o, tr = row(result, UNPUSHED)
    assert not o.fell and o.criterion == Criterion.NONE
    assert o.steps >= 6
    assert np.all(tr.tilt < MAX_TILT)
    assert np.all(np.isfinite(tr.qpos)) and np.all(np.isfinite(tr.zmp_meas.array()))


@pytest.mark.timeout(600)  # the first test of a file also pays for the batch's compilation
def test_measured_zmp_in_support_polygon(result):
    """The measured ZMP (centre of pressure of the sole contact forces) lies in the hull of
    the loaded real soles, and in the controller's support region."""
    _, tr = row(result, UNPUSHED)
    loaded = tr.foot_force > 1.0  # [N]
    touching = loaded.any(-1)
    half = jnp.asarray(Params().robot.sole_half, jnp.float32)

    def phys_region(sole_pos, ld):
        a = jnp.where(ld[0], sole_pos[0, :2], sole_pos[1, :2])
        b = jnp.where(ld[1], sole_pos[1, :2], a)
        return support.SupportRegion(c_a=Vec2.of(a), c_b=Vec2.of(b), sole_half=Vec2.of(half))

    phys = jax.vmap(mb.support_margin)(jax.vmap(phys_region)(tr.sole_pos, loaded), tr.zmp_meas)
    ctrl = jax.vmap(mb.support_margin)(tr.base.command.region, tr.zmp_meas)
    assert touching.all()
    assert np.min(np.asarray(phys)) > -ZMP_PHYS_TOL
    assert np.mean(np.asarray(ctrl) > -ZMP_REGION_TOL) >= ZMP_REGION_FRACTION


@pytest.mark.timeout(600)  # the first test of a file also pays for the batch's compilation
def test_swing_foot_clears_floor(result):
    """The real swing sole (lowest corner) follows the reference's lift: every step within
    CLEARANCE_LAG of the reference's peak, and above MIN_CLEARANCE from the second step on."""
    _, tr = row(result, UNPUSHED)
    td = np.flatnonzero(tr.base.command.touchdown)
    assert len(td) >= 6
    starts = np.concatenate([[0], td[:-1] + 1])
    for i, (a, b) in enumerate(zip(starts, td)):  # each swing ends with a touchdown
        swing = 1 - tr.base.pivot[b]
        real, ref = tr.sole_low[a:b + 1, swing].max(), tr.base.foot_pos[a:b + 1, swing, 2].max()
        assert real > ref - CLEARANCE_LAG, (a, b, real, ref)
        assert i == 0 or real > MIN_CLEARANCE, (a, b, real)


@pytest.mark.timeout(600)  # the first test of a file also pays for the batch's compilation
def test_closed_loop_matches_mujoco_c(result, method):
    """The same controller closed-loop on MuJoCo C physics (float64, a host loop): the batched
    MJX row has the same labels, the same steps at the same ticks, COM within CLOSED_LOOP_TOL.
    Both start from the MJX row's first physics state (:func:`lipmjax.backends.mjx.init`'s)."""
    o, tr = row(result, UNPUSHED)
    _, oc, trc = mb.rollout_c(as_arrays(ROWS[UNPUSHED][1]), method, N_TICKS, MPARAMS,
                              start=(tr.qpos[0], tr.qvel[0]))
    np.testing.assert_array_equal(trc.qpos[0], tr.qpos[0])
    assert bool(oc.fell) == bool(o.fell) and int(oc.criterion) == int(o.criterion)
    assert int(oc.steps) == int(o.steps)
    td, tdc = np.flatnonzero(tr.base.command.touchdown), np.flatnonzero(trc.base.command.touchdown)
    assert len(td) == len(tdc) and np.abs(td - tdc).max() <= TOUCHDOWN_TICKS
    assert np.abs((tr.base.com_pos - trc.base.com_pos).array()).max() < CLOSED_LOOP_TOL
