"""Every class of bad input is refused by one schema-derived check before any work, the same
way by every command, naming where the value came from (docs/sweeps.md, "Checks"): shapes,
meaningless models (a control period too long, no stepping within the horizon), duplicate
and equivalent axis values, sources and overrides, map entries that could not be drawn,
undefined ratios, folders that are not a finished sweep, and the stage line printed at once.
All in-process and refused before compiling anything (none of these tests compiles)."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from tiny_sweep import TINY

from lipmjax.app.cli import main as cli_main
from lipmjax.core.params import ParameterError, Params, set_by_name, validate
from lipmjax.scenarios.config import ConfigError, load_config
from lipmjax.scenarios.tune_config import load_tune_config

ROOT = Path(__file__).resolve().parents[1]



def _write(tmp_path: Path, body: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


def _refused(capsys, argv: list[str]) -> str:
    """Run the CLI in-process: exit code 2 and one error line, no traceback."""
    assert cli_main(argv) == 2, argv
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith("lipmjax: error:")]
    assert len(lines) == 1, err
    return lines[0]


# ------------------------------------------------------------------------------ shapes

@pytest.mark.parametrize("name,value,msg", [
    ("robot.sole_half", [0.0495], "must be a list of 2 numbers, got 1 value"),
    ("robot.sole_half", 0.04, "must be a list of 2 numbers, got a scalar"),
    ("robot.sole_half", [0.04, 0.03, 0.02], "must be a list of 2 numbers, got 3 values"),
    ("robot.z0", [0.26, 0.3], "must be a scalar (one number), got 2 values"),
    ("initial.com_pos", [0.0, 0.005, 0.0], "must be a list of 2 numbers, got 3 values"),
    ("oscillator.q", [[1.5, 1.5]], "must be a list of 2 numbers, got an array of shape"),
    ("proposed.k_p", "abc", "must be a number"),
    ("reference.recenter", [True, False], "must be a scalar"),
])
def test_every_leaf_has_its_fields_shape(name, value, msg):
    """The shape comes from the field's default (lipmjax/core/params.py): nothing is indexed out of
    range, broadcast or silently truncated later."""
    with pytest.raises(ParameterError) as err:
        validate(set_by_name(Params(), name, value))
    assert f"'{name}'" in str(err.value) and msg in str(err.value)


def test_batched_leaves_keep_their_field_shape_after_the_batch_axes():
    validate(set_by_name(Params(), "robot.z0", np.array([0.26, 0.3])), batched=True)
    validate(set_by_name(Params(), "robot.sole_half", np.full((3, 2), 0.04)), batched=True)
    with pytest.raises(ParameterError, match="must be a list of 2 numbers"):
        validate(set_by_name(Params(), "robot.sole_half", np.full((3, 1), 0.04)), batched=True)


@pytest.mark.parametrize("argv,msg", [
    (["rollout", "--set", "robot.sole_half=[0.0495]"],
     "--set robot.sole_half=[0.0495]: parameter 'robot.sole_half' = [0.0495]: must be a list of 2"),
    (["rollout", "--set", "robot.sole_half=0.04"], "got a scalar"),
    (["rollout", "--set", "robot.sole_half=[0.04,0.03,0.02]"], "got 3 values"),
    (["rollout", "--set", "robot.z0=[0.26,0.3]"], "'robot.z0' = [0.26, 0.3]: must be a scalar"),
])
def test_rollout_refuses_wrong_shapes_naming_the_flag(capsys, argv, msg):
    assert msg in _refused(capsys, argv)


def test_sweep_refuses_wrong_shapes_and_vector_axes(tmp_path, capsys):
    cfg = str(_write(tmp_path, TINY))
    line = _refused(capsys, ["sweep", cfg, "--set", "params.robot.sole_half=[0.0495]"])
    assert "--set params.robot.sole_half=[0.0495]: parameter 'robot.sole_half'" in line
    line = _refused(capsys, ["sweep", cfg, "--set", "axes.initial.com_pos=[0.0,0.005]"])
    assert "axes.initial.com_pos" in line and "cannot be an axis" in line
    line = _refused(capsys, ["sweep", str(_write(tmp_path, TINY + '\n[params]\n"robot.z0" = [0.26, 0.3]\n',
                                                 "p.toml"))])
    assert "p.toml: [params]: parameter 'robot.z0' = [0.26, 0.3]: must be a scalar" in line


# --------------------------------------------------------------- meaningless models

def test_check_model_bounds_come_from_the_dynamics():
    """The control period must give MIN_TICKS_PER_STEP ticks per step of the unpushed cycle,
    pi / (zeta sqrt(q_y)) = 0.418 s for mighty; a step must fit the horizon."""
    from lipmjax.core.params import MIN_TICKS_PER_STEP, check_model, step_time

    p = Params()
    zeta = np.sqrt(9.8 / 0.26)
    assert step_time(p) == pytest.approx(np.pi / (zeta * np.sqrt(1.5)))
    limit = step_time(p) / MIN_TICKS_PER_STEP
    check_model(p.replace(dt=limit * 0.99), 5.0, "--horizon")
    with pytest.raises(ParameterError, match="control period too long"):
        check_model(p.replace(dt=limit * 1.01), 5.0, "--horizon")
    with pytest.raises(ParameterError, match="no steady stepping cycle within --horizon"):
        check_model(p, 0.9 * step_time(p), "--horizon")
    # no limit cycle (a regulator standing still): no step is expected, a short horizon is fine
    regulator = set_by_name(p, "oscillator.rho", [0.0, 0.0])
    check_model(regulator, 0.1, "--horizon")


@pytest.mark.parametrize("name,value,msg", [
    ("robot.z0", 1000, "no steady stepping cycle within"),
    ("dt", 0.5, "control period too long for the dynamics"),
])
def test_rollout_sweep_tune_refuse_a_meaningless_model_the_same_way(tmp_path, capsys, name,
                                                                    value, msg):
    """``rollout --set robot.z0=1000`` used to report "no fall, 0 steps" (the sweep refused
    it), ``--set dt=0.5`` a fall before the push: every command now refuses both with the
    same reason, naming the flag that set the value."""
    ro = _refused(capsys, ["rollout", "--set", f"{name}={value}"])
    sw = _refused(capsys, ["sweep", str(_write(tmp_path, TINY)), "--set",
                           f"params.{name}={value}"])
    tu = _refused(capsys, ["tune", str(ROOT / "sweeps/tune_smoke.toml"), "--out",
                           str(tmp_path / "t"), "--set", f"params.{name}={value}"])
    assert f"--set {name}={value}:" in ro and msg in ro
    for line in (sw, tu):
        assert f"--set params.{name}={value}:" in line and msg in line
    reason = {line.split(" lasts ", 1)[1] for line in (ro, sw, tu)}
    assert len(reason) == 1, reason  # the same step time, causes and advice
    # a sweep axis value is checked alone, the same way
    line = _refused(capsys, ["sweep", str(_write(tmp_path, TINY)), "--set",
                             f"axes.{name}=[{Params().dt if name == 'dt' else 0.26},{value}]"])
    assert msg in line and f"--set axes.{name}=" in line


def test_replay_validates_through_the_same_function(tmp_path):
    """replay and plot read the manifest's config through parse_config: the same checks."""
    from lipmjax.scenarios.config import parse_config

    raw = {"sweep": {"name": "x", "methods": ["proposed"], "horizon": 4.0, "output": "o"},
           "axes": {"magnitude": [0.0], "duration": [0.1], "onset": [2.0]},
           "params": {"robot.z0": 1000.0}}
    with pytest.raises(ConfigError, match="manifest.json: \\[params\\]: no steady stepping"):
        parse_config(raw, "manifest.json")


