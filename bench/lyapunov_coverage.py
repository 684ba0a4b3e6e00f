"""Coverage of the confidence interval on lambda_max (issue 11, section 1).

    PYTHONPATH=. python bench/lyapunov_coverage.py                       # both systems, ~3-5 min on 2 cores
    PYTHONPATH=. python bench/lyapunov_coverage.py --system lorenz --lorenz-runs 400
    PYTHONPATH=. python bench/lyapunov_coverage.py --system drillstring --drill-runs 40 --workers 2

For each system: one long run of ``--long-factor`` (20) times the short run's intervals gives
the long-run lambda_max (the reference); then many independent short runs -- each from a
different starting point on the attractor (points of one settled trajectory, a fixed time
apart, far beyond the correlation time 1/lambda) and a random initial tangent vector -- each
state a ``--level`` (95 %) interval from the library
(:func:`drillstring_analysis.chaos.lyapunov.lyapunov_spectrum`).  The table gives, per
row, the fraction of intervals that contain the reference with its binomial 95 % range, and
the calibration of the standard error: the spread of the short-run estimates across runs
against the mean stated standard error (equal when the error bars are honest).

The reference has its own error (about 1/sqrt(20) = 0.22 of a short run's, shared by every
row of its system): an exact 95 % interval then covers it in about 94 % of runs.  The last
column ("vs mean") is the coverage of the mean of all the row's runs instead, a long-run value
with a smaller error when there are more than 20 runs.

Columns: ref = reference lambda_max [1/s]; mean, sd = mean and spread of the short-run
estimates [1/s]; se = mean stated standard error [1/s]; sd/se (1 when calibrated); half =
mean half-width of the interval [1/s]; N = mean intervals per run.

Systems: Lorenz (compiled RK4, Delta t = 0.5 s; N = 100 and 500 intervals, and runs that stop
on ``target_ci``), and the drill string at 55 rpm (thesis settings: 2000 settling revolutions,
intervals of 0.1 revolution, N = 500), as the thesis runs it and with ``--align-intervals``
(50) intervals of tangent alignment before the sums start, which removes the start-up bias
of a random initial tangent vector in the 20-dimensional tangent space.
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from drillstring_analysis.chaos.lyapunov import StoppingRule, TangentFlow, lyapunov_spectrum  # noqa: E402
from drillstring_analysis.chaos.reference_systems import LorenzFlow  # noqa: E402

#: Lorenz: renormalisation interval [s], settling time [s], spacing of start points [s].
LORENZ_INTERVAL_S, LORENZ_SETTLE_S, LORENZ_SPACING_S = 0.5, 50.0, 20.0
#: Drill string: spindle speed [rpm], settling [rev], interval [rev], spacing of start points [rev].
DRILL_RPM, DRILL_SETTLE_REV, DRILL_INTERVAL_REV, DRILL_SPACING_REV = 55.0, 2000.0, 0.1, 20.0


@dataclass(frozen=True)
class Case:
    """One row: ``runs`` short runs of ``intervals`` (or a stopping rule) on one system."""

    system: str
    intervals: int
    runs: int
    stop: StoppingRule = StoppingRule()
    align: int = 0

    @property
    def label(self) -> str:
        rule = f", target_ci {self.stop.target_ci:g}" if self.stop.target_ci else ""
        align = f", align {self.align}" if self.align else ""
        return f"{self.system} N={self.intervals}{rule}{align}"


# --- systems: a flow, start points on the attractor and the interval -------------------------------
_FLOW: TangentFlow | None = None      # set in the parent before the pool forks


def lorenz_setup(count: int) -> tuple[TangentFlow, list[tuple[float, np.ndarray]], float]:
    flow = LorenzFlow()
    x = flow.advance_state(0.0, np.array([1.0, 1.0, 1.0]), LORENZ_SETTLE_S)
    starts = []
    for i in range(count):
        starts.append((0.0, x))
        x = flow.advance_state(0.0, x, LORENZ_SPACING_S)
    return flow, starts, LORENZ_INTERVAL_S


def drillstring_setup(count: int) -> tuple[TangentFlow, list[tuple[float, np.ndarray]], float]:
    from drillstring_analysis.drillstring.tangent_flow import DrillstringTangentFlow
    from drillstring_sim.integration import stepper
    from drillstring_sim.model.config import ModelConfig
    from drillstring_sim.dynamics.modal_system import ModalSystem

    system = ModalSystem.from_config(ModelConfig())
    period = 60.0 / DRILL_RPM
    settled = stepper.simulate(system, DRILL_RPM, revolutions=DRILL_SETTLE_REV, sampling="revolution")
    flow = DrillstringTangentFlow(system, DRILL_RPM)
    t, x = settled.final.t, flow.pack(settled.final)
    starts = []
    for _ in range(count):
        starts.append((t, x))
        x = flow.advance_state(t, x, DRILL_SPACING_REV * period)
        t += DRILL_SPACING_REV * period
    return flow, starts, DRILL_INTERVAL_REV * period


SETUPS = {"lorenz": lorenz_setup, "drillstring": drillstring_setup}


def one_run(job: tuple) -> tuple[float, float, float, float, int]:
    """(lambda, low, high, stderr, intervals) of one short run; runs in a worker."""
    t0, x0, q0, interval, n, stop, level, align = job
    res = lyapunov_spectrum(_FLOW, x0, t0=t0, n_intervals=n, interval=interval, Q0=q0, stop=stop,
                            ci_level=level, align_intervals=align)
    low, high = res.max_lyapunov_ci
    return res.max_lyapunov, low, high, float(res.stderr[0]), res.intervals


def run_system(system: str, cases: list[Case], long_factor: int, level: float, workers: int, seed: int) -> list[dict]:
    global _FLOW
    wall0 = time.perf_counter()
    count = max(c.runs for c in cases) + 1
    _FLOW, starts, interval = SETUPS[system](count)
    rng = np.random.default_rng(seed)
    n_ref = long_factor * max(c.intervals for c in cases)
    ref = lyapunov_spectrum(_FLOW, starts[0][1], t0=starts[0][0], n_intervals=n_ref, interval=interval,
                            ci_level=level)
    print(f"{system}: reference lambda_max = {ref.max_lyapunov:.4f} 1/s from {n_ref} intervals "
          f"(its own {100 * level:g} % interval +- {0.5 * (ref.ci_high[0] - ref.ci_low[0]):.4f}), "
          f"{time.perf_counter() - wall0:.1f} s", flush=True)
    rows = []
    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        for case in cases:
            t_case = time.perf_counter()
            jobs = [(t, x, rng.standard_normal((_FLOW.dim, 1)), interval, case.intervals, case.stop, level, case.align)
                    for t, x in starts[1:case.runs + 1]]
            out = np.array(list(pool.map(one_run, jobs, chunksize=max(1, len(jobs) // (8 * workers)))))
            rows.append(summarise(case, out, ref.max_lyapunov, time.perf_counter() - t_case))
            print(format_row(rows[-1]), flush=True)
    return rows


def summarise(case: Case, out: np.ndarray, reference: float, wall_s: float) -> dict:
    lam, low, high, se, n = out.T
    covered = (low <= reference) & (reference <= high)
    p, m = float(covered.mean()), len(covered)
    half = 1.96 * math.sqrt(max(p * (1 - p), 1e-12) / m)
    pooled = float(lam.mean())     # the mean of all runs: a second, more precise long-run value
    return {"case": case.label, "runs": m, "reference": reference, "mean_lambda": pooled,
            "sd_lambda": float(lam.std(ddof=1)), "mean_stderr": float(se.mean()),
            "mean_half_width": float(0.5 * (high - low).mean()), "mean_intervals": float(n.mean()),
            "coverage": p, "coverage_range": [max(0.0, p - half), min(1.0, p + half)],
            "coverage_of_pooled_mean": float(np.mean((low <= pooled) & (pooled <= high))), "wall_s": wall_s}


HEADER = (f"{'case':<34} {'runs':>5} {'ref':>8} {'mean':>8} {'sd':>7} {'se':>7} {'sd/se':>6} "
          f"{'half':>7} {'N':>6} {'coverage':>9}  {'binomial 95%':>13} {'vs mean':>8}")


def format_row(r: dict) -> str:
    lo, hi = r["coverage_range"]
    return (f"{r['case']:<34} {r['runs']:>5} {r['reference']:>8.4f} {r['mean_lambda']:>8.4f} "
            f"{r['sd_lambda']:>7.4f} {r['mean_stderr']:>7.4f} {r['sd_lambda'] / r['mean_stderr']:>6.2f} "
            f"{r['mean_half_width']:>7.4f} {r['mean_intervals']:>6.0f} {100 * r['coverage']:>8.1f}%  "
            f"{100 * lo:>5.1f}-{100 * hi:<5.1f}% {100 * r['coverage_of_pooled_mean']:>7.1f}%")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--system", choices=("lorenz", "drillstring", "both"), default="both")
    parser.add_argument("--lorenz-runs", type=int, default=300)
    parser.add_argument("--drill-runs", type=int, default=60)
    parser.add_argument("--intervals", type=int, default=500, help="N of the short runs (thesis N_t)")
    parser.add_argument("--long-factor", type=int, default=20, help="reference run length / short run length")
    parser.add_argument("--level", type=float, default=0.95)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--align-intervals", type=int, default=50,
                        help="tangent alignment intervals of the aligned rows (lyapunov_spectrum align_intervals)")
    parser.add_argument("--json", help="also write the rows to this JSON file")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    rows = []
    if args.system in ("lorenz", "both"):
        cases = [Case("lorenz", 100, args.lorenz_runs), Case("lorenz", args.intervals, args.lorenz_runs),
                 Case("lorenz", 100, args.lorenz_runs, StoppingRule(target_ci=0.05, max_intervals=20000))]
        print(HEADER)
        rows += run_system("lorenz", cases, args.long_factor, args.level, args.workers, args.seed)
    if args.system in ("drillstring", "both"):
        print(HEADER)
        cases = [Case("drillstring", args.intervals, args.drill_runs),
                 Case("drillstring", args.intervals, args.drill_runs, align=args.align_intervals)]
        rows += run_system("drillstring", cases, args.long_factor, args.level, args.workers, args.seed)
    print("\n" + HEADER)
    for r in rows:
        print(format_row(r))
    print(f"target: coverage of the stated {100 * args.level:g} % interval in 90-98 %")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
