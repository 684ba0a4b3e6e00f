"""The crash-tolerant MCAP writer in rosbag2's layout (Jazzy's ``rosbag2_storage_mcap``).

Header profile ``ros2``; schemas from :mod:`.definitions`; channels and the ``rosbag2``
metadata record from :mod:`.metadata`, the latter written at open and rewritten at close.

Crash tolerance: chunks are closed (and handed to the OS) at most every ``flush_period_s``
with mcap's public ``Writer.flush``, so a SIGKILL loses at most that much; the reader recovers
every complete chunk of a truncated file.
"""
from __future__ import annotations

import errno
import time
from pathlib import Path
from typing import Callable, Optional

from mcap import __version__ as MCAP_VERSION
from mcap.writer import CompressionType, Writer

from .definitions import MessageDefinitions, cdr_stamp_ns, stamp_kind
from .metadata import MESSAGE_ENCODING, METADATA_NAME, TopicInfo, bag_metadata, dump_yaml, qos_yaml

LIBRARY = f'drillstring_vibration recording.mcap (rosbag2_storage_mcap layout); python mcap {MCAP_VERSION}'
PROFILE = 'ros2'
FLUSH_MARGIN = 0.9   # chunks are closed at this fraction of flush_period_s (see flush_if_due)
COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4, 'none': CompressionType.NONE}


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
        self._guard(self._writer.flush)   # closes the chunk, writes it and flushes the file
        self._chunk_opened = None

    def metadata(self) -> dict:
        start = self._start_ns if self._start_ns is not None else self._open_ns
        return bag_metadata(list(self.topics.values()), start, max(self._end_ns, start), self.path.name)

    def _write_metadata(self):
        self._writer.add_metadata(METADATA_NAME, {'serialized_metadata': dump_yaml(self.metadata())})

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
