"""A sweep's output folder: the finished chunks (``parts/``, written atomically, so an
interrupted sweep loses no finished work), which rows are done, the merged tables and the
manifest (config hash, versions, timing, stage)."""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

import lipmjax
from lipmjax.io import cells, lock
from lipmjax.io.results import cell_sums_from_rows, cells_arrow
from lipmjax.scenarios.config import ConfigError, SweepConfig
from lipmjax.scenarios.grid import swept_columns
from lipmjax.sweep.chunks import LazyGrid

PARTS = "parts"


STAMP = "sweep.json"


def part_name(method: str, start: int, stop: int) -> str:
    return f"{method}_{start:09d}_{stop:09d}.parquet"


def part_range(f: Path) -> tuple[int, int]:
    _, a, b = f.stem.rsplit("_", 2)
    return int(a), int(b)


def part_rows(cfg: SweepConfig, start: int, stop: int) -> int:
    """Rows a part of the chunk [start, stop) holds: its scenarios, or in cells mode its cells."""
    if cfg.sweep.table == "cells":
        reps = cfg.sweep.replicas
        return (stop - 1) // reps - start // reps + 1
    return stop - start


def done_rows(cfg: SweepConfig, parts: Path, method: str, n: int, chunk: int,
               log=print) -> list[tuple[int, int]]:
    """Rows of ``method`` whose part is saved and reads back, as sorted disjoint ranges
    ``[a, b)`` (O(parts) memory, not a mask per row); a part that does not (a file
    truncated by a crash or a full disk) is deleted, so that its chunk runs again. In cells
    mode a part of another chunk grid (a resumed run with another chunk size) is deleted too:
    its sums cannot be split by rows."""
    import pyarrow.parquet as pq

    done = []
    for f in sorted(parts.glob(f"{method}_*.parquet")):
        a, b = part_range(f)
        why = None
        try:
            rows = pq.read_metadata(f).num_rows
            if rows != part_rows(cfg, a, b):
                why = f"holds {rows} rows, not {part_rows(cfg, a, b)}"
        except Exception as err:  # noqa: BLE001 - any unreadable file
            why = f"does not read back ({type(err).__name__})"
        if why is None and cfg.sweep.table == "cells" and (a % chunk or b != min(a + chunk, n)):
            why = f"belongs to another chunk size than this run's {chunk}"
        if why:
            log(f"lipmjax: part {f.name} {why}: deleted, its chunk runs again")
            f.unlink()
            continue
        done.append((a, min(b, n)))
    merged: list[tuple[int, int]] = []
    for a, b in sorted(done):
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], b))
        else:
            merged.append((a, b))
    return merged


def n_done(done: list[tuple[int, int]]) -> int:
    return sum(b - a for a, b in done)


def covered(done: list[tuple[int, int]], a: int, b: int) -> bool:
    """Whether the rows ``[a, b)`` all lie in the disjoint sorted ranges ``done``."""
    import bisect

    k = bisect.bisect_right(done, (a, math.inf)) - 1
    return k >= 0 and done[k][0] <= a and done[k][1] >= b


def write_parquet_atomic(df, path: Path) -> None:
    """Write ``df`` (a DataFrame or a ``pyarrow.Table``) to the parquet file ``path`` (no index) through a temporary file and an
    atomic rename, so that an interrupted sweep never leaves a truncated part or table."""
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    if isinstance(df, pd.DataFrame):
        df.to_parquet(tmp, index=False)
    else:  # a pyarrow.Table
        import pyarrow.parquet as pq

        pq.write_table(df, tmp)
    os.replace(tmp, path)


def write_json_atomic(obj, path: Path) -> None:
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(obj, indent=1, default=str))
    os.replace(tmp, path)


def check_output(out: Path, cfg: SweepConfig) -> None:
    """Refuse an output folder that holds a different sweep's results, results of the other
    table mode, or that a running sweep holds (its lock, :mod:`lipmjax.io.lock`)."""

    stamp = out / STAMP
    if stamp.exists():
        old = json.loads(stamp.read_text())
        if old.get("hash") != cfg.hash():
            raise ConfigError(
                f"output folder '{out}' holds results of a different sweep "
                f"('{old.get('name')}', config hash {old.get('hash')}; this one {cfg.hash()}): "
                "choose another --out or delete the folder")
        table = old.get("config", {}).get("sweep", {}).get("table", "scenarios")
        if table != cfg.sweep.table:
            raise ConfigError(
                f"output folder '{out}' holds a sweep run with [sweep] table = '{table}', and "
                f"this one has table = '{cfg.sweep.table}': choose another --out, or the same "
                "table mode to resume it")
    elif out.exists() and any(p.name not in (PARTS, STAMP, lock.LOCK, lock.SIDECAR)
                              for p in out.iterdir()):
        # (a folder holding only parts/ is another process of the same run starting up)
        raise ConfigError(f"output folder '{out}' is not empty and holds no lipmjax sweep: "
                          "choose another --out")
    if not distributed_env():  # other processes of a distributed run share the folder
        try:
            lock.check_free(out)
        except lock.FolderInUse as err:
            raise ConfigError(str(err)) from None


