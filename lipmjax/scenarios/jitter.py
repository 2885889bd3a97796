"""The replica jitter of a sweep's grid: a pure function of (seed, value, row), so that the
host's rows (:mod:`lipmjax.scenarios.grid`, :mod:`lipmjax.sweep.chunks`) and the device's chunk
decode draw the same bits. Pure NumPy (or JAX through ``xp``); imports no other sweep module.
"""

from __future__ import annotations

import numpy as np

from lipmjax.scenarios.config import SweepConfig

# The replica jitter: counter-based, so that any row's draw is a pure function of (seed, value,
# row), computed where it is needed (the host's rows, the device's chunk decode) with the same
# bits on both. Each standard normal is the Irwin-Hall sum of 12 uniforms minus 6 (mean 0,
# variance 1 - 2^-32, bounded by +-6), the 12 uniforms being the 16-bit halves of 6 hashes of
# the row (lowbias32, Wellons' 32-bit integer mixer): integer operations only, and the sum is
# an integer below 2^20, exact in float32 and float64, so the draw does not depend on the
# platform. Only the multiplication by the standard deviation rounds (in the sweep's dtype).
_MIX1, _MIX2 = 0x7FEB352D, 0x846CA68B
_HASHES = 6  # 32-bit hashes per normal: 12 uniforms of 16 bits
_IH_OFFSET = 6 * 65535  # sum of 12 uniforms (v + 1/2) / 2^16 minus 6 = (S - _IH_OFFSET) / 2^16
JITTER_STREAMS = ("jitter_com_x", "jitter_com_y", "jitter_onset")


def _mix32(x, xp=np):
    """lowbias32 (C. Wellons): a bijective avalanche mix of uint32 values (wrapping)."""
    x = x ^ (x >> 16)
    x = x * xp.uint32(_MIX1)
    x = x ^ (x >> 15)
    x = x * xp.uint32(_MIX2)
    return x ^ (x >> 16)


def jitter_keys(seed: int, stream: int) -> np.ndarray:
    """(``_HASHES``,) uint32 keys of one jittered value (``stream``: index in
    :data:`JITTER_STREAMS`) for ``sweep.seed``."""
    s = np.uint32(seed & 0xFFFFFFFF) ^ _mix32(np.uint32((seed >> 32) & 0xFFFFFFFF))
    j = np.arange(_HASHES, dtype=np.uint32) + np.uint32(stream * _HASHES)
    return _mix32(_mix32(j ^ s) + np.uint32(0x9E3779B9))


def standard_normal(keys, rows, xp=np, dtype=np.float32):
    """Approximately standard normal draws (Irwin-Hall of 12 uniforms, bounded by +-6) of the
    global rows ``rows`` (uint32; NumPy or JAX: ``xp``) with :func:`jitter_keys` ``keys``,
    exact in ``dtype`` (the same bits on every platform)."""
    total = None
    for k in range(_HASHES):
        h = _mix32(_mix32(rows ^ keys[k], xp), xp)
        part = (h & xp.uint32(0xFFFF)) + (h >> 16)
        total = part if total is None else total + part
    return (total.astype(xp.int32) - xp.int32(_IH_OFFSET)).astype(dtype) / dtype(65536.0)


def jitter_dtype(cfg: SweepConfig):
    """The NumPy float type of the sweep's leaves, in which the jitter is rounded."""
    return np.float64 if cfg.sweep.x64 else np.float32


def jitter_values(cfg: SweepConfig, stream: int, sd: float, rows: np.ndarray) -> np.ndarray:
    """The jitter [m or s] of value ``stream`` for global rows ``rows`` (replica > 0 or not:
    the caller zeroes replica 0), rounded to the sweep's dtype, as float64."""
    dt = jitter_dtype(cfg)
    z = standard_normal(jitter_keys(cfg.sweep.seed, stream), rows.astype(np.uint32), np, dt)
    return (z * dt(sd)).astype(np.float64)