# ------------------------------------------------------------- duplicates, equivalents

@pytest.mark.parametrize("axis,values,msg", [
    ("magnitude", "[10.0, 10.0, 20.0]", "lists 10 twice"),
    ("magnitude", '{"start": 0, "stop": 0, "num": 3}', "lists 0 twice"),
    ("onset", "[2.0, 2.0000000000001]", "lists 2.0 and 2.0000000000001, the same value within"),
    ("direction", "[90.0, 450.0]", "the same value (mod 360 deg)"),
    ("direction", '["toward_swing", "toward_swing"]', "lists 'toward_swing' twice"),
    ("landing.target", '["icp", "ICP"]', "lists 'icp' and 'ICP', the same value (one choice)"),
    ("proposed.k_p", "[80.0, 80.0]", "lists 80 twice"),
])
def test_duplicate_and_equivalent_axis_values_are_refused(tmp_path, axis, values, msg):
    """A repeated value weighted the no-fall fraction silently (83.3 % -> 88.9 %)."""
    with pytest.raises(ConfigError) as err:
        load_config(_write(tmp_path, TINY), {f"axes.{axis}": json.loads(values)})
    assert msg in str(err.value) and f"--set axes.{axis}=" in str(err.value)


def test_duplicate_tune_push_values_are_refused():
    with pytest.raises(ConfigError, match="--set train.duration=\\[0.1,0.1\\]: train.duration "
                                          "= \\[0.1, 0.1\\]: lists 0.1 twice"):
        load_tune_config(ROOT / "sweeps/tune_smoke.toml", {"train.duration": [0.1, 0.1]})


