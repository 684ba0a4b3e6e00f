"""The batch estimator :func:`lyapunov_spectrum` and its :class:`StoppingRule`."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .accumulator import DEFAULT_CONVERGENCE_TOL, LyapunovAccumulator, initial_tangent_vectors, orthonormalise
from .flow import TangentFlow
from .result import LyapunovResult
from .uncertainty import DEFAULT_CI_LEVEL

#: Default re-orthonormalisation interval Delta t [s].
DEFAULT_INTERVAL_S = 1.0
#: Default number of renormalisation intervals of a batch run.
DEFAULT_N_INTERVALS = 500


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
