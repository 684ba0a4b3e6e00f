"""Benchmark of the sweep engine (dask.distributed) against a serial run and a bare process pool.

    PYTHONPATH=. python bench/sweep.py                  # ~4 min on 2 free cores
    PYTHONPATH=. python bench/sweep.py --points 8 --settle-revolutions 500

Measured in one run, after warming the kernels in every process:

(a) throughput: ``--points`` operating points (rpm spread over 40..60, default model) run
    serially in this process -> points per core-minute;
(b) scaling: the same points on an embedded LocalCluster with 1 and with 2 worker processes
    (cluster start-up excluded, reported apart) -> speed-up, target >= 1.8x;
(c) scheduler overhead: the 2-worker sweep against a bare ``ProcessPoolExecutor`` (fork) running
    the same points -> extra wall time per point, target < 2 %; and the engine's own cost per
    task, from ``--noop-tasks`` tasks that return a real point result (submission, scheduling,
    transfer and deserialisation of the result, with no computation);
    (b) and (c) are ``--rounds`` interleaved rounds (each round runs 1 worker, 2 workers and
    the pool back to back, in a rotating order, on clusters and a pool started once), so
    a change of the machine's load hits all three alike: the ratios are per round, reported
    as the median and the range over the rounds, with the pool's own speed-up over 1 worker
    as the ceiling the machine's free cores set in that run;
(d) a 10,000-point grid: time on 2 and 64 cores from the measured throughput, the task graph
    (pickled tasks) and the client memory for the results, and the scheduler's task rate
    against the rate 64 workers would ask of it.

Wall-clock figures depend on the machine's load (the project's machine is shared); ratios are
against baselines run in the same process, a few seconds apart.
"""
from __future__ import annotations

import argparse
import multiprocessing
import pickle
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from drillstring_analysis.studies.engine import Engine, PointTask, analyse_task  # noqa: E402
from drillstring_analysis.drillstring.operating_point import AnalysisSettings  # noqa: E402
from drillstring_sim.model.config import ModelConfig  # noqa: E402

STUDY_POINTS = 10_000
CLUSTER_CORES = 64


def log(msg: str) -> None:
    print(msg, flush=True)


def tasks_for(n: int, settings: AnalysisSettings) -> list[PointTask]:
    return [PointTask(ModelConfig(), float(r), settings) for r in np.round(np.linspace(40.0, 60.0, n), 1)]


def _warm() -> None:
    """Load the compiled kernels in a worker process."""
    analyse_task(PointTask(ModelConfig(), 50.0, AnalysisSettings(settle_revolutions=2, intervals=2,
                                                                 poincare_revolutions=1)))


def _echo(payload):
    return payload


def timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


class EngineRunner:
    """A started LocalCluster of ``workers`` processes, kernels warm; ``run(tasks)`` -> wall [s]."""

    def __init__(self, workers: int):
        self.engine = Engine(workers=workers)
        self.startup, _ = timed(lambda: (self.engine.start(), self.engine.client.run(_warm)))

    def run(self, tasks) -> float:
        return timed(lambda: self.engine.map(analyse_task, tasks))[0]

    def close(self) -> None:
        self.engine.close()


class PoolRunner:
    """A bare ProcessPoolExecutor (fork) of ``workers`` processes, kernels warm."""

    def __init__(self, workers: int):
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        self.pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method))
        list(self.pool.map(_warm_arg, range(workers)))

    def run(self, tasks) -> float:
        return timed(lambda: list(self.pool.map(analyse_task, tasks)))[0]

    def close(self) -> None:
        self.pool.shutdown()


def interleaved(runners: dict, tasks, rounds: int) -> dict[str, list[float]]:
    """Wall times per runner over ``rounds`` rounds, each round every runner once, the order
    rotating from round to round."""
    names = list(runners)
    walls: dict[str, list[float]] = {n: [] for n in names}
    for r in range(rounds):
        order = names[r % len(names):] + names[:r % len(names)]
        for name in order:
            walls[name].append(runners[name].run(tasks))
        log(f"    round {r + 1}: " + ", ".join(f"{n} {walls[n][-1]:.1f} s" for n in names))
    return walls


