"""Shared fixtures. Tests run on CPU with small batches; x64 only inside the fixture.

One persistent JAX compilation cache serves the whole run (this process, the CLI subprocesses
and the notebook kernels, which inherit the environment): many tests compile the same rollouts
(the sweeps' cycle references and chunk functions, the acceptance runs) through different
``jit`` wrappers, which the in-memory cache does not share. ``JAX_COMPILATION_CACHE_DIR`` set
by the caller is kept (a warm cache across runs); otherwise a fresh folder per run.
"""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# pytest-xdist's workers inherit the controller's environment, so they share the folder
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", tempfile.mkdtemp(prefix="lipmjax-jax-cache-"))
# [s] cache what took longer than this to compile (the rollouts take 1-10 s; tiny jits are
# cheaper to recompile than to look up)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.3")

# The MJX tests (and notebook 03's kernel, which inherits the environment) need this flag on
# JAX < 0.11 (docs/mjx.md); set for the whole run so that every compilation sees the same flags.
from lipmjax.xla_flags import avoid_mjx_cpu_deadlock  # noqa: E402

avoid_mjx_cpu_deadlock()

import jax  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def x64():
    """Enable float64 for one test, and restore the previous setting afterwards."""
    old = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    try:
        yield
    finally:
        jax.config.update("jax_enable_x64", old)
