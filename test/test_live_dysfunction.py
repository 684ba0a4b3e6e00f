"""Stick-slip and whirl on the live system: the model path's bit speed, the live whirl, the
dysfunction regimes on /diagnostics, source:=both agreement, and the replay of the model path.

Closed forms: the relaxation cycle of ``test_stick_slip`` (stuck 3 s, a half-sine pulse of 20
rad/s over 2 s: SSI = pi T / (4 T_p) = 5 pi / 8 = 1.963, period 5 s) as the ``bit`` joint's
velocity of a /drillstring/torsional_state JointState; circular midspan orbits ``r e^{+-i 2 pi f
t}`` (forward / backward whirl at +-f) with the lower stabilizer on the wall (nonzero contact
force) or off it; a stick-slip cycle whose slip bursts put the stabilizer on the wall 5.5 s of
every 12 s, for the steadiness of the lateral word.  One slow test integrates the coupled model
(chaotic stick-slip) and asserts only what holds for four starts.
"""
import io
import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from drillstring_sim import interface
from drillstring_sim.interface import LATERAL_NAMES, TORSIONAL_NAMES, DiagnosticLevel

from drillstring_analysis.live.dysfunctions import Dysfunctions, dysfunction_status
from drillstring_analysis.live.stick_slip_monitor import MODEL_BIT_SPEED_FIELD, SpeedStickSlip, torsional_agreement
from drillstring_analysis.live.whirl_monitor import LateralWhirl, WhirlMonitorSettings
from drillstring_analysis.drillstring.stick_slip import StickSlipSettings
from test_stick_slip import relaxation

SETTINGS = StickSlipSettings()
SSI = np.pi * 5.0 / 8.0                     # pi T / (4 T_p), T = 5 s, T_p = 2 s
MEAN = 2.0 * 20.0 * 2.0 / (np.pi * 5.0)     # mean speed of the cycle [rad/s]
DT = 0.05                                   # torsional sample interval [s]


def torsional_speed(t_end=100.0, t_cycles=40.0):
    """The relaxation cycle until ``t_cycles``, then steady rotation at its mean."""
    t = np.arange(0.0, t_end, DT)
    return t, np.where(t < t_cycles, relaxation(t, 3.0, 2.0, 20.0), MEAN)


def torsional_state(t, bit_speed, names=TORSIONAL_NAMES):
    """A decoded /drillstring/torsional_state as the node and the replay see it."""
    sec, nanosec = interface.split_stamp(t)
    stamp = SimpleNamespace(sec=sec, nanosec=nanosec)
    speeds = [MEAN, 0.9 * MEAN, 0.7 * MEAN, bit_speed][:len(names)]
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp), name=list(names),
                           position=[0.0] * len(names), velocity=speeds, effort=[1e4] * len(names))


def feed_changes(speed, t, w):
    updates = (speed.feed_message(torsional_state(ti, wi), 0.0) for ti, wi in zip(t, w))
    return [(u.estimate.t, u.flag) for u in updates if u and u.changed]


def test_model_bit_speed_relaxation_cycle_sets_the_flag_and_steady_rotation_clears_it():
    """SpeedStickSlip on the torsional_state's ``bit`` velocity (not the top drive's, which is
    steady here): the closed-form SSI and period, the flag set after min_span + hold and cleared
    once the cycles left the window; a JointState without ``bit`` is counted, not a crash."""
    speed = SpeedStickSlip(MODEL_BIT_SPEED_FIELD)
    t, w = torsional_speed()
    (t_on, on), = feed_changes(speed, t[t < 40.0], w[t < 40.0])
    assert on is True and t_on == pytest.approx(SETTINGS.min_span_s + SETTINGS.hold_s, abs=1.0)
    values = speed.key_values()
    assert float(values["stick_slip_severity"]) == pytest.approx(SSI, abs=2e-3)   # trapezoid on the sine
    assert values["stick_slip_period_s"] == "5" and values["torsional_regime"] == "stick-slip"
    (t_off, off), = feed_changes(speed, t[t >= 40.0], w[t >= 40.0])
    assert off is False and 40.0 + SETTINGS.hold_s < t_off < 40.0 + SETTINGS.window_s + SETTINGS.hold_s + 1.0
    assert speed.feed_message(torsional_state(200.0, 1.0, names=TORSIONAL_NAMES[:3]), 0.0) is None
    values = speed.key_values()
    assert values["dropped_stick_slip.field not in message"] == "1" and values["torsional_regime"] == "stable"
    assert speed.messages == len(t) + 1


