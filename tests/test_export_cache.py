"""The exported-program cache (lipmjax/export_cache.py): a stored program is loaded instead of
traced, gives bit for bit what the traced one gives, and any change of the key (shapes, static
arguments) or a damaged file falls back to tracing."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lipmjax import export_cache
from lipmjax.methods import Method
from lipmjax.params import Params, as_arrays
from lipmjax.rollout import rollout


@pytest.fixture
def cache_dir(tmp_path):
    """JAX's compilation cache pointed at a fresh folder for one test (restored after)."""
    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path))
    export_cache.STATS.__init__()
    yield tmp_path / export_cache.FOLDER
    jax.config.update("jax_compilation_cache_dir", old)


def _stats():
    s = export_cache.STATS
    return s.hits, s.stored, s.skipped


def _compile(params, n, method=Method.PROPOSED, static=None):
    fn = jax.jit(lambda p: rollout(p, method, n)[1])
    return export_cache.compile(fn, (params,), name="t", static=static or (method.name, n),
                                devices=jax.devices()[:1])


def test_a_stored_rollout_is_loaded_and_equals_the_traced_one(cache_dir):
    params = as_arrays(Params(), jnp.float32)
    direct = jax.jit(lambda p: rollout(p, Method.PROPOSED, 300)[1])(params)
    first = _compile(params, 300)(params)
    assert _stats() == (0, 1, 0)
    assert len(list(cache_dir.glob("t-*.jaxexport"))) == 1
    second = _compile(params, 300)
    assert _stats() == (1, 1, 0)
    # other values of the same leaves run through the same stored program
    pushed = params.replace(push=params.push.replace(magnitude=jnp.float32(40.0)))
    for out in (first, second(params)):
        for a, b in zip(jax.tree_util.tree_leaves(direct), jax.tree_util.tree_leaves(out)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    want = jax.jit(lambda p: rollout(p, Method.PROPOSED, 300)[1])(pushed)
    for a, b in zip(jax.tree_util.tree_leaves(want),
                    jax.tree_util.tree_leaves(second(pushed))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_the_key_follows_shapes_and_static_arguments(cache_dir):
    params = as_arrays(Params(), jnp.float32)
    _compile(params, 200)
    _compile(params, 201)  # another horizon: another program
    _compile(params, 200, Method.PREVIOUS)  # another method
    batched = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), params)
    fn = jax.jit(jax.vmap(lambda p: rollout(p, Method.PROPOSED, 200)[1]))
    export_cache.compile(fn, (batched,), name="t", static=("PROPOSED", 200),
                         devices=jax.devices()[:1])  # another shape, same static
    assert _stats() == (0, 4, 0)
    assert len(list(cache_dir.glob("t-*.jaxexport"))) == 4
    f64 = as_arrays(Params(), jnp.float64) if jax.config.jax_enable_x64 else None
    if f64 is not None:  # a dtype change is another key too
        _compile(f64, 200)
        assert _stats() == (0, 5, 0)


def test_a_damaged_file_is_a_miss_and_is_replaced(cache_dir):
    params = as_arrays(Params(), jnp.float32)
    want = _compile(params, 150)(params)
    (path,) = cache_dir.glob("t-*.jaxexport")
    path.write_bytes(path.read_bytes()[:100])  # a truncated write
    got = _compile(params, 150)(params)
    assert _stats() == (0, 2, 0)
    assert path.stat().st_size > 100
    np.testing.assert_array_equal(np.asarray(want.fell), np.asarray(got.fell))
    np.testing.assert_array_equal(np.asarray(want.peak_icp_out), np.asarray(got.peak_icp_out))


def test_nothing_is_stored_while_the_compilation_cache_is_off(cache_dir):
    jax.config.update("jax_enable_compilation_cache", False)
    try:
        assert export_cache.directory() is None
        _compile(as_arrays(Params(), jnp.float32), 120)
    finally:
        jax.config.update("jax_enable_compilation_cache", True)
    assert _stats() == (0, 0, 0) and not cache_dir.exists()


def test_a_program_export_cannot_serialize_is_compiled_as_usual(cache_dir):
    def host(x):
        return np.asarray(x) * 2

    fn = jax.jit(lambda x: jax.pure_callback(host, jax.ShapeDtypeStruct((3,), jnp.float32), x))
    x = jnp.arange(3.0, dtype=jnp.float32)
    out = export_cache.compile(fn, (x,), name="cb", static=(), devices=jax.devices()[:1])(x)
    np.testing.assert_array_equal(np.asarray(out), [0.0, 2.0, 4.0])
    assert _stats() == (0, 0, 1)
