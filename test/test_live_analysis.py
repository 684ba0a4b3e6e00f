"""AnalysisCore (drillstring_analysis.live) driven directly with simulated samples, no DDS.

The live estimator must agree with the library's batch estimate, judge with hysteresis after
settling, skip and count bad input without changing its numbers, and forecast the regime at
a new rpm (thesis Fig. 4.4: lambda < 0 at 45 rpm, > 0 at 55 rpm; measured -0.47 and +0.54 1/s).
"""
from __future__ import annotations

import math
import time
from dataclasses import astuple, replace

import numpy as np
import pytest

from drillstring_sim import interface
from drillstring_sim.dynamics.modal_system import ModalSystem
from drillstring_sim.integration import stepper
from drillstring_sim.model.config import ModelConfig

from drillstring_analysis import live
from drillstring_analysis.chaos.lyapunov import lyapunov_spectrum
from drillstring_analysis.drillstring.tangent_flow import DrillstringTangentFlow

import orbits
from orbits import assert_stream_equals_batch

RPM_CHAOTIC = 55.0
RPM_PERIODIC = 45.0
#: Starts of a chaotic test in the quick tier: the first there, the others in the full suite.
QUICK_STARTS = [0] + [pytest.param(i, marks=pytest.mark.slow) for i in range(1, orbits.N_STARTS)]


def settled(system, rpm: float) -> stepper.IntegratorState:
    """The default model on its attractor at ``rpm`` (settled once per session)."""
    assert system.cfg == ModelConfig()
    return orbits.settled(rpm)


