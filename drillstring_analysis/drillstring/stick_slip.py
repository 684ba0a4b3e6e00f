"""Stick-slip from a bit-speed series: severity, stick fraction, cycle period and a flag.

Severity (the stick-slip index)
-------------------------------
``SSI = (w_max - w_min) / (2 w_mean)`` of the bit speed over a window of whole cycles: half the
peak-to-peak speed over the mean, the definition of Kyllingstad & Nessjoen (2009, "A new
stick-slip prevention system", SPE/IADC 119660) and of the stick-slip severity most downhole
tools log.  Sources differ in two ways; this module follows the form above because:

* the factor 2 (some divide the whole peak-to-peak by the mean): with it the index is the
  relative amplitude, so a speed ``w_mean (1 + a sin)`` gives exactly ``a``, and ``SSI = 1`` is
  where the bit of a symmetric oscillation just touches zero speed -- the start of sticking.
  A full stick-slip cycle (``w_min = 0``) gives ``w_max / (2 w_mean)``: 1-1.5 for the bit peaks
  of 2-3x the surface speed reported from the field, 1.94 for the field preset at 60 rpm
  (peak 3.9x);
* the bit's own mean, not the surface speed (some divide by the rotary speed): over whole
  cycles the two are equal (the string cannot wind up without end), and the measured path has
  one speed signal -- dividing by the window's own mean needs no second one and no set point.

The window is the last whole cycles within ``window_s``: the samples from the first to the
last upward crossing of the mean.  A crossing needs a rise from below ``-crossing_band`` to
above ``+crossing_band`` times the mean speed, so sensor noise makes none (the detector is
:func:`drillstring_analysis.chaos.data.cycles.upward_crossings`).  A signal without
``min_cycles`` whole cycles in the window (a steady rotation, noise) is measured over the whole
window and has no period.  The default window, 30 s, holds two whole cycles of the slowest
field stick-slip (10 s) and is kept short because the severity falls only once the last big
cycle has left it: the flag clears about ``window_s + hold_s`` after the stick-slip stops.  The
mean is the time average of the samples joined by straight lines, so uneven sampling does not
bias it.

Stick fraction: the share of the same span's time with ``|w| < stick_band * |w_mean|`` (a band
relative to the mean, so the series may be in rad/s or rpm).  Period: the median time between
successive upward crossings [s].

Flag (:class:`HysteresisFlag`, the shape of the live chaos flag's hysteresis): it sets once the
severity has stayed at or above ``on_threshold`` for ``hold_s`` and clears once it has stayed
below ``off_threshold`` as long; a value between them breaks the run; ``None`` until the first
decision.  Defaults: on at 0.8, the upper part of the moderate band of the scale the index is
commonly read on (below 0.5 low, 0.5-1 moderate, above 1 severe: the bit stops), so the flag
sets before the bit sticks every cycle; off at 0.5, the top of the low band; a hold of 10 s,
one to five field stick-slip periods (2-10 s).

:class:`StickSlipMonitor` is the streaming form (``feed(t, w_bit)`` per sample, an estimate
every ``update_period_s`` of sample time); :func:`severity` the batch one (the ``data_chaos
--kind speed`` CLI).  No number out is ever NaN: an estimate that cannot be made has
``ready = False`` and says why in ``reason``.

May import: numpy, ``drillstring_analysis.chaos``.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from drillstring_analysis.chaos.data.cycles import upward_crossings

__all__ = ["STICK_SLIP", "STABLE", "StickSlipSettings", "StickSlipEstimate", "HysteresisFlag", "StickSlipUpdate",
           "StickSlipMonitor", "severity", "series_summary"]

#: The torsional regime words (/diagnostics): the flag set, the flag clear.
STICK_SLIP, STABLE = "stick-slip", "stable"


@dataclass(frozen=True)
class StickSlipSettings:
    window_s: float = 30.0          # span analysed [s]: the last whole cycles within it (>= 2 of a 10 s period)
    min_span_s: float = 10.0        # no estimate from less signal [s]
    min_cycles: int = 2             # whole cycles below which the whole window is measured, no period
    crossing_band: float = 0.1      # hysteresis of the mean crossings, fraction of |mean speed|
    stick_band: float = 0.05        # |w| below this fraction of |mean speed| is stuck
    on_threshold: float = 0.8       # severity that sets the flag (held hold_s)
    off_threshold: float = 0.5      # severity below which the flag clears (held hold_s)
    hold_s: float = 10.0            # [s]
    update_period_s: float = 1.0    # sample time between streaming estimates [s]

    def __post_init__(self) -> None:
        positive = ("window_s", "min_span_s", "crossing_band", "stick_band", "on_threshold", "update_period_s")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
        if not self.min_span_s <= self.window_s:
            raise ValueError(f"min_span_s: must be <= window_s ({self.window_s}), got {self.min_span_s!r}")
        if not (isinstance(self.min_cycles, int) and self.min_cycles >= 1):
            raise ValueError(f"min_cycles: must be an integer >= 1, got {self.min_cycles!r}")
        if not (math.isfinite(self.off_threshold) and 0 <= self.off_threshold <= self.on_threshold):
            raise ValueError(f"off_threshold: must be in [0, on_threshold], got {self.off_threshold!r}")
        if not (math.isfinite(self.hold_s) and self.hold_s >= 0):
            raise ValueError(f"hold_s: must be a finite number >= 0 s, got {self.hold_s!r}")


@dataclass(frozen=True)
class StickSlipEstimate:
    t: float                    # time of the newest sample [s]
    ready: bool                 # False: no estimate (``reason`` says why; the numbers are 0)
    reason: str                 # "" when ready, else e.g. "too short: 4.0 s of signal, need 10.0 s"
    severity: float = 0.0       # (w_max - w_min) / (2 w_mean) over ``span_s``
    stick_fraction: float = 0.0 # share of ``span_s`` with |w| in the stick band
    period_s: float | None = None   # median cycle period [s]; None with fewer than min_cycles cycles
    cycles: int = 0             # whole cycles measured (0: the whole window, no cycle found)
    mean_speed: float = 0.0     # time-weighted mean over ``span_s`` (units of the series)
    span_s: float = 0.0         # span measured [s]

    def brief(self) -> dict:
        """JSON-ready figures (no NaN: ``period_s`` is None without cycles) and a one-line ``text``."""
        return {"ready": self.ready, "reason": self.reason, "severity": self.severity,
                "stick_fraction": self.stick_fraction, "period_s": self.period_s, "cycles": self.cycles,
                "mean_speed": self.mean_speed, "span_s": self.span_s, "text": self.text()}

    def text(self) -> str:
        if not self.ready:
            return f"stick-slip: no estimate ({self.reason})"
        period = (f"period {self.period_s:.4g} s over {self.cycles} cycles" if self.period_s is not None
                  else "no whole cycle (whole window measured)")
        return (f"stick-slip severity {self.severity:.3f}, stick fraction {self.stick_fraction:.3f}, "
                f"{period}, mean speed {self.mean_speed:.4g}")


def _not_ready(t: float, reason: str) -> StickSlipEstimate:
    return StickSlipEstimate(float(t), False, reason)


def _time_weights(t: np.ndarray) -> np.ndarray:
    """Each sample's share of time: half the intervals on either side (trapezoid weights)."""
    gaps = np.diff(t)
    return 0.5 * (np.r_[0.0, gaps] + np.r_[gaps, 0.0])