def lateral_sample(t, f_hz, radius_m=2e-3, contact_force=5e3):
    """Midspan on a circle of ``radius_m`` at ``f_hz`` (> 0 forward); the lower stabilizer on a
    circle of the clearance (5 mm) in the same sense, pressed on the wall with ``contact_force``."""
    phase = 2.0 * np.pi * f_hz * t
    position = np.zeros(6)
    position[0:2] = radius_m * np.cos(phase), radius_m * np.sin(phase)
    position[4:6] = 5e-3 * np.cos(phase), 5e-3 * np.sin(phase)
    effort = np.zeros(6)
    effort[4:6] = contact_force * np.cos(phase), contact_force * np.sin(phase)
    return position, effort


def run_whirl(f_hz, contact_force=5e3, span_s=12.0, dt=0.005):
    monitor = LateralWhirl()
    updates = []
    for t in np.arange(0.0, span_s, dt):
        position, effort = lateral_sample(t, f_hz, contact_force=contact_force)
        u = monitor.feed_state(t, LATERAL_NAMES, position, position, effort)
        updates.append(u) if u else None
    return monitor, updates


@pytest.mark.parametrize("f_hz, word", [(1.3, "forward whirl"), (-7.9, "backward whirl")])
def test_whirl_of_circular_orbits_in_contact(f_hz, word):
    """A circle ``r e^{i 2 pi f t}`` has all its power at +f (forward) or -f (backward): the
    direction, share 1 (but for the taper's leakage: the window is not whole cycles), the
    frequency within a tenth of a bin (0.1 Hz over the 10 s window); the
    stabilizer always in contact: fraction 1, sustained, so the lateral regime is the whirl."""
    monitor, updates = run_whirl(f_hz)
    assert len(updates) == 10 and updates[0].t == pytest.approx(2.0, abs=0.01)   # min_span 2 s, then every 1 s
    u = updates[-1]
    assert u.midspan.direction == ("forward" if f_hz > 0 else "backward")
    assert u.midspan.frequency_hz == pytest.approx(f_hz, abs=0.1 / WhirlMonitorSettings().window_s)
    assert all(v.midspan.share > 0.998 and v.midspan.direction == u.midspan.direction for v in updates)
    assert u.stabilizer.contact_fraction == 1.0 and u.stabilizer.sustained_contact
    assert u.period_s == pytest.approx(1.0 / abs(f_hz), rel=0.01)
    values = monitor.key_values(chaotic=False)
    assert values["lateral_regime"] == word and values["whirl_direction"] == u.midspan.direction
    assert values["stabilizer_sustained_contact"] == "true" and values["whirl_status"] == "ok"
    assert monitor.key_values(chaotic=True)["lateral_regime"] == "chaotic lateral"


def test_whirl_without_contact_is_stable_and_bad_samples_are_counted():
    """The same forward orbit off the wall (no contact force): the direction is still forward,
    but the lateral regime is stable; wrong names, an old stamp and a gap are counted."""
    monitor, updates = run_whirl(1.3, contact_force=0.0)
    assert updates[-1].midspan.direction == "forward" and updates[-1].stabilizer.contact_fraction == 0.0
    assert monitor.key_values(chaotic=None)["lateral_regime"] == "stable"
    assert LateralWhirl().key_values(chaotic=None)["lateral_regime"] == "waiting"
    position, effort = lateral_sample(0.0, 1.3)
    assert monitor.feed_state(13.0, LATERAL_NAMES[:4], position[:4], position[:4], effort[:4]) is None
    assert monitor.feed_state(5.0, LATERAL_NAMES, position, position, effort) is None
    monitor.feed_state(20.0, LATERAL_NAMES, position, position, effort)        # 8 s after the last sample
    assert monitor.dropped == {"wrong_length": 1, "out_of_order": 1, "gap": 1}
    assert monitor.key_values(None)["dropped_whirl.gap"] == "1"
    with pytest.raises(ValueError, match="contact_threshold"):
        WhirlMonitorSettings(contact_threshold=0.0)


def test_whirl_of_a_thinned_stream_without_contact_forces():
    """Every third sample missing from 4 s on (the thinning under load: uneven spacing, resampled
    at the median interval) and no effort: the forward 1.3 Hz orbit is still found, and the
    contact is unknown (n/a), so the regime is stable."""
    monitor = LateralWhirl()
    t = np.arange(0.0, 8.0, 0.005)
    keep = (t < 4.0) | (np.arange(len(t)) % 3 != 0)
    updates = [u for u in (monitor.feed_state(ti, LATERAL_NAMES, p, p, ()) for ti, (p, _) in
                           ((ti, lateral_sample(ti, 1.3)) for ti in t[keep])) if u]
    assert len(updates) == 6 and all(u.midspan.direction == "forward" for u in updates)
    assert updates[-1].midspan.frequency_hz == pytest.approx(1.3, abs=0.05)     # 8 s window, 0.125 Hz bins
    values = monitor.key_values(chaotic=False)
    assert values["stabilizer_contact_fraction"] == "n/a" and values["lateral_regime"] == "stable"