def joint_state(system: ModalSystem, x: np.ndarray, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, velocity) of a modal_state message from a flow state [y, y', theta, flags]."""
    n = system.n_modes
    position = np.concatenate([x[:n], [x[2 * n]], x[2 * n + 1:]])
    velocity = np.concatenate([x[n:2 * n], [omega], np.zeros(2)])
    return position, velocity


def lateral_state(system: ModalSystem, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = system.points(z)
    names = ("midspan", "upper_stabilizer", "lower_stabilizer")
    return (np.concatenate([p[f"{k}_displacement"] for k in names]),
            np.concatenate([p[f"{k}_velocity"] for k in names]))


def feed_run(core: live.AnalysisCore, system: ModalSystem, run: stepper.SimulationResult,
             lateral: bool = True, after: float = -math.inf) -> list:
    """Feed a simulate() record (states + contact flags) as modal (and lateral) messages,
    those after time ``after`` [s] (a continued run may repeat the previous run's last sample)."""
    names = interface.modal_names(system.n_modes)
    omega = stepper.rpm_to_rad_s(run.rpm)
    events = []
    keep = run.t > after
    for t, z, f in zip(run.t[keep], run.states[keep], run.contact_flags[keep]):
        position, velocity = joint_state(system, np.concatenate([z, f]), omega)
        events += core.feed_modal_state(t, names, position, velocity)
        if lateral:
            events += core.feed_lateral_state(t, interface.LATERAL_NAMES, *lateral_state(system, z))
    return events


def of_type(events, kind) -> list:
    return [e for e in events if isinstance(e, kind)]


def assert_all_finite(events) -> None:
    for e in events:
        for v in astuple(e):
            if isinstance(v, float):
                assert math.isfinite(v), e


# --- the live estimate against the library's batch estimate ------------------------------------

@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_core_fed_every_step_reproduces_the_batch_lyapunov_exponent(cfg, system, start):
    state = orbits.perturbed_starts(orbits.settled(RPM_CHAOTIC))[start]
    flow = DrillstringTangentFlow(system, RPM_CHAOTIC)
    flow.record_steps = True
    x0 = flow.pack(state)
    interval = 0.1 * 60.0 / RPM_CHAOTIC
    batch = lyapunov_spectrum(flow, x0, t0=state.t, n_intervals=100, interval=interval, k=1)
    times, states = np.concatenate(flow.recorded_t), np.vstack(flow.recorded_z)

    # every accepted step as a sample: the estimator rate above the closest pair (steps that
    # locate a contact event can be 2 us apart), so none is thinned
    rate_hz = 10.0 / np.min(np.diff(np.concatenate([[state.t], times])))
    core = live.AnalysisCore(live.LiveSettings(settling_revolutions=0.0, forecast=False, estimator_rate_hz=rate_hz))
    core.set_model(cfg.to_json())
    names = interface.modal_names(system.n_modes)
    omega = stepper.rpm_to_rad_s(RPM_CHAOTIC)
    events = []
    for t, x in zip(np.concatenate([[state.t], times]), np.vstack([x0, states])):
        events += core.feed_modal_state(t, names, *joint_state(system, x, omega))
    intervals = of_type(events, live.LyapunovInterval)
    assert sum(core.dropped.values()) == 0
    assert len(intervals) == 100
    lam = np.array([e.max_lyapunov for e in intervals])
    assert_stream_equals_batch(lam, batch)
    np.testing.assert_allclose([e.t for e in intervals], batch.history_t, rtol=0, atol=1e-9)
    assert [e.intervals for e in intervals] == list(range(1, 101))


@pytest.mark.slow   # forecasts / minutes of samples through the core
@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_a_fast_stream_is_thinned_to_the_estimator_rate(cfg, system, start):
    """A 1000 Hz stream with estimator_rate_hz 200: the estimator shadows every fifth sample,
    so lambda equals that of the 200 Hz stream of the same samples exactly, and the skipped
    samples are still checked (a NaN among them is counted)."""
    state = orbits.perturbed_starts(settled(system, RPM_CHAOTIC))[start]
    run = stepper.simulate(system, RPM_CHAOTIC, revolutions=60, state=state, sample_rate_hz=1000.0)
    settings = live.LiveSettings(settling_revolutions=0.0, forecast=False, estimator_rate_hz=200.0)
    lam = {}
    for stride in (1, 5):
        core = live.AnalysisCore(settings, forecaster="none")
        core.set_model(cfg.to_json())
        every = replace(run, t=run.t[::stride], states=run.states[::stride], contact_flags=run.contact_flags[::stride])
        events = feed_run(core, system, every, lateral=False)
        lam[stride] = [e.max_lyapunov for e in of_type(events, live.LyapunovInterval)]
        assert sum(core.dropped.values()) == 0
    # The same samples reach the estimator through both streams: exact by construction.
    assert len(lam[1]) > 300 and lam[1] == lam[5]
    run.states[3, 0] = np.nan           # a sample the estimator skips
    core = live.AnalysisCore(settings, forecaster="none")
    core.set_model(cfg.to_json())
    feed_run(core, system, replace(run, t=run.t[:10], states=run.states[:10], contact_flags=run.contact_flags[:10]),
             lateral=False)
    assert dict(core.dropped) == {"modal_state.non_finite": 1}


# --- settling, hysteresis, rpm change ------------------------------------------------------------

def test_chaos_flag_needs_the_threshold_crossed_for_the_hold_time():
    flag = live.ChaosFlag(threshold=0.05, hold=3, judge_after=2)
    asked = []

    def narrow():          # an interval around lambda that excludes zero on its side
        asked.append(lam)
        return (lam - 0.01, lam + 0.01)

    lam = 0.5
    assert not flag.update(lam, 1, narrow) and flag.value is None          # before judge_after
    # Flicker across the band: never three in a row beyond +-0.05.
    for i, lam in enumerate([0.2, 0.3, -0.2, 0.2, 0.04, 0.3, 0.3, -0.3, -0.3, 0.0]):
        assert not flag.update(lam, 2 + i, narrow)
    assert flag.value is None and not flag.decided and asked == []        # the interval is never needed
    lam = 0.1
    assert [flag.update(lam, 20 + i, narrow) for i in range(3)] == [False, False, True]
    assert flag.value is True and flag.decided and asked == [0.1]          # asked once, at the hold's end
    assert not flag.update(0.1, 30, narrow) and asked == [0.1]            # held: no repeat, nothing asked
    # Inside the band does not clear it; only a held negative excursion does.
    changed = []
    for i, lam in enumerate([0.0, -0.06, -0.06, 0.01, -0.1, -0.1, -0.1]):
        changed.append(flag.update(lam, 40 + i, narrow))
    assert changed == [False] * 6 + [True]
    assert flag.value is False
    flag.restart()
    assert flag.value is False and not flag.decided               # keeps the value over a restart


def test_chaos_flag_waits_for_the_interval_to_exclude_zero():
    flag = live.ChaosFlag(threshold=0.05, hold=2, judge_after=0)
    intervals = iter([(math.nan, math.nan), (-0.1, 0.5), (0.0, 0.4), (0.01, 0.3)])
    # lambda held above the threshold from the start: no transition until low > 0 ...
    assert [flag.update(0.2, i, lambda: next(intervals)) for i in range(1, 6)] == [False] * 4 + [True]
    assert flag.value is True
    # ... and clearing needs high < 0, not just lambda below -threshold for the hold.
    assert not flag.update(-0.2, 6, lambda: (-0.3, 0.1)) and not flag.update(-0.2, 7, lambda: (-0.3, 0.1))
    assert flag.blocked and flag.value is True and flag.run == 2
    assert flag.update(-0.2, 8, lambda: (-0.3, -0.1)) and flag.value is False and not flag.blocked


@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_flag_does_not_set_while_the_interval_contains_zero(cfg, system, start):
    """55 rpm from the attractor with a short settling and hold: lambda is above the threshold
    from the first intervals, but the flag waits for the interval's lower bound to pass 0."""
    settings = live.LiveSettings(settling_revolutions=1.0, judge_after_intervals=0, flag_hold_intervals=5,
                                 forecast=False)
    core = live.AnalysisCore(settings)
    core.set_model(cfg.to_json())
    # The flag's time is a statistic of the segment: unrelated segments, not starts 1e-9 apart.
    state = orbits.attractor_starts(RPM_CHAOTIC)[start]
    run = stepper.simulate(system, RPM_CHAOTIC, duration_s=30.0, state=state,
                              sampling="rate", sample_rate_hz=200.0)
    events = feed_run(core, system, run, lateral=False)
    assert_all_finite(events)
    intervals = of_type(events, live.LyapunovInterval)
    [flip] = of_type(events, live.FlagTransition)
    before = [e for e in intervals if e.t < flip.t]
    held = [e for e in before[settings.flag_hold_intervals:] if e.max_lyapunov > settings.lyapunov_threshold]
    # Measured on 8 segments (Python 3.11 / numpy 2 and 3.12 / numpy 1.26): the interval is
    # undefined for the first 29 intervals (it needs 30), lambda ~ +0.3 .. +0.6 1/s is above the
    # threshold from the hold on, and the flag sets at interval 30 .. 136 (3.4 .. 14.9 s): a hold
    # alone would have set it at the 6th.  Whether any interval straddles 0 before it is the
    # segment's (none on one segment under OPENBLAS_CORETYPE=Sandybridge).
    assert len(held) >= 20
    assert all(e.regime == "undetermined" and e.chaotic is None for e in before)
    assert all(e.max_lyapunov_ci_low is None or e.max_lyapunov_ci_low <= 0.0 for e in held)
    straddling = [e for e in held if e.max_lyapunov_ci_low is not None]
    assert all(e.max_lyapunov_ci_high > 0.0 for e in straddling)
    assert flip.chaotic and flip.max_lyapunov_ci_low > 0.0
    after = [e for e in intervals if e.t >= flip.t]
    assert after[0].regime == "chaotic" and after[0].max_lyapunov_ci_low == flip.max_lyapunov_ci_low
    snap = core.diagnostics()
    low, high = float(snap.values["max_lyapunov_ci_low"]), float(snap.values["max_lyapunov_ci_high"])
    stderr = float(snap.values["max_lyapunov_stderr"])
    assert 0.0 < low < float(snap.values["max_lyapunov"]) + 0.2 and low < high
    # Student t at ~10 degrees of freedom: the half-width is about 2.2 standard errors.
    assert 1.9 < (high - low) / (2.0 * stderr) < 2.7
    assert snap.values["ci_level"] == "0.95" and "lies above 0" in snap.values["verdict_reason"]


@pytest.fixture(scope="module")
def rpm_change_runs(cfg, system):
    """45 rpm on its attractor, then a step to 55 rpm; 200-Hz samples into a sync core.  The
    55 rpm segment from three starts 1e-9 apart (the 45 rpm orbit is stable and shared)."""
    settings = live.LiveSettings(settling_revolutions=20.0, forecast=False)
    first = stepper.simulate(system, RPM_PERIODIC, duration_s=60.0, state=settled(system, RPM_PERIODIC),
                                sampling="rate", sample_rate_hz=200.0)
    runs = []
    for start in orbits.perturbed_starts(first.final):
        core = live.AnalysisCore(settings)
        core.set_model(cfg.to_json())
        second = stepper.simulate(system, RPM_CHAOTIC, duration_s=100.0, state=start,
                                     sampling="rate", sample_rate_hz=200.0)
        second_t0 = second.t[second.t > first.t[-1]][0]
        events = feed_run(core, system, first) + feed_run(core, system, second, after=first.t[-1])
        runs.append((core, settings, events, second_t0))
    return runs


@pytest.mark.slow
@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_settling_then_flag_false_at_45_and_true_at_55_rpm(rpm_change_runs, start):
    core, settings, events, t_change = rpm_change_runs[start]
    assert_all_finite(events)
    restarts = of_type(events, live.Restart)
    assert [r.reason for r in restarts] == ["start", "rpm"]
    assert restarts[1].t == t_change and restarts[1].rpm == pytest.approx(RPM_CHAOTIC, rel=1e-12)
    assert restarts[1].settle_until == pytest.approx(t_change + settings.settling_revolutions * 60 / RPM_CHAOTIC)
    intervals = of_type(events, live.LyapunovInterval)
    for r in restarts:       # nothing judged while settling
        assert not [e for e in intervals if r.t <= e.t < r.settle_until - 1e-9]
    flips = of_type(events, live.FlagTransition)
    assert [f.chaotic for f in flips] == [False, True]
    # Judged no earlier than judge_after + hold - 1 intervals after settling (the interval
    # count starts at 1 at the first boundary after settling).
    earliest = (settings.judge_after_intervals + settings.flag_hold_intervals - 1) * settings.interval_revolutions
    for r, f in zip(restarts, flips):
        assert f.t >= r.settle_until + earliest * 60.0 / r.rpm - 1e-9
    assert flips[0].t < t_change < flips[1].t
    assert flips[0].max_lyapunov < -settings.lyapunov_threshold
    assert flips[1].max_lyapunov > settings.lyapunov_threshold
    # Measured: 45 rpm settles at lambda ~ -0.45 1/s, 55 rpm at ~ +0.3 .. +0.5 1/s here.
    at_45 = [e for e in intervals if e.t < t_change]
    assert at_45[-1].max_lyapunov < -0.2 and at_45[-1].regime == "periodic"
    assert intervals[-1].max_lyapunov > 0.1 and intervals[-1].regime == "chaotic"
    # The section: period-1 at 45 rpm (one point), spread out at 55 rpm.
    points = of_type(events, live.PoincarePoint)
    settled_45 = np.array([[p.x, p.vx] for p in points if restarts[0].settle_until < p.t < t_change])
    assert len(settled_45) > 20 and np.ptp(settled_45[:, 0]) < 1e-4 * np.max(np.abs(settled_45[:, 0]))
    settled_55 = np.array([[p.x, p.vx] for p in points if p.t > restarts[1].settle_until])
    assert np.ptp(settled_55[:, 0]) > 0.1 * np.max(np.abs(settled_55[:, 0]))
    # The interval allowed each transition on its side.
    assert flips[0].max_lyapunov_ci_high < 0.0 < flips[1].max_lyapunov_ci_low
    snap = core.diagnostics()
    assert snap.level == interface.DiagnosticLevel.ERROR and snap.values["regime"] == "chaotic"
    assert float(snap.values["max_lyapunov_ci_low"]) > 0.0
    assert float(snap.values["rpm"]) == pytest.approx(RPM_CHAOTIC)
    assert snap.values["samples_dropped"] == "0"


@pytest.mark.slow
def test_live_events_are_deterministic(cfg, system, rpm_change_runs):
    """The same samples into a new core give the same events: exact by construction (one process)."""
    _, settings, events, _ = rpm_change_runs[0]
    core = live.AnalysisCore(settings)
    core.set_model(cfg.to_json())
    start = settled(system, RPM_PERIODIC)
    run = stepper.simulate(system, RPM_PERIODIC, duration_s=60.0, state=start, sampling="rate",
                              sample_rate_hz=200.0)
    again = feed_run(core, system, run)
    assert again == events[:len(again)]


# --- bad input -----------------------------------------------------------------------------------

@pytest.mark.chaotic
@pytest.mark.parametrize("start", QUICK_STARTS)
def test_bad_samples_are_counted_and_skipped_without_changing_the_estimate(cfg, system, start):
    state = orbits.perturbed_starts(settled(system, RPM_CHAOTIC))[start]
    run = stepper.simulate(system, RPM_CHAOTIC, duration_s=15.0, state=state, sampling="rate",
                              sample_rate_hz=200.0)
    settings = live.LiveSettings(settling_revolutions=1.0, forecast=False)
    clean, dirty = live.AnalysisCore(settings), live.AnalysisCore(settings)
    assert dirty.feed_modal_state(0.0, ["mode_1"], [0.0], [0.0])[0].reason == "no_model"
    for core in (clean, dirty):
        core.set_model(cfg.to_json())
    names = interface.modal_names(system.n_modes)
    omega = stepper.rpm_to_rad_s(RPM_CHAOTIC)
    clean_events, dirty_events = [], []
    expected = {}
    for i, (t, z, f) in enumerate(zip(run.t, run.states, run.contact_flags)):
        pos, vel = joint_state(system, np.concatenate([z, f]), omega)
        clean_events += clean.feed_modal_state(t, names, pos, vel)
        dirty_events += dirty.feed_modal_state(t, names, pos, vel)
        if i % 211 != 7:
            continue
        nan_pos = pos.copy()
        nan_pos[2] = np.nan
        bad_flag = pos.copy()
        bad_flag[-1] = 0.5
        swapped = list(names)
        swapped[0] = "mode_99"
        bad = {"non_finite": [(t + 1e-4, names, nan_pos, vel), (math.inf, names, pos, vel)],
               "duplicate": [(t, names, pos, vel)],
               "out_of_order": [(t - 1e-3, names, pos, vel)],
               "wrong_length": [(t + 1e-4, names, pos[:-1], vel), (t + 1e-4, names[:-1], pos[:-1], vel[:-1]),
                                (t + 1e-4, names, pos, [])],
               "wrong_names": [(t + 1e-4, swapped, pos, vel)],
               "invalid_value": [(t + 1e-4, names, bad_flag, vel), (t + 1e-4, names, pos, -vel),
                                 (t + 1e-4, names, ["a"] * len(pos), vel)]}
        for reason, messages in bad.items():
            for message in messages:
                out = dirty.feed_modal_state(*message)
                assert [(type(e), e.reason) for e in out] == [(live.SampleDropped, reason)]
                expected[reason] = expected.get(reason, 0) + 1
        for text in ("not json", "[1, 2]", '{"clearance": -1.0}', '{"no_such_field": 1}', ""):
            assert [e.reason for e in dirty.set_model(text)] == ["invalid_model"]
            expected["invalid_model"] = expected.get("invalid_model", 0) + 1
        for lateral in [(t, interface.LATERAL_NAMES[::-1][:5], np.zeros(5), np.zeros(5), []),
                        (t, interface.LATERAL_NAMES, [np.nan] * 6, np.zeros(6), [])]:
            assert len(dirty.feed_lateral_state(*lateral)) == 1
    assert {k.split(".")[1]: v for k, v in dirty.dropped.items() if k.startswith(("modal", "model"))} \
        == {**expected, "no_model": 1}
    assert dirty.dropped["lateral_state.wrong_length"] > 0 and dirty.dropped["lateral_state.non_finite"] > 0
    assert clean.dropped == {}
    strip = [e for e in dirty_events if not isinstance(e, live.SampleDropped)]
    assert len(of_type(clean_events, live.LyapunovInterval)) > 100
    assert strip == clean_events   # bit for bit: both cores get the same samples in one process
    assert_all_finite(dirty_events)
    assert dirty.model == cfg
    assert int(dirty.diagnostics().values["samples_dropped"]) == sum(dirty.dropped.values())


def test_names_in_another_order_are_mapped(cfg, system):
    core = live.AnalysisCore(live.LiveSettings(forecast=False))
    core.set_model(cfg.to_json())
    names = np.array(interface.modal_names(system.n_modes))
    pos = np.arange(len(names), dtype=float)
    pos[-2:] = [1.0, 0.0]
    vel = np.ones(len(names))
    perm = np.random.default_rng(3).permutation(len(names))
    sample = live.parse_modal_state(1.0, list(names[perm]), pos[perm], vel[perm], live.NameMap(names))
    np.testing.assert_array_equal(sample.coordinates, pos[:system.n_modes])
    assert sample.spindle_angle == pos[system.n_modes] and sample.contact.tolist() == [1.0, 0.0]


def test_time_jumps_restart_and_a_single_stale_sample_does_not(cfg, system):
    run = stepper.simulate(system, RPM_PERIODIC, duration_s=3.0, state=settled(system, RPM_PERIODIC),
                              sampling="rate", sample_rate_hz=100.0)
    core = live.AnalysisCore(live.LiveSettings(forecast=False, time_jump_s=1.0))
    core.set_model(cfg.to_json())
    names = interface.modal_names(system.n_modes)
    omega = stepper.rpm_to_rad_s(RPM_PERIODIC)
    msgs = [(t, *joint_state(system, np.concatenate([z, f]), omega))
            for t, z, f in zip(run.t, run.states, run.contact_flags)]
    reasons = []

    def feed(t, pos, vel):
        reasons.extend(e.reason for e in core.feed_modal_state(t, names, pos, vel)
                       if isinstance(e, (live.Restart, live.SampleDropped)))

    for m in msgs[:100]:
        feed(*m)
    feed(msgs[0][0] - 50.0, *msgs[0][1:])       # one stale sample far in the past: skipped
    for m in msgs[100:150]:
        feed(*m)
    for m in msgs[150:200]:                      # a forward jump of 100 s: restart
        feed(m[0] + 100.0, *m[1:])
    for m in msgs[200:205]:                      # back to the old time line (e.g. a sim restart)
        feed(*m)
    assert reasons == ["start", "out_of_order", "time_jump", "out_of_order", "time_jump"]


# --- forecast ----------------------------------------------------------------------------------

@pytest.mark.chaotic
@pytest.mark.parametrize("rpm, chaotic, start", [(RPM_PERIODIC, False, 0)]
                         + [(RPM_CHAOTIC, True, i) for i in range(orbits.N_STARTS)])
@pytest.mark.slow   # forecasts / minutes of samples through the core
def test_sync_forecast_gives_the_thesis_regime(cfg, system, rpm, chaotic, start):
    core = live.AnalysisCore(live.LiveSettings(rpm_steady_s=0.0))
    core.set_model(cfg.to_json())
    names = interface.modal_names(system.n_modes)
    x = np.concatenate([orbits.rest_starts(system)[start], [0.0, 0.0]])
    events = core.feed_modal_state(0.0, names, *joint_state(system, x, stepper.rpm_to_rad_s(rpm)))
    requested = of_type(events, live.ForecastRequested)
    [result] = of_type(events, live.ForecastResult)
    assert requested[0].request_id == result.request_id and result.rpm == pytest.approx(rpm)
    # Thesis (Fig. 4.4) states the sign: negative at 45 rpm, positive at 55 rpm.  The finite-time
    # value at 55 rpm is a property of the one orbit (measured +0.54 here, +0.38 on an EPYC,
    # +0.08 .. +0.35 over Tables 4.3-4.5), so every start is held only to a band around it.
    assert result.chaotic is chaotic
    assert (result.max_lyapunov < -0.3) if not chaotic else (0.1 < result.max_lyapunov < 1.0)
    assert result.regime == ("period-1" if not chaotic else "chaotic")
    assert core.diagnostics().values["forecast_regime"] == result.regime
    # The batch interval (500 intervals) holds lambda.  At 45 rpm (a stable orbit) it lies below 0;
    # at 55 rpm it never lies below 0, but it need not exclude 0 for every orbit: 500 intervals
    # of lambda ~ 0.2 .. 0.5 1/s with a half-width ~0.2 1/s (measured [-0.03, +0.42] for one start
    # with OPENBLAS_CORETYPE=Haswell), so the verdict is chaotic or undetermined.
    low, high = result.max_lyapunov_ci_low, result.max_lyapunov_ci_high
    assert low < result.max_lyapunov < high and (high > 0.0 if chaotic else high < 0.0)
    assert result.lyapunov_verdict in (("chaotic", "undetermined") if chaotic else ("periodic",))
    assert result.ci_level == 0.95
    assert core.diagnostics().values["forecast_lyapunov_ci"] == f"[{low:.6f}, {high:.6f}]"


@pytest.mark.slow   # forecasts / minutes of samples through the core
def test_process_forecast_does_not_block_and_newest_request_wins(cfg, system):
    forecaster = live.Forecaster("process")
    try:
        assert not forecaster.worker_ready          # spawning re-imports the modules: ~1 s
        core = live.AnalysisCore(live.LiveSettings(rpm_steady_s=0.0), forecaster=forecaster)
        core.set_model(cfg.to_json())
        names = interface.modal_names(system.n_modes)
        x = np.concatenate([system.initial_state(), [0.0, 0.0]])
        slowest = 0.0
        requested = []
        for i, rpm in enumerate([50.0, RPM_PERIODIC, RPM_CHAOTIC]):     # three changes in a row
            wall = time.perf_counter()
            events = core.feed_modal_state(0.01 * i, names, *joint_state(system, x, stepper.rpm_to_rad_s(rpm)))
            if i > 0:                        # the first call also loads the cached kernels (~1 s loaded)
                slowest = max(slowest, time.perf_counter() - wall)
            requested += of_type(events, live.ForecastRequested)
        assert [r.rpm for r in requested] == pytest.approx([50.0, RPM_PERIODIC, RPM_CHAOTIC])
        assert slowest < 0.5                 # a forecast takes ~2 s; the caller is not held
        results, deadline = [], time.monotonic() + 60.0
        while not results and time.monotonic() < deadline:
            results = of_type(core.poll(), (live.ForecastResult, live.ForecastFailed))
            time.sleep(0.05)
        assert [type(r) for r in results] == [live.ForecastResult]     # the ready token is not an outcome
        assert forecaster.worker_ready
        assert results[0].request_id == requested[-1].request_id and results[0].chaotic is True
        assert core.diagnostics().values["forecast_regime"] == "chaotic"
    finally:
        wall = time.perf_counter()
        forecaster.close()
        assert time.perf_counter() - wall < 2.0


def test_a_ramp_restarts_at_every_speed_and_forecasts_once_it_is_steady(cfg, system):
    settings = live.LiveSettings(rpm_steady_s=0.5, forecast_settling_revolutions=1.0, forecast_intervals=2)
    core = live.AnalysisCore(settings)
    core.set_model(cfg.to_json())
    names = interface.modal_names(system.n_modes)
    x = np.concatenate([system.initial_state(), [0.0, 0.0]])
    events = []
    times = np.arange(0.0, 4.0, 0.01)
    rpm = np.clip(45.0 + 10.0 * (times - 1.0), 45.0, 55.0)      # 10 rpm/s from t = 1 s to 2 s
    for t, r in zip(times, rpm):
        events += core.feed_modal_state(t, names, *joint_state(system, x, stepper.rpm_to_rad_s(r)))
    restarts = of_type(events, live.Restart)
    assert restarts[0].reason == "start" and {r.reason for r in restarts[1:]} == {"rpm"}
    assert len(restarts) == 1 + np.count_nonzero(np.diff(rpm))
    requested = of_type(events, live.ForecastRequested)
    last_change = times[1:][np.diff(rpm) != 0][-1]
    assert [r.rpm for r in requested] == pytest.approx([45.0, 55.0])
    assert requested[0].t == pytest.approx(0.5) and requested[1].t == pytest.approx(last_change + 0.5)
    assert len(of_type(events, live.ForecastResult)) == 2


def test_settings_change_restarts_only_for_estimator_settings(cfg, system):
    core = live.AnalysisCore(live.LiveSettings(forecast=False))
    core.set_model(cfg.to_json())
    names = interface.modal_names(system.n_modes)
    x = np.concatenate([system.initial_state(), [0.0, 0.0]])
    omega = stepper.rpm_to_rad_s(RPM_PERIODIC)

    def feed(t):
        return [e.reason for e in core.feed_modal_state(t, names, *joint_state(system, x, omega))
                if isinstance(e, live.Restart)]

    assert feed(0.0) == ["start"]
    core.configure(live.LiveSettings(forecast=False, lyapunov_threshold=0.2, flag_hold_intervals=5))
    assert feed(0.01) == [] and core.flag.threshold == 0.2 and core.flag.hold == 5
    core.configure(live.LiveSettings(forecast=False, interval_revolutions=0.2))
    assert feed(0.02) == ["settings"]
    with pytest.raises(ValueError, match="interval_revolutions"):
        live.LiveSettings(interval_revolutions=0.0)
    with pytest.raises(ValueError, match="flag_hold_intervals"):
        live.LiveSettings(flag_hold_intervals=2.5)


@pytest.mark.slow   # forecasts / minutes of samples through the core
@pytest.mark.chaotic
@pytest.mark.parametrize("start", range(orbits.N_STARTS))
def test_section_from_the_modal_state_equals_the_section_from_the_lateral_state(cfg, system, start):
    # Both sections come from one recorded run (the same samples): they differ only by the
    # modal-to-lateral transform's rounding, not by the orbit's chaos.
    state = orbits.perturbed_starts(settled(system, RPM_CHAOTIC))[start]
    run = stepper.simulate(system, RPM_CHAOTIC, duration_s=30.0, state=state, sampling="rate",
                              sample_rate_hz=200.0)
    sections = {}
    for source in live.SECTION_SOURCES:
        core = live.AnalysisCore(live.LiveSettings(settling_revolutions=1.0, forecast=False,
                                                   section_source=source))
        core.set_model(cfg.to_json())
        events = feed_run(core, system, run, lateral=True)
        sections[source] = np.array([astuple(p) for p in of_type(events, live.PoincarePoint)])
        assert core.dominant_frequency_hz() is not None
    lateral, modal = sections["lateral"], sections["modal"]
    assert len(lateral) == len(modal) >= 25          # one point per revolution (0.92 rev/s)
    np.testing.assert_allclose(np.diff(modal[:, 0]), 60.0 / RPM_CHAOTIC, rtol=1e-9)
    np.testing.assert_allclose(modal, lateral, rtol=0, atol=1e-12)
