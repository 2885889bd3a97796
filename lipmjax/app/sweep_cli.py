"""``lipmjax sweep``, ``lipmjax plot`` (``--html``: :mod:`lipmjax.explore`) and ``lipmjax gap``: the sweep's host entry points.

Every input is checked before any work: the config (file, TOML, keys, values), ``--set``,
``--devices`` and the output folder (a file, or a folder that is not writable, is refused);
``plot`` and ``gap`` check saved tables first (:func:`check_saved_tables`), so a
missing or truncated table is one message saying how to rebuild it, not a traceback.
"""

from __future__ import annotations

import sys
from pathlib import Path

from lipmjax import backends
from lipmjax.app.common import (
    UsageError,
    check_output_dir,
    parse_assignments,
    parse_device_ids,
    print_notes,
    read_json,
    stage,
)
from lipmjax.io.saved import check_saved_tables, folder_kind  # noqa: F401 - re-exported
from lipmjax.scenarios.config import ConfigError, load_config, parse_config


def cmd_sweep(args) -> int:
    try:
        notes: list[str] = []
        try:
            cfg = load_config(args.config, parse_assignments(args.set),
                              getattr(args, "params", None), notes)
        finally:
            print_notes(notes)
        out = check_output_dir(args.out or cfg.sweep.output,
                               "--out" if args.out else f"{args.config}: sweep.output")
    except ConfigError as err:
        raise UsageError(str(err)) from None
    from lipmjax.viz import figure_pool

    if not getattr(args, "dry_run", False):  # their imports overlap all the sweep's work
        figure_pool.start(figure_pool.figure_count(cfg))
    rc = 1
    try:
        rc = _sweep(cfg, out, args)
        return rc
    finally:
        figure_pool.stop(kill=rc != 0)


def _sweep(cfg, out: Path, args) -> int:
    try:
        from lipmjax.sweep.store import STAMP, check_output

        if (out / STAMP).exists():  # a damaged stamp: a message, not a JSON traceback
            read_json(out / STAMP, f"delete the folder '{out}' or choose another --out")
        check_output(out, cfg)
        ids = parse_device_ids(args.devices)
    except ConfigError as err:
        raise UsageError(str(err)) from None

    dry = getattr(args, "dry_run", False)
    stage(f"sweep '{cfg.sweep.name}': "
          + ("dry run: compiling and timing a short chunk of each method" if dry
             else "compiling and running" + ("" if args.no_progress else
                                            " (a progress bar follows)")))
    backend = backends.get(cfg.sweep.backend)
    if backend.setup is not None:  # XLA flags the backend needs, before JAX starts
        backend.setup()
    import jax

    from lipmjax.sweep import distributed

    if backend.persistent_cache:  # on by default for programs that compile for minutes
        from lipmjax.runtime.export_cache import use_default_cache

        use_default_cache()

    distributed.maybe_initialize()
    x64_before = jax.config.jax_enable_x64  # type: ignore[attr-defined]  # (flags are not in jax's stubs)
    if cfg.sweep.x64:
        jax.config.update("jax_enable_x64", True)
    from lipmjax.sweep.plan import dry_run
    from lipmjax.sweep.report import ReportError
    from lipmjax.sweep.runner import run_sweep
    from lipmjax.viz import figure_pool

    try:
        if getattr(args, "dry_run", False):
            print(dry_run(cfg, out, ids))
            return 0
        # rows, tables, boundary mode and the report, each a stage of the progress bar
        manifest = run_sweep(cfg, out, ids, progress=not args.no_progress, report=True,
                             draw=figure_pool.draw)
    except ConfigError as err:
        raise UsageError(str(err)) from None
    except ReportError as err:
        print(f"lipmjax: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished chunks are saved in {out}/parts; run the same command "
              "again to resume", file=sys.stderr)
        return 130
    finally:
        jax.config.update("jax_enable_x64", x64_before)  # in-process callers (tests) keep theirs
    if not manifest:  # a non-zero process of a multi-process run
        return 0
    what = "cells" if cfg.sweep.table == "cells" else "rows"  # cells mode: per-cell sums
    print(f"{manifest['rows']} {what} ({manifest['rows_resumed']} resumed) on "
          f"{manifest['device_kind']} x{len(manifest['devices'])}; compile "
          + ", ".join(f"{m} {t:.1f} s" for m, t in manifest["compile_s"].items() if t)
          + _traced_text(manifest.get("traced_programs"))
          + (f"; run {manifest['run_s']:.1f} s, {manifest['scenario_steps_per_s']:.3g} "
             "scenario-steps/s" if manifest["run_s"] else ""))
    print(manifest["report"]["text"])
    table = "results.parquet, cells.parquet" if cfg.sweep.table == "scenarios" else "cells.parquet"
    figures = " and the maps" if cfg.plot.formats else " (no figures: [plot] formats = [])"
    print(f"wrote {out}/{table}, manifest.json, summary.csv{figures}")
    return 0


