"""The shared unpushed prefix (``point_mass.shared_prefix``) on and off, A/B in one process.

    python benchmarks/bench_prefix.py --rounds 5 --out benchmarks/results/cpu_prefix.json

Compiles the sweep's own chunk program (``lipmjax.sweep.program.compile_chunk_fn``, the
default sweep's config, lateral pushes with onsets ``--onset`` s) for ``--batch`` scenarios x
``--steps`` ticks on one XLA CPU device per core, once as the sweep runs it (the prefix shared)
and once with ``share_prefix=False``, checks that both give the same bits, then times the two
alternately for ``--rounds`` rounds. Prints per method the scenario-steps/s of each and the
median of the per-round ratios (the ratio is what a shared machine's load moves least).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", nargs="+", default=["previous", "proposed"])
    ap.add_argument("--batch", type=int, default=65536)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--onset", type=float, nargs=2, default=(2.0, 2.85), help="[s] range")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--out")
    args = ap.parse_args()

    from lipmjax.runtime import xla_flags

    xla_flags.use_all_cpu_cores()
    import jax

    from lipmjax.backends import point_mass as pm
    from lipmjax.scenarios.config import load_config
    from lipmjax.sweep import program

    cfg = load_config("sweeps/default.toml", {"sweep.horizon": args.steps * 0.01})
    rng = np.random.default_rng(0)
    b = args.batch
    leaves = {"push.magnitude": rng.uniform(0, 80, b), "push.duration": rng.uniform(0.02, 0.4, b),
              "push.onset": rng.uniform(*args.onset, b), "push.direction": np.full(b, 90.0),
              "push.toward_swing": np.ones(b, bool),
              "initial.com_pos": np.tile(np.asarray(cfg.base_params().initial.com_pos), (b, 1))}
    params, in_axes = program.batched_params(cfg, leaves, np.float32)
    plan = program.DevicePlan(tuple(jax.local_devices()), b)
    shared_rollout = pm.batched_rollout

    def unshared_rollout(*a, **k):
        return shared_rollout(*a, **{**k, "share_prefix": False})

    fns, outs = {}, {}
    for method in args.methods:
        for share in (True, False):
            pm.batched_rollout = shared_rollout if share else unshared_rollout
            try:
                fn, shardings, _ = program.compile_chunk_fn(cfg, method, args.steps, in_axes,
                                                           plan, params, {})
            finally:
                pm.batched_rollout = shared_rollout
            p = jax.device_put(params, shardings)
            outs[method, share] = jax.tree_util.tree_map(np.asarray, fn(p))
            fns[method, share] = (fn, p)
        same = all(np.array_equal(x, y, equal_nan=True) for x, y in
                   zip(jax.tree_util.tree_leaves(outs[method, True]),
                       jax.tree_util.tree_leaves(outs[method, False])))
        if not same:
            print(f"{method}: the shared prefix changed the outputs", file=sys.stderr)
            return 1
    times: dict = {k: [] for k in fns}
    for _ in range(args.rounds):
        for k, (fn, p) in fns.items():
            t0 = time.perf_counter()
            jax.block_until_ready(fn(p))
            times[k].append(time.perf_counter() - t0)
    result = {"date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "host": platform.node(), "python": platform.python_version(),
              "jax": jax.__version__, "devices": len(plan.devices), "command": " ".join(sys.argv),
              "methods": {}}
    print("| method | prefix shared | scenario-steps/s (median) | per round [s] | ratio |")
    print("|---|---|---|---|---|")
    for m in args.methods:
        on, off = np.array(times[m, True]), np.array(times[m, False])
        ratio = float(np.median(off / on))
        result["methods"][m] = {"shared_s": on.tolist(), "unshared_s": off.tolist(),
                                "ratio": ratio, "identical": True}
        for share, t in ((False, off), (True, on)):
            print(f"| {m} | {'yes' if share else 'no'} | {b * args.steps / np.median(t):.3g} | "
                  f"{', '.join(f'{x:.2f}' for x in t)} | {ratio if share else 1.0:.2f} |")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
