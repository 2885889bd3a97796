"""Command line: ``lipmjax rollout | sweep | plot | explore | gap | replay | figures | tune``.

The CLI is an entry point: it validates every input on the host (naming the field, the value
and what is allowed) before any work starts, then jits (the library itself never jits:
CONTRIBUTING.md, "Code conventions").
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence

from lipmjax.app.common import (
    HelpFormatter,
    UsageError,
    check_figure_file,
    check_output_dir,
    outcome_line,
    parse_assignments,
    stage,
)
from lipmjax.core.params import ParameterError
from lipmjax.runtime.xla_flags import use_all_cpu_cores

PAPER_METHODS = ("previous", "proposed")  # what `--method both` runs


def _finite(name: str, lo: float | None = None, lo_inclusive: bool = True):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be finite")
        if lo is not None and (value < lo or (value == lo and not lo_inclusive)):
            rel = ">=" if lo_inclusive else ">"
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be {rel} {lo:g}")
        return value

    return parse


def _direction(text: str):
    if text == "toward_swing":
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--direction = {text!r}: must be degrees from +x (a number) or 'toward_swing'"
        ) from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"--direction = {text!r}: must be finite")
    return value


# Examples shown by ``--help``; tests/test_cli.py parses and checks every one of them.
ROLLOUT_EXAMPLES = """examples:
  lipmjax rollout --magnitude 25 --duration 0.1 --onset 2.03 --plot loci.png
  lipmjax rollout --method proposed --magnitude 20 --duration 0.1 --onset 2.44 --json
  lipmjax rollout --set proposed.k_p=80 --set landing.target=regulator_zmp --json
"""
SWEEP_EXAMPLES = """examples:
  lipmjax sweep sweeps/default.toml
  lipmjax sweep sweeps/paper_lateral.toml --out results/pl --set sweep.horizon=5
  lipmjax sweep sweeps/default.toml --set params.proposed.k_p=80 --set axes.duration=[0.1,0.2]

--set values are JSON (strings may go unquoted): sweep.KEY=VALUE, params.NAME=VALUE,
axes.NAME=[...] or {"start": 0, "stop": 5, "num": 11}; docs/sweeps.md lists every key.
"""
REPLAY_EXAMPLES = """examples:
  lipmjax replay results/default --row 0 --json
  lipmjax replay results/default --where method=proposed scenario=12 replica=0 --plot loci.png
"""
FIGURES_EXAMPLES = """examples:
  lipmjax figures docs/figures
  lipmjax figures /tmp/figs --quick
  lipmjax figures /tmp/figs --only fig2,fig7

