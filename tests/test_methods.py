"""The stepping-method registry: a third, simple method registered from outside the package
runs in a rollout, through the CLI and in a small sweep, exactly as the built-in ones do
(CONTRIBUTING.md, "How to add a stepping method", walks through this very method)."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import pandas as pd
import pytest

from lipmjax import methods
from lipmjax.app.cli import main as cli_main
from lipmjax.backends.point_mass import rollout
from lipmjax.core.params import Params, as_arrays
from lipmjax.core.stepping import SteppingMethod, SwingInput
from lipmjax.core.vec import Vec3
from lipmjax.methods import previous


def capture_point_swing(params, s: SwingInput):
    """Capture-point stepping with bang-bang lift: the swing foot is sent to the landing
    position (eq. 18: the ICP clamped to F_R) at the nominal lift height while the LIPM
    potential is positive (the COM approaches the ZMP), to the floor once it is negative, by
    the PD tracking of eq. (21) with the previous method's gains."""
    prev = params.previous
    target = Vec3(s.landing.x, s.landing.y, jnp.where(s.phi > 0.0, prev.h, 0.0))
    pos, vel = previous.pd_track(s.swing_pos, s.swing_vel, target, prev.kp, prev.kd, params.dt)
    return pos, vel, jnp.zeros_like(s.phi)


CAPTURE_POINT = SteppingMethod(
    name="capture_point", summary="bang-bang lift on the sign of Phi, PD to the capture point",
    swing=capture_point_swing, lift_height=lambda params: params.previous.h)


@pytest.fixture(scope="module")
def registered():
    methods.register(CAPTURE_POINT)
    yield CAPTURE_POINT
    methods.unregister(CAPTURE_POINT.name)


def test_registry_lookup(registered):
    assert methods.get("capture_point") is CAPTURE_POINT
    assert methods.Method["CAPTURE_POINT"] is CAPTURE_POINT
    assert methods.Method.PREVIOUS is previous.METHOD
    assert [m.name for m in methods.Method][:2] == ["previous", "proposed"]
    with pytest.raises(ValueError, match="unknown stepping method 'walk'.*capture_point"):
        methods.get("walk")
    with pytest.raises(ValueError, match="already registered"):
        methods.register(SteppingMethod("previous", "", capture_point_swing, lambda p: 0.0))


def test_third_method_steps_in_place_and_recovers(registered):
    run = jax.jit(rollout, static_argnums=(1, 2, 3))
    base = as_arrays(Params())
    _, out, trace = run(base, CAPTURE_POINT, 1000, True)
    assert not bool(out.fell)
    assert int(out.steps) >= 20  # 10 s of stepping in place: about 24 steps
    assert bool(out.regained)
    # the foot reaches the nominal height each step: a real lift, not a shuffle
    assert float(jnp.max(trace.foot_pos[:, :, 2])) > 0.8 * float(Params().previous.h)
    pushed = as_arrays(Params().replace(push=Params().push.replace(
        magnitude=10.0, duration=0.1, onset=2.3, toward_swing=True)))
    # 5 s at dt = 0.01 s: the CLI's default horizon, so the program is the CLI test's below (the
    # compilation cache serves it)
    _, out, _ = run(pushed, CAPTURE_POINT, 500, False)
    assert not bool(out.fell)


def test_third_method_in_the_cli_and_a_sweep(registered, tmp_path: Path, capsys):
    assert cli_main(["rollout", "--method", "capture_point", "--magnitude", "10",
                     "--duration", "0.1", "--onset", "2.3", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["method"] == "capture_point" and rec["fell"] is False
    cfg = tmp_path / "three.toml"
    cfg.write_text(f"""
[sweep]
name = "three"
methods = ["capture_point"]
horizon = 4.0
output = "{tmp_path / 'out'}"

[axes]
magnitude = [0.0, 10.0, 80.0]
duration = [0.1]
onset = [2.3]
""")
    assert cli_main(["sweep", str(cfg), "--no-progress"]) == 0
    df = pd.read_parquet(tmp_path / "out" / "results.parquet")
    cp = df[df["method"] == "capture_point"].sort_values("magnitude")
    assert len(cp) == 3
    assert cp["fell"].tolist() == [False, False, True]  # 80 N x 0.1 s is past every limit


def test_unregistered_method_is_a_config_error(registered, tmp_path: Path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("""
[sweep]
name = "bad"
methods = ["walking"]
horizon = 4.0
output = "unused"

[axes]
magnitude = [0.0]
duration = [0.1]
onset = [2.3]
""")
    assert cli_main(["sweep", str(cfg), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "unknown stepping method 'walking'" in err and "capture_point" in err


def test_switch_runs_each_rows_own_method():
    """``stepping.switch`` (several methods in one program, as the MJX tests run both): under
    vmap with a per-row method index each row's outcome is its own method's rollout, for the
    built-in methods and the registered third one alike."""
    from lipmjax.core.params import stack
    from lipmjax.core.stepping import switch

    names = ("previous", "proposed", CAPTURE_POINT)
    base = Params()
    p = base.replace(push=base.push.replace(magnitude=25.0, duration=0.1, onset=2.0,
                                            toward_swing=True))
    rows = stack([p] * len(names))
    both = jax.jit(jax.vmap(lambda q, i: rollout(q, switch(names, i), 500)[1]))(
        rows, jnp.arange(len(names)))
    single = jax.jit(rollout, static_argnums=(1, 2, 3))  # the CLI's program (its 5 s horizon)
    for i, name in enumerate(names):
        one = single(as_arrays(p), methods.get(name), 500, False)[1]
        assert bool(both.fell[i]) == bool(one.fell) and int(both.steps[i]) == int(one.steps)
        assert int(both.criterion[i]) == int(one.criterion)
        assert float(both.impulse.y[i]) == pytest.approx(float(one.impulse.y), rel=1e-6)
        assert float(both.fall_time[i]) == pytest.approx(float(one.fall_time), abs=1e-6)
        assert float(both.peak_width[i]) == pytest.approx(float(one.peak_width), rel=1e-6)
    # the methods really differ on this push (peak step widths 85, 129 and 128 mm)
    widths = sorted(float(w) for w in both.peak_width)
    assert widths[1] - widths[0] > 0.01 and widths[2] - widths[1] > 1e-4
