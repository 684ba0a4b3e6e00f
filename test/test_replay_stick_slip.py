"""replay --source measured --kind speed: a recording of the live analysis node's stick-slip
monitor replays to the severities and flag changes the node published.

The run: ``mcap_recorder`` (twice: every topic, and only the speed topic) and ``analysis_node
source:=measured measured_kind:=speed`` over DDS while the test publishes a stamped JointState bit
speed: 40 s of the relaxation cycle of ``test_stick_slip`` (stuck 3 s, a half-sine pulse of 20
over 2 s: SSI = pi T / (4 T_p) = 1.963), then 60 s of steady rotation at its mean.  Both
recorders are subscribed before the first sample, so the recording holds the node's first
sample (the prefix rule of ``test_replay``) and its update instants are the replay's.  The test
sends a second of samples at a time and waits for the severities to follow: a node that falls
more than its reader's depth (100 samples) behind loses samples, and then publishes what a replay
of every sample does not reproduce (seen once here with an unpaced stream: one severity of 90
differed; the replay gives what the node would have given with the capacity, README "Under load").

Severities are compared exactly: the replay feeds the same samples (header stamps and CDR
doubles, decoded by the same deserializer) in the same order to the node's own class, so the
same floating-point operations run on the same inputs in the same numpy; a Float64 carries the
double unchanged.  The flag changes are compared at their sample times, which the node also logs
(``t = 20.00 s: torsional: stick-slip ...``): an independent record of when it changed.
"""
import csv
import math
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from drillstring_sim import interface

from drillstring_analysis.recording import replay
from drillstring_analysis.recording.replay.stick_slip import agreement_lines

pytest.importorskip('rclpy')
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool, Float64  # noqa: E402

from drillstring_sim.ros.support import LATCHED_QOS, RELIABLE_STREAM_QOS  # noqa: E402
from ros_helpers import REPO_ROOT, Probe, start, stop  # noqa: E402
from test_stick_slip import relaxation  # noqa: E402

#: Nodes over DDS for about 15 s of wall time: the full tier.
pytestmark = pytest.mark.slow

SPEED_TOPIC, FIELD = '/rig/joints', 'bit_speed'
DT, T_CYCLES, T_END = 0.05, 40.0, 100.0
SSI = np.pi * 5.0 / 8.0         # pi T / (4 T_p), T = 5 s, T_p = 2 s
MEAN = 2.0 * 20.0 * 2.0 / (np.pi * 5.0)


def _speed():
    t = np.arange(0.0, T_END, DT)
    return t, np.where(t < T_CYCLES, relaxation(t, 3.0, 2.0, 20.0), MEAN)


def _joint_msg(t, value):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = interface.split_stamp(t)
    msg.name, msg.position = ['top_speed', FIELD], [10.0, float(value)]
    return msg


def _recorder(path, *params):
    args = ['-m', 'drillstring_analysis.ros.recorder_node', '--ros-args', '-p', f'output:={path}',
            '-p', 'discovery_period_s:=0.1']
    return start(args + [a for p in params for a in ('-p', p)])


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    """The files (every topic; the speed topic only), the severities and flags a subscriber got,
    and the node's log."""
    out = tmp_path_factory.mktemp('stick_slip')
    full, speed_only = out / 'full.mcap', out / 'speed_only.mcap'
    node = ['-m', 'drillstring_analysis.ros.analysis_node', '--ros-args', '-p', 'source:=measured',
            '-p', f'measured_topic:={SPEED_TOPIC}', '-p', 'measured_type:=sensor_msgs/JointState',
            '-p', f'measured_field:={FIELD}', '-p', 'measured_kind:=speed', '-p', 'forecast_worker:=none',
            '-p', 'advice:=false']
    t, w = _speed()
    with Probe('rig') as probe, _recorder(full) as rec, _recorder(speed_only, f"topics:=['{SPEED_TOPIC}']") as rec2, \
            start(node) as ana:
        flags = probe.collect(interface.STICK_SLIP, Bool, LATCHED_QOS)
        severities = probe.collect(interface.STICK_SLIP_SEVERITY, Float64, 1000)
        pub = probe.node.create_publisher(JointState, SPEED_TOPIC, RELIABLE_STREAM_QOS)
        subscribed = lambda: (pub.get_subscription_count() >= 3   # noqa: E731 - node and both recorders
                              and probe.node.count_subscribers(interface.STICK_SLIP_SEVERITY) >= 2
                              and probe.node.count_subscribers(interface.STICK_SLIP) >= 2)
        assert probe.wait_for(subscribed, 30, ana), ana.output() + rec.output()
        time.sleep(0.5)    # the recorder's subscriptions matched on its side too
        for block in range(int(round(T_END))):      # a second of samples at a time
            for i in range(int(round(block / DT)), int(round((block + 1) / DT))):
                pub.publish(_joint_msg(t[i], w[i]))
                time.sleep(0.001)
            # the severities lag at most a second: the node's reader (depth 100) never overflows
            assert probe.wait_for(lambda: len(severities) >= block - 10, 30, ana), (block, len(severities))
        n_updates = int((T_END - DT - 10.0) / 1.0)    # ready from min_span_s = 10 s, one per second
        assert probe.wait_for(lambda: len(severities) >= n_updates and flags and flags[-1].data is False, 30, ana), \
            (len(severities), [f.data for f in flags], ana.output())
        time.sleep(1.0)    # the last messages reach the recorders
        assert stop(ana, signal.SIGINT)[0] == 0
        time.sleep(0.3)
        for r in (rec, rec2):
            rc, seconds = stop(r, signal.SIGINT)
            assert rc == 0 and seconds < 2.0, r.output()
        log = ana.output()
    return {'full': full, 'speed_only': speed_only, 'severities': [m.data for m in severities],
            'flags': [f.data for f in flags], 'log': log}


