"""Benchmark: does a running rpm advice delay the live path?  And how long is an advice?

    PYTHONPATH=. python bench/advice.py                 # ~4-8 min on 2 cores
    PYTHONPATH=. python bench/advice.py --repeats 2 --forecast-settle 1000

The forecast (the live path's batch analysis: a worker process at the node's priority, the
thesis's N_s = 2000, N_t = 500) is timed alone, then while an advice (rpm 55 +- 15 at 0.5,
61 points at the thesis's settings, independent starts) runs on the node's embedded cluster:
(a) at nice 19 + SCHED_IDLE on every core (the default, ``advice_engine()``), (b) at nice 0 on
every core (no priority, for contrast: shows that the measurement sees contention).  Reported: the
forecast's wall time under each, as a ratio against the alone runs of the same process
(median of ``--repeats``, runs interleaved with the baseline), the advice's own wall time
under (a), and the CPU the forecast process got.

The machine is shared: the ratio against the same-process baseline is the robust figure.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from drillstring_analysis.studies.advisor import AdviceCancelled, advice_engine, advise_rpm  # noqa: E402
from drillstring_analysis.studies.engine import Engine, PointTask, analyse_task  # noqa: E402
from drillstring_analysis.drillstring.operating_point import AnalysisSettings  # noqa: E402
from drillstring_sim.model.config import ModelConfig  # noqa: E402

RPM = 55.0


def log(msg: str) -> None:
    print(msg, flush=True)


def forecast(settle: float) -> tuple[float, float]:
    """(wall [s], CPU [s]) of one forecast at 55 rpm, in the calling (worker) process."""
    w0, c0 = time.perf_counter(), time.process_time()
    analyse_task(PointTask(ModelConfig(), RPM, AnalysisSettings(settle_revolutions=settle)))
    return time.perf_counter() - w0, time.process_time() - c0


class Advice:
    """An advice running in a background thread (as the node's AdviceWorker runs it)."""

    def __init__(self, engine: Engine):
        self.engine, self.cancel, self.result, self.error = engine, threading.Event(), None, None
        engine.start()
        engine.client.run(forecast, 2.0)                    # warm the kernels in every worker
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.t0 = time.perf_counter()
        self.thread.start()
        time.sleep(3.0)                                     # its points under way

    def _run(self):
        try:
            self.result = advise_rpm(ModelConfig(), RPM, self.engine, cancel=self.cancel)
        except AdviceCancelled:
            pass
        except Exception as err:  # noqa: BLE001
            self.error = err

    @property
    def running(self) -> bool:
        return self.thread.is_alive()

    def stop(self) -> None:
        self.cancel.set()
        self.engine.abandon()
        self.thread.join(5.0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="forecasts per condition")
    parser.add_argument("--forecast-settle", type=float, default=2000.0, help="forecast N_s [rev]")
    args = parser.parse_args(argv)
    log(f"forecast at {RPM:g} rpm (N_s = {args.forecast_settle:g}, N_t = 500); advice {RPM:g} +- 15 rpm at 0.5 "
        f"(61 points, N_s = 2000); {len(os.sched_getaffinity(0))} cores, load {os.getloadavg()[0]:.1f} "
        "(shared machine)")
    with ProcessPoolExecutor(1) as pool:                    # the node's forecast worker: nice 0
        pool.submit(forecast, 2.0).result()
        run = lambda: pool.submit(forecast, args.forecast_settle).result()   # noqa: E731
        alone, under = [], {"nice 19": [], "nice 0": []}
        advice_wall = None
        for label, make in (("nice 19", advice_engine), ("nice 0", lambda: Engine(niceness=0))):
            alone.append(run())                     # the baseline before and after each condition
            advice = Advice(make())
            try:
                while advice.running and len(under[label]) < args.repeats:
                    under[label].append(run())
                if label == "nice 19":
                    advice.thread.join()            # the advice's own time, forecasts done
                    advice_wall = time.perf_counter() - advice.t0
                    if advice.error is not None:
                        raise advice.error
            finally:
                advice.stop()
            alone.append(run())
        base = statistics.median(w for w, _ in alone)
    log(f"    forecast alone: median {base:.1f} s (runs {', '.join(f'{w:.1f}' for w, _ in alone)})")
    for label, runs in under.items():
        if not runs:
            log(f"    {label}: the advice finished before a forecast ran")
            continue
        walls = [w for w, _ in runs]
        share = statistics.median(c / w for w, c in runs)
        log(f"    with a {label} advice on every core: median {statistics.median(walls):.1f} s = "
            f"{statistics.median(walls) / base:.2f}x alone (spread {min(walls) / base:.2f}-{max(walls) / base:.2f}); "
            f"forecast process got {100 * share:.0f} % of a core")
    if advice_wall is not None:
        log(f"(b) advice (61 points, nice 19, {default_cores()} workers), with {len(under['nice 19'])} forecasts "
            f"beside it: {advice_wall:.0f} s")
    return 0


def default_cores() -> int:
    return len(os.sched_getaffinity(0))


if __name__ == "__main__":
    raise SystemExit(main())
