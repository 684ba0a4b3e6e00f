"""The live analysis's settings, validated once: :class:`LiveSettings`.

May import: ``drillstring_analysis.drillstring`` (the forecast's batch settings); no rclpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from drillstring_analysis.drillstring.operating_point import AnalysisSettings

#: Where the midspan motion of the Poincare section and the spectrum comes from.
SECTION_SOURCES = ("lateral", "modal")


@dataclass(frozen=True)
class LiveSettings:
    """Settings of the live analysis; the names are the analysis node's parameter names."""

    interval_revolutions: float = 0.1       # rev, Delta t of the streaming estimator (thesis 0.1 rev)
    estimator_rate_hz: float = 200.0        # Hz, most samples per simulated second the estimator
                                            # shadows (the rest are checked, not integrated)
    settling_revolutions: float = 300.0     # rev, settling after an rpm/model change or time jump
    lyapunov_threshold: float = 0.05        # 1/s, lambda must cross +-this to set the flag
    flag_hold_intervals: int = 30           # intervals lambda must stay beyond the threshold (at least:
                                            # the flag also waits for its interval to exclude 0)
    judge_after_intervals: int = 50         # intervals accumulated before the flag is judged
    convergence_tol: float = 0.05           # -, relative spread of lambda for "converged"
    time_jump_s: float = 1.0                # s, a larger gap (or confirmed step back) restarts
    rpm_steady_s: float = 0.5               # s, rpm/model unchanged this long before a forecast
    poincare_phase_rad: float = 0.0         # rad, spindle phase of the Poincare section
    section_source: str = "lateral"         # midspan motion for the section and spectrum: the
                                            # lateral_state topic, or the modal state's own
    poincare_capacity: int = 2000           # points kept
    spectrum_samples: int = 4096            # lateral samples in the rolling spectrum
    forecast: bool = True                   # run the forecast at each new operating point
    forecast_settling_revolutions: float = 2000.0   # rev, thesis N_s
    forecast_intervals: int = 500           # thesis N_t
    forecast_interval_revolutions: float = 0.1      # rev, thesis Delta t

    def __post_init__(self) -> None:
        positive = ("interval_revolutions", "estimator_rate_hz", "lyapunov_threshold", "flag_hold_intervals",
                    "convergence_tol", "time_jump_s", "poincare_capacity", "spectrum_samples",
                    "forecast_intervals", "forecast_interval_revolutions")
        non_negative = ("settling_revolutions", "judge_after_intervals", "rpm_steady_s",
                        "forecast_settling_revolutions")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type == "bool":
                if not isinstance(value, bool):
                    raise ValueError(f"{f.name}: expected true or false, got {value!r}")
                continue
            if f.type == "str":
                if value not in SECTION_SOURCES:
                    raise ValueError(f"{f.name}: must be one of {', '.join(SECTION_SOURCES)}, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{f.name}: expected a finite number, got {value!r}")
            if f.type == "int" and not float(value).is_integer():
                raise ValueError(f"{f.name}: expected an integer, got {value!r}")
            if f.name in positive and not value > 0:
                raise ValueError(f"{f.name}: must be > 0, got {value!r}")
            if f.name in non_negative and not value >= 0:
                raise ValueError(f"{f.name}: must be >= 0, got {value!r}")

    @property
    def forecast_analysis(self) -> AnalysisSettings:
        """The batch analysis the forecast runs."""
        return AnalysisSettings(settle_revolutions=self.forecast_settling_revolutions,
                                intervals=int(self.forecast_intervals),
                                interval_revolutions=self.forecast_interval_revolutions,
                                poincare_phase_rad=self.poincare_phase_rad)

    def estimator_fields(self) -> tuple:
        """The fields whose change restarts the estimator."""
        return (self.interval_revolutions, self.settling_revolutions, self.poincare_phase_rad,
                self.poincare_capacity, self.spectrum_samples, self.section_source)

