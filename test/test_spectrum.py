"""Tests of drillstring_analysis.chaos.spectrum against sinusoids of known amplitude and frequency."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drillstring_analysis.chaos.reference_systems import lorenz_rhs
from drillstring_analysis.chaos.spectrum import (amplitude_spectrum, dominant_peaks, spectral_breadth,
                                                 spectrum_summary, window_gain)

FS = 100.0            # Hz
DURATION = 200.0      # s
T = np.arange(int(FS * DURATION)) / FS


def sinusoid(freq_hz, amplitude, phase=0.3):
    return amplitude * np.sin(2.0 * math.pi * freq_hz * T + phase)


def lorenz_x(n_samples, fs, settle_s=50.0):
    """x(t) of the Lorenz system (sigma 10, rho 28, beta 8/3), RK4 at the sample step."""
    h = 1.0 / fs
    state = np.array([1.0, 1.0, 1.0])
    def rhs(s):
        return lorenz_rhs(0.0, s)
    out = np.empty(n_samples)
    n_settle = int(settle_s * fs)
    for i in range(n_settle + n_samples):
        k1 = rhs(state)
        k2 = rhs(state + h / 2 * k1)
        k3 = rhs(state + h / 2 * k2)
        k4 = rhs(state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if i >= n_settle:
            out[i - n_settle] = state[0]
    return out


def test_single_sinusoid_peak_frequency_and_amplitude():
    # The thesis's non-chaotic case: whirl at the 45-rpm rotation frequency, 0.75 Hz.
    freqs, amp = amplitude_spectrum(sinusoid(0.75, 0.01), FS)
    assert freqs[1] == pytest.approx(1.0 / DURATION)
    (f0, a0), = dominant_peaks(freqs, amp, n=1)
    assert f0 == pytest.approx(0.75, abs=0.01)
    assert a0 == pytest.approx(0.01, rel=0.02)
    # On a bin, the window-corrected raw spectrum already reads the amplitude.
    assert amp.max() == pytest.approx(0.01, rel=1e-6)


@pytest.mark.parametrize("freq_hz", [0.7525, 1.2345, 3.3333])
def test_off_bin_sinusoid_is_interpolated(freq_hz):
    # 0.7525 Hz lies half-way between 5-mHz bins, where Hann reads 15 % low.
    freqs, amp = amplitude_spectrum(sinusoid(freq_hz, 0.01), FS)
    (f0, a0), = dominant_peaks(freqs, amp, n=1)
    assert f0 == pytest.approx(freq_hz, abs=0.05 * (freqs[1] - freqs[0]))
    assert a0 == pytest.approx(0.01, rel=0.01)


def test_hann_scalloping_loss_matches_closed_form():
    # Continuous Hann kernel: |sinc(d) / (1 - d^2)|; half a bin off -> 8 / (3 pi) = 0.8488.
    assert window_gain("hann", 4096, 0.5) == pytest.approx(8.0 / (3.0 * math.pi), rel=1e-5)
    assert window_gain("hann", 4096, 0.0) == pytest.approx(1.0, rel=1e-12)


def test_two_sinusoids_and_offset_and_drift():
    signal = sinusoid(0.75, 0.01) + sinusoid(2.1234, 0.004, phase=1.1) + 0.05 + 0.001 * T
    freqs, amp = amplitude_spectrum(signal, FS)
    peaks = dominant_peaks(freqs, amp, n=5)
    assert len(peaks) == 2                          # nothing else is prominent
    (f1, a1), (f2, a2) = peaks
    assert (f1, f2) == (pytest.approx(0.75, abs=0.01), pytest.approx(2.1234, abs=0.01))
    assert (a1, a2) == (pytest.approx(0.01, rel=0.02), pytest.approx(0.004, rel=0.02))


def test_odd_length_and_rectangular_window():
    n = 1001
    t = np.arange(n) / FS
    x = 0.5 * np.cos(2 * math.pi * 10.0 * t)            # 10 Hz = bin 100.1 -> near a bin
    freqs, amp = amplitude_spectrum(x, FS, window="boxcar", detrend=False)
    assert len(freqs) == n // 2 + 1 and freqs[-1] < FS / 2
    (f0, a0), = dominant_peaks(freqs, amp, n=1, window="boxcar")
    assert f0 == pytest.approx(10.0, abs=0.02)
    assert a0 == pytest.approx(0.5, rel=0.02)


def test_breadth_is_low_for_sinusoids():
    signal = sinusoid(0.75, 0.01) + sinusoid(2.1234, 0.004) + sinusoid(5.55, 0.002)
    freqs, amp = amplitude_spectrum(signal, FS)
    assert spectral_breadth(freqs, amp) < 1e-3


def test_breadth_is_high_for_white_noise_and_logistic_map():
    rng = np.random.default_rng(0)
    freqs, amp = amplitude_spectrum(rng.standard_normal(len(T)), FS)
    # Outside 5 bands of 7 bins out of 10000: ~1 - 35 / 10000.
    assert spectral_breadth(freqs, amp) > 0.98
    z = np.empty(len(T))
    z[0] = 0.3
    for i in range(1, len(z)):
        z[i] = 4.0 * z[i - 1] * (1.0 - z[i - 1])     # fully chaotic logistic map
    freqs, amp = amplitude_spectrum(z, FS)
    assert spectral_breadth(freqs, amp) > 0.98


def test_breadth_is_high_for_lorenz():
    freqs, amp = amplitude_spectrum(lorenz_x(len(T) // 2, FS), FS)
    assert spectral_breadth(freqs, amp) > 0.5


def test_breadth_of_silence_is_zero():
    freqs, amp = amplitude_spectrum(np.zeros(128), FS)
    assert spectral_breadth(freqs, amp) == 0.0
    assert dominant_peaks(freqs, amp) == []


def test_summary_is_json_friendly():
    summary = spectrum_summary(sinusoid(0.75, 0.01), FS)
    again = json.loads(json.dumps(summary))
    assert again["peaks"][0]["freq_hz"] == pytest.approx(0.75, abs=0.01)
    assert again["peaks"][0]["amplitude"] == pytest.approx(0.01, rel=0.02)
    assert again["breadth"] < 1e-3
    assert again["n_samples"] == len(T)
    assert again["resolution_hz"] == pytest.approx(1.0 / DURATION)
