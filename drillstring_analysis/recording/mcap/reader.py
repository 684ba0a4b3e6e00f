"""The one MCAP reader: every readable message of complete, truncated or damaged files, decoded.

:func:`read_messages` walks the records by their length framing (so a file whose writer was
killed is read up to its last complete chunk, and a corrupt chunk is skipped); files of a
rosbag2 recorder, of ``mcap_ros2`` and our own are read alike.  :class:`Decoder` turns a
recorded CDR payload into its message with rclpy's (C) deserializer, imported on first use,
so importing this module loads no ROS; :class:`SchemaDecoder` decodes from the definition
recorded in the file instead (no ROS at all: the offline data path).
"""
from __future__ import annotations

import importlib
import io
import struct
from collections import Counter
from dataclasses import dataclass, field
from typing import Iterator, Optional

import yaml
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import MCAP0_MAGIC

from .metadata import METADATA_NAME


def message_class(type_name: str):
    """The generated Python class of ``pkg/msg/Type`` (ImportError/AttributeError if absent)."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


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
    schema: Optional[Schema] = None    # the message definition recorded with it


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
                                   record.log_time, record.publish_time, channel, schema)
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


class _FailureCount:
    """What could not be decoded, counted by kind."""

    def __init__(self):
        self.failures: Counter = Counter()

    def problems(self) -> list[str]:
        """What could not be decoded, one line per kind: '<count> x <what>'."""
        return [f'{n} x {what}' for what, n in self.failures.items()]


class SchemaDecoder(_FailureCount):
    """CDR bytes -> plain objects from the message definition recorded in the file (mcap_ros2):
    no ROS installation and no generated message package needed, so any rig's recording is
    readable offline; fields are attributes, as on a generated message."""

    def __init__(self):
        super().__init__()
        from mcap_ros2.decoder import DecoderFactory
        self._factory = DecoderFactory()
        self._decoders: dict[int, object] = {}

    def __call__(self, record: RecordedMessage):
        """The message, or None (counted in :attr:`failures`) without a definition or when malformed."""
        if record.schema is None:
            self.failures[f'{record.topic}: no message definition recorded'] += 1
            return None
        decode = self._decoders.get(record.schema.id)
        try:
            if decode is None:
                decode = self._decoders[record.schema.id] = self._factory.decoder_for(
                    record.channel.message_encoding, record.schema)
            return decode(record.data)
        except Exception:  # noqa: BLE001 - a bad definition or payload of any kind is counted and skipped
            self.failures[f'{record.topic}: malformed {record.type}'] += 1
            return None


class Decoder(_FailureCount):
    """CDR bytes -> message objects with rclpy's (C) deserializer; undecodable ones counted."""

    def __init__(self):
        super().__init__()
        from rclpy.serialization import deserialize_message
        self._deserialize = deserialize_message
        self._classes: dict[str, object] = {}

    def __call__(self, record: RecordedMessage):
        """The message, or None (counted in :attr:`failures`) when its type or payload is bad."""
        cls = self._classes.get(record.type)
        if cls is None:
            try:
                cls = self._classes[record.type] = message_class(record.type)
            except (ImportError, AttributeError, ValueError):
                self.failures[f'{record.topic}: type {record.type or "(no schema)"} not available'] += 1
                return None
        try:
            return self._deserialize(record.data, cls)
        except Exception:  # noqa: BLE001 - a malformed payload of any kind is counted and skipped
            self.failures[f'{record.topic}: malformed {record.type}'] += 1
            return None
