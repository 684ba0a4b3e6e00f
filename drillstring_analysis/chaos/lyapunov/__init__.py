"""Tangent-space Lyapunov exponents, generic over dynamical systems (thesis section 2.5.1).

The state ``x`` and ``k`` tangent vectors (the columns of ``Q``, shape ``(n, k)``) are
integrated together, the tangent vectors by the linearised equation ``eta' = J(x, t) eta``
(thesis Eq. 2.53).  Every interval ``dt`` the tangent vectors are re-orthonormalised by a QR
factorisation -- the numerically stable equivalent of the Gram-Schmidt procedure of Eqs.
2.55-2.56 -- and the exponents are the running averages (Eq. 2.58)

    lambda_i = sum_m ln |R_ii^(m)| / (t - t0)        [1/s].

**Uncertainty.**  The cumulative log stretch ``S(t) = sum ln R_11`` of a chaotic flow is
``lambda t`` plus a diffusive part (variance ``D t``) plus a bounded part ``B`` (how the
tangent vector's length happens to stand relative to its typical value at the current point
of the attractor): ``lambda_hat = S(T) / T`` has variance ``D / T + c / T^2`` with
``c = 2 Var(B)``.  The per-interval growth rates are strongly anti-correlated by ``B`` (their
autocovariance oscillates and nearly cancels), so naive, batch-means and kernel estimates of
the error are far off at the run lengths used here (batch means overstate it 2.5-4x on Lorenz
and the drill string).  :func:`growth_variance` instead fits the variogram of ``S`` -- the
mean square of ``S(t + tau) - S(t) - lambda_hat tau`` over all windows -- with
``D tau + c`` (corrected for the centering) over lags from 1/20 to 1/5 of the run, and reports ``sqrt(D T + c) / T`` as
the standard error, with a Student t interval at the stated level (degrees of freedom: the
independent windows at the fit's central lag, :func:`variogram_dof`, about 10).
``bench/lyapunov_coverage.py`` measures its coverage; a regime verdict is "chaotic" or
"periodic" only when the interval excludes zero.

**Stopping.**  :class:`StoppingRule` lets :func:`lyapunov_spectrum` continue past
``n_intervals`` in chunks until the interval on lambda_1 is narrow enough (absolute
``target_ci`` [1/s] or relative ``rel_ci``), or an interval / wall-time limit is reached;
``LyapunovResult.stopped_by`` says which.

Two front ends share one :class:`LyapunovAccumulator`:

* :func:`lyapunov_spectrum` -- batch: settle, then integrate ``n_intervals`` intervals.
* :class:`StreamingLyapunov` -- online: fed timestamped states of a running simulation at any
  rate; it *shadows* the received trajectory (see the class docstring).

A system is described by a :class:`TangentFlow`.  :class:`OdeTangentFlow` wraps any ODE
``x' = f(t, x)`` with a Jacobian callable and integrates it with fixed-step classical RK4, so
results are deterministic and bit-reproducible.

A folder so that its parts (flows, result and verdict, uncertainty, accumulator, stopping rule
and batch run, streaming) can stand apart.  May import: numpy, scipy, numba only.
"""
from __future__ import annotations

import abc
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy import stats

