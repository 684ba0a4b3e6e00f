"""MCAP files in rosbag2's layout: a crash-tolerant writer and a tolerant reader.

The layout is Jazzy's ``rosbag2_storage_mcap`` (checked against its ``mcap_storage.cpp``,
``rosbag2_storage/yaml.hpp``, ``qos.cpp`` and ``rosbag2_cpp``'s
``local_message_definition_source.cpp``), so ``ros2 bag info`` / ``ros2 bag play``,
Foxglove / Lichtblick and the ``mcap`` libraries open the files directly:

- header profile ``ros2``;
- one schema per type, named ``pkg/msg/Type``, encoding ``ros2msg``, data = the type's
  ``.msg`` text followed by every nested type (recursively, deduplicated, sorted as
  rosbag2 does), each after a line of 80 ``=`` and a line ``MSG: pkg/Type``;
- channels with message encoding ``cdr`` and metadata ``offered_qos_profiles`` (rosbag2's
  YAML, Jazzy's string enums) and ``topic_type_hash``;
- a metadata record ``rosbag2`` with ``serialized_metadata`` (the bag metadata YAML, version 9)
  written at open and rewritten at close.

Crash tolerance: chunks are closed (and handed to the OS) at most every ``flush_period_s``,
so a SIGKILL loses at most that much; :func:`read_messages` recovers every complete chunk of a
truncated file and skips a corrupt one.

No rclpy import here: QoS profiles are plain dicts (see :func:`qos_dict`), so the replay and
tests use this module without ROS.
"""
from __future__ import annotations

import errno
import importlib
import io
import os
import re
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Optional

import yaml
from mcap import __version__ as MCAP_VERSION
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer

LIBRARY = f'drillstring_vibration mcap_io (rosbag2_storage_mcap layout); python mcap {MCAP_VERSION}'
PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
METADATA_NAME = 'rosbag2'
BAG_METADATA_VERSION = 9  # rosbag2_storage/bag_metadata.hpp, Jazzy
FLUSH_MARGIN = 0.9   # chunks are closed at this fraction of flush_period_s (see flush_if_due)
COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4, 'none': CompressionType.NONE}

# --- message definitions (rosbag2_cpp LocalMessageDefinitionSource) -----------------------

_DELIMITER = '=' * 80 + '\n'
_TYPE_NAME = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$')
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_PRIMITIVES = frozenset(('bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                         'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))


class DefinitionNotFound(LookupError):
    """No ``.msg`` (or ``.idl``) file for a type on AMENT_PREFIX_PATH."""


def package_share(package: str, prefixes: Optional[list[str]] = None) -> Path:
    """The share directory of ``package`` (ament index first, then ``<prefix>/share/<pkg>``)."""
    prefixes = prefixes if prefixes is not None else ament_prefixes()
    for prefix in prefixes:
        marker = Path(prefix, 'share', 'ament_index', 'resource_index', 'packages', package)
        if marker.exists() and Path(prefix, 'share', package).is_dir():
            return Path(prefix, 'share', package)
    for prefix in prefixes:
        if Path(prefix, 'share', package).is_dir():
            return Path(prefix, 'share', package)
    raise DefinitionNotFound(f'package {package!r} not found on AMENT_PREFIX_PATH')


def ament_prefixes() -> list[str]:
    """AMENT_PREFIX_PATH, with this interpreter's prefix (where the ROS wheels live) last."""
    import sys
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return prefixes + [sys.prefix] if sys.prefix not in prefixes else prefixes


def _dependencies(text: str, package: str, fmt: str) -> list[str]:
    if fmt == 'IDL':
        return sorted(set(_IDL_INCLUDE.findall(text)))
    deps = set()
    for name in _MSG_FIELD_TYPE.findall(text):
        if name in _PRIMITIVES:
            continue
        deps.add(name if '/' in name else f'{package}/{name}')
    return sorted(deps)  # std::set order, as rosbag2 emits them