def _check_series(t: np.ndarray, w: np.ndarray) -> None:
    if t.ndim != 1 or w.shape != t.shape:
        raise ValueError(f"w_bit: must be one speed per time, got shapes {w.shape} and {t.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(w))):
        raise ValueError("w_bit: times and speeds must be finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError("t: sample times must increase strictly")


def _whole_cycles(t: np.ndarray, w: np.ndarray, s: StickSlipSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, speeds from the first to the last upward mean crossing (the crossings themselves
    interpolated in, so the span is whole cycles to rounding), and the crossing times [s]; the
    whole series and no crossings when fewer than ``min_cycles`` cycles are found."""
    level = _mean(t, w)
    x = w - level
    spread = float(np.std(x))
    up = upward_crossings(x, s.crossing_band * abs(level) / spread) if spread > 0 else np.empty(0)
    if len(up) < s.min_cycles + 1:
        return t, w, np.empty(0)
    times = np.interp(up, np.arange(len(t)), t)
    inside = slice(int(math.floor(up[0])) + 1, int(math.floor(up[-1])) + 1)
    return np.r_[times[0], t[inside], times[-1]], np.r_[level, w[inside], level], times


def _mean(t: np.ndarray, w: np.ndarray) -> float:
    """Time average of the piecewise-linear signal through the samples (the trapezoid rule,
    written out: numpy < 2 has no ``trapezoid``)."""
    return float(np.dot(_time_weights(t), w) / (t[-1] - t[0]))


def severity(t, w_bit, settings: StickSlipSettings = StickSlipSettings()) -> StickSlipEstimate:
    """Severity, stick fraction and period of a bit-speed series (times ``t`` [s], strictly
    increasing; ``w_bit`` in any speed unit) over its whole cycles -- the batch form.  Raises
    ValueError naming the field for malformed input; a series that is too short or has no mean
    speed gives an estimate with ``ready = False``."""
    t, w = np.asarray(t, dtype=float), np.asarray(w_bit, dtype=float)
    _check_series(t, w)
    if len(t) < 3 or t[-1] - t[0] < settings.min_span_s:
        span = t[-1] - t[0] if len(t) else 0.0
        return _not_ready(t[-1] if len(t) else 0.0,
                          f"too short: {span:.1f} s of signal, need {settings.min_span_s:.1f} s")
    ts, ws, crossings = _whole_cycles(t, w, settings)
    mean = _mean(ts, ws)
    if mean == 0.0:
        return _not_ready(t[-1], "mean speed is 0: the bit does not turn")
    weights = _time_weights(ts)
    stuck = np.abs(ws) < settings.stick_band * abs(mean)
    periods = np.diff(crossings)
    return StickSlipEstimate(
        float(t[-1]), True, "", float((ws.max() - ws.min()) / (2.0 * abs(mean))),
        float(weights[stuck].sum() / weights.sum()), float(np.median(periods)) if len(periods) else None,
        len(periods), mean, float(ts[-1] - ts[0]))


def series_summary(values, dt: float, settings: StickSlipSettings = StickSlipSettings()) -> dict:
    """:meth:`StickSlipEstimate.brief` of a uniformly sampled speed series (``dt`` [s]; one
    channel: shape (n,) or (n, 1)), over its last ``window_s`` -- for ``data_chaos --kind speed``."""
    v = np.asarray(values, dtype=float)
    if v.ndim == 2 and v.shape[1] == 1:
        v = v[:, 0]
    if v.ndim != 1:
        raise ValueError(f"--kind speed: give one speed column, got {v.shape[1]} channels")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be > 0 s, got {dt!r}")
    keep = min(len(v), int(settings.window_s / dt) + 1)
    v = v[len(v) - keep:]
    return severity(dt * np.arange(len(v)), v, settings).brief()


class HysteresisFlag:
    """A flag with hysteresis in value and time (see the module docstring): ``update(t, value)``
    returns True when the flag changed; :attr:`value` is None until the first decision."""

    def __init__(self, on_threshold: float, off_threshold: float, hold_s: float):
        self.on, self.off, self.hold_s = float(on_threshold), float(off_threshold), float(hold_s)
        self.value: bool | None = None
        self._side = 0               # +1 at or above on, -1 below off, 0 between
        self._since = 0.0            # time the current side began [s]

    def update(self, t: float, value: float) -> bool:
        side = 1 if value >= self.on else (-1 if value < self.off else 0)
        if side != self._side:
            self._side, self._since = side, float(t)
        if side == 0 or t - self._since < self.hold_s or self.value is (side > 0):
            return False
        self.value = side > 0
        return True


@dataclass(frozen=True)
class StickSlipUpdate:
    estimate: StickSlipEstimate
    flag: bool | None           # the flag after this estimate (None: not yet decided)
    changed: bool               # the flag changed at this estimate


class StickSlipMonitor:
    """Streaming stick-slip: a sliding window of (t, w_bit) samples, an estimate and the flag
    every ``update_period_s`` of sample time.  Malformed and out-of-order samples are counted
    in :attr:`dropped` (by reason) and skipped."""

    def __init__(self, settings: StickSlipSettings = StickSlipSettings()):
        self.settings = settings
        self.flag = HysteresisFlag(settings.on_threshold, settings.off_threshold, settings.hold_s)
        self.dropped: dict[str, int] = {}
        self.last: StickSlipEstimate | None = None
        self._t: deque[float] = deque()
        self._w: deque[float] = deque()
        self._next_update: float | None = None

    def skip(self, reason: str) -> None:
        """Count a sample skipped for ``reason`` (also by readers that could not decode one)."""
        self.dropped[reason] = self.dropped.get(reason, 0) + 1

    def _rejection(self, t: float, w: float) -> str | None:
        if not math.isfinite(t):
            return "non-finite time"
        if not math.isfinite(w):
            return "non-finite speed"
        if self._t and t <= self._t[-1]:
            return "out of order"
        return None

    def feed(self, t: float, w_bit: float) -> StickSlipUpdate | None:
        """Add one sample (time [s], bit speed); returns the update when one falls due."""
        try:
            t, w = float(t), float(w_bit)
        except (TypeError, ValueError):
            self.skip("not a number")
            return None
        reason = self._rejection(t, w)
        if reason:
            self.skip(reason)
            return None
        self._t.append(t)
        self._w.append(w)
        while self._t[0] < t - self.settings.window_s:
            self._t.popleft()
            self._w.popleft()
        if self._next_update is None:
            self._next_update = t + self.settings.update_period_s
        if t < self._next_update:
            return None
        self._next_update += self.settings.update_period_s * math.floor(
            (t - self._next_update) / self.settings.update_period_s + 1.0)
        return self.update()

    def update(self) -> StickSlipUpdate:
        """The estimate over the current window now (also kept as :attr:`last`), and the flag."""
        if not self._t:
            estimate = _not_ready(0.0, "no samples yet")
        else:
            estimate = severity(np.fromiter(self._t, float), np.fromiter(self._w, float), self.settings)
        self.last = estimate
        changed = estimate.ready and self.flag.update(estimate.t, estimate.severity)
        return StickSlipUpdate(estimate, self.flag.value, changed)
