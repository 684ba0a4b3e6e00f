"""The rpm advisor: where around the current rpm is the motion periodic?  And, for the coupled
model, which (rpm, WOB) nearby is free of stick-slip and chaos?

    advice = advise_rpm(cfg, 55.0)                   # rpm 40..70 at 0.5, independent starts
    advice.text()                                   # "<= 49.5, 61.0-70.0"
    advice.to_dict()                                # bands, lambda and regime per point, model hash, time
    advice = advise(cfg, 30.0)                      # cfg.coupled: the (rpm, WOB) scan
    advice.text()                                   # "raise rpm to 40 (backward whirl there) or ..."

:func:`advise` picks the advice from the model: with ``torsional_modes`` > 0 it scans rpm x WOB
around (rpm, ``cfg.wob_n``) with coupled points (:mod:`.coupled_point`) and recommends the
nearest point without stick-slip and chaos in the normalised distance of :data:`RPM_SCALE`
(:class:`OperatingAdvice`); otherwise the periodic rpm bands (:class:`RpmAdvice`).

A plain library function on the sweep engine (:mod:`drillstring_analysis.studies.engine`), for the
analysis node to run in the background: pass the node's engine (``Engine(scheduler=...)`` for
a cluster) and a ``threading.Event`` that a newer model change sets; the advice then stops at
the next finished point, cancelling what is still queued (:class:`AdviceCancelled`).  Points
go through the sweep cache when one is given, so asking twice for the same model is instant.

:class:`AdviceWorker` runs advices in a background thread of this process;
:class:`AdviceProcess` (what the analysis node uses) runs that worker, its dask client and the
embedded cluster in a child process of their own session, so the node's process holds no dask
threads; stopping it takes milliseconds (the child kills its workers and exits; a child that
does not answer gets one SIGKILL to its process group).
"""
from __future__ import annotations

import json
import multiprocessing
import multiprocessing.util
import os
import queue
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.chaos.values import json_safe
from drillstring_analysis.drillstring.operating_point import AnalysisSettings
from drillstring_analysis.drillstring.whirl import BACKWARD_WHIRL, FORWARD_WHIRL
from drillstring_analysis.live import die_with_parent, stop_process

from .cache import PointCache
from .coupled_point import CoupledSettings, is_free
from .engine import Engine, config_hash, default_workers
from .grid import Grid, run_grid

#: Scan around the current rpm: +- this [rev/min], in steps of ADVICE_STEP_RPM.
ADVICE_HALF_WIDTH_RPM = 15.0
ADVICE_STEP_RPM = 0.5


class AdviceCancelled(Exception):
    """A newer request (e.g. a model change) cancelled the advice."""


@dataclass
class RpmAdvice:
    """Periodic rpm bands [rev/min] and the points behind them."""

    rpm: float                                  # the rpm the scan is centred on
    bands: list[tuple[float, float]]            # (low, high), inclusive grid values
    points: list[dict] = field(default_factory=list)   # rpm, max_lyapunov [1/s], regime
    config_hash: str = ""
    computed_at: float = 0.0                    # Unix time [s]
    wall_time_s: float = 0.0

    @property
    def scan(self) -> tuple[float, float]:
        return (self.points[0]["rpm"], self.points[-1]["rpm"]) if self.points else (self.rpm, self.rpm)

    def text(self) -> str:
        """Bands as an operator reads them: '<= 49.5, 61.0-70.0' ('<=' / '>=' where a band
        reaches the end of the scan; 'none' when nothing is periodic)."""
        lo_end, hi_end = self.scan
        parts = []
        for lo, hi in self.bands:
            if lo == lo_end and hi == hi_end:
                parts.append(f"{lo:.1f}-{hi:.1f} (whole scan)")
            elif lo == lo_end:
                parts.append(f"<= {hi:.1f}")
            elif hi == hi_end:
                parts.append(f">= {lo:.1f}")
            else:
                parts.append(f"{lo:.1f}-{hi:.1f}")
        return ", ".join(parts) or "none"

    def to_dict(self) -> dict:
        return {"rpm": self.rpm, "scan_rpm": list(self.scan),
                "bands": [{"low_rpm": lo, "high_rpm": hi} for lo, hi in self.bands],
                "safe_rpm_bands": self.text(), "points": self.points, "config_hash": self.config_hash,
                "computed_at": self.computed_at, "wall_time_s": self.wall_time_s}

    def to_json(self) -> str:
        """The /drillstring/rpm_advice payload (a non-finite lambda becomes null: strict JSON)."""
        return json.dumps(json_safe(self.to_dict()), allow_nan=False)