def test_duplicate_gain_scan_values_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="sensitivity.gains.proposed.k_p = \\[80, 80\\]: lists"):
        load_config(_write(tmp_path, TINY + '\n[sensitivity.gains]\n"proposed.k_p" = [80.0, 80.0]\n'))


# ------------------------------------------------------------ sources and overrides

def test_sources_are_named_and_overrides_stated(tmp_path, capsys):
    cfg = _write(tmp_path, TINY)
    bad = _write(tmp_path, '[params]\n"robot.mas" = 3.0\n', "bad.toml")
    line = _refused(capsys, ["sweep", str(cfg), "--params", str(bad)])
    assert line.startswith(f"lipmjax: error: --params {bad}: unknown parameter 'robot.mas'")
    tuned = _write(tmp_path, '[params]\n"proposed.k_p" = 90.0\n', "tuned.toml")
    notes: list[str] = []
    loaded = load_config(cfg, {"params.proposed.k_p": 80.0}, tuned, notes)
    assert loaded.params["proposed.k_p"] == 80.0
    assert notes == [f"--set params.proposed.k_p=80.0 overrides params.proposed.k_p = 90.0 "
                     f"from --params {tuned}"]
    line = _refused(capsys, ["sweep", str(cfg), "--set", "sweep.horizon=-1"])
    assert line.startswith("lipmjax: error: --set sweep.horizon=-1: sweep.horizon = -1")
    # rollout: --set over --magnitude is said (before the model check refuses dt)
    assert cli_main(["rollout", "--magnitude", "20", "--set", "push.magnitude=30", "--set",
                     "dt=0.5"]) == 2
    assert "note: --set push.magnitude=30 overrides --magnitude 20" in capsys.readouterr().err


def test_tune_set_reaches_a_gains_bounds():
    notes: list[str] = []
    cfg = load_tune_config(ROOT / "sweeps/tune_smoke.toml", {"gains.proposed.k_p": [40.0, 200.0]},
                           notes)
    assert cfg.gains["proposed.k_p"] == [40.0, 200.0]
    with pytest.raises(ConfigError, match="--set gains.robot.z0=\\[0.2,1000\\]: .*bound 1000"):
        load_tune_config(ROOT / "sweeps/tune_smoke.toml", {"gains.robot.z0": [0.2, 1000]})


# --------------------------------------------------- everything drawn is checked first

@pytest.mark.parametrize("maps,msg", [
    ('{ x = "magnitude", y = "magnitude" }', "x = y = 'magnitude'"),
    ('{ x = "magnitude", y = "duration", where = { duration = 0.1 } }', "is both an axis"),
    ('{ x = "magnitude", y = "direction" }', "a map axis must take numbers"),
])
def test_map_entries_that_cannot_be_drawn_are_refused_before_the_sweep(tmp_path, capsys, maps,
                                                                      msg):
    body = TINY.replace("onset = [2.0, 2.3]", 'onset = [2.0, 2.3]\ndirection = ["toward_swing", 0.0]')
    cfg = _write(tmp_path, body + f"\n[plot]\nmaps = [{maps}]\n")
    assert msg in _refused(capsys, ["sweep", str(cfg), "--out", str(tmp_path / "o")])
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------- undefined numbers

def test_ratios_and_largest_recovered_print_undefined_with_a_reason():
    from lipmjax.sweep.report import overall_text, summary_table

    rows = pd.DataFrame({"method": ["previous"] * 2 + ["proposed"] * 2, "fell": [True, True,
                                                                               False, True],
                         "impulse": [1.0, 2.0, 1.0, 2.0], "magnitude": [10.0, 20.0] * 2,
                         "duration": [0.1] * 4, "onset": [2.0] * 4})
    text = overall_text(summary_table(rows, ["previous", "proposed"]), ["previous", "proposed"])
    assert "undefined (no push recovered)" in text
    assert "ratio proposed/previous: undefined (previous recovered no push" in text
    assert "inf" not in text and "nan" not in text


