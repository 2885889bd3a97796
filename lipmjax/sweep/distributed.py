"""Multi-host sweeps with ``jax.distributed`` (docs/multihost.md).

Set ``LIPMJAX_COORDINATOR=host:port``, ``LIPMJAX_NUM_PROCESSES=N`` and
``LIPMJAX_PROCESS_ID=i`` on each of the N processes (or the variables that
``jax.distributed.initialize()`` detects by itself on a cluster, with ``LIPMJAX_DISTRIBUTED=1``).
Each process then runs every N-th chunk on its local devices and writes its own parts into
the shared output folder; process 0 merges them and writes the tables and figures.
"""

from __future__ import annotations

from lipmjax.runtime import envvars


def maybe_initialize() -> bool:
    """Initialise jax.distributed if the environment asks for it; returns whether it did.

    A distributed run turns JAX's persistent compilation cache off: with a warm cache
    (``JAX_COMPILATION_CACHE_DIR``) a process other than 0 silently skipped chunks of its share
    on jax 0.10.2 / CPU (a 2-process sweep lost 16 of 56 rows; tests/test_sweep.py), so each
    process compiles for itself."""
    import jax

    envvars.check_all()  # EnvError (naming the variable, its value, what is allowed)
    coord = envvars.read("LIPMJAX_COORDINATOR")
    auto = envvars.read("LIPMJAX_DISTRIBUTED")
    if coord or auto:
        jax.config.update("jax_enable_compilation_cache", False)
    if coord:
        n = envvars.read("LIPMJAX_NUM_PROCESSES")
        i = envvars.read("LIPMJAX_PROCESS_ID")
        jax.distributed.initialize(coordinator_address=coord, num_processes=n, process_id=i)
        return True
    if auto:
        jax.distributed.initialize()
        return True
    return False