def distributed_env() -> bool:
    return bool(os.environ.get("LIPMJAX_COORDINATOR")
                or os.environ.get("LIPMJAX_DISTRIBUTED") == "1")


def manifest_stage(out: Path, manifest: dict, stage: str) -> dict:
    manifest = dict(manifest, stage=stage)
    if stage == "finished":
        manifest["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    write_json_atomic(manifest, out / "manifest.json")
    return manifest


def cell_identity(cfg: SweepConfig, grid: LazyGrid, method: str, ref: dict) -> pd.DataFrame:
    """The identity columns of ``method``'s cells (one per scenario of the axes' product):
    method, backend and the swept values (onsets resolved, no jitter)."""
    df = grid.scenarios(0, grid.n_scenarios)
    if "onset_phase" in df:  # as resolve_onsets resolves them (checked by the rows stage)
        df["onset"] = ref["cycle_start"] + df["onset_phase"] * ref["period"]
    keep = [c for c in swept_columns(cfg) if c in df and c not in ("method", "replica")]
    n = len(df)
    return pd.DataFrame({"method": pd.Series([method]).repeat(n).reset_index(drop=True),
                         "backend": pd.Series([cfg.sweep.backend]).repeat(n)
                         .reset_index(drop=True), **{c: df[c] for c in keep}})


def _pieces(files: list[Path], n: int) -> list[tuple[int, int, Path, int]]:
    """(start, stop, part, offset in the part) of each row range, the later-starting part
    winning where parts overlap (a chunk re-run over a partly finished range), in row order;
    raises if a row is in no part. Works on the parts' boundaries, not per row (O(parts))."""
    spans = sorted((*part_range(f), f) for f in files)
    points = np.unique(np.array([0, n] + [x for a, b, _ in spans for x in (a, b)], np.int64))
    points = points[(points >= 0) & (points <= n)]
    owner = np.full(len(points) - 1, -1, np.int64)  # per segment [points[k], points[k + 1])
    for i, (a, b, _) in enumerate(spans):
        owner[np.searchsorted(points, a):np.searchsorted(points, min(b, n))] = i
    if (owner < 0).any():
        missing = int(np.diff(points)[owner < 0].sum())
        raise ConfigError(f"{missing} rows have no part in parts/: run the same sweep command "
                          "again to compute them")
    keep = np.concatenate([[True], owner[1:] != owner[:-1]])
    starts = points[:-1][keep]
    stops = np.concatenate([starts[1:], [n]])
    return [(int(a), int(b), spans[owner[k]][2], int(a - spans[owner[k]][0]))
            for a, b, k in zip(starts, stops, np.flatnonzero(keep))]


def merge_parts(cfg: SweepConfig, out: Path, grid: LazyGrid, refs: dict) -> int:
    """Stream the parts into the tables, one part at a time (host memory O(part + cells)):
    ``results.parquet`` (scenarios mode: every row, sorted by method, scenario and replica, so
    resumed == uninterrupted; one row group per piece) and ``cells.parquet`` (both modes: the
    per-cell counts and means, :func:`lipmjax.io.results.cells_frame`). Returns the table's rows."""
    import pyarrow.parquet as pq

    reps, n = cfg.sweep.replicas, grid.n_rows
    cells_mode = cfg.sweep.table == "cells"
    writer = cells_writer = schema = None
    rows_out = n_cells = 0
    tmp = out / f"results.parquet.tmp{os.getpid()}"
    cells_tmp = out / f"cells.parquet.tmp{os.getpid()}"
    try:
        for method in cfg.sweep.methods:
            counts = np.zeros((grid.n_scenarios, len(cells.COUNTS)), np.int64)
            sums = np.zeros((grid.n_scenarios, len(cells.SUMS)), np.float64)
            files = sorted((out / PARTS).glob(f"{method}_*.parquet"))
            for a, b, f, off in _pieces(files, n):
                t = pq.read_table(f)
                if cells_mode:  # a part's cells are consecutive: slices, not a gather
                    c = t.column("cell").to_numpy()
                    at = (slice(int(c[0]), int(c[-1]) + 1)
                          if len(c) and c[-1] - c[0] + 1 == len(c) else c)
                    counts[at] += np.stack([t.column(k).to_numpy() for k in cells.COUNTS], -1)
                    sums[at] += np.stack([t.column(f"sum_{k}").to_numpy()
                                          for k in cells.SUMS], -1)
                    continue
                t = t.slice(off, b - a)
                if writer is None:
                    schema = t.schema
                    writer = pq.ParquetWriter(tmp, schema)
                assert schema is not None
                writer.write_table(t.cast(schema).replace_schema_metadata(schema.metadata))
                rows_out += t.num_rows
                cols = {k: t.column(k).to_numpy(zero_copy_only=False)
                        for k in ("fell", "criterion", "regained", *cells.SUMS)}
                c0, c1 = a // reps, (b - 1) // reps + 1
                scen = t.column("scenario").to_numpy()
                pc, ps = cell_sums_from_rows(cols, scen - c0, c1 - c0)
                counts[c0:c1] += pc
                sums[c0:c1] += ps
            # one method's cells at a time, one row group each
            t = cells_arrow(cell_identity(cfg, grid, method, refs[method]), counts, sums)
            del counts, sums
            if cells_writer is None:
                cells_writer = pq.ParquetWriter(cells_tmp, t.schema)
            cells_writer.write_table(t.cast(cells_writer.schema))
            n_cells += t.num_rows
            del t
        for w, path, final in ((writer, tmp, "results.parquet"),
                               (cells_writer, cells_tmp, "cells.parquet")):
            if w is not None:
                w.close()
                os.replace(path, out / final)
        writer = cells_writer = None
    finally:
        for w in (writer, cells_writer):
            if w is not None:
                w.close()
        tmp.unlink(missing_ok=True)
        cells_tmp.unlink(missing_ok=True)
    return rows_out if not cells_mode else n_cells


def _git_commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, timeout=5).stdout.strip() or None
    except Exception:  # noqa: BLE001
        return None


