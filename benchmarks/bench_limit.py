"""Time the ideal-controller limits of the default sweep's map (lipmjax.sweep.limits): both
methods' 576 (duration, onset) cells, the unpushed rollouts they read included. Cold (a fresh
process: tracing and compiling) and warm (the same process again), and, with
``JAX_COMPILATION_CACHE_DIR`` set, a second process served by the persistent cache.

    python benchmarks/bench_limit.py            # prints one JSON line
    JAX_COMPILATION_CACHE_DIR=/tmp/jaxcache python benchmarks/bench_limit.py   # twice
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time

T0 = time.perf_counter()


def main() -> int:
    import jax
    import numpy as np
    import pandas as pd

    from lipmjax.scenarios.config import load_config
    from lipmjax.sweep import limits
    from lipmjax.sweep.reference import method_reference

    imported = time.perf_counter() - T0
    cfg = load_config("sweeps/default.toml")
    durations = np.asarray(cfg.axis_values("duration"), np.float64)
    phases = np.asarray(cfg.axis_values("onset_phase"), np.float64)
    rows = []
    for method in cfg.sweep.methods:
        ref, _ = method_reference(cfg, method, jax.numpy.float32)
        on = ref["cycle_start"] + phases * ref["period"]
        d, o = np.meshgrid(durations, on, indexing="ij")
        rows.append(pd.DataFrame({"method": method, "duration": d.ravel(), "onset": o.ravel(),
                                  "direction": "toward_swing"}))
    cells = pd.concat(rows, ignore_index=True)
    times = []
    for _ in range(3):
        t = time.perf_counter()
        lim = limits.limits_frame(cfg, cells)
        times.append(time.perf_counter() - t)
    print(json.dumps({
        "cells": len(lim), "import_s": round(imported, 2), "first_s": round(times[0], 2),
        "warm_s": round(min(times[1:]), 2),
        "cache": os.environ.get("JAX_COMPILATION_CACHE_DIR"),
        "limit_impulse_range": [round(float(lim["limit_impulse"].min()), 3),
                                round(float(lim["limit_impulse"].max()), 3)],
        "jax": jax.__version__, "python": platform.python_version(),
        "cpus": os.cpu_count(), "devices": len(jax.devices())}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
