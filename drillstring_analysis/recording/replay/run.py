"""A recorded run through the analysis node's own :class:`~drillstring_analysis.live.AnalysisCore`.

The recorded model, modal and lateral state messages are fed in file order and as fast as the
CPU allows, with the forecast run synchronously ("sync"), so the same samples give the live
node's lambda and flag transitions.  Times are simulated seconds (header stamps).
"""
from __future__ import annotations

import math
import time
from collections import Counter

from drillstring_sim import interface

from drillstring_analysis import live
from drillstring_analysis.live.stick_slip_monitor import MODEL_BIT_SPEED_FIELD
from drillstring_analysis.live.whirl_monitor import WhirlMonitorSettings
from drillstring_analysis.ros.analysis_parameters import SOURCES

from ..mcap import Decoder, read_messages
from .measured import MeasuredInput, MeasuredPath, measured_problems
from .result import ReplayResult
from .stick_slip import FLAG, SEVERITY, Recorded, StickSlipPath, stick_slip_problems
from .whirl import WhirlPath

MODEL, MODAL, LATERAL = interface.MODEL, interface.MODAL_STATE, interface.LATERAL_STATE
TORSIONAL, DIAGNOSTICS = interface.TORSIONAL_STATE, interface.DIAGNOSTICS
ANALYSED = (MODEL, MODAL, LATERAL)
#: Modal/lateral samples held while waiting for the first model message (the live node had it
#: latched before its first sample; a recorder may store it a moment after the first states).
MAX_PENDING = 100_000


def header_seconds(msg) -> float:
    return interface.stamp_seconds(msg.header.stamp.sec, msg.header.stamp.nanosec)


class _Collector:
    """Sorts the core's events into a :class:`ReplayResult`."""

    _KINDS = {live.LyapunovInterval: 'history', live.FlagTransition: 'transitions', live.Restart: 'restarts',
              live.ForecastResult: 'forecasts', live.ForecastFailed: 'forecasts', live.PoincarePoint: 'poincare'}

    def __init__(self, result: ReplayResult):
        self.result = result

    def __call__(self, events):
        for e in events:
            kind = self._KINDS.get(type(e))
            if kind:
                getattr(self.result, kind).append(e)


class _ModelPath:
    """The model path: model, modal and lateral messages to the node's AnalysisCore; states that
    come before the first model are held for it (up to :data:`MAX_PENDING`)."""

    def __init__(self, result: ReplayResult, forecaster: str, t_from: float, t_to: float):
        self.result, self.t_from, self.t_to = result, t_from, t_to
        self.core = live.AnalysisCore(result.settings, forecaster=forecaster)
        self.collect = _Collector(result)
        self.pending: list = []

    def feed(self, topic: str, msg) -> None:
        if topic == MODEL:
            self.collect(self.core.set_model(msg.data))
            for item in self.pending:
                self.collect(self._sample(*item))
            self.pending.clear()
        elif self.core.model is None and len(self.pending) < MAX_PENDING:
            self.pending.append((topic, msg))
        else:
            self.collect(self._sample(topic, msg))

    def _sample(self, topic: str, msg) -> list:
        t = header_seconds(msg)
        if not self.t_from <= t <= self.t_to:
            return []
        if topic == MODAL:
            return self.core.feed_modal_state(t, msg.name, msg.position, msg.velocity)
        x_name, y_name = interface.LATERAL_NAMES[:2]      # the midspan
        if len(msg.position) >= 2 and x_name in msg.name and y_name in msg.name:
            self.result.lateral.append((t, msg.position[msg.name.index(x_name)],
                                        msg.position[msg.name.index(y_name)]))
        return self.core.feed_lateral_state(t, msg.name, msg.position, msg.velocity, msg.effort)

    def problems(self) -> list[str]:
        return [f'no {MODEL} message: {len(self.pending)} samples could not be analysed'] if self.pending else []


