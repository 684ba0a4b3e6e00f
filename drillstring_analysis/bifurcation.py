"""Bifurcation sweeps over rpm or any model parameter, and the ``bifurcation`` executable.

    python -m drillstring_analysis.bifurcation --rpm 40:60:0.4 --output sweep.npz --plot sweep.png
    python -m drillstring_analysis.bifurcation --rpm 40:60:0.4 --set drag=false --set friction=false
    python -m drillstring_analysis.bifurcation --param clearance --values 0.0127:0.0508:0.0127 --at-rpm 55

At every value the model settles, the once-per-revolution midspan transverse velocity is
collected (what the thesis's bifurcation diagrams plot), lambda_max is estimated and the
regime classified (:mod:`drillstring_analysis.operating_point`).

Starts: ``independent`` (default, every point from rest, which is what reproduces the thesis's
onsets) runs the points as independent jobs in parallel processes; ``up``/``down`` is
continuation: each point starts from the previous point's final state, sweeping in that
direction -- several attractors can coexist, and the two directions can differ (hysteresis).

The chaos onset is the first zero crossing of lambda_max in increasing parameter order (the
first value with lambda_max > 0 preceded by one with lambda_max <= 0), cross-checked with the
Poincare spread at that value (``onset_confirmed``).
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from drillstring_sim import cli, integrator
from drillstring_sim.config import ModelConfig, coerce_field, field_names
from drillstring_sim.dynamics import ModalSystem

from .operating_point import AnalysisSettings, PointResult, analyse_point

#: A Poincare cloud counts as spread (confirming chaos) above this relative scatter.
SPREAD_CONFIRM = 1e-3
START_CHOICES = ("independent", "up", "down")


def parse_range(text: str, name: str = "--rpm") -> list[float]:
    """'start:stop:step' (inclusive) or a comma list -> values."""
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if not step > 0 or stop < start:
                raise ValueError("need step > 0 and stop >= start")
            count = int(np.floor((stop - start) / step + 1e-9)) + 1
            return [round(start + i * step, 12) for i in range(count)]
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError as err:
        raise ValueError(f"{name}: expected start:stop:step or a comma list, got {text!r} ({err})") from None


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep: ``param`` is "rpm" or a ModelConfig field; the rest is held at ``rpm``."""

    cfg: ModelConfig
    param: str
    values: tuple[float, ...]
    rpm: float = 55.0
    settings: AnalysisSettings = AnalysisSettings()
    start: str = "independent"

    def __post_init__(self) -> None:
        if self.param != "rpm" and self.param not in field_names():
            raise ValueError(f"--param: unknown parameter {self.param!r}")
        if self.start not in START_CHOICES:
            raise ValueError(f"--start: must be one of {', '.join(START_CHOICES)}")
        if not self.values:
            raise ValueError("values: the sweep is empty")

    def point(self, value: float) -> tuple[ModelConfig, float]:
        """(configuration, rpm) at one sweep value."""
        if self.param == "rpm":
            return self.cfg, float(value)
        return self.cfg.replace(**{self.param: coerce_field(self.param, value)}), self.rpm


@dataclass
class SweepResult:
    spec: SweepSpec
    points: list[PointResult]
    wall_time_s: float

    @property
    def values(self) -> np.ndarray:
        return np.array(self.spec.values, dtype=float)

    @property
    def max_lyapunov(self) -> np.ndarray:
        return np.array([p.max_lyapunov for p in self.points])

    def onset(self) -> tuple[float | None, bool]:
        """(first value where lambda_max crosses zero upward, whether the Poincare spread agrees)."""
        order = np.argsort(self.values)
        lam = self.max_lyapunov[order]
        for i in range(1, len(order)):
            if lam[i - 1] <= 0.0 < lam[i]:
                p = self.points[order[i]]
                return float(self.values[order[i]]), bool(p.poincare_spread > SPREAD_CONFIRM)
        return None, False

    def summary(self) -> dict:
        onset, confirmed = self.onset()
        key = "onset_rpm" if self.spec.param == "rpm" else "onset_value"
        out = {"param": self.spec.param, key: onset, "onset_confirmed": confirmed,
               "start": self.spec.start, "wall_time_s": self.wall_time_s,
               "points": [{self.spec.param: v, **_point_brief(p)} for v, p in zip(self.spec.values, self.points)]}
        if key != "onset_rpm":
            out["onset_rpm"] = None
            out["rpm"] = self.spec.rpm
        return out


