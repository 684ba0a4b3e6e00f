"""The ``replay`` executable: options, then the analysis, the report and the files asked for."""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from drillstring_analysis.ros.analysis_parameters import MEASURED_KINDS, SOURCES

from . import __doc__ as DESCRIPTION
from .measured import MeasuredInput
from .report import print_report
from .run import replay
from .settings import parse_measured, parse_settings, parse_whirl
from .tables import write_csv, write_result_tables

EXIT_OK, EXIT_NOTHING_READ, EXIT_USAGE = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='replay', description=DESCRIPTION.split('\n\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('file', help='MCAP file (ours or rosbag2-written)')
    parser.add_argument('--json', metavar='FILE', help="write history/transitions/segments/messages ('-': stdout)")
    parser.add_argument('--plot', metavar='PNG', help='write the report figure')
    parser.add_argument('--csv', metavar='DIR', help='write one table per topic (and the replay history)')
    parser.add_argument('--from', dest='t_from', type=float, default=-math.inf, metavar='S',
                        help='first simulated time analysed [s]')
    parser.add_argument('--to', dest='t_to', type=float, default=math.inf, metavar='S',
                        help='last simulated time analysed [s]')
    parser.add_argument('--settings', nargs='+', default=[], metavar='NAME=VALUE|JSON',
                        help='analysis settings (the analysis node parameter names), e.g. settling_revolutions=100 '
                             'or, for --source measured|both, window_s=60 min_window_s=30 update_period_s=5, '
                             'and the whirl monitor\'s, e.g. whirl_hold_s=5')
    parser.add_argument('--source', choices=SOURCES, default='model',
                        help="what the verdict comes from, as the analysis node's source parameter: the "
                             "model (default), a measured signal (--topic/--field), or both with their agreement")
    parser.add_argument('--topic', help=f'measured signal topic (default {MeasuredInput.topic})')
    parser.add_argument('--field', help='measured field path(s), comma separated: data, linear_acceleration.x, '
                                        f'position[0], a JointState name (default {",".join(MeasuredInput.fields)})')
    parser.add_argument('--kind', choices=MEASURED_KINDS, default=None,
                        help="as the analysis node's measured_kind: speed = the first --field is a bit or "
                             "surface speed, also replayed as stick-slip severity, flag and torsional regime, "
                             f"compared with the recorded ones (default {MeasuredInput.kind})")
    parser.add_argument('--no-forecast', action='store_true', help='skip the batch forecasts (about 2 s each)')
    parser.add_argument('--publish', action='store_true', help='publish the file onto DDS instead of analysing it')
    parser.add_argument('--rate', type=float, default=1.0, help='--publish speed factor (default 1.0)')
    parser.add_argument('--delay', type=float, default=1.0, metavar='S',
                        help='--publish: wait for subscribers before the first message [s] (default 1.0)')
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    path = Path(args.file)
    try:
        settings, measured, whirl = _checked_inputs(args, path)
    except (ValueError, OSError) as err:
        print(f'error: {err}', file=sys.stderr)
        return EXIT_USAGE
    if args.publish:
        from drillstring_analysis.ros import player   # rclpy is loaded only to publish
        return EXIT_OK if player.publish(path, args.rate, args.t_from, args.t_to, args.delay) else EXIT_NOTHING_READ
    result = replay(path, settings, args.t_from, args.t_to, forecaster='none' if args.no_forecast else 'sync',
                    source=args.source, measured=measured, whirl=whirl)
    print_report(result, path, out=sys.stderr if args.json == '-' else sys.stdout)
    _write_outputs(result, path, args)
    if not result.messages:
        print(f'error: nothing could be read from {path}', file=sys.stderr)
        return EXIT_NOTHING_READ
    return EXIT_OK


def _checked_inputs(args, path: Path):
    """(LiveSettings, MeasuredInput, WhirlMonitorSettings) from the options; ValueError naming the option."""
    if not path.is_file():
        raise ValueError(f'{path}: no such file')
    if not args.rate > 0:
        raise ValueError(f'--rate: must be > 0, got {args.rate}')
    if args.kind == 'speed' and args.source == 'model':
        raise ValueError('--kind speed: a measured speed; give --source measured or both')
    return (parse_settings(args.settings), parse_measured(args.settings, args.topic, args.field, args.kind),
            parse_whirl(args.settings))


def _write_outputs(result, path: Path, args) -> None:
    """--json, --plot, --csv."""
    if args.json:
        text = json.dumps(result.summary(), indent=1)
        if args.json == '-':
            print(text)
        else:
            Path(args.json).write_text(text)
    if args.plot:
        from drillstring_analysis.plots.replay import replay_figure   # matplotlib only for --plot
        replay_figure(result, args.plot)
    if args.csv:
        write_csv(path, args.csv, args.t_from, args.t_to)
        write_result_tables(result, args.csv)
