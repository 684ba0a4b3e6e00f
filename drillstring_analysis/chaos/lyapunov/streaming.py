"""The online estimator :class:`StreamingLyapunov`: fed timestamped states of a running
simulation, it shadows the received trajectory."""
from __future__ import annotations

import math

import numpy as np

from .accumulator import (DEFAULT_CONVERGENCE_TOL, DEFAULT_SCALE_FLOOR_PER_S, DEFAULT_WINDOW_FRACTION,
                          LyapunovAccumulator, initial_tangent_vectors)
from .flow import TangentFlow
from .result import LyapunovResult, lyapunov_verdict
from .uncertainty import DEFAULT_CI_LEVEL

#: Relative tolerance, in units of the interval, for "a sample lies on a renormalisation
#: boundary" (sample times and boundaries are both sums of floats).
BOUNDARY_REL_TOL = 1e-9
#: Default number of intervals the streaming estimator keeps in its history (bounded memory
#: for long-running nodes).
DEFAULT_STREAM_HISTORY_CAPACITY = 100_000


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

    **Uncertainty.**  The same variogram interval as the batch estimator, over the kept history
    (``history_capacity`` intervals, so bounded memory):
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
