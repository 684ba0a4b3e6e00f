"""Chaos from a live measured signal: a sliding window of samples and a periodic verdict.

:class:`MeasuredChaosCore` is what the analysis node runs for ``source:=measured`` (and what
tests and the replay drive without DDS): ``feed(t, values)`` per received sample (malformed or
out-of-order samples are counted and skipped), ``update()`` every ``update_period_s`` analyses
the last ``window_s`` seconds with :data:`LIVE_SETTINGS` (a smaller analysis than the batch
default, about 0.15 s of CPU for a 120 s window at 200 Hz) and returns a
:class:`MeasuredVerdict`, or None while the window is shorter than ``min_window_s``.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from .analysis import DataChaosSettings, analyse

#: The analysis per update: fewer references, points and surrogate samples than the batch default.
LIVE_SETTINGS = DataChaosSettings(n_ref=500, min_points=2000, max_points=4000, surrogate_length=1024,
                                  zero_one_max_points=2000, max_dimension=8)


@dataclass(frozen=True)
class MeasuredSettings:
    window_s: float = 120.0        # analysed span [s]
    min_window_s: float = 30.0     # no verdict before this much signal [s]
    channels: int = 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.window_s) and self.window_s > 0):
            raise ValueError(f"window_s: must be > 0 s, got {self.window_s!r}")
        if not (math.isfinite(self.min_window_s) and 0 < self.min_window_s <= self.window_s):
            raise ValueError(f"min_window_s: must be in (0, window_s], got {self.min_window_s!r}")
        if self.channels < 1:
            raise ValueError(f"channels: must be >= 1, got {self.channels!r}")


@dataclass(frozen=True)
class MeasuredVerdict:
    t: float                                  # time of the newest sample analysed [s]
    verdict: str                              # chaotic / regular / noise / undetermined
    max_lyapunov: float                       # 1/s
    max_lyapunov_range: tuple[float, float]   # 1/s
    zero_one_K: float
    surrogate_rank: int
    reasons: tuple[str, ...]
    samples: int
    span_s: float
    cpu_time_s: float

    @property
    def chaotic(self) -> bool:
        return self.verdict == "chaotic"

    def key_values(self) -> dict[str, str]:
        """Diagnostics key values (strings), ``source`` = measured."""
        low, high = self.max_lyapunov_range
        return {"source": "measured", "verdict": self.verdict,
                "max_lyapunov_1_s": f"{self.max_lyapunov:+.4f}",
                "max_lyapunov_range_1_s": f"[{low:+.4f}, {high:+.4f}]",
                "zero_one_K": f"{self.zero_one_K:.3f}", "surrogate_rank": str(self.surrogate_rank),
                "window_s": f"{self.span_s:.1f}", "window_samples": str(self.samples),
                "update_cpu_s": f"{self.cpu_time_s:.3f}", "reasons": "; ".join(self.reasons)}


class MeasuredChaosCore:
    """Sliding window of a measured series and the data-path verdict over it."""

    def __init__(self, settings: MeasuredSettings = MeasuredSettings(),
                 analysis: DataChaosSettings = LIVE_SETTINGS):
        self.settings = settings
        self.analysis = analysis
        self.samples: deque[tuple[float, np.ndarray]] = deque()
        self.dropped: dict[str, int] = {}
        self.last: MeasuredVerdict | None = None

    def feed(self, t: float, values) -> str | None:
        """Add one sample at time ``t`` [s]; returns the reason when it is skipped (and counts it)."""
        v = np.asarray(values, dtype=float).ravel()
        reason = None
        if not math.isfinite(t):
            reason = "non-finite time"
        elif len(v) != self.settings.channels:
            reason = f"{len(v)} values for {self.settings.channels} channels"
        elif not np.all(np.isfinite(v)):
            reason = "non-finite value"
        elif self.samples and t <= self.samples[-1][0]:
            reason = "out of order"
        if reason:
            self.dropped[reason] = self.dropped.get(reason, 0) + 1
            return reason
        self.samples.append((float(t), v))
        while self.samples and self.samples[0][0] < t - self.settings.window_s:
            self.samples.popleft()
        return None

    @property
    def span_s(self) -> float:
        return self.samples[-1][0] - self.samples[0][0] if len(self.samples) > 1 else 0.0

    def window(self) -> tuple[np.ndarray, float]:
        """The window on a uniform grid at the median sample interval (linear interpolation
        over the jitter and gaps of live delivery): (values (n, channels), dt [s])."""
        t = np.array([s[0] for s in self.samples])
        v = np.array([s[1] for s in self.samples])
        dt = float(np.median(np.diff(t)))
        grid = t[0] + dt * np.arange(int((t[-1] - t[0]) / dt) + 1)
        return np.column_stack([np.interp(grid, t, v[:, c]) for c in range(v.shape[1])]), dt

    def update(self) -> MeasuredVerdict | None:
        """The verdict over the current window (None while it is shorter than ``min_window_s``
        or the signal cannot be analysed -- the reason is counted under ``dropped``)."""
        if self.span_s < self.settings.min_window_s:
            return None
        cpu0 = time.process_time()
        values, dt = self.window()
        try:
            r = analyse(values, dt, self.analysis)
        except ValueError as err:
            key = f"window not analysable ({err})"
            self.dropped[key] = self.dropped.get(key, 0) + 1
            return None
        self.last = MeasuredVerdict(self.samples[-1][0], r.verdict, r.max_lyapunov, r.max_lyapunov_range,
                                    r.zero_one_K, r.surrogate_rank, tuple(r.reasons), len(values),
                                    self.span_s, time.process_time() - cpu0)
        return self.last
