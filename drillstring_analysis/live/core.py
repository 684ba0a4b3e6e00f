"""What the analysis node does with its samples: :class:`AnalysisCore` (rules: the package docstring).

The core holds the operating point (model, rpm, segment) and hands the rest to collaborators:
:class:`~.timeline.SampleTimeline` judges each sample's time, :class:`Segment` feeds one
estimator run and evaluates its interval, :class:`~.flag.ChaosFlag` decides, the section
(:mod:`.section`) and the forecasts (:class:`~.forecaster.ForecastBook`) do their parts, and
:func:`~.diagnostics.diagnostics_snapshot` reports.  May import: ``drillstring_sim`` (not
``ros/``), ``drillstring_analysis.chaos`` and ``.drillstring``; no rclpy.

The model is the lateral one (:class:`ModalSystem`, the estimator's flow
:class:`DrillstringTangentFlow`) or, with ``torsional_modes`` > 0, the coupled lateral-torsional
one (:class:`CoupledSystem`, :class:`CoupledTangentFlow`): the same segments, settling,
intervals, flag and restarts shadow either.  The coupled model has no forecast (the forecaster
runs the lateral model).
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from drillstring_sim.dynamics.coupled_system import CoupledSystem, build_system
from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.integration.coupled_kernel import CoupledKernel
from drillstring_sim.interface import LATERAL_NAMES, modal_state_names
from drillstring_sim.model.config import ModelConfig

from drillstring_analysis.chaos import regimes
from drillstring_analysis.chaos.lyapunov import StreamingLyapunov, lyapunov_verdict
from drillstring_analysis.chaos.values import finite_or_none
from drillstring_analysis.drillstring.coupled_flow import CoupledTangentFlow
from drillstring_analysis.drillstring.tangent_flow import DrillstringTangentFlow

from .diagnostics import diagnostics_snapshot
from .events import DiagnosticsSnapshot, Event, FlagTransition, ForecastResult, LyapunovInterval, Restart, SampleDropped
from .flag import ChaosFlag
from .forecaster import ForecastBook, Forecaster
from .samples import (LateralSample, ModalSample, NameMap, SampleError, check_modal_sample, parse_lateral_state,
                      parse_modal_state)
from .section import MidspanSection, SpindlePhase
from .settings import LiveSettings
from .timeline import SampleTimeline, TimeCheck

#: Relative change of the spindle speed that counts as an rpm change.
RPM_CHANGE_REL_TOL = 1e-9
#: Intervals of lambda history the streaming estimator keeps (its convergence window is the
#: last 20 % of it).
HISTORY_CAPACITY = 1000
#: Drop reasons of samples that never reached the core (the others were received and refused).
GAP_REASONS = ("lost", "overload")
#: Restart reasons that mean a new operating point (and so a forecast).
FORECAST_REASONS = ("start", "rpm", "model")
#: Set speed [rpm] the coupled model is built at when it arrives; the segments' set speeds come
#: with the samples (:meth:`CoupledSystem.with_rpm`, no FE rebuild).
COUPLED_BUILD_RPM = 60.0
#: Intervals between two evaluations of lambda's confidence interval (besides those the flag
#: asks for when only the interval can decide).
CI_EVERY_INTERVALS = 10


@dataclass
class Segment:
    """A stretch of constant rpm and model: one estimator run."""

    rpm: float
    speed: float                # rad/s
    t_start: float
    settle_until: float
    estimator: StreamingLyapunov
    forecast_due: float | None  # s; None once requested
    max_lyapunov: float = math.nan
    converged: bool = False
    lyapunov_events: int = 0
    ci: tuple[float, float] = (math.nan, math.nan)     # 1/s, lambda's interval at ci_at
    stderr: float = math.nan                           # 1/s
    ci_at: int = 0                                     # intervals done at its evaluation
    last_fed: float = -math.inf                        # s, time of the last sample the estimator took
    settle_from: float | None = None                   # s, where the settling began (an overload
                                                       # restart keeps it); None: t_start

    def refresh_interval(self) -> tuple[float, float]:
        """Evaluate lambda's interval now (once per interval count at most)."""
        done = self.estimator.intervals_done
        if done != self.ci_at:
            self.ci, self.stderr, self.ci_at = self.estimator.max_lyapunov_ci, float(self.estimator.stderr[0]), done
        return self.ci

    def interval_excludes_zero(self, chaotic: bool) -> bool:
        low, high = self.ci
        return low > 0.0 if chaotic else high < 0.0

    def feed(self, t: float, state: np.ndarray, rate_hz: float) -> bool:
        """Samples closer than 1/rate_hz to the last one the estimator took are skipped: it
        integrates its own model between the samples it shadows, so a faster stream only costs
        time (5 ms between anchors at the 200 Hz default)."""
        if t - self.last_fed < (1.0 - 1e-6) / rate_hz:
            return True
        self.last_fed = t
        return self.estimator.feed(t, state)

    def new_intervals(self) -> list[tuple[int, float, float]]:
        """(interval number, end time [s], running lambda [1/s]) of the intervals not reported yet."""
        done = self.estimator.intervals_done
        new = done - self.lyapunov_events
        if new <= 0:
            return []
        self.converged = bool(self.estimator.converged)
        history_t, history = self.estimator.history_t[-new:], self.estimator.history[-new:, 0]
        self.lyapunov_events = done
        return [(done - new + i + 1, float(t), float(lam)) for i, (t, lam) in enumerate(zip(history_t, history))]


