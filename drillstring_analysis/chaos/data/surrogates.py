"""Surrogate-data test: is the series more predictable than linear Gaussian noise with its spectrum?

IAAFT surrogates (Schreiber & Schmitz 1996) keep the amplitude distribution exactly and the
power spectrum closely, and destroy any nonlinear determinism.  The statistic is the
nonlinear prediction error (locally constant predictor, Farmer-Sidorowich): the mean of the
``k`` nearest neighbours' futures ``horizon`` samples ahead predicts each point of the second
half from the first half; the error is the rms error over the std.  With 19 surrogates, the
data being more predictable than all of them rejects the linear-noise null at p = 0.05
(one-sided); ``gain`` = 1 - e_data / median(e_surrogates) says by how much.

The series is first cut to the sub-segment whose end points match best (value and slope), so
the periodic continuation the FFT assumes has no jump -- a jump would make the surrogates less
predictable and fake a detection on noise.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .embedding import embed


@dataclass
class SurrogateResult:
    error: float                 # prediction error of the data (rms / std)
    surrogate_errors: np.ndarray
    rank: int                    # how many surrogates predict at least as well as the data
    gain: float                  # 1 - error / median(surrogate_errors)

    @property
    def significant(self) -> bool:
        return self.rank == 0


def matched_segment(x: np.ndarray, length: int) -> np.ndarray:
    """The sub-segment of ``length`` samples whose first and last samples agree best in value and slope."""
    if len(x) <= length:
        return x
    starts = np.arange(0, len(x) - length)
    ends = starts + length - 1
    slope_var = np.var(np.diff(x)) + 1e-300
    jump = ((x[starts] - x[ends]) ** 2 / np.var(x)
            + ((x[starts + 1] - x[starts]) - (x[ends] - x[ends - 1])) ** 2 / slope_var)
    s = int(starts[np.argmin(jump)])
    return x[s:s + length]


def iaaft(x: np.ndarray, rng: np.random.Generator, iterations: int = 50) -> np.ndarray:
    """One IAAFT surrogate of a scalar series (stops when the rank order no longer changes)."""
    sorted_x = np.sort(x)
    amplitude = np.abs(np.fft.rfft(x))
    s = rng.permutation(x)
    order_prev = None
    for _ in range(iterations):
        spec = np.fft.rfft(s)
        s = np.fft.irfft(amplitude * spec / np.maximum(np.abs(spec), 1e-300), len(x))
        order = np.argsort(s)
        s[order] = sorted_x
        if order_prev is not None and np.array_equal(order, order_prev):
            break
        order_prev = order
    return s


def prediction_error(x: np.ndarray, delay: int, dim: int, horizon: int, k: int = 5) -> float:
    """Out-of-sample error of the locally constant predictor (train: first half, test: second half)."""
    y = embed(x[:, None], (delay,), dim)
    target = x[(dim - 1) * delay + horizon:]
    y = y[:len(target)]
    half = len(y) // 2
    tree = cKDTree(y[:half])
    _, idx = tree.query(y[half:], k=k)
    pred = target[:half][idx].mean(axis=1)
    return float(np.sqrt(np.mean((pred - target[half:]) ** 2)) / np.std(x))


def surrogate_test(x: np.ndarray, delay: int, dim: int, horizon: int, n_surrogates: int = 19,
                   seed: int = 0, max_length: int = 4096) -> SurrogateResult:
    x = matched_segment(np.asarray(x, dtype=float), max_length)
    rng = np.random.default_rng(seed)
    e0 = prediction_error(x, delay, dim, horizon)
    es = np.array([prediction_error(iaaft(x, rng), delay, dim, horizon) for _ in range(n_surrogates)])
    rank = int(np.sum(es <= e0))
    return SurrogateResult(e0, es, rank, float(1.0 - e0 / np.median(es)))
