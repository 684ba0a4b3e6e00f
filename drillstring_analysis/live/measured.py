"""Chaos from a live measured signal: a sliding window of samples and a periodic verdict.

:class:`MeasuredChaosCore` is what the analysis node runs for ``source:=measured`` (and what
tests and the replay drive without DDS): ``feed(t, values)`` per received sample (malformed or
out-of-order samples are counted and skipped; a gap -- samples lost on the way, or a jump in
the stamps -- is counted and restarts the window, so the analysis never bridges it), ``feed_message(msg, now_s)`` does the same for a decoded message and the configured field
paths (``data``, ``linear_acceleration.x``, ``position[0]``, a JointState name); ``update()``
every ``update_period_s`` analyses
the last ``window_s`` seconds with :data:`LIVE_SETTINGS` (a smaller analysis than the batch
default, about 0.2 s of CPU for a 120 s window at 200 Hz, 2 channels) and returns a
:class:`MeasuredVerdict`, or None while the window is shorter than ``min_window_s``.
"""
from __future__ import annotations

import math
import re
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from drillstring_sim.interface import DiagnosticLevel, diagnostic_text, message_seconds

from drillstring_analysis.chaos import regimes
from drillstring_analysis.chaos.data.analysis import DataChaosSettings, analyse

from .timeline import SampleTimeline

#: The analysis per update: fewer references, points and surrogate samples than the batch default.
LIVE_SETTINGS = DataChaosSettings(n_ref=500, min_points=2000, max_points=4000, surrogate_length=1024,
                                  zero_one_max_points=2000, max_dimension=8)


#: A forward step longer than this many mean sample intervals of the window is a jump in time (a
#: stalled sensor, a restarted recording), also on a stream stamped at receive time, whose
#: jittered spacing the timeline never learns and so never reports single lost samples.
JUMP_INTERVALS = 20.0
#: Keys of the gap counts in ``dropped``: samples lost (as many as the stamps' spacing says), jumps.
LOST, TIME_JUMP = "lost", "time jump"

#: The /diagnostics level of a measured verdict (the rest: WARN).
VERDICT_LEVELS = {regimes.CHAOTIC: DiagnosticLevel.ERROR, regimes.REGULAR: DiagnosticLevel.OK}


@dataclass(frozen=True)
class MeasuredSettings:
    window_s: float = 120.0        # analysed span [s]
    min_window_s: float = 30.0     # no verdict before this much signal [s]
    fields: tuple[str, ...] = ("data",)   # message field per channel (see inputs.field_value)

    @property
    def channels(self) -> int:
        return len(self.fields)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.window_s) and self.window_s > 0):
            raise ValueError(f"window_s: must be > 0 s, got {self.window_s!r}")
        if not (math.isfinite(self.min_window_s) and 0 < self.min_window_s <= self.window_s):
            raise ValueError(f"min_window_s: must be in (0, window_s], got {self.min_window_s!r}")
        if not self.fields or not all(isinstance(f, str) and f.strip() for f in self.fields):
            raise ValueError(f"measured_field: give at least one field path, got {self.fields!r}")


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
    regime: str = ""                          # the verdict, or "limit cycle" for a repeating regular one
    limit_cycle: dict | None = None           # period_s, amplitude, variation_percent (a limit cycle)

    @property
    def chaotic(self) -> bool:
        return self.verdict == regimes.CHAOTIC

    def key_values(self) -> dict[str, str]:
        """Diagnostics key values (strings), ``source`` = measured."""
        low, high = self.max_lyapunov_range
        values = {"source": "measured", "verdict": self.verdict, "regime": self.regime or self.verdict,
                  "max_lyapunov_1_s": diagnostic_text(self.max_lyapunov, "+.4f"),
                  "max_lyapunov_range_1_s": f"[{diagnostic_text(low, '+.4f')}, "
                                            f"{diagnostic_text(high, '+.4f')}]",
                  "zero_one_K": diagnostic_text(self.zero_one_K, ".3f"), "surrogate_rank": str(self.surrogate_rank),
                  "window_s": f"{self.span_s:.1f}", "window_samples": str(self.samples),
                  "update_cpu_s": f"{self.cpu_time_s:.3f}", "reasons": "; ".join(self.reasons)}
        if self.limit_cycle:
            values.update({"limit_cycle_period_s": f"{self.limit_cycle['period_s']:.4g}",
                           "limit_cycle_amplitude": f"{self.limit_cycle['amplitude']:.4g}",
                           "limit_cycle_variation_percent": f"{self.limit_cycle['variation_percent']:.2f}"})
        return values


