"""Stick-slip severity, stick fraction, period and flag (drillstring_analysis.drillstring.stick_slip).

Closed forms: a triangle wave between w_lo and w_hi (SSI = (w_hi - w_lo) / (w_hi + w_lo), exact:
the mean of a piecewise-linear signal over whole cycles is what the trapezoid rule gives); a
relaxation cycle -- stuck for T_s, then a half-sine pulse of peak W over T_p (mean 2 W T_p /
(pi T), SSI = pi T / (4 T_p), stick fraction (T_s + 2 T_p asin(b / W) / pi) / T for a band b);
a sinusoid w_0 (1 + a sin) gives SSI = a; a steady rotation 0.  Noise alone (four seeds) never
sets the flag.  The simulated stick-slip of the NL&C chain and of the field preset
(torsional_kernel) against the cycle the kernel located: period from its stick events, stick
fraction from its stuck mode, and, with the kinematic top drive, the mean bit speed equal to
the drive speed.
"""
import json
import time
import math

import numpy as np
import pytest

from drillstring_analysis.drillstring.stick_slip import (HysteresisFlag, StickSlipMonitor, StickSlipSettings,
                                                         series_summary, severity)
from drillstring_sim.integration.torsional_kernel import STUCK, TorsionalKernel
from drillstring_sim.model.presets import field_string
from drillstring_sim.torsion.chain import nlc_2007_chain
from drillstring_sim.torsion.system import from_chain, from_config, rpm_to_rad_s

SETTINGS = StickSlipSettings()


def triangle(t, period, low, high):
    phase = np.mod(t / period, 1.0)
    return low + (high - low) * (1.0 - np.abs(2.0 * phase - 1.0))


def relaxation(t, stick_s, pulse_s, peak):
    """Stuck (0) for ``stick_s``, then a half-sine pulse of ``peak`` over ``pulse_s``."""
    tau = np.mod(t, stick_s + pulse_s) - stick_s
    return np.where(tau > 0.0, peak * np.sin(np.pi * np.clip(tau, 0.0, pulse_s) / pulse_s), 0.0)


def test_triangle_wave_gives_the_exact_index_and_period():
    period, low, high = 2.5, 1.0, 9.0
    t = np.arange(0.0, 40.0 + 1e-9, period / 500)   # the extremes fall on samples
    est = severity(t, triangle(t, period, low, high))
    assert est.ready and est.reason == ""
    assert est.severity == pytest.approx((high - low) / (high + low), rel=1e-12)
    assert est.mean_speed == pytest.approx(0.5 * (low + high), rel=1e-12)
    assert est.period_s == pytest.approx(period, rel=1e-9)
    assert est.cycles == 15 and est.span_s == pytest.approx(15 * period, rel=1e-9)
    assert est.stick_fraction == 0.0


def test_relaxation_cycle_gives_the_closed_form_index_stick_fraction_and_period():
    stick_s, pulse_s, peak = 3.0, 2.0, 20.0
    cycle = stick_s + pulse_s
    dt = 1e-3
    t = np.arange(0.0, 50.0, dt)
    est = severity(t, relaxation(t, stick_s, pulse_s, peak))
    mean = 2.0 * peak * pulse_s / (np.pi * cycle)
    assert est.mean_speed == pytest.approx(mean, rel=1e-6)            # trapezoid on the sine: O(dt^2)
    assert est.severity == pytest.approx(np.pi * cycle / (4.0 * pulse_s), rel=1e-6)
    band = SETTINGS.stick_band * mean
    fraction = (stick_s + 2.0 * pulse_s * math.asin(band / peak) / np.pi) / cycle
    assert est.stick_fraction == pytest.approx(fraction, abs=2 * dt / cycle)   # samples at the band's edges
    assert est.period_s == pytest.approx(cycle, rel=1e-9)


def test_sinusoid_index_is_its_relative_amplitude_and_steady_rotation_gives_zero():
    t = np.arange(0.0, 30.0, 1e-3)
    for a in (0.0, 0.3, 1.0):
        est = severity(t, 12.0 * (1.0 + a * np.sin(2 * np.pi * 0.5 * t)))
        assert est.severity == pytest.approx(a, abs=1e-6)
        assert (est.period_s is None) == (a == 0.0)
    steady = severity(t, np.full_like(t, 12.0))
    assert (steady.severity, steady.stick_fraction, steady.cycles) == (0.0, 0.0, 0)


