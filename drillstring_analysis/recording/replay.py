"""``replay``: a recorded run through the analysis node's own :class:`~.live.AnalysisCore`.

    replay runs/20261214T101500Z.mcap                      # flag / lambda / regime history
    replay FILE.mcap --json result.json --plot report.png --csv tables/
    replay FILE.mcap --from 120 --to 400 --settings settling_revolutions=100 lyapunov_threshold=0.02
    replay FILE.mcap --publish --rate 2                    # onto DDS, like ros2 bag play
    replay rig.mcap --source measured --topic /rig/accel --field linear_acceleration.x
    replay FILE.mcap --source both --settings window_s=60 update_period_s=10

The recorded ``/drillstring/model``, ``/drillstring/modal_state`` and
``/drillstring/lateral_state`` messages are fed, in file order and as fast as the CPU allows,
to the same class the analysis node runs (no DDS, no copy of its logic), with the forecast run
synchronously ("sync"), so the same samples give the live node's lambda and flag transitions.
Times are simulated seconds (header stamps).

``--source measured`` (the analysis node's ``source`` parameter) runs the measured-signal path
instead: the ``--field`` path(s) of every ``--topic`` message go to the node's own
:class:`~.data_chaos.measured.MeasuredChaosCore`, which gives a verdict every
``update_period_s`` of sample time over the last ``window_s`` (the node's defaults, or
``--settings``). No model or modal state is needed: a rig recording will do. ``--source both``
runs both paths and reports their agreement per segment. Files of a rosbag2 recorder are read as well as
our own; a truncated or damaged file is analysed as far as it can be read (see
:func:`drillstring_analysis.recording.mcap_io.read_messages`).

Exit status: 0 when messages were read (problems are reported), 1 when nothing could be read,
2 for bad arguments.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import yaml

from drillstring_sim import interface

from drillstring_analysis import live
from drillstring_analysis.chaos.regimes import agreement
from drillstring_analysis.live.measured import MeasuredChaosCore, MeasuredSettings
from drillstring_analysis.ros.analysis_parameters import (SOURCES, analysis_specs, measured_fields,
                                                          settings_from)

from .mcap_io import ReadReport, message_class, read_messages

MODEL, MODAL, LATERAL = interface.MODEL, interface.MODAL_STATE, interface.LATERAL_STATE
ANALYSED = (MODEL, MODAL, LATERAL)
#: Modal/lateral samples held while waiting for the first model message (the live node had it
#: latched before its first sample; a recorder may store it a moment after the first states).
MAX_PENDING = 100_000
EXIT_OK, EXIT_NOTHING_READ, EXIT_USAGE = 0, 1, 2
#: The analysis node's measured-path parameters that ``--settings`` takes as well.
MEASURED_SETTINGS = ('window_s', 'min_window_s', 'update_period_s')


# --- decoding ---------------------------------------------------------------------------------

class Decoder:
    """CDR bytes -> message objects with rclpy's (C) deserializer; undecodable ones counted."""

    def __init__(self):
        from rclpy.serialization import deserialize_message
        self._deserialize = deserialize_message
        self._classes: dict[str, object] = {}
        self.failures: Counter = Counter()

    def __call__(self, record):
        cls = self._classes.get(record.type)
        if cls is None:
            try:
                cls = self._classes[record.type] = message_class(record.type)
            except (ImportError, AttributeError, ValueError):
                self.failures[f'{record.topic}: type {record.type or "(no schema)"} not available'] += 1
                return None
        try:
            return self._deserialize(record.data, cls)
        except Exception:  # noqa: BLE001 - a malformed payload of any kind is counted and skipped
            self.failures[f'{record.topic}: malformed {record.type}'] += 1
            return None


def header_seconds(msg) -> float:
    return interface.stamp_seconds(msg.header.stamp.sec, msg.header.stamp.nanosec)


# --- the measured-signal path -----------------------------------------------------------------

def _node_default(name):
    return analysis_specs()[name].default


