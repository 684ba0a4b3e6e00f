"""recording.mcap: rosbag2 layout checked with the independent mcap / mcap_ros2 readers, crash tolerance."""
import contextlib
import errno
import io
import os
import shutil
import subprocess

import pytest
import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from drillstring_sim import interface

from drillstring_analysis.recording.mcap import (BagWriter, ReadReport, RecordingError, package_share, qos_dict,
                                                 qos_for_offers, read_messages)

rclpy_serialization = pytest.importorskip('rclpy.serialization')
from builtin_interfaces.msg import Time  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

RELIABLE_LATCHED = qos_dict('unknown', 0, 'reliable', 'transient_local',
                            deadline_ns=2**63 - 1, lifespan_ns=2**63 - 1, liveliness_lease_ns=2**63 - 1)
T0 = 1_700_000_000_000_000_000


def joint_state(i):
    msg = JointState()
    msg.header.stamp = Time(sec=10 + i // 200, nanosec=(i % 200) * 5_000_000)
    msg.name = ['mode_1', 'mode_2']
    msg.position = [0.001 * i, -0.002 * i]
    msg.velocity = [0.5, 0.25 * i]
    return rclpy_serialization.serialize_message(msg)


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def write_sample(path, n=50, **kw):
    with BagWriter(path, **kw) as w:
        w.add_topic(interface.MODAL_STATE, 'sensor_msgs/msg/JointState', [RELIABLE_LATCHED], 'RIHS01_ab')
        w.add_topic(interface.MODEL, 'std_msgs/msg/String', [RELIABLE_LATCHED])
        w.write(interface.MODEL, rclpy_serialization.serialize_message(String(data='{"modes": 2}')), T0)
        for i in range(n):
            w.write(interface.MODAL_STATE, joint_state(i), T0 + (i + 1) * 1_000_000)
    return w


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_independent_reader_decodes_every_message(tmp_path, compression):
    path = tmp_path / 'a.mcap'
    write_sample(path, compression=compression)
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert all(c.schema_id in summary.schemas for c in summary.channels.values())
        assert all(c.message_encoding == 'cdr' for c in summary.channels.values())
        decoded = list(reader.iter_decoded_messages())
    counts = {}
    for schema, channel, message, ros_msg in decoded:
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts == {interface.MODEL: 1, interface.MODAL_STATE: 50}
    last = [d for d in decoded if d[1].topic == interface.MODAL_STATE][-1]
    assert list(last[3].position) == pytest.approx([0.049, -0.098])
    assert last[3].name == ['mode_1', 'mode_2']
    # publish time = header stamp (10 s + 49 * 5 ms), log time = receive time
    assert last[2].publish_time == 10 * 10**9 + 49 * 5_000_000
    assert last[2].log_time == T0 + 50 * 1_000_000


def test_schema_text_matches_rosbag2_layout(tmp_path):
    path = tmp_path / 'a.mcap'
    write_sample(path, n=1)
    with open(path, 'rb') as f:
        schemas = {s.name: s for s in make_reader(f).get_summary().schemas.values()}
    assert set(schemas) == {'sensor_msgs/msg/JointState', 'std_msgs/msg/String'}
    js = schemas['sensor_msgs/msg/JointState']
    assert js.encoding == 'ros2msg'
    text = js.data.decode()
    share = package_share('sensor_msgs')
    own, *nested = text.split('\n' + '=' * 80 + '\n')
    assert own == (share / 'msg' / 'JointState.msg').read_text()
    assert [n.splitlines()[0] for n in nested] == ['MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    header_text = (package_share('std_msgs') / 'msg' / 'Header.msg').read_text()
    assert nested[0] == 'MSG: std_msgs/Header\n' + header_text


def test_channel_and_bag_metadata_are_rosbag2_yaml(tmp_path):
    path = tmp_path / 'run.mcap'
    write_sample(path)
    with open(path, 'rb') as f:
        reader = make_reader(f)
        channel = next(c for c in reader.get_summary().channels.values()
                       if c.topic == interface.MODAL_STATE)
        records = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
    qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
    assert qos[0]['reliability'] == 'reliable' and qos[0]['durability'] == 'transient_local'
    assert qos[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    assert channel.metadata['topic_type_hash'] == 'RIHS01_ab'
    assert len(records) == 2  # written at open, rewritten at close
    opened, closed = (yaml.safe_load(r.metadata['serialized_metadata']) for r in records)
    assert opened['message_count'] == 0 and opened['topics_with_message_count'] == []
    assert closed['version'] == 9 and closed['storage_identifier'] == 'mcap'
    assert closed['message_count'] == 51
    assert closed['starting_time'] == {'nanoseconds_since_epoch': T0}
    assert closed['duration'] == {'nanoseconds': 50 * 1_000_000}
    topics = {t['topic_metadata']['name']: t for t in closed['topics_with_message_count']}
    assert topics[interface.MODAL_STATE]['message_count'] == 50
    meta = topics[interface.MODAL_STATE]['topic_metadata']
    assert meta['type'] == 'sensor_msgs/msg/JointState' and meta['serialization_format'] == 'cdr'
    assert meta['offered_qos_profiles'][0]['durability'] == 'transient_local'
    assert meta['type_description_hash'] == 'RIHS01_ab'
    assert closed['relative_file_paths'] == ['run.mcap']


def test_qos_for_offers_is_what_every_publisher_can_serve():
    """rosbag2's adapt_request_to_offers, used by the recorder (discovered offers) and the
    player (recorded offers): one best-effort or volatile offer decides for all."""
    best_effort = qos_dict('keep_last', 10, 'best_effort', 'volatile')
    both = qos_for_offers([RELIABLE_LATCHED, RELIABLE_LATCHED], 7)
    assert (both.reliability, both.durability, both.history, both.depth) == \
        ('reliable', 'transient_local', 'keep_last', 7)
    mixed = qos_for_offers([RELIABLE_LATCHED, best_effort], 7)
    assert (mixed.reliability, mixed.durability) == ('best_effort', 'volatile')
    assert qos_for_offers([RELIABLE_LATCHED, qos_dict('keep_all', 0, 'reliable', 'volatile')], 1).durability \
        == 'volatile'
    none = qos_for_offers([], 1000)    # a file that recorded no offers: reliable, not latched
    assert (none.reliability, none.durability) == ('reliable', 'volatile')


def test_killed_writer_leaves_everything_up_to_the_last_flush(tmp_path):
    """A copy of the file taken while the writer is open is what a SIGKILL leaves on disk."""
    clock = FakeClock()
    path = tmp_path / 'live.mcap'
    w = BagWriter(path, flush_period_s=1.0, monotonic=clock)
    w.add_topic(interface.MODAL_STATE, 'sensor_msgs/msg/JointState', [RELIABLE_LATCHED])
    for i in range(250):           # 2.5 s at 100 messages/s
        clock.t = i * 0.01
        w.write(interface.MODAL_STATE, joint_state(i), T0 + i * 10_000_000)
    killed = tmp_path / 'killed.mcap'
    shutil.copy(path, killed)
    w.close()
    report = ReadReport()
    stamps = [m.log_time_ns for m in read_messages(killed, report)]
    assert not report.complete and report.skipped_chunks == 0
    # a gap-free prefix, ending less than one flush period before the "kill" at t = 2.49 s
    assert stamps == [T0 + i * 10_000_000 for i in range(len(stamps))]
    assert len(stamps) > 100
    assert 2.49 - (len(stamps) - 1) * 0.01 < 1.0
    # the independent mcap stream reader recovers the same messages, then hits the cut
    recovered = 0
    with open(killed, 'rb') as f, pytest.raises(EndOfFile):
        for record in StreamReader(f).records:
            recovered += isinstance(record, Message)
    assert recovered == len(stamps)


def test_mcap_public_flush_puts_every_message_so_far_on_disk(tmp_path):
    """What BagWriter.flush relies on (mcap==1.6.0, requirements.txt): ``Writer.flush()`` closes
    the open chunk and flushes the stream, so a copy taken right after it, without ``finish``,
    holds every message added so far and nothing more is buffered."""
    from mcap.writer import Writer
    path = tmp_path / 'flushed.mcap'
    with open(path, 'wb') as f:
        writer = Writer(f, chunk_size=1 << 20)
        writer.start('ros2', 'test')
        channel = writer.register_channel('/t', 'cdr', writer.register_schema('x', 'ros2msg', b''))
        for i in range(3):
            writer.add_message(channel, i, b'abc', i)
        size_before = path.stat().st_size
        writer.flush()
        cut = tmp_path / 'cut.mcap'
        shutil.copy(path, cut)
        writer.finish()
    assert path.stat().st_size > cut.stat().st_size > size_before
    times = []
    with open(cut, 'rb') as f, pytest.raises(EndOfFile):
        for record in StreamReader(f).records:
            if isinstance(record, Message):
                times.append(record.log_time)
    assert times == [0, 1, 2]


def test_idle_writer_flushes_on_its_timer(tmp_path):
    clock = FakeClock()
    path = tmp_path / 'idle.mcap'
    w = BagWriter(path, flush_period_s=0.5, monotonic=clock)
    w.add_topic('/t', 'std_msgs/msg/String', [])
    w.write('/t', rclpy_serialization.serialize_message(String(data='x')), T0)
    assert len(list(read_messages(path))) == 0
    clock.t = 0.44   # not yet due: chunks close at 90 % of the period
    w.flush_if_due()
    assert len(list(read_messages(path))) == 0
    clock.t = 0.46
    w.flush_if_due()
    assert [m.topic for m in read_messages(path)] == ['/t']
    w.close()


def test_corrupt_chunk_is_skipped_and_the_rest_read(tmp_path):
    clock = FakeClock()
    path = tmp_path / 'c.mcap'
    w = BagWriter(path, flush_period_s=1.0, monotonic=clock)
    w.add_topic(interface.MODAL_STATE, 'sensor_msgs/msg/JointState', [])
    offsets = []
    for i in range(300):
        clock.t = i * 0.01
        w.write(interface.MODAL_STATE, joint_state(i), T0 + i)
        offsets.append(os.path.getsize(path))
    w.close()
    data = bytearray(path.read_bytes())
    # a chunk is written during the write that closes it: damage the middle of the second one
    closes = [i for i in range(1, 300) if offsets[i] != offsets[i - 1]]
    assert len(closes) >= 2
    middle = (offsets[closes[0]] + offsets[closes[1]]) // 2
    data[middle:middle + 16] = b'\xff' * 16
    path.write_bytes(bytes(data))
    report = ReadReport()
    n = len(list(read_messages(path, report)))
    assert report.skipped_chunks == 1 and report.complete
    assert n == 300 - (closes[1] - closes[0])
    assert any('corrupt chunk' in p for p in report.problems)


def test_reads_a_file_from_the_independent_mcap_ros2_writer(tmp_path):
    from mcap_ros2.writer import Writer
    path = tmp_path / 'other.mcap'
    with open(path, 'wb') as f:
        writer = Writer(f)
        schema = writer.register_msgdef('rosgraph_msgs/msg/Clock', 'builtin_interfaces/Time clock\n'
                                        + '=' * 80 + '\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n')
        for i in range(5):
            writer.write_message(interface.CLOCK, schema, {'clock': {'sec': i, 'nanosec': 7}}, log_time=T0 + i)
        writer.finish()
    report = ReadReport()
    messages = list(read_messages(path, report))
    assert report.complete and report.profile == 'ros2' and len(messages) == 5
    clock = rclpy_serialization.deserialize_message(messages[-1].data, Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == (4, 7)


def test_unwritable_path_is_a_clear_error(tmp_path):
    target = tmp_path / 'ro'
    target.mkdir()
    blocker = target / 'file'
    blocker.write_text('')
    with pytest.raises(RecordingError, match='cannot open .*file/x.mcap'):
        BagWriter(blocker / 'x.mcap')


class FullDisk(io.RawIOBase):
    """A file that accepts ``capacity`` bytes, then fails like a full disk (ENOSPC)."""

    def __init__(self, path, capacity):
        self._f = open(path, 'wb')
        self._left = capacity

    def writable(self):
        return True

    def seekable(self):
        return True

    def seek(self, offset, whence=0):   # tell() only: the writer asks where it is
        assert (offset, whence) == (0, 1)
        return self._f.tell()

    def write(self, b):
        n = min(len(b), self._left)
        self._f.write(bytes(b[:n]))
        self._f.flush()
        self._left -= n
        if n < len(b):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return n

    def close(self):
        self._f.close()
        super().close()


def test_disk_full_raises_and_leaves_what_was_written_readable(tmp_path):
    clock = FakeClock()
    path = tmp_path / 'full.mcap'
    w = BagWriter(path, flush_period_s=0.1, compression='none', monotonic=clock,
                  opener=lambda p, mode: io.BufferedWriter(FullDisk(p, 60_000), buffer_size=4096))
    w.add_topic(interface.MODAL_STATE, 'sensor_msgs/msg/JointState', [])
    with pytest.raises(RecordingError, match='disk full'):
        for i in range(10_000):
            clock.t = i * 0.01
            w.write(interface.MODAL_STATE, joint_state(i), T0 + i)
    with pytest.raises(RecordingError):   # the writer stays failed
        w.write(interface.MODAL_STATE, joint_state(0), T0)
    w.close()
    report = ReadReport()
    n = len(list(read_messages(path, report)))
    assert 100 < n < 10_000 and not report.complete


@contextlib.contextmanager
def small_filesystem(path, size):
    """A tmpfs of ``size`` (e.g. '256k') mounted at ``path`` (root only; skips otherwise)."""
    if os.geteuid() != 0 or not shutil.which('mount'):
        pytest.skip('needs root to mount a tmpfs')
    path.mkdir()
    if subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(path)]).returncode:
        pytest.skip('tmpfs mount not permitted here')
    try:
        yield path
    finally:
        subprocess.run(['umount', '-l', str(path)])


def test_disk_full_on_a_real_small_filesystem(tmp_path):
    with small_filesystem(tmp_path / 'mnt', '256k') as mnt:
        clock = FakeClock()
        w = BagWriter(mnt / 'r.mcap', flush_period_s=0.05, compression='none', monotonic=clock)
        w.add_topic(interface.MODAL_STATE, 'sensor_msgs/msg/JointState', [])
        with pytest.raises(RecordingError, match='disk full'):
            for i in range(100_000):
                clock.t = i * 0.01
                w.write(interface.MODAL_STATE, joint_state(i), T0 + i)
        w.close()
        report = ReadReport()
        n = len(list(read_messages(mnt / 'r.mcap', report)))
        assert n > 500 and not report.complete