def is_periodic(max_lyapunov: float, regime: str) -> bool:
    """Safe to run at: lambda_max <= 0 and the Poincare section not chaotic."""
    return bool(np.isfinite(max_lyapunov) and max_lyapunov <= 0.0 and regime != "chaotic")


def periodic_bands(rpms, periodic) -> list[tuple[float, float]]:
    """Maximal runs of consecutive periodic grid values -> [(low, high)]."""
    bands, start = [], None
    for i, (rpm, ok) in enumerate(zip(rpms, periodic)):
        if ok and start is None:
            start = rpm
        if start is not None and (not ok or i == len(rpms) - 1):
            bands.append((start, rpm if ok else rpms[i - 1]))
            start = None
    return bands


def advice_rpms(rpm: float, half_width: float = ADVICE_HALF_WIDTH_RPM, step: float = ADVICE_STEP_RPM
                ) -> tuple[float, ...]:
    """The scan: rpm +- half_width at ``step`` (on the step's grid), positive values only."""
    lo = max(step, np.ceil((rpm - half_width) / step - 1e-9) * step)
    hi = np.floor((rpm + half_width) / step + 1e-9) * step
    return tuple(round(float(v), 9) for v in np.arange(lo, hi + step / 2, step))


def advise_rpm(cfg: ModelConfig, rpm: float, engine: Engine | None = None,
               settings: AnalysisSettings = AnalysisSettings(), half_width: float = ADVICE_HALF_WIDTH_RPM,
               step: float = ADVICE_STEP_RPM, cache: PointCache | None = None,
               cancel: threading.Event | None = None) -> RpmAdvice:
    """Scan rpm +- ``half_width`` (independent starts from rest, ``settings`` per point) and
    return the periodic bands.  ``engine`` defaults to a LocalCluster for this call; ``cancel``
    set -> :class:`AdviceCancelled` at the next finished point."""
    wall0 = time.perf_counter()
    grid = Grid(cfg, advice_rpms(rpm, half_width, step), (), settings)
    result = _run_advice_grid(grid, engine, cache, cancel, f"advice around {rpm:g} rpm")
    points = [result.results[(0, i)] for i in range(len(grid.rpms))]
    return RpmAdvice(
        rpm=float(rpm), bands=periodic_bands(grid.rpms, [is_periodic(p.max_lyapunov, p.regime) for p in points]),
        points=[{"rpm": r, "max_lyapunov": p.max_lyapunov, "regime": p.regime} for r, p in zip(grid.rpms, points)],
        config_hash=config_hash(cfg), computed_at=time.time(), wall_time_s=time.perf_counter() - wall0)


def _run_advice_grid(grid: Grid, engine: Engine | None, cache: PointCache | None,
                     cancel: threading.Event | None, what: str):
    """Every point of ``grid`` on ``engine`` (default: a LocalCluster for this call); ``cancel``
    set -> :class:`AdviceCancelled` at the next finished point (or before any work)."""
    def check_cancel(result, pid, point):
        if cancel is not None and cancel.is_set():
            raise AdviceCancelled(f"{what} cancelled")

    check_cancel(None, None, None)
    own = engine is None
    engine = Engine() if own else engine
    try:
        result = run_grid(grid, engine, cache, on_point=check_cancel)
    finally:
        if own:
            engine.close()
    if result.interrupted:
        raise KeyboardInterrupt
    if not result.complete:
        raise RuntimeError(f"{what}: {len(result.errors)} point(s) failed: {result.errors}")
    return result


# --- the (rpm, WOB) advice of the coupled model --------------------------------------------------------
#: The distance of a move in the (rpm, WOB) plane: hypot(d_rpm / RPM_SCALE, d_WOB / WOB_SCALE_N).
#: One unit is one usual step of each control (10 rpm on the top drive, about 5 t of weight on the
#: brake), and at the field preset the stick-slip boundary moves by about that much WOB per that
#: much rpm (50 / 100 / 200 kN at 20 / 30 / 40 rpm): neither control is favoured by its units.
RPM_SCALE, WOB_SCALE_N = 10.0, 50e3