@dataclass(frozen=True)
class MeasuredInput:
    """``--source measured|both``: the recorded signal and the node's window/update settings."""

    topic: str = _node_default('measured_topic')
    fields: tuple = measured_fields(_node_default('measured_field'))
    window_s: float = _node_default('window_s')              # analysed span [s]
    min_window_s: float = _node_default('min_window_s')      # signal before the first verdict [s]
    update_period_s: float = _node_default('update_period_s')  # sample time between verdicts [s]

    def core(self) -> MeasuredChaosCore:
        return MeasuredChaosCore(MeasuredSettings(self.window_s, self.min_window_s, tuple(self.fields)))


class MeasuredPath:
    """The node's measured path over recorded time: every sample to :class:`MeasuredChaosCore`,
    and an update where the node's ``update_period_s`` timer fires (once per period of sample
    time, counted from the first sample; a gap in the recording gives one update, not many)."""

    def __init__(self, spec: MeasuredInput):
        self.spec, self.core = spec, spec.core()
        self.verdicts: list = []        # MeasuredVerdict
        self.messages = 0
        self.fields_seen: list[str] = []   # the first message's fields, for a --field error
        self._next_update = None

    def feed(self, msg, log_time_s: float, t_from: float, t_to: float) -> None:
        t = interface.message_seconds(msg, log_time_s)
        if not t_from <= t <= t_to:
            return
        self.messages += 1
        if self._next_update is None:
            self.fields_seen = list(getattr(msg, 'get_fields_and_field_types', dict)())
            self._next_update = t + self.spec.update_period_s
        elif t > self._next_update:     # the timer fired before this sample arrived
            self._update()
            periods = math.floor((t - self._next_update) / self.spec.update_period_s) + 1
            self._next_update += periods * self.spec.update_period_s
        self.core.feed_message(msg, log_time_s)

    def _update(self) -> None:
        verdict = self.core.update()
        if verdict is not None:
            self.verdicts.append(verdict)


def _finite(x):
    return x if x is not None and math.isfinite(x) else None


def measured_entry(v) -> dict:
    low, high = v.max_lyapunov_range
    return {'t': v.t, 'verdict': v.verdict, 'max_lyapunov': _finite(v.max_lyapunov),
            'max_lyapunov_range': [_finite(low), _finite(high)], 'zero_one_K': _finite(v.zero_one_K),
            'surrogate_rank': v.surrogate_rank, 'window_s': v.span_s, 'samples': v.samples}


# --- the replay -------------------------------------------------------------------------------

