"""Parameter studies: a grid over rpm and any configuration fields, on the Dask engine.

    sweep --rpm 40:60:0.4 --grid friction_coefficient=0.1,0.2,0.3 --grid collar_length=15:25:1
    sweep --rpm 40:60:0.4 --grid clearance=0.0127,0.0254,0.0508 --start up --output runs/clearance
    sweep --rpm 40:60:0.4 --scheduler tcp://HOST:8786          # on an existing Dask cluster

A *line* of the grid is one combination of the ``--grid`` values (all rpm at fixed parameters);
a *point* is one (line, rpm).  Every point is analysed as by :mod:`operating_point` (settle,
Poincare section, lambda_max, spectrum).  ``--start independent`` (default) starts every point
from rest; ``up``/``down`` is continuation along rpm within each line (each point starts from
the previous point's final state), the lines running in parallel.

Outputs in ``--output`` (default ``runs/sweep``): ``points.parquet`` and ``points.csv`` (one
row per point), ``poincare.npz`` (the section samples, keyed by the row's ``point_key``),
``summary.json`` (what ``--json`` prints) and the plots.  Each finished point is cached under
``--cache`` (default ``runs/cache``) keyed by the full configuration, rpm, analysis settings,
start state and code version: rerunning a command resumes where it stopped (Ctrl-C keeps every
finished point) and a changed setting never reuses a stale result.
"""
from __future__ import annotations

import argparse
import functools
import hashlib
import itertools
import json
import math
import os
import re
import signal
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from drillstring_sim.cli import common
from drillstring_sim.integration import stepper
from drillstring_sim.model.config import ModelConfig, coerce_field, field_names, field_type

from drillstring_analysis.chaos.values import finite_or_none, json_safe
from drillstring_analysis.drillstring.operating_point import (AnalysisSettings, PointResult,
                                                              add_settings_arguments, settings_from_args)

from .bifurcation import START_CHOICES, SweepResult, SweepSpec, parse_range
from .engine import Engine, PointTask, analyse_task, config_hash, continuation_start

PACKAGE = "drillstring_vibration"
#: Source files whose content determines a point's result (their hash is in every cache key).
RESULT_SOURCES = ("drillstring_sim", "drillstring_analysis/drillstring/operating_point.py",
                  "drillstring_analysis/drillstring/tangent_flow.py", "drillstring_analysis/chaos/lyapunov/__init__.py",
                  "drillstring_analysis/chaos/poincare.py", "drillstring_analysis/chaos/spectrum.py",
                  "drillstring_analysis/studies/engine.py")
#: Spectrum record appended to every point (for the dominant frequency): revolutions, Hz.
SPECTRUM_REVOLUTIONS, SPECTRUM_RATE_HZ = 50.0, 20.0


# --- versions -------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def package_version() -> str:
    try:
        return metadata.version(PACKAGE)
    except metadata.PackageNotFoundError:   # running from a source tree: setup.py says it
        setup = Path(__file__).resolve().parents[2] / "setup.py"
        found = re.search(r"version='([^']+)'", setup.read_text()) if setup.exists() else None
        return found.group(1) if found else "unknown"


@functools.lru_cache(maxsize=None)
def code_version() -> str:
    """Package version + a hash of the sources that determine a result: editing the model
    invalidates cached points even when nobody bumped the version."""
    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    for rel in RESULT_SOURCES:
        path = root / rel
        for f in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            h.update(f.relative_to(root).as_posix().encode() + f.read_bytes())
    return f"{package_version()}+{h.hexdigest()[:10]}"


# --- the grid -------------------------------------------------------------------------------------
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


@dataclass(frozen=True)
class Grid:
    """rpm values [rev/min] x the product of ``params`` ((field, values) pairs) on ``cfg``."""

    cfg: ModelConfig
    rpms: tuple[float, ...]
    params: tuple[tuple[str, tuple], ...] = ()
    settings: AnalysisSettings = AnalysisSettings()
    start: str = "independent"

    def __post_init__(self) -> None:
        if not self.rpms:
            raise ValueError("--rpm: no values")
        for r in self.rpms:
            stepper.check_rpm(r)
        if self.start not in START_CHOICES:
            raise ValueError(f"--start: must be one of {', '.join(START_CHOICES)}")
        names = [n for n, _ in self.params]
        if len(set(names)) != len(names):
            raise ValueError("--grid: a field is given twice")
        for line in self.lines():
            self.line_config(line)   # validates every combination before any work

    @property
    def names(self) -> list[str]:
        return [n for n, _ in self.params]

    def lines(self) -> list[dict]:
        return [dict(zip(self.names, combo)) for combo in itertools.product(*(v for _, v in self.params))]

    def line_config(self, line: dict) -> ModelConfig:
        return self.cfg.replace(**line) if line else self.cfg

    def rpm_order(self) -> list[int]:
        """Indices of rpms in the order a continuation visits them."""
        return sorted(range(len(self.rpms)), key=lambda i: self.rpms[i], reverse=self.start == "down")

    @property
    def size(self) -> int:
        return len(self.lines()) * len(self.rpms)


