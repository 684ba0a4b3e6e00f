"""mcap_recorder over DDS: publishers of our own, the recorder in a subprocess, the file read back
with the independent mcap_ros2 decoder."""
import signal
import time

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from drillstring_sim import interface

from drillstring_analysis.recording.mcap import ReadReport, read_messages

pytest.importorskip('rclpy')
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, String  # noqa: E402

from ros_helpers import Probe, start, stop  # noqa: E402

#: Every test here starts node processes over DDS (seconds each): the full tier.
pytestmark = pytest.mark.slow
from test_mcap_io import small_filesystem  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def recorder(output, *params):
    args = ['-m', 'drillstring_analysis.ros.recorder_node', '--ros-args', '-p', f'output:={output}',
            '-p', 'discovery_period_s:=0.2']
    for p in params:
        args += ['-p', p]
    return start(args)


def joint_state(i):
    msg = JointState(name=['mode_1', 'spindle'], position=[1e-3 * i, 0.1 * i], velocity=[0.0, 4.7])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + i // 200, (i % 200) * 5_000_000
    return msg


def wait_subscribed(probe, publishers, proc, timeout=20):
    assert probe.wait_for(lambda: all(p.get_subscription_count() > 0 for p in publishers), timeout, proc), \
        'the recorder did not subscribe:\n' + proc.output()


