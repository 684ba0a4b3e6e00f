"""Parameter studies: a grid over rpm and any configuration fields, on the Dask engine.

    sweep --rpm 40:60:0.4 --grid friction_coefficient=0.1,0.2,0.3 --grid collar_length=15:25:1
    sweep --rpm 40:60:0.4 --grid clearance=0.0127,0.0254,0.0508 --start up --output runs/clearance
    sweep --rpm 40:60:0.4 --scheduler tcp://HOST:8786          # on an existing Dask cluster

A *line* of the grid is one combination of the ``--grid`` values (all rpm at fixed parameters);
a *point* is one (line, rpm).  Every point is analysed as by :mod:`operating_point` (settle,
Poincare section, lambda_max, spectrum).  ``--start independent`` (default) starts every point
from rest; ``up``/``down`` is continuation along rpm within each line (each point starts from
the previous point's final state), the lines running in parallel.

A model with ``torsional_modes`` > 0 (the coupled lateral-torsional model) makes every point a
coupled one: classified by :mod:`.coupled_point` (stick-slip / chaotic / forward or backward
whirl / stable rotation, the stick-slip severity) from start-up, with ``--grid wob_n=...`` and
the torsional fields like any other field (``--start independent`` only; the figures are
``coupled_map``'s).

Outputs in ``--output`` (default ``runs/sweep``): ``points.parquet`` and ``points.csv`` (one
row per point), ``poincare.npz`` (the section samples, keyed by the row's ``point_key``),
``summary.json`` (what ``--json`` prints) and the plots.  Each finished point is cached under
``--cache`` (default ``runs/cache``) keyed by the full configuration, rpm, analysis settings,
start state and code version: rerunning a command resumes where it stopped (Ctrl-C keeps every
finished point) and a changed setting never reuses a stale result.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Sequence

import numpy as np

from drillstring_sim.cli import common
from drillstring_sim.model.config import ModelConfig, coerce_field, field_names, field_type

from drillstring_analysis.drillstring.operating_point import (AnalysisSettings, add_settings_arguments,
                                                              settings_from_args)

from .bifurcation import START_CHOICES, parse_range
from .cache import PointCache
from .coupled_point import CoupledSettings, MapPoint
from .engine import Engine
from .grid import Grid, GridResult, run_grid

#: Spectrum record appended to every point (for the dominant frequency): revolutions, Hz.
SPECTRUM_REVOLUTIONS, SPECTRUM_RATE_HZ = 50.0, 20.0


# --- the command line ------------------------------------------------------------------------------
def parse_grid(text: str) -> tuple[str, tuple]:
    """'NAME=a,b,c' or 'NAME=start:stop:step' -> (field, values coerced to the field type)."""
    if "=" not in text:
        raise ValueError(f"--grid expects NAME=VALUES, got {text!r}")
    name, values = (s.strip() for s in text.split("=", 1))
    if name not in field_names():
        raise ValueError(f"--grid: unknown configuration field {name!r}")
    if name == "rpm":
        raise ValueError("--grid: use --rpm for rpm")
    raw = parse_range(values, f"--grid {name}") if field_type(name) in (float, int) else values.split(",")
    coerced = tuple(coerce_field(name, v) for v in raw)
    if not coerced:
        raise ValueError(f"--grid {name}: no values")
    return name, coerced


# --- output -----------------------------------------------------------------------------------------
def write_outputs(result: GridResult, directory: str | os.PathLike, plots: bool = True) -> list[Path]:
    """Tables, Poincare store, summary and (optionally) plots; returns the paths written."""
    import pyarrow as pa
    import pyarrow.csv
    import pyarrow.parquet

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    rows = result.rows()
    columns = result.columns()
    table = pa.table({c: [r[c] for r in rows] for c in columns}) if rows else pa.table({c: [] for c in columns})
    paths = [out / "points.parquet", out / "points.csv", out / "poincare.npz", out / "summary.json"]
    pyarrow.parquet.write_table(table, paths[0])
    pyarrow.csv.write_csv(table, paths[1])
    np.savez_compressed(paths[2], **{result.keys[pid]: p.poincare for pid, p in result.results.items()
                                     if not result.grid.coupled})
    paths[3].write_text(common.json_text(result.summary()) + "\n")
    if plots and rows and not result.grid.coupled:   # (the coupled figures: coupled_map)
        from drillstring_analysis.plots import grid_figures
        paths += grid_figures(result, out)
    return paths


# --- command line ---------------------------------------------------------------------------------------
def add_scheduler_argument(group) -> None:
    """``--scheduler``: an existing Dask cluster (also ``bifurcation``'s)."""
    group.add_argument("--scheduler", metavar="ADDRESS",
                       help="existing Dask scheduler, e.g. tcp://HOST:8786 (default: a LocalCluster here)")


def add_engine_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("engine (dask.distributed)")
    add_scheduler_argument(g)
    g.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes (default: all cores; 0 = serial, in this process)")
    g.add_argument("--cache", default=os.environ.get("DRILLSTRING_SWEEP_CACHE", "runs/cache"),
                   help="per-point result cache directory (default runs/cache)")
    g.add_argument("--no-cache", action="store_true", help="neither read nor write the cache")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sweep", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 2)[2])
    parser.add_argument("--rpm", default="40:60:0.4", help="rpm values, start:stop:step (inclusive) or a,b,c")
    parser.add_argument("--grid", metavar="NAME=VALUES", action="append", default=[],
                        help="a configuration field and its values (a,b,c or start:stop:step); repeatable")
    parser.add_argument("--start", choices=START_CHOICES, default="independent",
                        help="independent starts from rest (default) or continuation up/down in rpm")
    parser.add_argument("--output", default="runs/sweep", help="output directory (default runs/sweep)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--json", action="store_true", help="print the JSON summary (no progress bar)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_engine_arguments(parser)
    add_settings_arguments(parser, AnalysisSettings())
    g = parser.add_argument_group("spectrum (dominant frequency)")
    g.add_argument("--spectrum-revolutions", type=float, default=SPECTRUM_REVOLUTIONS,
                   help="revolutions recorded after the Lyapunov run for the spectrum (0 = none)")
    g.add_argument("--spectrum-rate", type=float, default=SPECTRUM_RATE_HZ, help="its sample rate [Hz]")
    common.add_config_arguments(parser)
    return parser


def grid_from_args(args: argparse.Namespace, cfg: ModelConfig) -> Grid:
    if cfg.coupled:      # the coupled model: its points are classified, not analysed
        settings = CoupledSettings()
    else:
        settings = settings_from_args(args, spectrum_revolutions=args.spectrum_revolutions,
                                      spectrum_rate_hz=args.spectrum_rate)
    return Grid(cfg, tuple(parse_range(args.rpm, "--rpm")), tuple(parse_grid(g) for g in args.grid),
                settings, args.start)


@contextmanager
def sigterm_as_interrupt():
    """SIGTERM ends a run like Ctrl-C: finished points are kept and the cluster shut down."""
    def interrupt(signum, frame):
        raise KeyboardInterrupt
    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:   # not the main thread: leave signals alone
        previous = None
    try:
        yield
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def run_command(args: argparse.Namespace, cfg: ModelConfig) -> int:
    grid = grid_from_args(args, cfg)
    cache = None if args.no_cache else PointCache(args.cache)
    with sigterm_as_interrupt(), common.progress_bar(grid.size, quiet=args.quiet or args.json) as advance, \
            Engine(args.scheduler, args.workers) as engine:
        result = run_grid(grid, engine, cache, on_point=lambda res, pid, p: advance(point_line(p)))
        if result.interrupted:
            engine.abandon()
    paths = write_outputs(result, args.output, plots=not args.no_plots)
    if args.json:
        common.print_json(result.summary())
    else:
        print_text(result, paths)
    if result.interrupted:
        print(f"interrupted: {len(result.results)} of {grid.size} points kept; rerun the same command "
              "to resume", file=sys.stderr)
        return common.EXIT_INTERRUPTED
    return common.EXIT_FAILED if result.errors else 0


def point_line(p) -> str:
    """A finished point for the progress bar."""
    if isinstance(p, MapPoint):
        return f"{p.wob_kn:g} kN, rpm {p.rpm:g}: {p.regime} ({p.rule})"
    return f"rpm {p.rpm:g}: {p.regime} lambda {p.max_lyapunov:+.3f}"


def print_text(result: GridResult, paths: list[Path]) -> None:
    for line in result.lines_summary():
        params = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                           for k, v in line["parameters"].items()) or "(base configuration)"
        if "regimes" in line:
            print(f"{params}: {', '.join(line['regimes'])}")
            continue
        onset = "none" if line["onset_rpm"] is None else f"{line['onset_rpm']:g} rpm"
        print(f"{params}: chaos onset {onset}{' (Poincare spread confirms)' if line['onset_confirmed'] else ''}")
    for (j, i), err in sorted(result.errors.items()):
        print(f"failed: line {j} rpm {result.grid.rpms[i]:g}: {err}", file=sys.stderr)
    print(f"{len(result.results)}/{result.grid.size} points ({len(result.cached)} from cache) in "
          f"{result.wall_time_s:.1f} s; wrote {', '.join(str(p) for p in paths)}")


def main(argv: Sequence[str] | None = None) -> int:
    return common.run_executable(build_parser, run_command, argv)


if __name__ == "__main__":
    raise SystemExit(main())
