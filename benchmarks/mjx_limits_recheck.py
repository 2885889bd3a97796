"""MuJoCo C again, with a changed solver, on the rows of a ``mjx_limits.py --mjx --out`` file:
every row where MJX and MuJoCo C disagreed with the limits on, and as many agreeing rows drawn
at random (``--seed``). Does C's own label move when its solve changes, and does it move to
MJX's?

    python benchmarks/mjx_limits_recheck.py /tmp/lim_it4.json --iterations 16 \\
        --out benchmarks/results/cpu_mjx_limits_recheck.json

Prints, for the disagreeing and for the agreeing rows, how many C labels changed and how many
now equal MJX's; writes the rows with ``c_recheck`` (the new C run) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from benchmarks.mjx_limits import LIMIT_PARTS, c_run, limits_on, params_of


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rows", help="an mjx_limits.py --mjx --out file (its rows have 'on' and "
                    "'mjx_on_fell')")
    ap.add_argument("--iterations", type=int, default=None)
    ap.add_argument("--ls-iterations", type=int, default=None)
    ap.add_argument("--timestep-substeps", type=int, default=None,
                    help="physics steps per control tick (default: MjxParams' 4)")
    ap.add_argument("--limits", nargs="+", choices=LIMIT_PARTS, default=list(LIMIT_PARTS),
                    help="the parts of the limits on in the new C runs (default: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out")
    args = ap.parse_args(argv)
    from lipmjax.runtime.xla_flags import avoid_mjx_cpu_deadlock

    avoid_mjx_cpu_deadlock()
    from lipmjax.backends import mjx as mb

    with open(args.rows) as f:
        src = json.load(f)
    rows, horizon = src["rows"], src["args"]["horizon"]
    n_ticks = int(round(horizon / 0.01))
    bad = [r for r in rows if r["mjx_on_fell"] != r["on"]["fell"]]
    good = [r for r in rows if r["mjx_on_fell"] == r["on"]["fell"]]
    rng = np.random.default_rng(args.seed)
    good = [good[i] for i in sorted(rng.choice(len(good), min(len(bad), len(good)),
                                               replace=False))]
    mp = mb.MjxParams(solver_iterations=args.iterations, ls_iterations=args.ls_iterations)
    if args.timestep_substeps:
        mp = mp.replace(substeps=args.timestep_substeps)
    on = limits_on(mp, args.limits)
    t0 = time.perf_counter()
    for r in bad + good:
        p = params_of({"magnitude": r["magnitude"], "duration": r["duration"],
                       "onset": r["onset_by_method"][r["method"]], "target": r["target"]})
        r["c_recheck"] = c_run(p, r["method"], n_ticks, on)
        print(json.dumps({k: r[k] for k in ("scenario", "method")} | {
            "c": r["on"]["fell"], "mjx": r["mjx_on_fell"], "c_recheck": r["c_recheck"]["fell"]}),
            file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0
    out = {}
    for name, sel in (("disagreeing", bad), ("agreeing", good)):
        moved = sum(r["c_recheck"]["fell"] != r["on"]["fell"] for r in sel)
        to_mjx = sum(r["c_recheck"]["fell"] == r["mjx_on_fell"] for r in sel)
        out[name] = {"rows": len(sel), "c_label_changed": moved, "c_recheck_equals_mjx": to_mjx}
        print(f"{name}: {len(sel)} rows, C's label changed in {moved}, the new C label equals "
              f"MJX's in {to_mjx}")
    print(f"{len(bad) + len(good)} C closed loops in {wall:.0f} s")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"argv": sys.argv, "date": time.strftime("%F %T"), "wall_s": wall,
                       "summary": out, "rows": bad + good}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
