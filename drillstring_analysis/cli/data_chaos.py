"""``data_chaos``: is a measured signal chaotic, regular or noise?

    data_chaos --csv run.csv --column x --column y --dt 0.005 --json
    data_chaos --csv run.csv --column accel --time-column t --plot out/accel.png
    data_chaos --npz run.npz --column x --dt 0.005
    data_chaos --mcap runs/rig.mcap --topic /imu --field linear_acceleration.x --json
    data_chaos --csv rig.csv --column bit_rpm --time-column t --kind speed

Prints lambda_max [1/s] with its range, delay, embedding dimension, the 0-1 test's K, the
surrogate rank, the verdict and the reasons (``--json``: ``max_lyapunov``,
``max_lyapunov_range``, ``delay_s``, ``embedding_dimension``, ``zero_one_K``,
``surrogate_rank``, ``verdict``, ``reasons`` and the intermediate figures).  ``--kind speed``
adds the stick-slip severity, stick fraction and period of the series' last 30 s
(:mod:`drillstring_analysis.drillstring.stick_slip`; ``stick_slip`` in the JSON).  The decision rule
is in :mod:`drillstring_analysis.chaos.data`.
"""
from __future__ import annotations

import argparse
from typing import Sequence

from drillstring_sim.cli import common as cli
from drillstring_sim.interface import diagnostic_text

from drillstring_analysis.chaos.data.analysis import DataChaosSettings, analyse
from drillstring_analysis.drillstring.stick_slip import series_summary

from . import data_chaos_inputs as inputs


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="data_chaos", description=__doc__.split("\n\n")[0])
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--csv", metavar="FILE", help="CSV file with a header row")
    src.add_argument("--npz", metavar="FILE", help="NumPy .npz file (arrays named by --column)")
    src.add_argument("--mcap", metavar="FILE", help="MCAP file (ROS 2 CDR messages)")
    parser.add_argument("--column", action="append", default=[], metavar="NAME",
                        help="column / array to analyse (repeatable: multichannel embedding)")
    parser.add_argument("--dt", type=float, metavar="SECONDS", help="sample interval [s]")
    parser.add_argument("--time-column", metavar="NAME", help="column / array of sample times [s]")
    parser.add_argument("--topic", help="MCAP topic")
    parser.add_argument("--field", action="append", default=[], metavar="PATH",
                        help="message field, e.g. data, position[0], linear_acceleration.x, a JointState name")
    parser.add_argument("--kind", choices=("signal", "speed"), default="signal",
                        help="speed: the column is a bit or surface speed; also print the stick-slip "
                             "severity, stick fraction and period")
    parser.add_argument("--surrogates", type=int, default=DataChaosSettings.n_surrogates,
                        help="number of IAAFT surrogates (19: p = 0.05)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the surrogates and the 0-1 test")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--plot", metavar="PNG", help="divergence curves, (p, q) plane and K_c vs c")
    return parser


def load(args: argparse.Namespace):
    if args.dt is not None and args.time_column:
        raise ValueError("--dt: give either --dt or --time-column, not both")
    if args.mcap:
        return inputs.read_mcap(args.mcap, args.topic, args.field)
    if args.csv:
        if not args.column:
            raise ValueError("--column: name at least one CSV column to analyse")
        return inputs.read_csv(args.csv, args.column, args.dt, args.time_column)
    return inputs.read_npz(args.npz, args.column, args.dt, args.time_column)


def format_text(s: dict) -> str:
    low, high = s["max_lyapunov_range"]
    lines = [f"verdict: {s['verdict']}" + (f" ({s['regime']})" if s["regime"] != s["verdict"] else "")]
    cycle = s.get("limit_cycle")
    if cycle:
        lines.append(f"limit cycle: period {cycle['period_s']:.4g} s, amplitude {cycle['amplitude']:.4g} "
                     f"(peak to peak), cycle-to-cycle variation {cycle['variation_percent']:.1f} %")
    if s["max_lyapunov"] is not None:
        lines += [f"lambda_max = {diagnostic_text(s['max_lyapunov'], '+.4f')} 1/s (range {diagnostic_text(low, '+.4f')} .. {diagnostic_text(high, '+.4f')})",
                  f"delay {diagnostic_text(s['delay_s'], '.4g')} s, embedding dimension {s['embedding_dimension']}, "
                  f"0-1 test K = {diagnostic_text(s['zero_one_K'], '.3f')}, surrogate rank {s['surrogate_rank']}"]
    if "stick_slip" in s:
        lines.append(s["stick_slip"]["text"])
    return "\n".join(lines + ["  - " + r for r in s["reasons"]])


def run_command(args: argparse.Namespace) -> int:
    values, dt = load(args)
    stick_slip = series_summary(values, dt) if args.kind == "speed" else None
    result = analyse(values, dt, DataChaosSettings(n_surrogates=args.surrogates, seed=args.seed))
    if args.plot:
        from drillstring_analysis.plots.data_chaos import plot_result
        plot_result(result, args.plot)
    summary = result.summary()
    if stick_slip:
        summary["stick_slip"] = stick_slip
    if args.json:
        cli.print_json(summary)
    else:
        print(format_text(summary))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(lambda a: run_command(build_parser().parse_args(a)), argv)


if __name__ == "__main__":
    raise SystemExit(main())
