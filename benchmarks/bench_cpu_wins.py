"""CPU throughput of the sweep's chunk program under code and XLA-flag variants, A/B in one run.

    python benchmarks/bench_cpu_wins.py --repo /tmp/before --repo . \
        --flags "" "--xla_cpu_prefer_vector_width=512" --rounds 3 --out cpu_wins.json
    python benchmarks/bench_cpu_wins.py --variant /tmp/before:: --variant .:: \
        --variant ".::--xla_cpu_enable_fast_math=true"

Each variant (a checkout ``--repo`` x an ``XLA_FLAGS`` addition ``--flags``) runs in a fresh
child process (XLA reads its flags when the backend starts) that compiles the runner's own chunk
function (``lipmjax.sweep.program.compile_chunk_fn``: the program a sweep runs, its outputs
included) for ``--batch`` scenarios x ``--steps`` ticks on one XLA CPU device per core, and
times ``--repeats`` calls after a warm-up (median). The variants alternate round by round, so
that the load of a shared machine falls on all of them alike. Prints per variant and method the
median over rounds of scenario-steps/s and the ratio to the first variant, and the same per
second of the child's CPU time (``time.process_time``: less moved by other processes' load on a
shared machine than the wall time, though it counts the XLA threads' spinning too).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def child(args) -> dict:
    # the checkout under test may be laid out before the package's layers (lipmjax.sweep.runner
    # held the chunk program, lipmjax.sweep.config the config): import from where it has them
    try:
        from lipmjax.runtime import xla_flags
        from lipmjax.scenarios.config import load_config
        from lipmjax.sweep import program
    except ImportError:
        from lipmjax.sweep.config import load_config  # type: ignore[no-redef]

        from lipmjax import xla_flags  # type: ignore[no-redef]
        from lipmjax.sweep import runner as program  # type: ignore[no-redef]

    xla_flags.use_all_cpu_cores()
    import jax

    cfg = load_config("sweeps/default.toml", {"sweep.horizon": args.steps * 0.01})
    rng = np.random.default_rng(0)
    b = args.batch
    leaves = {"push.magnitude": rng.uniform(0, 80, b), "push.duration": rng.uniform(0.02, 0.4, b),
              "push.onset": rng.uniform(2.0, 2.85, b), "push.direction": np.full(b, 90.0),
              "push.toward_swing": np.ones(b, bool),
              "initial.com_pos": np.tile(np.asarray(cfg.base_params().initial.com_pos), (b, 1))}
    params, in_axes = program.batched_params(cfg, leaves, np.float32)
    plan = program.DevicePlan(tuple(jax.local_devices()), b)
    out = {}
    for method in args.methods:
        t0 = time.perf_counter()
        fn, shardings, _ = program.compile_chunk_fn(cfg, method, args.steps, in_axes, plan,
                                                   params, {})
        compile_s = time.perf_counter() - t0
        p = jax.device_put(params, shardings)
        jax.block_until_ready(fn(p))
        times, cpu = [], []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            jax.block_until_ready(fn(p))
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        run_s, cpu_s = float(np.median(times)), float(np.median(cpu))
        out[method] = {"compile_s": compile_s, "run_s": run_s, "run_s_all": times,
                       "cpu_s": cpu_s, "cpu_s_all": cpu,
                       "scenario_steps_per_s": b * args.steps / run_s,
                       "scenario_steps_per_cpu_s": b * args.steps / cpu_s}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repo", action="append", type=Path, help="checkout (repeat); default .")
    ap.add_argument("--flags", nargs="+", default=[""], help="XLA_FLAGS additions (variants)")
    ap.add_argument("--variant", action="append", default=[],
                    help="REPO::FLAGS, one variant (instead of every --repo x --flags)")
    ap.add_argument("--methods", nargs="+", default=["previous", "proposed"])
    ap.add_argument("--batch", type=int, default=65536)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args)))
        return 0
    import jax

    repos = [r.resolve() for r in (args.repo or [Path(".")])]
    variants = ([(Path(v.split("::", 1)[0]).resolve(), v.split("::", 1)[1]) for v in args.variant]
                or [(r, f) for r in repos for f in args.flags])
    runs = {i: [] for i in range(len(variants))}
    me = Path(__file__).resolve()
    for _ in range(args.rounds):
        for i, (repo, flags) in enumerate(variants):
            env = dict(os.environ, PYTHONPATH=str(repo), JAX_PLATFORMS="cpu",
                       XLA_FLAGS=f"{os.environ.get('XLA_FLAGS', '')} {flags}".strip())
            env.pop("JAX_COMPILATION_CACHE_DIR", None)  # each variant compiles its own
            cmd = [sys.executable, str(me), "--child", "--batch", str(args.batch), "--steps",
                   str(args.steps), "--repeats", str(args.repeats), "--methods", *args.methods]
            res = subprocess.run(cmd, cwd=repo, env=env, capture_output=True, text=True)
            if res.returncode:
                print(res.stderr[-3000:], file=sys.stderr)
                return 1
            runs[i].append(json.loads(res.stdout.strip().splitlines()[-1]))
            print(f"round {len(runs[i])}, {repo.name} {flags or '(default)'}: " + ", ".join(
                f"{m} {r['scenario_steps_per_s']:.3g} ({r['scenario_steps_per_cpu_s']:.3g} per "
                "CPU second)" for m, r in runs[i][-1].items()), file=sys.stderr, flush=True)
    result = {"date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "host": platform.node(), "cpu_count": os.cpu_count(),
              "python": platform.python_version(), "jax": jax.__version__,
              "command": " ".join(sys.argv), "variants": []}
    base = {}
    cpu_base: dict = {}
    print(f"| variant (repo, XLA_FLAGS) | method | scenario-steps/s (median of {args.rounds}) "
          "| per round | ratio | per CPU second (median) | ratio |")
    print("|---|---|---|---|---|---|---|")
    for i, (repo, flags) in enumerate(variants):
        for m in args.methods:
            rates = [r[m]["scenario_steps_per_s"] for r in runs[i]]
            cpu_rates = [r[m]["scenario_steps_per_cpu_s"] for r in runs[i]]
            med, cpu_med = float(np.median(rates)), float(np.median(cpu_rates))
            base.setdefault(m, med)
            cpu_base.setdefault(m, cpu_med)
            result["variants"].append({"repo": str(repo), "flags": flags, "method": m,
                                       "rates": rates, "median": med,
                                       "ratio": med / base[m], "cpu_rates": cpu_rates,
                                       "cpu_median": cpu_med, "cpu_ratio": cpu_med / cpu_base[m]})
            print(f"| {repo.name} {flags or '(default)'} | {m} | {med:.3g} | "
                  f"{', '.join(f'{x:.3g}' for x in rates)} | {med / base[m]:.2f} | "
                  f"{cpu_med:.3g} | {cpu_med / cpu_base[m]:.2f} |")
    if args.out:
        args.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
