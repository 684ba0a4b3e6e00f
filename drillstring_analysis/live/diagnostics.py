"""What the live analysis tells the operator: the /diagnostics status and the log lines.

:func:`diagnostics_snapshot` of an :class:`AnalysisCore` is read only: it reports the core's last
state (the confidence interval as last evaluated), so asking for it never changes the events.
:func:`log_line` is the node's log text of an event.  May import: ``drillstring_sim.interface``,
``drillstring_analysis.chaos.regimes``; no rclpy.
"""
from __future__ import annotations

import math

from drillstring_sim.interface import NOT_AVAILABLE, DiagnosticLevel, diagnostic_text

from drillstring_analysis.chaos import regimes

from .events import (DiagnosticsSnapshot, Event, FlagTransition, ForecastFailed, ForecastRequested, ForecastResult,
                     Restart, SampleDropped)

#: The /diagnostics level of a live regime (the rest: WARN).
REGIME_LEVELS = {regimes.PERIODIC: DiagnosticLevel.OK, regimes.CHAOTIC: DiagnosticLevel.ERROR}


def forecast_interval_text(forecast: ForecastResult | None) -> str:
    """``[low, high]`` [1/s] of a forecast (JSON-readable), or n/a."""
    if forecast is None or forecast.max_lyapunov_ci_low is None or forecast.max_lyapunov_ci_high is None:
        return NOT_AVAILABLE
    return f"[{forecast.max_lyapunov_ci_low:.6f}, {forecast.max_lyapunov_ci_high:.6f}]"


def diagnostics_snapshot(core, lag_s: float | None, max_lag_s: float) -> DiagnosticsSnapshot:
    """The status of ``core``; ``lag_s`` [s]: how far the analysis is behind the sim."""
    regime = core.regime()
    level = REGIME_LEVELS.get(regime, DiagnosticLevel.WARN)
    message = _message(core, regime)
    if lag_s is not None and math.isfinite(lag_s) and lag_s > max_lag_s:
        level = max(level, DiagnosticLevel.WARN)
        message += f"; falling behind by {lag_s:.2f} s"
    values = _values(core, regime, lag_s)
    values.update({f"dropped_{key}": str(n) for key, n in sorted(core.dropped.items())})
    return DiagnosticsSnapshot(level, message, values)


def _message(core, regime: str) -> str:
    seg, last_t, lam = core.segment, core.analysed_time, core.max_lyapunov
    message = regime
    if regime == regimes.SETTLING and seg is not None and last_t is not None:
        since = seg.t_start if seg.settle_from is None else seg.settle_from
        message = f"settling: {last_t - since:.1f} of {seg.settle_until - since:.1f} s"
    elif regime == regimes.WAITING:
        message = "waiting for the model and modal states"
    elif lam is not None:
        message = f"{regime}, max Lyapunov exponent {lam:+.3f} 1/s"
        if regime == regimes.UNDETERMINED:
            message += f": {core.verdict_reason()}"
    cls = core.section.classification
    if cls is not None and cls.period and regime == regimes.PERIODIC:
        message += f" (period-{cls.period})"
    return message


def _values(core, regime: str, lag_s: float | None) -> dict[str, str]:
    seg, forecast = core.segment, core.forecast
    return {
        "rpm": diagnostic_text(core.rpm, ".3f"),
        "max_lyapunov": diagnostic_text(core.max_lyapunov, ".6f"),
        "converged": str(bool(seg is not None and seg.converged)).lower(),
        "regime": regime,
        "dominant_frequency_hz": diagnostic_text(core.dominant_frequency_hz(), ".4f"),
        "poincare_points": str(len(core.section)),
        "forecast_regime": core.forecasts.regime(),
        "forecast_lyapunov": diagnostic_text(None if forecast is None else forecast.max_lyapunov, ".6f"),
        "forecast_lyapunov_ci": forecast_interval_text(forecast),
        "samples_dropped": str(sum(core.dropped.values())),
        "chaotic": "unknown" if core.flag.value is None else str(core.flag.value).lower(),
        "intervals": str(0 if seg is None else seg.estimator.intervals_done),
        "analysed_time_s": diagnostic_text(core.analysed_time, ".3f"),
        "lag_s": diagnostic_text(lag_s, ".3f"),
        "forecast_rpm": diagnostic_text(None if forecast is None else forecast.rpm, ".3f"),
        "forecasts_superseded": str(core.forecasts.superseded),
        "max_lyapunov_ci_low": diagnostic_text(None if seg is None else seg.ci[0], ".6f"),
        "max_lyapunov_ci_high": diagnostic_text(None if seg is None else seg.ci[1], ".6f"),
        "max_lyapunov_stderr": diagnostic_text(None if seg is None else seg.stderr, ".6f"),
        "ci_level": diagnostic_text(None if seg is None else seg.estimator.ci_level, "g"),
        "verdict_reason": core.verdict_reason(),
    }


def log_line(event: Event, dropped_total: int) -> tuple[str, str] | None:
    """(severity ``info`` / ``warning``, text) of the node's log line for ``event``, or None
    (lambda per interval and Poincare points are not logged); ``dropped_total``: messages
    skipped so far."""
    e = event
    if isinstance(e, FlagTransition):
        return "info", (f"t = {e.t:.2f} s, {e.rpm:.2f} rpm: live flag {'CHAOTIC' if e.chaotic else 'not chaotic'}"
                        f" (max Lyapunov exponent {e.max_lyapunov:+.3f} 1/s, interval "
                        f"[{e.max_lyapunov_ci_low:+.3f}, {e.max_lyapunov_ci_high:+.3f}])")
    if isinstance(e, ForecastResult):
        return "info", (f"forecast for {e.rpm:.2f} rpm: {e.regime}, max Lyapunov exponent "
                        f"{e.max_lyapunov:+.3f} 1/s, interval {forecast_interval_text(e)} ({e.wall_time_s:.1f} s)")
    if isinstance(e, ForecastRequested):
        return "info", f"t = {e.t:.2f} s: forecasting {e.rpm:.2f} rpm"
    if isinstance(e, ForecastFailed):
        return "warning", f"forecast for {e.rpm:.2f} rpm failed: {e.reason}"
    if isinstance(e, Restart):
        return "info", (f"t = {e.t:.2f} s, {e.rpm:.2f} rpm: estimate restarted ({e.reason}), "
                        f"settling until t = {e.settle_until:.1f} s")
    if isinstance(e, SampleDropped):
        return "warning", f"skipped {e.source} message ({e.reason}: {e.detail}); {dropped_total} skipped so far"
    return None