def same_speed(a: float, b: float) -> bool:
    return abs(a - b) <= RPM_CHANGE_REL_TOL * max(abs(a), abs(b))


class AnalysisCore:
    """Live analysis of a stream of modal and lateral states (see the package docstring)."""

    def __init__(self, settings: LiveSettings = LiveSettings(), forecaster: str | Forecaster = "sync"):
        self.settings = settings
        self.forecasts = ForecastBook(forecaster if isinstance(forecaster, Forecaster) else Forecaster(forecaster))
        self.dropped: Counter = Counter()
        self.restarts: Counter = Counter()
        self.flag = ChaosFlag(settings.lyapunov_threshold, settings.flag_hold_intervals,
                              settings.judge_after_intervals)
        self.model: ModelConfig | None = None
        self.model_json: str | None = None
        self._system: ModalSystem | CoupledSystem | None = None     # coupled: at the segment's rpm
        self._modal_names: NameMap | None = None
        self._lateral_names = NameMap(LATERAL_NAMES)
        self.segment: Segment | None = None
        self._pending_reason = "start"
        self.timeline = SampleTimeline()
        self._carried: Segment | None = None       # the segment an overload gap interrupted
        self._gap_events: list[Event] = []         # losses seen by the time check, for the caller
        self._seen_sample = False
        self.phase = SpindlePhase()
        self._last_lateral_t: float | None = None
        self.section = MidspanSection(settings)

    # --- inputs ---------------------------------------------------------------------------
    def set_model(self, text: str) -> list[Event]:
        """The model configuration JSON (``ModelConfig.to_json()``); a repeat is ignored."""
        try:
            cfg = ModelConfig.from_json(text)
            if cfg == self.model:
                return []
            system = build_system(cfg, COUPLED_BUILD_RPM)
        except (ValueError, TypeError, AttributeError, ArithmeticError, np.linalg.LinAlgError) as err:
            return [self._drop("model", "invalid_model", str(err))]
        self.model, self.model_json, self._system = cfg, cfg.to_json(), system
        n_torsion = system.n_torsion if isinstance(system, CoupledSystem) else 0
        self._modal_names = NameMap(modal_state_names(system.n_modes, n_torsion))
        self.segment = None
        self._pending_reason = "model" if self._seen_sample else "start"
        return []

    def feed_modal_state(self, t: float, names: Sequence[str], position, velocity) -> list[Event]:
        """A ``/drillstring/modal_state`` sample as JointState arrays."""
        if self._modal_names is None:
            return [self._drop("modal_state", "no_model", "no valid model received yet", t)]
        try:
            sample = parse_modal_state(t, names, position, velocity, self._modal_names)
        except SampleError as err:
            return [self._drop("modal_state", err.reason, err.detail, t)]
        return self._accept_modal(sample)

    def feed_modal(self, sample: ModalSample) -> list[Event]:
        """A modal state sample as arrays (validated like :meth:`feed_modal_state`)."""
        if self._system is None:
            return [self._drop("modal_state", "no_model", "no valid model received yet", sample.t)]
        try:
            sample = check_modal_sample(sample, self._system.n_modes, self._n_torsion)
        except SampleError as err:
            return [self._drop("modal_state", err.reason, err.detail, sample.t)]
        return self._accept_modal(sample)

    def shed(self, source: str, count: int, detail: str) -> list[Event]:
        """``count`` messages of ``source`` the node dropped on purpose to catch up (counted as
        ``<source>.overload``); shed modal states restart the estimate at the next sample."""
        if count <= 0:
            return []
        self.dropped[f"{source}.overload"] += count - 1
        if source == "modal_state":
            self._overload_gap()
        return [self._drop(source, "overload", detail)]

    def reject(self, source: str, reason: str, detail: str) -> list[Event]:
        """Count a message that could not even be read (e.g. malformed bytes on ``source``)."""
        return [self._drop(source, reason, detail)]

    def feed_lateral_state(self, t: float, names: Sequence[str], position, velocity, effort=()) -> list[Event]:
        """A ``/drillstring/lateral_state`` sample as JointState arrays."""
        try:
            sample = parse_lateral_state(t, names, position, velocity, effort, self._lateral_names)
        except SampleError as err:
            return [self._drop("lateral_state", err.reason, err.detail, t)]
        return self.feed_lateral(sample)

    def feed_lateral(self, sample: LateralSample) -> list[Event]:
        """A lateral sample as arrays: feeds the Poincare section and the spectrum."""
        last = self._last_lateral_t
        if last is not None and sample.t <= last and last - sample.t <= self.settings.time_jump_s:
            reason = "duplicate" if sample.t == last else "out_of_order"
            return [self._drop("lateral_state", reason, f"t = {sample.t!r} s after {last!r} s", sample.t)]
        self._last_lateral_t = sample.t
        seg = self.segment
        if self.settings.section_source != "lateral" or seg is None or sample.t < seg.t_start:
            return []
        angle = self.phase.at(sample.t, self.settings.time_jump_s)
        return self.section.feed(sample.t, angle, sample.position[:2], sample.velocity[:2])

    def poll(self) -> list[Event]:
        """Forecast results that arrived; superseded ones are dropped."""
        return self.forecasts.collect()

    def configure(self, settings: LiveSettings) -> list[Event]:
        """Apply new settings; a change of the estimator's settings restarts it."""
        old, self.settings = self.settings, settings
        self.flag.threshold = settings.lyapunov_threshold
        self.flag.hold, self.flag.judge_after = settings.flag_hold_intervals, settings.judge_after_intervals
        if old.estimator_fields() != settings.estimator_fields():
            self.section = MidspanSection(settings)
            if self.segment is not None:
                self.segment, self._pending_reason = None, "settings"
        return []

    def close(self) -> None:
        self.forecasts.forecaster.close()

    @property
    def coupled_model(self) -> bool:
        """The model is the coupled lateral-torsional one."""
        return isinstance(self._system, CoupledSystem)

    @property
    def _n_torsion(self) -> int:
        """Torsional state entries of a modal state (0 for the lateral model)."""
        return self._system.n_torsion if self.coupled_model else 0

    @property
    def _lateral_system(self) -> ModalSystem:
        """The lateral modal basis (the coupled model's lateral part)."""
        return self._system.lateral if self.coupled_model else self._system

    # --- outputs --------------------------------------------------------------------------
    @property
    def rpm(self) -> float | None:
        return None if self.segment is None else self.segment.rpm

    @property
    def max_lyapunov(self) -> float | None:
        """Latest running lambda_max [1/s] of this segment (None before the first interval)."""
        seg = self.segment
        return None if seg is None or not math.isfinite(seg.max_lyapunov) else seg.max_lyapunov

    @property
    def analysed_time(self) -> float | None:
        """Time of the last accepted modal sample [s]."""
        return self.timeline.last_t

    def regime(self) -> str:
        """waiting, settling, undetermined, periodic, quasi-periodic or chaotic."""
        seg, last_t = self.segment, self.timeline.last_t
        if seg is None:
            return regimes.WAITING
        if seg.lyapunov_events == 0 or not self.flag.decided:
            return regimes.SETTLING if last_t is None or last_t < seg.settle_until else regimes.UNDETERMINED
        if not seg.interval_excludes_zero(bool(self.flag.value)):
            return regimes.UNDETERMINED
        return regimes.model_regime(bool(self.flag.value), self.section.regime())

    def verdict_reason(self) -> str:
        """Why :meth:`regime` is what it is (one sentence)."""
        seg, regime = self.segment, self.regime()
        if regime in (regimes.WAITING, regimes.SETTLING):
            return regime
        flag = self.flag
        judged = seg.estimator.intervals_done
        if regime == regimes.UNDETERMINED and not flag.decided and not flag.blocked:
            if judged < flag.judge_after:
                return f"judging after {flag.judge_after} intervals ({judged} so far)"
            return (f"lambda_max has stayed beyond +-{flag.threshold:g} 1/s for {flag.run} of "
                    f"{flag.hold} intervals")
        return lyapunov_verdict(*seg.ci, seg.estimator.ci_level)[1]

    def dominant_frequency_hz(self) -> float | None:
        """Largest peak of the midspan x spectrum over the last ``spectrum_samples`` samples."""
        return self.section.dominant_frequency_hz()

    @property
    def forecast(self) -> ForecastResult | None:
        """The latest forecast that succeeded (None while none has, or the last one failed)."""
        return self.forecasts.result

    def diagnostics(self, lag_s: float | None = None, max_lag_s: float = 1.0) -> DiagnosticsSnapshot:
        """The status for /diagnostics; ``lag_s`` [s]: how far the analysis is behind the sim."""
        return diagnostics_snapshot(self, lag_s, max_lag_s)

    # --- the modal stream -----------------------------------------------------------------
    def _accept_modal(self, sample: ModalSample) -> list[Event]:
        """A sample whose values are valid: check its time, then analyse it."""
        problem = self._check_time(sample.t)
        if problem is not None:
            return [problem]
        events, self._gap_events = self._gap_events, []
        seg = self.segment
        if seg is None or not same_speed(sample.spindle_speed, seg.speed):
            if seg is not None:
                self._pending_reason = "rpm"
            events.append(self._start_segment(sample))
            seg = self.segment
        angle = self.phase.track(sample, self.timeline.last_t)
        events += self._feed_estimator(seg, sample, angle)
        self.timeline.last_t, self._seen_sample = sample.t, True
        if self.segment is not None:
            if self.settings.section_source == "modal":
                midspan = self._lateral_system.midspan_map
                events += self.section.feed(sample.t, angle, midspan @ sample.coordinates, midspan @ sample.rates)
            events += self._interval_events(seg)
            events += self._maybe_request_forecast(seg, sample, angle)
        return events + self.poll()

    def _feed_estimator(self, seg: Segment, sample: ModalSample, angle: float) -> list[Event]:
        """The estimator's state into the segment's run: [y, y', theta, contact flags] (lateral
        model), z = [y, y', torsional state, theta] (coupled; the flow reads the contact and the
        bit mode off the state)."""
        if self.coupled_model:
            state = sample.coupled_state(angle)
        else:
            state = np.concatenate([sample.coordinates, sample.rates, [angle], sample.contact])
        try:
            if seg.feed(sample.t, state, self.settings.estimator_rate_hz):
                return []
        except (stepper.IntegrationError, ValueError, FloatingPointError) as err:
            self.segment, self._pending_reason = None, "integration_error"
            return [self._drop("modal_state", "integration_error", str(err), sample.t)]
        return [self._drop("modal_state", "rejected", "rejected by the estimator", sample.t)]

    def _drop(self, source: str, reason: str, detail: str, t=None) -> SampleDropped:
        self.dropped[f"{source}.{reason}"] += 1
        if source == "modal_state" and reason not in GAP_REASONS:
            self.timeline.forget_spacing()      # a sample was there: the next step is no loss
        t = float(t) if isinstance(t, (int, float)) and math.isfinite(t) else None
        return SampleDropped(source, reason, detail, t)

    def _check_time(self, t: float) -> SampleDropped | None:
        """Duplicates and out-of-order samples are dropped; a long gap, or a step back that the
        next sample confirms, is a jump in time (the estimate restarts); lost samples open a
        new segment at the same operating point."""
        check = self.timeline.check(t, self.settings.time_jump_s, self.segment is not None)
        if check.kind in ("duplicate", "out_of_order"):
            return self._drop("modal_state", check.kind, check.detail, t)
        after_shed = self._pending_reason == "overload" and self.segment is None
        if check.kind == "jump_back" or (check.kind == "jump_forward" and not after_shed):
            self._time_jump()           # (after a shed backlog, the forward gap is that backlog)
        elif check.kind == "lost":
            self._lost_before(t, check)
        return None

    def _lost_before(self, t: float, check: TimeCheck) -> None:
        """Samples were lost before ``t``: counted, and the sample at ``t`` opens a new segment;
        the event is returned with that sample's events."""
        self.dropped["modal_state.lost"] += check.missing - 1
        self._gap_events.append(self._drop("modal_state", "lost", check.detail, t))
        self._overload_gap()

    def _overload_gap(self) -> None:
        """Samples are missing: the next sample starts a new segment at the same operating point."""
        if self.segment is not None:
            self._carried = self.segment
        self.segment, self._pending_reason = None, "overload"
        self.timeline.forget_spacing()
        self.phase.forget()

    def _time_jump(self) -> None:
        self.segment, self._pending_reason, self._carried = None, "time_jump", None
        self.timeline.restart()
        self._last_lateral_t = None
        self.phase.forget()

    def _start_segment(self, s: ModalSample) -> Restart:
        reason, self._pending_reason = self._pending_reason, "rpm"
        carried, self._carried = self._carried, None
        if reason == "overload" and carried is not None and not same_speed(carried.speed, s.spindle_speed):
            reason = "rpm"      # the rpm changed while samples were missing: a new operating point
        period = 60.0 / s.rpm
        settle_until = s.t + self.settings.settling_revolutions * period
        # A new operating point is forecast; a time jump or new settings are the same point.
        forecast = self._forecasting() and reason in FORECAST_REASONS
        forecast_due = s.t + self.settings.rpm_steady_s if forecast else None
        resumed = reason == "overload" and carried is not None
        if resumed:     # the same operating point: the simulator's orbit went on settling meanwhile
            settle_until, forecast_due = max(s.t, carried.settle_until), carried.forecast_due
        self.segment = Segment(s.rpm, s.spindle_speed, s.t, settle_until, self._estimator(s, settle_until),
                               forecast_due=forecast_due)
        if resumed:
            self.segment.settle_from = carried.t_start if carried.settle_from is None else carried.settle_from
        self.restarts[reason] += 1
        self.flag.restart()
        self.section = MidspanSection(self.settings)
        return Restart(s.t, reason, s.rpm, settle_until)

    def _estimator(self, s: ModalSample, settle_until: float) -> StreamingLyapunov:
        period = 60.0 / s.rpm
        return StreamingLyapunov(self._flow(s.rpm),
                                 interval=self.settings.interval_revolutions * period, k=1,
                                 settle_time=settle_until - s.t, history_capacity=HISTORY_CAPACITY,
                                 convergence_tol=self.settings.convergence_tol)

    def _flow(self, rpm: float) -> DrillstringTangentFlow | CoupledTangentFlow:
        """The model's tangent flow at set speed ``rpm``; the coupled system is carried to a new
        set speed once per segment at it."""
        if not self.coupled_model:
            return DrillstringTangentFlow(self._system, rpm)
        if self._system.rpm != rpm:
            self._system = self._system.with_rpm(rpm)
        return CoupledTangentFlow(CoupledKernel(self._system))

    def _forecasting(self) -> bool:
        """Forecasts are asked for the lateral model only (the forecaster runs it)."""
        return self.settings.forecast and self.forecasts.forecaster.mode != "none" and not self.coupled_model

    # --- the verdict ----------------------------------------------------------------------
    def _interval_events(self, seg: Segment) -> list[Event]:
        """One LyapunovInterval per new interval, and a FlagTransition where the flag changed."""
        intervals = seg.new_intervals()
        events: list[Event] = []
        for n, t, lam in intervals:
            if not math.isfinite(lam):
                self.dropped["lyapunov.non_finite"] += 1
                continue
            seg.max_lyapunov = lam
            # The estimator's interval is that of its latest interval: evaluate it at the last
            # of a batch (a flag asking earlier in a batch gets that one too).
            if n == intervals[-1][0] and n - seg.ci_at >= CI_EVERY_INTERVALS:
                seg.refresh_interval()
            if self.flag.update(lam, n, seg.refresh_interval):
                events.append(FlagTransition(t, bool(self.flag.value), lam, seg.rpm, *seg.ci))
            self.section.classify(lam, seg.settle_until)
            events.append(LyapunovInterval(t, seg.rpm, lam, n, seg.converged, self.flag.value, self.regime(),
                                           finite_or_none(seg.ci[0]), finite_or_none(seg.ci[1]),
                                           finite_or_none(seg.stderr)))
        # Events precede by time: a transition happens at its interval's end.
        return sorted(events, key=lambda e: (e.t, isinstance(e, LyapunovInterval)))

    def _maybe_request_forecast(self, seg: Segment, s: ModalSample, angle: float) -> list[Event]:
        if seg.forecast_due is None or s.t < seg.forecast_due:
            return []
        seg.forecast_due = None
        z = np.concatenate([s.coordinates, s.rates, [angle]])
        return [self.forecasts.request(s.t, seg.rpm, self.model_json, z, s.contact.astype(np.int64),
                                       self.settings.forecast_analysis, self.settings.lyapunov_threshold)]
