"""``lipmjax sweep`` and ``lipmjax plot``: the sweep's host entry points."""

from __future__ import annotations

import sys
from pathlib import Path

from lipmjax.cli_common import UsageError, parse_assignments, parse_device_ids
from lipmjax.sweep.config import ConfigError, load_config
from lipmjax.xla_flags import avoid_mjx_cpu_deadlock


def cmd_sweep(args) -> int:
    try:
        cfg = load_config(args.config, parse_assignments(args.set),
                          getattr(args, "params", None))
        out = Path(args.out or cfg.sweep.output)
        from lipmjax.sweep.runner import check_output

        check_output(out, cfg)
        ids = parse_device_ids(args.devices)
    except ConfigError as err:
        raise UsageError(str(err)) from None

    if cfg.sweep.backend == "mjx":
        avoid_mjx_cpu_deadlock()
    import jax

    from lipmjax.sweep import distributed

    distributed.maybe_initialize()
    x64_before = jax.config.jax_enable_x64
    if cfg.sweep.x64:
        jax.config.update("jax_enable_x64", True)
    from lipmjax.sweep.report import write_report
    from lipmjax.sweep.runner import run_sweep

    try:
        manifest = run_sweep(cfg, out, ids, progress=not args.no_progress)
        if cfg.boundary.enabled:
            from lipmjax.sweep.boundary import run_boundary

            run_boundary(cfg, out, ids)
    except ConfigError as err:
        raise UsageError(str(err)) from None
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished chunks are saved in {out}/parts; run the same command "
              "again to resume", file=sys.stderr)
        return 130
    finally:
        jax.config.update("jax_enable_x64", x64_before)  # in-process callers (tests) keep theirs
    if not manifest:  # a non-zero process of a multi-process run
        return 0
    print(f"{manifest['rows']} rows ({manifest['rows_resumed']} resumed) on "
          f"{manifest['device_kind']} x{len(manifest['devices'])}; compile "
          + ", ".join(f"{m} {t:.1f} s" for m, t in manifest["compile_s"].items() if t)
          + (f"; run {manifest['run_s']:.1f} s, {manifest['scenario_steps_per_s']:.3g} "
             "scenario-steps/s" if manifest["run_s"] else ""))
    write_report(out)
    print(f"wrote {out}/results.parquet, manifest.json, summary.csv and the maps")
    return 0


def cmd_plot(args) -> int:
    from lipmjax.sweep.report import write_report

    try:
        res = write_report(Path(args.results_dir))
    except (FileNotFoundError, ConfigError) as err:
        raise UsageError(str(err)) from None
    print(f"wrote {len(res['written'])} files in {args.results_dir}")
    return 0