#: A stick-slip cycle of the live system's shape (README, "Coupled behaviour": 30 rpm, 150 kN, a
#: cycle of about 12 s): stuck 6.5 s, slipping 5.5 s; while it slips the lower stabilizer rolls
#: backward on the wall at -2 Hz, while it sticks the string is still on the axis.
STICK_S, SLIP_S, CYCLE_S = 6.5, 5.5, 12.0
#: Lateral sample interval of the cycle runs [s] (50 Hz: the -2 Hz whirl is well resolved).
CYCLE_LATERAL_DT = 0.02


def _cycle_then_whirl(d, t_change, t_end, follow=True):
    """Feed ``d`` the cycle until ``t_change``, then steady rotation (the bit at 20 rad/s) with the
    stabilizer rolling on the wall throughout; the torsional state (every DT) reaches the whirl
    through Dysfunctions.feed_model_speed unless ``follow`` is False.  [(t, lateral word, window
    span [s])] at each update."""
    t_tors = np.arange(0.0, t_end, DT)
    w = np.where(t_tors < t_change, relaxation(t_tors, STICK_S, SLIP_S, 20.0), 20.0)
    words, j = [], 0
    for t in np.arange(0.0, t_end, CYCLE_LATERAL_DT):
        while follow and j < len(t_tors) and t_tors[j] <= t:
            d.feed_model_speed(torsional_state(t_tors[j], w[j]), 0.0)
            j += 1
        slipping = t >= t_change or np.mod(t, CYCLE_S) > STICK_S
        position, effort = lateral_sample(t, -2.0) if slipping else (np.zeros(6), np.zeros(6))
        if d.whirl.feed_state(t, LATERAL_NAMES, position, position, effort):
            words.append((t, d.whirl.regime(chaotic=False), d.whirl.window_s))
    return words


def _changes(words, after=-math.inf):
    """The (t, new word) of every change of word after ``after`` [s]."""
    return [(t, w) for (t, w, _), (_, before, _) in zip(words[1:], words) if w != before and t > after]


def test_whirl_word_is_steady_over_stick_slip_cycles_and_follows_a_change_of_motion():
    """The cycle above: the stabilizer is on the wall 5.5 / 12 = 0.458 of every whole cycle, below
    the 0.5 contact threshold, so the steady motion is ``stable``; a fixed 10 s window sees between
    3.5 and 5.5 s of slip (0.35 to 0.55), so without the torsional state and without a hold the
    word flips twice a cycle.  With the model's bit speed followed (the flag sets about 20 s in,
    the 12 s period once two cycles are in the stick-slip window) the window spans two whole cycles
    (24 s) and the word does not change once settled; when the bit turns steadily with the
    stabilizer rolling on the wall from 120 s, the word changes once, to backward whirl, within
    one 24 s window and the 10 s hold of the change."""
    bare = Dysfunctions(whirl=LateralWhirl(WhirlMonitorSettings(hold_s=0.0)))
    flips = _changes(_cycle_then_whirl(bare, 60.0, 60.0, follow=False))
    assert len(flips) >= 2 * 4 and {w for _, w in flips} == {"stable", "backward whirl"}
    d = Dysfunctions(SpeedStickSlip(MODEL_BIT_SPEED_FIELD), whirl=LateralWhirl())
    words = _cycle_then_whirl(d, 120.0, 170.0)
    settled = 40.0
    assert d.model_speed.flag is False and {t: w for t, w, _ in words}[settled] == "stable"
    assert {round(window, 6) for t, _, window in words if settled <= t < 120.0} == {2 * CYCLE_S}
    (t_change, word), = _changes(words, after=settled)
    assert word == "backward whirl" and 120.0 + 10.0 < t_change < 120.0 + 2 * CYCLE_S + 10.0 + 1.0
    assert d.whirl.key_values(chaotic=False)["whirl_window_s"] == "10"        # stick-slip over: window_s again


def test_whirl_parameters_reach_the_monitor_and_bad_values_are_named():
    """The node's whirl_* parameters at their defaults give the monitor's defaults; a value out of
    the settings' range is refused naming the parameter; a hold of 0 s reports a new word at once."""
    from drillstring_analysis.ros.analysis_parameters import WHIRL_SPECS, whirl_settings
    defaults = {spec.name: spec.default for spec in WHIRL_SPECS}
    assert whirl_settings(defaults) == WhirlMonitorSettings()
    assert whirl_settings(dict(defaults, whirl_hold_s=3.0)).hold_s == 3.0
    with pytest.raises(ValueError, match="^whirl_hold_s: "):
        whirl_settings(dict(defaults, whirl_hold_s=-1.0))
    with pytest.raises(ValueError, match="^whirl_stick_slip_cycles: "):
        whirl_settings(dict(defaults, whirl_stick_slip_cycles=0))


