"""The history an engineer reads: the replay's printed report."""
from __future__ import annotations

import math
import sys

from drillstring_sim.interface import diagnostic_text

from drillstring_analysis import live

from .result import ReplayResult
from .run import MODAL, TORSIONAL
from .stick_slip import SEVERITY, agreement_lines
from .whirl import agreement_lines as lateral_agreement_lines

LAMBDA_FMT = '+.4f'   # lambda [1/s] as printed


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
          f'lambda = {diagnostic_text(s["max_lyapunov"], LAMBDA_FMT)} 1/s over {s["intervals"]} intervals'
          + (f'; forecast {s["forecast_regime"]}' if s['forecast_regime'] else ''))
    if result.source != 'measured' and not result.messages.get(MODAL):
        p(f'no {MODAL} messages: nothing to analyse (topics: {", ".join(sorted(result.messages)) or "none"})')
    if result.measured:
        _print_measured(result, p)
    if result.measured_stick_slip:
        _print_torsional_agreement(result, p)
    if result.stick_slip:
        _print_stick_slip(result.stick_slip, p, every_s)
    elif result.messages.get(SEVERITY):
        p(f'the file has {SEVERITY} but no {TORSIONAL}: replay with --source measured --kind speed '
          'to reproduce it from a measured speed')
    if result.whirl and (result.whirl.updates or result.whirl.recorded):
        _print_lateral(result.whirl, p)


def _print_measured(result: ReplayResult, p) -> None:
    """Every measured verdict (with the model's regime under --source both), then per segment."""
    m = result.measured
    p(f'measured path: {m.messages} samples of {m.spec.topic} [{", ".join(m.spec.fields)}], window '
      f'{m.spec.window_s:g} s, a verdict every {m.spec.update_period_s:g} s')
    for e in result.measured_history():
        low, high = e['max_lyapunov_range']
        lam, k = diagnostic_text(e['max_lyapunov'], LAMBDA_FMT), diagnostic_text(e['zero_one_K'], '.2f')
        p(f't = {e["t"]:9.2f} s  measured: {e["verdict"]:<12}  lambda = {lam} 1/s '
          f'[{diagnostic_text(low, LAMBDA_FMT)}, {diagnostic_text(high, LAMBDA_FMT)}]  K = {k}'
          + (f'  model {e["model_regime"]}: {e["agreement"]}' if 'agreement' in e else ''))
    for a in result.agreement() if result.source == 'both' else []:
        p(f'segment {a["t_start"]:.2f}-{a["t_end"]:.2f} s at {a["rpm"]:.2f} rpm: model {a["model_regime"]}, '
          f'measured {a["measured_verdict"] or "none"} ({a["agreement"]}; {a["agree"]} agree, '
          f'{a["disagree"]} disagree, {a["unknown"]} unknown of {a["verdicts"]})')
    if m.messages and not m.verdicts:
        p(f'measured path: no verdict (needs {m.spec.min_window_s:g} s of signal; '
          f'had {m.core.span_s:.1f} s)')


def _print_torsional_agreement(result: ReplayResult, p) -> None:
    """--source both --kind speed: how often the model's and the measured stick-slip agree."""
    rows = result.torsional_agreement()
    counts = {k: sum(r['agreement'] == k for r in rows) for k in ('agree', 'disagree', 'unknown')}
    p(f'torsional agreement (model bit speed vs measured {result.measured_stick_slip.speed.field}, tolerance '
      f'{result.measured.spec.stick_slip_agreement_tol:g}): {counts["agree"]} agree, {counts["disagree"]} disagree, '
      f'{counts["unknown"]} unknown of {len(rows)} model updates')


def _print_stick_slip(path, p, every_s: float) -> None:
    """The severity every ``every_s`` and at each flag change, then the agreement with the file."""
    p(f'stick-slip path: {len(path.samples)} speed samples of {path.speed.field}, '
      f'{len(path.updates)} severities, {len(path.changes())} flag changes')
    last_printed = -math.inf
    for u in path.updates:
        if u.changed or u.t - last_printed >= every_s:
            period = 'n/a' if u.period_s is None else f'{u.period_s:.3g} s'
            p(f't = {u.t:9.2f} s  stick-slip severity {u.severity:.3f}  stick fraction {u.stick_fraction:.3f}  '
              f'period {period}  {u.regime}' + (f'  flag -> {str(u.flag).lower()}' if u.changed else ''))
            last_printed = u.t
    for line in agreement_lines(path.agreement()):
        p(line)


def _print_lateral(path, p) -> None:
    """Each change of the lateral word, then the agreement with the recorded /diagnostics."""
    p(f'lateral path: {len(path.updates)} whirl estimates (window {path.settings.window_s:g} s, '
      f'hold {path.settings.hold_s:g} s)')
    last = None
    for u in path.updates:
        if u.regime != last:
            frequency = 'n/a' if u.frequency_hz is None else f'{u.frequency_hz:+.3f} Hz'
            contact = 'n/a' if u.contact_fraction is None else f'{u.contact_fraction:.2f}'
            p(f't = {u.t:9.2f} s  lateral -> {u.regime}  (midspan {u.direction}, {frequency}; '
              f'lower stabilizer contact {contact})')
            last = u.regime
    for line in lateral_agreement_lines(path.agreement()):
        p(line)
