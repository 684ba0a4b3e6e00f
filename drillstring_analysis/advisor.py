"""The rpm advisor: where around the current rpm is the motion periodic?

    advice = advise_rpm(cfg, 55.0)                   # rpm 40..70 at 0.5, independent starts
    advice.text()                                   # "<= 49.5, 61.0-70.0"
    advice.to_dict()                                # bands, lambda and regime per point, model hash, time

A plain library function on the sweep engine (:mod:`drillstring_analysis.engine`), for the
analysis node to run in the background: pass the node's engine (``Engine(scheduler=...)`` for
a cluster) and a ``threading.Event`` that a newer model change sets; the advice then stops at
the next finished point, cancelling what is still queued (:class:`AdviceCancelled`).  Points
go through the sweep cache when one is given, so asking twice for the same model is instant.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from drillstring_sim.config import ModelConfig

from .engine import Engine, config_hash
from .operating_point import AnalysisSettings
from .sweep import Grid, PointCache, run_grid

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

    def check_cancel(result, pid, point):
        if cancel is not None and cancel.is_set():
            raise AdviceCancelled(f"advice around {rpm:g} rpm cancelled")

    if cancel is not None and cancel.is_set():
        raise AdviceCancelled(f"advice around {rpm:g} rpm cancelled")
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
        raise RuntimeError(f"rpm advice: {len(result.errors)} point(s) failed: {result.errors}")
    points = [result.results[(0, i)] for i in range(len(grid.rpms))]
    return RpmAdvice(
        rpm=float(rpm), bands=periodic_bands(grid.rpms, [is_periodic(p.max_lyapunov, p.regime) for p in points]),
        points=[{"rpm": r, "max_lyapunov": p.max_lyapunov, "regime": p.regime} for r, p in zip(grid.rpms, points)],
        config_hash=config_hash(cfg), computed_at=time.time(), wall_time_s=time.perf_counter() - wall0)
