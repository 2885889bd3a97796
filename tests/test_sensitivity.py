"""One-at-a-time sensitivity sweeps, categorical parameter axes, the in-place acceptance and the
discrete stability limit of the foot-tracking loop."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from lipmjax.app.cli import main as cli_main
from lipmjax.core.params import Params
from lipmjax.methods import proposed
from lipmjax.scenarios.config import ConfigError, parse_config
from lipmjax.scenarios.grid import scenario_grid
from lipmjax.sweep import report

BASE = {
    "sweep": {"name": "sens", "methods": ["previous", "proposed"], "horizon": 4.0,
              "output": "unused"},
    "axes": {"impulse": [1.0, 3.0, 6.0], "duration": [0.1], "onset": [2.0, 2.3],
             "direction": ["toward_swing"], "landing.target": ["icp", "regulator_zmp"]},
    "sensitivity": {"gains": {"previous.kp": [300.0, 10000.0], "proposed.k_p": [40.0]}},
}


SENS_TOML = """
[sweep]
name = "sens"
methods = ["previous"]
horizon = 4.0
output = "{out}"

[axes]
impulse = [1.0, 3.0, 6.0]
duration = [0.1]
onset = [2.0, 2.3]
direction = ["toward_swing"]
"landing.target" = ["icp", "regulator_zmp"]

[sensitivity.gains]
"previous.kp" = [300.0, 10000.0]
"""


def _cfg(**changes):
    raw = json.loads(json.dumps(BASE))
    for key, value in changes.items():
        section, _, name = key.partition("__")
        raw[section][name] = value
    return parse_config(raw)


def test_one_at_a_time_grid():
    cfg = _cfg()
    grid = scenario_grid(cfg)
    per_setting = 3 * 1 * 2 * 2  # impulses x durations x onsets x landing rules
    assert len(grid) == per_setting * (1 + 2 + 1)  # base + 2 + 1 values
    assert grid["varied"].value_counts().to_dict() == {
        "base": per_setting, "previous.kp": 2 * per_setting, "proposed.k_p": per_setting}
    # each gain takes its listed values only where it is varied, its default elsewhere
    kp, k_p = float(Params().previous.kp), float(Params().proposed.k_p)
    assert set(grid.loc[grid["varied"] != "previous.kp", "previous.kp"]) == {kp}
    assert set(grid.loc[grid["varied"] == "previous.kp", "previous.kp"]) == {300.0, 10000.0}
    assert set(grid.loc[grid["varied"] != "proposed.k_p", "proposed.k_p"]) == {k_p}
    assert grid["scenario"].is_unique


@pytest.mark.parametrize("changes, message", [
    ({"axes__landing.target": ["icp", "zmp"]}, "'landing.target' = 'zmp'"),
    ({"axes__landing.target": [0.0, 1.0]}, "must be one of 'icp', 'regulator_zmp'"),
    ({"axes__reference.recenter": [0.0, 1.0]}, "must be true or false"),
    ({"sensitivity__gains": {"previous.kpp": [1.0]}}, "did you mean 'previous.kp'"),
    ({"sensitivity__gains": {"landing.target": [1.0]}}, "sensitivity.gains"),
    ({"sensitivity__gains": {"previous.kp": [-5.0]}}, "'previous.kp' = -5"),
    ({"sensitivity__gains": {"previous.kp": []}}, "at least one value"),
])
def test_bad_sensitivity_and_choice_axes(changes, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(".", r"\.")):
        _cfg(**changes)


def test_sensitivity_sweep_end_to_end(tmp_path: Path):
    """A small sensitivity sweep: the table holds the setting columns, acceptance.parquet one
    row per (method, setting), sensitivity.csv the per-setting summary whose base no-fall
    fraction is the table's, and the figures are written."""
    cfg_path = tmp_path / "sens.toml"
    cfg_path.write_text(SENS_TOML.format(out=tmp_path / "out"))
    assert cli_main(["sweep", str(cfg_path), "--no-progress"]) == 0
    out = tmp_path / "out"
    df = pd.read_parquet(out / "results.parquet")
    assert {"varied", "previous.kp", "landing.target"} <= set(df.columns)
    assert set(df["landing.target"]) == {"icp", "regulator_zmp"}
    acc = pd.read_parquet(out / "acceptance.parquet")
    assert len(acc) == 2 * 3  # landing rules x settings (base and two K_p)
    # K_p = 300 s^-2 cannot lift the foot: the acceptance must catch it; the defaults pass
    prev = acc[acc["method"] == "previous"]
    assert not prev.loc[prev["previous.kp"] == 300.0, "passed"].any()
    assert prev.loc[prev["varied"] == "base", "passed"].all()
    sens = pd.read_csv(out / "sensitivity.csv")
    base = sens[(sens["varied"] == "base") & (sens["method"] == "previous")
                & (sens["landing.target"] == "icp")]
    rows = df[(df["varied"] == "base") & (df["method"] == "previous")
              & (df["landing.target"] == "icp")]
    assert base["no_fall_fraction"].iloc[0] == pytest.approx(1.0 - rows["fell"].mean())
    for metric in ("no_fall_fraction", "mean_recoverable_impulse"):
        assert (out / f"sensitivity_{metric}.png").stat().st_size > 10_000
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["capture"]) == {"previous"}