# --- the per-point cache ---------------------------------------------------------------------------
_ARRAYS = ("exponents", "history_t", "history", "orthonormality_error", "poincare", "final_state")


class PointCache:
    """One small NPZ per finished point, named by its key; written atomically."""

    def __init__(self, directory: str | os.PathLike):
        self.dir = Path(directory)

    def path(self, key: str) -> Path:
        return self.dir / key[:2] / f"{key}.npz"

    def load(self, key: str) -> PointResult | None:
        path = self.path(key)
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {name: np.array(data[name]) for name in _ARRAYS}
        except (OSError, ValueError, KeyError):
            return None   # a damaged entry is recomputed
        meta["convergence"] = math.nan if meta["convergence"] is None else meta["convergence"]
        meta["poincare_spread"] = math.nan if meta["poincare_spread"] is None else meta["poincare_spread"]
        return PointResult(**meta, **arrays)

    def store(self, key: str, result: PointResult) -> None:
        meta = {"rpm": result.rpm, "converged": bool(result.converged),
                "convergence": finite_or_none(result.convergence), "regime": result.regime,
                "period": result.period, "poincare_spread": finite_or_none(result.poincare_spread),
                "contact_fraction": float(result.contact_fraction), "wall_time_s": result.wall_time_s,
                "spectrum": result.spectrum}
        path = self.path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}.npz")
        np.savez(tmp, meta=json.dumps(meta), **{name: getattr(result, name) for name in _ARRAYS})
        os.replace(tmp, path)


# --- running a grid ----------------------------------------------------------------------------------
@dataclass
class GridResult:
    grid: Grid
    results: dict = field(default_factory=dict)   # (line, rpm index) -> PointResult
    keys: dict = field(default_factory=dict)      # (line, rpm index) -> point key
    cached: set = field(default_factory=set)
    errors: dict = field(default_factory=dict)    # (line, rpm index) -> message
    wall_time_s: float = 0.0
    interrupted: bool = False

    @property
    def complete(self) -> bool:
        return len(self.results) == self.grid.size

    def line_result(self, j: int) -> SweepResult:
        """Line ``j``'s finished points as a bifurcation SweepResult (rpm order)."""
        line = self.grid.lines()[j]
        done = [i for i in range(len(self.grid.rpms)) if (j, i) in self.results]
        spec = SweepSpec(self.grid.line_config(line), "rpm", tuple(self.grid.rpms[i] for i in done) or (1.0,),
                         settings=self.grid.settings, start=self.grid.start)
        return SweepResult(spec, [self.results[(j, i)] for i in done], 0.0)

    def rows(self) -> list[dict]:
        lines = self.grid.lines()
        out = []
        for (j, i) in sorted(self.results):
            p = self.results[(j, i)]
            cfg = self.grid.line_config(lines[j])
            peaks = (p.spectrum or {}).get("peaks") or []
            out.append({"line": j, **lines[j], "rpm": self.grid.rpms[i], "max_lyapunov": p.max_lyapunov,
                        "regime": p.regime, "period": p.period, "poincare_spread": p.poincare_spread,
                        "dominant_frequency_hz": peaks[0]["freq_hz"] if peaks else math.nan,
                        "contact_fraction": p.contact_fraction, "converged": bool(p.converged),
                        "wall_time_s": p.wall_time_s, "cached": (j, i) in self.cached,
                        "package_version": code_version(), "config_hash": config_hash(cfg),
                        "point_key": self.keys[(j, i)]})
        return out

    def lines_summary(self) -> list[dict]:
        out = []
        for j, line in enumerate(self.grid.lines()):
            onset, confirmed = self.line_result(j).onset() if any(k[0] == j for k in self.results) else (None, False)
            out.append({"parameters": line, "onset_rpm": onset, "onset_confirmed": confirmed,
                        "points": sum(k[0] == j for k in self.results)})
        return out

    def summary(self) -> dict:
        return {"points": [json_safe(r) for r in self.rows()], "lines": self.lines_summary(),
                "wall_time_s": self.wall_time_s, "total_points": self.grid.size,
                "finished_points": len(self.results), "cached_points": len(self.cached),
                "failed_points": [{"line": j, "rpm": self.grid.rpms[i], "error": e}
                                  for (j, i), e in sorted(self.errors.items())],
                "interrupted": self.interrupted, "start": self.grid.start,
                "settings": self.grid.settings.__dict__, "config": self.grid.cfg.to_dict()}