#: Default re-orthonormalisation interval Delta t [s].
DEFAULT_INTERVAL_S = 1.0
#: Default number of renormalisation intervals of a batch run.
DEFAULT_N_INTERVALS = 500
#: Default maximum RK4 step of :class:`OdeTangentFlow` [s].
DEFAULT_MAX_STEP_S = 0.01
#: Default fraction of the run (last intervals) over which convergence is judged.
DEFAULT_WINDOW_FRACTION = 0.2
#: Default floor of the exponent scale in the relative convergence measure [1/s]; keeps the
#: measure finite when the largest exponent is (close to) zero, e.g. a quasi-periodic orbit.
DEFAULT_SCALE_FLOOR_PER_S = 1e-2
#: Default tolerance of :meth:`LyapunovAccumulator.converged` (relative spread of lambda_1).
DEFAULT_CONVERGENCE_TOL = 0.05
#: Fewest intervals in the convergence window for the measure to be defined.
MIN_WINDOW_INTERVALS = 5
#: Relative slack when splitting a step into RK4 substeps: a step that exceeds ``max_step``
#: only by round-off (e.g. ``t1 - t0`` of two sample times) must not become two substeps.
STEP_COUNT_REL_SLACK = 1e-9
#: Relative tolerance, in units of the interval, for "a sample lies on a renormalisation
#: boundary" (sample times and boundaries are both sums of floats).
BOUNDARY_REL_TOL = 1e-9
#: Default number of intervals the streaming estimator keeps in its history (bounded memory
#: for long-running nodes).
DEFAULT_STREAM_HISTORY_CAPACITY = 100_000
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
#: Verdicts of :func:`lyapunov_verdict`.
VERDICTS = ("chaotic", "periodic", "undetermined")
#: Values of ``LyapunovResult.stopped_by``.
STOP_REASONS = ("intervals", "target_ci", "rel_ci", "max_intervals", "time_limit", "stream")


