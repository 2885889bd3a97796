"""Command line: ``lipmjax rollout | sweep | plot | gap | figures | tune``.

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

from lipmjax.cli_common import UsageError, parse_assignments
from lipmjax.params import ParameterError
from lipmjax.xla_flags import use_all_cpu_cores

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


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lipmjax", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    r = sub.add_parser("rollout", help="simulate one pushed scenario of one or both methods")
    from lipmjax.methods import names

    r.add_argument("--method", choices=(*names(), "both"), default="both",
                   help="a registered stepping method, or both of the paper's (default)")
    r.add_argument("--magnitude", type=_finite("--magnitude", 0.0), default=0.0, help="[N]")
    r.add_argument("--duration", type=_finite("--duration", 0.0), default=0.0, help="[s]")
    r.add_argument("--onset", type=_finite("--onset", 0.0), default=0.0, help="[s]")
    r.add_argument("--direction", type=_direction, default="toward_swing",
                   help="degrees from +x toward +y, or 'toward_swing' (default)")
    r.add_argument("--horizon", type=_finite("--horizon", 0.0, lo_inclusive=False), default=5.0,
                   help="simulated time [s]")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any parameter by dotted name, e.g. proposed.k_p=80")
    r.add_argument("--json", action="store_true", help="print the outcome(s) as JSON")
    r.add_argument("--plot", metavar="FILE", help="write COM/ZMP/feet loci (PNG or PDF)")

    s = sub.add_parser("sweep", help="run a sweep config: result table, manifest, heatmaps")
    s.add_argument("config", help="TOML sweep config (see sweeps/)")
    s.add_argument("--out", help="output folder (default: the config's `output`)")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key by dotted name, e.g. horizon=4 or params.dt=0.005")
    s.add_argument("--devices", help="comma-separated device indices to shard over "
                   "(default: all local devices)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--params", metavar="FILE", help="a TOML whose [params] table (e.g. `lipmjax "
                   "tune`'s tuned.toml) is merged into the config's [params]")

    p = sub.add_parser("plot", help="redraw every figure of a finished sweep from its results")
    p.add_argument("results_dir")

    g = sub.add_parser("gap", help="model-gap map: point-mass vs rigid-body labels of two sweeps")
    g.add_argument("point_mass_dir")
    g.add_argument("rigid_dir")
    g.add_argument("--out", required=True, help="folder for gap.parquet, the summary and maps")

    f = sub.add_parser("figures", help="regenerate the paper's figures from the package's code")
    f.add_argument("outdir")
    f.add_argument("--quick", action="store_true", help="small push maps (for tests)")

    from lipmjax.tune.cli import add_parser as add_tune

    add_tune(sub)
    return parser


def _rollout_params(args):
    from lipmjax.params import Params, set_by_name, validate

    params = Params()
    push = params.push.replace(
        magnitude=args.magnitude, duration=args.duration, onset=args.onset,
        direction=90.0 if args.direction == "toward_swing" else args.direction,
        toward_swing=args.direction == "toward_swing",
    )
    params = params.replace(push=push)
    for key, value in parse_assignments(args.set).items():
        params = set_by_name(params, key, value)
    validate(params)
    if args.onset >= args.horizon:
        raise UsageError(f"--onset = {args.onset:g}: must be before --horizon = {args.horizon:g}")
    n_steps = int(round(args.horizon / float(params.dt)))
    if n_steps < 1:
        raise UsageError(f"--horizon = {args.horizon:g}: shorter than one control period")
    return params, n_steps


def cmd_rollout(args) -> int:
    params, n_steps = _rollout_params(args)  # every check before JAX is imported

    import jax

    from lipmjax import push as push_lib
    from lipmjax.methods import Method
    from lipmjax.params import as_arrays
    from lipmjax.results import outcome_record, trace_frame
    from lipmjax.rollout import rollout

    methods = PAPER_METHODS if args.method == "both" else (args.method,)
    arrays = as_arrays(params)
    records, frames = [], {}
    for name in methods:
        method = Method[name]
        run = jax.jit(rollout, static_argnums=(1, 2, 3))
        _, out, trace = run(arrays, method, n_steps, args.plot is not None)
        impulse = push_lib.delivered_impulse(arrays.push, n_steps * arrays.dt)
        rec = {"method": name, **outcome_record(out, impulse), "horizon": n_steps * float(params.dt),
               "magnitude": args.magnitude, "duration": args.duration, "onset": args.onset,
               "direction": args.direction}
        records.append(rec)
        if args.plot:
            frames[name] = trace_frame(trace)
    if args.json:
        print(json.dumps(records[0] if len(records) == 1 else records))
    else:
        for rec in records:
            state = f"FELL at {rec['fall_time']:.2f} s ({rec['criterion']})" if rec["fell"] else "no fall"
            print(f"{rec['method']:>9}: {state}; {rec['steps']} steps; impulse {rec['impulse']:.3f} N s; "
                  f"cycle regained: {rec['regained']}")
    if args.plot:
        from lipmjax.plotting import plot_loci

        title = (f"push {args.magnitude:g} N x {args.duration:g} s at {args.onset:g} s, "
                 f"direction {args.direction}")
        fig = plot_loci(frames, title, sole_half_y=float(params.robot.sole_half[1]))
        fig.savefig(args.plot, dpi=130)
        if not args.json:
            print(f"wrote {args.plot}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    use_all_cpu_cores()
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "rollout":
            return cmd_rollout(args)
        if args.command == "sweep":
            from lipmjax.sweep.cli import cmd_sweep

            return cmd_sweep(args)
        if args.command == "plot":
            from lipmjax.sweep.cli import cmd_plot

            return cmd_plot(args)
        if args.command == "gap":
            from lipmjax.sweep.gap import write_gap

            try:
                write_gap(args.point_mass_dir, args.rigid_dir, args.out)
            except (FileNotFoundError, ValueError) as err:
                raise UsageError(str(err)) from None
            return 0
        if args.command == "tune":
            from lipmjax.tune.cli import cmd_tune

            return cmd_tune(args)
        if args.command == "figures":
            from lipmjax.figures import main as figures_main

            return figures_main(args.outdir, quick=args.quick)
    except (UsageError, ParameterError) as err:
        print(f"lipmjax: error: {err}", file=sys.stderr)
        return 2
    parser.error(f"unknown command {args.command}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
