"""The push-recovery maps of both methods (no figure of the paper): a small sweep through
:mod:`lipmjax.sweep` and its two figures, ``push_maps`` (impulse x duration) and
``push_maps_onset`` (onset phase x impulse), drawn by :func:`lipmjax.viz.plotting.plot_fall_maps`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pandas as pd

from lipmjax.core.params import Params
from lipmjax.figures.common import MAP_FULL, MAP_HORIZON, MAP_QUICK, Figure
from lipmjax.scenarios.config import parse_config
from lipmjax.scenarios.slices import select
from lipmjax.sweep import report
from lipmjax.sweep.runner import run_sweep
from lipmjax.viz import plotting


def push_map_config(quick: bool, out_name: str = "figures_push_maps") -> dict:
    """The sweep config (as a dict for :func:`lipmjax.scenarios.config.parse_config`) of the
    push-recovery maps: toward-swing pushes in impulse x duration x onset phase."""
    return {
        "sweep": {"name": "figures_push_maps" + ("_quick" if quick else ""),
                  "methods": ["previous", "proposed"], "horizon": MAP_HORIZON,
                  "output": out_name, "seed": 0, "replicas": 1, "settle": 2.0},
        "axes": {**(MAP_QUICK if quick else MAP_FULL), "direction": ["toward_swing"]},
    }


def run_push_map(cfg_dict: dict, out_dir: Path) -> pd.DataFrame:
    """Run the sweep ``cfg_dict`` into ``out_dir`` (lipmjax.sweep) and return its table."""

    cfg = parse_config(cfg_dict, "figures")
    run_sweep(cfg, Path(out_dir), progress=False, log=lambda *_: None)
    return pd.read_parquet(Path(out_dir) / "results.parquet")


def push_maps(params: Params, quick: bool, work: Path) -> tuple[list[Figure], pd.DataFrame]:
    """Push-recovery maps of both methods from a small sweep (lipmjax.sweep)."""

    cfg = push_map_config(quick)
    t0 = time.perf_counter()
    df = run_push_map(cfg, work / "push_map_sweep")
    elapsed = time.perf_counter() - t0
    manifest = json.loads((work / "push_map_sweep" / "manifest.json").read_text())
    bound = report.map_bounds(manifest, df)
    assert bound is not None  # (the map figure is a lateral sweep: it has its bounds)
    methods = cfg["sweep"]["methods"]
    axes = cfg["axes"]
    n = manifest["scenarios_per_method"]

    def axis_text():
        parts = []
        for k, v in axes.items():
            if isinstance(v, dict):
                parts.append(f"{k} {v['start']:g}..{v['stop']:g} ({v['num']} values)")
            else:
                parts.append(f"{k} {v}")
        return "; ".join(parts)

    lat, per = bound["lateral"], bound["per_method"].values()
    one = (min(b["one_min"] for b in per), max(b["one_max"] for b in per))
    inf = (min(b["inf_min"] for b in per), max(b["inf_max"] for b in per))
    common = [
        f"Sweep '{cfg['sweep']['name']}' (lipmjax.sweep, point-mass backend, float32): {n} "
        f"toward-swing pushes per method ({axis_text()}), horizon {MAP_HORIZON:g} s; "
        "onset phase 0 = the first upward crossing of d_y by the lateral COM after 2 s of "
        "unpushed stepping, one phase = one cycle (two steps) "
        "(cycles: " + ", ".join(f"{m} {c['period']:.3f} s from {c['cycle_start']:.2f} s"
                                for m, c in manifest["cycles"].items()) + ").",
        "Colour: no-fall fraction of the scenarios in each cell; black: its 0.5 contour; right: "
        "the difference proposed - previous. Capture limits (docs/paper.md, Koolen et al. "
        f"2012): r_max = {lat['r_max']:.3f} m, l_max = {lat['l_max']:.3f} m, t_min = "
        f"{lat['t_min']:g} s, from the pre-push ICP of the unpushed cycle at each onset: "
        f"1-step {one[0]:.2f}..{one[1]:.2f} N s and any-step {inf[0]:.2f}..{inf[1]:.2f} N s over "
        "the onsets (curves on the onset map; most / least permissive lines on the other).",
        f"Sweep time {elapsed:.1f} s (including compilation).",
    ]
    figs = []
    title = "Push-recovery maps: no-fall fraction over impulse x duration (all onset phases)"
    fig = plotting.plot_fall_maps(df, "impulse", "duration", methods, title, bound)
    figs.append(Figure("push_maps", fig, "\n".join([title, "", *common])))
    dur = 0.1
    sub = select(df, {"duration": dur})
    title = f"Push-recovery maps: no-fall over onset phase x impulse at duration {dur:g} s"
    fig = plotting.plot_fall_maps(sub, "onset_phase", "impulse", methods, title, bound,
                                  duration=dur)
    figs.append(Figure("push_maps_onset", fig, "\n".join([title, "", *common])))
    return figs, df
