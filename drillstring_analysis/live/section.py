"""The midspan motion of the live analysis: the spindle phase, the Poincare section and the spectrum.

:class:`SpindlePhase` unwraps the spindle angle of the modal samples and gives the phase at a
lateral sample's time; :class:`MidspanSection` keeps the section's points (classified every
:data:`POINCARE_CLASSIFY_EVERY` new ones) and the rolling midspan x series of the spectrum.
May import: ``drillstring_analysis.chaos``; no rclpy.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from drillstring_analysis.chaos import poincare, spectrum

from .events import PoincarePoint
from .samples import TWO_PI, ModalSample
from .settings import LiveSettings

#: Modal samples kept to look up the spindle phase of a lateral sample.
PHASE_RECORDS = 16
#: New Poincare points after which the section is classified again.
POINCARE_CLASSIFY_EVERY = 16
#: Fewest lateral samples for a spectrum.
MIN_SPECTRUM_SAMPLES = 64


class SpindlePhase:
    """The unwrapped spindle angle [rad] of the modal samples, remembered by time."""

    def __init__(self):
        self.angle: float | None = None        # of the last sample
        self._records: deque = deque(maxlen=PHASE_RECORDS)   # (t, unwrapped angle, speed)

    def forget(self) -> None:
        """Samples are missing or time jumped: the next angle is taken as it comes."""
        self.angle = None
        self._records.clear()

    def track(self, s: ModalSample, last_t: float | None) -> float:
        """Unwrap the sample's angle (the sim may publish it wrapped) from the last one at ``last_t``."""
        if self.angle is None or last_t is None:
            angle = s.spindle_angle
        else:
            predicted = self.angle + s.spindle_speed * (s.t - last_t)
            angle = s.spindle_angle + TWO_PI * round((predicted - s.spindle_angle) / TWO_PI)
        self.angle = angle
        self._records.append((s.t, angle, s.spindle_speed))
        return angle

    def at(self, t: float, max_gap_s: float) -> float | None:
        """Unwrapped angle at ``t`` from the nearest earlier (else the oldest) modal sample, or
        None if that sample is more than ``max_gap_s`` [s] away."""
        if not self._records:
            return None
        record = self._records[0]
        for rec in reversed(self._records):
            if rec[0] <= t:
                record = rec
                break
        t_m, angle, speed = record
        if abs(t - t_m) > max_gap_s:
            return None
        return angle + speed * (t - t_m)


class MidspanSection:
    """Poincare section (x, vx, y, vy at the section phase) and the spectrum's midspan x series."""

    def __init__(self, settings: LiveSettings):
        self.buffer = poincare.PoincareBuffer(settings.poincare_capacity, settings.poincare_phase_rad)
        self._spectrum: deque = deque(maxlen=int(settings.spectrum_samples))
        self.classification: poincare.PoincareClass | None = None
        self._classified_at, self._total = 0, 0

    def __len__(self) -> int:
        return len(self.buffer)

    def feed(self, t: float, angle: float | None, xy: np.ndarray, vxy: np.ndarray) -> list[PoincarePoint]:
        """Midspan displacement xy [m] and velocity vxy [m/s] into the spectrum and the section."""
        self._spectrum.append((t, float(xy[0])))
        if angle is None:
            return []
        stored = self.buffer.feed(t, angle, np.concatenate([xy, vxy]))
        if not stored:
            return []
        self._total += stored
        times, points = self.buffer.points()
        return [PoincarePoint(float(tp), *map(float, p)) for tp, p in zip(times[-stored:], points[-stored:])]

    def classify(self, max_lyapunov: float, settled_from: float) -> None:
        """Classify the points after ``settled_from`` [s], every POINCARE_CLASSIFY_EVERY new points."""
        n = self._total
        if n - self._classified_at < POINCARE_CLASSIFY_EVERY and self.classification is not None:
            return
        if len(self.buffer) < poincare.DEFAULT_MIN_POINTS:
            return
        times, points = self.buffer.points()
        self._classified_at = n
        self.classification = poincare.classify_poincare(points[times >= settled_from], max_lyapunov=max_lyapunov)

    def regime(self) -> str | None:
        """The section's regime as last classified (None before it is)."""
        return None if self.classification is None else self.classification.regime

    def dominant_frequency_hz(self) -> float | None:
        """Largest peak of the midspan x spectrum over the last ``spectrum_samples`` samples."""
        if len(self._spectrum) < MIN_SPECTRUM_SAMPLES:
            return None
        data = np.array(self._spectrum)
        dt = float(np.median(np.diff(data[:, 0])))
        if not dt > 0.0:
            return None
        freqs, amp = spectrum.amplitude_spectrum(data[:, 1], 1.0 / dt)
        peaks = spectrum.dominant_peaks(freqs, amp, n=1)
        return peaks[0][0] if peaks and math.isfinite(peaks[0][0]) else None
