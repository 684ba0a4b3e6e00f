"""``bifurcation``: sweep rpm or any model parameter; lambda_max, regime and chaos onset.

    python -m drillstring_analysis.cli.bifurcation --rpm 40:60:0.4 --output sweep.npz --plot sweep.png
    python -m drillstring_analysis.cli.bifurcation --rpm 40:60:0.4 --set drag=false --set friction=false
    python -m drillstring_analysis.cli.bifurcation --param clearance --values 0.0127:0.0508:0.0127 --at-rpm 55
    python -m drillstring_analysis.cli.bifurcation --rpm 40:60:0.4 --scheduler tcp://10.0.0.5:8786

The sweep itself is :mod:`drillstring_analysis.studies.bifurcation`, its points on the sweep engine
(:mod:`drillstring_analysis.studies.engine`: a LocalCluster here, or ``--scheduler`` as for ``sweep``);
figures are :mod:`drillstring_analysis.plots`.
"""
from __future__ import annotations

import argparse
from typing import Sequence

from drillstring_sim.cli import common
from drillstring_sim.integration import stepper

from drillstring_analysis.drillstring.operating_point import add_settings_arguments, settings_from_args
from drillstring_analysis.studies.bifurcation import (START_CHOICES, SweepResult, SweepSpec, parse_range,
                                                      run_sweep, write_output)
from drillstring_analysis.studies.engine import Engine
from drillstring_analysis.studies.sweep import add_scheduler_argument


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bifurcation", description=__doc__.split("\n\n")[0])
    parser.add_argument("--rpm", default="40:60:0.4", help="rpm values, start:stop:step (inclusive) or a,b,c")
    parser.add_argument("--param", default="rpm", help="parameter to sweep: rpm or a configuration field")
    parser.add_argument("--values", help="values of --param (start:stop:step or list); rpm uses --rpm")
    parser.add_argument("--at-rpm", type=float, default=55.0, help="rpm held while sweeping another parameter")
    parser.add_argument("--start", choices=START_CHOICES, default="independent",
                        help="independent starts from rest (default) or continuation up/down")
    parser.add_argument("--workers", type=int, default=None, help="parallel processes (default: cores)")
    add_scheduler_argument(parser)
    parser.add_argument("--output", help="write .npz or .csv")
    parser.add_argument("--plot", help="write the diagram and lambda_max plot (.png)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_settings_arguments(parser)
    common.add_config_arguments(parser)
    return parser


def sweep_spec_from_args(args: argparse.Namespace, cfg) -> SweepSpec:
    """The validated :class:`SweepSpec` of the command line."""
    if args.scheduler and args.start != "independent":
        raise ValueError("--scheduler: a continuation (--start up/down) is one chain of points and runs "
                         "here; for continuation on a cluster use `sweep --start up` (one chain per grid line)")
    if args.param == "rpm":
        values = parse_range(args.values or args.rpm, "--rpm")
        for v in values:
            stepper.check_rpm(v)
    else:
        if not args.values:
            raise ValueError("--values: required when --param is not rpm")
        values = parse_range(args.values, "--values")
    return SweepSpec(cfg, args.param, tuple(values), rpm=stepper.check_rpm(args.at_rpm),
                     settings=settings_from_args(args), start=args.start)


def format_table(result: SweepResult) -> str:
    summary, param = result.summary(), result.spec.param
    onset = result.onset()
    lines = [f"{'value':>10} {'lambda_max [1/s]':>17}  regime"]
    lines += [f"{p[param]:>10g} {p['max_lyapunov']:>17.4f}  {p['regime']}" for p in summary["points"]]
    lines.append(f"chaos onset: {onset.value if onset.value is not None else 'none'}"
                 f"{' (Poincare spread confirms)' if onset.confirmed else ''}; wall {result.wall_time_s:.1f} s")
    return "\n".join(lines)


def run_command(args: argparse.Namespace, cfg) -> int:
    spec = sweep_spec_from_args(args, cfg)
    with common.progress_bar(len(spec.values), quiet=args.quiet or args.json) as advance:
        progress = lambda done, total, value, point: advance(   # noqa: E731
            f"{value:g}: lambda={point.max_lyapunov:+.3f} {point.regime}")
        if args.scheduler:
            with Engine(scheduler=args.scheduler) as engine:
                result = run_sweep(spec, progress=progress, engine=engine)
        else:
            result = run_sweep(spec, args.workers, progress)
    if args.output:
        write_output(result, args.output)
    if args.plot:
        from drillstring_analysis.plots import bifurcation_figure
        bifurcation_figure(result, args.plot)
    if args.json:
        common.print_json(result.summary())
    else:
        print(format_table(result))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run_executable(build_parser, run_command, argv)


if __name__ == "__main__":
    raise SystemExit(main())
