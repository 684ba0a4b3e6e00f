"""Running sums of ``ln |R_ii|`` over QR re-orthonormalisations (thesis Eqs. 2.54-2.58),
shared by the batch and the streaming estimator."""
from __future__ import annotations

import math
from collections import deque

import numpy as np
from scipy import stats

from .result import LyapunovResult, lyapunov_verdict
from .uncertainty import DEFAULT_CI_LEVEL, growth_variance, variogram_dof

#: Default fraction of the run (last intervals) over which convergence is judged.
DEFAULT_WINDOW_FRACTION = 0.2
#: Default floor of the exponent scale in the relative convergence measure [1/s]; keeps the
#: measure finite when the largest exponent is (close to) zero, e.g. a quasi-periodic orbit.
DEFAULT_SCALE_FLOOR_PER_S = 1e-2
#: Default tolerance of :meth:`LyapunovAccumulator.converged` (relative spread of lambda_1).
DEFAULT_CONVERGENCE_TOL = 0.05
#: Fewest intervals in the convergence window for the measure to be defined.
MIN_WINDOW_INTERVALS = 5


def orthonormalise(Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """QR factorisation ``Y = Q R`` with a positive diagonal of ``R`` (unique for full rank).

    Fixing the signs makes ``Q`` the Gram-Schmidt result of Eqs. 2.55-2.56 and keeps the
    tangent vectors continuous from one interval to the next.
    """
    Q, R = np.linalg.qr(Y, mode="reduced")
    signs = np.sign(np.diag(R))
    signs[signs == 0.0] = 1.0
    return Q * signs, R * signs[:, None]


def max_off_diagonal_of_gram(Q: np.ndarray) -> float:
    """Largest ``|(Q^T Q)_ij|``, ``i != j`` -- the thesis's orthonormality check (Eq. 2.57)."""
    gram = Q.T @ Q
    if gram.shape[0] < 2:
        return 0.0
    return float(np.max(np.abs(gram - np.diag(np.diag(gram)))))


def initial_tangent_vectors(dim: int, k: int, Q0: np.ndarray | None = None) -> np.ndarray:
    """First ``k`` columns of the identity (thesis Eq. 2.54), or ``Q0`` orthonormalised."""
    if not 1 <= k <= dim:
        raise ValueError(f"k must be in [1, {dim}], got {k}")
    if Q0 is None:
        return np.eye(dim)[:, :k]
    Q0 = np.asarray(Q0, dtype=float)
    if Q0.shape != (dim, k):
        raise ValueError(f"Q0 must have shape {(dim, k)}, got {Q0.shape}")
    # Orthonormalising the user's vectors is not a renormalisation: nothing is accumulated.
    return orthonormalise(Q0)[0]


class LyapunovAccumulator:
    """Running sums of ``ln |R_ii|``, their batch means and the per-interval history
    (thesis Eq. 2.58).

    Parameters
    ----------
    k : int
        Number of exponents (tangent vectors).
    t0 : float
        Time the accumulation starts [s] (denominator ``t - t0`` of Eq. 2.58).
    history_capacity : int, optional
        Keep only the last this-many intervals of history (``None``: unbounded).  The
        exponents and their intervals always use the full run.
    ci_level : float
        Confidence level of the intervals.
    """

    def __init__(self, k: int, t0: float, history_capacity: int | None = None,
                 ci_level: float = DEFAULT_CI_LEVEL):
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        self.k = int(k)
        self.t0 = float(t0)
        self.t_last = float(t0)
        self.log_sums = np.zeros(self.k)
        self.intervals_done = 0
        if not 0.0 < ci_level < 1.0:
            raise ValueError(f"ci_level must be in (0, 1), got {ci_level}")
        self.ci_level = float(ci_level)
        self._log_sum_history: deque = deque(maxlen=history_capacity)
        self._stderr_cache: tuple[int, np.ndarray] = (-1, np.zeros(0))
        self._history_t: deque = deque(maxlen=history_capacity)
        self._history: deque = deque(maxlen=history_capacity)
        self._ortho: deque = deque(maxlen=history_capacity)

    def renormalise(self, t: float, Y: np.ndarray) -> np.ndarray:
        """Re-orthonormalise the evolved tangent vectors ``Y`` (``(n, k)``) at time ``t`` [s].

        Adds ``ln |R_ii|`` to the sums, records the history, returns the new orthonormal ``Q``.
        """
        Q, R = orthonormalise(Y)
        # A vanished tangent direction would give ln 0; clamp to the smallest normal float
        # so the sums stay finite (its exponent then reads as "very negative").
        stretch = np.log(np.maximum(np.abs(np.diag(R)), np.finfo(float).tiny))
        self.log_sums += stretch
        self._log_sum_history.append(self.log_sums.copy())
        self.t_last = float(t)
        self.intervals_done += 1
        self._history_t.append(self.t_last)
        self._history.append(self.exponents.copy())
        self._ortho.append(max_off_diagonal_of_gram(Q))
        return Q

    @property
    def exponents(self) -> np.ndarray:
        """Current estimates ``sum ln|R_ii| / (t - t0)`` [1/s]; NaN before the first interval."""
        elapsed = self.t_last - self.t0
        if self.intervals_done == 0 or elapsed <= 0.0:
            return np.full(self.k, np.nan)
        return self.log_sums / elapsed

    @property
    def stderr(self) -> np.ndarray:
        """Standard error of each exponent [1/s] (:func:`growth_variance` over the kept
        history; NaN with fewer than :data:`MIN_CI_INTERVALS` intervals).  Cached per interval."""
        done, cached = self._stderr_cache
        if done != self.intervals_done:
            sums = np.array(self._log_sum_history, dtype=float).reshape(-1, self.k)
            if len(sums) == self.intervals_done:          # the whole run is kept: start at 0
                sums = np.vstack([np.zeros((1, self.k)), sums])
            interval = (self.t_last - self.t0) / max(self.intervals_done, 1)
            cached = np.sqrt(growth_variance(sums, interval, self.t_last - self.t0))
            self._stderr_cache = (self.intervals_done, cached)
        return cached

    def ci_half_width(self) -> float:
        """Half-width of lambda_1's interval at :attr:`ci_level` [1/s] (NaN: too few intervals)."""
        return float(self._half_widths()[0])

    def confidence_interval(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` of each exponent at :attr:`ci_level` [1/s] (NaN: too few intervals)."""
        half = self._half_widths()
        return self.exponents - half, self.exponents + half

    def _half_widths(self) -> np.ndarray:
        dof = variogram_dof(min(len(self._log_sum_history), self.intervals_done))
        return stats.t.ppf(0.5 + 0.5 * self.ci_level, dof) * self.stderr

    @property
    def history_t(self) -> np.ndarray:
        """End time of each recorded interval [s]."""
        return np.array(self._history_t, dtype=float)

    @property
    def history(self) -> np.ndarray:
        """``(n_recorded, k)`` running estimates after each interval [1/s]."""
        return np.array(self._history, dtype=float).reshape(-1, self.k)

    @property
    def orthonormality_error(self) -> np.ndarray:
        """Largest |off-diagonal| of ``Q^T Q`` after each re-orthonormalisation."""
        return np.array(self._ortho, dtype=float)

    def convergence(self, window_fraction: float = DEFAULT_WINDOW_FRACTION,
                    scale_floor: float = DEFAULT_SCALE_FLOOR_PER_S) -> float:
        """Relative spread of the running largest exponent over the end of the run.

        Defined as ``(max - min) / max(|lambda_1|, scale_floor)`` of the running estimate of
        ``lambda_1`` over the last ``window_fraction`` of the recorded intervals (at least
        :data:`MIN_WINDOW_INTERVALS`).  A converged estimate barely moves over the last part
        of the run, so the measure tends to 0; ``scale_floor`` [1/s] keeps it meaningful
        when ``lambda_1`` is near 0 (quasi-periodic motion).  ``inf`` if too few intervals.
        """
        hist = self.history
        n_window = max(MIN_WINDOW_INTERVALS, math.ceil(window_fraction * len(hist)))
        if len(hist) < n_window:
            return math.inf
        tail = hist[-n_window:, 0]
        scale = max(abs(float(tail[-1])), scale_floor)
        return float((tail.max() - tail.min()) / scale)

    def converged(self, tol: float = DEFAULT_CONVERGENCE_TOL,
                  window_fraction: float = DEFAULT_WINDOW_FRACTION,
                  scale_floor: float = DEFAULT_SCALE_FLOOR_PER_S) -> bool:
        """``convergence(window_fraction, scale_floor) <= tol``."""
        return self.convergence(window_fraction, scale_floor) <= tol

    def result(self, final_state: np.ndarray, final_time: float,
               tol: float = DEFAULT_CONVERGENCE_TOL,
               window_fraction: float = DEFAULT_WINDOW_FRACTION,
               scale_floor: float = DEFAULT_SCALE_FLOOR_PER_S,
               stopped_by: str = "intervals") -> LyapunovResult:
        """Snapshot of the estimate as a :class:`LyapunovResult`."""
        measure = self.convergence(window_fraction, scale_floor)
        low, high = self.confidence_interval()
        verdict, reason = lyapunov_verdict(float(low[0]), float(high[0]), self.ci_level)
        return LyapunovResult(
            exponents=self.exponents.copy(), history_t=self.history_t,
            history=self.history, orthonormality_error=self.orthonormality_error,
            converged=bool(measure <= tol), convergence=measure,
            final_state=np.array(final_state, dtype=float), final_time=float(final_time),
            stderr=self.stderr, ci_low=low, ci_high=high, ci_level=self.ci_level,
            intervals=self.intervals_done, stopped_by=stopped_by,
            verdict=verdict, verdict_reason=reason)
