"""The one-kernel rollout engine (lipmjax.backends.kernel, engine "triton"): the generic block scan
against a Python loop, the rollout against the XLA engine in Pallas' interpret mode on CPU,
and the step's Triton lowering for CUDA (done on CPU: no GPU needed to lower)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from benchmarks import check_engines
from lipmjax.backends import kernel
from lipmjax.backends.point_mass import batched_rollout, rollout, shared_prefix
from lipmjax.core.controller import Method
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec2


@pytree_dataclass
class _P(Struct):
    a: jnp.ndarray      # per scenario
    b: jnp.ndarray      # shared
    v: jnp.ndarray      # (2,) shared vector
    flag: jnp.ndarray   # per-scenario bool


@pytree_dataclass
class _S(Struct):
    x: Vec2
    k: jnp.ndarray      # int32 counter
    hit: jnp.ndarray    # bool latch


def _toy_step(p: _P, s: _S) -> _S:
    v = Vec2.of(p.v)
    x = Vec2(p.a * s.x.x + p.b, jnp.where(p.flag, s.x.y + v.y, s.x.y - v.x))
    return _S(x=x, k=s.k + 1, hit=s.hit | (x.x > 1.0))


def _toy(n):
    rng = np.random.default_rng(3)
    p = _P(a=jnp.asarray(rng.uniform(0.5, 1.2, n), jnp.float32), b=jnp.float32(0.1),
           v=jnp.asarray([0.25, 0.5], jnp.float32), flag=jnp.asarray(rng.random(n) < 0.5))
    axes = _P(a=0, b=None, v=None, flag=0)
    s0 = _S(x=Vec2(jnp.zeros(n, jnp.float32), jnp.ones(n, jnp.float32)),
            k=jnp.zeros(n, jnp.int32), hit=jnp.zeros(n, bool))
    return p, axes, s0


@pytest.mark.parametrize("n", [1, 37, 128])
def test_scan_blocks_matches_a_python_loop(n):
    """Per-scenario and shared leaves, a shared (2,) vector, int and bool state, and a batch
    that is not a multiple of the block (padded, then cut)."""
    p, axes, s0 = _toy(n)
    got = kernel.scan_blocks(_toy_step, p, axes, s0, 25, block=32, interpret=True)
    want = s0
    for _ in range(25):
        want = jax.vmap(_toy_step, in_axes=(axes, 0))(p, want)
    for g, w in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(want)):
        assert g.shape == w.shape and g.dtype == w.dtype
        np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-6, atol=1e-6)
    assert int(got.k[0]) == 25
    if n > 1:  # the latch is data: set for some scenarios, not for others
        assert bool(np.any(got.hit)) and not bool(np.all(got.hit))


def test_scan_blocks_rejects_bad_arguments():
    p, axes, s0 = _toy(8)
    with pytest.raises(ValueError, match="block must be a power of two, got 48"):
        kernel.scan_blocks(_toy_step, p, axes, s0, 3, block=48, interpret=True)
    bad = p.replace(v=jnp.zeros((2, 2), jnp.float32))
    with pytest.raises(ValueError, match=r"per-scenario shape \(2, 2\)"):
        kernel.scan_blocks(_toy_step, bad, axes, s0, 3, interpret=True)


@pytest.mark.parametrize("method", list(Method))
def test_triton_engine_equals_xla_engine(method):
    """Same outcome labels for every scenario; float metrics equal up to operation order
    (benchmarks/check_engines.py, the check that runs on GPUs, here in interpret mode)."""
    # 70 pushes in three blocks of 32, the last one padded, 4 s (interpret mode is slow; both
    # labels still occur); the XLA side is test_blocked_xla_engine_equals_one_vmap's program
    res = check_engines.compare(method.name.lower(), 70, 400, interpret=True, block=32)
    a, b = res["outcomes"]
    assert res["labels_agree"] == 1.0 and res["n_disagree"] == 0
    assert 0.2 < a.fell.mean() < 0.8  # both sides of the boundary are exercised
    for name in ("fell", "criterion", "steps", "fall_time", "last_touchdown", "regained",
                 "zmp_sat_time"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    np.testing.assert_allclose(b.peak_width, a.peak_width, atol=1e-5)
    np.testing.assert_allclose(b.peak_icp_out, a.peak_icp_out, atol=1e-3)
    np.testing.assert_allclose(b.impulse.array(), a.impulse.array(), rtol=1e-5, atol=1e-4)


def test_scan_blocks_refuses_float64_outside_interpret_mode(x64):
    p, axes, s0 = _toy(8)
    p = p.replace(a=p.a.astype(jnp.float64))
    with pytest.raises(ValueError, match="float64 leaves; the Triton lowering"):
        kernel.scan_blocks(_toy_step, p, axes, s0, 3)


def _triton_lowering_available() -> bool:
    try:
        from jax._src.lib import triton  # noqa: F401
        from jax.experimental.pallas import triton as _  # noqa: F401
    except ImportError:
        return False
    return True


def _cuda_target():
    """Lowering the Triton kernel reads the GPU's compute capability: from JAX 0.11 on, off a GPU
    this needs an abstract GPU device in scope (0.10 fell back by itself)."""
    mesh = jax.sharding.AbstractMesh((1,), ("x",), abstract_device=jax.sharding.AbstractDevice(
        device_kind="NVIDIA H100 80GB HBM3", num_cores=132, platform="gpu"))
    return jax.sharding.use_abstract_mesh(mesh)


@pytest.mark.skipif(not _triton_lowering_available(),
                    reason="this jaxlib has no Triton dialect to lower Pallas kernels with")
@pytest.mark.parametrize("method", list(Method))
def test_step_lowers_to_triton_for_cuda(method):
    """The step stays within what the Triton backend lowers (no round, no platform_index, no
    vector-valued arrays, no scalar-literal selects): lowered for CUDA on this CPU."""
    params, axes = check_engines.lateral_pushes(1000)
    fn = jax.jit(lambda p: batched_rollout(p, axes, method, 400, "triton")[1])
    with _cuda_target():
        text = fn.trace(params).lower(lowering_platforms=("cuda",)).as_text()
    assert "lipmjax_rollout" in text  # the Pallas kernel's custom call is in the module


def test_map_blocks_equals_one_vmap():
    """Blocks of a batch one after the other (the XLA engine's cache blocking on CPU): the same
    values for a batch that is a multiple of the block, one that is not, and one below it;
    shared leaves (in_axes None) reach every block."""
    from lipmjax.backends.point_mass import map_blocks

    p, axes, s0 = _toy(70)
    tree = (p, s0)
    tree_axes = (axes, jax.tree_util.tree_map(lambda _: 0, s0))

    def fn(t):
        return jax.vmap(_toy_step, in_axes=(axes, 0))(*t)

    want = fn(tree)
    for block in (None, 7, 16, 70, 128):
        got = map_blocks(fn, tree, tree_axes, block)
        for g, w in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(want)):
            assert g.shape == w.shape
            np.testing.assert_array_equal(np.asarray(g), np.asarray(w))
    with pytest.raises(ValueError, match="no leaf is batched"):
        map_blocks(fn, p, jax.tree_util.tree_map(lambda _: None, p), 8)


def test_blocked_xla_engine_equals_one_vmap():
    """The XLA engine (a scan of a vmapped tick, in blocks of 32) against the plain definition,
    ``vmap(rollout)`` over the whole batch."""
    params, axes = check_engines.lateral_pushes(70, seed=1)
    plain = jax.jit(lambda p: jax.vmap(lambda q: rollout(q, Method.PROPOSED, 400)[1],
                                       in_axes=(axes,))(p))
    blocked = jax.jit(lambda p: batched_rollout(p, axes, Method.PROPOSED, 400, "xla",
                                                block=32)[1])
    a, b = (jax.tree_util.tree_map(np.asarray, fn(params)) for fn in (plain, blocked))
    for name in ("fell", "criterion", "steps", "fall_time", "regained"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    np.testing.assert_allclose(b.peak_icp_out, a.peak_icp_out, atol=1e-4)


def _shared_and_not(params, axes, method, steps=300):
    def run(share):
        fn = jax.jit(lambda p: batched_rollout(p, axes, method, steps, "xla", block=32, share_prefix=share))
        return jax.tree_util.tree_map(np.asarray, fn(params))

    return run(True), run(False)


@pytest.mark.parametrize("method", list(Method))
def test_shared_prefix_gives_the_same_bits(method):
    """The ticks before the batch's earliest onset, run once (point_mass.shared_prefix), leave
    every scenario's final state and outcome bit-identical to running them per scenario; with
    the pushes the only difference between scenarios (the initial COM batched but equal),
    the shared ticks are the earliest onset's tick."""
    params, axes = check_engines.lateral_pushes(70, seed=2)
    com0 = np.broadcast_to(np.asarray(params.initial.com_pos[0]), (70, 2))
    params = params.replace(initial=params.initial.replace(com_pos=jnp.asarray(com0)))
    prefix = jax.jit(lambda p: shared_prefix(p, axes, method, 300))(params)
    earliest = int(np.floor(np.min(np.asarray(params.push.onset, np.float64)) / 0.01))
    assert int(prefix.ticks) == earliest > 90
    assert int(prefix.state.tick) == earliest
    shared, alone = _shared_and_not(params, axes, method)
    assert 0 < np.mean(shared[1].fell) < 1  # both outcomes occur
    for (path, g), w in zip(jax.tree_util.tree_flatten_with_path(shared)[0],
                            jax.tree_util.tree_leaves(alone)):
        np.testing.assert_array_equal(g, w, err_msg=jax.tree_util.keystr(path))


def test_shared_prefix_shares_nothing_when_scenarios_differ_elsewhere():
    """A jittered initial COM (or an onset at 0) leaves nothing to share: ticks 0, and the
    rollout is the per-scenario one."""
    params, axes = check_engines.lateral_pushes(40, seed=3)  # initial COMs jittered
    assert int(shared_prefix(params, axes, Method.PROPOSED, 300).ticks) == 0
    shared, alone = _shared_and_not(params, axes, Method.PROPOSED)
    for g, w in zip(jax.tree_util.tree_leaves(shared), jax.tree_util.tree_leaves(alone)):
        np.testing.assert_array_equal(g, w)
    com0 = np.broadcast_to(np.asarray(params.initial.com_pos[0]), (40, 2))
    onset = np.asarray(params.push.onset).copy()
    onset[7] = 0.0
    same_com = params.replace(initial=params.initial.replace(com_pos=jnp.asarray(com0)),
                              push=params.push.replace(onset=jnp.asarray(onset)))
    assert int(shared_prefix(same_com, axes, Method.PROPOSED, 300).ticks) == 0
