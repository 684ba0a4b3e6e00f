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
from drillstring_analysis.ros.analysis_parameters import SOURCES

from ..mcap import Decoder, read_messages
from .measured import MeasuredInput, MeasuredPath, measured_problems
from .result import ReplayResult

MODEL, MODAL, LATERAL = interface.MODEL, interface.MODAL_STATE, interface.LATERAL_STATE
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


def replay(path, settings: live.LiveSettings = live.LiveSettings(), t_from: float = -math.inf,
           t_to: float = math.inf, forecaster: str = 'sync', source: str = 'model',
           measured: MeasuredInput = MeasuredInput()) -> ReplayResult:
    """Run :class:`AnalysisCore` (``source`` model or both) and/or the measured path (measured
    or both) over the file's samples with time in [t_from, t_to]."""
    if source not in SOURCES:
        raise ValueError(f'--source: one of {", ".join(SOURCES)}, got {source!r}')
    started = time.perf_counter()
    result = ReplayResult(settings=settings, source=source,
                          measured=MeasuredPath(measured) if source != 'model' else None)
    collect, decode = _Collector(result), Decoder()
    core = live.AnalysisCore(settings, forecaster=forecaster)
    analysed = ANALYSED if source != 'measured' else ()
    pending: list = []
    try:
        for record in read_messages(path, result.report):
            result.messages[record.topic] += 1
            if result.measured and record.topic == measured.topic:
                msg = decode(record)
                if msg is not None:
                    result.measured.feed(msg, record.log_time_ns * 1e-9, t_from, t_to)
            if record.topic not in analysed:
                continue
            msg = decode(record)
            if msg is None:
                continue
            if record.topic == MODEL:
                collect(core.set_model(msg.data))
                for item in pending:
                    collect(_feed(core, result, *item))
                pending.clear()
            elif core.model is None and len(pending) < MAX_PENDING:
                pending.append((record.topic, msg, t_from, t_to))
            else:
                collect(_feed(core, result, record.topic, msg, t_from, t_to))
        collect(core.poll())
    finally:
        core.close()
    result.dropped = Counter(core.dropped)
    result.problems = list(result.report.problems) + decode.problems()
    if pending:
        result.problems.append(f'no {MODEL} message: {len(pending)} samples could not be analysed')
    if result.measured:
        result.problems += measured_problems(result.measured, result.messages)
    result.wall_time_s = time.perf_counter() - started
    return result


def _feed(core, result, topic, msg, t_from, t_to):
    t = header_seconds(msg)
    if not t_from <= t <= t_to:
        return []
    if topic == MODAL:
        return core.feed_modal_state(t, msg.name, msg.position, msg.velocity)
    x_name, y_name = interface.LATERAL_NAMES[:2]      # the midspan
    if len(msg.position) >= 2 and x_name in msg.name and y_name in msg.name:
        result.lateral.append((t, msg.position[msg.name.index(x_name)], msg.position[msg.name.index(y_name)]))
    return core.feed_lateral_state(t, msg.name, msg.position, msg.velocity, msg.effort)
