"""``modes``: natural frequencies, mode kinds and damping ratios of the drill-collar model.

    python -m drillstring_sim.cli.modes                      # table of the retained modes
    python -m drillstring_sim.cli.modes --convergence 4,6,8,10,12,14   # thesis Table 4.1 study
    python -m drillstring_sim.cli.modes --json               # for scripts

``--json`` prints an object with ``frequencies_hz`` (the lowest distinct natural frequencies,
a lateral pair listed once, as in Table 4.1), ``modes`` (every retained mode with
``frequency_hz``, ``damping_ratio``, ``kind``, ``plane``) and, with ``--convergence``,
``convergence`` (elements -> ``frequencies_hz``).
"""
from __future__ import annotations

import argparse
from typing import Sequence

from drillstring_sim.model.modal import ModalModel

from . import common

#: How many distinct frequencies the table and the JSON list (thesis Table 4.1 lists ten).
DISTINCT_FREQUENCIES_LISTED = 10


def parse_element_counts(text: str) -> list[int]:
    try:
        counts = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise ValueError(f"--convergence: expected comma-separated integers, got {text!r}") from None
    if not counts or min(counts) < 1:
        raise ValueError(f"--convergence: element counts must be positive integers, got {text!r}")
    return counts


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="modes", description=__doc__.split("\n\n")[0])
    parser.add_argument("--convergence", metavar="N,N,...",
                        help="element counts for a frequency-convergence study (e.g. 4,6,8,10,12,14)")
    parser.add_argument("--count", type=int, default=DISTINCT_FREQUENCIES_LISTED,
                        help="number of distinct frequencies to list")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    common.add_config_arguments(parser)
    return parser


def modal_report(model: ModalModel, count: int) -> dict:
    return {"frequencies_hz": model.analysis.distinct_frequencies_hz(count),
            "modes": model.summary(),
            "config": model.cfg.to_dict()}


def convergence_study(cfg, element_counts: list[int], count: int) -> dict[str, list[float]]:
    return {str(n): ModalModel(cfg.replace(elements=n)).analysis.distinct_frequencies_hz(count)
            for n in element_counts}


def format_table(report: dict) -> str:
    lines = ["Retained lateral modes", f"{'#':>3} {'kind':<12}{'plane':<6}{'f [Hz]':>12}{'zeta':>10}"]
    for m in report["modes"]:
        zeta = "-" if m["damping_ratio"] is None else f"{m['damping_ratio']:.4f}"
        lines.append(f"{m['index'] + 1:>3} {m['kind']:<12}{m['plane']:<6}{m['frequency_hz']:>12.4f}{zeta:>10}")
    lines.append("")
    lines.append("Lowest distinct natural frequencies [Hz] (all kinds, a lateral pair once): "
                 + ", ".join(f"{f:.4f}" for f in report["frequencies_hz"]))
    if "convergence" in report:
        lines.append("")
        lines.append("Convergence with the number of elements [Hz]")
        counts = list(report["convergence"])
        lines.append(f"{'mode':>5}" + "".join(f"{c:>10}" for c in counts))
        rows = zip(*report["convergence"].values())
        for i, row in enumerate(rows):
            lines.append(f"{i + 1:>5}" + "".join(f"{f:>10.4f}" for f in row))
    return "\n".join(lines)


def run_command(args: argparse.Namespace, cfg) -> int:
    if args.count < 1:
        raise ValueError(f"--count: must be >= 1, got {args.count}")
    report = modal_report(ModalModel(cfg), args.count)
    if args.convergence:
        report["convergence"] = convergence_study(cfg, parse_element_counts(args.convergence), args.count)
    if args.json:
        common.print_json(report)
    else:
        print(format_table(report))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run_executable(build_parser, run_command, argv)


if __name__ == "__main__":
    raise SystemExit(main())