def versions() -> dict:
    import jax

    v = {"lipmjax": lipmjax.__version__, "jax": jax.__version__, "python": platform.python_version(),
         "numpy": np.__version__, "pandas": pd.__version__}
    try:
        import jaxlib

        v["jaxlib"] = jaxlib.__version__
    except ImportError:
        pass
    from importlib.metadata import PackageNotFoundError, version

    for key, dist in (("mujoco", "mujoco"), ("mujoco_mjx", "mujoco-mjx")):
        try:  # the installed distribution's version, without importing MuJoCo (0.3 s)
            v[key] = version(dist)
        except PackageNotFoundError:
            v[key] = None
    return v


def build_manifest(cfg, plan, timing, cycles, n_grid, done_before, n_rows) -> dict:

    run_s = sum(t.get("run_s", 0.0) for t in timing.values())
    computed = sum(t.get("scenarios", 0) for t in timing.values())
    n_steps = int(round(cfg.sweep.horizon / float(cfg.base_params().dt)))
    return {
        "name": cfg.sweep.name,
        "config": cfg.as_dict(),
        "config_hash": cfg.hash(),
        "versions": versions(),
        "git_commit": _git_commit(),
        "devices": [str(d) for d in plan.devices],
        "device_kind": plan.devices[0].device_kind,
        "platform": plan.devices[0].platform,
        "process_count": plan.process_count,
        "host": platform.node(),
        "argv": sys.argv,
        "seed": cfg.sweep.seed,
        "dtype": "float64" if cfg.sweep.x64 else "float32",
        "n_steps": n_steps,
        "scenarios_per_method": n_grid,
        "table": cfg.sweep.table,
        "rows": n_rows,  # rows of results.parquet (scenarios), of cells.parquet (cells)
        "rows_resumed": done_before,
        "rows_computed": computed,
        "chunk_size": plan.chunk_size,
        # the engine that ran (per method in timing; "auto" may have fallen back to xla)
        "engine": "+".join(sorted({t.get("engine", plan.engine) for t in timing.values()}
                                  or {plan.engine})),
        "compile_s": {m: t.get("compile_s") for m, t in timing.items()},
        "run_s": run_s,
        "scenarios_per_s": computed / run_s if run_s else None,
        "scenario_steps_per_s": computed * n_steps / run_s if run_s else None,
        "timing": timing,
        "cycles": cycles,
    }