def test_noise_alone_never_sets_the_flag():
    """10 % white noise on a steady 10 rad/s (a poor rpm sensor): the range of a window's 3000
    samples is about 7 sigma, SSI ~ 0.35 < off 0.5, so the flag decides "off" and never sets."""
    for seed in range(4):
        rng = np.random.default_rng(seed)
        monitor = StickSlipMonitor()
        t = np.arange(0.0, 90.0, 0.02)
        updates = [u for u in (monitor.feed(ti, wi) for ti, wi in zip(t, 10.0 + rng.normal(0, 1.0, len(t)))) if u]
        severities = [u.estimate.severity for u in updates if u.estimate.ready]
        assert max(severities) < SETTINGS.off_threshold
        assert [u.flag for u in updates if u.changed] == [False]
        assert monitor.flag.value is False


def test_hysteresis_flag_needs_the_hold_on_either_side():
    flag = HysteresisFlag(0.8, 0.5, hold_s=3.0)
    assert [flag.update(t, 0.9) for t in (0.0, 1.0, 2.0)] == [False] * 3 and flag.value is None
    assert flag.update(3.0, 0.9) and flag.value is True
    assert not flag.update(4.0, 0.6)                                       # between: keeps, breaks the run
    assert [flag.update(t, 0.4) for t in (5.0, 7.0)] == [False, False]
    assert not flag.update(7.5, 0.7) and not flag.update(8.0, 0.4)         # the run starts again at 8
    assert not flag.update(10.5, 0.1) and flag.update(11.0, 0.1) and flag.value is False


def test_monitor_reports_a_short_window_counts_bad_samples_and_matches_the_batch():
    monitor = StickSlipMonitor(StickSlipSettings(window_s=20.0, min_span_s=5.0))
    first = None
    for t in np.arange(0.0, 4.0, 0.01):
        first = first or monitor.feed(t, 5.0)
    assert not first.estimate.ready and first.estimate.reason.startswith("too short: 1.0 s")
    assert first.flag is None and not first.changed
    for bad in ((float("nan"), 1.0), (5.0, float("inf")), (1.0, 2.0), ("x", 1.0)):
        assert monitor.feed(*bad) is None
    assert monitor.dropped == {"non-finite time": 1, "non-finite speed": 1, "out of order": 1, "not a number": 1}
    t = np.arange(4.0, 60.0, 0.01)
    w = relaxation(t, 1.5, 1.0, 12.0)
    updates = [u for u in map(monitor.feed, t, w) if u]
    assert len(updates) == 56 and all(u.estimate.ready for u in updates[2:])
    last = updates[-1].estimate
    window = (t >= last.t - 20.0) & (t <= last.t)
    assert last == severity(t[window], w[window], monitor.settings)
    assert updates[-1].flag is True and [u.flag for u in updates if u.changed] == [True]
    assert all(math.isfinite(v) for u in updates for v in (u.estimate.severity, u.estimate.stick_fraction,
                                                          u.estimate.mean_speed, u.estimate.period_s or 0.0))


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="off_threshold"):
        StickSlipSettings(off_threshold=0.9)
    with pytest.raises(ValueError, match="window_s"):
        StickSlipSettings(window_s=float("nan"))
    with pytest.raises(ValueError, match="t: sample times"):
        severity([0.0, 2.0, 1.0] * 5, np.ones(15))
    with pytest.raises(ValueError, match="one speed column"):
        series_summary(np.ones((100, 2)), 0.1)
    stalled = severity(np.arange(0.0, 20.0, 0.1), np.zeros(200))
    assert not stalled.ready and "mean speed is 0" in stalled.reason


def _kernel_cycle(system, x0, settle_s, span_s, cut_after):
    """The last ``span_s`` [s] of a run: times, bit speed, stuck mask, and the last period
    between the kernel's located switches into mode ``cut_after`` as (start, end) [s]."""
    run = TorsionalKernel(system).run(x0, settle_s + span_s)
    late = run.t > settle_s
    cuts = run.event_t[run.event_after == cut_after]
    return run.t[late], run.x[late] @ system.h + system.h0, run.mode[late] == STUCK, cuts[-2:]


def _check_against_the_cycle(est, t, w, stuck, cycle):
    """Period within 1 % (the issue's bound); SSI within 1 % of the samples' extremes over the
    mean of one located period; the stick fraction that period's share of samples in the band
    (within 2 samples per period: the windows cut the cycle at different phases), which holds
    the kernel's stuck phase and the slip's passage through the band."""
    one = (t >= cycle[0]) & (t < cycle[1])
    assert est.period_s == pytest.approx(cycle[1] - cycle[0], rel=0.01)
    assert est.severity == pytest.approx((w.max() - w.min()) / (2.0 * w[one].mean()), rel=0.01)
    in_band = np.abs(w[one]) < SETTINGS.stick_band * w[one].mean()
    assert est.stick_fraction == pytest.approx(in_band.mean(), abs=2.0 / one.sum())
    assert est.stick_fraction >= stuck[one].mean()
    return stuck[one].mean()


def _monitor_last(t, w):
    monitor = StickSlipMonitor()
    updates = [u for u in map(monitor.feed, t, w) if u]
    return updates[-1]


