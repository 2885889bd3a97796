"""CONTRIBUTING.md's walkthroughs, run: a stepping method with its own gains and stability limit,
and a new push axis, added through the public registries alone (no file of the package
edited), then used by a rollout, a scenarios sweep, a cells sweep, a tuning run and a replay,
as the built-in ones are."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from lipmjax import methods
from lipmjax.backends.point_mass import rollout
from lipmjax.core.params import Leaf, ParameterError, Params, as_arrays, leaf_names, real, validate
from lipmjax.core.stepping import SteppingMethod, SwingInput
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec3
from lipmjax.io.columns import describe
from lipmjax.scenarios import axes
from lipmjax.scenarios.config import ConfigError, parse_config
from lipmjax.scenarios.tune_config import parse_tune_config
from lipmjax.sweep.replay import compare, replay_row
from lipmjax.sweep.runner import run_sweep
from lipmjax.tune import objective
from lipmjax.tune.run import run_tune

# ----------------------------------------------------------------- the walkthroughs' plug-ins


@pytree_dataclass
class FirstOrderGains(Struct):
    """Gains of the first-order method (``params.first_order``).

    Attributes:
      k: () [1/s] foot position gain: v_ref = k (target - foot).
      h: () [m] lift height while the LIPM potential is positive.
    """

    k: Leaf = real(120.0, "1/s", low=0.0, low_open=True)
    h: Leaf = real(0.025, "m", low=0.0, low_open=True)


def first_order_swing(params, s: SwingInput):
    """The swing foot sent to the landing position (eq. 18), lifted to h while Phi > 0 and
    lowered once it is negative, by a first-order position loop integrated by explicit
    Euler: x' = x + dt k (target - x)."""
    g = params.first_order
    target = Vec3(s.landing.x, s.landing.y, jnp.where(s.phi > 0.0, g.h, 0.0))
    vel = g.k * (target - s.swing_pos)
    return s.swing_pos + params.dt * vel, vel, jnp.zeros_like(s.phi)


def first_order_limits(params) -> dict[str, float]:
    """Explicit Euler of x' = -k x is stable while dt k < 2: k < 2 / dt (200 1/s at 0.01 s)."""
    return {"first_order.k": 2.0 / float(params.dt)}


FIRST_ORDER = SteppingMethod(
    name="first_order", summary="first-order foot loop to the capture point, lift on Phi > 0",
    swing=first_order_swing, lift_height=lambda params: params.first_order.h,
    gains=FirstOrderGains, stability_limits=first_order_limits)

# a push given in body weights: the magnitude is weight * m * g of the sweep's robot
BODY_WEIGHTS = axes.PushAxis(
    "weight", "-", "push magnitude [body weights]", axes.STRENGTH,
    "push magnitude in body weights: magnitude / (robot.mass * robot.g)", low=0.0,
    derive=lambda ctx, w: {"push.magnitude": w * float(ctx.base.robot.mass)
                           * float(ctx.base.robot.g)})


@pytest.fixture(scope="module")
def plugged():
    methods.register(FIRST_ORDER)
    axes.register(BODY_WEIGHTS)
    yield
    axes.unregister(BODY_WEIGHTS.name)
    methods.unregister(FIRST_ORDER.name)


SWEEP = """
[sweep]
name = "plugged"
methods = ["first_order", "previous"]
horizon = 3.0
output = "unused"
chunk_size = 16
{table}

[axes]
weight = [0.0, 0.05, 1.5]
duration = [0.1]
onset = [2.0]
"first_order.k" = [120.0, 160.0]
"""


def _cfg(table: str = ""):
    import tomllib

    return parse_config(tomllib.loads(SWEEP.format(table=table)), "plugged.toml")


# --------------------------------------------------------------------------------- the tests


def test_the_method_brings_its_gains_and_limits(plugged):
    p = Params()
    assert float(p.first_order.k) == 120.0 and "first_order.k" in leaf_names()
    assert methods.get("first_order") is FIRST_ORDER
    with pytest.raises(ParameterError, match="'first_order.k' = -1: must be > 0"):
        validate(p.replace(first_order=p.first_order.replace(k=-1.0)))
    base = Params()
    assert objective.stability_violation([250.0], ["first_order.k"], base, "first_order") == (
        "first_order.k = 250 >= stability limit 200")
    assert objective.project_stable([250.0], ["first_order.k"], base, "first_order")[0] < 200.0