def test_records_every_topic_and_every_message_decodes(tmp_path):
    out = tmp_path / 'run.mcap'
    with Probe('rig_monitor') as probe:
        model = probe.node.create_publisher(String, interface.MODEL, LATCHED)
        model.publish(String(data='{"modes": 4}'))   # before the recorder exists: latched
        states = probe.node.create_publisher(JointState, interface.MODAL_STATE, RELIABLE)
        clock = probe.node.create_publisher(Clock, interface.CLOCK, RELIABLE)
        hookload = probe.node.create_publisher(Float64, '/rig/hookload', BEST_EFFORT)
        with recorder(out) as proc:
            wait_subscribed(probe, [model, states, clock, hookload], proc)
            for i in range(600):
                states.publish(joint_state(i))
                c = Clock()
                c.clock.sec, c.clock.nanosec = 100 + i // 200, (i % 200) * 5_000_000
                clock.publish(c)
                if i % 10 == 0:
                    hookload.publish(Float64(data=1.2e6 + i))
                time.sleep(0.002)
            time.sleep(1.0)
            rc, seconds = stop(proc, signal.SIGINT)
            assert rc == 0 and seconds < 2.0, proc.output()

    with open(out, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        assert all(c.schema_id in summary.schemas for c in channels.values())
        counts, last = {}, {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            last[channel.topic] = (message, decoded)
    # the graph's own topics are there too
    assert {'/rosout', '/parameter_events', interface.DIAGNOSTICS} <= set(channels)
    assert counts[interface.MODEL] == 1 and last[interface.MODEL][1].data == '{"modes": 4}'
    assert counts[interface.MODAL_STATE] == 600 and counts[interface.CLOCK] == 600
    assert counts['/rig/hookload'] == 60   # best effort, but on loopback at 50 Hz
    message, state = last[interface.MODAL_STATE]
    assert list(state.position) == pytest.approx([0.599, 59.9])
    assert message.publish_time == 102 * 10**9 + 199 * 5_000_000   # header stamp
    qos = yaml.safe_load(channels[interface.MODEL].metadata['offered_qos_profiles'])
    assert [q['durability'] for q in qos] == ['transient_local']
    assert yaml.safe_load(channels['/rig/hookload'].metadata['offered_qos_profiles'])[0]['reliability'] \
        == 'best_effort'
    assert channels[interface.MODAL_STATE].metadata['topic_type_hash'].startswith('RIHS01_')
    with open(out, 'rb') as f:   # the last rosbag2 record: rewritten at close
        record = [m for m in make_reader(f).iter_metadata() if m.name == 'rosbag2'][-1]
    metadata = yaml.safe_load(record.metadata['serialized_metadata'])
    per_topic = {t['topic_metadata']['name']: t['message_count'] for t in metadata['topics_with_message_count']}
    assert per_topic[interface.MODAL_STATE] == 600 and metadata['message_count'] == sum(counts.values())


def test_chosen_topics_and_exclude_regex_sigterm(tmp_path):
    out = tmp_path / 'some.mcap'
    with Probe('pubs') as probe:
        pubs = {name: probe.node.create_publisher(Float64, name, RELIABLE)
                for name in ('/drillstring/a', '/drillstring/b', '/other')}
        with recorder(out, "topics:=['/drillstring/a', '/drillstring/b', '/other']",
                      'exclude_regex:=^/drillstring/b$') as proc:
            wait_subscribed(probe, [pubs['/drillstring/a'], pubs['/other']], proc)
            for i in range(50):
                for pub in pubs.values():
                    pub.publish(Float64(data=float(i)))
            time.sleep(1.0)
            rc, seconds = stop(proc, signal.SIGTERM)
            assert rc == 0 and seconds < 2.0, proc.output()
            assert pubs['/drillstring/b'].get_subscription_count() == 0
    report = ReadReport()
    topics = [m.topic for m in read_messages(out, report)]
    assert report.complete
    assert topics.count('/drillstring/a') == 50 and topics.count('/other') == 50
    assert set(topics) == {'/drillstring/a', '/other'}


def test_sigkill_leaves_a_file_readable_to_within_a_second(tmp_path):
    out = tmp_path / 'killed.mcap'
    with Probe('pub') as probe:
        states = probe.node.create_publisher(JointState, interface.MODAL_STATE, RELIABLE)
        with recorder(out, 'flush_period_s:=1.0') as proc:
            wait_subscribed(probe, [states], proc)
            sent = []
            t_end = time.time() + 3.5
            i = 0
            while time.time() < t_end:
                states.publish(joint_state(i))
                sent.append(time.time_ns())
                i += 1
                time.sleep(0.005)
            proc.popen.send_signal(signal.SIGKILL)
            killed_at = time.time_ns()
            proc.popen.wait(5)
    report = ReadReport()
    messages = [m for m in read_messages(out, report) if m.topic == interface.MODAL_STATE]
    assert not report.complete and report.skipped_chunks == 0
    assert len(messages) > 200
    # a gap-free prefix of what was published, ending at most 1 s before the kill
    positions = [m.data for m in messages]
    assert len(set(positions)) == len(positions)
    assert killed_at - messages[-1].log_time_ns <= 1_000_000_000, \
        f'{(killed_at - messages[-1].log_time_ns) / 1e9:.3f} s lost'
    assert all(b.log_time_ns >= a.log_time_ns for a, b in zip(messages, messages[1:]))


def _diagnostics_error(probe):
    statuses = probe.collect(interface.DIAGNOSTICS, DiagnosticArray)

    def errors():
        return [s for a in statuses for s in a.status
                if s.name == 'drillstring_recorder: recording' and s.level == DiagnosticStatus.ERROR]
    return errors


def test_unwritable_path_is_reported_and_exits_nonzero(tmp_path):
    blocker = tmp_path / 'not_a_directory'
    blocker.write_text('')
    with Probe('monitor') as probe:
        errors = _diagnostics_error(probe)
        with recorder(blocker / 'run.mcap') as proc:
            proc.popen.wait(20)
            assert proc.popen.returncode == 1, proc.output()
            assert 'cannot open' in proc.output() and 'Traceback' not in proc.output()
        assert probe.wait_for(lambda: errors(), 5)
        assert 'cannot open' in errors()[0].message


def test_disk_full_is_reported_exits_nonzero_and_the_file_stays_readable(tmp_path):
    with small_filesystem(tmp_path / 'small', '400k') as mnt:
        with Probe('monitor') as probe:
            errors = _diagnostics_error(probe)
            states = probe.node.create_publisher(JointState, interface.MODAL_STATE, RELIABLE)
            with recorder(mnt / 'run.mcap', 'compression:=none', 'flush_period_s:=0.2') as proc:
                wait_subscribed(probe, [states], proc)
                i = 0
                while proc.running() and i < 20000:
                    msg = joint_state(i)
                    msg.position = [float(i)] * 200     # ~1.6 kB per message
                    states.publish(msg)
                    i += 1
                    time.sleep(0.001)
                proc.popen.wait(10)
                assert proc.popen.returncode == 1, proc.output()
                assert 'disk full' in proc.output() and 'Traceback' not in proc.output()
            assert probe.wait_for(lambda: errors(), 5)
            assert 'disk full' in errors()[0].message
        report = ReadReport()
        n = sum(1 for m in read_messages(mnt / 'run.mcap', report) if m.topic == interface.MODAL_STATE)
        assert n > 50 and not report.complete


def test_a_signal_during_start_up_still_completes_the_file(tmp_path, monkeypatch):
    """bringup builds the recorder while SIGINT may arrive: a KeyboardInterrupt raised inside
    the constructor, after the file was opened, closes the file with its summary."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from drillstring_analysis.ros import recorder_node as mcap_recorder

    def interrupted(self):
        raise KeyboardInterrupt
    monkeypatch.setattr(mcap_recorder.McapRecorder, '_discover', interrupted)
    context = Context()
    rclpy.init(context=context, args=[])
    output = tmp_path / 'start.mcap'
    try:
        with pytest.raises(KeyboardInterrupt):
            mcap_recorder.McapRecorder(context=context, parameter_overrides=[Parameter('output', value=str(output))])
    finally:
        rclpy.try_shutdown(context=context)
    report = ReadReport()
    list(read_messages(output, report))
    assert report.complete and not report.problems, report.problems
