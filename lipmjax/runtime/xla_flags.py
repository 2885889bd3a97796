"""XLA environment flags that must be set before JAX creates its backends.

Used by the CLI, the benchmarks and the MJX tests; imports nothing from JAX, so it can run
before the first JAX computation (``XLA_FLAGS`` is read when a backend is created, not when
``jax`` is imported).
"""

from __future__ import annotations

import os
import sys

from lipmjax.runtime.envvars import read

# JAX < 0.11 deadlocks on CPU running vmapped MJX at batch >= 384 (all threads idle in
# block_until_ready; docs/mjx.md). This XLA flag avoids it, about 25 % slower; CPU only.
MJX_CPU_DEADLOCK_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler=false"


# 512-bit vectors on XLA CPU (AVX-512 hosts; elsewhere XLA uses what the CPU has). Measured on
# this project's 2-core AVX-512 machine, same run, the sweep's chunk program at 65,536 x 600
# ticks: +10 % (previous) and +34 % (proposed), the default sweep's labels identical and its
# float metrics moved by at most 3.2e-6 m (BENCHMARKS.md, "The host side and the CPU wins").
CPU_VECTOR_FLAG = "--xla_cpu_prefer_vector_width=512"


def add_xla_flag(flag: str) -> bool:
    """Append ``flag`` to ``XLA_FLAGS`` unless it is already there; True if it was added."""
    flags = os.environ.get("XLA_FLAGS", "")
    if flag in flags:
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {flag}".strip()
    return True


def avoid_mjx_cpu_deadlock() -> bool:
    """Set :data:`MJX_CPU_DEADLOCK_FLAG` when the installed JAX is older than 0.11 (the
    versions that deadlock, docs/mjx.md). Call before JAX initialises; True if it was added."""
    from importlib.metadata import version

    major, minor = (int(p) for p in version("jax").split(".")[:2])
    if (major, minor) >= (0, 11):
        return False
    return add_xla_flag(MJX_CPU_DEADLOCK_FLAG)


def use_all_cpu_cores() -> None:
    """One XLA CPU device per core, so that sweeps shard over all cores.

    A single XLA CPU device used about one of this machine's two cores for the rollout; two
    forced host devices doubled sweep throughput (BENCHMARKS.md). Must run before JAX creates
    its backends; does nothing if ``XLA_FLAGS`` already sets the count, or if
    ``LIPMJAX_CPU_DEVICES`` is set (its value is used instead; 1 keeps a single device; a value
    that is not an integer >= 1 raises :class:`lipmjax.runtime.envvars.EnvError`). It touches only the
    CPU platform, so GPU runs are unaffected. With the count it sets :data:`CPU_VECTOR_FLAG`
    (512-bit vectors), unless ``XLA_FLAGS`` names a vector width. Once JAX has created its backends (the CLI
    called from a running program: a notebook, the tests) the flag could no longer change the
    devices, but would still change the ``XLA_FLAGS`` that later compilations' persistent-cache
    keys and child processes see, so it is left alone.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags or backends_initialized():
        return

    count = read("LIPMJAX_CPU_DEVICES") or os.cpu_count() or 1
    os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={count}".strip()
    if "xla_cpu_prefer_vector_width" not in flags:  # a width the user set is kept
        add_xla_flag(CPU_VECTOR_FLAG)


def backends_initialized() -> bool:
    """Whether this process' JAX has created its backends (without importing JAX: looks at
    ``jax._src.xla_bridge`` only if something imported it)."""
    bridge = sys.modules.get("jax._src.xla_bridge")
    return bool(getattr(bridge, "_backends", None))