def test_the_axis_is_a_row_every_table_reads(plugged):
    assert describe("weight").unit == "-" and "body weights" in describe("weight").meaning
    assert axes.label("weight") == "push magnitude [body weights]"
    with pytest.raises(ConfigError, match="axes.weight value -1: must be >= 0"):
        import tomllib

        parse_config(tomllib.loads(SWEEP.format(table="").replace("0.0, 0.05", "-1.0, 0.05")),
                     "bad.toml")
    with pytest.raises(ConfigError, match="give exactly one strength axis"):
        import tomllib

        parse_config(tomllib.loads(SWEEP.format(table="").replace(
            "weight = [", "magnitude = [1.0]\nweight = [")), "bad.toml")


def test_rollout_steps_in_place_and_takes_a_small_push(plugged):
    run = jax.jit(rollout, static_argnums=(1, 2, 3))
    _, out, trace = run(as_arrays(Params()), FIRST_ORDER, 600, True)
    assert not bool(out.fell) and int(out.steps) >= 10
    assert float(jnp.max(trace.foot_pos[:, :, 2])) > 0.8 * float(Params().first_order.h)


@pytest.fixture(scope="module")
def scenarios_sweep(plugged, tmp_path_factory):
    out = tmp_path_factory.mktemp("plugged") / "scenarios"
    cfg = _cfg()
    run_sweep(cfg, out, progress=False, log=lambda *_: None)
    return cfg, out


def test_a_scenarios_sweep_of_both(scenarios_sweep):
    cfg, out = scenarios_sweep
    df = pd.read_parquet(out / "results.parquet")
    assert set(df["method"]) == {"first_order", "previous"}
    assert "weight" in df and "first_order.k" in df
    base = cfg.base_params()
    np.testing.assert_allclose(df["magnitude"], df["weight"] * float(base.robot.mass)
                               * float(base.robot.g), rtol=1e-12)
    mine = df[df["method"] == "first_order"]
    assert len(mine) == 6
    # an unpushed robot stands, a push of 1.5 body weights for 0.1 s (8.1 N s) fells it
    assert not mine[mine["weight"] == 0.0]["fell"].any()
    assert mine[mine["weight"] == 1.5]["fell"].all()


def test_a_replay_of_a_row_equals_the_stored_row(scenarios_sweep):
    cfg, out = scenarios_sweep
    import json

    manifest = json.loads((out / "manifest.json").read_text())
    df = pd.read_parquet(out / "results.parquet")
    row = df[(df["method"] == "first_order") & (df["weight"] == 0.05)].iloc[0]
    res = replay_row(cfg, manifest, row)
    assert compare(row, res["outcome"]) == {}


def test_a_cells_sweep(plugged, tmp_path):
    cfg = _cfg('table = "cells"\nreplicas = 2\n\n[jitter]\ncom_pos = 0.0002')
    run_sweep(cfg, tmp_path / "cells", progress=False, log=lambda *_: None)
    cells = pd.read_parquet(tmp_path / "cells" / "cells.parquet")
    mine = cells[cells["method"] == "first_order"]
    assert "weight" in cells and len(mine) == 6 and (mine["n"] == 2).all()
    assert (mine[mine["weight"] == 0.0]["no_fall"] == 2).all()


def test_tuning_its_gain_within_its_stability_limit(plugged, tmp_path):
    import tomllib

    cfg = parse_tune_config(tomllib.loads("""
[tune]
name = "plugged"
methods = ["first_order"]
optimizer = "random"
budget = 12
seed = 0
horizon = 4.0

[gains]
"first_order.k" = [60.0, 250.0]

[train]
weight = [0.05, 0.1]
duration = [0.1]
onset_phase = [0.0, 0.5]

[heldout]
weight = [0.075]
duration = [0.15]
onset_phase = [0.25]
"""), "plugged_tune.toml")
    (res,) = run_tune(cfg, tmp_path / "tune", progress=False, log=lambda *_: None)
    assert res["method"] == "first_order" and set(res["gains"]) == {"first_order.k"}
    assert 60.0 <= res["gains"]["first_order.k"] < 200.0  # inside the stability limit
