"""Multi-host sweeps with ``jax.distributed`` (docs/multihost.md).

Set ``LIPMJAX_COORDINATOR=host:port``, ``LIPMJAX_NUM_PROCESSES=N`` and
``LIPMJAX_PROCESS_ID=i`` on each of the N processes (or the variables that
``jax.distributed.initialize()`` detects by itself on a cluster, with ``LIPMJAX_DISTRIBUTED=1``).
Each process then runs every N-th chunk on its local devices and writes its own parts into
the shared output folder; process 0 merges them and writes the tables and figures.
"""

from __future__ import annotations

import os


def maybe_initialize() -> bool:
    """Initialise jax.distributed if the environment asks for it; returns whether it did.

    A distributed run turns JAX's persistent compilation cache off: with a warm cache
    (``JAX_COMPILATION_CACHE_DIR``) a process other than 0 silently skipped chunks of its share
    on jax 0.10.2 / CPU (a 2-process sweep lost 16 of 56 rows; tests/test_sweep.py), so each
    process compiles for itself."""
    import jax

    if os.environ.get("LIPMJAX_COORDINATOR") or os.environ.get("LIPMJAX_DISTRIBUTED") == "1":
        jax.config.update("jax_enable_compilation_cache", False)

    coord = os.environ.get("LIPMJAX_COORDINATOR")
    if coord:
        try:
            n = int(os.environ["LIPMJAX_NUM_PROCESSES"])
            i = int(os.environ["LIPMJAX_PROCESS_ID"])
        except (KeyError, ValueError) as err:
            raise ValueError("LIPMJAX_COORDINATOR is set: LIPMJAX_NUM_PROCESSES and "
                             "LIPMJAX_PROCESS_ID must be integers too") from err
        jax.distributed.initialize(coordinator_address=coord, num_processes=n, process_id=i)
        return True
    if os.environ.get("LIPMJAX_DISTRIBUTED") == "1":
        jax.distributed.initialize()
        return True
    return False