@dataclass(frozen=True)
class OperatingAdviceSettings:
    """The (rpm, WOB) scan around the operating point (coupled models, ``torsional_modes`` > 0)."""

    point: CoupledSettings = CoupledSettings()   # how each scanned point is run and classified
    rpm_half_width: float = 30.0     # scan rpm +- this [rev/min] ...
    rpm_step: float = 10.0           # ... at this step [rev/min]
    wob_below_n: float = 100e3       # scan WOB from this far below the current one [N] ...
    wob_above_n: float = 50e3        # ... to this far above it [N] ...
    wob_step_n: float = 25e3         # ... at this step [N] (on the current WOB's grid)

    def __post_init__(self) -> None:
        for name in ("rpm_half_width", "rpm_step", "wob_below_n", "wob_above_n", "wob_step_n"):
            value, step = getattr(self, name), name.endswith("_step") or name.endswith("_step_n")
            if not (isinstance(value, (int, float)) and np.isfinite(value) and (value > 0 if step else value >= 0)):
                raise ValueError(f"{name}: must be a finite number {'> 0' if step else '>= 0'}, got {value!r}")

    def rpms(self, rpm: float) -> tuple[float, ...]:
        """rpm values of the scan: the current one +- whole steps, none below one step."""
        return tuple(r for r in _steps_around(rpm, self.rpm_half_width, self.rpm_half_width, self.rpm_step)
                     if r >= self.rpm_step - 1e-9)

    def wobs(self, wob_n: float) -> tuple[float, ...]:
        """WOB values [N] of the scan: the current one +- whole steps, never below 0."""
        return tuple(w for w in _steps_around(wob_n, self.wob_below_n, self.wob_above_n, self.wob_step_n) if w >= 0)


#: Decimals the (rpm, WOB) scan's values are rounded to.
GRID_DECIMALS = 9


def _steps_around(x: float, below: float, above: float, step: float) -> list[float]:
    """x + k step for the whole k with -below <= k step <= above (so x itself is one of them)."""
    k = np.arange(-np.floor(below / step + 1e-9), np.floor(above / step + 1e-9) + 1)
    return [round(float(v), GRID_DECIMALS) for v in x + k * step]


def move_distance(rpm: float, wob_n: float, to_rpm: float, to_wob_n: float) -> float:
    """The normalised length of the move (rpm, WOB) -> (to_rpm, to_wob_n) (see RPM_SCALE)."""
    return float(np.hypot((to_rpm - rpm) / RPM_SCALE, (to_wob_n - wob_n) / WOB_SCALE_N))


#: Words of a free point the advice still names: no stick-slip and no chaos, but the string whirls
#: on the wall there (backward whirl is what breaks PDC cutters and fatigues collars: Brett et al.
#: 1989), so the driller is told rather than sent there unaware.
WHIRLS = (FORWARD_WHIRL, BACKWARD_WHIRL)


def _move_text(rpm: float, wob_n: float, to: dict) -> str:
    """'raise rpm to 40', 'lower WOB to 100 kN' or both joined by 'and', with the whirl there
    (:func:`_whirl_note`)."""
    parts = []
    if to["rpm"] != rpm:
        parts.append(f"{'raise' if to['rpm'] > rpm else 'lower'} rpm to {to['rpm']:g}")
    if to["wob_n"] != wob_n:
        parts.append(f"{'raise' if to['wob_n'] > wob_n else 'lower'} WOB to {1e-3 * to['wob_n']:g} kN")
    return " and ".join(parts) + _whirl_note(to, "there")


def _brief(point: dict) -> dict:
    """A scanned point as the advice's JSON lists it."""
    return {"rpm": point["rpm"], "wob_n": point["wob_n"], "regime": point["regime"]}


def _whirl_note(point: dict, where: str) -> str:
    """' (backward whirl there)' for a point whose word is a whirl (:data:`WHIRLS`), else ''."""
    return f" ({point['regime']} {where})" if point.get("regime") in WHIRLS else ""


