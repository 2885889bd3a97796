"""One stored row of a rigid-body sweep, run five ways: the sweep's own program on a chunk of
that one row, the method's plain MJX rollout (a batch of one) in float32 and in float64, and
MuJoCo C (its physics float64; the same plan and tick code, ``rollout_c``, in float32 and in
float64). Where they disagree on whether
the row falls, the row sits where float rounding or the engine decides (a push on the
boundary, or a gait on the edge of falling), and its label is not a result.

    JAX_PLATFORMS=cpu PYTHONPATH=. python benchmarks/engine_check.py results/mjx_tuned_reg_estimate \\
        --row 0 --horizon-c 7.0

(about 2 minutes on 2 CPU cores: three MJX programs compile; MuJoCo C takes about 10 s per
rollout). The row's parameters are the
sweep's (its config, ``--params`` and switches, from ``manifest.json``).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path

import numpy as np


def row_params(out: Path, row: int, dtype):
    """(cfg, method name, the row's Params unbatched, control ticks of the horizon, the row's
    table row) of row ``row`` of the sweep in ``out``."""
    import pandas as pd

    from lipmjax.scenarios.config import parse_config
    from lipmjax.scenarios.grid import resolve_onsets, scenario_grid
    from lipmjax.sweep import program

    manifest = json.loads((out / "manifest.json").read_text())
    cfg = parse_config(manifest["config"], str(out / "manifest.json"))
    stored = pd.read_parquet(out / "results.parquet").iloc[row]
    method = str(stored["method"])
    ref = manifest["cycles"][method]
    table = resolve_onsets(scenario_grid(cfg), ref["cycle_start"], ref["period"],
                           cfg.sweep.horizon)
    hit = table[(table["scenario"] == stored["scenario"]) & (table["replica"] == stored["replica"])]
    params, in_axes = program.batched_params(cfg, program.swept_leaf_columns(hit, cfg), dtype)
    one = program.one_row(params, in_axes, 0)
    n = int(round(cfg.sweep.horizon / float(cfg.base_params().dt)))
    return cfg, method, one, n, hit, params, in_axes


def verdict(fell, fall_time) -> str:
    return f"falls at {float(fall_time):.2f} s" if bool(fell) else "walks on"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results_dir", type=Path, help="a rigid-body sweep's output folder")
    ap.add_argument("--row", type=int, default=0, help="row of its results.parquet")
    ap.add_argument("--horizon-c", type=float, help="[s] MuJoCo C's horizon (default the sweep's)")
    ap.add_argument("--x64", action="store_true",
                    help="the float64 half only (the script runs it in a process of its own: "
                    "JAX's dtype is set for a process before the model is built)")
    args = ap.parse_args(argv)

    import jax

    if args.x64:
        jax.config.update("jax_enable_x64", True)
        return float64_half(args)

    from lipmjax import backends
    from lipmjax.core.stepping import Method
    from lipmjax.sweep import program

    mr = importlib.import_module("lipmjax.backends.mjx.rollout")
    out = {}
    cfg, method, one, n, hit, params, in_axes = row_params(args.results_dir, args.row, np.float32)
    stored = __import__("pandas").read_parquet(args.results_dir / "results.parquet").iloc[args.row]
    print(f"row {args.row}: {method}, impulse {stored['impulse']:g} N s, duration "
          f"{stored['duration']:g} s, onset {stored['onset_applied']:.3f} s; stored: "
          f"{verdict(stored['fell'], stored['fall_time'])}", flush=True)
    own = program.rollout_extra(cfg)[1:]  # the sweep's switches (limits, push estimator)
    t = time.time()
    plan = program.DevicePlan((jax.local_devices()[0],), 1, engine="xla")
    fn, shardings, _ = program.compile_chunk_fn(cfg, method, n, in_axes, plan, params, {})
    call = (jax.device_put(params, shardings),)
    if backends.get(cfg.sweep.backend).one_program:
        call += (np.int32(list(cfg.sweep.methods).index(method)),)
    o, _ = jax.device_get(fn(*call))
    out["MJX float32, the sweep's program, a chunk of this row"] = verdict(o.fell[0], o.fall_time[0])
    batch = jax.tree_util.tree_map(lambda leaf: np.asarray(leaf)[None], one)
    run = jax.jit(mr.rollout_batch, static_argnums=(1, 2, 3))
    o, _ = run(batch, Method[method.upper()], n, False, *own)
    out["MJX float32, the method's plain rollout"] = verdict(np.asarray(o.fell)[0],
                                                             np.asarray(o.fall_time)[0])
    n_c = int(round((args.horizon_c or cfg.sweep.horizon) / float(cfg.base_params().dt)))
    _, o, _ = mr.rollout_c(one, Method[method.upper()], n_c, *own)
    out[f"MuJoCo C, the controller float32, {n_c * float(cfg.base_params().dt):g} s"] = verdict(
        np.asarray(o.fell), np.asarray(o.fall_time))
    for name, what in out.items():
        print(f"  {name}: {what}", flush=True)
    import subprocess

    rest = [str(args.results_dir), "--row", str(args.row), "--x64"]
    rest += ["--horizon-c", str(args.horizon_c)] if args.horizon_c else []
    done = subprocess.run([sys.executable, __file__, *rest], check=False)
    print(f"({time.time() - t:.0f} s)")
    return done.returncode


def float64_half(args) -> int:
    """The plain MJX rollout and MuJoCo C, float64 (JAX's x64 on for this process)."""
    import jax

    from lipmjax.core.stepping import Method
    from lipmjax.sweep import program

    mr = importlib.import_module("lipmjax.backends.mjx.rollout")
    cfg, method, one, n, _, _, _ = row_params(args.results_dir, args.row, np.float64)
    own = program.rollout_extra(cfg)[1:]
    run = jax.jit(mr.rollout_batch, static_argnums=(1, 2, 3))
    o, _ = run(jax.tree_util.tree_map(lambda leaf: np.asarray(leaf)[None], one),
               Method[method.upper()], n, False, *own)
    print(f"  MJX float64, the method's plain rollout: "
          f"{verdict(np.asarray(o.fell)[0], np.asarray(o.fall_time)[0])}", flush=True)
    n_c = int(round((args.horizon_c or cfg.sweep.horizon) / float(cfg.base_params().dt)))
    _, o, _ = mr.rollout_c(one, Method[method.upper()], n_c, *own)
    print(f"  MuJoCo C, the controller float64, {n_c * float(cfg.base_params().dt):g} s: "
          f"{verdict(np.asarray(o.fell), np.asarray(o.fall_time))}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