def test_nlc_chain_stick_slip_matches_the_simulated_cycle():
    """NL&C 2007 chain (constant drive torque) settled 300 s: period 8.309 s between stick
    entries; the monitor's window of 30 s holds 2 whole cycles."""
    chain = nlc_2007_chain()
    t, w, stuck, cycle = _kernel_cycle(from_chain(chain), np.zeros(chain.dim), 300.0, 100.0, STUCK)
    update = _monitor_last(t, w)
    stuck_share = _check_against_the_cycle(update.estimate, t, w, stuck, cycle)
    assert stuck_share == pytest.approx(0.435, abs=0.01)  # the kernel's stuck phase
    assert update.flag is True and update.estimate.severity > 1.0


def test_field_preset_stick_slip_matches_the_simulated_cycle():
    """Field preset at 60 rpm, 150 kN, from an untwisted string with the bit at rest: the cycle
    of test_torsion_kernel (8.188 s between break-aways after 600 s).  The top drive is
    kinematic, so over whole cycles the mean bit speed is the drive speed, 2 pi rad/s."""
    system = from_config(field_string(), 60.0)
    x0 = -system.h * system.h0 / float(system.h @ system.h)
    t, w, stuck, cycle = _kernel_cycle(system, x0, 600.0, 100.0, 1)
    est = _monitor_last(t, w).estimate
    omega = rpm_to_rad_s(60.0)
    _check_against_the_cycle(est, t, w, stuck, cycle)
    assert est.mean_speed == pytest.approx(omega, rel=2e-3)
    assert est.severity == pytest.approx(w.max() / (2.0 * omega), rel=0.01)


@pytest.mark.slow          # the CLI runs the whole data-chaos analysis as well (~1.5 s)
def test_data_chaos_cli_prints_the_severity_of_a_speed_series(tmp_path, capsys):
    """``data_chaos --kind speed`` on a relaxation cycle (stuck 3 s, 2 s pulse of 20 rad/s) at
    20 Hz: the closed-form SSI pi T / (4 T_p) (trapezoid error on the sine ~5e-4) and the period."""
    from drillstring_analysis.cli import data_chaos
    dt = 0.05
    t = np.arange(0.0, 120.0, dt)
    path = tmp_path / "bit.npz"
    np.savez(path, w=relaxation(t, 3.0, 2.0, 20.0), w2=np.ones_like(t))
    assert data_chaos.main(["--npz", str(path), "--column", "w", "--dt", str(dt), "--kind", "speed", "--json",
                            "--surrogates", "3"]) == 0
    summary = json.loads(capsys.readouterr().out)
    out = summary["stick_slip"]
    assert out["severity"] == pytest.approx(np.pi * 5.0 / 8.0, rel=2e-3)
    assert out["period_s"] == pytest.approx(5.0, rel=1e-9) and out["cycles"] == 5
    assert "stick-slip severity 1.96" in data_chaos.format_text(summary)
    assert data_chaos.main(["--npz", str(path), "--column", "w", "--column", "w2", "--dt", str(dt),
                            "--kind", "speed"]) == 2
    assert "one speed column, got 2 channels" in capsys.readouterr().err


def _joint_state(t, speed):
    """A decoded JointState as the node and the replay see it: header stamp, names, positions."""
    from types import SimpleNamespace
    sec = math.floor(t)
    stamp = SimpleNamespace(sec=int(sec), nanosec=int(round((t - sec) * 1e9)))
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp), name=["top_speed", "bit_speed"],
                           position=[10.0, float(speed)])