def _point_brief(p: PointResult) -> dict:
    s = p.summary()
    return {k: s[k] for k in ("rpm", "max_lyapunov", "regime", "period", "poincare_spread",
                              "contact_fraction", "converged")}


def _run_independent(job: tuple[SweepSpec, float]) -> PointResult:
    spec, value = job
    cfg, rpm = spec.point(value)
    return analyse_point(cfg, rpm, spec.settings)


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def run_sweep(spec: SweepSpec, workers: int | None = None, progress=None) -> SweepResult:
    """Run every point; ``progress(done, total, value, point)`` is called as points finish."""
    wall0 = time.perf_counter()
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {workers}")
    if spec.start == "independent":
        points = _independent(spec, workers, progress)
    else:
        points = _continuation(spec, progress)
    return SweepResult(spec, points, time.perf_counter() - wall0)


def _independent(spec: SweepSpec, workers: int, progress) -> list[PointResult]:
    jobs = [(spec, v) for v in spec.values]
    results: list[PointResult | None] = [None] * len(jobs)
    if workers == 1 or len(jobs) == 1:
        for i, job in enumerate(jobs):
            results[i] = _run_independent(job)
            _report(progress, i, results, spec)
        return results  # type: ignore[return-value]
    # fork: the workers inherit the compiled kernels; spawn would re-load them in each.
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context(method)) as pool:
        futures = {pool.submit(_run_independent, job): i for i, job in enumerate(jobs)}
        for fut in as_completed(futures):
            i = futures[fut]
            results[i] = fut.result()
            _report(progress, i, results, spec)
    return results  # type: ignore[return-value]


def _continuation(spec: SweepSpec, progress) -> list[PointResult]:
    order = sorted(range(len(spec.values)), key=lambda i: spec.values[i], reverse=spec.start == "down")
    results: list[PointResult | None] = [None] * len(spec.values)
    state: integrator.IntegratorState | None = None
    for i in order:
        cfg, rpm = spec.point(spec.values[i])
        system = ModalSystem.from_config(cfg)
        start = None if state is None else integrator.new_state(system, state.z, state.t)
        results[i] = analyse_point(cfg, rpm, spec.settings, state=start, system=system)
        state = integrator.new_state(system, results[i].final_state[:system.state_size], 0.0)
        _report(progress, i, results, spec)
    return results  # type: ignore[return-value]


def _report(progress, i, results, spec) -> None:
    if progress is not None:
        progress(sum(r is not None for r in results), len(results), spec.values[i], results[i])