class MeasuredChaosCore:
    """Sliding window of a measured series and the data-path verdict over it."""

    def __init__(self, settings: MeasuredSettings = MeasuredSettings(),
                 analysis: DataChaosSettings = LIVE_SETTINGS):
        self.settings = settings
        self.analysis = analysis
        self.samples: deque[tuple[float, np.ndarray]] = deque()
        self.dropped: dict[str, int] = {}
        self.received = 0                       # samples accepted into a window
        self.timeline = SampleTimeline()
        self.last: MeasuredVerdict | None = None
        self._flag: bool | None = None

    def feed_message(self, msg, now_s: float) -> str | None:
        """Add one decoded message (any object with the configured fields: an rclpy message,
        an MCAP-decoded one); time from :func:`drillstring_sim.interface.message_seconds`: the header stamp (sample time, simulated or
        not), or ``now_s`` [s] (the receive time) without one, e.g. std_msgs/Float64."""
        t = message_seconds(msg, now_s)
        try:
            values = [field_value(msg, f) for f in self.settings.fields]
        except (KeyError, ValueError, IndexError, TypeError):
            return self._drop("field not in message")
        return self.feed(t, values)

    def _drop(self, reason: str) -> str:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1
        return reason

    def feed(self, t: float, values) -> str | None:
        """Add one sample at time ``t`` [s]; returns the reason when it is skipped (and counts it).
        A sample after a gap is kept and starts a new window (the gap is counted)."""
        v = np.asarray(values, dtype=float).ravel()
        reason = self._invalid(t, v)
        if reason:
            return self._drop(reason)
        check = self.timeline.check(t, JUMP_INTERVALS * self._mean_interval(), True)
        if check.kind in ("duplicate", "out_of_order"):
            return self._drop("out of order")
        if check.kind != "ok":
            self._restart_window(check)
        self.timeline.last_t = t
        self.received += 1
        self.samples.append((float(t), v))
        while self.samples and self.samples[0][0] < t - self.settings.window_s:
            self.samples.popleft()
        return None

    def _invalid(self, t: float, v: np.ndarray) -> str | None:
        if not math.isfinite(t):
            return "non-finite time"
        if len(v) != self.settings.channels:
            return f"{len(v)} values for {self.settings.channels} channels"
        if not np.all(np.isfinite(v)):
            return "non-finite value"
        return None

    def _mean_interval(self) -> float:
        """The window's mean sample interval [s] (inf before two samples)."""
        return self.span_s / (len(self.samples) - 1) if len(self.samples) > 1 else math.inf

    def _restart_window(self, check) -> None:
        """Samples are missing before this one (``check.kind`` lost) or time jumped: counted, and
        the window starts again, as the model path's estimate restarts after lost samples --
        interpolating over the gap would analyse two pieces of orbit as one."""
        key, count = (LOST, check.missing) if check.kind == "lost" else (TIME_JUMP, 1)
        self.dropped[key] = self.dropped.get(key, 0) + count
        self.samples.clear()
        self.timeline.forget_spacing()

    @property
    def span_s(self) -> float:
        return self.samples[-1][0] - self.samples[0][0] if len(self.samples) > 1 else 0.0

    def window(self) -> tuple[np.ndarray, float]:
        """The window on a uniform grid at the median sample interval (linear interpolation
        over the jitter of live delivery; it holds no gap): (values (n, channels), dt [s])."""
        t = np.array([s[0] for s in self.samples])
        v = np.array([s[1] for s in self.samples])
        dt = float(np.median(np.diff(t)))
        grid = t[0] + dt * np.arange(int((t[-1] - t[0]) / dt) + 1)
        return np.column_stack([np.interp(grid, t, v[:, c]) for c in range(v.shape[1])]), dt

    def update(self) -> MeasuredVerdict | None:
        """The verdict (also kept as :attr:`last`, and the flag updated) over the current window (None while it is shorter than ``min_window_s``
        or the signal cannot be analysed -- the reason is counted under ``dropped``)."""
        if self.span_s < self.settings.min_window_s:
            return None
        cpu0 = time.process_time()
        values, dt = self.window()
        try:
            r = analyse(values, dt, self.analysis)
        except ValueError as err:
            self._drop(f"window not analysable ({err})")
            return None
        verdict = MeasuredVerdict(self.samples[-1][0], r.verdict, r.max_lyapunov, r.max_lyapunov_range,
                                  r.zero_one_K, r.surrogate_rank, tuple(r.reasons), len(values),
                                  self.span_s, time.process_time() - cpu0, r.regime, r.details.get("limit_cycle"))
        self.last = verdict
        flag = regimes.chaos_flag(verdict.verdict)      # undetermined leaves the flag as it was
        self._flag = self._flag if flag is None else flag
        return verdict

    @property
    def flag(self) -> bool | None:
        """The chaos flag from the latest decisive verdict (None before one)."""
        return self._flag

    def diagnostics(self, model=None) -> tuple[int, str, dict[str, str]]:
        """(level, message, key values) for /diagnostics.  ``model`` (source:=both) is the model
        path's (level, message, key values, regime): its status leads, the measured figures
        follow under ``measured_*`` keys with ``agreement`` (agree / disagree / unknown)."""
        v = self.last
        if v is None:
            level, message = DiagnosticLevel.WARN, f"measured: collecting ({self.span_s:.1f} of {self.settings.min_window_s:.1f} s)"
            values = {"source": "measured", "verdict": regimes.WAITING, "window_s": f"{self.span_s:.1f}"}
        else:
            level = VERDICT_LEVELS.get(v.verdict, DiagnosticLevel.WARN)
            message = f"measured: {v.regime or v.verdict}" + (
                f", period {v.limit_cycle['period_s']:.3g} s, cycle-to-cycle variation "
                f"{v.limit_cycle['variation_percent']:.1f} %" if v.limit_cycle else
                f", max Lyapunov exponent {diagnostic_text(v.max_lyapunov, '+.3f')} 1/s, "
                f"K = {diagnostic_text(v.zero_one_K, '.2f')}")
            values = v.key_values()
        values["samples_received"] = str(self.received)
        values["samples_dropped"] = str(sum(self.dropped.values()))
        values.update({f"dropped_measured.{k}": str(n) for k, n in sorted(self.dropped.items())})
        if model is None:
            return level, message, values
        m_level, m_message, m_values, regime = model
        both = dict(m_values, source="both", model_regime=regime,
                    agreement=regimes.agreement(regime, None if v is None else v.verdict))
        both.update({f"measured_{k}": val for k, val in values.items() if k != "source"})
        return max(m_level, level), f"{m_message}; {message}", both


_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[([^\]]+)\])?$")


def field_value(msg, path: str) -> float:
    """One number from a decoded ROS 2 message: ``data``, ``linear_acceleration.x``,
    ``position[0]``, ``position[midspan_x]`` (a JointState name) or just ``midspan_x``."""
    names = getattr(msg, "name", None)
    if names is not None and path in names and hasattr(msg, "position"):
        return float(msg.position[list(names).index(path)])
    value = msg
    for part in path.split("."):
        m = _PART.match(part)
        if not m or not hasattr(value, m.group(1)):
            raise KeyError(path)
        value = getattr(value, m.group(1))
        if m.group(2) is not None:
            key = m.group(2)
            index = int(key) if key.lstrip("-").isdigit() else list(getattr(msg, "name", [])).index(key)
            value = value[index]
    return float(value)