@dataclass
class OperatingAdvice:
    """The nearest (rpm, WOB) without stick-slip and chaos, and the points behind it; the
    coupled sibling of :class:`RpmAdvice` on the same topic (``kind`` tells them apart)."""

    rpm: float                                  # the current operating point [rev/min] ...
    wob_n: float                                # ... and WOB [N]
    points: list[dict] = field(default_factory=list)   # rpm, wob_n [N], regime, ssi, free, distance
    config_hash: str = ""
    computed_at: float = 0.0                    # Unix time [s]
    wall_time_s: float = 0.0

    def _free(self, where=lambda p: True) -> dict | None:
        """The nearest free point meeting ``where``; a tie goes to the smaller WOB change (WOB
        drives the rate of penetration), then to the higher rpm."""
        found = [p for p in self.points if p["free"] and where(p)]
        return min(found, key=lambda p: (p["distance"], abs(p["wob_n"] - self.wob_n), -p["rpm"]), default=None)

    @property
    def current(self) -> dict | None:
        return next((p for p in self.points if p["distance"] == 0.0), None)

    @property
    def nearest(self) -> dict | None:
        """The nearest operating point free of stick-slip and chaos (None: none in the scan)."""
        return self._free()

    def options(self) -> list[dict]:
        """What to do, nearest first: the nearest free point, then (when they differ) the nearest
        free point reached by rpm alone and by WOB alone."""
        out = []
        for p in (self.nearest, self._free(lambda p: p["wob_n"] == self.wob_n),
                  self._free(lambda p: p["rpm"] == self.rpm)):
            if p is not None and p not in out:
                out.append(p)
        return out

    @property
    def keeps(self) -> bool:
        """Whether the current point is free (the advice is to keep it)."""
        return self.current is not None and self.current["free"]

    @property
    def without_backward_whirl(self) -> dict | None:
        """The nearest free point that does not whirl backward, when the point kept or every
        option does (None otherwise, or when no free point of the scan is without it)."""
        advised = [self.current] if self.keeps else self.options()
        if not advised or any(p["regime"] != BACKWARD_WHIRL for p in advised):
            return None
        return self._free(lambda p: p["regime"] != BACKWARD_WHIRL)

    def text(self) -> str:
        """What the driller does: 'raise rpm to 40 or lower WOB to 75 kN', each move with the
        whirl it leads to, if any ('raise rpm to 40 (backward whirl there) or ...'); when every
        move whirls backward, the nearest free point that does not ('...; without backward whirl:
        raise rpm to 60')."""
        here = f"{self.rpm:g} rpm, {1e-3 * self.wob_n:g} kN"
        options = self.options()
        if self.keeps:
            text = f"keep {here}: no stick-slip, no chaos" + _whirl_note(self.current, "here")
        elif options:
            text = " or ".join(_move_text(self.rpm, self.wob_n, p) for p in options)
        else:
            return f"no point without stick-slip and chaos near {here}"
        calm = self.without_backward_whirl
        return text + (f"; without backward whirl: {_move_text(self.rpm, self.wob_n, calm)}" if calm else "")

    def to_dict(self) -> dict:
        nearest, calm = self.nearest, self.without_backward_whirl
        return {"kind": "operating_point", "rpm": self.rpm, "wob_n": self.wob_n,
                "current_regime": None if self.current is None else self.current["regime"],
                "advised_rpm": None if nearest is None else nearest["rpm"],
                "advised_wob_n": None if nearest is None else nearest["wob_n"],
                "advice": self.text(), "distance": f"hypot(d_rpm / {RPM_SCALE:g}, d_WOB / {WOB_SCALE_N:g} N)",
                "options": [_brief(p) for p in self.options()],
                "without_backward_whirl": None if calm is None else _brief(calm),
                "points": self.points, "config_hash": self.config_hash, "computed_at": self.computed_at,
                "wall_time_s": self.wall_time_s}

    def to_json(self) -> str:
        """The /drillstring/rpm_advice payload (strict JSON)."""
        return json.dumps(json_safe(self.to_dict()), allow_nan=False)


def advise_operating_point(cfg: ModelConfig, rpm: float, engine: Engine | None = None,
                           settings: OperatingAdviceSettings = OperatingAdviceSettings(),
                           cache: PointCache | None = None, cancel: threading.Event | None = None
                           ) -> OperatingAdvice:
    """Classify the (rpm, WOB) scan around (``rpm``, ``cfg.wob_n``) on the engine (coupled points,
    :mod:`.coupled_point`) and return the nearest point free of stick-slip and chaos."""
    wall0 = time.perf_counter()
    # the operating point on the scan's 1e-9 grid: a live rpm read back from rad/s
    # (29.999999999999996) is then the scanned point it is, at distance 0
    rpm, wob_n = round(float(rpm), GRID_DECIMALS), round(float(cfg.wob_n), GRID_DECIMALS)
    wobs = settings.wobs(wob_n)
    grid = Grid(cfg, settings.rpms(rpm), (("wob_n", wobs),), settings.point)
    result = _run_advice_grid(grid, engine, cache, cancel,
                              f"advice around {rpm:g} rpm, {1e-3 * cfg.wob_n:g} kN")
    points = [{"rpm": r, "wob_n": w, "regime": result.results[(j, i)].regime, "ssi": result.results[(j, i)].ssi,
               "free": is_free(result.results[(j, i)]), "distance": move_distance(rpm, wob_n, r, w)}
              for j, w in enumerate(wobs) for i, r in enumerate(grid.rpms)]
    return OperatingAdvice(rpm, wob_n, points, config_hash(cfg), time.time(),
                           time.perf_counter() - wall0)


