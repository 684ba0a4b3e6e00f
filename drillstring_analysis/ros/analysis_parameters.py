"""The parameters of the ``drillstring_analysis`` node.

The estimator, verdict and forecast settings are the fields of
:class:`drillstring_analysis.live.LiveSettings` under the same names; they change live (a
change of the estimator's interval, settling, section phase or buffer sizes restarts the
estimate). The worker kind and the diagnostics period are fixed at start.

The whirl's parameters (``whirl_*``, :class:`drillstring_analysis.live.whirl_monitor.WhirlMonitorSettings`)
are fixed at start.

The rpm advisor's parameters (``advice``, ``dask_scheduler``, ``advice_*``) are fixed at start
too; its points use the forecast's Lyapunov intervals (``forecast_intervals``, ``forecast_interval_revolutions``)
after ``advice_settle_revolutions``.
"""
from __future__ import annotations

import math
from dataclasses import fields

from drillstring_sim import interface
from drillstring_sim.parameters import ParameterSpec

from drillstring_analysis import live
from drillstring_analysis.drillstring.operating_point import AnalysisSettings
from drillstring_analysis.live.whirl_monitor import WhirlMonitorSettings

FORECAST_WORKERS = ("process", "thread", "none")
SOURCES = ("model", "measured", "both")
#: Message types a measured signal can arrive in (their fields: see live.measured.field_value).
MEASURED_TYPES = ("std_msgs/Float64", "sensor_msgs/Imu", "sensor_msgs/JointState")
#: What the measured signal is: any signal (chaos only), or a speed (also stick-slip).
MEASURED_KINDS = ("signal", "speed")
_DEFAULTS = live.LiveSettings()

#: name: (description, unit, low, high) for every LiveSettings field.
SETTINGS_FIELDS = {
    "interval_revolutions": ("re-orthonormalisation interval Delta t of the streaming Lyapunov "
                             "estimator, in spindle revolutions", "rev", 1.0e-3, 10.0),
    "estimator_rate_hz": ("most samples per simulated second the streaming estimator shadows; "
                          "faster streams are thinned to it (each skipped sample is still checked)",
                          "Hz", 1.0, 1.0e5),
    "settling_revolutions": ("revolutions after an rpm or model change or a time jump before the "
                             "live verdict", "rev", 0.0, 1.0e5),
    "lyapunov_threshold": ("the chaos flag needs lambda_max beyond +-this", "1/s", 1.0e-6, 100.0),
    "flag_hold_intervals": ("intervals lambda_max must stay beyond the threshold to set the flag "
                            "(at least: it also waits for lambda's 95 % interval to exclude 0)",
                            "", 1, 1_000_000),
    "judge_after_intervals": ("intervals accumulated before the flag is judged (tangent vector "
                              "alignment)", "", 0, 1_000_000),
    "convergence_tol": ("relative spread of lambda_max over the last 20 % of the history for "
                        "'converged'", "", 1.0e-6, 10.0),
    "time_jump_s": ("a gap in simulated time longer than this restarts the estimate", "s",
                    1.0e-3, 1.0e6),
    "rpm_steady_s": ("simulated time the rpm and model must stay unchanged before a forecast",
                     "s", 0.0, 1.0e4),
    "poincare_phase_rad": ("spindle phase of the Poincare section", "rad", -2.0 * math.pi,
                           2.0 * math.pi),
    "section_source": ("midspan motion for the Poincare section and the spectrum: the "
                       "lateral_state topic, or the modal state itself (half the messages)",
                       live.SECTION_SOURCES),
    "poincare_capacity": ("Poincare points kept", "", 32, 1_000_000),
    "spectrum_samples": ("lateral samples in the rolling spectrum", "", 64, 1_000_000),
    "forecast": ("run the batch analysis at each new operating point", "", None, None),
    "forecast_settling_revolutions": ("forecast: settling revolutions N_s (thesis 2000)", "rev",
                                      0.0, 1.0e6),
    "forecast_intervals": ("forecast: Lyapunov intervals N_t (thesis 500)", "", 1, 1_000_000),
    "forecast_interval_revolutions": ("forecast: interval Delta t (thesis 0.1)", "rev", 1.0e-3, 10.0),
}