def cmd_plot(args) -> int:
    from lipmjax.scenarios.config import FIGURE_FORMATS
    from lipmjax.sweep.report import write_report

    formats = None
    if getattr(args, "formats", None) is not None:
        formats = [f.strip().lower() for f in args.formats.split(",") if f.strip()]
        bad = [f for f in formats if f not in FIGURE_FORMATS]
        if bad or not formats or len(set(formats)) != len(formats):
            raise UsageError(f"--formats {args.formats!r}: give distinct formats from "
                             f"{', '.join(FIGURE_FORMATS)}, comma-separated (e.g. png,pdf)")
    out = Path(args.results_dir)
    manifest = check_saved_tables(out)
    if getattr(args, "html", False):
        from lipmjax.explore.page import write_html

        try:
            print(f"wrote {write_html(out)}")
        except (FileNotFoundError, ValueError) as err:
            raise UsageError(str(err)) from None
        if formats is None:
            return 0
    from lipmjax.viz import figure_pool

    try:
        cfg = parse_config(manifest["config"], str(out / "manifest.json"))
        figure_pool.start(figure_pool.figure_count(cfg, formats))
        res = write_report(out, formats=formats, draw=figure_pool.draw)
    except (FileNotFoundError, ValueError) as err:  # ConfigError, a slice off the grid
        raise UsageError(str(err)) from None
    finally:
        figure_pool.stop()
    if manifest.get("stage") == "report":  # a sweep whose report stage failed: now drawn
        import time

        from lipmjax.sweep.store import write_json_atomic

        write_json_atomic(dict(manifest, stage="finished",
                               finished=time.strftime("%Y-%m-%dT%H:%M:%S%z")),
                          out / "manifest.json")
    print(f"wrote {len(res['written'])} files in {args.results_dir}")
    return 0


def cmd_gap(args) -> int:
    from lipmjax.sweep.gap import check_pair, write_gap
    from lipmjax.viz import figure_pool

    manifests = [check_saved_tables(Path(folder))
                 for folder in (args.point_mass_dir, args.rigid_dir)]
    check_output_dir(args.out, "--out")
    try:
        check_pair(Path(args.point_mass_dir), manifests[0], Path(args.rigid_dir), manifests[1])
        write_gap(args.point_mass_dir, args.rigid_dir, args.out, draw=figure_pool.draw)
    except (FileNotFoundError, ValueError) as err:
        raise UsageError(str(err)) from None
    return 0


def _traced_text(traced: dict | None) -> str:
    """" (N traced programs loaded)" when the exported-program cache served some
    (lipmjax.runtime.export_cache), so a fast compile explains itself."""
    if not traced or not traced.get("loaded"):
        return ""
    n = traced["loaded"]
    return f" ({n} traced program{'s' if n != 1 else ''} loaded from the cache)"
