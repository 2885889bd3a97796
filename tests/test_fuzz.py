"""A fuzzing test of the whole command line (hypothesis): random mutations of the shipped
configs and of command lines (wrong types and shapes, NaN and inf, out-of-range values,
duplicates, unknown keys, swapped or mismatched folders, bad environment variables). For every
generated case the CLI must either refuse it with exit code 2 and one ``lipmjax: error:`` line
(argparse's own usage error for a malformed option), no traceback, or accept it, and then what
reaches the work (the rollout, the sweep runner, the dry run, the tuner, the replay) must be
valid: every parameter of every scenario passes the schema's checks and the model check, with
no NaN or inf anywhere. The work itself is replaced by a recorder here (accepted cases would
compile); signals at random times of real sweep and tune runs (exit 130, and the same command
then finishing with the uninterrupted run's table) are the long profile's
(``FUZZ_PROFILE=long``; docs/sweeps.md, "Fuzzing the CLI").

CI profile: ``FUZZ_EXAMPLES`` cases, about 40 s. Long profile: ``FUZZ_PROFILE=long``
(``FUZZ_EXAMPLES_LONG`` cases, default 3000), by hand:
``FUZZ_PROFILE=long python -m pytest -n 0 -s tests/test_fuzz.py``; it prints the count of
cases and outcomes.
"""

from __future__ import annotations

import collections
import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tiny_sweep import TINY

from lipmjax.app.cli import main as cli_main
from lipmjax.core.params import check_model, field_shape, iter_fields, leaf_names, validate

ROOT = Path(__file__).resolve().parents[1]
LONG = os.environ.get("FUZZ_PROFILE") == "long"
FUZZ_EXAMPLES = 400  # CI: about 40 s on a loaded 2-core machine (nothing compiles)
LONG_EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES_LONG", "3000"))
OUTCOMES: collections.Counter = collections.Counter()

SWEEPS = sorted(p.name for p in (ROOT / "sweeps").glob("*.toml") if "tune" not in p.name
                or "compare" in p.name)
TUNES = sorted(p.name for p in (ROOT / "sweeps").glob("tune_*.toml")
               if "tune" in tomllib.loads(p.read_text()))
SWEEPS = [n for n in SWEEPS if "sweep" in tomllib.loads((ROOT / "sweeps" / n).read_text())]


class Accepted(Exception):
    """Raised by the recorder that replaces the work: the CLI accepted the case."""


# ---------------------------------------------------------------------- strategies

NASTY_NUMBERS = st.sampled_from([0.0, -0.0, -1.0, 1.0, 1e-300, 1e300, -1e300, 0.5, 1000.0,
                                 float("nan"), float("inf"), float("-inf"), 2.0, 0.01, 90.0,
                                 450.0, 1e-9])
NUMBER = st.one_of(NASTY_NUMBERS, st.floats(allow_nan=True, allow_infinity=True),
                   st.integers(-10**6, 10**6))
SCALAR = st.one_of(NUMBER, st.booleans(), st.none(),
                   st.sampled_from(["abc", "", "toward_swing", "icp", "regulator_zmp", "nan",
                                    "1e999", "ICP", "0x10"]))
VALUE = st.recursive(SCALAR, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(["start", "stop", "num", "x"]),
                                                 inner, max_size=3)), max_leaves=6)


def _json(value) -> str:
    return json.dumps(value, allow_nan=True)  # NaN / Infinity: json.loads reads them back


def _typo(name: str) -> st.SearchStrategy[str]:
    return st.sampled_from([name, name + "x", name[:-1], name.upper(), name.replace(".", "_"),
                            "x." + name])


PARAM_NAMES = st.one_of(st.sampled_from(leaf_names()),
                        st.sampled_from(leaf_names()).flatmap(_typo))


