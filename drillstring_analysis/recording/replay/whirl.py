"""The node's whirl monitor over recorded time, and the lateral words it put on ``/diagnostics``.

With source model or both the analysis node feeds every ``/drillstring/lateral_state`` it reads
to its :class:`~drillstring_analysis.live.whirl_monitor.LateralWhirl` (after the chaos core, in
the same callback), lets the window follow the model's torsional verdict
(:meth:`~drillstring_analysis.live.dysfunctions.Dysfunctions.feed_model_speed`), and reports the
lateral regime word -- ``chaotic lateral`` while the chaos flag is set, else the held whirl word
-- on ``/diagnostics`` (key ``lateral_regime``).  :class:`WhirlPath` does the same in file order:
each whirl estimate becomes a :class:`LateralUpdate` with the word the node held at that sample
time.

Agreement with the file: the recorded words carry no sample time (a status is published on the
node's wall-clock timer), so they are compared as a sequence of changes.  The words the node
reported, runs collapsed and ``waiting`` left out, must appear in the replayed sequence in the
same order (a recorder that subscribed late misses the first ones; a status period longer than
a word lasted misses that word, which the replay still shows).  A replay limited by ``--from`` /
``--to`` is not compared: which statuses fall in the span is not known.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from drillstring_analysis.chaos import regimes
from drillstring_analysis.chaos.values import finite_or_none
from drillstring_analysis.live.whirl_monitor import LATERAL_REGIME_KEY, LateralWhirl, WhirlMonitorSettings


@dataclass(frozen=True)
class LateralUpdate:
    """One whirl estimate and the lateral word the node reported after it."""

    t: float                        # newest sample of the window [s]
    regime: str                     # the lateral word
    direction: str                  # of the midspan orbit
    frequency_hz: float | None      # signed: > 0 forward
    contact_fraction: float | None  # of the lower stabilizer over the window

    def entry(self) -> dict:
        return {'t': self.t, LATERAL_REGIME_KEY: self.regime, 'whirl_direction': self.direction,
                'whirl_frequency_hz': finite_or_none(self.frequency_hz),
                'stabilizer_contact_fraction': finite_or_none(self.contact_fraction)}


@dataclass
class WhirlPath:
    """The node's whirl monitor fed the recorded lateral states (module docstring)."""

    settings: WhirlMonitorSettings = field(default_factory=WhirlMonitorSettings)
    whole_file: bool = True                          # False: --from/--to, the statuses are not compared
    updates: list = field(default_factory=list)      # LateralUpdate
    recorded: list = field(default_factory=list)     # (log time [s], word) of every recorded status

    def __post_init__(self) -> None:
        self.monitor = LateralWhirl(self.settings)

    def feed_state(self, t: float, msg, chaotic: bool | None) -> None:
        """A lateral_state message at sample time ``t`` [s]; ``chaotic``: the chaos flag then."""
        update = self.monitor.feed_state(t, msg.name, msg.position, msg.velocity, msg.effort)
        if update is not None:
            mid = update.midspan
            self.updates.append(LateralUpdate(update.t, self.monitor.regime(chaotic), mid.direction,
                                              mid.frequency_hz if mid.ready else None,
                                              update.stabilizer.contact_fraction))

    def follow_torsion(self, speed_update) -> None:
        """A stick-slip update of the model's bit speed (None: no update): as the node does."""
        if speed_update is not None:
            self.monitor.follow_torsion(speed_update.flag, speed_update.estimate.period_s)

    def feed_diagnostics(self, msg, log_time_s: float) -> None:
        """A recorded /diagnostics array: the lateral word of any status that has one."""
        for status in msg.status:
            for kv in status.values:
                if kv.key == LATERAL_REGIME_KEY:
                    self.recorded.append((log_time_s, kv.value))

    def agreement(self) -> dict:
        """The recorded words against the replayed ones (module docstring)."""
        replayed = _changes([u.regime for u in self.updates])
        recorded = _changes([w for _, w in self.recorded])
        return {'recorded_statuses': len(self.recorded), 'replayed_updates': len(self.updates),
                'recorded_words': recorded, 'replayed_words': replayed, 'compared': self.whole_file,
                'same_order': self.whole_file and bool(recorded) and _in_order(recorded, replayed)}


def _changes(words: list[str]) -> list[str]:
    """The words with runs collapsed, ``waiting`` left out."""
    out: list[str] = []
    for w in words:
        if w != regimes.WAITING and (not out or out[-1] != w):
            out.append(w)
    return out


def _in_order(part: list[str], whole: list[str]) -> bool:
    """Whether ``part`` is a subsequence of ``whole``."""
    rest = iter(whole)
    return all(any(w == v for v in rest) for w in part)


def agreement_lines(agreement: dict) -> list[str]:
    """The agreement as report lines."""
    a = agreement
    replayed = ' -> '.join(a['replayed_words']) or 'none'
    if not a['recorded_statuses']:
        return [f'lateral: no {LATERAL_REGIME_KEY} on /diagnostics in the file: nothing to compare (replayed: {replayed})']
    if not a['compared']:
        return [f'lateral: replayed {replayed}; not compared with the {a["recorded_statuses"]} recorded statuses '
                f'(--from/--to limit the samples, and a status carries no sample time)']
    verdict = 'the same words in the same order' if a['same_order'] else 'the words differ'
    return [f'lateral: recorded {" -> ".join(a["recorded_words"]) or "none"} ({a["recorded_statuses"]} statuses), '
            f'replayed {replayed}: {verdict}']
