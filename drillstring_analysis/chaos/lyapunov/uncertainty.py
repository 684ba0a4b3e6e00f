"""The standard error of an exponent from the variogram of the cumulative log stretch, and
the degrees of freedom of its Student t interval (see the package docstring)."""
from __future__ import annotations

import math

import numpy as np

#: Default confidence level of the interval on each exponent.
DEFAULT_CI_LEVEL = 0.95
#: Fewest intervals for an interval estimate (the variogram needs lags up to a third of the run).
MIN_CI_INTERVALS = 30
#: Lags of the variogram fit, as fractions of the run: from 1/20 (past the short-range
#: anti-correlation, where the variogram is still flat) to 1/5 (five windows at the longest
#: lag).  Chosen with bench/lyapunov_coverage.py: this range gives calibrated errors on Lorenz
#: and the drill string with the least noise (coefficient of variation of the standard error
#: about 0.25-0.3, matching the Student t's ~10 degrees of freedom).
VARIOGRAM_LAG_FRACTIONS = (1.0 / 20.0, 1.0 / 5.0)
#: Number of lags (log-spaced) in the fit.
VARIOGRAM_LAGS = 24
#: At most this many windows per lag (evenly strided), so the cost is bounded on long records.
VARIOGRAM_MAX_WINDOWS = 20_000


def variogram_lags(n: int) -> np.ndarray:
    """Lags [intervals] of the variogram fit of an ``n``-interval record: about
    :data:`VARIOGRAM_LAGS`, log-spaced between the fractions :data:`VARIOGRAM_LAG_FRACTIONS`."""
    lo = max(2, int(n * VARIOGRAM_LAG_FRACTIONS[0]))
    hi = max(lo + 2, int(n * VARIOGRAM_LAG_FRACTIONS[1]))
    return np.unique(np.geomspace(lo, hi, VARIOGRAM_LAGS).astype(int))


def variogram_dof(n: int) -> float:
    """Degrees of freedom of the Student t interval from an ``n``-interval fit: the number of
    independent windows at the fit's central (geometric-mean) lag, about 10 for any ``n``."""
    lags = variogram_lags(max(n, MIN_CI_INTERVALS))
    return max(1.0, n / math.sqrt(lags[0] * lags[-1]))


def growth_variance(log_sums: np.ndarray, interval: float, total_time: float) -> np.ndarray:
    """Variance of ``lambda_hat = S(T) / T`` from the variogram of the cumulative log stretch.

    Parameters
    ----------
    log_sums : ndarray, shape (n + 1, k)
        Cumulative ``sum ln|R_ii|`` at ``n + 1`` equally spaced renormalisations (the first
        row may be the start, 0); a recent window of the run is enough.
    interval : float
        Their spacing Delta t [s].
    total_time : float
        Length ``T`` of the whole run the estimate is over [s].

    Returns
    -------
    ndarray, shape (k,)
        ``(D T + c) / T^2`` [1/s^2], with ``D`` [1/s] and ``c`` [-] the least-squares fit
        ``D tau (1 - tau/W) + c (1 + (tau/W)^2)`` of ``mean (S(t + tau) - S(t) - lambda_w tau)^2``
        over log-spaced lags ``tau`` (fractions :data:`VARIOGRAM_LAG_FRACTIONS` of the
        window length ``W``; ``lambda_w`` the window's mean rate, whose use gives the
        ``tau/W`` terms), both clipped at 0.  NaN with fewer than
        :data:`MIN_CI_INTERVALS` intervals.
    """
    s = np.asarray(log_sums, dtype=float)
    n = len(s) - 1
    if n < MIN_CI_INTERVALS:
        return np.full(s.shape[1], np.nan)
    rate = (s[-1] - s[0]) / (n * interval)
    lags = variogram_lags(n)
    stride = max(1, n // VARIOGRAM_MAX_WINDOWS)
    variogram = np.array([np.mean((s[lag::stride] - s[:len(s) - lag:stride] - rate * lag * interval) ** 2, axis=0)
                          for lag in lags])
    # Centering on the window's own rate takes D tau^2 / W from the diffusive part and adds
    # c (tau / W)^2 to the bounded one: fit those shapes, not D tau + c, or D comes out low.
    tau = lags * interval
    share = tau / (n * interval)
    design = np.column_stack([tau * (1.0 - share), 1.0 + share ** 2])
    (diffusion, offset), *_ = np.linalg.lstsq(design, variogram, rcond=None)
    return (np.maximum(diffusion, 0.0) * total_time + np.maximum(offset, 0.0)) / total_time ** 2