def _flat_keys(raw: dict, prefix: str = "") -> list[str]:
    keys = []
    for k, v in raw.items():
        if isinstance(v, dict) and k not in ("params", "axes", "gains", "where"):
            keys += _flat_keys(v, f"{prefix}{k}.")
        elif isinstance(v, dict):
            keys += [f"{prefix}{k}.{kk}" for kk in v]
        else:
            keys.append(f"{prefix}{k}")
    return keys


@st.composite
def set_items(draw, config: str | None, tables: tuple[str, ...]) -> list[str]:
    keys = _flat_keys(tomllib.loads((ROOT / "sweeps" / config).read_text())) if config else []
    key = st.one_of(st.sampled_from(keys) if keys else st.nothing(),
                    st.tuples(st.sampled_from(tables), PARAM_NAMES).map(".".join),
                    st.sampled_from(keys).flatmap(_typo) if keys else st.nothing())
    n = draw(st.sampled_from([0, 0, 1, 1, 1, 2, 3]))
    items = []
    for _ in range(n):
        k = draw(key)
        v = draw(st.one_of(VALUE, st.sampled_from([leaf_default(k)])))
        items += ["--set", f"{k}={_json(v)}"]
    return items


def leaf_default(key: str):
    name = key.split(".", 1)[1] if key.split(".")[0] in ("params", "axes", "gains") else key
    for n, value, _ in iter_fields(_defaults()):
        if n == name:
            return np.asarray(value).tolist()
    return 1.0


def _defaults():
    from lipmjax.core.params import Params

    return Params()


OPTION_VALUE = st.one_of(NUMBER.map(str), st.sampled_from(["abc", "", "toward_swing", "1e999",
                                                          "-0", "[1,2]", "nan", "inf"]))


@st.composite
def rollout_argv(draw) -> list[str]:
    argv = ["rollout"]
    for opt in draw(st.lists(st.sampled_from(["--magnitude", "--duration", "--onset",
                                              "--direction", "--horizon"]), max_size=4)):
        argv += [opt, draw(OPTION_VALUE)]
    for _ in range(draw(st.integers(0, 3))):
        k = draw(PARAM_NAMES)
        argv += ["--set", f"{k}={_json(draw(st.one_of(VALUE, st.just(leaf_default('p.' + k)))))}"]
    if draw(st.booleans()):
        argv += ["--method", draw(st.sampled_from(["previous", "proposed", "both", "newton"]))]
    if draw(st.booleans()):
        argv.append("--json")
    if draw(st.integers(0, 4)) == 0:
        argv += ["--plot", draw(st.sampled_from(["x.png", "x.nope", "missing/x.png", "."]))]
    return argv


@st.composite
def sweep_argv(draw, folders: dict) -> list[str]:
    config = draw(st.sampled_from(SWEEPS))
    new = str(folders["new"] / config)
    argv = ["sweep", str(ROOT / "sweeps" / config), "--out",
            draw(st.sampled_from([new] * 5 + [str(folders["file"]), str(folders["tune"]),
                                              str(folders["empty"])]))]
    argv += draw(set_items(config, ("params", "axes", "plot", "sweep", "jitter")))
    if draw(st.integers(0, 4)) == 0:
        argv += ["--params", str(draw(st.sampled_from(sorted(folders["params"].values()))))]
    if draw(st.integers(0, 4)) == 0:
        argv += ["--devices", draw(st.sampled_from(["0", "0,1", "a", "", "-1", "99", "0,0"]))]
    if draw(st.booleans()):
        argv.append("--dry-run")
    argv.append("--no-progress")
    return argv


@st.composite
def tune_argv(draw, folders: dict) -> list[str]:
    config = draw(st.sampled_from(TUNES))
    return (["tune", str(ROOT / "sweeps" / config), "--out", str(folders["new"] / config)]
            + draw(set_items(config, ("params", "gains", "tune", "train", "heldout")))
            + ["--no-progress"])


