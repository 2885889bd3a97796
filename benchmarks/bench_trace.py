"""Tracing and compiling a batched rollout: ``vmap`` of the scan (the plain definition) against
the scan of a vmapped tick (what lipmjax runs: ``lipmjax.backends.point_mass.batched_rollout``'s XLA
engine, ``lipmjax.backends.mjx.rollout_methods``), in one process, each form timed on its own programs.

    python benchmarks/bench_trace.py                    # point mass: 4096 pushes, 600 ticks
    python benchmarks/bench_trace.py --mjx              # also the MJX test batch (4 rows x 2
                                                        # methods, 350 ticks): about 2 minutes
    python benchmarks/bench_trace.py --compile          # also XLA's compile time of each

Prints JSON: per case and form the seconds of tracing and lowering (``jit(...).lower``) and,
with ``--compile``, of compiling; and whether both forms give equal outputs (point mass:
labels exactly, floats to 1e-5; MJX: every leaf bit for bit).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _time(fn, args, compile_too: bool) -> tuple[dict, object]:
    t0 = time.perf_counter()
    lowered = fn.lower(*args)
    out = {"trace_lower_s": round(time.perf_counter() - t0, 2)}
    compiled = None
    if compile_too:
        t0 = time.perf_counter()
        compiled = lowered.compile()
        out["compile_s"] = round(time.perf_counter() - t0, 2)
    return out, compiled


def point_mass(batch: int, steps: int, compile_too: bool) -> dict:
    import jax

    from benchmarks.check_engines import lateral_pushes
    from lipmjax.backends.point_mass import batched_rollout, rollout
    from lipmjax.methods import Method

    params, axes = lateral_pushes(batch)
    res = {}
    for name in ("previous", "proposed"):
        m = Method[name]
        plain = jax.jit(lambda p, m=m: jax.vmap(lambda q: rollout(q, m, steps)[1],
                                                in_axes=(axes,))(p))
        scanned = jax.jit(lambda p, m=m: batched_rollout(p, axes, m, steps, "xla",
                                                         block=None)[1])
        row, outs = {}, []
        for form, fn in (("vmap_of_scan", plain), ("scan_of_vmapped_tick", scanned)):
            row[form], compiled = _time(fn, (params,), compile_too)
            if compiled is not None:
                outs.append(jax.tree_util.tree_map(np.asarray, compiled(params)))
        if outs:
            a, b = outs
            row["labels_equal"] = all(np.array_equal(getattr(a, k), getattr(b, k))
                                      for k in ("fell", "criterion", "steps", "regained"))
            row["peak_icp_out_max_diff"] = float(np.max(np.abs(a.peak_icp_out - b.peak_icp_out)))
        res[name] = row
    return res


def mjx_batch(compile_too: bool) -> dict:
    from lipmjax.runtime.xla_flags import avoid_mjx_cpu_deadlock

    avoid_mjx_cpu_deadlock()
    import jax

    from lipmjax.backends import mjx
    from lipmjax.core import stepping
    from lipmjax.core.params import Params, as_arrays, stack

    base = Params()
    rows = stack([base.replace(push=base.push.replace(magnitude=m, duration=0.1, onset=0.5,
                                                      toward_swing=True))
                  for m in (0.0, 10.0, 40.0, 80.0)])
    mparams = as_arrays(mjx.MjxParams())
    methods, steps = ("previous", "proposed"), 350

    def plain(p, mp):  # vmap of the whole rollout (its scans), one row per (method, push)
        k, n = len(methods), 4
        both = jax.tree_util.tree_map(lambda x: jax.numpy.concatenate([x] * k), p)
        index = jax.numpy.repeat(jax.numpy.arange(k), n)
        out = jax.vmap(lambda q, i: mjx.rollout(q, stepping.switch(methods, i), steps, True,
                                                mp)[1:])(both, index)
        return jax.tree_util.tree_map(lambda x: x.reshape(k, n, *x.shape[1:]), out)

    scanned = jax.jit(lambda p, mp: mjx.rollout_methods(p, methods, steps, True, mp))
    res, outs = {}, []
    for form, fn in (("vmap_of_scan", jax.jit(plain)), ("scan_of_vmapped_tick", scanned)):
        res[form], compiled = _time(fn, (rows, mparams), compile_too)
        if compiled is not None:
            outs.append([np.asarray(x) for x in jax.tree_util.tree_leaves(compiled(rows, mparams))])
    if outs:
        res["bit_identical"] = all(np.array_equal(x, y, equal_nan=True) for x, y in zip(*outs))
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--mjx", action="store_true", help="also the MJX test batch")
    ap.add_argument("--compile", action="store_true", help="also compile (and compare outputs)")
    ap.add_argument("--out", type=Path, help="write the JSON here as well")
    args = ap.parse_args(argv)
    import jax

    res = {"jax": jax.__version__, "device": str(jax.devices()[0]),
           "point_mass": point_mass(args.batch, args.steps, args.compile)}
    if args.mjx:
        res["mjx"] = mjx_batch(args.compile)
    text = json.dumps(res, indent=1)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
