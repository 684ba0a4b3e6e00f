"""The node's stick-slip monitor over recorded time, and its agreement with the severity and flag
the node published into the same file.

The speed the node put on the stick-slip topics goes to the analysis node's own
:class:`~drillstring_analysis.live.stick_slip_monitor.SpeedStickSlip`: with source model or both,
the ``bit`` velocity of every ``/drillstring/torsional_state``; with ``--source measured --kind
speed``, the first ``--field`` of every ``--topic`` message (``measured_kind:=speed``).  Each
gets the time the node gives it: the header stamp, or for a message without one the log time
(the recorder's receive time, which differs from the node's by the transport delay, so an
unstamped speed replays close to, not exactly, what the node published).

Agreement (the prefix rule of the lambda comparison, ``test/test_replay.py``): the node's
update instants are counted from the first sample *it* received; a replay reproduces its
severities value for value when the recording holds that sample (the recorder subscribed
before the speed began).  The recorded ``/drillstring/stick_slip_severity`` values carry no
sample time, so they are aligned with the replayed ones at the replayed update where the first
recorded value occurs (the recorder may have subscribed to the severity after the node
published some) and compared from there, one to one, exactly (a Float64 carries the double).  A
recorded ``/drillstring/stick_slip`` is placed at the update whose severity the node published
just before it (it publishes the severity, then the changed flag, in the same callback), which
gives the sample time of each recorded flag change.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from drillstring_sim import interface

from drillstring_analysis.chaos.values import finite_or_none
from drillstring_analysis.live.measured import field_value
from drillstring_analysis.live.stick_slip_monitor import SpeedStickSlip

SEVERITY, FLAG = interface.STICK_SLIP_SEVERITY, interface.STICK_SLIP
#: Replayed updates tried as the start of the recorded severities (a steady rotation repeats a value).
MAX_ALIGNMENTS = 50
#: Relative difference under which two severities are the same update's when aligning (the values
#: are compared exactly after that; this only keeps a last-bit difference from losing the alignment).
ALIGN_RTOL = 1e-12


@dataclass(frozen=True)
class SpeedUpdate:
    """One published update of the node: a ready estimate and the flag after it."""

    t: float                    # sample time of the estimate [s]
    severity: float
    stick_fraction: float
    period_s: float | None
    cycles: int
    mean_speed: float
    flag: bool | None
    changed: bool
    regime: str

    def entry(self) -> dict:
        return {'t': self.t, 'severity': self.severity, 'stick_fraction': self.stick_fraction,
                'period_s': finite_or_none(self.period_s), 'cycles': self.cycles, 'mean_speed': self.mean_speed,
                'flag': self.flag, 'changed': self.changed, 'torsional_regime': self.regime}


@dataclass
class Recorded:
    """What the node published into the file: (log time [s], value) per message, in file order."""

    severities: list = field(default_factory=list)
    flags: list = field(default_factory=list)

    def feed(self, topic: str, msg, log_time_s: float) -> None:
        (self.severities if topic == SEVERITY else self.flags).append((log_time_s, msg.data))


class StickSlipPath:
    """The node's ``measured_kind:=speed`` path over recorded time: every sample to
    :class:`SpeedStickSlip`; what it would have published is kept as :class:`SpeedUpdate`."""

    def __init__(self, speed_field: str):
        self.speed = SpeedStickSlip(speed_field)
        self.samples: list = []         # (t [s], speed) of every message with the field, for --csv/--plot
        self.updates: list = []         # SpeedUpdate
        self.recorded = Recorded()

    def feed(self, msg, log_time_s: float, t_from: float, t_to: float):
        """One speed message; returns the monitor's update (None: none due, or outside the span)."""
        t = interface.message_seconds(msg, log_time_s)
        if not t_from <= t <= t_to:
            return None
        update = self.speed.feed_message(msg, log_time_s)
        try:
            self.samples.append((t, field_value(msg, self.speed.field)))
        except (KeyError, ValueError, IndexError, TypeError):
            pass                        # counted by the monitor
        if update is not None and update.estimate.ready:
            e = update.estimate
            self.updates.append(SpeedUpdate(e.t, e.severity, e.stick_fraction, e.period_s, e.cycles, e.mean_speed,
                                            update.flag, update.changed, self.speed.regime()))
        return update

    def changes(self) -> list:
        return [u for u in self.updates if u.changed]

    def agreement(self) -> dict:
        """The replayed severities and flag changes against the recorded ones (module docstring)."""
        replayed = [u.severity for u in self.updates]
        recorded = [v for _, v in self.recorded.severities]
        start = _alignment(replayed, recorded)
        pairs = list(zip(replayed[start:], recorded)) if start is not None else []
        diffs = [abs(a - b) for a, b in pairs]
        return {'recorded_severities': len(recorded), 'replayed_severities': len(replayed),
                'aligned_at': start, 'compared': len(pairs), 'equal': sum(d == 0.0 for d in diffs),
                'max_difference': max(diffs) if diffs else None,
                'recorded_changes': self._recorded_changes(start),
                'replayed_changes': [{'t': u.t, 'flag': u.flag} for u in self.changes()]}

    def _recorded_changes(self, start: int | None) -> list[dict]:
        """Each recorded flag message at the sample time of the update it followed (None when
        it came before any recorded severity or the severities could not be aligned)."""
        times = [t for t, _ in self.recorded.severities]
        out = []
        for log_t, flag in self.recorded.flags:
            before = sum(1 for t in times if t <= log_t)
            index = None if start is None or before == 0 else start + before - 1
            t = self.updates[index].t if index is not None and index < len(self.updates) else None
            out.append({'t': t, 'flag': flag})
        return out