@dataclass
class ReplayResult:
    """Everything a replay produced; :meth:`summary` is the ``--json`` object."""

    history: list = field(default_factory=list)       # LyapunovInterval
    transitions: list = field(default_factory=list)   # FlagTransition
    restarts: list = field(default_factory=list)      # Restart
    forecasts: list = field(default_factory=list)     # ForecastResult / ForecastFailed
    poincare: list = field(default_factory=list)      # PoincarePoint
    lateral: list = field(default_factory=list)       # (t, midspan x [m], midspan y [m])
    messages: Counter = field(default_factory=Counter)
    dropped: Counter = field(default_factory=Counter)
    report: ReadReport = field(default_factory=ReadReport)
    problems: list = field(default_factory=list)
    settings: live.LiveSettings = field(default_factory=live.LiveSettings)
    wall_time_s: float = 0.0
    source: str = 'model'
    measured: MeasuredPath | None = None

    def model_regime_at(self, t: float) -> str:
        """The model path's regime at simulated time ``t`` (its latest interval in that segment)."""
        start = max((r.t for r in self.restarts if r.t <= t), default=None)
        last = None if start is None else next((h for h in reversed(self.history) if start <= h.t <= t), None)
        return last.regime if last else 'settling'

    def measured_history(self) -> list[dict]:
        if self.measured is None:
            return []
        out = [measured_entry(v) for v in self.measured.verdicts]
        if self.source == 'both':
            for entry in out:
                entry['model_regime'] = self.model_regime_at(entry['t'])
                entry['agreement'] = agreement(entry['model_regime'], entry['verdict'])
        return out

    def agreement(self) -> list[dict]:
        """``--source both``: per model segment, how the measured verdicts in it compare with the
        model regime at their time, and the segment's final verdicts side by side."""
        history = self.measured_history()
        out = []
        for seg, nxt in zip(self.segments(), self.segments()[1:] + [None]):
            t_next = nxt['t_start'] if nxt else math.inf
            inside = [e for e in history if seg['t_start'] <= e['t'] < t_next]
            counts = Counter(e['agreement'] for e in inside)
            final = inside[-1]['verdict'] if inside else None
            out.append({'t_start': seg['t_start'], 't_end': seg['t_end'], 'rpm': seg['rpm'],
                        'model_regime': seg['regime'], 'measured_verdict': final,
                        'agreement': agreement(seg['regime'], final), 'verdicts': len(inside),
                        **{k: counts.get(k, 0) for k in ('agree', 'disagree', 'unknown')}})
        return out

    def segments(self) -> list[dict]:
        """One entry per estimator run (constant rpm and model): its final regime and lambda."""
        out = []
        for i, r in enumerate(self.restarts):
            t_next = self.restarts[i + 1].t if i + 1 < len(self.restarts) else math.inf
            lams = [h for h in self.history if r.t <= h.t < t_next]
            fc = [f for f in self.forecasts if r.t <= f.t < t_next and isinstance(f, live.ForecastResult)]
            last = lams[-1] if lams else None
            out.append({'t_start': r.t, 't_end': last.t if last else r.t, 'rpm': r.rpm, 'reason': r.reason,
                        'settle_until': r.settle_until, 'intervals': len(lams),
                        'regime': last.regime if last else 'settling',
                        'max_lyapunov': last.max_lyapunov if last else None,
                        'chaotic': last.chaotic if last else None,
                        'converged': last.converged if last else False,
                        'forecast_regime': fc[-1].regime if fc else None,
                        'forecast_lyapunov': fc[-1].max_lyapunov if fc else None})
        return out

    def summary(self) -> dict:
        return {
            'history': [{'t': h.t, 'rpm': h.rpm, 'max_lyapunov': h.max_lyapunov, 'chaotic': h.chaotic,
                         'regime': h.regime} for h in self.history],
            'transitions': [{'t': e.t, 'chaotic': e.chaotic, 'max_lyapunov': e.max_lyapunov}
                            for e in self.transitions],
            'segments': self.segments(),
            'messages': dict(sorted(self.messages.items())),
            'forecasts': [live.event_dict(f) for f in self.forecasts],
            'dropped': dict(self.dropped),
            'file': {'complete': self.report.complete, 'skipped_chunks': self.report.skipped_chunks,
                     'problems': self.problems},
            'settings': asdict(self.settings),
            'source': self.source,
            **(self._measured_summary() if self.measured else {}),
        }

    def _measured_summary(self) -> dict:
        m = self.measured
        out = {'measured_history': self.measured_history(),
               'measured': {**asdict(m.spec), 'messages': m.messages, 'dropped': dict(m.core.dropped)}}
        if self.source == 'both':
            out['agreement'] = self.agreement()
        return out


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
    result.problems = list(result.report.problems) + [f'{n} x {what}' for what, n in decode.failures.items()]
    if pending:
        result.problems.append(f'no {MODEL} message: {len(pending)} samples could not be analysed')
    if result.measured:
        result.problems += _measured_problems(result.measured, result.messages)
    result.wall_time_s = time.perf_counter() - started
    return result


def _measured_problems(path: MeasuredPath, messages: Counter) -> list[str]:
    spec, dropped = path.spec, path.core.dropped
    if not messages.get(spec.topic):
        return [f'no messages on {spec.topic} (topics: {", ".join(sorted(messages)) or "none"}): '
                'nothing for the measured path; choose one with --topic']
    out = [f'measured: {n} x {why} on {spec.topic}' for why, n in sorted(dropped.items())]
    if path.messages and dropped.get('field not in message', 0) == path.messages:
        out.append(f'--field {",".join(spec.fields)}: not a numeric field of the {spec.topic} messages '
                   f'(fields: {", ".join(path.fields_seen)})')
    return out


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


# --- settings ---------------------------------------------------------------------------------

def parse_settings(items: list[str], base: live.LiveSettings = live.LiveSettings()) -> live.LiveSettings:
    """``--settings``: a JSON object (text or file) and/or ``name=value`` items (YAML values, as
    ``ros2 param set`` parses them). Raises ValueError naming the field. The measured path's
    names (:data:`MEASURED_SETTINGS`) are accepted and left to :func:`parse_measured`."""
    return settings_from(_checked(_setting_values(items), asdict(base)))


