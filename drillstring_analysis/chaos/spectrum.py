"""Amplitude spectra of vibration signals and a measure of their breadth (section 2.5.4).

Periodic and quasi-periodic motion shows a set of narrow spikes, chaotic motion a continuous
distribution of frequencies (thesis Figs. 4.15c, 4.16c).  :func:`amplitude_spectrum` gives a
window-corrected one-sided amplitude spectrum, :func:`dominant_peaks` its largest spikes with
interpolated frequencies, and :func:`spectral_breadth` the fraction of the signal's power
that is *not* in those spikes.
"""
from __future__ import annotations

import numpy as np
from scipy import signal as sps

#: Default number of peaks reported and excluded by the breadth measure.
DEFAULT_N_PEAKS = 5
#: Default minimum peak prominence, relative to the largest spectral amplitude.
DEFAULT_MIN_PROMINENCE_REL = 0.05
#: Half-width of the band around a peak counted as the peak's power [bins].  A Hann window's
#: main lobe spans +-2 bins; one more bin catches most of an off-bin tone's leakage.
DEFAULT_PEAK_HALF_WIDTH_BINS = 3


def amplitude_spectrum(signal, sample_rate_hz: float, window: str = "hann",
                       detrend: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of a uniformly sampled signal.

    Returns ``(freqs [Hz], amplitude [signal units])``.  The amplitude is corrected for the
    window's coherent gain, so a sinusoid of amplitude A centred on a bin reads A (off-bin it
    reads less -- scalloping -- which :func:`dominant_peaks` interpolates away).  With
    ``detrend`` a least-squares line is removed first, so offsets and drifts do not leak.
    """
    x = np.asarray(signal, dtype=float).reshape(-1)
    if len(x) < 2 or not sample_rate_hz > 0.0:
        raise ValueError("need at least 2 samples and sample_rate_hz > 0")
    if detrend:
        x = sps.detrend(x, type="linear")
    w = sps.get_window(window, len(x), fftbins=True)
    spectrum = np.fft.rfft(x * w)
    amplitude = np.abs(spectrum) / np.sum(w)
    # One-sided: double all bins except DC and (for even length) Nyquist, which have no
    # negative-frequency twin.
    last_doubled = len(amplitude) - 1 if len(x) % 2 == 0 else len(amplitude)
    amplitude[1:last_doubled] *= 2.0
    freqs = np.fft.rfftfreq(len(x), d=1.0 / sample_rate_hz)
    return freqs, amplitude


def log_parabola_vertex(amp: np.ndarray, i: int) -> tuple[float, float]:
    """Vertex ``(offset [bins], amplitude)`` of the parabola through ln amp at i-1, i, i+1.

    Fitting the log amplitude (Gaussian interpolation) suits a Hann main lobe: the frequency
    of an off-bin tone is recovered to ~1e-2 bin.  ``(0, amp[i])`` at the ends of the
    spectrum or if the three bins do not form a maximum.
    """
    if i == 0 or i == len(amp) - 1 or np.any(amp[i - 1:i + 2] <= 0.0):
        return 0.0, float(amp[i])
    a, b, c = np.log(amp[i - 1:i + 2])
    curvature = a - 2.0 * b + c
    if curvature >= 0.0:
        return 0.0, float(amp[i])
    offset = 0.5 * (a - c) / curvature                 # bins, in [-0.5, 0.5]
    return float(offset), float(np.exp(b - 0.25 * (a - c) * offset))


def window_gain(window: str, n_samples: int, offset_bins: float) -> float:
    """Response of the coherent-gain-normalised window to a tone ``offset_bins`` off a bin.

    ``|sum_k w_k exp(-2 pi i offset k / N)| / sum_k w_k`` -- exactly the factor by which an
    off-bin tone's amplitude is read low at the nearest bin (scalloping loss).
    """
    w = sps.get_window(window, n_samples, fftbins=True)
    phase = np.exp(-2j * np.pi * offset_bins * np.arange(n_samples) / n_samples)
    return float(np.abs(np.sum(w * phase)) / np.sum(w))


def _interpolated_peak(freqs: np.ndarray, amp: np.ndarray, i: int,
                       window: str | None) -> tuple[float, float]:
    """``(freq [Hz], amplitude)`` of the peak at bin ``i``, refined between bins.

    The frequency is the log-parabola vertex; the amplitude is the bin's amplitude divided by
    the window's exact scalloping loss at that offset (or the vertex amplitude when the
    window is unknown, ``None``).
    """
    offset, vertex_amplitude = log_parabola_vertex(amp, i)
    freq = float(freqs[i] + offset * (freqs[1] - freqs[0]))
    if window is None:
        return freq, vertex_amplitude
    # Length of the transformed record; the parity is lost in rfft's output, which changes
    # the gain only at O(1/N).
    n_samples = 2 * (len(amp) - 1)
    return freq, float(amp[i]) / window_gain(window, n_samples, offset)


def _peak_indices(amp: np.ndarray, n: int, min_prominence_rel: float) -> np.ndarray:
    """Bins of the ``n`` largest local maxima with relative prominence, largest first."""
    if len(amp) < 3 or not np.max(amp) > 0.0:
        return np.zeros(0, dtype=int)
    idx, _ = sps.find_peaks(amp, prominence=min_prominence_rel * float(np.max(amp)))
    return idx[np.argsort(amp[idx])[::-1]][:n]


def dominant_peaks(freqs: np.ndarray, amp: np.ndarray, n: int = DEFAULT_N_PEAKS,
                   min_prominence_rel: float = DEFAULT_MIN_PROMINENCE_REL,
                   window: str | None = "hann") -> list[tuple[float, float]]:
    """The ``n`` largest spectral peaks as ``(freq [Hz], amplitude)``, largest first.

    Peaks are local maxima (``scipy.signal.find_peaks``) whose prominence is at least
    ``min_prominence_rel`` times the largest amplitude.  The frequency is refined by
    parabolic interpolation of the log amplitude over the three bins around each maximum;
    the amplitude is corrected for the scalloping loss of ``window`` (the window the
    spectrum was computed with; ``None``: use the parabola's vertex).
    """
    freqs = np.asarray(freqs, dtype=float)
    amp = np.asarray(amp, dtype=float)
    return [_interpolated_peak(freqs, amp, int(i), window)
            for i in _peak_indices(amp, n, min_prominence_rel)]


def spectral_breadth(freqs: np.ndarray, amp: np.ndarray, n_peaks: int = DEFAULT_N_PEAKS,
                     half_width_bins: int = DEFAULT_PEAK_HALF_WIDTH_BINS) -> float:
    """Fraction of spectral power outside narrow bands around the ``n_peaks`` largest peaks.

    Power is amplitude squared, summed over all bins but DC; each band is the peak bin
    +- ``half_width_bins``.  In [0, 1]: a sum of up to ``n_peaks`` sinusoids gives ~0 (only
    window leakage is outside), white noise or a chaotic signal, whose power is spread
    continuously over many bins, gives close to 1.  A quasi-periodic signal with many
    combination tones reads higher than ``n_peaks`` pure tones; raise ``n_peaks`` to tell it
    from chaos.  0 for a signal without power.  Meant for Hann-windowed spectra (the
    default of :func:`amplitude_spectrum`).
    """
    power = np.asarray(amp, dtype=float)[1:] ** 2
    total = float(np.sum(power))
    if not total > 0.0:
        return 0.0
    # Any local maximum counts here (no prominence threshold): the largest n_peaks of them.
    in_band = np.zeros(len(power), dtype=bool)
    for i in _peak_indices(power, n_peaks, min_prominence_rel=0.0):
        in_band[max(0, i - half_width_bins):i + half_width_bins + 1] = True
    return float(np.sum(power[~in_band]) / total)


def spectrum_summary(signal, sample_rate_hz: float, n_peaks: int = DEFAULT_N_PEAKS,
                     window: str = "hann") -> dict:
    """JSON-friendly summary: ``peaks`` (list of ``{"freq_hz", "amplitude"}``, largest
    first), ``breadth`` (:func:`spectral_breadth`), ``resolution_hz`` and ``n_samples``."""
    freqs, amp = amplitude_spectrum(signal, sample_rate_hz, window=window)
    peaks = dominant_peaks(freqs, amp, n=n_peaks, window=window)
    return {
        "peaks": [{"freq_hz": f, "amplitude": a} for f, a in peaks],
        "breadth": spectral_breadth(freqs, amp, n_peaks=n_peaks),
        "resolution_hz": float(freqs[1] - freqs[0]),
        "n_samples": int(len(np.asarray(signal).reshape(-1))),
    }
