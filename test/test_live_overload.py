"""Load shedding in the live analysis (issue 17): samples missing from a stream or shed by the
node restart the estimate (reason ``overload``) without mixing samples across the gap, and are
counted; the stall watchdog's rule. AnalysisCore alone, no DDS."""
from __future__ import annotations

import numpy as np
import pytest

from drillstring_sim import interface
from drillstring_sim.integration import stepper

from drillstring_analysis import live

RPM = 55.0
RATE_HZ = 200.0


@pytest.fixture(scope="module")
def run(system) -> stepper.SimulationResult:
    """6 revolutions at 55 rpm sampled at 200 Hz from rest: the simulator's uniform grid."""
    return stepper.simulate(system, RPM, revolutions=6.0, sample_rate_hz=RATE_HZ)


def settings(**changes) -> live.LiveSettings:
    values = dict(settling_revolutions=2.0, forecast=False, judge_after_intervals=0)
    values.update(changes)
    return live.LiveSettings(**values)


def messages(system, run, rpm=RPM):
    """(t, names, position, velocity) of every sample, as the sim node publishes them."""
    n, omega = system.n_modes, stepper.rpm_to_rad_s(rpm)
    names = interface.modal_names(n)
    for t, z, f in zip(run.t, run.states, run.contact_flags):
        yield t, names, np.concatenate([z[:n], [z[2 * n]], f]), np.concatenate([z[n:2 * n], [omega], [0.0, 0.0]])


def feed(core, msgs) -> list:
    events = []
    for m in msgs:
        events += core.feed_modal_state(*m)
    return events


def of_type(events, kind):
    return [e for e in events if isinstance(e, kind)]


def test_lost_samples_are_counted_and_restart_without_mixing(cfg, system, run):
    """7 samples missing after settling: counted as lost, the estimate restarts at the next
    sample (reason overload, no new settling: the same operating point) and its intervals
    count again from 1, the first ending one interval after the restart."""
    msgs = list(messages(system, run))
    core = live.AnalysisCore(settings(), forecaster="none")
    core.set_model(cfg.to_json())
    gap_at = int(4.0 * 60.0 / RPM * RATE_HZ)           # after 4 revolutions (settled after 2)
    before = feed(core, msgs[:gap_at])
    after = feed(core, msgs[gap_at + 7:])
    assert core.dropped["modal_state.lost"] == 7 and sum(core.dropped.values()) == 7
    (restart,) = of_type(after, live.Restart)
    t_restart = msgs[gap_at + 7][0]
    assert restart.reason == "overload" and restart.t == t_restart and restart.settle_until == t_restart
    assert of_type(before, live.LyapunovInterval)[-1].intervals > 10
    intervals = of_type(after, live.LyapunovInterval)
    interval_s = 0.1 * 60.0 / RPM
    assert intervals[0].intervals == 1 and intervals[0].t == pytest.approx(t_restart + interval_s, abs=1e-9)
    assert core.restarts == {"start": 1, "overload": 1}


def test_a_gap_while_settling_keeps_the_settling_deadline(cfg, system, run):
    msgs = list(messages(system, run))
    core = live.AnalysisCore(settings(), forecaster="none")
    core.set_model(cfg.to_json())
    first = of_type(feed(core, msgs[:100]), live.Restart)[0]
    events = core.shed("modal_state", 50, "test")
    assert core.dropped["modal_state.overload"] == 50 and of_type(events, live.SampleDropped)[0].reason == "overload"
    (restart,) = of_type(feed(core, msgs[150:300]), live.Restart)
    assert restart.reason == "overload" and restart.settle_until == first.settle_until
    assert core.diagnostics().message.startswith(f"settling: {msgs[299][0] - msgs[0][0]:.1f} of")


def test_shed_samples_keep_a_forecast_due(cfg, system, run):
    """The forecast is due rpm_steady_s after the operating point began, overload or not."""
    msgs = list(messages(system, run))
    core = live.AnalysisCore(settings(forecast=True, rpm_steady_s=1.0, forecast_settling_revolutions=0.0,
                                      forecast_intervals=2), forecaster="sync")
    core.set_model(cfg.to_json())
    feed(core, msgs[:100])                               # 0.5 s
    core.shed("modal_state", 20, "test")
    events = feed(core, msgs[120:400])
    (requested,) = of_type(events, live.ForecastRequested)
    assert requested.t == pytest.approx(msgs[0][0] + 1.0, abs=0.5 / RATE_HZ)
    assert len(of_type(events, live.ForecastResult)) == 1


def test_an_rpm_change_during_a_gap_is_a_new_operating_point(cfg, system, run):
    msgs = list(messages(system, run))
    core = live.AnalysisCore(settings(), forecaster="none")
    core.set_model(cfg.to_json())
    feed(core, msgs[:100])
    core.shed("modal_state", 10, "test")
    faster = [(t, names, p, v * np.where(np.arange(len(v)) == system.n_modes, 50.0 / RPM, 1.0))
              for t, names, p, v in msgs[110:120]]
    (restart,) = of_type(feed(core, faster), live.Restart)
    assert restart.reason == "rpm" and restart.rpm == pytest.approx(50.0)


def test_the_watchdog_needs_the_clock_to_advance():
    dog = live.StallWatchdog(timeout_s=2.0)
    assert dog.check(10.0, 10.0, now=0.0) is None
    assert dog.check(10.0, 10.0, now=5.0) is None            # simulator paused: no stall
    stall = dog.check(10.0, 30.0, now=5.0)
    assert stall == live.Stall(5.0, 20.0)
    assert stall.text() == "no samples analysed for 5.0 s while the simulator advanced 20.0 s"
    assert dog.recovery_due(5.0) and not dog.recovery_due(6.0) and dog.recovery_due(7.5)
    assert dog.recoveries == 2
    assert dog.check(10.5, 31.0, now=8.0) is None            # analysing again
    assert dog.check(10.5, 40.0, now=9.0) is None            # within the timeout