def _coupled_legs(kick, legs, rate_hz=50.0):
    """The coupled model at the field preset from start-up at 30 rpm, the collar's x moved by
    ``kick`` of the clearance; ``legs`` [(until [s], wob [N], rpm)]: per leg (t, lateral_state
    position, effort, torsional_state messages) as the sim node publishes them."""
    from drillstring_sim.model.presets import field_string
    from drillstring_sim.realtime import SimulationCore
    core = SimulationCore(field_string(friction_velocity="slip", wob_n=legs[0][1]), rpm=30.0, sample_rate_hz=rate_hz)
    z0 = core.state
    z0[0] += kick * core.cfg.clearance
    core.set_state(z0)
    for until, wob_n, rpm in legs:
        core.set_model(core.cfg.replace(wob_n=wob_n)) if wob_n != core.cfg.wob_n else None
        core.set_rpm(rpm) if rpm != core.target_rpm else None
        s = core.run_until(until)
        points = core.point_states(s)
        position = np.hstack([points[f"{p}_displacement"] for p in ("midspan", "upper_stabilizer", "lower_stabilizer")])
        effort = np.hstack([np.zeros((len(s), 2)), core.contact_forces(s).reshape(len(s), 4)])
        torsional = [SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=ns)),
                                     name=list(TORSIONAL_NAMES), position=list(a), velocity=list(w), effort=list(q))
                     for sec, ns, a, w, q in zip(*interface.split_stamps(s.t), *core.torsional_state(s))]
        yield s.t, position, effort, torsional


@pytest.mark.slow
@pytest.mark.chaotic
def test_lateral_word_of_the_coupled_model_is_steady_in_stick_slip_and_changes_with_the_motion():
    """Field preset, 30 rpm (the stick-slip demo's operating point, README "Coupled behaviour"):
    20 kN for 40 s (after the start-up the bit turns steadily and the lower stabilizer rolls on
    the wall in backward whirl), 150 kN until 400 s (stick-slip, a cycle of about 12 s, the
    stabilizer on the wall in the slip bursts only), then 60 rpm until 480 s (out of stick-slip:
    the coupled map).  The stick-slip motion is chaotic, so what is asserted is what holds for
    four starts 1e-9 of the clearance apart: backward whirl at 40 s; once the stick-slip has
    settled (the torsional flag set and, mostly, two cycles in the whirl's window: a cycle with
    two slips measures half the period, from 80 s) the word
    changes at most once until the rpm step, and it is backward whirl again at the end with the
    torsional regime stable.  (Measured: no change at all from 57 s, when it becomes stable, to
    the rpm step at any of the four; the 10 s window without a hold, fed the same samples, flips
    between stable and backward whirl 2 to 6 times from 200 s to 400 s.)"""
    legs = [(40.0, 20_000.0, 30.0), (400.0, 150_000.0, 30.0), (480.0, 150_000.0, 60.0)]
    for kick in (0.0, 1e-9, -1e-9, 2e-9):
        d = Dysfunctions(SpeedStickSlip(MODEL_BIT_SPEED_FIELD), whirl=LateralWhirl())
        words, flags = [], []
        for t, position, effort, torsional in _coupled_legs(kick, legs):
            for ti, p, e, msg in zip(t, position, effort, torsional):
                d.feed_model_speed(msg, 0.0)
                if d.whirl.feed_state(ti, LATERAL_NAMES, p, p, e):
                    words.append((ti, d.whirl.regime(chaotic=False), d.whirl.window_s))
                    flags.append((ti, d.model_speed.flag))
        at = {round(t): w for t, w, _ in words}
        assert at[40] == "backward whirl", (kick, _changes(words))
        assert all(f for t, f in flags if 80.0 <= t < 400.0), kick
        windows = [window for t, _, window in words if 80.0 <= t < 400.0]     # two whole cycles of about 12 s
        assert min(windows) >= WhirlMonitorSettings().window_s and np.median(windows) > 20.0, kick
        assert len([t for t, _ in _changes(words, after=80.0) if t < 400.0]) <= 1, (kick, _changes(words))
        assert at[479] == "backward whirl" and d.model_speed.flag is False, (kick, _changes(words))