def run_grid(grid: Grid, engine: Engine, cache: PointCache | None = None,
             on_point: Callable[[GridResult, tuple, PointResult], None] | None = None) -> GridResult:
    """Every point of ``grid`` (cached ones are read, not recomputed).  ``on_point(result, id,
    point)`` is called as each point arrives.  Ctrl-C returns what finished (``interrupted``)."""
    return run_grids([grid], engine, cache, on_point)[0]


def run_grids(grids: Sequence[Grid], engine: Engine, cache: PointCache | None = None,
              on_point: Callable[[GridResult, tuple, PointResult], None] | None = None) -> list[GridResult]:
    """Several grids as one stream of points on one engine (see :func:`run_grid`)."""
    wall0 = time.perf_counter()
    outs = [GridResult(grid) for grid in grids]
    version = code_version()
    configs = [[grid.line_config(line) for line in grid.lines()] for grid in grids]
    keys: dict = {}        # (grid, line, rpm index) -> point key
    submitted: dict = {}   # (grid, line, rpm index) -> PointTask

    def task_for(g, j, i, start_z=None) -> tuple[PointTask, PointResult | None]:
        task = PointTask(configs[g][j], grids[g].rpms[i], grids[g].settings, start_z)
        keys[(g, j, i)] = outs[g].keys[(j, i)] = task.key(version)
        return task, (cache.load(keys[(g, j, i)]) if cache is not None else None)

    def accept(pid, point, from_cache):
        g, ij = pid[0], pid[1:]
        outs[g].results[ij] = point
        if from_cache:
            outs[g].cached.add(ij)
        elif cache is not None:
            cache.store(keys[pid], point)
        if on_point is not None:
            on_point(outs[g], ij, point)

    def first_uncached(g, j, pos, start_z):
        """Walk a continuation line from order position ``pos`` through cached points; the
        first task to compute, or []."""
        order = grids[g].rpm_order()
        while pos < len(order):
            pid = (g, j, order[pos])
            task, hit = task_for(*pid, start_z)
            if hit is None:
                submitted[pid] = task
                return [(pid, task)]
            accept(pid, hit, True)
            start_z, pos = continuation_start(task, hit), pos + 1
        return []

    def follow(pid, point):
        g, j, i = pid
        if grids[g].start == "independent":
            return []
        return first_uncached(g, j, grids[g].rpm_order().index(i) + 1, continuation_start(submitted[pid], point))

    tasks: dict = {}
    for g, grid in enumerate(grids):
        for j in range(len(configs[g])):
            if grid.start != "independent":
                tasks.update(first_uncached(g, j, 0, None))
                continue
            for i in range(len(grid.rpms)):
                task, hit = task_for(g, j, i)
                if hit is not None:
                    accept((g, j, i), hit, True)
                else:
                    tasks[(g, j, i)] = submitted[(g, j, i)] = task

    stream = engine.stream(analyse_task, tasks, follow=follow, keys=keys)
    interrupted = False
    try:
        for pid, point in stream:
            if isinstance(point, Exception):
                outs[pid[0]].errors[pid[1:]] = f"{type(point).__name__}: {point}"
                continue
            accept(pid, point, False)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        stream.close()
    for out in outs:
        out.interrupted, out.wall_time_s = interrupted, time.perf_counter() - wall0
    return outs


# --- output -----------------------------------------------------------------------------------------
def write_outputs(result: GridResult, directory: str | os.PathLike, plots: bool = True) -> list[Path]:
    """Tables, Poincare store, summary and (optionally) plots; returns the paths written."""
    import pyarrow as pa
    import pyarrow.csv
    import pyarrow.parquet

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    rows = result.rows()
    columns = ["line", *result.grid.names, "rpm", "max_lyapunov", "regime", "period", "poincare_spread",
               "dominant_frequency_hz", "contact_fraction", "converged", "wall_time_s", "cached",
               "package_version", "config_hash", "point_key"]
    table = pa.table({c: [r[c] for r in rows] for c in columns}) if rows else pa.table({c: [] for c in columns})
    paths = [out / "points.parquet", out / "points.csv", out / "poincare.npz", out / "summary.json"]
    pyarrow.parquet.write_table(table, paths[0])
    pyarrow.csv.write_csv(table, paths[1])
    np.savez_compressed(paths[2], **{result.keys[pid]: p.poincare for pid, p in result.results.items()})
    paths[3].write_text(json.dumps(result.summary(), indent=2, allow_nan=False, default=_to_list) + "\n")
    if plots and rows:
        from drillstring_analysis.plots import grid_figures
        paths += grid_figures(result, out)
    return paths


def _to_list(value):
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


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
        result = run_grid(grid, engine, cache, on_point=lambda res, pid, p: advance(
            f"rpm {p.rpm:g}: {p.regime} lambda {p.max_lyapunov:+.3f}"))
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


def print_text(result: GridResult, paths: list[Path]) -> None:
    for line in result.lines_summary():
        params = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                           for k, v in line["parameters"].items()) or "(base configuration)"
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
