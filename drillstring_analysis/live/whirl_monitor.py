"""Whirl on the live system: :class:`LateralWhirl`, a sliding window of ``/drillstring/lateral_state``.

The analysis node feeds it every lateral sample it reads (and a test or the replay can feed
recorded ones): ``feed_state(t, names, position, velocity, effort)``, the arrays of
:meth:`~.core.AnalysisCore.feed_lateral_state`.  Every ``update_period_s`` of
sample time it returns a :class:`WhirlUpdate` over the last ``window_s``:

* the **midspan** orbit ``x + i y`` -- the point that moves most -- gives the whirl direction,
  frequency and share (:func:`drillstring_analysis.drillstring.whirl.whirl`);
* the **lower stabilizer** gives the contact: in contact while its wellbore contact force
  (the lateral_state effort, x and y) is nonzero; sustained at the whirl settings'
  ``sustained_fraction`` of the window.  Its own direction is reported as well.

The lateral regime word (:meth:`LateralWhirl.regime`): ``chaotic lateral`` while the chaos flag
is set; else the held whirl word of the estimates: ``forward whirl`` / ``backward whirl`` when
the midspan whirls in that direction *and* the lower stabilizer is in contact for at least
``contact_threshold`` of the window (a whirl that keeps the string on the wall -- the
synchronous forward orbit of the imbalance without contact is the normal motion, not a
dysfunction; the rule and the 0.5 of the coupled map's classifier,
:mod:`drillstring_analysis.studies.coupled_point`, so the live word and the map's agree), else
``stable`` (:func:`whirl_word`); ``waiting`` before the first estimate.

One steady motion gets one steady word.  During stick-slip the lateral motion follows the
torsional cycle (still while the bit sticks, a whirl burst while it slips), so a window of a
fixed span would see a varying share of slip and its word would follow the cycle's phase.
While the torsional state shows stick-slip (:meth:`LateralWhirl.follow_torsion`, fed by
:class:`~.dysfunctions.Dysfunctions`) the window therefore spans whole cycles of its period:
the fewest at least ``window_s`` and at least ``stick_slip_cycles``.  And the word reported
changes only once a new word has held for ``hold_s`` of sample time (the first estimate's word
is reported at once), as the stick-slip flag holds its change; the chaos flag has its own hold.

The window is resampled onto a uniform grid at the median sample interval (the thinning under
load leaves uneven spacing); a gap longer than ``max_gap_s`` restarts it (counted as ``gap``).
Malformed and out-of-order samples are counted in :attr:`LateralWhirl.dropped` and skipped (the
analysis core counts the same messages under its own keys).

May import: numpy, ``drillstring_sim.interface``, ``drillstring_analysis.drillstring``, ``.samples``; no rclpy.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from drillstring_sim.interface import LATERAL_NAMES, NOT_AVAILABLE, diagnostic_text

from drillstring_analysis.chaos import regimes
from drillstring_analysis.drillstring.stick_slip import STABLE
from drillstring_analysis.drillstring.whirl import CHAOTIC_LATERAL, WhirlEstimate, WhirlSettings, whirl

from .samples import NameMap, SampleError, parse_lateral_state

#: The /diagnostics key of the lateral word (the replay reads it back from recorded statuses).
LATERAL_REGIME_KEY = "lateral_regime"

#: Columns of a lateral sample (LATERAL_NAMES order) kept: the midspan and the lower stabilizer, x and y.
KEPT = np.array([0, 1, 4, 5])
#: The lower stabilizer's x and y columns (its contact force in the effort).
STABILIZER_X, STABILIZER_Y = 4, 5


@dataclass(frozen=True)
class WhirlMonitorSettings:
    window_s: float = 10.0          # span analysed [s]: 10 revolutions at 60 rpm, 0.1 Hz resolution
    min_span_s: float = 2.0         # no estimate from less [s]
    update_period_s: float = 1.0    # sample time between estimates [s]
    max_gap_s: float = 1.0          # a longer gap between samples restarts the window [s]
    contact_threshold: float = 0.5  # lower-stabilizer contact fraction that makes a whirl a regime
    stick_slip_cycles: int = 2      # during stick-slip the window spans at least this many whole cycles
    hold_s: float = 10.0            # a new whirl word is reported once it has held this long [s]
    whirl: WhirlSettings = WhirlSettings()

    def __post_init__(self) -> None:
        for name in ("window_s", "min_span_s", "update_period_s", "max_gap_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be a finite number > 0 s, got {value!r}")
        if not (isinstance(self.hold_s, (int, float)) and math.isfinite(self.hold_s) and self.hold_s >= 0):
            raise ValueError(f"hold_s: must be a finite number >= 0 s, got {self.hold_s!r}")
        if not (isinstance(self.stick_slip_cycles, int) and self.stick_slip_cycles >= 1):
            raise ValueError(f"stick_slip_cycles: must be an integer >= 1, got {self.stick_slip_cycles!r}")
        if not self.min_span_s <= self.window_s:
            raise ValueError(f"min_span_s: must be <= window_s ({self.window_s}), got {self.min_span_s!r}")
        if not (math.isfinite(self.contact_threshold) and 0.0 < self.contact_threshold <= 1.0):
            raise ValueError(f"contact_threshold: must be in (0, 1], got {self.contact_threshold!r}")


@dataclass(frozen=True)
class WhirlUpdate:
    t: float                        # newest sample [s]
    midspan: WhirlEstimate          # direction, frequency, share (no contact at midspan)
    stabilizer: WhirlEstimate       # the lower stabilizer: its direction and contact

    @property
    def period_s(self) -> float | None:
        """Period of the midspan whirl [s] (None without a decided direction)."""
        f = abs(self.midspan.frequency_hz)
        return 1.0 / f if self.midspan.regime and f > 0 else None


def whirl_word(update: WhirlUpdate, contact_threshold: float) -> str:
    """The whirl word of one estimate (module docstring): a whirl with the lower stabilizer in
    contact for at least ``contact_threshold`` of the window, else stable."""
    contact = update.stabilizer.contact_fraction
    if contact is not None and contact >= contact_threshold and update.midspan.regime:
        return update.midspan.regime
    return STABLE


class HeldWord:
    """A word that changes only once a new one has been seen for ``hold_s`` of sample time
    without interruption; the first word is taken at once.  :attr:`value` is None before it."""

    def __init__(self, hold_s: float):
        self.hold_s = float(hold_s)
        self.value: str | None = None
        self._pending: str | None = None    # the new word waiting out its hold
        self._since = 0.0                   # sample time it was first seen [s]

    def update(self, t: float, word: str) -> bool:
        """Account the word of the estimate at ``t`` [s]; True when :attr:`value` changed."""
        if self.value is None or (word != self.value and self.hold_s == 0.0):
            self.value, self._pending = word, None
            return True
        if word == self.value:
            self._pending = None
            return False
        if word != self._pending:
            self._pending, self._since = word, float(t)
        if t - self._since < self.hold_s:
            return False
        self.value, self._pending = word, None
        return True


class LateralWhirl:
    """The whirl of the live lateral state (see the module docstring)."""

    def __init__(self, settings: WhirlMonitorSettings = WhirlMonitorSettings()):
        self.settings = settings
        self.dropped: dict[str, int] = {}
        self.last: WhirlUpdate | None = None
        self._names = NameMap(LATERAL_NAMES)
        # one deque per column (np.fromiter reads them in microseconds): time, midspan x, y,
        # stabilizer x, y, contact 0/1 (nan: no contact force in the samples)
        self._columns: tuple[deque[float], ...] = tuple(deque() for _ in range(6))
        self._next_update: float | None = None
        self._cycle_s: float | None = None      # the stick-slip period the window follows [s]
        self.word = HeldWord(settings.hold_s)

    def follow_torsion(self, stick_slip: bool | None, period_s: float | None) -> None:
        """The torsional state's verdict: while it is stick-slip the window spans whole cycles of
        the last period measured (``period_s`` None: keep the last); otherwise ``window_s``."""
        if not stick_slip:
            self._cycle_s = None
        elif period_s is not None and math.isfinite(period_s) and period_s > 0:
            self._cycle_s = float(period_s)

    @property
    def window_s(self) -> float:
        """The span analysed now [s]: ``window_s``, or during stick-slip the fewest whole cycles
        at least that long and at least ``stick_slip_cycles``."""
        s, cycle = self.settings, self._cycle_s
        if cycle is None:
            return s.window_s
        return cycle * max(s.stick_slip_cycles, math.ceil(s.window_s / cycle - 1e-9))

    def _skip(self, reason: str) -> None:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1

    def feed_state(self, t: float, names, position, velocity, effort=()) -> WhirlUpdate | None:
        """One lateral_state sample as JointState arrays (effort = contact force [N], may be
        empty: then no contact is known); returns the update when one falls due."""
        try:
            sample = parse_lateral_state(t, names, position, velocity, effort, self._names)
        except SampleError as err:
            self._skip(err.reason)
            return None
        return self.feed(sample.t, sample.position, sample.effort)

    def feed(self, t: float, position: np.ndarray, effort: np.ndarray) -> WhirlUpdate | None:
        """A parsed sample: ``position`` (6,) [m] and ``effort`` (6,) [N] or (0,) in LATERAL_NAMES order."""
        if not math.isfinite(t):
            self._skip("non_finite")
            return None
        times = self._columns[0]
        if times and t <= times[-1]:
            self._skip("out_of_order")
            return None
        if times and t - times[-1] > self.settings.max_gap_s:
            self._skip("gap")
            for c in self._columns:
                c.clear()
        contact = float(effort[STABILIZER_X] != 0.0 or effort[STABILIZER_Y] != 0.0) if len(effort) else math.nan
        for column, value in zip(self._columns, (float(t), *position[KEPT].tolist(), contact)):
            column.append(value)
        while times[0] < t - self.window_s:
            for c in self._columns:
                c.popleft()
        if self._next_update is None:
            self._next_update = t + self.settings.update_period_s
        if t < self._next_update:
            return None
        period = self.settings.update_period_s
        self._next_update += period * math.floor((t - self._next_update) / period + 1.0)
        return self.update()

    def update(self) -> WhirlUpdate | None:
        """The estimate over the current window (also kept as :attr:`last`); None while the
        window is shorter than ``min_span_s``."""
        times = self._columns[0]
        if len(times) < 2 or times[-1] - times[0] < self.settings.min_span_s:
            return None
        xy, contact, dt = self._uniform_window()
        s = self.settings.whirl
        self.last = WhirlUpdate(times[-1], whirl(xy[:, 0], xy[:, 1], dt, settings=s),
                                whirl(xy[:, 2], xy[:, 3], dt, contact, settings=s))
        self.word.update(self.last.t, whirl_word(self.last, self.settings.contact_threshold))
        return self.last

    def _uniform_window(self) -> tuple[np.ndarray, np.ndarray | None, float]:
        """The window on a uniform grid at the median interval: (n, 4) x, y of both points,
        the contact flags (None when the samples carry no contact force), dt [s]."""
        t, *xy, c = (np.fromiter(column, float, len(column)) for column in self._columns)
        dt = float(np.median(np.diff(t)))
        grid = t[0] + dt * np.arange(int(round((t[-1] - t[0]) / dt)) + 1)
        grid = grid[grid <= t[-1] + 1e-9 * dt]
        columns = np.column_stack([np.interp(grid, t, v) for v in xy])
        contact = None if np.isnan(c).any() else np.interp(grid, t, c) >= 0.5
        return columns, contact, dt

    def regime(self, chaotic: bool | None) -> str:
        """The lateral regime word (module docstring); ``chaotic``: the live chaos flag."""
        if chaotic:
            return CHAOTIC_LATERAL
        return regimes.WAITING if self.word.value is None else self.word.value

    def key_values(self, chaotic: bool | None) -> dict[str, str]:
        """/diagnostics key values (strings; NOT_AVAILABLE for what is not known yet)."""
        u = self.last
        mid = u.midspan if u else None
        stab = u.stabilizer if u else None
        values = {LATERAL_REGIME_KEY: self.regime(chaotic),
                  "whirl_direction": mid.direction if mid and mid.ready else NOT_AVAILABLE,
                  "whirl_frequency_hz": diagnostic_text(mid.frequency_hz if mid and mid.ready else None, "+.4f"),
                  "whirl_period_s": diagnostic_text(u.period_s if u else None, ".4g"),
                  "whirl_share": diagnostic_text(mid.share if mid and mid.ready else None, ".3f"),
                  "stabilizer_whirl_direction": stab.direction if stab and stab.ready else NOT_AVAILABLE,
                  "stabilizer_contact_fraction": diagnostic_text(stab.contact_fraction if stab else None, ".3f"),
                  "stabilizer_sustained_contact": str(bool(stab and stab.sustained_contact)).lower(),
                  "whirl_status": "ok" if mid and mid.ready else (mid.reason if mid else "collecting"),
                  "whirl_window_s": f"{self.window_s:.4g}"}
        values.update({f"dropped_whirl.{k}": str(n) for k, n in sorted(self.dropped.items())})
        return values