def _decoded(path, topic):
    """The messages of ``topic`` as the independent mcap-ros2-support decoder reads them."""
    with open(path, 'rb') as f:
        return [(m.log_time, d) for _, c, m, d in make_reader(f, decoder_factories=[DecoderFactory()])
                .iter_decoded_messages() if c.topic == topic]


def _speed_replay(path, **kwargs):
    return replay.replay(path, source='measured', measured=replay.parse_measured([], SPEED_TOPIC, FIELD, 'speed'),
                         forecaster='none', **kwargs)


def test_replay_gives_the_published_severities_and_flag_changes(live_run):
    path = live_run['full']
    recorded_severities = [d.data for _, d in _decoded(path, interface.STICK_SLIP_SEVERITY)]
    speeds = _decoded(path, SPEED_TOPIC)
    t, w = _speed()
    assert [d.position[1] for _, d in speeds] == list(w)          # every sample, in order
    assert recorded_severities == live_run['severities']            # the recorder missed none either
    result = _speed_replay(path)
    ss = result.stick_slip
    assert [u.severity for u in ss.updates] == recorded_severities   # exactly (module docstring)
    assert max(abs(u.severity - SSI) for u in ss.updates if 20.0 <= u.t <= T_CYCLES) < 5e-3
    assert all(u.severity == 0.0 for u in ss.updates if u.t > T_CYCLES + 30.0)   # steady rotation
    changes = [(round(u.t, 2), u.flag) for u in ss.changes()]
    assert [f for _, f in changes] == live_run['flags'] == [True, False]
    logged = [(float(m.group(1)), m.group(2) == 'stick-slip')
              for m in re.finditer(r't = +([0-9.]+) s: torsional: (stick-slip|stable)', live_run['log'])]
    assert changes == logged, live_run['log'][-2000:]
    agreement = result.summary()['stick_slip_agreement']
    assert agreement['aligned_at'] == 0 and agreement['equal'] == agreement['compared'] == len(recorded_severities)
    assert [(c['t'], c['flag']) for c in agreement['recorded_changes']] == \
        [(u.t, u.flag) for u in ss.changes()]
    assert [u.regime for u in ss.updates if u.changed] == ['stick-slip', 'stable']
    assert {u.regime for u in ss.updates if u.t < changes[0][0]} == {'waiting'}


def test_cli_prints_the_agreement_and_writes_csv_and_plot(live_run, tmp_path):
    png, tables = tmp_path / 'r.png', tmp_path / 'csv'
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.recording.replay', str(live_run['full']),
                           '--source', 'measured', '--topic', SPEED_TOPIC, '--field', FIELD, '--kind', 'speed',
                           '--plot', str(png), '--csv', str(tables)],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    n = len(live_run['severities'])
    assert (f'stick-slip: replayed severity equals the recorded one in {n} of {n} updates (max difference 0; '
            f'{n} recorded from replayed update 0 of {n}); flag changes at the same sample times') in proc.stdout
    assert re.search(r'stick-slip severity 1\.96\d .* flag -> true', proc.stdout)
    history = _csv_column(tables / 'replay_stick_slip_history.csv', 'severity')
    assert history == live_run['severities']   # a float's str round-trips
    assert _csv_column(tables / 'replay_stick_slip_speed.csv', 'speed') == list(_speed()[1])
    assert png.stat().st_size > 20_000


