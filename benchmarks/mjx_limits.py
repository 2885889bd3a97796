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

``--from-sweep DIR`` draws the pushes instead from a sweep folder's table (``--pushes`` of its
scenarios at random, ``--seed``; each with its own landing rule, the horizon the sweep's), e.g.
``results/mjx_paper``; ``--labels DIR ...`` then compares MuJoCo C's labels with the MJX labels
that rigid-body sweeps of the same pushes stored (a ``sweep.limits = true`` folder against the
limits-on C runs, any other against the limits-off ones), row by row on (scenario, method), and
``--c-rows FILE`` reuses the MuJoCo C runs of an earlier ``--out`` file of the same pushes
(``--on-only`` / ``--off-only``: C runs of one side only; the other side's check is the
baseline: how often MJX and C part on those pushes without the limits):

    python benchmarks/mjx_limits.py --from-sweep results/mjx_paper --pushes 256 \
        --labels results/mjx_paper --out mjx_limits_sweep.json
    python benchmarks/mjx_limits.py --from-sweep results/mjx_paper --pushes 256 \
        --c-rows mjx_limits_sweep.json --labels results/mjx_paper results/mjx_paper_limits

``--mjx`` with ``--from-sweep`` runs MJX itself (each method at its own onset, the limits on)
instead of reading a sweep's labels. ``--iterations`` / ``--ls-iterations`` set the Newton
solver's iterations of both engines (``MjxParams.solver_iterations``; ``--c-rows`` must have
been run with the same), ``--mjx-iterations`` those of MJX alone (is a disagreement MJX's
unconverged solve?); ``--limits`` the parts of the limits that are on (joint ranges, effort
limits, the legs' collision; all by default), ``--mjx-limits`` those of MJX alone (which part
moves MJX's labels?); ``--x64`` runs MJX in float64:

    python benchmarks/mjx_limits.py --from-sweep results/mjx_paper --pushes 128 --on-only \
        --c-rows c256.json --mjx --mjx-batch 128 --mjx-iterations 16 --out mjx16.json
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


# relative tolerance when a --labels sweep's push is checked against the drawn one: both come
# from the same float64 table values (a Parquet round trip), so any difference is a wrong folder
PUSH_RTOL = 1e-9


def sweep_pushes(folder: str, n: int, seed: int) -> tuple[list[dict], float]:
    """``n`` scenarios of a sweep folder drawn at random without replacement (``seed``): their
    pushes (as :func:`pushes` gives them, with the sweep's ``scenario`` number), and the
    sweep's horizon [s]. Refuses a folder whose pushes this script cannot replay."""
    from pathlib import Path

    import pandas as pd

    folder = Path(folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    cfg = manifest["config"]
    if cfg["params"] or cfg["sweep"].get("replicas", 1) != 1:
        raise SystemExit(f"--from-sweep {folder}: the sweep has [params] {cfg['params']} and "
                         f"sweep.replicas = {cfg['sweep'].get('replicas', 1)}; this script "
                         "replays default parameters and one replica only")
    extra = [a for a in cfg["axes"] if a not in
             ("impulse", "magnitude", "duration", "onset", "onset_phase", "direction",
              "landing.target")]
    if extra or cfg["axes"].get("direction", ["toward_swing"]) != ["toward_swing"]:
        raise SystemExit(f"--from-sweep {folder}: axes {list(cfg['axes'])}; this script "
                         "replays lateral toward-swing pushes with the landing rule as the only "
                         "parameter axis")
    df = pd.read_parquet(folder / "results.parquet")
    if "landing.target" not in df:
        df["landing.target"] = "icp"
    onset = "onset_applied" if "onset_applied" in df else "onset"
    # an onset phase is resolved on each method's own cycle: the same scenario is pushed at a
    # different time [s] per method, so each method's onset is kept
    onsets = df.pivot(index="scenario", columns="method", values=onset)
    one = df[df["method"] == df["method"].iloc[0]].sort_values("scenario")
    if n > len(one):
        raise SystemExit(f"--pushes {n}: the sweep {folder} has {len(one)} scenarios")
    rows = one.iloc[np.sort(np.random.default_rng(seed).choice(len(one), n, replace=False))]
    out = [{"scenario": int(sc), "magnitude": float(mag), "duration": float(du),
            "target": str(target),
            "onset_by_method": {m: float(v) for m, v in onsets.loc[sc].items()}}
           for sc, mag, du, target in zip(rows["scenario"], rows["magnitude"], rows["duration"],
                                          rows["landing.target"])]
    return out, float(cfg["sweep"]["horizon"])


def sweep_labels(folder: str, rows: list[dict]) -> tuple[str, dict]:
    """The MJX labels a rigid-body sweep folder stored for ``rows``' (scenario, method): which
    C run they compare with ("on" for a ``sweep.limits = true`` sweep, else "off") and
    ``{(scenario, method): fell}``. Refuses a folder that is not backend mjx, or whose pushes
    differ from the rows'."""
    from pathlib import Path

    import pandas as pd

    folder = Path(folder)
    cfg = json.loads((folder / "manifest.json").read_text())["config"]
    if cfg["sweep"].get("backend") != "mjx":
        raise SystemExit(f"--labels {folder}: backend '{cfg['sweep'].get('backend')}', not "
                         "'mjx': its labels are not rigid-body labels")
    df = pd.read_parquet(folder / "results.parquet").set_index(["scenario", "method"])
    onset = "onset_applied" if "onset_applied" in df else "onset"
    labels = {}
    for r in rows:
        key = (r["scenario"], r["method"])
        if key not in df.index:
            raise SystemExit(f"--labels {folder}: no row for scenario {key[0]}, method {key[1]}")
        row = df.loc[key]
        ours = (r["magnitude"], r["duration"], r["onset_by_method"][r["method"]])
        theirs = (row["magnitude"], row["duration"], row[onset])
        if (not np.allclose(ours, theirs, rtol=PUSH_RTOL, atol=0.0)
                or str(row.get("landing.target", "icp")) != r["target"]):
            raise SystemExit(f"--labels {folder}: scenario {key[0]} is a different push "
                             f"({theirs}, {row.get('landing.target', 'icp')}) from the drawn one "
                             f"({ours}, {r['target']}): give sweeps of the same pushes")
        labels[key] = bool(row["fell"])
    return ("on" if cfg["sweep"].get("limits") else "off"), labels


def _print_agreement(rows: list[dict], folder: str, side: str, labels: dict) -> dict:
    """MuJoCo C's labels (limits ``side``) against a sweep's MJX labels, by method and rule."""
    print(f"\nMJX labels of {folder} vs MuJoCo C, limits {side}: label agreement\n")
    print("| method | landing rule | rollouts | agree | C stands, MJX falls | "
          "C falls, MJX stands |\n|---|---|---|---|---|---|")
    out = {}
    for method in sorted({r["method"] for r in rows}):
        for target in ("icp", "regulator_zmp", None):
            sel = [r for r in rows if r["method"] == method and target in (None, r["target"])]
            if not sel:
                continue
            c = np.array([r[side]["fell"] for r in sel])
            m = np.array([labels[(r["scenario"], r["method"])] for r in sel])
            name = target or "both"
            out[f"{method}/{name}"] = {"n": len(sel), "agree": int((c == m).sum()),
                                       "c_stands_mjx_falls": int((~c & m).sum()),
                                       "c_falls_mjx_stands": int((c & ~m).sum())}
            print(f"| {method} | {name} | {len(sel)} | {(c == m).sum()} "
                  f"({100 * np.mean(c == m):.1f} %) | {(~c & m).sum()} | {(c & ~m).sum()} |")
    c = np.array([r[side]["fell"] for r in rows])
    m = np.array([labels[(r["scenario"], r["method"])] for r in rows])
    out["all"] = {"n": len(rows), "agree": int((c == m).sum())}
    print(f"\nall: {(c == m).sum()} of {len(rows)} agree ({100 * np.mean(c == m):.1f} %)")
    return out


LIMIT_PARTS = ("ranges", "efforts", "collision")


def limits_on(mparams, parts):
    """``mparams`` with the named parts of ``MjxParams.with_limits()`` on: the joint
    ``ranges``, the ``efforts`` limit, the legs' ``collision`` criterion."""
    full = mparams.with_limits()
    return mparams.replace(
        joint_limits=full.joint_limits if "ranges" in parts else mparams.joint_limits,
        torque_max=full.torque_max if "efforts" in parts else mparams.torque_max,
        leg_margin=full.leg_margin if "collision" in parts else mparams.leg_margin)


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
    ap.add_argument("--off-only", action="store_true",
                    help="MuJoCo C with the limits off only (the baseline of a --labels check)")
    ap.add_argument("--from-sweep", metavar="DIR", default=None,
                    help="draw the pushes from this sweep folder's scenarios (its horizon)")
    ap.add_argument("--labels", metavar="DIR", nargs="+", default=[],
                    help="with --from-sweep: rigid-body sweep folders of the same pushes whose "
                    "stored MJX labels are compared with MuJoCo C's")
    ap.add_argument("--c-rows", metavar="FILE", default=None,
                    help="reuse the MuJoCo C runs of an earlier --out file of the same pushes")
    ap.add_argument("--iterations", type=int, default=None,
                    help="Newton iterations per physics step, MJX and C (default: the MJCF's 4)")
    ap.add_argument("--ls-iterations", type=int, default=None,
                    help="line-search iterations (default: the MJCF's 8)")
    ap.add_argument("--mjx-iterations", type=int, default=None,
                    help="Newton iterations of the MJX side only (default: --iterations)")
    ap.add_argument("--limits", nargs="+", choices=LIMIT_PARTS, default=list(LIMIT_PARTS),
                    help="the parts of the limits that 'on' turns on (default: all)")
    ap.add_argument("--mjx-limits", nargs="+", choices=LIMIT_PARTS, default=None,
                    help="the parts on in the MJX runs only (default: --limits)")
    ap.add_argument("--push-estimate", action="store_true",
                    help="the controller's push estimate on (MjxParams.push_estimate), both engines")
    ap.add_argument("--x64", action="store_true",
                    help="MJX in float64 (jax_enable_x64), as MuJoCo C computes")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    if args.on_only and args.off_only:
        ap.error("--on-only and --off-only exclude each other")
    if args.off_only and args.mjx:
        ap.error("--mjx compares with the limits on: not with --off-only")
    if args.labels and not args.from_sweep:
        ap.error("--labels needs --from-sweep (the scenarios the labels belong to)")
    from lipmjax.runtime.xla_flags import avoid_mjx_cpu_deadlock

    avoid_mjx_cpu_deadlock()  # before JAX initialises (docs/mjx.md)
    import jax
    import mujoco

    if args.x64:
        jax.config.update("jax_enable_x64", True)
    from lipmjax.backends import mjx as mb

    methods = ("previous", "proposed")
    if args.from_sweep:
        ps, args.horizon = sweep_pushes(args.from_sweep, args.pushes, args.seed)
    else:
        ps = pushes(args.pushes, args.seed, args.max_impulse, tuple(args.onset))
    n_ticks = int(round(args.horizon / 0.01))

    def params_for(x: dict, method: str):
        """A drawn push's parameters; a sweep's push at the method's own onset."""
        if "onset_by_method" in x:
            x = {**x, "onset": x["onset_by_method"][method]}
        return params_of({k: x[k] for k in ("magnitude", "duration", "onset", "target")})

    solver = {"solver_iterations": args.iterations, "ls_iterations": args.ls_iterations,
              "push_estimate": args.push_estimate}
    off = mb.MjxParams(**solver)
    on = limits_on(off, args.limits)
    mjx_on = limits_on(off, args.mjx_limits or args.limits).replace(
        solver_iterations=args.mjx_iterations or args.iterations)
    rows = []
    t0 = time.perf_counter()
    if args.c_rows:
        with open(args.c_rows) as f:
            rows = json.load(f)["rows"]
        if [{k: r[k] for k in ps[0]} for r in rows[::len(methods)]] != ps:
            raise SystemExit(f"--c-rows {args.c_rows}: its pushes are not the ones drawn "
                             "(give the same --from-sweep, --pushes and --seed)")
        with open(args.c_rows) as f:
            theirs = json.load(f)["args"]
        theirs.setdefault("limits", list(LIMIT_PARTS))
        theirs.setdefault("push_estimate", False)
        for key in ("iterations", "ls_iterations", "limits", "push_estimate"):
            if theirs.get(key) != getattr(args, key):
                raise SystemExit(f"--c-rows {args.c_rows}: its C runs had --{key.replace('_', '-')} "
                                 f"{theirs.get(key)}, this run {getattr(args, key)}")
    else:
        for x in ps:
            for method in methods:
                p = params_for(x, method)
                r = {**x, "method": method}
                if not args.off_only:
                    r["on"] = c_run(p, method, n_ticks, on)
                if not args.on_only:
                    r["off"] = c_run(p, method, n_ticks, off)
                rows.append(r)
                print(json.dumps(r), file=sys.stderr, flush=True)  # progress, kept if killed
    c_s = time.perf_counter() - t0
    one_side = args.on_only or args.off_only
    print(f"MuJoCo C closed loops: {len(rows) * (1 if one_side else 2)} in {c_s:.0f} s"
          + (f" (read from {args.c_rows})" if args.c_rows else ""), file=sys.stderr)
    agreement = {}
    for folder in args.labels:
        side, labels = sweep_labels(folder, rows)
        if side not in rows[0]:
            raise SystemExit(f"--labels {folder}: a limits-{side} sweep, but the MuJoCo C runs "
                             f"have the limits {'on' if side == 'off' else 'off'} only")
        agreement[folder] = {"limits": side, **_print_agreement(rows, folder, side, labels)}
    mjx_s = None
    if args.mjx:
        t0 = time.perf_counter()
        if args.from_sweep:  # each method at its own onset: one program per method
            fell = np.stack([mjx_labels([params_for(x, m) for x in ps], (m,), n_ticks, mjx_on,
                                        args.mjx_batch)[:, 0] for m in methods], 1)
        else:  # one onset for both methods: one program
            fell = mjx_labels([params_for(x, methods[0]) for x in ps], methods, n_ticks,
                              mjx_on, args.mjx_batch)
        mjx_s = time.perf_counter() - t0
        for r in rows:
            i = ps.index({k: r[k] for k in ps[0]})
            r["mjx_on_fell"] = bool(fell[i, methods.index(r["method"])])

    if not one_side:
        _print_changes(rows, methods, args)
    if args.mjx:
        if args.from_sweep:
            labels = {(r["scenario"], r["method"]): r["mjx_on_fell"] for r in rows}
            agreement["mjx"] = _print_agreement(
                rows, f"this run (MJX iterations {mjx_on.solver_iterations or 'of the MJCF'}"
                f"{', float64' if args.x64 else ''})",
                "on", labels)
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
            json.dump({"meta": meta, "args": vars(args), "agreement": agreement,
                       "rows": rows}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