def parse_measured(items: list[str], topic: str | None = None, field_paths: str | None = None) -> MeasuredInput:
    """The measured path's input: ``--topic``, ``--field`` (comma list: one channel each) and the
    ``window_s``/``min_window_s``/``update_period_s`` of ``--settings``, else the node's defaults."""
    base = asdict(MeasuredInput())
    values = _checked(_setting_values(items), {k: base[k] for k in MEASURED_SETTINGS})
    spec = MeasuredInput(topic or base['topic'],
                         measured_fields(field_paths) if field_paths is not None else base['fields'], **values)
    if not spec.fields:
        raise ValueError('--field: give at least one field path (e.g. data, position[0], midspan_x)')
    spec.core()   # the node's own checks, e.g. min_window_s <= window_s
    return spec


def _setting_values(items: list[str]) -> dict:
    values: dict = {}
    for item in items:
        text = Path(item).read_text() if item.endswith('.json') and Path(item).is_file() else item
        if text.lstrip().startswith('{'):
            try:
                values.update(json.loads(text))
            except json.JSONDecodeError as err:
                raise ValueError(f'--settings: not a JSON object ({err})') from None
        elif '=' in text:
            name, _, value = text.partition('=')
            values[name.strip()] = yaml.safe_load(value)
        else:
            raise ValueError(f'--settings: expected name=value or a JSON object, got {item!r}')
    return values


