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
