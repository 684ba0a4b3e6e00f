"""``lyapunov``: Lyapunov exponents and regime of the drill collar at one operating point.

    python -m drillstring_analysis.cli.lyapunov --rpm 55
    python -m drillstring_analysis.cli.lyapunov --rpm 45 --json --history
    python -m drillstring_analysis.cli.lyapunov --rpm 55 --set friction_coefficient=0.1 --exponents 4

Settles for N_s revolutions from rest, then integrates the variational equations over N_t
intervals of Delta t revolutions (thesis defaults 2000, 500, 0.1).  ``--json`` prints at least
``max_lyapunov`` [1/s], ``max_lyapunov_ci`` ([low, high], 1/s, at ``ci_level``), ``stderr``
[1/s], ``intervals``, ``stopped_by``, ``lyapunov_verdict`` (chaotic / periodic only when the
interval excludes 0), ``verdict_reason``, ``exponents``, ``regime``, ``converged`` and
``wall_time_s``; with ``--history`` also the running estimate per interval.  ``--target-ci
0.05`` (or ``--rel-ci 0.1``) continues past ``--intervals`` until the interval is that narrow
or ``--max-intervals`` / ``--max-wall-time`` is reached.  A spectrum of the midspan displacement
is included (``--spectrum-revolutions 0`` skips it).
"""
from __future__ import annotations

import argparse
from typing import Sequence

from drillstring_sim.cli import common

from drillstring_analysis.drillstring.operating_point import (add_settings_arguments, analyse_point,
                                                              settings_from_args)

#: Default length of the record for the midspan spectrum [revolutions].
DEFAULT_SPECTRUM_REVOLUTIONS = 200.0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lyapunov", description=__doc__.split("\n\n")[0])
    parser.add_argument("--rpm", type=float, default=55.0, help="spindle speed [rev/min]")
    parser.add_argument("--history", action="store_true", help="include the running estimate per interval")
    parser.add_argument("--spectrum-revolutions", type=float, default=DEFAULT_SPECTRUM_REVOLUTIONS,
                        help="length of the midspan record for the spectrum (0: none)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    add_settings_arguments(parser)
    common.add_config_arguments(parser)
    return parser


def format_text(summary: dict) -> str:
    low, high = summary["max_lyapunov_ci"]
    interval = (f"[{low:+.4f}, {high:+.4f}]" if low is not None else "undefined")
    lines = [f"rpm {summary['rpm']:g}: lambda_max = {summary['max_lyapunov']:+.4f} 1/s -> {summary['regime']}",
             f"{100 * summary['ci_level']:g} % interval {interval} 1/s over {summary['intervals']} intervals "
             f"(stopped by {summary['stopped_by']}): {summary['lyapunov_verdict']} -- {summary['verdict_reason']}",
             "exponents [1/s]: " + ", ".join(f"{e:+.4f}" for e in summary["exponents"]),
             f"converged: {summary['converged']} (relative spread {summary['convergence']})",
             f"Poincare spread {summary['poincare_spread']:.3g}, contact fraction {summary['contact_fraction']:.3f}"]
    if "spectrum" in summary:
        peaks = ", ".join(f"{p['freq_hz']:.3f} Hz" for p in summary["spectrum"]["peaks"][:3])
        lines.append(f"spectrum peaks: {peaks}; breadth {summary['spectrum']['breadth']:.3f}")
    lines.append(f"wall time {summary['wall_time_s']:.2f} s")
    return "\n".join(lines)


def run_command(args: argparse.Namespace, cfg) -> int:
    settings = settings_from_args(args, spectrum_revolutions=args.spectrum_revolutions)
    summary = analyse_point(cfg, args.rpm, settings).summary(history=args.history)
    if args.json:
        common.print_json(summary)
    else:
        print(format_text(summary))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run_executable(build_parser, run_command, argv)


if __name__ == "__main__":
    raise SystemExit(main())
