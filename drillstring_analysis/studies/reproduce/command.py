"""Regenerate the thesis's chapter IV side by side: ``reports/reproduction.md`` and its figures.

    reproduce                      # the thesis's settings (N_s = 2000 rev, N_t = 500, 0.4 rpm steps)
    reproduce --quick              # coarse grids and short runs: every study, minutes not tens
    reproduce --scheduler tcp://HOST:8786 --output reports

Every table and figure of chapter IV that the model determines (Mongkolcheep 2009,
``shared/reference/thesis_excerpt.md``): the modal tables 4.1, 4.6, 4.7 (computed here, in
milliseconds), and everything that needs time integration -- Table 4.2, Fig. 4.9, Tables
4.3-4.5, the parameter studies of section 3.4 and the 45/55 rpm case study (Figs. 4.15-4.16) --
as sweep grids submitted together to the sweep engine (:mod:`drillstring_analysis.studies.sweep`), so
the run scales out the same way and shares its per-point cache: a rerun only computes what is
missing.  Each table has the columns thesis / this package / difference; where the excerpt does
not give the published values (Tables 4.3-4.5, the section 4.3.2 parameter studies) the thesis
column is left empty for a later comparison.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Sequence

from drillstring_sim.cli import common
from drillstring_sim.model.config import ModelConfig

from ..cache import PointCache
from ..engine import Engine
from ..sweep import add_engine_arguments, sigterm_as_interrupt
from .report import write_report
from .runner import FULL, QUICK, run_studies


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="reproduce", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 2)[2])
    parser.add_argument("--quick", action="store_true", help="coarse grids and short runs (CI)")
    parser.add_argument("--output", default="reports", help="directory of reproduction.md (default reports)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_engine_arguments(parser)
    common.add_config_arguments(parser)
    return parser


def run_command(args: argparse.Namespace, cfg: ModelConfig) -> int:
    level = QUICK if args.quick else FULL
    cache = None if args.no_cache else PointCache(args.cache)
    wall0 = time.perf_counter()
    with sigterm_as_interrupt(), Engine(args.scheduler, args.workers) as engine:
        results, _, points = run_studies(level, cfg, engine, cache, args.quiet)
        workers = engine.worker_count() if engine.client is not None or engine.serial else 0
    path = write_report(level, cfg, results, Path(args.output), time.perf_counter() - wall0, points, workers)
    print(f"wrote {path} ({points} points, {time.perf_counter() - wall0:.0f} s)")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run_executable(build_parser, run_command, argv)