NODE_SPECS = (
    ParameterSpec("forecast_worker", "process", "where the forecast runs: a worker process (the "
                  "kernels hold the GIL), a thread, or none", choices=FORECAST_WORKERS,
                  read_only=True, read_only_reason="the worker is started with the node"),
    ParameterSpec("diagnostics_period_s", 1.0, "period of /diagnostics", "s", 0.05, 60.0,
                  read_only=True, read_only_reason="the timer is created at start"),
    ParameterSpec("max_lag_s", 1.0, "lag behind the simulation (last /clock minus last analysed "
                  "sample) reported as falling behind", "s", 0.0, 1.0e6),
    ParameterSpec("max_backlog_s", 30.0, "simulated time the analysis may fall behind /clock: beyond "
                  "it the waiting samples are shed (counted as overload) and the estimate restarts "
                  "at the newest one", "s", 0.1, 1.0e5),
    ParameterSpec("stall_timeout_s", 5.0, "wall time without an analysed sample, while /clock "
                  "advances, after which /diagnostics goes ERROR and the node re-creates its "
                  "subscriptions", "s", 0.5, 3600.0),
)


#: ``source:=measured|both``: chaos from a measured signal (drillstring_analysis.chaos.data).
_AT_START = "the subscription and timer are created at start"
MEASURED_SPECS = (
    ParameterSpec("source", "model", "what the verdict comes from: the model's tangent-space lambda, "
                  "a measured signal (data path), or both with their agreement in /diagnostics",
                  choices=SOURCES, read_only=True, read_only_reason=_AT_START),
    ParameterSpec("measured_topic", interface.LATERAL_STATE, "topic of the measured signal",
                  read_only=True, read_only_reason=_AT_START),
    ParameterSpec("measured_type", "sensor_msgs/JointState", "message type of measured_topic",
                  choices=MEASURED_TYPES, read_only=True, read_only_reason=_AT_START),
    ParameterSpec("measured_field", "midspan_x,midspan_y", "field path(s), comma separated (one "
                  "channel each): data, linear_acceleration.x, position[0] or a JointState name",
                  read_only=True, read_only_reason=_AT_START),
    ParameterSpec("measured_kind", "signal", "speed: the first measured field is a bit or surface speed "
                  "(any unit); also the stick-slip severity, stick fraction, period and flag on "
                  "/drillstring/stick_slip_severity, /drillstring/stick_slip and /diagnostics",
                  choices=MEASURED_KINDS, read_only=True, read_only_reason=_AT_START),
    ParameterSpec("window_s", 120.0, "sliding window of the measured signal", "s", 10.0, 3600.0,
                  read_only=True, read_only_reason=_AT_START),
    ParameterSpec("min_window_s", 30.0, "measured signal needed before the first verdict", "s", 5.0, 3600.0,
                  read_only=True, read_only_reason=_AT_START),
    ParameterSpec("update_period_s", 5.0, "period of the measured-signal verdict", "s", 0.5, 600.0,
                  read_only=True, read_only_reason=_AT_START),
    ParameterSpec("stick_slip_agreement_tol", 0.2, "source:=both with measured_kind:=speed: the model's and "
                  "the measured stick-slip agree when their torsional regimes are the same and their "
                  "severities differ by at most this (absolute; 0.2 is well inside the 0.3 between the "
                  "flag's off and on thresholds)", "", 0.0, 10.0, read_only=True, read_only_reason=_AT_START),
)


#: The live whirl (source:=model|both): ``whirl_<field>`` sets WhirlMonitorSettings.<field>.
_WHIRL_AT_START = "the whirl monitor is created at start"
_WHIRL = WhirlMonitorSettings()
WHIRL_SPECS = (
    ParameterSpec("whirl_window_s", _WHIRL.window_s, "span of lateral_state the whirl direction, frequency and "
                  "the lower stabilizer's contact are estimated over (while the torsional regime is stick-slip: "
                  "whole cycles, see whirl_stick_slip_cycles)", "s", 2.0, 600.0,
                  read_only=True, read_only_reason=_WHIRL_AT_START),
    ParameterSpec("whirl_stick_slip_cycles", _WHIRL.stick_slip_cycles, "while the model's torsional regime is "
                  "stick-slip the whirl window spans the fewest whole cycles of its period at least whirl_window_s "
                  "long and at least this many, so lateral_regime describes the whole cycle, not its phase",
                  "", 1, 20, read_only=True, read_only_reason=_WHIRL_AT_START),
    ParameterSpec("whirl_hold_s", _WHIRL.hold_s, "sample time a new lateral whirl word (stable, forward or "
                  "backward whirl) must hold before lateral_regime reports it (chaotic lateral follows the "
                  "chaos flag's own hold)", "s", 0.0, 600.0, read_only=True, read_only_reason=_WHIRL_AT_START),
)