def _speed_source(source: str, measured: MeasuredInput) -> tuple[str | None, str | None]:
    """(topic, field) of the speed whose severity and flag the node published: the model's bit
    speed (source model or both, as the node), else a measured speed (--kind speed)."""
    if source != 'measured':
        return TORSIONAL, MODEL_BIT_SPEED_FIELD
    return (measured.topic, measured.fields[0]) if measured.kind == 'speed' else (None, None)


def replay(path, settings: live.LiveSettings = live.LiveSettings(), t_from: float = -math.inf,
           t_to: float = math.inf, forecaster: str = 'sync', source: str = 'model',
           measured: MeasuredInput = MeasuredInput(), whirl: WhirlMonitorSettings = WhirlMonitorSettings()
           ) -> ReplayResult:
    """Run :class:`AnalysisCore` (``source`` model or both) and/or the measured path (measured
    or both) over the file's samples with time in [t_from, t_to]; the node's stick-slip
    monitor over the speed it published the severity of (:func:`_speed_source`: for the
    model's, only when the file has a torsional state -- a lateral-only model has none); and,
    with the model, its whirl monitor (``whirl``: the node's ``whirl_*`` parameters) over the
    lateral states, with the lateral words of the recorded /diagnostics."""
    if source not in SOURCES:
        raise ValueError(f'--source: one of {", ".join(SOURCES)}, got {source!r}')
    started = time.perf_counter()
    result = ReplayResult(settings=settings, source=source,
                          measured=MeasuredPath(measured) if source != 'model' else None)
    speed_topic, speed_field = _speed_source(source, measured)
    if speed_topic is not None and source == 'measured':
        result.stick_slip = StickSlipPath(speed_field)    # reported even when the topic is missing
    if source == 'both' and measured.kind == 'speed':
        result.measured_stick_slip = StickSlipPath(measured.fields[0])
    model, decode = _ModelPath(result, forecaster, t_from, t_to), Decoder()
    analysed = ANALYSED if source != 'measured' else ()
    whole = t_from == -math.inf and t_to == math.inf
    result.whirl = WhirlPath(whirl, whole_file=whole) if source != 'measured' else None
    wanted = set(analysed) | {SEVERITY, FLAG, speed_topic} | ({measured.topic} if result.measured else set()) \
        | ({DIAGNOSTICS} if result.whirl else set())
    recorded = Recorded()
    try:
        for record in read_messages(path, result.report):
            result.messages[record.topic] += 1
            msg = decode(record) if record.topic in wanted else None
            if msg is None:
                continue
            log_s = record.log_time_ns * 1e-9
            if result.measured and record.topic == measured.topic:
                result.measured.feed(msg, log_s, t_from, t_to)
                if result.measured_stick_slip:
                    result.measured_stick_slip.feed(msg, log_s, t_from, t_to)
            if record.topic == speed_topic:
                result.stick_slip = result.stick_slip or StickSlipPath(speed_field)
                speed_update = result.stick_slip.feed(msg, log_s, t_from, t_to)
                if result.whirl:
                    result.whirl.follow_torsion(speed_update)
            elif record.topic in (SEVERITY, FLAG):
                recorded.feed(record.topic, msg, log_s)
            elif record.topic == DIAGNOSTICS and result.whirl:
                result.whirl.feed_diagnostics(msg, log_s)
            if record.topic in analysed:
                model.feed(record.topic, msg)
            if record.topic == LATERAL and result.whirl:
                t = header_seconds(msg)
                if t_from <= t <= t_to:
                    result.whirl.feed_state(t, msg, model.core.flag.value)
        model.collect(model.core.poll())
    finally:
        model.core.close()
    if result.stick_slip:
        result.stick_slip.recorded = recorded
    result.dropped = Counter(model.core.dropped)
    result.problems = list(result.report.problems) + decode.problems() + model.problems()
    if result.measured:
        result.problems += measured_problems(result.measured, result.messages)
    if result.stick_slip:
        result.problems += stick_slip_problems(result.stick_slip)
    result.wall_time_s = time.perf_counter() - started
    return result
