"""The forecast at a new operating point, run off the caller's thread: :class:`Forecaster`.

A request carries the state at the change; :func:`run_forecast` runs the batch analysis
(:func:`~drillstring_analysis.drillstring.operating_point.analyse_point`) in a spawned process,
a thread, the caller, or not at all.  :func:`die_with_parent` and :func:`stop_process` are the
worker-process lifecycle, shared with the rpm advisor.  May import: ``drillstring_sim`` (model,
integration), ``drillstring_analysis.drillstring`` and ``.chaos``; no rclpy.
"""
from __future__ import annotations

import ctypes
import math
import multiprocessing
import os
import queue
import signal
import threading
from dataclasses import dataclass
from typing import Callable, Union

import numpy as np

from drillstring_sim.dynamics.modal_system import N_STABILIZERS, ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.interface import NOT_AVAILABLE
from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.chaos.values import finite_or_none
from drillstring_analysis.drillstring.operating_point import AnalysisSettings, analyse_point

from .events import ForecastFailed, ForecastRequested, ForecastResult

#: prctl option: a signal for this process when its parent dies (linux/prctl.h).
PR_SET_PDEATHSIG = 1
#: What a worker process sends once it runs (and will die with its parent).
WORKER_READY = "worker ready"


@dataclass(frozen=True)
class ForecastRequest:
    request_id: int
    t: float
    rpm: float
    model_json: str
    z: np.ndarray               # modal state [y, y', theta]
    flags: np.ndarray           # contact flags (int)
    settings: AnalysisSettings
    threshold: float            # 1/s


def run_forecast(request: ForecastRequest, systems: dict | None = None) -> Union[ForecastResult, ForecastFailed]:
    """The batch analysis of one request (any thread or process); never raises."""
    try:
        systems = {} if systems is None else systems
        cfg = ModelConfig.from_json(request.model_json)
        if request.model_json not in systems:
            systems.clear()
            systems[request.model_json] = ModalSystem.from_config(cfg)
        state = stepper.IntegratorState(request.t, np.array(request.z, dtype=float),
                                           np.array(request.flags, dtype=np.int64))
        res = analyse_point(cfg, request.rpm, request.settings, state=state,
                            system=systems[request.model_json])
        lam = res.max_lyapunov
        if not math.isfinite(lam):
            return ForecastFailed(request.request_id, request.t, request.rpm, "non-finite exponent")
        low, high = res.max_lyapunov_ci
        return ForecastResult(request.request_id, request.t, request.rpm, lam, lam > request.threshold,
                              res.regime, bool(res.converged), res.wall_time_s, finite_or_none(low),
                              finite_or_none(high), finite_or_none(res.stderr), res.ci_level,
                              res.lyapunov_verdict)
    except Exception as err:        # a worker must report, never die
        return ForecastFailed(request.request_id, request.t, request.rpm, f"{type(err).__name__}: {err}")


def _warm_up() -> None:
    """Load (or compile) the kernels a forecast uses, so the first one takes ~2 s, not the
    minute of a fresh compile."""
    run_forecast(ForecastRequest(0, 0.0, 45.0, ModelConfig().to_json(), ModalSystem.from_config(
        ModelConfig()).initial_state(), np.zeros(N_STABILIZERS, dtype=np.int64),
        AnalysisSettings(settle_revolutions=1.0, intervals=1, poincare_revolutions=0), 0.0))


def serve_forecasts(requests, results, warm_up: bool = True) -> None:
    """Worker loop: run the newest queued request, put its result; ``None`` ends the loop."""
    if warm_up:
        _warm_up()
    systems: dict = {}
    while True:
        request = requests.get()
        while request is not None:          # skip superseded requests still queued
            try:
                newer = requests.get_nowait()
            except queue.Empty:
                break
            request = newer
        if request is None:
            return
        results.put(run_forecast(request, systems))


def die_with_parent(parent_pid: int) -> None:
    """Linux: the kernel kills this process when its parent dies, even by SIGKILL (a closed
    queue is only noticed at the next request, which never comes)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        return                          # not Linux: the EOF on the queue remains
    if os.getppid() != parent_pid:      # the parent died before the request took effect
        os._exit(0)


def _serve_in_process(requests, results, parent_pid: int) -> None:
    """Worker process body: Ctrl-C in a terminal reaches the whole process group, but only
    the parent decides when the worker ends; a parent that died closes the pipe (EOFError)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent_pid)
    try:
        results.put(WORKER_READY)
        serve_forecasts(requests, results)
    except (EOFError, OSError, BrokenPipeError):
        pass