def _speed_after(w_of_t, t_end=40.0):
    speed = SpeedStickSlip(MODEL_BIT_SPEED_FIELD)
    t = np.arange(0.0, t_end, DT)
    for ti in t:
        speed.feed_message(torsional_state(ti, w_of_t(ti)), 0.0)
    return speed


def test_model_and_measured_speed_agreement_on_diagnostics():
    """Same cycle on both: agree (same regime, equal severities); a steady measured speed
    against the model's cycle: disagree; a severity 0.3 apart with the same regime: disagree
    at the default tolerance 0.2, agree at 0.5; undecided: unknown."""
    cycle = _speed_after(lambda t: float(relaxation(t, 3.0, 2.0, 20.0)))
    same = _speed_after(lambda t: float(relaxation(t, 3.0, 2.0, 20.0)))
    steady = _speed_after(lambda t: MEAN)
    assert torsional_agreement(cycle, same, 0.2) == "agree"
    assert torsional_agreement(cycle, steady, 0.2) == "disagree"
    assert torsional_agreement(cycle, SpeedStickSlip(MODEL_BIT_SPEED_FIELD), 0.2) == "unknown"
    # a sinusoid of relative amplitude 0.3 (SSI 0.3, below off) against a steady speed (SSI 0): both stable
    wavy = _speed_after(lambda t: MEAN * (1.0 + 0.3 * math.sin(2.0 * math.pi * 0.5 * t)))
    assert wavy.flag is False and steady.flag is False
    assert torsional_agreement(wavy, steady, 0.2) == "disagree" and torsional_agreement(wavy, steady, 0.5) == "agree"
    level, message, values = dysfunction_status(Dysfunctions(cycle, steady, agreement_tol=0.2), DiagnosticLevel.OK,
                                                "waiting for the model and modal states", {"source": "both"}, None)
    assert values["torsional_agreement"] == "disagree" and values["torsional_agreement_tol"] == "0.2"
    assert values["torsional_regime"] == "stick-slip" and values["measured_torsional_regime"] == "stable"
    assert float(values["stick_slip_severity"]) == pytest.approx(SSI, abs=2e-3)
    assert float(values["measured_stick_slip_severity"]) == 0.0
    assert level == DiagnosticLevel.WARN and "; torsional: stick-slip" in message and "; measured torsional: stable" in message


def test_a_lateral_only_model_gets_no_torsional_keys():
    """No torsional state received: the status has no torsional keys (the lateral ones, waiting)."""
    d = Dysfunctions(SpeedStickSlip(MODEL_BIT_SPEED_FIELD), whirl=LateralWhirl())
    level, message, values = dysfunction_status(d, DiagnosticLevel.OK, "periodic", {"regime": "periodic"}, False)
    assert not any(k.startswith(("torsional", "stick")) for k in values) and d.published_speed is d.model_speed
    assert (level, message, values["lateral_regime"]) == (DiagnosticLevel.OK, "periodic", "waiting")


# --- the analysis node over DDS (full tier: each run is about 20-40 s of wall time) -----------------
NODE = ["-m", "drillstring_analysis.ros.analysis_node", "--ros-args", "-p", "diagnostics_period_s:=0.2",
        "-p", "forecast_worker:=none", "-p", "advice:=false"]
RIG_TOPIC = "/rig/joints"
LATERAL_DT, WHIRL_HZ, WHIRL_UNTIL_S = 0.025, 1.3, 12.0


def _joint_state(names, t, velocity, position=None, effort=()):
    from sensor_msgs.msg import JointState
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = interface.split_stamp(t)
    msg.name = list(names)
    msg.position = [float(v) for v in (position if position is not None else np.zeros(len(names)))]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


def _torsional_msg(t, bit_speed, names=TORSIONAL_NAMES):
    speeds = [MEAN, 0.9 * MEAN, 0.7 * MEAN, bit_speed][:len(names)]
    return _joint_state(names, t, speeds, effort=[1e4] * len(names))


def _publish_seconds(probe, proc, blocks, streams, severities):
    """Publish ``streams`` [(publisher, times, make_msg)] one second of sample time at a time,
    waiting after each for the node's severities to follow (its reader never overflows)."""
    for block in blocks:
        for pub, t, make in streams:
            for i in np.flatnonzero((t >= block) & (t < block + 1)):
                pub.publish(make(i))
                time.sleep(0.0005)
        assert probe.wait_for(lambda: len(severities) >= block - 11, 30, proc), (block, len(severities), proc.output())