def whirl_settings(values: dict) -> WhirlMonitorSettings:
    """WhirlMonitorSettings from the ``whirl_*`` parameter values (ValueError naming the parameter)."""
    try:
        return WhirlMonitorSettings(window_s=values["whirl_window_s"], hold_s=values["whirl_hold_s"],
                                    stick_slip_cycles=values["whirl_stick_slip_cycles"])
    except ValueError as err:
        raise ValueError(f"whirl_{err}") from None


#: The rpm advisor (drillstring_analysis.studies.advisor): periodic bands around the current rpm.
_ADVICE_AT_START = "the advice worker is started with the node"
ADVICE_SPECS = (
    ParameterSpec("advice", True, "publish /drillstring/rpm_advice: the periodic rpm bands around the "
                  "current rpm, recomputed on a model change, when the rpm leaves the scan, or on ~/advise",
                  read_only=True, read_only_reason=_ADVICE_AT_START),
    ParameterSpec("dask_scheduler", "", "where the advice runs: empty = an embedded LocalCluster "
                  "at the lowest OS priority (nice 19), or a dask scheduler address tcp://HOST:8786",
                  read_only=True, read_only_reason=_ADVICE_AT_START),
    ParameterSpec("advice_workers", 0, "advice: worker processes of the embedded LocalCluster (0 = "
                  "one per core; at nice 19 they only take the CPU time the live nodes leave idle)",
                  "", 0, 256, read_only=True, read_only_reason=_ADVICE_AT_START),
    ParameterSpec("advice_span_rpm", 15.0, "advice: scan the current rpm +- this", "rpm", 0.5, 200.0,
                  read_only=True, read_only_reason=_ADVICE_AT_START),
    ParameterSpec("advice_step_rpm", 0.5, "advice: rpm step of the scan", "rpm", 0.01, 50.0,
                  read_only=True, read_only_reason=_ADVICE_AT_START),
    ParameterSpec("advice_settle_revolutions", 2000.0, "advice: settling revolutions per point "
                  "(thesis 2000)", "rev", 0.0, 1.0e6, read_only=True, read_only_reason=_ADVICE_AT_START),
)


def advice_settings(values: dict) -> AnalysisSettings:
    """The analysis of each advice point: the forecast's intervals after the advice's settling."""
    settle = values["advice_settle_revolutions"]
    return AnalysisSettings(settle_revolutions=settle, intervals=int(values["forecast_intervals"]),
                            interval_revolutions=values["forecast_interval_revolutions"],
                            poincare_revolutions=int(min(500, settle)),
                            poincare_phase_rad=values["poincare_phase_rad"])


def measured_fields(text: str) -> tuple[str, ...]:
    return tuple(f.strip() for f in text.split(",") if f.strip())


def settings_specs() -> tuple[ParameterSpec, ...]:
    specs = []
    for f in fields(live.LiveSettings):
        entry = SETTINGS_FIELDS[f.name]
        if isinstance(entry[1], tuple):
            specs.append(ParameterSpec(f.name, getattr(_DEFAULTS, f.name), entry[0], choices=entry[1]))
        else:
            description, unit, low, high = entry
            specs.append(ParameterSpec(f.name, getattr(_DEFAULTS, f.name), description, unit, low, high))
    return tuple(specs)


def analysis_specs() -> dict[str, ParameterSpec]:
    """Every parameter of the analysis node, by name."""
    return {s.name: s for s in settings_specs() + NODE_SPECS + MEASURED_SPECS + WHIRL_SPECS + ADVICE_SPECS}


def settings_from(values: dict) -> live.LiveSettings:
    """LiveSettings from parameter values (raises ValueError naming the field)."""
    return live.LiveSettings(**{f.name: values[f.name] for f in fields(live.LiveSettings)})
