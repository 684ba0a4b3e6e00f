"""What a replay produced, and its ``--json`` summary: history, transitions, segments, agreement."""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, dataclass, field

from drillstring_analysis import live
from drillstring_analysis.chaos.regimes import agreement
from drillstring_analysis.live.stick_slip_monitor import agreement_word

from ..mcap import ReadReport
from .measured import MeasuredPath, measured_entry
from .stick_slip import StickSlipPath
from .whirl import WhirlPath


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
    stick_slip: StickSlipPath | None = None     # the model's bit speed, or a measured one (--kind speed)
    measured_stick_slip: StickSlipPath | None = None   # --source both --kind speed: the measured speed
    whirl: WhirlPath | None = None              # the whirl monitor over the lateral states (model, both)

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
            **(self._stick_slip_summary() if self.stick_slip else {}),
            **({'lateral_history': [u.entry() for u in self.whirl.updates],
                'lateral_agreement': self.whirl.agreement()} if self.whirl else {}),
        }

    def _measured_summary(self) -> dict:
        m = self.measured
        out = {'measured_history': self.measured_history(),
               'measured': {**asdict(m.spec), 'messages': m.messages, 'dropped': dict(m.core.dropped)}}
        if self.source == 'both':
            out['agreement'] = self.agreement()
        return out

    def _stick_slip_summary(self) -> dict:
        out = {'stick_slip_history': [u.entry() for u in self.stick_slip.updates],
               'stick_slip_agreement': self.stick_slip.agreement()}
        if self.measured_stick_slip:
            out['measured_stick_slip_history'] = [u.entry() for u in self.measured_stick_slip.updates]
            out['torsional_agreement'] = self.torsional_agreement()
        return out

    def torsional_agreement(self) -> list[dict]:
        """``--source both --kind speed``: at each model update, the node's torsional_agreement
        against the measured speed's latest update at or before it (live/stick_slip_monitor)."""
        if not (self.stick_slip and self.measured_stick_slip):
            return []
        tol, measured, out, j = self.measured.spec.stick_slip_agreement_tol, self.measured_stick_slip.updates, [], -1
        for u in self.stick_slip.updates:
            while j + 1 < len(measured) and measured[j + 1].t <= u.t:
                j += 1
            m = measured[j] if j >= 0 else None
            out.append({'t': u.t, 'severity': u.severity, 'measured_severity': m.severity if m else None,
                        'agreement': agreement_word(u.flag, u.severity, m.flag if m else None,
                                                    m.severity if m else None, tol)})
        return out
