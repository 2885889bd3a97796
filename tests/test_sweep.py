"""The sweep runner end to end: CLI, tables, manifest, figures, resume, determinism, bad input,
float32 vs float64, boundary mode, sharding over (forced) CPU devices."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax
import numpy as np
import pandas as pd
import pytest
from tiny_sweep import SMALL_WITH as SMALL

from lipmjax.app.cli import main as cli_main
from lipmjax.scenarios.config import ConfigError, load_config
from lipmjax.sweep import program
from lipmjax.viz import figure_pool

IDENTITY = ["method", "scenario", "replica"]
# for the tests that compare tables only: no figures (the report is a few seconds per sweep)
NO_FIGURES = ("--set", "plot.formats=[]")
# the tests of other processes and devices, float64 and boundary mode run one method:
# that code is the same for every method (each method's own stage is tested in test_core.py,
# test_reference_numpy.py and test_kernel.py), and a second method doubles their compilation
ONE_METHOD = ("--set", 'sweep.methods=["proposed"]')


def _proposed_rows(out: Path) -> pd.DataFrame:
    df = pd.read_parquet(out / "results.parquet")
    return df[df["method"] == "proposed"].reset_index(drop=True)


def _config(tmp_path: Path, extra: str = "", name: str = "small.toml", body: str = SMALL) -> Path:
    path = tmp_path / name
    path.write_text(body.format(extra=extra))
    return path


def _sweep(cfg: Path, out: Path, *more: str) -> int:
    return cli_main(["sweep", str(cfg), "--out", str(out), "--no-progress", *more])


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("small")
    cfg = _config(tmp)
    out = tmp / "out"
    assert _sweep(cfg, out, "--devices", "0") == 0  # one device: the reference of the sharded runs
    return cfg, out


def test_a_second_run_loads_its_traced_programs_and_gives_the_same_table(small_run, tmp_path,
                                                                        capsys):
    """The exported-program cache (on in this suite, as the compilation cache is): the same
    sweep again traces nothing (both chunk functions loaded; the unpushed cycles are already
    compiled in this process), says so, and writes the same table."""
    cfg, ref = small_run
    capsys.readouterr()
    assert _sweep(cfg, tmp_path / "again", "--devices", "0", *NO_FIGURES) == 0
    manifest = json.loads((tmp_path / "again" / "manifest.json").read_text())
    assert manifest["traced_programs"] == {"loaded": 2, "stored": 0, "not_storable": 0}
    assert "2 traced programs loaded from the cache" in capsys.readouterr().out
    pd.testing.assert_frame_equal(pd.read_parquet(ref / "results.parquet"),
                                  pd.read_parquet(tmp_path / "again" / "results.parquet"))


def test_small_sweep_writes_consistent_outputs(small_run):
    cfg, out = small_run
    df = pd.read_parquet(out / "results.parquet")
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(df) == 2 * 7 * 2 * 2 == manifest["rows"]
    for col in ("method", "backend", "magnitude", "duration", "onset", "direction", "impulse",
                "replica", "fell", "fall_time", "criterion", "steps", "zmp_sat_time",
                "peak_icp_out", "regained"):
        assert col in df, col
    # the swept impulse is the exact grid value (map cells group on it); the delivered one is
    # the float32 sum over ticks
    np.testing.assert_array_equal(df["impulse"], df["magnitude"] * df["duration"])
    np.testing.assert_allclose(df["impulse_delivered"], df["impulse"], rtol=1e-5, atol=1e-6)
    assert df.loc[df["fell"], "fall_time"].notna().all() and df.loc[~df["fell"], "fall_time"].isna().all()
    for key in ("config", "config_hash", "versions", "git_commit", "devices", "seed",
                "compile_s", "run_s", "scenarios_per_s"):
        assert key in manifest, key
    assert manifest["versions"]["jax"] and manifest["versions"]["python"]
    assert manifest["engine"] == "xla"  # 'auto' on CPU
    summary = pd.read_csv(out / "summary.csv")
    overall = summary[summary["scope"] == "overall"].set_index("method")
    for m in ("previous", "proposed"):
        assert overall.loc[m, "no_fall_fraction"] == pytest.approx((~df[df["method"] == m]["fell"]).mean())
    for stem in ("map_magnitude_duration", "map_onset_magnitude"):  # PNG only: PDF is opt-in
        assert (out / f"{stem}.png").stat().st_size > 5000
        assert not (out / f"{stem}.pdf").exists()
    # small pushes recovered, the largest fell: the map is not trivially uniform
    assert not df[df["magnitude"] == 0]["fell"].any() and df[df["magnitude"] == 60]["fell"].all()


def test_plot_redraws_from_saved_results(small_run, tmp_path, capsys):
    _, out = small_run
    png = out / "map_magnitude_duration.png"
    png.unlink()
    assert cli_main(["plot", str(out)]) == 0
    assert png.exists()
    # other formats than the config's: --formats
    assert cli_main(["plot", str(out), "--formats", "svg"]) == 0
    assert (out / "map_magnitude_duration.svg").read_text().lstrip().startswith("<?xml")
    capsys.readouterr()
    assert cli_main(["plot", str(out), "--formats", "png,jpg"]) == 2
    err = capsys.readouterr().err
    assert "--formats 'png,jpg': give distinct formats from png, pdf, svg" in err, err


def test_figure_workers_draw_what_the_main_process_draws(small_run, tmp_path, monkeypatch):
    """The drawing processes (lipmjax.viz.figure_pool) write the maps pixel for pixel as the
    main process does; a figure that fails there raises here; a worker that dies is replaced
    by drawing in the main process."""
    import shutil

    from matplotlib.image import imread

    from lipmjax.sweep.report import write_report
    from lipmjax.viz import figure_pool

    _, out = small_run
    stems = ("map_magnitude_duration", "map_onset_magnitude", "map_limit_share_duration_onset")
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    monkeypatch.setenv("LIPMJAX_FIGURE_WORKERS", "2")
    assert figure_pool.start(len(stems)) == 2
    try:
        write_report(copy, log=lambda *_: None, formats=["png"], draw=figure_pool.draw)
        assert set(figure_pool.DRAWN_BY) == set(stems)
        # the two maps drawn by the workers (the third figure may be drawn beside them here)
        assert os.getpid() not in [figure_pool.DRAWN_BY[s] for s in stems[:2]]
        for stem in stems:
            assert np.array_equal(imread(out / f"{stem}.png"), imread(copy / f"{stem}.png")), stem
        bad = figure_pool.Figure("plot_fall_grids", ({}, "magnitude", "duration", ["x"]), {}, "bad")
        with pytest.raises(KeyError):  # no grid for method 'x': the worker's error, raised here
            figure_pool.draw([bad], copy, ["png"])
        for proc in list(figure_pool._pool._processes.values()):
            proc.kill()
        (copy / f"{stems[0]}.png").unlink()
        write_report(copy, log=lambda *_: None, formats=["png"], draw=figure_pool.draw)
        assert (copy / f"{stems[0]}.png").exists()
        assert set(figure_pool.DRAWN_BY.values()) == {os.getpid()}
    finally:
        figure_pool.stop()
    monkeypatch.setenv("LIPMJAX_FIGURE_WORKERS", "0")
    assert figure_pool.start(len(stems)) == 0
    monkeypatch.delenv("LIPMJAX_FIGURE_WORKERS")
    assert figure_pool.workers_for(1) <= 1 and figure_pool.workers_for(0) == 0


def test_figure_workers_never_hold_the_process_open(monkeypatch):
    """stop() does not wait for a worker's warm-up (a new process importing matplotlib: seconds
    on a loaded machine), which would hold a finished sweep's process open: right after start()
    it terminates the workers (exit code -SIGTERM) instead of letting them finish it."""
    import signal

    from lipmjax.viz import figure_pool

    monkeypatch.setenv("LIPMJAX_FIGURE_WORKERS", "2")
    assert figure_pool.start(2) == 2
    procs = list(figure_pool._pool._processes.values())
    figure_pool.stop()
    assert procs and all(p.exitcode == -signal.SIGTERM for p in procs), [p.exitcode for p in procs]


def test_determinism(small_run, tmp_path):
    cfg, out = small_run
    again = tmp_path / "again"
    assert _sweep(cfg, again, *NO_FIGURES) == 0
    assert not list(again.glob("*.png")) and (again / "summary.csv").exists()
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"),
                                  pd.read_parquet(again / "results.parquet"))


def test_resume_after_a_real_interruption_equals_uninterrupted(small_run, tmp_path):
    """SIGINT a running sweep after its first chunk is saved; the same command finishes it.

    The child pauses after each saved part (a wrapper around the part writer, in the child
    only): with a warm compilation cache its 8 chunks can take less time than the poll
    below, and the signal would arrive after the sweep has finished. It also installs Python's
    SIGINT handler itself: a pytest run started in the background of a shell ignores SIGINT,
    its children inherit that, and Python then installs no KeyboardInterrupt handler."""
    cfg, out = small_run
    part = tmp_path / "resumed"
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    slow_parts = ("import signal, sys, time; signal.signal(signal.SIGINT, signal.default_int_handler); "
                  "import lipmjax.sweep.runner as r; w = r.write_parquet_atomic; "
                  "r.write_parquet_atomic = lambda df, path: (w(df, path), time.sleep(0.5)); "
                  "from lipmjax.app.cli import main; sys.exit(main(sys.argv[1:]))")
    cmd = [sys.executable, "-c", slow_parts, "sweep", str(cfg), "--out", str(part),
           "--no-progress", *NO_FIGURES]  # small_run's programs (the compilation cache's)
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and not list((part / "parts").glob("*.parquet")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    n_parts = len(list((part / "parts").glob("*.parquet")))
    assert proc.returncode == 130, err.decode()[-2000:]
    assert b"resume" in err
    assert 1 <= n_parts < 8 and not (part / "results.parquet").exists()  # 4 chunks per method
    assert _sweep(cfg, part, *NO_FIGURES) == 0
    manifest = json.loads((part / "manifest.json").read_text())
    assert manifest["rows_resumed"] >= 8
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"),
                                  pd.read_parquet(part / "results.parquet"))


def test_output_folder_of_another_sweep_is_refused(small_run, tmp_path, capsys):
    _, out = small_run
    other = _config(tmp_path, name="other.toml",
                    body=SMALL.replace('name = "small"', 'name = "other"'))
    assert _sweep(other, out) == 2
    assert "holds results of a different sweep" in capsys.readouterr().err


BAD = [
    ("[sweep]\nnme = 'x'", "did you mean 'name'"),
    ("horizon = 'long'", "sweep.horizon = 'long'"),
    ("magnitude = []", "axes.magnitude = []: must hold at least one value"),
    ("magnitude = [1.0, nan]", "magnitude"),
    ("duration = [-0.1, 0.1]", "axes.duration value -0.1: must be >= 0"),
    ("onset = [2.0, 9.0]", "axes.onset value 9: must be before sweep.horizon"),
    ("methods = ['previous', 'newton']", "unknown stepping method 'newton'"),
    ("[params]\n'proposed.kp' = 1.0", "did you mean 'proposed.k_p'"),
    ("[params]\n'robot.mass' = -2.0", "'robot.mass' = -2: must be > 0"),
    ("magnitude = { start = 0.0, stop = inf, num = 3 }", "axes.magnitude"),
    ("[axes]\nmagntude = [1.0]", "did you mean 'magnitude'"),
    ("engine = 'cuda'", "sweep.engine = 'cuda'"),
    ("engine = 'triton'", "sweep.engine = 'triton': runs on CUDA GPUs only"),  # tests: CPU
    ("backend = 'mjx'\nengine = 'triton'", "engine 'triton' does not run backend 'mjx'"),
    ("x64 = true\nengine = 'triton'", "engine 'triton' runs float32 only, and x64 = true"),
    ("[plot]\nformats = ['png', 'jpg']", "plot.formats.1 = 'jpg': Input should be 'png', 'pdf' or 'svg'"),
    ("[plot]\nformats = ['png', 'png']", "formats ['png', 'png'] lists a format twice"),
]


@pytest.mark.parametrize("change,message", BAD)
def test_bad_config_is_rejected_before_compute(tmp_path, capsys, change, message):
    body = SMALL.format(extra="")
    key = change.split("=")[0].strip()
    if change.startswith("[sweep]"):
        body = body.replace('name = "small"', 'nme = "x"')
    elif change.startswith(("[params]", "[plot]")):
        body += "\n" + change + "\n"
    elif change.startswith("[axes]"):
        body = body.replace("magnitude = {", "magntude = [1.0]\nxmagnitude = {").replace("xmagnitude", "# ")
    else:
        lines = [ln for ln in body.splitlines() if not ln.startswith(key + " ")]
        section = "[axes]" if key in ("magnitude", "duration", "onset") else "[sweep]"
        i = lines.index(section)
        body = "\n".join(lines[:i + 1] + [change] + lines[i + 1:])
    cfg = tmp_path / "bad.toml"
    cfg.write_text(body)
    start = time.time()
    assert _sweep(cfg, tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert not (tmp_path / "out").exists()  # nothing ran, nothing written
    assert time.time() - start < 10


def test_cli_set_overrides_and_their_errors(tmp_path, capsys):
    cfg = _config(tmp_path)
    loaded = load_config(cfg, {"sweep.horizon": 5.0, "params.proposed.k_p": 80.0})
    assert loaded.sweep.horizon == 5.0 and float(loaded.base_params().proposed.k_p) == 80.0
    with pytest.raises(ConfigError, match="sweep.replicas = 0"):
        load_config(cfg, {"sweep.replicas": 0})
    assert cli_main(["sweep", str(cfg), "--set", "novalue"]) == 2
    assert "expected key=value" in capsys.readouterr().err
    assert cli_main(["sweep", str(tmp_path / "missing.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_float32_and_float64_labels_agree_next_to_the_boundary_only(tmp_path):
    body = SMALL.replace("num = 7", "num = 41").replace("onset = [2.0, 2.3]",
                                                       "onset = [2.0, 2.1, 2.2, 2.3, 2.4, 2.5]")
    cfg = _config(tmp_path, body=body)
    a, b = tmp_path / "f32", tmp_path / "f64"
    # float32 in small_run's chunks of 8 (its compiled program); float64 in one chunk
    assert _sweep(cfg, a, *NO_FIGURES, *ONE_METHOD) == 0
    assert _sweep(cfg, b, "--set", "sweep.x64=true", "--set", "sweep.chunk_size=0",
                  *NO_FIGURES, *ONE_METHOD) == 0
    fa = pd.read_parquet(a / "results.parquet")
    fb = pd.read_parquet(b / "results.parquet")
    agree = (fa["fell"].to_numpy() == fb["fell"].to_numpy())
    assert agree.mean() >= 0.995
    # every disagreement has a neighbour in magnitude with the other label (it is on the boundary)
    key = ["method", "duration", "onset"]
    for i in np.flatnonzero(~agree):
        row = fb.iloc[i]
        line = fb[(fb[key] == row[key]).all(axis=1)].sort_values("magnitude")
        labels = line["fell"].to_numpy()
        j = int(np.flatnonzero(line["magnitude"].to_numpy() == row["magnitude"])[0])
        neighbours = labels[max(j - 1, 0): j + 2]
        assert neighbours.min() != neighbours.max()


def test_float64_sweep_over_onset_phases_computes_its_limits(tmp_path):
    """``sweep.x64`` with onsets given as phases of the unpushed cycle: the per-cell limit's
    schedule search (float64) starts from the onset states (the cycle's, float32) and runs to
    the end, its limits within float32 rounding of a float32 sweep's."""
    import subprocess
    import sys

    body = SMALL.replace("onset = [2.0, 2.3]", "onset_phase = [0.0, 0.5]")
    cfg = _config(tmp_path, body=body)
    a, b = tmp_path / "f32", tmp_path / "f64"
    assert _sweep(cfg, a, *NO_FIGURES, *ONE_METHOD) == 0
    # in a process of its own, as a user runs it (in this process, after the float32 sweep,
    # the float32 / float64 mismatch of the limit's scan did not show)
    run = subprocess.run([sys.executable, "-m", "lipmjax", "sweep", str(cfg), "--out", str(b),
                          "--no-progress", "--set", "sweep.x64=true", *NO_FIGURES, *ONE_METHOD],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    la = pd.read_parquet(a / "cells.parquet")["limit_impulse"].to_numpy()
    lb = pd.read_parquet(b / "cells.parquet")["limit_impulse"].to_numpy()
    assert np.all(np.isfinite(lb)) and np.all(lb > 0)
    np.testing.assert_allclose(lb, la, rtol=1e-3)


def test_boundary_mode_matches_the_dense_grid(tmp_path):
    """Bisection's boundary lies within one dense-grid step of the dense map's last no-fall."""
    body = SMALL.replace("num = 7", "num = 121").replace("stop = 60.0", "stop = 120.0") + textwrap.dedent("""
        [boundary]
        enabled = true
        magnitude_max = 120.0
        iterations = 14
        """)
    cfg = _config(tmp_path, body=body)
    out = tmp_path / "b"
    assert _sweep(cfg, out, *ONE_METHOD) == 0  # small_run's chunks of 8 (its compiled program)
    dense = pd.read_parquet(out / "results.parquet")
    bnd = pd.read_parquet(out / "boundary.parquet")
    assert (out / "boundary_onset.png").exists()
    step = 1.0
    for _, row in bnd.iterrows():
        line = dense[(dense["method"] == row["method"]) & np.isclose(dense["duration"], row["duration"])
                     & np.isclose(dense["onset"], row["onset"])].sort_values("magnitude")
        fell = line["fell"].to_numpy()
        mags = line["magnitude"].to_numpy()
        first_fall = mags[np.argmax(fell)]
        assert row["bracket"] < 120.0 / 2**13
        monotonic = not np.any(fell[:-1] & ~fell[1:])
        if monotonic:
            assert first_fall - step - 1e-6 <= row["magnitude_boundary"] <= first_fall + 1e-6



def test_sharded_sweep_equals_single_device(small_run, tmp_path):
    """Four forced CPU devices give the same table as one (NamedSharding over scenarios; the
    single-device table is ``small_run``'s, run in this process with ``--devices 0``)."""
    cfg, one = small_run
    four = tmp_path / "four"
    env4 = dict(os.environ, JAX_PLATFORMS="cpu",
                XLA_FLAGS="--xla_force_host_platform_device_count=4")
    base = [sys.executable, "-m", "lipmjax", "sweep", str(cfg), "--no-progress", *NO_FIGURES,
            *ONE_METHOD]
    r = subprocess.run(base + ["--out", str(four)], env=env4, check=True, capture_output=True, text=True)
    assert len(json.loads((one / "manifest.json").read_text())["devices"]) == 1
    m4 = json.loads((four / "manifest.json").read_text())
    assert len(m4["devices"]) == 4 and m4["chunk_size"] % 4 == 0, r.stdout
    pd.testing.assert_frame_equal(_proposed_rows(one), _proposed_rows(four))
    r = subprocess.run(base + ["--out", str(tmp_path / "x"), "--devices", "0,7"], env=env4,
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--devices [7]: only local devices 0..3 exist" in r.stderr


def test_two_process_sweep_equals_single_process(small_run, tmp_path):
    """jax.distributed with 2 CPU processes: each writes its own parts, process 0 merges."""
    import socket

    cfg, out = small_run
    with socket.socket() as s:
        s.bind(("localhost", 0))
        port = s.getsockname()[1]
    mh = tmp_path / "mh"
    procs = []
    for i in range(2):
        env = dict(os.environ, JAX_PLATFORMS="cpu", LIPMJAX_COORDINATOR=f"localhost:{port}",
                   LIPMJAX_NUM_PROCESSES="2", LIPMJAX_PROCESS_ID=str(i))
        procs.append(subprocess.Popen([sys.executable, "-m", "lipmjax", "sweep", str(cfg), "--out",
                                       str(mh), "--no-progress", *NO_FIGURES, *ONE_METHOD],
                                      env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE))
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err.decode()[-2000:]
    pd.testing.assert_frame_equal(_proposed_rows(out), _proposed_rows(mh))
    assert json.loads((mh / "manifest.json").read_text())["process_count"] == 2


def test_gap_table_categories_and_agreement(small_run, tmp_path):
    """The model-gap join: identical tables agree everywhere; flipped labels land in the right
    categories; tables of different sweeps are refused."""
    from lipmjax.sweep.gap import gap_table, write_gap

    _, out = small_run
    pm = pd.read_parquet(out / "results.parquet")
    same = gap_table(pm, pm)
    assert same["agree"].all()
    rb = pm.copy()
    flip = rb["magnitude"] == 30.0
    rb.loc[flip, "fell"] = ~rb.loc[flip, "fell"]
    g = gap_table(pm, rb)
    assert (~g["agree"]).sum() == flip.sum()
    both_recover = g[(~g["fell_point_mass"]) & (~g["fell_rigid"])]
    assert (both_recover["category"] == 3).all()
    only_pm = g[(~g["fell_point_mass"]) & g["fell_rigid"]]
    assert (only_pm["category"] == 2).all()
    with pytest.raises(ValueError, match="different scenarios"):
        gap_table(pm, rb.iloc[:-3])
    rdir = tmp_path / "rb"
    rdir.mkdir()
    rb.to_parquet(rdir / "results.parquet")
    summary = write_gap(out, rdir, tmp_path / "gap", log=lambda *_: None,
                        draw=figure_pool.draw)
    assert summary["all"]["agree"] == pytest.approx(1 - flip.mean())
    assert (tmp_path / "gap" / "gap_duration_magnitude.png").exists()
    # the rigid sweep's own switches (sweep.limits, sweep.push_estimate) are named on its maps
    (rdir / "manifest.json").write_text(json.dumps(
        {"config": {"sweep": {"limits": False, "push_estimate": True}}}))
    jobs: list = []
    write_gap(out, rdir, tmp_path / "gap2", log=lambda *_: None,
              draw=lambda js, folder, formats: jobs.extend(js) or [])
    wheres = [j.kwargs["where"] for j in jobs if j.plot == "plot_gap"]
    assert wheres and all(w.endswith("rigid body: push estimator on") for w in wheres), wheres


def test_runner_kernel_engine_chunk_equals_xla_chunk(tmp_path, monkeypatch):
    """The runner's chunk function with engine 'triton' (shard_map of the one-kernel rollout;
    Pallas' interpret mode here, on CPU) gives the XLA chunk's labels and impulses."""
    import dataclasses
    import functools

    import lipmjax.backends.point_mass as rollout_mod
    from lipmjax.scenarios.grid import resolve_onsets, scenario_grid

    monkeypatch.setattr(rollout_mod, "batched_rollout",
                        functools.partial(rollout_mod.batched_rollout, interpret=True))
    cfg = load_config(_config(tmp_path), {"sweep.horizon": 2.5})
    table = resolve_onsets(scenario_grid(cfg), 0.0, 0.0, cfg.sweep.horizon)
    plan = program.plan_devices(cfg, None, len(table))
    params, in_axes = program.batched_params(cfg, program.swept_leaf_columns(table, cfg), np.float32)
    n_steps = int(round(cfg.sweep.horizon / float(cfg.base_params().dt)))
    got = {}
    for engine in ("xla", "triton"):
        fn, shardings = program.make_chunk_fn(cfg, "proposed", n_steps, in_axes,
                                             dataclasses.replace(plan, engine=engine))
        out, impulse = fn(jax.device_put(params, shardings))
        got[engine] = (np.asarray(out.fell), np.asarray(out.steps), np.asarray(impulse))
    assert 0 < got["xla"][0].mean() < 1
    for a, b in zip(got["xla"], got["triton"]):
        np.testing.assert_allclose(b, a, rtol=1e-6)


def test_auto_engine_falls_back_to_xla_when_the_kernel_does_not_compile(small_run, tmp_path,
                                                                        monkeypatch, capsys):
    """engine 'auto' resolved to triton where Triton cannot compile (here: a CPU, where Pallas
    only interprets) runs xla, says so on stderr and in the manifest; same table as
    ``small_run``'s (xla)."""
    from lipmjax.sweep import program

    cfg, ref = small_run
    monkeypatch.setattr(program, "resolve_engine", lambda cfg, devices: "triton")
    assert _sweep(cfg, tmp_path / "auto", *NO_FIGURES) == 0
    assert "the triton engine did not compile" in capsys.readouterr().err
    manifest = json.loads((tmp_path / "auto" / "manifest.json").read_text())
    assert manifest["engine"] == "xla"
    assert all("engine_fallback" in t for t in manifest["timing"].values())
    pd.testing.assert_frame_equal(pd.read_parquet(ref / "results.parquet"),
                                  pd.read_parquet(tmp_path / "auto" / "results.parquet"))
