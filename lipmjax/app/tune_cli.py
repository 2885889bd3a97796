"""``lipmjax tune CONFIG --out DIR``: validate the tuning config, then tune."""

from __future__ import annotations

from lipmjax.app.common import (
    HelpFormatter,
    UsageError,
    check_output_dir,
    parse_assignments,
    print_notes,
    stage,
)
from lipmjax.scenarios.config import ConfigError

# Examples shown by ``--help``; tests/test_cli.py parses every one of them.
TUNE_EXAMPLES = """examples:
  lipmjax tune sweeps/tune_smoke.toml --out results/tune_smoke
  lipmjax tune sweeps/tune_icp.toml --out results/tune_icp --set tune.optimizer=random
"""


def add_parser(sub) -> None:
    t = sub.add_parser("tune", help="tune a method's gains to grow its recoverable region",
                       formatter_class=HelpFormatter, epilog=TUNE_EXAMPLES,
                       description="Tune a stepping method's gains within bounds on a training "
                       "push set, under the in-place acceptance and the tracking loop's "
                       "stability limit, and score them on a disjoint held-out set "
                       "(docs/tune.md).")
    t.add_argument("config", help="TOML tuning config (see sweeps/tune_*.toml)")
    t.add_argument("--out", required=True, help="output folder (created if missing): "
                   "tuned.json, tuned.toml, history.parquet, convergence.png")
    t.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, e.g. tune.optimizer=cmaes or tune.budget=5000")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")


def cmd_tune(args) -> int:
    from lipmjax.scenarios.tune_config import load_tune_config

    try:
        notes: list[str] = []
        try:
            cfg = load_tune_config(args.config, parse_assignments(args.set), notes)
        finally:
            print_notes(notes)
    except ConfigError as err:
        raise UsageError(str(err)) from None
    import sys

    from lipmjax.tune.checkpoint import CheckpointError
    from lipmjax.tune.run import run_tune

    out = check_output_dir(args.out, "--out")
    stage(f"tune '{cfg.tune.name}': compiling the rollouts" + ("" if args.no_progress else
                                                                 " (a progress bar follows)"))
    try:
        run_tune(cfg, out, progress=not args.no_progress)
    except (ConfigError, CheckpointError) as err:
        raise UsageError(str(err)) from None
    except KeyboardInterrupt:
        print(f"\ninterrupted: the rollouts done so far are checkpointed in {out} (tune_checkpoint.pkl); "
              "run the same command again to resume", file=sys.stderr)
        return 130
    print(f"wrote {out}/tuned.json, tuned.toml, history.parquet and convergence.png")
    return 0