def median_range(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"median {np.median(v):+.3g} (range {v.min():+.3g} .. {v.max():+.3g}, {len(v)} rounds)"


def _warm_arg(_):
    _warm()


def engine_cost_per_task(payload, n: int, workers: int) -> tuple[float, float]:
    """(seconds per task, tasks per second) of the engine with no computation in the task."""
    with Engine(workers=workers) as engine:
        engine.start()
        engine.client.run(_warm)
        engine.map(_echo, [payload] * 20)   # warm the comms
        wall, _ = timed(lambda: engine.map(_echo, [payload] * n))
    return wall / n, n / wall


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=16)
    parser.add_argument("--settle-revolutions", type=float, default=1000.0)
    parser.add_argument("--intervals", type=int, default=250)
    parser.add_argument("--noop-tasks", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of (b) and (c)")
    args = parser.parse_args(argv)
    settings = AnalysisSettings(settle_revolutions=args.settle_revolutions, intervals=args.intervals)
    tasks = tasks_for(args.points, settings)
    log(f"{args.points} points, rpm 40..60, N_s = {args.settle_revolutions:g} rev, N_t = {args.intervals}; "
        f"{len(__import__('os').sched_getaffinity(0))} cores (shared machine: figures depend on its load)")
    _warm()

    t_serial, serial = timed(lambda: [analyse_task(t) for t in tasks])
    per_point = t_serial / len(tasks)
    log(f"(a) serial in this process: {t_serial:.1f} s, {per_point:.2f} s/point = "
        f"{60.0 / per_point:.1f} points per core-minute")
    runners = {"1 worker": EngineRunner(1), "2 workers": EngineRunner(2), "pool(2)": PoolRunner(2)}
    log(f"(b,c) LocalCluster start-up (excluded): 1 worker {runners['1 worker'].startup:.1f} s, "
        f"2 workers {runners['2 workers'].startup:.1f} s; {args.rounds} interleaved rounds:")
    try:
        walls = interleaved(runners, tasks, args.rounds)
    finally:
        for runner in runners.values():
            runner.close()
    w1, w2, wp = (np.array(walls[n]) for n in ("1 worker", "2 workers", "pool(2)"))
    speedup, overhead = w1 / w2, (w2 - wp) / wp
    log(f"(b) speed-up 2 workers vs 1: {median_range(speedup)}x; the bare pool(2) vs 1 worker, what the "
        f"machine's free cores allowed this run: {median_range(w1 / wp)}x")
    log(f"(c) engine(2) vs bare ProcessPoolExecutor(2): {median_range(100 * overhead)} %; per point "
        f"{1e3 * np.median(w2 - wp) / len(tasks):+.0f} ms")
    cost, rate = engine_cost_per_task(serial[0], args.noop_tasks, 2)
    log(f"    engine cost per task (no computation, {args.noop_tasks} tasks returning a point result): "
        f"{cost * 1e3:.2f} ms = {100 * cost / per_point:.2f} % of a point's compute; {rate:.0f} tasks/s")

    task_bytes = np.mean([len(pickle.dumps(t)) for t in tasks])
    result_bytes = np.mean([len(pickle.dumps(p)) for p in serial])
    core_s = STUDY_POINTS * per_point
    eff2 = float(np.median(speedup)) / 2.0
    log(f"(d) {STUDY_POINTS} points at {per_point:.2f} s/point:")
    log(f"    2 cores: {core_s / (2 * eff2) / 60:.0f} min (measured 2-worker efficiency {eff2:.2f}); "
        f"{CLUSTER_CORES} cores: {core_s / CLUSTER_CORES / 60:.1f} min at perfect scaling")
    need = CLUSTER_CORES / per_point
    log(f"    scheduler: {CLUSTER_CORES} workers ask for {need:.0f} tasks/s; it served {rate:.0f} tasks/s here "
        f"({rate / need:.0f}x headroom, {100 * need * cost:.1f} % of its time busy)")
    log(f"    task graph: {STUDY_POINTS} independent tasks x {task_bytes / 1e3:.1f} kB pickled = "
        f"{STUDY_POINTS * task_bytes / 1e6:.0f} MB; client results: {result_bytes / 1e3:.1f} kB per point = "
        f"{STUDY_POINTS * result_bytes / 1e6:.0f} MB for the whole grid")
    verdicts = [("2-worker speed-up >= 1.8x (median)", np.median(speedup) >= 1.8),
                ("engine overhead vs a bare pool < 2 % (median)", np.median(overhead) < 0.02),
                ("engine cost per task < 2 % of a point", cost / per_point < 0.02)]
    for name, ok in verdicts:
        log(f"{'PASS' if ok else 'MISS'}: {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