def test_a_slower_pace_starts_from_the_current_time(cfg):
    """The simulator behind at factor 50, then set to 1: it goes on at real time from where it
    is (the old pace's debt, up to 0.5 s x 50 = 25 s, is forgiven, not worked off first)."""
    from drillstring_sim.realtime import SimulationCore
    core = SimulationCore(cfg, rpm=RPM, sample_rate_hz=RATE_HZ, real_time_factor=50.0)
    core.tick(0.0)
    core.tick(1.0, budget_s=0.0)                # behind: little computed
    core.set_real_time_factor(1.0)
    t_change = core.t
    core.tick(1.0)
    core.tick(1.5)
    assert core.t == pytest.approx(t_change + 0.5, abs=1.5 / RATE_HZ)


def test_load_shedder_sheds_the_backlog_thins_the_section_and_recovers(cfg, system, run):
    """The node's rule without DDS: behind /clock by more than max_backlog_s, the waiting
    messages are shed (each counted as overload) and the estimate restarts at the newest
    (reason overload); between max_lag_s + max_backlog_s / 2 and that, only the lateral
    stream is thinned; back within the limits nothing is shed."""
    msgs = list(messages(system, run))
    core = live.AnalysisCore(settings(), forecaster="none")
    core.set_model(cfg.to_json())
    load = live.LoadShedder(core, max_lag_s=0.1, max_backlog_s=0.4)
    feed(core, msgs[:100])
    t_last = msgs[99][0]
    assert not load.backlog_due() and load.lag_s() is None         # no /clock yet
    load.clock_t = t_last + 0.35                                      # above 0.1 + 0.4 / 2, below 0.4
    assert load.lag_s() == pytest.approx(0.35) and load.thinning_due() and not load.backlog_due()
    assert of_type(load.thin_lateral(4), live.SampleDropped)[0].source == "lateral_state"
    assert core.dropped == {"lateral_state.overload": 4}
    load.clock_t = t_last + 1.0
    assert load.backlog_due()
    # the node took the message in hand and the 79 waiting behind it; the newest is analysed
    shed = load.shed_backlog(80, 12)
    assert [(e.source, e.reason) for e in shed] == [("modal_state", "overload"), ("lateral_state", "overload")]
    assert "1.0 s behind" in shed[0].detail
    assert core.dropped == {"lateral_state.overload": 16, "modal_state.overload": 80}
    (restart,) = of_type(feed(core, msgs[180:260]), live.Restart)
    assert restart.reason == "overload" and restart.t == msgs[180][0]
    load.clock_t = msgs[259][0] + 0.05
    assert not load.backlog_due() and not load.thinning_due()
    assert load.shed_backlog(0, 0) == [] and sum(core.dropped.values()) == 96


def test_a_lost_sample_makes_the_shedder_catch_up_once(cfg, system, run):
    """A modal state lost on the way (the reader's history overflowed) asks for one catch-up at
    the next modal state even when the lag is small; after it, the lag rule alone decides."""
    msgs = list(messages(system, run))
    core = live.AnalysisCore(settings(), forecaster="none")
    core.set_model(cfg.to_json())
    load = live.LoadShedder(core, max_lag_s=0.5, max_backlog_s=2.0)
    load.note(feed(core, msgs[:100]))
    load.clock_t = msgs[99][0]
    assert not load.backlog_due()
    events = feed(core, msgs[103:110])           # 3 samples lost
    assert core.dropped == {"modal_state.lost": 3}
    load.note(events)
    assert load.backlog_due()
    assert load.shed_backlog(0, 0) == [] and not load.backlog_due()


def test_the_watchdog_reports_a_stall_its_recoveries_and_its_end():
    """watch(): a stall begins once timeout_s passes with no new analysed sample while the
    clock advances; a recovery is due at once and then every timeout_s; the status is ERROR
    with the reason meanwhile, and the stall is reported as ended at the next analysed sample."""
    dog = live.StallWatchdog(timeout_s=2.0)
    assert dog.watch(10.0, 10.5, now=0.0).stall is None
    quiet = dog.watch(10.0, 11.0, now=1.9)
    assert quiet.stall is None and quiet.status(0, "periodic", {}) == (0, "periodic", {"stalled": False,
                                                                                       "stall_recoveries": 0})
    first = dog.watch(10.0, 12.0, now=2.0)
    assert first.began and first.recover and first.recoveries == 1
    assert first.stall.idle_s == pytest.approx(2.0) and first.stall.advanced_s == pytest.approx(1.5)
    level, message, values = first.status(0, "periodic", {"rpm": "55.000"})
    assert level == interface.DiagnosticLevel.ERROR and message.startswith("no samples analysed for 2.0 s")
    assert values == {"rpm": "55.000", "stalled": True, "stall_recoveries": 1}
    later = dog.watch(10.0, 13.0, now=3.0)
    assert later.stall is not None and not later.began and not later.recover
    assert dog.watch(10.0, 14.0, now=4.0).recover and dog.recoveries == 2
    ended = dog.watch(12.0, 14.5, now=4.5)
    assert ended.stall is None and ended.ended is not None and ended.ended.idle_s == pytest.approx(4.0)
    assert dog.watch(12.0, 14.5, now=10.0).stall is None             # a paused clock is no stall
