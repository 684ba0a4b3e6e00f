"""The 0-1 test for chaos (Gottwald & Melbourne 2004, 2009) on a band-limited, decimated signal.

For a scalar phi(j), j = 1..N and a frequency c in (0, pi):
    p_c(n) = sum_{j<=n} phi(j) cos(j c),  q_c(n) = sum_{j<=n} phi(j) sin(j c),
    M_c(n) = <|z(j + n) - z(j)|^2>_j  (z = p + i q, n <= N/10),
    D_c(n) = M_c(n) - <phi>^2 (1 - cos(n c)) / (1 - cos c)     (the oscillatory term removed),
    K_c    = corr(n, D_c(n)),
and K is the median of K_c over random c in (pi/5, 4pi/5): K ~ 1 for chaos (p, q diffuse),
K ~ 0 for regular motion (p, q bounded).  The test needs a coarse sampling: an oversampled
flow looks regular over short windows, so the signal is low-pass filtered and decimated to
about 4-8 samples per dominant period first (:func:`band_limited`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

SAMPLES_PER_PERIOD = 6.0
N_FREQUENCIES = 100
#: Fewer decimated samples give no K.
MIN_POINTS = 100


@dataclass
class ZeroOneResult:
    k: float                  # median K_c
    c: np.ndarray             # the frequencies tried
    k_c: np.ndarray
    p: np.ndarray             # p, q of the c closest to the median K_c (for the plot)
    q: np.ndarray
    step: int                 # decimation factor applied
    n_points: int


def band_limited(x: np.ndarray, dt: float, frequency_hz: float,
                 samples_per_period: float = SAMPLES_PER_PERIOD) -> tuple[np.ndarray, int]:
    """(decimated signal, step): low-pass below the new Nyquist frequency (zero-phase Butterworth),
    then every ``step``-th sample, so a period of ``frequency_hz`` (the signal's mean frequency)
    spans ~``samples_per_period`` samples."""
    step = max(1, int(round(1.0 / (frequency_hz * dt * samples_per_period))))
    if step == 1:
        return x, 1
    sos = signal.butter(6, 0.8 / step, output="sos")
    edge = 10 * step                                 # the filter's start-up and run-out
    return signal.sosfiltfilt(sos, x)[edge:len(x) - edge:step], step


def zero_one_test(phi: np.ndarray, seed: int = 0, n_c: int = N_FREQUENCIES, step: int = 1) -> ZeroOneResult:
    """Modified K_c (oscillatory term removed) for ``n_c`` random c, median K."""
    phi = np.asarray(phi, dtype=float)
    n = len(phi)
    if n < MIN_POINTS:
        raise ValueError(f"series: the 0-1 test needs >= {MIN_POINTS} decimated samples, got {n}")
    c = np.random.default_rng(seed).uniform(np.pi / 5, 4 * np.pi / 5, n_c)
    j = np.arange(1, n + 1)
    z = np.cumsum(phi[None, :] * np.exp(1j * np.outer(c, j)), axis=1)      # p + i q, (n_c, N)
    n_cut = n // 10
    lags = np.arange(1, n_cut + 1)
    msd = _mean_square_displacement(z, n_cut)
    osc = np.mean(phi) ** 2 * (1 - np.cos(np.outer(c, lags))) / (1 - np.cos(c))[:, None]
    d = msd - osc
    lc = lags - lags.mean()
    dc = d - d.mean(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        k_c = (dc @ lc) / np.sqrt(np.sum(dc ** 2, axis=1) * np.sum(lc ** 2))
    k_c = np.nan_to_num(k_c)
    k = float(np.median(k_c))
    pick = int(np.argmin(np.abs(k_c - k)))
    return ZeroOneResult(k, c, k_c, z[pick].real, z[pick].imag, step, n)


def _mean_square_displacement(z: np.ndarray, n_cut: int) -> np.ndarray:
    """M(n) = mean_{j < N-n} |z(j+n) - z(j)|^2 for n = 1..n_cut, all rows at once (FFT correlation)."""
    n = z.shape[1]
    power = np.abs(z) ** 2
    csum = np.concatenate([np.zeros((len(z), 1)), np.cumsum(power, axis=1)], axis=1)
    size = 1 << int(np.ceil(np.log2(2 * n)))
    spec = np.fft.fft(z, size, axis=1)
    cross = np.fft.ifft(np.abs(spec) ** 2, axis=1)[:, 1:n_cut + 1].real   # sum_j Re z(j+n) conj z(j)
    lags = np.arange(1, n_cut + 1)
    head = csum[:, n][:, None] - csum[:, lags]       # sum_{j >= n} |z_j|^2
    tail = csum[:, n - lags]                         # sum_{j < N-n} |z_j|^2
    return (head + tail - 2 * cross) / (n - lags)
