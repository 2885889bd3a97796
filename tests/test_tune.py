"""The smooth fall margin (lipmjax/backends/margin.py) and ``lipmjax tune`` (lipmjax/tune/): gradients
against central finite differences (float64), the margin's sign against the hard label, config
validation, a tiny tuning run and its tuned.toml in a sweep (docs/tune.md). Small sizes only."""

from __future__ import annotations

import json
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from lipmjax.app.cli import main as cli_main
from lipmjax.backends import margin
from lipmjax.core import stepping
from lipmjax.core.params import Params, as_arrays
from lipmjax.scenarios.config import ConfigError, load_config
from lipmjax.scenarios.tune_config import parse_tune_config
from lipmjax.tune import objective as ob

# [-] relative agreement of jax.grad of the mean margin with central differences, float64,
# 2.5 s of stepping: the rollout is piecewise smooth (pivot switches, touchdowns, clamps and
# the fall tick happen on ticks, and a relative change of 1e-6 in a gain moves none of them),
# the soft minimum and the interpolated fall time are smooth; what is left is the differences'
# truncation (eps^2 terms) and rounding (1e-16 / eps relative to margins of 0.1 m), far below
MARGIN_GRAD_RTOL = 1e-5
FD_EPS = 1e-6  # relative step of the central differences
# share of a pushed test set on which sign(margin) must equal the hard label (the 95 %)
AGREEMENT_MIN = 0.95

P = Params()


def _pushes(base, magnitudes, onset):
    """A batch of 0.1 s toward-swing pushes at ``onset`` [s] (a scalar or one per push):
    params and in_axes."""
    n = len(magnitudes)
    push = base.push.replace(
        magnitude=jnp.asarray(magnitudes, base.dt.dtype),
        duration=jnp.full((n,), 0.1, base.dt.dtype),
        onset=jnp.broadcast_to(jnp.asarray(onset, base.dt.dtype), (n,)),
        toward_swing=jnp.ones((n,), bool))
    params = base.replace(push=push)
    axes = jax.tree_util.tree_map(lambda _: None, base)
    axes = axes.replace(push=axes.push.replace(magnitude=0, duration=0, onset=0, toward_swing=0))
    return params, axes


# method -> (its gains by dotted name, their values, the push magnitudes [N] of its batch)
CASES = {
    # survivors: the soft-minimum branch
    "proposed": (("proposed.k_p", "proposed.c"), (120.0, 0.3), (10.0, 20.0)),
    # falls: the interpolated fall-time branch (40-60 N x 0.1 s falls for the previous method)
    "previous": (("previous.kd", "previous.kp"), (50.0, 3000.0), (45.0, 60.0)),
}


def test_margin_gradient_matches_finite_differences(x64):
    """jax.grad of the mean margin over a batch of pushes, with respect to gains by dotted
    name, through the whole lax.scan (checkpointed body), equals central differences; for
    each method, its own batch and branch. The other method's gains get a zero gradient."""
    base = as_arrays(P, jnp.float64)
    methods = tuple(CASES)
    names = tuple(n for m in methods for n in CASES[m][0])

    def f(v, index, magnitudes):  # (the mean margin, as ob.mean_margin; the labels)
        params, axes = _pushes(base, magnitudes, 1.5)
        mg = ob.margins(v, params, axes, names, stepping.switch(methods, index), 250)
        return jnp.mean(mg.margin), mg.fell

    # one compiled program gives both methods' values (for the differences) and gradients (the
    # method index traced: lax.switch runs the method's own tick)
    vg = jax.jit(jax.value_and_grad(f, has_aux=True))
    x0 = jnp.asarray([x for m in methods for x in CASES[m][1]], jnp.float64)
    for index, method in enumerate(methods):
        own = [names.index(n) for n in CASES[method][0]]
        mags = jnp.asarray(CASES[method][2], jnp.float64)
        (_, labels), grad = vg(x0, index, mags)
        assert bool(jnp.all(labels)) == (method == "previous")  # the branch the case tests
        grad = np.asarray(grad)
        for i in own:
            h = FD_EPS * float(x0[i])
            e = jnp.zeros_like(x0).at[i].set(h)
            fd = (float(vg(x0 + e, index, mags)[0][0]) - float(vg(x0 - e, index, mags)[0][0])) / (2 * h)
            assert np.isfinite(grad[i]) and abs(fd) > 0, (names[i], fd)
            assert grad[i] == pytest.approx(fd, rel=MARGIN_GRAD_RTOL), names[i]
        assert all(grad[i] == 0.0 for i in range(len(names)) if i not in own), (method, grad)