def advise(cfg: ModelConfig, rpm: float, engine: Engine | None = None, settings: AnalysisSettings = AnalysisSettings(),
           half_width: float = ADVICE_HALF_WIDTH_RPM, step: float = ADVICE_STEP_RPM, cache: PointCache | None = None,
           cancel: threading.Event | None = None,
           coupled: OperatingAdviceSettings = OperatingAdviceSettings()) -> RpmAdvice | OperatingAdvice:
    """The advice for the model: (rpm, WOB) when it is coupled (``torsional_modes`` > 0; the WOB
    is ``cfg.wob_n``), else the periodic rpm bands."""
    if cfg.coupled:
        return advise_operating_point(cfg, rpm, engine, coupled, cache, cancel)
    return advise_rpm(cfg, rpm, engine, settings, half_width, step, cache, cancel)


#: OS niceness of the embedded advice workers: the live nodes (niceness 0) always come first.
ADVICE_NICENESS = 19


def advice_engine(scheduler: str = "", workers: int = 0) -> Engine:
    """The advice's engine: ``tcp://...`` = that cluster; empty = an embedded LocalCluster of
    ``workers`` processes (0: all cores) at niceness :data:`ADVICE_NICENESS`, so the advice
    only uses the CPU time the live flag and the forecast leave idle."""
    if scheduler:
        return Engine(scheduler=scheduler)
    return Engine(workers=workers or default_workers(), niceness=ADVICE_NICENESS)


class _AdviceRequests:
    """When to ask for advice and what diagnostics say, for both advisors: ``update(cfg, rpm)``
    (cheap, for a timer) asks when the model changed or the rpm left the last scan; subclasses
    implement ``submit`` (ask unconditionally) and keep ``latest``, ``error`` and ``busy``."""

    half_width: float
    step: float
    latest: RpmAdvice | OperatingAdvice | None
    error: str | None
    _asked: tuple[ModelConfig, tuple[float, float]] | None

    def update(self, cfg: ModelConfig | None, rpm: float | None) -> bool:
        """Submit when the model is new or ``rpm`` [rev/min] left the last scan (a coupled
        model's advice: when ``rpm`` changed)."""
        if cfg is None or rpm is None:
            return False
        if self._asked is not None and self._asked[0] == cfg and self._asked[1][0] <= rpm <= self._asked[1][1]:
            return False
        self.submit(cfg, rpm)
        return True

    def _note_asked(self, cfg: ModelConfig, rpm: float) -> None:
        if cfg.coupled:   # the advice is a move from this rpm: any other rpm asks again
            self._asked = (cfg, (rpm, rpm))
            return
        rpms = advice_rpms(rpm, self.half_width, self.step)
        self._asked = (cfg, (rpms[0], rpms[-1]))

    def text(self) -> str:
        """The ``safe_rpm_bands`` diagnostics value."""
        if self.latest is not None:
            return self.latest.text()
        return f"failed: {self.error}" if self.error else ("computing" if self.busy else "waiting for the model")


