"""The exported-program cache (lipmjax/runtime/export_cache.py): a stored program is loaded instead of
traced, gives bit for bit what the traced one gives, and any change of the key (shapes, static
arguments) or a damaged file falls back to tracing."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lipmjax.backends.point_mass import rollout
from lipmjax.core.params import Params, as_arrays
from lipmjax.methods import Method
from lipmjax.runtime import export_cache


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


def _cheap(params, n, method=Method.PROPOSED):
    """A small program over the whole Params tree (cheap to trace and compile)."""
    def f(p):
        leaves = jax.tree_util.tree_leaves(p)
        return sum(jnp.sum(jnp.asarray(x, jnp.float32)) for x in leaves) * n + len(method.name)

    return export_cache.compile(jax.jit(f), (params,), name="t", static=(method.name, n),
                                devices=jax.devices()[:1])


def test_the_key_follows_shapes_and_static_arguments(cache_dir):
    params = as_arrays(Params(), jnp.float32)
    _cheap(params, 200)
    _cheap(params, 201)  # another static argument: another program
    _cheap(params, 200, Method.PREVIOUS)  # another method
    batched = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), params)
    _cheap(batched, 200)  # other shapes, same static arguments
    _cheap(as_arrays(Params(), jnp.float16), 200)  # another dtype
    assert _stats() == (0, 5, 0)
    assert len(list(cache_dir.glob("t-*.jaxexport"))) == 5
    got = _cheap(params, 201)(params)  # the same again: loaded
    assert _stats() == (1, 5, 0)
    total = sum(float(np.sum(np.asarray(x, np.float32))) for x in jax.tree_util.tree_leaves(params))
    np.testing.assert_allclose(float(got), total * 201 + len("PROPOSED"), rtol=1e-5)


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


def test_jit_wrapper_loads_in_a_fresh_instance_and_keeps_static_arguments(cache_dir):
    """export_cache.jit (what notebook 03 and the loci figures use): a second wrapper of the
    same function, as in another process, loads the stored program; static arguments stay
    static and the result equals jax.jit's."""
    def f(x, n, scale):
        return jnp.cumsum(x)[:n] * scale

    x = jnp.arange(6.0, dtype=jnp.float32)
    a = export_cache.jit(f, static_argnums=(1,))(x, 4, jnp.float32(2.0))
    assert _stats() == (0, 1, 0)
    b = export_cache.jit(f, static_argnums=(1,))(x, 4, jnp.float32(3.0))
    assert _stats() == (1, 1, 0)
    export_cache.jit(f, static_argnums=(1,))(x, 3, jnp.float32(3.0))  # another n: traced
    assert _stats() == (1, 2, 0)
    want = jax.jit(f, static_argnums=(1,))
    np.testing.assert_array_equal(np.asarray(a), np.asarray(want(x, 4, jnp.float32(2.0))))
    np.testing.assert_array_equal(np.asarray(b), np.asarray(want(x, 4, jnp.float32(3.0))))


def test_a_class_registered_again_is_no_error(cache_dir):
    """importlib.reload (a notebook's autoreload) registers the pytree classes again under a
    name already taken: no error (programs over the new classes compile the usual way)."""
    import dataclasses

    from lipmjax.core.vec import Vec2

    export_cache.register(Vec2)  # registered at import already
    twin = dataclasses.make_dataclass("Vec2", [("x", float)], frozen=True)
    twin.__module__ = Vec2.__module__  # what a reloaded module's class looks like
    jax.tree_util.register_dataclass(twin, data_fields=["x"], meta_fields=[])
    export_cache.register(twin)
    fn = jax.jit(lambda v: v.x * 2)
    out = export_cache.compile(fn, (twin(jnp.float32(1.5)),), name="twin", static=(),
                               devices=jax.devices()[:1])
    assert float(out(twin(jnp.float32(1.5)))) == 3.0
    assert _stats() == (0, 0, 1)  # not serializable under the taken name: compiled as usual


def test_a_cache_folder_that_cannot_be_written_is_no_error(tmp_path):
    """As JAX's own cache: where lipmjax-exported/ cannot be created, programs compile and run,
    and nothing is stored."""
    blocker = tmp_path / "cache"
    blocker.mkdir()
    (blocker / export_cache.FOLDER).write_text("a file where the folder would be")
    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(blocker))
    export_cache.STATS.__init__()
    try:
        out = _cheap(as_arrays(Params(), jnp.float32), 7)
    finally:
        jax.config.update("jax_compilation_cache_dir", old)
    assert _stats() == (0, 0, 0)
    assert np.isfinite(float(out(as_arrays(Params(), jnp.float32))))
