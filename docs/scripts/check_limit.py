"""The ideal-controller limit is an upper bound: every shipped point-mass sweep, its strength
axis replaced by an impulse axis that runs past every cell's limit, and no recovered push above
its cell's limit (docs/paper.md, "Limits no controller can beat"; docs/results.md).

For each sweep: its own durations, onsets, directions, parameter axes and sensitivity gains,
both methods, one replica without jitter (a jittered row's gait differs from its cell's), and
``impulse = 0 .. J_TOP`` N s in ``J_STEP`` steps. The cells table carries each cell's limit
(``lipmjax.sweep.limits``); a row is an exceedance if it recovered an impulse above its limit.
``huge.toml`` has the same push cells as ``gpu_large.toml`` and is not run twice.

Then the plant's bounds are read off the traces of a random sample of each sweep's pushed
rollouts (no touchdown sooner than swing.t_min after its lift, no sole outside the legs'
reach, none faster than swing.v_max).

    PYTHONPATH=. python docs/scripts/check_limit.py [SWEEP ...] > docs/scripts/limit_check.json
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

J_TOP = 26.0  # [N s] above every cell's limit of the shipped sweeps (the largest is printed)
J_STEP = 0.2  # [N s]
SWEEPS = ["default", "paper_lateral", "sensitivity", "tune_compare", "gpu_large",
          # the tuned comparison with the shipped tuned gains (docs/tune.md), both rules
          "tune_compare+docs/maps/tune/icp_cmaes/tuned.toml+icp",
          "tune_compare+docs/maps/tune/reg_cmaes/tuned.toml+regulator_zmp"]
SAMPLE = 512  # pushed rollouts per sweep and method whose traces are checked
POS_EPS = 1e-6  # [m] float32 rounding of clipped sole positions


def extended(spec: str) -> dict:
    """The sweep ``spec`` (a name in sweeps/, or NAME+PARAMS_FILE+LANDING: the file's [params]
    applied, as ``--params`` does, under that landing rule) with its strength axis replaced by
    the impulse axis of the check."""
    name, params_file, landing = (spec.split("+") + ["", ""])[:3]
    raw = tomllib.loads(Path(f"sweeps/{name}.toml").read_text())
    if params_file:
        raw.setdefault("params", {}).update(tomllib.loads(Path(params_file).read_text())["params"])
        raw["params"]["landing.target"] = landing
    axes = {k: v for k, v in raw["axes"].items() if k not in ("magnitude", "impulse")}
    axes["impulse"] = {"start": 0.0, "stop": J_TOP, "num": int(round(J_TOP / J_STEP)) + 1}
    raw["axes"] = axes
    raw.pop("jitter", None)
    raw.pop("boundary", None)
    raw["sweep"].update(replicas=1, name=f"{name}_limit_check")
    raw.setdefault("plot", {})["formats"] = []
    raw["plot"].pop("maps", None)
    return raw


def plant_violations(cfg, cells, rng) -> dict:
    """Traces of SAMPLE random pushes per method: touchdowns sooner than t_min after the lift,
    sole positions outside the reach box, per-tick moves faster than v_max."""
    import jax
    import jax.numpy as jnp

    from lipmjax.backends.point_mass import rollout
    from lipmjax.core.params import as_arrays, set_by_name
    from lipmjax.methods import Method

    params = cfg.base_params()
    dt, reach, swing = float(params.dt), params.reach, params.swing
    n = int(round(cfg.sweep.horizon / dt))
    counts = {"rollouts": 0, "early_touchdowns": 0, "outside_reach": 0, "too_fast": 0}
    for method in cfg.sweep.methods:
        rows = cells[(cells["method"] == method) & (cells["impulse"] > 0)]
        rows = rows.iloc[rng.choice(len(rows), min(SAMPLE, len(rows)), replace=False)]
        batch = []
        for _, r in rows.iterrows():
            p = params
            for name in cfg.param_axes():
                if name in r:
                    p = set_by_name(p, name, r[name])
            p = set_by_name(set_by_name(set_by_name(set_by_name(
                p, "push.magnitude", float(r["impulse"] / r["duration"])),
                "push.duration", float(r["duration"])), "push.onset", float(r["onset"])),
                "push.toward_swing", r["direction"] == "toward_swing")
            if r["direction"] != "toward_swing":
                p = set_by_name(p, "push.direction", float(r["direction"]))
            batch.append(as_arrays(p))
        stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *batch)
        fn = jax.jit(jax.vmap(lambda q, m=Method[method.upper()]: rollout(q, m, n, True)[2]))
        tr = jax.device_get(fn(stacked))
        feet, pivot, fell = np.asarray(tr.foot_pos, np.float64), np.asarray(tr.pivot), np.asarray(tr.fell)
        b, t = np.meshgrid(np.arange(feet.shape[0]), np.arange(feet.shape[1] - 1), indexing="ij")
        piv = pivot[:, :-1]
        alive = ~fell[:, :-1]
        sw_end, sw_start, pv = feet[b, t + 1, 1 - piv], feet[b, t, 1 - piv], feet[b, t + 1, piv]
        side = np.where(piv == 1, 1.0, -1.0)
        lateral = side * (sw_end[..., 1] - pv[..., 1])
        bad = ((lateral < float(reach.width_min) - POS_EPS)
               | (lateral > float(reach.width_max) + POS_EPS)
               | (np.abs(sw_end[..., 0] - pv[..., 0]) > float(reach.length) + POS_EPS))
        counts["outside_reach"] += int((bad & alive).sum())
        same = (pivot[:, 1:] == pivot[:, :-1]) & alive
        step = np.linalg.norm(sw_end[..., :2] - sw_start[..., :2], axis=-1)
        counts["too_fast"] += int((same & (step > float(swing.v_max) * dt + POS_EPS)).sum())
        z = feet[..., 2]
        for i in range(z.shape[0]):
            for f in (0, 1):
                up = np.concatenate([[False], z[i, :, f] > 0, [False]])
                starts = np.flatnonzero(~up[:-1] & up[1:])
                stops = np.flatnonzero(up[:-1] & ~up[1:])
                for a, c in zip(starts, stops):
                    if c < z.shape[1] and not fell[i, c - 1]:
                        counts["early_touchdowns"] += int(
                            (c - (a - 1)) * dt < float(swing.t_min) - 1e-9)
        counts["rollouts"] += len(rows)
    return counts


def main(names: list[str]) -> int:
    from lipmjax.scenarios.config import parse_config
    from lipmjax.sweep.runner import run_sweep

    rng = np.random.default_rng(0)
    report = {"J_TOP": J_TOP, "J_STEP": J_STEP, "sweeps": []}
    for name in names:
        t0 = time.perf_counter()
        cfg = parse_config(extended(name), f"{name} (extended)")
        with tempfile.TemporaryDirectory() as tmp:
            run_sweep(cfg, Path(tmp), progress=False, log=lambda m: None)
            import pandas as pd

            cells = pd.read_parquet(Path(tmp) / "cells.parquet")
        lim = cells["limit_impulse"].to_numpy()
        rec = (cells["no_fall"] > 0).to_numpy()
        imp = cells["impulse"].to_numpy()
        exceed = rec & (imp > lim)
        keys = ["method", *[c for c in cfg.param_axes() if c in cells], "duration", "onset",
                "direction"]
        top = cells.loc[cells.groupby(keys, dropna=False)["impulse"].idxmax()]
        entry = {"sweep": name, "rows": int(cells["n"].sum()), "cells": int(len(top)),
                 "exceedances": int(exceed.sum()), "limit_max": float(lim.max()),
                 "cells_not_all_fall_at_top": int((top["no_fall"] > 0).sum()),
                 "seconds": round(time.perf_counter() - t0, 1), "largest_share": {}}
        group = ["method"] + (["landing.target"] if "landing.target" in cells else [])
        for key, g in cells[rec].groupby(group):
            key = key if isinstance(key, tuple) else (key,)
            share = (g["impulse"] / g["limit_impulse"]).max()
            entry["largest_share"]["/".join(map(str, key))] = round(float(share), 4)
        entry["plant"] = plant_violations(cfg, cells, rng)
        report["sweeps"].append(entry)
        print(json.dumps(entry), file=sys.stderr)
    print(json.dumps(report, indent=1))
    bad = sum(e["exceedances"] + e["cells_not_all_fall_at_top"] + e["plant"]["early_touchdowns"]
              + e["plant"]["outside_reach"] + e["plant"]["too_fast"] for e in report["sweeps"])
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or SWEEPS))
