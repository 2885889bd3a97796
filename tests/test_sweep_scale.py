"""Sweeps at scale and their safety (issue 14): the row-range grid, the two table modes, the
output-folder lock and its stale-lock takeover, the dry run, the host-memory refusal, the
manifest's stages, and resume with a corrupted part or table."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lipmjax.app.cli import main as cli_main
from lipmjax.scenarios.config import load_config
from lipmjax.sweep import program

# A reduced default grid: the default sweep's axes (magnitude x duration x onset phase,
# toward-swing pushes) with fewer values, replicas with jitter, and chunks of 8 rows, so that
# cells of 3 replicas straddle chunk boundaries (and the chunk program is tests/test_sweep.py's
# and tests/test_cli.py's: the same horizon, chunk size and swept leaves, compiled once).
REDUCED_DEFAULT = """
[sweep]
name = "reduced_default"
methods = ["previous", "proposed"]
horizon = 4.0
output = "unused"
chunk_size = 8
replicas = 3
seed = 2

[jitter]
com_pos = 0.0005
onset = 0.003

[axes]
magnitude = { start = 0.0, stop = 60.0, num = 7 }
duration = [0.1, 0.2]
onset_phase = [0.0, 0.25]
direction = ["toward_swing"]
"""


# for the tests that compare tables only: no figures (the report is a few seconds per sweep)
NO_FIGURES = ("--set", "plot.formats=[]")


def _config(tmp_path: Path, body: str = REDUCED_DEFAULT, name: str = "reduced.toml") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


def _sweep(cfg: Path, out: Path, *more: str) -> int:
    return cli_main(["sweep", str(cfg), "--out", str(out), "--no-progress", *more])


def _cli(capsys, *args: str) -> tuple[int, str, str]:
    """``lipmjax ARGS`` in this process: (exit code, stdout, stderr). In-process rather than a
    subprocess (which would import JAX, pandas and matplotlib again, 4-6 s of CPU each): the
    CLI's messages and exit codes are the same."""
    capsys.readouterr()
    code = cli_main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def both_modes(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("modes")
    cfg = _config(tmp)
    rows, cells = tmp / "scenarios", tmp / "cells"
    assert _sweep(cfg, rows, *NO_FIGURES) == 0  # (the maps: from the cells table)
    assert _sweep(cfg, cells, "--set", 'sweep.table="cells"') == 0
    return cfg, rows, cells


def test_range_values_are_the_python_loop_and_a_million_are_checked():
    """A {start, stop, num} axis built with NumPy gives start + i * step bit for bit, and the
    first value of a million-value axis out of its bounds is named."""
    from lipmjax.scenarios.config import ConfigError, Range, parse_config

    for start, stop, num in ((0.0, 60.0, 7), (0.3, -0.7, 13), (1e-3, 0.99, 1000), (2.5, 2.5, 1)):
        step = (stop - start) / (num - 1) if num > 1 else 0.0
        assert Range(start=start, stop=stop, num=num).values() == [start + i * step
                                                                   for i in range(num)]
    raw = {"sweep": {"name": "m", "methods": ["proposed"], "horizon": 4.0, "output": "unused"},
           "axes": {"magnitude": {"start": 0.0, "stop": 60.0, "num": 7}, "duration": [0.1],
                    "onset_phase": {"start": 0.5, "stop": 1.5, "num": 1_000_000}}}
    with pytest.raises(ConfigError, match=r"axes.onset_phase value 1: must be < 1"):
        parse_config(raw)


def test_lazy_grid_equals_the_whole_grid():
    """Any row range of the row-range grid equals the whole grid's rows, jitter included, read
    forward, backward and across settings (sensitivity) and mixed directions."""
    from lipmjax.scenarios.grid import scenario_grid
    from lipmjax.sweep.chunks import LazyGrid

    for path, sets in [("sweeps/paper_lateral.toml", {}),
                       ("sweeps/default.toml", {"axes.direction": [90.0, "toward_swing"],
                                                "sweep.replicas": 3, "jitter.com_pos": 0.001,
                                                "axes.magnitude": [0.0, 40.0]}),
                       ("sweeps/sensitivity.toml", {"sweep.replicas": 2, "jitter.onset": 0.001,
                                                    "axes.impulse": [1.0, 2.0]})]:
        cfg = load_config(path, sets)
        whole, lazy = scenario_grid(cfg), LazyGrid(cfg)
        n = len(whole)
        assert lazy.n_rows == n
        for a, b in [(0, 7), (7, 1000), (n // 2, n - 5), (n - 5, n), (100, 200)]:
            pd.testing.assert_frame_equal(whole.iloc[a:b], lazy.rows(a, b))


def test_leaves_from_row_indices_equal_the_table_path():
    """The grid decoded from row indices (:func:`chunk_leaves` on the host, the runner's
    :class:`GridDecoder` on the device) gives the rollout the scenarios path's leaves (rows ->
    onsets -> :func:`swept_leaf_columns` -> :func:`batched_params`), bit for bit, jitter and
    the padding of a last chunk included."""
    import jax

    from lipmjax.scenarios.grid import resolve_onsets
    from lipmjax.sweep.chunks import LazyGrid, chunk_leaves

    ref = {"cycle_start": 2.1, "period": 0.7}
    for path, sets in [("sweeps/paper_lateral.toml", {}),
                       ("sweeps/sensitivity.toml", {"sweep.replicas": 2, "jitter.onset": 0.001,
                                                    "axes.impulse": [1.0, 2.0]}),
                       ("sweeps/default.toml", {"axes.direction": [90.0, "toward_swing"],
                                                "sweep.replicas": 3, "jitter.com_pos": 0.001,
                                                "jitter.onset": 0.002,
                                                "axes.magnitude": [0.0, 40.0]})]:
        cfg = load_config(path, sets)
        a, b = LazyGrid(cfg), LazyGrid(cfg)
        plan = program.DevicePlan(tuple(jax.local_devices()[:1]), 128)
        decoder = program.GridDecoder(cfg, b, ref, np.float32, plan)
        for lo, hi in [(0, 100), (100, a.n_rows)]:
            rows = resolve_onsets(a.rows(lo, hi), ref["cycle_start"], ref["period"],
                                  cfg.sweep.horizon)
            old = program.swept_leaf_columns(rows, cfg)
            new = chunk_leaves(b, lo, hi, ref["cycle_start"], ref["period"])
            assert old.keys() == new.keys()
            p_old, axes_old = program.batched_params(cfg, old, np.float32)
            p_new, axes_new = program.batched_params(cfg, new, np.float32)
            assert axes_old == axes_new == decoder.in_axes
            stop = min(hi, lo + 128)
            pad = rows.iloc[: stop - lo]
            pad = pd.concat([pad, pad.iloc[[-1] * (128 - len(pad))]])
            p_pad, _ = program.batched_params(cfg, program.swept_leaf_columns(pad, cfg),
                                             np.float32)
            p_dev, bad = decoder(lo, stop)
            assert int(bad) == 0
            flat = [jax.tree_util.tree_leaves(p) for p in (p_old, p_new, p_pad, p_dev)]
            for x, y, z, w in zip(*flat):
                assert x.dtype == y.dtype == w.dtype
                np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
                np.testing.assert_array_equal(np.asarray(z), np.asarray(w))


def test_cells_mode_counts_equal_scenarios_mode(both_modes):
    """Per-cell counts reduced on the device (cells mode) equal those of the rows (scenarios
    mode) and of a groupby of the result table; means agree to float32 rounding; the summary
    is the same."""
    from lipmjax.io.cells import COUNTS, SUMS

    _, rows, cells = both_modes
    assert not (cells / "results.parquet").exists()
    a, b = pd.read_parquet(rows / "cells.parquet"), pd.read_parquet(cells / "cells.parquet")
    assert len(a) == len(b) == 2 * 7 * 2 * 2
    pd.testing.assert_frame_equal(a[list(COUNTS)], b[list(COUNTS)])
    identity = ["method", "scenario", "magnitude", "duration", "onset", "onset_phase", "impulse"]
    pd.testing.assert_frame_equal(a[identity], b[identity])
    # float32 sums on the device against float64 sums on the host: 600-tick metrics, the sum
    # of 3 float32 values of order 1 s / 0.1 m / 3 N s rounds at about 1e-6 relative
    means = [f"mean_{k}" for k in SUMS]
    np.testing.assert_allclose(b[means].to_numpy(), a[means].to_numpy(), rtol=1e-5, atol=1e-6)
    df = pd.read_parquet(rows / "results.parquet")
    g = df.groupby(["method", "scenario"], sort=False)["fell"]
    np.testing.assert_array_equal(g.size().to_numpy(), a["n"].to_numpy())
    np.testing.assert_array_equal((~df["fell"]).groupby([df["method"], df["scenario"]],
                                                        sort=False).sum().to_numpy(),
                                  a["no_fall"].to_numpy())
    assert 0 < a["no_fall"].sum() < a["n"].sum()
    pd.testing.assert_frame_equal(pd.read_csv(rows / "summary.csv"),
                                  pd.read_csv(cells / "summary.csv"))
    for stem in ("map_magnitude_duration", "map_onset_phase_magnitude"):
        assert (cells / f"{stem}.png").stat().st_size > 5000
    assert json.loads((cells / "manifest.json").read_text())["stage"] == "finished"


def test_plot_and_gap_read_the_cells_table(both_modes, tmp_path):
    _, _, cells = both_modes
    (cells / "map_magnitude_duration.png").unlink()
    assert cli_main(["plot", str(cells)]) == 0
    assert (cells / "map_magnitude_duration.png").exists()
    rigid = tmp_path / "rigid"  # the same cells labelled as the rigid-body sweep's (gap refuses
    shutil.copytree(cells, rigid)  # one folder twice, or two point-mass sweeps)
    manifest = json.loads((rigid / "manifest.json").read_text())
    manifest["config"]["sweep"]["backend"] = "mjx"
    (rigid / "manifest.json").write_text(json.dumps(manifest))
    assert cli_main(["gap", str(cells), str(rigid), "--out", str(tmp_path / "gap")]) == 0
    summary = json.loads((tmp_path / "gap" / "gap_summary.json").read_text())
    assert summary["all"]["agree"] == 1.0 and summary["all"]["n"] == 56


def test_resume_recomputes_a_corrupted_part(both_modes, tmp_path, capsys):
    """A part truncated by a crash is deleted and recomputed on resume, giving the
    uninterrupted table."""
    import shutil

    cfg, rows, _ = both_modes
    out = tmp_path / "resumed"
    shutil.copytree(rows, out)
    (out / "results.parquet").unlink()
    part = sorted((out / "parts").glob("proposed_*.parquet"))[2]
    part.write_bytes(part.read_bytes()[:200])  # truncated: no Parquet footer
    capsys.readouterr()
    assert _sweep(cfg, out, *NO_FIGURES) == 0
    err = capsys.readouterr().err
    assert f"part {part.name} does not read back" in err and "runs again" in err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["rows_computed"] == 8 and manifest["rows_resumed"] == 2 * 84 - 8
    pd.testing.assert_frame_equal(pd.read_parquet(rows / "results.parquet"),
                                  pd.read_parquet(out / "results.parquet"))


def test_corrupted_table_names_the_rebuild_command(both_modes, tmp_path, capsys):
    import shutil

    _, rows, cells = both_modes
    for src, name in ((rows, "results.parquet"), (cells, "cells.parquet")):
        out = tmp_path / f"bad_{src.name}"
        shutil.copytree(src, out)
        table = out / name
        table.write_bytes(table.read_bytes()[:100])
        assert cli_main(["plot", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"'{table}' is unreadable" in err, err
        # (argv here is pytest's, so the command names CONFIG; from the CLI it is the config)
        assert "rebuild it with `lipmjax sweep CONFIG --out " in err and "parts are reused" in err
        assert "Traceback" not in err


def test_merge_pieces_take_the_later_part_where_parts_overlap(tmp_path):
    """A resumed run with another chunk size leaves overlapping parts: each row comes from the
    part latest in file-name order (as the old merge's drop_duplicates keep='last' over the
    sorted parts: the later start, then the later stop); a missing row is an
    error that says to run the sweep again."""
    from lipmjax.scenarios.config import ConfigError
    from lipmjax.sweep.store import _pieces, part_name

    files = [tmp_path / part_name("m", a, b) for a, b in [(0, 4), (4, 8), (2, 6), (8, 10)]]
    got = [(a, b, f.name, off) for a, b, f, off in _pieces(files, 10)]
    assert got == [(0, 2, files[0].name, 0), (2, 4, files[2].name, 0),
                   (4, 8, files[1].name, 0), (8, 10, files[3].name, 0)]
    with pytest.raises(ConfigError, match="1 rows have no part"):
        _pieces(files[:3], 9)


def test_lock_refuses_a_second_sweep_and_a_stale_lock_is_taken_over(both_modes, tmp_path,
                                                                    capsys):
    """A sweep into a folder that a running sweep holds is refused at once, naming the
    process; after that process is killed, the next sweep takes the lock over."""
    cfg, rows, _ = both_modes
    out = tmp_path / "locked"
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys, time
            from lipmjax.io.lock import FolderLock
            sys.argv = ["lipmjax", "sweep", "other.toml"]
            with FolderLock({str(out)!r}):
                print("held", flush=True)
                time.sleep(120)
            """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        start = time.time()
        code, _, err = _cli(capsys, "sweep", str(cfg), "--out", str(out), "--no-progress")
        assert code == 2, err[-2000:]
        assert f"output folder '{out}' is in use by another sweep: process {holder.pid}" in err
        assert "lipmjax sweep other.toml" in err and "Traceback" not in err
        assert time.time() - start < 30  # refused before any compilation or rollout
        assert not (out / "manifest.json").exists()
    finally:
        holder.kill()
        holder.wait()
    # (one method: the lock is the same for every method, and the full table is compared)
    code, _, err = _cli(capsys, "sweep", str(cfg), "--out", str(out), "--no-progress",
                        *NO_FIGURES, "--set", 'sweep.methods=["proposed"]')
    assert code == 0, err[-2000:]
    assert f"taking over the stale lock of '{out}' left by process {holder.pid}" in err
    full = pd.read_parquet(rows / "results.parquet")
    pd.testing.assert_frame_equal(full[full["method"] == "proposed"].reset_index(drop=True),
                                  pd.read_parquet(out / "results.parquet"))
    lock = json.loads((out / "lock.json").read_text())
    assert lock["pid"] != holder.pid and lock["released"]


def test_dry_run_prints_the_plan_and_writes_nothing(tmp_path, capsys):
    cfg = _config(tmp_path)
    out = tmp_path / "dry"
    code, text, err = _cli(capsys, "sweep", str(cfg), "--out", str(out), "--dry-run")
    assert code == 0, err[-2000:]
    for want in ("scenarios per method: 84 (28 cells x 3 replicas)",
                 "chunks per method: 11 of 8 scenarios", "estimated device memory",
                 "estimated host memory", "estimated time", "verdict: fits this machine"):
        assert want in text, text
    assert not out.exists()


def test_a_sweep_too_large_for_host_memory_is_refused_before_work(tmp_path, capsys):
    """2e12 scenarios per method: refused at once, naming the keys that would fix it."""
    body = REDUCED_DEFAULT.replace("num = 7 }", "num = 1000000 }").replace(
        "onset_phase = [0.0, 0.25]", "onset_phase = { start = 0.0, stop = 0.99, num = 1000000 }")
    cfg = _config(tmp_path, body)
    out = tmp_path / "huge"
    start = time.time()
    code, _, err = _cli(capsys, "sweep", str(cfg), "--out", str(out), "--no-progress")
    assert code == 2 and "Traceback" not in err, err[-2000:]
    assert "of host memory" in err and 'table = "cells"' in err
    assert "memory_check = false" in err
    assert time.time() - start < 60 and not (out / "manifest.json").exists()
    # (the dry run measures one chunk: of one method here, which the refusal does not change)
    code, text, err = _cli(capsys, "sweep", str(cfg), "--out", str(out), "--dry-run", "--set",
                           'sweep.methods=["proposed"]')
    assert code == 0 and "REFUSED before work" in text, err[-2000:]


def test_manifest_stages_and_plot_of_an_unfinished_sweep(tmp_path, monkeypatch, capsys):
    """The manifest says 'boundary' while boundary mode runs (not 'finished'); a sweep
    interrupted there is drawn with a note saying it is unfinished."""
    from lipmjax.sweep import runner

    # one method (the stages are the same for every method), no replicas
    body = REDUCED_DEFAULT.replace("replicas = 3", "replicas = 1").replace(
        'methods = ["previous", "proposed"]', 'methods = ["proposed"]') + textwrap.dedent("""
        [boundary]
        enabled = true
        magnitude_max = 80.0
        iterations = 3
        """)
    cfg = _config(tmp_path, body)
    out = tmp_path / "staged"
    seen = []

    def interrupted(cfg, out, **kw):
        seen.append(json.loads((Path(out) / "manifest.json").read_text())["stage"])
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_boundary", interrupted)  # (the runner calls it)
    assert _sweep(cfg, out) == 130
    assert seen == ["boundary"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["stage"] == "boundary" and "finished" not in manifest
    capsys.readouterr()
    assert cli_main(["plot", str(out)]) == 0
    assert "unfinished (stage 'boundary')" in capsys.readouterr().out
    monkeypatch.undo()
    assert _sweep(cfg, out) == 0  # resumes: all chunks done, runs the boundary stage
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["stage"] == "finished" and manifest["rows_computed"] == 0
    assert (out / "boundary.parquet").exists()