class TangentFlow(abc.ABC):
    """A dynamical system that can advance its state together with tangent vectors.

    Attributes
    ----------
    dim : int
        Dimension ``n`` of the tangent space.  The state may carry extra entries that are
        not perturbed (e.g. the spindle angle, a known function of time); the flow knows
        which entries form the tangent space.
    """

    dim: int

    @abc.abstractmethod
    def advance(self, t: float, x: np.ndarray, Q: np.ndarray, dt: float
                ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate state ``x`` and tangent vectors ``Q`` (``(dim, k)``, ``k >= 0``) over
        ``[t, t + dt]`` [s]; return ``(x_new, Q_new)``.  ``k == 0`` advances the state only.
        """

    def advance_state(self, t: float, x: np.ndarray, dt: float) -> np.ndarray:
        """Integrate the state only over ``[t, t + dt]`` [s] (used for settling)."""
        x_new, _ = self.advance(t, x, np.zeros((self.dim, 0)), dt)
        return x_new


def substep_count(dt: float, max_step: float) -> int:
    """Number of equal substeps of at most ``max_step`` [s] covering ``dt`` [s]."""
    return max(1, math.ceil(dt / max_step * (1.0 - STEP_COUNT_REL_SLACK)))


class OdeTangentFlow(TangentFlow):
    """ODE ``x' = f(t, x)`` with Jacobian ``jac(t, x)`` (``dim x dim``), fixed-step RK4.

    The tangent space is the first ``dim`` entries of the state; further entries (if ``f``
    returns them) are integrated but not perturbed.  ``advance`` splits ``dt`` into
    ``ceil(dt / max_step)`` equal substeps of classical RK4 on the augmented system
    ``(x, Q)``; the state part of the scheme does not depend on ``Q``, so a state advanced
    with or without tangent vectors is bit-identical.

    Parameters
    ----------
    f : callable
        Right-hand side, ``f(t [s], x) -> dx/dt``.
    jac : callable
        Jacobian of the first ``dim`` components of ``f`` with respect to the first ``dim``
        components of ``x``, ``jac(t, x) -> (dim, dim)`` array [1/s].
    dim : int
        Tangent dimension ``n``.
    max_step : float
        Largest RK4 substep [s].
    """

    def __init__(self, f: Callable[[float, np.ndarray], np.ndarray],
                 jac: Callable[[float, np.ndarray], np.ndarray],
                 dim: int, max_step: float = DEFAULT_MAX_STEP_S):
        if dim < 1:
            raise ValueError(f"dim must be >= 1, got {dim}")
        if not max_step > 0.0:
            raise ValueError(f"max_step must be > 0 s, got {max_step}")
        self.f = f
        self.jac = jac
        self.dim = int(dim)
        self.max_step = float(max_step)

    def _tangent_rate(self, t: float, x: np.ndarray, Q: np.ndarray) -> np.ndarray:
        """``J(x, t) Q`` [1/s times Q's units]."""
        return np.asarray(self.jac(t, x), dtype=float) @ Q

    def _rk4_step(self, t: float, x: np.ndarray, Q: np.ndarray, h: float
                  ) -> tuple[np.ndarray, np.ndarray]:
        """One classical RK4 step of size ``h`` [s] on the augmented system."""
        with_tangent = Q.shape[1] > 0
        f = self.f
        k1 = np.asarray(f(t, x), dtype=float)
        x2 = x + 0.5 * h * k1
        k2 = np.asarray(f(t + 0.5 * h, x2), dtype=float)
        x3 = x + 0.5 * h * k2
        k3 = np.asarray(f(t + 0.5 * h, x3), dtype=float)
        x4 = x + h * k3
        k4 = np.asarray(f(t + h, x4), dtype=float)
        x_new = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if not with_tangent:
            return x_new, Q
        l1 = self._tangent_rate(t, x, Q)
        l2 = self._tangent_rate(t + 0.5 * h, x2, Q + 0.5 * h * l1)
        l3 = self._tangent_rate(t + 0.5 * h, x3, Q + 0.5 * h * l2)
        l4 = self._tangent_rate(t + h, x4, Q + h * l3)
        Q_new = Q + (h / 6.0) * (l1 + 2.0 * l2 + 2.0 * l3 + l4)
        return x_new, Q_new

    def advance(self, t: float, x: np.ndarray, Q: np.ndarray, dt: float
                ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate ``(x, Q)`` over ``[t, t + dt]`` [s] with equal RK4 substeps."""
        x = np.array(x, dtype=float)
        Q = np.array(Q, dtype=float).reshape(self.dim, -1)
        n_sub = substep_count(dt, self.max_step)
        h = dt / n_sub
        for i in range(n_sub):
            x, Q = self._rk4_step(t + i * h, x, Q, h)
        return x, Q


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


@dataclass
class LyapunovResult:
    """Outcome of a Lyapunov-exponent estimate.

    Attributes
    ----------
    exponents : ndarray, shape (k,)
        Estimated exponents [1/s], in QR column order (largest first once the tangent
        vectors have aligned).
    history_t : ndarray, shape (n_recorded,)
        Time at the end of each recorded interval [s].
    history : ndarray, shape (n_recorded, k)
        Running estimates after each interval [1/s].
    orthonormality_error : ndarray, shape (n_recorded,)
        Largest |off-diagonal| of ``Q^T Q`` after each re-orthonormalisation (dimensionless;
        thesis Fig. 4.8).
    converged : bool
        Whether :meth:`LyapunovAccumulator.convergence` met the tolerance.
    convergence : float
        The relative convergence measure (dimensionless; ``inf`` if undefined).
    final_state : ndarray
        State at ``final_time``.
    final_time : float
        Time of the last state [s].
    stderr : ndarray, shape (k,)
        Standard error of each exponent [1/s] (:func:`growth_variance`); NaN with fewer than
        :data:`MIN_CI_INTERVALS` intervals.
    ci_low, ci_high : ndarray, shape (k,)
        Confidence interval of each exponent at ``ci_level`` [1/s] (NaN when undefined).
    ci_level : float
        Confidence level of the interval (e.g. 0.95).
    intervals : int
        Renormalisation intervals in the estimate.
    stopped_by : str
        Why the run ended, one of :data:`STOP_REASONS` (``"intervals"``: the fixed count;
        ``"stream"``: a snapshot of :class:`StreamingLyapunov`, which does not stop).
    verdict : str
        ``"chaotic"`` (interval above 0), ``"periodic"`` (below 0) or ``"undetermined"``.
    verdict_reason : str
        One sentence saying why (the interval, or what is missing).
    """

    exponents: np.ndarray
    history_t: np.ndarray
    history: np.ndarray
    orthonormality_error: np.ndarray
    converged: bool
    convergence: float
    final_state: np.ndarray
    final_time: float
    stderr: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ci_low: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ci_high: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ci_level: float = DEFAULT_CI_LEVEL
    intervals: int = 0
    stopped_by: str = "intervals"
    verdict: str = "undetermined"
    verdict_reason: str = "no estimate"

    @property
    def max_lyapunov(self) -> float:
        """lambda_1 [1/s]."""
        return float(self.exponents[0])

    @property
    def max_lyapunov_ci(self) -> tuple[float, float]:
        """(low, high) of lambda_1's interval [1/s]; NaN when undefined."""
        return (float(self.ci_low[0]), float(self.ci_high[0])) if len(self.ci_low) else (math.nan, math.nan)


def lyapunov_verdict(ci_low: float, ci_high: float, level: float = DEFAULT_CI_LEVEL) -> tuple[str, str]:
    """Regime from the interval on lambda_1: ``(verdict, reason)``.

    Parameters
    ----------
    ci_low, ci_high : float
        Interval on lambda_1 [1/s]; NaN when it is undefined.
    level : float
        Its confidence level (for the reason text).

    Returns
    -------
    verdict : str
        ``"chaotic"`` if the interval lies above 0, ``"periodic"`` if below (a stable
        periodic or steady response of the forced system), else ``"undetermined"``.
    reason : str
    """
    pct = f"{100 * level:g} %"
    if not (math.isfinite(ci_low) and math.isfinite(ci_high)):
        return "undetermined", f"too few intervals for a {pct} interval (need {MIN_CI_INTERVALS})"
    text = f"{pct} interval [{ci_low:+.4f}, {ci_high:+.4f}] 1/s"
    if ci_low > 0.0:
        return "chaotic", f"{text} lies above 0"
    if ci_high < 0.0:
        return "periodic", f"{text} lies below 0"
    return "undetermined", (f"{text} contains 0: lambda_1 is near zero (e.g. quasi-periodic motion) "
                            "or the run is too short")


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


@dataclass(frozen=True)
class StoppingRule:
    """When :func:`lyapunov_spectrum` stops.

    Without a target (the default) it runs exactly ``n_intervals`` intervals (the thesis's
    fixed N_t).  With ``target_ci`` or ``rel_ci`` the ``n_intervals`` are the first chunk; it
    then continues in chunks of ``chunk_intervals`` until lambda_1's interval is narrow
    enough or a limit is hit.

    Attributes
    ----------
    target_ci : float, optional
        Stop once the half-width of lambda_1's interval is at most this [1/s].
    rel_ci : float, optional
        Stop once the half-width is at most this fraction of |lambda_1| (dimensionless).
    max_intervals : int, optional
        Hard limit on the intervals (default with a target: 20 x ``n_intervals``).
    max_wall_s : float, optional
        Stop once the tangent integration has taken this long [s of wall time] (checked
        between chunks, so the results of a run stopped by it depend on the machine).
    chunk_intervals : int, optional
        Intervals between checks (default: ``n_intervals // 5``, at least 1).
    """

    target_ci: float | None = None
    rel_ci: float | None = None
    max_intervals: int | None = None
    max_wall_s: float | None = None
    chunk_intervals: int | None = None

    def __post_init__(self) -> None:
        for name in ("target_ci", "rel_ci", "max_wall_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: must be > 0, got {value!r}")
        for name in ("max_intervals", "chunk_intervals"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name}: must be >= 1, got {value!r}")

    @property
    def has_target(self) -> bool:
        return self.target_ci is not None or self.rel_ci is not None

    def limit(self, n_intervals: int) -> int:
        """Most intervals a run may take: with a target ``max_intervals`` (default
        20 x ``n_intervals``), without one ``n_intervals`` (or fewer by ``max_intervals``)."""
        if self.has_target:
            return self.max_intervals or 20 * n_intervals
        return min(n_intervals, self.max_intervals or n_intervals)

    def next_goal(self, done: int, n_intervals: int) -> int:
        """Interval count of the next check, after ``done`` intervals."""
        if self.has_target and done == 0:
            return min(n_intervals, self.limit(n_intervals))
        chunked = self.has_target or self.max_wall_s is not None
        step = (self.chunk_intervals or max(1, n_intervals // 5)) if chunked else n_intervals
        return min(done + step, self.limit(n_intervals))

    def reason_to_stop(self, acc: "LyapunovAccumulator", done: int, n_intervals: int,
                       wall_s: float) -> str | None:
        """One of :data:`STOP_REASONS` if the run ends after ``done`` intervals and
        ``wall_s`` [s] of tangent integration, else ``None``."""
        half = acc.ci_half_width()
        if self.has_target and math.isfinite(half):
            if self.target_ci is not None and half <= self.target_ci:
                return "target_ci"
            if self.rel_ci is not None and half <= self.rel_ci * abs(float(acc.exponents[0])):
                return "rel_ci"
        if done >= self.limit(n_intervals):
            return "max_intervals" if self.has_target or done < n_intervals else "intervals"
        if self.max_wall_s is not None and wall_s >= self.max_wall_s:
            return "time_limit"
        return None


def lyapunov_spectrum(flow: TangentFlow, x0: np.ndarray, t0: float = 0.0,
                      settle_time: float = 0.0, n_intervals: int = DEFAULT_N_INTERVALS,
                      interval: float = DEFAULT_INTERVAL_S, k: int = 1,
                      Q0: np.ndarray | None = None, stop: StoppingRule = StoppingRule(),
                      ci_level: float = DEFAULT_CI_LEVEL, align_intervals: int = 0,
                      convergence_tol: float = DEFAULT_CONVERGENCE_TOL) -> LyapunovResult:
    """Batch estimate of the ``k`` largest Lyapunov exponents [1/s] with confidence intervals.

    The state is first integrated alone for ``settle_time`` [s] (``flow.advance_state``) so
    it reaches the attractor, then state and tangent vectors are integrated over intervals
    of ``interval`` [s], re-orthonormalising after each: ``n_intervals`` of them, or more
    under a :class:`StoppingRule` with a target.  Interval ``m`` ends at
    ``t_start + m * interval`` (computed, not accumulated, so the boundaries match
    :class:`StreamingLyapunov`'s and a run continued in chunks is bit-identical to one run).

    Parameters
    ----------
    flow : TangentFlow
        The system.
    x0 : array_like
        Initial state.
    t0 : float
        Initial time [s].
    settle_time : float
        State-only integration before the exponents start [s].
    n_intervals : int
        Renormalisation intervals (the first chunk under a target).
    interval : float
        Renormalisation interval Delta t [s].
    k : int
        Number of exponents.
    Q0 : ndarray, shape (dim, k), optional
        Initial tangent vectors (orthonormalised; default: identity columns, Eq. 2.54).
    stop : StoppingRule
        When to stop (default: after exactly ``n_intervals``).
    ci_level : float
        Confidence level of the intervals.
    align_intervals : int
        Intervals over which the tangent vectors are integrated and re-orthonormalised
        *before* the sums start, so they have turned into the growing directions: the
        estimate then lacks the start-up transient of ``ln |R_ii|`` (0, the thesis's
        procedure, keeps it; its bias is O(1/T) and the interval does not account for it).
    convergence_tol : float
        Tolerance of the relative-spread convergence measure (``converged``).

    Returns
    -------
    LyapunovResult
    """
    if n_intervals < 1 or not interval > 0.0 or settle_time < 0.0:
        raise ValueError("need n_intervals >= 1, interval > 0 s and settle_time >= 0 s")
    Q = initial_tangent_vectors(flow.dim, k, Q0)
    x = np.array(x0, dtype=float)
    t_start = float(t0)
    if settle_time > 0.0:
        x = flow.advance_state(t_start, x, settle_time)
        t_start += settle_time
    if align_intervals < 0:
        raise ValueError(f"align_intervals: must be >= 0, got {align_intervals}")
    t = t_start
    for m in range(1, align_intervals + 1):
        t_end = t_start + m * interval
        x, Y = flow.advance(t, x, Q, t_end - t)
        Q, t = orthonormalise(Y)[0], t_end
    t_start = t
    acc = LyapunovAccumulator(k, t_start, ci_level=ci_level)
    wall0 = time.perf_counter()
    t, m, stopped_by = t_start, 0, None
    while stopped_by is None:
        for m in range(m + 1, stop.next_goal(m, n_intervals) + 1):
            t_end = t_start + m * interval
            x, Y = flow.advance(t, x, Q, t_end - t)
            Q = acc.renormalise(t_end, Y)
            t = t_end
        stopped_by = stop.reason_to_stop(acc, m, n_intervals, time.perf_counter() - wall0)
    return acc.result(x, t, convergence_tol, stopped_by=stopped_by)


class StreamingLyapunov:
    """Online Lyapunov exponents from timestamped states of a running simulation.

    **Shadowing.**  Between two consecutive received samples ``(t_a, x_a)`` and
    ``(t_b, x_b)`` the tangent vectors are integrated with the model (``flow.advance``)
    starting from the last *received* state ``x_a``; the state the model produces at ``t_b``
    is discarded and replaced by the received ``x_b``.  The estimate therefore follows the
    real trajectory while the tangent dynamics use the model's exact Jacobian.  Interpolating
    the states between samples instead would evaluate the Jacobian along a fake (chordal)
    trajectory and bias lambda; shadowing only uses exact model dynamics over short spans,
    so the sole error is the sample-to-sample mismatch between model and received state,
    which vanishes when the stream is fed every integrator step (it then reproduces
    :func:`lyapunov_spectrum` exactly, up to round-off).

    Renormalisation boundaries lie at ``t_start + m * interval``.  When one falls between
    two samples, the tangent vectors (and the model state) are advanced exactly to the
    boundary, renormalised, and then advanced on to the next sample.

    Samples with non-finite values, a wrong state shape or a time not after the previous
    sample are rejected (counted in ``rejected_count``, ``feed`` returns ``False``); bad
    data never raises.  A gap between samples longer than ``max_gap`` [s] resets the
    estimator (sums, interval count and history; ``reset_count`` increments) and the
    settling period starts again -- a gap usually means the simulation was restarted or
    reconfigured, so the old tangent vectors and sums no longer describe its trajectory.

    **Uncertainty.**  The same batch-means interval as the batch estimator, in O(1) memory:
    :attr:`max_lyapunov_ci` ``(low, high)`` [1/s], :attr:`stderr` [1/s], :attr:`verdict`
    and :attr:`verdict_reason`; :meth:`result` carries them all (see :class:`LyapunovResult`).
    They are NaN / ``"undetermined"`` until :data:`MIN_CI_INTERVALS` intervals are done and reset
    with the estimator.  Computing them costs O(kept history) once per new interval (cached
    in between): query them at a diagnostics rate, not per sample.

    Parameters
    ----------
    flow : TangentFlow
        The model's tangent flow.
    interval : float
        Re-orthonormalisation interval [s].
    k : int
        Number of exponents.
    settle_time : float
        Time after the first sample during which samples only update the state (transient) [s].
    max_gap : float
        Largest accepted time between samples before a reset [s].
    Q0 : ndarray, optional
        Initial tangent vectors (default: identity columns, Eq. 2.54).
    history_capacity : int, optional
        Intervals of history kept (bounded memory); the estimate and its interval always
        use the whole run since the last reset.
    convergence_tol : float
        Tolerance of ``converged`` (see :meth:`LyapunovAccumulator.convergence`).
    ci_level : float
        Confidence level of the intervals.
    """

    def __init__(self, flow: TangentFlow, interval: float, k: int = 1,
                 settle_time: float = 0.0, max_gap: float = math.inf,
                 Q0: np.ndarray | None = None,
                 history_capacity: int | None = DEFAULT_STREAM_HISTORY_CAPACITY,
                 convergence_tol: float = DEFAULT_CONVERGENCE_TOL,
                 ci_level: float = DEFAULT_CI_LEVEL):
        if not interval > 0.0 or settle_time < 0.0 or not max_gap > 0.0:
            raise ValueError("need interval > 0 s, settle_time >= 0 s and max_gap > 0 s")
        self.flow = flow
        self.interval = float(interval)
        self.k = int(k)
        self.settle_time = float(settle_time)
        self.max_gap = float(max_gap)
        self.history_capacity = history_capacity
        self.convergence_tol = float(convergence_tol)
        if not 0.0 < ci_level < 1.0:
            raise ValueError(f"ci_level must be in (0, 1), got {ci_level}")
        self.ci_level = float(ci_level)
        self._Q_initial = initial_tangent_vectors(flow.dim, self.k, Q0)
        self.rejected_count = 0
        self.reset_count = 0
        self._state_shape: tuple[int, ...] | None = None
        self._restart()

    # --- bookkeeping -----------------------------------------------------------------
    def _restart(self) -> None:
        """Forget the trajectory: next accepted sample starts a new settling period."""
        self._t_last: float | None = None
        self._x_last: np.ndarray | None = None
        self._t_first: float | None = None
        self._t_start: float | None = None   # start of accumulation (after settling)
        self._Q: np.ndarray | None = None
        self._next_boundary_index = 1
        self._acc: LyapunovAccumulator | None = None

    def _is_valid(self, t: float, x: np.ndarray) -> bool:
        """Finite time and state of the expected shape, strictly after the last sample."""
        if not np.isfinite(t) or x.ndim != 1 or not np.all(np.isfinite(x)):
            return False
        if self._state_shape is not None and x.shape != self._state_shape:
            return False
        return self._t_last is None or t > self._t_last

    def _begin_accumulation(self, t: float) -> None:
        """Start integrating tangent vectors from the sample at ``t`` [s]."""
        self._t_start = t
        self._Q = self._Q_initial.copy()
        self._next_boundary_index = 1
        self._acc = LyapunovAccumulator(self.k, t, self.history_capacity, self.ci_level)

    def _next_boundary(self) -> float:
        return self._t_start + self._next_boundary_index * self.interval

    def _integrate_tangent(self, t_a: float, x_a: np.ndarray, t_b: float) -> None:
        """Shadowing step: advance Q along the model from received ``x_a`` at ``t_a`` to
        ``t_b`` [s], renormalising at every boundary passed (model state is then dropped)."""
        tol = BOUNDARY_REL_TOL * self.interval
        t, x = t_a, x_a
        while self._next_boundary() <= t_b + tol:
            t_boundary = self._next_boundary()
            if t_boundary - t > tol:
                x, Y = self.flow.advance(t, x, self._Q, t_boundary - t)
            else:
                Y = self._Q
            self._Q = self._acc.renormalise(t_boundary, Y)
            self._next_boundary_index += 1
            t = t_boundary
        if t_b - t > tol:
            _, self._Q = self.flow.advance(t, x, self._Q, t_b - t)

    # --- public API --------------------------------------------------------------------
    def feed(self, t: float, x: np.ndarray) -> bool:
        """Accept the state ``x`` at time ``t`` [s]; ``False`` if the sample was rejected."""
        try:
            t = float(t)
            x = np.array(x, dtype=float)
        except (TypeError, ValueError):
            self.rejected_count += 1
            return False
        if not self._is_valid(t, x):
            self.rejected_count += 1
            return False
        if self._t_last is not None and t - self._t_last > self.max_gap:
            self.reset_count += 1
            self._restart()
        self._state_shape = x.shape
        if self._t_first is None:
            self._t_first = t
        if self._acc is None:
            if t - self._t_first >= self.settle_time:
                self._begin_accumulation(t)
        else:
            self._integrate_tangent(self._t_last, self._x_last, t)
        self._t_last, self._x_last = t, x
        return True

    @property
    def exponents(self) -> np.ndarray:
        """Current estimates [1/s] (as of the last renormalisation); NaN before the first."""
        if self._acc is None:
            return np.full(self.k, np.nan)
        return self._acc.exponents

    @property
    def intervals_done(self) -> int:
        """Renormalisation intervals completed since the (last) start."""
        return 0 if self._acc is None else self._acc.intervals_done

    @property
    def history(self) -> np.ndarray:
        """``(n_recorded, k)`` running estimates after each interval [1/s]."""
        if self._acc is None:
            return np.zeros((0, self.k))
        return self._acc.history

    @property
    def history_t(self) -> np.ndarray:
        """End time of each recorded interval [s]."""
        return np.zeros(0) if self._acc is None else self._acc.history_t

    @property
    def stderr(self) -> np.ndarray:
        """Standard error of each exponent [1/s]; NaN until :data:`MIN_CI_INTERVALS` intervals."""
        return np.full(self.k, np.nan) if self._acc is None else self._acc.stderr

    @property
    def max_lyapunov_ci(self) -> tuple[float, float]:
        """``(low, high)`` of lambda_1's interval at :attr:`ci_level` [1/s]; NaN until defined."""
        if self._acc is None:
            return math.nan, math.nan
        low, high = self._acc.confidence_interval()
        return float(low[0]), float(high[0])

    @property
    def verdict(self) -> str:
        """``"chaotic"`` / ``"periodic"`` when lambda_1's interval excludes 0, else
        ``"undetermined"`` (see :func:`lyapunov_verdict`)."""
        return lyapunov_verdict(*self.max_lyapunov_ci, self.ci_level)[0]

    @property
    def verdict_reason(self) -> str:
        """Why :attr:`verdict` is what it is (one sentence)."""
        return lyapunov_verdict(*self.max_lyapunov_ci, self.ci_level)[1]

    def convergence(self, window_fraction: float = DEFAULT_WINDOW_FRACTION,
                    scale_floor: float = DEFAULT_SCALE_FLOOR_PER_S) -> float:
        """See :meth:`LyapunovAccumulator.convergence`; ``inf`` before accumulation."""
        if self._acc is None:
            return math.inf
        return self._acc.convergence(window_fraction, scale_floor)

    @property
    def converged(self) -> bool:
        """Convergence measure within ``convergence_tol``."""
        return self.convergence() <= self.convergence_tol

    def result(self) -> LyapunovResult:
        """Snapshot of the estimate; ``final_state``/``final_time`` are the last sample."""
        x_last = np.zeros(0) if self._x_last is None else self._x_last
        t_last = math.nan if self._t_last is None else self._t_last
        if self._acc is None:
            nan = np.full(self.k, np.nan)
            return LyapunovResult(nan, np.zeros(0), np.zeros((0, self.k)), np.zeros(0), False, math.inf,
                                  np.array(x_last, dtype=float), t_last, stderr=nan, ci_low=nan,
                                  ci_high=nan, ci_level=self.ci_level,
                                  verdict_reason="no interval completed yet")
        return self._acc.result(x_last, t_last, self.convergence_tol, stopped_by="stream")
