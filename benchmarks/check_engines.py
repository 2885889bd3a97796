"""Do the two rollout engines give the same outcomes? ``xla`` (vmap of lax.scan) against
``triton`` (the whole rollout in one kernel, lipmjax.backends.kernel) on random lateral pushes.

    python benchmarks/check_engines.py --batch 100000 --steps 600        # on a CUDA GPU
    python benchmarks/check_engines.py --batch 256 --steps 400 --interpret   # CPU (slow)

Prints, per method, the fraction of scenarios whose labels (fell, criterion, steps,
fall_time) agree exactly and the largest difference of each float metric.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def lateral_pushes(batch: int, seed: int = 0):
    """(params, in_axes): random lateral toward-swing pushes around both methods' fall
    boundaries (0-60 N, 0.02-0.3 s, onset 1-2 s) and initial COMs jittered by 0.1 mm."""
    import jax
    import jax.numpy as jnp

    from lipmjax.core.params import Params, as_arrays

    rng = np.random.default_rng(seed)
    base = as_arrays(Params(), jnp.float32)
    push = base.push.replace(
        magnitude=jnp.asarray(rng.uniform(0, 60, batch), jnp.float32),
        duration=jnp.asarray(rng.uniform(0.02, 0.3, batch), jnp.float32),
        onset=jnp.asarray(rng.uniform(1.0, 2.0, batch), jnp.float32),
        direction=jnp.full(batch, 90.0, jnp.float32), toward_swing=jnp.ones(batch, bool))
    com0 = np.asarray(base.initial.com_pos, np.float64) + 1e-4 * rng.standard_normal((batch, 2))
    params = base.replace(push=push, initial=base.initial.replace(
        com_pos=jnp.asarray(com0, jnp.float32)))
    axes = jax.tree_util.tree_map(lambda _: None, base)
    axes = axes.replace(push=jax.tree_util.tree_map(lambda _: 0, push),
                        initial=axes.initial.replace(com_pos=0))
    return params, axes


def compare(method: str, batch: int, steps: int, interpret: bool, seed: int = 0,
            block: int | None = None) -> dict:
    """Both engines on :func:`lateral_pushes`; returns the agreement summary and, under
    ``"outcomes"``, the two Outcomes (NumPy) for closer checks."""
    import jax

    from lipmjax.backends.point_mass import batched_rollout
    from lipmjax.core.controller import Method

    params, axes = lateral_pushes(batch, seed)

    def run(engine):
        kw = {} if block is None else {"block": block}
        fn = jax.jit(lambda p: batched_rollout(p, axes, Method[method.upper()], steps, engine,
                                               interpret=interpret, **kw)[1])
        return jax.tree_util.tree_map(np.asarray, fn(params))

    a, b = run("xla"), run("triton")
    labels = ((a.fell == b.fell) & (a.criterion == b.criterion) & (a.steps == b.steps)
              & (a.fall_time == b.fall_time) & (a.regained == b.regained))
    diffs = {}
    for (path, x), y in zip(jax.tree_util.tree_flatten_with_path(a)[0],
                            jax.tree_util.tree_leaves(b)):
        if np.issubdtype(x.dtype, np.floating):
            diffs[jax.tree_util.keystr(path)] = float(np.max(np.abs(x - y)))
    return {"method": method, "batch": batch, "steps": steps,
            "device": str(jax.devices()[0].device_kind), "labels_agree": float(labels.mean()),
            "n_disagree": int((~labels).sum()), "fell_fraction": float(a.fell.mean()),
            "max_abs_diff": diffs, "outcomes": (a, b)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--methods", nargs="+", default=["previous", "proposed"])
    ap.add_argument("--interpret", action="store_true", help="Pallas interpret mode (CPU)")
    args = ap.parse_args()
    for m in args.methods:
        res = compare(m, args.batch, args.steps, args.interpret)
        res.pop("outcomes")
        print(json.dumps(res), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