# --- output ------------------------------------------------------------------------------------
def diagram_points(result: SweepResult, column: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """(parameter values, section values) for a scatter plot; column 2 = midspan vx [m/s]."""
    xs, ys = [], []
    for v, p in zip(result.spec.values, result.points):
        ys.append(p.poincare[:, column])
        xs.append(np.full(len(p.poincare), v))
    return (np.concatenate(xs), np.concatenate(ys)) if xs else (np.zeros(0), np.zeros(0))


def write_output(result: SweepResult, path: str) -> None:
    xs, vx = diagram_points(result)
    if path.endswith(".npz"):
        np.savez_compressed(path, values=result.values, max_lyapunov=result.max_lyapunov,
                            regimes=np.array([p.regime for p in result.points]),
                            diagram_values=xs, diagram_vx=vx,
                            config=result.spec.cfg.to_json(), summary=json.dumps(result.summary()))
    elif path.endswith(".csv"):
        with open(path, "w", encoding="utf-8") as f:
            f.write(f"{result.spec.param},max_lyapunov_per_s,regime,section_vx_m_s\n")
            for v, p in zip(result.spec.values, result.points):
                for s in p.poincare[:, 2]:
                    f.write(f"{v},{p.max_lyapunov},{p.regime},{s}\n")
    else:
        raise ValueError(f"--output: expected a .npz or .csv path, got {path!r}")


def plot(result: SweepResult, path: str) -> None:
    """Bifurcation diagram (section vx vs parameter) above lambda_max vs parameter."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs, vx = diagram_points(result)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 7))
    ax1.plot(xs, vx, ",k", alpha=0.6)
    ax1.set_ylabel("midspan v_x on section [m/s]")
    ax1.set_title("Bifurcation diagram")
    ax2.plot(result.values, result.max_lyapunov, "o-", ms=3)
    ax2.axhline(0.0, color="grey", lw=0.8)
    onset, _ = result.onset()
    if onset is not None:
        for ax in (ax1, ax2):
            ax.axvline(onset, color="r", lw=0.8, ls="--")
    ax2.set_ylabel("lambda_max [1/s]")
    ax2.set_xlabel(result.spec.param)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


class ProgressBar:
    """A one-line text progress bar on stderr."""

    def __init__(self, stream=sys.stderr, width: int = 30):
        self.stream, self.width, self.start = stream, width, time.perf_counter()

    def __call__(self, done: int, total: int, value: float, point: PointResult) -> None:
        filled = int(self.width * done / total)
        elapsed = time.perf_counter() - self.start
        self.stream.write(f"\r[{'#' * filled}{'.' * (self.width - filled)}] {done}/{total} "
                          f"last {value:g}: lambda={point.max_lyapunov:+.3f} {point.regime:<15} {elapsed:6.1f} s")
        if done == total:
            self.stream.write("\n")
        self.stream.flush()


# --- command line ---------------------------------------------------------------------------------
def add_settings_arguments(parser: argparse.ArgumentParser, defaults: AnalysisSettings) -> None:
    g = parser.add_argument_group("Lyapunov / Poincare settings")
    g.add_argument("--settle-revolutions", type=float, default=defaults.settle_revolutions, help="N_s")
    g.add_argument("--intervals", type=int, default=defaults.intervals, help="N_t")
    g.add_argument("--interval-revolutions", type=float, default=defaults.interval_revolutions,
                   help="Delta t as a fraction of a revolution")
    g.add_argument("--exponents", type=int, default=defaults.exponents, help="number of exponents k")
    g.add_argument("--poincare-revolutions", type=int, default=defaults.poincare_revolutions,
                   help="section points kept (last revolutions of the settling run)")
    g.add_argument("--phase", type=float, default=defaults.poincare_phase_rad, help="section phase [rad]")


def settings_from_args(args, **extra) -> AnalysisSettings:
    return AnalysisSettings(settle_revolutions=args.settle_revolutions, intervals=args.intervals,
                            interval_revolutions=args.interval_revolutions, exponents=args.exponents,
                            poincare_revolutions=args.poincare_revolutions,
                            poincare_phase_rad=args.phase, **extra)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bifurcation", description=__doc__.split("\n\n")[0])
    parser.add_argument("--rpm", default="40:60:0.4", help="rpm values, start:stop:step (inclusive) or a,b,c")
    parser.add_argument("--param", default="rpm", help="parameter to sweep: rpm or a configuration field")
    parser.add_argument("--values", help="values of --param (start:stop:step or list); rpm uses --rpm")
    parser.add_argument("--at-rpm", type=float, default=55.0, help="rpm held while sweeping another parameter")
    parser.add_argument("--start", choices=START_CHOICES, default="independent",
                        help="independent starts from rest (default) or continuation up/down")
    parser.add_argument("--workers", type=int, default=None, help="parallel processes (default: cores)")
    parser.add_argument("--output", help="write .npz or .csv")
    parser.add_argument("--plot", help="write the diagram and lambda_max plot (.png)")
    parser.add_argument("--json", action="store_true", help="print a JSON summary")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_settings_arguments(parser, AnalysisSettings())
    cli.add_config_arguments(parser)
    return parser


def run_command(args: argparse.Namespace, cfg) -> int:
    if args.param == "rpm":
        values = parse_range(args.values or args.rpm, "--rpm")
        for v in values:
            integrator.check_rpm(v)
    else:
        if not args.values:
            raise ValueError("--values: required when --param is not rpm")
        values = parse_range(args.values, "--values")
    spec = SweepSpec(cfg, args.param, tuple(values), rpm=integrator.check_rpm(args.at_rpm),
                     settings=settings_from_args(args), start=args.start)
    result = run_sweep(spec, args.workers, None if args.quiet else ProgressBar())
    if args.output:
        write_output(result, args.output)
    if args.plot:
        plot(result, args.plot)
    summary = result.summary()
    if args.json:
        cli.print_json(summary)
    else:
        onset = summary.get("onset_rpm") if args.param == "rpm" else summary.get("onset_value")
        print(f"{'value':>10} {'lambda_max [1/s]':>17}  regime")
        for p in summary["points"]:
            print(f"{p[args.param]:>10g} {p['max_lyapunov']:>17.4f}  {p['regime']}")
        print(f"chaos onset: {onset if onset is not None else 'none'}"
              f"{' (Poincare spread confirms)' if summary['onset_confirmed'] else ''}; "
              f"wall {result.wall_time_s:.1f} s")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run_executable(build_parser, run_command, argv)


if __name__ == "__main__":
    raise SystemExit(main())