def test_live_speed_monitor_reads_the_field_and_reports_on_diagnostics():
    """live.stick_slip_monitor: 40 s of the relaxation cycle (SSI 1.963) then 60 s of steady
    rotation at the same mean, read from a JointState name: the flag sets after the hold and
    clears once the cycles have left the 30 s window and SSI has stayed low for the hold."""
    from types import SimpleNamespace

    from drillstring_analysis.live.stick_slip_monitor import SpeedStickSlip
    from drillstring_sim.interface import DiagnosticLevel
    speed = SpeedStickSlip("bit_speed")
    assert speed.key_values()["stick_slip"] == "n/a" and speed.regime() == "waiting"
    t = np.arange(0.0, 100.0, 0.05)
    mean = 2.0 * 20.0 * 2.0 / (np.pi * 5.0)
    w = np.where(t < 40.0, relaxation(t, 3.0, 2.0, 20.0), mean)

    def changes(span):
        updates = (speed.feed_message(_joint_state(t[i], w[i]), 0.0) for i in np.flatnonzero(span))
        return [(u.estimate.t, u.flag) for u in updates if u and u.changed]

    (t_on, on), = changes(t < 40.0)
    assert on is True and t_on == pytest.approx(SETTINGS.min_span_s + SETTINGS.hold_s, abs=1.0)
    level, message, values = speed.diagnostics(DiagnosticLevel.OK, "measured: limit cycle", {"source": "measured"})
    assert level == DiagnosticLevel.WARN and values["torsional_regime"] == "stick-slip"
    assert float(values["stick_slip_severity"]) == pytest.approx(np.pi * 5.0 / 8.0, abs=2e-3)
    assert values["stick_slip_period_s"] == "5" and message.endswith("torsional: stick-slip, severity 1.96, period 5 s")
    (t_off, off), = changes(t >= 40.0)
    assert off is False and 40.0 + SETTINGS.hold_s < t_off < 40.0 + SETTINGS.window_s + SETTINGS.hold_s + 1.0
    assert speed.feed_message(SimpleNamespace(data=1.0), 200.0) is None            # no bit_speed field
    level, message, values = speed.diagnostics(DiagnosticLevel.OK, "measured: limit cycle", {"source": "measured"})
    assert values["torsional_regime"] == "stable" and values["stick_slip"] == "false"
    assert values["dropped_stick_slip.field not in message"] == "1" and values["source"] == "measured"
    assert level == DiagnosticLevel.OK and message == "measured: limit cycle; torsional: stable, severity 0.00"


@pytest.mark.slow
def test_analysis_node_publishes_severity_and_flag_of_a_measured_speed():
    """analysis_node source:=measured measured_kind:=speed over DDS: the stamped JointState
    speed of the relaxation cycle, then steady rotation -- /drillstring/stick_slip_severity
    carries SSI (1.963), /drillstring/stick_slip (latched) goes true then false, /diagnostics
    the torsional regime; a late subscriber gets the latched flag."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool, Float64

    from drillstring_analysis import live
    from drillstring_sim import interface
    from drillstring_sim.ros.support import LATCHED_QOS, RELIABLE_STREAM_QOS
    from ros_helpers import Probe, start
    from test_data_chaos_node import latest

    def joint_msg(t, value):
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = interface.split_stamp(t)
        msg.name, msg.position = ["top_speed", "bit_speed"], [10.0, float(value)]
        return msg

    args = ["-m", "drillstring_analysis.ros.analysis_node", "--ros-args", "-p", "source:=measured",
            "-p", "measured_topic:=/rig/joints", "-p", "measured_type:=sensor_msgs/JointState",
            "-p", "measured_field:=bit_speed", "-p", "measured_kind:=speed", "-p", "diagnostics_period_s:=0.2",
            "-p", "forecast_worker:=none", "-p", "advice:=false"]
    t = np.arange(0.0, 100.0, 0.05)
    w = np.where(t < 40.0, relaxation(t, 3.0, 2.0, 20.0), 2.0 * 20.0 * 2.0 / (np.pi * 5.0))
    with start(args) as proc, Probe() as probe:
        flags = probe.collect(interface.STICK_SLIP, Bool, LATCHED_QOS)
        severity_msgs = probe.collect(interface.STICK_SLIP_SEVERITY, Float64, 100)
        diagnostics = probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 100)
        pub = probe.node.create_publisher(JointState, "/rig/joints", RELIABLE_STREAM_QOS)
        assert probe.wait_for(lambda: pub.get_subscription_count() > 0, 30, proc), proc.output()
        for i in np.flatnonzero(t < 40.0):
            pub.publish(joint_msg(t[i], w[i]))
            if i % 5 == 0:
                time.sleep(0.005)
        assert probe.wait_for(lambda: flags and flags[-1].data is True, 30, proc), proc.output()
        # (two topics: the severity may arrive after the flag)
        assert probe.wait_for(lambda: severity_msgs and severity_msgs[-1].data == pytest.approx(np.pi * 5.0 / 8.0,
                                                                                                 abs=2e-3), 10, proc), \
            [m.data for m in severity_msgs[-5:]]
        assert probe.wait_for(lambda: (latest(diagnostics)[0] or {}).get("torsional_regime") == "stick-slip", 10, proc)
        values, status = latest(diagnostics)
        assert values["stick_slip_period_s"] == "5" and status.level >= bytes([1])
        for i in np.flatnonzero(t >= 40.0):
            pub.publish(joint_msg(t[i], w[i]))
            if i % 5 == 0:
                time.sleep(0.005)
        assert probe.wait_for(lambda: flags and flags[-1].data is False, 30, proc), proc.output()
        assert [f.data for f in flags] == [True, False]
        assert all(math.isfinite(m.data) for m in severity_msgs)
        late = probe.collect(interface.STICK_SLIP, Bool, LATCHED_QOS)
        assert probe.wait_for(lambda: late and late[-1].data is False, 10, proc)
        assert live.DIAGNOSTIC_NAME in {s.name for d in diagnostics for s in d.status}
