"""Saved sweep folders: refuse, with one message, a folder that is no finished sweep's or whose
tables are missing or unreadable, before anything reads them. Used by ``lipmjax plot``,
``gap``, ``replay`` and ``explore``; below all of them (it imports none of their modules).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from lipmjax.runtime.usage import UsageError, read_json


class TableError(FileNotFoundError):
    """A sweep's table is missing or unreadable; the message says how to rebuild it."""


def rebuild_hint(out: Path, manifest: dict | None = None) -> str:
    """How to rebuild a sweep's tables (the sweep command of its manifest where it has one),
    for messages about a missing or unreadable table."""
    argv = (manifest or {}).get("argv") or []
    sweep_cmd = len(argv) > 2 and argv[1] == "sweep"  # run from the CLI (not in-process)
    config = argv[2] if sweep_cmd else "CONFIG"
    return (f"rebuild it with `lipmjax sweep {config} --out {out}` (the finished chunks in "
            f"{out}/parts are reused; only missing or unreadable ones run again)")


def read_table(out: Path, name: str, manifest: dict | None = None,
               columns: list[str] | None = None) -> pd.DataFrame:
    """``out/name`` as a DataFrame (only ``columns`` of it, those it has, if given), or a
    :class:`TableError` saying how to rebuild it."""
    path = Path(out) / name
    if not path.exists():
        raise TableError(f"'{path}' does not exist: {rebuild_hint(out, manifest)}")
    try:
        if columns is not None:
            import pyarrow.parquet as pq

            have = pq.read_schema(path).names
            columns = [c for c in dict.fromkeys(columns) if c in have]
        return pd.read_parquet(path, columns=columns)
    except Exception as err:  # noqa: BLE001 - pyarrow raises several types for a bad file
        raise TableError(f"'{path}' is unreadable ({type(err).__name__}: "
                         f"{str(err).splitlines()[0][:200]}): {rebuild_hint(out, manifest)}"
                         ) from None


def check_table(out: Path, name: str, manifest: dict | None = None) -> None:
    """A :class:`TableError` saying how to rebuild ``out/name`` unless its Parquet footer reads
    back (a cheap check: the footer is the last thing written, so a truncated file fails it)."""
    import pyarrow.parquet as pq

    path = Path(out) / name
    if not path.exists():
        raise TableError(f"'{path}' does not exist: {rebuild_hint(out, manifest)}")
    try:
        pq.read_metadata(path)
    except Exception as err:  # noqa: BLE001 - pyarrow raises several types for a bad file
        raise TableError(f"'{path}' is unreadable ({type(err).__name__}: "
                         f"{str(err).splitlines()[0][:200]}): {rebuild_hint(out, manifest)}"
                         ) from None


def check_saved_tables(results_dir: Path) -> dict:
    """Refuse, with a message, a sweep folder whose manifest or Parquet tables are missing or
    unreadable (a truncated ``results.parquet``), before drawing anything; the manifest.
    Only each table's footer is read (the last thing written), never the whole table."""

    if not results_dir.is_dir():
        what = "is a file" if results_dir.exists() else "does not exist"
        raise UsageError(f"'{results_dir}' {what}; give the output folder of a finished sweep "
                         "(`lipmjax sweep CONFIG --out DIR`)")
    kind = folder_kind(results_dir)
    if kind:
        raise UsageError(f"'{results_dir}' {kind}, not a sweep's output folder; give the folder "
                         "of a finished sweep (`lipmjax sweep CONFIG --out DIR`)")
    manifest = read_json(results_dir / "manifest.json", rebuild_hint(results_dir))
    if not isinstance(manifest, dict) or "config" not in manifest:
        raise UsageError(f"'{results_dir / 'manifest.json'}' is not a sweep manifest (no config "
                         "key); give the folder of a finished sweep")
    if manifest.get("stage") == "running":
        raise UsageError(f"'{results_dir}' holds an unfinished sweep (manifest stage 'running': "
                         "its chunks are not all done, no table yet); "
                         + rebuild_hint(results_dir, manifest).replace("rebuild it", "finish it"))
    main = "cells.parquet" if manifest.get("table") == "cells" else "results.parquet"
    try:
        check_table(results_dir, main, manifest)
        for name in ("acceptance.parquet", "boundary.parquet"):
            if (results_dir / name).exists():
                check_table(results_dir, name, manifest)
    except TableError as err:
        raise UsageError(str(err)) from None
    return manifest


def folder_kind(folder: Path) -> str | None:
    """What a folder without a sweep's manifest holds, in words ("holds a tune run's output
    (tuned.json)", ...), or None when it may be a sweep's folder."""
    if (folder / "manifest.json").exists():
        return None
    for name, what in (("tuned.json", "holds a `lipmjax tune` run's output"),
                       ("tune_checkpoint.pkl", "holds an unfinished `lipmjax tune` run"),
                       ("gap.parquet", "holds a `lipmjax gap` output"),
                       ("gap_summary.json", "holds a `lipmjax gap` output")):
        if (folder / name).exists():
            return f"{what} ({name})"
    if (folder / "parts").is_dir():
        return None  # a sweep interrupted before its manifest: the rebuild hint fits
    return "holds no sweep (no manifest.json)"
