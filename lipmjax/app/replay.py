"""``lipmjax replay DIR --row N`` (or ``--where COLUMN=VALUE ...``): one stored scenario again.

A finished sweep's folder holds the config as run (``manifest.json``), the cycle reference of
each method and the result table. Replay rebuilds one row's parameters exactly as the sweep
did: the scenario grid from the config and its seed (:func:`lipmjax.scenarios.grid.scenario_grid`,
which draws the replica jitter), the onsets from the stored cycle reference
(:func:`lipmjax.scenarios.grid.resolve_onsets`), the parameter leaves from the runner's own
:func:`~lipmjax.sweep.program.swept_leaf_columns` / :func:`~lipmjax.sweep.program.batched_params`,
and runs them through the runner's chunk function (:func:`~lipmjax.sweep.program.compile_chunk_fn`)
on the sweep's backend, dtype and engine. It prints the outcome and compares it with the stored
row: labels (fell, criterion, steps, regained) must be equal; floats are compared bit for bit,
and where the engine or platform differs from the sweep's (a GPU sweep replayed on a CPU) a
float difference is reported as such. ``--plot FILE`` draws the loci of the scenario (a
recorded rollout, as ``lipmjax rollout --plot``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from lipmjax.app.common import UsageError, check_figure_file
from lipmjax.sweep.replay import FLOATS, LABELS, compare, replay_row, scalar, select_row


def cmd_replay(args) -> int:
    from lipmjax import backends
    from lipmjax.io.saved import TableError, check_saved_tables, read_table
    from lipmjax.scenarios.config import ConfigError, parse_config

    out = Path(args.results_dir)
    manifest = check_saved_tables(out)
    if manifest.get("table") == "cells":
        raise UsageError(f"'{out}' holds a sweep with table = \"cells\" (counts per map cell, no "
                         "row per scenario): replay needs one row per scenario; re-run the sweep "
                         "with --set sweep.table=scenarios, or a smaller one over the cell")
    try:
        df = read_table(out, "results.parquet", manifest)
    except TableError as err:
        raise UsageError(str(err)) from None
    try:
        cfg = parse_config(manifest["config"], str(out / "manifest.json"))
    except (ConfigError, KeyError) as err:
        raise UsageError(f"{out / 'manifest.json'}: not a sweep manifest this version reads "
                         f"({err})") from None
    index = select_row(df, args.row, args.where)
    if args.plot:
        check_figure_file(args.plot, "--plot")
    stored = df.iloc[index]
    from lipmjax.app.common import stage

    stage(f"replay: row {index} ({cfg.sweep.backend}, "
          f"{'float64' if cfg.sweep.x64 else 'float32'}): compiling and running its "
          "rollout" + (" (the rigid body: about a minute on a CPU)"
                       if backends.get(cfg.sweep.backend).persistent_cache else ""))

    setup = backends.get(cfg.sweep.backend).setup
    if setup is not None:  # XLA flags the backend needs, before JAX starts
        setup()
    import jax

    x64_before = jax.config.jax_enable_x64  # type: ignore[attr-defined]  # (flags are not in jax's stubs)
    if cfg.sweep.x64:
        jax.config.update("jax_enable_x64", True)
    try:
        res = replay_row(cfg, manifest, stored, record=bool(args.plot))
    finally:
        jax.config.update("jax_enable_x64", x64_before)  # in-process callers (tests) keep theirs
    diff = compare(stored, res["outcome"])
    same_engine = (res["engine"] == res["swept_engine"]
                   and res["platform"] == manifest.get("platform", res["platform"]))
    labels_equal = not any(c in diff for c in LABELS)
    equal = not diff
    ok = labels_equal and (equal or not same_engine)
    if res["onset_applied"] != float(stored["onset_applied"]):
        diff["onset_applied"] = (float(stored["onset_applied"]), res["onset_applied"])
        ok = False

    from lipmjax.io.columns import units_of

    scenario = {c: scalar(stored[c]) for c in df.columns if c not in (*LABELS, *FLOATS)}
    if args.json:
        record = {"results_dir": str(out), "row": index, **scenario,
                  "dtype": "float64" if cfg.sweep.x64 else "float32",
                  "engine": res["engine"], "sweep_engine": res["swept_engine"],
                  "platform": res["platform"], "sweep_platform": manifest.get("platform"),
                  "outcome": res["outcome"],
                  "stored": {c: scalar(stored[c]) for c in res["outcome"] if c in stored.index},
                  "equal": equal,
                  "differences": {c: {"stored": a, "replayed": b} for c, (a, b) in diff.items()}}
        record["units"] = units_of({**scenario, **res["outcome"]})
        print(json.dumps(record))
    else:
        from lipmjax.app.common import outcome_line

        o = res["outcome"]
        rec = {"method": scenario["method"], **o, "impulse": o["impulse_delivered"],
               "fall_time": o["fall_time"]}
        push = ", ".join(f"{c} {scenario[c]:g}" if isinstance(scenario[c], float) else
                         f"{c} {scenario[c]}" for c in scenario
                         if c not in ("method", "backend"))
        print(f"row {index} of {out / 'results.parquet'} ({cfg.sweep.backend}, "
              f"{'float64' if cfg.sweep.x64 else 'float32'}, engine {res['engine']}): {push}")
        print(outcome_line(rec))
        if equal:
            print("equals the stored row: every outcome column, bit for bit")
        else:
            why = ("" if same_engine else f" (the sweep ran engine {res['swept_engine']} on "
                   f"{manifest.get('platform')}, this replay {res['engine']} on "
                   f"{res['platform']}: floats may differ in the last bits)")
            print("DIFFERS from the stored row" + why + ": " + "; ".join(
                f"{c} stored {a!r}, replayed {b!r}" for c, (a, b) in diff.items()))
    if args.plot:
        from lipmjax.viz.plotting import plot_loci

        title = (f"{out.name} row {index}: {scenario['method']}, {scenario['magnitude']:g} N x "
                 f"{scenario['duration']:g} s at {res['onset_applied']:g} s, direction "
                 f"{scenario['direction']}")
        params = cfg.base_params()
        fig = plot_loci({scenario["method"]: res["frame"]}, title,
                        sole_half_y=float(np.asarray(params.robot.sole_half)[1]))
        fig.savefig(args.plot, dpi=130)
        if res["recorded_fell"] != bool(res["outcome"]["fell"]):
            print(f"lipmjax: warning: the recorded rollout drawn in {args.plot} has fell = "
                  f"{res['recorded_fell']}, the replayed row {res['outcome']['fell']}: the "
                  "drawing is the method's own rollout, another compiled program than the "
                  "sweep's, and their float rounding decides this row (a push on the boundary "
                  "or a gait on the edge of falling)", file=sys.stderr)
        if not args.json:
            print(f"wrote {args.plot}")
    return 0 if ok else 1