def _alignment(replayed: list, recorded: list) -> int | None:
    """The replayed index where the recorded severities begin: of the updates equal to the first
    recorded value, the one followed by the most equal values (None: no such update)."""
    if not recorded:
        return None
    starts = [i for i, v in enumerate(replayed) if _same(v, recorded[0])][:MAX_ALIGNMENTS]
    if not starts:
        return None
    return max(starts, key=lambda i: (sum(_same(a, b) for a, b in zip(replayed[i:], recorded)), -i))


def _same(a: float, b: float) -> bool:
    return abs(a - b) <= ALIGN_RTOL * max(1.0, abs(b))


def stick_slip_problems(path: StickSlipPath) -> list[str]:
    """Why the speed path published nothing (the measured path reports a missing topic or field)."""
    if path.samples and not path.updates:
        span = path.samples[-1][0] - path.samples[0][0]
        return [f'stick-slip: no estimate ({span:.1f} s of speed; needs '
                f'{path.speed.monitor.settings.min_span_s:g} s)']
    return []


def agreement_lines(agreement: dict) -> list[str]:
    """The agreement as report lines."""
    a = agreement
    if not a['recorded_severities']:
        return [f'stick-slip: no {SEVERITY} in the file: nothing to compare '
                f'({a["replayed_severities"]} severities replayed)']
    if a['aligned_at'] is None:
        return [f'stick-slip: the {a["recorded_severities"]} recorded severities do not match the replayed ones '
                f'(the recording may lack the node\'s first speed samples, or the speed has no header stamp)']
    rec = [(c['t'], c['flag']) for c in a['recorded_changes']]
    rep = [(c['t'], c['flag']) for c in a['replayed_changes']]
    flags = ('no flag recorded' if not rec else
             'flag changes at the same sample times' if rec == rep[len(rep) - len(rec):] else
             f'flag changes differ: recorded {_changes_text(rec)}, replayed {_changes_text(rep)}')
    return [f'stick-slip: replayed severity equals the recorded one in {a["equal"]} of {a["compared"]} updates '
            f'(max difference {a["max_difference"]:.3g}; {a["recorded_severities"]} recorded from replayed update '
            f'{a["aligned_at"]} of {a["replayed_severities"]}); {flags}']


def _changes_text(changes: list) -> str:
    return ', '.join(f'{"on" if f else "off"} at ' + ('?' if t is None else f'{t:.2f} s') for t, f in changes) or 'none'
