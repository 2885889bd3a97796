"""A whole rollout in one GPU kernel: ``n_steps`` ticks of a per-scenario ``step`` with the
state kept in registers (Pallas, Triton backend).

Under ``jit(vmap(lax.scan(step)))`` XLA runs each tick as a few fused kernels, and every
kernel reads and writes the carried state of all scenarios in GPU memory: at 10^6 scenarios
the rollout is bound by that memory traffic, not by arithmetic (docs/performance.md). Here
one Triton program takes a block of scenarios, loads their parameters and initial state
once, runs the time loop (``lax.fori_loop``) on values in registers and stores the final
state once. The tick is the same Python code (:func:`lipmjax.backends.point_mass.step`), traced with
every array of shape ``(block,)``; only the loop around it differs.

What the kernel body needs of the traced code (checked on CPU by lowering for CUDA, no GPU
needed: tests/test_kernel.py):
  * no vector-valued arrays: vectors are :class:`~lipmjax.core.vec.Vec2` / ``Vec3`` leaves (a (2,)
    parameter reaches the step as a Vec2 of its components; the code reads parameter vectors
    through ``Vec2.of``);
  * only primitives Triton lowers (no ``round``, no ``platform_index``:
    :func:`lipmjax.core.vec.materialize` is the identity inside :func:`lipmjax.core.vec.in_kernel`);
  * no scalar-only selects: every value, shared parameters included, is broadcast to the
    block (jaxlib 0.10's Triton lowering mistypes ``where(scalar, literal, literal)``);
  * float32 only: in float64 the lowering of ``clip`` mixes in f32 constants (jaxlib 0.10), so
    float64 is refused (the sweep runner's ``engine = "auto"`` uses xla for float64 sweeps).

The parameters shared by every scenario travel as one small vector (a kernel input, not a
compile-time constant, so one compiled kernel serves any parameter values). On CPU the same
kernel runs in Pallas' interpret mode (slow; for tests).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from lipmjax.core.vec import Vec2, Vec3, in_kernel

__all__ = ["DEFAULT_BLOCK", "DEFAULT_WARPS", "scan_blocks"]

# scenarios per Triton program and warps per program (benchmarks/bench_sweep.py --engine triton)
DEFAULT_BLOCK = 128
DEFAULT_WARPS = 4

_VECTORS = {(2,): Vec2, (3,): Vec3}


class _Leaf(NamedTuple):
    batched: bool      # one value per scenario (a column) or one shared by all
    shape: tuple       # per-scenario shape: () or (2,) / (3,)
    dtype: Any
    start: int         # first column / shared slot
    size: int          # number of components


def _layout(leaves, axes) -> list[_Leaf]:
    layout, n_cols, n_shared = [], 0, 0
    for leaf, axis in zip(leaves, axes):
        shape = tuple(leaf.shape[1:] if axis == 0 else leaf.shape)
        if shape and shape not in _VECTORS:
            raise ValueError(f"kernel.scan_blocks: a leaf of per-scenario shape {shape}; only "
                             "scalars and (2,) / (3,) vectors are supported")
        size = int(np.prod(shape, dtype=int))
        if axis == 0:
            layout.append(_Leaf(True, shape, leaf.dtype, n_cols, size))
            n_cols += size
        elif axis is None:
            layout.append(_Leaf(False, shape, leaf.dtype, n_shared, size))
            n_shared += size
        else:
            raise ValueError(f"kernel.scan_blocks: in_axes entries must be 0 or None, got {axis}")
    return layout


def _columns(leaves, layout, n) -> list[jnp.ndarray]:
    cols = []
    for leaf, lay in zip(leaves, layout):
        if lay.batched:
            flat = jnp.reshape(leaf, (n, lay.size))
            cols += [flat[:, k] for k in range(lay.size)]
    return cols


def _storage(x):
    """Triton loads and stores no bool: bools travel as int32."""
    return x.astype(jnp.int32) if x.dtype == jnp.bool_ else x


def _rebuild(layout, treedef, cols, shared):
    leaves = []
    for lay in layout:
        src = cols if lay.batched else shared
        parts = [p != 0 if lay.dtype == jnp.bool_ else p.astype(lay.dtype)
                 for p in src[lay.start:lay.start + lay.size]]
        leaves.append(parts[0] if not lay.shape else _VECTORS[lay.shape](*parts))
    return jax.tree_util.tree_unflatten(treedef, leaves)


def scan_blocks(step: Callable, params, in_axes, state0, n_steps: int, *,
                block: int = DEFAULT_BLOCK, num_warps: int = DEFAULT_WARPS,
                interpret: bool = False):
    """The final state of ``n_steps`` applications of ``step(params_i, state_i) -> state_i``
    for every scenario ``i``, in one Pallas kernel (Triton on GPU, interpret mode on CPU).

    Args:
      step: the per-scenario tick, traced on blocks (see the module docstring for what it
        may use).
      params: a pytree whose leaves have a leading scenario axis where ``in_axes`` is 0 and
        are shared where it is None (as for ``jax.vmap``).
      in_axes: pytree prefix-matching ``params``, entries 0 or None.
      state0: the initial state, every leaf with the leading scenario axis (length n).
      n_steps: number of ticks (static).
      block, num_warps: scenarios per program and warps per program (static; block a power
        of two).

    Returns:
      the state after ``n_steps`` ticks, leaves shaped like ``state0``'s. Jit-traceable;
      on several devices call it inside ``jax.shard_map`` (the sweep runner does).
    """
    if block <= 0 or block & (block - 1):
        raise ValueError(f"kernel.scan_blocks: block must be a power of two, got {block}")
    dtypes = {leaf.dtype for leaf in jax.tree_util.tree_leaves((params, state0))}
    if jnp.dtype("float64") in dtypes and not interpret:
        raise ValueError("kernel.scan_blocks: float64 leaves; the Triton lowering of this "
                         "step is float32 only (jaxlib 0.10's clamp mixes f32 constants into "
                         "f64 code): use the xla engine for float64")
    p_leaves, p_tree = jax.tree_util.tree_flatten(params)
    p_axes = p_tree.flatten_up_to(in_axes)  # type: ignore[attr-defined]  # (not in jax's stubs)
    s_leaves, s_tree = jax.tree_util.tree_flatten(state0)
    n = int(s_leaves[0].shape[0])
    p_layout = _layout(p_leaves, p_axes)
    s_layout = _layout(s_leaves, [0] * len(s_leaves))

    floats = [leaf.dtype for leaf in s_leaves if jnp.issubdtype(leaf.dtype, jnp.floating)]
    shared_dtype = floats[0] if floats else jnp.float32
    shared = [jnp.ravel(leaf).astype(shared_dtype)
              for leaf, lay in zip(p_leaves, p_layout) if not lay.batched]
    n_shared = sum(lay.size for lay in p_layout if not lay.batched)
    # a power-of-two length for Triton's block of the shared vector (unused slots are zero)
    width = max(16, 1 << max(n_shared - 1, 0).bit_length())
    shared_vec = jnp.zeros((width,), shared_dtype)
    if shared:
        shared_vec = shared_vec.at[:n_shared].set(jnp.concatenate(shared))

    n_pad = -(-n // block) * block

    def pad(c):
        return jnp.pad(_storage(c), (0, n_pad - n), mode="edge")

    p_cols = [pad(c) for c in _columns(p_leaves, p_layout, n)]
    s_cols = [pad(c) for c in _columns(s_leaves, s_layout, n)]
    n_p, n_s = len(p_cols), len(s_cols)

    def kernel(*refs):
        shared_ref = refs[0]
        p_refs = refs[1:1 + n_p]
        s_refs, out_refs = refs[1 + n_p:1 + n_p + n_s], refs[1 + n_p + n_s:]
        # every value broadcast to the block (see the module docstring)
        shared_vals = [jnp.broadcast_to(shared_ref[k], (block,)) for k in range(n_shared)]
        p_vals = [r[...] for r in p_refs]

        def tick(_, s_vals):
            def one(*vals):
                prm = _rebuild(p_layout, p_tree, vals[:n_p], vals[n_p:n_p + n_shared])
                state = _rebuild(s_layout, s_tree, vals[n_p + n_shared:], None)
                with in_kernel():
                    new = step(prm, state)
                return [_storage(x) for x in jax.tree_util.tree_leaves(new)]

            return jax.vmap(one)(*p_vals, *shared_vals, *s_vals)

        final = jax.lax.fori_loop(0, n_steps, tick, [r[...] for r in s_refs])
        for ref, val in zip(out_refs, final):
            ref[...] = val

    from jax.experimental import pallas as pl

    compiler_params = None
    if not interpret:
        from jax.experimental.pallas import triton as pl_triton

        compiler_params = pl_triton.CompilerParams(num_warps=num_warps, num_stages=1)
    spec = pl.BlockSpec((block,), lambda i: (i,))
    out = pl.pallas_call(
        kernel,
        out_shape=[jax.ShapeDtypeStruct((n_pad,), c.dtype) for c in s_cols],
        grid=(n_pad // block,),
        in_specs=[pl.BlockSpec((width,), lambda i: (0,))] + [spec] * (n_p + n_s),
        out_specs=[spec] * n_s,
        interpret=interpret,
        compiler_params=compiler_params,
        name="lipmjax_rollout",
    )(shared_vec, *p_cols, *s_cols)
    return _rebuild(s_layout, s_tree, [c[:n] for c in out], None) if n_s else state0