@st.composite
def folder_argv(draw, folders: dict) -> list[str]:
    dirs = [str(folders[k]) for k in ("tune", "empty", "file", "gap", "running", "garbled")]
    dirs.append(str(folders["new"] / "missing"))
    command = draw(st.sampled_from(["plot", "replay", "gap"]))
    if command == "plot":
        argv = ["plot", draw(st.sampled_from(dirs))]
        if draw(st.booleans()):
            argv += ["--formats", draw(st.sampled_from(["png", "png,png", "jpg", "", "svg,pdf"]))]
        return argv
    if command == "replay":
        argv = ["replay", draw(st.sampled_from(dirs))]
        argv += draw(st.sampled_from([["--row", "0"], ["--row", "-1"], ["--row", "x"],
                                      ["--where", "method=proposed", "scenario=1"],
                                      ["--where", "bad"]]))
        return argv
    return ["gap", draw(st.sampled_from(dirs)), draw(st.sampled_from(dirs)), "--out",
            draw(st.sampled_from([str(folders["new"] / "gap"), str(folders["file"])]))]


ENV = st.one_of(st.none(), st.tuples(
    st.sampled_from(["LIPMJAX_CPU_DEVICES", "LIPMJAX_FIGURE_WORKERS", "LIPMJAX_NUM_PROCESSES",
                     "LIPMJAX_PROCESS_ID", "LIPMJAX_CPU_DEVICE", "LIPMJAX_COORDINATOR"]),
    st.sampled_from(["", "0", "-1", "abc", "1.5", "nan", "1"])))


# ------------------------------------------------------------------------- checks

def _check_params(params, horizon: float) -> None:
    """What reaches the work is valid: the schema (shape, dtype, range), the model, finite."""
    for name, value, _ in iter_fields(params):
        arr = np.asarray(value)
        assert arr.shape == field_shape(name), (name, arr.shape)
        assert arr.dtype.kind != "f" or np.isfinite(arr).all(), (name, value)
    validate(params)
    check_model(params, horizon, "horizon")


def _check_sweep_config(cfg) -> None:
    from lipmjax.core.params import set_by_name

    _check_finite(cfg.as_dict())
    base = cfg.base_params()
    _check_params(base, cfg.sweep.horizon)
    for name in cfg.param_axes():
        values = (cfg.sensitivity.gains[name] if name in cfg.sensitivity.gains
                  else cfg.axis_values(name))
        assert len(values) == len({json.dumps(v) for v in values}), (name, values)
        for v in values:
            _check_params(set_by_name(base, name, v), cfg.sweep.horizon)
    for name in cfg.axes:
        values = cfg.axis_values(name)
        if len(values) <= 10_000:
            assert len(set(map(str, values))) == len(values), (name, values)


def _check_finite(obj) -> None:
    if isinstance(obj, dict):
        for v in obj.values():
            _check_finite(v)
    elif isinstance(obj, list):
        for v in obj:
            _check_finite(v)
    elif isinstance(obj, float):
        assert math.isfinite(obj), obj


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz")
    out = {"new": root / "new", "empty": root / "empty", "tune": root / "tune",
           "gap": root / "gap", "running": root / "running", "garbled": root / "garbled",
           "file": root / "a_file"}
    for k in ("empty", "tune", "gap", "running", "garbled"):
        out[k].mkdir()
    out["file"].write_text("x")
    (out["tune"] / "tuned.json").write_text("{}")
    (out["gap"] / "gap.parquet").write_bytes(b"PAR1")
    (out["running"] / "manifest.json").write_text(json.dumps({"config": {}, "stage": "running"}))
    (out["garbled"] / "manifest.json").write_text("{not json")
    params = {"good": '[params]\n"proposed.k_p" = 90.0\n',
              "unknown": '[params]\n"robot.mas" = 3.0\n',
              "shape": '[params]\n"robot.sole_half" = [0.04]\n',
              "nan": '[params]\n"dt" = nan\n', "none": '[sweep]\nname = "x"\n',
              "broken": "[params\n", "z0": '[params]\n"robot.z0" = 1000.0\n'}
    out["params"] = {}
    for name, text in params.items():
        path = root / f"{name}.toml"
        path.write_text(text)
        out["params"][name] = path
    out["params"]["missing"] = root / "missing.toml"
    return out