Exit code 1 if a figure failed (one line each says why), or if one named in --only was skipped
(the rigid-body GIF needs an OpenGL context: EGL or OSMesa).
"""


def _build_parser() -> argparse.ArgumentParser:
    from lipmjax.app.common import version_text

    parser = argparse.ArgumentParser(
        prog="lipmjax", formatter_class=HelpFormatter,
        description="Push-recovery maps of two biped stepping controllers (point mass and "
        "MuJoCo MJX rigid body): one rollout, sweeps, their figures, the model gap, replays.",
        epilog="Environment variables (LIPMJAX_CPU_DEVICES, LIPMJAX_COORDINATOR, ...): "
               "docs/sweeps.md. Result columns and their units: docs/columns.md.")
    parser.add_argument("--version", action="version", version=version_text())
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("rollout", help="simulate one pushed scenario of one or both methods",
                       formatter_class=HelpFormatter, epilog=ROLLOUT_EXAMPLES,
                       description="Simulate one pushed scenario (point-mass backend) and print "
                       "its outcome; SI units throughout.")
    from lipmjax.methods import names

    r.add_argument("--method", choices=(*names(), "both"), default="both",
                   help="a registered stepping method, or 'both' of the paper's")
    r.add_argument("--magnitude", type=_finite("--magnitude", 0.0), default=None,
                   help="push force [N], >= 0 (default: 0, no push)")
    r.add_argument("--duration", type=_finite("--duration", 0.0), default=None,
                   help="push duration [s], >= 0 (default: 0); onset + duration must fit in the horizon")
    r.add_argument("--onset", type=_finite("--onset", 0.0), default=None,
                   help="push start [s] from the start of the rollout, >= 0 (default: 0)")
    r.add_argument("--direction", type=_direction, default=None,
                   help="[deg] from +x toward +y, or 'toward_swing' (lateral, from the pivot "
                   "foot toward the swing foot at the onset) (default: toward_swing)")
    r.add_argument("--horizon", type=_finite("--horizon", 0.0, lo_inclusive=False), default=5.0,
                   help="simulated time [s], > 0 (rounded to whole control periods, params.dt)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any parameter by dotted name (lipmjax/core/params.py, SI units), "
                   "e.g. proposed.k_p=80; repeatable")
    r.add_argument("--json", action="store_true",
                   help="print the outcome(s) as JSON (with a 'units' key), nothing else on stdout")
    r.add_argument("--plot", metavar="FILE",
                   help="write COM/ZMP/feet loci to FILE (.png, .pdf, .svg, ...: matplotlib's "
                   "formats; the folder must exist)")

    s = sub.add_parser("sweep", help="run a sweep config: result table, manifest, heatmaps",
                       formatter_class=HelpFormatter, epilog=SWEEP_EXAMPLES,
                       description="Run (or resume: the same command again) a TOML sweep "
                       "config (docs/sweeps.md).")
    s.add_argument("config", help="TOML sweep config (see sweeps/)")
    s.add_argument("--out", help="output folder (default: the config's sweep.output)")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key by dotted name, e.g. sweep.horizon=4 or "
                   "params.dt=0.005; repeatable")
    s.add_argument("--devices", help="comma-separated local device indices to shard over, "
                   "e.g. 0,1 (default: all local devices)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--dry-run", action="store_true", help="print scenarios, chunks, memory and "
                   "an estimated time from a short measured run; compute nothing else")
    s.add_argument("--params", metavar="FILE", help="a TOML whose [params] table (e.g. `lipmjax "
                   "tune`'s tuned.toml) is merged into the config's [params]; a key in both is "
                   "an error")

    p = sub.add_parser("plot", help="redraw every figure of a finished sweep from its results",
                       formatter_class=HelpFormatter,
                       epilog="examples:\n  lipmjax plot results/default\n"
                       "  lipmjax plot results/default --formats png,svg\n")
    p.add_argument("results_dir", help="a sweep's output folder (holds manifest.json and "
                   "results.parquet)")
    p.add_argument("--formats", metavar="LIST", help="comma-separated figure formats (png, pdf, "
                   "svg) instead of the config's [plot] formats")
    p.add_argument("--html", action="store_true", help="write the interactive maps as one "
                   "self-contained HTML file, RESULTS_DIR/maps.html (no server, no network); "
                   "without --formats, only that file")

    e = sub.add_parser("explore", help="the maps of one or more sweeps in the browser: click a "
                       "cell to replay its push", formatter_class=HelpFormatter,
                       epilog="examples:\n  lipmjax explore results/default\n"
                       "  lipmjax explore results/mjx_smoke_pm results/mjx_smoke --port 8800\n",
                       description="Serve a local page with the interactive maps of each "
                       "sweep folder (both methods and their difference; any axis as x, y or a "
                       "slider; with two folders, their gap). A click on a cell replays its push "
                       "for both methods through the sweep's own functions (as lipmjax replay), "
                       "checks it against the stored row and draws its traces.")
    e.add_argument("results_dirs", nargs="+", metavar="RESULTS_DIR",
                   help="a finished sweep's output folder; give two to compare them")
    e.add_argument("--host", default="127.0.0.1", help="address to listen on")
    e.add_argument("--port", type=int, default=8765, help="port to listen on (0: any free one)")
    e.add_argument("--no-browser", action="store_true", help="do not open a browser")

    g = sub.add_parser("gap", help="model-gap map: point-mass vs rigid-body labels of two sweeps",
                       formatter_class=HelpFormatter, epilog="example:\n  lipmjax gap "
                       "results/mjx_smoke_pm results/mjx_smoke --out results/mjx_smoke_gap\n")
    g.add_argument("point_mass_dir", help="output folder of the point-mass sweep")
    g.add_argument("rigid_dir", help="output folder of the same sweep with sweep.backend = mjx")
    g.add_argument("--out", required=True, help="folder for gap.parquet, the summary and maps")

    rp = sub.add_parser("replay", help="re-run one stored scenario of a sweep: outcome, check "
                        "against the stored row, loci plot", formatter_class=HelpFormatter,
                        epilog=REPLAY_EXAMPLES,
                        description="Re-run one row of a finished sweep's results.parquet with "
                        "the sweep's own parameters, backend and dtype, print its outcome and "
                        "whether it equals the stored row (exit 1 if it does not).")
    rp.add_argument("results_dir", help="a sweep's output folder")
    pick = rp.add_mutually_exclusive_group(required=True)
    pick.add_argument("--row", type=_row_index, help="row index in results.parquet (0-based)")
    pick.add_argument("--where", nargs="+", metavar="COLUMN=VALUE",
                      help="select the one row whose columns have these values (numbers "
                      "within 1e-9 relative), e.g. method=proposed scenario=12 replica=0")
    rp.add_argument("--json", action="store_true",
                    help="print the replayed outcome, the stored row and units as JSON")
    rp.add_argument("--plot", metavar="FILE", help="write the loci plot of the replayed "
                    "scenario to FILE (as rollout --plot)")

    f = sub.add_parser("figures", help="regenerate the paper's figures from the package's code",
                       formatter_class=HelpFormatter, epilog=FIGURES_EXAMPLES)
    f.add_argument("outdir", help="output folder (created if missing)")
    f.add_argument("--quick", action="store_true",
                   help="small push maps and no rigid-body GIF (for tests)")
    f.add_argument("--only", metavar="NAME,...", help="only these figures: fig2, fig4, fig5, "
                   "fig10_11, fig7, fig8, push_maps, push_recovery, rigid_body (default: all)")

    from lipmjax.app.tune_cli import add_parser as add_tune

    add_tune(sub)
    return parser


def _row_index(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--row = {text!r}: must be an integer >= 0") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"--row = {text!r}: must be an integer >= 0")
    return value




# the push options of `rollout` and the parameter each sets (their defaults: an unpushed
# rollout, the force toward the swing foot)
PUSH_OPTIONS = {"magnitude": "push.magnitude", "duration": "push.duration",
                "onset": "push.onset", "direction": "push.direction"}
PUSH_DEFAULTS = {"magnitude": 0.0, "duration": 0.0, "onset": 0.0, "direction": "toward_swing"}


def _rollout_params(args):
    import re

    from lipmjax.app.common import print_notes, set_text
    from lipmjax.core.params import (
        Params,
        check_model,
        check_value,
        getattr_path,
        set_by_name,
        validate,
    )

    explicit = {o: getattr(args, o) is not None for o in PUSH_DEFAULTS}
    for option, default in PUSH_DEFAULTS.items():
        if getattr(args, option) is None:
            setattr(args, option, default)
    params = Params()
    push = params.push.replace(
        magnitude=args.magnitude, duration=args.duration, onset=args.onset,
        direction=90.0 if args.direction == "toward_swing" else args.direction,
        toward_swing=args.direction == "toward_swing",
    )
    params = params.replace(push=push)
    sources = {name: f"--{option} {getattr(args, option)}"
               for option, name in PUSH_OPTIONS.items()}
    notes = []
    for key, value in parse_assignments(args.set).items():
        item = set_text(key, value)
        option = next((o for o, n in PUSH_OPTIONS.items() if n == key), None)
        if option and explicit.get(option):
            notes.append(f"{item} overrides --{option} {getattr(args, option)}")
        if key == "push.toward_swing" and explicit.get("direction"):
            notes.append(f"{item} overrides --direction {args.direction}")
        try:
            params = set_by_name(params, key, value)
            check_value(key, getattr_path(params, key))
        except (ParameterError, TypeError, ValueError) as err:
            raise UsageError(f"{item}: {err}") from None
        sources[key] = item
    print_notes(notes)
    dt = float(params.dt)
    n_steps = int(round(args.horizon / dt))
    if n_steps < 1:
        raise UsageError(f"--horizon = {args.horizon:g}: shorter than one control period "
                         f"(params.dt = {dt:g} s)")
    horizon = n_steps * dt
    try:
        check_model(validate(params), horizon, "--horizon")
    except ParameterError as err:
        named = [src for name, src in sources.items() if name in
                 re.findall(r"[a-z_]+(?:\.[a-z_0-9]+)*", str(err)) and src.startswith("--set")]
        raise UsageError(f"{', '.join(named) + ': ' if named else ''}{err}") from None
    onset, duration = float(params.push.onset), float(params.push.duration)
    # the flag or --set item each push value came from (a --set over a flag names the --set)
    given = [sources[n] for n in ("push.onset", "push.duration") if sources[n].startswith("--set")]
    src = f"{', '.join(given)}: " if given else ""
    on, du = ("push.onset", "push.duration") if given else ("--onset", "--duration")
    if onset >= horizon:
        raise UsageError(f"{src}{on} = {onset:g}: must be before the horizon, {horizon:g} s "
                         "(--horizon)")
    from lipmjax.core.push import PUSH_FIT_TOL

    if float(params.push.magnitude) > 0 and onset + duration > horizon + PUSH_FIT_TOL:
        raise UsageError(f"{src}{on} + {du} = {onset:g} + {duration:g} = "
                         f"{onset + duration:g} s: the push must end within the horizon, "
                         f"{horizon:g} s (--horizon); raise --horizon or shorten the push")
    if args.plot:
        check_figure_file(args.plot, "--plot")
    return params, n_steps


def cmd_rollout(args) -> int:
    params, n_steps = _rollout_params(args)  # every check before JAX is imported
    stage(f"rollout: compiling and simulating {n_steps} ticks")

    import jax

    from lipmjax.backends.point_mass import rollout
    from lipmjax.core import push as push_lib
    from lipmjax.core.params import as_arrays
    from lipmjax.io.columns import units_of
    from lipmjax.io.results import outcome_record, trace_frame
    from lipmjax.methods import Method

    methods = PAPER_METHODS if args.method == "both" else (args.method,)
    arrays = as_arrays(params)
    records, frames = [], {}
    for name in methods:
        method = Method[name]
        run = jax.jit(rollout, static_argnums=(1, 2, 3))
        _, out, trace = run(arrays, method, n_steps, args.plot is not None)
        impulse = push_lib.delivered_impulse(arrays.push, n_steps * arrays.dt)
        rec = {"method": name, **outcome_record(out, impulse), "horizon": n_steps * float(params.dt),
               "magnitude": float(params.push.magnitude), "duration": float(params.push.duration),
               "onset": float(params.push.onset), "direction": args.direction}
        rec["units"] = units_of(rec)
        records.append(rec)
        if args.plot:
            frames[name] = trace_frame(trace)
    if args.json:
        print(json.dumps(records[0] if len(records) == 1 else records))
    else:
        for rec in records:
            print(outcome_line(rec))
    if args.plot:
        from lipmjax.viz.plotting import plot_loci

        title = (f"push {float(params.push.magnitude):g} N x {float(params.push.duration):g} s "
                 f"at {float(params.push.onset):g} s, direction {args.direction}")
        fig = plot_loci(frames, title, sole_half_y=float(params.robot.sole_half[1]))
        fig.savefig(args.plot, dpi=130)
        if not args.json:
            print(f"wrote {args.plot}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    from lipmjax.runtime import envvars

    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        try:
            for warning in envvars.check_all():
                print(f"lipmjax: warning: {warning}", file=sys.stderr)
            use_all_cpu_cores()
        except envvars.EnvError as err:
            raise UsageError(str(err)) from None
        if args.command == "rollout":
            return cmd_rollout(args)
        if args.command == "sweep":
            from lipmjax.app.sweep_cli import cmd_sweep

            return cmd_sweep(args)
        if args.command == "plot":
            from lipmjax.app.sweep_cli import cmd_plot

            return cmd_plot(args)
        if args.command == "explore":
            from lipmjax.explore.server import cmd_explore

            return cmd_explore(args)
        if args.command == "gap":
            from lipmjax.app.sweep_cli import cmd_gap

            return cmd_gap(args)
        if args.command == "replay":
            from lipmjax.app.replay import cmd_replay

            return cmd_replay(args)
        if args.command == "tune":
            from lipmjax.app.tune_cli import cmd_tune

            return cmd_tune(args)
        if args.command == "figures":
            check_output_dir(args.outdir, "figures OUTDIR")
            from lipmjax.figures import FIGURES
            from lipmjax.figures import main as figures_main

            only = tuple(n.strip() for n in (args.only or "").split(",") if n.strip())
            bad = [n for n in only if n not in FIGURES]
            if bad:
                raise UsageError(f"--only {args.only!r}: unknown figure {bad[0]!r}; allowed: "
                                 f"{', '.join(FIGURES)}")
            return figures_main(args.outdir, quick=args.quick, only=only or None)
    except (UsageError, ParameterError) as err:
        print(f"lipmjax: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # before a command's own handler (a sweep's says how to resume)
        print("\nlipmjax: interrupted", file=sys.stderr)
        return 130
    parser.error(f"unknown command {args.command}")
    return 2
