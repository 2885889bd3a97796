"""The rigid body with one mechanism switched: mjx_paper's pushes again in MJX with changed
``MjxParams`` (the observer, the servos), labels stored for the model-gap table of
docs/results.md ("What decides the gap").

    python benchmarks/mjx_mechanisms.py --every 4 --rule icp --variant base \
        --variant obs_fast:obs_tau_pos=0.05,obs_tau_vel=0.05 --out results/mjx_mech
    python benchmarks/mjx_mechanisms.py --every 4 --rule icp \
        --variant light_legs:leg_mass_scale=0.1 --out results/mjx_mech   # legs' mass in the torso

Pushes: the rows of ``docs/maps/mjx_paper/rigid_labels.parquet`` (the 8,192 rollouts of
``sweeps/mjx_paper.toml``: method, landing rule, impulse, duration, onset phase and each row's
absolute onset on the rigid body's own cycle), of landing rule ``--rule``, every ``--every``-th
onset phase (``--unsettled``: instead every row that did not fall but had not regained the
gait at the sweep's horizon, to be run for a longer ``--horizon``). Both methods run through
one compiled program (the method index traced, :func:`lipmjax.core.stepping.switch`), in
batches of ``--batch`` (below the batch of 384 at which JAX 0.10 on CPU can deadlock); ``MjxParams`` is an argument of the program, so every variant
reuses the compilation. Writes ``OUT/<variant>.parquet`` (the pushes and ``fell``,
``criterion``) and ``OUT/timing.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

LABELS = Path(__file__).resolve().parents[1] / "docs/maps/mjx_paper/rigid_labels.parquet"
METHODS = ("previous", "proposed")
HORIZON = 4.5  # [s] sweeps/mjx_paper.toml


def parse_variant(text: str) -> tuple[str, dict[str, list[float]]]:
    """``name`` or ``name:field=v[,field=v...]`` (a vector field: ``kp=1500/1500/...``)."""
    name, _, rest = text.partition(":")
    changes = {}
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        changes[key] = [float(v) for v in value.split("/")]
    return name, changes


def subset(labels, rule: str, every: int):
    phases = sorted(labels["onset_phase"].unique())
    keep = set(phases[::every])
    rows = labels[(labels["landing.target"] == rule) & labels["onset_phase"].isin(keep)]
    return rows.sort_values(["method", "impulse", "duration", "onset_phase"]).reset_index(drop=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--labels", type=Path, default=LABELS)
    ap.add_argument("--rule", default="icp", choices=("icp", "regulator_zmp"))
    ap.add_argument("--every", type=int, default=4)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--variant", action="append", required=True)
    ap.add_argument("--horizon", type=float, default=HORIZON,
                    help="[s] rollout length (the sweep's 4.5 s by default)")
    ap.add_argument("--unsettled", action="store_true",
                    help="instead of --rule / --every: every row the sweep left unsettled at its "
                    "horizon (no fall, but not regained), both rules, all phases")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)

    from lipmjax.runtime import export_cache, xla_flags
    xla_flags.avoid_mjx_cpu_deadlock()
    import jax
    import jax.numpy as jnp
    import numpy as np
    import pandas as pd

    from lipmjax.backends.mjx import MjxParams
    from lipmjax.backends.mjx.rollout import _scan_vmapped
    from lipmjax.core import stepping
    from lipmjax.core.outcome import Criterion
    from lipmjax.core.params import LandingTarget, Params, as_arrays

    export_cache.use_default_cache()
    labels = pd.read_parquet(args.labels)
    if args.unsettled:
        rows = labels[~labels["fell"] & ~labels["regained"]].sort_values(
            ["method", "landing.target", "impulse", "duration", "onset_phase"]).reset_index(drop=True)
    else:
        rows = subset(labels, args.rule, args.every)
    n = len(rows)
    base = Params()
    n_steps = int(round(args.horizon / float(base.dt)))

    def batch_params(part):
        k = len(part)
        p = as_arrays(base)
        push = p.push.replace(magnitude=jnp.asarray(part["magnitude"].to_numpy(), jnp.float32),
                              duration=jnp.asarray(part["duration"].to_numpy(), jnp.float32),
                              onset=jnp.asarray(part["onset"].to_numpy(), jnp.float32),
                              direction=jnp.full(k, 90.0), toward_swing=jnp.ones(k, bool))
        p = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (k, *jnp.shape(x))), p)
        target = [int(LandingTarget[str(t).upper()]) for t in part["landing.target"]]
        return p.replace(push=push, landing=p.landing.replace(
            target=jnp.asarray(target, jnp.int32)))

    def run(params, index, mparams):
        out, _ = _scan_vmapped(params, lambda p, i: stepping.switch(METHODS, i), index,
                                  n_steps, False, mparams)
        return out.fell, out.criterion

    run = jax.jit(run)
    args.out.mkdir(parents=True, exist_ok=True)
    timing = {"argv": sys.argv, "pushes": n, "date": time.strftime("%Y-%m-%d %H:%M:%S UTC",
                                                                    time.gmtime()), "variants": {}}
    for text in args.variant:
        name, changes = parse_variant(text)
        mp = MjxParams()
        for key, value in changes.items():
            if key == "push_at_com":  # a static field (another program)
                mp = mp.replace(push_at_com=bool(value[0]))
                continue
            if key == "leg_mass_scale":  # static: another model, another program
                mp = mp.replace(leg_mass_scale=float(value[0]))
                continue
            if key == "push_estimate":  # static: another program
                mp = mp.replace(push_estimate=bool(value[0]))
                continue
            mp = mp.replace(**{key: np.asarray(value if len(value) > 1 else value[0], np.float64)})
        mparams = as_arrays(mp)
        t0 = time.time()
        fell, crit = [], []
        for start in range(0, n, args.batch):
            part = rows.iloc[start:start + args.batch]
            k = len(part)  # a short last batch is padded (one program for every batch)
            part = pd.concat([part] + [part.iloc[-1:]] * (args.batch - k)) if n > args.batch else part
            index = jnp.asarray([METHODS.index(m) for m in part["method"]], jnp.int32)
            f, c = run(batch_params(part), index, mparams)
            fell.append(np.asarray(f)[:k])
            crit.append(np.asarray(c)[:k])
            print(f"{name}: {start + k}/{n} rollouts, {time.time() - t0:.0f} s", flush=True)
        res = rows[["method", "landing.target", "impulse", "duration", "onset_phase", "magnitude",
                    "onset"]].copy()
        res["horizon"] = args.horizon
        res["fell"] = np.concatenate(fell)
        res["criterion"] = [Criterion(int(c)).name.lower() for c in np.concatenate(crit)]
        res["stored_fell"] = rows["fell"].to_numpy()
        res.to_parquet(args.out / f"{name}.parquet", index=False)
        wall = time.time() - t0
        timing["variants"][name] = {"changes": changes, "wall_s": wall,
                                    "no_fall": float(1 - res["fell"].mean()),
                                    "same_as_stored": float((res["fell"] == res["stored_fell"]).mean())}
        print(json.dumps({name: timing["variants"][name]}), flush=True)
        (args.out / "timing.json").write_text(json.dumps(timing, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
