"""Keeping pace under load, without DDS: :class:`LoadShedder` and :class:`StallWatchdog`.

The node asks :class:`LoadShedder` what to do with each stream message (analyse it, shed the
backlog, thin the lateral stream) and :class:`StallWatchdog` whether the analysis stands still;
the node only takes the waiting messages and re-creates subscriptions.  May import: the wire
contract (``drillstring_sim.interface``) and the event types of ``.events``; no rclpy (plain
numbers in, plain answers out).
"""
from __future__ import annotations

from dataclasses import dataclass

from drillstring_sim.interface import DiagnosticLevel

from .events import Event, SampleDropped


@dataclass(frozen=True)
class Stall:
    """No sample analysed for ``idle_s`` [s wall] while the simulated clock advanced ``advanced_s`` [s]."""

    idle_s: float
    advanced_s: float

    def text(self) -> str:
        return (f"no samples analysed for {self.idle_s:.1f} s while the simulator advanced "
                f"{self.advanced_s:.1f} s")


@dataclass(frozen=True)
class WatchReport:
    """What :meth:`StallWatchdog.watch` saw: ``stall`` now, the stall that ``ended`` with this
    look, whether one ``began``, whether to ``recover`` now, the ``recoveries`` so far."""

    stall: Stall | None
    ended: Stall | None
    began: bool
    recover: bool
    recoveries: int

    def status(self, level: int, message: str, values: dict) -> tuple[int, str, dict]:
        """The /diagnostics status with the watchdog's verdict: ERROR with the reason during a stall."""
        values = dict(values, stalled=self.stall is not None, stall_recoveries=self.recoveries)
        if self.stall is None:
            return level, message, values
        return DiagnosticLevel.ERROR, f"{self.stall.text()}; {message}", values


class StallWatchdog:
    """Whether the analysis stands still while the simulation goes on: :meth:`check` with the
    analysed time and the clock [s simulated] and a wall time [s] gives a :class:`Stall` once
    ``timeout_s`` of wall time passed without a newly analysed sample while the clock advanced
    (a paused or stopped simulator is no stall). :meth:`recovery_due` says when to try to
    recover: at the stall, then every ``timeout_s`` while it lasts."""

    def __init__(self, timeout_s: float):
        self.timeout_s = float(timeout_s)
        self.recoveries = 0
        self._analysed: float | None = None
        self._since: float | None = None        # s wall, when the analysed time last moved
        self._clock_then: float | None = None   # s simulated, the clock at that moment
        self._recovered_at: float | None = None
        self._stall: Stall | None = None        # the stall of the last watch()

    def check(self, analysed_t: float | None, clock_t: float | None, now: float) -> Stall | None:
        if self._since is None or analysed_t != self._analysed:
            self._analysed, self._since, self._clock_then, self._recovered_at = analysed_t, now, clock_t, None
            return None
        if self._clock_then is None:
            self._clock_then = clock_t
        idle = now - self._since
        advanced = 0.0 if clock_t is None or self._clock_then is None else clock_t - self._clock_then
        return Stall(idle, advanced) if idle >= self.timeout_s and advanced > 0.0 else None

    def watch(self, analysed_t: float | None, clock_t: float | None, now: float) -> WatchReport:
        """One look of the watchdog: the stall (if any), whether it just began or ended, and
        whether to try a recovery now."""
        stall = self.check(analysed_t, clock_t, now)
        previous, self._stall = self._stall, stall
        recover = stall is not None and self.recovery_due(now)
        return WatchReport(stall, previous if stall is None else None, stall is not None and previous is None,
                           recover, self.recoveries)

    def recovery_due(self, now: float) -> bool:
        """True (and counted) when a recovery should be tried now; call it only during a stall."""
        if self._recovered_at is not None and now - self._recovered_at < self.timeout_s:
            return False
        self._recovered_at, self.recoveries = now, self.recoveries + 1
        return True



class LoadShedder:
    """When the node sheds samples to keep pace with the simulator (README, "Under load").

    ``clock_t`` [s simulated] is the newest /clock; the analysed time is the core's.  Beyond
    ``max_backlog_s`` of lag, or after a loss (the reader's history overflowed), every waiting
    modal and lateral state but the newest modal one is shed (:meth:`shed_backlog`; the
    estimate restarts there, reason overload).  Beyond ``max_lag_s + max_backlog_s / 2`` the
    lateral stream alone is thinned first (:meth:`thin_lateral`): the section's samples go
    before the estimate's.  Every shed message is counted by the core as ``*.overload``."""

    def __init__(self, core, max_lag_s: float, max_backlog_s: float):
        self.core = core
        self.max_lag_s, self.max_backlog_s = float(max_lag_s), float(max_backlog_s)
        self.clock_t: float | None = None
        self._catch_up = False      # a loss was seen: jump to the newest sample

    def _clock_minus_analysed_s(self) -> float | None:
        analysed = self.core.analysed_time
        return None if self.clock_t is None or analysed is None else self.clock_t - analysed

    def behind_s(self) -> float:
        """How far the analysed samples are behind /clock [s simulated] (0 before both are known)."""
        behind = self._clock_minus_analysed_s()
        return 0.0 if behind is None else behind

    def lag_s(self) -> float | None:
        """The lag for /diagnostics [s] (>= 0), or None before both times are known."""
        behind = self._clock_minus_analysed_s()
        return None if behind is None else max(0.0, behind)

    def backlog_due(self) -> bool:
        """Whether the modal backlog is to be shed before this modal state is analysed."""
        return self._catch_up or self.behind_s() > self.max_backlog_s

    def shed_backlog(self, modal_waiting: int, lateral_waiting: int) -> list[Event]:
        """The waiting messages were taken: count them (nothing waiting: nothing shed)."""
        detail = f"{self.behind_s():.1f} s behind the simulation: skipped to the newest sample"
        self._catch_up = False
        return self.core.shed("modal_state", modal_waiting, detail) + \
            self.core.shed("lateral_state", lateral_waiting, detail)

    def thinning_due(self) -> bool:
        """Whether this lateral state and those waiting are to be shed."""
        return self.behind_s() > self.max_lag_s + 0.5 * self.max_backlog_s

    def thin_lateral(self, count: int) -> list[Event]:
        return self.core.shed("lateral_state", count, f"{self.behind_s():.1f} s behind the simulation: "
                              "the Poincare section's samples are shed first")

    def note(self, events: list[Event]) -> None:
        """A modal state lost on the way means the reader fell behind: catch up at the next one."""
        self._catch_up = self._catch_up or any(isinstance(e, SampleDropped) and e.source == "modal_state"
                                               and e.reason == "lost" for e in events)