class MessageDefinitions:
    """Full ``ros2msg`` schema texts, resolved from ``<prefix>/share/<pkg>/msg/``, cached."""

    def __init__(self, prefixes: Optional[list[str]] = None):
        self._prefixes = prefixes
        self._texts: dict[tuple[str, str], str] = {}
        self._full: dict[str, tuple[str, str]] = {}

    def _load(self, type_name: str, fmt: str) -> str:
        key = (type_name, fmt)
        if key not in self._texts:
            match = _TYPE_NAME.match(type_name)
            if not match:
                raise DefinitionNotFound(f'type name {type_name!r} not understood')
            package, name = match.groups()
            path = package_share(package, self._prefixes) / 'msg' / f'{name}.{fmt.lower()}'
            if not path.is_file():
                raise DefinitionNotFound(f'{path} does not exist')
            self._texts[key] = path.read_text()
        return self._texts[key]

    def _full_text(self, root: str, fmt: str) -> str:
        seen: set[str] = set()

        def append(type_name: str, depth: int) -> str:
            if depth <= 0:
                raise DefinitionNotFound(f'recursion too deep resolving {root}')
            text = self._load(type_name, fmt)
            package = _TYPE_NAME.match(type_name).group(1)
            for dep in _dependencies(text, package, fmt):
                if dep not in seen:
                    seen.add(dep)
                    text += f'\n{_DELIMITER}{fmt}: {dep}\n' + append(dep, depth - 1)
            return text

        text = append(root, 50)
        return text if fmt == 'MSG' else f'{_DELIMITER}IDL: {root}\n' + text

    def get(self, type_name: str) -> tuple[str, str]:
        """(schema encoding, schema text) for ``pkg/msg/Type``; IDL when no .msg exists."""
        if type_name not in self._full:
            try:
                self._full[type_name] = (SCHEMA_ENCODING, self._full_text(type_name, 'MSG'))
            except DefinitionNotFound:
                self._full[type_name] = ('ros2idl', self._full_text(type_name, 'IDL'))
        return self._full[type_name]


# --- QoS and bag metadata YAML (rosbag2_storage/qos.cpp, yaml.hpp) -------------------------

def _rmw_time(nanoseconds: int) -> dict:
    return {'sec': int(nanoseconds) // 1_000_000_000, 'nsec': int(nanoseconds) % 1_000_000_000}


def qos_dict(history: str, depth: int, reliability: str, durability: str, *,
             deadline_ns: int = 0, lifespan_ns: int = 0, liveliness: str = 'automatic',
             liveliness_lease_ns: int = 0, avoid_ros_namespace_conventions: bool = False) -> dict:
    """One offered QoS profile in rosbag2's version-9 form (string enums, {sec, nsec} times)."""
    return {'history': history, 'depth': int(depth), 'reliability': reliability,
            'durability': durability, 'deadline': _rmw_time(deadline_ns),
            'lifespan': _rmw_time(lifespan_ns), 'liveliness': liveliness,
            'liveliness_lease_duration': _rmw_time(liveliness_lease_ns),
            'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions)}


class _Dumper(yaml.SafeDumper):
    """Block style, no anchors/aliases (yaml-cpp's YAML::Dump writes none either)."""

    def ignore_aliases(self, data):
        return True


def _dump(node) -> str:
    return yaml.dump(node, Dumper=_Dumper, sort_keys=False, default_flow_style=False)


def qos_yaml(profiles: list[dict]) -> str:
    """``offered_qos_profiles`` channel metadata: the YAML sequence rosbag2 writes."""
    return _dump(list(profiles)) if profiles else '[]\n'


@dataclass
class TopicInfo:
    """A recorded topic as rosbag2 describes it (``TopicMetadata`` plus its message count)."""
    name: str
    type: str
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ''
    message_count: int = 0
    channel_id: int = 0
    stamp_kind: str = ''   # 'header' / 'time' when the first field is a stamp (publish time)


def bag_metadata(topics: list[TopicInfo], start_ns: int, end_ns: int, relative_path: str) -> dict:
    """rosbag2 ``BagMetadata`` (version 9) as the node ``serialized_metadata`` holds."""
    count = sum(t.message_count for t in topics)
    duration = {'nanoseconds': max(0, end_ns - start_ns)}
    starting = {'nanoseconds_since_epoch': int(start_ns)}
    return {
        'version': BAG_METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': duration,
        'starting_time': starting,
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.type, 'serialization_format': MESSAGE_ENCODING,
                                'offered_qos_profiles': list(t.offered_qos_profiles),
                                'type_description_hash': t.type_description_hash},
             'message_count': t.message_count} for t in topics],
        # rosbag2's file/message compression: MCAP chunk compression is a storage setting.
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [relative_path],
        'files': [{'path': relative_path, 'starting_time': starting, 'duration': duration,
                   'message_count': count}],
        'custom_data': {},
        'ros_distro': os.environ.get('ROS_DISTRO', 'jazzy'),
    }


def message_class(type_name: str):
    """The generated Python class of ``pkg/msg/Type`` (ImportError/AttributeError if absent)."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


# --- publish time from a header stamp -------------------------------------------------------

def stamp_kind(schema_text: str) -> str:
    """'header' or 'time' when the message's first field is a std_msgs/Header or a Time."""
    for line in schema_text.split(_DELIMITER)[0].splitlines():
        words = line.split('#')[0].split()
        if len(words) >= 2 and '=' not in line.split('#')[0]:
            if words[0] in ('std_msgs/Header', 'Header'):
                return 'header'
            return 'time' if words[0] == 'builtin_interfaces/Time' else ''
    return ''


