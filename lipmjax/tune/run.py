"""One tuning run (``lipmjax tune``): per method, the push sets, the optimiser on the budget,
the constraints of every candidate, and the files (docs/tune.md):

``tuned.json`` (method, optimizer, rollouts, seconds, gains, train/heldout no-fall fractions
before and after on hard labels), ``tuned.toml`` (a ``[params]`` table for ``lipmjax sweep
--params``), ``history.parquet`` (every evaluated candidate) and ``convergence.png``.
With several methods each gets a folder ``OUT/<method>/`` and ``OUT/tuned.toml`` holds all.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lipmjax.backends import acceptance
from lipmjax.core.params import as_arrays, iter_leaves
from lipmjax.methods import Method
from lipmjax.scenarios.tune_config import TuneConfig, method_gains
from lipmjax.tune import objective as ob
from lipmjax.tune import optimizers as opt
from lipmjax.tune.checkpoint import Journal
from lipmjax.viz.tune_plot import convergence


def _pad(xs: np.ndarray, k: int) -> np.ndarray:
    """Rows ``xs`` padded to ``k`` by repeating the last (one compiled shape per run)."""
    return np.concatenate([xs, np.repeat(xs[-1:], k - len(xs), axis=0)]) if len(xs) < k else xs


class _Direct:
    """No checkpoint: every call computes (the interface of :class:`checkpoint.Journal`)."""

    replayed = 0

    @staticmethod
    def call(name, fn, *args):
        import jax

        return jax.device_get(fn(*args))


def tune_method(cfg: TuneConfig, method: str, progress: bool = True, log=print,
                journal=None) -> dict:
    """Tune ``method``; returns {"result": tuned.json dict, "history": DataFrame}.
    ``journal``: a :class:`lipmjax.tune.checkpoint.Journal` that serves the calls a previous,
    interrupted run made and records the new ones (None: no checkpoint)."""
    journal = journal or _Direct()
    import jax
    import jax.numpy as jnp
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    t = cfg.tune
    m = Method[method]
    space = opt.Space.from_bounds(method_gains(cfg, method))
    names = space.names
    base_host = cfg.base_params()
    defaults = dict(iter_leaves(base_host))
    x_default = np.array([float(defaults[n]) for n in names])
    u0 = space.to_unit(x_default)

    train = ob.push_batch(cfg, method, cfg.train.axes())
    heldout = ob.push_batch(cfg, method, cfg.heldout.axes())
    batch_n = t.batch if 0 < t.batch < len(train) else len(train)
    rng = np.random.default_rng(t.seed)

    def train_batch():
        if batch_n == len(train):
            return train
        return train.subset(np.sort(rng.choice(len(train), batch_n, replace=False)))

    k = t.popsize or opt.default_popsize(len(names))
    base = as_arrays(base_host)
    n_acc, settle = acceptance.ticks(float(base_host.dt))
    h = float(m.lift_height(base_host))
    r = float(base_host.oscillator.r)

    hard = jax.jit(lambda xs, p: ob.hard_scores(xs, p, train.in_axes, names, m, train.n_steps))
    hard_held = jax.jit(lambda xs, p: ob.hard_scores(xs, p, heldout.in_axes, names, m,
                                                     heldout.n_steps))
    acc_fn = jax.jit(lambda xs: ob.in_place(xs, base, names, m, n_acc, settle))

    def smooth(u, p):
        return ob.smooth_objective(space.from_unit(u, jnp), p, train.in_axes, names, m,
                                   train.n_steps)

    vg = jax.jit(jax.value_and_grad(smooth, has_aux=True))

    rows: list[dict] = []
    best: dict[str, Any] = {"score": -np.inf, "x": x_default, "feasible": False}
    bar = tqdm(total=t.budget, unit="rollout", disable=not progress, desc=f"{t.name} {method}")

    def constraints(xs: np.ndarray) -> list[str]:
        # one compiled shape per run: single candidates (gradient), generations (the others)
        acc = journal.call("acceptance", acc_fn, jnp.asarray(
            _pad(xs, 1 if t.optimizer == "gradient" else max(k, len(xs)))))
        out = []
        for i, x in enumerate(xs):
            why = ob.acceptance_violation(acc, i, h, r) or ob.stability_violation(
                x, names, base_host, method)
            out.append(why)
        return out

    def record(xs, scores, used, smooth_values=None):
        whys = constraints(xs)
        out = []
        for i, (x, s, why) in enumerate(zip(xs, scores, whys)):
            feasible = not why
            if feasible and s > best["score"]:
                best.update(score=float(s), x=np.asarray(x, np.float64), feasible=True)
            rows.append({"method": method, "optimizer": t.optimizer, "evaluation": len(rows),
                         "rollouts": used, "seconds": time.perf_counter() - t0,
                         "score": float(s), "smooth": (float(smooth_values[i])
                                                       if smooth_values is not None else np.nan),
                         "feasible": feasible, "reason": why,
                         "best": best["score"] if np.isfinite(best["score"]) else np.nan,
                         **{n: float(v) for n, v in zip(names, x)}})
            out.append(float(s) if feasible else opt.INFEASIBLE)
        bar.update(used - bar.n)
        if np.isfinite(best["score"]):
            bar.set_postfix(best=f"{best['score']:.3f}")
        return out

    def evaluate(us, used):
        xs = space.from_unit(np.asarray(us))
        pad = k if len(xs) <= k else len(xs)
        scores = np.asarray(journal.call("hard", hard, jnp.asarray(_pad(xs, pad)),
                                         train_batch().params))[:len(xs)]
        return record(xs, scores, used)

    def gradient(u):
        (value, (frac, _)), g = journal.call("gradient", vg, jnp.asarray(u),
                                             train_batch().params)
        return float(value), float(frac), np.asarray(g)

    def accept(u, value, frac, used):
        x = space.from_unit(np.asarray(u))
        return record(x[None], [frac], used, [value])[0] != opt.INFEASIBLE

    try:
        if t.optimizer == "gradient":
            def project(u):
                x = ob.project_stable(space.from_unit(np.asarray(u)), names, base_host, method)
                return space.to_unit(x)

            used = opt.run_gradient(space, u0, t.budget, batch_n, t.learning_rate, gradient,
                                    accept, project)
        elif t.optimizer == "cmaes":
            used = opt.run_cmaes(space, u0, t.budget, batch_n, t.popsize, t.sigma0, t.seed,
                                 evaluate)
        else:
            used = opt.run_random(space, u0, t.budget, batch_n, t.popsize, t.seed, evaluate)
    finally:
        bar.close()
    seconds = time.perf_counter() - t0
    if not best["feasible"]:
        log(f"{method}: no candidate met the constraints; keeping the default gains")
    xs = np.stack([x_default, best["x"]])
    tr = np.asarray(journal.call("final", hard, jnp.asarray(_pad(xs, k)), train.params))[:2]
    he = np.asarray(journal.call("final_heldout", hard_held, jnp.asarray(_pad(xs, k)),
                                 heldout.params))[:2]
    result = {
        "method": method, "optimizer": t.optimizer, "landing": t.landing,
        "rollouts": int(used), "seconds": round(seconds, 2),
        "gains": {n: float(v) for n, v in zip(names, best["x"])},
        "defaults": {n: float(v) for n, v in zip(names, x_default)},
        "bounds": {n: list(cfg.gains[n]) for n in names},
        "feasible": bool(best["feasible"]),
        "train_before": float(tr[0]), "train_after": float(tr[1]),
        "heldout_before": float(he[0]), "heldout_after": float(he[1]),
        "train_pushes": len(train), "heldout_pushes": len(heldout), "seed": t.seed,
        "device": jax.devices()[0].device_kind, "config": cfg.as_dict(),
    }
    return {"result": result, "history": pd.DataFrame(rows)}


def params_toml(results: list[dict]) -> str:
    """The ``[params]`` table of the tuned gains of ``results`` (one or more methods)."""
    lines = ["# lipmjax tune: the tuned gains, for `lipmjax sweep CONFIG --params tuned.toml`"]
    for res in results:
        lines.append(f"# {res['method']}: landing {res['landing']}, optimizer {res['optimizer']}, "
                     f"{res['rollouts']} rollouts; held-out no-fall {res['heldout_before']:.4f} "
                     f"-> {res['heldout_after']:.4f}")
    lines.append("[params]")
    for res in results:
        for name, value in res["gains"].items():
            lines.append(f'"{name}" = {value!r}')
    return "\n".join(lines) + "\n"


def write_method(out: Path, res: dict, history: pd.DataFrame) -> None:

    out.mkdir(parents=True, exist_ok=True)
    (out / "tuned.json").write_text(json.dumps(res, indent=1) + "\n")
    (out / "tuned.toml").write_text(params_toml([res]))
    history.to_parquet(out / "history.parquet", index=False)
    convergence({f"{res['method']} ({res['optimizer']})": history}, out / "convergence.png",
                title=f"{res['method']}, landing {res['landing']}")


def run_tune(cfg: TuneConfig, out: Path, progress: bool = True, log=print,
             checkpoint: bool = True) -> list[dict]:
    """Tune every method of ``cfg`` into ``out``; returns the tuned.json dicts. With
    ``checkpoint``, each method's rollouts are journaled in its folder
    (:mod:`lipmjax.tune.checkpoint`): an interrupted run, run again with the same config,
    resumes (raises :class:`~lipmjax.tune.checkpoint.CheckpointError` before any work for a
    folder that holds another run's checkpoint). The journals are removed once every method's
    files are written."""

    folders = {m: out if len(cfg.tune.methods) == 1 else out / m for m in cfg.tune.methods}
    journals = ({m: Journal(folders[m], {"config": cfg.as_dict(), "method": m})
                 for m in cfg.tune.methods} if checkpoint else {})
    for m, journal in journals.items():
        if journal.resumable:
            log(f"{m}: resuming from the checkpoint in {journal.path} ({journal.resumable} "
                "computations stored)")
    out.mkdir(parents=True, exist_ok=True)  # an interrupted run leaves its folder
    results = []
    try:
        for method in cfg.tune.methods:
            method_journal = journals.get(method)
            one = tune_method(cfg, method, progress, log, method_journal)
            if method_journal is not None:
                method_journal.save()  # a method done: its results stay until the whole run is written
            res = one["result"]
            write_method(folders[method], res, one["history"])
            results.append(res)
            log(f"{method} ({res['optimizer']}, {res['rollouts']} rollouts, "
                f"{res['seconds']:.1f} s): held-out no-fall {res['heldout_before']:.3f} -> "
                f"{res['heldout_after']:.3f}, train {res['train_before']:.3f} -> "
                f"{res['train_after']:.3f}; gains "
                + ", ".join(f"{n} = {v:.4g}" for n, v in res["gains"].items()))
        if len(results) > 1:
            (out / "tuned.toml").write_text(params_toml(results))
    except KeyboardInterrupt:
        for journal in journals.values():
            journal.save()
        raise
    for journal in journals.values():
        journal.remove()
    return results
