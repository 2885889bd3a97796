"""Per-cell reductions of a chunk's outcomes (``[sweep] table = "cells"``), on the device.

A *cell* is one scenario of the axes' product (one map point: push, parameters, setting) over
all its replicas. A chunk's rows are consecutive, so they touch the consecutive cells
``start // replicas .. (stop - 1) // replicas``; :func:`reduce_cells` sums each cell's counts
and metrics with segment sums over the chunk-local cell index. The host adds the chunks' sums
(:func:`lipmjax.io.results.cells_frame` turns them into the table), so host memory and output size
are O(cells), whatever the replicas. Pure and un-jitted (the runner jits it).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lipmjax.core.outcome import Criterion

# integer counts per cell: scenarios, no-fall, cycle regained, and each fall criterion
FALL_COUNTS = tuple(f"fell_{c.name.lower()}" for c in Criterion if c != Criterion.NONE)
COUNTS = ("n", "no_fall", "regained", *FALL_COUNTS)
# float sums per cell (means = sum / n; fall_time over the fallen only)
SUMS = ("fall_time", "steps", "zmp_sat_time", "peak_icp_out", "peak_width", "impulse_delivered")


def local_cells(chunk: int, replicas: int) -> int:
    """The most cells a chunk of ``chunk`` rows can touch (its start need not be a multiple
    of ``replicas``): the static segment count of :func:`reduce_cells`."""
    return (chunk - 1) // replicas + 2


def reduce_cells(out, impulse, cell, valid, n_cells: int):
    """Counts (n_cells, len(COUNTS)) int32 and sums (n_cells, len(SUMS)) of one chunk.

    ``out``: the chunk's batched :class:`~lipmjax.core.outcome.Outcome`; ``impulse``: (rows,) [N s]
    delivered impulse; ``cell``: (rows,) int32 chunk-local cell index; ``valid``: (rows,) bool,
    False on the padding rows (counted nowhere); ``n_cells`` static (:func:`local_cells`)."""
    fell = out.fell & valid
    counts = [valid, valid & ~out.fell, valid & out.regained]
    counts += [fell & (out.criterion == c) for c in Criterion if c != Criterion.NONE]
    dtype = out.fall_time.dtype
    zero = jnp.zeros((), dtype)
    sums = [
        jnp.where(fell, out.fall_time, zero),
        jnp.where(valid, out.steps.astype(dtype), zero),
        jnp.where(valid, out.zmp_sat_time, zero),
        jnp.where(valid, out.peak_icp_out, zero),
        jnp.where(valid, out.peak_width, zero),
        jnp.where(valid, impulse.astype(dtype), zero),
    ]
    # one segment sum per column, stacked after the reduction: the (rows, columns) operands
    # are never materialised (device memory follows the cells, not rows x columns)
    return (jnp.stack([jax.ops.segment_sum(c.astype(jnp.int32), cell, n_cells) for c in counts],
                      axis=-1),
            jnp.stack([jax.ops.segment_sum(v, cell, n_cells) for v in sums], axis=-1))