def _outputs(probe):
    """Collect the stick-slip topics and /diagnostics; the torsional_state publisher."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool, Float64

    from drillstring_sim.ros.support import LATCHED_QOS, RELIABLE_STREAM_QOS
    return (probe.collect(interface.STICK_SLIP, Bool, LATCHED_QOS),
            probe.collect(interface.STICK_SLIP_SEVERITY, Float64, 1000),
            probe.collect(interface.DIAGNOSTICS, DiagnosticArray, 100),
            probe.node.create_publisher(JointState, interface.TORSIONAL_STATE, RELIABLE_STREAM_QOS))


def _stop(proc, rec):
    """SIGINT to the node, then the recorder once the last messages reached it; the node's log."""
    import signal

    from ros_helpers import stop
    time.sleep(1.0)
    assert stop(proc, signal.SIGINT)[0] == 0
    time.sleep(0.3)
    rc, seconds = stop(rec, signal.SIGINT)
    assert rc == 0 and seconds < 2.0, rec.output()
    return proc.output()


def _recorder(path):
    from ros_helpers import start
    return start(["-m", "drillstring_analysis.ros.recorder_node", "--ros-args", "-p", f"output:={path}",
                  "-p", "discovery_period_s:=0.1"])


@pytest.mark.slow
def test_node_model_path_publishes_the_bit_speed_severity_and_the_whirl_and_replays_exactly(tmp_path):
    """analysis_node (source:=model, the default) with a recorder: the test publishes a
    torsional_state whose ``bit`` speed is the relaxation cycle for 40 s then steady for 60 s,
    and for the first 12 s a lateral_state forward whirl (1.3 Hz) with the lower stabilizer on
    the wall.  /drillstring/stick_slip_severity carries SSI (1.963), the latched flag goes true
    then false, /diagnostics the torsional and lateral regimes; a torsional_state without
    ``bit`` is counted.  ``replay FILE`` (default source) reproduces every severity exactly, the
    flag changes at the sample times the node logged, and the lateral word it reported."""
    import re
    import subprocess
    import sys

    from sensor_msgs.msg import JointState

    from drillstring_analysis.recording import replay
    from drillstring_sim.ros.support import RELIABLE_STREAM_QOS
    from ros_helpers import REPO_ROOT, Probe, start
    from test_data_chaos_node import latest

    t, w = torsional_speed()
    t_lat = np.arange(0.0, WHIRL_UNTIL_S, LATERAL_DT)
    path = tmp_path / "model.mcap"
    with Probe() as probe, _recorder(path) as rec, start(NODE) as proc:
        flags, severities, diagnostics, torsional = _outputs(probe)
        lateral = probe.node.create_publisher(JointState, interface.LATERAL_STATE, RELIABLE_STREAM_QOS)
        subscribed = lambda: (torsional.get_subscription_count() >= 2 and lateral.get_subscription_count() >= 2  # noqa
                              and probe.node.count_subscribers(interface.STICK_SLIP_SEVERITY) >= 2
                              and probe.node.count_subscribers(interface.STICK_SLIP) >= 2)
        assert probe.wait_for(subscribed, 30, proc), proc.output() + rec.output()
        time.sleep(0.5)    # the recorder's subscriptions matched on its side too
        assert probe.wait_for(lambda: (latest(diagnostics)[0] or {}).get("lateral_regime") == "waiting", 20, proc)
        assert not any(k.startswith(("torsional", "stick")) for k in latest(diagnostics)[0])   # none received yet
        assert not severities and not flags                 # no torsional state, nothing on the stick-slip topics

        def lateral_msg(i):
            position, effort = lateral_sample(t_lat[i], WHIRL_HZ)
            return _joint_state(LATERAL_NAMES, t_lat[i], position, position=position, effort=effort)

        streams = [(torsional, t, lambda i: _torsional_msg(t[i], w[i])), (lateral, t_lat, lateral_msg)]
        _publish_seconds(probe, proc, range(40), streams, severities)
        assert probe.wait_for(lambda: flags and flags[-1].data is True, 30, proc), proc.output()
        assert probe.wait_for(lambda: severities and severities[-1].data == pytest.approx(SSI, abs=2e-3), 10, proc)
        assert probe.wait_for(lambda: (latest(diagnostics)[0] or {}).get("torsional_regime") == "stick-slip", 10, proc)
        values, status = latest(diagnostics)
        assert values["stick_slip_period_s"] == "5" and status.level >= bytes([1])
        assert values["lateral_regime"] == "forward whirl" and values["whirl_direction"] == "forward"
        assert float(values["whirl_frequency_hz"]) == pytest.approx(WHIRL_HZ, abs=0.01)
        assert values["stabilizer_sustained_contact"] == "true" and values["source"] == "model"
        _publish_seconds(probe, proc, range(40, 100), streams[:1], severities)
        assert probe.wait_for(lambda: flags and flags[-1].data is False, 30, proc), proc.output()
        torsional.publish(_torsional_msg(200.0, 1.0, names=TORSIONAL_NAMES[:3]))       # no bit joint
        assert probe.wait_for(lambda: (latest(diagnostics)[0] or {}).get(
            "dropped_stick_slip.field not in message") == "1", 10, proc), latest(diagnostics)[0]
        assert [f.data for f in flags] == [True, False] and all(math.isfinite(m.data) for m in severities)
        assert latest(diagnostics)[0]["torsional_regime"] == "stable"
        log = _stop(proc, rec)
    result = replay.replay(path, forecaster="none")
    ss = result.stick_slip
    assert [u.severity for u in ss.updates] == [m.data for m in severities]        # exactly: same samples, same class
    changes = [(round(u.t, 2), u.flag) for u in ss.changes()]
    logged = [(float(m.group(1)), m.group(2) == "stick-slip")
              for m in re.finditer(r"t = +([0-9.]+) s: torsional: (stick-slip|stable)", log)]
    assert changes == logged and [f for _, f in changes] == [True, False], log[-2000:]
    agreement = ss.agreement()
    assert agreement["aligned_at"] == 0 and agreement["equal"] == agreement["compared"] == len(severities)
    assert ss.speed.monitor.dropped == {"field not in message": 1}
    lateral = result.whirl.agreement()
    assert lateral["recorded_words"] == lateral["replayed_words"] == ["forward whirl"] and lateral["same_order"]
    n = len(severities)
    png = tmp_path / "model.png"
    proc = subprocess.run([sys.executable, "-m", "drillstring_analysis.recording.replay", str(path), "--no-forecast",
                           "--plot", str(png)], cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (f"stick-slip: replayed severity equals the recorded one in {n} of {n} updates (max difference 0; "
            f"{n} recorded from replayed update 0 of {n}); flag changes at the same sample times") in proc.stdout
    assert f"stick-slip path: {len(t)} speed samples of velocity[bit], {n} severities, 2 flag changes" in proc.stdout
    assert "but no /drillstring/torsional_state" not in proc.stdout
    assert "replayed forward whirl: the same words in the same order" in proc.stdout
    assert png.stat().st_size > 20_000


@pytest.mark.slow
def test_node_both_sources_report_disagreement_then_agreement(tmp_path):
    """source:=both, measured_kind:=speed: the model's bit speed is the relaxation cycle for 80 s;
    the measured speed (/rig/joints) is steady at its mean for 40 s, then the same cycle.  At
    40 s the two regimes differ (disagree); at 80 s both are stick-slip with equal severities
    (agree).  The stick-slip topics carry the model's severity only (never the measured 0).
    ``replay FILE --source both --kind speed`` gives the model's severities exactly and the same
    agreement words per model update."""
    from sensor_msgs.msg import JointState

    from drillstring_analysis.recording import replay
    from drillstring_sim.ros.support import RELIABLE_STREAM_QOS
    from ros_helpers import Probe, start
    from test_data_chaos_node import latest

    args = NODE + ["-p", "source:=both", "-p", f"measured_topic:={RIG_TOPIC}", "-p",
                   "measured_type:=sensor_msgs/JointState", "-p", "measured_field:=bit_speed",
                   "-p", "measured_kind:=speed"]
    t, w_model = torsional_speed(t_end=80.0, t_cycles=80.0)
    w_measured = np.where(t < 40.0, MEAN, w_model)
    path = tmp_path / "both.mcap"
    with Probe() as probe, _recorder(path) as rec, start(args) as proc:
        flags, severities, diagnostics, torsional = _outputs(probe)
        rig = probe.node.create_publisher(JointState, RIG_TOPIC, RELIABLE_STREAM_QOS)
        assert probe.wait_for(lambda: torsional.get_subscription_count() >= 2 and rig.get_subscription_count() >= 2
                              and probe.node.count_subscribers(interface.STICK_SLIP_SEVERITY) >= 2, 30, proc)
        time.sleep(0.5)    # the recorder's subscriptions matched on its side too
        streams = [(torsional, t, lambda i: _torsional_msg(t[i], w_model[i])),
                   (rig, t, lambda i: _joint_state(["top_speed", "bit_speed"], t[i], [0.0, 0.0],
                                                   position=[10.0, w_measured[i]]))]
        agreement = lambda: (latest(diagnostics)[0] or {}).get("torsional_agreement")  # noqa: E731
        _publish_seconds(probe, proc, range(40), streams, severities)
        assert probe.wait_for(lambda: agreement() == "disagree", 20, proc), latest(diagnostics)[0]
        values = latest(diagnostics)[0]
        assert (values["torsional_regime"], values["measured_torsional_regime"]) == ("stick-slip", "stable")
        assert float(values["measured_stick_slip_severity"]) == 0.0 and values["torsional_agreement_tol"] == "0.2"
        _publish_seconds(probe, proc, range(40, 80), streams, severities)
        assert probe.wait_for(lambda: agreement() == "agree", 30, proc), latest(diagnostics)[0]
        values = latest(diagnostics)[0]
        assert values["measured_torsional_regime"] == "stick-slip" and values["source"] == "both"
        assert values["stick_slip_severity"] == values["measured_stick_slip_severity"]     # the same samples
        assert [f.data for f in flags] == [True] and min(m.data for m in severities) > 1.0
        _stop(proc, rec)
    spec = replay.parse_measured([], RIG_TOPIC, "bit_speed", "speed")
    result = replay.replay(path, forecaster="none", source="both", measured=spec)
    assert [u.severity for u in result.stick_slip.updates] == [m.data for m in severities]
    words = [(round(a["t"]), a["agreement"]) for a in result.torsional_agreement()]
    assert dict(words)[39] == "disagree" and words[-1][1] == "agree"
    assert {w for _, w in words} == {"unknown", "disagree", "agree"}
    counts = {k: sum(w == k for _, w in words) for k in ("agree", "disagree", "unknown")}
    out = io.StringIO()
    replay.print_report(result, path, out=out)
    assert (f"torsional agreement (model bit speed vs measured bit_speed, tolerance 0.2): {counts['agree']} agree, "
            f"{counts['disagree']} disagree, {counts['unknown']} unknown of {len(words)} model updates") in out.getvalue()


@pytest.mark.slow
@pytest.mark.chaotic
def test_bringup_at_the_field_preset_a_wob_step_starts_stick_slip():
    """bringup (sim + analysis) at the field preset, 30 rpm, 20 kN, 4x real time: the start-up's
    sticks die out (test_sim_coupled), so the stick-slip flag decides false (after a true
    while the start-up's sticks are in the window, or at once); ``wob_n``
    stepped to 150 kN through the parameter service (as ``ros2 param set``) starts stick-slip
    and the flag sets, with the severity above the on-threshold and a cycle period.  Before the
    step the lateral regime is the coupled map's at 30 rpm (README, "Coupled behaviour"): backward
    whirl at about -2.1 Hz with the lower stabilizer on the wall.  What is asserted is the regime
    (flag order, thresholds, the whirl's sign and frequency to 0.2 Hz), not the orbit's bits."""
    from rclpy.parameter import Parameter

    from ros_helpers import Probe, start
    from test_data_chaos_node import latest

    args = ["-m", "drillstring_analysis.ros.bringup", "--ros-args", "-p", "preset:=field", "-p", "rpm:=30.0",
            "-p", "wob_n:=20000.0", "-p", "real_time_factor:=4.0", "-p", "record:=false",
            "-p", "forecast_worker:=none", "-p", "advice:=false", "-p", "diagnostics_period_s:=0.5"]
    with start(args) as proc, Probe() as probe:
        flags, severities, diagnostics, _ = _outputs(probe)
        regime = lambda: (latest(diagnostics)[0] or {}).get("torsional_regime")  # noqa: E731
        assert probe.wait_for(lambda: flags and flags[-1].data is False and regime() == "stable", 120, proc), \
            proc.output()[-3000:]
        values = latest(diagnostics)[0]
        assert float(values["stick_slip_severity"]) < SETTINGS.off_threshold
        # the coupled map at 30 rpm: the lower stabilizer rolls on the wall in backward whirl at about -2.1 Hz
        assert values["lateral_regime"] == "backward whirl" and values["stabilizer_sustained_contact"] == "true"
        assert float(values["whirl_frequency_hz"]) == pytest.approx(-2.1, abs=0.2), values
        before = [f.data for f in flags]
        result = probe.set_parameters("drillstring_sim", [Parameter("wob_n", value=150_000.0)])[0]
        assert result.successful, result.reason
        n = len(severities)
        assert probe.wait_for(lambda: flags and flags[-1].data is True, 120, proc), proc.output()[-3000:]
        assert before in ([False], [True, False]) and [f.data for f in flags[len(before):]] == [True], before
        assert max(m.data for m in severities[n:]) > SETTINGS.on_threshold
        # the period once two whole cycles are in the 30 s window
        assert probe.wait_for(lambda: (latest(diagnostics)[0] or {}).get("stick_slip_period_s", "n/a") != "n/a"
                              and regime() == "stick-slip", 60, proc), latest(diagnostics)[0]
        values = latest(diagnostics)[0]
        assert 1.0 < float(values["stick_slip_period_s"]) < 15.0, values
        assert values["lateral_regime"] in ("stable", "forward whirl", "backward whirl", "chaotic lateral"), values