def test_recoverable_impulse():
    """The largest impulse below which every impulse of the cell was recovered."""
    df = pd.DataFrame({
        "cell": ["a"] * 4 + ["b"] * 3 + ["c"] * 2,
        "impulse": [1.0, 2.0, 3.0, 4.0, 1.0, 2.0, 3.0, 1.0, 2.0],
        "fell": [False, False, True, False, False, False, False, True, True],
    })
    got = report.recoverable_impulse(df, ["cell"]).set_index("cell")
    # a: 4 N s is recovered again above a fall at 3: not counted; b: never falls (clipped)
    assert got["recoverable"].to_dict() == {"a": 2.0, "b": 3.0, "c": 0.0}
    assert got["clipped"].to_dict() == {"a": False, "b": True, "c": False}


def _diverges(gain: float, k_d: float, dt: float, ticks: int = 4000) -> bool:
    """The position loop v_ref = -g x closed through eq. (36)'s backward Euler
    (proposed.track_velocity), iterated from x = 1: does it grow?"""
    x, v = 1.0, 0.0
    for _ in range(ticks):
        x, v = proposed.track_velocity(x, v, -gain * x, k_d, dt)
    return abs(x) > 1.0


# [-] how close to the limit the two probes sit: the growth rate at 1 % past the limit is
# |z| ~ 1 + 1e-3 per tick, visible within the 4000 ticks of _diverges
LIMIT_MARGIN = 0.01


@pytest.mark.parametrize("k_d, dt", [(100.0, 0.01), (30.0, 0.01), (100.0, 0.005)])
def test_tracking_gain_limit_is_the_discrete_stability_boundary(k_d, dt):
    limit = proposed.tracking_gain_limit(k_d, dt)
    assert not _diverges(limit * (1 - LIMIT_MARGIN), k_d, dt)
    assert _diverges(limit * (1 + LIMIT_MARGIN), k_d, dt)


def test_stability_limits_of_the_defaults():
    lim = proposed.stability_limits(Params())
    # K_D = 100 s^-1, dt = 0.01 s: loop gain 600 s^-1; beyond_gain 2; v_max 100, a 0.2
    assert lim["proposed.k_p"] == pytest.approx(300.0)
    assert lim["proposed.a"] == pytest.approx(6.0)
    assert lim["proposed.v_max"] == pytest.approx(3000.0)
    # k_p beyond_gain = 240 s^-1: K_D < 4 / (dt^2 240 - 2 dt) = 1000 s^-1
    assert lim["proposed.k_d"] == pytest.approx(1000.0)
    assert not _diverges(240.0, 0.99 * lim["proposed.k_d"], 0.01)
    assert _diverges(240.0, 1.01 * lim["proposed.k_d"], 0.01)
