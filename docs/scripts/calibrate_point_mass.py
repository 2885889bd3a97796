"""Calibrate the point mass's plant terms (``params.plant``: docs/model.md, "Plant terms")
against the rigid body's fall labels, and report the label agreement on held-out pushes.

    PYTHONPATH=. python docs/scripts/calibrate_point_mass.py \
        --out docs/maps/mjx_paper/calibration.json

The rigid labels are ``docs/maps/mjx_paper/rigid_labels.parquet``: the 8,192 MJX rollouts of
``sweeps/mjx_paper.toml`` (limits off; method, landing rule, impulse, duration, onset phase,
``fell``). Every candidate runs the same pushes on the point mass as ``lipmjax sweep
sweeps/mjx_paper.toml --set sweep.backend=point_mass --set params.plant.NAME=VALUE`` would (the
sweep's own grid and onset machinery: onset phases on the candidate's own unpushed cycle), and
its labels are matched to the rigid ones on (method, landing rule, impulse, duration, onset
phase).

Split (``--split``): ``phase`` (default) trains on the even onset phases (16 of 32) and holds
out the odd ones; ``random`` holds out a random half of the pushes (``--seed``; the same
half for both methods and rules). ``--swing`` adds the swing leg's reaction
(``plant.swing_mass``, ``plant.swing_tau``) to the searched terms. The search maximises the
training agreement: coordinate search over each term's grid (:data:`GRID`), ``--rounds``
passes from ``--start``, then ``--cmaes N`` candidates of CMA-ES (``lipmjax.tune``'s) over
every term of :data:`BOUNDS` at once. It reports the agreement of the default point mass, of
each term alone at its measured value (:data:`MEASURED`), and of the calibrated one, on the
training and the held-out pushes; and, as a reference, how well the robot's own training labels
predict its held-out ones by interpolation on the grid (:func:`neighbour_reference`), and how
well a lookup table of one impulse threshold per method, rule and duration does
(:func:`flat_reference`); and whether the calibrated point mass's boundary follows the robot's
over the onset phase (:func:`phase_information`). ``--smooth W`` calibrates a stand-in whose
label is the point mass's majority over 2 W + 1 neighbouring onsets (W >= 16: every onset, the
50 % boundary of its impulse x duration map: :func:`smooth_labels`); ``--params-out`` writes
the calibrated setting as a ``--params`` file for ``lipmjax sweep``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
LABELS = ROOT / "docs/maps/mjx_paper/rigid_labels.parquet"
CONFIG = ROOT / "sweeps/mjx_paper.toml"
KEYS = ["method", "landing.target", "impulse", "duration", "onset_phase"]
GROUP = ["method", "landing.target", "duration"]  # one boundary curve over phase each

# The values of each term measured on (or set in) the rigid body, docs/results.md ("What
# decides the gap"): the MJX observer's time constant (MjxParams.obs_tau_pos = obs_tau_vel);
# the servos' tracking, a double pole at 30 1/s (a pelvis-target step settles in about
# 0.15 s: docs/mjx.md "Settings", 5.8 / 0.15 ~ 40 1/s for 2 %; 30 rounded down); the push point,
# the torso's COM 0.096 m above the whole-body COM in the standing pose (MuJoCo C kinematics of
# init's pose); the ZMP lag has no direct measurement here (its row is calibrated alone).
MEASURED = {
    "observer + tracking": {"plant.obs_tau": 0.2, "plant.track_omega": 30.0},
    "observer alone": {"plant.obs_tau": 0.2},
    "push point": {"plant.push_height": 0.096},
}
# The grid of each term for the coordinate search (0 is off), in search order; and two of the
# point mass's own leaves that a rigid leg limits sooner: how far out a foot may land
# (reach.width_max, default 0.242 m) and how far the COM may get from a grounded sole
# (robot.com_reach, default 0.169 m: the TORSO_LOW falls of the rigid body are legs splaying)
GRID = {
    "plant.push_height": [0.0, 0.05, 0.075, 0.096, 0.125, 0.15],
    "plant.obs_tau": [0.0, 0.1, 0.15, 0.2, 0.25, 0.3],
    "plant.track_omega": [0.0, 10.0, 20.0, 30.0, 60.0],
    "plant.zmp_tau": [0.0, 0.01, 0.02, 0.04],
    "reach.width_max": [0.12, 0.15, 0.18, 0.21, 0.242],
    "robot.com_reach": [0.11, 0.13, 0.15, 0.169],
}
# ``--fine``: a finer grid about the first search's result, and the swing leg's speed and
# shortest swing time (the rigid leg follows its references through servos)
FINE = {
    "plant.push_height": [0.035, 0.05, 0.06, 0.075],
    "plant.obs_tau": [0.15, 0.175, 0.2, 0.225, 0.25],
    "plant.track_omega": [5.0, 7.5, 10.0, 15.0, 20.0],
    "plant.zmp_tau": [0.0, 0.005, 0.01, 0.015, 0.02],
    "reach.width_max": [0.1, 0.11, 0.12, 0.13, 0.14],
    "swing.v_max": [0.8, 1.0, 1.2, 1.6],
    "swing.t_min": [0.1, 0.15, 0.2],
}
# ``--swing``: the swing leg's reaction (plant.swing_mass: mighty's legs are 2.43 of its 5.53 kg
# and a leg's COM follows about half of its sole's motion, so about 0.1 of the mass moves with
# the sole; plant.swing_tau: how fast the rigid leg follows its sole's reference), searched
# first, before the grid's other terms
SWING = {
    "plant.swing_mass": [0.0, 0.025, 0.05, 0.075, 0.1, 0.15, 0.2],
    "plant.swing_tau": [0.0, 0.01, 0.02, 0.04, 0.08],
}
# ``--cmaes N``: CMA-ES (lipmjax.tune's, on the unit box of these bounds) over every term at
# once, N candidates from ``--start``: the terms trade off against each other, which a
# coordinate search cannot follow
BOUNDS = {
    "plant.obs_tau": (0.0, 0.8), "plant.track_omega": (0.0, 60.0),
    "plant.push_height": (0.0, 0.15), "plant.zmp_tau": (0.0, 0.05),
    "plant.swing_mass": (0.0, 0.25), "plant.swing_tau": (0.0, 0.1),
    "reach.width_max": (0.1, 0.242), "robot.com_reach": (0.11, 0.169),
    "swing.v_max": (0.5, 1.6), "swing.t_min": (0.1, 0.25),
}
DEFAULTS = {"reach.width_max": 0.242, "robot.com_reach": 0.169, "swing.v_max": 1.6,
            "swing.t_min": 0.1}  # (the point mass's own defaults: left out of a setting)


class PointMass:
    """The point mass on the pushes of ``config``, one compiled rollout per method (the plant
    terms are traced leaves, so every candidate reuses it)."""

    def __init__(self, config: Path, horizon: float | None = None,
                 group: tuple[str, str] | None = None):
        import tomllib

        self.raw = tomllib.loads(config.read_text())
        self.raw["sweep"]["backend"] = "point_mass"
        if group is not None:  # one method under one landing rule
            self.raw["sweep"]["methods"] = [group[0]]
            self.raw["axes"]["landing.target"] = [group[1]]
            self.raw.pop("plot", None)  # its maps name both rules; none are drawn here
        if horizon is not None:
            self.raw["sweep"]["horizon"] = horizon
        self.raw["sweep"]["output"] = "-"
        self.compiled: dict = {}

    def labels(self, setting: dict[str, float]) -> pd.DataFrame:
        import jax

        from lipmjax.backends import point_mass
        from lipmjax.scenarios.config import parse_config
        from lipmjax.scenarios.grid import scenario_grid
        from lipmjax.sweep.program import batched_params, swept_leaf_columns
        from lipmjax.sweep.reference import method_reference, resolve_rows

        raw = {**self.raw, "params": {**self.raw.get("params", {}), **setting}}
        cfg = parse_config(raw, source="calibration")
        grid = scenario_grid(cfg)
        n_steps = int(round(cfg.sweep.horizon / float(cfg.base_params().dt)))
        parts = []
        for method in cfg.sweep.methods:
            ref, _ = method_reference(cfg, method, np.float32)
            table = resolve_rows(grid, ref, cfg, method)
            params, in_axes = batched_params(cfg, swept_leaf_columns(table, cfg), np.float32)
            key = (method, str(jax.tree_util.tree_structure(params)))
            if key not in self.compiled:
                self.compiled[key] = jax.jit(lambda p, m=method, a=in_axes: point_mass.batched_rollout(
                    p, a, m, n_steps, final_state=False)[1].fell)
            fell = np.asarray(self.compiled[key](params))
            part = table.copy()
            part["method"] = method
            part["fell"] = fell
            parts.append(part)
        out = pd.concat(parts, ignore_index=True)
        out["landing.target"] = out["landing.target"].astype(str)
        return out[KEYS + ["fell"]]


def split_mask(rigid: pd.DataFrame, split: str, seed: int) -> np.ndarray:
    """True for the held-out rows of ``rigid``."""
    if split == "phase":
        phases = np.sort(rigid["onset_phase"].unique())
        held = set(phases[1::2])
        return rigid["onset_phase"].isin(held).to_numpy()
    push = rigid[["impulse", "duration", "onset_phase"]].drop_duplicates()
    rng = np.random.default_rng(seed)
    push = push.assign(held=rng.random(len(push)) < 0.5)
    return rigid.merge(push, on=["impulse", "duration", "onset_phase"], how="left")["held"].to_numpy()


def neighbour_reference(rigid: pd.DataFrame, held: np.ndarray) -> dict:
    """How well the robot's own training labels predict its held-out ones, by interpolation on
    the grid: a held-out push gets the majority label of its training neighbours of the same
    method, rule and duration one grid step away in onset phase (cyclic) or impulse, a tie (or
    no neighbour) half a point. A reference for any model fitted on the training pushes, not a
    bound (a model with the right physics can beat interpolation): what the grid's resolution
    allows a smooth boundary to be right about."""
    d = rigid.assign(held=held).reset_index(drop=True)
    ph = np.sort(d["onset_phase"].unique())
    imp = np.sort(d["impulse"].unique())
    d["pi"] = np.searchsorted(ph, d["onset_phase"])
    d["ii"] = np.searchsorted(imp, d["impulse"])
    train = d[~d["held"]].set_index(GROUP + ["pi", "ii"])["fell"]
    score = np.zeros(len(d))
    for step in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        key = d[GROUP].assign(pi=(d["pi"] + step[0]) % len(ph), ii=d["ii"] + step[1])
        idx = pd.MultiIndex.from_frame(key)
        lab = train.reindex(idx).to_numpy(dtype=float)  # NaN: no training neighbour
        score += np.where(np.isnan(lab), 0.0, np.where(lab == 1.0, 1.0, -1.0))
    vote = np.where(score > 0, 1.0, np.where(score < 0, 0.0, 0.5))
    right = np.where(vote == 0.5, 0.5, (vote == d["fell"].to_numpy(float)).astype(float))
    return {"held_out": float(right[held].mean()),
            "held_out_ties": float((vote[held] == 0.5).mean()),
            "held_out_by_group": by_method_rule(d, held, right)}


def by_method_rule(d: pd.DataFrame, held: np.ndarray, right: np.ndarray) -> dict:
    """The held-out mean of ``right`` (per row of ``d``, positional) per method and rule."""
    return {f"{method} / {rule}": float(right[g.index].mean())
            for (method, rule), g in d[held].groupby(["method", "landing.target"])}


def flat_reference(rigid: pd.DataFrame, held: np.ndarray) -> dict:
    """A lookup table as a second reference: one fall threshold in impulse per method, rule and
    duration (16 numbers for mjx_paper's grid), fitted on the training pushes and applied to
    every onset phase: a held-out push falls when its impulse is at or above its group's
    threshold. The threshold is the one that fits most training rows among the midpoints of the
    impulse grid and its two ends (ties: the median of the tied ones). No physics and no onset
    phase: what any stand-in must beat to say something about where in the gait a push
    lands. ``held_out_ceiling``: the same with each threshold chosen on the held-out rows
    themselves, the most that any prediction which ignores the onset phase (one label per
    method, rule, duration and impulse, monotone in impulse) can score on them."""
    d = rigid.assign(held=held).reset_index(drop=True)
    imp = np.sort(d["impulse"].unique())
    cuts = np.concatenate([[imp[0] - 1.0], (imp[1:] + imp[:-1]) / 2, [imp[-1] + 1.0]])
    pred = np.zeros(len(d), bool)
    thresholds, best_held = {}, 0
    for key, g in d.groupby(GROUP):
        train, test = g[~g["held"]], g[g["held"]]
        fits = np.array([((train["impulse"].to_numpy() >= c) == train["fell"].to_numpy()).sum()
                         for c in cuts])
        cut = float(np.median(cuts[fits == fits.max()]))
        thresholds[" / ".join(str(k) for k in key)] = cut
        pred[g.index] = g["impulse"].to_numpy() >= cut
        best_held += max(((test["impulse"].to_numpy() >= c) == test["fell"].to_numpy()).sum()
                         for c in cuts)
    right = pred == d["fell"].to_numpy(bool)
    return {"held_out": float(right[held].mean()), "train": float(right[~held].mean()),
            "held_out_ceiling": best_held / max(int(held.sum()), 1),
            "thresholds": thresholds, "held_out_by_group": by_method_rule(d, held, right)}


def phase_information(rigid: pd.DataFrame, pm: pd.DataFrame) -> dict:
    """Whether the point mass knows where in the gait a push hurts the robot: per method, rule
    and duration, the fall threshold over onset phase of each (the number of impulses of the
    grid that it survives at that phase; 1 step = the impulse grid's step), its spread over
    the phases, and the correlation of the two curves over the phases (all rows, train and
    held out). A correlation near 0: the point mass's onset-phase dependence says nothing
    about the robot's, whatever its level."""
    both = rigid[KEYS + ["fell"]].merge(pm, on=KEYS, suffixes=("_rigid", "_pm"),
                                        validate="one_to_one")
    keys = GROUP + ["onset_phase"]
    curves = both.groupby(keys)[["fell_rigid", "fell_pm"]].apply(
        lambda g: pd.Series({"rigid": float((~g["fell_rigid"].astype(bool)).sum()),
                             "pm": float((~g["fell_pm"].astype(bool)).sum())}))
    out, lagged = {}, {}
    for key, c in curves.groupby(level=[0, 1, 2]):
        r, p = c["rigid"].to_numpy(), c["pm"].to_numpy()
        out[" / ".join(str(k) for k in key)] = {
            "rigid_mean": float(r.mean()), "rigid_std": float(r.std()),
            "pm_mean": float(p.mean()), "pm_std": float(p.std()), "correlation": _corr(r, p)}
        for lag in (1, 2, len(r) // 2):  # the robot's curve against itself, cyclic
            lagged.setdefault(lag, []).append(_corr(r, np.roll(r, lag)))
    corrs = [v["correlation"] for v in out.values() if v["correlation"] is not None]
    return {"mean_correlation": float(np.mean(corrs)) if corrs else None,
            "mean_rigid_std": float(np.mean([v["rigid_std"] for v in out.values()])),
            "mean_pm_std": float(np.mean([v["pm_std"] for v in out.values()])),
            "mean_abs_level_error": float(np.mean([abs(v["pm_mean"] - v["rigid_mean"])
                                                   for v in out.values()])),
            "rigid_autocorrelation": {str(lag): (float(np.mean([c for c in v if c is not None]))
                                                 if any(c is not None for c in v) else None)
                                      for lag, v in lagged.items()},
            "by_group": out}


def _corr(a: np.ndarray, b: np.ndarray) -> float | None:
    """Pearson's correlation of two curves, None where either is constant."""
    return float(np.corrcoef(a, b)[0, 1]) if a.std() > 0 and b.std() > 0 else None


def smooth_labels(pm: pd.DataFrame, w: int) -> pd.DataFrame:
    """The point mass's labels, each the majority of its own labels over the 2 w + 1
    neighbouring onset phases (cyclic; same method, rule, duration and impulse; a tie falls);
    w at or above half the phases: over every onset phase (the phase-averaged map at 50 %).
    A stand-in that takes the robot's onset timing as known to about w onsets only."""
    d = pm.reset_index(drop=True)
    ph = np.sort(d["onset_phase"].unique())
    pi = np.searchsorted(ph, d["onset_phase"])
    keys = ["method", "landing.target", "duration", "impulse"]
    fell = d["fell"].astype(float)
    if 2 * w + 1 >= len(ph):
        share = fell.groupby([d[k] for k in keys]).transform("mean").to_numpy()
    else:
        table = pd.Series(fell.to_numpy(), index=pd.MultiIndex.from_frame(d[keys].assign(pi=pi)))
        votes = np.zeros(len(d))
        for s in range(-w, w + 1):
            idx = pd.MultiIndex.from_frame(d[keys].assign(pi=(pi + s) % len(ph)))
            votes += table.reindex(idx).to_numpy()
        share = votes / (2 * w + 1)
    return d.assign(fell=share >= 0.5)


def phase_smoothed(rigid: pd.DataFrame, pm: pd.DataFrame, held: np.ndarray,
                   widths=(1, 2, 3, 6, 16)) -> dict:
    """The held-out agreement of :func:`smooth_labels` of the point mass's labels, for each
    half-width w of ``widths``, keyed by the window's onsets (2 w + 1, or 'all')."""
    n = rigid["onset_phase"].nunique()
    return {("all" if 2 * w + 1 >= n else str(2 * w + 1)):
            agreement(rigid, smooth_labels(pm, w), held)["held_out"] for w in widths}


def write_params(path: Path, setting: dict[str, float], note: str) -> None:
    """The calibrated ``setting`` as a ``--params`` file: ``lipmjax sweep CONFIG --set
    sweep.backend=point_mass --params PATH`` runs that point mass (``note``: a comment line
    saying what it was fitted on)."""
    lines = ["# docs/scripts/calibrate_point_mass.py: a point mass calibrated against the rigid "
             "body's labels,", f"# {note}", "[params]"]
    lines += [f'"{name}" = {value!r}' for name, value in sorted(setting.items())]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def agreement(rigid: pd.DataFrame, pm: pd.DataFrame, held: np.ndarray) -> dict:
    both = rigid[KEYS + ["fell"]].merge(pm, on=KEYS, suffixes=("_rigid", "_pm"), how="left",
                                        validate="one_to_one")
    if both["fell_pm"].isna().any():
        raise SystemExit("calibration: some rigid pushes have no point-mass twin")
    same = (both["fell_rigid"] == both["fell_pm"].astype(bool)).to_numpy()
    pm_only = (~both["fell_pm"].astype(bool) & both["fell_rigid"]).to_numpy()
    return {"train": float(same[~held].mean()), "held_out": float(same[held].mean()),
            "held_out_pm_stands_rigid_falls": int(pm_only[held].sum()),
            "held_out_pm_falls_rigid_stands": int((~same & ~pm_only)[held].sum()),
            "held_out_by_group": by_method_rule(both, held, same)}


def search_cmaes(score, start: dict, budget: int, sigma0: float, seed: int, t_start: float,
                 n_cached) -> tuple[dict, float]:
    """CMA-ES of ``lipmjax.tune`` on the training agreement over every term of :data:`BOUNDS`,
    ``budget`` candidates from ``start`` (a term it leaves out at its default or 0). Values are
    rounded to 4 significant digits (the candidates' cache key). Returns (best, its score)."""
    from lipmjax.tune.optimizers import Space, run_cmaes

    space = Space.from_bounds({k: list(v) for k, v in BOUNDS.items()})
    x0 = [start.get(n, DEFAULTS.get(n, 0.0)) for n in space.names]
    found = {"best": dict(start), "score": score(start)["train"]}

    def setting(u) -> dict:
        x = space.from_unit(np.asarray(u, np.float64))
        cand = {n: float(f"{v:.4g}") for n, v in zip(space.names, x)}
        return {k: v for k, v in cand.items() if v != DEFAULTS.get(k, 0.0)}

    def evaluate(us, used):
        out = []
        for u in us:
            cand = setting(u)
            s = score(cand)["train"]
            if s > found["score"] + 1e-12:
                found["best"], found["score"] = cand, s
            out.append(s)
        print(f"cmaes {used} of {budget}: best {json.dumps(found['best'])} train "
              f"{found['score']:.4f} ({n_cached()} candidates, {time.time() - t_start:.0f} s)",
              flush=True)
        return out

    run_cmaes(space, space.to_unit(x0), budget, 1, 0, sigma0, seed, evaluate)
    return found["best"], found["score"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--labels", type=Path, default=LABELS)
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--split", choices=("phase", "random"), default="phase")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--start", default="plant.obs_tau=0.2,plant.track_omega=30",
                    help="the search's start, NAME=VALUE,... (default: the measured observer)")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--labels-out", type=Path,
                    help="folder for the point-mass labels of each reported row (parquet)")
    ap.add_argument("--fine", action="store_true", help="search the finer grid FINE")
    ap.add_argument("--swing", action="store_true",
                    help="search the swing leg's reaction (SWING) too, first")
    ap.add_argument("--cmaes", type=int, default=0, metavar="N",
                    help="after the coordinate search (--rounds), N candidates of CMA-ES over "
                    "every term of BOUNDS at once")
    ap.add_argument("--sigma0", type=float, default=0.15,
                    help="CMA-ES's initial step on the unit box (default 0.15)")
    ap.add_argument("--horizon", type=float,
                    help="[s] the point mass's horizon (default: the config's, 4.5 s)")
    ap.add_argument("--settled", type=Path,
                    help="labels of a longer rigid run of some rows (benchmarks/mjx_mechanisms.py "
                    "--unsettled --horizon H): they replace those rows' fell")
    ap.add_argument("--group", metavar="METHOD/RULE",
                    help="calibrate on one method under one landing rule only (e.g. "
                    "proposed/icp): its own plant terms, its own rows of the split")
    ap.add_argument("--smooth", type=int, metavar="W",
                    help="every point-mass label the majority of its labels over 2 W + 1 "
                    "neighbouring onset phases (smooth_labels; W >= 16: all of them), in the "
                    "search and the report: a stand-in that knows the robot's onset timing to "
                    "about W onsets only")
    ap.add_argument("--params-out", type=Path, metavar="FILE",
                    help="write the calibrated setting as a --params file for lipmjax sweep")
    ap.add_argument("--measured-only", action="store_true",
                    help="no search: the default and the measured rows only")
    args = ap.parse_args(argv)
    if args.smooth is not None and args.smooth < 0:
        ap.error(f"--smooth W = {args.smooth}: W must be >= 0 (0: each onset alone; 16 or more: "
                 "every onset)")

    from lipmjax.runtime import export_cache

    export_cache.use_default_cache()  # the rollouts' programs, kept across runs
    t_start = time.time()
    rigid = pd.read_parquet(args.labels)
    rigid["landing.target"] = rigid["landing.target"].astype(str)
    rigid["method"] = rigid["method"].astype(str)
    if args.settled:  # the rows the sweep's horizon left unsettled, run longer on the rigid body
        longer = pd.read_parquet(args.settled)[KEYS + ["fell"]]
        for c in ("method", "landing.target"):
            longer[c] = longer[c].astype(str)
        rigid = rigid.merge(longer, on=KEYS, how="left", suffixes=("", "_longer"))
        print(f"settled: {int(longer['fell'].sum())} of {len(longer)} unsettled rigid rows fall "
              "within the longer horizon", flush=True)
        rigid["fell"] = rigid["fell_longer"].fillna(rigid["fell"]).astype(bool)
    group = None
    if args.group:
        group = tuple(args.group.split("/"))
        mine = ((rigid["method"] == group[0]) & (rigid["landing.target"] == group[-1])
                if len(group) == 2 else rigid["method"] != rigid["method"])
        if not mine.any():
            raise SystemExit(f"--group {args.group!r}: no rigid rows; give METHOD/RULE, one of "
                             + ", ".join(sorted({f"{m}/{r}" for m, r in zip(
                                 rigid["method"], rigid["landing.target"])})))
    held = split_mask(rigid, args.split, args.seed)
    if group is not None:  # the same split as for all groups, restricted to this one
        held = held[mine.to_numpy()]
        rigid = rigid[mine].reset_index(drop=True)
    pm = PointMass(args.config, args.horizon, group)
    cache: dict = {}
    tables: dict = {}

    from lipmjax.scenarios.config import ConfigError

    def score(setting: dict) -> dict:
        key = tuple(sorted(setting.items()))
        if key not in cache:
            try:
                tables[key] = pm.labels(setting)
                if args.smooth is not None:  # the stand-in's labels: over neighbouring onsets
                    tables[key] = smooth_labels(tables[key], args.smooth)
            except ConfigError as err:  # e.g. no steady unpushed gait: not a candidate
                print(f"refused {json.dumps(setting)}: {err}", flush=True)
                cache[key] = {"train": -1.0, "held_out": -1.0}
                return cache[key]
            cache[key] = agreement(rigid, tables[key], held)
        return cache[key]

    rows = {"default point mass": ({}, score({}))}
    if rows["default point mass"][1]["train"] < 0:  # the config itself, not a candidate
        raise SystemExit("calibration: the default point mass was refused (above); fix the config")
    measured = dict(MEASURED)
    if args.swing:  # the leg's reaction alone, at the mass fraction estimated from mighty's legs
        measured["swing leg"] = {"plant.swing_mass": 0.1, "plant.swing_tau": 0.02}
    for name, setting in measured.items():
        rows[name] = (setting, score(setting))
        print(f"{name}: {json.dumps(setting)} train {rows[name][1]['train']:.3f} "
              f"held-out {rows[name][1]['held_out']:.3f}", flush=True)

    best = {k: float(v) for k, v in (item.split("=") for item in args.start.split(",") if item)}
    best_score = score(best)["train"]
    for rnd in range(0 if args.measured_only else args.rounds):
        grid = {**(SWING if args.swing else {}), **(FINE if args.fine else GRID)}
        for name, values in grid.items():
            for value in values:
                cand = {**best, name: value}
                cand = {k: v for k, v in cand.items() if v != DEFAULTS.get(k, 0.0)}
                s = score(cand)["train"]
                if s > best_score + 1e-12:
                    best, best_score = cand, s
            print(f"round {rnd + 1}, {name}: best {json.dumps(best)} train {best_score:.4f} "
                  f"({len(cache)} candidates, {time.time() - t_start:.0f} s)", flush=True)
    if args.cmaes:
        best, best_score = search_cmaes(score, best, args.cmaes, args.sigma0, args.seed,
                                        t_start, lambda: len(cache))
    rows["calibrated"] = (best, score(best))
    reference = neighbour_reference(rigid, held)
    flat = flat_reference(rigid, held)
    best_key = tuple(sorted(best.items()))
    phase_info = phase_information(rigid, tables[best_key]) if best_key in tables else None
    if phase_info is not None and args.smooth is None:
        phase_info["smoothed_held_out"] = phase_smoothed(rigid, tables[best_key], held)

    print(f"\nsplit: {args.split}; held-out pushes {int(held.sum())} of {len(held)}")
    print("| point mass | plant terms | train agreement | held-out agreement |")
    print("|---|---|---|---|")
    for name, (setting, s) in rows.items():
        terms = ", ".join(f"{k.split('.')[1]} = {v:g}" for k, v in setting.items()) or "none"
        print(f"| {name} | {terms} | {100 * s['train']:.1f} % | {100 * s['held_out']:.1f} % |")
    s = rows["calibrated"][1]
    print("held-out, calibrated, by method / rule: " + ", ".join(
        f"{k} {100 * v:.1f} %" for k, v in s["held_out_by_group"].items()))
    print(f"held-out disagreements: point mass stands and rigid falls "
          f"{s['held_out_pm_stands_rigid_falls']}, the reverse {s['held_out_pm_falls_rigid_stands']}")
    print(f"reference, the robot's own training labels interpolated (neighbour_reference): "
          f"{100 * reference['held_out']:.1f} % of the held-out pushes ("
          f"{100 * reference['held_out_ties']:.1f} % ties); by method / rule: " + ", ".join(
              f"{k} {100 * v:.1f} %" for k, v in reference["held_out_by_group"].items()))
    print(f"reference, one impulse threshold per method, rule and duration fitted on the "
          f"training pushes (flat_reference, no onset phase): {100 * flat['held_out']:.1f} % of "
          f"the held-out pushes (at most {100 * flat['held_out_ceiling']:.2f} % for any "
          "prediction that ignores the onset phase); by method / rule: " + ", ".join(
              f"{k} {100 * v:.1f} %" for k, v in flat["held_out_by_group"].items()))
    if phase_info is not None:
        corr = phase_info["mean_correlation"]
        print(f"the calibrated point mass's threshold over onset phase against the robot's "
              f"(phase_information): mean correlation "
              f"{'undefined (it does not move)' if corr is None else f'{corr:.2f}'}, "
              f"spread over the phases {phase_info['mean_pm_std']:.2f} impulse steps (robot "
              f"{phase_info['mean_rigid_std']:.2f}), level error "
              f"{phase_info['mean_abs_level_error']:.2f} steps; the robot's own curve against "
              "itself shifted by 1, 2 and half the phases: " + ", ".join(
                  f"{v:.2f}" for v in phase_info["rigid_autocorrelation"].values() if v is not None))
        if "smoothed_held_out" in phase_info:
            print("held-out agreement with the point mass's labels a majority over n onsets: "
                  + ", ".join(f"n = {n} {100 * v:.1f} %"
                              for n, v in phase_info["smoothed_held_out"].items()))
    if args.labels_out:
        args.labels_out.mkdir(parents=True, exist_ok=True)
        for name, (setting, _) in rows.items():
            tables[tuple(sorted(setting.items()))].to_parquet(
                args.labels_out / (name.replace(" ", "_").replace("+", "and") + ".parquet"),
                index=False)
    if args.params_out:
        s = rows["calibrated"][1]
        write_params(args.params_out, rows["calibrated"][0],
                     f"{args.group or 'both methods, both rules'}, {args.split} split"
                     + (f", labels a majority over onsets (--smooth {args.smooth})"
                        if args.smooth is not None else "")
                     + f": train {100 * s['train']:.1f} %, held out {100 * s['held_out']:.1f} %")
    wall = time.time() - t_start
    print(f"{len(cache)} candidates in {wall:.0f} s")
    if args.out:
        args.out.write_text(json.dumps({
            "argv": sys.argv, "split": args.split, "seed": args.seed, "group": args.group,
            "smooth": args.smooth,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "wall_s": wall,
            "candidates": len(cache), "neighbour_reference": reference,
            "flat_reference": flat, "phase_information": phase_info,
            "rows": {k: {"setting": v[0], **v[1]} for k, v in rows.items()}}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
