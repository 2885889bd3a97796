"""The rigid-body MJX backend with the proposed method: stepping in place, the measured ZMP,
the swing clearance and MuJoCo C closed-loop (the tests of tests/mjx_common.py), then pushes
and falls in the batch, the independence of the batch's rows, and diverging physics. The batch
(both methods, one compilation) is shared with tests/test_mjx.py, on the same pytest worker."""

from __future__ import annotations

import numpy as np
import pytest
from mjx_common import (  # noqa: F401  (the test_* names are collected here, for this method)
    DURATION,
    LARGE,
    LARGE_PUSH,
    MPARAMS,
    N_TICKS,
    ONSET,
    ROWS,
    SMALL_PUSH,
    all_finite,
    row,
    run,
    test_closed_loop_matches_mujoco_c,
    test_measured_zmp_in_support_polygon,
    test_stands_and_steps_in_place,
    test_swing_foot_clears_floor,
)

from lipmjax.core.controller import Method
from lipmjax.core.outcome import Criterion

pytestmark = pytest.mark.mjx


@pytest.fixture(scope="module")
def method():
    return Method.PROPOSED


@pytest.fixture(scope="module")
def result(method):
    """The batch of tests/mjx_common.py (ROWS) with this file's method: (Outcome, MjxTrace)."""
    return run(method)


@pytest.mark.timeout(300)
def test_pushes_and_falls(result):
    """The small push is recovered, the large one is a fall with an MJX criterion, after which
    the state is frozen and nothing is NaN; the delivered impulse is the push's."""
    o, tr = result
    assert not o.fell[SMALL_PUSH] and o.fell[LARGE_PUSH]
    assert int(o.criterion[LARGE_PUSH]) in (Criterion.TORSO_LOW, Criterion.TILT,
                                            Criterion.BODY_CONTACT)
    mags = np.array([float(p.push.magnitude) for _, p in ROWS])
    np.testing.assert_allclose(o.impulse.y ** 2, (mags * DURATION) ** 2, rtol=1e-5)
    fall_tick = int(round(float(o.fall_time[LARGE_PUSH]) / 0.01))
    assert ONSET / 0.01 < fall_tick < N_TICKS
    frozen = tr.qpos[LARGE_PUSH, fall_tick + 1:]
    np.testing.assert_array_equal(frozen, np.broadcast_to(frozen[0], frozen.shape))
    assert all_finite(result)


@pytest.mark.timeout(300)
def test_rows_of_the_batch_are_independent(result):
    """The batch in reverse order gives the same rows, bit for bit: no scenario sees another
    (one compilation: the batch size is the same). Row by row the batch is checked against
    MuJoCo C by test_closed_loop_matches_mujoco_c."""
    rev = run(Method.PROPOSED, rows=ROWS[::-1])
    for i in range(len(ROWS)):
        a, b = row(result, i), row(rev, len(ROWS) - 1 - i)
        assert bool(a[0].fell) == bool(b[0].fell) and int(a[0].steps) == int(b[0].steps)
        np.testing.assert_array_equal(a[1].qpos, b[1].qpos)


@pytest.mark.timeout(300)
def test_diverging_physics_is_frozen_without_nan():
    """Absurd servo gains make the physics blow up in the first tick: DIVERGED, the state is
    kept at its last finite value, and no array anywhere holds a NaN or inf."""
    mp = MPARAMS.replace(kp=np.full(5, 1e30, np.float32))  # torques ~1e28 N m: inf in float32
    res = run(Method.PROPOSED, mparams=mp)
    o, _ = res
    assert np.all(o.fell) and np.all(o.criterion == Criterion.DIVERGED)
    assert all_finite(res)


@pytest.mark.timeout(300)
def test_push_estimate_sees_a_constant_push():
    """MjxParams(push_estimate=True): the controller's estimate of the external force from its
    sensors (observer.estimate_push: the momentum rate less the LIPM's ground force from the
    measured ZMP). Unpushed it stays near zero; under a constant lateral 4 N push at the
    torso's COM it reads about the LIPM-equivalent force, 4 N x (1 + h / z0) = 5.5 N with the
    push 0.1 m above the whole-body COM (docs/results.md, "What decides the gap"), pointing
    along the push; the robot stands."""
    import jax

    from lipmjax.backends import mjx as mb
    from lipmjax.core.params import Params, as_arrays, stack

    p0 = Params()
    ps = [p0.replace(push=p0.push.replace(magnitude=m, duration=5.0, onset=1.5, direction=90.0,
                                         toward_swing=False)) for m in (0.0, 4.0)]
    mp = as_arrays(mb.MjxParams(push_estimate=True))
    fn = jax.jit(lambda p: jax.vmap(lambda q: mb.rollout(q, Method.PREVIOUS, 220, False, mp)[:2])(p))
    state, out = fn(stack(ps))
    est = np.asarray(state.force_est)
    assert not np.any(np.asarray(out.fell))
    assert np.all(np.abs(est[0]) < 1.0), est[0]
    assert abs(est[1, 0]) < 1.0 and 4.0 < est[1, 1] < 7.0, est[1]