def _checked(values: dict, base: dict) -> dict:
    """``base`` updated with the ``values`` of its names, each checked against the node's
    parameter spec (the other path's names are skipped; unknown names are refused)."""
    specs = analysis_specs()
    names = {f.name for f in fields(live.LiveSettings)} | set(MEASURED_SETTINGS)
    merged = dict(base)
    for name, value in values.items():
        if name not in names:
            raise ValueError(f'--settings: unknown setting {name!r} (known: {", ".join(sorted(names))})')
        if name not in merged:
            continue
        if isinstance(merged[name], float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        reason = specs[name].check(value)
        if reason:
            raise ValueError(f'--settings: {reason}')
        merged[name] = value
    return merged


# --- outputs ----------------------------------------------------------------------------------

def _fmt(x, spec='+.4f'):
    return 'n/a' if x is None else format(x, spec)


def print_report(result: ReplayResult, path, out=sys.stdout, every_s: float = 10.0) -> None:
    """The history an engineer reads: restarts, forecasts, flag transitions, lambda every ``every_s``."""
    p = lambda *a: print(*a, file=out)  # noqa: E731
    p(f'{path}: {sum(result.messages.values())} messages on {len(result.messages)} topics, '
      f'analysed in {result.wall_time_s:.2f} s'
      + ('' if result.report.complete else ' (file incomplete)'))
    for problem in result.problems:
        p(f'  warning: {problem}')
    events = sorted(result.restarts + result.transitions + result.forecasts, key=lambda e: e.t)
    last_printed = -math.inf
    history = iter(result.history)
    h = next(history, None)
    for e in events + [None]:
        t_stop = math.inf if e is None else e.t
        while h is not None and h.t <= t_stop:
            if h.t - last_printed >= every_s:
                p(f't = {h.t:9.2f} s  {h.rpm:6.2f} rpm  lambda = {h.max_lyapunov:+.4f} 1/s  '
                  f'{h.regime:<14} flag {"unknown" if h.chaotic is None else str(h.chaotic).lower()}')
                last_printed = h.t
            h = next(history, None)
        if isinstance(e, live.Restart):
            p(f't = {e.t:9.2f} s  {e.rpm:6.2f} rpm  restart ({e.reason}), settling until {e.settle_until:.1f} s')
        elif isinstance(e, live.FlagTransition):
            p(f't = {e.t:9.2f} s  {e.rpm:6.2f} rpm  live flag -> {"CHAOTIC" if e.chaotic else "not chaotic"} '
              f'(lambda = {e.max_lyapunov:+.4f} 1/s)')
        elif isinstance(e, live.ForecastResult):
            p(f't = {e.t:9.2f} s  {e.rpm:6.2f} rpm  forecast: {e.regime} (lambda = {e.max_lyapunov:+.4f} 1/s)')
        elif isinstance(e, live.ForecastFailed):
            p(f't = {e.t:9.2f} s  {e.rpm:6.2f} rpm  forecast failed: {e.reason}')
    for s in result.segments():
        p(f'segment {s["t_start"]:.2f}-{s["t_end"]:.2f} s at {s["rpm"]:.2f} rpm: {s["regime"]}, '
          f'lambda = {_fmt(s["max_lyapunov"])} 1/s over {s["intervals"]} intervals'
          + (f'; forecast {s["forecast_regime"]}' if s['forecast_regime'] else ''))
    if result.source != 'measured' and not result.messages.get(MODAL):
        p(f'no {MODAL} messages: nothing to analyse (topics: {", ".join(sorted(result.messages)) or "none"})')
    if result.measured:
        _print_measured(result, p)


def _print_measured(result: ReplayResult, p) -> None:
    """Every measured verdict (with the model's regime under --source both), then per segment."""
    m = result.measured
    p(f'measured path: {m.messages} samples of {m.spec.topic} [{", ".join(m.spec.fields)}], window '
      f'{m.spec.window_s:g} s, a verdict every {m.spec.update_period_s:g} s')
    for e in result.measured_history():
        low, high = e['max_lyapunov_range']
        p(f't = {e["t"]:9.2f} s  measured: {e["verdict"]:<12}  lambda = {_fmt(e["max_lyapunov"])} 1/s '
          f'[{_fmt(low)}, {_fmt(high)}]  K = {_fmt(e["zero_one_K"], ".2f")}'
          + (f'  model {e["model_regime"]}: {e["agreement"]}' if 'agreement' in e else ''))
    for a in result.agreement() if result.source == 'both' else []:
        p(f'segment {a["t_start"]:.2f}-{a["t_end"]:.2f} s at {a["rpm"]:.2f} rpm: model {a["model_regime"]}, '
          f'measured {a["measured_verdict"] or "none"} ({a["agreement"]}; {a["agree"]} agree, '
          f'{a["disagree"]} disagree, {a["unknown"]} unknown of {a["verdicts"]})')
    if m.messages and not m.verdicts:
        p(f'measured path: no verdict (needs {m.spec.min_window_s:g} s of signal; '
          f'had {m.core.span_s:.1f} s)')


def write_plot(result: ReplayResult, path) -> None:
    """λ vs simulated time with the flag and rpm, Poincaré map, spectrum, midspan orbit."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    from drillstring_analysis.chaos import spectrum
    fig, axes = plt.subplots(2, 2, figsize=(13, 9))
    ax = axes[0, 0]
    if result.history:
        t = np.array([h.t for h in result.history])
        for i, seg in enumerate(result.segments()):   # one line per estimator run
            h = [x for x in result.history if seg['t_start'] <= x.t <= seg['t_end']]
            ax.plot([x.t for x in h], [x.max_lyapunov for x in h], lw=1, color='C0',
                    label='λ_max (running estimate)' if i == 0 else None)
        chaotic = np.array([bool(h.chaotic) for h in result.history])
        ax.fill_between(t, 0, 1, where=chaotic, transform=ax.get_xaxis_transform(), color='C3', alpha=0.15,
                        label='chaotic flag set')
        for e in result.transitions:
            ax.axvline(e.t, color='C3' if e.chaotic else 'C2', ls='--', lw=0.8)
        ax.axhline(0, color='k', lw=0.5)
        lo, hi = np.percentile([h.max_lyapunov for h in result.history], [0.5, 97])  # clip the start transients
        ax.set_ylim(min(lo, 0) - 0.1 * (hi - lo + 0.1), max(hi, 0) + 0.3 * (hi - lo + 0.1))
        twin = ax.twinx()
        twin.set_ylim(0, 1.3 * max(r.rpm for r in result.restarts))
        steps = [(r.t, r.rpm) for r in result.restarts] + [(t[-1], result.history[-1].rpm)]
        twin.step([x for x, _ in steps], [y for _, y in steps], where='post', color='C1', lw=1)
        twin.set_ylabel('rotary speed [rpm]', color='C1')
        ax.legend(loc='lower left', fontsize=8)
    measured = [e for e in result.measured_history() if e['max_lyapunov'] is not None]
    if measured:   # the data path's lambda with its range, one point per verdict
        lam = np.array([e['max_lyapunov'] for e in measured])
        bounds = np.array([[lam[i] if b is None else b for b in e['max_lyapunov_range']]
                           for i, e in enumerate(measured)])
        spread = np.array([lam - bounds[:, 0], bounds[:, 1] - lam])
        ax.errorbar([e['t'] for e in measured], lam, yerr=np.maximum(spread, 0), fmt='s', ms=4, color='C4',
                    lw=0.8, label='λ_max from the measured signal')
        ax.legend(loc='lower left', fontsize=8)
    ax.set_xlabel('simulated time [s]')
    ax.set_ylabel('max. Lyapunov exponent [1/s]')
    ax.set_title('live estimate, flag and rpm' + (' (measured signal)' if result.source == 'measured' else ''))
    last_start = result.restarts[-1].settle_until if result.restarts else -math.inf
    ax = axes[0, 1]
    pts = [p for p in result.poincare if p.t >= last_start] or result.poincare
    if pts:
        ax.plot([p.x * 1e3 for p in pts], [p.vx * 1e3 for p in pts], '.', ms=2)
    ax.set_xlabel('midspan displacement x [mm]')
    ax.set_ylabel('midspan velocity dx/dt [mm/s]')
    ax.set_title(f'Poincaré map (last segment, {len(pts)} points)')
    lat = [s for s in result.lateral if s[0] >= last_start] or result.lateral
    ax = axes[1, 0]
    if len(lat) >= 64:
        data = np.array(lat)
        dt = float(np.median(np.diff(data[:, 0])))
        freqs, amp = spectrum.amplitude_spectrum(data[:, 1], 1.0 / dt)
        ax.semilogy(freqs[1:], np.maximum(amp[1:], 1e-12) * 1e3, lw=0.8)
    ax.set_xlabel('frequency [Hz]')
    ax.set_ylabel('amplitude of midspan x [mm]')
    ax.set_title('spectrum (last segment)')
    ax = axes[1, 1]
    if lat:
        orbit = np.array(lat[-4000:])
        ax.plot(orbit[:, 1] * 1e3, orbit[:, 2] * 1e3, lw=0.4)
        ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('midspan x [mm]')
    ax.set_ylabel('midspan y [mm]')
    ax.set_title('midspan orbit (last samples)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _flatten(msg, prefix='') -> dict:
    """A message as flat columns (nested fields joined with '.', sequences as JSON)."""
    row = {}
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        key = prefix + name
        if hasattr(value, 'get_fields_and_field_types'):
            row.update(_flatten(value, key + '.'))
        elif isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
            items = value.tolist() if hasattr(value, 'tolist') else list(value)
            row[key] = json.dumps([_flatten(v) if hasattr(v, 'get_fields_and_field_types') else v for v in items])
        else:
            row[key] = value.hex() if isinstance(value, bytes) else value
    return row


def _joint_state_row(msg) -> dict:
    row = {}
    for kind in ('position', 'velocity', 'effort'):
        for name, value in zip(msg.name, getattr(msg, kind)):
            row[f'{name}.{kind}'] = value
    return row


def write_csv(path, out_dir, t_from=-math.inf, t_to=math.inf) -> dict:
    """One table per topic (a row per message: t [s] from the header stamp when there is one,
    log_time_ns, then its fields; JointState as one column per joint and quantity)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    decode, rows = Decoder(), {}
    for record in read_messages(path):
        msg = decode(record)
        if msg is None:
            continue
        row = {'log_time_ns': record.log_time_ns}
        if hasattr(msg, 'header'):
            row['t'] = header_seconds(msg)
            if not t_from <= row['t'] <= t_to:
                continue
        row.update(_joint_state_row(msg) if record.type == 'sensor_msgs/msg/JointState' else _flatten(msg))
        rows.setdefault(record.topic, []).append(row)
    written = {}
    for topic, table in rows.items():
        columns = list(dict.fromkeys(k for r in table for k in r))
        target = out_dir / (topic.strip('/').replace('/', '__') + '.csv')
        with open(target, 'w', newline='') as f:
            writer = csv.DictWriter(f, columns)
            writer.writeheader()
            writer.writerows(table)
        written[topic] = target
    return written


def write_result_tables(result: ReplayResult, out_dir) -> None:
    """The replay's own history and transitions next to the recorded topics."""
    summary = result.summary()
    for name in ('history', 'transitions', 'segments', 'measured_history', 'agreement'):
        table = summary.get(name)
        if table:
            with open(Path(out_dir) / f'replay_{name}.csv', 'w', newline='') as f:
                writer = csv.DictWriter(f, list(table[0]))
                writer.writeheader()
                writer.writerows(table)


# --- command line -----------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='replay', description=__doc__.split('\n\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('file', help='MCAP file (ours or rosbag2-written)')
    parser.add_argument('--json', metavar='FILE', help="write history/transitions/segments/messages ('-': stdout)")
    parser.add_argument('--plot', metavar='PNG', help='write the report figure')
    parser.add_argument('--csv', metavar='DIR', help='write one table per topic (and the replay history)')
    parser.add_argument('--from', dest='t_from', type=float, default=-math.inf, metavar='S',
                        help='first simulated time analysed [s]')
    parser.add_argument('--to', dest='t_to', type=float, default=math.inf, metavar='S',
                        help='last simulated time analysed [s]')
    parser.add_argument('--settings', nargs='+', default=[], metavar='NAME=VALUE|JSON',
                        help='analysis settings (the analysis node parameter names), e.g. settling_revolutions=100 '
                             'or, for --source measured|both, window_s=60 min_window_s=30 update_period_s=5')
    parser.add_argument('--source', choices=SOURCES, default='model',
                        help="what the verdict comes from, as the analysis node's source parameter: the "
                             "model (default), a measured signal (--topic/--field), or both with their agreement")
    parser.add_argument('--topic', help=f'measured signal topic (default {MeasuredInput.topic})')
    parser.add_argument('--field', help='measured field path(s), comma separated: data, linear_acceleration.x, '
                                        f'position[0], a JointState name (default {",".join(MeasuredInput.fields)})')
    parser.add_argument('--no-forecast', action='store_true', help='skip the batch forecasts (about 2 s each)')
    parser.add_argument('--publish', action='store_true', help='publish the file onto DDS instead of analysing it')
    parser.add_argument('--rate', type=float, default=1.0, help='--publish speed factor (default 1.0)')
    parser.add_argument('--delay', type=float, default=1.0, metavar='S',
                        help='--publish: wait for subscribers before the first message [s] (default 1.0)')
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    path = Path(args.file)
    try:
        if not path.is_file():
            raise ValueError(f'{path}: no such file')
        if not args.rate > 0:
            raise ValueError(f'--rate: must be > 0, got {args.rate}')
        settings = parse_settings(args.settings)
        measured = parse_measured(args.settings, args.topic, args.field)
    except (ValueError, OSError) as err:
        print(f'error: {err}', file=sys.stderr)
        return EXIT_USAGE
    if args.publish:
        from drillstring_analysis.ros import player   # rclpy is loaded only to publish
        return EXIT_OK if player.publish(path, args.rate, args.t_from, args.t_to, args.delay) else EXIT_NOTHING_READ
    result = replay(path, settings, args.t_from, args.t_to, forecaster='none' if args.no_forecast else 'sync',
                    source=args.source, measured=measured)
    report_out = sys.stderr if args.json == '-' else sys.stdout
    print_report(result, path, out=report_out)
    if args.json:
        text = json.dumps(result.summary(), indent=1)
        if args.json == '-':
            print(text)
        else:
            Path(args.json).write_text(text)
    if args.plot:
        write_plot(result, args.plot)
    if args.csv:
        write_csv(path, args.csv, args.t_from, args.t_to)
        write_result_tables(result, args.csv)
    if not result.messages:
        print(f'error: nothing could be read from {path}', file=sys.stderr)
        return EXIT_NOTHING_READ
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