def test_recording_without_the_severity_topic_replays_and_says_so(live_run):
    messages = {c.topic for c in _summary_channels(live_run['speed_only'])}
    assert messages == {SPEED_TOPIC}
    result = _speed_replay(live_run['speed_only'])
    full = _speed_replay(live_run['full'])
    assert [u.severity for u in result.stick_slip.updates] == [u.severity for u in full.stick_slip.updates]
    agreement = result.stick_slip.agreement()
    assert agreement['recorded_severities'] == 0 and agreement['aligned_at'] is None
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.recording.replay', str(live_run['speed_only']),
                           '--source', 'measured', '--topic', SPEED_TOPIC, '--field', FIELD, '--kind', 'speed'],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (f'stick-slip: no {interface.STICK_SLIP_SEVERITY} in the file: nothing to compare '
            f'({len(full.stick_slip.updates)} severities replayed)') in proc.stdout
    assert math.isfinite(max(u.severity for u in result.stick_slip.updates))


def _csv_column(path, name):
    with open(path, newline='') as f:
        return [float(row[name]) for row in csv.DictReader(f)]


def _summary_channels(path):
    with open(path, 'rb') as f:
        return list(make_reader(f).get_summary().channels.values())


def test_kind_speed_needs_a_measured_source_and_a_known_kind():
    proc = subprocess.run([sys.executable, '-m', 'drillstring_analysis.recording.replay', __file__, '--kind', 'speed'],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and '--kind speed: a measured speed; give --source measured or both' in proc.stderr
    with pytest.raises(ValueError, match='--kind: one of signal, speed'):
        replay.parse_measured([], SPEED_TOPIC, FIELD, 'torque')


def test_agreement_aligns_a_late_recording_and_counts_a_differing_severity(tmp_path):
    """A file written here as the node would have published into it, but with the recorder
    subscribed to the severity five updates late and one severity changed (a node that lost
    samples): aligned at update 5, one of the compared values differs by the change, and each
    recorded flag lands on the sample time of the update it followed."""
    from rclpy.serialization import serialize_message

    from drillstring_analysis.live.stick_slip_monitor import SpeedStickSlip
    from drillstring_analysis.recording.mcap import BagWriter, qos_dict
    t, w = _speed()
    node, path, published = SpeedStickSlip(FIELD), tmp_path / 'late.mcap', 0
    with BagWriter(path) as bag:
        for topic, kind in ((SPEED_TOPIC, 'sensor_msgs/msg/JointState'), (interface.STICK_SLIP_SEVERITY,
                            'std_msgs/msg/Float64'), (interface.STICK_SLIP, 'std_msgs/msg/Bool')):
            bag.add_topic(topic, kind, [qos_dict('unknown', 0, 'reliable', 'volatile')])
        for i in range(len(t)):
            msg, log_ns = _joint_msg(t[i], w[i]), 10**9 + i * 50_000_000
            bag.write(SPEED_TOPIC, serialize_message(msg), log_ns)
            update = node.feed_message(msg, 0.0)
            if update is None or not update.estimate.ready:
                continue
            value = update.estimate.severity + (0.25 if published == 30 else 0.0)
            if published >= 5:
                bag.write(interface.STICK_SLIP_SEVERITY, serialize_message(Float64(data=value)), log_ns + 1000)
            if update.changed:
                bag.write(interface.STICK_SLIP, serialize_message(Bool(data=update.flag)), log_ns + 2000)
            published += 1
    result = _speed_replay(path)
    a = result.stick_slip.agreement()
    assert (a['aligned_at'], a['compared'], a['equal'], a['replayed_severities']) == (5, published - 5, published - 6,
                                                                                       published)
    assert a['max_difference'] == pytest.approx(0.25, rel=1e-12)
    assert [(c['t'], c['flag']) for c in a['recorded_changes']] == [(c['t'], c['flag']) for c in a['replayed_changes']]
    assert [c['flag'] for c in a['replayed_changes']] == [True, False]
    lines = agreement_lines(a)
    assert lines == [f'stick-slip: replayed severity equals the recorded one in {published - 6} of {published - 5} '
                     f'updates (max difference 0.25; {published - 5} recorded from replayed update 5 of {published}); '
                     'flag changes at the same sample times']