def cdr_stamp_ns(data: bytes) -> Optional[int]:
    """sec/nanosec at the start of a CDR payload (a Header's or a Time's first fields)."""
    if len(data) < 12:
        return None
    endian = '<' if data[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(endian + 'iI', data, 4)
    return sec * 1_000_000_000 + nanosec if sec >= 0 else None


# --- writer ----------------------------------------------------------------------------------

class RecordingError(OSError):
    """The file cannot be written (unwritable path, disk full, I/O error); message says which."""


class BagWriter:
    """One MCAP file in rosbag2's layout. Not thread-safe: call it from one thread.

    ``path`` is created (parents too). ``flush_period_s`` bounds how long a message stays in an
    open chunk: :meth:`write` and :meth:`flush_if_due` close the chunk before it is that old, and
    the closed chunk is handed to the OS at once, so a killed process loses at most that much.
    Times are nanoseconds since the epoch. ``monotonic`` and ``opener`` (how the file is opened)
    are there for tests.
    """

    def __init__(self, path, compression: str = 'zstd', flush_period_s: float = 1.0,
                 chunk_size: int = 1024 * 1024, definitions: Optional[MessageDefinitions] = None,
                 monotonic: Callable[[], float] = time.monotonic, opener: Callable = open):
        if compression not in COMPRESSION:
            raise ValueError(f'compression: {compression!r} is not one of {sorted(COMPRESSION)}')
        if not flush_period_s > 0:
            raise ValueError(f'flush_period_s: must be > 0 s, got {flush_period_s}')
        self.path = Path(path)
        self.flush_period_s = float(flush_period_s)
        self._definitions = definitions or MessageDefinitions()
        self._monotonic = monotonic
        self.topics: dict[str, TopicInfo] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: Optional[int] = None
        self._end_ns = 0
        self._open_ns = time.time_ns()
        self._chunk_opened: Optional[float] = None
        self.closed = False
        self.error: Optional[RecordingError] = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = opener(self.path, 'wb')
        except OSError as exc:
            raise RecordingError(exc.errno, f'cannot open {self.path} for writing: {exc.strerror}') from exc
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=COMPRESSION[compression])
        self._finalize_chunk = getattr(self._writer, '_Writer__finalize_chunk')
        self._guard(self._writer.start, PROFILE, LIBRARY)
        self._guard(self._write_metadata)
        self._guard(self._file.flush)

    # -- failures: every file operation goes through here --
    def _guard(self, func, *args):
        if self.error is not None:
            raise self.error
        try:
            return func(*args)
        except OSError as exc:
            code = exc.errno or errno.EIO
            what = 'disk full' if code == errno.ENOSPC else (exc.strerror or str(exc))
            self.error = RecordingError(code, f'writing {self.path} failed: {what}')
            raise self.error from exc

    def add_topic(self, name: str, type_name: str, offered_qos_profiles: list[dict],
                  type_hash: str = '') -> TopicInfo:
        """Schema (once per type) and channel for a topic; returns its :class:`TopicInfo`."""
        if name in self.topics:
            return self.topics[name]
        encoding, text = self._definitions.get(type_name)
        if type_name not in self._schemas:
            self._schemas[type_name] = self._guard(
                self._writer.register_schema, type_name, encoding, text.encode())
        metadata = {'offered_qos_profiles': qos_yaml(offered_qos_profiles), 'topic_type_hash': type_hash}
        channel_id = self._guard(self._writer.register_channel, name, MESSAGE_ENCODING,
                                 self._schemas[type_name], metadata)
        info = TopicInfo(name, type_name, list(offered_qos_profiles), type_hash,
                         channel_id=channel_id, stamp_kind=stamp_kind(text))
        self.topics[name] = info
        return info

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: Optional[int] = None):
        """Append one CDR message; publish time = its header stamp unless given."""
        info = self.topics[topic]
        if publish_time_ns is None:
            publish_time_ns = (cdr_stamp_ns(data) if info.stamp_kind else None) or log_time_ns
        self._guard(self._writer.add_message, info.channel_id, log_time_ns, bytes(data),
                    publish_time_ns, info.message_count)
        info.message_count += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
        self._end_ns = max(self._end_ns, log_time_ns)
        if self._chunk_opened is None:
            self._chunk_opened = self._monotonic()
        self.flush_if_due()

    def flush_if_due(self):
        """Close the open chunk once its first message is 90 % of ``flush_period_s`` old.

        The 10 % margin covers the interval of whoever calls this (a timer at 5 % of the period
        in the recorder) and the callback latency, so no message waits longer than
        ``flush_period_s`` before it is on disk.
        """
        if self._chunk_opened is not None and \
                self._monotonic() - self._chunk_opened >= FLUSH_MARGIN * self.flush_period_s:
            self.flush()

    def flush(self):
        """Close the open chunk and hand the bytes to the OS (survives a SIGKILL from here)."""
        self._guard(self._finalize_chunk)
        self._guard(self._file.flush)
        self._chunk_opened = None

    def metadata(self) -> dict:
        start = self._start_ns if self._start_ns is not None else self._open_ns
        return bag_metadata(list(self.topics.values()), start, max(self._end_ns, start), self.path.name)

    def _write_metadata(self):
        self._writer.add_metadata(METADATA_NAME, {'serialized_metadata': _dump(self.metadata())})

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    def close(self):
        """Metadata, summary and index; after a write failure only closes the descriptor."""
        if self.closed:
            return
        self.closed = True
        try:
            if self.error is None:
                self._guard(self._write_metadata)
                self._guard(self._writer.finish)
                self._guard(self._file.flush)
        finally:
            try:
                self._file.close()
            except OSError:
                pass  # the buffered tail of a full disk; the error is already recorded

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# --- tolerant reader ---------------------------------------------------------------------------

