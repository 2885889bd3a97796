"""Which recoveries change when the robot's limits are on (``MjxParams.with_limits()``: joint
ranges, effort limits, LEG_COLLISION), and whether MJX still agrees with MuJoCo C with them on.

    python benchmarks/mjx_limits.py --pushes 64 --out mjx_limits.json            # MuJoCo C only
    python benchmarks/mjx_limits.py --pushes 256 --mjx --out mjx_limits_256.json  # + MJX labels

Pushes: random lateral pushes toward the swing foot, impulse U(0, --max-impulse) N s, duration
from (0.05, 0.1, 0.2, 0.3) s (magnitude = impulse / duration), onset U(--onset) s, drawn with
``--seed`` (the ranges of sweeps/mjx_paper.toml); both methods, both
landing rules (``landing.target``, alternating over the pushes). Every push runs on the same
controller closed-loop on MuJoCo C (:func:`lipmjax.backends.mjx.rollout_c`) with the limits off and on;
reported: the label changes, the criteria, the peak servo torque (at the tick starts) and the
joint angles' range with the limits off. ``--mjx`` also runs the pushes in MJX with the limits
on (:func:`lipmjax.backends.mjx.rollout_methods`, batches of ``--mjx-batch``) and compares its labels
with MuJoCo C's. Prints markdown; writes JSON (command, versions, date) to ``--out``.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import platform
import sys
import time

import numpy as np

DURATIONS = (0.05, 0.1, 0.2, 0.3)  # [s]
JOINTS = ("hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")


def pushes(n: int, seed: int, max_impulse: float, onset: tuple[float, float]) -> list[dict]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        impulse, duration = rng.uniform(0.0, max_impulse), rng.choice(DURATIONS)
        out.append({"magnitude": float(impulse / duration), "duration": float(duration),
                    "onset": float(rng.uniform(*onset)), "target": ("icp", "regulator_zmp")[i % 2]})
    return out


def params_of(push: dict):
    from lipmjax.core.params import LandingTarget, Params

    p = Params()
    target = int(LandingTarget[push["target"].upper()])
    p = p.replace(push=p.push.replace(magnitude=push["magnitude"], duration=push["duration"],
                                      onset=push["onset"], direction=90.0, toward_swing=True),
                  landing=p.landing.replace(target=target))
    return p


def c_run(p, method, n_ticks, mparams) -> dict:
    from lipmjax.backends import mjx as mb
    from lipmjax.core.outcome import Criterion
    from lipmjax.core.params import as_arrays

    _, o, tr = mb.rollout_c(as_arrays(p), method, n_ticks, as_arrays(mparams))
    q, qd = np.asarray(tr.qpos[:, 7:], float), np.asarray(tr.qvel[:, 6:], float)
    kp, kv = np.tile(np.asarray(mparams.kp, float), 2), np.tile(np.asarray(mparams.kv, float), 2)
    tau = kp * (np.asarray(tr.ctrl[:, 0], float) - q) - kv * qd  # at the start of each tick
    alive = ~np.asarray(tr.base.fell)
    return {"fell": bool(o.fell), "criterion": Criterion(int(o.criterion)).name.lower(),
            "steps": int(o.steps),
            "torque_peak": np.abs(tau[alive]).reshape(-1, 2, 5).max((0, 1)).tolist(),
            "q_min": q[alive].reshape(-1, 2, 5).min(0).tolist(),
            "q_max": q[alive].reshape(-1, 2, 5).max(0).tolist()}


def mjx_labels(ps: list, methods: tuple, n_ticks: int, mparams, batch: int) -> np.ndarray:
    """fell of every push (rows) and method (columns) in MJX, batches of ``batch`` pushes."""
    import jax

    from lipmjax.backends import mjx as mb
    from lipmjax.core.params import as_arrays, stack

    run = jax.jit(mb.rollout_methods, static_argnums=(1, 2, 3))
    mp = as_arrays(mparams)
    out = []
    for start in range(0, len(ps), batch):
        rows = ps[start:start + batch]
        rows = rows + [rows[-1]] * (batch - len(rows))  # one shape: one compilation
        o, _ = run(stack(rows), methods, n_ticks, False, mp)
        out.append(np.asarray(o.fell).T[:len(ps) - start])
    return np.concatenate(out)


def _print_changes(rows, methods, args) -> None:
    """The limits-off vs limits-on tables (markdown)."""
    print(f"\n{args.pushes} lateral toward-swing pushes x {len(methods)} methods, "
          f"{args.horizon:g} s, MuJoCo C closed loop, limits off -> on\n")
    print("| method | landing rule | pushes | no-fall off | no-fall on | stand -> fall | "
          "fall -> stand | criteria with limits on |")
    print("|---|---|---|---|---|---|---|---|")
    for method in methods:
        for target in ("icp", "regulator_zmp"):
            sel = [r for r in rows if r["method"] == method and r["target"] == target]
            off_ok = sum(not r["off"]["fell"] for r in sel)
            on_ok = sum(not r["on"]["fell"] for r in sel)
            lost = sum(not r["off"]["fell"] and r["on"]["fell"] for r in sel)
            won = sum(r["off"]["fell"] and not r["on"]["fell"] for r in sel)
            crit = {}
            for r in sel:
                if r["on"]["fell"]:
                    crit[r["on"]["criterion"]] = crit.get(r["on"]["criterion"], 0) + 1
            print(f"| {method} | {target} | {len(sel)} | {off_ok} | {on_ok} | {lost} | {won} | "
                  f"{', '.join(f'{k} {v}' for k, v in sorted(crit.items()))} |")
    stood = [r for r in rows if not r["off"]["fell"]]
    if stood:
        peak = np.max([r["off"]["torque_peak"] for r in stood], 0)
        lo = np.min([r["off"]["q_min"] for r in stood], 0)
        hi = np.max([r["off"]["q_max"] for r in stood], 0)
        print("\nLimits off, pushes that stood: peak servo torque [N m] and joint angles [rad] "
              "(left leg; right leg)\n")
        print("| joint | peak torque | min angle | max angle |\n|---|---|---|---|")
        for j, name in enumerate(JOINTS):
            print(f"| {name} | {peak[j]:.2f} | {lo[0][j]:.2f}; {lo[1][j]:.2f} | "
                  f"{hi[0][j]:.2f}; {hi[1][j]:.2f} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pushes", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-impulse", type=float, default=3.75, help="[N s]")
    ap.add_argument("--onset", type=float, nargs=2, default=(2.0, 2.9), help="[s] range")
    ap.add_argument("--horizon", type=float, default=4.5, help="[s]")
    ap.add_argument("--mjx", action="store_true", help="also MJX labels with the limits on")
    ap.add_argument("--mjx-batch", type=int, default=32)
    ap.add_argument("--on-only", action="store_true",
                    help="MuJoCo C with the limits on only (for the MJX check; no comparison)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    from lipmjax.runtime.xla_flags import avoid_mjx_cpu_deadlock

    avoid_mjx_cpu_deadlock()  # before JAX initialises (docs/mjx.md)
    import jax
    import mujoco

    from lipmjax.backends import mjx as mb

    methods = ("previous", "proposed")
    n_ticks = int(round(args.horizon / 0.01))
    ps = pushes(args.pushes, args.seed, args.max_impulse, tuple(args.onset))
    params = [params_of(x) for x in ps]
    off, on = mb.MjxParams(), mb.MjxParams().with_limits()
    rows = []
    t0 = time.perf_counter()
    for x, p in zip(ps, params):
        for method in methods:
            r = {**x, "method": method, "on": c_run(p, method, n_ticks, on)}
            if not args.on_only:
                r["off"] = c_run(p, method, n_ticks, off)
            rows.append(r)
            print(json.dumps(r), file=sys.stderr, flush=True)  # progress, and kept if killed
    c_s = time.perf_counter() - t0
    print(f"MuJoCo C closed loops: {len(rows) * (1 if args.on_only else 2)} in {c_s:.0f} s",
          file=sys.stderr)
    mjx_s = None
    if args.mjx:
        t0 = time.perf_counter()
        fell = mjx_labels(params, methods, n_ticks, on, args.mjx_batch)
        mjx_s = time.perf_counter() - t0
        for r in rows:
            i = ps.index({k: r[k] for k in ("magnitude", "duration", "onset", "target")})
            r["mjx_on_fell"] = bool(fell[i, methods.index(r["method"])])

    if not args.on_only:
        _print_changes(rows, methods, args)
    if args.mjx:
        agree = np.mean([r["mjx_on_fell"] == r["on"]["fell"] for r in rows])
        print(f"\nMJX vs MuJoCo C labels with the limits on: {100 * agree:.1f} % agree "
              f"({len(rows)} rollouts; MJX {mjx_s:.0f} s incl. compilation)")
    if args.out:
        meta = {"command": " ".join([sys.executable] + sys.argv), "date": time.strftime("%F %T"),
                "machine": platform.platform(), "python": platform.python_version(),
                "jax": jax.__version__, "mujoco": mujoco.__version__,
                "mujoco_mjx": importlib.metadata.version("mujoco-mjx"), "c_s": c_s,
                "mjx_s": mjx_s}
        with open(args.out, "w") as f:
            json.dump({"meta": meta, "args": vars(args), "rows": rows}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