class AdviceWorker(_AdviceRequests):
    """Runs :func:`advise_rpm` in a background thread; the newest request wins.

    ``update(cfg, rpm)`` (cheap, for a timer) asks for advice when the model changed or the rpm
    left the last scan; ``submit(cfg, rpm)`` asks unconditionally (on request).  A request for
    another model cancels the running advice; requests while one runs are queued, only the newest
    kept.  ``poll()`` returns an advice finished since the last poll, never one a newer model
    superseded.  The engine comes from ``engine_factory`` in the worker thread, on first use.
    """

    def __init__(self, engine_factory: Callable[[], Engine], settings: AnalysisSettings = AnalysisSettings(),
                 half_width: float = ADVICE_HALF_WIDTH_RPM, step: float = ADVICE_STEP_RPM,
                 cache: PointCache | None = None, coupled: OperatingAdviceSettings = OperatingAdviceSettings()):
        self.settings, self.half_width, self.step, self.cache = settings, half_width, step, cache
        self.coupled = coupled
        self._factory, self._engine = engine_factory, None
        self._cond = threading.Condition()
        self._pending: tuple[ModelConfig, float] | None = None
        self._running: ModelConfig | None = None
        self._cancel = threading.Event()
        self._asked: tuple[ModelConfig, tuple[float, float]] | None = None   # model, scan
        self._done: RpmAdvice | None = None
        self._closed = False
        self.latest: RpmAdvice | None = None
        self.cancelled = 0                        # advices a newer model stopped
        self.error: str | None = None             # why the last advice failed
        self._thread = threading.Thread(target=self._serve, name="rpm-advice", daemon=True)
        self._thread.start()

    @property
    def running(self) -> ModelConfig | None:
        """The model an advice is being computed for."""
        with self._cond:
            return self._running

    @property
    def busy(self) -> bool:
        with self._cond:
            return self._running is not None or self._pending is not None

    def submit(self, cfg: ModelConfig, rpm: float) -> None:
        with self._cond:
            if self._running is not None and self._running != cfg:
                self._cancel.set()
            self._pending = (cfg, float(rpm))
            self._note_asked(cfg, rpm)
            self._cond.notify()

    def poll(self) -> RpmAdvice | None:
        with self._cond:
            done, self._done = self._done, None
            return done

    def close(self, timeout_s: float = 0.5) -> None:
        """Stop now: cancel, kill the embedded cluster's workers (a remote cluster: close the
        client), wait up to ``timeout_s`` [s] for the thread (a daemon)."""
        with self._cond:
            self._closed = True
            self._cancel.set()
            self._cond.notify()
        with self._cond:
            engine = self._engine
        if engine is not None:
            engine.abandon()            # kills busy workers, also a cluster still starting (and quiets their logs)
        self._thread.join(timeout_s)

    def _engine_now(self) -> Engine:
        """The engine, made on first use; under the lock, so close() sees it as soon as it exists."""
        with self._cond:
            if self._engine is None:
                self._engine = self._factory()
            return self._engine

    def _next(self):
        with self._cond:
            while self._pending is None and not self._closed:
                self._cond.wait()
            if self._closed:
                return None
            (cfg, rpm), self._pending = self._pending, None
            self._running, self._cancel = cfg, threading.Event()
            return cfg, rpm, self._cancel

    def _serve(self) -> None:
        while (job := self._next()) is not None:
            cfg, rpm, cancel = job
            advice = None
            try:
                advice = advise(cfg, rpm, self._engine_now(), self.settings, self.half_width, self.step,
                                self.cache, cancel, self.coupled)
                self.error = None
            except AdviceCancelled:
                self.cancelled += 1
            except BaseException as err:   # noqa: BLE001 - reported in diagnostics, the node keeps running
                if self._closed:            # the engine was abandoned under it (any error then)
                    return
                self.error = f"{type(err).__name__}: {err}"
            with self._cond:
                self._running = None
                if advice is not None and not cancel.is_set():
                    self._done = self.latest = advice


# --- the advisor in a process of its own -----------------------------------------------------------
#: How often the advice process reports a finished advice or a changed state [s].
ADVICE_REPORT_PERIOD_S = 0.1


@dataclass(frozen=True)
class AdviceProcessSettings:
    """What the advice process is started with (it cannot change afterwards)."""

    scheduler: str = ""                         # tcp://HOST:8786, or "" for the embedded cluster
    workers: int = 0                            # embedded cluster's processes (0: one per core)
    settings: AnalysisSettings = AnalysisSettings()
    half_width: float = ADVICE_HALF_WIDTH_RPM   # rev/min
    step: float = ADVICE_STEP_RPM               # rev/min
    coupled: OperatingAdviceSettings = OperatingAdviceSettings()   # the (rpm, WOB) scan of a coupled model