@dataclass
class ReadReport:
    """What :func:`read_messages` could and could not read."""
    profile: str = ''
    library: str = ''
    complete: bool = False          # the footer was reached
    messages: int = 0
    skipped_chunks: int = 0
    problems: list = field(default_factory=list)
    metadata: dict = field(default_factory=dict)   # name -> last record of that name

    def bag_metadata(self) -> Optional[dict]:
        text = self.metadata.get(METADATA_NAME, {}).get('serialized_metadata')
        try:
            return yaml.safe_load(text) if text else None
        except yaml.YAMLError:
            return None


@dataclass
class RecordedMessage:
    topic: str
    type: str          # schema name, e.g. 'sensor_msgs/msg/JointState' ('' without schema)
    data: bytes        # CDR as recorded
    log_time_ns: int
    publish_time_ns: int
    channel: Channel


_RECORD_READERS = {
    Opcode.HEADER: Header.read, Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
    Opcode.CHUNK: Chunk.read, Opcode.METADATA: Metadata.read, Opcode.FOOTER: Footer.read,
}


def _records(stream, report: ReadReport) -> Iterator:
    """Top-level records by their length framing; a record that does not parse is skipped."""
    if stream.read(len(MCAP0_MAGIC)) != MCAP0_MAGIC:
        report.problems.append('not an MCAP file (bad magic)')
        return
    while True:
        head = stream.read(9)
        if len(head) < 9:
            report.problems.append('file ends without a footer (recorder killed?); read up to there'
                                   if not head else 'file ends in a truncated record; read up to there')
            return
        opcode, length = struct.unpack('<BQ', head)
        body = stream.read(length) if length < (1 << 32) else b''
        if len(body) < length:
            report.problems.append('file ends in a truncated record; read up to there')
            return
        parse = _RECORD_READERS.get(opcode)
        if parse is None:
            continue   # indexes, statistics, data end: not needed for a linear read
        try:
            record = parse(ReadDataStream(io.BytesIO(body)))
        except Exception as exc:  # noqa: BLE001 - a damaged record of any kind is skipped
            report.problems.append(f'damaged record (opcode {opcode:#x}) skipped: {exc}')
            continue
        if isinstance(record, Footer):
            report.complete = True
            return
        yield record


def read_messages(path, report: Optional[ReadReport] = None) -> Iterator[RecordedMessage]:
    """Every readable message in file order, from complete, truncated or damaged files.

    A chunk that does not decompress or fails its CRC is skipped and counted; a file cut off
    mid-record (a killed writer) ends there. What happened is in ``report``.
    """
    report = report if report is not None else ReadReport()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}

    def handle(record) -> Optional[RecordedMessage]:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is None:
                report.problems.append(f'message on unknown channel {record.channel_id} skipped')
                return None
            schema = schemas.get(channel.schema_id)
            report.messages += 1
            return RecordedMessage(channel.topic, schema.name if schema else '', record.data,
                                   record.log_time, record.publish_time, channel)
        elif isinstance(record, Metadata):
            report.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Header):
            report.profile, report.library = record.profile, record.library
        return None

    with open(path, 'rb') as stream:
        for record in _records(stream, report):
            inner = [record]
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as exc:  # noqa: BLE001 - any decoder error means a bad chunk
                    report.skipped_chunks += 1
                    report.problems.append(f'corrupt chunk ({record.message_start_time} ns to '
                                           f'{record.message_end_time} ns) skipped: {exc}')
                    continue
            for item in inner:
                message = handle(item)
                if message is not None:
                    yield message