@pytest.fixture
def recorder(monkeypatch):
    """Replace the work by a check of what reaches it, and the figure processes by nothing."""
    import lipmjax.app.cli as cli
    import lipmjax.sweep.plan as plan
    import lipmjax.sweep.replay as replay
    import lipmjax.sweep.runner as runner
    import lipmjax.tune.run as tune_run
    from lipmjax.viz import figure_pool

    def run_sweep(cfg, out, ids=None, **kw):
        _check_sweep_config(cfg)
        raise Accepted("sweep")

    def dry_run(cfg, out, ids=None):
        _check_sweep_config(cfg)
        raise Accepted("dry run")

    def run_tune(cfg, out, **kw):
        _check_finite(cfg.as_dict())
        _check_params(cfg.base_params(), cfg.tune.horizon)
        raise Accepted("tune")

    real_rollout_params = cli._rollout_params

    def rollout_params(args):  # the rollout's inputs, as cmd_rollout receives them
        params, n_steps = real_rollout_params(args)
        _check_params(params, n_steps * float(params.dt))
        raise Accepted("rollout")

    def replay_row(cfg, manifest, stored, record=False):
        _check_sweep_config(cfg)
        raise Accepted("replay")

    monkeypatch.setattr(runner, "run_sweep", run_sweep)
    monkeypatch.setattr(plan, "dry_run", dry_run)
    monkeypatch.setattr(tune_run, "run_tune", run_tune)
    monkeypatch.setattr(cli, "_rollout_params", rollout_params)
    monkeypatch.setattr(replay, "replay_row", replay_row)
    monkeypatch.setattr(figure_pool, "start", lambda *a, **k: None)
    monkeypatch.setattr(figure_pool, "stop", lambda *a, **k: None)


def run_case(argv: list[str], env, capsys, monkeypatch) -> str:
    """Run one case in-process; the outcome's name. Fails on anything but a clean refusal
    or an acceptance whose work input is valid."""
    with monkeypatch.context() as m:
        for name in [k for k in os.environ if k.startswith("LIPMJAX_")]:
            m.delenv(name)
        if env is not None:
            m.setenv(*env)
        capsys.readouterr()
        try:
            rc = cli_main(argv)
        except Accepted as acc:
            return f"accepted ({acc})"
        except SystemExit as exit_:  # argparse: usage + one error line, code 2
            rc = exit_.code
            err = capsys.readouterr().err
            assert rc == 2 and "Traceback" not in err and ": error:" in err, (argv, err)
            return "usage error (argparse)"
        err = capsys.readouterr().err
    assert "Traceback" not in err, (argv, err)
    assert rc == 2, (argv, rc, err)
    errors = [ln for ln in err.splitlines() if ln.startswith("lipmjax: error:")]
    assert len(errors) == 1, (argv, err)
    others = [ln for ln in err.splitlines() if ln and not ln.startswith("lipmjax: ")]
    assert not others, (argv, err)
    return "refused (exit 2)"


def _settings(examples: int):
    return settings(max_examples=examples, deadline=None, derandomize=not LONG,
                    suppress_health_check=list(HealthCheck), database=None)


EXAMPLES = LONG_EXAMPLES if LONG else FUZZ_EXAMPLES


