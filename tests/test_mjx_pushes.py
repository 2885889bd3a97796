"""MJX rigid-body backend, second file: initial pose, batched pushes and falls, diverging
physics. Split from tests/test_mjx.py (shared helpers and tolerances there) so that the two
test workers compile the MJX rollouts in parallel."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_mjx import (  # noqa: E402
    INIT_COM_TOL,
    MPARAMS,
    N_TICKS,
    Criterion,
    Method,
    Params,
    _all_finite,
    _params,
    _rollout,
    as_arrays,
    mb,
)


@pytest.mark.timeout(120)
def test_init_places_com():
    p = _params()
    s = jax.jit(mb.init)(p, MPARAMS)
    np.testing.assert_allclose(np.asarray(s.meas.com_pos), [0.0, 0.005, 0.26], atol=INIT_COM_TOL)
    np.testing.assert_allclose(np.asarray(s.meas.sole_low), 0.0, atol=1e-5)
    np.testing.assert_allclose(np.asarray(s.meas.sole_pos[:, :2]), [[0, 0.042], [0, -0.042]],
                               atol=1e-5)



@pytest.mark.timeout(300)
def test_vmap_over_pushes_and_falls():
    """vmap over batched push leaves == single runs; a strong push is a fall with an MJX
    criterion, after which the state is frozen and nothing is NaN."""
    mags = [0.0, 10.0, 80.0]
    batch = as_arrays(Params().replace(push=Params().push.replace(
        magnitude=np.asarray(mags), duration=np.full(3, 0.1), onset=np.full(3, 0.5),
        direction=np.full(3, 90.0), toward_swing=np.ones(3, bool))))
    axes = jax.tree_util.tree_map(lambda _: None, _params()).replace(
        push=jax.tree_util.tree_map(lambda _: 0, batch.push))
    fn = jax.jit(jax.vmap(lambda p: mb.rollout(p, Method.PROPOSED, N_TICKS, True, MPARAMS),
                          in_axes=(axes,)))
    state, o, tr = fn(batch)
    assert list(np.asarray(o.fell)) == [False, False, True]
    assert int(o.criterion[2]) in (Criterion.TORSO_LOW, Criterion.TILT, Criterion.BODY_CONTACT)
    np.testing.assert_allclose(np.asarray(o.impulse.y) ** 2,
                               (np.asarray(mags) * 0.1) ** 2, rtol=1e-5)
    for i, mag in enumerate(mags):
        _, oi, _ = _rollout(_params(magnitude=mag, duration=0.1, onset=0.5, toward_swing=True),
                            Method.PROPOSED, N_TICKS, True, MPARAMS)
        assert bool(oi.fell) == bool(o.fell[i]) and int(oi.criterion) == int(o.criterion[i])
        assert int(oi.steps) == int(o.steps[i])
    fall_tick = int(round(float(o.fall_time[2]) / 0.01))
    assert 50 < fall_tick < N_TICKS
    frozen = np.asarray(tr.qpos[2, fall_tick + 1:])
    np.testing.assert_array_equal(frozen, np.broadcast_to(frozen[0], frozen.shape))
    assert _all_finite((state, tr))



@pytest.mark.timeout(300)
def test_diverging_physics_is_frozen_without_nan():
    """Absurd servo gains make the physics blow up in the first tick: DIVERGED, the state is
    kept at its last finite value, and no array anywhere holds a NaN or inf."""
    mp = MPARAMS.replace(kp=jnp.full(5, 1e30, jnp.float32))  # torques ~1e28 N m: inf in float32
    state, o, tr = _rollout(_params(), Method.PROPOSED, N_TICKS, True, mp)
    assert bool(o.fell) and int(o.criterion) == Criterion.DIVERGED
    assert _all_finite((state, tr))