def test_margin_sign_agrees_with_the_hard_label():
    """On 64 pushes (4 onsets x 16 magnitudes, 0.1 s, toward the swing foot) of each method the
    margin's sign equals the hard label of the same rollout (docs/tune.md has the larger set)."""
    base = as_arrays(P)
    mags, onsets = np.meshgrid(np.linspace(2.0, 62.0, 16), [2.0, 2.2, 2.4, 2.6])
    params, axes = _pushes(base, mags.ravel(), onsets.ravel())
    methods = ("previous", "proposed")

    @jax.jit  # one program for both methods: the index is traced (a scalar: one branch runs)
    def margins(params, index):
        me = stepping.switch(methods, index)
        return jax.vmap(lambda q: margin.rollout_margin(q, me, 350), in_axes=(axes,))(params)

    for index, method in enumerate(methods):
        m = margins(params, index)
        fell = np.asarray(m.fell)
        assert 0.2 < np.mean(fell) < 0.8  # a pushed set: both labels occur
        assert np.mean(np.asarray(m.margin > 0) == ~fell) >= AGREEMENT_MIN, method


TINY = """
[tune]
name = "tiny"
methods = ["proposed"]
optimizer = "gradient"
budget = 8
horizon = 3.0
settle = 1.0
learning_rate = 0.2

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


def _write(tmp_path, text, name="t.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize("change,msg", [
    (('"proposed.c" = [0.0, 1.0]', '"proposed.c" = [0.0, 1.5]'),
     "gains.proposed.c = [0.0, 1.5]: bound 1.5 outside the parameter's range (in [0, 1])"),
    (('"proposed.c" = [0.0, 1.0]', '"proposed.kp" = [1.0, 2.0]'),
     "gains: unknown name 'proposed.kp' (did you mean 'proposed.k_p'?)"),
    (('"proposed.c" = [0.0, 1.0]', '"proposed.c" = [0.5, 0.2]'), "low < high"),
    (('optimizer = "gradient"', 'optimizer = "adam"'),
     "tune.optimizer = 'adam': Input should be 'gradient', 'cmaes' or 'random'"),
    (("onset_phase = [0.25, 0.75]", "onset_phase = [0.5, 0.75]"),
     "heldout.onset_phase: shares the value(s) 0.5 with train.onset_phase"),
    (("budget = 8", "budget = 0"), "tune.budget = 0"),
    (("budget = 8", "budget = 3"), "tune.budget = 3: must allow one evaluation of the training "
     "pushes, >= 4 rollouts"),
    (("impulse = [3.0, 4.0]", "impulse = [-3.0, 4.0]"), "heldout.impulse value -3: must be >= 0"),
    (('methods = ["proposed"]', 'methods = ["proposd"]'),
     "tune.methods: unknown name 'proposd' (did you mean 'proposed'?)"),
    (('methods = ["proposed"]', 'methods = ["previous"]'),
     "tune.methods: 'previous' has no gain in [gains]"),
    (("learning_rate = 0.2", "learning_rat = 0.2"), "tune: unknown name 'learning_rat'"),
])
def test_bad_tune_configs_are_rejected_before_any_work(tmp_path, capsys, change, msg):
    """Exit code 2, one line naming the field, the value and what is allowed; no traceback."""
    path = _write(tmp_path, TINY.replace(*change))
    assert cli_main(["tune", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert msg in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_cmaes_needs_two_gains():
    import tomllib

    raw = tomllib.loads(TINY.replace('optimizer = "gradient"', 'optimizer = "cmaes"')
                        .replace('"proposed.c" = [0.0, 1.0]', ""))
    with pytest.raises(ConfigError, match="CMA-ES needs at least 2 gains"):
        parse_tune_config(raw)


def test_gradient_optimiser_keeps_bounds_budget_and_constraints():
    """run_gradient on a toy objective (no rollouts): it climbs toward the optimum, stays in the
    box and below a projected limit, spends exactly the budget's whole steps, and undoes steps
    that fail a constraint."""
    from lipmjax.tune import optimizers as opt

    space = opt.Space.from_bounds({"a": [0.0, 1.0], "b": [1.0, 100.0]})
    assert space.log.tolist() == [False, True]
    target = np.array([0.8, 0.5])
    seen = []

    def gradient(u):
        return -float(np.sum((u - target) ** 2)), 0.0, -2.0 * (u - target)

    def accept(u, smooth, hard, used):
        seen.append((np.array(u), used))
        return bool(u[1] < 0.45)  # a constraint the optimum breaks

    def project(u):
        return np.array([min(u[0], 0.7), u[1]])  # an analytic limit on the first coordinate

    used = opt.run_gradient(space, np.array([0.1, 0.1]), 402, 4, 0.1, gradient, accept, project)
    us = np.array([u for u, _ in seen])
    assert used == 400 and [n for _, n in seen] == list(range(4, 404, 4))
    assert np.all((us >= 0.0) & (us <= 1.0)) and np.all(us[:, 0] <= 0.7)
    assert us[-1, 0] > 0.4 and abs(us[-1, 1] - 0.45) < 1e-3  # climbed up to the constraint
    assert us[:, 1].max() < 0.45 + 0.1  # rejected steps are undone, not continued
    # (the undone steps stall the other coordinate too, at 0.47 < 0.7: docs/tune.md says so)


@pytest.fixture(scope="module")
def tiny_tune(tmp_path_factory):
    """The TINY config's run, uninterrupted: (config path, output folder)."""
    tmp = tmp_path_factory.mktemp("tune")
    cfg, out = _write(tmp, TINY), tmp / "out"
    assert cli_main(["tune", str(cfg), "--out", str(out), "--no-progress"]) == 0
    return cfg, out