class Forecaster:
    """Runs forecast requests: ``mode`` = "process", "thread", "sync" or "none"."""

    MODES = ("process", "thread", "sync", "none")

    def __init__(self, mode: str = "process"):
        if mode not in self.MODES:
            raise ValueError(f"forecaster: must be one of {', '.join(self.MODES)}, got {mode!r}")
        self.mode = mode
        self._worker = None
        self._ready: list = []
        #: False while a worker process is still starting (spawn re-imports the node's modules);
        #: until it is ready it may not yet die with its parent.
        self.worker_ready = mode != "process"
        if mode == "process":
            ctx = multiprocessing.get_context("spawn")     # never fork a process with DDS threads
            self._requests, self._results = ctx.Queue(), ctx.Queue()
            self._worker = ctx.Process(target=_serve_in_process, args=(self._requests, self._results, os.getpid()),
                                       name="drillstring-forecast", daemon=True)
        elif mode == "thread":
            self._requests, self._results = queue.Queue(), queue.Queue()
            self._worker = threading.Thread(target=serve_forecasts, args=(self._requests, self._results),
                                            name="drillstring-forecast", daemon=True)
        if self._worker is not None:
            self._worker.start()

    def submit(self, request: ForecastRequest) -> None:
        if self.mode == "sync":
            self._ready.append(run_forecast(request))
        elif self._worker is not None:
            self._requests.put(request)

    def poll(self) -> list:
        """Results finished since the last call."""
        out, self._ready = self._ready, []
        if self._worker is not None:
            while True:
                try:
                    outcome = self._results.get_nowait()
                except (queue.Empty, OSError, ValueError):
                    break
                if outcome == WORKER_READY:
                    self.worker_ready = True
                else:
                    out.append(outcome)
        return out

    def close(self, timeout_s: float = 0.5) -> None:
        """Stop the worker (a process mid-forecast is terminated)."""
        worker, self._worker = self._worker, None
        if worker is None:
            return
        if isinstance(worker, threading.Thread):
            self._requests.put(None)
            worker.join(timeout_s)           # a daemon thread mid-forecast dies with the process
            return
        stop_process(worker, self._requests, self._results, min(timeout_s, 0.1), timeout_s,
                     lambda process: process.terminate())


def stop_process(process, requests, results, grace_s: float, timeout_s: float, kill: Callable) -> None:
    """End a worker process that serves ``requests``: None on the queue, ``grace_s`` [s] to leave
    by itself, then ``kill(process)`` and up to ``timeout_s`` [s] more; both queues are closed
    without waiting for their feeder threads (the process may have died holding a message)."""
    try:
        requests.put(None)
    except (OSError, ValueError):
        pass
    process.join(grace_s)
    if process.is_alive():
        kill(process)
        process.join(timeout_s)
    for q in (requests, results):
        q.cancel_join_thread()
        q.close()



class ForecastBook:
    """The forecasts asked for and what came of them: a newer request supersedes the older
    ones (a result that arrives for one of those is counted in ``superseded`` and dropped)."""

    def __init__(self, forecaster: Forecaster):
        self.forecaster = forecaster
        self.latest_id = 0
        self.result: ForecastResult | None = None
        self.failed = False
        self.superseded = 0

    def request(self, t: float, rpm: float, model_json: str, z: np.ndarray, flags: np.ndarray,
                settings: AnalysisSettings, threshold: float) -> ForecastRequested:
        """Ask for the forecast from modal state ``z`` [y, y', theta] with contact ``flags`` at ``t`` [s]."""
        self.latest_id += 1
        self.failed = False
        self.forecaster.submit(ForecastRequest(self.latest_id, t, rpm, model_json, z, flags, settings, threshold))
        return ForecastRequested(self.latest_id, t, rpm)

    def collect(self) -> list[Union[ForecastResult, ForecastFailed]]:
        """Outcomes of the latest request that arrived since the last call."""
        events = []
        for outcome in self.forecaster.poll():
            if outcome.request_id != self.latest_id:
                self.superseded += 1
                continue
            self.result = outcome if isinstance(outcome, ForecastResult) else None
            self.failed = isinstance(outcome, ForecastFailed)
            events.append(outcome)
        return events

    def regime(self) -> str:
        """The regime of the latest request's forecast, or starting (its worker process is not
        up yet) / running / failed / n/a (none asked)."""
        if self.result is not None and self.result.request_id == self.latest_id:
            return self.result.regime
        if self.failed:
            return "failed"
        if self.latest_id == 0:
            return NOT_AVAILABLE
        return "running" if self.forecaster.worker_ready else "starting"
