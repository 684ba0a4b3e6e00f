"""The outcome of an estimate (:class:`LyapunovResult`) and its regime verdict from the
interval on lambda_1."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import regimes
from .uncertainty import DEFAULT_CI_LEVEL, MIN_CI_INTERVALS

#: Values of ``LyapunovResult.stopped_by``.
STOP_REASONS = ("intervals", "target_ci", "rel_ci", "max_intervals", "time_limit", "stream")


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
    verdict: str = regimes.UNDETERMINED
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
    regime = regimes.interval_regime(ci_low, ci_high)
    if not (math.isfinite(ci_low) and math.isfinite(ci_high)):
        return regime, f"too few intervals for a {pct} interval (need {MIN_CI_INTERVALS})"
    text = f"{pct} interval [{ci_low:+.4f}, {ci_high:+.4f}] 1/s"
    if regime == regimes.CHAOTIC:
        return regime, f"{text} lies above 0"
    if regime == regimes.PERIODIC:
        return regime, f"{text} lies below 0"
    return regime, (f"{text} contains 0: lambda_1 is near zero (e.g. quasi-periodic motion) "
                    "or the run is too short")
