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
# the CLI's sweeps and plots draw their figures in this process: the suite's two workers
# already use both cores (the drawing processes are tested in tests/test_sweep.py)
os.environ.setdefault("LIPMJAX_FIGURE_WORKERS", "0")

# The MJX tests (and notebook 03's kernel, which inherits the environment) need this flag on
# JAX < 0.11 (docs/mjx.md); set for the whole run so that every compilation sees the same flags.
from lipmjax.runtime.xla_flags import add_xla_flag, avoid_mjx_cpu_deadlock  # noqa: E402

avoid_mjx_cpu_deadlock()
# One XLA CPU device here and, through the environment, in the CLI subprocesses and notebook
# kernels (the CLI keeps a device count that XLA_FLAGS already sets): XLA_FLAGS is part of the
# persistent cache's key, and a sweep's programs depend on its device count, so the same sweep
# run in this process and in a subprocess then compiles once. The CLI's own default (one
# device per core) and sharded runs are tested with their own flags (tests/test_cli.py,
# tests/test_sweep.py).
if "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    add_xla_flag("--xla_force_host_platform_device_count=1")

import jax  # noqa: E402
import pytest  # noqa: E402

# --- scheduling over the pytest-xdist workers (``--dist loadgroup``, pyproject.toml) ---------
# Each test file is one group, run whole on one worker (its module fixtures compile once), as
# with ``loadfile``; a test may join another file's group to reuse what that file compiled
# through the persistent cache (it then runs after that file, on the same worker). Groups
# start longest first, so that the two workers finish together.
JOIN = {  # test id prefix -> the group it joins
    # the MJX batch of tests/mjx_common.py (both methods): one compilation, one run
    "tests/test_mjx_proposed.py": "test_mjx",
    "tests/test_notebooks.py::test_notebook_executes[03": "test_mjx",
    # the figure rollouts of `lipmjax figures --quick`; notebook 02's first sweep is the
    # figures' push-map sweep
    "tests/test_notebooks.py::test_notebook_executes[01": "test_figures",
    "tests/test_notebooks.py::test_notebook_executes[02": "test_figures",
}
# the longest groups first (measured, 2-core CPU); the rest keep the collection order
FIRST = ("test_mjx", "test_sweep", "test_figures", "test_sweep_scale", "test_notebooks",
         "test_tune", "test_core")


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist turns the marks into group ids
def pytest_collection_modifyitems(config, items):
    def group(item):
        for prefix, name in JOIN.items():
            if item.nodeid.startswith(prefix):
                return name
        return item.path.stem

    for item in items:
        if not list(item.iter_markers("xdist_group")):
            item.add_marker(pytest.mark.xdist_group(group(item)))
    rank = {name: i for i, name in enumerate(FIRST)}
    order = {id(item): i for i, item in enumerate(items)}
    items.sort(key=lambda it: (rank.get(group(it), len(FIRST)),
                               it.path.stem != group(it),  # the group's own file first,
                               # then the joining files and tests in JOIN's order
                               next((i for i, p in enumerate(JOIN) if it.nodeid.startswith(p)), 0),
                               order[id(it)]))


@pytest.fixture
def x64():
    """Enable float64 for one test, and restore the previous setting afterwards."""
    old = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    try:
        yield
    finally:
        jax.config.update("jax_enable_x64", old)
