"""Cycle-to-cycle evidence: is a signal one limit cycle under noise, or does it wander?

A noisy limit cycle (a stick-slip relaxation oscillation, a van der Pol cycle) and a
phase-coherent chaotic flow both beat linear surrogates and both have a divergence curve that
rises; what tells them apart is the sequence of cycles.  The cycles are cut at upward
crossings of the mean (with a hysteresis band, so sensor noise makes no extra crossings);
each has a period and a peak-to-peak amplitude.  On a limit cycle both scatter by the noise
and jitter only (a few per cent), and the scatter has no structure: amplitude n + 1 is not
predicted by amplitude n.  On a chaotic attractor the cycles spread over a band, and the
return map A_{n+1} = f(A_n) is the deterministic one-dimensional map of a Poincare section
(Lorenz 1963, the map of successive maxima; Rossler 1976) -- the nearest-neighbour prediction of
the next amplitude (Sugihara & May 1990) beats the mean by far.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Cycle-to-cycle variation (the larger coefficient of variation of periods and amplitudes) at
#: or below which a signal can be one limit cycle [%]: 1-5 % sensor noise and a little jitter
#: stay below 3.5 % in the benchmark; its chaotic series spread by 11 % (Ueda) or more.
LIMIT_CYCLE_VARIATION = 7.5
#: Return-map prediction error (relative to the scatter) below which the cycles are deterministic.
RETURN_MAP_DETERMINISTIC = 0.5
#: Hysteresis of the crossing detector, in standard deviations of the signal.
HYSTERESIS = 0.2
#: Fewer cycles than this give no cycle statistics.
MIN_CYCLES = 8


@dataclass(frozen=True)
class CycleStatistics:
    n_cycles: int
    period: float                 # median period [samples of the series given]
    amplitude: float              # median peak-to-peak amplitude [units of the series given]
    period_variation: float       # coefficient of variation [%]
    amplitude_variation: float    # [%]
    return_map_error: float       # nearest-neighbour prediction error of A_{n+1} / std(A)

    @property
    def variation(self) -> float:
        """The cycle-to-cycle variation [%]: the larger of the period's and the amplitude's."""
        return max(self.period_variation, self.amplitude_variation)

    def brief(self, dt: float, scale: float) -> dict:
        """JSON detail: period [s] for samples ``dt`` [s] apart, amplitude x ``scale`` (signal units)."""
        return {"period_s": self.period * dt, "amplitude": self.amplitude * scale, "variation_percent": self.variation,
                "period_variation_percent": self.period_variation,
                "amplitude_variation_percent": self.amplitude_variation, "cycles": self.n_cycles,
                "return_map_error": self.return_map_error, "limit_cycle": self.limit_cycle}

    @property
    def limit_cycle(self) -> bool:
        """Small variation and no deterministic structure in it."""
        return self.variation <= LIMIT_CYCLE_VARIATION and not self.return_map_error < RETURN_MAP_DETERMINISTIC


def upward_crossings(x: np.ndarray, hysteresis: float = HYSTERESIS) -> np.ndarray:
    """Fractional sample indices where ``x`` (centred) crosses zero upwards after having been
    below ``-hysteresis`` x std since the last crossing."""
    band = hysteresis * np.std(x)
    state = np.where(x > band, 1, np.where(x < -band, -1, 0))
    armed = np.flatnonzero(state != 0)
    if len(armed) < 2:
        return np.empty(0)
    s = state[armed]
    rises = armed[1:][(s[1:] == 1) & (s[:-1] == -1)]     # first sample above +band after a below
    below = np.flatnonzero(x <= 0)
    j = below[np.searchsorted(below, rises) - 1]          # the last sample <= 0 before each rise
    return j + (-x[j]) / (x[j + 1] - x[j])                 # the zero crossing, interpolated


def return_map_error(a: np.ndarray) -> float:
    """Leave-one-out nearest-neighbour prediction of a_{n+1} from a_n, rms error over std(a):
    ~1.4 for independent scatter, well below 1 for a deterministic map.  In one dimension the
    nearest neighbour is next in sorted order: O(n log n), no n x n matrix."""
    if len(a) < MIN_CYCLES or np.std(a) == 0:
        return float("nan")
    x, y = a[:-1], a[1:]
    order = np.argsort(x, kind="stable")
    xs = x[order]
    gap_left = np.r_[np.inf, np.diff(xs)]
    gap_right = np.r_[np.diff(xs), np.inf]
    rank = np.arange(len(xs))
    nearest = order[np.where(gap_left <= gap_right, rank - 1, rank + 1)]
    pred = np.empty_like(y)
    pred[order] = y[nearest]
    return float(np.sqrt(np.mean((pred - y) ** 2)) / np.std(a))


def cycle_statistics(x: np.ndarray) -> CycleStatistics | None:
    """The cycles of a scalar series (None with fewer than MIN_CYCLES)."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    up = upward_crossings(x)
    if len(up) < MIN_CYCLES + 1:
        return None
    periods = np.diff(up)
    edges = np.round(up).astype(int)
    amp = np.array([np.ptp(x[a:b + 1]) for a, b in zip(edges[:-1], edges[1:])])
    cv = lambda v: float(100 * np.std(v) / np.mean(v))
    return CycleStatistics(len(periods), float(np.median(periods)), float(np.median(amp)), cv(periods), cv(amp),
                           return_map_error(amp))
