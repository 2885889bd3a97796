"""Point-mass sweep throughput: scenario-steps per second of jit(vmap(rollout)) at several
batch sizes, compile time apart, peak memory, and the vectorised NumPy baseline in the same run.

    python benchmarks/bench_sweep.py --batches 1000 10000 100000 --numpy-batches 1000 10000 \
        --steps 400 --out bench.json

Prints a markdown table; writes JSON with machine, versions, command and date.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np


def _pushes(batch: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    return {
        "magnitude": rng.uniform(0, 60, batch), "duration": rng.uniform(0.02, 0.3, batch),
        "onset": rng.uniform(1.0, 2.0, batch), "direction": np.full(batch, 90.0),
        "toward_swing": np.ones(batch, bool),
    }


def bench_jax(method: str, batch: int, steps: int, repeats: int, unroll: int = 1,
              engine: str = "xla", block: int | None = None, warps: int | None = None) -> dict:
    import jax
    import jax.numpy as jnp

    from lipmjax.backends.point_mass import batched_rollout, default_block, rollout
    from lipmjax.core.controller import Method
    from lipmjax.core.params import Params, as_arrays

    base = as_arrays(Params())
    p = _pushes(batch)
    push = base.push.replace(**{k: jnp.asarray(v, bool if k == "toward_swing" else jnp.float32)
                                for k, v in p.items()})
    params = base.replace(push=push)
    axes = jax.tree_util.tree_map(lambda _: None, base).replace(
        push=jax.tree_util.tree_map(lambda _: 0, push))

    def one(prm):
        # the whole outcome, as a sweep returns it (returning only `fell` would let XLA drop
        # the metrics' work)
        return rollout(prm, Method[method.upper()], steps, unroll=unroll)[1]

    # the scenario axis sharded over every local device (one per core with --cpu-devices), as
    # the sweep runner does
    mesh = jax.sharding.Mesh(np.array(jax.devices()), ("scenario",))
    spec = {0: jax.sharding.PartitionSpec("scenario"), None: jax.sharding.PartitionSpec()}
    shardings = jax.tree_util.tree_map(lambda a: jax.sharding.NamedSharding(mesh, spec[a]), axes,
                                       is_leaf=lambda a: a is None)
    params = jax.device_put(params, shardings)
    if engine == "xla" and unroll != 1:  # the plain vmap of lax.scan(unroll=k), no blocks
        block = None
        fn = jax.jit(jax.vmap(one, in_axes=(axes,)), in_shardings=(shardings,))
    else:  # per device, as the sweep runner does: one kernel (triton) or blocks (xla)
        block = None if block == -1 else (block or default_block(engine, jax.devices()[0].platform))
        specs = jax.tree_util.tree_map(lambda a: spec[a], axes, is_leaf=lambda a: a is None)
        fn = jax.jit(jax.shard_map(
            lambda prm: batched_rollout(prm, axes, Method[method.upper()], steps, engine,
                                        block=block, num_warps=warps)[1],
            mesh=mesh, in_specs=(specs,), out_specs=spec[0], check_vma=False),
            in_shardings=(shardings,))
    t0 = time.perf_counter()
    compiled = fn.lower(params).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(params))  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(params))
        times.append(time.perf_counter() - t0)
    run_s = float(np.median(times))
    dev = jax.devices()[0]
    mem = None
    try:
        mem = dev.memory_stats().get("peak_bytes_in_use")
    except Exception:  # noqa: BLE001
        pass
    return {"impl": "jax", "engine": engine, "block": block, "warps": warps,
            "method": method, "batch": batch, "steps": steps, "unroll": unroll,
            "compile_s": compile_s, "run_s": run_s, "run_s_all": times,
            "scenario_steps_per_s": batch * steps / run_s, "device_peak_bytes": mem,
            "host_maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def bench_numpy(method: str, batch: int, steps: int) -> dict:
    from lipmjax.core.params import Params

    if __package__:  # imported as benchmarks.bench_sweep
        from benchmarks.numpy_rollout import numpy_rollout
    else:  # run as a script: benchmarks/ is sys.path[0]
        from numpy_rollout import numpy_rollout

    t0 = time.perf_counter()
    numpy_rollout(Params(), method, steps, _pushes(batch), dtype=np.float32)
    run_s = time.perf_counter() - t0
    return {"impl": "numpy", "method": method, "batch": batch, "steps": steps, "run_s": run_s,
            "scenario_steps_per_s": batch * steps / run_s}


def versions() -> dict:
    import jax
    import jaxlib

    return {"python": platform.python_version(), "jax": jax.__version__,
            "jaxlib": jaxlib.__version__, "numpy": np.__version__}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--numpy-batches", type=int, nargs="*", default=[1000, 10000])
    ap.add_argument("--methods", nargs="+", default=["previous", "proposed"])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--unroll", type=int, nargs="+", default=[1],
                    help="xla engine: lax.scan unroll values (k > 1: one vmap, no blocks)")
    ap.add_argument("--engines", nargs="+", default=["xla"], choices=["xla", "triton"],
                    help="rollout engines (lipmjax.backends.point_mass.batched_rollout); triton: CUDA only")
    ap.add_argument("--blocks", type=int, nargs="+", default=[0],
                    help="scenarios per block: per Triton program, or per lax.map step of the xla "
                         "engine (0: lipmjax.backends.point_mass.default_block for the platform; -1: xla "
                         "without blocks, one vmap)")
    ap.add_argument("--warps", type=int, nargs="+", default=[0],
                    help="triton engine: warps per program (0: lipmjax.backends.kernel's default)")
    ap.add_argument("--cpu-devices", type=int, default=0,
                    help="XLA CPU devices to shard over (0: as JAX starts, one)")
    ap.add_argument("--out", help="JSON file for the results")
    args = ap.parse_args()
    if args.cpu_devices:
        import os

        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_"
                                   f"device_count={args.cpu_devices}").strip()

    import jax

    rows = []
    for method in args.methods:
        for b in args.batches:
            for engine in args.engines:
                knobs = ([(u, bl, None) for u in args.unroll for bl in args.blocks]
                         if engine == "xla" else
                         [(1, bl, w or None) for bl in args.blocks for w in args.warps])
                for u, bl, w in knobs:
                    rows.append(bench_jax(method, b, args.steps, args.repeats, u, engine, bl, w))
                    print(json.dumps(rows[-1]), flush=True)
        for b in args.numpy_batches:
            rows.append(bench_numpy(method, b, args.steps))
            print(json.dumps(rows[-1]), flush=True)
    dev = jax.devices()[0]
    info = {"date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "command": " ".join(sys.argv),
            "machine": platform.node(), "processor": platform.processor(),
            "device": f"{dev.platform}: {dev.device_kind} x{len(jax.devices())}",
            "versions": versions(), "rows": rows}
    print("\n| impl | method | batch | steps | unroll, block (x warps) | compile [s] | run [s] "
          "| scenario-steps/s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        c = f"{r['compile_s']:.2f}" if "compile_s" in r else "-"
        impl = r["impl"] if r["impl"] == "numpy" else f"jax {r['engine']}"
        knob = "-"
        if r["impl"] != "numpy":
            knob = f"{r['unroll']}, {r['block'] or 'none'}"
            if r["engine"] == "triton":
                knob = f"{r['block']} x {r['warps'] or 'default'}"
        print(f"| {impl} | {r['method']} | {r['batch']:,} | {r['steps']} | {knob} | "
              f"{c} | {r['run_s']:.3f} | {r['scenario_steps_per_s']:.3g} |")
    if args.out:
        Path(args.out).write_text(json.dumps(info, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