def test_tiny_tune_run_writes_every_file_and_a_sweep_takes_tuned_toml(tiny_tune, tmp_path):
    _, out = tiny_tune
    assert not (out / "tune_checkpoint.pkl").exists()  # removed once the files are written
    res = json.loads((out / "tuned.json").read_text())
    for key in ("method", "optimizer", "rollouts", "seconds", "gains", "train_before",
                "train_after", "heldout_before", "heldout_after"):
        assert key in res
    assert res["rollouts"] == 8 and set(res["gains"]) == {"proposed.k_p", "proposed.c"}
    for name, (lo, hi) in res["bounds"].items():
        assert lo <= res["gains"][name] <= hi
    assert 0.0 <= res["heldout_after"] <= 1.0
    hist = pd.read_parquet(out / "history.parquet")
    assert len(hist) == 2 and hist["rollouts"].tolist() == [4, 8]
    assert (out / "convergence.png").stat().st_size > 0
    # tuned.toml is a [params] table that a sweep accepts
    cfg = load_config("sweeps/paper_lateral.toml", params_file=out / "tuned.toml")
    assert cfg.params["proposed.k_p"] == pytest.approx(res["gains"]["proposed.k_p"])
    clash = _write(tmp_path, '[params]\n"proposed.k_p" = 100.0\n', "clash.toml")
    with pytest.raises(ConfigError, match="'proposed.k_p' is also in"):
        load_config(clash, params_file=out / "tuned.toml")


def test_an_interrupted_tune_run_resumes_from_its_checkpoint(tiny_tune, tmp_path, monkeypatch,
                                                             capsys):
    """Ctrl-C in the middle of a run (at its third computation) exits 130 with a message and
    leaves the folder with its checkpoint; the same command again replays the stored
    computations (no rollout for them) and ends with the uninterrupted run's history and gains."""
    from lipmjax.tune import checkpoint

    cfg, done = tiny_tune
    out = tmp_path / "out"
    argv = ["tune", str(cfg), "--out", str(out), "--no-progress"]
    real = checkpoint.Journal.call
    calls = {"n": 0, "replayed": 0}

    def interrupted(self, name, fn, *args):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(self, name, fn, *args)

    monkeypatch.setattr(checkpoint.Journal, "call", interrupted)
    assert cli_main(argv) == 130
    assert "run the same command again to resume" in capsys.readouterr().err
    assert (out / "tune_checkpoint.pkl").exists() and not (out / "tuned.json").exists()

    def counted(self, name, fn, *args):
        result = real(self, name, fn, *args)
        calls["replayed"] = self.replayed
        return result

    monkeypatch.setattr(checkpoint.Journal, "call", counted)
    assert cli_main(argv) == 0
    assert "resuming from the checkpoint" in capsys.readouterr().out
    a, b = (pd.read_parquet(d / "history.parquet").drop(columns="seconds") for d in (done, out))
    pd.testing.assert_frame_equal(a, b)
    assert (json.loads((out / "tuned.json").read_text())["gains"]
            == json.loads((done / "tuned.json").read_text())["gains"])
    assert calls["replayed"] == 2  # the two computations before the interruption: not rerun
    assert not (out / "tune_checkpoint.pkl").exists()
    (out / "tune_checkpoint.pkl").write_bytes(b"not a pickle")
    assert cli_main(argv) == 2
    assert "tune_checkpoint.pkl' is unreadable" in capsys.readouterr().err