def test_a_gait_that_falls_unpushed_is_said_so():
    """Unpushed rollouts (impulse 0) that fall: counted per method from result rows and from a
    cells table alike, and said in words; none said where every unpushed rollout stands or the
    grid has none."""
    from lipmjax.sweep.report import as_cells, unpushed_falls, unpushed_text

    rows = pd.DataFrame({"method": ["previous"] * 3 + ["proposed"] * 3,
                         "fell": [True, True, True, False, False, True],
                         "impulse": [0.0, 0.0, 2.0] * 2})
    assert unpushed_falls(rows, ["previous", "proposed"]) == {"previous": (2, 2)}
    cells = as_cells(rows).groupby(["method", "impulse"], as_index=False)[["n", "no_fall"]].sum()
    assert unpushed_falls(cells, ["previous", "proposed"]) == {"previous": (2, 2)}
    text = unpushed_text(unpushed_falls(rows, ["previous", "proposed"]))
    assert text.startswith("previous falls unpushed in 2 of 2 rollouts (impulse 0)"), text
    assert unpushed_text(unpushed_falls(rows[rows["method"] == "proposed"], ["proposed"])) == ""
    assert unpushed_falls(rows[rows["impulse"] > 0], ["previous", "proposed"]) == {}


# ------------------------------------------------------------ folders that are not sweeps

def test_a_folder_that_is_not_a_finished_sweep_says_what_it_is(tmp_path, capsys):
    tune = tmp_path / "tune"
    tune.mkdir()
    (tune / "tuned.json").write_text("{}")
    gap = tmp_path / "gap"
    gap.mkdir()
    (gap / "gap.parquet").write_bytes(b"")
    running = tmp_path / "running"
    running.mkdir()
    (running / "manifest.json").write_text(json.dumps({"config": {}, "stage": "running"}))
    empty = tmp_path / "empty"
    empty.mkdir()
    for folder, msg in ((tune, "holds a `lipmjax tune` run's output (tuned.json)"),
                        (gap, "holds a `lipmjax gap` output"),
                        (running, "holds an unfinished sweep (manifest stage 'running'"),
                        (empty, "holds no sweep (no manifest.json)")):
        for argv in (["plot", str(folder)], ["replay", str(folder), "--row", "0"]):
            line = _refused(capsys, argv)
            assert msg in line and "results.parquet' does not exist" not in line, line


# ------------------------------------------------------------------- stage lines

def test_a_long_command_prints_a_stage_line_at_once(tmp_path):
    """The console script prints its first stage line before importing anything (importing
    lipmjax imports JAX: seconds), so `--dry-run` and `replay` are not silent."""
    from lipmjax.app.entry import first_stage

    assert first_stage(["sweep", "c.toml", "--dry-run"]).startswith("lipmjax: sweep (dry run)")
    assert first_stage(["replay", "d", "--row", "0"]).startswith("lipmjax: replay: starting")
    assert first_stage(["sweep", "--help"]) is None and first_stage(["--version"]) is None
    code = ("import sys, time; t0 = time.perf_counter(); sys.argv = ['lipmjax', 'replay', "
            f"{str(tmp_path)!r}, '--row', '0']; import lipmjax.app.entry as e; "
            "print(e.first_stage(sys.argv[1:]), time.perf_counter() - t0, "
            "'jax' in sys.modules)")
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert "replay: starting" in out and out.split()[-1] == "False", out  # JAX not imported yet
    assert time.perf_counter() - t0 < 60  # the interpreter only (no JAX): well under a second


# ------------------------------------------------------------------------ interruptions

GC_CALLBACK = """
import gc, os, signal, sys, time
from lipmjax.app.entry import install_handlers
install_handlers()
fired = []
def callback(phase, info):  # as JAX's _xla_gc_callback: Python ignores its exceptions
    if phase == "start" and not fired:
        fired.append(1)
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):  # the handler runs at one of these bytecodes
            pass
gc.callbacks.append(callback)
try:
    for _ in range(500):
        gc.collect()
        time.sleep(0.01)
    print("lost")
except KeyboardInterrupt:
    print("caught")
"""
FINALISER = """
import os, signal, time
from lipmjax.app.entry import install_handlers
install_handlers()
class Dropped:
    def __del__(self):  # Python ignores a finaliser's exceptions too
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):
            pass
try:
    Dropped()
    for _ in range(500):
        time.sleep(0.01)
    print("lost")
except KeyboardInterrupt:
    print("caught")
"""


@pytest.mark.parametrize("code", [GC_CALLBACK, FINALISER], ids=["gc_callback", "finaliser"])
def test_an_interrupt_inside_an_ignored_callback_is_not_lost(code):
    """A Ctrl-C whose handler runs inside JAX's garbage-collection callback or a finaliser
    used to print "Exception ignored ... Traceback" and be lost: it is raised in the main code."""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert res.stdout.strip() == "caught", (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr and "Exception ignored" not in res.stderr, res.stderr