@pytest.mark.timeout(1800 if LONG else 300)
def test_fuzz_the_cli(folders, recorder, capsys, monkeypatch):
    """Random command lines of every command: refused cleanly, or accepted with valid work."""
    strategy = st.tuples(st.one_of(rollout_argv(), sweep_argv(folders), tune_argv(folders),
                                   folder_argv(folders)), ENV)

    @_settings(EXAMPLES)
    @given(strategy)
    def case(drawn):
        argv, env = drawn
        outcome = run_case(argv, env, capsys, monkeypatch)
        OUTCOMES[(argv[0], outcome)] += 1

    OUTCOMES.clear()
    case()
    total = sum(OUTCOMES.values())
    report = ", ".join(f"{c} {o}: {n}" for (c, o), n in sorted(OUTCOMES.items()))
    print(f"\nfuzz: {total} cases; {report}")
    assert total >= EXAMPLES * 0.9
    # both outcomes occur for the commands that take configs: the mutations are not all fatal
    for command in ("rollout", "sweep"):
        assert any(c == command and o.startswith("accepted") for c, o in OUTCOMES), OUTCOMES
        assert any(c == command and o.startswith("refused") for c, o in OUTCOMES), OUTCOMES


# ------------------------------------------------------------------ long profile only



TUNE = """
[tune]
name = "tiny"
methods = ["proposed"]
optimizer = "random"
budget = 16
horizon = 3.0
settle = 1.0

[gains]
"proposed.k_p" = [60.0, 250.0]
"proposed.c" = [0.0, 1.0]

[train]
impulse = [2.5, 3.5]
duration = [0.1]
onset_phase = [0.0, 0.5]

[heldout]
impulse = [3.0, 4.0]
duration = [0.15]
onset_phase = [0.25, 0.75]
"""


@pytest.mark.skipif(not LONG, reason="long profile: FUZZ_PROFILE=long")
@pytest.mark.timeout(3600)
def test_fuzz_signals_at_random_times(tmp_path):
    """SIGINT or SIGTERM at a random time of a real sweep or tune run (a subprocess of the
    ``lipmjax`` console script): exit 130 with a message and no traceback or crash, or 0 if it
    had finished; the same command again finishes it, with the table of an uninterrupted run."""
    import pandas as pd

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    tune_cfg = tmp_path / "tune.toml"
    tune_cfg.write_text(TUNE)
    exe = [sys.executable, "-m", "lipmjax"]
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    ref = tmp_path / "ref"
    assert subprocess.run([*exe, "sweep", str(cfg), "--out", str(ref), "--no-progress",
                           "--set", "plot.formats=[]"], env=env, timeout=900).returncode == 0
    rng = np.random.default_rng(int(os.environ.get("FUZZ_SEED", "0")))
    n = int(os.environ.get("FUZZ_SIGNALS", "12"))
    outcomes = collections.Counter()
    for i in range(n):
        tune = i % 4 == 3
        out = tmp_path / f"run{i}"
        argv = ([*exe, "tune", str(tune_cfg), "--out", str(out), "--no-progress"] if tune else
                [*exe, "sweep", str(cfg), "--out", str(out), "--no-progress",
                 "--set", "plot.formats=[]"])
        sig = signal.SIGINT if rng.random() < 0.5 else signal.SIGTERM
        delay = float(rng.uniform(0.0, 40.0))
        proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        # the first stage line: printed once the handlers are in place (before that, in the
        # interpreter's own start, a signal has its default action: nothing of lipmjax runs)
        first = proc.stderr.readline().decode()
        assert first.startswith("lipmjax: "), first
        time.sleep(delay)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=600)
        err = first + err.decode()
        assert "Traceback" not in err and proc.returncode in (0, 130), (delay, proc.returncode, err)
        if proc.returncode == 130:
            assert "interrupted" in err, err
        again = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=900)
        assert again.returncode == 0, again.stderr[-2000:]
        if not tune:
            pd.testing.assert_frame_equal(pd.read_parquet(ref / "results.parquet"),
                                          pd.read_parquet(out / "results.parquet"))
        outcomes[(argv[3], sig.name, proc.returncode)] += 1
    print(f"\nfuzz signals: {n} runs; " + ", ".join(f"{c} {s} exit {r}: {k}" for (c, s, r), k
                                                  in sorted(outcomes.items())))
