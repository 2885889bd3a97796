"""The smooth margin's sign against the hard fall label (docs/tune.md, "Agreement"): every push
of ``sweeps/paper_lateral.toml`` (no replicas: 41 impulses x 4 durations x 32 onset phases,
6 s), both methods, both landing rules, default gains. Prints JSON: agreement per case, and
the disagreements (push, margin, label, soft minimum, fall time).

    PYTHONPATH=. python docs/scripts/margin_agreement.py > docs/scripts/margin_agreement.json
"""

from __future__ import annotations

import json
import sys

import jax
import numpy as np


def main() -> int:
    from lipmjax.backends import margin
    from lipmjax.methods import Method
    from lipmjax.scenarios.config import load_config
    from lipmjax.scenarios.grid import resolve_onsets, scenario_grid
    from lipmjax.sweep.program import batched_params, swept_leaf_columns
    from lipmjax.sweep.reference import cycle_reference

    out = {"config": "sweeps/paper_lateral.toml (replicas = 1)", "cases": []}
    for landing in ("icp", "regulator_zmp"):
        cfg = load_config("sweeps/paper_lateral.toml", {"sweep.replicas": 1,
                                                         "params.landing.target": landing})
        grid = scenario_grid(cfg)
        n = int(round(cfg.sweep.horizon / float(cfg.base_params().dt)))
        for method in cfg.sweep.methods:
            ref = cycle_reference(cfg, method, jax.numpy.float32)
            table = resolve_onsets(grid, ref["cycle_start"], ref["period"], cfg.sweep.horizon)
            params, axes = batched_params(cfg, swept_leaf_columns(table, cfg), jax.numpy.float32)
            m = jax.jit(jax.vmap(lambda p, me=Method[method], n=n: margin.rollout_margin(p, me, n),
                                 in_axes=(axes,)))(params)
            mm, fell = np.asarray(m.margin), np.asarray(m.fell)
            bad = np.nonzero((mm > 0) != ~fell)[0]
            out["cases"].append({
                "landing": landing, "method": method, "pushes": len(mm),
                "fall_fraction": float(fell.mean()),
                "agreement": float(1.0 - len(bad) / len(mm)),
                "survivor_margin_min": float(mm[~fell].min()) if (~fell).any() else None,
                "fallen_margin_max": float(mm[fell].max()) if fell.any() else None,
                "disagreements": [
                    {"impulse": float(table["impulse"][i]), "duration": float(table["duration"][i]),
                     "onset_phase": float(table["onset_phase"][i]), "margin": float(mm[i]),
                     "fell": bool(fell[i]), "soft_min": float(m.soft_min[i]),
                     "fall_time": float(m.fall_time[i])} for i in bad[:20]]})
    json.dump(out, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
