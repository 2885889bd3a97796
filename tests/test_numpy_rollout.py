"""The NumPy benchmark baseline (benchmarks/numpy_rollout.py) against the JAX point-mass
rollout, both in float64, on a batch of random pushes and both methods."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from benchmarks.numpy_rollout import numpy_rollout
from lipmjax.backends.point_mass import rollout
from lipmjax.core import stepping
from lipmjax.core.controller import Method
from lipmjax.core.params import Params, as_arrays

# [m] final COM agreement between the NumPy and JAX rollouts, both in float64. Both evaluate
# the same formulas in nearly the same order; they differ only by rounding (XLA's fusion and
# its own exp/tanh/cosh, FMA contraction, the argmin vs running-minimum projection): ~1e-16 m
# per tick, amplified at most by the LIPM's unstable mode e^(zeta t) ~ 1e10 over 4 s before
# the COM_REACH criterion stops a diverging COM, i.e. well below 1e-6 m (observed: ~1e-14 m).
# A different discrete decision (pivot switch, lift, touchdown, fall) shows up as millimetres.
COM_TOL = 1e-6
# [s] the saturation time is a sum of dt over saturated ticks; only its rounding may differ.
TIME_TOL = 1e-9

N_BATCH = 64
N_TICKS = 400  # 4 s at dt = 0.01 s
METHODS = [(Method.PREVIOUS, "previous"), (Method.PROPOSED, "proposed")]


def _pushes(n: int) -> dict:
    """Random pushes: about half fall; onsets and durations off the tick grid, and some on
    it exactly (the snapping of step 10)."""
    rng = np.random.default_rng(1234)
    onset = rng.uniform(0.3, 2.5, n)
    onset[::8] = np.round(onset[::8], 2)  # on a tick boundary, e.g. 2.3 s
    return {
        "magnitude": rng.uniform(0.0, 50.0, n),
        "duration": rng.uniform(0.02, 0.2, n),
        "onset": onset,
        "direction": rng.uniform(0.0, 360.0, n),
        "toward_swing": rng.random(n) < 0.5,
    }


@pytest.fixture(scope="module")
def x64_module():
    """x64 on for this module only, restored afterwards."""
    old = jax.config.read("jax_enable_x64")
    jax.config.update("jax_enable_x64", True)
    try:
        yield
    finally:
        jax.config.update("jax_enable_x64", old)


@jax.jit  # one program for both methods: the index is traced (a scalar: one branch runs)
def _batch(index, *args):
    """vmap(rollout) over pushes of ``METHODS[index]`` (float64: traced under x64_module)."""
    base = as_arrays(Params(), jnp.float64)
    method = stepping.switch(tuple(m for m, _ in METHODS), index)

    def one(m, d, o, a, s):
        p = base.replace(push=base.push.replace(magnitude=m, duration=d, onset=o, direction=a,
                                                toward_swing=s))
        state, out, _ = rollout(p, method, N_TICKS)
        return state.com_pos.array(), out

    return jax.vmap(one)(*args)


def _jax_batch(method: Method, pushes: dict):
    args = [jnp.asarray(pushes[k], bool if k == "toward_swing" else jnp.float64)
            for k in ("magnitude", "duration", "onset", "direction", "toward_swing")]
    com, out = _batch([m for m, _ in METHODS].index(method), *args)
    assert com.dtype == jnp.float64
    return np.asarray(com), jax.tree_util.tree_map(np.asarray, out)


@pytest.mark.parametrize("method,name", METHODS, ids=[n for _, n in METHODS])
def test_numpy_baseline_matches_jax(x64_module, method, name):
    pushes = _pushes(N_BATCH)
    com, out = _jax_batch(method, pushes)
    ref = numpy_rollout(Params(), name, N_TICKS, pushes)

    assert ref["com_pos"].shape == (N_BATCH, 2) and ref["com_pos"].dtype == np.float64
    for key in ("fell", "steps", "criterion", "regained"):
        bad = np.nonzero(ref[key] != getattr(out, key))[0]
        assert bad.size == 0, (f"{key} differs for push {bad[0]}: numpy {ref[key][bad[0]]} "
                               f"jax {getattr(out, key)[bad[0]]}")
    np.testing.assert_allclose(ref["fall_time"], out.fall_time, rtol=0, atol=TIME_TOL)
    np.testing.assert_allclose(ref["zmp_sat_time"], out.zmp_sat_time, rtol=0, atol=TIME_TOL)
    err = np.abs(ref["com_pos"] - com).max()
    assert err < COM_TOL, f"final COM differs by {err:.3e} m"
    np.testing.assert_allclose(ref["peak_icp_out"], out.peak_icp_out, rtol=0, atol=COM_TOL)
    np.testing.assert_allclose(ref["impulse"], out.impulse.array(), rtol=0, atol=COM_TOL)
    # the batch is informative: some pushes are survived (and stepped through), some not
    assert 0 < ref["fell"].sum() < N_BATCH and ref["steps"].max() >= 4
