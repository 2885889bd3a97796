"""Where a vmapped point-mass rollout spends its time: per-fused-kernel totals from a
jax.profiler trace (CPU thunks or GPU kernels), for one method and batch.

    python benchmarks/profile_rollout.py --method proposed --batch 1000000 --steps 400
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import shutil
import tempfile
import time

import jax
import jax.numpy as jnp

from lipmjax.backends.point_mass import rollout
from lipmjax.core.controller import Method
from lipmjax.core.params import Params, as_arrays


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="proposed")
    ap.add_argument("--batch", type=int, default=16384)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--top", type=int, default=15)
    args = ap.parse_args()
    base = as_arrays(Params())
    mags = jnp.linspace(0.0, 60.0, args.batch)

    def run(m):
        p = base.replace(
            push=base.push.replace(
                magnitude=m,
                duration=jnp.float32(0.1),
                onset=jnp.float32(1.0),
                toward_swing=jnp.array(True),
            )
        )
        return rollout(p, Method[args.method.upper()], args.steps)[1]

    f = jax.jit(jax.vmap(run))
    jax.block_until_ready(f(mags))
    t0 = time.perf_counter()
    jax.block_until_ready(f(mags + 1e-3))
    wall = time.perf_counter() - t0
    tmp = tempfile.mkdtemp()
    jax.profiler.start_trace(tmp)
    jax.block_until_ready(f(mags + 2e-3))
    jax.profiler.stop_trace()
    trace = json.load(gzip.open(glob.glob(f"{tmp}/plugins/profile/*/*.trace.json.gz")[0]))
    shutil.rmtree(tmp, ignore_errors=True)
    tot, cnt = collections.Counter(), collections.Counter()
    for e in trace["traceEvents"]:
        if e.get("ph") == "X" and not e["name"].startswith("end:"):  # XLA CPU's end markers
            tot[e["name"]] += e["dur"]
            cnt[e["name"]] += 1
    per_step = {k: v for k, v in tot.items() if cnt[k] == args.steps}
    s = sum(per_step.values())
    print(
        f"{args.method} batch {args.batch}: {args.batch * args.steps / wall:.3g} scenario-steps/s "
        f"(untraced); {len(per_step)} ops run once per tick, {s / 1e3 / args.steps:.3f} ms per tick"
    )
    for k, v in sorted(per_step.items(), key=lambda kv: -kv[1])[: args.top]:
        print(f"  {v / 1e3 / args.steps:8.4f} ms/tick {100 * v / s:5.1f}%  {k[:80]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