def _serve_advice(requests, reports, parent_pid: int, start: AdviceProcessSettings) -> None:
    """Advice process body: an :class:`AdviceWorker` fed from ``requests`` ((seq, cfg, rpm);
    None ends it), reporting ("advice", RpmAdvice) and ("state", seq, busy, error, cancelled)."""
    os.setsid()                     # its own process group: one killpg stops it and its cluster
    die_with_parent(parent_pid)
    os.nice(ADVICE_NICENESS)        # the scheduler and client are background work too
    worker = AdviceWorker(lambda: advice_engine(start.scheduler, start.workers), start.settings,
                          start.half_width, start.step, coupled=start.coupled)
    seq, state = 0, None
    try:
        while True:
            try:
                request = requests.get(timeout=ADVICE_REPORT_PERIOD_S)
            except queue.Empty:
                request = ()
            if request is None:
                _exit_now()
            if request:
                seq, cfg, rpm = request
                worker.submit(cfg, rpm)
            done = worker.poll()
            if done is not None:
                reports.put(("advice", done))
            now = ("state", seq, worker.busy, worker.error, worker.cancelled)
            if now != state:
                reports.put(now)
                state = now
    except (EOFError, OSError, BrokenPipeError):
        _exit_now()                 # the node is gone


def _exit_now() -> None:
    """End the advice process within milliseconds: SIGKILL its children (the embedded
    cluster's workers, busy in a kernel), release its semaphores (multiprocessing's
    finalizers: the nannies' queues and events, which the resource tracker would otherwise
    report as leaked when the node exits), exit without waiting for dask's threads."""
    for task in Path("/proc/self/task").glob("*"):
        try:
            children = (task / "children").read_text().split()
        except OSError:
            continue
        for pid in children:
            try:
                os.kill(int(pid), signal.SIGKILL)
            except OSError:
                pass
    multiprocessing.util._run_finalizers(0)
    os._exit(0)


def _kill_group(process) -> None:
    """SIGKILL the advice process's group (once the child made it), else the child itself."""
    for kill in (os.killpg, os.kill):
        try:
            kill(process.pid, signal.SIGKILL)
        except OSError:
            pass


class AdviceProcess(_AdviceRequests):
    """:class:`AdviceWorker` in a child process (spawned: never fork a process with DDS threads)
    with its own session, polled by the node; same interface.  ``close()`` ends the advice's
    client, scheduler and embedded workers at once, without running any dask shutdown code in
    the node's process."""

    def __init__(self, start: AdviceProcessSettings = AdviceProcessSettings()):
        self.half_width, self.step = start.half_width, start.step
        self.latest: RpmAdvice | None = None
        self.error: str | None = None
        self.cancelled = 0
        self._asked = None
        self._model_hash: str | None = None         # of the newest request: older advice is stale
        self._sent = self._reported = 0             # request numbers sent / known to the child
        self._child_busy = False
        self._done: RpmAdvice | None = None
        ctx = multiprocessing.get_context("spawn")
        self._requests, self._reports = ctx.Queue(), ctx.Queue()
        self._process = ctx.Process(target=_serve_advice, args=(self._requests, self._reports, os.getpid(), start),
                                    name="drillstring-advice", daemon=False)   # (daemons cannot have children)
        self._process.start()

    @property
    def pid(self) -> int | None:
        return self._process.pid if self._process is not None else None

    @property
    def busy(self) -> bool:
        return self._sent > self._reported or self._child_busy

    def submit(self, cfg: ModelConfig, rpm: float) -> None:
        self._sent += 1
        self._model_hash = config_hash(cfg)
        self._note_asked(cfg, rpm)
        self._requests.put((self._sent, cfg, float(rpm)))

    def poll(self) -> RpmAdvice | None:
        """An advice finished since the last poll (of the newest model), or None."""
        while True:
            try:
                report = self._reports.get_nowait()
            except (queue.Empty, OSError, ValueError):
                break
            if report[0] == "advice":
                if report[1].config_hash == self._model_hash:
                    self._done = self.latest = report[1]
            else:
                _, self._reported, self._child_busy, self.error, self.cancelled = report
        if self._process is not None and not self._process.is_alive() and self.error is None:
            self.error = f"the advice process exited (code {self._process.exitcode})"
        done, self._done = self._done, None
        return done

    def close(self, timeout_s: float = 0.3) -> None:
        """Ask the advice process to end (it kills its workers and exits); after ``timeout_s``
        [s] SIGKILL its process group (a child still starting, or stuck)."""
        process, self._process = self._process, None
        if process is not None:
            stop_process(process, self._requests, self._reports, timeout_s, timeout_s, _kill_group)
