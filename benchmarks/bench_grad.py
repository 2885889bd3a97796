"""Gradient throughput of the smooth fall margin (lipmjax/backends/margin.py, docs/tune.md): forward only
(the hard rollout, and the margin rollout) against forward + backward (``jax.value_and_grad`` of
the mean margin over a batch of pushes with respect to gains), compile time apart.

    python benchmarks/bench_grad.py --method proposed --batches 64 256 1024 --horizon 4 \
        --out benchmarks/results/grad_cpu.json

Prints one JSON object (device name and kind, versions, command, date, one row per
(mode, batch)): rollouts/s and, for the gradient, gradient evaluations/s (one evaluation = the
gradient of the mean over the whole batch). Run it as it is on a GPU host to fill in the GPU
line of BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

GAINS = {"proposed": ("proposed.k_p", "proposed.b", "proposed.c", "proposed.k_d"),
         "previous": ("previous.kp", "previous.kd")}


def _batch(batch: int, seed: int = 0):
    import jax
    import jax.numpy as jnp

    from lipmjax.core.params import Params, as_arrays

    rng = np.random.default_rng(seed)
    base = as_arrays(Params())
    push = base.push.replace(
        magnitude=jnp.asarray(rng.uniform(5, 60, batch), jnp.float32),
        duration=jnp.asarray(rng.uniform(0.05, 0.3, batch), jnp.float32),
        onset=jnp.asarray(rng.uniform(2.0, 2.85, batch), jnp.float32),
        toward_swing=jnp.ones(batch, bool))
    axes = jax.tree_util.tree_map(lambda _: None, base)
    axes = axes.replace(push=axes.push.replace(magnitude=0, duration=0, onset=0, toward_swing=0))
    return base.replace(push=push), axes


def _time(fn, args, repeats):
    import jax

    t = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - t
    jax.block_until_ready(compiled(*args))
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        runs.append(time.perf_counter() - t)
    return compile_s, float(np.median(runs))


def bench(method: str, batch: int, horizon: float, repeats: int, checkpoint: bool) -> list[dict]:
    import jax
    import jax.numpy as jnp

    from lipmjax.backends.point_mass import rollout
    from lipmjax.core.params import Params, iter_leaves
    from lipmjax.methods import Method
    from lipmjax.tune import objective as ob

    m, names = Method[method], GAINS[method]
    params, axes = _batch(batch)
    n = int(round(horizon / float(params.dt)))
    defaults = dict(iter_leaves(Params()))
    x = jnp.asarray([float(defaults[k]) for k in names], jnp.float32)

    def hard(p):
        return jax.vmap(lambda q: rollout(q, m, n)[1], in_axes=(axes,))(p)

    def fwd_margin(v, p):
        return ob.margins(v, p, axes, names, m, n, checkpoint=checkpoint).margin

    def grad(v, p):
        def f(v):
            return jnp.mean(ob.margins(v, p, axes, names, m, n, checkpoint=checkpoint).margin)

        return jax.value_and_grad(f)(v)

    rows = []
    for mode, fn, args in (("forward_hard", hard, (params,)),
                           ("forward_margin", fwd_margin, (x, params)),
                           ("forward_backward", grad, (x, params))):
        compile_s, run_s = _time(fn, args, repeats)
        rows.append({"method": method, "mode": mode, "batch": batch, "horizon": horizon,
                     "ticks": n, "checkpoint": checkpoint, "compile_s": round(compile_s, 3),
                     "run_s": run_s, "rollouts_per_s": batch / run_s,
                     "grad_evals_per_s": (1.0 / run_s) if mode == "forward_backward" else None})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", choices=sorted(GAINS), default="proposed")
    ap.add_argument("--batches", type=int, nargs="+", default=[64, 256, 1024])
    ap.add_argument("--horizon", type=float, default=4.0, help="[s] simulated time per push")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-checkpoint", action="store_true", help="no jax.checkpoint on the tick")
    ap.add_argument("--out", help="also write the JSON here")
    args = ap.parse_args(argv)

    import jax

    rows = []
    for b in args.batches:
        rows += bench(args.method, b, args.horizon, args.repeats, not args.no_checkpoint)
    dev = jax.devices()[0]
    out = {"device": str(dev), "device_kind": dev.device_kind, "platform": dev.platform,
           "n_devices": jax.device_count(), "machine": platform.processor() or platform.machine(),
           "python": sys.version.split()[0], "jax": jax.__version__,
           "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
           "command": " ".join(["python", "benchmarks/bench_grad.py", *(argv or sys.argv[1:])]),
           "rows": rows}
    text = json.dumps(out, indent=1)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
