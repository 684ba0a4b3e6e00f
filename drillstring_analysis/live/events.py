"""What the live analysis reports: one frozen dataclass per event, and the diagnostics snapshot.

Every :class:`~drillstring_analysis.live.core.AnalysisCore` call returns a list of these
(:data:`Event`); none carries a non-finite number.  May import: nothing of the package.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Union

#: The analysis node's name, and the task and name of its status on /diagnostics.
NODE_NAME = "drillstring_analysis"
DIAGNOSTIC_TASK = "lateral vibration"
DIAGNOSTIC_NAME = f"{NODE_NAME}: {DIAGNOSTIC_TASK}"


@dataclass(frozen=True)
class Restart:
    t: float                # s, sample at which the estimator restarted
    reason: str             # start, rpm, model, time_jump, overload, settings, integration_error
    rpm: float
    settle_until: float     # s, end of settling


@dataclass(frozen=True)
class LyapunovInterval:
    t: float                # s, end of the interval
    rpm: float
    max_lyapunov: float     # 1/s, running finite-time estimate since the end of settling
    intervals: int          # intervals accumulated
    converged: bool
    chaotic: bool | None    # the live flag after this interval (None: no verdict yet)
    regime: str
    # lambda's confidence interval and standard error [1/s] as of the last evaluation (at
    # most CI_EVERY_INTERVALS - 1 intervals old); None while undefined (< 30 intervals).
    max_lyapunov_ci_low: float | None = None
    max_lyapunov_ci_high: float | None = None
    max_lyapunov_stderr: float | None = None


@dataclass(frozen=True)
class FlagTransition:
    t: float
    chaotic: bool
    max_lyapunov: float
    rpm: float
    max_lyapunov_ci_low: float      # 1/s, the interval that allowed the transition
    max_lyapunov_ci_high: float


@dataclass(frozen=True)
class PoincarePoint:
    t: float                # s, time of the section crossing
    x: float                # m, midspan displacement
    y: float
    vx: float               # m/s, midspan velocity
    vy: float


@dataclass(frozen=True)
class ForecastRequested:
    request_id: int
    t: float                # s, sample whose state the forecast starts from
    rpm: float


@dataclass(frozen=True)
class ForecastResult:
    request_id: int
    t: float                # s, of the request
    rpm: float
    max_lyapunov: float     # 1/s, batch estimate at the new operating point
    chaotic: bool           # max_lyapunov > lyapunov_threshold
    regime: str             # operating_point.analyse_point's regime (period-1, chaotic, ...)
    converged: bool
    wall_time_s: float
    max_lyapunov_ci_low: float | None = None    # 1/s, at ci_level; None if undefined
    max_lyapunov_ci_high: float | None = None
    max_lyapunov_stderr: float | None = None    # 1/s
    ci_level: float | None = None
    lyapunov_verdict: str = "undetermined"      # from the interval (chaotic / periodic / undetermined)


@dataclass(frozen=True)
class ForecastFailed:
    request_id: int
    t: float
    rpm: float
    reason: str


@dataclass(frozen=True)
class SampleDropped:
    source: str             # modal_state, lateral_state, model
    reason: str             # wrong_length, wrong_names, non_finite, invalid_value, duplicate,
                            # out_of_order, no_model, invalid_model, integration_error
    detail: str
    t: float | None = None


Event = Union[Restart, LyapunovInterval, FlagTransition, PoincarePoint, ForecastRequested,
              ForecastResult, ForecastFailed, SampleDropped]


@dataclass
class DiagnosticsSnapshot:
    """What ``/diagnostics`` reports (level OK/WARN/ERROR = 0/1/2, key values as strings)."""

    level: int
    message: str
    values: dict[str, str]
    name: str = DIAGNOSTIC_NAME



def event_dict(event: Event) -> dict:
    """A JSON-friendly dict of an event, with its type under ``"event"``."""
    return {"event": type(event).__name__, **asdict(event)}
